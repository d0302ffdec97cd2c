//! # Synthetic and reconstructed sieve data
//!
//! Where raw sieve analyses were never published, grindkin rebuilds them from published
//! parameters, and its tests need data from known parameters. This module turns
//! noise-free model fractions into realistic laboratory sieve analyses:
//!
//! - [`SievingNoise`]: a sample of `sample_mass_g` is sieved; each sieve's mass carries a
//!   relative error (default CV 2.5 %, the 2-3 % of routine sieving) that moves mass
//!   between screens without changing the total, plus a small absolute error (balance and
//!   brushing, default 0.02 g); each sample loses a random 0.2-1.5 % of its mass (dust and
//!   sieve blinding), taken mostly from the fines; masses are rounded to the balance
//!   resolution (0.01 g).
//! - [`SyntheticDataset`]: a complete dataset folder (`dataset.toml`, `sieves.csv`,
//!   `truth.toml` with the generating parameters, `README.md` saying how it was made).
//! - [`recipes`]: the bundled `ore-data/` sets.
//! - [`hidden`]: datasets hiding one physical effect of docs/theory.md §6, for `diagnose`.
//! - [`forms`]: the same effects in other published formulations (and one effect outside
//!   the list), for judging `diagnose` on data it was not built on.
//! - [`study`]: a programme of mono-sized batch tests from known parameters of a forward
//!   model (coverage studies, benchmarks, design questions).
//!
//! Every generator takes a seed and uses the portable Xoshiro256++ generator, so a seed
//! reproduces the same files on every machine.

pub mod forms;
pub mod hidden;
pub mod recipes;
pub mod study;

use crate::io::atomic::Overwrite;
use crate::io::output::{write_folder, OutputError, OutputFolder, OutputOptions, Report};
use crate::io::sieves::{to_csv, SieveRecord};
use crate::sizes::SizeClasses;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use std::path::Path;

/// The random generator of all grindkin generators (portable across platforms).
pub type Rng = Xoshiro256PlusPlus;

/// A seeded generator.
pub fn rng(seed: u64) -> Rng {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// Errors of the sieving process.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SievingNoise {
    /// Mass of the sample sieved \[g\].
    pub sample_mass_g: f64,
    /// Relative standard deviation of the mass on each sieve before the sample is closed
    /// to its total [-]. A screen holding a share `w` ends with a relative error of about
    /// `relative_sd * sqrt((1 - w)^2 + sum_(j != i) w_j^2)`: the full value on minor
    /// screens, less on a screen holding most of the sample.
    pub relative_sd: f64,
    /// Absolute standard deviation of each weighed mass \[g\].
    pub absolute_sd_g: f64,
    /// Range of the fraction of a sample lost in handling [-].
    pub loss_fraction: (f64, f64),
    /// Balance resolution \[g\].
    pub resolution_g: f64,
}

impl Default for SievingNoise {
    fn default() -> Self {
        Self {
            sample_mass_g: 500.0,
            relative_sd: 0.025,
            absolute_sd_g: 0.02,
            loss_fraction: (0.002, 0.015),
            resolution_g: 0.01,
        }
    }
}

impl SievingNoise {
    /// No noise at all (exact masses, no losses, no rounding): for checks.
    pub fn none(sample_mass_g: f64) -> Self {
        Self {
            sample_mass_g,
            relative_sd: 0.0,
            absolute_sd_g: 0.0,
            loss_fraction: (0.0, 0.0),
            resolution_g: 0.0,
        }
    }

    /// Sieves a sample whose true class fractions are `fractions` (pan last); returns
    /// the weighed masses \[g\] per class.
    pub fn sieve(&self, fractions: &[f64], rng: &mut Rng) -> Vec<f64> {
        let n = fractions.len();
        let standard = Normal::new(0.0, 1.0).expect("unit normal");
        let loss = if self.loss_fraction.1 > self.loss_fraction.0 {
            rng.random_range(self.loss_fraction.0..self.loss_fraction.1)
        } else {
            self.loss_fraction.0
        };
        // Losses come mostly from the fines: half in proportion to mass, half weighted
        // towards the finest classes (dust, fines stuck in the mesh).
        let fine_weight: Vec<f64> = (0..n).map(|k| fractions[k] * (k + 1) as f64).collect();
        let fine_total: f64 = fine_weight.iter().sum::<f64>().max(f64::MIN_POSITIVE);
        // Sieving errors move mass between screens; the sample total is only changed by
        // the losses. Relative errors per screen, then rescaled to the sample mass.
        let shares: Vec<f64> = fractions
            .iter()
            .map(|&w| (w * (1.0 + self.relative_sd * standard.sample(rng))).max(0.0))
            .collect();
        let share_total: f64 = shares.iter().sum::<f64>().max(f64::MIN_POSITIVE);
        (0..n)
            .map(|k| {
                let sieved = self.sample_mass_g * shares[k] / share_total;
                let lost = self.sample_mass_g
                    * loss
                    * (0.5 * fractions[k] + 0.5 * fine_weight[k] / fine_total);
                let m = (sieved - lost + self.absolute_sd_g * standard.sample(rng)).max(0.0);
                if self.resolution_g > 0.0 {
                    (m / self.resolution_g).round() * self.resolution_g
                } else {
                    m
                }
            })
            .collect()
    }
}

/// Sieve records of one test: the noisy analysis of each time's true fractions.
/// `truth[k]` are the class fractions at `times_min[k]` (time 0 is the feed).
pub fn sample_records(
    test_id: &str,
    classes: &SizeClasses,
    times_min: &[f64],
    truth: &[Vec<f64>],
    component: Option<&str>,
    noise: &SievingNoise,
    rng: &mut Rng,
) -> Vec<SieveRecord> {
    let mut records = Vec::new();
    for (&t, fractions) in times_min.iter().zip(truth) {
        let masses = noise.sieve(fractions, rng);
        for (k, m) in masses.into_iter().enumerate() {
            records.push(SieveRecord {
                test: test_id.to_string(),
                time_min: t,
                size_mm: classes.lower_size_mm(k),
                retained_g: m,
                component: component.map(str::to_string),
            });
        }
    }
    records
}

/// A generated dataset folder.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticDataset {
    /// `dataset.toml` text.
    pub dataset_toml: String,
    /// Rows of `sieves.csv`.
    pub records: Vec<SieveRecord>,
    /// `truth.toml`: the parameters that generated the data.
    pub truth_toml: String,
    /// `README.md`: what the data are, how they were made, how to regenerate them.
    pub readme: String,
}

impl SyntheticDataset {
    /// Writes the four files into `dir` as one unit ([`crate::io::output`]). A folder
    /// that exists is regenerated only with [`Overwrite::Replace`] (`--force`): a
    /// dataset is an input of the other commands.
    pub fn write(&self, dir: &Path, overwrite: Overwrite) -> Result<(), OutputError> {
        let options = OutputOptions {
            refresh_needs_force: true,
            ..OutputOptions::new("synth", overwrite == Overwrite::Replace)
        };
        write_folder(dir, options, self).map(|_| ())
    }
}

impl Report for SyntheticDataset {
    fn write_into(&self, out: &mut OutputFolder) -> Result<(), OutputError> {
        out.write("dataset.toml", self.dataset_toml.as_bytes())?;
        out.write("sieves.csv", to_csv(&self.records).as_bytes())?;
        out.write("truth.toml", self.truth_toml.as_bytes())?;
        out.write("README.md", self.readme.as_bytes())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sizes::mono_size_feed;

    #[test]
    fn sieving_noise_has_the_stated_spread_and_losses() {
        let noise = SievingNoise {
            absolute_sd_g: 0.0,
            resolution_g: 0.0,
            loss_fraction: (0.0, 0.0),
            ..Default::default()
        };
        let mut r = rng(1);
        let f = [0.5, 0.3, 0.2];
        let samples: Vec<Vec<f64>> = (0..4000).map(|_| noise.sieve(&f, &mut r)).collect();
        let mean: f64 = samples.iter().map(|s| s[0]).sum::<f64>() / 4000.0;
        let sd = (samples.iter().map(|s| (s[0] - mean).powi(2)).sum::<f64>() / 3999.0).sqrt();
        assert!((mean / 250.0 - 1.0).abs() < 0.003, "mean {mean}");
        // Rescaling to the sample mass removes part of the spread of a dominant screen:
        // relative sd = cv sqrt((1 - w)^2 + sum_(j != i) w_j^2) = 0.616 cv for w = 0.5 here,
        // and 0.99 cv for the 20 % screen.
        let cv = sd / 250.0;
        assert!((0.0135..0.0175).contains(&cv), "cv {cv}");
        let third: f64 = samples.iter().map(|s| s[2]).sum::<f64>() / 4000.0;
        let sd3 = (samples.iter().map(|s| (s[2] - third).powi(2)).sum::<f64>() / 3999.0).sqrt();
        assert!(
            (0.0225..0.027).contains(&(sd3 / 100.0)),
            "cv of the 20 % class {}",
            sd3 / 100.0
        );
        let lossy = SievingNoise {
            relative_sd: 0.0,
            absolute_sd_g: 0.0,
            resolution_g: 0.0,
            ..Default::default()
        };
        for _ in 0..100 {
            let total: f64 = lossy.sieve(&f, &mut r).iter().sum();
            assert!((485.0..=499.0).contains(&total), "total {total}");
        }
    }

    #[test]
    fn seeds_reproduce_and_feeds_are_distributions() {
        let c = SizeClasses::new(vec![2.36, 1.70, 1.18, 0.85]).unwrap();
        let feed = mono_size_feed(&c, 1, 0.97);
        assert!((feed.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert_eq!(feed[0], 0.0);
        assert!((feed[2] - 0.024).abs() < 1e-12);
        let a = sample_records(
            "T",
            &c,
            &[0.0],
            std::slice::from_ref(&feed),
            None,
            &SievingNoise::default(),
            &mut rng(5),
        );
        let b = sample_records(
            "T",
            &c,
            &[0.0],
            &[feed],
            None,
            &SievingNoise::default(),
            &mut rng(5),
        );
        assert_eq!(a, b);
        assert_eq!(a.len(), 5);
        assert_eq!(a[4].size_mm, 0.0);
    }
}
