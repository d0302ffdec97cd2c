//! # Datasets with a hidden physical effect (for `grindkin diagnose` and its tests)
//!
//! Each generated dataset hides one effect of docs/theory.md §6 (or none, the clean control) in
//! realistic batch tests: four mono-sized feeds (-4.75+3.35, -2.36+1.70, -1.18+0.85 and
//! -0.600+0.425 mm) ground for 0.5-30 min, sieved on a sqrt(2) series 3.35-0.075 mm with the
//! default [`SievingNoise`] (2.5 % per screen, 0.2-1.5 % losses). Blend datasets hold two
//! ores (two feeds each) and three blends (25/75, 50/50, 75/25).
//!
//! Parameters are drawn at random from realistic ranges (the effect's own are written
//! next to it, by its [`HiddenEffect`] implementation in `crate::diagnose::effect`, and to
//! `truth.toml`: the ore under `[ore]`, the effect's own parameters under
//! `[effect_parameters]`, a blend's under `[interaction]`), so a detector is tested
//! against many cases, not one. The clean control (`None`) is a power-law D5,
//! normalisable D6 ore ground first-order.
//!
//! Base ranges: `a` in [0.3, 1.2] 1/min, `alpha` in [0.7, 1.3], `Phi` in [0.45, 0.75],
//! `gamma` in [0.7, 1.2], `beta` in [3, 6].

use super::{rng, sample_records, Rng, SievingNoise, SyntheticDataset};
use crate::error::SolveError;
use crate::io::dataset::Dataset;
use crate::io::DataError;
use crate::pbm::blend::{Blend, BlendComponent};
use crate::pbm::effects::{FirstOrder, GrindingModel};
use crate::pbm::model::OreModel;
use crate::pbm::{
    AustinBreakage, AustinSelection, BatchGrinding, BreakageFunction, SelectionFunction,
    SizeConvention,
};
use crate::sizes::{first_feed_class, fmt_size, mono_size_feed, sqrt2_series, SizeClasses};
use rand::RngExt;
use std::fmt::Write as _;

/// An effect a generated dataset can hide: its identifier (docs/theory.md §6) and how it
/// draws its truth. Every diagnosis effect implements it next to its model extension
/// (`crate::diagnose::effect`, above this layer), so an effect and its generator are
/// written in one place; `None` for the effect is the clean control.
pub trait HiddenEffect: Sync {
    /// The identifier of docs/theory.md §6, e.g. `fines_cushioning`.
    fn identifier(&self) -> &'static str;

    /// The formulation drawn, when it is not the diagnosis's own (an independent form of
    /// [`crate::synth::forms`], e.g. `time_factor`); `None` for the effect's own generator.
    fn form(&self) -> Option<&'static str> {
        None
    }

    /// Draws the ore (or blend) hiding the effect, and the effect's own parameters, from
    /// `draw`'s random stream (see the module docs for the ranges).
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError>;
}

/// The random stream and sieves a [`HiddenEffect`] draws its truth from.
pub struct HiddenDraw<'r> {
    rng: &'r mut Rng,
    classes: &'r SizeClasses,
}

impl HiddenDraw<'_> {
    /// A value drawn uniformly from `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        uniform(self.rng, lo, hi)
    }

    /// A random ore of the base ranges (module docs), with D5's coarse-size maximum
    /// (`mu` in [1.2, 2.5] mm, `Lambda` in [2, 4]) if `coarse_maximum`.
    pub fn ore(&mut self, coarse_maximum: bool) -> HiddenOre {
        let (selection, breakage) = random_ore(self.rng, coarse_maximum);
        HiddenOre {
            selection,
            breakage,
        }
    }

    /// The sieves of the dataset ([`hidden_classes`]).
    pub fn classes(&self) -> &SizeClasses {
        self.classes
    }
}

/// The ore of a hidden-effect dataset: Austin's D5 and D6 parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HiddenOre {
    /// D5 selection parameters.
    pub selection: AustinSelection,
    /// D6 breakage parameters.
    pub breakage: AustinBreakage,
}

impl HiddenOre {
    /// The ore's first-order batch system (D1) on `classes`.
    pub fn system(&self, classes: &SizeClasses) -> Result<BatchGrinding, SolveError> {
        Ok(ore_model(classes, self.selection, self.breakage).batch()?)
    }
}

/// What a [`HiddenEffect`] hides.
pub enum Hidden {
    /// Four mono-sized feeds of `ore` ground by `model`; `parameters` are the effect's own
    /// (TOML `key = value` lines for `truth.toml`'s `[effect_parameters]`, empty if none).
    Ore {
        /// The base ore (written under `[ore]`).
        ore: HiddenOre,
        /// The grinding model with the effect.
        model: Box<dyn GrindingModel>,
        /// The effect's own parameters as TOML lines.
        parameters: String,
    },
    /// A blend study ([`blend_records`]) under this interaction.
    Blend(BlendTruth),
}

/// The clean control: a random power-law, normalisable ore ground first-order.
fn control(draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
    let ore = draw.ore(false);
    Ok(Hidden::Ore {
        ore,
        model: Box::new(FirstOrder(ore.system(draw.classes())?)),
        parameters: String::new(),
    })
}

/// The identifier of a hidden effect, `none` for the clean control.
pub fn hidden_identifier(effect: Option<&dyn HiddenEffect>) -> &'static str {
    effect.map_or("none", |e| e.identifier())
}

/// Sieves of the hidden-effect datasets \[mm\]: sqrt(2) series 3.35-0.075 (15 classes with
/// the pan), top size 4.75 mm.
pub fn hidden_classes() -> SizeClasses {
    SizeClasses::with_top(sqrt2_series(3.35, 0.075), 4.75).expect("valid series")
}

/// Grinding times of the hidden-effect datasets \[min\].
pub const HIDDEN_TIMES_MIN: [f64; 8] = [0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 30.0];

/// Feed classes: -4.75+3.35, -2.36+1.70, -1.18+0.85, -0.600+0.425 mm.
const FEED_CLASSES: [usize; 4] = [0, 2, 4, 6];

/// The classes of [`hidden_classes`] holding the four feeds of a hidden-effect dataset.
pub const HIDDEN_FEED_CLASSES: [usize; 4] = FEED_CLASSES;

fn uniform(r: &mut Rng, lo: f64, hi: f64) -> f64 {
    r.random_range(lo..hi)
}

fn random_ore(r: &mut Rng, coarse: bool) -> (AustinSelection, AustinBreakage) {
    let a = uniform(r, 0.3, 1.2);
    let alpha = uniform(r, 0.7, 1.3);
    let selection = if coarse {
        AustinSelection::with_maximum(a, alpha, uniform(r, 1.2, 2.5), uniform(r, 2.0, 4.0))
    } else {
        AustinSelection::power_law(a, alpha)
    };
    let breakage = AustinBreakage::normalisable(
        uniform(r, 0.45, 0.75),
        uniform(r, 0.7, 1.2),
        uniform(r, 3.0, 6.0),
    );
    (selection, breakage)
}

fn ore_model(
    classes: &SizeClasses,
    selection: AustinSelection,
    breakage: AustinBreakage,
) -> OreModel {
    OreModel {
        classes: classes.clone(),
        selection: SelectionFunction::Austin {
            params: selection,
            convention: SizeConvention::UpperSize,
        },
        breakage: BreakageFunction::Austin(breakage),
    }
}

fn describe_ore(out: &mut String, table: &str, s: &AustinSelection, b: &AustinBreakage) {
    let _ = writeln!(
        out,
        "[{table}]\na = {:.6}\nalpha = {:.6}",
        s.a_per_min, s.alpha
    );
    if let Some(c) = s.coarse {
        let _ = writeln!(out, "mu = {:.6}\nlambda = {:.6}", c.mu_mm, c.lambda);
    }
    let _ = writeln!(
        out,
        "phi = {:.6}\ngamma = {:.6}\nbeta = {:.6}\ndelta = {:.6}\n",
        b.phi, b.gamma, b.beta, b.delta
    );
}

/// The interaction hidden in a synthetic blend study: energy split `theta` and the excess
/// efficiency `beta` of the pair (`kappa = 1 + beta x (1 - x)`), as in
/// [`crate::pbm::blend::Interaction`]. Zero for both is additive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlendTruth {
    /// Energy-split exponent [-].
    pub theta: f64,
    /// Pairwise excess efficiency [-].
    pub beta: f64,
}

/// A synthetic blend study: a soft and a hard ore (the hard one's `a` 0.4-0.6 times the
/// soft one's), each with pure tests of the -2.36+1.70 and -1.18+0.85 mm feeds, and blends
/// of 25, 50 and 75 % soft ore from the -2.36+1.70 mm feed, ground under `truth`. With
/// `resolved`, every blend sample is also sieved per component (the `component` column).
/// Returns the sieve records, the `[[test]]` tables and the truth description.
pub fn blend_records(
    r: &mut Rng,
    truth: &BlendTruth,
    resolved: bool,
    noise: &SievingNoise,
) -> Result<(Vec<crate::io::sieves::SieveRecord>, String, String), SolveError> {
    let classes = hidden_classes();
    let noise = *noise;
    let mut times = vec![0.0];
    times.extend_from_slice(&HIDDEN_TIMES_MIN);
    let (sel_a, br_a) = random_ore(r, false);
    let (mut sel_b, br_b) = random_ore(r, false);
    sel_b.a_per_min = sel_a.a_per_min * uniform(r, 0.4, 0.6);
    let mut text = String::new();
    describe_ore(&mut text, "ore.soft", &sel_a, &br_a);
    describe_ore(&mut text, "ore.hard", &sel_b, &br_b);
    let _ = writeln!(
        text,
        "[interaction]\ntheta = {:.6}\nbeta_hard_soft = {:.6}\n",
        truth.theta, truth.beta
    );
    let mut tests = String::new();
    let mut add_test = |id: &str, class: usize, composition: &str| {
        let _ = write!(
            tests,
            "[[test]]\nid = \"{id}\"\nfeed_top_mm = {}\nfeed_bottom_mm = {}\ncomposition = {{ {composition} }}\n\n",
            fmt_size(classes.upper_size_mm(class)),
            fmt_size(classes.lower_size_mm(class))
        );
    };
    let mut records = Vec::new();
    let ores = [("soft", sel_a, br_a), ("hard", sel_b, br_b)];
    for (name, s, b) in &ores {
        let model = ore_model(&classes, *s, *b).batch()?;
        for &class in &FEED_CLASSES[1..3] {
            let id = format!("{name}-{}", fmt_size(classes.lower_size_mm(class)));
            let w = model.solve(&mono_size_feed(&classes, class, 0.97), &times)?;
            records.extend(sample_records(&id, &classes, &times, &w, None, &noise, r));
            add_test(&id, class, &format!("{name} = 1.0"));
        }
    }
    let components: Vec<BlendComponent> = ores
        .iter()
        .map(|(n, s, b)| BlendComponent {
            name: n.to_string(),
            model: ore_model(&classes, *s, *b),
        })
        .collect();
    let mut interaction = crate::pbm::blend::Interaction::additive();
    interaction.theta = truth.theta;
    interaction.pair_excess.insert(
        crate::pbm::blend::Interaction::pair("soft", "hard"),
        truth.beta,
    );
    for share in [0.25, 0.5, 0.75] {
        let blend = Blend::new(components.clone(), vec![share, 1.0 - share])?;
        let class = FEED_CLASSES[1];
        let feed = mono_size_feed(&classes, class, 0.97);
        let p = blend.predict(&interaction, &[feed.clone(), feed], &times)?;
        let id = format!("blend-{:.0}", 100.0 * share);
        records.extend(sample_records(
            &id, &classes, &times, &p.total, None, &noise, r,
        ));
        if resolved {
            for (k, c) in components.iter().enumerate() {
                let own: Vec<Vec<f64>> = p.components[k]
                    .iter()
                    .map(|w| w.iter().map(|v| v / blend.shares[k]).collect())
                    .collect();
                records.extend(sample_records(
                    &id,
                    &classes,
                    &times,
                    &own,
                    Some(&c.name),
                    &noise,
                    r,
                ));
            }
        }
        add_test(
            &id,
            class,
            &format!("soft = {share}, hard = {}", 1.0 - share),
        );
    }
    Ok((records, tests, text))
}

/// A synthetic blend dataset (see [`blend_records`]) drawn with `seed`.
pub fn blend_dataset(
    seed: u64,
    truth: &BlendTruth,
    resolved: bool,
) -> Result<SyntheticDataset, SolveError> {
    let mut r = rng(seed);
    let (records, tests, text) = blend_records(&mut r, truth, resolved, &SievingNoise::default())?;
    let dataset_toml = format!(
        "name = \"synthetic-blends-{seed}\"\nsource = \"synthetic\"\ncitation = \"grindkin synth::hidden::blend_dataset, seed {seed}\"\n\n{tests}"
    );
    let truth_toml = format!("# Generated by grindkin synth::hidden::blend_dataset (seed {seed})\nseed = {seed}\n\n{text}");
    Ok(SyntheticDataset {
        dataset_toml,
        records,
        truth_toml,
        readme: format!(
            "# Synthetic blend study (seed {seed})\n\nSynthetic data: see truth.toml.\n"
        ),
    })
}

/// A dataset hiding `effect` (`None`: the clean control), drawn with `seed`.
pub fn hidden_effect_dataset(
    effect: Option<&dyn HiddenEffect>,
    seed: u64,
) -> Result<SyntheticDataset, SolveError> {
    hidden_effect_dataset_with_noise(effect, seed, &SievingNoise::default())
}

/// [`hidden_effect_dataset`] sieved with `noise` instead of the default. Every random
/// parameter is drawn before any sample is sieved, so the same `effect` and `seed` give
/// the same truth whatever the noise: with [`SievingNoise::none`] the files hold the
/// noise-free fractions of the noisy dataset (the noise level of a diagnosis test).
pub fn hidden_effect_dataset_with_noise(
    effect: Option<&dyn HiddenEffect>,
    seed: u64,
    noise: &SievingNoise,
) -> Result<SyntheticDataset, SolveError> {
    let classes = hidden_classes();
    let mut r = rng(seed);
    let noise = *noise;
    let mut times = vec![0.0];
    times.extend_from_slice(&HIDDEN_TIMES_MIN);
    let id = hidden_identifier(effect);
    let form = effect.and_then(|e| e.form());
    let (name, args) = match form {
        Some(f) => (
            format!("hidden-{id}-{f}-{seed}"),
            format!("--effect {id} --form {f} --seed {seed}"),
        ),
        None => (
            format!("hidden-{id}-{seed}"),
            format!("--effect {id} --seed {seed}"),
        ),
    };
    let mut toml = format!("name = \"{name}\"\nsource = \"synthetic\"\n");
    let _ = writeln!(
        toml,
        "citation = \"grindkin synth hidden {args}: synthetic data hiding the effect '{id}'\"\n",
    );
    let mut truth = format!(
        "# Generated by: grindkin synth hidden {args}\neffect = \"{id}\"\n{}seed = {seed}\n\n",
        form.map_or(String::new(), |f| format!("form = \"{f}\"\n"))
    );
    let mut records = Vec::new();
    let add_test = |toml: &mut String, id: &str, class: usize, composition: &str| {
        let _ = write!(
            toml,
            "[[test]]\nid = \"{id}\"\nfeed_top_mm = {}\nfeed_bottom_mm = {}\ncomposition = {{ {composition} }}\n\n",
            fmt_size(classes.upper_size_mm(class)),
            fmt_size(classes.lower_size_mm(class))
        );
    };
    let mut draw = HiddenDraw {
        rng: &mut r,
        classes: &classes,
    };
    let hidden = match effect {
        Some(e) => e.hide(&mut draw)?,
        None => control(&mut draw)?,
    };
    let (ore, model, parameters) = match hidden {
        Hidden::Blend(truth_interaction) => {
            let (records, tests, truth_text) =
                blend_records(&mut r, &truth_interaction, false, &noise)?;
            toml.push_str(&tests);
            truth.push_str(&truth_text);
            return Ok(SyntheticDataset {
                dataset_toml: toml,
                records,
                truth_toml: truth,
                readme: readme(id, &args, seed),
            });
        }
        Hidden::Ore {
            ore,
            model,
            parameters,
        } => (ore, model, parameters),
    };
    describe_ore(&mut truth, "ore", &ore.selection, &ore.breakage);
    if !parameters.is_empty() {
        let _ = writeln!(truth, "[effect_parameters]\n{parameters}");
    }
    for (k, &class) in FEED_CLASSES.iter().enumerate() {
        let id = format!("F{}", k + 1);
        let w = model.predict(&mono_size_feed(&classes, class, 0.97), &times)?;
        records.extend(sample_records(
            &id, &classes, &times, &w, None, &noise, &mut r,
        ));
        add_test(&mut toml, &id, class, "ore = 1.0");
    }
    Ok(SyntheticDataset {
        dataset_toml: toml,
        records,
        truth_toml: truth,
        readme: readme(id, &args, seed),
    })
}

/// The sieving noise of a dataset on the scale of a diagnosis: the RMSE [% passing] of
/// cumulative passing between the samples of `noisy` and the same samples of its
/// noise-free twin `clean` (the same effect and seed sieved with [`SievingNoise::none`],
/// see [`hidden_effect_dataset_with_noise`]).
///
/// It is taken over the points the fit and `grindkin diagnose` measure their RMSE on
/// ([`crate::fit::passing_rmse_pct`]): every ground product (time > 0) of every test, at
/// every sieve from the coarsest class holding feed material
/// ([`crate::sizes::first_feed_class`]) down to the finest sieve. A model that has
/// found the truth fits the noisy data with about this RMSE (a little less, by the
/// parameters it spends on the noise), so it is the yardstick of a diagnosis's final RMSE.
/// Only whole-sample analyses are compared (not component-resolved ones).
///
/// Errors if the two datasets do not hold the same tests, times and sieves.
pub fn noise_rmse_pct(noisy: &Dataset, clean: &Dataset) -> Result<f64, DataError> {
    let file = noisy.sieves.file.as_path();
    let mut sum_sq = 0.0;
    let mut n = 0usize;
    for a in &noisy.sieves.tests {
        let b = clean.sieves.test(&a.id).ok_or_else(|| {
            DataError::new(file, "the noise-free twin has no such test").in_test(&a.id)
        })?;
        if a.samples.len() != b.samples.len() {
            return Err(DataError::new(
                file,
                format!(
                    "{} samples here, {} in the noise-free twin",
                    a.samples.len(),
                    b.samples.len()
                ),
            )
            .in_test(&a.id));
        }
        let first = first_feed_class(&a.feed().fractions());
        for (sa, sb) in a.samples.iter().zip(&b.samples).skip(1) {
            if sa.time_min != sb.time_min || sa.sieves_mm != sb.sieves_mm {
                return Err(DataError::new(
                    file,
                    format!(
                        "the sample at {} min differs in time or sieves from the noise-free twin",
                        sa.time_min
                    ),
                )
                .in_test(&a.id)
                .at_line(sa.first_line));
            }
            let (fa, fb) = (sa.fractions(), sb.fractions());
            // Cumulative passing of the sieve under class s: the sum of the finer classes.
            let (mut pa, mut pb) = (0.0, 0.0);
            for s in (0..fa.len() - 1).rev() {
                pa += fa[s + 1];
                pb += fb[s + 1];
                if s >= first {
                    sum_sq += (100.0 * (pa - pb)).powi(2);
                    n += 1;
                }
            }
        }
    }
    if n == 0 {
        return Err(DataError::new(file, "no ground product to compare"));
    }
    Ok((sum_sq / n as f64).sqrt())
}

fn readme(id: &str, args: &str, seed: u64) -> String {
    format!(
        "# Synthetic dataset hiding `{id}` (seed {seed})\n\n\
         **Synthetic data**, generated by `grindkin synth hidden {args}` \
         (grindkin's `synth::hidden` module, Xoshiro256++ seed {seed}). The generating \
         parameters are in `truth.toml`. Sieving noise: 500 g samples, 2.5 % per screen, \
         0.02 g weighing error, 0.2-1.5 % sample losses.\n",
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::dataset::parse_dataset_spec;
    use crate::io::sieves::{parse_sieves, to_csv};
    use crate::synth::SievingNoise;
    use std::path::Path;

    /// A blend interaction drawn as the diagnosis's `blend_interaction` draws it (the
    /// effects themselves live above this layer; their generators are tested there).
    struct TestBlend;

    impl HiddenEffect for TestBlend {
        fn identifier(&self) -> &'static str {
            "test_blend"
        }
        fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
            Ok(Hidden::Blend(BlendTruth {
                theta: draw.uniform(1.5, 3.0),
                beta: draw.uniform(-0.8, -0.3),
            }))
        }
    }

    /// A fines-cushioned ore, with effect parameters in `truth.toml`.
    struct TestCushioning;

    impl HiddenEffect for TestCushioning {
        fn identifier(&self) -> &'static str {
            "test_cushioning"
        }
        fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
            let ore = draw.ore(false);
            let c = draw.uniform(2.0, 6.0);
            let system = ore.system(draw.classes())?;
            let model =
                crate::pbm::effects::CushionedGrinding::new(system, draw.classes(), c, 0.075)?;
            Ok(Hidden::Ore {
                ore,
                model: Box::new(model),
                parameters: format!("strength = {c:.6}\n"),
            })
        }
    }

    #[test]
    fn control_and_test_effects_make_readable_reproducible_datasets() {
        let effects: [Option<&dyn HiddenEffect>; 3] =
            [None, Some(&TestBlend), Some(&TestCushioning)];
        for effect in effects {
            let id = hidden_identifier(effect);
            let d = hidden_effect_dataset(effect, 3).unwrap();
            assert_eq!(d, hidden_effect_dataset(effect, 3).unwrap());
            let spec = parse_dataset_spec(Path::new("dataset.toml"), &d.dataset_toml).unwrap();
            let sieves = parse_sieves(Path::new("sieves.csv"), &to_csv(&d.records)).unwrap();
            assert_eq!(spec.tests.len(), sieves.tests.len());
            let truth: toml::Table =
                toml::from_str(&d.truth_toml).unwrap_or_else(|e| panic!("{id}: {e}"));
            assert_eq!(truth["effect"].as_str(), Some(id));
            assert_eq!(
                truth.contains_key("effect_parameters"),
                id == "test_cushioning",
                "{id}"
            );
        }
    }

    #[test]
    fn the_noise_rmse_is_zero_for_the_twin_itself_and_near_the_sieving_cv_otherwise() {
        let tmp = tempfile::tempdir().unwrap();
        let (noisy_dir, clean_dir) = (tmp.path().join("noisy"), tmp.path().join("clean"));
        hidden_effect_dataset(None, 5)
            .unwrap()
            .write(&noisy_dir, crate::io::atomic::Overwrite::Refuse)
            .unwrap();
        hidden_effect_dataset_with_noise(None, 5, &SievingNoise::none(500.0))
            .unwrap()
            .write(&clean_dir, crate::io::atomic::Overwrite::Refuse)
            .unwrap();
        let noisy = Dataset::load(&noisy_dir).unwrap();
        let clean = Dataset::load(&clean_dir).unwrap();
        assert_eq!(noise_rmse_pct(&clean, &clean).unwrap(), 0.0);
        // 2.5 % of the mass on a screen, a few screens holding most of it, losses: a few
        // tenths of a percent passing.
        let r = noise_rmse_pct(&noisy, &clean).unwrap();
        assert!((0.1..1.0).contains(&r), "{r}");
        // A dataset that is not the twin is refused.
        let other_dir = tmp.path().join("other");
        hidden_effect_dataset(Some(&TestBlend), 5)
            .unwrap()
            .write(&other_dir, crate::io::atomic::Overwrite::Refuse)
            .unwrap();
        let other = Dataset::load(&other_dir).unwrap();
        let e = noise_rmse_pct(&noisy, &other).unwrap_err().to_string();
        assert!(e.contains("no such test"), "{e}");
    }

    #[test]
    fn the_noise_free_twin_has_the_same_truth() {
        let effects: [&dyn HiddenEffect; 2] = [&TestCushioning, &TestBlend];
        for effect in effects.map(Some) {
            let noisy = hidden_effect_dataset(effect, 7).unwrap();
            let clean =
                hidden_effect_dataset_with_noise(effect, 7, &SievingNoise::none(500.0)).unwrap();
            assert_eq!(noisy.truth_toml, clean.truth_toml);
            assert_eq!(noisy.dataset_toml, clean.dataset_toml);
            assert_eq!(noisy.records.len(), clean.records.len());
            // Same samples, same sizes; the clean masses are the exact fractions of 500 g.
            let mut total = std::collections::BTreeMap::new();
            for (a, b) in noisy.records.iter().zip(&clean.records) {
                assert_eq!(
                    (&a.test, a.time_min, a.size_mm),
                    (&b.test, b.time_min, b.size_mm)
                );
                *total
                    .entry((b.test.clone(), b.time_min.to_bits()))
                    .or_insert(0.0) += b.retained_g;
                if b.retained_g > 50.0 {
                    assert!((a.retained_g / b.retained_g - 1.0).abs() < 0.15);
                }
            }
            assert!(total.values().all(|t: &f64| (t - 500.0).abs() < 1e-9));
        }
    }
}
