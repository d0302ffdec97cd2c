//! # Physical effects beyond first-order, normalisable grinding (docs/theory.md §6)
//!
//! Forward models of the effects a simple first-order model misses, each as a
//! [`GrindingModel`]: a batch model that predicts class fractions at given times from a
//! feed. The plain first-order model (D1) is [`FirstOrder`]; the others extend it:
//!
//! | identifier | model | solved by |
//! |---|---|---|
//! | `fines_cushioning` | [`CushionedGrinding`]: `S_i(t) = S_i / (1 + c F(t))`, `F` the fraction passing a fines size | general integrator (state-dependent rates) |
//! | `strength_distribution` | [`TwoStrengthGrinding`]: each class holds a weak share `f` breaking `rho` times faster than the strong rest, initial mean rate kept | two exact linear solves |
//! | `chipping` | [`ChippingGrinding`]: every class also loses mass at rate `k_c` as chips that go straight into the classes below a chip size | exact (an augmented linear system) |
//! | a common time factor `kappa(t)` (§6.1 (c)) | [`FalseTimeGrinding`]: every rate times `kappa(t)`, e.g. the relaxation [`relaxing_false_time_min`] | exact, D1 at the false time `theta(t)` (docs/theory.md §2.5) |
//! | a distribution of strength (§6.2 (a), (c)) | [`MixtureGrinding`]: populations whose rates are multiples of the base rates, progeny inheriting their parent's population, e.g. [`gamma_rate_multipliers`] | one exact linear solve per population |
//!
//! `non_normalizable_breakage` and `coarse_abnormal_breakage` are parameters of D6
//! (`delta`) and D5 (`mu`, `Lambda`) and need no new kinetics; `blend_interaction` is in
//! [`crate::pbm::blend`].

use crate::error::{ModelError, SolveError};
use crate::pbm::batch::BatchGrinding;
use crate::pbm::breakage::BreakageMatrix;
use crate::pbm::integrate::{integrate, IntegratorSettings};
use crate::pbm::kinetics::{SelectionRates, VariableRateGrinding};
use crate::sizes::SizeClasses;

/// A batch grinding model that predicts class fractions (pan last) at `times_min` from a
/// feed (class fractions summing to 1).
pub trait GrindingModel {
    /// Class fractions at each time.
    fn predict(&self, feed: &[f64], times_min: &[f64]) -> Result<Vec<Vec<f64>>, SolveError>;
}

/// The first-order linear model D1 (the baseline).
#[derive(Debug, Clone)]
pub struct FirstOrder(pub BatchGrinding);

impl GrindingModel for FirstOrder {
    fn predict(&self, feed: &[f64], times_min: &[f64]) -> Result<Vec<Vec<f64>>, SolveError> {
        self.0.solve(feed, times_min)
    }
}

/// Fines cushioning: accumulating fines absorb impact energy and slow all breakage,
/// `S_i(t) = S_i / (1 + c F(t))` with `F(t)` the fraction of the charge finer than the
/// fines size (a sieve of the classes).
#[derive(Debug, Clone)]
pub struct CushionedGrinding {
    base: BatchGrinding,
    /// Cushioning strength `c` [-] (0: no effect).
    pub strength: f64,
    /// First class counted as fines: everything in it and below passes the fines sieve.
    pub fines_class: usize,
    /// Integrator settings.
    pub settings: IntegratorSettings,
}

impl CushionedGrinding {
    /// Cushioning with strength `strength` of fines passing the sieve `fines_size_mm`
    /// (which must be one of the sieves of `classes`).
    pub fn new(
        base: BatchGrinding,
        classes: &SizeClasses,
        strength: f64,
        fines_size_mm: f64,
    ) -> Result<Self, ModelError> {
        if !(strength.is_finite() && strength >= 0.0) {
            return Err(ModelError::Selection(format!(
                "fines cushioning strength c = {strength} must be >= 0"
            )));
        }
        let sieve = classes
            .sieves_mm()
            .iter()
            .position(|&s| (s - fines_size_mm).abs() <= 1e-6 * s)
            .ok_or_else(|| {
                ModelError::Sizes(format!(
                    "the fines size {fines_size_mm} mm is not one of the sieves"
                ))
            })?;
        Ok(Self {
            base,
            strength,
            fines_class: sieve + 1,
            settings: IntegratorSettings::default(),
        })
    }
}

#[derive(Debug, Clone)]
struct CushionedRates {
    rates: Vec<f64>,
    strength: f64,
    fines_class: usize,
}

impl SelectionRates for CushionedRates {
    fn selection_rates(&self, _time_min: f64, state: &[f64], rates: &mut [f64]) {
        let total: f64 = state.iter().sum();
        let fines: f64 = state[self.fines_class..].iter().sum();
        let f = if total > 0.0 {
            (fines / total).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let factor = 1.0 / (1.0 + self.strength * f);
        for (r, s) in rates.iter_mut().zip(&self.rates) {
            *r = s * factor;
        }
    }
}

impl GrindingModel for CushionedGrinding {
    fn predict(&self, feed: &[f64], times_min: &[f64]) -> Result<Vec<Vec<f64>>, SolveError> {
        if self.strength == 0.0 {
            return self.base.solve(feed, times_min);
        }
        let kinetics = VariableRateGrinding::new(
            self.base.breakage().clone(),
            CushionedRates {
                rates: self.base.selection_rates().to_vec(),
                strength: self.strength,
                fines_class: self.fines_class,
            },
        );
        Ok(integrate(&kinetics, feed, times_min, &self.settings)?.states)
    }
}

/// A distribution of particle strength: a share `weak_fraction` of every class breaks
/// `rate_ratio` times faster than the rest, and the progeny inherit the same split.
/// Rates are scaled so the initial mean rate equals the base `S_i`:
/// `f m_w + (1 - f) m_s = 1`, `m_w = rho m_s`. The top-class first-order plot then shows
/// two slopes.
#[derive(Debug, Clone)]
pub struct TwoStrengthGrinding {
    populations: MixtureGrinding,
    /// Share of weak particles [-], in (0, 1).
    pub weak_fraction: f64,
    /// Ratio of weak to strong rates [-], >= 1.
    pub rate_ratio: f64,
}

impl TwoStrengthGrinding {
    /// The two-population model around `base`.
    pub fn new(
        base: &BatchGrinding,
        weak_fraction: f64,
        rate_ratio: f64,
    ) -> Result<Self, ModelError> {
        if !(weak_fraction > 0.0 && weak_fraction < 1.0) {
            return Err(ModelError::Selection(format!(
                "weak fraction {weak_fraction} must be in (0, 1)"
            )));
        }
        if !(rate_ratio.is_finite() && rate_ratio >= 1.0) {
            return Err(ModelError::Selection(format!(
                "weak/strong rate ratio {rate_ratio} must be >= 1"
            )));
        }
        let strong_factor = 1.0 / (weak_fraction * rate_ratio + 1.0 - weak_fraction);
        let populations = MixtureGrinding::scaled(
            base,
            &[
                (weak_fraction, strong_factor * rate_ratio),
                (1.0 - weak_fraction, strong_factor),
            ],
        )?;
        Ok(Self {
            populations,
            weak_fraction,
            rate_ratio,
        })
    }
}

impl GrindingModel for TwoStrengthGrinding {
    fn predict(&self, feed: &[f64], times_min: &[f64]) -> Result<Vec<Vec<f64>>, SolveError> {
        self.populations.predict(feed, times_min)
    }
}

/// D1 with every rate multiplied by a common time factor `kappa(t)` [-]: the masses at
/// time `t` are D1's at the false time `theta(t) = integral_0^t kappa dt` \[min\]
/// (docs/theory.md §2.5), which is exact for any `kappa > 0`.
pub struct FalseTimeGrinding {
    system: BatchGrinding,
    false_time_min: Box<dyn Fn(f64) -> f64 + Send + Sync>,
}

impl FalseTimeGrinding {
    /// `system` run on the clock `false_time_min(t)` \[min\], which must be
    /// non-decreasing with `false_time_min(0) = 0`.
    pub fn new(
        system: BatchGrinding,
        false_time_min: impl Fn(f64) -> f64 + Send + Sync + 'static,
    ) -> Self {
        Self {
            system,
            false_time_min: Box::new(false_time_min),
        }
    }
}

impl GrindingModel for FalseTimeGrinding {
    fn predict(&self, feed: &[f64], times_min: &[f64]) -> Result<Vec<Vec<f64>>, SolveError> {
        let theta: Vec<f64> = times_min
            .iter()
            .map(|&t| (self.false_time_min)(t))
            .collect();
        self.system.solve(feed, &theta)
    }
}

/// The false time \[min\] at `time_min` of rates relaxing from their initial values to
/// `kappa_inf` times them with the time constant `tau_min` \[min\] (docs/theory.md §6.1
/// (c)): `kappa(t) = kappa_inf + (1 - kappa_inf) exp(-t / tau)`, so
/// `theta(t) = kappa_inf t + (1 - kappa_inf) tau (1 - exp(-t / tau))`. `kappa_inf < 1`
/// decelerates (cushioning), `> 1` accelerates; `kappa_inf = 1` is D1's own clock.
pub fn relaxing_false_time_min(time_min: f64, kappa_inf: f64, tau_min: f64) -> f64 {
    kappa_inf * time_min - (1.0 - kappa_inf) * tau_min * (-time_min / tau_min).exp_m1()
}

/// A charge of populations ground side by side, `(share, system)`: each population's
/// class masses evolve by its own D1 and its progeny stay in it (a particle's strength
/// is inherited), so the charge's class fractions are `sum_p share_p w_p(t)`.
#[derive(Debug, Clone)]
pub struct MixtureGrinding(Vec<(f64, BatchGrinding)>);

impl MixtureGrinding {
    /// Populations of `base` whose rates are `factor` times `base`'s, for each
    /// `(share, factor)` of `multipliers` (shares >= 0 summing to 1, factors >= 0).
    pub fn scaled(base: &BatchGrinding, multipliers: &[(f64, f64)]) -> Result<Self, ModelError> {
        let total: f64 = multipliers.iter().map(|m| m.0).sum();
        if multipliers.is_empty()
            || (total - 1.0).abs() > 1e-9
            || multipliers
                .iter()
                .any(|&(w, m)| !(w >= 0.0 && m >= 0.0 && m.is_finite()))
        {
            return Err(ModelError::Selection(format!(
                "population shares and rate factors {multipliers:?}: shares must be >= 0 and \
                 sum to 1, factors finite and >= 0"
            )));
        }
        multipliers
            .iter()
            .map(|&(share, factor)| {
                let rates = base.selection_rates().iter().map(|s| s * factor).collect();
                Ok((share, BatchGrinding::new(rates, base.breakage().clone())?))
            })
            .collect::<Result<Vec<_>, ModelError>>()
            .map(Self)
    }
}

impl GrindingModel for MixtureGrinding {
    fn predict(&self, feed: &[f64], times_min: &[f64]) -> Result<Vec<Vec<f64>>, SolveError> {
        let mut out = vec![vec![0.0; feed.len()]; times_min.len()];
        for (share, system) in &self.0 {
            for (o, w) in out.iter_mut().zip(system.solve(feed, times_min)?) {
                o.iter_mut().zip(w).for_each(|(a, b)| *a += share * b);
            }
        }
        Ok(out)
    }
}

/// Nodes of the gamma rule of [`gamma_rate_multipliers`].
pub const GAMMA_RATE_NODES: usize = 8;

/// A gamma distribution of rates within every class (docs/theory.md §6.2 (c)): rate
/// multipliers of mean 1 and coefficient of variation `cv` [-] as `(share, factor)`
/// pairs, the [`GAMMA_RATE_NODES`]-node Gaussian rule of the gamma density of shape
/// `1 / cv^2` ([`crate::quadrature::gamma_rule`]; mean and variance kept exactly).
///
/// The charge is then that many populations, a discrete distribution with the gamma's
/// first 15 moments: its top-class survival follows the gamma's Laplace transform
/// `(1 + S t cv^2)^(-1 / cv^2)` to 3e-4 of the feed up to `S t = 3` at `cv = 0.8`, and
/// departs from it by up to 1 % of the feed at `S t` of 10-30, where the survivors are
/// the few slowest particles the rule lumps into its first node.
pub fn gamma_rate_multipliers(cv: f64) -> Result<Vec<(f64, f64)>, ModelError> {
    if !(cv > 0.0 && cv.is_finite()) {
        return Err(ModelError::Selection(format!(
            "coefficient of variation of the rates cv = {cv} must be > 0"
        )));
    }
    crate::quadrature::gamma_rule(GAMMA_RATE_NODES, 1.0 / (cv * cv))
        .map(|rule| rule.iter().map(|q| (q.weight, q.value)).collect())
        .ok_or_else(|| ModelError::Selection(format!("no gamma rule for cv = {cv}")))
}

/// Nodes of the Gauss-Hermite rule of [`lognormal_rate_multipliers`].
pub const LOGNORMAL_RATE_NODES: usize = 8;

/// A log-normal distribution of rates within every class (docs/theory.md §6.2 (c), the
/// shape of Tavares and King's fracture-energy distributions carried over to rates):
/// rate multipliers `exp(sigma_ln z)` with `z` standard normal, scaled to mean 1, as
/// `(share, factor)` pairs of the [`LOGNORMAL_RATE_NODES`]-node Gauss-Hermite rule
/// ([`crate::quadrature::lognormal_rule`]). `sigma_ln` [-] is the standard deviation of
/// the log rate; the coefficient of variation is `sqrt(exp(sigma_ln^2) - 1)`.
///
/// Beside the gamma distribution of [`gamma_rate_multipliers`] of the same variance, the
/// log-normal has a heavier tail of fast particles and no pile-up of nearly unbreakable
/// ones near zero rate.
pub fn lognormal_rate_multipliers(sigma_ln: f64) -> Result<Vec<(f64, f64)>, ModelError> {
    if !(sigma_ln > 0.0 && sigma_ln.is_finite()) {
        return Err(ModelError::Selection(format!(
            "standard deviation of the log rates sigma_ln = {sigma_ln} must be > 0"
        )));
    }
    Ok(
        crate::quadrature::lognormal_rule(LOGNORMAL_RATE_NODES, sigma_ln)
            .iter()
            .map(|q| (q.weight, q.value))
            .collect(),
    )
}

/// Surface breakage (chipping, abrasion): every class except the pan loses mass at rate
/// `chip_rate` [1/min] while its particles stay in the class; the chips land directly in
/// the classes finer than `chip_size_mm`, distributed as a fine-branch power law
/// `B_chip(x) = (x / chip_size)^gamma_c` (`gamma_c` = [`ChippingGrinding::CHIP_GAMMA`]). The chip
/// size may lie between sieves (the class holding it gets the share of chips above its
/// lower sieve), so it can be fitted as a continuous parameter.
/// Together with body breakage this is again linear: the effective rate of class `j` is
/// `S_j + k_c` and its progeny mix `b_ij S_j + c_ij k_c`.
#[derive(Debug, Clone)]
pub struct ChippingGrinding {
    combined: BatchGrinding,
    /// Chipping rate `k_c` [1/min].
    pub chip_rate: f64,
    /// Size below which chips land \[mm\] (a sieve of the classes).
    pub chip_size_mm: f64,
}

impl ChippingGrinding {
    /// Shape exponent of the chip size distribution below the chip size.
    pub const CHIP_GAMMA: f64 = 1.0;

    /// Body breakage `base` plus chipping at rate `chip_rate` into classes below
    /// `chip_size_mm` (any size > 0: below the finest sieve every chip goes to the pan).
    pub fn new(
        base: &BatchGrinding,
        classes: &SizeClasses,
        chip_rate: f64,
        chip_size_mm: f64,
    ) -> Result<Self, ModelError> {
        if !(chip_rate.is_finite() && chip_rate >= 0.0) {
            return Err(ModelError::Selection(format!(
                "chipping rate {chip_rate} 1/min must be >= 0"
            )));
        }
        if !(chip_size_mm.is_finite() && chip_size_mm > 0.0) {
            return Err(ModelError::Sizes(format!(
                "the chip size {chip_size_mm} mm must be a positive size"
            )));
        }
        let n = classes.n_classes();
        // The coarsest class receiving chips: the first whose lower sieve lies below the
        // chip size (a chip size on a sieve starts the chips in the class below that sieve).
        let first = (0..n)
            .find(|&i| classes.lower_size_mm(i) < chip_size_mm * (1.0 - 1e-9))
            .unwrap_or(n - 1);
        // Chip distribution over the classes at and below `first` (those passing the chip
        // size): B_chip at the top of class i = (upper_i / chip_size)^gamma.
        let cumulative = |i: usize| {
            if i >= n {
                0.0
            } else {
                (classes.upper_size_mm(i) / chip_size_mm)
                    .powf(Self::CHIP_GAMMA)
                    .min(1.0)
            }
        };
        let chips: Vec<f64> = (0..n)
            .map(|i| {
                if i < first {
                    0.0
                } else if i == n - 1 {
                    cumulative(i)
                } else {
                    cumulative(i) - cumulative(i + 1)
                }
            })
            .collect();
        let rates = base.selection_rates();
        let mut new_rates = vec![0.0; n];
        let mut distribution = vec![0.0; n * n];
        for j in 0..n - 1 {
            let total = rates[j] + chip_rate;
            new_rates[j] = total;
            if total == 0.0 {
                distribution[(j + 1) * n + j] = 1.0;
                continue;
            }
            // Chips from a class at or below the chip size go to the classes below it.
            let (chip_start, chip_norm) = if j + 1 > first {
                let norm: f64 = chips[j + 1..].iter().sum();
                (j + 1, norm)
            } else {
                (first, 1.0)
            };
            for i in j + 1..n {
                let chip = if i >= chip_start && chip_norm > 0.0 {
                    chips[i] / chip_norm
                } else if chip_norm == 0.0 && i == n - 1 {
                    1.0
                } else {
                    0.0
                };
                distribution[i * n + j] =
                    (base.breakage().distribution(i, j) * rates[j] + chip * chip_rate) / total;
            }
        }
        let matrix = BreakageMatrix::from_distribution(n, distribution)?;
        Ok(Self {
            combined: BatchGrinding::new(new_rates, matrix)?,
            chip_rate,
            chip_size_mm,
        })
    }
}

impl ChippingGrinding {
    /// The combined linear system of body breakage and chipping (rates `S_j + k_c`,
    /// progeny `(b_ij S_j + c_ij k_c) / (S_j + k_c)`), for solvers that need D1's form.
    pub fn grinding(&self) -> &BatchGrinding {
        &self.combined
    }
}

impl GrindingModel for ChippingGrinding {
    fn predict(&self, feed: &[f64], times_min: &[f64]) -> Result<Vec<Vec<f64>>, SolveError> {
        self.combined.solve(feed, times_min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::{
        AustinBreakage, AustinSelection, BreakageFunction, SelectionFunction, SizeConvention,
    };

    fn base() -> (SizeClasses, BatchGrinding) {
        let c = SizeClasses::new(crate::sizes::sqrt2_series(2.36, 0.075)).unwrap();
        let m = BatchGrinding::from_functions(
            &c,
            &SelectionFunction::Austin {
                params: AustinSelection::power_law(0.6, 1.0),
                convention: SizeConvention::UpperSize,
            },
            &BreakageFunction::Austin(AustinBreakage::normalisable(0.6, 0.9, 4.5)),
        )
        .unwrap();
        (c, m)
    }

    fn feed(n: usize) -> Vec<f64> {
        let mut f = vec![0.0; n];
        f[0] = 1.0;
        f
    }

    #[test]
    fn cushioning_slows_breakage_as_fines_accumulate_and_conserves_mass() {
        let (c, m) = base();
        let f = feed(c.n_classes());
        let times = [1.0, 5.0, 15.0];
        let plain = m.solve(&f, &times).unwrap();
        let cushioned = CushionedGrinding::new(m.clone(), &c, 3.0, 0.212)
            .unwrap()
            .predict(&f, &times)
            .unwrap();
        for (p, q) in plain.iter().zip(&cushioned) {
            assert!((q.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(q[0] >= p[0], "the top class breaks slower");
        }
        // At short times there are few fines, so the two barely differ; later they diverge.
        let early = (cushioned[0][0] - plain[0][0]) / plain[0][0];
        let late = (cushioned[2][0] - plain[2][0]) / plain[2][0];
        assert!(late > 5.0 * early, "early {early}, late {late}");
        let none = CushionedGrinding::new(m.clone(), &c, 0.0, 0.212)
            .unwrap()
            .predict(&f, &times)
            .unwrap();
        assert_eq!(none, plain);
    }

    #[test]
    fn strength_distribution_gives_two_slopes_and_keeps_the_initial_rate() {
        let (c, m) = base();
        let f = feed(c.n_classes());
        let s = TwoStrengthGrinding::new(&m, 0.4, 6.0).unwrap();
        let h = 1e-5;
        let w = s.predict(&f, &[h, 0.25, 4.0, 8.0]).unwrap();
        let initial_rate = -(w[0][0]).ln() / h;
        assert!((initial_rate - m.selection_rates()[0]).abs() / initial_rate < 1e-3);
        // Early on both populations break; once the weak one is gone the slope is the
        // strong rate S/3 (f = 0.4, rho = 6: m_s = 1/(0.4*6 + 0.6)).
        let slope =
            |a: usize, b: usize, ta: f64, tb: f64| -(w[b][0].ln() - w[a][0].ln()) / (tb - ta);
        let late = slope(2, 3, 4.0, 8.0);
        assert!(
            (late - m.selection_rates()[0] / 3.0).abs() < 0.01 * late,
            "late slope {late}"
        );
        assert!(slope(0, 1, h, 0.25) > 2.0 * late, "the plot bends");
        for v in &w {
            assert!((v.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn chipping_makes_early_fines_and_keeps_b_a_distribution() {
        let (c, m) = base();
        let f = feed(c.n_classes());
        let chips = ChippingGrinding::new(&m, &c, 0.05, 0.15).unwrap();
        let w = chips.predict(&f, &[0.5]).unwrap();
        let plain = m.solve(&f, &[0.5]).unwrap();
        let pan = c.pan();
        assert!(
            w[0][pan] > 1.3 * plain[0][pan],
            "chips reach the pan at once: {} vs {}",
            w[0][pan],
            plain[0][pan]
        );
        assert!((w[0].iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let zero = ChippingGrinding::new(&m, &c, 0.0, 0.15)
            .unwrap()
            .predict(&f, &[0.5])
            .unwrap();
        for (a, b) in zero[0].iter().zip(&plain[0]) {
            assert!((a - b).abs() < 1e-13);
        }
        // A chip size between sieves interpolates continuously.
        let at = |x: f64| {
            ChippingGrinding::new(&m, &c, 0.05, x)
                .unwrap()
                .predict(&f, &[0.5])
                .unwrap()
        };
        let (a, b) = (at(0.15), at(0.15 * (1.0 + 1e-7)));
        for (x, y) in a[0].iter().zip(&b[0]) {
            assert!((x - y).abs() < 1e-7, "{x} vs {y}");
        }
        let between = at(0.18);
        assert!(
            between[0][pan] < w[0][pan] && (between[0].iter().sum::<f64>() - 1.0).abs() < 1e-12
        );
        assert!(ChippingGrinding::new(&m, &c, 0.05, 0.0).is_err());
    }

    #[test]
    fn the_relaxing_clock_integrates_its_time_factor_and_gamma_rates_keep_the_mean() {
        let (k, tau) = (0.4, 6.0);
        let h = 1e-5;
        for t in [0.5, 5.0, 30.0] {
            let kappa = (relaxing_false_time_min(t + h, k, tau)
                - relaxing_false_time_min(t - h, k, tau))
                / (2.0 * h);
            let expected = k + (1.0 - k) * (-t / tau).exp();
            assert!((kappa - expected).abs() < 1e-8, "{kappa} vs {expected}");
        }
        assert_eq!(relaxing_false_time_min(0.0, k, tau), 0.0);
        assert!((relaxing_false_time_min(7.0, 1.0, tau) - 7.0).abs() < 1e-15);
        for cv in [0.05, 0.6, 1.5] {
            let m = gamma_rate_multipliers(cv).unwrap();
            let mean: f64 = m.iter().map(|(w, f)| w * f).sum();
            let var: f64 = m.iter().map(|(w, f)| w * (f - 1.0).powi(2)).sum();
            assert!((mean - 1.0).abs() < 1e-10, "cv {cv}: {mean}");
            assert!((var.sqrt() - cv).abs() < 1e-8, "cv {cv}: {}", var.sqrt());
        }
        assert!(gamma_rate_multipliers(0.0).is_err());
        // The log-normal rule: mean 1 to round-off, and the variance of the log-normal,
        // exp(sigma^2) - 1, to the 8-node rule's accuracy (it integrates exp(2 sigma z)
        // exactly up to degree 15 of its Taylor series).
        for sigma in [0.1, 0.7, 1.2] {
            let m = lognormal_rate_multipliers(sigma).unwrap();
            let mean: f64 = m.iter().map(|(w, f)| w * f).sum();
            let var: f64 = m.iter().map(|(w, f)| w * (f - 1.0).powi(2)).sum();
            let exact = (sigma * sigma).exp() - 1.0;
            assert!((mean - 1.0).abs() < 1e-12, "sigma {sigma}: {mean}");
            assert!(
                ((var - exact) / exact).abs() < 2e-3,
                "sigma {sigma}: {var} vs {exact}"
            );
        }
        assert!(lognormal_rate_multipliers(0.0).is_err());
        assert!(lognormal_rate_multipliers(f64::NAN).is_err());
    }

    /// A mixture of one population is D1; the top class of a gamma mixture decays as
    /// the Laplace transform `(1 + S t cv^2)^(-1 / cv^2)` to the 8-node rule's accuracy
    /// (see [`gamma_rate_multipliers`]; the test's `S t` reach 2.8).
    #[test]
    fn a_gamma_mixture_decays_its_top_class_as_the_laplace_transform() {
        let (c, m) = base();
        let mut feed = vec![0.0; c.n_classes()];
        feed[0] = 1.0;
        let times = [0.5, 1.0, 2.0];
        let one = MixtureGrinding::scaled(&m, &[(1.0, 1.0)]).unwrap();
        let d1 = m.solve(&feed, &times).unwrap();
        for (a, b) in one.predict(&feed, &times).unwrap().iter().zip(&d1) {
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-15);
            }
        }
        let cv = 0.8;
        let mix = MixtureGrinding::scaled(&m, &gamma_rate_multipliers(cv).unwrap()).unwrap();
        let w = mix.predict(&feed, &times).unwrap();
        let s1 = m.selection_rates()[0];
        for (k, &t) in times.iter().enumerate() {
            let exact = (1.0 + s1 * t * cv * cv).powf(-1.0 / (cv * cv));
            assert!(
                (w[k][0] - exact).abs() < 4e-4,
                "t {t}: {} vs {exact}",
                w[k][0]
            );
            assert!((w[k].iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
        assert!(MixtureGrinding::scaled(&m, &[(0.5, 1.0)]).is_err());
    }
}
