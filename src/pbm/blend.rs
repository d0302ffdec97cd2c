//! # Multi-component batch grinding of ore blends (the physics)
//!
//! A blend test grinds several ores together. Each component `k` has its own selection
//! rates `S_k,i` and breakage distribution `b_k` (fitted on its pure tests); in the blend
//! its rates are scaled by an **interaction factor** `f_k`:
//!
//! `dw_k,i/dt = -f_k S_k,i w_k,i + sum_{j<i} b_k,ij f_k S_k,j w_k,j`
//!
//! with `w_k,i` the mass of component `k` in class `i` per unit total mass. The blend's PSD
//! is `sum_k w_k`. The mass of each component is conserved (batch grinding does not move
//! mass between ores), so its share `x_k` of the charge is constant.
//!
//! Interaction models ([`Interaction`]):
//!
//! - **Additive** (`f_k = 1`): each ore grinds as if alone and the blend's product is the
//!   mass-weighted sum of the pure products for the same time. The usual plant assumption,
//!   and the baseline every other model is judged against.
//! - **Energy split** (after Fuerstenau & Venkataraman 1988 and Kapur & Fuerstenau's
//!   energy-split factors): the mill's breakage energy is shared unevenly. Component `k`
//!   receives `e_k = G_k^-theta / sum_m x_m G_m^-theta` times the energy per unit mass it
//!   would get alone, with `G_k` its grindability (its selection rate at the blend feed's
//!   top size). `sum_k x_k e_k = 1`: energy is redistributed, not created. `theta > 0`
//!   sends energy to the harder ore (the harder ore dominates, the softer one is
//!   cushioned); `theta = 0` is additive. An overall efficiency `kappa` multiplies every
//!   factor: `f_k = kappa e_k`, `kappa > 1` synergy, `kappa < 1` mutual cushioning.
//! - **Excess efficiency** (empirical, in the spirit of excess functions of mixtures):
//!   `kappa(x) = 1 + sum_{k<m} beta_km x_k x_m`, one coefficient per pair of ores, fitted on
//!   binary blends and predictive for any composition (ternary blends included). It can be
//!   combined with the energy split or used alone (`theta = 0`).
//!
//! Because the shares `x_k` are constant in a batch grind, all factors are constant in
//! time and each component is solved exactly (Reid D3 / matrix exponential). The general
//! [`crate::pbm::integrate()`] path is used by [`BlendGrinding`] through
//! [`crate::pbm::GrindingKinetics`] for interaction laws that depend on the evolving
//! state (e.g. a grindability that follows each component's current PSD).
//!
//! ## References
//! - Fuerstenau, D.W., Venkataraman, K.S. (1988). The comminution of multicomponent feeds
//!   under batch and locked-cycle conditions: kinetics, simulation and energy distribution.
//!   Int. J. Miner. Process. 22, 105-118.
//! - Kapur, P.C., Fuerstenau, D.W. Energy split in multicomponent grinding. Int. J.
//!   Miner. Process. (year, volume and pages unverified: docs/theory.md's references).

use crate::error::{ModelError, SolveError};
use crate::pbm::kinetics::GrindingKinetics;
use crate::pbm::model::OreModel;
use crate::pbm::BatchGrinding;
use crate::sizes::SizeClasses;
use std::collections::BTreeMap;

/// An ore of a blend: its name and its breakage model (fitted on its pure tests).
#[derive(Debug, Clone, PartialEq)]
pub struct BlendComponent {
    /// Ore name, as in the dataset's compositions.
    pub name: String,
    /// The ore's breakage model alone.
    pub model: OreModel,
}

/// How the components of a blend share the mill's breakage energy.
#[derive(Debug, Clone, PartialEq)]
pub struct Interaction {
    /// Energy-split exponent theta [-] (0: no redistribution).
    pub theta: f64,
    /// Pairwise excess-efficiency coefficients beta_km [-], keyed by the two ore names in
    /// alphabetical order.
    pub pair_excess: BTreeMap<(String, String), f64>,
    /// A fixed overall efficiency that replaces `kappa(x)` (one blend fitted on its own).
    pub efficiency_override: Option<f64>,
}

impl Interaction {
    /// The additive model: every factor is 1.
    pub fn additive() -> Self {
        Self {
            theta: 0.0,
            pair_excess: BTreeMap::new(),
            efficiency_override: None,
        }
    }

    /// Whether this is the additive model.
    pub fn is_additive(&self) -> bool {
        self.theta == 0.0
            && self.pair_excess.values().all(|&b| b == 0.0)
            && self.efficiency_override.is_none_or(|k| k == 1.0)
    }

    /// The pair key of two ores (alphabetical).
    pub fn pair(a: &str, b: &str) -> (String, String) {
        if a <= b {
            (a.to_string(), b.to_string())
        } else {
            (b.to_string(), a.to_string())
        }
    }

    /// Overall efficiency `kappa(x) = 1 + sum_{k<m} beta_km x_k x_m` (or the override).
    pub fn efficiency(&self, names: &[&str], shares: &[f64]) -> f64 {
        if let Some(k) = self.efficiency_override {
            return k;
        }
        let mut kappa = 1.0;
        for a in 0..names.len() {
            for b in a + 1..names.len() {
                if let Some(beta) = self.pair_excess.get(&Self::pair(names[a], names[b])) {
                    kappa += beta * shares[a] * shares[b];
                }
            }
        }
        kappa
    }

    /// Rate factors `f_k = kappa e_k` of components with grindabilities `grindability`
    /// [1/min] and mass shares `shares` (summing to 1).
    pub fn rate_factors(&self, names: &[&str], grindability: &[f64], shares: &[f64]) -> Vec<f64> {
        let kappa = self.efficiency(names, shares);
        energy_split(grindability, shares, self.theta)
            .into_iter()
            .map(|e| kappa * e)
            .collect()
    }
}

/// Energy-split factors `e_k = G_k^-theta / sum_m x_m G_m^-theta` (so `sum_k x_k e_k = 1`).
pub fn energy_split(grindability: &[f64], shares: &[f64], theta: f64) -> Vec<f64> {
    if theta == 0.0 {
        return vec![1.0; grindability.len()];
    }
    let norm: f64 = grindability
        .iter()
        .zip(shares)
        .map(|(g, x)| x * g.powf(-theta))
        .sum();
    grindability.iter().map(|g| g.powf(-theta) / norm).collect()
}

/// A blend: components on one set of size classes, with their mass shares.
#[derive(Debug, Clone, PartialEq)]
pub struct Blend {
    /// The components.
    pub components: Vec<BlendComponent>,
    /// Mass share of each component in the charge [-], summing to 1.
    pub shares: Vec<f64>,
}

/// A predicted blend grind.
#[derive(Debug, Clone, PartialEq)]
pub struct BlendPrediction {
    /// Grinding times \[min\].
    pub times_min: Vec<f64>,
    /// Class fractions of the whole blend per time (pan last), summing to 1.
    pub total: Vec<Vec<f64>>,
    /// Class fractions of each component per time, as fractions of the whole blend
    /// (component k sums to its share x_k).
    pub components: Vec<Vec<Vec<f64>>>,
    /// The rate factor `f_k` applied to each component.
    pub rate_factors: Vec<f64>,
}

impl Blend {
    /// A blend of `components` in mass shares `shares`; all components must use the same
    /// size classes and the shares must sum to 1.
    pub fn new(components: Vec<BlendComponent>, shares: Vec<f64>) -> Result<Self, ModelError> {
        if components.is_empty() || components.len() != shares.len() {
            return Err(ModelError::Dimension(format!(
                "{} components with {} shares",
                components.len(),
                shares.len()
            )));
        }
        let classes = &components[0].model.classes;
        for c in &components[1..] {
            if c.model.classes != *classes {
                return Err(ModelError::Sizes(format!(
                    "component '{}' uses {} but '{}' uses {}: blend components must share their sieves",
                    c.name, c.model.classes, components[0].name, classes
                )));
            }
        }
        let sum: f64 = shares.iter().sum();
        if shares.iter().any(|x| !(x.is_finite() && *x >= 0.0)) || (sum - 1.0).abs() > 1e-6 {
            return Err(ModelError::Psd(format!(
                "blend shares {shares:?} must be >= 0 and sum to 1 (sum {sum})"
            )));
        }
        Ok(Self { components, shares })
    }

    /// The size classes of the blend.
    pub fn classes(&self) -> &SizeClasses {
        &self.components[0].model.classes
    }

    /// Component names.
    pub fn names(&self) -> Vec<&str> {
        self.components.iter().map(|c| c.name.as_str()).collect()
    }

    /// Grindability `G_k` of each component: its selection rate [1/min] in `class`
    /// (the top class of the blend feed).
    pub fn grindability(&self, class: usize) -> Result<Vec<f64>, ModelError> {
        self.components
            .iter()
            .map(|c| Ok(c.model.selection.rates(&c.model.classes)?[class]))
            .collect()
    }

    /// The rate factors of `interaction` for a blend whose feed top class is `feed_class`.
    pub fn rate_factors(
        &self,
        interaction: &Interaction,
        feed_class: usize,
    ) -> Result<Vec<f64>, ModelError> {
        Ok(interaction.rate_factors(&self.names(), &self.grindability(feed_class)?, &self.shares))
    }

    /// Predicts the blend's grind from per-component feeds `feeds[k]` (class fractions of
    /// that component, each summing to 1) at `times_min`, under `interaction`. The
    /// grindabilities are taken at the coarsest class holding feed.
    pub fn predict(
        &self,
        interaction: &Interaction,
        feeds: &[Vec<f64>],
        times_min: &[f64],
    ) -> Result<BlendPrediction, SolveError> {
        if feeds.len() != self.components.len() {
            return Err(ModelError::Dimension(format!(
                "{} feeds for {} components",
                feeds.len(),
                self.components.len()
            ))
            .into());
        }
        let feed_class = feeds
            .iter()
            .filter_map(|f| f.iter().position(|&w| w > 0.0))
            .min()
            .ok_or_else(|| ModelError::Psd("the blend feed is empty".into()))?;
        let factors = self.rate_factors(interaction, feed_class)?;
        self.predict_with_factors(&factors, feeds, times_min)
    }

    /// Predicts with explicit rate factors `f_k` (each component solved exactly).
    pub fn predict_with_factors(
        &self,
        factors: &[f64],
        feeds: &[Vec<f64>],
        times_min: &[f64],
    ) -> Result<BlendPrediction, SolveError> {
        let n = self.classes().n_classes();
        let mut total = vec![vec![0.0; n]; times_min.len()];
        let mut components = Vec::with_capacity(self.components.len());
        for ((c, &x), (feed, &f)) in self
            .components
            .iter()
            .zip(&self.shares)
            .zip(feeds.iter().zip(factors))
        {
            if !(f.is_finite() && f >= 0.0) {
                return Err(ModelError::Selection(format!(
                    "rate factor {f} for component '{}'",
                    c.name
                ))
                .into());
            }
            let base = c.model.batch()?;
            let rates: Vec<f64> = base.selection_rates().iter().map(|s| s * f).collect();
            let scaled = BatchGrinding::new(rates, base.breakage().clone())?;
            let feed = c.model.classes.fractions_from_retained(feed)?;
            let w = scaled.solve(&feed, times_min)?;
            let w: Vec<Vec<f64>> = w
                .into_iter()
                .map(|v| v.into_iter().map(|y| y * x).collect())
                .collect();
            for (t, wt) in total.iter_mut().zip(&w) {
                for (a, b) in t.iter_mut().zip(wt) {
                    *a += b;
                }
            }
            components.push(w);
        }
        Ok(BlendPrediction {
            times_min: times_min.to_vec(),
            total,
            components,
            rate_factors: factors.to_vec(),
        })
    }

    /// The additive baseline: every component ground alone for the same time.
    pub fn predict_additive(
        &self,
        feeds: &[Vec<f64>],
        times_min: &[f64],
    ) -> Result<BlendPrediction, SolveError> {
        self.predict_with_factors(&vec![1.0; self.components.len()], feeds, times_min)
    }

    /// Grinding time \[min\] for the blend's P80 to reach `target_p80_mm`, by bisection on
    /// log time (P80 falls monotonically in a batch grind). `None` if the target is not
    /// reached within `max_time_min` or is coarser than the feed's P80.
    pub fn time_to_p80(
        &self,
        interaction: &Interaction,
        feeds: &[Vec<f64>],
        target_p80_mm: f64,
        max_time_min: f64,
    ) -> Result<Option<f64>, SolveError> {
        let classes = self.classes().clone();
        let p80_at = |t: f64| -> Result<f64, SolveError> {
            let p = self.predict(interaction, feeds, &[t])?;
            Ok(classes.passing_size_mm(&p.total[0], 0.8).unwrap_or(0.0))
        };
        time_to_target(p80_at, target_p80_mm, max_time_min)
    }
}

/// Smallest time in (0, `max_time_min`] with `p80_at(t) <= target` for a non-increasing
/// `p80_at`, by bisection on ln t to 1e-6 relative. `None` if never reached or already
/// reached at t -> 0.
pub fn time_to_target<F>(
    p80_at: F,
    target_mm: f64,
    max_time_min: f64,
) -> Result<Option<f64>, SolveError>
where
    F: Fn(f64) -> Result<f64, SolveError>,
{
    if p80_at(max_time_min)? > target_mm {
        return Ok(None);
    }
    let mut lo = max_time_min * 1e-6;
    if p80_at(lo)? <= target_mm {
        return Ok(None);
    }
    let mut hi = max_time_min;
    while hi / lo > 1.0 + 1e-7 {
        let mid = (lo * hi).sqrt();
        if p80_at(mid)? <= target_mm {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Some(hi))
}

/// The blend as one [`GrindingKinetics`] system (stacked component states), for the
/// general integrator; with constant factors it reproduces [`Blend::predict_with_factors`].
#[derive(Debug, Clone)]
pub struct BlendGrinding {
    models: Vec<BatchGrinding>,
    n: usize,
}

impl BlendGrinding {
    /// Components' batch models with their rate factors applied.
    pub fn new(blend: &Blend, factors: &[f64]) -> Result<Self, ModelError> {
        let mut models = Vec::new();
        for (c, f) in blend.components.iter().zip(factors) {
            let base = c.model.batch()?;
            let rates = base.selection_rates().iter().map(|s| s * f).collect();
            models.push(BatchGrinding::new(rates, base.breakage().clone())?);
        }
        Ok(Self {
            n: blend.classes().n_classes(),
            models,
        })
    }
}

impl GrindingKinetics for BlendGrinding {
    fn n_states(&self) -> usize {
        self.n * self.models.len()
    }

    fn rates_of_change(&self, _time_min: f64, state: &[f64], derivative: &mut [f64]) {
        for (k, m) in self.models.iter().enumerate() {
            let r = k * self.n..(k + 1) * self.n;
            m.rates_of_change(&state[r.clone()], &mut derivative[r]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::integrate::{integrate, IntegratorSettings};
    use crate::pbm::{
        AustinBreakage, AustinSelection, BreakageFunction, SelectionFunction, SizeConvention,
    };

    fn ore(name: &str, a: f64, phi: f64) -> BlendComponent {
        BlendComponent {
            name: name.into(),
            model: OreModel {
                classes: SizeClasses::new(crate::sizes::sqrt2_series(1.70, 0.106)).unwrap(),
                selection: SelectionFunction::Austin {
                    params: AustinSelection::power_law(a, 1.0),
                    convention: SizeConvention::UpperSize,
                },
                breakage: BreakageFunction::Austin(AustinBreakage::normalisable(phi, 0.9, 4.5)),
            },
        }
    }

    fn feeds(n: usize, k: usize) -> Vec<Vec<f64>> {
        let mut f = vec![0.0; n];
        f[0] = 1.0;
        vec![f; k]
    }

    #[test]
    fn additive_blend_is_the_weighted_sum_of_pure_grinds() {
        let blend = Blend::new(
            vec![ore("S", 0.2, 0.6), ore("L", 0.12, 0.5)],
            vec![0.3, 0.7],
        )
        .unwrap();
        let n = blend.classes().n_classes();
        let f = feeds(n, 2);
        let p = blend
            .predict(&Interaction::additive(), &f, &[2.0, 8.0])
            .unwrap();
        let a = blend.components[0]
            .model
            .predict(&f[0], &[2.0, 8.0])
            .unwrap();
        let b = blend.components[1]
            .model
            .predict(&f[1], &[2.0, 8.0])
            .unwrap();
        for t in 0..2 {
            for i in 0..n {
                let expected = 0.3 * a.fractions[t][i] + 0.7 * b.fractions[t][i];
                assert!((p.total[t][i] - expected).abs() < 1e-14);
            }
            assert!((p.total[t].iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!((p.components[0][t].iter().sum::<f64>() - 0.3).abs() < 1e-12);
        }
    }

    #[test]
    fn energy_split_conserves_energy_and_favours_the_harder_ore() {
        let e = energy_split(&[0.26, 0.33], &[0.5, 0.5], 1.5);
        assert!((0.5 * e[0] + 0.5 * e[1] - 1.0).abs() < 1e-14);
        assert!(e[0] > 1.0 && e[1] < 1.0);
        // theta = 1: the blend's initial rate is the harmonic mean of the ores' rates.
        let e1 = energy_split(&[0.26, 0.33], &[0.5, 0.5], 1.0);
        let rate = 0.5 * e1[0] * 0.26 + 0.5 * e1[1] * 0.33;
        assert!((rate - 1.0 / (0.5 / 0.26 + 0.5 / 0.33)).abs() < 1e-14);
    }

    #[test]
    fn excess_efficiency_is_quadratic_in_the_shares() {
        let mut i = Interaction::additive();
        i.pair_excess.insert(Interaction::pair("S", "N"), 0.12);
        assert!((i.efficiency(&["S", "N"], &[0.5, 0.5]) - 1.03).abs() < 1e-14);
        assert!((i.efficiency(&["N", "S"], &[1.0, 0.0]) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn stacked_kinetics_match_the_exact_components() {
        let blend =
            Blend::new(vec![ore("S", 0.2, 0.6), ore("N", 0.3, 0.7)], vec![0.5, 0.5]).unwrap();
        let n = blend.classes().n_classes();
        let f = feeds(n, 2);
        let factors = [1.1, 0.9];
        let exact = blend.predict_with_factors(&factors, &f, &[5.0]).unwrap();
        let kin = BlendGrinding::new(&blend, &factors).unwrap();
        let mut y0 = vec![0.0; 2 * n];
        y0[0] = 0.5;
        y0[n] = 0.5;
        let t = integrate(&kin, &y0, &[5.0], &IntegratorSettings::default()).unwrap();
        for k in 0..2 {
            for i in 0..n {
                assert!((t.states[0][k * n + i] - exact.components[k][0][i]).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn time_to_target_inverts_p80() {
        let blend = Blend::new(vec![ore("S", 0.2, 0.6)], vec![1.0]).unwrap();
        let n = blend.classes().n_classes();
        let f = feeds(n, 1);
        let t = blend
            .time_to_p80(&Interaction::additive(), &f, 0.5, 200.0)
            .unwrap()
            .unwrap();
        let p = blend.predict(&Interaction::additive(), &f, &[t]).unwrap();
        let p80 = blend.classes().passing_size_mm(&p.total[0], 0.8).unwrap();
        assert!((p80 - 0.5).abs() < 1e-5, "{p80}");
        assert!(blend
            .time_to_p80(&Interaction::additive(), &f, 1e-4, 10.0)
            .unwrap()
            .is_none());
    }

    #[test]
    fn bad_blends_are_refused() {
        assert!(Blend::new(vec![ore("S", 0.2, 0.6), ore("L", 0.1, 0.5)], vec![0.5, 0.4]).is_err());
        let mut other = ore("L", 0.1, 0.5);
        other.model.classes = SizeClasses::new(vec![1.0, 0.5]).unwrap();
        let e = Blend::new(vec![ore("S", 0.2, 0.6), other], vec![0.5, 0.5])
            .unwrap_err()
            .to_string();
        assert!(e.contains("share their sieves"), "{e}");
    }
}
