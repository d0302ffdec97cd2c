//! # Uncertainty from the Jacobian at the optimum, and identifiability flags
//!
//! With `J` the Jacobian of the residuals in the fitter's internal coordinates `theta` at
//! the optimum, `m` residuals and `p` free parameters, the classical nonlinear
//! least-squares covariance is
//!
//! `Cov(theta) = s^2 (J^T J)^-1`,  `s^2 = SSR / (m - p)`,
//!
//! computed through the SVD of the column-scaled `J` (so a near-singular `J^T J` is seen,
//! not inverted blindly). Natural units follow by the delta method,
//! `se(x_k) = |dx_k/dtheta_k| se(theta_k)`; the 95 % interval is
//! `[x(theta - t se), x(theta + t se)]` with `t` the Student quantile for `m - p` degrees
//! of freedom, so intervals respect the bounds (a rate's interval never goes negative).
//! Correlations are invariant under the per-parameter transforms.
//!
//! Flags ([`Flag`]) name what the data cannot tell: a near-singular `J^T J` (and which
//! parameters span its weakest direction), `|correlation| > 0.95`, parameters whose
//! relative standard error exceeds 50 %, parameters pressed against a bound, no degrees
//! of freedom; models add their own (the D5 maximum outside the data,
//! [`crate::fit::model::ForwardModel::identifiability`]).

use crate::fit::lsq::{central_jacobian, LeastSquares, LocalFit};
use crate::fit::params::{ParameterLayout, Transform};
use crate::stats;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Confidence level of the reported intervals (`ci95`): two-sided, from Student's t with
/// the residual (or, cluster-robust, the group) degrees of freedom.
pub const CONFIDENCE_LEVEL: f64 = 0.95;

/// Correlation above which a pair of parameters is flagged.
pub const CORRELATION_FLAG: f64 = 0.95;

/// Condition number of the column-scaled Jacobian above which `J^T J` (whose condition is
/// the square, 1e6) counts as near-singular: some direction in parameter space is a
/// thousand times less well determined than the best one.
pub const CONDITION_FLAG: f64 = 1e3;

/// Relative standard error above which a parameter is flagged as poorly determined.
pub const RELATIVE_SE_FLAG: f64 = 0.5;

/// Standard error in internal coordinates beyond which a parameter counts as not
/// determined (for a log-transformed quantity, a factor e^10 either way): no standard
/// error or interval is reported, and the parameter is flagged.
pub const UNDETERMINED_SE: f64 = 10.0;

/// Relative step of the central-difference Jacobian in internal coordinates.
pub const JACOBIAN_STEP: f64 = 1e-5;

/// What a flag says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FlagKind {
    /// No class shows the D5 rate maximum: mu and Lambda are not identified.
    NoRateMaximum,
    /// `J^T J` is near-singular: some combination of parameters is not determined.
    NearSingular,
    /// Two parameters are strongly correlated.
    HighCorrelation,
    /// A parameter's relative standard error is large.
    LargeUncertainty,
    /// A parameter has no effect on the residuals at all.
    NoEffect,
    /// A parameter sits on (or very near) a bound of its transform.
    AtBound,
    /// Too few residuals for the free parameters: no standard errors.
    NoDegreesOfFreedom,
    /// A value lies outside the range typical of ores (docs/theory.md §3).
    Atypical,
    /// Starts ended in different minima of similar objective.
    MultipleMinima,
    /// A first-order plot is curved (D4 does not hold).
    NotFirstOrder,
    /// The local solver did not converge.
    NotConverged,
}

/// An identifiability or quality warning about some parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Flag {
    /// Parameters concerned (may be empty for whole-fit flags).
    pub parameters: Vec<String>,
    /// Kind.
    pub kind: FlagKind,
    /// Explanation for the user.
    pub message: String,
}

/// Standard errors, intervals and correlations of a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Uncertainty {
    /// Residuals used.
    pub n_residuals: usize,
    /// Degrees of freedom `m - p`.
    pub dof: usize,
    /// Residual variance `s^2 = SSR / (m - p)` (in squared residual units).
    pub residual_variance: f64,
    /// Student quantile used for the 95 % intervals.
    pub t_quantile: f64,
    /// Which covariance estimator was used.
    pub covariance: CovarianceKind,
    /// Standard error of each parameter in natural units (model order); `None` for fixed
    /// parameters and for any the data cannot determine.
    pub stderr: Vec<Option<f64>>,
    /// 95 % interval of each parameter (natural units, model order).
    pub ci95: Vec<Option<(f64, f64)>>,
    /// Correlation matrix of the free parameters (order of [`ParameterLayout::free`]).
    pub correlation: Vec<Vec<f64>>,
    /// Condition number of the column-scaled Jacobian.
    pub condition_number: f64,
    /// Parameters estimated elsewhere whose uncertainty the covariance includes
    /// ([`LeastSquares::given_sensitivity`]; 0 when there are none).
    pub given_parameters: usize,
    /// With given parameters: each standard error from this fit's own data alone, as
    /// if the given parameters were exact (natural units, model order); equal to
    /// [`Uncertainty::stderr`] when there are none.
    pub stderr_own_data: Vec<Option<f64>>,
    /// Flags.
    pub flags: Vec<Flag>,
}

/// How the covariance of the estimates is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CovarianceKind {
    /// Cluster-robust (CR3, jackknife-like) when the problem groups its residuals
    /// ([`LeastSquares::clusters`]) into more groups than free parameters, classical
    /// otherwise.
    #[default]
    Auto,
    /// `s^2 (J^T J)^-1`: residuals independent with equal variance.
    Classical,
    /// `(J^T J)^-1 [sum_g J_g^T (I - H_gg)^-1 r_g r_g^T (I - H_gg)^-1 J_g] (J^T J)^-1
    /// (G - 1)/G`, intervals from Student's t with `G - 1` degrees of freedom: valid when
    /// errors are correlated inside a group (the screens of one sieve analysis share its
    /// normalisation to the sample total) and their variance differs from what the weights
    /// assume.
    ClusterRobust,
}

/// Uncertainty of the local fit `fit` of `problem` (see the module docs), in named steps:
/// the Jacobian at the optimum; the estimator and its degrees of freedom (`Design`);
/// the column scaling, which finds parameters without effect (`Columns`); the SVD of
/// the scaled Jacobian (`Spectrum`); the covariance with the share of given parameters
/// and its natural units (`estimate`); and the flags.
pub fn analyse<P: LeastSquares>(
    problem: &P,
    layout: &ParameterLayout,
    fit: &LocalFit,
    kind: CovarianceKind,
) -> Result<Uncertainty, String> {
    let n_params = layout.parameters().len();
    let p = layout.n_free();
    let (jac, r) = central_jacobian(problem, layout, &fit.values, &fit.theta, JACOBIAN_STEP)?;
    let design = Design::new(problem, kind, r, p);
    let mut u = Uncertainty {
        n_residuals: design.m,
        dof: design.dof,
        residual_variance: if design.s2.is_finite() {
            design.s2
        } else {
            0.0
        },
        t_quantile: if design.t.is_finite() { design.t } else { 0.0 },
        covariance: design.used(),
        stderr: vec![None; n_params],
        stderr_own_data: vec![None; n_params],
        ci95: vec![None; n_params],
        correlation: vec![vec![0.0; p]; p],
        condition_number: 1.0,
        given_parameters: 0,
        flags: Vec::new(),
    };
    if p == 0 {
        return Ok(u);
    }
    let names = FreeNames(layout);
    if design.m <= p {
        u.flags.push(Flag {
            parameters: names.of(&(0..p).collect::<Vec<_>>()),
            kind: FlagKind::NoDegreesOfFreedom,
            message: format!(
                "{} residuals for {p} free parameters: the fit passes through the data and no \
                 standard errors can be estimated",
                design.m
            ),
        });
    }
    let columns = Columns::of(&jac);
    if !columns.dead.is_empty() {
        u.flags.push(Flag {
            parameters: names.of(&columns.dead),
            kind: FlagKind::NoEffect,
            message: "changing these parameters does not change the prediction of any \
                      weighted screen: they are not identified by these data"
                .into(),
        });
    }
    u.condition_number = f64::INFINITY;
    if !columns.live.is_empty() && design.dof > 0 {
        estimate(problem, layout, fit, &design, &columns, &jac, &mut u);
    }
    u.flags.extend(correlation_flags(layout, &u.correlation));
    u.flags
        .extend(parameter_flags(layout, fit, &u, &columns.dead, design.dof));
    Ok(u)
}

/// Names of free parameters by their index in [`ParameterLayout::free`].
struct FreeNames<'a>(&'a ParameterLayout);

impl FreeNames<'_> {
    fn of(&self, free_indices: &[usize]) -> Vec<String> {
        let (params, free) = (self.0.parameters(), self.0.free());
        free_indices
            .iter()
            .map(|&k| params[free[k]].name.clone())
            .collect()
    }
}

/// The covariance estimator that applies to a fit and its degrees of freedom.
struct Design {
    /// Residuals at the optimum.
    r: DVector<f64>,
    /// Number of residuals.
    m: usize,
    /// Residual degrees of freedom `m - p`.
    dof: usize,
    /// Residual variance `SSR / (m - p)` (NaN without degrees of freedom).
    s2: f64,
    /// Group of each residual, when the problem groups them and the estimator may use it.
    clusters: Option<Vec<usize>>,
    /// Number of groups (0 without clusters).
    n_groups: usize,
    /// Whether the cluster-robust estimator is used.
    robust: bool,
    /// Student factor of the [`CONFIDENCE_LEVEL`] intervals (NaN without degrees of
    /// freedom).
    t: f64,
}

impl Design {
    /// The estimator `kind` resolves to for `problem` with residuals `r` at the optimum
    /// and `p` free parameters: cluster-robust needs more groups than free parameters
    /// plus one under [`CovarianceKind::Auto`], two groups when asked for.
    fn new<P: LeastSquares>(problem: &P, kind: CovarianceKind, r: DVector<f64>, p: usize) -> Self {
        let m = r.len();
        let ssr = r.norm_squared();
        let clusters = match kind {
            CovarianceKind::Classical => None,
            _ => problem.clusters().filter(|g| g.len() == m),
        };
        let n_groups = clusters
            .as_ref()
            .map_or(0, |g| g.iter().copied().max().map_or(0, |x| x + 1));
        let robust = match kind {
            CovarianceKind::Classical => false,
            CovarianceKind::Auto => n_groups > p + 1,
            CovarianceKind::ClusterRobust => n_groups > 1,
        };
        let dof = m.saturating_sub(p);
        let s2 = if dof > 0 { ssr / dof as f64 } else { f64::NAN };
        let t_dof = if robust { n_groups - 1 } else { dof };
        let t = if t_dof > 0 {
            stats::student_t_two_sided(CONFIDENCE_LEVEL, t_dof as f64)
        } else {
            f64::NAN
        };
        Self {
            r,
            m,
            dof,
            s2,
            clusters,
            n_groups,
            robust,
            t,
        }
    }

    /// The estimator actually used.
    fn used(&self) -> CovarianceKind {
        if self.robust {
            CovarianceKind::ClusterRobust
        } else {
            CovarianceKind::Classical
        }
    }
}

/// The column scaling of the Jacobian: a zero (or NaN) column is a parameter without
/// effect, left out of the estimate.
struct Columns {
    /// Euclidean norm of each column.
    norms: Vec<f64>,
    /// Free-parameter indices of the columns without effect.
    dead: Vec<usize>,
    /// Free-parameter indices of the others, the columns of the scaled Jacobian.
    live: Vec<usize>,
}

impl Columns {
    fn of(jac: &DMatrix<f64>) -> Self {
        let p = jac.ncols();
        let norms: Vec<f64> = (0..p).map(|k| jac.column(k).norm()).collect();
        let dead = (0..p)
            .filter(|&k| norms[k].is_nan() || norms[k] <= 0.0)
            .collect();
        let live = (0..p).filter(|&k| norms[k] > 0.0).collect();
        Self { norms, dead, live }
    }
}

/// Singular values below this fraction of the largest are no information at all: the
/// directions they span are left out of the pseudo-inverse and their parameters get no
/// standard error.
pub const SINGULAR_CUTOFF: f64 = 1e-12;

/// A parameter whose component in an uninformative direction ([`SINGULAR_CUTOFF`])
/// exceeds this is not determined.
pub const UNDETERMINED_LOADING: f64 = 1e-6;

/// A parameter whose component in the weakest direction of a near-singular Jacobian
/// exceeds this is named in the [`FlagKind::NearSingular`] flag (a unit vector spread
/// evenly over 11 parameters has components 0.3).
pub const WEAK_DIRECTION_LOADING: f64 = 0.3;

/// The SVD of the column-scaled Jacobian `J_s = U S V^T`.
struct Spectrum {
    /// `S_max / S_min` (infinite when a singular value is zero).
    condition_number: f64,
    /// Columns (of the scaled Jacobian) that carry the weakest direction.
    weakest: Vec<usize>,
    /// The bread `(J_s^T J_s)^+ = V S^-2 V^T` over the informative directions.
    bread: DMatrix<f64>,
    /// Columns with a component in an uninformative direction.
    undetermined: Vec<bool>,
}

impl Spectrum {
    fn of(scaled: &DMatrix<f64>) -> Self {
        let q = scaled.ncols();
        let svd = scaled.clone().svd(false, true);
        let sv = &svd.singular_values;
        let v_t = svd.v_t.as_ref().expect("V^T was requested");
        let s_max = sv.max();
        let s_min = sv.min();
        let condition_number = if s_min > 0.0 {
            s_max / s_min
        } else {
            f64::INFINITY
        };
        let k_min = sv.imin();
        let weakest = (0..q)
            .filter(|&c| v_t[(k_min, c)].abs() > WEAK_DIRECTION_LOADING)
            .collect();
        let cutoff = SINGULAR_CUTOFF * s_max;
        let mut bread: DMatrix<f64> = DMatrix::zeros(q, q);
        let mut undetermined = vec![false; q];
        for (kk, &s) in sv.iter().enumerate() {
            if s <= cutoff {
                for c in 0..q {
                    if v_t[(kk, c)].abs() > UNDETERMINED_LOADING {
                        undetermined[c] = true;
                    }
                }
                continue;
            }
            for a in 0..q {
                for b in 0..q {
                    bread[(a, b)] += v_t[(kk, a)] * v_t[(kk, b)] / (s * s);
                }
            }
        }
        Self {
            condition_number,
            weakest,
            bread,
            undetermined,
        }
    }
}

/// Covariance, correlations, standard errors and intervals of the live parameters into
/// `u` (the core of [`analyse`], for a fit with degrees of freedom and some live column).
fn estimate<P: LeastSquares>(
    problem: &P,
    layout: &ParameterLayout,
    fit: &LocalFit,
    design: &Design,
    columns: &Columns,
    jac: &DMatrix<f64>,
    u: &mut Uncertainty,
) {
    let (live, norms) = (&columns.live, &columns.norms);
    let q = live.len();
    let scaled = DMatrix::from_fn(design.m, q, |i, c| jac[(i, live[c])] / norms[live[c]]);
    let spectrum = Spectrum::of(&scaled);
    u.condition_number = spectrum.condition_number;
    if spectrum.condition_number > CONDITION_FLAG {
        let involved: Vec<usize> = spectrum.weakest.iter().map(|&c| live[c]).collect();
        u.flags.push(Flag {
            parameters: FreeNames(layout).of(&involved),
            kind: FlagKind::NearSingular,
            message: format!(
                "J^T J is near-singular (scaled condition number {:.2e}): the data determine \
                 a combination of these parameters, not each one",
                spectrum.condition_number
            ),
        });
    }
    let bread = &spectrum.bread;
    let mut cov = match (design.robust, &design.clusters) {
        (true, Some(groups)) => cluster_robust(&scaled, &design.r, bread, groups, design.n_groups),
        _ => bread * design.s2,
    };
    // The variances from this fit's own data, kept before the given parameters' share is
    // added.
    let mut own_variance = cov.diagonal();
    if let Some((extra, n_given)) = given_share(problem, fit, bread, &scaled) {
        cov += extra;
        u.given_parameters = n_given;
    }
    for a in 0..q {
        for b in 0..q {
            cov[(a, b)] /= norms[live[a]] * norms[live[b]];
        }
        own_variance[a] /= norms[live[a]] * norms[live[a]];
    }
    for (a, &ka) in live.iter().enumerate() {
        for (b, &kb) in live.iter().enumerate() {
            let c = cov[(a, b)] / (cov[(a, a)] * cov[(b, b)]).sqrt();
            u.correlation[ka][kb] = if c.is_finite() {
                c.clamp(-1.0, 1.0)
            } else {
                0.0
            };
        }
    }
    // a determined standard error in internal coordinates from its variance
    let se_of = |a: usize, var: f64| {
        (!spectrum.undetermined[a]
            && var.is_finite()
            && var >= 0.0
            && var.sqrt() <= UNDETERMINED_SE)
            .then(|| var.sqrt())
    };
    let params = layout.parameters();
    for (a, &ka) in live.iter().enumerate() {
        let k = layout.free()[ka];
        let tr = params[k].transform;
        let th = fit.theta[ka];
        u.stderr_own_data[k] = se_of(a, own_variance[a]).map(|se| tr.derivative(th).abs() * se);
        let Some(se_theta) = se_of(a, cov[(a, a)]) else {
            continue;
        };
        u.stderr[k] = Some(tr.derivative(th).abs() * se_theta);
        let (lo, hi) = (
            tr.to_natural(th - design.t * se_theta),
            tr.to_natural(th + design.t * se_theta),
        );
        u.ci95[k] = Some((lo.min(hi), lo.max(hi)));
    }
}

/// The CR3 cluster-robust covariance in the scaled coordinates:
/// `bread [sum_g J_g^T (I - H_gg)^-1 r_g r_g^T (I - H_gg)^-1 J_g] bread (G - 1)/G`.
fn cluster_robust(
    scaled: &DMatrix<f64>,
    r: &DVector<f64>,
    bread: &DMatrix<f64>,
    groups: &[usize],
    n_groups: usize,
) -> DMatrix<f64> {
    let q = scaled.ncols();
    let mut score = DMatrix::<f64>::zeros(n_groups, q);
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); n_groups];
    for (i, &g) in groups.iter().enumerate() {
        members[g].push(i);
    }
    for (g, rows) in members.iter().enumerate() {
        let jg = DMatrix::from_fn(rows.len(), q, |i, c| scaled[(rows[i], c)]);
        let rg = DVector::from_fn(rows.len(), |i, _| r[rows[i]]);
        // CR3: residuals inflated by (I - H_gg)^-1, the group's leverage.
        let h = &jg * bread * jg.transpose();
        let ih = DMatrix::identity(rows.len(), rows.len()) - h;
        let adjusted = ih.lu().solve(&rg).unwrap_or(rg);
        let sc = jg.transpose() * adjusted;
        for c in 0..q {
            score[(g, c)] = sc[c];
        }
    }
    let meat = score.transpose() * &score;
    let g = n_groups as f64;
    bread * meat * bread * ((g - 1.0) / g)
}

/// Two-step estimation: parameters fitted before on independent data move these
/// estimates by `d theta = -(J^T J)^-1 J^T S d psi` (`S = d r / d psi`), so their
/// covariance `V` adds `G V G^T` with `G = (J^T J)^-1 J^T S` (in the scaled coordinates:
/// `bread J_s^T S`); no cross term, the data are independent. The share and the number
/// of given parameters, or `None` when there are none (or their share is not finite).
fn given_share<P: LeastSquares>(
    problem: &P,
    fit: &LocalFit,
    bread: &DMatrix<f64>,
    scaled: &DMatrix<f64>,
) -> Option<(DMatrix<f64>, usize)> {
    let given = problem.given_sensitivity(&fit.values)?;
    if given.jacobian.nrows() != scaled.nrows() {
        return None;
    }
    let g = bread * scaled.transpose() * &given.jacobian;
    let extra = &g * &given.covariance * g.transpose();
    extra
        .iter()
        .all(|v| v.is_finite())
        .then(|| (extra, given.covariance.nrows()))
}

/// Pairs of free parameters correlated beyond [`CORRELATION_FLAG`].
fn correlation_flags(layout: &ParameterLayout, correlation: &[Vec<f64>]) -> Vec<Flag> {
    let names = FreeNames(layout);
    let mut flags = Vec::new();
    for (a, row) in correlation.iter().enumerate() {
        for (b, &c) in row.iter().enumerate().skip(a + 1) {
            if c.abs() > CORRELATION_FLAG {
                let pair = names.of(&[a, b]);
                flags.push(Flag {
                    message: format!(
                        "{} and {} are correlated ({c:+.3}): the data trade one against the \
                         other along a flat valley",
                        pair[0], pair[1]
                    ),
                    parameters: pair,
                    kind: FlagKind::HighCorrelation,
                });
            }
        }
    }
    flags
}

/// Internal coordinate beyond which a logistic-transformed parameter counts as sitting on
/// a bound of its range: at `|theta| = 9` it is within 1.2e-4 of the range's width from
/// the bound, where the transform's derivative has fallen ten thousandfold.
pub const AT_BOUND_THETA: f64 = 9.0;

/// Per free parameter: a large relative standard error ([`RELATIVE_SE_FLAG`]), no
/// standard error although it has an effect, or a place on a bound ([`AT_BOUND_THETA`]).
fn parameter_flags(
    layout: &ParameterLayout,
    fit: &LocalFit,
    u: &Uncertainty,
    dead: &[usize],
    dof: usize,
) -> Vec<Flag> {
    let params = layout.parameters();
    let mut flags = Vec::new();
    for (a, &k) in layout.free().iter().enumerate() {
        let x = fit.values[k];
        let name = &params[k].name;
        if let Some(se) = u.stderr[k] {
            if x != 0.0 && se / x.abs() > RELATIVE_SE_FLAG {
                flags.push(Flag {
                    parameters: vec![name.clone()],
                    kind: FlagKind::LargeUncertainty,
                    message: format!(
                        "{name} = {} has a relative standard error of {:.0} %",
                        sig(x),
                        100.0 * se / x.abs()
                    ),
                });
            }
        } else if !dead.contains(&a) && dof > 0 {
            flags.push(Flag {
                parameters: vec![name.clone()],
                kind: FlagKind::NearSingular,
                message: format!("{name} is not determined by these data (no standard error)"),
            });
        }
        if let Transform::Logistic { .. } | Transform::LogLogistic { .. } = params[k].transform {
            if fit.theta[a].abs() > AT_BOUND_THETA {
                let (lo, hi) = params[k].transform.bounds();
                flags.push(Flag {
                    parameters: vec![name.clone()],
                    kind: FlagKind::AtBound,
                    message: format!(
                        "{name} = {} sits on a bound of its allowed range ({lo}, {hi})",
                        sig(x)
                    ),
                });
            }
        }
    }
    flags
}

/// A number with 4 significant digits for messages.
pub(crate) fn sig(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = (3 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::lsq::{Fitter, GivenSensitivity};
    use crate::fit::params::Parameter;

    /// Straight line y = c0 + c1 x: the covariance is known in closed form.
    struct Line {
        x: Vec<f64>,
        y: Vec<f64>,
    }
    impl LeastSquares for Line {
        type Workspace = ();
        fn n_residuals(&self) -> usize {
            self.x.len()
        }
        fn workspace(&self) {}
        fn residuals(&self, v: &[f64], _: &mut (), out: &mut [f64]) -> Result<(), String> {
            for ((o, x), y) in out.iter_mut().zip(&self.x).zip(&self.y) {
                *o = v[0] + v[1] * x - y;
            }
            Ok(())
        }
    }

    #[test]
    fn linear_regression_standard_errors_are_the_textbook_ones() {
        let x: Vec<f64> = (0..12).map(|i| i as f64).collect();
        let noise = [
            0.3, -0.2, 0.1, 0.4, -0.5, 0.2, -0.1, 0.0, 0.3, -0.3, 0.1, -0.2,
        ];
        let y: Vec<f64> = x
            .iter()
            .zip(noise)
            .map(|(x, e)| 1.0 + 2.0 * x + e)
            .collect();
        let problem = Line { x: x.clone(), y };
        let layout = ParameterLayout::new(vec![
            Parameter::new("c0", "-", "", Transform::Identity, 0.0, (-1.0, 1.0)),
            Parameter::new("c1", "-", "", Transform::Identity, 0.0, (-1.0, 1.0)),
        ])
        .unwrap();
        let out = Fitter::default().fit(&problem, &layout, &[], None);
        let u = analyse(&problem, &layout, out.best(), CovarianceKind::Auto).unwrap();
        let n = x.len() as f64;
        let xm = x.iter().sum::<f64>() / n;
        let sxx: f64 = x.iter().map(|v| (v - xm).powi(2)).sum();
        let s2 = out.best().ssr / (n - 2.0);
        let se_slope = (s2 / sxx).sqrt();
        let se_icpt = (s2 * (1.0 / n + xm * xm / sxx)).sqrt();
        assert!((u.stderr[1].unwrap() - se_slope).abs() < 1e-6 * se_slope);
        assert!((u.stderr[0].unwrap() - se_icpt).abs() < 1e-6 * se_icpt);
        let corr = -xm / (sxx / n + xm * xm).sqrt();
        assert!((u.correlation[0][1] - corr).abs() < 1e-6);
        assert_eq!(u.dof, 10);
        assert!(u.flags.is_empty(), "{:?}", u.flags);
    }

    #[test]
    fn given_parameters_add_their_uncertainty_as_in_two_step_estimation() {
        // y = c x + psi z with psi taken as given (psi0 = 0.5, variance v) from another
        // fit: c^ = x'(y - psi0 z) / x'x, so d c^/d psi = -x'z / x'x and
        // var(c^) = s^2 / x'x + (x'z / x'x)^2 v.
        struct Given {
            x: Vec<f64>,
            z: Vec<f64>,
            y: Vec<f64>,
            psi_variance: f64,
        }
        impl LeastSquares for Given {
            type Workspace = ();
            fn n_residuals(&self) -> usize {
                self.x.len()
            }
            fn workspace(&self) {}
            fn residuals(&self, v: &[f64], _: &mut (), out: &mut [f64]) -> Result<(), String> {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = v[0] * self.x[i] + 0.5 * self.z[i] - self.y[i];
                }
                Ok(())
            }
            fn given_sensitivity(&self, _: &[f64]) -> Option<GivenSensitivity> {
                Some(GivenSensitivity {
                    jacobian: DMatrix::from_fn(self.z.len(), 1, |i, _| self.z[i]),
                    covariance: DMatrix::from_element(1, 1, self.psi_variance),
                })
            }
        }
        let x: Vec<f64> = (1..=10).map(|i| i as f64).collect();
        let z: Vec<f64> = x.iter().map(|v| (0.7 * v).cos() + 0.3 * v).collect();
        let noise = [0.2, -0.1, 0.3, -0.3, 0.1, 0.0, -0.2, 0.2, -0.1, 0.1];
        let y: Vec<f64> = (0..10)
            .map(|i| 1.5 * x[i] + 0.5 * z[i] + noise[i])
            .collect();
        let layout = ParameterLayout::new(vec![Parameter::new(
            "c",
            "-",
            "",
            Transform::Identity,
            0.0,
            (-1.0, 1.0),
        )])
        .unwrap();
        let xx: f64 = x.iter().map(|v| v * v).sum();
        let xz: f64 = x.iter().zip(&z).map(|(a, b)| a * b).sum();
        for v in [0.0, 0.01, 0.3] {
            let problem = Given {
                x: x.clone(),
                z: z.clone(),
                y: y.clone(),
                psi_variance: v,
            };
            let out = Fitter::default().fit(&problem, &layout, &[], None);
            let u = analyse(&problem, &layout, out.best(), CovarianceKind::Classical).unwrap();
            let s2 = out.best().ssr / 9.0;
            let expected = (s2 / xx + (xz / xx).powi(2) * v).sqrt();
            let se = u.stderr[0].unwrap();
            assert!(
                (se - expected).abs() < 1e-6 * expected,
                "v {v}: {se} vs {expected}"
            );
            assert_eq!(u.given_parameters, 1);
            let own = u.stderr_own_data[0].unwrap();
            assert!((own - (s2 / xx).sqrt()).abs() < 1e-6 * own, "{own}");
        }
    }

    #[test]
    fn unidentifiable_combinations_are_flagged() {
        // y = (c0 + c1) x: only the sum is determined.
        struct Sum(Vec<f64>);
        impl LeastSquares for Sum {
            type Workspace = ();
            fn n_residuals(&self) -> usize {
                self.0.len()
            }
            fn workspace(&self) {}
            fn residuals(&self, v: &[f64], _: &mut (), out: &mut [f64]) -> Result<(), String> {
                for (o, x) in out.iter_mut().zip(&self.0) {
                    *o = (v[0] + v[1]) * x - 3.0 * x - 0.01 * x.sin();
                }
                Ok(())
            }
        }
        let problem = Sum((1..10).map(|i| i as f64).collect());
        let layout = ParameterLayout::new(vec![
            Parameter::new("c0", "-", "", Transform::Identity, 1.0, (0.0, 2.0)),
            Parameter::new("c1", "-", "", Transform::Identity, 1.0, (0.0, 2.0)),
        ])
        .unwrap();
        let fit = Fitter::default().local(&problem, &layout, 0, &[1.0, 1.0]);
        let u = analyse(&problem, &layout, &fit, CovarianceKind::Auto).unwrap();
        assert!(
            u.flags.iter().any(|f| f.kind == FlagKind::NearSingular),
            "{:?}",
            u.flags
        );
        assert!(u.stderr.iter().all(|s| s.is_none()), "{:?}", u.stderr);
    }
}
