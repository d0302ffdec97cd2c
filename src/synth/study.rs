//! # Synthetic batch-test studies from known parameters
//!
//! A [`SyntheticStudy`] is a laboratory programme on paper: a sieve series, a set of
//! mono-sized feed classes, grinding times and the true parameters of a forward model.
//! It produces the sieve analyses that programme would give, with realistic sieving
//! errors ([`crate::synth::SievingNoise`]), either directly as [`FitData`] (coverage
//! studies, benchmarks) or as a dataset folder ([`crate::synth::SyntheticDataset`]) for
//! the command line. It answers the design question "would these tests determine the
//! parameters?" before a mill is run, and it is how the fitter's 95 % intervals are
//! checked (they must cover the truth in about 95 % of repeated studies).

use super::{rng, sample_records, Rng, SievingNoise, SyntheticDataset};
use crate::fit::data::{FitData, FitError, FitTest, ScreenWeights};
use crate::fit::model::{AustinModel, ForwardModel, Predictions};
use crate::io::sieves::SieveRecord;
use crate::sizes::{first_feed_class, mono_size_feed, SizeClasses};

/// A programme of mono-sized batch tests with known parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticStudy {
    /// Sieve classes of every test.
    pub classes: SizeClasses,
    /// Feed class of each test.
    pub feed_classes: Vec<usize>,
    /// Grinding times \[min\] (> 0, increasing), the same for every test.
    pub times_min: Vec<f64>,
    /// Share of each feed in its class (the rest is misplaced undersize) [-].
    pub purity: f64,
    /// The model that generates the data.
    pub model: AustinModel,
    /// Its true natural parameter values (model order).
    pub truth: Vec<f64>,
    /// Sieving errors.
    pub noise: SievingNoise,
}

impl SyntheticStudy {
    /// The thesis's programme (docs/theory.md §3): times 0.5, 1, 2, 5, 10, 15, 20, 25, 30 min.
    pub const THESIS_TIMES_MIN: [f64; 9] = [0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0];

    fn fit_data_shell(&self) -> FitData {
        let tests = self
            .feed_classes
            .iter()
            .enumerate()
            .map(|(k, &j)| {
                let feed = mono_size_feed(&self.classes, j, self.purity);
                FitTest {
                    id: format!("T{}", k + 1),
                    class_set: 0,
                    first_class: j,
                    feed,
                    feed_class: Some(j),
                    times_min: self.times_min.clone(),
                    observed: vec![vec![0.0; self.classes.n_classes()]; self.times_min.len()],
                    weights: ScreenWeights::default().resolve(&self.classes),
                    closure: vec![1.0; self.times_min.len()],
                    composition: Default::default(),
                }
            })
            .collect();
        FitData {
            name: "synthetic".into(),
            source: "synthetic study".into(),
            class_sets: vec![self.classes.clone()],
            reference: self.classes.clone(),
            tests,
            notes: Vec::new(),
        }
    }

    /// The true (noise-free) class fractions of every test at every time.
    pub fn truth_predictions(&self) -> Result<(FitData, Predictions), FitError> {
        let data = self.fit_data_shell();
        let mut ws = self.model.workspace(&data);
        let mut p = Predictions::for_data(&data);
        self.model
            .predict(&self.truth, &data, &mut ws, &mut p)
            .map_err(|e| FitError::Options(format!("the true parameters are invalid: {e}")))?;
        Ok((data, p))
    }

    /// The sieve records of the study with seed `seed` (feed at t = 0 included).
    pub fn records(&self, seed: u64) -> Result<Vec<SieveRecord>, FitError> {
        let (data, truth) = self.truth_predictions()?;
        let mut r: Rng = rng(seed);
        let mut out = Vec::new();
        for (k, t) in data.tests.iter().enumerate() {
            let mut times = vec![0.0];
            times.extend_from_slice(&t.times_min);
            let mut fractions = vec![t.feed.clone()];
            fractions.extend((0..t.n_times()).map(|l| truth.fractions(k, l).to_vec()));
            out.extend(sample_records(
                &t.id,
                &self.classes,
                &times,
                &fractions,
                None,
                &self.noise,
                &mut r,
            ));
        }
        Ok(out)
    }

    /// The study's noisy sieve analyses as fit data (default screen weights), seed `seed`.
    pub fn generate(&self, seed: u64) -> Result<FitData, FitError> {
        let records = self.records(seed)?;
        let mut data = self.fit_data_shell();
        let n = self.classes.n_classes();
        for t in &mut data.tests {
            let rows: Vec<&SieveRecord> = records.iter().filter(|r| r.test == t.id).collect();
            let sample = |time: f64| -> Vec<f64> {
                let masses: Vec<f64> = rows
                    .iter()
                    .filter(|r| r.time_min == time)
                    .map(|r| r.retained_g)
                    .collect();
                debug_assert_eq!(masses.len(), n);
                let total: f64 = masses.iter().sum();
                masses.iter().map(|m| m / total).collect()
            };
            t.feed = sample(0.0);
            t.first_class = first_feed_class(&t.feed);
            t.observed = t.times_min.iter().map(|&time| sample(time)).collect();
        }
        Ok(data)
    }

    /// The study as a dataset folder's files (`dataset.toml`, `sieves.csv`, `truth.toml`,
    /// `README.md`), seed `seed`.
    pub fn dataset(&self, name: &str, seed: u64) -> Result<SyntheticDataset, FitError> {
        let records = self.records(seed)?;
        let mut toml = format!(
            "name = \"{name}\"\nsource = \"synthetic\"\ncitation = \"grindkin synth::study \
             study, seed {seed}\"\n"
        );
        for (k, &j) in self.feed_classes.iter().enumerate() {
            toml.push_str(&format!(
                "\n[[test]]\nid = \"T{}\"\nfeed_top_mm = {}\nfeed_bottom_mm = {}\n",
                k + 1,
                self.classes.upper_size_mm(j),
                self.classes.lower_size_mm(j)
            ));
        }
        let data = self.fit_data_shell();
        let params = self.model.parameters(&data);
        let mut truth = String::from("# parameters that generated sieves.csv\n");
        for (p, v) in params.iter().zip(&self.truth) {
            truth.push_str(&format!("{} = {v}\n", p.name));
        }
        Ok(SyntheticDataset {
            dataset_toml: toml,
            records,
            truth_toml: truth,
            readme: format!(
                "# {name}\n\nSynthetic batch tests generated by `grindkin::synth::study` from \
                 the parameters in `truth.toml` ({}), seed {seed}, sieving noise {:?}.\n",
                self.model.describe(),
                self.noise
            ),
        })
    }
}
