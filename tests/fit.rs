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
//! - `cli`: `grindkin fit` with `--json`, `--out`, `--report`, weights and errors.
//!
//! One test binary (one link step) with inline modules.

use grindkin::fit::synthetic::SyntheticStudy;
use grindkin::fit::*;
use grindkin::sizes::{sqrt2_series, SizeClasses};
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
        use grindkin::pbm::effects::{FinesCushioning, GrindingModel};
        let s = study(TRUTH.to_vec(), SievingNoise::default());
        let (mut data, _) = s.truth_predictions().unwrap();
        let model = AustinModel::default();
        let base = model.batch(&TRUTH, &s.classes, &s.classes).unwrap();
        let cushioned = FinesCushioning::new(base, &s.classes, 3.0, 0.3).unwrap();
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
