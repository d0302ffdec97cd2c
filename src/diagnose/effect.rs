//! # The candidate effects of docs/theory.md §6, each a model extension with a signature
//!
//! Every effect a simple first-order, normalisable model misses is one type implementing
//! [`Effect`]: its identifier (docs/theory.md §6), a plain-language explanation, its
//! diagnostic [`Signature`] computed from the data and the current model, and how it
//! extends the model ([`Effect::configure`], [`Effect::parameters`], [`Effect::kinetics`],
//! see [`crate::diagnose::model`]); its [`Scope`] says which refit of
//! [`crate::diagnose::select`] fits the extended model. Its identifier and the generator of
//! synthetic data hiding it ([`HiddenEffect`]) sit next to it, so an effect is written
//! in one place: adding one is adding one type here and its line in [`all_effects`], and
//! the calibration suite, `grindkin synth hidden --effect` and `grindkin diagnose` all
//! take it from that list.
//!
//! This module is the leaf of the diagnosis: it uses only [`crate::diagnose::signature`]
//! and the layers below (fit, synth, pbm); the model, the refits and the workflow use it.
//!
//! | identifier | extension | extra parameters |
//! |---|---|---|
//! | `fines_cushioning` | `S_i(t) = S_i / (1 + c F(t))`, `F` = fraction passing the finest sieve | `c` |
//! | `rate_relaxation` (a form of `fines_cushioning`) | every rate times `kappa(t) = kappa_inf + (1 - kappa_inf) exp(-t / tau)`, solved in false time | `kappa_inf`, `tau` |
//! | `strength_distribution` | every class holds a weak share `f` breaking `rho` times faster than the rest (initial mean rate kept) | `f`, `rho` |
//! | `three_populations` (a form of `strength_distribution`) | a fast, a middle and a slow population in every class (shares `f_fast` and `f_slow` of the rest, rate ratios `rho_fast` and `rho_slow`, initial mean rate kept) | `f_fast`, `f_slow`, `rho_fast`, `rho_slow` |
//! | `rate_distribution` (a form of `strength_distribution`) | the rates within every class gamma-distributed around `S_i` ([`crate::pbm::effects::gamma_rate_multipliers`]), progeny inheriting their parent's strength | `cv` |
//! | `lognormal_rates` (a form of `strength_distribution`) | the rates within every class log-normal around `S_i` ([`crate::pbm::effects::lognormal_rate_multipliers`]), progeny inheriting their parent's strength | `sigma_ln` |
//! | `non_normalizable_breakage` | D6 with `Phi_j = Phi (s_j/s_1)^-delta` | `delta` |
//! | `parent_gamma` (a form of `non_normalizable_breakage`) | D6 with `gamma_j = gamma (s_j/s_1)^-delta_gamma`, the fine branch following the parent's size | `delta_gamma` |
//! | `coarse_abnormal_breakage` | D5's coarse-size factor `1 / (1 + (x/mu)^Lambda)` | `mu`, `lambda` |
//! | `selection_shape` | a free-form rate per class held smooth by D23's roughness penalty (weight [`SHAPE_SMOOTHNESS`]) instead of D5 | one rate per reference class, replacing `a`, `alpha` (and `mu`, `lambda`) |
//! | `per_parent_breakage` | every feed class of the mono-sized tests its own D6 (the thesis's per-class table), the other parents sharing one | `phi_k`, `gamma_k`, `beta_k` per feed class |
//! | `chipping` | a surface-breakage rate `k_c` of every class whose chips land below a chip size `x_c` as `(x/x_c)^1` | `k_c`, `x_c` |
//! | `blend_interaction` | blend components' rates scaled by an energy split and a pairwise excess efficiency ([`crate::blend`]) | `theta`, `beta_km` |

use crate::diagnose::signature::{self, Evidence, Signature};
use crate::error::{ModelError, SolveError};
use crate::fit::data::FitData;
use crate::fit::model::{AustinModel, SelectionForm};
use crate::fit::params::{Parameter, Transform};
use crate::pbm::batch::BatchGrinding;
use crate::pbm::breakage::{AustinBreakage, BreakageFunction, BreakageMatrix};
use crate::pbm::effects::{
    gamma_rate_multipliers, lognormal_rate_multipliers, relaxing_false_time_min, ChippingGrinding,
    CushionedGrinding, FalseTimeGrinding, FirstOrder, MixtureGrinding, TwoStrengthGrinding,
};
use crate::pbm::false_time::Population;
use crate::sizes::SizeClasses;
use crate::synth::hidden::{BlendTruth, Hidden, HiddenDraw, HiddenEffect};

/// Which part of a dataset an effect is tested on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scope {
    /// The pure tests of one ore (the effect changes that ore's kinetics).
    Ore,
    /// The blend tests, with every ore's own model held fixed.
    Blend,
}

/// What an effect does to the kinetics of D1 (steps 2-4 of [`crate::diagnose::model`]). `values` are
/// the natural values of the effect's own parameters ([`Effect::parameters`]).
pub trait Kinetics: Sync {
    /// A breakage matrix on `classes` in place of D6's, given the base model's D6 `base`
    /// (natural values, `Phi_j` referred to `top_sieve_mm`, the coarsest sieve of the
    /// reference series \[mm\]); `None` (the default) keeps D6's.
    fn breakage(
        &self,
        _values: &[f64],
        _base: &AustinBreakage,
        _classes: &SizeClasses,
        _top_sieve_mm: f64,
    ) -> Result<Option<BreakageMatrix>, ModelError> {
        Ok(None)
    }

    /// Changes the linear system (rates and progeny) on `classes`.
    fn modify_system(
        &self,
        _values: &[f64],
        _classes: &SizeClasses,
        system: BatchGrinding,
    ) -> Result<BatchGrinding, ModelError> {
        Ok(system)
    }

    /// Splits each population of `populations` further (default: no change).
    fn populations(
        &self,
        _values: &[f64],
        _populations: &mut Vec<Population>,
    ) -> Result<(), ModelError> {
        Ok(())
    }

    /// Moves the grinding times `times_min` \[min\] to the false times `theta(t)` \[min\]
    /// of a common time factor `kappa(t)` on every rate (docs/theory.md §2.5), in place;
    /// returns whether it did (default: D1's own clock).
    fn false_time(&self, _values: &[f64], _times_min: &mut [f64]) -> Result<bool, ModelError> {
        Ok(false)
    }

    /// Adds `u_i` [-] of a common slowdown `1 / (1 + sum_i u_i w_i)` of all rates to
    /// `weights` (one per class of `classes`, pan last); returns whether it did.
    fn slowdown(
        &self,
        _values: &[f64],
        _classes: &SizeClasses,
        _weights: &mut [f64],
    ) -> Result<bool, ModelError> {
        Ok(false)
    }
}

/// A physical effect the baseline misses, as a model extension (see the module docs).
///
/// Its identifier (docs/theory.md §6) and its synthetic-data generator are the
/// supertrait [`HiddenEffect`]: an effect cannot be written without the generator the
/// calibration suite tests its detection on.
pub trait Effect: HiddenEffect + Send + Sync + std::fmt::Debug {
    /// What the effect is, physically, in one or two plain sentences.
    fn explanation(&self) -> &'static str;

    /// The model extension, as a formula.
    fn extension(&self) -> &'static str;

    /// The effect this candidate is a form of, as the diagnosis names it: two candidates
    /// may be two formulations of one physical effect (docs/theory.md §6), and the
    /// diagnosis then names the effect and reports the candidate as its form. Default:
    /// the candidate's own identifier.
    fn family(&self) -> &'static str {
        HiddenEffect::identifier(self)
    }

    /// Where it is tested.
    fn scope(&self) -> Scope {
        Scope::Ore
    }

    /// Its diagnostic signature in the data, given the current model's predictions.
    fn signature(&self, evidence: &Evidence<'_>) -> Signature;

    /// Whether it can still be added to `model` (not already in it).
    fn applies_to(&self, model: &AustinModel, effects: &[&str]) -> bool {
        let _ = model;
        !effects.contains(&HiddenEffect::identifier(self))
    }

    /// Whether this effect's extension contains the effect `other`'s as a special case
    /// (the free-form selection function has every bend of D5's coarse-size factor). A
    /// diagnosis names the more general one only if it beats the special case by the
    /// acceptance test itself. Default: no.
    fn generalises(&self, _other: &str) -> bool {
        false
    }

    /// The simpler candidate this one refines, if its cost is paid only where that one
    /// shows: the candidate is then fitted only at a stage where the simpler one passes
    /// the significance screen against the current model and is not refused (it could
    /// be chosen). A refinement that must beat its special case to be named
    /// ([`Effect::generalises`]), or another shape of the same one-parameter
    /// distribution, has little to win where the simpler one does not even show.
    /// Default: none (always fitted).
    fn refines(&self) -> Option<&'static str> {
        None
    }

    /// Changes the D5/D6 forms of the base model (step 1 of [`crate::diagnose::model`]).
    fn configure(&self, _base: &mut AustinModel, _data: &FitData) {}

    /// The effect's own parameters, beyond the base model's.
    fn parameters(&self, _data: &FitData) -> Vec<Parameter> {
        Vec::new()
    }

    /// Values of parameters (by name) at which the extended model equals the model it
    /// extends, or comes as close as the bounds allow: a start from which the refit can
    /// never end worse than the current model.
    fn null_values(&self, _data: &FitData) -> Vec<(&'static str, f64)> {
        Vec::new()
    }

    /// Its kinetics beyond the D5/D6 forms, if any (steps 2-4).
    fn kinetics(&self) -> Option<&dyn Kinetics> {
        None
    }
}

/// Every effect of docs/theory.md §6, in the order of its table.
pub fn all_effects() -> Vec<&'static dyn Effect> {
    vec![
        &FinesCushioning,
        &RateRelaxation,
        &StrengthDistribution,
        &ThreePopulations,
        &RateDistribution,
        &LognormalRates,
        &NonNormalizableBreakage,
        &ParentGamma,
        &CoarseAbnormalBreakage,
        &Chipping,
        &BlendInteraction,
        &SelectionShape,
        &PerParentBreakage,
    ]
}

/// The effect with identifier `id`.
pub fn effect_by_identifier(id: &str) -> Option<&'static dyn Effect> {
    all_effects().into_iter().find(|e| e.identifier() == id)
}

/// The effect the candidate `id` is a form of ([`Effect::family`]); `id` itself if it
/// names no registered candidate (`none`).
pub fn family_of(id: &'static str) -> &'static str {
    effect_by_identifier(id).map_or(id, |e| e.family())
}

/// Splits every population of `populations` into one per `(share, factor)` of
/// `multipliers`: its mass share times `share`, its rates times `factor` (a strength
/// distribution within every class, progeny inheriting their parent's part).
fn split_populations(populations: &mut Vec<Population>, multipliers: &[(f64, f64)]) {
    let old = std::mem::take(populations);
    for p in old {
        for &(share, factor) in multipliers {
            populations.push(Population {
                share: p.share * share,
                rate_factor: p.rate_factor * factor,
            });
        }
    }
}

/// `fines_cushioning`: accumulating fines absorb impact energy and slow every rate,
/// `S_i(t) = S_i / (1 + c F(t))` with `F` the fraction passing the finest sieve (the pan).
/// The finest sieve is the natural fines measure of a sieve series; with the 0.075 mm
/// sieve of the usual series it is also the fines size of the hidden-effect generator.
#[derive(Debug, Clone, Copy)]
pub struct FinesCushioning;

impl Kinetics for FinesCushioning {
    fn slowdown(
        &self,
        values: &[f64],
        classes: &SizeClasses,
        weights: &mut [f64],
    ) -> Result<bool, ModelError> {
        weights[classes.pan()] += values[0];
        Ok(true)
    }
}

/// Hidden in synthetic data as: `c` in [2, 6], fines = passing 0.075 mm, on a random base ore.
impl HiddenEffect for FinesCushioning {
    fn identifier(&self) -> &'static str {
        "fines_cushioning"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let ore = draw.ore(false);
        let system = ore.system(draw.classes())?;
        let c = draw.uniform(2.0, 6.0);
        let model = CushionedGrinding::new(system, draw.classes(), c, 0.075)?;
        Ok(Hidden::Ore {
            ore,
            model: Box::new(model),
            parameters: format!("strength = {c:.6}\nfines_size_mm = 0.075\n"),
        })
    }
}

impl Effect for FinesCushioning {
    fn explanation(&self) -> &'static str {
        "accumulating fines absorb impact energy: every class breaks slower as grinding \
         proceeds, in step with the fines content of the charge"
    }
    fn extension(&self) -> &'static str {
        "S_i(t) = S_i / (1 + c F(t)), F = fraction passing the finest sieve"
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::slowdown_everywhere(evidence)
    }
    fn parameters(&self, _data: &FitData) -> Vec<Parameter> {
        vec![Parameter::new(
            "c",
            "-",
            "cushioning strength: all rates are divided by 1 + c F, F the fraction passing \
             the finest sieve",
            Transform::LogLogistic {
                lo: 1e-4,
                hi: 200.0,
            },
            1.0,
            (0.3, 8.0),
        )]
    }
    fn null_values(&self, _data: &FitData) -> Vec<(&'static str, f64)> {
        vec![("c", 1e-4)]
    }
    fn kinetics(&self) -> Option<&dyn Kinetics> {
        Some(self)
    }
}

/// `rate_relaxation`: fines cushioning as a common time factor on every rate, relaxing
/// from 1 to `kappa_inf` with the time constant `tau` (docs/theory.md §6.1 (c)): the form
/// for data whose slowdown follows time rather than the fines content, and the only one
/// that also describes **acceleration** (`kappa_inf > 1`). Solved exactly in false time.
#[derive(Debug, Clone, Copy)]
pub struct RateRelaxation;

impl Kinetics for RateRelaxation {
    fn false_time(&self, values: &[f64], times_min: &mut [f64]) -> Result<bool, ModelError> {
        let (kappa_inf, tau_min) = (values[0], values[1]);
        if !(kappa_inf > 0.0 && kappa_inf.is_finite() && tau_min > 0.0 && tau_min.is_finite()) {
            return Err(ModelError::Selection(format!(
                "time factor kappa_inf = {kappa_inf} and tau = {tau_min} min must be > 0"
            )));
        }
        for t in times_min.iter_mut() {
            *t = relaxing_false_time_min(*t, kappa_inf, tau_min);
        }
        Ok(true)
    }
}

/// Hidden in synthetic data as: a deceleration to `kappa_inf` in [0.25, 0.5] or an
/// acceleration to [1.5, 2.5] (even odds), `tau` in [2, 8] min, on a random base ore.
impl HiddenEffect for RateRelaxation {
    fn identifier(&self) -> &'static str {
        "rate_relaxation"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let ore = draw.ore(false);
        let system = ore.system(draw.classes())?;
        let kappa_inf = if draw.uniform(0.0, 1.0) < 0.5 {
            draw.uniform(0.25, 0.5)
        } else {
            draw.uniform(1.5, 2.5)
        };
        let tau_min = draw.uniform(2.0, 8.0);
        let model = FalseTimeGrinding::new(system, move |t| {
            relaxing_false_time_min(t, kappa_inf, tau_min)
        });
        Ok(Hidden::Ore {
            ore,
            model: Box::new(model),
            parameters: format!("kappa_inf = {kappa_inf:.6}\ntau_min = {tau_min:.6}\n"),
        })
    }
}

impl Effect for RateRelaxation {
    fn explanation(&self) -> &'static str {
        "every class breaks at a rate that drifts with grinding time by one common factor: \
         down as fines cushion the impacts, or up (acceleration) as in wet grinding at high \
         solids"
    }
    fn extension(&self) -> &'static str {
        "S_i(t) = kappa(t) S_i, kappa = kappa_inf + (1 - kappa_inf) exp(-t / tau)"
    }
    /// A common time factor on every rate is fines cushioning's form (c) (§6.1).
    fn family(&self) -> &'static str {
        HiddenEffect::identifier(&FinesCushioning)
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::slowdown_everywhere(evidence)
    }
    fn parameters(&self, _data: &FitData) -> Vec<Parameter> {
        vec![
            Parameter::new(
                "kappa_inf",
                "-",
                "late rates over initial rates: below 1 a slowdown, above 1 an acceleration",
                Transform::LogLogistic { lo: 0.02, hi: 20.0 },
                0.5,
                (0.25, 2.0),
            ),
            Parameter::new(
                "tau",
                "min",
                "time constant over which the rates relax to kappa_inf times their initial \
                 values",
                Transform::LogLogistic {
                    lo: 0.05,
                    hi: 500.0,
                },
                5.0,
                (1.0, 20.0),
            ),
        ]
    }
    fn null_values(&self, _data: &FitData) -> Vec<(&'static str, f64)> {
        vec![("kappa_inf", 1.0)]
    }
    fn kinetics(&self) -> Option<&dyn Kinetics> {
        Some(self)
    }
}

/// `strength_distribution`: every class holds a weak share `f` whose rates are `rho`
/// times those of the strong rest, scaled so the initial mean rate is the base `S_i`
/// (`f m_w + (1 - f) m_s = 1`, `m_w = rho m_s`); progeny inherit their parent's strength.
#[derive(Debug, Clone, Copy)]
pub struct StrengthDistribution;

impl Kinetics for StrengthDistribution {
    fn populations(
        &self,
        values: &[f64],
        populations: &mut Vec<Population>,
    ) -> Result<(), ModelError> {
        let (f, rho) = (values[0], values[1]);
        if !(f > 0.0 && f < 1.0 && rho >= 1.0 && rho.is_finite()) {
            return Err(ModelError::Selection(format!(
                "weak share f = {f} must be in (0, 1) and the rate ratio rho = {rho} >= 1"
            )));
        }
        let strong = 1.0 / (f * rho + 1.0 - f);
        split_populations(populations, &[(f, strong * rho), (1.0 - f, strong)]);
        Ok(())
    }
}

/// Hidden in synthetic data as: weak share `f` in [0.25, 0.6], rate ratio in [4, 10].
impl HiddenEffect for StrengthDistribution {
    fn identifier(&self) -> &'static str {
        "strength_distribution"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let ore = draw.ore(false);
        let system = ore.system(draw.classes())?;
        let f = draw.uniform(0.25, 0.6);
        let rho = draw.uniform(4.0, 10.0);
        let model = TwoStrengthGrinding::new(&system, f, rho)?;
        Ok(Hidden::Ore {
            ore,
            model: Box::new(model),
            parameters: format!("weak_fraction = {f:.6}\nrate_ratio = {rho:.6}\n"),
        })
    }
}

impl Effect for StrengthDistribution {
    fn explanation(&self) -> &'static str {
        "each size class holds weak and strong particles: the weak ones break first, so the \
         survivors break ever slower and the first-order plot bends from the start"
    }
    fn extension(&self) -> &'static str {
        "w = f w(rho m_s S, t) + (1 - f) w(m_s S, t), m_s = 1 / (f rho + 1 - f)"
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::two_slopes(evidence)
    }
    fn parameters(&self, _data: &FitData) -> Vec<Parameter> {
        vec![
            Parameter::new(
                "f",
                "-",
                "mass share of weak particles in every class",
                Transform::Logistic { lo: 0.0, hi: 1.0 },
                0.4,
                (0.15, 0.7),
            ),
            Parameter::new(
                "rho",
                "-",
                "rate of the weak particles over that of the strong ones",
                Transform::LogLogistic { lo: 1.0, hi: 200.0 },
                4.0,
                (2.0, 15.0),
            ),
        ]
    }
    fn null_values(&self, _data: &FitData) -> Vec<(&'static str, f64)> {
        vec![("f", 0.3), ("rho", 1.0)]
    }
    fn kinetics(&self) -> Option<&dyn Kinetics> {
        Some(self)
    }
}

/// `three_populations`: the discrete strength distribution one step beyond
/// [`StrengthDistribution`]: every class holds a fast, a middle and a slow population,
/// the fast share `f_fast`, the slow share `f_slow` of the rest, their rates `rho_fast`
/// times the middle's and the middle's `rho_slow` times the slow one's, scaled so the
/// initial mean rate is the base `S_i`; progeny inherit their parent's strength.
///
/// Three free nodes and weights follow the survival curve of any strength distribution
/// over a batch test's times closely (a three-point Gauss rule of the distribution keeps
/// its first five moments), so this is the form that still fits when the distribution is
/// neither two populations nor a gamma or a log-normal. It generalises the two
/// populations (`rho_fast` or `rho_slow` = 1), which it must beat to be named.
#[derive(Debug, Clone, Copy)]
pub struct ThreePopulations;

impl ThreePopulations {
    /// `(share, rate factor)` of the fast, middle and slow populations for the natural
    /// values `[f_fast, f_slow, rho_fast, rho_slow]`, the mean factor 1.
    fn multipliers(values: &[f64]) -> Result<[(f64, f64); 3], ModelError> {
        let (f_fast, f_slow, rho_fast, rho_slow) = (values[0], values[1], values[2], values[3]);
        let share_ok = |f: f64| f > 0.0 && f < 1.0;
        let ratio_ok = |r: f64| r >= 1.0 && r.is_finite();
        if !(share_ok(f_fast) && share_ok(f_slow) && ratio_ok(rho_fast) && ratio_ok(rho_slow)) {
            return Err(ModelError::Selection(format!(
                "shares f_fast = {f_fast}, f_slow = {f_slow} must be in (0, 1) and the rate \
                 ratios rho_fast = {rho_fast}, rho_slow = {rho_slow} >= 1"
            )));
        }
        let fast = f_fast;
        let slow = (1.0 - f_fast) * f_slow;
        let middle = 1.0 - fast - slow;
        let m_slow = 1.0 / (fast * rho_fast * rho_slow + middle * rho_slow + slow);
        Ok([
            (fast, m_slow * rho_fast * rho_slow),
            (middle, m_slow * rho_slow),
            (slow, m_slow),
        ])
    }
}

impl Kinetics for ThreePopulations {
    fn populations(
        &self,
        values: &[f64],
        populations: &mut Vec<Population>,
    ) -> Result<(), ModelError> {
        split_populations(populations, &Self::multipliers(values)?);
        Ok(())
    }
}

/// Hidden in synthetic data as: `f_fast` in [0.15, 0.4], `f_slow` in [0.25, 0.6], both
/// rate ratios in [2.5, 6], on a random base ore.
impl HiddenEffect for ThreePopulations {
    fn identifier(&self) -> &'static str {
        "three_populations"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let ore = draw.ore(false);
        let system = ore.system(draw.classes())?;
        let values = [
            draw.uniform(0.15, 0.4),
            draw.uniform(0.25, 0.6),
            draw.uniform(2.5, 6.0),
            draw.uniform(2.5, 6.0),
        ];
        let multipliers = Self::multipliers(&values)?;
        let model = MixtureGrinding::scaled(&system, &multipliers)?;
        Ok(Hidden::Ore {
            ore,
            model: Box::new(model),
            parameters: format!(
                "f_fast = {:.6}\nf_slow = {:.6}\nrho_fast = {:.6}\nrho_slow = {:.6}\n",
                values[0], values[1], values[2], values[3]
            ),
        })
    }
}

impl Effect for ThreePopulations {
    fn explanation(&self) -> &'static str {
        "the particles of a size class differ in strength, in a way neither two populations \
         nor a smooth gamma or log-normal spread describes: three populations (fast, middle, \
         slow) follow the survivors' ever slower breakage"
    }
    fn extension(&self) -> &'static str {
        "w = sum_k q_k w(m_k S, t) over a fast, a middle and a slow population, \
         m_fast = rho_fast m_mid, m_mid = rho_slow m_slow, sum_k q_k m_k = 1"
    }
    /// Three populations are the strength distribution's form (a) with one more node.
    fn family(&self) -> &'static str {
        HiddenEffect::identifier(&StrengthDistribution)
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::two_slopes(evidence)
    }
    fn generalises(&self, other: &str) -> bool {
        other == HiddenEffect::identifier(&StrengthDistribution)
    }
    /// Four parameters and three populations: fitted where two populations show.
    fn refines(&self) -> Option<&'static str> {
        Some(HiddenEffect::identifier(&StrengthDistribution))
    }
    fn parameters(&self, _data: &FitData) -> Vec<Parameter> {
        let share = |name, description, start, range| {
            Parameter::new(
                name,
                "-",
                description,
                Transform::Logistic { lo: 0.0, hi: 1.0 },
                start,
                range,
            )
        };
        let ratio = |name, description| {
            Parameter::new(
                name,
                "-",
                description,
                Transform::LogLogistic { lo: 1.0, hi: 200.0 },
                3.0,
                (1.5, 8.0),
            )
        };
        vec![
            share(
                "f_fast",
                "mass share of the fast particles in every class",
                0.3,
                (0.1, 0.5),
            ),
            share(
                "f_slow",
                "mass share of the slow particles in the rest of every class",
                0.4,
                (0.15, 0.7),
            ),
            ratio(
                "rho_fast",
                "rate of the fast particles over that of the middle ones",
            ),
            ratio(
                "rho_slow",
                "rate of the middle particles over that of the slow ones",
            ),
        ]
    }
    fn null_values(&self, _data: &FitData) -> Vec<(&'static str, f64)> {
        vec![
            ("f_fast", 0.3),
            ("f_slow", 0.4),
            ("rho_fast", 1.0),
            ("rho_slow", 1.0),
        ]
    }
    fn kinetics(&self) -> Option<&dyn Kinetics> {
        Some(self)
    }
}

/// `rate_distribution`: a continuous distribution of strength, the rates of the
/// particles of every class gamma-distributed around the class's `S_i` with coefficient
/// of variation `cv` (docs/theory.md §6.2 (c)), progeny inheriting their parent's
/// strength: the charge is [`crate::pbm::effects::GAMMA_RATE_NODES`] populations of the
/// gamma rule, the initial mean rate kept.
#[derive(Debug, Clone, Copy)]
pub struct RateDistribution;

impl Kinetics for RateDistribution {
    fn populations(
        &self,
        values: &[f64],
        populations: &mut Vec<Population>,
    ) -> Result<(), ModelError> {
        split_populations(populations, &gamma_rate_multipliers(values[0])?);
        Ok(())
    }
}

/// Hidden in synthetic data as: `cv` in [0.5, 1.1], on a random base ore.
impl HiddenEffect for RateDistribution {
    fn identifier(&self) -> &'static str {
        "rate_distribution"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let ore = draw.ore(false);
        let system = ore.system(draw.classes())?;
        let cv = draw.uniform(0.5, 1.1);
        let model = MixtureGrinding::scaled(&system, &gamma_rate_multipliers(cv)?)?;
        Ok(Hidden::Ore {
            ore,
            model: Box::new(model),
            parameters: format!("distribution = \"gamma rates\"\ncv = {cv:.6}\n"),
        })
    }
}

impl Effect for RateDistribution {
    fn explanation(&self) -> &'static str {
        "the particles of a size class differ in strength continuously: the weakest break \
         first, so the survivors break ever slower and the first-order plot curves from the \
         start, without the two straight branches of two populations"
    }
    fn extension(&self) -> &'static str {
        "w = sum_k q_k w(m_k S, t), (q_k, m_k) the 8-node rule of a gamma distribution of mean \
         1 and coefficient of variation cv"
    }
    /// A continuous distribution of rates is the strength distribution's form (c) (§6.2).
    fn family(&self) -> &'static str {
        HiddenEffect::identifier(&StrengthDistribution)
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::two_slopes(evidence)
    }
    fn parameters(&self, _data: &FitData) -> Vec<Parameter> {
        vec![Parameter::new(
            "cv",
            "-",
            "coefficient of variation of the rates of the particles within a class",
            Transform::LogLogistic { lo: 1e-3, hi: 4.0 },
            0.6,
            (0.3, 1.5),
        )]
    }
    fn null_values(&self, _data: &FitData) -> Vec<(&'static str, f64)> {
        vec![("cv", 1e-3)]
    }
    fn kinetics(&self) -> Option<&dyn Kinetics> {
        Some(self)
    }
}

/// `lognormal_rates`: a continuous distribution of strength, the rates of the particles
/// of every class log-normally distributed around the class's `S_i` with a standard
/// deviation `sigma_ln` of the log rate (docs/theory.md §6.2 (c); the shape of Tavares and
/// King's fracture-energy distributions, D18, carried over to rates), progeny inheriting
/// their parent's strength: the charge is
/// [`crate::pbm::effects::LOGNORMAL_RATE_NODES`] populations of the Gauss-Hermite rule,
/// the initial mean rate kept. Its tails differ from those of the gamma of
/// [`RateDistribution`]: more fast particles, and no pile-up of nearly unbreakable ones.
#[derive(Debug, Clone, Copy)]
pub struct LognormalRates;

impl Kinetics for LognormalRates {
    fn populations(
        &self,
        values: &[f64],
        populations: &mut Vec<Population>,
    ) -> Result<(), ModelError> {
        split_populations(populations, &lognormal_rate_multipliers(values[0])?);
        Ok(())
    }
}

/// Hidden in synthetic data as: `sigma_ln` in [0.4, 0.9], on a random base ore (the
/// held-out form `strength_distribution / lognormal` of [`crate::synth::forms`] draws
/// [0.7, 1.2] with a five-node rule).
impl HiddenEffect for LognormalRates {
    fn identifier(&self) -> &'static str {
        "lognormal_rates"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let ore = draw.ore(false);
        let system = ore.system(draw.classes())?;
        let sigma = draw.uniform(0.4, 0.9);
        let model = MixtureGrinding::scaled(&system, &lognormal_rate_multipliers(sigma)?)?;
        Ok(Hidden::Ore {
            ore,
            model: Box::new(model),
            parameters: format!("distribution = \"lognormal rates\"\nsigma_ln = {sigma:.6}\n"),
        })
    }
}

impl Effect for LognormalRates {
    fn explanation(&self) -> &'static str {
        "the particles of a size class differ in strength continuously, their strengths \
         log-normal as measured fracture energies are: the weakest break first, so the \
         survivors break ever slower and the first-order plot curves from the start"
    }
    fn extension(&self) -> &'static str {
        "w = sum_k q_k w(m_k S, t), (q_k, m_k) the 8-node Gauss-Hermite rule of a log-normal \
         of mean 1 and log standard deviation sigma_ln"
    }
    /// A continuous distribution of rates is the strength distribution's form (c) (§6.2).
    fn family(&self) -> &'static str {
        HiddenEffect::identifier(&StrengthDistribution)
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::two_slopes(evidence)
    }
    /// Another one-parameter spread of the rates (eight populations): fitted where the
    /// gamma's shows.
    fn refines(&self) -> Option<&'static str> {
        Some(HiddenEffect::identifier(&RateDistribution))
    }
    fn parameters(&self, _data: &FitData) -> Vec<Parameter> {
        vec![Parameter::new(
            "sigma_ln",
            "-",
            "standard deviation of the log rates of the particles within a class",
            Transform::LogLogistic { lo: 1e-3, hi: 3.0 },
            0.6,
            (0.3, 1.3),
        )]
    }
    fn null_values(&self, _data: &FitData) -> Vec<(&'static str, f64)> {
        vec![("sigma_ln", 1e-3)]
    }
    fn kinetics(&self) -> Option<&dyn Kinetics> {
        Some(self)
    }
}

/// `non_normalizable_breakage`: the progeny distribution changes with parent size,
/// `Phi_j = Phi (s_j/s_1)^-delta` in D6.
#[derive(Debug, Clone, Copy)]
pub struct NonNormalizableBreakage;

/// Hidden in synthetic data as: `delta` in [0.15, 0.35] (`Phi` capped so every `Phi_j <= 0.98`).
impl HiddenEffect for NonNormalizableBreakage {
    fn identifier(&self) -> &'static str {
        "non_normalizable_breakage"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let mut ore = draw.ore(false);
        let delta = draw.uniform(0.15, 0.35);
        // Keep Phi_j <= 1 down to the finest parent class.
        let s = draw.classes().sieves_mm();
        let worst = (s[s.len() - 1] / s[0]).powf(-delta);
        ore.breakage.delta = delta;
        ore.breakage.phi = ore.breakage.phi.min(0.98 / worst);
        Ok(Hidden::Ore {
            ore,
            model: Box::new(FirstOrder(ore.system(draw.classes())?)),
            parameters: String::new(),
        })
    }
}

impl Effect for NonNormalizableBreakage {
    fn explanation(&self) -> &'static str {
        "the progeny size distribution depends on the parent's size, not only on the size \
         ratio: finer parents make relatively more fines (delta > 0) or fewer (delta < 0)"
    }
    fn extension(&self) -> &'static str {
        "D6 with Phi_j = Phi (s_j / s_1)^-delta"
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::bii_fan_out(evidence)
    }
    fn applies_to(&self, model: &AustinModel, effects: &[&str]) -> bool {
        !model.fit_delta && !effects.contains(&HiddenEffect::identifier(self))
    }
    fn configure(&self, base: &mut AustinModel, _data: &FitData) {
        base.fit_delta = true;
    }
    fn null_values(&self, _data: &FitData) -> Vec<(&'static str, f64)> {
        vec![("delta", 0.0)]
    }
}

/// `parent_gamma`, a form of `non_normalizable_breakage` (docs/theory.md §6.3 (b)): the
/// fine-branch exponent of D6 follows the parent's size, `gamma_j = gamma
/// (s_j/s_1)^-delta_gamma`, `Phi` and `beta` shared. A positive slope steepens the fine
/// branch for finer parents (the thesis's per-class malachite table: `delta_gamma` about
/// 0.16).
///
/// The same law on `beta` (form (b)'s other half) is not a candidate: it moves only the
/// fragments just below the parent, and on four-feed data at slopes of 0.15-0.3 it was
/// found in 7 of 20 cases (13 within the noise), too weak for this design.
#[derive(Debug, Clone, Copy)]
pub struct ParentGamma;

impl ParentGamma {
    /// D6 of the parent on sieve `s_j` [mm] with slope `delta_gamma` [-].
    fn of_parent(base: &AustinBreakage, delta_gamma: f64, s_j: f64, s_1: f64) -> AustinBreakage {
        AustinBreakage {
            phi: base.phi_for(s_j, s_1),
            gamma: base.gamma * (s_j / s_1).powf(-delta_gamma),
            beta: base.beta,
            delta: 0.0,
        }
    }
}

impl Kinetics for ParentGamma {
    fn breakage(
        &self,
        values: &[f64],
        base: &AustinBreakage,
        classes: &SizeClasses,
        top_sieve_mm: f64,
    ) -> Result<Option<BreakageMatrix>, ModelError> {
        let s = classes.sieves_mm();
        BreakageFunction::per_parent(classes, |j| {
            let b = Self::of_parent(base, values[0], s[j], top_sieve_mm);
            b.validate()?;
            crate::fit::model::check_branch_order(&b)?;
            Ok(b)
        })?
        .matrix(classes)
        .map(Some)
    }
}

/// Hidden in synthetic data as: `delta_gamma` in [0.1, 0.2] (`gamma_j` at most 2.6 times
/// `gamma` over the generator's sieves, below its `beta`), on a random base ore (the
/// held-out form `parent_gamma` of [`crate::synth::forms`] draws [0.08, 0.16] and caps
/// `gamma_j` at 0.9 `beta`).
impl HiddenEffect for ParentGamma {
    fn identifier(&self) -> &'static str {
        "parent_gamma"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let ore = draw.ore(false);
        let classes = draw.classes().clone();
        let delta_gamma = draw.uniform(0.1, 0.2);
        let rates = ore.system(&classes)?.selection_rates().to_vec();
        let matrix = self
            .breakage(
                &[delta_gamma],
                &ore.breakage,
                &classes,
                classes.sieves_mm()[0],
            )?
            .expect("a parent exponent makes its matrix");
        Ok(Hidden::Ore {
            ore,
            model: Box::new(FirstOrder(BatchGrinding::new(rates, matrix)?)),
            parameters: format!("delta_gamma = {delta_gamma:.6}\n"),
        })
    }
}

impl Effect for ParentGamma {
    fn explanation(&self) -> &'static str {
        "the fine fragments' size distribution changes with the parent's size: the fine \
         branch of B is steeper for fine parents than for coarse ones"
    }
    fn extension(&self) -> &'static str {
        "D6 with gamma_j = gamma (s_j/s_1)^-delta_gamma"
    }
    /// A breakage function that changes with parent size is non-normalisable (§6.3).
    fn family(&self) -> &'static str {
        HiddenEffect::identifier(&NonNormalizableBreakage)
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        NonNormalizableBreakage.signature(evidence)
    }
    fn applies_to(&self, model: &AustinModel, effects: &[&str]) -> bool {
        model.own_breakage == 0
            && !model.fit_delta
            && !effects.contains(&HiddenEffect::identifier(self))
    }
    fn parameters(&self, _data: &FitData) -> Vec<Parameter> {
        vec![Parameter::new(
            "delta_gamma",
            "-",
            "slope of ln gamma_j against ln(1 / s_j): how D6's fine branch follows the parent size",
            Transform::Logistic { lo: -1.0, hi: 1.0 },
            0.0,
            (-0.2, 0.2),
        )]
    }
    fn null_values(&self, _data: &FitData) -> Vec<(&'static str, f64)> {
        vec![("delta_gamma", 0.0)]
    }
    fn kinetics(&self) -> Option<&dyn Kinetics> {
        Some(self)
    }
}

/// `coarse_abnormal_breakage`: particles too big to be nipped by the balls break slower
/// than the power law says: D5's factor `1 / (1 + (x/mu)^Lambda)`.
#[derive(Debug, Clone, Copy)]
pub struct CoarseAbnormalBreakage;

/// Hidden in synthetic data as: D5 with `mu` in [1.2, 2.5] mm, `Lambda` in [2, 4].
impl HiddenEffect for CoarseAbnormalBreakage {
    fn identifier(&self) -> &'static str {
        "coarse_abnormal_breakage"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let ore = draw.ore(true);
        Ok(Hidden::Ore {
            ore,
            model: Box::new(FirstOrder(ore.system(draw.classes())?)),
            parameters: String::new(),
        })
    }
}

impl Effect for CoarseAbnormalBreakage {
    fn explanation(&self) -> &'static str {
        "coarse particles are too big to be nipped properly by the balls: their rates rise \
         with size more slowly than the power law, peak and fall"
    }
    fn extension(&self) -> &'static str {
        "D5 with the coarse-size factor 1 / (1 + (x/mu)^Lambda)"
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::rate_bend(evidence)
    }
    fn applies_to(&self, model: &AustinModel, effects: &[&str]) -> bool {
        model.selection == SelectionForm::PowerLaw
            && !effects.contains(&HiddenEffect::identifier(self))
    }
    fn configure(&self, base: &mut AustinModel, _data: &FitData) {
        base.selection = SelectionForm::Full;
    }
    fn null_values(&self, data: &FitData) -> Vec<(&'static str, f64)> {
        // The factor (x/mu)^Lambda is below 1e-20 at every class with mu at its upper
        // bound (10 x the top size) and Lambda = 20.
        vec![("mu", 10.0 * data.reference.top_mm()), ("lambda", 20.0)]
    }
}

/// Roughness weight of the free-form selection function of `selection_shape` (D23) in
/// the diagnosis [-]. `grindkin fit --selection free` chooses its weight by
/// cross-validation; the diagnosis fixes it, so a candidate costs one refit: on the
/// malachite tests and on 16 kinked-rate programmes the cross-validated weights lay
/// between 1e-7 and 1e-3 with held-out errors within 1 % of each other, and 1e-4 sits
/// inside that range.
pub const SHAPE_SMOOTHNESS: f64 = 1e-4;

/// `selection_shape`: the rates do not follow D5. Replaces D5 by a free-form rate per
/// class (D23): the effect is named, not explained, so the report says where the rates
/// depart from D5.
#[derive(Debug, Clone, Copy)]
pub struct SelectionShape;

/// Hidden in synthetic data as: a power-law ore whose rates drop 3-8 times below a
/// random class between the second and the eighth (a change of breakage mechanism), or
/// rise by a bump of 2-4 times (Gaussian in `ln x`, width 0.35) around a random size
/// between 0.5 and 2.5 mm.
impl HiddenEffect for SelectionShape {
    fn identifier(&self) -> &'static str {
        "selection_shape"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let ore = draw.ore(false);
        let system = ore.system(draw.classes())?;
        let classes = draw.classes().clone();
        let mut rates = system.selection_rates().to_vec();
        let n = rates.len() - 1;
        let parameters = if draw.uniform(0.0, 1.0) < 0.5 {
            let below = draw.uniform(2.0, 9.0).floor() as usize;
            let factor = draw.uniform(3.0, 8.0);
            rates[below..n].iter_mut().for_each(|s| *s /= factor);
            format!("shape = \"drop\"\nbelow_class = {below}\nfactor = {factor:.6}\n")
        } else {
            let centre_mm = draw.uniform(0.5f64.ln(), 2.5f64.ln()).exp();
            let height = draw.uniform(2.0, 4.0);
            for (k, s) in rates[..n].iter_mut().enumerate() {
                let u = (classes.upper_size_mm(k) / centre_mm).ln() / 0.35;
                *s *= 1.0 + (height - 1.0) * (-0.5 * u * u).exp();
            }
            format!("shape = \"bump\"\ncentre_mm = {centre_mm:.6}\nfactor = {height:.6}\n")
        };
        let model = BatchGrinding::new(rates, system.breakage().clone())?;
        Ok(Hidden::Ore {
            ore,
            model: Box::new(FirstOrder(model)),
            parameters,
        })
    }
}

impl Effect for SelectionShape {
    fn explanation(&self) -> &'static str {
        "the rates do not follow D5: they change with size in a way no power law with a \
         coarse-size bend can follow (a change of breakage mechanism or of mineralogy \
         between sizes); the rates per class are reported instead of a law"
    }
    fn extension(&self) -> &'static str {
        "a free-form rate S_k per class, held smooth in ln S against ln x by D23's roughness \
         penalty"
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::rate_roughness(evidence)
    }
    fn applies_to(&self, model: &AustinModel, effects: &[&str]) -> bool {
        !matches!(model.selection, SelectionForm::Free { .. })
            && !effects.contains(&HiddenEffect::identifier(self))
    }
    fn generalises(&self, other: &str) -> bool {
        other == HiddenEffect::identifier(&CoarseAbnormalBreakage)
    }
    fn configure(&self, base: &mut AustinModel, data: &FitData) {
        base.selection = SelectionForm::free_for(data);
        base.smoothness = SHAPE_SMOOTHNESS;
    }
}

/// `per_parent_breakage`: the progeny distribution changes from one parent class to the
/// next without a trend in size (the thesis tabulates `(phi, gamma, beta)` per feed
/// class): every feed class of the mono-sized tests gets its own D6.
#[derive(Debug, Clone, Copy)]
pub struct PerParentBreakage;

/// Hidden in synthetic data as: each of the four feed classes its own D6, `phi`, `gamma`
/// and `beta` moved at random by up to 0.12, 0.3 and 1.5 from the ore's, which the other
/// parents keep ([`crate::synth::forms::per_parent_draw`]; the held-out form moves every
/// parent by about half of that).
impl HiddenEffect for PerParentBreakage {
    fn identifier(&self) -> &'static str {
        "per_parent_breakage"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        crate::synth::forms::per_parent_draw(draw, [0.12, 0.3, 1.5], true)
    }
}

impl Effect for PerParentBreakage {
    fn explanation(&self) -> &'static str {
        "the progeny distribution changes from one parent size to the next without a trend \
         (mineralogy or texture that differs between sizes): each feed class breaks into \
         its own distribution, as the thesis tabulates per class"
    }
    fn extension(&self) -> &'static str {
        "D6 with its own (phi_k, gamma_k, beta_k) for every feed class, the other parents \
         sharing (phi, gamma, beta)"
    }
    /// A breakage function that depends on the parent's size is non-normalisable breakage
    /// (§6.3); this is its per-class form, D7's `Phi_j` trend the other.
    fn family(&self) -> &'static str {
        HiddenEffect::identifier(&NonNormalizableBreakage)
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::bii_fan_out(evidence)
    }
    fn applies_to(&self, model: &AustinModel, effects: &[&str]) -> bool {
        model.own_breakage == 0 && !effects.contains(&HiddenEffect::identifier(self))
    }
    fn configure(&self, base: &mut AustinModel, data: &FitData) {
        base.own_breakage = crate::fit::workflow::per_feed_classes(data);
    }
}

/// `chipping`: surface breakage (abrasion, chipping) makes fines while the parent stays
/// in its class: every class loses mass at `k_c` into the classes below a chip size
/// `x_c`, distributed as `(x / x_c)^1` ([`crate::pbm::effects::ChippingGrinding`]).
#[derive(Debug, Clone, Copy)]
pub struct Chipping;

impl Kinetics for Chipping {
    fn modify_system(
        &self,
        values: &[f64],
        classes: &SizeClasses,
        system: BatchGrinding,
    ) -> Result<BatchGrinding, ModelError> {
        Ok(
            ChippingGrinding::new(&system, classes, values[0], values[1])?
                .grinding()
                .clone(),
        )
    }
}

/// Hidden in synthetic data as: `k_c` in [0.03, 0.08] 1/min, chips below 0.150 mm.
impl HiddenEffect for Chipping {
    fn identifier(&self) -> &'static str {
        "chipping"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        let ore = draw.ore(false);
        let system = ore.system(draw.classes())?;
        let k = draw.uniform(0.03, 0.08);
        let model = ChippingGrinding::new(&system, draw.classes(), k, 0.150)?;
        Ok(Hidden::Ore {
            ore,
            model: Box::new(model),
            parameters: format!("chip_rate_per_min = {k:.6}\nchip_size_mm = 0.150\n"),
        })
    }
}

impl Effect for Chipping {
    fn explanation(&self) -> &'static str {
        "surface breakage (chipping, abrasion) makes fines directly while the parent particle \
         stays in its class, so fines appear earlier than body breakage can make them"
    }
    fn extension(&self) -> &'static str {
        "every class also loses mass at k_c into the classes below x_c, as (x / x_c)^1"
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::fines_contrast(evidence)
    }
    fn parameters(&self, data: &FitData) -> Vec<Parameter> {
        let sieves = data.reference.sieves_mm();
        let finest = sieves[sieves.len() - 1];
        vec![
            Parameter::new(
                "k_c",
                "1/min",
                "chipping (surface-breakage) rate of every class",
                Transform::LogLogistic { lo: 1e-5, hi: 5.0 },
                0.02,
                (0.005, 0.1),
            ),
            Parameter::new(
                "x_c",
                "mm",
                "chip size: chips land below it, distributed as (x / x_c)^1",
                Transform::LogLogistic {
                    lo: finest / 2.0,
                    hi: 12.0 * finest,
                },
                3.0 * finest,
                (1.3 * finest, 6.0 * finest),
            ),
        ]
    }
    fn null_values(&self, _data: &FitData) -> Vec<(&'static str, f64)> {
        vec![("k_c", 1e-5)]
    }
    fn kinetics(&self) -> Option<&dyn Kinetics> {
        Some(self)
    }
}

/// `blend_interaction`: in a blend the ores do not grind as they do alone. Their rates
/// are scaled by `kappa(x) e_k`: an energy split `e_k = G_k^-theta / sum_m x_m G_m^-theta`
/// and a pairwise excess efficiency `kappa = 1 + sum beta_km x_k x_m`
/// ([`crate::blend::fit::InteractionModel`]; the simpler form without energy split is
/// fitted too, and the better by AICc is the candidate).
#[derive(Debug, Clone, Copy)]
pub struct BlendInteraction;

/// Hidden in synthetic data as: two ores, `a` 2x apart; energy split `theta` in [1.5, 3], pair excess `beta` in [-0.8, -0.3].
impl HiddenEffect for BlendInteraction {
    fn identifier(&self) -> &'static str {
        "blend_interaction"
    }
    fn hide(&self, draw: &mut HiddenDraw<'_>) -> Result<Hidden, SolveError> {
        Ok(Hidden::Blend(BlendTruth {
            theta: draw.uniform(1.5, 3.0),
            beta: draw.uniform(-0.8, -0.3),
        }))
    }
}

impl Effect for BlendInteraction {
    fn explanation(&self) -> &'static str {
        "in a blend the ores do not grind as they do alone: the breakage energy is shared \
         unevenly (the harder ore takes more) and one ore can cushion or help the other"
    }
    fn extension(&self) -> &'static str {
        "component rates x kappa(x) e_k: energy split e_k = G_k^-theta / sum x_m G_m^-theta, \
         excess efficiency kappa = 1 + sum beta_km x_k x_m"
    }
    fn scope(&self) -> Scope {
        Scope::Blend
    }
    fn signature(&self, evidence: &Evidence<'_>) -> Signature {
        signature::blend_departure(evidence)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::dataset::parse_dataset_spec;
    use crate::io::sieves::{parse_sieves, to_csv};
    use crate::synth::hidden::hidden_effect_dataset;
    use std::path::Path;

    #[test]
    fn every_identifier_of_domain_section_6_is_an_effect() {
        let ids: Vec<&str> = all_effects().iter().map(|e| e.identifier()).collect();
        for id in [
            "fines_cushioning",
            "strength_distribution",
            "non_normalizable_breakage",
            "coarse_abnormal_breakage",
            "chipping",
            "blend_interaction",
        ] {
            assert!(ids.contains(&id), "{id}");
            assert_eq!(effect_by_identifier(id).unwrap().identifier(), id);
        }
        // `none` is the clean control's, never an effect's.
        assert!(effect_by_identifier("none").is_none());
    }

    /// An effect's forms name it: every family is itself a registered candidate that is
    /// its own family, and per-parent breakage is non-normalisable breakage.
    #[test]
    fn every_form_names_a_registered_effect() {
        for e in all_effects() {
            let family = effect_by_identifier(e.family()).unwrap_or_else(|| {
                panic!("{}: family {} unregistered", e.identifier(), e.family())
            });
            assert_eq!(family.family(), e.family(), "{}", e.identifier());
            assert_eq!(family_of(e.identifier()), e.family());
        }
        assert_eq!(
            family_of("per_parent_breakage"),
            "non_normalizable_breakage"
        );
        assert_eq!(family_of("selection_shape"), "selection_shape");
        assert_eq!(family_of("none"), "none");
    }

    /// The registry is what the calibration suite iterates: every registered effect must
    /// have a generator that hides it (data unlike the clean control's of the same seed),
    /// with its identifier in `truth.toml`, reproducibly and readable by the readers.
    #[test]
    fn every_registered_effect_has_a_generator_that_hides_it() {
        let mut ids: Vec<&str> = Vec::new();
        let control = hidden_effect_dataset(None, 3).unwrap();
        for effect in all_effects() {
            let id = effect.identifier();
            assert!(!ids.contains(&id), "{id} registered twice");
            ids.push(id);
            let d = hidden_effect_dataset(Some(effect), 3).unwrap();
            assert_eq!(d, hidden_effect_dataset(Some(effect), 3).unwrap(), "{id}");
            let spec = parse_dataset_spec(Path::new("dataset.toml"), &d.dataset_toml).unwrap();
            let sieves = parse_sieves(Path::new("sieves.csv"), &to_csv(&d.records)).unwrap();
            assert_eq!(spec.tests.len(), sieves.tests.len(), "{id}");
            let truth: toml::Table =
                toml::from_str(&d.truth_toml).unwrap_or_else(|e| panic!("{id}: {e}"));
            assert_eq!(truth["effect"].as_str(), Some(id));
            assert_ne!(
                d.records, control.records,
                "{id}: the generator hides nothing (its data are the control's)"
            );
        }
    }

    #[test]
    fn strength_populations_keep_the_initial_mean_rate() {
        let mut p = vec![Population {
            share: 1.0,
            rate_factor: 1.0,
        }];
        StrengthDistribution
            .populations(&[0.3, 5.0], &mut p)
            .unwrap();
        let mean: f64 = p.iter().map(|q| q.share * q.rate_factor).sum();
        assert!((mean - 1.0).abs() < 1e-14);
        assert!((p[0].rate_factor / p[1].rate_factor - 5.0).abs() < 1e-12);
        assert!(StrengthDistribution
            .populations(&[1.2, 5.0], &mut p)
            .is_err());
    }

    /// Three populations keep the mean rate and their ratios, and with `rho_fast = 1` they
    /// are the two populations of `strength_distribution` (the special case it must beat).
    #[test]
    fn three_populations_keep_the_mean_rate_and_nest_two() {
        let whole = || vec![Population::WHOLE];
        let mut three = whole();
        ThreePopulations
            .populations(&[0.2, 0.5, 4.0, 3.0], &mut three)
            .unwrap();
        let shares: f64 = three.iter().map(|q| q.share).sum();
        let mean: f64 = three.iter().map(|q| q.share * q.rate_factor).sum();
        assert!((shares - 1.0).abs() < 1e-15 && (mean - 1.0).abs() < 1e-14);
        assert!((three[0].rate_factor / three[1].rate_factor - 4.0).abs() < 1e-12);
        assert!((three[1].rate_factor / three[2].rate_factor - 3.0).abs() < 1e-12);
        assert!((three[2].share - 0.8 * 0.5).abs() < 1e-15);
        // rho_fast = 1: a weak share 1 - (1 - f_fast) f_slow = 0.6 at rho = rho_slow.
        let mut merged = whole();
        ThreePopulations
            .populations(&[0.2, 0.5, 1.0, 3.0], &mut merged)
            .unwrap();
        let mut two = whole();
        StrengthDistribution
            .populations(&[0.6, 3.0], &mut two)
            .unwrap();
        assert!((merged[0].rate_factor - two[0].rate_factor).abs() < 1e-14);
        assert!((merged[0].share + merged[1].share - two[0].share).abs() < 1e-15);
        assert!((merged[2].rate_factor - two[1].rate_factor).abs() < 1e-14);
        assert!(ThreePopulations
            .populations(&[0.2, 0.5, 0.9, 3.0], &mut whole())
            .is_err());
        assert!(ThreePopulations.generalises("strength_distribution"));
    }

    /// `parent_gamma` at slope 0 is D6 itself; at a slope, every parent's column is D6
    /// with its own `gamma (s_j/s_1)^-delta_gamma`, and a swapped pair of branches is
    /// refused.
    #[test]
    fn parent_gamma_moves_the_fine_branch_of_d6_per_parent() {
        let classes = crate::synth::hidden::hidden_classes();
        let base = AustinBreakage::normalisable(0.6, 0.9, 4.0);
        let s = classes.sieves_mm();
        let d6 = base.matrix(&classes).unwrap();
        let at = |slope: f64| ParentGamma.breakage(&[slope], &base, &classes, s[0]);
        let flat = at(0.0).unwrap().unwrap();
        let n = classes.n_classes();
        for j in 0..n - 1 {
            for i in j + 1..n {
                assert!((flat.cumulative(i, j) - d6.cumulative(i, j)).abs() < 1e-15);
            }
        }
        let m = at(0.15).unwrap().unwrap();
        let (j, i) = (6, 9);
        let own = AustinBreakage::normalisable(0.6, 0.9 * (s[j] / s[0]).powf(-0.15), 4.0);
        let expected = own.cumulative_at(classes.upper_size_mm(i) / s[j], 0.6);
        assert!((m.cumulative(i, j) - expected).abs() < 1e-14);
        assert!((m.cumulative(i, j) - d6.cumulative(i, j)).abs() > 1e-3);
        // gamma_j reaching beta over the fine parents.
        let e = at(0.9).unwrap_err();
        assert!(e.to_string().contains("gamma"), "{e}");
    }
}
