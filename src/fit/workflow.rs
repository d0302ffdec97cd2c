//! # The fitting workflows behind `grindkin fit`
//!
//! - [`Method::OneSize`]: the thesis's way. First-order rates (D4) and BII breakage (D7)
//!   per mono-sized feed, then D5 regressed on the rates and D6 on the B estimates. The
//!   resulting model is then evaluated on every distribution (objective and RMSE of
//!   cumulative passing), so it compares directly with a back-calculation.
//! - [`Method::BackCalc`]: BallParam_Batch's way (docs/theory.md §4). All D5 and D6 parameters
//!   at once, by solving D1 for every distribution of every test and minimising the
//!   objective (D8 by default), multi-started from the one-size estimates (when the data
//!   have mono-sized feeds), the defaults and a spread of starts. With
//!   [`SelectionChoice::Free`] the selection function is one rate per class held smooth
//!   by D23's roughness penalty, its weight chosen by leave-one-time-out cross-validation,
//!   with the D5 fit kept beside it.
//!
//! Both return a [`FitResult`]: values, standard errors, 95 % intervals, correlations,
//! flags, convergence status, objective, RMSE, per-test summaries and the predictions.

use crate::fit::crossval;
use crate::fit::data::{FitData, FitError};
use crate::fit::global::GlobalSearch;
use crate::fit::lsq::{
    evaluate, ConvergenceStatus, FitOutcome, Fitter, LeastSquares, LocalFit, Observer,
};
use crate::fit::model::{AustinModel, ForwardModel, Predictions, SelectionForm};
use crate::fit::objective::{passing_rmse_pct, BatchProblem, Objective};
use crate::fit::one_size::{
    self, BreakageRegression, OneSizeAnalysis, OneSizeSettings, SelectionRegression,
};
use crate::fit::params::{Parameter, ParameterLayout};
use crate::fit::uncertainty::{self, sig, CovarianceKind, Flag, FlagKind, Uncertainty};
use crate::pbm::selection::SizeConvention;
use crate::stats;
use serde::Serialize;

/// Which estimation method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// One-size-fraction method: D4 + D7 point estimates, then D5/D6 regressions.
    OneSize,
    /// Global back-calculation of D5 and D6 from every distribution (BallParam_Batch).
    #[default]
    BackCalc,
}

/// Which form of D5 to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SelectionChoice {
    /// The full D5 if the first-order rates show a maximum. Otherwise the one-size method
    /// regresses the pure power law, and the back-calculation fits both forms and keeps
    /// the full D5 only if an F-test of the nested fits (99 %) says its bend is real.
    #[default]
    Auto,
    /// The pure power law.
    PowerLaw,
    /// The full D5.
    Full,
    /// A free-form rate per class with D23's roughness penalty, its weight chosen by
    /// leave-one-time-out cross-validation; the D5 fit (as [`SelectionChoice::Auto`])
    /// is kept beside it for comparison ([`FitResult::free`]).
    Free,
}

/// Options of a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Method.
    pub method: Method,
    /// D5 form.
    pub selection: SelectionChoice,
    /// Size representing a class in D5.
    pub convention: SizeConvention,
    /// Fit delta (non-normalisable D6); otherwise delta = 0.
    pub fit_delta: bool,
    /// Objective of the back-calculation (and of the reported evaluation).
    pub objective: Objective,
    /// Parameters held fixed, `(name, value)`.
    pub fixed: Vec<(String, f64)>,
    /// The multi-start fitter.
    pub fitter: Fitter,
    /// One-size-fraction settings.
    pub one_size: OneSizeSettings,
    /// Covariance estimator of the back-calculation.
    pub covariance: CovarianceKind,
    /// Global search phase of the back-calculation before its multi-start LM
    /// ([`GlobalSearch::none`] by default: multi-start LM alone).
    pub global: GlobalSearch,
    /// Give every feed class of the mono-sized tests its own D6 `(phi, gamma, beta)` (the
    /// thesis's per-class breakage table), the other parents sharing one; refitted from
    /// the shared fit (back-calculation only).
    pub per_feed_breakage: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            method: Method::BackCalc,
            selection: SelectionChoice::Auto,
            convention: SizeConvention::UpperSize,
            fit_delta: false,
            objective: Objective::default(),
            fixed: Vec::new(),
            fitter: Fitter::default(),
            one_size: OneSizeSettings::default(),
            covariance: CovarianceKind::Auto,
            global: GlobalSearch::none(),
            per_feed_breakage: false,
        }
    }
}

/// One parameter of a fit result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterEstimate {
    /// Name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Meaning.
    pub description: String,
    /// Estimate (natural units).
    pub value: f64,
    /// Standard error (delta method); `None` if fixed or not determined.
    pub stderr: Option<f64>,
    /// 95 % interval; `None` if fixed or not determined.
    pub ci95: Option<(f64, f64)>,
    /// Held fixed.
    pub fixed: bool,
}

/// Per-test summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TestSummary {
    /// Test id.
    pub id: String,
    /// Feed class label, for mono-sized feeds.
    pub feed_class: Option<String>,
    /// First-order rate of the feed class [1/min] (D4), for mono-sized feeds.
    pub s_first_order: Option<f64>,
    /// Its standard error [1/min].
    pub s_first_order_stderr: Option<f64>,
    /// RMSE of cumulative % passing of the fitted model on this test [%].
    pub rmse_pct: Option<f64>,
    /// D6 fitted to this test's BII estimates alone, `[phi, gamma, beta]` (normalisable):
    /// the per-feed-class breakage parameters the thesis tabulates.
    pub bii_phi_gamma_beta: Option<[f64; 3]>,
}

/// Summary of a multi-start run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StartsSummary {
    /// Starts run.
    pub total: usize,
    /// Starts that converged.
    pub converged: usize,
    /// Starts that ended within [`NEAR_BEST_SHARE`] (0.1 %) of the best objective.
    pub near_best: usize,
    /// Residual evaluations over all starts.
    pub evaluations: usize,
    /// Evaluations that failed (replaced by the penalty).
    pub failed_evaluations: usize,
}

/// The result of a fit.
#[derive(Debug, Clone)]
pub struct FitResult {
    /// Method used.
    pub method: Method,
    /// The model fitted (form, convention, delta).
    pub model: AustinModel,
    /// Parameter estimates, model order.
    pub parameters: Vec<ParameterEstimate>,
    /// Names of the rows/columns of [`FitResult::correlation`].
    pub correlation_names: Vec<String>,
    /// Correlation matrix of the free parameters (`None` where not estimated, e.g.
    /// between the D5 and D6 regressions of the one-size method).
    pub correlation: Vec<Vec<Option<f64>>>,
    /// Convergence status.
    pub status: ConvergenceStatus,
    /// Objective used for evaluation.
    pub objective: Objective,
    /// Sum of squared residuals of the objective on all distributions.
    pub ssr: f64,
    /// RMSE of cumulative % passing over all distributions [%].
    pub rmse_pct: f64,
    /// Residuals and degrees of freedom of the objective.
    pub n_residuals: usize,
    /// Degrees of freedom (residuals - free parameters) of the objective.
    pub dof: usize,
    /// Covariance estimator behind the standard errors.
    pub covariance: CovarianceKind,
    /// Per-test summaries.
    pub per_test: Vec<TestSummary>,
    /// Predicted distributions at the estimates.
    pub predictions: Predictions,
    /// The one-size analysis, when the data have mono-sized feeds.
    pub one_size: Option<OneSizeAnalysis>,
    /// Flags (identifiability, curvature, convergence).
    pub flags: Vec<Flag>,
    /// Notes about choices made.
    pub notes: Vec<String>,
    /// Multi-start summary (back-calculation) or regression summary (one-size).
    pub starts: StartsSummary,
    /// For a free-form selection function (D23): how its roughness weight was chosen,
    /// and the D5 fit beside it.
    pub free: Option<FreeSelection>,
}

/// One roughness weight tried for a free-form selection function (D23).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SmoothnessTrial {
    /// The weight `w` [-].
    pub weight: f64,
    /// Sum of squares of the data's residuals of the fit to all data (objective units).
    pub ssr: f64,
    /// Its leave-one-time-out sum of squares (objective units).
    pub heldout_ssr: f64,
    /// Its leave-one-time-out RMSE of cumulative passing [%].
    pub heldout_rmse_pct: f64,
}

/// How a free-form selection function was fitted (D23).
#[derive(Debug, Clone)]
pub struct FreeSelection {
    /// Every weight tried, smoothest first.
    pub trials: Vec<SmoothnessTrial>,
    /// The weight chosen: the lowest leave-one-time-out sum of squares.
    pub chosen_weight: f64,
    /// The fit of D5 (its form chosen as [`SelectionChoice::Auto`] does) to the same
    /// data, for comparison.
    pub d5: Box<FitResult>,
}

/// Roughness weights tried for a free-form selection function (D23), smoothest first:
/// from `1e-1`, where `ln S` bends no more than D5 does (on the malachite tests the fit
/// at this weight is as poor as D5's), down to `1e-7`, where a rate may drop by a factor
/// of 10 between neighbouring classes of a `sqrt 2` series at a cost below a per mille
/// of a typical D8 sum of squares. Smoother weights only approach the power law, which
/// the D5 fit beside the free form already covers, and make the fit stiff.
pub const SMOOTHNESS_GRID: [f64; 7] = [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7];

impl FitResult {
    /// Natural values of all parameters, model order.
    pub fn values(&self) -> Vec<f64> {
        self.parameters.iter().map(|p| p.value).collect()
    }

    /// The estimate named `name`.
    pub fn parameter(&self, name: &str) -> Option<&ParameterEstimate> {
        self.parameters.iter().find(|p| p.name == name)
    }

    /// Whether the fit converged.
    pub fn converged(&self) -> bool {
        self.status.converged()
    }
}

/// The D5 form to start from: the choice, or for [`SelectionChoice::Auto`] the full D5
/// when the first-order rates show a maximum (a coarser feed class breaking slower than a
/// finer one), the pure power law when they do not, and the full D5 when there are no
/// first-order rates. (Without a visible maximum the back-calculation then also fits the
/// other form and compares.) The note says why.
pub fn choose_form(
    choice: SelectionChoice,
    analysis: Option<&OneSizeAnalysis>,
) -> (SelectionForm, Option<String>) {
    match choice {
        SelectionChoice::PowerLaw => (SelectionForm::PowerLaw, None),
        SelectionChoice::Full => (SelectionForm::Full, None),
        SelectionChoice::Auto | SelectionChoice::Free => match analysis {
            Some(a) if a.shows_rate_maximum() => (
                SelectionForm::Full,
                Some(
                    "D5 with its maximum: the first-order rates peak inside the tested feed \
                     sizes"
                        .into(),
                ),
            ),
            Some(_) => (
                SelectionForm::PowerLaw,
                Some(
                    "D5 as a pure power law: the first-order rates still rise at the coarsest \
                     feed, so no class shows the maximum (mu, lambda would not be identified)"
                        .into(),
                ),
            ),
            None => (SelectionForm::Full, None),
        },
    }
}

/// The model's parameters with the user's fixed values applied.
fn apply_fixed(
    mut params: Vec<Parameter>,
    fixed: &[(String, f64)],
    form: SelectionForm,
) -> Result<ParameterLayout, FitError> {
    for (name, value) in fixed {
        let Some(p) = params.iter_mut().find(|p| &p.name == name) else {
            let known: Vec<&str> = params.iter().map(|p| p.name.as_str()).collect();
            let hint = if form == SelectionForm::PowerLaw && (name == "mu" || name == "lambda") {
                " (the pure power law has no mu or lambda; use --selection full)"
            } else {
                ""
            };
            return Err(FitError::Options(format!(
                "cannot fix '{name}': the model's parameters are {known:?}{hint}"
            )));
        };
        let (lo, hi) = p.transform.bounds();
        if !(value.is_finite() && *value >= lo && *value <= hi) {
            return Err(FitError::Options(format!(
                "cannot fix {name} = {value}: outside its allowed range ({lo}, {hi}) {}",
                p.unit
            )));
        }
        *p = p.clone().fixed_at(*value);
    }
    ParameterLayout::new(params).map_err(FitError::Options)
}

/// Fits `data` with `options` (see the module docs). `observer` sees multi-start progress.
pub fn fit_dataset(
    data: &FitData,
    options: &FitOptions,
    observer: Option<Observer<'_>>,
) -> Result<FitResult, FitError> {
    match (options.method, options.per_feed_breakage) {
        (Method::OneSize, true) => Err(FitError::Options(
            "the one-size-fraction method regresses one D6 on the BII estimates; a D6 per \
             feed class (--breakage per-feed) needs --method backcalc"
                .into(),
        )),
        (Method::OneSize, false) => fit_one_size(data, options),
        (Method::BackCalc, false) => fit_backcalc(data, options, observer),
        (Method::BackCalc, true) => {
            let own = per_feed_classes(data);
            // The shared fit first (the user's per-parent fixed values do not apply to it).
            let shared_options = FitOptions {
                per_feed_breakage: false,
                fixed: options
                    .fixed
                    .iter()
                    .filter(|(name, _)| !is_own_breakage_name(name))
                    .cloned()
                    .collect(),
                ..options.clone()
            };
            let shared = fit_backcalc(data, &shared_options, None)?;
            with_own_breakage(data, options, shared, own, observer)
        }
    }
}

/// `result` takes over the one-size analysis `one_size` of the data: its flags, the
/// per-test summaries it feeds (first-order rates, per-test D6) beside `result`'s own
/// RMSE per test, and the analysis itself.
fn adopt_one_size(data: &FitData, result: &mut FitResult, one_size: Option<OneSizeAnalysis>) {
    if let Some(a) = &one_size {
        result.flags.extend(a.flags.iter().cloned());
    }
    let rmse: Vec<Option<f64>> = result.per_test.iter().map(|t| t.rmse_pct).collect();
    result.per_test = test_summaries(data, one_size.as_ref(), &rmse);
    result.one_size = one_size;
}

/// The reference classes holding the feed of a mono-sized test, as a bit mask (the
/// parents `--breakage per-feed` gives a D6 of their own).
pub fn per_feed_classes(data: &FitData) -> u64 {
    let mut mask = 0u64;
    for (k, t) in data.tests.iter().enumerate() {
        let Some(j) = t.feed_class else { continue };
        let top = data.classes(k).upper_size_mm(j);
        if let Some(r) = (0..data.reference.n_classes() - 1)
            .find(|&r| (data.reference.upper_size_mm(r) / top - 1.0).abs() < 1e-9)
        {
            if r < 64 {
                mask |= 1 << r;
            }
        }
    }
    mask
}

/// Whether `name` is an own-D6 parameter (`phi_3`, `gamma_3`, `beta_3`).
fn is_own_breakage_name(name: &str) -> bool {
    ["phi_", "gamma_", "beta_"].iter().any(|p| {
        name.strip_prefix(p)
            .is_some_and(|k| k.parse::<usize>().is_ok())
    })
}

/// `shared` refitted with its own D6 for the parent classes of `own` (a bit mask),
/// starting from the shared D6 for every one of them (the nested point) and keeping what
/// `shared` knew (one-size analysis, the free form's D5 beside it).
fn with_own_breakage(
    data: &FitData,
    options: &FitOptions,
    shared: FitResult,
    own: u64,
    observer: Option<Observer<'_>>,
) -> Result<FitResult, FitError> {
    if own == 0 {
        return Err(FitError::Options(
            "--breakage per-feed needs mono-sized feeds (a feed class per test)".into(),
        ));
    }
    let model = AustinModel {
        own_breakage: own,
        ..shared.model
    };
    let mut start = shared.values();
    let ns = shared.model.n_selection();
    for _ in model.own_breakage_classes() {
        start.extend_from_slice(&shared.values()[ns..ns + 3]);
    }
    let mut result = backcalc_model(data, options, model, None, observer, vec![start])?;
    let mut notes = shared.notes.clone();
    notes.push(format!(
        "D6 per feed class: {} parent class(es) with their own (phi, gamma, beta), refitted \
         from the shared D6 (RMSE {:.3} % with one D6 for every parent, {:.3} % with these)",
        model.own_breakage_classes().len(),
        shared.rmse_pct,
        result.rmse_pct
    ));
    notes.append(&mut result.notes);
    result.notes = notes;
    adopt_one_size(data, &mut result, shared.one_size);
    result.free = shared.free;
    Ok(result)
}

fn test_summaries(
    data: &FitData,
    analysis: Option<&OneSizeAnalysis>,
    per_test_rmse: &[Option<f64>],
) -> Vec<TestSummary> {
    data.tests
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let fo = analysis.and_then(|a| a.first_order.iter().find(|f| f.test == t.id));
            let bii = analysis.and_then(|a| a.bii.iter().find(|b| b.test == t.id));
            TestSummary {
                id: t.id.clone(),
                feed_class: t.feed_class.map(|j| data.classes(k).label(j)),
                s_first_order: fo.map(|f| f.rate_per_min),
                s_first_order_stderr: fo.and_then(|f| f.rate_stderr),
                rmse_pct: per_test_rmse[k],
                bii_phi_gamma_beta: bii.and_then(|b| per_test_breakage(data, b)),
            }
        })
        .collect()
}

/// Normalisable D6 fitted to one test's BII estimates (needs 4 or more of them).
fn per_test_breakage(data: &FitData, bii: &one_size::BiiEstimate) -> Option<[f64; 3]> {
    let problem = BreakageRegression::from_estimates([bii], &data.reference);
    if problem.points.len() < 4 {
        return None;
    }
    let model = AustinModel {
        selection: SelectionForm::PowerLaw,
        ..AustinModel::default()
    };
    let layout = ParameterLayout::new(model.parameters(data)[2..].to_vec()).ok()?;
    let fitter = Fitter {
        spread_starts: 3,
        parallel: false,
        ..Fitter::default()
    };
    let best = fitter.fit(&problem, &layout, &[], None).best().clone();
    (best.status.converged() && best.ssr.is_finite())
        .then(|| [best.values[0], best.values[1], best.values[2]])
}

fn fit_one_size(data: &FitData, options: &FitOptions) -> Result<FitResult, FitError> {
    if options.selection == SelectionChoice::Free {
        return Err(FitError::Options(
            "the one-size-fraction method regresses D5 on the first-order rates; the \
             free-form selection function (--selection free) needs --method backcalc"
                .into(),
        ));
    }
    let analysis = one_size::analyse(data, options.convention, &options.one_size)?;
    let (form, note) = choose_form(options.selection, Some(&analysis));
    let model = AustinModel {
        selection: form,
        convention: options.convention,
        fit_delta: options.fit_delta,
        smoothness: 0.0,
        own_breakage: 0,
    };
    let layout = apply_fixed(model.parameters(data), &options.fixed, form)?;
    let ns = model.n_selection();
    let mut notes: Vec<String> = data.notes.clone();
    notes.extend(note);
    notes.extend(analysis.notes.iter().cloned());

    // D5 on the first-order rates.
    let sel_layout =
        ParameterLayout::new(layout.parameters()[..ns].to_vec()).map_err(FitError::Options)?;
    let sel_problem = SelectionRegression::from_analysis(&analysis, form == SelectionForm::Full);
    if sel_problem.sizes_mm.len() < sel_layout.n_free() {
        return Err(FitError::Dataset {
            file: data.source.clone(),
            message: format!(
                "too few feed sizes: the D5 regression of the one-size-fraction method has {} \
                 free parameters but only {} mono-sized feed class(es); fix parameters, fit \
                 the power law (--selection power-law) or use --method backcalc",
                sel_layout.n_free(),
                sel_problem.sizes_mm.len()
            ),
        });
    }
    let mut sel_start = sel_layout.default_values();
    for (k, g) in sel_problem.initial_guess().into_iter().enumerate() {
        if !sel_layout.parameters()[k].fixed {
            sel_start[k] = g;
        }
    }
    let sel_fit = options
        .fitter
        .fit(&sel_problem, &sel_layout, &[sel_start], None);
    let sel_unc = uncertainty::analyse(
        &sel_problem,
        &sel_layout,
        sel_fit.best(),
        CovarianceKind::Classical,
    )
    .map_err(FitError::StartFailed)?;

    // D6 on the BII estimates.
    let brk_layout =
        ParameterLayout::new(layout.parameters()[ns..].to_vec()).map_err(FitError::Options)?;
    let brk_problem = BreakageRegression::from_estimates(&analysis.bii, &data.reference);
    if brk_problem.points.len() < brk_layout.n_free() {
        return Err(FitError::Dataset {
            file: data.source.clone(),
            message: format!(
                "too few BII estimates ({}) for the {} free D6 parameters",
                brk_problem.points.len(),
                brk_layout.n_free()
            ),
        });
    }
    let brk_fit = options.fitter.fit(
        &brk_problem,
        &brk_layout,
        &[brk_layout.default_values()],
        None,
    );
    let brk_best = brk_fit.best().clone();
    let brk_unc = uncertainty::analyse(
        &brk_problem,
        &brk_layout,
        &brk_best,
        CovarianceKind::Classical,
    )
    .map_err(FitError::StartFailed)?;

    let mut values = sel_fit.best().values.clone();
    values.extend_from_slice(&brk_best.values);
    let status = match (&sel_fit.best().status, &brk_best.status) {
        (a, _) if !a.converged() => a.clone(),
        (_, b) if !b.converged() => b.clone(),
        (a, _) => a.clone(),
    };
    let mut flags = Vec::new();
    for (what, u) in [("D5 regression", &sel_unc), ("D6 regression", &brk_unc)] {
        for f in &u.flags {
            let mut f = f.clone();
            f.message = format!("{what}: {}", f.message);
            flags.push(f);
        }
    }
    flags.extend(analysis.flags.iter().cloned());
    flags.extend(model.identifiability(&values, data));
    flags.extend(atypical_flags(&model, &values));

    let parameters = estimates(&layout, &values, &[(&sel_unc, 0), (&brk_unc, ns)]);
    let (correlation_names, correlation) = merged_correlation(
        &layout,
        &[(&sel_layout, &sel_unc, 0), (&brk_layout, &brk_unc, ns)],
    );
    let problem = BatchProblem::new(&model, data, options.objective).map_err(FitError::Options)?;
    let predictions = problem.predict(&values).map_err(FitError::StartFailed)?;
    let ssr = ssr_of(&problem, &values)?;
    let (rmse_pct, per_test_rmse) = passing_rmse_pct(data, &predictions);
    let dof = problem.layout.sites.len().saturating_sub(layout.n_free());
    Ok(FitResult {
        method: Method::OneSize,
        model,
        parameters,
        correlation_names,
        correlation,
        status,
        objective: options.objective,
        ssr,
        rmse_pct,
        n_residuals: problem.layout.sites.len(),
        dof,
        covariance: CovarianceKind::Classical,
        per_test: test_summaries(data, Some(&analysis), &per_test_rmse),
        predictions,
        one_size: Some(analysis),
        flags,
        notes,
        starts: StartsSummary {
            total: sel_fit.local.len() + brk_fit.local.len(),
            converged: sel_fit.n_converged() + brk_fit.n_converged(),
            near_best: sel_fit.n_near_best(NEAR_BEST_SHARE) + brk_fit.n_near_best(NEAR_BEST_SHARE),
            evaluations: evaluations(&sel_fit) + evaluations(&brk_fit),
            failed_evaluations: failed(&sel_fit) + failed(&brk_fit),
        },
        free: None,
    })
}

fn evaluations(o: &FitOutcome) -> usize {
    o.local.iter().map(|l| l.evaluations).sum()
}

fn failed(o: &FitOutcome) -> usize {
    o.local.iter().map(|l| l.failed_evaluations).sum()
}

fn ssr_of<M: ForwardModel>(problem: &BatchProblem<'_, M>, values: &[f64]) -> Result<f64, FitError> {
    use crate::fit::lsq::{evaluate, LeastSquares};
    let mut ws = problem.workspace();
    let mut r = vec![0.0; problem.n_residuals()];
    evaluate(problem, values, &mut ws, &mut r).map_err(FitError::StartFailed)?;
    Ok(r.iter().map(|x| x * x).sum())
}

/// Parameter estimates from values and uncertainties of blocks starting at `offset`.
fn estimates(
    layout: &ParameterLayout,
    values: &[f64],
    blocks: &[(&Uncertainty, usize)],
) -> Vec<ParameterEstimate> {
    layout
        .parameters()
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let (u, off) = blocks
                .iter()
                .rev()
                .find(|(_, off)| k >= *off)
                .expect("block 0 starts at 0");
            ParameterEstimate {
                name: p.name.clone(),
                unit: p.unit.clone(),
                description: p.description.clone(),
                value: values[k],
                stderr: u.stderr.get(k - off).copied().flatten(),
                ci95: u.ci95.get(k - off).copied().flatten(),
                fixed: p.fixed,
            }
        })
        .collect()
}

/// A block-diagonal correlation matrix over the free parameters of `layout` from
/// sub-fits (layout, uncertainty, offset in the full parameter list).
fn merged_correlation(
    layout: &ParameterLayout,
    blocks: &[(&ParameterLayout, &Uncertainty, usize)],
) -> (Vec<String>, Vec<Vec<Option<f64>>>) {
    let names: Vec<String> = layout
        .free()
        .iter()
        .map(|&k| layout.parameters()[k].name.clone())
        .collect();
    let mut matrix = vec![vec![None; names.len()]; names.len()];
    let pos = |full: usize| layout.free().iter().position(|&k| k == full);
    for (sub, u, off) in blocks {
        for (a, &ka) in sub.free().iter().enumerate() {
            for (b, &kb) in sub.free().iter().enumerate() {
                if let (Some(i), Some(j)) = (pos(ka + off), pos(kb + off)) {
                    matrix[i][j] = Some(u.correlation[a][b]);
                }
            }
        }
    }
    (names, matrix)
}

/// A start counts as reaching the best objective when its sum of squares is within this
/// share of the best one (reported as `near_best` of the starts summary).
pub const NEAR_BEST_SHARE: f64 = 1e-3;

/// Starts within this share of the best objective that end clearly elsewhere
/// ([`MULTIPLE_MINIMA_DISTANCE_SE`]) are flagged as a flat valley with several
/// near-equivalent solutions.
pub const MULTIPLE_MINIMA_SHARE: f64 = 0.01;

/// How many standard errors away from the best fit, in some parameter, a start within
/// [`MULTIPLE_MINIMA_SHARE`] of the best objective must end to count as another minimum.
pub const MULTIPLE_MINIMA_DISTANCE_SE: f64 = 3.0;

/// The ranges of D5/D6 parameters typical of ores (docs/theory.md §3): name, lower and
/// upper value.
pub const TYPICAL_ORE_RANGES: [(&str, f64, f64); 4] = [
    ("alpha", 0.5, 1.5),
    ("phi", 0.4, 0.9),
    ("gamma", 0.5, 1.5),
    ("beta", 2.5, 6.0),
];

/// Flags for fitted D5/D6 values outside [`TYPICAL_ORE_RANGES`] (docs/theory.md §3:
/// `alpha` 0.5-1.5, `Phi` 0.4-0.9, `gamma` 0.5-1.5, `beta` 2.5-6). `values` are the
/// natural values of `model`'s parameters, in its order. A value far outside its range
/// usually means the functional form is being bent to follow something it does not
/// describe (for example a drop of the rates between neighbouring classes steeper than
/// any D5 curve), so the parameter has lost its physical meaning.
pub fn atypical_flags(model: &AustinModel, values: &[f64]) -> Vec<Flag> {
    let ns = model.n_selection();
    let fitted = [values[1], values[ns], values[ns + 1], values[ns + 2]];
    let free_form = matches!(model.selection, SelectionForm::Free { .. });
    let ranges: Vec<(&str, f64, f64, f64)> = TYPICAL_ORE_RANGES
        .iter()
        .zip(fitted)
        .filter(|((name, _, _), _)| !(free_form && *name == "alpha"))
        .map(|(&(name, lo, hi), v)| (name, v, lo, hi))
        .collect();
    ranges
        .iter()
        .filter(|(_, v, lo, hi)| v < lo || v > hi)
        .map(|(name, v, lo, hi)| Flag {
            parameters: vec![name.to_string()],
            kind: FlagKind::Atypical,
            message: format!(
                "{name} = {} is outside the range typical of ores ({lo}-{hi}, docs/theory.md §3)",
                sig(*v)
            ),
        })
        .collect()
}

fn fit_backcalc(
    data: &FitData,
    options: &FitOptions,
    observer: Option<Observer<'_>>,
) -> Result<FitResult, FitError> {
    data.check_for_backcalc()?;
    if options.selection == SelectionChoice::Free {
        return fit_free(data, options, observer);
    }
    let mut notes: Vec<String> = data.notes.clone();
    // One-size estimates: per-test rates for the summary and the first start.
    let analysis = if data.tests.iter().any(|t| t.feed_class.is_some()) {
        match one_size::analyse(data, options.convention, &options.one_size) {
            Ok(a) => Some(a),
            Err(e) => {
                notes.push(format!(
                    "one-size-fraction estimates unavailable ({e}); starts from defaults"
                ));
                None
            }
        }
    } else {
        None
    };
    let (form, note) = choose_form(options.selection, analysis.as_ref());
    let mut result = backcalc_with(data, options, form, analysis.as_ref(), observer)?;
    let shown = analysis
        .as_ref()
        .is_some_and(OneSizeAnalysis::shows_rate_maximum);
    if options.selection == SelectionChoice::Auto && !shown {
        // No class shows the maximum: the full D5 is kept only if its bend is supported by
        // the data, by an F-test of the nested fits at FORM_TEST_LEVEL.
        let (full, power) = if form == SelectionForm::Full {
            let p = backcalc_with(
                data,
                options,
                SelectionForm::PowerLaw,
                analysis.as_ref(),
                None,
            )?;
            (result, p)
        } else {
            let f = backcalc_with(data, options, SelectionForm::Full, analysis.as_ref(), None)?;
            (f, result)
        };
        let (keep_full, message) = compare_forms(&full, &power);
        notes.push(message);
        result = if keep_full { full } else { power };
    } else {
        notes.extend(note);
    }
    if let Some(a) = &analysis {
        notes.extend(a.notes.iter().cloned());
    }
    notes.append(&mut result.notes);
    result.notes = notes;
    adopt_one_size(data, &mut result, analysis);
    Ok(result)
}

/// Confidence level of the F test that keeps the full D5 over the pure power law when no
/// first-order plot shows the rate maximum ([`SelectionChoice::Auto`]): the bend must be
/// significant at 1 %, a strict level because the full D5 adds two parameters that are
/// poorly determined without a visible maximum.
pub const FORM_TEST_LEVEL: f64 = 0.99;

/// Whether the full D5 fits significantly better than the pure power law (F-test of the
/// nested fits at [`FORM_TEST_LEVEL`] on the objective's residuals), with a note that says
/// so.
fn compare_forms(full: &FitResult, power: &FitResult) -> (bool, String) {
    let extra = ["mu", "lambda"]
        .iter()
        .filter(|n| full.parameter(n).is_some_and(|p| !p.fixed))
        .count();
    let f = if extra > 0 && full.ssr > 0.0 && full.dof > 0 {
        stats::nested_f_test(power.ssr, full.ssr, extra, full.dof).f_statistic
    } else {
        f64::INFINITY
    };
    let critical = stats::f_quantile(FORM_TEST_LEVEL, extra.max(1) as f64, full.dof as f64)
        .unwrap_or(f64::INFINITY);
    let keep = full.converged() && (f > critical || !power.converged());
    let message = format!(
        "no first-order plot shows the rate maximum, so both D5 forms were fitted: the full D5 \
         lowers the objective from {} to {} (F = {}, {:.0} % critical value {}); {}",
        sig(power.objective.value(power.ssr)),
        sig(full.objective.value(full.ssr)),
        sig(f),
        100.0 * FORM_TEST_LEVEL,
        sig(critical),
        if keep {
            "the bend below the maximum is real, so the full D5 is kept"
        } else {
            "not significant, so the pure power law is kept"
        }
    );
    (keep, message)
}

/// One-size estimates as a start of the back-calculation: the D5 and D6 regressions,
/// quietly (any failure just drops this start).
fn one_size_start(
    data: &FitData,
    model: &AustinModel,
    layout: &ParameterLayout,
    analysis: &OneSizeAnalysis,
) -> Option<Vec<f64>> {
    let ns = model.n_selection();
    let quick = Fitter {
        spread_starts: 2,
        parallel: false,
        ..Fitter::default()
    };
    let mut start = layout.default_values();
    let sel_layout = ParameterLayout::new(layout.parameters()[..ns].to_vec()).ok()?;
    let sel = SelectionRegression::from_analysis(analysis, model.selection == SelectionForm::Full);
    if sel.sizes_mm.len() >= sel_layout.n_free() {
        let mut s0 = sel_layout.default_values();
        for (k, g) in sel.initial_guess().into_iter().enumerate() {
            if !sel_layout.parameters()[k].fixed {
                s0[k] = g;
            }
        }
        let f = quick.fit(&sel, &sel_layout, &[s0], None);
        if f.best().status.converged() || f.best().ssr.is_finite() {
            start[..ns].copy_from_slice(&f.best().values);
        }
    }
    let brk_layout = ParameterLayout::new(layout.parameters()[ns..].to_vec()).ok()?;
    let brk = BreakageRegression::from_estimates(&analysis.bii, &data.reference);
    if brk.points.len() >= brk_layout.n_free() {
        let f = quick.fit(&brk, &brk_layout, &[brk_layout.default_values()], None);
        let best = f.best();
        if best.ssr.is_finite() {
            start[ns..].copy_from_slice(&best.values);
        }
    }
    Some(start)
}

fn backcalc_with(
    data: &FitData,
    options: &FitOptions,
    form: SelectionForm,
    analysis: Option<&OneSizeAnalysis>,
    observer: Option<Observer<'_>>,
) -> Result<FitResult, FitError> {
    let model = AustinModel {
        selection: form,
        convention: options.convention,
        fit_delta: options.fit_delta,
        smoothness: 0.0,
        own_breakage: 0,
    };
    backcalc_model(data, options, model, analysis, observer, Vec::new())
}

/// The back-calculation of `model`: multi-start LM from `starts` (for the D5 forms also
/// from the one-size estimates and the defaults), then the uncertainty analysis.
fn backcalc_model(
    data: &FitData,
    options: &FitOptions,
    model: AustinModel,
    analysis: Option<&OneSizeAnalysis>,
    observer: Option<Observer<'_>>,
    mut starts: Vec<Vec<f64>>,
) -> Result<FitResult, FitError> {
    let form = model.selection;
    let layout = apply_fixed(model.parameters(data), &options.fixed, form)?;
    let problem = BatchProblem::new(&model, data, options.objective).map_err(FitError::Options)?;
    let free_form = matches!(form, SelectionForm::Free { .. });
    if !free_form {
        if let Some(a) = analysis {
            starts.extend(one_size_start(data, &model, &layout, a));
        }
        starts.push(layout.default_values());
    }
    // A non-normalisable fit starts from the normalisable optimum too, so it can never end
    // worse than the model it extends (where Phi_j saturates at 1 the delta axis is flat
    // for the fine parents, and a start far from the optimum can stall there).
    let delta_free = layout
        .index_of("delta")
        .is_some_and(|k| !layout.parameters()[k].fixed);
    if delta_free {
        let nested = FitOptions {
            fit_delta: false,
            ..options.clone()
        };
        let nested_model = AustinModel {
            fit_delta: false,
            ..model
        };
        if let Ok(r) = backcalc_model(data, &nested, nested_model, analysis, None, starts.clone()) {
            let mut v = layout.default_values();
            for p in &r.parameters {
                if let Some(k) = layout.index_of(&p.name) {
                    if !layout.parameters()[k].fixed {
                        v[k] = p.value;
                    }
                }
            }
            starts.insert(0, v);
        }
    }
    // Halton-spread starts of a rate per class would scatter the rates at random: the
    // free form starts only from the D5 fits it is given.
    let fitter = if free_form {
        Fitter {
            spread_starts: 0,
            ..options.fitter
        }
    } else {
        options.fitter
    };
    let outcome = options
        .global
        .fit(&fitter, &problem, &layout, &starts, observer);
    let best = outcome.best();
    if let ConvergenceStatus::Failed(reason) = &best.status {
        return Err(FitError::StartFailed(reason.clone()));
    }
    let best = best.clone();
    let unc = uncertainty::analyse(&problem, &layout, &best, options.covariance)
        .map_err(FitError::StartFailed)?;
    let mut flags = unc.flags.clone();
    flags.extend(model.identifiability(&best.values, data));
    flags.extend(atypical_flags(&model, &best.values));
    flags.extend(multiple_minima(&outcome, &best, &layout, &unc));
    if !best.status.converged() {
        flags.push(Flag {
            parameters: vec![],
            kind: FlagKind::NotConverged,
            message: format!(
                "the best start did not converge: {}",
                best.status.describe()
            ),
        });
    }
    let predictions = problem
        .predict(&best.values)
        .map_err(FitError::StartFailed)?;
    let (rmse_pct, per_test_rmse) = passing_rmse_pct(data, &predictions);
    let parameters = estimates(&layout, &best.values, &[(&unc, 0)]);
    // The penalty's share of the objective is not misfit: report the data's own.
    let ssr = data_ssr(&problem, &best.values).unwrap_or(best.ssr);
    let (correlation_names, correlation) = merged_correlation(&layout, &[(&layout, &unc, 0)]);
    let mut notes = Vec::new();
    if let Some(g) = &outcome.global {
        notes.push(format!(
            "a global search ({}, {} evaluations) ran before Levenberg-Marquardt; its {} best \
             distinct point(s) were polished with the other starts",
            g.method.describe(),
            g.evaluations,
            g.polished
        ));
    }
    if best.failed_evaluations > 0 {
        notes.push(format!(
            "{} trial evaluation(s) of the best start failed (invalid parameter combinations) \
             and were rejected by the solver",
            best.failed_evaluations
        ));
    }
    Ok(FitResult {
        method: Method::BackCalc,
        model,
        parameters,
        correlation_names,
        correlation,
        status: best.status.clone(),
        objective: options.objective,
        ssr,
        rmse_pct,
        n_residuals: unc.n_residuals,
        dof: unc.dof,
        covariance: unc.covariance,
        per_test: test_summaries(data, analysis, &per_test_rmse),
        predictions,
        one_size: None,
        flags,
        notes,
        starts: StartsSummary {
            total: outcome.local.len(),
            converged: outcome.n_converged(),
            near_best: outcome.n_near_best(NEAR_BEST_SHARE),
            evaluations: evaluations(&outcome),
            failed_evaluations: failed(&outcome),
        },
        free: None,
    })
}

/// Starts that ended within [`MULTIPLE_MINIMA_SHARE`] (1 %) of the best objective but more
/// than [`MULTIPLE_MINIMA_DISTANCE_SE`] (3) standard errors away in some parameter: a flat
/// valley with several near-equivalent solutions.
fn multiple_minima(
    outcome: &FitOutcome,
    best: &LocalFit,
    layout: &ParameterLayout,
    unc: &Uncertainty,
) -> Option<Flag> {
    let free = layout.free();
    let params = layout.parameters();
    let mut worst: Option<(usize, f64, f64)> = None;
    let mut count = 0;
    for l in &outcome.local {
        if !l.status.converged() || l.ssr > best.ssr * (1.0 + MULTIPLE_MINIMA_SHARE) {
            continue;
        }
        let mut far = None;
        for &k in free {
            let Some(se) = unc.stderr[k] else { continue };
            let d = (l.values[k] - best.values[k]).abs();
            if se > 0.0
                && d > MULTIPLE_MINIMA_DISTANCE_SE * se
                && far.is_none_or(|(_, _, dd): (usize, f64, f64)| d / se > dd)
            {
                far = Some((k, l.values[k], d / se));
            }
        }
        if let Some(f) = far {
            count += 1;
            if worst.is_none_or(|w| f.2 > w.2) {
                worst = Some(f);
            }
        }
    }
    worst.map(|(k, other, _)| Flag {
        parameters: vec![params[k].name.clone()],
        kind: FlagKind::MultipleMinima,
        message: format!(
            "{count} start(s) ended within {} % of the best objective at clearly different \
             parameters (e.g. {} = {} instead of {}): the objective has a flat valley here",
            100.0 * MULTIPLE_MINIMA_SHARE,
            params[k].name,
            sig(other),
            sig(best.values[k])
        ),
    })
}

/// Sum of squares of the data's residuals of `problem` at `values`, without the model's
/// penalty residuals (D23).
fn data_ssr<M: ForwardModel>(problem: &BatchProblem<'_, M>, values: &[f64]) -> Option<f64> {
    let mut ws = problem.workspace();
    let mut r = vec![0.0; problem.n_residuals()];
    evaluate(problem, values, &mut ws, &mut r).ok()?;
    Some(r[..problem.layout.sites.len()].iter().map(|x| x * x).sum())
}

/// The free-form selection function (D23): D5 fitted first (its form chosen as
/// [`SelectionChoice::Auto`] does), its rates per reference class and its D6 as the
/// start; the free form fitted at every weight of [`SMOOTHNESS_GRID`] (each from the
/// smoother one's optimum and from the D5 start) and cross-validated by leaving out each
/// grinding time; the weight with the lowest held-out sum of squares refitted with the
/// full uncertainty analysis.
fn fit_free(
    data: &FitData,
    options: &FitOptions,
    observer: Option<Observer<'_>>,
) -> Result<FitResult, FitError> {
    let form = SelectionForm::free_for(data);
    let knots = form_knots(form);
    // D5 beside it: the user's fixed D6 values apply to both, fixed rates only to the
    // free form.
    let d5_options = FitOptions {
        selection: SelectionChoice::Auto,
        fixed: options
            .fixed
            .iter()
            .filter(|(name, _)| !is_free_rate(name, knots))
            .cloned()
            .collect(),
        ..options.clone()
    };
    let d5 = fit_backcalc(data, &d5_options, None)?;
    let mut starts = free_starts(data, options, &d5, form)?;
    let base = AustinModel {
        selection: form,
        convention: options.convention,
        fit_delta: options.fit_delta,
        smoothness: 0.0,
        own_breakage: 0,
    };
    let layout = apply_fixed(base.parameters(data), &options.fixed, form)?;
    // The user's fixed values hold in every start.
    for v in &mut starts {
        for (k, p) in layout.parameters().iter().enumerate() {
            if p.fixed {
                v[k] = p.start;
            }
        }
    }
    let start = starts[0].clone();
    let (trials, fits) = smoothness_scan(data, options, base, &layout, &starts)?;
    let chosen = (0..trials.len())
        .filter(|&k| trials[k].heldout_ssr.is_finite())
        .min_by(|&a, &b| trials[a].heldout_ssr.total_cmp(&trials[b].heldout_ssr))
        .ok_or_else(|| {
            FitError::StartFailed(
                "the free-form selection function could not be fitted at any roughness weight"
                    .into(),
            )
        })?;
    let chosen_weight = trials[chosen].weight;
    let model = AustinModel {
        smoothness: chosen_weight,
        ..base
    };
    let mut result = backcalc_model(
        data,
        options,
        model,
        None,
        observer,
        vec![fits[chosen].clone(), start],
    )?;
    let mut notes: Vec<String> = data.notes.clone();
    notes.push(format!(
        "free-form selection function (D23): one rate per class, roughness weight {} chosen \
         by leave-one-time-out cross-validation over {} weights (held-out RMSE {:.3} % \
         passing, against {:.3} % at the smoothest weight); the D5 fit beside it has RMSE \
         {:.3} %",
        sig(chosen_weight),
        trials.len(),
        trials[chosen].heldout_rmse_pct,
        trials[0].heldout_rmse_pct,
        d5.rmse_pct
    ));
    notes.append(&mut result.notes);
    result.notes = notes;
    adopt_one_size(data, &mut result, d5.one_size.clone());
    result.free = Some(FreeSelection {
        trials,
        chosen_weight,
        d5: Box::new(d5),
    });
    Ok(result)
}

/// Starts of the free form (D23) from the D5 fit `d5`: its rates per reference class
/// with its D6, the same rates with D6 at its defaults (D5's D6 may be bent to compromise
/// with rates it cannot follow: on a bump of the rates phi and gamma run to their
/// bounds), and the first-order rates (D4) of the feed classes where the data have them.
fn free_starts(
    data: &FitData,
    options: &FitOptions,
    d5: &FitResult,
    form: SelectionForm,
) -> Result<Vec<Vec<f64>>, FitError> {
    let knots = form_knots(form);
    let d5_values = d5.values();
    let rates = d5
        .model
        .rates(&d5_values, &data.reference)
        .map_err(|e| FitError::StartFailed(e.to_string()))?;
    let ns_d5 = d5.model.n_selection();
    let mut start: Vec<f64> = rates[..knots].iter().map(|r| r.clamp(1e-8, 1e2)).collect();
    start.extend_from_slice(&d5_values[ns_d5..]);
    let mut starts = vec![start.clone()];
    // D5's D6 may be bent to compromise with rates it cannot follow (on a bump of the
    // rates, phi and gamma run to their bounds): the D5 rates with D6 at its defaults too.
    let defaults = base_layout_defaults(data, options, form);
    let mut v = start.clone();
    v[knots..].copy_from_slice(&defaults[knots..]);
    starts.push(v);
    // The first-order rates of the feed classes (D4) where the data have them.
    if let Some(a) = &d5.one_size {
        let mut v = start.clone();
        for f in &a.first_order {
            if let Some(k) = (0..knots).find(|&k| {
                (d5.model.class_size_mm(&data.reference, k) - f.size_mm).abs() <= 1e-9 * f.size_mm
            }) {
                v[k] = f.rate_per_min.clamp(1e-8, 1e2);
            }
        }
        starts.push(v);
    }
    Ok(starts)
}

/// The free form fitted at every weight of [`SMOOTHNESS_GRID`] (from `starts` and the
/// previous weight's optimum) and cross-validated by leaving out each grinding time: the
/// trials and their optima.
fn smoothness_scan(
    data: &FitData,
    options: &FitOptions,
    base: AustinModel,
    layout: &ParameterLayout,
    starts: &[Vec<f64>],
) -> Result<(Vec<SmoothnessTrial>, Vec<Vec<f64>>), FitError> {
    let quick = Fitter {
        spread_starts: 0,
        parallel: false,
        ..options.fitter
    };
    let mut trials = Vec::with_capacity(SMOOTHNESS_GRID.len());
    let mut fits: Vec<Vec<f64>> = Vec::with_capacity(SMOOTHNESS_GRID.len());
    let mut warm: Option<Vec<f64>> = None;
    for &weight in &SMOOTHNESS_GRID {
        let model = AustinModel {
            smoothness: weight,
            ..base
        };
        let problem =
            BatchProblem::new(&model, data, options.objective).map_err(FitError::Options)?;
        let mut these = starts.to_vec();
        these.extend(warm.clone());
        let best = quick.fit(&problem, layout, &these, None).best().clone();
        if !best.ssr.is_finite() {
            continue;
        }
        let heldout = crossval::leave_one_time_out(
            &model,
            data,
            layout,
            &best.values,
            options.objective,
            options.fitter.lm,
        )
        .map_err(FitError::StartFailed)?;
        trials.push(SmoothnessTrial {
            weight,
            ssr: data_ssr(&problem, &best.values).unwrap_or(best.ssr),
            heldout_ssr: heldout.ssr,
            heldout_rmse_pct: heldout.rmse_pct,
        });
        warm = Some(best.values.clone());
        fits.push(best.values);
    }
    Ok((trials, fits))
}

/// Default values of the free form's parameters (D6 at its defaults, user-fixed values
/// applied), or the model defaults if the fixed values do not apply.
fn base_layout_defaults(data: &FitData, options: &FitOptions, form: SelectionForm) -> Vec<f64> {
    let model = AustinModel {
        selection: form,
        convention: options.convention,
        fit_delta: options.fit_delta,
        smoothness: 0.0,
        own_breakage: 0,
    };
    let params = model.parameters(data);
    match apply_fixed(params.clone(), &options.fixed, form) {
        Ok(layout) => layout.default_values(),
        Err(_) => params.iter().map(|p| p.start).collect(),
    }
}

/// Number of free rates of a free form (0 for D5).
fn form_knots(form: SelectionForm) -> usize {
    match form {
        SelectionForm::Free { classes } => classes,
        _ => 0,
    }
}

/// Whether `name` is one of the `knots` free-form rates `S1`..`Sn`.
fn is_free_rate(name: &str, knots: usize) -> bool {
    name.strip_prefix('S')
        .and_then(|k| k.parse::<usize>().ok())
        .is_some_and(|k| (1..=knots).contains(&k))
}
