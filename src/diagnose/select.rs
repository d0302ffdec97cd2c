//! # Fitting candidate extensions, holding them out, and choosing among them
//!
//! A diagnosis proceeds in **stages**. A [`Stage`] is what the next effect would be added
//! to: one ore's pure tests with its current model ([`Stage::Ore`]), or the blend tests
//! with every ore's model held fixed ([`Stage::Blend`]). Each applicable effect is refitted
//! on the stage ([`refit`]), giving a [`Candidate`]: the extended model fitted to
//! all data by the same multi-start Levenberg-Marquardt, D8 objective and Jacobian
//! uncertainty as `grindkin fit`, seeded from the current model's optimum (its parameters
//! keep their fitted values; the new ones start from their default and
//! [`Settings::extension_starts`] Halton-spread values).
//!
//! A candidate is **accepted** only if all three hold ([`judge`]):
//!
//! 1. **Significant**: the extra-sum-of-squares F test of the nested fits,
//!    `F = ((SSR_0 - SSR_1) / q) / (SSR_1 / (n - p_1))`, rejects the current model at
//!    [`Settings::significance`] (0.1 %: six candidates are tried per stage, and the
//!    screens of one sieve analysis are not independent, which makes the nominal F test
//!    somewhat liberal).
//! 2. **Large enough to matter**: the extension removes at least [`Settings::min_gain`]
//!    (10 %) of the current model's sum of squares, and changes some predicted
//!    cumulative passing by at least [`Settings::min_change_pct`] (1 % passing, the
//!    repeatability of a sieve analysis that `grindkin fit` also uses to call a test
//!    "no breakage"). With ~400 screens an F test finds departures far too small to
//!    matter, and the screens are not independent: sample losses taken mostly from the
//!    fines bias every analysis the same way, and the measured feed is used as an exact
//!    initial condition. On the clean test bed such departures reach 0.65 % passing
//!    (a 0.5 % weak share breaking 19 times faster, fitted to the early analyses of an
//!    ore with two feeds), against at least 1.6 % for every effect actually present; the
//!    same reason makes `grindkin blend` ask for a 3 % minimum effect on the rates.
//! 3. **Better out of sample**: its [`score`], the AICc of the leave-one-time-out sum of
//!    squares (the analyses of each grinding time predicted by the model fitted to the
//!    other times, the fold fit warm-started at the full optimum), is below the current
//!    model's. Cross-validation asks whether the effect predicts analyses it was not
//!    fitted to; the AICc penalty adds the cost of its parameters. Times, not tests, are
//!    held out (see [`heldout`]).
//!
//! Candidates failing 1 or 2 are not cross-validated (the screen saves most of the
//! cost). Of the accepted candidates the lowest score wins; the next stage tries the
//! remaining effects on top of it, up to [`Settings::max_effects`].

use crate::blend::fit::{BlendData, InteractionForm, InteractionModel};
use crate::diagnose::effect::{family_of, Effect, Scope};
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::model::EffectModel;
use crate::fit::crossval::leave_one_time_out;
pub use crate::fit::crossval::Heldout;
use crate::fit::data::FitData;
use crate::fit::lsq::{Fitter, LeastSquares, LmSettings, LocalFit};
use crate::fit::model::SelectionForm;
use crate::fit::model::{ForwardModel, Predictions};
use crate::fit::objective::{passing_rmse_pct, BatchProblem, Objective};
use crate::fit::params::{Parameter, ParameterLayout};
use crate::fit::uncertainty::{self, CovarianceKind, Flag};
use crate::fit::workflow::{
    fit_dataset, FitOptions, FitResult, ParameterEstimate, SelectionChoice,
};
use crate::sizes::SizeClasses;
use crate::stats::{aicc, nested_f_test};
use serde::Serialize;

/// How candidates are fitted and judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Objective of every fit (D8 by default, as `grindkin fit`).
    pub objective: Objective,
    /// Halton-spread starts of the new parameters of a candidate (the others at the
    /// current optimum), on top of their default and of the nested point.
    pub extension_starts: usize,
    /// Halton-spread starts of all parameters of a candidate.
    pub full_starts: usize,
    /// Level of the F test of a candidate against the current model.
    pub significance: f64,
    /// Smallest share of the current model's sum of squares a candidate must remove.
    pub min_gain: f64,
    /// Smallest change a candidate must make to some predicted cumulative passing
    /// [% passing].
    pub min_change_pct: f64,
    /// Most effects added (stages of the search).
    pub max_effects: usize,
    /// Local solver settings.
    pub lm: LmSettings,
    /// Fit the candidates of a stage in parallel (rayon).
    pub parallel: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            objective: Objective::default(),
            extension_starts: 4,
            full_starts: 4,
            significance: 1e-3,
            min_gain: 0.10,
            min_change_pct: 100.0 * crate::fit::data::NO_BREAKAGE_PASSING_CHANGE,
            max_effects: 2,
            // A start still crawling along a valley after 40 (p + 1) evaluations keeps
            // its end point and is ranked with the others: on the 4-test coarse-factor
            // cases the starts that ran to `grindkin fit`'s 200 (p + 1) (up to 9,600
            // evaluations, most of a candidate's time) ended no better than a converged
            // start, and the cases' findings and RMSE are the same.
            lm: LmSettings {
                patience: 40,
                ..LmSettings::default()
            },
            parallel: true,
        }
    }
}

/// A model fitted to one stage's data.
#[derive(Debug, Clone)]
pub struct ModelFit {
    /// What the model is.
    pub description: String,
    /// Its parameters (model order).
    pub parameters: Vec<Parameter>,
    /// Natural values of all parameters.
    pub values: Vec<f64>,
    /// Free parameters.
    pub n_free: usize,
    /// Sum of squared residuals of the objective.
    pub ssr: f64,
    /// Residuals of the objective.
    pub n_residuals: usize,
    /// RMSE of cumulative % passing [%].
    pub rmse_pct: f64,
    /// The same per test [%].
    pub per_test_rmse_pct: Vec<Option<f64>>,
    /// Predictions of every ground product.
    pub predictions: Predictions,
    /// Whether the best start converged.
    pub converged: bool,
    /// How it ended.
    pub status: String,
}

impl ModelFit {
    /// Residual variance `SSR / (n - p)` of the objective.
    pub fn residual_variance(&self) -> f64 {
        self.ssr / (self.n_residuals.saturating_sub(self.n_free)).max(1) as f64
    }
}

/// A fitted extension of a stage's model (or the stage's current model itself).
pub trait Candidate<'a>: Send + Sync {
    /// The fit to all of the stage's data.
    fn fit(&self) -> &ModelFit;
    /// Leave-one-time-out errors.
    fn heldout(&self, settings: &Settings) -> Result<Heldout, DiagnoseError>;
    /// Estimates with standard errors and 95 % intervals (cluster-robust, as `fit`),
    /// the identifiability flags, and the correlations of the free parameters.
    fn estimates(&self) -> Result<Estimates, DiagnoseError>;
    /// The same model refitted from `starts` (natural values by parameter name; missing
    /// names keep this fit's values), if that ends lower than this fit.
    fn improved_from(
        &self,
        starts: &[Vec<(String, f64)>],
        settings: &Settings,
    ) -> Result<Option<Box<dyn Candidate<'a> + 'a>>, DiagnoseError>;
}

/// The estimates of a fitted candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimates {
    /// Every parameter, model order, with standard errors and 95 % intervals.
    pub parameters: Vec<ParameterEstimate>,
    /// Identifiability and quality flags.
    pub flags: Vec<Flag>,
    /// Names of the free parameters, the rows and columns of `correlation`.
    pub correlation_names: Vec<String>,
    /// Correlation matrix of the free parameters.
    pub correlation: Vec<Vec<f64>>,
}

/// What the next effect is added to (see the module docs).
#[derive(Debug, Clone)]
pub enum Stage<'a> {
    /// One ore's pure tests and its current model.
    Ore {
        /// The ore's name.
        ore: String,
        /// Its pure tests.
        data: &'a FitData,
        /// The current model (baseline and the effects accepted so far).
        model: EffectModel<'a>,
        /// Its fitted values.
        values: Vec<f64>,
    },
    /// The blend tests with every ore's model fixed (additive baseline).
    Blend {
        /// The blend tests as fit targets.
        blend: &'a BlendData,
        /// Each ore's fit and the classes it refers to.
        ores: &'a [(String, FitResult, SizeClasses)],
    },
}

impl Stage<'_> {
    /// The stage's data.
    pub fn data(&self) -> &FitData {
        match self {
            Stage::Ore { data, .. } => data,
            Stage::Blend { blend, .. } => &blend.data,
        }
    }
}

/// A [`Candidate`] of any forward model.
struct Fitted<'a, M: ForwardModel> {
    model: M,
    data: &'a FitData,
    layout: ParameterLayout,
    best: LocalFit,
    fit: ModelFit,
    objective: Objective,
}

impl<'a, M: ForwardModel + Send + Clone + 'a> Candidate<'a> for Fitted<'a, M> {
    fn improved_from(
        &self,
        starts: &[Vec<(String, f64)>],
        settings: &Settings,
    ) -> Result<Option<Box<dyn Candidate<'a> + 'a>>, DiagnoseError> {
        if self.layout.n_free() == 0 || starts.is_empty() {
            return Ok(None);
        }
        let params = self.layout.parameters();
        let vectors: Vec<Vec<f64>> = starts
            .iter()
            .map(|named| {
                let mut v = self.fit.values.clone();
                for (name, value) in named {
                    if let Some(k) = params.iter().position(|p| &p.name == name && !p.fixed) {
                        v[k] = *value;
                    }
                }
                v
            })
            .collect();
        let refit = fit_candidate(
            self.model.clone(),
            self.data,
            self.layout.clone(),
            &vectors,
            settings,
        )?;
        Ok((refit.fit().ssr < self.fit.ssr * (1.0 - 1e-9)).then_some(refit))
    }

    fn fit(&self) -> &ModelFit {
        &self.fit
    }

    fn heldout(&self, settings: &Settings) -> Result<Heldout, DiagnoseError> {
        heldout(
            &self.model,
            self.data,
            &self.layout,
            &self.fit.values,
            settings,
        )
    }

    fn estimates(&self) -> Result<Estimates, DiagnoseError> {
        let problem = BatchProblem::new(&self.model, self.data, self.objective)
            .map_err(DiagnoseError::Fit)?;
        let unc = uncertainty::analyse(&problem, &self.layout, &self.best, CovarianceKind::Auto)
            .map_err(DiagnoseError::Fit)?;
        let mut flags = unc.flags.clone();
        flags.extend(self.model.identifiability(&self.best.values, self.data));
        let estimates = self
            .layout
            .parameters()
            .iter()
            .enumerate()
            .map(|(k, p)| ParameterEstimate {
                name: p.name.clone(),
                unit: p.unit.clone(),
                description: p.description.clone(),
                value: self.best.values[k],
                stderr: unc.stderr[k],
                ci95: unc.ci95[k],
                fixed: p.fixed,
            })
            .collect();
        let params = self.layout.parameters();
        Ok(Estimates {
            parameters: estimates,
            flags,
            correlation_names: self
                .layout
                .free()
                .iter()
                .map(|&k| params[k].name.clone())
                .collect(),
            correlation: unc.correlation,
        })
    }
}

/// Fits `model` to `data` from `starts` (full natural vectors) and wraps it as a
/// [`Candidate`].
pub fn fit_candidate<'a, M: ForwardModel + Send + Clone + 'a>(
    model: M,
    data: &'a FitData,
    layout: ParameterLayout,
    starts: &[Vec<f64>],
    settings: &Settings,
) -> Result<Box<dyn Candidate<'a> + 'a>, DiagnoseError> {
    let problem =
        BatchProblem::new(&model, data, settings.objective).map_err(DiagnoseError::Fit)?;
    let fitter = Fitter {
        lm: settings.lm,
        spread_starts: 0,
        parallel: false,
    };
    let outcome = fitter.fit(&problem, &layout, starts, None);
    let best = outcome.best().clone();
    if let crate::fit::lsq::ConvergenceStatus::Failed(reason) = &best.status {
        return Err(DiagnoseError::Fit(format!(
            "{}: every start failed ({reason})",
            model.describe()
        )));
    }
    let predictions = problem.predict(&best.values).map_err(DiagnoseError::Fit)?;
    let (rmse_pct, per_test_rmse_pct) = passing_rmse_pct(data, &predictions);
    let fit = ModelFit {
        description: model.describe(),
        parameters: layout.parameters().to_vec(),
        values: best.values.clone(),
        n_free: layout.n_free(),
        ssr: best.ssr,
        n_residuals: problem.n_residuals(),
        rmse_pct,
        per_test_rmse_pct,
        predictions,
        converged: best.status.converged(),
        status: best.status.describe(),
    };
    drop(problem);
    Ok(Box::new(Fitted {
        model,
        data,
        layout,
        best,
        fit,
        objective: settings.objective,
    }))
}

/// Leave-one-time-out errors of `model` on `data` ([`crate::fit::crossval`]), with the
/// settings' objective and local solver.
pub fn heldout<M: ForwardModel>(
    model: &M,
    data: &FitData,
    layout: &ParameterLayout,
    values: &[f64],
    settings: &Settings,
) -> Result<Heldout, DiagnoseError> {
    leave_one_time_out(model, data, layout, values, settings.objective, settings.lm)
        .map_err(DiagnoseError::Fit)
}

/// The out-of-sample score of a model: [`aicc`] of its leave-one-time-out sum of
/// squares (lower is better).
pub fn score(heldout: &Heldout, n_residuals: usize, n_free: usize) -> f64 {
    aicc(heldout.ssr, n_residuals, n_free)
}

/// The significance test of a candidate against the current model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Comparison {
    /// Extra free parameters `q`.
    pub extra_parameters: usize,
    /// Extra-sum-of-squares F statistic.
    pub f_statistic: f64,
    /// Its p-value under the current model.
    pub p_value: f64,
    /// Share of the current model's sum of squares the candidate removes [-].
    pub gain: f64,
    /// Largest change of a predicted cumulative passing between the two models, over
    /// every fitted sieve and time [% passing].
    pub max_change_pct: f64,
    /// F test passed at [`Settings::significance`] and gain at least
    /// [`Settings::min_gain`].
    pub significant: bool,
}

/// Compares `candidate` with the `current` model it extends (rules 1 and 2 of the module
/// docs).
pub fn judge(
    data: &FitData,
    current: &ModelFit,
    candidate: &ModelFit,
    settings: &Settings,
) -> Comparison {
    let q = candidate.n_free.saturating_sub(current.n_free);
    let dof = candidate
        .n_residuals
        .saturating_sub(candidate.n_free)
        .max(1);
    let gain = if current.ssr > 0.0 {
        (current.ssr - candidate.ssr) / current.ssr
    } else {
        0.0
    };
    let (f_statistic, p_value) = if q == 0 || !candidate.converged {
        (0.0, 1.0)
    } else {
        let test = nested_f_test(current.ssr, candidate.ssr, q, dof);
        (test.f_statistic, test.p_value)
    };
    let max_change_pct = max_passing_change(data, &current.predictions, &candidate.predictions);
    Comparison {
        extra_parameters: q,
        f_statistic,
        p_value,
        gain,
        max_change_pct,
        significant: p_value < settings.significance
            && gain >= settings.min_gain
            && max_change_pct >= settings.min_change_pct,
    }
}

/// Largest |difference| of predicted cumulative % passing between `a` and `b` over the
/// fitted sieves of every ground product of `data`.
pub fn max_passing_change(data: &FitData, a: &Predictions, b: &Predictions) -> f64 {
    let mut worst = 0.0f64;
    for (k, t) in data.tests.iter().enumerate() {
        let classes = data.classes(k);
        for l in 0..t.n_times() {
            let pa = classes.cumulative_passing(a.fractions(k, l));
            let pb = classes.cumulative_passing(b.fractions(k, l));
            for s in t.first_class..classes.n_sieves() {
                if t.weights[s] > 0.0 {
                    worst = worst.max(100.0 * (pa[s] - pb[s]).abs());
                }
            }
        }
    }
    worst
}

/// Fits the stage's model extended by `effect`, dispatched by the effect's [`Scope`]
/// ([`extend_ore`] or [`extend_blends`]); `None` if the effect does not apply to this
/// stage (another scope, or already in the model).
pub fn refit<'a>(
    effect: &'a dyn Effect,
    stage: &Stage<'a>,
    settings: &Settings,
) -> Result<Option<Box<dyn Candidate<'a> + 'a>>, DiagnoseError> {
    match effect.scope() {
        Scope::Ore => extend_ore(effect, stage, settings),
        Scope::Blend => extend_blends(stage, settings),
    }
}

/// The refit of an ore-scope effect: the stage's model with `effect` added, fitted from
/// the current optimum (see the module docs). `None` for a blend stage or an effect
/// already in the model.
pub fn extend_ore<'a>(
    effect: &'a dyn Effect,
    stage: &Stage<'a>,
    settings: &Settings,
) -> Result<Option<Box<dyn Candidate<'a> + 'a>>, DiagnoseError> {
    let Stage::Ore {
        data,
        model,
        values,
        ..
    } = stage
    else {
        return Ok(None);
    };
    let in_model = model.identifiers();
    // One form of an effect at a time: another form of it already in the model rules
    // this one out.
    let other_form = in_model
        .iter()
        .any(|&id| id != effect.identifier() && family_of(id) == effect.family());
    if other_form || !effect.applies_to(&model.base, &in_model) {
        return Ok(None);
    }
    let extended = model.with(effect, data);
    let current = model.parameters(data);
    let params = extended.parameters(data);
    let mut start: Vec<f64> = params.iter().map(|p| p.start).collect();
    let mut is_new = vec![true; params.len()];
    for (k, p) in params.iter().enumerate() {
        if let Some(i) = current.iter().position(|q| q.name == p.name) {
            start[k] = values[i];
            is_new[k] = current[i].fixed && !p.fixed;
        }
    }
    // A free-form selection function (D23) starts at the current rates of the reference
    // classes: the nested point, not a spread.
    let to_free = matches!(extended.base.selection, SelectionForm::Free { .. })
        && !matches!(model.base.selection, SelectionForm::Free { .. });
    if to_free {
        let n_base = model.base.parameters(data).len();
        let rates = model
            .base
            .rates(&values[..n_base], &data.reference)
            .map_err(|e| DiagnoseError::Fit(e.to_string()))?;
        for k in 0..extended.base.n_selection() {
            start[k] = rates[k].clamp(1e-8, 1e2);
            is_new[k] = false;
        }
    }
    // Own D6 per feed class start at the current shared D6: the nested point.
    let to_own = extended.base.own_breakage != 0 && model.base.own_breakage == 0;
    if to_own {
        let n_base = model.base.parameters(data).len();
        let ns = model.base.n_selection();
        let shared = [values[ns], values[ns + 1], values[ns + 2]];
        for (k, p) in params.iter().enumerate() {
            for (prefix, v) in ["phi_", "gamma_", "beta_"].iter().zip(shared) {
                if k >= n_base && p.name.starts_with(prefix) {
                    start[k] = v;
                    is_new[k] = false;
                }
            }
        }
    }
    // Spread only the new parameters: the others keep the current optimum.
    let spread_layout = ParameterLayout::new(
        params
            .iter()
            .zip(&start)
            .zip(&is_new)
            .map(|((p, &v), &new)| {
                if new {
                    p.clone()
                } else {
                    p.clone().fixed_at(v)
                }
            })
            .collect(),
    )
    .map_err(DiagnoseError::Fit)?;
    let mut starts = vec![start.clone()];
    // The nested point: the extension switched off, so the refit ends no worse than the
    // current model.
    let null = effect.null_values(data);
    if !null.is_empty() {
        let mut v = start.clone();
        for (name, value) in null {
            if let Some(k) = params.iter().position(|p| p.name == name) {
                v[k] = params[k]
                    .transform
                    .to_natural(params[k].transform.to_internal(value));
            }
        }
        starts.push(v);
    }
    // (None to spread for the free-form rates and own D6 per feed class, which start at
    // the nested point: a spread of no parameter would be the same start again.)
    if spread_layout.n_free() > 0 {
        starts.extend(spread_layout.spread_starts(settings.extension_starts, 0));
    }
    // Every parameter spread: the current optimum may sit in a corner the extension does
    // not want (e.g. a baseline D6 with phi at 1 and gamma = beta, compromising with a
    // strength distribution).
    if !to_free && !to_own {
        let full_layout = ParameterLayout::new(params.clone()).map_err(DiagnoseError::Fit)?;
        starts.extend(full_layout.spread_starts(settings.full_starts, 0));
    }
    // A new D5 form starts from `grindkin fit`'s own fit of that form too (from the
    // one-size estimates): the current optimum of the power law can be far from it, bent
    // to compromise with a rate maximum.
    let d5_choice = match extended.base.selection {
        SelectionForm::PowerLaw => Some(SelectionChoice::PowerLaw),
        SelectionForm::Full => Some(SelectionChoice::Full),
        SelectionForm::Free { .. } => None,
    };
    if let (true, Some(choice)) = (extended.base.selection != model.base.selection, d5_choice) {
        let options = FitOptions {
            selection: choice,
            fit_delta: extended.base.fit_delta,
            convention: extended.base.convention,
            objective: settings.objective,
            fitter: Fitter {
                spread_starts: 0,
                lm: settings.lm,
                parallel: false,
            },
            ..FitOptions::default()
        };
        if let Ok(r) = fit_dataset(data, &options, None) {
            let mut v = start.clone();
            for p in &r.parameters {
                if let Some(k) = params.iter().position(|q| q.name == p.name) {
                    v[k] = p.value;
                }
            }
            starts.push(v);
        }
    }
    let layout = ParameterLayout::new(
        params
            .into_iter()
            .zip(&start)
            .map(|(p, &v)| Parameter { start: v, ..p })
            .collect(),
    )
    .map_err(DiagnoseError::Fit)?;
    fit_candidate(extended, data, layout, &starts, settings).map(Some)
}

/// The refit of `blend_interaction`: both interaction laws of [`crate::blend`] fitted to
/// the blend tests with the ores held at their own fits; the better by AICc is the
/// candidate. `None` for an ore stage.
pub fn extend_blends<'a>(
    stage: &Stage<'a>,
    settings: &Settings,
) -> Result<Option<Box<dyn Candidate<'a> + 'a>>, DiagnoseError> {
    let Stage::Blend { blend, ores } = stage else {
        return Ok(None);
    };
    let mut best: Option<(f64, Box<dyn Candidate<'a> + 'a>)> = None;
    for form in InteractionForm::ALL {
        let model = InteractionModel::new(ores, blend, form)
            .map_err(|e| DiagnoseError::Fit(e.to_string()))?;
        let layout =
            ParameterLayout::new(model.parameters(&blend.data)).map_err(DiagnoseError::Fit)?;
        let mut starts = vec![layout.default_values()];
        starts.extend(layout.spread_starts(settings.extension_starts, 0));
        let c = fit_candidate(model, &blend.data, layout, &starts, settings)?;
        let a = aicc(c.fit().ssr, c.fit().n_residuals, c.fit().n_free);
        if best.as_ref().is_none_or(|(b, _)| a < *b) {
            best = Some((a, c));
        }
    }
    Ok(best.map(|(_, c)| c))
}

/// The additive model of a blend stage as a [`Candidate`] (no free parameters).
pub fn additive_blends<'a>(
    blend: &'a BlendData,
    ores: &'a [(String, FitResult, SizeClasses)],
    settings: &Settings,
) -> Result<Box<dyn Candidate<'a> + 'a>, DiagnoseError> {
    let model = InteractionModel::new(ores, blend, InteractionForm::Excess)
        .map_err(|e| DiagnoseError::Fit(e.to_string()))?;
    let layout = ParameterLayout::new(
        model
            .parameters(&blend.data)
            .into_iter()
            .map(|p| p.fixed_at(0.0))
            .collect(),
    )
    .map_err(DiagnoseError::Fit)?;
    let start = layout.default_values();
    let mut c = fit_candidate(model, &blend.data, layout, &[start], settings)?;
    let _ = &mut c;
    Ok(c)
}

/// The current model of an ore stage as a [`Candidate`] at its fitted `values` (refitted
/// from them, so the fit and the candidates share one solver).
pub fn current_ore<'a>(
    data: &'a FitData,
    model: &EffectModel<'a>,
    values: &[f64],
    settings: &Settings,
) -> Result<Box<dyn Candidate<'a> + 'a>, DiagnoseError> {
    let layout = ParameterLayout::new(
        model
            .parameters(data)
            .into_iter()
            .zip(values)
            .map(|(p, &v)| Parameter { start: v, ..p })
            .collect(),
    )
    .map_err(DiagnoseError::Fit)?;
    fit_candidate(model.clone(), data, layout, &[values.to_vec()], settings)
}
