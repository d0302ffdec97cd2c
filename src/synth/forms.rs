//! # Independent formulations of the diagnosis effects, for held-out calibration
//!
//! [`crate::synth::hidden`] hides each effect of docs/theory.md §6 in the very form the
//! diagnosis fits, so detecting it there proves little. This module hides the same
//! effects in **other published formulations** (docs/theory.md §6.1-§6.7, the forms not
//! marked "implemented") and over other parameter ranges, so `grindkin diagnose` can be
//! judged on data it was not built on (issue 13). Per-parent breakage is scored as the
//! effect it is a form of, `non_normalizable_breakage` (`Effect::family`):
//!
//! | effect | form | what is hidden |
//! |---|---|---|
//! | `fines_cushioning` | `time_factor` | every rate times `kappa(t) = 1 / (1 + c t / 10 min)`, `c` in [0.5, 2] (§6.1 (c)); solved exactly in the false time `theta = (10 / c) ln(1 + c t / 10)` (§2.5) |
//! | `strength_distribution` | `lognormal` | five populations with rate multipliers log-normal around 1 (`sigma_ln` in [0.7, 1.2], Gauss-Hermite nodes, mean rate kept), progeny inheriting their parent's strength (§6.2 (c)) |
//! | `strength_distribution` | `weibull` | eight populations with rate multipliers Weibull-distributed (shape `k` in [0.7, 1.5], coefficient of variation 1.46 to 0.68; Weibull's statistics of strength carried over to rates), mean rate kept, progeny inheriting their parent's strength: a continuous form **not in the candidate list** (neither gamma nor log-normal), to see how the diagnosis degrades |
//! | `non_normalizable_breakage` | `saturating_phi` | `Phi_j = min(1, Phi (s_j/s_1)^-delta)`, `delta` in [0.3, 0.5], reaching 1 over the fine parents (§6.3 (a), the case the 35-case check of issue 13 confused) |
//! | `non_normalizable_breakage` | `parent_gamma` | `gamma_j = gamma (s_j/s_1)^-delta_g`, `delta_g` in [0.08, 0.16]: the fine branch steepens for finer parents (§6.3 (b)) |
//! | `coarse_abnormal_breakage` | `sharp_step` | D5's coarse factor with `Lambda` in [5, 9] and `mu` in [3, 4] mm: a step-like fall-off over the coarsest feed (§6.4 (b)) |
//! | `chipping` | `finest_classes` | chips into the finest one, two or three classes (chip size 0.075, 0.106 or 0.150 mm), rate `k_c` in [0.01, 0.04] 1/min (§6.5 (b)) |
//! | `selection_shape` | `broken_power_law` | two power laws meeting at a break size in [0.5, 2] mm, exponents [0.3, 0.8] above and [1.6, 2.4] below (§6.7) |
//! | `per_parent_breakage` | `small_spread` | every parent class its own D6 (phi +- 0.08, gamma +- 0.15, beta +- 0.8 around the ore's, at random), where the effect's own generator moves only the four feed classes, by up to 0.12, 0.3 and 1.5 |
//!
//! Every form draws from the same base ores as [`crate::synth::hidden`] (power-law D5,
//! normalisable D6) and is sieved the same way; [`all_forms`] lists them. The datasets
//! name their form in `truth.toml` and in the command that regenerates them
//! (`grindkin synth hidden --effect <id> --form <form> --seed N`).

use crate::error::SolveError;
use crate::pbm::batch::BatchGrinding;
use crate::pbm::breakage::{AustinBreakage, BreakageFunction};
use crate::pbm::effects::{
    ChippingGrinding, FalseTimeGrinding, FirstOrder, GrindingModel, MixtureGrinding,
};
use crate::pbm::selection::AustinSelection;
use crate::sizes::SizeClasses;
use crate::synth::hidden::{Hidden, HiddenDraw, HiddenEffect, HiddenOre};

/// One independent formulation: the effect it hides (a diagnosis candidate's
/// identifier), the form's name and the generator.
#[derive(Clone, Copy)]
pub struct Form {
    /// The effect's identifier (docs/theory.md §6), the true label of the data.
    pub effect: &'static str,
    /// The formulation's name (`time_factor`, ...).
    pub name: &'static str,
    draw: fn(&mut HiddenDraw<'_>) -> Result<Hidden, SolveError>,
}

impl std::fmt::Debug for Form {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.effect, self.name)
    }
}

impl HiddenEffect for Form {
    fn identifier(&self) -> &'static str {
        self.effect
    }
    fn form(&self) -> Option<&'static str> {
        Some(self.name)
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        (self.draw)(draw)
    }
}

/// Every independent formulation (module docs), in the order of its table.
pub fn all_forms() -> Vec<Form> {
    vec![
        Form {
            effect: "fines_cushioning",
            name: "time_factor",
            draw: time_factor,
        },
        Form {
            effect: "strength_distribution",
            name: "lognormal",
            draw: lognormal_strength,
        },
        Form {
            effect: "strength_distribution",
            name: "weibull",
            draw: weibull_strength,
        },
        Form {
            effect: "non_normalizable_breakage",
            name: "saturating_phi",
            draw: saturating_phi,
        },
        Form {
            effect: "non_normalizable_breakage",
            name: "parent_gamma",
            draw: parent_gamma,
        },
        Form {
            effect: "coarse_abnormal_breakage",
            name: "sharp_step",
            draw: sharp_step,
        },
        Form {
            effect: "chipping",
            name: "finest_classes",
            draw: finest_chips,
        },
        Form {
            effect: "selection_shape",
            name: "broken_power_law",
            draw: broken_power_law,
        },
        Form {
            effect: "per_parent_breakage",
            name: "small_spread",
            draw: |draw| per_parent_draw(draw, [0.08, 0.15, 0.8], false),
        },
    ]
}

/// The form `name` of `effect`.
pub fn form_by_name(effect: &str, name: &str) -> Option<Form> {
    all_forms()
        .into_iter()
        .find(|f| f.effect == effect && f.name == name)
}

/// A per-parent D6 on `classes`: parent `j` uses `(phi_j, gamma_j, beta_j)`.
fn per_parent_system(
    rates: Vec<f64>,
    classes: &SizeClasses,
    d6: impl Fn(usize) -> (f64, f64, f64),
) -> Result<BatchGrinding, SolveError> {
    let matrix = BreakageFunction::per_parent(classes, |j| {
        let (phi, gamma, beta) = d6(j);
        Ok(AustinBreakage::normalisable(phi, gamma, beta))
    })?
    .matrix(classes)?;
    Ok(BatchGrinding::new(rates, matrix)?)
}

fn ore_hiding(ore: HiddenOre, model: Box<dyn GrindingModel>, parameters: String) -> Hidden {
    Hidden::Ore {
        ore,
        model,
        parameters,
    }
}

fn time_factor(draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
    let ore = draw.ore(false);
    let system = ore.system(draw.classes())?;
    let c = draw.uniform(0.5, 2.0);
    let model = FalseTimeGrinding::new(system, move |t| 10.0 / c * (1.0 + c * t / 10.0).ln());
    Ok(ore_hiding(
        ore,
        Box::new(model),
        format!("kappa = \"1 / (1 + c t / 10 min)\"\nc = {c:.6}\n"),
    ))
}

/// Nodes of the Gauss-Hermite rule of the log-normal strength form.
const LOGNORMAL_NODES: usize = 5;

fn lognormal_strength(draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
    let ore = draw.ore(false);
    let system = ore.system(draw.classes())?;
    let sigma = draw.uniform(0.7, 1.2);
    let multipliers: Vec<(f64, f64)> = crate::quadrature::lognormal_rule(LOGNORMAL_NODES, sigma)
        .iter()
        .map(|q| (q.weight, q.value))
        .collect();
    Ok(ore_hiding(
        ore,
        Box::new(MixtureGrinding::scaled(&system, &multipliers)?),
        format!(
            "distribution = \"lognormal rate multipliers, 5 populations\"\nsigma_ln = {sigma:.6}\n"
        ),
    ))
}

/// Nodes of the Weibull strength form.
const WEIBULL_NODES: usize = 8;

/// Rate multipliers of mean 1 Weibull-distributed with shape `k`: `m = u^(1/k)` at the
/// nodes `u` of the Gauss-Laguerre rule of the unit exponential (a Weibull variable to
/// the power `k` is exponential), scaled to mean 1, as `(share, factor)` pairs.
fn weibull_multipliers(k: f64) -> Vec<(f64, f64)> {
    let rule = crate::quadrature::gamma_rule(WEIBULL_NODES, 1.0).expect("shape 1 is valid");
    let raw: Vec<(f64, f64)> = rule
        .iter()
        .map(|q| (q.weight, q.value.powf(1.0 / k)))
        .collect();
    let mean: f64 = raw.iter().map(|(w, m)| w * m).sum();
    raw.into_iter().map(|(w, m)| (w, m / mean)).collect()
}

fn weibull_strength(draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
    let ore = draw.ore(false);
    let system = ore.system(draw.classes())?;
    let k = draw.uniform(0.7, 1.5);
    Ok(ore_hiding(
        ore,
        Box::new(MixtureGrinding::scaled(&system, &weibull_multipliers(k))?),
        format!("distribution = \"Weibull rate multipliers, 8 populations\"\nshape_k = {k:.6}\n"),
    ))
}

fn saturating_phi(draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
    let ore = draw.ore(false);
    let classes = draw.classes().clone();
    let delta = draw.uniform(0.3, 0.5);
    let s = classes.sieves_mm();
    // Phi_j reaches 1 at a parent between the 4th and the 8th sieve.
    let at = draw.uniform(3.0, 8.0).floor() as usize;
    let phi = (s[at] / s[0]).powf(delta);
    let b = ore.breakage;
    let system = per_parent_system(
        ore.system(&classes)?.selection_rates().to_vec(),
        &classes,
        |j| ((phi * (s[j] / s[0]).powf(-delta)).min(1.0), b.gamma, b.beta),
    )?;
    Ok(ore_hiding(
        ore,
        Box::new(FirstOrder(system)),
        format!(
            "phi_j = \"min(1, Phi (s_j/s_1)^-delta)\"\nphi = {phi:.6}\ndelta = {delta:.6}\nsaturates_at_sieve_mm = {:.6}\n",
            s[at]
        ),
    ))
}

fn parent_gamma(draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
    let ore = draw.ore(false);
    let classes = draw.classes().clone();
    let delta_g = draw.uniform(0.08, 0.16);
    let s = classes.sieves_mm();
    let b = ore.breakage;
    let system = per_parent_system(
        ore.system(&classes)?.selection_rates().to_vec(),
        &classes,
        |j| {
            let gamma = (b.gamma * (s[j] / s[0]).powf(-delta_g)).min(0.9 * b.beta);
            (b.phi, gamma, b.beta)
        },
    )?;
    Ok(ore_hiding(
        ore,
        Box::new(FirstOrder(system)),
        format!("gamma_j = \"gamma (s_j/s_1)^-delta_g\"\ndelta_g = {delta_g:.6}\n"),
    ))
}

fn sharp_step(draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
    let mut ore = draw.ore(false);
    // A maximum near the coarsest feed, so its class still breaks measurably within
    // 30 min (a fall-off over 1.2-2.5 mm as steep as this leaves it unbroken, data no
    // user would fit).
    let mu = draw.uniform(3.0, 4.0);
    let lambda = draw.uniform(5.0, 9.0);
    ore.selection =
        AustinSelection::with_maximum(ore.selection.a_per_min, ore.selection.alpha, mu, lambda);
    Ok(ore_hiding(
        ore,
        Box::new(FirstOrder(ore.system(draw.classes())?)),
        format!("mu_mm = {mu:.6}\nlambda = {lambda:.6}\n"),
    ))
}

fn finest_chips(draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
    let ore = draw.ore(false);
    let system = ore.system(draw.classes())?;
    let k = draw.uniform(0.01, 0.04);
    let chip_size_mm = [0.075, 0.106, 0.150][(draw.uniform(0.0, 3.0).floor() as usize).min(2)];
    let model = ChippingGrinding::new(&system, draw.classes(), k, chip_size_mm)?;
    Ok(ore_hiding(
        ore,
        Box::new(model),
        format!("chip_rate_per_min = {k:.6}\nchip_size_mm = {chip_size_mm}\n"),
    ))
}

fn broken_power_law(draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
    let ore = draw.ore(false);
    let classes = draw.classes().clone();
    let base = ore.system(&classes)?;
    let break_mm = draw.uniform(0.5f64.ln(), 2.0f64.ln()).exp();
    let above = draw.uniform(0.3, 0.8);
    let below = draw.uniform(1.6, 2.4);
    let at_break = ore.selection.rate_at(break_mm);
    let n = classes.n_classes();
    let mut rates = vec![0.0; n];
    for (k, r) in rates.iter_mut().enumerate().take(n - 1) {
        let x = classes.upper_size_mm(k);
        let exponent = if x >= break_mm { above } else { below };
        *r = at_break * (x / break_mm).powf(exponent);
    }
    let system = BatchGrinding::new(rates, base.breakage().clone())?;
    Ok(ore_hiding(
        ore,
        Box::new(FirstOrder(system)),
        format!("break_mm = {break_mm:.6}\nalpha_above = {above:.6}\nalpha_below = {below:.6}\n"),
    ))
}

/// A random ore whose parent classes have their own D6: `phi`, `gamma`, `beta` each
/// moved at random by up to `spread` (`[phi, gamma, beta]`) from the ore's, for every
/// parent class, or (`feed_classes_only`) for the four feed classes of the hidden-effect
/// tests only, the other parents keeping the ore's D6.
pub fn per_parent_draw(
    draw: &mut HiddenDraw<'_>,
    spread: [f64; 3],
    feed_classes_only: bool,
) -> Result<Hidden, SolveError> {
    let ore = draw.ore(false);
    let classes = draw.classes().clone();
    let b = ore.breakage;
    let n = classes.n_classes();
    let d6: Vec<(f64, f64, f64)> = (0..n - 1)
        .map(|j| {
            if feed_classes_only && !crate::synth::hidden::HIDDEN_FEED_CLASSES.contains(&j) {
                return (b.phi, b.gamma, b.beta);
            }
            let phi = (b.phi + draw.uniform(-spread[0], spread[0])).clamp(0.05, 0.95);
            let gamma = (b.gamma + draw.uniform(-spread[1], spread[1])).max(0.3);
            let beta = (b.beta + draw.uniform(-spread[2], spread[2])).max(gamma + 1.0);
            (phi, gamma, beta)
        })
        .collect();
    let system = per_parent_system(
        ore.system(&classes)?.selection_rates().to_vec(),
        &classes,
        |j| d6[j],
    )?;
    let table: Vec<String> = d6
        .iter()
        .map(|(p, g, b)| format!("[{p:.4}, {g:.4}, {b:.4}]"))
        .collect();
    Ok(ore_hiding(
        ore,
        Box::new(FirstOrder(system)),
        format!("phi_gamma_beta_per_parent = [{}]\n", table.join(", ")),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::hidden::hidden_effect_dataset;

    #[test]
    fn every_form_makes_a_dataset_that_names_its_form_and_differs_from_the_control() {
        let control = hidden_effect_dataset(None, 1001).unwrap();
        for form in all_forms() {
            let d = hidden_effect_dataset(Some(&form), 1001).unwrap();
            assert!(
                d.truth_toml.contains(&format!("form = \"{}\"", form.name)),
                "{form:?}"
            );
            assert!(d.dataset_toml.contains(&format!("--form {}", form.name)));
            assert_ne!(d.records, control.records, "{form:?} hides nothing");
            assert_eq!(
                form_by_name(form.effect, form.name).unwrap().name,
                form.name
            );
        }
    }

    #[test]
    fn the_time_factor_is_exact_in_false_time_and_the_mixture_keeps_the_mean_rate() {
        // kappa(t) = 1 / (1 + c t / 10): theta(t) = integral of kappa.
        let c: f64 = 1.3;
        let theta = |t: f64| 10.0 / c * (1.0 + c * t / 10.0).ln();
        let h = 1e-5;
        for t in [0.5, 5.0, 30.0] {
            let kappa = (theta(t + h) - theta(t - h)) / (2.0 * h);
            assert!((kappa - 1.0 / (1.0 + c * t / 10.0)).abs() < 1e-8);
        }
        // The five-node Gauss-Hermite rule integrates exp(sigma z) to exp(sigma^2 / 2)
        // within 1e-4 at sigma = 1.2, and its weights sum to 1.
        let rule = crate::quadrature::normal_rule(LOGNORMAL_NODES);
        assert!((rule.iter().map(|q| q.weight).sum::<f64>() - 1.0).abs() < 1e-12);
        let sigma: f64 = 1.2;
        let m: f64 = rule
            .iter()
            .map(|q| q.weight * (sigma * q.value).exp())
            .sum();
        assert!((m / (sigma * sigma / 2.0).exp() - 1.0).abs() < 1e-3, "{m}");
        // The Weibull rule keeps the mean; its coefficient of variation is the Weibull's,
        // sqrt(G(1 + 2/k) / G(1 + 1/k)^2 - 1): 1 at k = 1 (the exponential, exact for
        // the rule) and 0.6790 at k = 1.5 (Abramowitz and Stegun's Gamma values), to 1 %
        // there: u^(1/k) is no polynomial, so the eight-node rule is a close discrete
        // stand-in for the Weibull, and that discrete mixture is what the data hide.
        for (k, cv, tol) in [(1.0, 1.0, 1e-12), (1.5, 0.6790, 1e-2)] {
            let m = weibull_multipliers(k);
            let mean: f64 = m.iter().map(|(w, f)| w * f).sum();
            let var: f64 = m.iter().map(|(w, f)| w * (f - 1.0).powi(2)).sum();
            assert!((mean - 1.0).abs() < 1e-12, "k {k}: {mean}");
            assert!((var.sqrt() - cv).abs() < tol, "k {k}: {}", var.sqrt());
        }
    }
}
