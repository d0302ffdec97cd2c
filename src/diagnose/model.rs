//! # The baseline model extended by effects, as one [`ForwardModel`]
//!
//! [`EffectModel`] is Austin's first-order model (D1 with D5 and D6, [`AustinModel`])
//! with any number of [`Effect`]s stacked on it. An effect changes the model in up to five
//! places, each a hook of the [`Effect`] and [`Kinetics`](crate::diagnose::effect::Kinetics) traits, applied in this order:
//!
//! 1. **The D5/D6 forms** ([`Effect::configure`]): the coarse-size maximum of D5
//!    (`coarse_abnormal_breakage`) or the non-normalisable `delta` of D6
//!    (`non_normalizable_breakage`). The parameters are then the base model's.
//! 2. **The progeny and the linear system**: a breakage matrix in place of D6's
//!    ([`Kinetics::breakage`](crate::diagnose::effect::Kinetics::breakage)), e.g. a
//!    fine-branch exponent that follows the parent's size (`parent_gamma`); then the
//!    rates and progeny of D1 as a whole
//!    ([`Kinetics::modify_system`](crate::diagnose::effect::Kinetics::modify_system)), e.g. surface breakage that adds a chipping rate and sends the chips to the
//!    finest classes (`chipping`).
//! 3. **Sub-populations** ([`Kinetics::populations`](crate::diagnose::effect::Kinetics::populations)): the charge is a mixture of
//!    populations `p` with mass shares `q_p` whose rates are all `m_p` times the system's
//!    (`strength_distribution`: a weak and a strong share of every class). Populations of
//!    several effects multiply out.
//! 4. **A clock** ([`Kinetics::false_time`](crate::diagnose::effect::Kinetics::false_time)): every rate times a common factor
//!    `kappa(t)` of time alone (`rate_relaxation`), which is the model of steps 1-3 run
//!    at the false time `theta(t) = integral kappa dt` (docs/theory.md §2.5), exact.
//! 5. **A common slowdown** ([`Kinetics::slowdown`](crate::diagnose::effect::Kinetics::slowdown)): all rates are divided by
//!    `1 + sum_i u_i w_i(t)`, a linear function of the current class fractions
//!    (`fines_cushioning`: `u_i = c` for the classes finer than the fines size, so
//!    `S_i(t) = S_i / (1 + c F(t))`). Slowdowns of several effects add.
//!
//! ## How it is solved
//!
//! Exactly, by [`crate::pbm::false_time`]: Reid's form in a false time for the
//! populations and the slowdown, or the exponential of the (augmented) system where Reid's
//! coefficients cancel beyond what [`crate::pbm::Accuracy::Fitting`] accepts. This module
//! only states the effects: which system, populations and slowdown weights they make.

use crate::diagnose::effect::Effect;
use crate::error::SolveError;
use crate::fit::data::FitData;
use crate::fit::model::{AustinModel, ForwardModel, Predictions};
use crate::fit::params::Parameter;
use crate::fit::uncertainty::Flag;
use crate::pbm::batch::{Accuracy, BatchGrinding};
use crate::pbm::false_time::{Population, PopulationGrinding, PopulationWorkspace};

/// Austin's model with effects stacked on it (see the module docs).
///
/// Parameters: those of the configured [`AustinModel`] (`a`, `alpha`, [`mu`, `lambda`],
/// `phi`, `gamma`, `beta`, `delta`), then each effect's own, in the order of `effects`.
#[derive(Debug, Clone)]
pub struct EffectModel<'e> {
    /// The base model as the effects configured it.
    pub base: AustinModel,
    /// The effects, in the order they were added.
    pub effects: Vec<&'e dyn Effect>,
}

impl<'e> EffectModel<'e> {
    /// `base` with `effects` added (each configures the base first, for `data`).
    pub fn new(mut base: AustinModel, effects: Vec<&'e dyn Effect>, data: &FitData) -> Self {
        for e in &effects {
            e.configure(&mut base, data);
        }
        Self { base, effects }
    }

    /// This model with `effect` added on top.
    pub fn with(&self, effect: &'e dyn Effect, data: &FitData) -> Self {
        let mut effects = self.effects.clone();
        effects.push(effect);
        let mut base = self.base;
        effect.configure(&mut base, data);
        Self { base, effects }
    }

    /// Identifiers of the effects, in order.
    pub fn identifiers(&self) -> Vec<&'static str> {
        self.effects.iter().map(|e| e.identifier()).collect()
    }

    /// Whether any effect changes the kinetics beyond the D5/D6 forms.
    fn has_kinetics(&self) -> bool {
        self.effects.iter().any(|e| e.kinetics().is_some())
    }

    /// `(start, length)` of each effect's parameters in the value vector, after the
    /// base model's `n_base` parameters.
    fn offsets(&self, data: &FitData, n_base: usize) -> Vec<(usize, usize)> {
        let mut at = n_base;
        self.effects
            .iter()
            .map(|e| {
                let n = e.parameters(data).len();
                let o = (at, n);
                at += n;
                o
            })
            .collect()
    }
}

/// Scratch space of [`EffectModel`].
#[derive(Debug)]
pub struct EffectWorkspace {
    austin: crate::fit::model::AustinWorkspace,
    n_base: usize,
    offsets: Vec<(usize, usize)>,
    solvers: Vec<PopulationWorkspace>,
    populations: Vec<Population>,
    /// The grinding times of one test on the effects' clock \[min\].
    times_min: Vec<f64>,
}

impl ForwardModel for EffectModel<'_> {
    type Workspace = EffectWorkspace;

    fn describe(&self) -> String {
        let mut text = self.base.describe();
        for e in &self.effects {
            text.push_str(&format!("; + {} ({})", e.identifier(), e.extension()));
        }
        text
    }

    fn parameters(&self, data: &FitData) -> Vec<Parameter> {
        let mut p = self.base.parameters(data);
        for e in &self.effects {
            p.extend(e.parameters(data));
        }
        p
    }

    fn workspace(&self, data: &FitData) -> EffectWorkspace {
        let n_base = self.base.parameters(data).len();
        EffectWorkspace {
            austin: self.base.workspace(data),
            n_base,
            offsets: self.offsets(data, n_base),
            solvers: data
                .class_sets
                .iter()
                .map(|c| PopulationWorkspace::new(c.n_classes()))
                .collect(),
            populations: Vec::new(),
            times_min: Vec::new(),
        }
    }

    fn predict(
        &self,
        values: &[f64],
        data: &FitData,
        ws: &mut EffectWorkspace,
        out: &mut Predictions,
    ) -> Result<(), SolveError> {
        let base_values = &values[..ws.n_base];
        if !self.has_kinetics() {
            return self.base.predict(base_values, data, &mut ws.austin, out);
        }
        let own = |k: usize| {
            let (at, n) = ws.offsets[k];
            &values[at..at + n]
        };
        ws.populations.clear();
        ws.populations.push(Population::WHOLE);
        for (k, e) in self.effects.iter().enumerate() {
            if let Some(kin) = e.kinetics() {
                kin.populations(own(k), &mut ws.populations)?;
            }
        }
        let d6 = self.base.breakage_params(base_values);
        let top_sieve_mm = data.reference.sieves_mm()[0];
        for (c, classes) in data.class_sets.iter().enumerate() {
            let n = classes.n_classes();
            let mut system = self
                .base
                .batch_of_set(base_values, classes, c, &mut ws.austin)?;
            for (k, e) in self.effects.iter().enumerate() {
                if let Some(kin) = e.kinetics() {
                    if let Some(m) = kin.breakage(own(k), &d6, classes, top_sieve_mm)? {
                        system = BatchGrinding::new(system.selection_rates().to_vec(), m)?;
                    }
                }
            }
            let mut weights = vec![0.0; n];
            let mut slowdown = false;
            for (k, e) in self.effects.iter().enumerate() {
                if let Some(kin) = e.kinetics() {
                    system = kin.modify_system(own(k), classes, system)?;
                    slowdown |= kin.slowdown(own(k), classes, &mut weights)?;
                }
            }
            let mut solver = PopulationGrinding::new(
                &system,
                &ws.populations,
                slowdown.then_some(weights.as_slice()),
                Accuracy::Fitting,
            )?;
            for (k, t) in data.tests.iter().enumerate() {
                if t.class_set != c {
                    continue;
                }
                ws.times_min.clear();
                ws.times_min.extend_from_slice(&t.times_min);
                for (j, e) in self.effects.iter().enumerate() {
                    if let Some(kin) = e.kinetics() {
                        kin.false_time(own(j), &mut ws.times_min)?;
                    }
                }
                solver.solve_into(&t.feed, &ws.times_min, &mut ws.solvers[c], out.test_mut(k))?;
            }
        }
        Ok(())
    }

    fn n_penalties(&self, data: &FitData) -> usize {
        self.base.n_penalties(data)
    }

    fn penalties(&self, values: &[f64], data: &FitData, out: &mut [f64]) {
        // Called in every evaluation of a fit: building the parameter list only to count
        // it cost 3 % of a diagnosis where the base model has no penalty anyway.
        if self.base.n_penalties(data) == 0 {
            return;
        }
        let n_base = self.base.parameters(data).len();
        self.base.penalties(&values[..n_base], data, out);
    }

    fn identifiability(&self, values: &[f64], data: &FitData) -> Vec<Flag> {
        let n_base = self.base.parameters(data).len();
        let mut flags = self.base.identifiability(&values[..n_base], data);
        // An effect that keeps the base parameters physical is a better explanation than
        // one that needs them bent far outside the range of ores: say so.
        flags.extend(crate::fit::workflow::atypical_flags(
            &self.base,
            &values[..n_base],
        ));
        flags
    }
}
