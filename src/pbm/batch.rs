//! # Exact solution of the linear batch grinding equation (D1)
//!
//! `dw_i/dt = -S_i w_i + sum_{j<i} b_ij S_j w_j` is linear with a lower-triangular system
//! matrix `A = (b - I) diag(S)`, so `w(t) = exp(A t) w(0)` exactly. Two evaluations:
//!
//! - **Reid (D3)**: `w_i(t) = sum_{j<=i} a_ij exp(-S_j t)` with the coefficients
//!   `a_ij = (1/(S_i - S_j)) sum_{k=j}^{i-1} S_k b_ik a_kj` (i > j) and
//!   `a_ii = w_i(0) - sum_{j<i} a_ij`. About `n^3/6` multiply-adds per feed, then `n`
//!   exponentials and `n^2/2` multiply-adds per time: the fast path.
//! - **Matrix exponential** of the lower-triangular `A t` ([`crate::pbm::expm`]: scaling
//!   and squaring of a Taylor polynomial, stepped from output time to output time). Used
//!   whenever Reid's form would lose accuracy: when two interacting rates are equal or
//!   nearly equal (the factor `1/(S_i - S_j)` of D3), or when a long chain of moderately
//!   close rates makes the coefficients `a_ij` large and of alternating sign, so that the
//!   sum cancels (fine sieve series with a flat S curve). The second case is detected per
//!   feed from the coefficients themselves: the amplification
//!   `A = max_i sum_j |a_ij| / sum_i w_i(0)` bounds the round-off of D3 (below).
//!
//! ## One accuracy policy
//!
//! D3 sums terms as large as `A` times the feed into fractions of at most 1, so its
//! absolute error is at most [`REID_ROUNDOFF_FACTOR`]` x A x eps` of the feed mass
//! (`eps = 2.2e-16`; measured at most 1.5 over 11 decades of `A` in random models, and
//! held by a unit test). The matrix exponential's error does not grow with `A` (1e-13 and
//! below, tested against nalgebra's Pade). Every exact solution, whoever calls it, takes
//! Reid's form only while that bound is below what its [`Accuracy`] asks:
//!
//! | [`Accuracy`] | used by | largest `A` | round-off bound |
//! |---|---|---|---|
//! | [`Accuracy::Final`] | predictions, blends, reports, references | 1e3 | 4.4e-13 of the feed: mass conserved to 1e-12 |
//! | [`Accuracy::Fitting`] | the inner loops of the fits and the diagnosis | 1e6 | 4.4e-10 of the feed |
//!
//! Two levels because the callers genuinely need different things. A result a user reads
//! or a test compares must conserve mass to 1e-12. A fit evaluates the model thousands of
//! times at trial parameters, and a peaked D5 curve routinely gives the two classes on
//! either side of its maximum nearly equal rates (`A` of 1e3-1e5): there the exponential
//! costs about 15 times Reid's evaluation. 4.4e-10 of the feed is 1e-7 of a D8 residual
//! at its 0.5 % floor, five orders below the sieving noise, and a few percent at most of
//! the change a finite-difference step of 1e-7 makes in a prediction: invisible in the
//! fitted values, their standard errors and the fitted predictions a report prints.
//! Beyond the Fitting limit the exponential is used there too.
//!
//! A class whose rate is zero never breaks (the pan always); its column of `a` vanishes
//! below the diagonal, so it never triggers the robust path.
//!
//! ## References
//! - Reid, K.J. (1965). A solution to the batch grinding equation. Chem. Eng. Sci. 20, 953-963.

use crate::error::{ModelError, SolveError};
use crate::pbm::breakage::{BreakageFunction, BreakageMatrix};
use crate::pbm::expm::StepExponentials;
use crate::pbm::selection::SelectionFunction;
use crate::sizes::SizeClasses;
use nalgebra::DMatrix;

/// Smallest relative gap `|S_i - S_j| / max(S_i, S_j)` between interacting rates for which
/// Reid's form is used. Below it the matrix exponential is used. Reid's round-off grows
/// like `eps / gap` per near-degenerate pair, so 1e-4 keeps it near 1e-12 while leaving the
/// fast path for all practical D5 curves (adjacent sqrt(2) classes differ by ~20-40 %).
pub const REID_MIN_RELATIVE_GAP: f64 = 1e-4;

/// Round-off of Reid's form (D3) per unit of cancellation amplification, in units of the
/// machine epsilon: its absolute error is at most `REID_ROUNDOFF_FACTOR x A x eps` of the
/// feed mass (measured at most 1.5 over random models with `A` from 1 to 1e11; the unit
/// test `reid_roundoff_stays_within_its_bound` holds it).
pub const REID_ROUNDOFF_FACTOR: f64 = 2.0;

/// How accurate an exact batch solution must be (see the module docs): it decides up to
/// which cancellation amplification Reid's form (D3) is used before the matrix
/// exponential takes over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Accuracy {
    /// Results a user reads or a test compares (predictions, blends, references): Reid's
    /// round-off at most 4.4e-13 of the feed mass, so mass is conserved to 1e-12.
    #[default]
    Final,
    /// The inner loops of the fits and of the diagnosis: round-off at most 4.4e-10 of the
    /// feed mass, far below sieving errors and finite-difference steps, keeping Reid's
    /// speed for peaked D5 curves.
    Fitting,
}

impl Accuracy {
    /// The largest cancellation amplification `A = max_i sum_j |a_ij| / sum_i w_i(0)` for
    /// which Reid's form is used: 1e3 ([`Accuracy::Final`]), 1e6 ([`Accuracy::Fitting`]).
    pub const fn max_amplification(self) -> f64 {
        match self {
            Accuracy::Final => 1e3,
            Accuracy::Fitting => 1e6,
        }
    }

    /// The bound on Reid's absolute round-off at the largest accepted amplification,
    /// `REID_ROUNDOFF_FACTOR x A_max x eps`, as a fraction of the feed mass.
    pub fn roundoff_bound(self) -> f64 {
        REID_ROUNDOFF_FACTOR * self.max_amplification() * f64::EPSILON
    }

    /// Whether Reid's coefficients `reid` are accurate enough.
    pub fn accepts(self, reid: &ReidSolution) -> bool {
        reid.amplification() <= self.max_amplification()
    }
}

/// How an exact linear batch solution is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExactMethod {
    /// Reid's closed form (D3): fast, needs distinct interacting rates.
    Reid,
    /// Matrix exponential of the lower-triangular system: robust for any rates.
    MatrixExponential,
}

/// The linear, first-order batch grinding model (D1) with constant selection rates and
/// breakage distribution: the forward model of a batch test.
#[derive(Debug, Clone)]
pub struct BatchGrinding {
    /// Selection rates S_i [1/min], pan last (0).
    rates: Vec<f64>,
    breakage: BreakageMatrix,
    /// `S_k b_ik`, row-major strictly lower triangular: the birth coefficients of D1.
    birth: Vec<f64>,
    method: ExactMethod,
}

impl BatchGrinding {
    /// The model with selection rates `rates_per_min` (one per class, pan last, which must
    /// be 0) and breakage distribution `breakage`.
    pub fn new(rates_per_min: Vec<f64>, breakage: BreakageMatrix) -> Result<Self, ModelError> {
        let n = breakage.n_classes();
        if rates_per_min.len() != n {
            return Err(ModelError::Dimension(format!(
                "{} selection rates for a {n}-class breakage matrix",
                rates_per_min.len()
            )));
        }
        if let Some((k, r)) = rates_per_min
            .iter()
            .enumerate()
            .find(|(_, r)| !r.is_finite() || **r < 0.0)
        {
            return Err(ModelError::Selection(format!(
                "class {} has selection rate {r} 1/min",
                k + 1
            )));
        }
        if rates_per_min[n - 1] != 0.0 {
            return Err(ModelError::Selection(format!(
                "the pan is a sink: its selection rate must be 0, got {}",
                rates_per_min[n - 1]
            )));
        }
        let mut birth = vec![0.0; n * n];
        for i in 1..n {
            for k in 0..i {
                birth[i * n + k] = rates_per_min[k] * breakage.distribution(i, k);
            }
        }
        let method = if Self::rates_are_separated(&rates_per_min) {
            ExactMethod::Reid
        } else {
            ExactMethod::MatrixExponential
        };
        Ok(Self {
            rates: rates_per_min,
            breakage,
            birth,
            method,
        })
    }

    /// The model of `selection` and `breakage` functions on `classes`.
    pub fn from_functions(
        classes: &SizeClasses,
        selection: &SelectionFunction,
        breakage: &BreakageFunction,
    ) -> Result<Self, ModelError> {
        Self::new(selection.rates(classes)?, breakage.matrix(classes)?)
    }

    fn rates_are_separated(rates: &[f64]) -> bool {
        let n = rates.len();
        (0..n).all(|j| {
            let sj = rates[j];
            sj == 0.0
                || (j + 1..n).all(|i| {
                    let si = rates[i];
                    (si - sj).abs() > REID_MIN_RELATIVE_GAP * si.max(sj)
                })
        })
    }

    /// Number of size classes (pan included).
    pub fn n_classes(&self) -> usize {
        self.rates.len()
    }

    /// Selection rates S_i [1/min], pan last.
    pub fn selection_rates(&self) -> &[f64] {
        &self.rates
    }

    /// The breakage matrix.
    pub fn breakage(&self) -> &BreakageMatrix {
        &self.breakage
    }

    /// The method the rates allow: Reid unless two interacting rates nearly coincide.
    /// [`Self::solve`] may still use the exponential for a feed whose Reid coefficients
    /// cancel badly (see [`Self::method_for`]).
    pub fn method(&self) -> ExactMethod {
        self.method
    }

    /// The method [`Self::solve`] uses for `feed`: Reid if the rates allow it and
    /// [`Accuracy::Final`] accepts its coefficients.
    pub fn method_for(&self, feed: &[f64]) -> ExactMethod {
        if self.method == ExactMethod::Reid && Accuracy::Final.accepts(&self.reid(feed)) {
            ExactMethod::Reid
        } else {
            ExactMethod::MatrixExponential
        }
    }

    /// The system matrix `A = (b - I) diag(S)` of `dw/dt = A w` [1/min].
    pub fn system_matrix(&self) -> DMatrix<f64> {
        let n = self.n_classes();
        DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                -self.rates[i]
            } else if i > j {
                self.birth[i * n + j]
            } else {
                0.0
            }
        })
    }

    /// The right-hand side of D1 for state `w` (class masses or fractions).
    pub fn rates_of_change(&self, w: &[f64], dw: &mut [f64]) {
        let n = self.n_classes();
        for i in 0..n {
            let row = &self.birth[i * n..i * n + i];
            let birth: f64 = row.iter().zip(&w[..i]).map(|(c, x)| c * x).sum();
            dw[i] = birth - self.rates[i] * w[i];
        }
    }

    /// Class fractions (or masses) at each time in `times_min` \[min\] from the feed `feed`
    /// (same unit; pan last): Reid where it is accurate, the exponential otherwise.
    pub fn solve(&self, feed: &[f64], times_min: &[f64]) -> Result<Vec<Vec<f64>>, SolveError> {
        let n = self.n_classes();
        let mut ws = BatchWorkspace::new(n);
        let mut flat = vec![0.0; n * times_min.len()];
        self.solve_into(feed, times_min, &mut ws, &mut flat)?;
        Ok(flat.chunks(n).map(<[f64]>::to_vec).collect())
    }

    /// The allocation-free form of [`Self::solve`] for repeated evaluation: writes the
    /// state at `times_min[k]` into `out[k * n..(k + 1) * n]` and returns the method used
    /// ([`Accuracy::Final`]).
    pub fn solve_into(
        &self,
        feed: &[f64],
        times_min: &[f64],
        ws: &mut BatchWorkspace,
        out: &mut [f64],
    ) -> Result<ExactMethod, SolveError> {
        self.solve_into_with_accuracy(Accuracy::Final, feed, times_min, ws, out)
    }

    /// [`Self::solve_into`] to the given `accuracy`: Reid's form where `accuracy` accepts
    /// its coefficients, the exponential otherwise. The decays `exp(-S_j t)` of Reid's form
    /// are kept in `ws` and reused while the rates and times stay the same (the tests of
    /// one sieve series ground for the same times, within one evaluation of a fit).
    pub fn solve_into_with_accuracy(
        &self,
        accuracy: Accuracy,
        feed: &[f64],
        times_min: &[f64],
        ws: &mut BatchWorkspace,
        out: &mut [f64],
    ) -> Result<ExactMethod, SolveError> {
        let n = self.n_classes();
        check_feed(feed, n)?;
        check_times(times_min)?;
        if out.len() != n * times_min.len() {
            return Err(ModelError::Dimension(format!(
                "output of {} values for {} times x {n} classes",
                out.len(),
                times_min.len()
            ))
            .into());
        }
        if ws.reid.n != n {
            *ws = BatchWorkspace::new(n);
        }
        if self.method == ExactMethod::Reid {
            self.reid_into(feed, &mut ws.reid);
            if accuracy.accepts(&ws.reid) {
                let decays = ws.decays.at(&self.rates, times_min);
                for (d, w) in decays.chunks(n).zip(out.chunks_mut(n)) {
                    ws.reid.combine(d, w);
                }
                return Ok(ExactMethod::Reid);
            }
        }
        self.exponential_into(feed, times_min, &mut ws.exponentials, out);
        Ok(ExactMethod::MatrixExponential)
    }

    /// The system matrix `A` of [`Self::system_matrix`], row-major.
    pub fn system_matrix_row_major(&self) -> Vec<f64> {
        let n = self.n_classes();
        let mut a = self.birth.clone();
        for i in 0..n {
            a[i * n + i] = -self.rates[i];
        }
        a
    }

    /// `exp(A t) w0` at every time ([`StepExponentials::states`]), with the step
    /// exponentials of `cache` if they belong to this system.
    fn exponential_into(
        &self,
        feed: &[f64],
        times_min: &[f64],
        cache: &mut SystemExponentials,
        out: &mut [f64],
    ) {
        let (a, steps) = cache.of(self.system_matrix_row_major());
        steps.states(a, self.n_classes(), feed, times_min, out);
    }

    /// As [`Self::solve`], forcing `method` (for cross-checks). Reid is refused only when
    /// two interacting rates nearly coincide; its amplification is not checked here.
    pub fn solve_with(
        &self,
        method: ExactMethod,
        feed: &[f64],
        times_min: &[f64],
    ) -> Result<Vec<Vec<f64>>, SolveError> {
        let n = self.n_classes();
        check_feed(feed, n)?;
        check_times(times_min)?;
        let mut flat = vec![0.0; n * times_min.len()];
        match method {
            ExactMethod::Reid => {
                if self.method != ExactMethod::Reid {
                    return Err(SolveError::Unphysical(
                        "Reid's solution is ill-conditioned here: two interacting selection rates \
                         are (nearly) equal; use the matrix exponential"
                            .into(),
                    ));
                }
                let mut reid = self.reid(feed);
                for (t, w) in times_min.iter().zip(flat.chunks_mut(n)) {
                    reid.evaluate(*t, w);
                }
            }
            ExactMethod::MatrixExponential => {
                let mut cache = SystemExponentials::default();
                self.exponential_into(feed, times_min, &mut cache, &mut flat)
            }
        }
        Ok(flat.chunks(n).map(<[f64]>::to_vec).collect())
    }

    /// Reid's coefficients `a_ij` (D3) for the feed `feed`. Requires distinct interacting
    /// rates ([`Self::method`] is [`ExactMethod::Reid`]) and is only accurate when the
    /// returned [`ReidSolution::amplification`] is small; [`Self::solve_into`] checks both.
    pub fn reid(&self, feed: &[f64]) -> ReidSolution {
        let mut sol = ReidSolution::zeros(self.n_classes());
        self.reid_into(feed, &mut sol);
        sol
    }

    /// Reid's coefficients into a reusable workspace (no allocation).
    pub fn reid_into(&self, feed: &[f64], sol: &mut ReidSolution) {
        let n = self.n_classes();
        debug_assert_eq!(sol.n, n);
        sol.rates.copy_from_slice(&self.rates);
        let a = &mut sol.coefficients;
        for i in 0..n {
            let si = self.rates[i];
            let birth = &self.birth[i * n..i * n + i];
            let mut diag = feed[i];
            for j in 0..i {
                let sj = self.rates[j];
                let value = if sj == 0.0 {
                    0.0
                } else {
                    // sum_{k=j}^{i-1} S_k b_ik a_kj, with a stored row-major.
                    let mut acc = 0.0;
                    for k in j..i {
                        acc += birth[k] * a[k * n + j];
                    }
                    acc / (si - sj)
                };
                a[i * n + j] = value;
                diag -= value;
            }
            a[i * n + i] = diag;
        }
        let total: f64 = feed.iter().sum();
        let worst = (0..n)
            .map(|i| a[i * n..i * n + i + 1].iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        sol.amplification = if total > 0.0 { worst / total } else { 1.0 };
    }
}

/// Reusable buffers for [`BatchGrinding::solve_into`].
#[derive(Debug, Clone)]
pub struct BatchWorkspace {
    reid: ReidSolution,
    decays: Decays,
    exponentials: SystemExponentials,
}

impl BatchWorkspace {
    /// Buffers for `n` classes.
    pub fn new(n: usize) -> Self {
        Self {
            reid: ReidSolution::zeros(n),
            decays: Decays::default(),
            exponentials: SystemExponentials::default(),
        }
    }
}

/// The step exponentials of one system matrix, kept while the matrix stays the same: the
/// tests of one sieve series, ground by one model within one evaluation of a fit, share
/// them (four feeds, one exponential instead of four).
#[derive(Debug, Clone, Default)]
struct SystemExponentials {
    /// `A` (row-major) the exponentials belong to.
    matrix: Vec<f64>,
    steps: StepExponentials,
}

impl SystemExponentials {
    /// The exponentials of `a`, emptied first if they belong to another matrix.
    fn of(&mut self, a: Vec<f64>) -> (&[f64], &mut StepExponentials) {
        if self.matrix != a {
            self.matrix = a;
            self.steps = StepExponentials::default();
        }
        (&self.matrix, &mut self.steps)
    }
}

/// The decays `exp(-S_j t)` of one set of rates at a list of times (time by time, class
/// by class), recomputed only when the rates or the times change.
#[derive(Debug, Clone, Default)]
pub struct Decays {
    rates: Vec<f64>,
    times_min: Vec<f64>,
    values: Vec<f64>,
}

impl Decays {
    /// `exp(-S_j t)` of `rates` [1/min] at every time of `times_min` \[min\]
    /// (`n_times x n`, row-major).
    pub fn at(&mut self, rates: &[f64], times_min: &[f64]) -> &[f64] {
        if self.rates != rates || self.times_min != times_min {
            self.rates.clear();
            self.rates.extend_from_slice(rates);
            self.times_min.clear();
            self.times_min.extend_from_slice(times_min);
            self.values.clear();
            for &t in times_min {
                self.values.extend(rates.iter().map(|s| (-s * t).exp()));
            }
        }
        &self.values
    }
}

/// Reid's closed-form solution for one feed: `w_i(t) = sum_{j<=i} a_ij exp(-S_j t)`.
#[derive(Debug, Clone)]
pub struct ReidSolution {
    n: usize,
    rates: Vec<f64>,
    /// Row-major lower-triangular `a_ij`.
    coefficients: Vec<f64>,
    exponentials: Vec<f64>,
    amplification: f64,
}

impl ReidSolution {
    /// An empty workspace for `n` classes.
    pub fn zeros(n: usize) -> Self {
        Self {
            n,
            rates: vec![0.0; n],
            coefficients: vec![0.0; n * n],
            exponentials: vec![0.0; n],
            amplification: 1.0,
        }
    }

    /// Cancellation amplification `max_i sum_j |a_ij| / sum_i w_i(0)`: D3's round-off is
    /// about this times 1e-16 of the feed mass. 1 means no cancellation at all.
    pub fn amplification(&self) -> f64 {
        self.amplification
    }

    /// Coefficient `a_ij` of D3 (mass unit of the feed).
    pub fn coefficient(&self, i: usize, j: usize) -> f64 {
        self.coefficients[i * self.n + j]
    }

    /// The state at `time_min` \[min\] into `w` (length `n`).
    pub fn evaluate(&mut self, time_min: f64, w: &mut [f64]) {
        for (e, s) in self.exponentials.iter_mut().zip(&self.rates) {
            *e = (-s * time_min).exp();
        }
        let exponentials = std::mem::take(&mut self.exponentials);
        self.combine(&exponentials, w);
        self.exponentials = exponentials;
    }

    /// `w_i = sum_{j<=i} a_ij d_j` into `w` (length `n`) for per-class decay factors `d`:
    /// D3 at one time for `d_j = exp(-S_j t)`, and any mixture of such exponentials
    /// (populations with scaled rates, a false time) for other `d`.
    pub fn combine(&self, decays: &[f64], w: &mut [f64]) {
        let n = self.n;
        for (i, wi) in w.iter_mut().enumerate().take(n) {
            let row = &self.coefficients[i * n..i * n + i + 1];
            *wi = row.iter().zip(decays).map(|(a, e)| a * e).sum();
        }
    }
}

pub(crate) fn check_feed(feed: &[f64], n: usize) -> Result<(), SolveError> {
    if feed.len() != n {
        return Err(ModelError::Dimension(format!(
            "a feed of {} classes for a {n}-class model",
            feed.len()
        ))
        .into());
    }
    if let Some((k, v)) = feed
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite() || **v < 0.0)
    {
        return Err(ModelError::Psd(format!(
            "feed class {} is {v}; feed masses must be finite and >= 0",
            k + 1
        ))
        .into());
    }
    Ok(())
}

pub(crate) fn check_times(times_min: &[f64]) -> Result<(), SolveError> {
    let mut last = 0.0;
    for &t in times_min {
        if !t.is_finite() || t < 0.0 || t < last {
            return Err(SolveError::Times(format!("{times_min:?}")));
        }
        last = t;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::breakage::AustinBreakage;
    use crate::pbm::selection::{AustinSelection, SizeConvention};
    use approx::assert_relative_eq;

    fn model(alpha: f64) -> (SizeClasses, BatchGrinding) {
        let c = SizeClasses::new(crate::sizes::sqrt2_series(2.36, 0.075)).unwrap();
        let m = BatchGrinding::from_functions(
            &c,
            &SelectionFunction::Austin {
                params: AustinSelection::with_maximum(0.8, alpha, 3.0, 2.5),
                convention: SizeConvention::UpperSize,
            },
            &BreakageFunction::Austin(AustinBreakage::normalisable(0.6, 0.9, 4.5)),
        )
        .unwrap();
        (c, m)
    }

    /// Reid's round-off against the exponential over random models whose cancellation
    /// amplification spans ten decades (fine sieve series, flat and peaked rates): the
    /// bound of the accuracy policy, `REID_ROUNDOFF_FACTOR x A x eps`, holds everywhere.
    #[test]
    fn reid_roundoff_stays_within_its_bound() {
        let mut state = 12345u64;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut largest_amplification: f64 = 0.0;
        for _ in 0..3000 {
            let ratio = 1.05 + 0.9 * uniform();
            let top = 0.5 + 5.0 * uniform();
            let n_sieves = 4 + (14.0 * uniform()) as usize;
            let sieves = (0..n_sieves).map(|k| top / ratio.powi(k as i32)).collect();
            let c = SizeClasses::new(sieves).unwrap();
            let n = c.n_classes();
            let (a, alpha, lambda) = (
                0.01 + 3.0 * uniform(),
                0.05 + 1.8 * uniform(),
                3.0 * uniform(),
            );
            let mut rates: Vec<f64> = (0..n - 1)
                .map(|k| {
                    let x = c.upper_size_mm(k);
                    a * x.powf(alpha) / (1.0 + (x / 2.3).powf(lambda))
                })
                .collect();
            rates.push(0.0);
            let b = AustinBreakage::normalisable(uniform(), 0.3 + uniform(), 2.0 + 5.0 * uniform())
                .matrix(&c)
                .unwrap();
            let m = BatchGrinding::new(rates, b).unwrap();
            if m.method() != ExactMethod::Reid {
                continue;
            }
            let mut feed: Vec<f64> = (0..n).map(|_| uniform()).collect();
            let total: f64 = feed.iter().sum();
            feed.iter_mut().for_each(|v| *v /= total);
            let amplification = m.reid(&feed).amplification();
            largest_amplification = largest_amplification.max(amplification);
            let t = 0.1 + 60.0 * uniform();
            let times = [t / 3.0, t];
            let reid = m.solve_with(ExactMethod::Reid, &feed, &times).unwrap();
            let expm = m
                .solve_with(ExactMethod::MatrixExponential, &feed, &times)
                .unwrap();
            let bound = REID_ROUNDOFF_FACTOR * amplification * f64::EPSILON + 1e-14;
            for (r, e) in reid.iter().flatten().zip(expm.iter().flatten()) {
                assert!(
                    (r - e).abs() <= bound,
                    "A = {amplification:.3e}: {r} vs {e}"
                );
            }
        }
        assert!(largest_amplification > 1e8, "{largest_amplification}");
        assert!(Accuracy::Final.roundoff_bound() < 1e-12);
        assert!(Accuracy::Fitting.roundoff_bound() < 1e-9);
    }

    #[test]
    fn single_class_decays_exponentially() {
        // Two classes: the top one and the pan (D4 exactly).
        let b = BreakageMatrix::from_distribution(2, vec![0.0, 0.0, 1.0, 0.0]).unwrap();
        let m = BatchGrinding::new(vec![0.7, 0.0], b).unwrap();
        let w = m.solve(&[1.0, 0.0], &[0.0, 1.0, 3.0]).unwrap();
        for (w, t) in w.iter().zip([0.0f64, 1.0, 3.0]) {
            assert_relative_eq!(w[0], (-0.7 * t).exp(), epsilon = 1e-15);
            assert_relative_eq!(w[1], 1.0 - (-0.7f64 * t).exp(), epsilon = 1e-15);
        }
    }

    #[test]
    fn two_class_chain_matches_closed_form() {
        // 1 -> 2 -> pan with rates k1, k2: w2 = k1/(k2-k1) (e^-k1 t - e^-k2 t).
        let (k1, k2) = (1.3, 0.4);
        let mut b = vec![0.0; 9];
        b[3] = 1.0; // b_21
        b[7] = 1.0; // b_32
        let m = BatchGrinding::new(
            vec![k1, k2, 0.0],
            BreakageMatrix::from_distribution(3, b).unwrap(),
        )
        .unwrap();
        for method in [ExactMethod::Reid, ExactMethod::MatrixExponential] {
            let w = m.solve_with(method, &[1.0, 0.0, 0.0], &[2.5]).unwrap();
            let t = 2.5f64;
            let w2 = k1 / (k2 - k1) * ((-k1 * t).exp() - (-k2 * t).exp());
            assert_relative_eq!(w[0][1], w2, epsilon = 1e-14);
            assert_relative_eq!(w[0][2], 1.0 - (-k1 * t).exp() - w2, epsilon = 1e-14);
        }
    }

    #[test]
    fn reid_and_matrix_exponential_agree_and_conserve_mass() {
        let (c, m) = model(1.1);
        assert_eq!(m.method(), ExactMethod::Reid);
        let mut feed = vec![0.0; c.n_classes()];
        feed[0] = 0.7;
        feed[1] = 0.3;
        let times = [0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0];
        let reid = m.solve_with(ExactMethod::Reid, &feed, &times).unwrap();
        let expm = m
            .solve_with(ExactMethod::MatrixExponential, &feed, &times)
            .unwrap();
        for (r, e) in reid.iter().zip(&expm) {
            let total: f64 = r.iter().sum();
            assert_relative_eq!(total, 1.0, epsilon = 1e-13);
            for (x, y) in r.iter().zip(e) {
                assert!((x - y).abs() < 1e-12, "reid {x} vs expm {y}");
                assert!(*x > -1e-15);
            }
        }
    }

    #[test]
    fn nearly_equal_rates_take_the_robust_path_without_blowing_up() {
        let c = SizeClasses::new(vec![2.0, 1.0, 0.5, 0.25]).unwrap();
        let b = AustinBreakage::normalisable(0.5, 1.0, 4.0)
            .matrix(&c)
            .unwrap();
        let feed = [1.0, 0.0, 0.0, 0.0, 0.0];
        for gap in [0.0, 1e-14, 1e-9, 1e-6] {
            let m = BatchGrinding::new(vec![1.0, 1.0 + gap, 0.5, 0.3, 0.0], b.clone()).unwrap();
            assert_eq!(m.method(), ExactMethod::MatrixExponential);
            let w = m.solve(&feed, &[3.0]).unwrap();
            // Equal rates S: w2 = b_21 S t e^{-S t}; a gap moves it by about gap * w2.
            let expected = 3.0 * (-3.0f64).exp() * b.distribution(1, 0);
            assert!(
                (w[0][1] - expected).abs() <= 1e-14 + 10.0 * gap * expected,
                "gap {gap}: {}",
                w[0][1]
            );
            assert_relative_eq!(w[0].iter().sum::<f64>(), 1.0, epsilon = 1e-13);
            assert!(w[0].iter().all(|&x| x > -1e-15 && x.is_finite()));
        }
        // Just above the switch, Reid and the exponential still agree to far below 1e-9.
        let gap = 2.0 * REID_MIN_RELATIVE_GAP;
        let m = BatchGrinding::new(vec![1.0, 1.0 + gap, 0.5, 0.3, 0.0], b).unwrap();
        assert_eq!(m.method(), ExactMethod::Reid);
        let r = m.solve_with(ExactMethod::Reid, &feed, &[3.0]).unwrap();
        let e = m
            .solve_with(ExactMethod::MatrixExponential, &feed, &[3.0])
            .unwrap();
        for (x, y) in r[0].iter().zip(&e[0]) {
            assert!((x - y).abs() < 1e-11, "{x} vs {y}");
        }
    }

    /// One workspace, several feeds and then another system: the exponentials kept for
    /// the first system serve its feeds and never the second system's.
    #[test]
    fn kept_exponentials_serve_only_their_own_system() {
        let c = SizeClasses::new(vec![2.0, 1.0, 0.5, 0.25]).unwrap();
        let b = AustinBreakage::normalisable(0.5, 1.0, 4.0)
            .matrix(&c)
            .unwrap();
        let times = [0.5, 1.0, 2.0, 5.0];
        let mut ws = BatchWorkspace::new(5);
        let mut out = vec![0.0; 5 * times.len()];
        for rates in [vec![1.0, 1.0, 0.5, 0.3, 0.0], vec![2.0, 2.0, 2.0, 0.7, 0.0]] {
            let m = BatchGrinding::new(rates, b.clone()).unwrap();
            for feed in [[1.0, 0.0, 0.0, 0.0, 0.0], [0.2, 0.5, 0.3, 0.0, 0.0]] {
                let method = m
                    .solve_into_with_accuracy(Accuracy::Final, &feed, &times, &mut ws, &mut out)
                    .unwrap();
                assert_eq!(method, ExactMethod::MatrixExponential);
                let fresh = m
                    .solve_with(ExactMethod::MatrixExponential, &feed, &times)
                    .unwrap();
                for (w, f) in out.chunks(5).zip(&fresh) {
                    assert_eq!(w, &f[..]);
                }
            }
        }
    }

    #[test]
    fn zero_rate_classes_do_not_break() {
        let c = SizeClasses::new(vec![2.0, 1.0, 0.5]).unwrap();
        let b = AustinBreakage::normalisable(0.5, 1.0, 4.0)
            .matrix(&c)
            .unwrap();
        let m = BatchGrinding::new(vec![1.0, 0.0, 0.4, 0.0], b).unwrap();
        assert_eq!(m.method(), ExactMethod::Reid);
        let w = m.solve(&[0.5, 0.5, 0.0, 0.0], &[2.0]).unwrap();
        let e = m
            .solve_with(
                ExactMethod::MatrixExponential,
                &[0.5, 0.5, 0.0, 0.0],
                &[2.0],
            )
            .unwrap();
        for (x, y) in w[0].iter().zip(&e[0]) {
            assert_relative_eq!(x, y, epsilon = 1e-13);
        }
        assert!(w[0][1] >= 0.5);
    }

    #[test]
    fn bad_inputs_are_refused() {
        let (c, m) = model(1.0);
        let n = c.n_classes();
        assert!(m.solve(&vec![0.0; n - 1], &[1.0]).is_err());
        let mut feed = vec![0.0; n];
        feed[0] = f64::NAN;
        assert!(m.solve(&feed, &[1.0]).is_err());
        feed[0] = 1.0;
        assert!(matches!(
            m.solve(&feed, &[2.0, 1.0]),
            Err(SolveError::Times(_))
        ));
        assert!(matches!(m.solve(&feed, &[-1.0]), Err(SolveError::Times(_))));
    }
}
