//! # The one-size-fraction method: first-order rates (D4) and BII breakage (D7)
//!
//! For each test of a mono-sized feed (class `j`, the coarsest class holding material):
//!
//! - **First-order plot (D4).** `ln w_j(t)` against `t` is a straight line of slope
//!   `-S_j` if breakage is first order. The rate is the least-squares slope over the feed
//!   and every ground product in which the class still holds at least
//!   [`OneSizeSettings::min_fraction`] of the sample (below that, weighing errors dominate
//!   the logarithm), with its standard error; the intercept is free, so the feed analysis
//!   counts as one noisy point like the others. A quadratic term tests for curvature: a
//!   significant one that moves the line by more than [`CURVATURE_FLAG`] in `ln w` is
//!   flagged, upward (rates slow down: fines cushioning or a strength distribution,
//!   docs/theory.md §6) or downward.
//! - **BII (D7).** `B_ij = ln[(1 - P_i(0)) / (1 - P_i(t))] / ln[(1 - P_{j+1}(0)) /
//!   (1 - P_{j+1}(t))]` from the short-time products, where `P_i` passes the top of class
//!   `i`. With several short times the estimate is the least-squares slope of numerator
//!   against denominator through the origin, with its standard error. "Short" means
//!   between 3 % and 50 % of the feed class broken ([`OneSizeSettings::bii_broken`]); if
//!   no product qualifies the earliest one is used with a warning. D7 is exact in the
//!   limit of short times; at longer times secondary breakage of daughters that break
//!   faster than the parent biases B upwards (the back-calculation has no such bias).
//!
//! Then D5 is regressed on the rate estimates and D6 on the B estimates (both in log
//! space: relative errors, since sieving errors are relative) with the same
//! Levenberg-Marquardt fitter and uncertainty analysis as the back-calculation
//! ([`crate::fit::lsq`], [`crate::fit::uncertainty`]).
//!
//! ## References
//! - Austin, L.G., Bhatia, V.K. (1971/72). Experimental methods for grinding studies in
//!   laboratory mills. Powder Technol. 5, 261-266.
//! - Austin, L.G., Klimpel, R.R., Luckie, P.T. (1984). Process Engineering of Size
//!   Reduction: Ball Milling. SME, New York.

use crate::fit::data::{FitData, FitError};
use crate::fit::lsq::LeastSquares;
use crate::fit::uncertainty::{Flag, FlagKind};
use crate::pbm::breakage::AustinBreakage;
use crate::pbm::selection::{AustinSelection, SizeConvention};
use crate::sizes::{fmt_size, SizeClasses};
use crate::stats::student_t_two_sided;
use serde::Serialize;

/// Change of `ln w` at the last used time that a significant curvature must reach before
/// a first-order plot is flagged as curved (0.1: a 10 % departure of the fraction).
pub const CURVATURE_FLAG: f64 = 0.1;

/// Confidence of the two-sided t tests on a first-order plot (D4): its slope counts as
/// breakage, and its curvature as real, only when the coefficient exceeds its standard
/// error times Student's factor at this confidence.
pub const FIRST_ORDER_TEST_CONFIDENCE: f64 = 0.95;

/// Share of a mono-sized feed lying above its declared class beyond which the analysis
/// notes it (0.5 %: more than a sieving error; the first-order plot then treats the
/// declared class as the top class).
pub const OVERSIZE_NOTE: f64 = 0.005;

/// The start of a D5 regression takes the log-log slope of the rates up to the fastest
/// class as `alpha` only when it exceeds this; a flatter or falling line (rates that do
/// not grow with size, or a single class) starts from `alpha = 1` through the fastest
/// class instead.
pub const MIN_START_ALPHA: f64 = 0.05;

/// Settings of the one-size-fraction analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneSizeSettings {
    /// Smallest fraction of the sample the feed class may hold for a point to enter the
    /// first-order plot [-] (default 0.01).
    pub min_fraction: f64,
    /// Range of the broken share of the feed class `1 - w_j(t)/w_j(0)` that counts as a
    /// short-time product for BII (default 0.03-0.50: enough breakage to measure, little
    /// enough secondary breakage of the daughters that D7 holds).
    pub bii_broken: (f64, f64),
}

impl Default for OneSizeSettings {
    fn default() -> Self {
        Self {
            min_fraction: 0.01,
            bii_broken: (0.03, 0.50),
        }
    }
}

/// The curvature test of a first-order plot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Curvature {
    /// Quadratic coefficient of `ln w_j = c0 + c1 t + c2 t^2` [1/min^2].
    pub c2: f64,
    /// Its standard error [1/min^2].
    pub c2_stderr: f64,
    /// Departure from the straight line at the last used time, `|c2| t^2` [-].
    pub departure: f64,
    /// Whether the curvature is significant (95 %) and larger than [`CURVATURE_FLAG`].
    pub flagged: bool,
}

/// A first-order plot and its rate (D4).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FirstOrder {
    /// Test id.
    pub test: String,
    /// Index of the feed class.
    pub feed_class: usize,
    /// Label of the feed class (e.g. `-2.36+1.70`).
    pub class_label: String,
    /// Representative size of the class in D5 \[mm\] (per the size convention).
    pub size_mm: f64,
    /// Selection rate `S_j` [1/min].
    pub rate_per_min: f64,
    /// Its standard error [1/min].
    pub rate_stderr: Option<f64>,
    /// Intercept of the line, `ln w_j(0)` fitted [-].
    pub intercept: f64,
    /// `(t \[min\], ln(w_j(t) / w_j(0)))` of the feed and every ground product (w > 0).
    pub points: Vec<(f64, f64)>,
    /// Which of `points` entered the fit.
    pub used: Vec<bool>,
    /// Curvature test (needs at least 4 used points).
    pub curvature: Option<Curvature>,
}

/// One BII estimate `B_ij`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BiiPoint {
    /// Daughter class `i`.
    pub class: usize,
    /// Size ratio `s_{i-1} / s_j` of D6 (top of the daughter class over the parent's
    /// lower sieve) [-].
    pub size_ratio: f64,
    /// Daughter size `s_{i-1}` \[mm\].
    pub size_mm: f64,
    /// The estimate `B_ij` [-].
    pub b: f64,
    /// Its standard error, with several short times [-].
    pub stderr: Option<f64>,
}

/// BII estimates of one feed class.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BiiEstimate {
    /// Test id.
    pub test: String,
    /// Parent (feed) class `j`.
    pub feed_class: usize,
    /// Parent's lower sieve `s_j` \[mm\].
    pub parent_sieve_mm: f64,
    /// Times used \[min\].
    pub times_used: Vec<f64>,
    /// `B_ij` for every daughter class below the parent's next one (`B_{j+1,j} = 1` by
    /// definition is left out).
    pub points: Vec<BiiPoint>,
}

/// The one-size-fraction analysis of a dataset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OneSizeAnalysis {
    /// First-order plots, one per mono-sized test.
    pub first_order: Vec<FirstOrder>,
    /// BII estimates, one per mono-sized test.
    pub bii: Vec<BiiEstimate>,
    /// Flags raised by the analysis (curved plots).
    pub flags: Vec<Flag>,
    /// Notes (e.g. BII from a long time).
    pub notes: Vec<String>,
}

impl OneSizeAnalysis {
    /// Whether the rate estimates show a maximum: some coarser feed class breaks slower
    /// than a finer one, so the D5 maximum lies inside the tested sizes.
    pub fn shows_rate_maximum(&self) -> bool {
        let mut by_size: Vec<(f64, f64)> = self
            .first_order
            .iter()
            .map(|f| (f.size_mm, f.rate_per_min))
            .collect();
        by_size.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (imax, _) = by_size
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |acc, (k, p)| {
                if p.1 > acc.1 {
                    (k, p.1)
                } else {
                    acc
                }
            });
        by_size.len() >= 2 && imax + 1 < by_size.len()
    }
}

/// Least squares of `y` on polynomial terms in `x` (degree 1 or 2): coefficients, their
/// standard errors (None without degrees of freedom) and the residual variance.
fn polyfit(x: &[f64], y: &[f64], degree: usize) -> Option<(Vec<f64>, Vec<Option<f64>>)> {
    let n = x.len();
    let p = degree + 1;
    if n < p {
        return None;
    }
    let a = nalgebra::DMatrix::from_fn(n, p, |i, k| x[i].powi(k as i32));
    let b = nalgebra::DVector::from_column_slice(y);
    let ata = a.transpose() * &a;
    let inv = ata.clone().try_inverse()?;
    let coef = &inv * a.transpose() * &b;
    let resid = &b - &a * &coef;
    let dof = n - p;
    let se = (0..p)
        .map(|k| {
            (dof > 0).then(|| {
                (resid.norm_squared() / dof as f64 * inv[(k, k)])
                    .max(0.0)
                    .sqrt()
            })
        })
        .collect();
    Some((coef.iter().copied().collect(), se))
}

/// The first-order plot of test `k` (feed class `j`).
fn first_order(
    data: &FitData,
    k: usize,
    j: usize,
    convention: SizeConvention,
    settings: &OneSizeSettings,
) -> Result<(FirstOrder, Option<Flag>), FitError> {
    let t = &data.tests[k];
    let classes = data.classes(k);
    let w0 = t.feed[j];
    let label = classes.label(j);
    let err = |message: String| FitError::Test {
        file: data.source.clone(),
        test: t.id.clone(),
        message,
    };
    if w0 <= 0.0 {
        return Err(err(format!(
            "the feed holds nothing in its declared class {label} mm"
        )));
    }
    let mut points = vec![(0.0, 0.0)];
    let mut used = vec![true];
    for (l, &time) in t.times_min.iter().enumerate() {
        let w = t.observed[l][j];
        if w > 0.0 {
            points.push((time, (w / w0).ln()));
            used.push(w >= settings.min_fraction);
        }
    }
    let (x, y): (Vec<f64>, Vec<f64>) = points
        .iter()
        .zip(&used)
        .filter(|(_, &u)| u)
        .map(|(p, _)| *p)
        .unzip();
    if x.len() < 3 {
        return Err(err(format!(
            "too few times for a first-order plot of class {label} mm: {} ground product(s) \
             in which the class still holds at least {:.1} % of the sample (a rate with a \
             standard error needs 2); add shorter grinding times",
            x.len() - 1,
            100.0 * settings.min_fraction
        )));
    }
    let (coef, se) = polyfit(&x, &y, 1).ok_or_else(|| err("singular first-order fit".into()))?;
    let rate = -coef[1];
    let significant = se[1].is_some_and(|s| {
        rate > student_t_two_sided(FIRST_ORDER_TEST_CONFIDENCE, (x.len() - 2) as f64) * s
    });
    if rate.is_nan() || rate <= 0.0 || !significant {
        return Err(err(format!(
            "shows no breakage of its feed class {label} mm: the first-order slope is {:.4} \
             1/min{}",
            rate,
            se[1].map_or(String::new(), |s| format!(" +- {s:.4}"))
        )));
    }
    let mut curvature = None;
    let mut flag = None;
    if x.len() >= 4 {
        if let Some((c, s)) = polyfit(&x, &y, 2) {
            if let Some(c2_se) = s[2] {
                let t_last = x.iter().copied().fold(0.0, f64::max);
                let departure = c[2].abs() * t_last * t_last;
                let sig = c[2].abs()
                    > student_t_two_sided(FIRST_ORDER_TEST_CONFIDENCE, (x.len() - 3) as f64)
                        * c2_se;
                let flagged = sig && departure > CURVATURE_FLAG;
                curvature = Some(Curvature {
                    c2: c[2],
                    c2_stderr: c2_se,
                    departure,
                    flagged,
                });
                if flagged {
                    flag = Some(Flag {
                        parameters: vec![],
                        kind: FlagKind::NotFirstOrder,
                        message: format!(
                            "test '{}': the first-order plot of class {label} mm curves {} \
                             (ln w departs from the line by {:.2} at {} min): {}",
                            t.id,
                            if c[2] > 0.0 { "upward" } else { "downward" },
                            departure,
                            t_last,
                            if c[2] > 0.0 {
                                "breakage slows down as grinding proceeds, the signature of \
                                 fines cushioning or of a strength distribution (docs/theory.md §6)"
                            } else {
                                "breakage accelerates, which first-order kinetics cannot \
                                 describe (check the times and the feed)"
                            }
                        ),
                    });
                }
            }
        }
    }
    Ok((
        FirstOrder {
            test: t.id.clone(),
            feed_class: j,
            class_label: label,
            size_mm: convention.size_mm(classes, j),
            rate_per_min: rate,
            rate_stderr: se[1],
            intercept: coef[0],
            points,
            used,
            curvature,
        },
        flag,
    ))
}

/// BII estimates (D7) of test `k` (feed class `j`).
fn bii(
    data: &FitData,
    k: usize,
    j: usize,
    settings: &OneSizeSettings,
) -> Result<(BiiEstimate, Option<String>), FitError> {
    let t = &data.tests[k];
    let classes = data.classes(k);
    let retained0 = classes.cumulative_retained(&t.feed);
    let retained: Vec<Vec<f64>> = t
        .observed
        .iter()
        .map(|w| classes.cumulative_retained(w))
        .collect();
    let broken: Vec<f64> = retained.iter().map(|r| 1.0 - r[j] / retained0[j]).collect();
    let (lo, hi) = settings.bii_broken;
    let mut use_t: Vec<usize> = (0..t.n_times())
        .filter(|&l| broken[l] >= lo && broken[l] <= hi)
        .collect();
    let mut note = None;
    if use_t.is_empty() {
        let first = (0..t.n_times())
            .find(|&l| broken[l] >= lo)
            .ok_or_else(|| FitError::Test {
                file: data.source.clone(),
                test: t.id.clone(),
                message: format!(
                "shows no breakage of its feed class {} mm for BII: at most {:.1} % of it broke",
                classes.label(j),
                100.0 * broken.iter().copied().fold(0.0, f64::max)
            ),
            })?;
        note = Some(format!(
            "test '{}': no product with {:.0}-{:.0} % of the feed class broken; BII uses t = {} \
             min, where {:.0} % broke, so secondary breakage may bias B at fine sizes",
            t.id,
            100.0 * lo,
            100.0 * hi,
            t.times_min[first],
            100.0 * broken[first]
        ));
        use_t.push(first);
    }
    let den: Vec<f64> = use_t
        .iter()
        .map(|&l| (retained0[j] / retained[l][j]).ln())
        .collect();
    let s = classes.sieves_mm();
    let mut points = Vec::new();
    // Daughter class i (j+2 .. pan): its top is sieve i-1.
    for i in j + 2..classes.n_classes() {
        let top = i - 1;
        let num: Vec<f64> = use_t
            .iter()
            .map(|&l| (retained0[top] / retained[l][top]).ln())
            .collect();
        if num.iter().any(|v| !v.is_finite()) {
            continue;
        }
        let sdd: f64 = den.iter().map(|d| d * d).sum();
        let b = num.iter().zip(&den).map(|(n, d)| n * d).sum::<f64>() / sdd;
        let stderr = (use_t.len() >= 2).then(|| {
            let ssr: f64 = num.iter().zip(&den).map(|(n, d)| (n - b * d).powi(2)).sum();
            (ssr / (use_t.len() - 1) as f64 / sdd).sqrt()
        });
        points.push(BiiPoint {
            class: i,
            size_ratio: s[top] / s[j],
            size_mm: s[top],
            b,
            stderr,
        });
    }
    Ok((
        BiiEstimate {
            test: t.id.clone(),
            feed_class: j,
            parent_sieve_mm: s[j],
            times_used: use_t.iter().map(|&l| t.times_min[l]).collect(),
            points,
        },
        note,
    ))
}

/// The one-size-fraction analysis of every mono-sized test of `data`. Errors if no test
/// has a mono-sized feed, or if a mono-sized test has too few times or no breakage.
pub fn analyse(
    data: &FitData,
    convention: SizeConvention,
    settings: &OneSizeSettings,
) -> Result<OneSizeAnalysis, FitError> {
    let mono: Vec<(usize, usize)> = data
        .tests
        .iter()
        .enumerate()
        .filter_map(|(k, t)| t.feed_class.map(|j| (k, j)))
        .collect();
    if mono.is_empty() {
        return Err(FitError::NoMonoSizedFeeds {
            file: data.source.clone(),
        });
    }
    let mut out = OneSizeAnalysis {
        first_order: Vec::new(),
        bii: Vec::new(),
        flags: Vec::new(),
        notes: Vec::new(),
    };
    for (k, j) in mono {
        let t = &data.tests[k];
        let above: f64 = t.feed[..j].iter().sum();
        if above > OVERSIZE_NOTE {
            out.notes.push(format!(
                "test '{}': {:.2} % of the feed lies above its declared class; the first-order \
                 plot treats class {} as the top class",
                t.id,
                100.0 * above,
                data.classes(k).label(j)
            ));
        }
        let (fo, flag) = first_order(data, k, j, convention, settings)?;
        out.first_order.push(fo);
        out.flags.extend(flag);
        let (b, note) = bii(data, k, j, settings)?;
        out.bii.push(b);
        out.notes.extend(note);
    }
    Ok(out)
}

/// Regression of D5 on first-order rates: residuals `ln S_obs - ln S_D5(x)`.
#[derive(Debug, Clone, PartialEq)]
pub struct SelectionRegression {
    /// Representative sizes \[mm\].
    pub sizes_mm: Vec<f64>,
    /// Rates [1/min].
    pub rates_per_min: Vec<f64>,
    /// Fit the full D5 (4 parameters) or the power law (2).
    pub full: bool,
}

impl SelectionRegression {
    /// The regression on the first-order rates of `analysis`.
    pub fn from_analysis(analysis: &OneSizeAnalysis, full: bool) -> Self {
        Self {
            sizes_mm: analysis.first_order.iter().map(|f| f.size_mm).collect(),
            rates_per_min: analysis
                .first_order
                .iter()
                .map(|f| f.rate_per_min)
                .collect(),
            full,
        }
    }

    /// The D5 function of natural values `v` (`a, alpha[, mu, lambda]`).
    pub fn selection(&self, v: &[f64]) -> AustinSelection {
        if self.full {
            AustinSelection::with_maximum(v[0], v[1], v[2], v[3])
        } else {
            AustinSelection::power_law(v[0], v[1])
        }
    }

    /// A start: the power law through the classes up to the fastest one (log-log line),
    /// and for the full form `mu` just above the fastest class.
    pub fn initial_guess(&self) -> Vec<f64> {
        let mut pts: Vec<(f64, f64)> = self
            .sizes_mm
            .iter()
            .zip(&self.rates_per_min)
            .map(|(&x, &s)| (x, s))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let imax = (0..pts.len())
            .max_by(|&a, &b| pts[a].1.total_cmp(&pts[b].1))
            .unwrap_or(0);
        let normal = &pts[..=imax.max(1).min(pts.len() - 1)];
        let x: Vec<f64> = normal.iter().map(|p| p.0.ln()).collect();
        let y: Vec<f64> = normal.iter().map(|p| p.1.ln()).collect();
        let (a, alpha) = match polyfit(&x, &y, 1) {
            Some((c, _)) if c[1] > MIN_START_ALPHA => (c[0].exp(), c[1]),
            _ => (pts[imax].1 / pts[imax].0, 1.0),
        };
        if self.full {
            let xm = pts[imax].0;
            vec![a, alpha.min(3.0), 1.3 * xm, 3.0_f64.max(alpha + 1.0)]
        } else {
            vec![a, alpha]
        }
    }
}

impl LeastSquares for SelectionRegression {
    type Workspace = ();

    fn n_residuals(&self) -> usize {
        self.sizes_mm.len()
    }

    fn workspace(&self) {}

    fn residuals(&self, v: &[f64], _: &mut (), out: &mut [f64]) -> Result<(), String> {
        let s = self.selection(v);
        s.validate().map_err(|e| e.to_string())?;
        for ((o, &x), &obs) in out.iter_mut().zip(&self.sizes_mm).zip(&self.rates_per_min) {
            *o = obs.ln() - s.rate_at(x).ln();
        }
        Ok(())
    }
}

/// One observation of the D6 regression.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BreakageObservation {
    /// `s_{i-1} / s_j` [-].
    pub size_ratio: f64,
    /// Parent's lower sieve `s_j` \[mm\] (for `Phi_j` when `delta != 0`).
    pub parent_sieve_mm: f64,
    /// Estimated `B_ij` [-] (> 0).
    pub b: f64,
}

/// Regression of D6 on BII estimates: residuals `ln B_obs - ln B_D6`.
#[derive(Debug, Clone, PartialEq)]
pub struct BreakageRegression {
    /// Observations (positive estimates only).
    pub points: Vec<BreakageObservation>,
    /// The coarsest sieve `s_1` that `Phi_j` is referred to \[mm\].
    pub reference_sieve_mm: f64,
}

impl BreakageRegression {
    /// Smallest BII estimate kept (log residuals need positive values; below this the
    /// estimate is noise).
    pub const MIN_B: f64 = 1e-4;

    /// The regression on the BII estimates of `estimates` (one test or several).
    pub fn from_estimates<'a>(
        estimates: impl IntoIterator<Item = &'a BiiEstimate>,
        reference: &SizeClasses,
    ) -> Self {
        let points = estimates
            .into_iter()
            .flat_map(|e| {
                e.points
                    .iter()
                    .filter(|p| p.b >= Self::MIN_B)
                    .map(|p| BreakageObservation {
                        size_ratio: p.size_ratio,
                        parent_sieve_mm: e.parent_sieve_mm,
                        b: p.b,
                    })
            })
            .collect();
        Self {
            points,
            reference_sieve_mm: reference.sieves_mm()[0],
        }
    }

    /// D6 of natural values `phi, gamma, beta, delta`.
    pub fn breakage(v: &[f64]) -> AustinBreakage {
        AustinBreakage {
            phi: v[0],
            gamma: v[1],
            beta: v[2],
            delta: v[3],
        }
    }
}

impl LeastSquares for BreakageRegression {
    type Workspace = ();

    fn n_residuals(&self) -> usize {
        self.points.len()
    }

    fn workspace(&self) {}

    fn residuals(&self, v: &[f64], _: &mut (), out: &mut [f64]) -> Result<(), String> {
        let b = Self::breakage(v);
        b.validate().map_err(|e| e.to_string())?;
        crate::fit::model::check_branch_order(&b).map_err(|e| e.to_string())?;
        for (o, p) in out.iter_mut().zip(&self.points) {
            let phi_j = b.phi_for(p.parent_sieve_mm, self.reference_sieve_mm);
            if !(0.0..=1.0).contains(&phi_j) {
                return Err(format!(
                    "Phi_j = {phi_j:.4} outside [0, 1] for the parent on {} mm",
                    fmt_size(p.parent_sieve_mm)
                ));
            }
            *o = p.b.ln() - b.cumulative_at(p.size_ratio, phi_j).ln();
        }
        Ok(())
    }
}
