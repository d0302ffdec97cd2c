//! # Parametrised forward models of batch grinding tests
//!
//! A [`ForwardModel`] is the "problem" side of a fit, in argmin's sense: it describes its
//! parameters ([`Parameter`]: names, units, bounds, transforms, starts, which are fixed)
//! and, given natural parameter values, predicts the class fractions of every ground
//! product of every test of a [`FitData`]. It knows nothing about objectives, weights or
//! solvers: [`crate::fit::objective`] turns predictions and data into residuals and
//! [`crate::fit::lsq`] minimises them, so a new model (blend interaction, fines
//! cushioning, a two-population strength distribution, chipping) plugs into the same
//! fitter, objective and uncertainty code by implementing this trait. Models whose rates
//! depend on time or state predict with [`crate::pbm::integrate()`]; linear ones with the
//! exact solver ([`crate::pbm::BatchGrinding`], Reid D3 with a matrix-exponential
//! fallback, to [`crate::pbm::Accuracy::Fitting`]).
//!
//! [`AustinModel`] is the standard model: D1 with Austin's selection function D5 (or its
//! pure power law, or a free-form rate per class held smooth by a roughness penalty, D23)
//! and breakage function D6 (normalisable, or with delta).

use crate::error::{ModelError, SolveError};
use crate::fit::data::FitData;
use crate::fit::params::{Parameter, Transform};
use crate::fit::uncertainty::{Flag, FlagKind};
use crate::pbm::batch::{Accuracy, BatchGrinding, BatchWorkspace};
use crate::pbm::breakage::{AustinBreakage, BreakageFunction, BreakageMatrix};
use crate::pbm::model::OreModel;
use crate::pbm::selection::{AustinSelection, SelectionFunction, SizeConvention};
use crate::sizes::SizeClasses;

/// Predicted class fractions for every ground product of every test of a [`FitData`],
/// laid out like the data (test by test, time by time, classes pan last).
#[derive(Debug, Clone, PartialEq)]
pub struct Predictions {
    per_test: Vec<Vec<f64>>,
    n_classes: Vec<usize>,
}

impl Predictions {
    /// Zeroed predictions shaped like `data`.
    pub fn for_data(data: &FitData) -> Self {
        let n_classes: Vec<usize> = (0..data.tests.len())
            .map(|k| data.classes(k).n_classes())
            .collect();
        let per_test = data
            .tests
            .iter()
            .zip(&n_classes)
            .map(|(t, &n)| vec![0.0; n * t.n_times()])
            .collect();
        Self {
            per_test,
            n_classes,
        }
    }

    /// Predicted class fractions of test `test` at its `time`-th ground product.
    pub fn fractions(&self, test: usize, time: usize) -> &[f64] {
        let n = self.n_classes[test];
        &self.per_test[test][time * n..(time + 1) * n]
    }

    /// Mutable slot for test `test` at its `time`-th ground product.
    pub fn fractions_mut(&mut self, test: usize, time: usize) -> &mut [f64] {
        let n = self.n_classes[test];
        &mut self.per_test[test][time * n..(time + 1) * n]
    }

    /// All predictions of test `test`, time after time (`n_times x n_classes`, row-major):
    /// the layout of [`crate::pbm::BatchGrinding::solve_into`].
    pub fn test_mut(&mut self, test: usize) -> &mut [f64] {
        &mut self.per_test[test]
    }

    /// Whether every prediction is a finite number.
    pub fn all_finite(&self) -> bool {
        self.per_test.iter().flatten().all(|v| v.is_finite())
    }
}

/// A parametrised model of batch grinding tests (see the module docs).
///
/// `values` passed to the methods are natural values of all parameters (fixed ones
/// included) in the order of [`ForwardModel::parameters`].
pub trait ForwardModel: Sync {
    /// Scratch space reused across evaluations (one per thread).
    type Workspace: Send;

    /// A one-line description for reports (e.g. "D1 + D5 (full) + D6 (normalisable)").
    fn describe(&self) -> String;

    /// The parameters, in the order of the value vectors.
    fn parameters(&self, data: &FitData) -> Vec<Parameter>;

    /// A fresh workspace for `data`.
    fn workspace(&self, data: &FitData) -> Self::Workspace;

    /// Predicts every ground product of `data` into `out`. An invalid parameter
    /// combination (e.g. some `Phi_j` outside [0, 1]) is an error, never NaN.
    fn predict(
        &self,
        values: &[f64],
        data: &FitData,
        workspace: &mut Self::Workspace,
        out: &mut Predictions,
    ) -> Result<(), SolveError>;

    /// Number of penalty residuals the model adds to the data's (a roughness penalty or
    /// prior, e.g. D23's smoothness of a free-form selection function). Default: none.
    fn n_penalties(&self, _data: &FitData) -> usize {
        0
    }

    /// Writes the [`ForwardModel::n_penalties`] penalty residuals at `values` into `out`
    /// (in the objective's units: they are added to its sum of squares).
    fn penalties(&self, _values: &[f64], _data: &FitData, _out: &mut [f64]) {}

    /// Model-specific identifiability warnings at `values` (e.g. the D5 maximum outside
    /// the sizes the data cover). Generic ones (correlations, singular Jacobian) are
    /// added by [`crate::fit::uncertainty`].
    fn identifiability(&self, _values: &[f64], _data: &FitData) -> Vec<Flag> {
        Vec::new()
    }

    /// Parameters this model takes as given from an earlier fit to other, independent
    /// data (two-step estimation: a blend's interaction law is fitted with each ore's S
    /// and B held at their pure-ore fits). [`crate::fit::uncertainty::analyse`] adds what
    /// their uncertainty does to this fit's estimates. Default: none.
    fn given_parameters(&self) -> Option<GivenParameters<Self>>
    where
        Self: Sized,
    {
        None
    }
}

/// Parameters a [`ForwardModel`] takes as given (see
/// [`ForwardModel::given_parameters`]): the model with each moved up and down by a small
/// step, and their covariance from the fit that estimated them.
#[derive(Debug, Clone)]
pub struct GivenParameters<M> {
    /// Names, for reports (e.g. `S.alpha`).
    pub names: Vec<String>,
    /// Per parameter: the model with it at `value + step`, at `value - step`, and the
    /// step (natural units).
    pub perturbed: Vec<(M, M, f64)>,
    /// Covariance of the parameters (natural units), `names.len()` square.
    pub covariance: Vec<Vec<f64>>,
}

/// Which form of the selection function is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SelectionForm {
    /// `S = a x^alpha`: normal breakage only.
    PowerLaw,
    /// The full D5 with its coarse-size maximum (`mu`, `Lambda`).
    #[default]
    Full,
    /// A free-form rate `S_k` [1/min] for every class of the reference sieve series but
    /// the pan (`classes` of them), held smooth in `ln S` against `ln x` by D23's
    /// roughness penalty ([`AustinModel::smoothness`]): "the rates do not follow D5".
    Free {
        /// Number of free rates (reference classes without the pan).
        classes: usize,
    },
}

impl SelectionForm {
    /// The free form on the reference series of `data`.
    pub fn free_for(data: &FitData) -> Self {
        SelectionForm::Free {
            classes: data.reference.n_classes() - 1,
        }
    }

    /// Short name: `power_law`, `full` or `free`.
    pub fn name(&self) -> &'static str {
        match self {
            SelectionForm::PowerLaw => "power_law",
            SelectionForm::Full => "full",
            SelectionForm::Free { .. } => "free",
        }
    }
}

impl serde::Serialize for SelectionForm {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

/// D1 with Austin's D5 selection (or a free-form one, D23) and D6 breakage functions.
///
/// Parameters, in order: `a` [1/min], `alpha` [-], then for [`SelectionForm::Full`] `mu`
/// \[mm\] and `lambda` [-] (for [`SelectionForm::Free`] instead of all four: `S1`..`Sn`
/// [1/min], the rates of the reference classes coarsest first, bounded to 1e-9..1e3), then
/// `phi` [-], `gamma` [-], `beta` [-], `delta` [-] (`delta` fixed at 0 unless
/// `fit_delta`). Bounds, enforced by the transforms: `a > 0` (log);
/// `0.001 < alpha < 30`, `0.01 < lambda < 60`, `0.01 < gamma < 20`, `0.05 < beta < 40`
/// (log-logistic: positive, and wide enough that only a degenerate fit reaches them,
/// which is then flagged); `0 < phi < 1` (logistic); `mu` within a decade beyond the sieve
/// range (log-logistic); `|delta| < 1`. D6's branches are labelled by `gamma < beta` (the
/// fine branch has the smaller exponent); a point with `gamma >= beta` is refused, which
/// keeps the fit from swapping the branches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AustinModel {
    /// D5 form.
    pub selection: SelectionForm,
    /// Which size represents a class in D5.
    pub convention: SizeConvention,
    /// Fit the non-normalisability `delta` of D6 (otherwise fixed at 0).
    pub fit_delta: bool,
    /// Weight `w` of D23's roughness penalty on a free-form selection function [-]: the
    /// penalty residuals' sum of squares is `w` times the integral of `(d2 ln S / d ln
    /// x^2)^2` over `ln x`, added to the objective's. Unused by the D5 forms.
    pub smoothness: f64,
    /// Parent classes of the reference series with a D6 of their own (bit `k`: class
    /// `k`, coarsest first), the thesis's per-class breakage table: their `phi_k`,
    /// `gamma_k`, `beta_k` replace the shared `phi`, `gamma`, `beta` (and `delta`) for
    /// that parent. 0: one D6 for every parent.
    pub own_breakage: u64,
}

impl Default for AustinModel {
    fn default() -> Self {
        Self {
            selection: SelectionForm::Full,
            convention: SizeConvention::UpperSize,
            fit_delta: false,
            smoothness: 0.0,
            own_breakage: 0,
        }
    }
}

/// Two size ratios of a class set share their cached D6 powers when their logarithms
/// differ by at most this (round-off of `ln(x_i / x_j)` for sieves of one geometric series
/// is some 1e-16; distinct ratios of real sieve stacks differ by more than 1e-3).
const SAME_LN_RATIO: f64 = 1e-13;

/// Per class set: the indices of its tests and solver workspaces.
#[derive(Debug, Clone)]
pub struct AustinWorkspace {
    sets: Vec<ClassSetWorkspace>,
}

#[derive(Debug, Clone)]
struct ClassSetWorkspace {
    tests: Vec<usize>,
    /// The data's reference series (for own-D6 parents).
    reference: SizeClasses,
    batch: BatchWorkspace,
    geometry: Geometry,
    rates: Vec<f64>,
    cumulative: Vec<f64>,
    pow_gamma: Vec<f64>,
    pow_beta: Vec<f64>,
}

/// Logarithms of the sizes D5 and D6 need on one class set, computed once per fit so an
/// evaluation costs exponentials instead of powers.
#[derive(Debug, Clone)]
struct Geometry {
    n: usize,
    /// `ln x_k` of the representative size of every class but the pan (D5).
    ln_size: Vec<f64>,
    /// Distinct values of `ln(s_{i-1} / s_j)` over all pairs `i > j` (D6).
    ln_ratio: Vec<f64>,
    /// For pair `(i, j)`, row-major, the index into `ln_ratio` (`usize::MAX` if `i <= j`).
    ratio_index: Vec<usize>,
    /// `ln(s_j / s_ref)` of every parent class (for `Phi_j`).
    ln_parent: Vec<f64>,
    /// Per class but the pan: where its size falls among the free-form knots (the
    /// reference classes, D23), as `(k, w)` with `ln S = (1 - w) ln S_k + w ln S_{k+1}`
    /// (`w` outside [0, 1] extrapolates the end segment; exact knots have `w = 0`).
    knot: Vec<(usize, f64)>,
}

impl Geometry {
    fn new(classes: &SizeClasses, reference: &SizeClasses, convention: SizeConvention) -> Self {
        let n = classes.n_classes();
        let s = classes.sieves_mm();
        let ln_size: Vec<f64> = (0..n - 1)
            .map(|k| convention.size_mm(classes, k).ln())
            .collect();
        let mut ln_ratio: Vec<f64> = Vec::new();
        let mut ratio_index = vec![usize::MAX; n * n];
        for j in 0..n - 1 {
            for i in j + 1..n {
                let v = (classes.upper_size_mm(i) / s[j]).ln();
                let k = match ln_ratio
                    .iter()
                    .position(|&u| (u - v).abs() <= SAME_LN_RATIO)
                {
                    Some(k) => k,
                    None => {
                        ln_ratio.push(if i == j + 1 { 0.0 } else { v });
                        ln_ratio.len() - 1
                    }
                };
                ratio_index[i * n + j] = k;
            }
        }
        let ln_parent = (0..n - 1)
            .map(|j| (s[j] / reference.sieves_mm()[0]).ln())
            .collect();
        let knot = knot_map(classes, reference, convention);
        Self {
            n,
            ln_size,
            ln_ratio,
            ratio_index,
            ln_parent,
            knot,
        }
    }
}

/// Per class of `classes` but the pan: where its representative size falls among the
/// free-form knots of `reference` ([`knot_position`]).
fn knot_map(
    classes: &SizeClasses,
    reference: &SizeClasses,
    convention: SizeConvention,
) -> Vec<(usize, f64)> {
    let knots = knot_ln_sizes(reference, convention);
    (0..classes.n_classes() - 1)
        .map(|k| knot_position(&knots, convention.size_mm(classes, k).ln()))
        .collect()
}

/// `ln x` [ln mm] of the free-form knots: the representative sizes of the reference
/// classes but the pan, coarsest first (decreasing).
fn knot_ln_sizes(reference: &SizeClasses, convention: SizeConvention) -> Vec<f64> {
    (0..reference.n_classes() - 1)
        .map(|k| convention.size_mm(reference, k).ln())
        .collect()
}

/// Where `ln x = u` falls among decreasing knots `knots`: `(k, w)` with `u = (1 - w)
/// knots[k] + w knots[k + 1]`, the end segments extended beyond the knots; a single knot
/// gives `(0, 0)`.
fn knot_position(knots: &[f64], u: f64) -> (usize, f64) {
    let m = knots.len();
    if m < 2 {
        return (0, 0.0);
    }
    if let Some(k) = knots.iter().position(|&v| (v - u).abs() <= SAME_LN_RATIO) {
        return if k + 1 < m { (k, 0.0) } else { (m - 2, 1.0) };
    }
    let k = knots
        .windows(2)
        .position(|w| u <= w[0] && u >= w[1])
        .unwrap_or(if u > knots[0] { 0 } else { m - 2 });
    (k, (knots[k] - u) / (knots[k] - knots[k + 1]))
}

/// D23's roughness penalty residuals of free-form log rates `ln_rates` at knots `knots`
/// (decreasing `ln x`) with weight `weight`: per interior knot, `sqrt(w (h_- + h_+) / 2)`
/// times the second divided difference of `ln S` in `ln x`, so their sum of squares is
/// `w` times the trapezoidal integral of `(d2 ln S / d ln x^2)^2`.
pub fn roughness_residuals(knots: &[f64], ln_rates: &[f64], weight: f64, out: &mut [f64]) {
    for (k, r) in (1..knots.len().saturating_sub(1)).zip(out.iter_mut()) {
        let h0 = knots[k - 1] - knots[k];
        let h1 = knots[k] - knots[k + 1];
        let d2 = 2.0 / (h0 + h1)
            * ((ln_rates[k + 1] - ln_rates[k]) / h1 - (ln_rates[k] - ln_rates[k - 1]) / h0);
        *r = (weight * (h0 + h1) / 2.0).sqrt() * d2;
    }
}

impl AustinModel {
    /// Number of selection parameters (2 or 4 for D5, one per class for the free form).
    pub fn n_selection(&self) -> usize {
        match self.selection {
            SelectionForm::PowerLaw => 2,
            SelectionForm::Full => 4,
            SelectionForm::Free { classes } => classes,
        }
    }

    /// The D5 function of natural values `values`; `None` for the free form.
    pub fn selection_params(&self, values: &[f64]) -> Option<AustinSelection> {
        match self.selection {
            SelectionForm::PowerLaw => Some(AustinSelection::power_law(values[0], values[1])),
            SelectionForm::Full => Some(AustinSelection::with_maximum(
                values[0], values[1], values[2], values[3],
            )),
            SelectionForm::Free { .. } => None,
        }
    }

    /// The D6 function of natural values `values`.
    pub fn breakage_params(&self, values: &[f64]) -> AustinBreakage {
        let s = self.n_selection();
        AustinBreakage {
            phi: values[s],
            gamma: values[s + 1],
            beta: values[s + 2],
            delta: values[s + 3],
        }
    }

    /// The selection function of natural values `values` on `classes` (of the data
    /// whose reference series is `reference`): D5, or the free-form rates tabulated on
    /// `classes` (D23, interpolated in `ln S` against `ln x` off the reference series).
    pub fn selection_function(
        &self,
        values: &[f64],
        classes: &SizeClasses,
        reference: &SizeClasses,
    ) -> SelectionFunction {
        match self.selection_params(values) {
            Some(params) => SelectionFunction::Austin {
                params,
                convention: self.convention,
            },
            None => {
                // Only the knot positions: `batch` comes here on every evaluation of an
                // effect model, where the D6 size ratios of a full `Geometry` go unused.
                let knot = knot_map(classes, reference, self.convention);
                let mut rates = vec![0.0; classes.n_classes()];
                self.free_rates(values, &knot, &mut rates);
                SelectionFunction::Tabulated {
                    rates_per_min: rates,
                }
            }
        }
    }

    /// The ore model of natural values `values` on `classes` (for `params.toml`);
    /// `classes` is also the reference of a free-form selection.
    pub fn ore_model(&self, values: &[f64], classes: &SizeClasses) -> OreModel {
        let breakage = match self.batch(values, classes, classes) {
            Ok(b) if self.own_breakage != 0 => BreakageFunction::Tabulated {
                columns: (0..classes.n_classes() - 1)
                    .map(|j| b.breakage().cumulative_column(j))
                    .collect(),
            },
            _ => BreakageFunction::Austin(self.breakage_params(values)),
        };
        OreModel {
            classes: classes.clone(),
            selection: self.selection_function(values, classes, classes),
            breakage,
        }
    }

    /// Selection rates [1/min] on `classes` (pan last, 0), for data whose reference
    /// series is `reference` (which only the free form needs).
    pub fn rates_on(
        &self,
        values: &[f64],
        classes: &SizeClasses,
        reference: &SizeClasses,
    ) -> Result<Vec<f64>, ModelError> {
        self.selection_function(values, classes, reference)
            .rates(classes)
    }

    /// Selection rates [1/min] on `classes` (pan last, 0), `classes` being the reference
    /// series of a free-form selection.
    pub fn rates(&self, values: &[f64], classes: &SizeClasses) -> Result<Vec<f64>, ModelError> {
        self.rates_on(values, classes, classes)
    }

    /// The batch model on `classes`, with `Phi_j` referred to the coarsest sieve of
    /// `reference` (so tests sieved on different series share one meaning of `phi`).
    pub fn batch(
        &self,
        values: &[f64],
        classes: &SizeClasses,
        reference: &SizeClasses,
    ) -> Result<BatchGrinding, ModelError> {
        let rates = self.rates_on(values, classes, reference)?;
        let mut b = self.breakage_params(values);
        check_branch_order(&b)?;
        if b.delta != 0.0 {
            // Phi (s_j / s_ref)^-delta = [Phi (s_1 / s_ref)^-delta] (s_j / s_1)^-delta.
            b.phi *= (classes.sieves_mm()[0] / reference.sieves_mm()[0]).powf(-b.delta);
        }
        if self.own_breakage == 0 {
            return BatchGrinding::new(rates, b.matrix(classes)?);
        }
        let shared = b.matrix(classes)?;
        let n = classes.n_classes();
        let mut cumulative = vec![0.0; n * n];
        for j in 0..n - 1 {
            for i in j + 1..n {
                cumulative[i * n + j] = shared.cumulative(i, j);
            }
        }
        self.own_columns(values, classes, reference, &mut cumulative)?;
        BatchGrinding::new(rates, BreakageMatrix::from_cumulative(n, cumulative)?)
    }

    /// The reference classes with a D6 of their own, coarsest first.
    pub fn own_breakage_classes(&self) -> Vec<usize> {
        (0..64)
            .filter(|k| self.own_breakage >> k & 1 == 1)
            .collect()
    }

    /// The own D6 `(phi, gamma, beta)` of reference class `k` in `values`, if it has one.
    pub fn own_breakage_of(&self, values: &[f64], k: usize) -> Option<AustinBreakage> {
        let at = self.own_breakage_classes().iter().position(|&c| c == k)?;
        let o = self.n_selection() + 4 + 3 * at;
        Some(AustinBreakage::normalisable(
            values[o],
            values[o + 1],
            values[o + 2],
        ))
    }

    /// Overwrites the cumulative breakage (row-major `i * n + j`) of the parents of
    /// `classes` that are reference classes with their own D6 (matched by their upper
    /// size).
    fn own_columns(
        &self,
        values: &[f64],
        classes: &SizeClasses,
        reference: &SizeClasses,
        cumulative: &mut [f64],
    ) -> Result<(), ModelError> {
        let n = classes.n_classes();
        let s = classes.sieves_mm();
        for j in 0..n - 1 {
            let top = classes.upper_size_mm(j);
            let Some(k) = (0..reference.n_classes() - 1)
                .find(|&k| (reference.upper_size_mm(k) / top - 1.0).abs() < 1e-9)
            else {
                continue;
            };
            let Some(own) = self.own_breakage_of(values, k) else {
                continue;
            };
            own.validate()?;
            check_branch_order(&own)?;
            for i in j + 1..n {
                let ratio = if i == j + 1 {
                    1.0
                } else {
                    classes.upper_size_mm(i) / s[j]
                };
                cumulative[i * n + j] = own.cumulative_at(ratio, own.phi);
            }
        }
        Ok(())
    }

    /// The free-form rates (D23) of `values` into `rates` for the classes placed among the
    /// knots by `knot` (one per class but the pan; the pan last, 0).
    fn free_rates(&self, values: &[f64], knot: &[(usize, f64)], rates: &mut [f64]) {
        let n_knots = self.n_selection();
        for (r, &(k, w)) in rates.iter_mut().zip(knot) {
            let lo = values[k].ln();
            let hi = if k + 1 < n_knots {
                values[k + 1].ln()
            } else {
                lo
            };
            *r = ((1.0 - w) * lo + w * hi).exp();
        }
        rates[knot.len()] = 0.0;
    }

    /// Fills `set.rates` with the selection rates of `values`.
    fn fill_rates(
        &self,
        sel: Option<&AustinSelection>,
        values: &[f64],
        set: &mut ClassSetWorkspace,
    ) -> Result<(), ModelError> {
        let g = &set.geometry;
        let n = g.n;
        match sel {
            None => {
                if let Some(k) = values[..self.n_selection()]
                    .iter()
                    .position(|s| !(s.is_finite() && *s > 0.0))
                {
                    return Err(ModelError::Selection(format!(
                        "free-form rate S{} = {} must be positive",
                        k + 1,
                        values[k]
                    )));
                }
                self.free_rates(values, &g.knot, &mut set.rates);
            }
            Some(sel) => {
                let ln_a = sel.a_per_min.ln();
                for (r, &lx) in set.rates.iter_mut().zip(&g.ln_size) {
                    let normal = (ln_a + sel.alpha * lx).exp();
                    *r = match sel.coarse {
                        None => normal,
                        Some(c) => normal / (1.0 + (c.lambda * (lx - c.mu_mm.ln())).exp()),
                    };
                }
                set.rates[n - 1] = 0.0;
            }
        }
        Ok(())
    }

    /// The batch model (D1 with D5/D6) of class set `set` of the data `workspace` was
    /// made for: [`Self::batch`] on those classes against the data's reference series,
    /// after the parameter checks of [`ForwardModel::predict`], but through the
    /// workspace's cached logarithms (exponentials instead of powers, one per distinct
    /// size ratio). The diagnosis's effect models start every evaluation from it.
    pub fn batch_of_set(
        &self,
        values: &[f64],
        classes: &SizeClasses,
        set: usize,
        workspace: &mut AustinWorkspace,
    ) -> Result<BatchGrinding, ModelError> {
        let sel = self.selection_params(values);
        if let Some(sel) = &sel {
            sel.validate()?;
        }
        let brk = self.breakage_params(values);
        brk.validate()?;
        check_branch_order(&brk)?;
        self.fast_batch(
            sel.as_ref(),
            values,
            &brk,
            classes,
            &mut workspace.sets[set],
        )
    }

    /// [`Self::batch`] through the cached logarithms of `set` (same result, exponentials
    /// instead of powers, one per distinct size ratio).
    fn fast_batch(
        &self,
        sel: Option<&AustinSelection>,
        values: &[f64],
        brk: &AustinBreakage,
        classes: &SizeClasses,
        set: &mut ClassSetWorkspace,
    ) -> Result<BatchGrinding, ModelError> {
        self.fill_rates(sel, values, set)?;
        let g = &set.geometry;
        let n = g.n;
        for ((pg, pb), &u) in set
            .pow_gamma
            .iter_mut()
            .zip(set.pow_beta.iter_mut())
            .zip(&g.ln_ratio)
        {
            *pg = (brk.gamma * u).exp();
            *pb = (brk.beta * u).exp();
        }
        for j in 0..n - 1 {
            // D6 with docs/theory.md §6.3 (a)'s saturation: Phi_j = min(1, ...).
            let phi_j = if brk.delta == 0.0 {
                brk.phi
            } else {
                (brk.phi * (-brk.delta * g.ln_parent[j]).exp()).min(1.0)
            };
            if !(0.0..=1.0).contains(&phi_j) {
                return Err(ModelError::Breakage(format!(
                    "Phi_j = {phi_j:.4} for parent class {} ({}) is outside [0, 1] (phi = {}, \
                     delta = {})",
                    j + 1,
                    classes.label(j),
                    brk.phi,
                    brk.delta
                )));
            }
            for i in j + 1..n {
                let k = g.ratio_index[i * n + j];
                set.cumulative[i * n + j] =
                    phi_j * set.pow_gamma[k] + (1.0 - phi_j) * set.pow_beta[k];
            }
        }
        if self.own_breakage != 0 {
            self.own_columns(values, classes, &set.reference, &mut set.cumulative)?;
        }
        let matrix = BreakageMatrix::from_cumulative(n, set.cumulative.clone())?;
        BatchGrinding::new(set.rates.clone(), matrix)
    }

    /// The size \[mm\] representing class `k` in D5 under this model's convention.
    pub fn class_size_mm(&self, classes: &SizeClasses, k: usize) -> f64 {
        self.convention.size_mm(classes, k)
    }
}

/// D6's `phi`, `gamma` and `beta` with their bounds and starts, named with `suffix`
/// (`""` for the shared D6, `"_3"` for the own D6 of reference class 3) and described
/// with `whose` appended.
fn d6_parameters(suffix: &str, whose: &str) -> [Parameter; 3] {
    [
        Parameter::new(
            &format!("phi{suffix}"),
            "-",
            &format!("fraction of the progeny in the fine (gamma) branch of D6{whose}"),
            Transform::Logistic { lo: 0.0, hi: 1.0 },
            0.6,
            (0.3, 0.9),
        ),
        Parameter::new(
            &format!("gamma{suffix}"),
            "-",
            &format!("exponent of the fine branch of D6{whose}"),
            Transform::LogLogistic { lo: 1e-2, hi: 20.0 },
            0.9,
            (0.5, 1.5),
        ),
        Parameter::new(
            &format!("beta{suffix}"),
            "-",
            &format!("exponent of the coarse branch of D6{whose}"),
            Transform::LogLogistic { lo: 5e-2, hi: 40.0 },
            4.0,
            (2.5, 7.0),
        ),
    ]
}

/// Refuses D6 parameters whose branches are swapped (`gamma >= beta`): D6 labels the fine
/// branch gamma, and `(phi, gamma, beta)` and `(1 - phi, beta, gamma)` would otherwise
/// describe the same curve (exactly so when `delta = 0`).
pub fn check_branch_order(b: &AustinBreakage) -> Result<(), ModelError> {
    if b.gamma < b.beta {
        Ok(())
    } else {
        Err(ModelError::Breakage(format!(
            "gamma = {} must be below beta = {} (gamma is the fine branch of D6)",
            b.gamma, b.beta
        )))
    }
}

impl ForwardModel for AustinModel {
    type Workspace = AustinWorkspace;

    fn describe(&self) -> String {
        format!(
            "D1 solved exactly (Reid D3), selection {} at the {}, breakage D6 {}",
            match self.selection {
                SelectionForm::PowerLaw => "D5 pure power law".to_string(),
                SelectionForm::Full => "D5 with its coarse-size maximum".to_string(),
                SelectionForm::Free { classes } => format!(
                    "free-form ({classes} rates, roughness weight {:.1e}, D23)",
                    self.smoothness
                ),
            },
            self.convention.describe(),
            match (self.own_breakage_classes().len(), self.fit_delta) {
                (0, true) => "non-normalisable (delta fitted)".to_string(),
                (0, false) => "normalisable (delta = 0)".to_string(),
                (k, _) => format!(
                    "with its own (phi, gamma, beta) for {k} parent class(es), shared by the \
                     others"
                ),
            }
        )
    }

    fn parameters(&self, data: &FitData) -> Vec<Parameter> {
        let sieves = data.reference.sieves_mm();
        let top = data.reference.top_mm();
        let finest = sieves[sieves.len() - 1];
        let mut p = if let SelectionForm::Free { classes } = self.selection {
            (0..classes)
                .map(|k| {
                    Parameter::new(
                        &format!("S{}", k + 1),
                        "1/min",
                        &format!(
                            "selection rate of class {} mm (free-form, D23)",
                            data.reference.label(k)
                        ),
                        Transform::LogLogistic { lo: 1e-9, hi: 1e3 },
                        1.0,
                        (0.05, 2.0),
                    )
                })
                .collect()
        } else {
            vec![
                Parameter::new(
                    "a",
                    "1/min",
                    "selection rate at 1 mm in the normal region (D5)",
                    Transform::Log,
                    1.0,
                    (0.2, 4.0),
                ),
                Parameter::new(
                    "alpha",
                    "-",
                    "size exponent of the selection function in the normal region (D5)",
                    Transform::LogLogistic { lo: 1e-3, hi: 30.0 },
                    1.0,
                    (0.5, 1.6),
                ),
            ]
        };
        if self.selection == SelectionForm::Full {
            p.push(Parameter::new(
                "mu",
                "mm",
                "size where the coarse-size correction of D5 halves the rate",
                Transform::LogLogistic {
                    lo: finest / 10.0,
                    hi: 10.0 * top,
                },
                top / 2.0,
                (top / 4.0, top),
            ));
            p.push(Parameter::new(
                "lambda",
                "-",
                "how fast rates fall above the D5 maximum (D5 Lambda)",
                Transform::LogLogistic { lo: 1e-2, hi: 60.0 },
                3.0,
                (1.5, 5.0),
            ));
        }
        p.extend(d6_parameters("", ""));
        let delta = Parameter::new(
            "delta",
            "-",
            "non-normalisability of D6: Phi_j = Phi (s_j/s_1)^-delta",
            Transform::Logistic { lo: -1.0, hi: 1.0 },
            0.0,
            (-0.15, 0.15),
        );
        p.push(if self.fit_delta {
            delta
        } else {
            delta.fixed_at(0.0)
        });
        for k in self.own_breakage_classes() {
            let parents = format!(", parents {} mm", data.reference.label(k));
            p.extend(d6_parameters(&format!("_{}", k + 1), &parents));
        }
        p
    }

    fn workspace(&self, data: &FitData) -> AustinWorkspace {
        AustinWorkspace {
            sets: data
                .class_sets
                .iter()
                .enumerate()
                .map(|(c, classes)| {
                    let tests = (0..data.tests.len())
                        .filter(|&k| data.tests[k].class_set == c)
                        .collect();
                    let n = classes.n_classes();
                    let geometry = Geometry::new(classes, &data.reference, self.convention);
                    let unique = geometry.ln_ratio.len();
                    ClassSetWorkspace {
                        tests,
                        reference: data.reference.clone(),
                        batch: BatchWorkspace::new(n),
                        geometry,
                        rates: vec![0.0; n],
                        cumulative: vec![0.0; n * n],
                        pow_gamma: vec![0.0; unique],
                        pow_beta: vec![0.0; unique],
                    }
                })
                .collect(),
        }
    }

    fn predict(
        &self,
        values: &[f64],
        data: &FitData,
        workspace: &mut AustinWorkspace,
        out: &mut Predictions,
    ) -> Result<(), SolveError> {
        for (c, classes) in data.class_sets.iter().enumerate() {
            let batch = self.batch_of_set(values, classes, c, workspace)?;
            let set = &mut workspace.sets[c];
            // The fit's accuracy; the decays exp(-S_j t) are shared by every test of the
            // set ground for the same times (kept in the set's workspace).
            for &k in set.tests.iter() {
                let t = &data.tests[k];
                batch.solve_into_with_accuracy(
                    Accuracy::Fitting,
                    &t.feed,
                    &t.times_min,
                    &mut set.batch,
                    out.test_mut(k),
                )?;
            }
        }
        Ok(())
    }

    fn n_penalties(&self, _data: &FitData) -> usize {
        match self.selection {
            SelectionForm::Free { classes } if self.smoothness > 0.0 => classes.saturating_sub(2),
            _ => 0,
        }
    }

    fn penalties(&self, values: &[f64], data: &FitData, out: &mut [f64]) {
        if self.n_penalties(data) == 0 {
            return;
        }
        let knots = knot_ln_sizes(&data.reference, self.convention);
        let ln_rates: Vec<f64> = values[..self.n_selection()]
            .iter()
            .map(|s| s.ln())
            .collect();
        roughness_residuals(&knots, &ln_rates, self.smoothness, out);
    }

    fn identifiability(&self, values: &[f64], data: &FitData) -> Vec<Flag> {
        let mut flags = Vec::new();
        if self.selection == SelectionForm::Full {
            let s = self
                .selection_params(values)
                .expect("the full D5 has its parameters");
            // The coarsest class that ever holds material: rates above it are never seen.
            let coarsest = (0..data.tests.len())
                .map(|k| self.class_size_mm(data.classes(k), data.tests[k].first_class))
                .fold(0.0, f64::max);
            match s.peak_size_mm() {
                Some(xm) if xm <= coarsest => {}
                peak => flags.push(Flag {
                    parameters: vec!["mu".into(), "lambda".into()],
                    kind: FlagKind::NoRateMaximum,
                    message: match peak {
                        Some(xm) => format!(
                            "the fitted D5 maximum ({xm:.3} mm) lies above the coarsest class \
                             holding material ({coarsest:.3} mm): no class shows the rate \
                             maximum, so mu and lambda only describe how S bends below it and \
                             are extrapolated beyond the data (see their standard errors and \
                             correlation; --selection power-law or --fix avoids them)"
                        ),
                        None => format!(
                            "lambda ({:.3}) <= alpha ({:.3}): the fitted D5 curve has no \
                             maximum, so mu and lambda are not identified (fit the pure power \
                             law with --selection power-law, or fix them)",
                            values[3], values[1]
                        ),
                    },
                }),
            }
        }
        flags
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::data::{FitData, FitTest, ScreenWeights};
    use crate::sizes::mono_size_feed;

    /// Two tests on different sieve stacks: the cached-logarithm path must equal the
    /// plain D5/D6 + `BatchGrinding::solve` path, with `Phi_j` referred to the common top
    /// sieve.
    fn data() -> FitData {
        let a = SizeClasses::new(crate::sizes::sqrt2_series(3.35, 0.106)).unwrap();
        let b = SizeClasses::new(crate::sizes::sqrt2_series(2.36, 0.075)).unwrap();
        let test = |id: &str, set: usize, c: &SizeClasses, j: usize| FitTest {
            id: id.into(),
            class_set: set,
            feed: mono_size_feed(c, j, 0.96),
            feed_class: Some(j),
            times_min: vec![0.5, 2.0, 8.0],
            observed: vec![vec![0.0; c.n_classes()]; 3],
            weights: ScreenWeights::default().resolve(c),
            first_class: j,
            closure: vec![1.0; 3],
            composition: Default::default(),
        };
        let tests = vec![
            test("A", 0, &a, 0),
            test("B", 1, &b, 1),
            test("C", 0, &a, 2),
        ];
        FitData::new("two stacks", vec![a, b], tests).unwrap()
    }

    #[test]
    fn fast_predictions_equal_the_reference_solver() {
        let data = data();
        assert_eq!(data.reference.sieves_mm()[0], 3.35);
        assert_eq!(data.reference.n_sieves(), 12);
        for (model, values) in [
            (
                AustinModel::default(),
                vec![0.9, 1.2, 2.0, 2.8, 0.7, 0.8, 4.0, 0.0],
            ),
            (
                AustinModel {
                    fit_delta: true,
                    convention: SizeConvention::GeometricMean,
                    ..AustinModel::default()
                },
                vec![1.3, 0.8, 4.0, 3.5, 0.5, 1.1, 5.5, 0.08],
            ),
            (
                AustinModel {
                    selection: SelectionForm::PowerLaw,
                    ..AustinModel::default()
                },
                vec![0.6, 1.0, 0.6, 0.9, 3.0, 0.0],
            ),
            // Own D6 for reference classes 0 and 2 (test A's feed and test C's): test B's
            // parents on the other series match none of them and share the common D6.
            (
                AustinModel {
                    own_breakage: 0b101,
                    ..AustinModel::default()
                },
                vec![
                    0.9, 1.2, 2.0, 2.8, 0.7, 0.8, 4.0, 0.0, 0.5, 0.6, 3.0, 0.85, 1.1, 6.0,
                ],
            ),
            // The free form on 12 reference classes; test B's classes (another series)
            // interpolate and extrapolate them.
            (
                AustinModel {
                    selection: SelectionForm::Free { classes: 12 },
                    smoothness: 1e-3,
                    ..AustinModel::default()
                },
                [
                    1.1, 1.9, 2.4, 0.8, 0.3, 0.2, 0.12, 0.08, 0.05, 0.03, 0.02, 0.012,
                ]
                .into_iter()
                .chain([0.7, 0.8, 4.0, 0.0])
                .collect(),
            ),
        ] {
            let mut ws = model.workspace(&data);
            let mut out = Predictions::for_data(&data);
            model.predict(&values, &data, &mut ws, &mut out).unwrap();
            for (k, t) in data.tests.iter().enumerate() {
                let c = data.classes(k);
                let reference = model
                    .batch(&values, c, &data.reference)
                    .unwrap()
                    .solve(&t.feed, &t.times_min)
                    .unwrap();
                for (l, w) in reference.iter().enumerate() {
                    let p = out.fractions(k, l);
                    assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                    for (x, y) in p.iter().zip(w) {
                        assert!((x - y).abs() < 1e-12, "{}: {x} vs {y}", model.describe());
                    }
                }
            }
        }
    }

    #[test]
    fn free_rates_interpolate_log_linearly_between_knots_and_extend_the_end_segments() {
        let data = data();
        let model = AustinModel {
            selection: SelectionForm::free_for(&data),
            ..AustinModel::default()
        };
        assert_eq!(model.n_selection(), 12);
        // ln S = 2 ln x - 1 at every knot: any interpolation or extrapolation in ln x
        // must give exactly x^2 / e on another series.
        let knots = knot_ln_sizes(&data.reference, model.convention);
        let mut values: Vec<f64> = knots.iter().map(|u| (2.0 * u - 1.0).exp()).collect();
        values.extend([0.7, 0.8, 4.0, 0.0]);
        let other = data.classes(1);
        let rates = model.rates_on(&values, other, &data.reference).unwrap();
        for (k, rate) in rates.iter().enumerate().take(other.n_classes() - 1) {
            let x = other.upper_size_mm(k);
            let expected = x * x / 1f64.exp();
            assert!(
                (rate / expected - 1.0).abs() < 1e-12,
                "class {k}: {rate} vs {expected}"
            );
        }
        assert_eq!(rates[other.n_classes() - 1], 0.0);
        // On the reference itself the rates are the knots'.
        let own = model.rates(&values, &data.reference).unwrap();
        for (a, b) in own.iter().zip(&values[..12]) {
            assert!((a / b - 1.0).abs() < 1e-14);
        }
        // A non-positive rate is an error, never NaN.
        let mut bad = values.clone();
        bad[3] = 0.0;
        let mut ws = model.workspace(&data);
        let mut out = Predictions::for_data(&data);
        let e = model.predict(&bad, &data, &mut ws, &mut out).unwrap_err();
        assert!(e.to_string().contains("S4"), "{e}");
    }

    #[test]
    fn the_roughness_penalty_is_the_integral_of_the_squared_curvature() {
        // Uneven knots (decreasing ln x), ln S = c u^2: d2/du2 = 2c everywhere, so each
        // residual squared is w (h- + h+)/2 (2c)^2 and their sum w (2c)^2 times the span
        // between the first and last interior midpoints.
        let knots = [1.2, 0.9, 0.5, 0.45, 0.0, -0.7];
        let c = 0.8;
        let ln_rates: Vec<f64> = knots.iter().map(|u| c * u * u).collect();
        let w = 0.3;
        let mut out = vec![0.0; 4];
        roughness_residuals(&knots, &ln_rates, w, &mut out);
        for (k, r) in out.iter().enumerate() {
            let half_span = (knots[k] - knots[k + 2]) / 2.0;
            assert!(
                (r * r - w * half_span * 4.0 * c * c).abs() < 1e-12,
                "{k}: {r}"
            );
        }
        // A power law (straight line in ln-ln) is not penalised at all.
        let line: Vec<f64> = knots.iter().map(|u| 1.3 * u - 0.2).collect();
        roughness_residuals(&knots, &line, w, &mut out);
        assert!(out.iter().all(|r| r.abs() < 1e-12), "{out:?}");
        // The model's penalties are these residuals of ln S_k.
        let data = data();
        let model = AustinModel {
            selection: SelectionForm::free_for(&data),
            smoothness: w,
            ..AustinModel::default()
        };
        assert_eq!(model.n_penalties(&data), 10);
        let unpenalised = AustinModel {
            smoothness: 0.0,
            ..model
        };
        assert_eq!(unpenalised.n_penalties(&data), 0);
    }

    #[test]
    fn own_breakage_at_the_shared_values_is_the_shared_model() {
        let data = data();
        let shared = AustinModel::default();
        let own = AustinModel {
            own_breakage: 0b101,
            ..shared
        };
        let values = vec![0.9, 1.2, 2.0, 2.8, 0.7, 0.8, 4.0, 0.0];
        let mut nested = values.clone();
        for _ in 0..2 {
            nested.extend_from_slice(&values[4..7]);
        }
        assert_eq!(own.parameters(&data).len(), 14);
        assert_eq!(own.parameters(&data)[8].name, "phi_1");
        assert_eq!(own.parameters(&data)[11].name, "phi_3");
        let predict = |m: &AustinModel, v: &[f64]| {
            let mut ws = m.workspace(&data);
            let mut out = Predictions::for_data(&data);
            m.predict(v, &data, &mut ws, &mut out).unwrap();
            out
        };
        let (a, b) = (predict(&shared, &values), predict(&own, &nested));
        for k in 0..data.tests.len() {
            for l in 0..3 {
                for (x, y) in a.fractions(k, l).iter().zip(b.fractions(k, l)) {
                    assert!((x - y).abs() < 1e-14);
                }
            }
        }
        // The ore model tabulates the per-parent breakage: the same system as the fit's.
        let mut moved = nested.clone();
        moved[9] = 1.1;
        let ore = own.ore_model(&moved, &data.reference);
        let tabulated = ore.breakage.matrix(&data.reference).unwrap();
        let direct = own.batch(&moved, &data.reference, &data.reference).unwrap();
        for j in 0..data.reference.n_classes() - 1 {
            assert_eq!(
                tabulated.cumulative_column(j),
                direct.breakage().cumulative_column(j)
            );
        }
        // Swapped branches of an own D6 are refused like the shared ones.
        let mut swapped = nested.clone();
        swapped[9] = 5.0;
        let mut ws = own.workspace(&data);
        let mut out = Predictions::for_data(&data);
        assert!(own.predict(&swapped, &data, &mut ws, &mut out).is_err());
    }

    #[test]
    fn invalid_parameters_are_errors_not_nan() {
        let data = data();
        let model = AustinModel {
            fit_delta: true,
            ..AustinModel::default()
        };
        let mut ws = model.workspace(&data);
        let mut out = Predictions::for_data(&data);
        // A delta that takes Phi_j above 1 for the finest parents saturates it there
        // (docs/theory.md §6.3 (a)): a valid model, not an error.
        model
            .predict(
                &[0.9, 1.2, 2.0, 2.8, 0.95, 0.8, 4.0, 0.5],
                &data,
                &mut ws,
                &mut out,
            )
            .unwrap();
        // Phi itself outside [0, 1].
        let e = model
            .predict(
                &[0.9, 1.2, 2.0, 2.8, 1.3, 0.8, 4.0, 0.5],
                &data,
                &mut ws,
                &mut out,
            )
            .unwrap_err();
        assert!(e.to_string().contains("phi"), "{e}");
        // Swapped branches.
        let e = model
            .predict(
                &[0.9, 1.2, 2.0, 2.8, 0.5, 4.0, 0.8, 0.0],
                &data,
                &mut ws,
                &mut out,
            )
            .unwrap_err();
        assert!(e.to_string().contains("gamma"), "{e}");
    }

    #[test]
    fn the_missing_maximum_is_flagged() {
        let data = data();
        let model = AustinModel::default();
        // Peak far above the coarsest class (3.35 * sqrt 2 upper size).
        let flags = model.identifiability(&[0.9, 1.2, 40.0, 2.8, 0.7, 0.8, 4.0, 0.0], &data);
        assert!(
            flags.iter().any(|f| f.kind == FlagKind::NoRateMaximum),
            "{flags:?}"
        );
        // Peak inside the data.
        let flags = model.identifiability(&[0.9, 1.0, 1.5, 3.0, 0.7, 0.8, 4.0, 0.0], &data);
        assert!(flags.is_empty(), "{flags:?}");
    }
}
