//! # The data a fit is made to: batch tests as class fractions, with screen weights
//!
//! [`FitData`] is a dataset folder ([`crate::io::dataset::Dataset`]) turned into what the
//! estimators need: for every test its size classes (docs/theory.md §1 convention), the
//! measured feed (the initial condition of D1), the ground products at each time as class
//! fractions (each sample normalised to its own total, §1), the mono-sized feed class if
//! the test declares one (for the one-size-fraction method, D4/D7), and a weight per
//! screen ([`ScreenWeights`]).
//!
//! Checks made here, each a [`FitError`] naming the test: a test with only its feed
//! sieved; a test with no breakage; a declared feed class that is not a class of the
//! sieve series; too few ground distributions for a back-calculation (D8 needs at least
//! four, §4); all screen weights zero; a weight naming a screen the dataset does not have.

use crate::error::ModelError;
use crate::io::dataset::Dataset;
use crate::io::dataset::TestSpec;
use crate::sizes::{first_feed_class, fmt_size, SizeClasses};
use std::collections::BTreeMap;
use thiserror::Error;

/// Minimum change of cumulative passing \[fraction\] at some sieve between the feed and the
/// last ground product below which a test counts as showing no breakage (1 % passing:
/// about the repeatability of a sieve analysis).
pub const NO_BREAKAGE_PASSING_CHANGE: f64 = 0.01;

/// Minimum number of ground distributions at different times a back-calculation needs
/// (docs/theory.md §4).
pub const MIN_DISTRIBUTIONS: usize = 4;

/// Two tests' screens are the same screen when their apertures differ by at most this
/// share of the larger one (0.1 %: nominal apertures written to three digits, 1.18 and
/// 1.180 mm, are one screen; neighbouring screens of a sqrt(2) series differ by 41 %).
pub const SAME_SCREEN_SHARE: f64 = 1e-3;

/// Why a fit cannot be made or failed.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum FitError {
    /// A problem with one test of the dataset.
    #[error("{file}: test '{test}': {message}")]
    Test {
        /// The file or folder the test comes from.
        file: String,
        /// The test id.
        test: String,
        /// What is wrong.
        message: String,
    },
    /// A problem with the dataset as a whole.
    #[error("{file}: {message}")]
    Dataset {
        /// The dataset folder or file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// Every screen of every test has weight zero.
    #[error(
        "all screen weights are zero: nothing is left to fit (check [fit] screen_weights in \
         dataset.toml and --weight; weight 0 drops a screen)"
    )]
    AllWeightsZero,
    /// The one-size-fraction method was asked for but no test has a mono-sized feed.
    #[error(
        "{file}: the one-size-fraction method needs tests of mono-sized feeds, but no test \
         declares one (feed_top_mm and feed_bottom_mm in dataset.toml); use --method backcalc"
    )]
    NoMonoSizedFeeds {
        /// The dataset folder.
        file: String,
    },
    /// A parameter specification or option is invalid (unknown name, value out of bounds).
    #[error("fit options: {0}")]
    Options(String),
    /// The model is invalid for the data.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The model could not be evaluated at the starting point of the fit.
    #[error("the model cannot be evaluated at the starting point: {0}")]
    StartFailed(String),
}

/// Per-screen weights of an objective: how much each screen's residual counts.
///
/// Defaults (documented in `docs/fit.md`): every sieve 1, the pan
/// [`ScreenWeights::DEFAULT_PAN`] = 0.5. The pan is the least reliable "screen": it
/// collects the dust and fines lost or stuck in the meshes, and after normalisation it
/// carries the closure error of the whole sample. Near-empty screens are down-weighted by
/// the objective's floor (see [`crate::fit::objective::Objective`]), not here.
/// Overrides are `(size_mm, weight)` pairs, size 0 meaning the pan; later pairs win (the
/// command line's over the dataset's). Weight 0 drops a screen.
#[derive(Debug, Clone, PartialEq)]
pub struct ScreenWeights {
    /// Weight of every sieve not overridden.
    pub default_sieve: f64,
    /// Weight of the pan unless overridden.
    pub default_pan: f64,
    /// `(size_mm, weight)` overrides, 0 mm = pan.
    pub overrides: Vec<(f64, f64)>,
}

impl Default for ScreenWeights {
    fn default() -> Self {
        Self {
            default_sieve: 1.0,
            default_pan: Self::DEFAULT_PAN,
            overrides: Vec::new(),
        }
    }
}

impl ScreenWeights {
    /// Default weight of the pan.
    pub const DEFAULT_PAN: f64 = 0.5;

    /// Defaults plus the overrides of `dataset.toml`'s `[fit] screen_weights`.
    pub fn from_dataset(dataset: &Dataset) -> Self {
        Self {
            overrides: dataset
                .spec
                .fit
                .screen_weights
                .iter()
                .map(|p| (p[0], p[1]))
                .collect(),
            ..Self::default()
        }
    }

    /// Adds overrides (e.g. from the command line) that take precedence.
    pub fn with_overrides(mut self, more: &[(f64, f64)]) -> Self {
        self.overrides.extend_from_slice(more);
        self
    }

    fn check(&self) -> Result<(), FitError> {
        for &(s, w) in &self.overrides {
            if !(s.is_finite() && s >= 0.0 && w.is_finite() && w >= 0.0) {
                return Err(FitError::Options(format!(
                    "screen weight {w} for {s} mm: sizes and weights must be finite and >= 0"
                )));
            }
        }
        for w in [self.default_sieve, self.default_pan] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(FitError::Options(format!(
                    "default screen weight {w} must be finite and >= 0"
                )));
            }
        }
        Ok(())
    }

    /// The weight of each class of `classes` (the screen a class is retained on; pan last).
    pub fn resolve(&self, classes: &SizeClasses) -> Vec<f64> {
        (0..classes.n_classes())
            .map(|k| {
                let size = classes.lower_size_mm(k);
                let mut w = if k == classes.pan() {
                    self.default_pan
                } else {
                    self.default_sieve
                };
                for &(s, v) in &self.overrides {
                    if same_screen(s, size) {
                        w = v;
                    }
                }
                w
            })
            .collect()
    }
}

fn same_screen(a: f64, b: f64) -> bool {
    if a == 0.0 || b == 0.0 {
        a == b
    } else {
        (a - b).abs() <= SAME_SCREEN_SHARE * a.max(b)
    }
}

/// One batch test prepared for fitting.
#[derive(Debug, Clone, PartialEq)]
pub struct FitTest {
    /// Test id.
    pub id: String,
    /// Index of the test's size classes in [`FitData::class_sets`].
    pub class_set: usize,
    /// Measured feed as class fractions (pan last): the initial condition of D1.
    pub feed: Vec<f64>,
    /// Class of the mono-sized feed, if the test declares one.
    pub feed_class: Option<usize>,
    /// Grinding times of the ground products \[min\], increasing, all > 0.
    pub times_min: Vec<f64>,
    /// Measured class fractions of each ground product (pan last).
    pub observed: Vec<Vec<f64>>,
    /// Weight of each class's screen (pan last); 0 drops it.
    pub weights: Vec<f64>,
    /// First class holding feed material ([`first_feed_class`]). Classes above it hold
    /// (next to) nothing at every time in a batch grind (nothing breaks upwards), so they
    /// carry no information and are left out of residuals and degrees of freedom.
    pub first_class: usize,
    /// Sample total / feed total of each ground product (sieving closure).
    pub closure: Vec<f64>,
    /// Mass fraction of each ore in the feed (one entry = 1 for a pure ore; blends for
    /// models of blend interactions).
    pub composition: BTreeMap<String, f64>,
}

impl FitTest {
    /// Number of ground products.
    pub fn n_times(&self) -> usize {
        self.times_min.len()
    }
}

/// A dataset prepared for fitting.
#[derive(Debug, Clone, PartialEq)]
pub struct FitData {
    /// Dataset name.
    pub name: String,
    /// The dataset folder (for messages).
    pub source: String,
    /// The distinct size-class sets of the tests (most datasets have one).
    pub class_sets: Vec<SizeClasses>,
    /// All sieves of all tests, merged: the classes a fitted model is written on.
    pub reference: SizeClasses,
    /// The tests.
    pub tests: Vec<FitTest>,
    /// Notes on what was left out (other ores, blends) or adjusted.
    pub notes: Vec<String>,
}

impl FitData {
    /// Prepares the pure-ore tests of `dataset`. If the dataset holds tests of several
    /// ores, `ore` picks one (an error otherwise); blend tests are left out with a note.
    pub fn from_dataset(
        dataset: &Dataset,
        weights: &ScreenWeights,
        ore: Option<&str>,
    ) -> Result<Self, FitError> {
        weights.check()?;
        let source = dataset.dir.display().to_string();
        let mut notes = Vec::new();
        let ores: Vec<&str> = {
            let mut v: Vec<&str> = dataset
                .spec
                .tests
                .iter()
                .filter_map(|t| t.pure_ore())
                .collect();
            v.sort_unstable();
            v.dedup();
            v
        };
        let chosen = match ore {
            Some(o) => {
                if !ores.contains(&o) {
                    return Err(FitError::Dataset {
                        file: source,
                        message: format!(
                            "no pure test of ore '{o}'; the dataset's ores are {ores:?}"
                        ),
                    });
                }
                o.to_string()
            }
            None => match ores.as_slice() {
                [one] => one.to_string(),
                [] => {
                    return Err(FitError::Dataset {
                        file: source,
                        message: "every test is a blend; fitting needs tests of one ore".into(),
                    })
                }
                many => {
                    return Err(FitError::Dataset {
                        file: source,
                        message: format!(
                        "the dataset holds tests of several ores {many:?}; choose one with --ore"
                    ),
                    })
                }
            },
        };
        let blends = dataset.spec.tests.iter().filter(|t| t.is_blend()).count();
        if blends > 0 {
            notes.push(format!(
                "{blends} blend test(s) left out (fit pure ores only)"
            ));
        }
        let others = dataset
            .spec
            .tests
            .iter()
            .filter(|t| t.pure_ore().is_some_and(|o| o != chosen))
            .count();
        if others > 0 {
            notes.push(format!(
                "{others} test(s) of other ores left out; fitting ore '{chosen}'"
            ));
        }

        let mut data = Self::from_dataset_where(dataset, weights, &|spec| {
            spec.pure_ore() == Some(chosen.as_str())
        })?;
        notes.append(&mut data.notes);
        data.notes = notes;
        Ok(data)
    }

    /// Prepares the tests of `dataset` for which `select` is true (any composition:
    /// blend models select blends too).
    pub fn from_dataset_where(
        dataset: &Dataset,
        weights: &ScreenWeights,
        select: &dyn Fn(&TestSpec) -> bool,
    ) -> Result<Self, FitError> {
        weights.check()?;
        let source = dataset.dir.display().to_string();
        let mut class_sets: Vec<SizeClasses> = Vec::new();
        let mut tests = Vec::new();
        for t in dataset.tests() {
            if !select(t.spec) {
                continue;
            }
            let id = t.spec.id.clone();
            let err = |message: String| FitError::Test {
                file: source.clone(),
                test: id.clone(),
                message,
            };
            let sieves = t.sieves.sieves_mm().to_vec();
            // A mono-sized feed on the coarsest sieve gives the top class its true upper
            // size; otherwise the sqrt(2) default of docs/theory.md §3 applies.
            let classes = match (t.spec.feed_top_mm, t.spec.feed_bottom_mm) {
                (Some(top), Some(bottom))
                    if same_screen(bottom, sieves[0]) && top > sieves[0] * (1.0 + 1e-3) =>
                {
                    SizeClasses::with_top(sieves, top)
                }
                _ => SizeClasses::new(sieves),
            }
            .map_err(|e| err(e.to_string()))?;
            let feed_class = match (t.spec.feed_top_mm, t.spec.feed_bottom_mm) {
                (Some(top), Some(bottom)) => Some(
                    if bottom == 0.0 {
                        None
                    } else {
                        classes.class_between(top, bottom)
                    }
                    .ok_or_else(|| {
                        err(format!(
                            "the declared feed class -{}+{} mm is not a class of its sieve \
                             series ({classes})",
                            fmt_size(top),
                            fmt_size(bottom)
                        ))
                    })?,
                ),
                _ => None,
            };
            let samples = &t.sieves.samples;
            if samples[0].time_min != 0.0 {
                return Err(err("has no feed analysis at t = 0".into()));
            }
            if samples.len() < 2 {
                return Err(err(
                    "only the feed (t = 0) was sieved: too few times; a batch test needs at \
                     least one ground product"
                        .into(),
                ));
            }
            let feed = samples[0].fractions();
            let first_class = first_feed_class(&feed);
            let times_min: Vec<f64> = samples[1..].iter().map(|s| s.time_min).collect();
            let observed: Vec<Vec<f64>> = samples[1..].iter().map(|s| s.fractions()).collect();
            let last = observed.last().expect("at least one ground product");
            let change = classes
                .cumulative_passing(last)
                .iter()
                .zip(classes.cumulative_passing(&feed))
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if change < NO_BREAKAGE_PASSING_CHANGE {
                return Err(err(format!(
                    "shows no breakage: after {} min no sieve's cumulative passing changed by \
                     more than {:.2} % (largest change {:.3} %); check the times and that the \
                     mill ran",
                    times_min.last().expect("non-empty"),
                    100.0 * NO_BREAKAGE_PASSING_CHANGE,
                    100.0 * change
                )));
            }
            let class_set = match class_sets.iter().position(|c| *c == classes) {
                Some(k) => k,
                None => {
                    class_sets.push(classes.clone());
                    class_sets.len() - 1
                }
            };
            let weights = weights.resolve(&classes);
            tests.push(FitTest {
                id,
                class_set,
                feed,
                feed_class,
                times_min,
                observed,
                weights,
                first_class,
                closure: t.sieves.closure[1..].to_vec(),
                composition: t.spec.composition.clone(),
            });
        }
        if tests.is_empty() {
            return Err(FitError::Dataset {
                file: source,
                message: "no test is selected for fitting".into(),
            });
        }
        for &(s, _) in &weights.overrides {
            let known = class_sets
                .iter()
                .any(|c| s == 0.0 || c.sieves_mm().iter().any(|&x| same_screen(x, s)));
            if !known {
                return Err(FitError::Options(format!(
                    "a screen weight is given for {} mm, but no test has that sieve",
                    fmt_size(s)
                )));
            }
        }
        let reference = merged_classes(&class_sets)?;
        let data = Self {
            name: dataset.spec.name.clone(),
            source,
            class_sets,
            reference,
            tests,
            notes: Vec::new(),
        };
        data.check_weights()?;
        Ok(data)
    }

    /// Builds fit data directly (synthetic studies, tests). Checks dimensions and weights.
    pub fn new(
        name: &str,
        class_sets: Vec<SizeClasses>,
        tests: Vec<FitTest>,
    ) -> Result<Self, FitError> {
        for t in &tests {
            let err = |message: String| FitError::Test {
                file: name.to_string(),
                test: t.id.clone(),
                message,
            };
            let c = class_sets
                .get(t.class_set)
                .ok_or_else(|| err(format!("class set {} does not exist", t.class_set)))?;
            let n = c.n_classes();
            if t.feed.len() != n || t.weights.len() != n || t.observed.iter().any(|o| o.len() != n)
            {
                return Err(err(format!("class vectors must have {n} entries")));
            }
            if t.times_min.is_empty() || t.times_min.len() != t.observed.len() {
                return Err(err(
                    "too few times: needs at least one ground product".into()
                ));
            }
            if t.times_min.iter().any(|&x| !(x.is_finite() && x > 0.0))
                || t.times_min.windows(2).any(|w| w[1] <= w[0])
            {
                return Err(err(format!(
                    "grinding times {:?} must be positive and increasing",
                    t.times_min
                )));
            }
        }
        let reference = merged_classes(&class_sets)?;
        let data = Self {
            name: name.into(),
            source: name.into(),
            class_sets,
            reference,
            tests,
            notes: Vec::new(),
        };
        data.check_weights()?;
        Ok(data)
    }

    fn check_weights(&self) -> Result<(), FitError> {
        let any = self
            .tests
            .iter()
            .any(|t| t.weights[t.first_class..].iter().any(|&w| w > 0.0));
        if any {
            Ok(())
        } else {
            Err(FitError::AllWeightsZero)
        }
    }

    /// The size classes of test `k`.
    pub fn classes(&self, k: usize) -> &SizeClasses {
        &self.class_sets[self.tests[k].class_set]
    }

    /// Number of ground distributions over all tests.
    pub fn n_distributions(&self) -> usize {
        self.tests.iter().map(FitTest::n_times).sum()
    }

    /// The distinct grinding times of all tests \[min\], increasing.
    pub fn distinct_times_min(&self) -> Vec<f64> {
        let mut times: Vec<f64> = self
            .tests
            .iter()
            .flat_map(|t| t.times_min.iter().copied())
            .collect();
        times.sort_by(f64::total_cmp);
        times.dedup();
        times
    }

    /// Checks there are enough distributions for a back-calculation (D8, §4).
    pub fn check_for_backcalc(&self) -> Result<(), FitError> {
        let times = self.distinct_times_min();
        if times.len() < MIN_DISTRIBUTIONS {
            return Err(FitError::Dataset {
                file: self.source.clone(),
                message: format!(
                    "too few times: a back-calculation needs ground products at at least \
                     {MIN_DISTRIBUTIONS} different times (docs/theory.md §4), found {times:?} min"
                ),
            });
        }
        Ok(())
    }
}

/// The union of several sieve series (and the largest top size).
fn merged_classes(sets: &[SizeClasses]) -> Result<SizeClasses, ModelError> {
    let mut sieves: Vec<f64> = sets.iter().flat_map(|c| c.sieves_mm().to_vec()).collect();
    sieves.sort_by(|a, b| b.total_cmp(a));
    sieves.dedup_by(|a, b| same_screen(*a, *b));
    let top = sets.iter().map(SizeClasses::top_mm).fold(0.0, f64::max);
    if sets.len() == 1 {
        return Ok(sets[0].clone());
    }
    let default_top = sieves[0] * std::f64::consts::SQRT_2;
    if top > sieves[0] && (top - default_top).abs() > 1e-9 {
        SizeClasses::with_top(sieves, top)
    } else {
        SizeClasses::new(sieves)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_resolve_with_overrides_in_order() {
        let c = SizeClasses::new(vec![2.36, 1.70, 1.18]).unwrap();
        let w = ScreenWeights::default().resolve(&c);
        assert_eq!(w, vec![1.0, 1.0, 1.0, 0.5]);
        let w = ScreenWeights::default()
            .with_overrides(&[(1.7, 0.0), (0.0, 1.0), (1.70, 2.0)])
            .resolve(&c);
        assert_eq!(w, vec![1.0, 2.0, 1.0, 1.0]);
    }

    #[test]
    fn merged_classes_take_every_sieve() {
        let a = SizeClasses::new(vec![3.35, 2.36, 1.70]).unwrap();
        let b = SizeClasses::new(vec![2.36, 1.70, 1.18]).unwrap();
        let m = merged_classes(&[a, b]).unwrap();
        assert_eq!(m.sieves_mm(), &[3.35, 2.36, 1.70, 1.18]);
    }
}
