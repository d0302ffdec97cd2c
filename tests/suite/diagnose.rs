//! `grindkin diagnose` (issue 6), end to end.
//!
//! - `detection`: the acceptance test. For each of the seven effects of docs/theory.md §6, 20
//!   datasets hiding it (random parameters, seeds 1-20, 2.5 % sieving noise and sample
//!   losses), and 20 clean controls: the workflow must name the hidden effect (and nothing
//!   else) in at least 18 of 20 cases, `none` in at least 18 of 20 controls with never a
//!   second effect, and its final RMSE of cumulative passing must lie within 1.5x of the
//!   noise level (the RMSE of the noisy data against their own noise-free twin).
//! - `cli`: the `--json` shape, the `--report` folder, and that a folder the user made is
//!   not written into without `--force`.
//! - `bundled`: what the diagnosis finds in `ore-data/gold-blends` and `ore-data/malachite`
//!   against their generating truth.
//! - `bad_input`: a missing dataset, too few times, a bad `--noise-pct` or
//!   `--max-effects`: each a clear error.
//!
//! One test binary (one link step) with inline modules.

use grindkin::diagnose::{all_effects, effect_by_identifier};
use grindkin::io::atomic::Overwrite;
use grindkin::synth::hidden::{hidden_effect_dataset, HiddenEffect};
use std::path::{Path, PathBuf};

/// What a case hides: a registered effect of `grindkin::diagnose::all_effects`, or
/// nothing (`Effect::None`, the clean control). The calibration iterates the registry, so
/// a new effect is calibrated without editing this file.
#[derive(Debug, Clone, Copy)]
struct Effect(Option<&'static dyn grindkin::diagnose::Effect>);

#[allow(non_upper_case_globals)]
impl Effect {
    const None: Effect = Effect(None);

    /// The registered effect `id`.
    fn of(id: &str) -> Effect {
        Effect(Some(effect_by_identifier(id).unwrap()))
    }

    /// The clean control, then every registered effect.
    fn all() -> Vec<Effect> {
        std::iter::once(Effect::None)
            .chain(all_effects().into_iter().map(|e| Effect(Some(e))))
            .collect()
    }

    fn identifier(self) -> &'static str {
        self.0.map_or("none", |e| e.identifier())
    }

    /// The effect as the generator takes it.
    fn hidden(self) -> Option<&'static dyn HiddenEffect> {
        self.0.map(|e| e as &dyn HiddenEffect)
    }
}

impl PartialEq for Effect {
    fn eq(&self, other: &Self) -> bool {
        self.identifier() == other.identifier()
    }
}

/// Writes the dataset hiding `effect` drawn with `seed` into `dir/name`; returns its path.
fn write_hidden(dir: &Path, name: &str, effect: Effect, seed: u64) -> PathBuf {
    let path = dir.join(name);
    hidden_effect_dataset(effect.hidden(), seed)
        .unwrap()
        .write(&path, Overwrite::Refuse)
        .unwrap();
    path
}

mod detection {
    use super::*;
    use grindkin::diagnose::{diagnose, DiagnoseOptions};
    use grindkin::io::dataset::Dataset;
    use grindkin::synth::hidden::{hidden_effect_dataset_with_noise, noise_rmse_pct};
    use grindkin::synth::SievingNoise;
    use rayon::prelude::*;
    use std::fmt::Write as _;

    /// Random cases per effect (the 20) and the number that must be right (90 %).
    const CASES: u64 = 20;
    const REQUIRED: usize = 18;
    /// Largest final RMSE allowed, as a multiple of the noise level.
    const MAX_RATIO: f64 = 1.5;

    /// What one diagnosis found.
    struct Outcome {
        effect: Effect,
        seed: u64,
        found: Vec<&'static str>,
        baseline_rmse_pct: f64,
        final_rmse_pct: f64,
        noise_rmse_pct: f64,
        misfit_left: bool,
        /// For blend cases: whether the 95 % intervals of the found interaction hold the
        /// hidden `theta` and `beta`.
        interval_holds_truth: Option<[bool; 2]>,
        seconds: f64,
    }

    impl Outcome {
        fn ratio(&self) -> f64 {
            self.final_rmse_pct / self.noise_rmse_pct
        }
    }

    fn run_case(root: &Path, effect: Effect, seed: u64) -> Outcome {
        let noisy_dir = write_hidden(
            root,
            &format!("{}-{seed}", effect.identifier()),
            effect,
            seed,
        );
        let clean_dir = root.join(format!("{}-{seed}-clean", effect.identifier()));
        hidden_effect_dataset_with_noise(effect.hidden(), seed, &SievingNoise::none(500.0))
            .unwrap()
            .write(&clean_dir, Overwrite::Refuse)
            .unwrap();
        let noisy = Dataset::load(&noisy_dir).unwrap();
        let clean = Dataset::load(&clean_dir).unwrap();
        let noise = noise_rmse_pct(&noisy, &clean).unwrap();
        // The cases run in parallel; each diagnosis on one thread.
        let mut options = DiagnoseOptions::default();
        options.settings.parallel = false;
        let start = std::time::Instant::now();
        let d = diagnose(&noisy, &options, None)
            .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", effect.identifier()));
        let interval_holds_truth = (effect == Effect::of("blend_interaction"))
            .then(|| blend_intervals_hold_truth(&d, effect, seed))
            .flatten();
        Outcome {
            interval_holds_truth,
            effect,
            seed,
            found: d.identifiers(),
            baseline_rmse_pct: d.baseline_rmse_pct,
            final_rmse_pct: d.final_rmse_pct,
            noise_rmse_pct: noise,
            misfit_left: d.misfit_left,
            seconds: start.elapsed().as_secs_f64(),
        }
    }

    /// Whether the 95 % intervals of `theta` and of the pair's `beta` in the interaction
    /// found by `d` hold the values hidden in the case (its truth.toml).
    fn blend_intervals_hold_truth(
        d: &grindkin::diagnose::Diagnosis,
        effect: Effect,
        seed: u64,
    ) -> Option<[bool; 2]> {
        let truth: toml::Value = toml::from_str(
            &hidden_effect_dataset(effect.hidden(), seed)
                .unwrap()
                .truth_toml,
        )
        .unwrap();
        let found = d.effects.iter().find(|e| e.group == "blends")?;
        let holds = |name: &str, key: &str| {
            let t = truth["interaction"][key].as_float().unwrap();
            found
                .parameters
                .iter()
                .find(|p| p.name == name)
                .and_then(|p| p.ci95)
                .is_some_and(|(lo, hi)| lo <= t && t <= hi)
        };
        Some([
            holds("theta", "theta"),
            holds("beta_hard_soft", "beta_hard_soft"),
        ])
    }

    #[test]
    fn each_hidden_effect_is_named_none_on_clean_controls_and_the_gap_closes_to_the_noise() {
        let tmp = tempfile::tempdir().unwrap();
        let cases: Vec<(Effect, u64)> = Effect::all()
            .iter()
            .flat_map(|&e| (1..=CASES).map(move |s| (e, s)))
            .collect();
        let outcomes: Vec<Outcome> = cases
            .par_iter()
            .map(|&(e, s)| run_case(tmp.path(), e, s))
            .collect();

        // The table (shown with --nocapture, and in every failure message).
        let mut table = String::from(
            "effect                     named  only  none-found  ratio mean/max  baseline/noise mean  s/case\n",
        );
        let mut failures = Vec::new();
        for effect in Effect::all() {
            let of: Vec<&Outcome> = outcomes.iter().filter(|o| o.effect == effect).collect();
            let id = effect.identifier();
            let named = of.iter().filter(|o| o.found.contains(&id)).count();
            let only = of
                .iter()
                .filter(|o| {
                    if effect == Effect::None {
                        o.found.is_empty()
                    } else {
                        o.found == [id]
                    }
                })
                .count();
            let none_found = of.iter().filter(|o| o.found.is_empty()).count();
            let ratios: Vec<f64> = of.iter().map(|o| o.ratio()).collect();
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            let baseline: Vec<f64> = of
                .iter()
                .map(|o| o.baseline_rmse_pct / o.noise_rmse_pct)
                .collect();
            let seconds: Vec<f64> = of.iter().map(|o| o.seconds).collect();
            let _ = writeln!(
                table,
                "{id:<26} {:>2}/{CASES} {:>2}/{CASES}  {:>2}/{CASES}       {:.3}/{:.3}     {:>6.2}               {:.2}",
                if effect == Effect::None { none_found } else { named },
                only,
                none_found,
                mean(&ratios),
                ratios.iter().cloned().fold(0.0, f64::max),
                mean(&baseline),
                mean(&seconds),
            );
            if effect == Effect::None {
                if none_found < REQUIRED {
                    failures.push(format!("none found in {none_found}/{CASES} clean controls"));
                }
                // A false first effect may happen (at most 2 in 20); a false second one
                // on top of it never.
                for o in of.iter().filter(|o| o.found.len() > 1) {
                    failures.push(format!(
                        "clean control seed {}: a false second effect, {:?}",
                        o.seed, o.found
                    ));
                }
            } else {
                if named < REQUIRED {
                    failures.push(format!("{id} named in {named}/{CASES} cases"));
                }
                // Named, and no false second effect on top of it.
                if only < REQUIRED {
                    failures.push(format!("{id} named alone in only {only}/{CASES} cases"));
                }
            }
            for o in &of {
                if o.ratio().is_nan() || o.ratio() > MAX_RATIO {
                    failures.push(format!(
                        "{id} seed {}: final RMSE {:.3} % is {:.2}x the noise level {:.3} % \
                         (found {:?})",
                        o.seed,
                        o.final_rmse_pct,
                        o.ratio(),
                        o.noise_rmse_pct,
                        o.found
                    ));
                }
                // With the right effect (or none) nothing is left for a warning.
                if o.misfit_left {
                    failures.push(format!(
                        "{id} seed {}: a misfit beyond the noise is reported left (found {:?})",
                        o.seed, o.found
                    ));
                }
                // The final model is the baseline or improves on it.
                if o.final_rmse_pct > o.baseline_rmse_pct * (1.0 + 1e-9) {
                    failures.push(format!(
                        "{id} seed {}: final RMSE {:.3} % above the baseline's {:.3} %",
                        o.seed, o.final_rmse_pct, o.baseline_rmse_pct
                    ));
                }
            }
        }
        // The interaction's intervals include the uncertainty of the ores' own fits
        // (two-step estimation): at 95 % they hold the hidden values in about 19 of 20
        // cases; 17 is the binomial 2 % lower tail.
        for (k, name) in ["theta", "beta"].iter().enumerate() {
            let held = outcomes
                .iter()
                .filter_map(|o| o.interval_holds_truth)
                .filter(|h| h[k])
                .count();
            let _ = writeln!(
                table,
                "blend_interaction: 95 % interval of {name} holds the truth in {held}/{CASES}"
            );
            if held < 17 {
                failures.push(format!(
                    "the 95 % interval of {name} holds the truth in only {held}/{CASES} cases"
                ));
            }
        }
        println!("{table}");
        assert!(failures.is_empty(), "{}\n{table}", failures.join("\n"));
        // The effects are real: a hidden effect leaves the baseline well above the noise,
        // so the detections above are not of an effect that is not there to see.
        for effect in Effect::all().into_iter().filter(|&e| e != Effect::None) {
            let above = outcomes
                .iter()
                .filter(|o| o.effect == effect && o.baseline_rmse_pct > 1.2 * o.noise_rmse_pct)
                .count();
            assert!(
                above >= REQUIRED,
                "{}: the baseline is within 1.2x the noise in {} of {CASES} cases\n{table}",
                effect.identifier(),
                CASES as usize - above
            );
        }
    }
}

mod cli {
    use super::*;
    use crate::support::grindkin;
    use predicates::str::contains;
    use serde_json::Value;

    /// `grindkin diagnose <dataset> --json`.
    fn json_of(dataset: &Path) -> Value {
        crate::support::json_of(&["diagnose", dataset.to_str().unwrap(), "--json"])
    }

    const IDENTIFIERS: [&str; 8] = [
        "fines_cushioning",
        "strength_distribution",
        "non_normalizable_breakage",
        "coarse_abnormal_breakage",
        "chipping",
        "blend_interaction",
        "selection_shape",
        "per_parent_breakage",
    ];

    /// The keys of issue 6, with their types, common to every diagnosis.
    fn check_shape(v: &Value) {
        assert!(v["effect"].is_string(), "effect: {}", v["effect"]);
        assert!(v["effects"].is_array());
        let baseline = v["baseline_rmse_pct"].as_f64().expect("baseline_rmse_pct");
        let last = v["final_rmse_pct"].as_f64().expect("final_rmse_pct");
        assert!(baseline > 0.0 && last > 0.0 && last <= baseline + 1e-12);
        let candidates = v["candidates"].as_array().expect("candidates");
        assert!(!candidates.is_empty());
        for c in candidates {
            let id = c["effect"].as_str().expect("candidate effect");
            assert!(IDENTIFIERS.contains(&id), "{id}");
            assert!(c["rmse_pct"].as_f64().unwrap() > 0.0, "{c}");
            // Held-out error and score exist exactly for candidates passing the screen.
            assert!(c["heldout_rmse_pct"].is_f64() || c["heldout_rmse_pct"].is_null());
            assert_eq!(c["score"].is_f64(), c["heldout_rmse_pct"].is_f64(), "{c}");
            assert!(c["accepted"].is_boolean());
            if c["accepted"] == true {
                assert!(
                    c["score"].is_f64(),
                    "an accepted candidate was cross-validated"
                );
            }
        }
        for r in v["disagreement"].as_array().expect("disagreement") {
            assert!(r["text"].as_str().is_some_and(|t| !t.is_empty()), "{r}");
            assert!(r["worst_residual_pct"].is_f64());
        }
    }

    #[test]
    fn json_has_the_documented_shape_and_names_the_hidden_effect() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = write_hidden(tmp.path(), "chip", Effect::of("chipping"), 3);
        let v = json_of(&dir);
        check_shape(&v);
        assert_eq!(v["effect"], "chipping");
        let effects = v["effects"].as_array().unwrap();
        assert_eq!(effects.len(), 1, "{}", v["effects"]);
        assert_eq!(effects[0]["effect"], "chipping");
        // The chipping rate and chip size, each with an uncertainty.
        let params = effects[0]["parameters"].as_array().unwrap();
        assert!(!params.is_empty());
        for p in params {
            assert!(p["name"].is_string() && p["unit"].is_string(), "{p}");
            assert!(p["value"].is_f64(), "{p}");
            assert!(p["stderr"].as_f64().unwrap() > 0.0, "{p}");
        }
        let accepted: Vec<&Value> = v["candidates"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["accepted"] == true)
            .collect();
        assert_eq!(accepted.len(), 1);
        assert_eq!(accepted[0]["effect"], "chipping");
        // Every ore effect was tried on the baseline.
        for id in &IDENTIFIERS[..5] {
            assert!(
                v["candidates"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|c| c["effect"] == *id && c["stage"] == 1),
                "{id} not tried"
            );
        }
        assert!(v["final_rmse_pct"].as_f64() < v["baseline_rmse_pct"].as_f64());
        assert!(!v["disagreement"].as_array().unwrap().is_empty());
    }

    #[test]
    fn a_clean_control_is_none_through_the_binary() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = write_hidden(tmp.path(), "clean", Effect::None, 2);
        let v = json_of(&dir);
        check_shape(&v);
        assert_eq!(v["effect"], "none");
        assert_eq!(v["effects"], serde_json::json!([]));
        assert!(v["candidates"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["accepted"] == false));
        assert_eq!(v["final_rmse_pct"], v["baseline_rmse_pct"]);
        let out = grindkin()
            .args(["diagnose", dir.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(out.status.success());
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(text.contains("effect: none"), "{text}");
    }

    #[test]
    fn report_holds_residual_maps_before_and_after_and_a_summary() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = write_hidden(tmp.path(), "fines", Effect::of("fines_cushioning"), 4);
        let report = tmp.path().join("report");
        grindkin()
            .args([
                "diagnose",
                dir.to_str().unwrap(),
                "--report",
                report.to_str().unwrap(),
            ])
            .assert()
            .success()
            .stdout(contains("effect found: fines_cushioning"))
            .stdout(contains("summary.md"));
        let summary = std::fs::read_to_string(report.join("summary.md")).unwrap();
        for test in ["F1", "F2", "F3", "F4"] {
            for when in ["before", "after"] {
                for ext in ["png", "svg"] {
                    let f = format!("residuals_{when}_ore_{test}.{ext}");
                    let path = report.join(&f);
                    assert!(path.is_file(), "{f} missing");
                    assert!(
                        std::fs::metadata(&path).unwrap().len() > 1000,
                        "{f} is empty"
                    );
                    assert!(
                        summary.contains(&format!("({f})")),
                        "summary does not link {f}"
                    );
                }
            }
        }
        assert!(summary.contains("fines_cushioning"));
        let json: Value =
            serde_json::from_slice(&std::fs::read(report.join("diagnosis.json")).unwrap()).unwrap();
        assert_eq!(json["effect"], "fines_cushioning");
        let csv = std::fs::read_to_string(report.join("residuals.csv")).unwrap();
        assert!(csv.starts_with("group,test,time_min,sieve_mm,baseline_residual_pct"));
        assert!(csv.lines().count() > 100);
        // The folder is grindkin's now: a second run refreshes it without --force.
        grindkin()
            .args([
                "diagnose",
                dir.to_str().unwrap(),
                "--report",
                report.to_str().unwrap(),
                "--max-effects",
                "1",
            ])
            .assert()
            .success();
    }

    #[test]
    fn a_folder_the_user_made_is_not_written_into_without_force() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = write_hidden(tmp.path(), "clean", Effect::None, 1);
        let mine = tmp.path().join("mine");
        std::fs::create_dir(&mine).unwrap();
        std::fs::write(mine.join("summary.md"), "my notes").unwrap();
        std::fs::write(mine.join("other.txt"), "keep").unwrap();
        grindkin()
            .args([
                "diagnose",
                dir.to_str().unwrap(),
                "--report",
                mine.to_str().unwrap(),
            ])
            .assert()
            .code(2)
            .stderr(contains("not made by grindkin"))
            .stderr(contains("--force"));
        assert_eq!(
            std::fs::read_to_string(mine.join("summary.md")).unwrap(),
            "my notes"
        );
        assert_eq!(
            std::fs::read_dir(&mine).unwrap().count(),
            2,
            "nothing was added"
        );
        // With --force the report is written; the user's other file stays.
        grindkin()
            .args([
                "diagnose",
                dir.to_str().unwrap(),
                "--report",
                mine.to_str().unwrap(),
                "--force",
            ])
            .assert()
            .success();
        let summary = std::fs::read_to_string(mine.join("summary.md")).unwrap();
        assert!(summary.starts_with("# Diagnosis of"), "{summary}");
        assert_eq!(
            std::fs::read_to_string(mine.join("other.txt")).unwrap(),
            "keep"
        );
    }
}

mod bundled {
    //! The bundled reconstructed datasets, whose generating truth is known (truth.toml).
    use crate::support::bundled;
    use grindkin::diagnose::{diagnose, DiagnoseOptions};
    use grindkin::io::dataset::Dataset;

    fn diagnosis_of(name: &str) -> grindkin::diagnose::Diagnosis {
        let dir = bundled(&format!("ore-data/{name}"));
        let ds = Dataset::load(&dir).unwrap();
        diagnose(&ds, &DiagnoseOptions::default(), None).unwrap()
    }

    #[test]
    fn gold_blends_bend_below_the_maximum_and_interact_as_in_their_truth() {
        let d = diagnosis_of("gold-blends");
        // truth.toml: every ore has D5 with mu = 4 mm, Lambda = 2.5, and the blends an
        // energy split theta = 1.5 with kappa 0.95 (S+L, L+N) and 1.029 (S+N).
        let mut found: Vec<(&str, &str)> = d
            .effects
            .iter()
            .map(|e| (e.group.as_str(), e.effect))
            .collect();
        found.sort();
        assert_eq!(
            found,
            [
                ("L", "coarse_abnormal_breakage"),
                ("N", "coarse_abnormal_breakage"),
                ("S", "coarse_abnormal_breakage"),
                ("blends", "blend_interaction"),
            ]
        );
        let blend = d.effects.iter().find(|e| e.group == "blends").unwrap();
        let value = |name: &str| {
            let p = blend.parameters.iter().find(|p| p.name == name).unwrap();
            (p.value, p.ci95.unwrap())
        };
        let (theta, ci) = value("theta");
        assert!(ci.0 < 1.5 && 1.5 < ci.1, "theta {theta} {ci:?}");
        // kappa = 1 + beta / 4 for a 50/50 pair.
        for (pair, kappa) in [("beta_L_S", 0.95), ("beta_L_N", 0.95), ("beta_N_S", 1.0292)] {
            let (beta, _) = value(pair);
            assert!(
                (1.0 + beta / 4.0 - kappa).abs() < 0.01,
                "{pair} {beta}: kappa {}",
                1.0 + beta / 4.0
            );
        }
        assert!(d.after.consistent_with_noise && !d.misfit_left);
        assert!(d.final_rmse_pct < 0.5 * d.baseline_rmse_pct);
    }

    #[test]
    fn malachite_rates_do_not_follow_d5_and_its_breakage_is_per_feed_class() {
        let d = diagnosis_of("malachite");
        // The published rates drop 5 and 10 times between neighbouring feed classes: no
        // D5 curve follows them (coarse_abnormal_breakage needs alpha = 12, 4.4 % RMSE).
        assert_eq!(d.effect(), "selection_shape");
        let first = &d.effects[0];
        // The free-form rates peak in the -2.00+1.70 mm class (the thesis's "optimum
        // feed size", 2.892 1/min published).
        let rates: Vec<(usize, f64)> = first
            .parameters
            .iter()
            .filter_map(|p| Some((p.name.strip_prefix('S')?.parse().ok()?, p.value)))
            .collect();
        assert_eq!(rates.len(), 13, "{rates:?}");
        let (peak, value) = rates
            .iter()
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert_eq!(peak, 3, "{rates:?}");
        assert!((2.7..3.1).contains(&value), "{value}");
        // Then the thesis's per-class breakage table: a D6 per feed class takes the
        // gap to the noise (0.246 %, the true model's level 0.258 %). It is
        // non-normalisable breakage in its per-class form.
        assert_eq!(d.identifiers(), ["selection_shape", "per_parent_breakage"]);
        assert_eq!(d.named(), ["selection_shape", "non_normalizable_breakage"]);
        assert!(d.final_rmse_pct < 0.3, "{}", d.final_rmse_pct);
        assert!(!d.misfit_left, "variance ratio {}", d.after.variance_ratio);
        assert!(d.after.consistent_with_noise);
    }
}

mod bad_input {
    use super::*;
    use crate::support::grindkin;
    use predicates::str::contains;

    /// Runs `grindkin diagnose args`, expects the error exit and returns stderr.
    fn error_of(args: &[&str]) -> String {
        let all: Vec<&str> = std::iter::once("diagnose")
            .chain(args.iter().copied())
            .collect();
        crate::support::error_of(&all)
    }

    #[test]
    fn a_missing_dataset_folder_is_named() {
        let tmp = tempfile::tempdir().unwrap();
        let missing = tmp.path().join("no-such-data");
        let e = error_of(&[missing.to_str().unwrap()]);
        assert!(
            e.contains("no-such-data") && e.contains("is not a dataset folder"),
            "{e}"
        );
    }

    /// Keeps the rows of `dir`'s sieves.csv for which `keep(test, time)` holds.
    fn keep_rows(dir: &Path, keep: impl Fn(&str, &str) -> bool) {
        let csv = dir.join("sieves.csv");
        let text = std::fs::read_to_string(&csv).unwrap();
        let kept: String = text
            .lines()
            .filter(|l| {
                let mut cells = l.split(',');
                let (test, time) = (cells.next().unwrap_or(""), cells.next().unwrap_or(""));
                test == "test" || keep(test, time)
            })
            .map(|l| format!("{l}\n"))
            .collect();
        assert!(
            kept.lines().count() < text.lines().count(),
            "nothing removed"
        );
        std::fs::write(&csv, kept).unwrap();
    }

    #[test]
    fn a_dataset_with_too_few_times_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        // The feed and the first two grinds (0.5 and 1 min) of every test.
        let dir = write_hidden(tmp.path(), "short", Effect::None, 1);
        keep_rows(&dir, |_, time| ["0", "0.5", "1"].contains(&time));
        let e = error_of(&[dir.to_str().unwrap()]);
        assert!(
            e.contains("short")
                && e.contains("too few times")
                && e.contains("at least 4")
                && e.contains("[0.5, 1.0]"),
            "{e}"
        );
        // One test with nothing but its feed: the test is named.
        let dir = write_hidden(tmp.path(), "feed-only", Effect::None, 1);
        keep_rows(&dir, |test, time| test != "F2" || time == "0");
        let e = error_of(&[dir.to_str().unwrap()]);
        assert!(e.contains("'F2'") && e.contains("too few times"), "{e}");
    }

    #[test]
    fn the_noise_must_be_a_positive_percentage() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = write_hidden(tmp.path(), "d", Effect::None, 1);
        let report = tmp.path().join("report");
        for bad in ["-1", "NaN", "0", "inf"] {
            let e = error_of(&[
                dir.to_str().unwrap(),
                "--noise-pct",
                bad,
                "--report",
                report.to_str().unwrap(),
            ]);
            assert!(
                e.contains(&format!("--noise-pct {}", bad.parse::<f64>().unwrap()))
                    && e.contains("must be a positive percentage"),
                "{bad}: {e}"
            );
        }
        assert!(
            !report.exists(),
            "no report folder is made for a bad option"
        );
        let e = error_of(&[dir.to_str().unwrap(), "--noise-pct", "two"]);
        assert!(e.contains("--noise-pct") && e.contains("two"), "{e}");
    }

    #[test]
    fn at_least_one_effect_must_be_allowed() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = write_hidden(tmp.path(), "d", Effect::None, 1);
        let e = error_of(&[dir.to_str().unwrap(), "--max-effects", "0"]);
        assert!(
            e.contains("--max-effects 0") && e.contains("at least one effect"),
            "{e}"
        );
    }

    #[test]
    fn a_given_noise_is_used_and_reported() {
        // Not an error: the valid counterpart of the checks above, so they cannot pass
        // by refusing every --noise-pct.
        let tmp = tempfile::tempdir().unwrap();
        let dir = write_hidden(tmp.path(), "d", Effect::None, 1);
        grindkin()
            .args(["diagnose", dir.to_str().unwrap(), "--noise-pct", "2.5"])
            .assert()
            .success()
            .stdout(contains(
                "2.50 % relative error per screen (given with --noise-pct)",
            ));
    }
}

/// The diagnosis on data it was not built on (issue 13): held-out seeds (1001 on) of its
/// own generators, and every independent formulation of `synth::forms` (other published
/// forms and ranges, and per-parent breakage, which is not in the list). The rules were
/// set on seeds 1-20 of the own generators and are not changed here.
///
/// CI runs three seeds per group and checks what must hold whatever the data: `none` on
/// clean data, a final RMSE never above the baseline's, and a misfit warning whenever the
/// final RMSE stays above 1.5 x the noise level. The confusion matrix of the docs comes
/// from the ignored 20-seed run (`cargo test --release -- --ignored heldout`).
mod heldout {
    use super::*;
    use grindkin::diagnose::{diagnose, family_of, DiagnoseOptions};
    use grindkin::io::dataset::Dataset;
    use grindkin::synth::forms::{all_forms, Form};
    use grindkin::synth::hidden::{hidden_effect_dataset_with_noise, noise_rmse_pct, HiddenEffect};
    use grindkin::synth::SievingNoise;
    use rayon::prelude::*;
    use std::collections::BTreeMap;
    use std::fmt::Write as _;

    /// A group of cases: a generator and its true label.
    #[derive(Clone, Copy)]
    enum Source {
        Own(Effect),
        Form(Form),
    }

    impl Source {
        fn label(&self) -> String {
            match self {
                Source::Own(e) => format!("{} (own)", e.identifier()),
                Source::Form(f) if f.effect == f.name => f.effect.to_string(),
                Source::Form(f) => format!("{} / {}", f.effect, f.name),
            }
        }
        fn truth(&self) -> &'static str {
            match self {
                Source::Own(e) => e.identifier(),
                Source::Form(f) => f.effect,
            }
        }
        fn hidden(&self) -> Option<&dyn HiddenEffect> {
            match self {
                Source::Own(e) => e.hidden(),
                Source::Form(f) => Some(f as &dyn HiddenEffect),
            }
        }
    }

    struct Case {
        label: String,
        truth: &'static str,
        seed: u64,
        found: Vec<&'static str>,
        /// The forms (candidate identifiers) of `found`.
        forms: Vec<&'static str>,
        ratio: f64,
        baseline_rmse_pct: f64,
        final_rmse_pct: f64,
        misfit_left: bool,
    }

    fn run(root: &Path, source: Source, seed: u64) -> Case {
        let name = source.label().replace([' ', '/', '(', ')'], "_");
        let write = |dir: &Path, noise: &SievingNoise| {
            hidden_effect_dataset_with_noise(source.hidden(), seed, noise)
                .unwrap()
                .write(dir, Overwrite::Refuse)
                .unwrap();
            Dataset::load(dir).unwrap()
        };
        let noisy = write(
            &root.join(format!("{name}-{seed}")),
            &SievingNoise::default(),
        );
        let clean = write(
            &root.join(format!("{name}-{seed}-clean")),
            &SievingNoise::none(500.0),
        );
        let noise = noise_rmse_pct(&noisy, &clean).unwrap();
        let mut options = DiagnoseOptions::default();
        options.settings.parallel = false;
        let d = diagnose(&noisy, &options, None)
            .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", source.label()));
        Case {
            label: source.label(),
            // Scored by effect: a form of the hidden effect other than the generator's
            // is the right answer (the form is reported beside it).
            truth: family_of(source.truth()),
            seed,
            found: d.named(),
            forms: d.identifiers(),
            ratio: d.final_rmse_pct / noise,
            baseline_rmse_pct: d.baseline_rmse_pct,
            final_rmse_pct: d.final_rmse_pct,
            misfit_left: d.misfit_left,
        }
    }

    /// Every source, or (for work on one of them) those whose label contains one of the
    /// comma-separated words of `GRINDKIN_HELDOUT_ONLY`.
    fn sources() -> Vec<Source> {
        let only = std::env::var("GRINDKIN_HELDOUT_ONLY").ok();
        Effect::all()
            .into_iter()
            .map(Source::Own)
            .chain(all_forms().into_iter().map(Source::Form))
            .filter(|s| {
                only.as_deref()
                    .is_none_or(|o| o.split(',').any(|w| s.label().contains(w)))
            })
            .collect()
    }

    /// Runs the `seeds` held-out seeds from `first` of every source; returns the cases
    /// and the table.
    fn confusion(first: u64, seeds: u64) -> (Vec<Case>, String) {
        let tmp = tempfile::tempdir().unwrap();
        let jobs: Vec<(Source, u64)> = sources()
            .into_iter()
            .flat_map(|s| (first..first + seeds).map(move |k| (s, k)))
            .collect();
        let cases: Vec<Case> = jobs
            .par_iter()
            .map(|&(s, k)| run(tmp.path(), s, k))
            .collect();
        let mut table = format!(
            "{:<44} {:>6} {:>7} {:>7} {:>7}  {:>9}  named first (count)\n",
            "hidden (form)", "right", "exact", "misfit", "<=1.5x", "ratio med"
        );
        let mut labels: Vec<String> = Vec::new();
        for c in &cases {
            if !labels.contains(&c.label) {
                labels.push(c.label.clone());
            }
        }
        for label in labels {
            let of: Vec<&Case> = cases.iter().filter(|c| c.label == label).collect();
            let truth = of[0].truth;
            let first = |c: &Case| c.found.first().copied().unwrap_or("none");
            let right = of.iter().filter(|c| first(c) == truth).count();
            let exact = of
                .iter()
                .filter(|c| {
                    if truth == "none" {
                        c.found.is_empty()
                    } else {
                        c.found == [truth]
                    }
                })
                .count();
            let misfit = of.iter().filter(|c| c.misfit_left).count();
            let at_noise = of.iter().filter(|c| c.ratio <= 1.5).count();
            let mut ratios: Vec<f64> = of.iter().map(|c| c.ratio).collect();
            ratios.sort_by(f64::total_cmp);
            let mut named: BTreeMap<String, usize> = BTreeMap::new();
            for c in &of {
                *named.entry(c.found.join("+")).or_default() += 1;
            }
            let mut named: Vec<String> = named
                .iter()
                .map(|(k, v)| format!("{}: {v}", if k.is_empty() { "none" } else { k }))
                .collect();
            // The forms of the right effect, where the effect has more than one.
            let mut forms: BTreeMap<&str, usize> = BTreeMap::new();
            for c in &of {
                if let Some(k) = c.found.iter().position(|f| *f == truth) {
                    *forms.entry(c.forms[k]).or_default() += 1;
                }
            }
            if forms.keys().any(|f| *f != truth) {
                let forms: Vec<String> = forms.iter().map(|(k, v)| format!("{k} {v}")).collect();
                named.push(format!("(forms: {})", forms.join(", ")));
            }
            let _ = writeln!(
                table,
                "{label:<44} {right:>3}/{:<2} {exact:>4}/{:<2} {misfit:>4}/{:<2} {at_noise:>4}/{:<2}  \
                 {:>9.2}  {}",
                of.len(),
                of.len(),
                of.len(),
                of.len(),
                ratios[ratios.len() / 2],
                named.join(", ")
            );
        }
        (cases, table)
    }

    /// What must hold on any data: see the module docs.
    fn invariants(cases: &[Case], table: &str) {
        for c in cases {
            assert!(
                c.final_rmse_pct <= c.baseline_rmse_pct + 1e-12,
                "{} seed {}: final RMSE {} above the baseline's {}\n{table}",
                c.label,
                c.seed,
                c.final_rmse_pct,
                c.baseline_rmse_pct
            );
            assert!(
                c.ratio <= 1.5 || c.misfit_left,
                "{} seed {}: final RMSE {:.2}x the noise level without a misfit warning \
                 (found {:?})\n{table}",
                c.label,
                c.seed,
                c.ratio,
                c.found
            );
            if c.truth == "none" {
                assert!(
                    c.found.is_empty(),
                    "clean control seed {}: {:?}\n{table}",
                    c.seed,
                    c.found
                );
            }
        }
    }

    #[test]
    fn held_out_seeds_and_other_forms_keep_the_invariants() {
        let (cases, table) = confusion(1001, 3);
        println!("{table}");
        invariants(&cases, &table);
    }

    #[test]
    #[ignore = "the 20-seed confusion matrix of docs/diagnose.md: about 8 minutes on 2 cores"]
    fn heldout_confusion_matrix() {
        // Seeds 2001-2020: 1001-1020 were looked at while the time-factor and gamma forms
        // and the 3 % noise rule were added, so they are no longer held out.
        let (cases, table) = confusion(2001, 20);
        println!("{table}");
        invariants(&cases, &table);
    }

    #[test]
    #[ignore = "the fresh 20-seed confusion matrix of docs/diagnose.md: about 10 minutes on 2 cores"]
    fn heldout_confusion_matrix_fresh_seeds() {
        // Seeds 3001-3020: first run after the log-normal, three-population and
        // parent-gamma forms and the saturating Phi_j were added while looking at
        // 2001-2020, so these are the seeds nothing was set on.
        let (cases, table) = confusion(3001, 20);
        println!("{table}");
        invariants(&cases, &table);
    }
}
