//! Fitting breakage parameters from sieve data (issue 3), end to end.
//!
//! - `coverage`: the acceptance test. 50 synthetic programmes of 4 mono-sized feeds x 9
//!   times x 14 classes, each from random true D5/D6 parameters with 2-3 % sieving noise;
//!   the back-calculation's 95 % intervals must hold the truth in at least 90 % of the
//!   cases, and its RMSE of cumulative passing must sit at the noise level (the RMSE of
//!   the noise-free truth against the same noisy data).
//! - `one_size`: on noise-free data the first-order plots return the true S_j exactly,
//!   BII the true B_ij in the short-time limit, and the D5/D6 regressions the parameters.
//! - `bad_input`: every bad input of the issue gets a clear error naming the problem.
//! - `extension`: a state-dependent model (fines cushioning, solved by `pbm::integrate`)
//!   plugs into the same fitter, objective and uncertainty code.
//! - `global_search`: on a multi-modal objective (a strength-distribution extension with
//!   false valleys) multi-start LM alone misses the optimum and the global phase finds it.
//! - `cli`: `grindkin fit` with `--json`, `--out`, `--report`, weights and errors.
//!
//! One test binary (one link step) with inline modules.

use grindkin::fit::*;
use grindkin::sizes::{sqrt2_series, SizeClasses};
use grindkin::synth::study::SyntheticStudy;
use grindkin::synth::SievingNoise;

/// The workload: sieves 4.75 ... 0.075 mm (13 sieves + pan = 14 classes), four
/// mono-sized feeds (-4.75+3.35 ... -1.70+1.18), the thesis's nine times.
fn study(truth: Vec<f64>, noise: SievingNoise) -> SyntheticStudy {
    SyntheticStudy {
        classes: SizeClasses::new(sqrt2_series(4.75, 0.075)).unwrap(),
        feed_classes: vec![1, 2, 3, 4],
        times_min: SyntheticStudy::THESIS_TIMES_MIN.to_vec(),
        purity: 0.97,
        model: AustinModel::default(),
        truth,
        noise,
    }
}

/// a, alpha, mu, lambda, phi, gamma, beta, delta.
const TRUTH: [f64; 8] = [0.8, 1.1, 3.0, 3.0, 0.6, 0.9, 4.5, 0.0];

fn full_d5() -> FitOptions {
    FitOptions {
        selection: SelectionChoice::Full,
        ..FitOptions::default()
    }
}

mod coverage {
    use super::*;
    use grindkin::synth::rng;
    use rand::RngExt;

    #[test]
    fn intervals_cover_the_truth_and_the_fit_sits_at_the_noise_level() {
        let names = ["a", "alpha", "mu", "lambda", "phi", "gamma", "beta"];
        let mut r = rng(2024);
        let cases = 50;
        let mut covered = [0usize; 7];
        let (mut rmse_fit, mut rmse_truth) = (0.0, 0.0);
        let mut worst_ratio: f64 = 0.0;
        for case in 0..cases {
            let truth = vec![
                r.random_range(0.4..1.5),
                r.random_range(0.7..1.3),
                r.random_range(1.5..3.5),
                r.random_range(2.5..4.0),
                r.random_range(0.4..0.8),
                r.random_range(0.6..1.3),
                r.random_range(3.0..6.0),
                0.0,
            ];
            let noise = SievingNoise {
                relative_sd: r.random_range(0.02..0.03),
                ..SievingNoise::default()
            };
            let s = study(truth.clone(), noise);
            let data = s.generate(1000 + case).unwrap();
            let fit = fit_dataset(&data, &full_d5(), None).unwrap();
            assert!(fit.converged(), "case {case}: {:?}", fit.status);
            for (k, name) in names.iter().enumerate() {
                let p = fit.parameter(name).unwrap();
                let (lo, hi) = p
                    .ci95
                    .unwrap_or_else(|| panic!("case {case}: no interval for {name}"));
                if truth[k] >= lo && truth[k] <= hi {
                    covered[k] += 1;
                }
            }
            let (_, exact) = s.truth_predictions().unwrap();
            let (noise_level, _) = passing_rmse_pct(&data, &exact);
            rmse_fit += fit.rmse_pct;
            rmse_truth += noise_level;
            worst_ratio = worst_ratio.max(fit.rmse_pct / noise_level);
        }
        let total: usize = covered.iter().sum();
        let pooled = total as f64 / (7 * cases) as f64;
        let report: Vec<String> = names
            .iter()
            .zip(covered)
            .map(|(n, c)| format!("{n} {c}/{cases}"))
            .collect();
        println!(
            "coverage pooled {:.1} %: {}; mean RMSE fit {:.3} % vs noise level {:.3} %, worst \
             ratio {:.3}",
            100.0 * pooled,
            report.join(", "),
            rmse_fit / cases as f64,
            rmse_truth / cases as f64,
            worst_ratio
        );
        assert!(pooled >= 0.90, "pooled coverage {pooled}: {report:?}");
        for (n, c) in names.iter().zip(covered) {
            assert!(
                c as f64 >= 0.8 * cases as f64,
                "{n} covered in only {c}/{cases}"
            );
        }
        // At the noise level: as close to the data as the truth is, and not much closer
        // (7 parameters against ~400 residuals cannot absorb much noise).
        let ratio = rmse_fit / rmse_truth;
        assert!(
            (0.85..=1.03).contains(&ratio),
            "mean RMSE ratio fit/noise {ratio}"
        );
        assert!(
            worst_ratio < 1.15,
            "a fit stalled above the noise level: {worst_ratio}"
        );
    }

    #[test]
    fn the_classical_covariance_is_too_optimistic_on_sieve_data() {
        // Why the cluster-robust estimator is the default: the screens of one analysis
        // share its closure, which s^2 (J^T J)^-1 ignores. Same data, both estimators.
        let s = study(TRUTH.to_vec(), SievingNoise::default());
        let data = s.generate(5).unwrap();
        let robust = fit_dataset(&data, &full_d5(), None).unwrap();
        assert_eq!(robust.covariance, CovarianceKind::ClusterRobust);
        let classical = fit_dataset(
            &data,
            &FitOptions {
                covariance: CovarianceKind::Classical,
                ..full_d5()
            },
            None,
        )
        .unwrap();
        assert_eq!(classical.covariance, CovarianceKind::Classical);
        let ratio = |n: &str| {
            robust.parameter(n).unwrap().stderr.unwrap()
                / classical.parameter(n).unwrap().stderr.unwrap()
        };
        // Same estimates, different error bars.
        assert_eq!(robust.values(), classical.values());
        let mean: f64 = ["a", "alpha", "mu", "lambda"]
            .iter()
            .map(|n| ratio(n))
            .sum::<f64>()
            / 4.0;
        assert!(
            mean > 1.1,
            "robust/classical SE ratio of the D5 parameters {mean}"
        );
    }
}

mod one_size {
    use super::*;
    use grindkin::fit::one_size::{analyse, OneSizeSettings};
    use grindkin::pbm::{AustinBreakage, SizeConvention};

    fn clean_short_study() -> SyntheticStudy {
        SyntheticStudy {
            times_min: vec![0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0],
            purity: 1.0,
            ..study(TRUTH.to_vec(), SievingNoise::none(500.0))
        }
    }

    #[test]
    fn first_order_rates_are_exact_on_noise_free_data() {
        let s = clean_short_study();
        let data = s.generate(1).unwrap();
        let a = analyse(
            &data,
            SizeConvention::UpperSize,
            &OneSizeSettings::default(),
        )
        .unwrap();
        let model = AustinModel::default();
        let rates = model.rates(&TRUTH, &s.classes).unwrap();
        assert_eq!(a.first_order.len(), 4);
        for f in &a.first_order {
            let exact = rates[f.feed_class];
            assert!(
                (f.rate_per_min - exact).abs() < 1e-9 * exact,
                "{}: {} vs {exact}",
                f.test,
                f.rate_per_min
            );
            assert!(f.curvature.is_some_and(|c| !c.flagged), "{:?}", f.curvature);
        }
        assert!(a.flags.is_empty(), "{:?}", a.flags);
    }

    #[test]
    fn bii_returns_the_true_breakage_in_the_short_time_limit() {
        let s = clean_short_study();
        let data = s.generate(1).unwrap();
        let truth = AustinBreakage::normalisable(TRUTH[4], TRUTH[5], TRUTH[6]);
        // Only the shortest product (about 2 % of the feed class broken).
        let settings = OneSizeSettings {
            bii_broken: (0.0, 0.03),
            ..OneSizeSettings::default()
        };
        let a = analyse(&data, SizeConvention::UpperSize, &settings).unwrap();
        for e in &a.bii {
            assert_eq!(e.times_used, vec![0.02], "{}", e.test);
            for p in &e.points {
                let exact = truth.cumulative_at(p.size_ratio, truth.phi);
                assert!(
                    (p.b - exact).abs() < 0.02 * exact,
                    "{} class {}: B {} vs {exact}",
                    e.test,
                    p.class,
                    p.b
                );
            }
        }
        // Secondary breakage biases BII when it is computed from longer grinds.
        let long = OneSizeSettings {
            bii_broken: (0.3, 0.6),
            ..OneSizeSettings::default()
        };
        let b = analyse(&data, SizeConvention::UpperSize, &long).unwrap();
        let err = |a: &grindkin::fit::OneSizeAnalysis| {
            a.bii[0]
                .points
                .iter()
                .map(|p| (p.b / truth.cumulative_at(p.size_ratio, truth.phi) - 1.0).abs())
                .fold(0.0, f64::max)
        };
        assert!(
            err(&b) > 5.0 * err(&a),
            "short {} vs long {}",
            err(&a),
            err(&b)
        );
    }

    #[test]
    fn the_regressions_recover_d5_and_d6() {
        let s = clean_short_study();
        let data = s.generate(1).unwrap();
        let opts = FitOptions {
            method: Method::OneSize,
            one_size: OneSizeSettings {
                bii_broken: (0.0, 0.03),
                ..OneSizeSettings::default()
            },
            ..full_d5()
        };
        let fit = fit_dataset(&data, &opts, None).unwrap();
        assert!(fit.converged(), "{:?}", fit.status);
        // Four rates, four D5 parameters: an exact fit, flagged as having no degrees of
        // freedom (so no standard errors).
        for (name, truth, tol) in [
            ("a", TRUTH[0], 1e-6),
            ("alpha", TRUTH[1], 1e-6),
            ("mu", TRUTH[2], 1e-6),
            ("lambda", TRUTH[3], 1e-6),
            ("phi", TRUTH[4], 0.03),
            ("gamma", TRUTH[5], 0.03),
            ("beta", TRUTH[6], 0.05),
        ] {
            let v = fit.parameter(name).unwrap().value;
            assert!(
                (v - truth).abs() <= tol * truth,
                "{name} = {v}, true {truth}"
            );
        }
        assert!(fit
            .flags
            .iter()
            .any(|f| f.kind == FlagKind::NoDegreesOfFreedom));
        for t in &fit.per_test {
            assert!(
                t.s_first_order.is_some() && t.rmse_pct.unwrap() < 0.5,
                "{t:?}"
            );
        }
    }

    #[test]
    fn curved_first_order_plots_are_flagged_as_fines_cushioning() {
        use grindkin::pbm::effects::{CushionedGrinding, GrindingModel};
        let s = study(TRUTH.to_vec(), SievingNoise::default());
        let (mut data, _) = s.truth_predictions().unwrap();
        let model = AustinModel::default();
        let base = model.batch(&TRUTH, &s.classes, &s.classes).unwrap();
        let cushioned = CushionedGrinding::new(base, &s.classes, 3.0, 0.3).unwrap();
        for t in &mut data.tests {
            t.observed = cushioned.predict(&t.feed, &t.times_min).unwrap();
        }
        let a = analyse(
            &data,
            SizeConvention::UpperSize,
            &OneSizeSettings::default(),
        )
        .unwrap();
        let curved: Vec<_> = a
            .flags
            .iter()
            .filter(|f| f.kind == FlagKind::NotFirstOrder)
            .collect();
        assert!(!curved.is_empty(), "{:?}", a.first_order);
        assert!(curved[0].message.contains("upward") && curved[0].message.contains("cushioning"));
    }
}

/// Replaces every ground product of `data` by a sieve analysis of the `exact` class
/// fractions with the default sieving noise (seed `seed`), for models `SyntheticStudy`
/// cannot generate from.
fn sieve_into(data: &mut FitData, exact: &Predictions, seed: u64) {
    let noise = SievingNoise::default();
    let mut r = grindkin::synth::rng(seed);
    for (k, t) in data.tests.iter_mut().enumerate() {
        for l in 0..t.times_min.len() {
            let m = noise.sieve(exact.fractions(k, l), &mut r);
            let total: f64 = m.iter().sum();
            t.observed[l] = m.iter().map(|x| x / total).collect();
        }
    }
}

/// Writes `study` as a dataset folder `dir/name` and returns its path.
fn write_study(
    dir: &std::path::Path,
    name: &str,
    s: &SyntheticStudy,
    seed: u64,
) -> std::path::PathBuf {
    let path = dir.join(name);
    s.dataset(name, seed)
        .unwrap()
        .write(&path, grindkin::io::atomic::Overwrite::Refuse)
        .unwrap();
    path
}

/// Rewrites `file` in `dir` with `edit` applied to its text.
fn edit(dir: &std::path::Path, file: &str, edit: impl Fn(String) -> String) {
    let p = dir.join(file);
    let text = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, edit(text)).unwrap();
}

mod bad_input {
    use super::*;
    use grindkin::io::dataset::Dataset;

    fn load(dir: &std::path::Path) -> Result<FitData, FitError> {
        let ds = Dataset::load(dir).unwrap();
        FitData::from_dataset(&ds, &ScreenWeights::from_dataset(&ds), None)
    }

    fn fit_err(dir: &std::path::Path, options: &FitOptions) -> String {
        match load(dir) {
            Err(e) => e.to_string(),
            Ok(data) => fit_dataset(&data, options, None)
                .expect_err("the fit should fail")
                .to_string(),
        }
    }

    #[test]
    fn a_test_with_only_its_feed_has_too_few_times() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = write_study(
            tmp.path(),
            "d",
            &study(TRUTH.to_vec(), SievingNoise::default()),
            1,
        );
        // Keep only the feed rows of T2.
        edit(&dir, "sieves.csv", |t| {
            t.lines()
                .filter(|l| !l.starts_with("T2,") || l.starts_with("T2,0,"))
                .map(|l| format!("{l}\n"))
                .collect()
        });
        let e = fit_err(&dir, &FitOptions::default());
        assert!(e.contains("'T2'") && e.contains("too few times"), "{e}");
    }

    #[test]
    fn a_back_calculation_needs_four_times() {
        let tmp = tempfile::tempdir().unwrap();
        let s = SyntheticStudy {
            times_min: vec![0.5, 1.0, 2.0],
            ..study(TRUTH.to_vec(), SievingNoise::default())
        };
        let dir = write_study(tmp.path(), "d", &s, 1);
        let e = fit_err(&dir, &FitOptions::default());
        assert!(
            e.contains("too few times") && e.contains("at least 4"),
            "{e}"
        );
    }

    #[test]
    fn a_first_order_plot_needs_two_usable_times() {
        let tmp = tempfile::tempdir().unwrap();
        // The -2.36+1.70 feed (S = 1.38 1/min) is all but gone after 5 min.
        let s = SyntheticStudy {
            feed_classes: vec![3],
            times_min: vec![5.0, 10.0, 20.0, 30.0],
            ..study(TRUTH.to_vec(), SievingNoise::default())
        };
        let dir = write_study(tmp.path(), "d", &s, 1);
        let one = FitOptions {
            method: Method::OneSize,
            ..FitOptions::default()
        };
        let e = fit_err(&dir, &one);
        assert!(
            e.contains("'T1'") && e.contains("too few times for a first-order plot"),
            "{e}"
        );
        assert!(e.contains("-2.36+1.70"), "{e}");
    }

    #[test]
    fn a_test_without_breakage_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = write_study(
            tmp.path(),
            "d",
            &study(TRUTH.to_vec(), SievingNoise::default()),
            1,
        );
        // T3's ground products are copies of its feed: the mill did not grind.
        edit(&dir, "sieves.csv", |t| {
            let feed: std::collections::HashMap<String, String> = t
                .lines()
                .filter(|l| l.starts_with("T3,0,"))
                .map(|l| {
                    let f: Vec<&str> = l.split(',').collect();
                    (f[2].to_string(), f[3].to_string())
                })
                .collect();
            t.lines()
                .map(|l| {
                    let f: Vec<&str> = l.split(',').collect();
                    if f[0] == "T3" && f[1] != "0" {
                        format!("T3,{},{},{}\n", f[1], f[2], feed[f[2]])
                    } else {
                        format!("{l}\n")
                    }
                })
                .collect()
        });
        let e = fit_err(&dir, &FitOptions::default());
        assert!(e.contains("'T3'") && e.contains("shows no breakage"), "{e}");
    }

    #[test]
    fn all_weights_zero_is_an_error() {
        let tmp = tempfile::tempdir().unwrap();
        let s = study(TRUTH.to_vec(), SievingNoise::default());
        let dir = write_study(tmp.path(), "d", &s, 1);
        let mut pairs: Vec<String> = s
            .classes
            .sieves_mm()
            .iter()
            .map(|x| format!("[{x}, 0.0]"))
            .collect();
        pairs.push("[0.0, 0.0]".into());
        edit(&dir, "dataset.toml", |t| {
            t.replacen(
                "\n[[test]]",
                &format!(
                    "\n[fit]\nscreen_weights = [{}]\n\n[[test]]",
                    pairs.join(", ")
                ),
                1,
            )
        });
        let e = load(&dir).unwrap_err().to_string();
        assert!(e.contains("all screen weights are zero"), "{e}");
    }

    #[test]
    fn the_one_size_method_needs_mono_sized_feeds() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = write_study(
            tmp.path(),
            "d",
            &study(TRUTH.to_vec(), SievingNoise::default()),
            1,
        );
        edit(&dir, "dataset.toml", |t| {
            t.lines()
                .filter(|l| !l.starts_with("feed_"))
                .map(|l| format!("{l}\n"))
                .collect()
        });
        let one = FitOptions {
            method: Method::OneSize,
            ..FitOptions::default()
        };
        let e = fit_err(&dir, &one);
        assert!(
            e.contains("one-size-fraction method needs tests of mono-sized feeds")
                && e.contains("--method backcalc"),
            "{e}"
        );
        // The back-calculation does not need them.
        let data = load(&dir).unwrap();
        assert!(fit_dataset(&data, &full_d5(), None).unwrap().converged());
    }

    #[test]
    fn bad_options_name_the_problem() {
        let data = study(TRUTH.to_vec(), SievingNoise::default())
            .generate(3)
            .unwrap();
        let e = fit_dataset(
            &data,
            &FitOptions {
                fixed: vec![("mu".into(), 2.0)],
                selection: SelectionChoice::PowerLaw,
                ..FitOptions::default()
            },
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("cannot fix 'mu'") && e.contains("power law"),
            "{e}"
        );
        let e = fit_dataset(
            &data,
            &FitOptions {
                fixed: vec![("phi".into(), 1.5)],
                ..FitOptions::default()
            },
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("phi = 1.5") && e.contains("outside"), "{e}");
    }
}

mod extension {
    //! A model someone adds later, here fines cushioning (`S_i(t) = S_i / (1 + c F(t))`,
    //! docs/theory.md §6), solved with the general integrator: it only implements
    //! `ForwardModel`, and the fitter, objective and uncertainty code take it as it is.
    use super::*;
    use grindkin::error::SolveError;
    use grindkin::fit::lsq::Fitter;
    use grindkin::fit::uncertainty::analyse;
    use grindkin::pbm::effects::{CushionedGrinding, GrindingModel};
    use grindkin::synth::SievingNoise;

    struct Cushioned {
        base: AustinModel,
        fines_mm: f64,
    }

    impl ForwardModel for Cushioned {
        type Workspace = ();
        fn describe(&self) -> String {
            format!("{} with fines cushioning", self.base.describe())
        }
        fn parameters(&self, data: &FitData) -> Vec<Parameter> {
            let mut p = self.base.parameters(data);
            p.push(Parameter::new(
                "c",
                "-",
                "cushioning strength of the fines",
                Transform::Logistic { lo: 0.0, hi: 20.0 },
                0.5,
                (0.1, 5.0),
            ));
            p
        }
        fn workspace(&self, _: &FitData) {}
        fn predict(
            &self,
            values: &[f64],
            data: &FitData,
            _: &mut (),
            out: &mut Predictions,
        ) -> Result<(), SolveError> {
            let (austin, c) = values.split_at(values.len() - 1);
            for (k, t) in data.tests.iter().enumerate() {
                let classes = data.classes(k);
                let base = self.base.batch(austin, classes, &data.reference)?;
                let model = CushionedGrinding::new(base, classes, c[0], self.fines_mm)?;
                for (l, w) in model.predict(&t.feed, &t.times_min)?.iter().enumerate() {
                    out.fractions_mut(k, l).copy_from_slice(w);
                }
            }
            Ok(())
        }
    }

    #[test]
    fn a_state_dependent_model_plugs_into_the_same_fitter() {
        let base = AustinModel {
            selection: SelectionForm::PowerLaw,
            ..AustinModel::default()
        };
        let model = Cushioned {
            base,
            fines_mm: 0.3,
        };
        // a, alpha, phi, gamma, beta, delta, c
        let truth = [0.9, 1.0, 0.6, 0.9, 4.0, 0.0, 2.0];
        let classes = SizeClasses::new(sqrt2_series(2.36, 0.15)).unwrap();
        let s = SyntheticStudy {
            classes: classes.clone(),
            feed_classes: vec![0, 1],
            times_min: vec![0.5, 1.0, 2.0, 4.0, 8.0, 15.0],
            purity: 0.97,
            model: base,
            truth: truth[..6].to_vec(),
            noise: SievingNoise::none(500.0),
        };
        let (mut data, _) = s.truth_predictions().unwrap();
        let mut exact = Predictions::for_data(&data);
        model.predict(&truth, &data, &mut (), &mut exact).unwrap();
        sieve_into(&mut data, &exact, 11);
        let problem = BatchProblem::new(&model, &data, Objective::default()).unwrap();
        let layout = ParameterLayout::new(model.parameters(&data)).unwrap();
        let fitter = Fitter {
            spread_starts: 2,
            ..Fitter::default()
        };
        let out = fitter.fit(&problem, &layout, &[], None);
        let best = out.best();
        assert!(best.status.converged(), "{:?}", best.status);
        let u = analyse(&problem, &layout, best, CovarianceKind::Auto).unwrap();
        let c = layout.index_of("c").unwrap();
        let (lo, hi) = u.ci95[c].unwrap();
        assert!(
            lo <= 2.0 && 2.0 <= hi,
            "c = {} in [{lo}, {hi}]",
            best.values[c]
        );
        assert!(lo > 0.5, "cushioning is detected: [{lo}, {hi}]");
        // The first-order model fits the same data clearly worse.
        let plain = BatchProblem::new(&base, &data, Objective::default()).unwrap();
        let plain_layout = ParameterLayout::new(base.parameters(&data)).unwrap();
        let plain_fit = fitter.fit(&plain, &plain_layout, &[], None);
        assert!(
            plain_fit.best().ssr > 1.5 * best.ssr,
            "{} vs {}",
            plain_fit.best().ssr,
            best.ssr
        );
    }
}

mod global_search {
    //! The global search phase on a multi-modal objective where multi-start LM alone
    //! fails: the diagnosis's strength-distribution extension (docs/theory.md §6), an ore
    //! most of which (88 %) is weak and breaks 130 times faster than a hard residue. The
    //! objective has a false valley towards one population (`f -> 1` or `rho -> 1`, where
    //! the other parameter has no effect) and a slow valley of compromises (`rho` of 4-14
    //! with `f` traded against it); each of the seven default starts (the defaults and six
    //! Halton points of the start ranges, `rho` 2-15) ends in one of them, more than 500
    //! times above the optimum. The known optimum is LM's end point from the
    //! truth. Both argmin solvers of the global phase reach it, reproducibly, at the
    //! noise level (the RMSE of the noise-free truth against the same data) and with every
    //! true parameter inside its 95 % interval. Run with `--nocapture` for the numbers.
    use super::*;
    use grindkin::error::SolveError;
    use grindkin::fit::uncertainty::analyse;

    /// `w = f w(rho m_s S, t) + (1 - f) w(m_s S, t)`, `m_s = 1 / (f rho + 1 - f)`: a weak
    /// share `f` whose rates are `rho` times those of the strong rest, progeny inheriting
    /// their parent's strength, the initial mean rate the base model's.
    #[derive(Clone, Copy)]
    struct TwoPopulations(AustinModel);

    impl ForwardModel for TwoPopulations {
        type Workspace = (
            <AustinModel as ForwardModel>::Workspace,
            Predictions,
            Vec<f64>,
        );
        fn describe(&self) -> String {
            format!(
                "{} with a two-population strength distribution",
                self.0.describe()
            )
        }
        fn parameters(&self, data: &FitData) -> Vec<Parameter> {
            let mut p = self.0.parameters(data);
            p.push(Parameter::new(
                "f",
                "-",
                "mass share of weak particles in every class",
                Transform::Logistic { lo: 0.0, hi: 1.0 },
                0.4,
                (0.15, 0.7),
            ));
            p.push(Parameter::new(
                "rho",
                "-",
                "rate of the weak particles over that of the strong ones",
                Transform::LogLogistic { lo: 1.0, hi: 200.0 },
                4.0,
                (2.0, 15.0),
            ));
            p
        }
        fn workspace(&self, data: &FitData) -> Self::Workspace {
            (
                self.0.workspace(data),
                Predictions::for_data(data),
                Vec::new(),
            )
        }
        fn predict(
            &self,
            values: &[f64],
            data: &FitData,
            (austin, weak, base): &mut Self::Workspace,
            out: &mut Predictions,
        ) -> Result<(), SolveError> {
            let (own, extra) = values.split_at(values.len() - 2);
            let (f, rho) = (extra[0], extra[1]);
            let strong = 1.0 / (f * rho + 1.0 - f);
            base.clear();
            base.extend_from_slice(own);
            // D5's `a` scales every rate of a population.
            base[0] = own[0] * strong * rho;
            self.0.predict(base, data, austin, weak)?;
            base[0] = own[0] * strong;
            self.0.predict(base, data, austin, out)?;
            for (k, t) in data.tests.iter().enumerate() {
                for l in 0..t.n_times() {
                    for (o, w) in out.fractions_mut(k, l).iter_mut().zip(weak.fractions(k, l)) {
                        *o = f * w + (1.0 - f) * *o;
                    }
                }
            }
            Ok(())
        }
    }

    /// a, alpha, phi, gamma, beta, delta, f, rho.
    const TWO_POPULATIONS: [f64; 8] = [0.8, 1.1, 0.75, 1.1, 3.6, 0.0, 0.88, 130.0];

    /// The programme (4 mono-sized feeds x 9 times x 14 classes) ground by the
    /// two-population ore, sieved with the default 2.5 % noise (seed 7), and its
    /// noise-free predictions.
    fn data(model: &TwoPopulations) -> (FitData, Predictions) {
        let shell = study(TWO_POPULATIONS[..6].to_vec(), SievingNoise::none(500.0));
        let shell = SyntheticStudy {
            model: model.0,
            ..shell
        };
        let (mut data, _) = shell.truth_predictions().unwrap();
        let mut exact = Predictions::for_data(&data);
        let mut ws = model.workspace(&data);
        model
            .predict(&TWO_POPULATIONS, &data, &mut ws, &mut exact)
            .unwrap();
        sieve_into(&mut data, &exact, 7);
        (data, exact)
    }

    /// RMSE of cumulative passing (%) of `values` against the data.
    fn rmse_at(model: &TwoPopulations, data: &FitData, values: &[f64]) -> f64 {
        let mut predicted = Predictions::for_data(data);
        let mut ws = model.workspace(data);
        model
            .predict(values, data, &mut ws, &mut predicted)
            .unwrap();
        passing_rmse_pct(data, &predicted).0
    }

    #[test]
    fn the_global_phase_finds_the_optimum_multi_start_lm_misses() {
        let model = TwoPopulations(AustinModel {
            selection: SelectionForm::PowerLaw,
            ..AustinModel::default()
        });
        let (data, exact) = data(&model);
        let problem = BatchProblem::new(&model, &data, Objective::default()).unwrap();
        let layout = ParameterLayout::new(model.parameters(&data)).unwrap();
        let fitter = Fitter::default();
        let optimum = fitter.local(&problem, &layout, 0, &TWO_POPULATIONS);
        assert!(optimum.status.converged(), "{:?}", optimum.status);
        let (f, rho) = (
            layout.index_of("f").unwrap(),
            layout.index_of("rho").unwrap(),
        );

        // The noise level: the noise-free truth against the same noisy data.
        let noise_rmse = passing_rmse_pct(&data, &exact).0;
        let names: Vec<&str> = layout
            .parameters()
            .iter()
            .map(|p| p.name.as_str())
            .collect();
        println!(
            "two-population ore, {} residuals; the truth: RMSE {noise_rmse:.3} % (the noise \
             level); the optimum (LM from the truth): SSR {:.4}, RMSE {:.3} %",
            problem.n_residuals(),
            optimum.ssr,
            rmse_at(&model, &data, &optimum.values)
        );

        // Multi-start LM alone: every start ends in a valley far above the optimum.
        let lm = fitter.fit(&problem, &layout, &[], None);
        assert_eq!(lm.local.len(), 7);
        for (k, l) in lm.local.iter().enumerate() {
            println!(
                "  LM start {k}: SSR {:.3} ({:.0} x the optimum), RMSE {:.3} %, f {:.3}, rho \
                 {:.2}, {:?}",
                l.ssr,
                l.ssr / optimum.ssr,
                rmse_at(&model, &data, &l.values),
                l.values[f],
                l.values[rho],
                l.status
            );
        }
        assert!(
            lm.local.iter().all(|l| l.ssr > 500.0 * optimum.ssr),
            "optimum {}: {:?}",
            optimum.ssr,
            lm.local
                .iter()
                .map(|l| (l.ssr, l.values[f], l.values[rho]))
                .collect::<Vec<_>>()
        );
        assert!(rmse_at(&model, &data, &lm.best().values) > 5.0 * noise_rmse);

        for global in [GlobalSearch::nelder_mead(), GlobalSearch::particle_swarm()] {
            let out = global.fit(&fitter, &problem, &layout, &[], None);
            let best = out.best();
            let report = out.global.expect("the global phase ran");
            let rmse = rmse_at(&model, &data, &best.values);
            println!(
                "  {:?} + LM: SSR {:.4}, RMSE {rmse:.3} % ({:.3} x the noise level); global \
                 phase {} iterations, {} evaluations, best SSR {:.3} before polishing",
                global.method,
                best.ssr,
                rmse / noise_rmse,
                report.iterations,
                report.evaluations,
                report.best_ssr
            );
            assert!(
                (best.ssr - optimum.ssr).abs() <= 1e-6 * optimum.ssr,
                "{:?}: {} vs the optimum {}",
                global.method,
                best.ssr,
                optimum.ssr
            );
            for (k, (x, y)) in best.values.iter().zip(&optimum.values).enumerate() {
                assert!(
                    (x - y).abs() <= 1e-3 * y.abs().max(1e-3),
                    "parameter {k}: {x} vs {y}"
                );
            }
            // At the noise level: as close to the data as the truth, and not much closer
            // (8 parameters against ~500 residuals cannot absorb much noise).
            assert!(
                (0.85..=1.03).contains(&(rmse / noise_rmse)),
                "RMSE {rmse} vs the noise level {noise_rmse}"
            );
            // The true parameters lie within their 95 % intervals.
            let u = analyse(&problem, &layout, best, CovarianceKind::Auto).unwrap();
            for (k, name) in names.iter().enumerate() {
                let truth = TWO_POPULATIONS[k];
                let ci = u.ci95[k];
                println!(
                    "    {name}: {:.4} (truth {truth}), 95 % interval {}",
                    best.values[k],
                    ci.map_or("none (fixed or at its bound)".into(), |(lo, hi)| format!(
                        "{lo:.4}-{hi:.4}"
                    ))
                );
                if layout.free().contains(&k) && truth > 0.0 {
                    let (lo, hi) = ci.unwrap_or_else(|| panic!("no interval for {name}"));
                    assert!(
                        lo <= truth && truth <= hi,
                        "{name}: {truth} outside {lo}-{hi}"
                    );
                }
            }
            // Run through argmin's Executor, and reproducible.
            assert_eq!(report.method, global.method);
            assert!(report.iterations > 0 && report.evaluations > 0 && report.polished > 0);
            assert_eq!(out, global.fit(&fitter, &problem, &layout, &[], None));
        }
    }

    #[test]
    fn fit_options_switch_the_global_phase_on_and_leave_the_default_alone() {
        let data = study(TRUTH.to_vec(), SievingNoise::default())
            .generate(3)
            .unwrap();
        let options = FitOptions {
            selection: SelectionChoice::PowerLaw,
            ..FitOptions::default()
        };
        let plain = fit_dataset(&data, &options, None).unwrap();
        let global = fit_dataset(
            &data,
            &FitOptions {
                global: GlobalSearch::recommended(),
                ..options.clone()
            },
            None,
        )
        .unwrap();
        assert!(plain.notes.iter().all(|n| !n.contains("global search")));
        assert!(global
            .notes
            .iter()
            .any(|n| n.contains("global search (Nelder-Mead")));
        assert_eq!(global.starts.total, plain.starts.total + 3);
        assert!(
            global.ssr <= plain.ssr * (1.0 + 1e-9),
            "{} vs {}",
            global.ssr,
            plain.ssr
        );
    }
}

mod cli {
    use super::*;
    use crate::support::{grindkin, json_of};
    use predicates::str::contains;
    use std::path::{Path, PathBuf};

    /// The study of the true parameters with 2.5 % sieving noise (seed 4), written into
    /// `dir/syn`.
    fn noisy_truth_study(dir: &Path) -> PathBuf {
        write_study(
            dir,
            "syn",
            &study(TRUTH.to_vec(), SievingNoise::default()),
            4,
        )
    }

    #[test]
    fn json_has_the_documented_shape() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = noisy_truth_study(tmp.path());
        let v = json_of(&[
            "fit",
            dir.to_str().unwrap(),
            "--json",
            "--selection",
            "full",
        ]);
        for key in ["a", "alpha", "mu", "lambda"] {
            assert!(
                v["selection"][key].is_f64(),
                "selection.{key}: {}",
                v["selection"]
            );
        }
        for key in ["phi", "gamma", "beta", "delta"] {
            assert!(v["breakage"][key].is_f64(), "breakage.{key}");
        }
        assert!(v["objective"].is_f64());
        assert!(v["rmse_pct"].as_f64().unwrap() < 1.0);
        assert_eq!(v["converged"], true);
        assert_eq!(v["method"], "backcalc");
        assert_eq!(v["size_convention"], "upper_size");
        for key in ["a", "alpha", "mu", "lambda", "phi", "gamma", "beta"] {
            assert!(v["stderr"][key].as_f64().unwrap() > 0.0, "stderr.{key}");
            let ci = v["ci95"][key].as_array().unwrap();
            assert!(ci[0].as_f64() < ci[1].as_f64());
        }
        assert!(v["stderr"]["delta"].is_null(), "delta is fixed");
        assert_eq!(v["fixed"], serde_json::json!(["delta"]));
        let per_test = v["per_test"].as_array().unwrap();
        assert_eq!(per_test.len(), 4);
        for t in per_test {
            assert!(t["id"].is_string());
            assert!(t["s_first_order"].as_f64().unwrap() > 0.0);
            assert!(t["rmse_pct"].as_f64().unwrap() > 0.0);
        }
        let names = v["correlation"]["names"].as_array().unwrap();
        assert_eq!(names.len(), 7);
        assert_eq!(v["correlation"]["matrix"][0][0], 1.0);
        // The truth lies inside the intervals of this well-designed study.
        for (key, truth) in [("a", 0.8), ("phi", 0.6), ("beta", 4.5)] {
            let ci = v["ci95"][key].as_array().unwrap();
            let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
            assert!(lo < truth && truth < hi, "{key}: [{lo}, {hi}]");
        }
    }

    #[test]
    fn one_size_method_and_power_law_options() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = noisy_truth_study(tmp.path());
        let v = json_of(&[
            "fit",
            dir.to_str().unwrap(),
            "--method",
            "one-size",
            "--json",
        ]);
        assert_eq!(v["method"], "one-size");
        assert_eq!(v["first_order"].as_array().unwrap().len(), 4);
        assert!(v["per_test"][0]["bii_phi_gamma_beta"].is_array());
        let v = json_of(&[
            "fit",
            dir.to_str().unwrap(),
            "--selection",
            "power-law",
            "--size-convention",
            "geometric",
            "--objective",
            "passing",
            "--fix",
            "beta=4.5",
            "--json",
        ]);
        assert!(v["selection"]["mu"].is_null() && v["selection"]["lambda"].is_null());
        assert_eq!(v["size_convention"], "geometric_mean");
        assert_eq!(v["objective_kind"], "absolute_passing");
        assert_eq!(v["breakage"]["beta"], 4.5);
    }

    #[test]
    fn out_writes_a_model_predict_can_use_and_is_never_clobbered() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = noisy_truth_study(tmp.path());
        let out = tmp.path().join("params.toml");
        grindkin()
            .args(["fit", dir.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .assert()
            .success()
            .stdout(contains("model written to"));
        let p = grindkin::io::params::read_params(&out).unwrap();
        let meta = p.fit_metadata.expect("[fit] table");
        assert_eq!(meta["method"].as_str(), Some("backcalc"));
        assert!(meta["stderr"]["a"].as_float().unwrap() > 0.0);
        assert_eq!(p.model.classes.n_classes(), 14);
        grindkin()
            .args([
                "predict",
                out.to_str().unwrap(),
                "--feed",
                "-2.36+1.70",
                "--times",
                "1,5",
            ])
            .assert()
            .success();
        std::fs::write(&out, "mine").unwrap();
        grindkin()
            .args(["fit", dir.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .assert()
            .code(2)
            .stderr(contains("refusing to overwrite"));
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "mine");
    }

    #[test]
    fn report_folder_holds_the_plots_and_a_summary_linking_them() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = noisy_truth_study(tmp.path());
        let report = tmp.path().join("report");
        grindkin()
            .args([
                "fit",
                dir.to_str().unwrap(),
                "--report",
                report.to_str().unwrap(),
            ])
            .assert()
            .success();
        let summary = std::fs::read_to_string(report.join("summary.md")).unwrap();
        let mut stems = vec!["selection".to_string(), "breakage".to_string()];
        for t in ["T1", "T2", "T3", "T4"] {
            stems.push(format!("first_order_{t}"));
            stems.push(format!("passing_{t}"));
            stems.push(format!("residuals_{t}"));
        }
        for stem in &stems {
            for ext in ["png", "svg"] {
                let f = format!("{stem}.{ext}");
                assert!(report.join(&f).is_file(), "{f} missing");
                assert!(
                    summary.contains(&format!("({f})")),
                    "summary does not link {f}"
                );
            }
        }
        assert!(report.join("residuals.csv").is_file() && report.join("fit.json").is_file());
        // A folder the user made is not written into.
        let mine = tmp.path().join("mine");
        std::fs::create_dir(&mine).unwrap();
        std::fs::write(mine.join("notes.txt"), "x").unwrap();
        grindkin()
            .args([
                "fit",
                dir.to_str().unwrap(),
                "--report",
                mine.to_str().unwrap(),
            ])
            .assert()
            .code(2)
            .stderr(contains("not made by grindkin"));
    }

    #[test]
    fn weights_from_the_command_line_and_their_errors() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = noisy_truth_study(tmp.path());
        let d = dir.to_str().unwrap();
        let all = json_of(&["fit", d, "--json"]);
        let dropped = json_of(&["fit", d, "--json", "--weight", "pan=0,0.075=0,0.106=0"]);
        assert!(dropped["n_residuals"].as_u64() < all["n_residuals"].as_u64());
        grindkin()
            .args(["fit", d, "--weight", "0.5=1"])
            .assert()
            .code(2)
            .stderr(contains("no test has that sieve"));
        grindkin()
            .args(["fit", d, "--weight", "0.5"])
            .assert()
            .code(2)
            .stderr(contains("expected NAME=VALUE"));
        let every: Vec<String> = sqrt2_series(4.75, 0.075)
            .iter()
            .map(|s| format!("{s}=0"))
            .chain(["pan=0".to_string()])
            .collect();
        grindkin()
            .args(["fit", d, "--weight", &every.join(",")])
            .assert()
            .code(2)
            .stderr(contains("all screen weights are zero"));
        grindkin()
            .args(["fit", d, "--fix", "nope=1"])
            .assert()
            .code(2)
            .stderr(contains("cannot fix 'nope'"));
        grindkin()
            .args(["fit", "ore-data/no-such-set"])
            .assert()
            .code(2)
            .stderr(contains("no-such-set"));
    }

    #[test]
    fn global_search_is_chosen_on_the_command_line() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = noisy_truth_study(tmp.path());
        let d = dir.to_str().unwrap();
        let plain = json_of(&["fit", d, "--json"]);
        let mentions_global = |v: &serde_json::Value| {
            v["notes"]
                .as_array()
                .unwrap()
                .iter()
                .any(|n| n.as_str().unwrap().contains("global search"))
        };
        assert!(!mentions_global(&plain));
        for (flag, solver) in [("pso", "particle swarm"), ("nelder-mead", "Nelder-Mead")] {
            let v = json_of(&["fit", d, "--json", "--global", flag]);
            assert!(mentions_global(&v), "{flag}: {}", v["notes"]);
            assert!(v["notes"].to_string().contains(solver));
            assert!(v["objective"].as_f64() <= plain["objective"].as_f64());
            assert!(v["starts"]["total"].as_u64() > plain["starts"]["total"].as_u64());
        }
        grindkin()
            .args(["fit", d, "--global", "simulated-annealing"])
            .assert()
            .code(2)
            .stderr(contains("nelder-mead"));
    }

    #[test]
    fn a_bend_without_a_visible_maximum_is_tested_not_assumed() {
        grindkin()
            .args(["fit", "ore-data/gold-blends"])
            .assert()
            .code(2)
            .stderr(contains("choose one with --ore"));
        // Osiri's D5 maximum (about 3.3 mm) lies above its coarsest feed, but the bend
        // below it is in the data: the F-test keeps the full D5, and the flag says that mu
        // and lambda are extrapolated.
        let v = json_of(&["fit", "ore-data/gold-blends", "--ore", "S", "--json"]);
        assert_eq!(v["selection"]["form"], "full");
        let notes = v["notes"].to_string();
        assert!(
            notes.contains("both D5 forms") && notes.contains("is kept"),
            "{notes}"
        );
        assert!(v["flags"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f["kind"] == "no_rate_maximum"));
        let mu = v["ci95"]["mu"].as_array().unwrap();
        assert!(
            mu[0].as_f64().unwrap() < 4.0 && 4.0 < mu[1].as_f64().unwrap(),
            "{mu:?}"
        );
        assert!(v["notes"].to_string().contains("blend test(s) left out"));
    }

    #[test]
    fn malachite_back_calculation_finds_the_thesis_maximum_and_flags_the_steep_drop() {
        let v = json_of(&["fit", "ore-data/malachite", "--json"]);
        assert_eq!(v["converged"], true);
        assert_eq!(v["selection"]["form"], "full");
        // The thesis's "optimum feed size" is 2 mm: the fitted D5 peaks there.
        let mu = v["selection"]["mu"].as_f64().unwrap();
        assert!((1.7..2.36).contains(&mu), "mu {mu}");
        // Following the drop 0.534 -> 0.055 1/min takes a size exponent far outside the
        // range of ores, and the report says so.
        let alpha = v["selection"]["alpha"].as_f64().unwrap();
        assert!(alpha > 5.0, "alpha {alpha}");
        let flags = v["flags"].as_array().unwrap();
        assert!(flags
            .iter()
            .any(|f| f["kind"] == "atypical" && f["parameters"][0] == "alpha"));
        assert!(v["rmse_pct"].as_f64().unwrap() < 6.0);
        let s: Vec<f64> = v["per_test"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["s_first_order"].as_f64().unwrap())
            .collect();
        for (est, thesis) in s.iter().zip([1.345, 2.441, 2.892, 0.534, 0.055]) {
            assert!(
                (est / thesis - 1.0).abs() < 0.05,
                "first-order {est} vs {thesis}"
            );
        }
    }
}

mod data_selection {
    use super::*;
    use grindkin::io::dataset::Dataset;

    #[test]
    fn blend_models_can_select_blend_tests_with_their_compositions() {
        let ds = Dataset::load(std::path::Path::new("ore-data/gold-blends")).unwrap();
        let w = ScreenWeights::from_dataset(&ds);
        let blends = FitData::from_dataset_where(&ds, &w, &|t| t.is_blend()).unwrap();
        assert_eq!(blends.tests.len(), 4);
        for t in &blends.tests {
            let sum: f64 = t.composition.values().sum();
            assert!(
                t.composition.len() >= 2 && (sum - 1.0).abs() < 1e-9,
                "{:?}",
                t.composition
            );
        }
        let s = FitData::from_dataset(&ds, &w, Some("S")).unwrap();
        assert!(s.tests.iter().all(|t| t.composition.get("S") == Some(&1.0)));
        assert!(s.notes.iter().any(|n| n.contains("blend")));
        let e = FitData::from_dataset(&ds, &w, Some("X"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("no pure test of ore 'X'"), "{e}");
    }
}

/// The free-form selection function (D23, `--selection free`, issue 13): rates that do
/// not follow D5 recovered within their intervals, the fit at the noise level, D5 beside
/// it; and the bundled malachite tests (rates as published, with a drop steeper than D5).
mod free_form {
    use super::*;
    use grindkin::synth::rng;
    use rand::RngExt;

    fn free() -> FitOptions {
        FitOptions {
            selection: SelectionChoice::Free,
            ..FitOptions::default()
        }
    }

    /// True rates per class of the 14-class series that D5 cannot follow: a power law
    /// with, at random, a drop by 3-10 times below a random class (a change of breakage
    /// mechanism), or a bump of 2-4 times around a random size.
    fn kinked_rates(r: &mut grindkin::synth::Rng, classes: &SizeClasses) -> (Vec<f64>, String) {
        let a = r.random_range(0.4..1.5);
        let alpha = r.random_range(0.7..1.3);
        let n = classes.n_classes() - 1;
        let mut rates: Vec<f64> = (0..n)
            .map(|k| a * classes.upper_size_mm(k).powf(alpha))
            .collect();
        let what = if r.random_range(0.0..1.0) < 0.5 {
            let at = r.random_range(3..7usize);
            let drop = r.random_range(3.0..10.0);
            rates.iter_mut().skip(at).for_each(|s| *s /= drop);
            format!("drop x{drop:.1} below class {at}")
        } else {
            let centre = r.random_range(0.3f64..2.0).ln();
            let height = r.random_range(2.0..4.0);
            for (k, s) in rates.iter_mut().enumerate() {
                let u = classes.upper_size_mm(k).ln() - centre;
                *s *= 1.0 + (height - 1.0) * (-(u * u) / (2.0 * 0.35f64.powi(2))).exp();
            }
            format!("bump x{height:.1} at {:.2} mm", centre.exp())
        };
        (rates, what)
    }

    #[test]
    fn rates_that_do_not_follow_d5_are_recovered_within_their_intervals() {
        let classes = SizeClasses::new(sqrt2_series(4.75, 0.075)).unwrap();
        let mut r = rng(4077);
        let cases = 16;
        let (mut covered, mut total) = (0usize, 0usize);
        let mut ratios = Vec::new();
        let mut d5_ratios = Vec::new();
        for case in 0..cases {
            let (rates, what) = kinked_rates(&mut r, &classes);
            let breakage = [
                r.random_range(0.4..0.8),
                r.random_range(0.6..1.3),
                r.random_range(3.0..6.0),
                0.0,
            ];
            let mut truth = rates.clone();
            truth.extend(breakage);
            let s = SyntheticStudy {
                model: AustinModel {
                    selection: SelectionForm::Free {
                        classes: rates.len(),
                    },
                    ..AustinModel::default()
                },
                ..study(
                    truth,
                    SievingNoise {
                        relative_sd: r.random_range(0.02..0.03),
                        ..SievingNoise::default()
                    },
                )
            };
            let data = s.generate(5000 + case).unwrap();
            let fit = fit_dataset(&data, &free(), None).unwrap();
            assert!(fit.converged(), "case {case}: {:?}", fit.status);
            let chosen = fit.free.as_ref().unwrap();
            // Classes that ever hold material: the coarsest feed class down.
            let mut missed = Vec::new();
            for (k, rate) in rates.iter().enumerate().skip(1) {
                let p = fit.parameter(&format!("S{}", k + 1)).unwrap();
                let (lo, hi) = p.ci95.unwrap();
                total += 1;
                if (lo..=hi).contains(rate) {
                    covered += 1;
                } else {
                    missed.push(format!("S{} {:.4} not in [{lo:.4}, {hi:.4}]", k + 1, rate));
                }
            }
            let (_, exact) = s.truth_predictions().unwrap();
            let (noise_level, _) = passing_rmse_pct(&data, &exact);
            ratios.push(fit.rmse_pct / noise_level);
            d5_ratios.push(chosen.d5.rmse_pct / noise_level);
            println!(
                "case {case} ({what}): RMSE {:.3} % (D5 {:.3} %), noise level {noise_level:.3} %, \
                 weight {:.0e}; {}",
                fit.rmse_pct,
                chosen.d5.rmse_pct,
                chosen.chosen_weight,
                missed.join("; ")
            );
        }
        let coverage = covered as f64 / total as f64;
        let worst = ratios.iter().copied().fold(0.0, f64::max);
        let mean = ratios.iter().sum::<f64>() / cases as f64;
        let d5_mean = d5_ratios.iter().sum::<f64>() / cases as f64;
        println!(
            "coverage {covered}/{total} = {:.1} %; RMSE / noise level: mean {mean:.3}, worst \
             {worst:.3} (D5 beside it: mean {d5_mean:.2})",
            100.0 * coverage
        );
        assert!(coverage >= 0.90, "coverage {coverage}");
        assert!(
            worst < 1.15,
            "a free-form fit stalled above the noise: {worst}"
        );
        assert!(
            d5_mean > 1.5,
            "the kinks were too mild to test anything: {d5_mean}"
        );
    }

    /// The README's first job with `--selection free`: the malachite tests were made from
    /// the thesis's published rates, which drop 5 and 10 times between neighbouring feed
    /// classes, steeper than any D5 curve. D5 misfits them (alpha runs to 12, S at 0.1 mm
    /// to 1e-16 /min); the free form must fit them at the noise level and hold the
    /// published rates within its intervals.
    #[test]
    fn the_malachite_tests_are_fitted_at_the_noise_level() {
        use grindkin::io::dataset::Dataset;
        use grindkin::pbm::BatchGrinding;
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("ore-data/malachite");
        let ds = Dataset::load(&dir).unwrap();
        let data = FitData::from_dataset(&ds, &ScreenWeights::from_dataset(&ds), None).unwrap();
        let fit = fit_dataset(&data, &free(), None).unwrap();
        assert!(fit.converged(), "{:?}", fit.status);
        let d5 = &fit.free.as_ref().unwrap().d5;
        // The noise level: the generating model, from the measured feeds, against the data.
        let (classes, rates, b) = grindkin::synth::recipes::malachite_truth();
        assert_eq!(classes.sieves_mm(), data.reference.sieves_mm());
        let truth = BatchGrinding::new(rates.clone(), b).unwrap();
        let mut exact = Predictions::for_data(&data);
        for (k, t) in data.tests.iter().enumerate() {
            for (l, w) in truth
                .solve(&t.feed, &t.times_min)
                .unwrap()
                .iter()
                .enumerate()
            {
                exact.fractions_mut(k, l).copy_from_slice(w);
            }
        }
        let (noise_level, _) = passing_rmse_pct(&data, &exact);
        let inside: Vec<bool> = (0..rates.len() - 1)
            .map(|k| {
                let (lo, hi) = fit.parameter(&format!("S{}", k + 1)).unwrap().ci95.unwrap();
                (lo..=hi).contains(&rates[k])
            })
            .collect();
        let n_inside = inside.iter().filter(|&&i| i).count();
        println!(
            "malachite: free-form RMSE {:.3} %, D5 {:.3} %, noise level {noise_level:.3} %; \
             published rates inside the 95 % intervals: {n_inside}/{} ({inside:?})",
            fit.rmse_pct,
            d5.rmse_pct,
            inside.len()
        );
        // One D6 for every parent leaves the thesis's per-parent breakage (gamma 0.85-0.98,
        // beta 5.1-5.5): 0.82 % even with the published rates and averages fixed.
        assert!(
            fit.rmse_pct <= 3.0 * noise_level,
            "free form {} vs noise {noise_level}",
            fit.rmse_pct
        );
        assert!(d5.rmse_pct > 3.0 * fit.rmse_pct, "D5 {}", d5.rmse_pct);
        assert!(n_inside >= 11, "{inside:?}");
        // With its own D6 per feed class (the generator's per-parent table) the fit
        // reaches the noise, and the intervals hold the published per-class values.
        let per_feed = fit_dataset(
            &data,
            &FitOptions {
                per_feed_breakage: true,
                ..free()
            },
            None,
        )
        .unwrap();
        assert!(per_feed.converged(), "{:?}", per_feed.status);
        let published = [
            (5.3, 0.85, 0.81),
            (5.18, 0.86, 0.82),
            (5.11, 0.96, 0.82),
            (5.49, 0.98, 0.83),
            (5.13, 0.90, 0.82),
        ];
        let mut held = 0;
        for (k, (beta, gamma, phi)) in published.iter().enumerate() {
            for (name, truth) in [("phi", phi), ("gamma", gamma), ("beta", beta)] {
                let p = per_feed.parameter(&format!("{name}_{}", k + 1)).unwrap();
                let (lo, hi) = p.ci95.unwrap();
                held += usize::from((lo..=hi).contains(truth));
            }
        }
        println!(
            "malachite with a D6 per feed class: RMSE {:.3} % ({:.2} x the noise level), \
             {held}/15 published D6 values inside their intervals",
            per_feed.rmse_pct,
            per_feed.rmse_pct / noise_level
        );
        assert!(
            per_feed.rmse_pct <= 1.5 * noise_level,
            "{} vs {noise_level}",
            per_feed.rmse_pct
        );
        assert!(held >= 13, "{held}/15");
        // Breakage as published (thesis averages 0.82 / 0.90 / 5.13, per class 0.81-0.83,
        // 0.85-0.98, 5.1-5.5).
        for (name, lo, hi) in [
            ("phi", 0.78, 0.85),
            ("gamma", 0.84, 0.98),
            ("beta", 4.6, 5.6),
        ] {
            let v = fit.parameter(name).unwrap().value;
            assert!((lo..=hi).contains(&v), "{name} = {v}");
        }
    }
}
