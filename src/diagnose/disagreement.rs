//! # Where model and measurement disagree: residual maps, the noise, and the worst regions
//!
//! - **Residual map.** For every test, time and sieve: measured minus predicted cumulative
//!   % passing ([`TestMap::residual_pct`]) and the same on the noise scale
//!   ([`TestMap::z`]).
//! - **The noise** ([`NoiseEstimate`]): the relative standard deviation `sigma` of a
//!   screen's retained fraction, the unit of the D8 residual `(F - R) / sqrt(R^2 +
//!   floor^2)`. Given by the user (`--noise-pct`, the sieving CV), or estimated from the
//!   data without replicates and without trusting the model: along the grinding times of
//!   every (test, screen), each interior D8 residual is compared with the straight line
//!   through its two neighbours in `ln t` (the Gasser-Sroka-Jennen-Steinmetz
//!   pseudo-residuals, Gasser et al. 1986). A model's misfit is a smooth function of time,
//!   which the local line removes; the errors of different sieve analyses are independent,
//!   which the local line keeps. Time, not size, is the direction used because the
//!   screens of one analysis are tied by its normalisation to the sample total.
//! - **Test against the noise.** The model's residual variance `s^2 = sum r^2 / (n - p)`
//!   over `sigma^2` ([`Disagreement::variance_ratio`]), with an F test (the
//!   pseudo-residuals are correlated in pairs, so they count as half their number of
//!   degrees of freedom).
//! - **Regions in words.** Each test's sieves below its feed are split into coarse,
//!   middle and fine thirds, its times into short (<= 2 min), medium (<= 10 min) and long;
//!   a region's statistic sums its per-analysis mean z over the analyses and divides by
//!   the square root of their number, which assumes the worst (perfect) correlation of
//!   cumulative passing across the sieves of one analysis. Regions beyond
//!   [`REGION_Z`] are listed, worst first, as "coarse sieves at long times: breakage
//!   over-predicted by up to 6 % passing".
//!
//! Reference: Gasser, T., Sroka, L., Jennen-Steinmetz, C. (1986). Residual variance and
//! residual pattern in nonlinear regression. Biometrika 73, 625-633.

use crate::fit::data::FitData;
use crate::fit::model::Predictions;
use crate::fit::objective::Objective;
use crate::sizes::fmt_size;
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

/// |z| of a region beyond which it is reported as a disagreement.
pub const REGION_Z: f64 = 3.0;

/// Level of the test of a model's residuals against the noise.
pub const NOISE_TEST_LEVEL: f64 = 0.01;

/// Where the noise level comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseSource {
    /// Given by the user (`--noise-pct`).
    User,
    /// Estimated from the data by pseudo-residuals along time (see the module docs).
    PseudoResiduals,
}

/// The measurement noise.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseEstimate {
    /// Relative standard deviation of a screen's retained fraction (D8 residual unit) [-].
    pub relative_sd: f64,
    /// Where it comes from.
    pub source: NoiseSource,
    /// Pseudo-residuals behind the estimate (0 if given).
    pub n_pseudo_residuals: usize,
}

/// One test's residual map.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TestMap {
    /// The group the test belongs to (the ore, or `blends`).
    pub group: String,
    /// Test id.
    pub test: String,
    /// Grinding times \[min\] (columns).
    pub times_min: Vec<f64>,
    /// Sieves \[mm\] (rows).
    pub sieves_mm: Vec<f64>,
    /// Measured minus predicted cumulative passing [% passing], `[sieve][time]`; NaN
    /// where not fitted (above the feed, weight 0).
    pub residual_pct: Vec<Vec<f64>>,
    /// The same over its noise standard deviation [-].
    pub z: Vec<Vec<f64>>,
    /// RMSE of cumulative % passing of the test [%].
    pub rmse_pct: Option<f64>,
}

/// A region of a test's residual map that departs from the noise.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Region {
    /// Group (ore or `blends`).
    pub group: String,
    /// Test id.
    pub test: String,
    /// `coarse`, `middle` or `fine` sieves of the test.
    pub sizes: &'static str,
    /// `short`, `medium` or `long` times.
    pub times: &'static str,
    /// Sieve range \[mm\] (finest, coarsest).
    pub sieve_range_mm: (f64, f64),
    /// Time range \[min\].
    pub time_range_min: (f64, f64),
    /// The region's statistic (see the module docs) [-].
    pub z: f64,
    /// Largest |residual| of the region, with its sign [% passing].
    pub worst_residual_pct: f64,
    /// What it says.
    pub text: String,
}

/// Residual maps, the test against the noise and the worst regions of one model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Disagreement {
    /// Residual variance of the model over the noise variance, `s^2 / sigma^2` [-].
    pub variance_ratio: f64,
    /// p-value of that ratio under "the model is right and only noise remains".
    pub p_value: f64,
    /// Whether the residuals are consistent with the noise at [`NOISE_TEST_LEVEL`].
    pub consistent_with_noise: bool,
    /// RMSE of cumulative % passing over the RMSE the noise alone would leave at the
    /// same sieves and times (from [`passing_sd_pct`]) [-]: the yardstick of a
    /// gap closed to the noise (at most 1.5).
    pub passing_rmse_ratio: f64,
    /// Regions beyond [`REGION_Z`], worst first.
    pub regions: Vec<Region>,
    /// The maps, one per test.
    pub maps: Vec<TestMap>,
}

/// A model's predictions of one group of tests.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Group name (the ore, or `blends`).
    pub group: String,
    /// The tests.
    pub data: FitData,
    /// Predictions of every ground product.
    pub predictions: Predictions,
    /// Free parameters of the model of this group.
    pub n_free: usize,
}

/// The floor of D8's denominator of `objective` (the default for other objectives).
pub fn floor_of(objective: &Objective) -> f64 {
    match objective {
        Objective::RelativeRetained { floor } => *floor,
        Objective::AbsolutePassing => Objective::DEFAULT_FLOOR,
    }
}

/// Unweighted D8 residual of one screen.
fn d8(measured: f64, predicted: f64, floor: f64) -> f64 {
    (measured - predicted) / predicted.hypot(floor).max(1e-12)
}

/// Unweighted D8 residuals of every fitted screen of `panel`: `(test, screen, [per
/// time])`.
fn residual_series(panel: &Panel, floor: f64) -> Vec<(usize, usize, Vec<f64>)> {
    let mut out = Vec::new();
    for (k, t) in panel.data.tests.iter().enumerate() {
        for s in t.first_class..panel.data.classes(k).n_classes() {
            if t.weights[s] <= 0.0 {
                continue;
            }
            let series = (0..t.n_times())
                .map(|l| {
                    d8(
                        t.observed[l][s],
                        panel.predictions.fractions(k, l)[s],
                        floor,
                    )
                })
                .collect();
            out.push((k, s, series));
        }
    }
    out
}

/// Estimates the noise from `panels` (see the module docs).
pub fn estimate_noise(panels: &[Panel], objective: &Objective) -> NoiseEstimate {
    let floor = floor_of(objective);
    let mut sum = 0.0;
    let mut n = 0usize;
    for panel in panels {
        for (k, _, series) in residual_series(panel, floor) {
            let x: Vec<f64> = panel.data.tests[k]
                .times_min
                .iter()
                .map(|t| t.ln())
                .collect();
            for l in 1..series.len().saturating_sub(1) {
                let (x0, x1, x2) = (x[l - 1], x[l], x[l + 1]);
                let a = (x2 - x1) / (x2 - x0);
                let b = (x1 - x0) / (x2 - x0);
                let c2 = 1.0 / (a * a + b * b + 1.0);
                let e = a * series[l - 1] + b * series[l + 1] - series[l];
                sum += c2 * e * e;
                n += 1;
            }
        }
    }
    NoiseEstimate {
        relative_sd: if n > 0 {
            (sum / n as f64).sqrt()
        } else {
            f64::NAN
        },
        source: NoiseSource::PseudoResiduals,
        n_pseudo_residuals: n,
    }
}

/// Standard deviation [% passing] of the measured cumulative passing of sieve `s` under
/// D8's error model (each class from `first_class` on has a relative error `sigma` on
/// `sqrt(R^2 + floor^2)`), with the closure of the sample to its total:
/// `Var P = sigma^2 [(1 - P)^2 sum_below + P^2 sum_above] (R_i^2 + floor^2)`, `R` the
/// predicted class fractions `predicted`.
pub fn passing_sd_pct(
    predicted: &[f64],
    first_class: usize,
    s: usize,
    sigma: f64,
    floor: f64,
) -> f64 {
    let v = |i: usize| predicted[i] * predicted[i] + floor * floor;
    let below: f64 = (s + 1..predicted.len()).map(v).sum();
    let above: f64 = (first_class..=s).map(v).sum();
    let p: f64 = predicted[s + 1..].iter().sum();
    100.0 * sigma * ((1.0 - p).powi(2) * below + p * p * above).sqrt()
}

/// The residual maps, noise test and regions of the model whose predictions `panels`
/// hold, against `noise`.
pub fn disagreement(
    panels: &[Panel],
    noise: &NoiseEstimate,
    objective: &Objective,
) -> Disagreement {
    let floor = floor_of(objective);
    let sigma = noise.relative_sd;
    // Residual variance of the D8 residuals.
    let mut ssr = 0.0;
    let mut m = 0usize;
    let mut p = 0usize;
    for panel in panels {
        for (_, _, series) in residual_series(panel, floor) {
            ssr += series.iter().map(|r| r * r).sum::<f64>();
            m += series.len();
        }
        p += panel.n_free;
    }
    let dof = m.saturating_sub(p).max(1);
    let s2 = ssr / dof as f64;
    let variance_ratio = s2 / (sigma * sigma);
    let dof_noise = match noise.source {
        NoiseSource::User => 1e6,
        NoiseSource::PseudoResiduals => (noise.n_pseudo_residuals as f64 / 2.0).max(1.0),
    };
    let p_value = FisherSnedecor::new(dof as f64, dof_noise)
        .map(|d| 1.0 - d.cdf(variance_ratio))
        .unwrap_or(f64::NAN);
    let mut maps = Vec::new();
    let mut regions = Vec::new();
    let (mut all_squares, mut expected) = (0.0, 0.0);
    for panel in panels {
        for (k, t) in panel.data.tests.iter().enumerate() {
            let classes = panel.data.classes(k);
            let n_sieves = classes.n_sieves();
            let mut residual = vec![vec![f64::NAN; t.n_times()]; n_sieves];
            let mut z = vec![vec![f64::NAN; t.n_times()]; n_sieves];
            let mut squares = 0.0;
            let mut count = 0usize;
            for l in 0..t.n_times() {
                let pred = panel.predictions.fractions(k, l);
                let cm = classes.cumulative_passing(&t.observed[l]);
                let cp = classes.cumulative_passing(pred);
                for s in t.first_class..n_sieves {
                    if t.weights[s] <= 0.0 {
                        continue;
                    }
                    let r = 100.0 * (cm[s] - cp[s]);
                    let sd = passing_sd_pct(pred, t.first_class, s, sigma, floor);
                    residual[s][l] = r;
                    z[s][l] = r / sd.max(1e-9);
                    squares += r * r;
                    count += 1;
                    all_squares += r * r;
                    expected += sd * sd;
                }
            }
            regions.extend(test_regions(panel, k, &residual, &z));
            maps.push(TestMap {
                group: panel.group.clone(),
                test: t.id.clone(),
                times_min: t.times_min.clone(),
                sieves_mm: classes.sieves_mm().to_vec(),
                residual_pct: residual,
                z,
                rmse_pct: (count > 0).then(|| (squares / count as f64).sqrt()),
            });
        }
    }
    regions.sort_by(|a, b| b.z.abs().total_cmp(&a.z.abs()));
    Disagreement {
        variance_ratio,
        p_value,
        consistent_with_noise: p_value >= NOISE_TEST_LEVEL,
        passing_rmse_ratio: if expected > 0.0 {
            (all_squares / expected).sqrt()
        } else {
            f64::NAN
        },
        regions,
        maps,
    }
}

/// The regions of test `k` beyond [`REGION_Z`].
fn test_regions(panel: &Panel, k: usize, residual: &[Vec<f64>], z: &[Vec<f64>]) -> Vec<Region> {
    let t = &panel.data.tests[k];
    let classes = panel.data.classes(k);
    let sieves: Vec<usize> = (t.first_class..classes.n_sieves())
        .filter(|&s| t.weights[s] > 0.0)
        .collect();
    if sieves.is_empty() {
        return Vec::new();
    }
    let thirds = |v: &[usize]| -> Vec<Vec<usize>> {
        let n = v.len();
        let cut1 = n.div_ceil(3);
        let cut2 = (2 * n).div_ceil(3);
        vec![
            v[..cut1].to_vec(),
            v[cut1..cut2].to_vec(),
            v[cut2..].to_vec(),
        ]
    };
    let size_bands = thirds(&sieves);
    let time_bands: Vec<Vec<usize>> = {
        let band = |lo: f64, hi: f64| -> Vec<usize> {
            (0..t.n_times())
                .filter(|&l| t.times_min[l] > lo && t.times_min[l] <= hi)
                .collect()
        };
        vec![band(0.0, 2.0), band(2.0, 10.0), band(10.0, f64::INFINITY)]
    };
    let size_names = ["coarse", "middle", "fine"];
    let time_names = ["short", "medium", "long"];
    let feed = t
        .feed_class
        .map(|j| format!(" (feed {} mm)", classes.label(j)))
        .unwrap_or_default();
    let mut out = Vec::new();
    for (si, sb) in size_bands.iter().enumerate() {
        if sb.is_empty() {
            continue;
        }
        for (ti, tb) in time_bands.iter().enumerate() {
            if tb.is_empty() {
                continue;
            }
            let mut total = 0.0;
            let mut worst = 0.0f64;
            for &l in tb {
                let mean = sb.iter().map(|&s| z[s][l]).sum::<f64>() / sb.len() as f64;
                total += mean;
                for &s in sb {
                    if residual[s][l].abs() > worst.abs() {
                        worst = residual[s][l];
                    }
                }
            }
            let stat = total / (tb.len() as f64).sqrt();
            if stat.abs() <= REGION_Z {
                continue;
            }
            let s_lo = classes.sieves_mm()[*sb.last().expect("non-empty")];
            let s_hi = classes.sieves_mm()[sb[0]];
            let t_lo = t.times_min[tb[0]];
            let t_hi = t.times_min[*tb.last().expect("non-empty")];
            let verb = if worst < 0.0 { "over" } else { "under" };
            out.push(Region {
                group: panel.group.clone(),
                test: t.id.clone(),
                sizes: size_names[si],
                times: time_names[ti],
                sieve_range_mm: (s_lo, s_hi),
                time_range_min: (t_lo, t_hi),
                z: stat,
                worst_residual_pct: worst,
                text: format!(
                    "test {}{feed}: {} sieves ({}-{} mm) at {} times ({}-{} min): breakage \
                     {verb}-predicted by up to {:.1} % passing (z = {stat:.1})",
                    t.id,
                    size_names[si],
                    fmt_size(s_lo),
                    fmt_size(s_hi),
                    time_names[ti],
                    t_lo,
                    t_hi,
                    worst.abs()
                ),
            });
        }
    }
    out
}

/// Pooled RMSE of cumulative % passing over all tests of `panels` [%], and per test
/// `(group, test, rmse)`.
pub fn pooled_rmse(panels: &[Panel]) -> (f64, Vec<(String, String, Option<f64>)>) {
    let mut squares = 0.0;
    let mut count = 0usize;
    let mut per_test = Vec::new();
    for panel in panels {
        let (_, rmse) = crate::fit::objective::passing_rmse_pct(&panel.data, &panel.predictions);
        for (k, t) in panel.data.tests.iter().enumerate() {
            let n_sieves = panel.data.classes(k).n_sieves();
            let n = t.n_times()
                * (t.first_class..n_sieves)
                    .filter(|&s| t.weights[s] > 0.0)
                    .count();
            if let Some(e) = rmse[k] {
                squares += e * e * n as f64;
                count += n;
            }
            per_test.push((panel.group.clone(), t.id.clone(), rmse[k]));
        }
    }
    (
        if count > 0 {
            (squares / count as f64).sqrt()
        } else {
            0.0
        },
        per_test,
    )
}
