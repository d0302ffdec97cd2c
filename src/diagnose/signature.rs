//! # Diagnostic signatures: what each effect looks like in the data
//!
//! Each effect of docs/theory.md §6 leaves a characteristic trace, computed here from the
//! measurements (first-order plots D4, BII estimates D7) and from the residuals of the
//! current model. A [`Signature`] states the statistic, its strength on a z-like scale
//! (about 2 or more: clearly there), whether it is present, and what it says in words. Signatures
//! are evidence shown next to each candidate's refit; the decision rests on the refits
//! ([`crate::diagnose::select`]), because several effects share parts of a signature (both
//! cushioning and a strength distribution bend first-order plots upward).
//!
//! | effect | signature | statistic |
//! |---|---|---|
//! | `fines_cushioning` | first-order plots curve upward for most feeds, none downward; the feed classes hold more at late times than the model says | median curvature z of the plots (D4 with a quadratic term); late feed-class residual |
//! | `strength_distribution` | the top-class plot has two slopes, the steep one while fines are still negligible | early over late D4 slope of each feed |
//! | `non_normalizable_breakage` | BII curves of different feeds do not collapse on `x_i/x_j` | slope of `ln B_ij` against the parent size at equal size ratios (D7) |
//! | `coarse_abnormal_breakage` | the coarsest feed breaks slower than the power law through the finer feeds | its D4 rate over the extrapolated power law |
//! | `chipping` | an excess of fines that the current B does not make: the fitted model absorbs part of the early excess in a richer fine branch of D6, so what remains is a contrast in time, the pan over-predicted at the first analyses and under-predicted at the late ones | per test, the pan's mean D8 residual (noise units) after 10 min minus that up to 2 min |
//! | `selection_shape` | the first-order rates of the feeds depart from every smooth curve of `ln S` against `ln x` (D5 bends once, smoothly) | largest residual, in standard errors, of a parabola in `ln S`-`ln x` through the D4 rates (4 or more feeds) |
//! | `blend_interaction` | the blends differ from the mass-weighted PSDs of their ores | RMS of the blends' D8 residuals of the additive model over the noise |

use crate::fit::data::FitData;
use crate::fit::model::Predictions;
use crate::fit::objective::{residuals_into, Objective, ResidualLayout};
use crate::fit::one_size::OneSizeAnalysis;
use crate::sizes::fmt_size;
use serde::Serialize;

/// What a signature is computed from.
#[derive(Debug, Clone, Copy)]
pub struct Evidence<'a> {
    /// The stage's data.
    pub data: &'a FitData,
    /// The current model's predictions of every ground product.
    pub predictions: &'a Predictions,
    /// First-order plots and BII estimates of the mono-sized feeds, if any.
    pub one_size: Option<&'a OneSizeAnalysis>,
    /// Standard deviation of a D8 residual, i.e. the relative sieving error of a screen
    /// [-] (e.g. 0.025).
    pub noise: f64,
    /// The objective (its floor sets the noise of near-empty screens).
    pub objective: Objective,
}

/// The trace of one effect in the data.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Signature {
    /// What was measured (e.g. `first_order_curvature`).
    pub statistic: &'static str,
    /// Its value in the statistic's own unit (see `text`).
    pub value: f64,
    /// Strength on a z-like scale: how many standard errors it lies from "absent".
    pub strength: f64,
    /// Whether the signature is clearly present (strength above 2 and of the right sign).
    pub present: bool,
    /// What it says, in words.
    pub text: String,
}

impl Signature {
    /// A signature not computed (yet).
    pub fn pending() -> Self {
        Self::absent("not_computed", "not computed")
    }

    fn absent(statistic: &'static str, why: &str) -> Self {
        Self {
            statistic,
            value: f64::NAN,
            strength: 0.0,
            present: false,
            text: why.to_string(),
        }
    }
}

/// Strength above which a signature counts as present.
pub const PRESENT: f64 = 2.0;

/// Least-squares line `y = c0 + c1 x`: coefficients and the slope's standard error.
fn line(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64)> {
    let n = x.len();
    if n < 2 {
        return None;
    }
    let mx = x.iter().sum::<f64>() / n as f64;
    let my = y.iter().sum::<f64>() / n as f64;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = x
        .iter()
        .zip(y)
        .map(|(a, b)| (a - mx) * (b - my))
        .sum::<f64>()
        / sxx;
    let c0 = my - slope * mx;
    let se = if n > 2 {
        let ssr: f64 = x
            .iter()
            .zip(y)
            .map(|(a, b)| (b - c0 - slope * a).powi(2))
            .sum();
        (ssr / (n - 2) as f64 / sxx).sqrt()
    } else {
        f64::NAN
    };
    Some((c0, slope, se))
}

/// `fines_cushioning`: upward curvature of the first-order plots of every feed, and the
/// feed classes' excess over the current model at the last times.
pub fn slowdown_everywhere(ev: &Evidence<'_>) -> Signature {
    const NAME: &str = "first_order_curvature";
    let Some(a) = ev.one_size else {
        return Signature::absent(NAME, "no mono-sized feeds: no first-order plots");
    };
    let z: Vec<(String, f64)> = a
        .first_order
        .iter()
        .filter_map(|f| {
            f.curvature
                .map(|c| (f.class_label.clone(), c.c2 / c.c2_stderr.max(1e-300)))
        })
        .collect();
    if z.is_empty() {
        return Signature::absent(NAME, "too few points for a curvature test of D4");
    }
    let upward = z.iter().filter(|(_, v)| *v > PRESENT).count();
    let downward = z.iter().filter(|(_, v)| *v < -PRESENT).count();
    // Cushioning slows every class; a coarse feed that is gone before the fines build up
    // may show little of it, so most feeds, none the other way, make the signature.
    let mut sorted: Vec<f64> = z.iter().map(|p| p.1).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let late = late_feed_excess(ev);
    let mut text = format!(
        "first-order plots curve upward (slower breakage as grinding proceeds) for {upward} of \
         {} feeds (curvature z: {})",
        z.len(),
        z.iter()
            .map(|(l, v)| format!("{l} {v:.1}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(e) = late {
        text.push_str(&format!(
            "; at their last times the feed classes hold {:+.0} % relative to the current \
             model (positive: breaking slower than it predicts)",
            100.0 * e
        ));
    }
    Signature {
        statistic: NAME,
        value: median,
        strength: median,
        present: 2 * upward > z.len() && downward == 0,
        text,
    }
}

/// Mean relative excess `(measured - predicted) / predicted` of each mono-sized feed's
/// class at its last two times where the model still predicts at least 1 % there.
fn late_feed_excess(ev: &Evidence<'_>) -> Option<f64> {
    let mut sum = 0.0;
    let mut n = 0;
    for (k, t) in ev.data.tests.iter().enumerate() {
        let Some(j) = t.feed_class else { continue };
        let usable: Vec<usize> = (0..t.n_times())
            .filter(|&l| ev.predictions.fractions(k, l)[j] >= 0.01)
            .collect();
        for &l in usable.iter().rev().take(2) {
            let p = ev.predictions.fractions(k, l)[j];
            sum += (t.observed[l][j] - p) / p;
            n += 1;
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// `strength_distribution`: early over late slope of each feed's first-order plot.
pub fn two_slopes(ev: &Evidence<'_>) -> Signature {
    const NAME: &str = "early_over_late_slope";
    let Some(a) = ev.one_size else {
        return Signature::absent(NAME, "no mono-sized feeds: no first-order plots");
    };
    let mut ratios = Vec::new();
    for f in &a.first_order {
        let pts: Vec<(f64, f64)> = f
            .points
            .iter()
            .zip(&f.used)
            .filter(|(_, &u)| u)
            .map(|(p, _)| *p)
            .collect();
        if pts.len() < 5 {
            continue;
        }
        // Early: the feed and the first two products; late: the rest.
        let (ex, ey): (Vec<f64>, Vec<f64>) = pts[..3].iter().copied().unzip();
        let (lx, ly): (Vec<f64>, Vec<f64>) = pts[2..].iter().copied().unzip();
        if let (Some(e), Some(l)) = (line(&ex, &ey), line(&lx, &ly)) {
            if e.1 < 0.0 && l.1 < 0.0 {
                let se = (e.2 / e.1).hypot(l.2 / l.1);
                ratios.push((f.class_label.clone(), e.1 / l.1, se));
            }
        }
    }
    if ratios.is_empty() {
        return Signature::absent(
            NAME,
            "no first-order plot has enough points (5 with the feed class above 1 %) for two \
             slopes",
        );
    }
    // ln(ratio) over its standard error, for the most curved feed.
    let (label, ratio, se) = ratios
        .iter()
        .cloned()
        .max_by(|x, y| x.1.total_cmp(&y.1))
        .expect("non-empty");
    let strength = if se.is_finite() && se > 0.0 {
        ratio.ln() / se
    } else {
        0.0
    };
    Signature {
        statistic: NAME,
        value: ratio,
        strength,
        present: strength > PRESENT && ratio > 1.3,
        text: format!(
            "the steepest early bend is in {label} mm: the first-order slope over the first two \
             products is {ratio:.2} times the later one (two slopes: a weak share breaking \
             first){}",
            ratios
                .iter()
                .filter(|r| r.0 != label)
                .map(|r| format!("; {} {:.2}", r.0, r.1))
                .collect::<String>()
        ),
    }
}

/// `non_normalizable_breakage`: do the BII curves of different feeds collapse on
/// `x_i/x_j`? Slope of `ln B` against `ln s_j` at equal ratios, averaged over ratios.
pub fn bii_fan_out(ev: &Evidence<'_>) -> Signature {
    const NAME: &str = "bii_slope_with_parent_size";
    let Some(a) = ev.one_size else {
        return Signature::absent(NAME, "no mono-sized feeds: no BII estimates");
    };
    if a.bii.len() < 3 {
        return Signature::absent(
            NAME,
            "fewer than 3 feed sizes: BII collapse cannot be tested",
        );
    }
    // Daughters 2-5 classes below the parent (D7 is least biased there).
    let mut slopes = Vec::new();
    let mut example = None;
    for offset in 2..=5 {
        let mut x = Vec::new();
        let mut y = Vec::new();
        let mut ratio = 0.0;
        for b in &a.bii {
            if let Some(p) = b.points.iter().find(|p| p.class == b.feed_class + offset) {
                if p.b > 0.0 && p.b < 1.0 {
                    x.push(b.parent_sieve_mm.ln());
                    y.push(p.b.ln());
                    ratio = p.size_ratio;
                }
            }
        }
        if x.len() >= 3 {
            if let Some((_, s, se)) = line(&x, &y) {
                slopes.push(s);
                if example.is_none() {
                    let lo = y.iter().copied().fold(f64::INFINITY, f64::min).exp();
                    let hi = y.iter().copied().fold(f64::NEG_INFINITY, f64::max).exp();
                    example = Some((ratio, lo, hi, s, se));
                }
            }
        }
    }
    if slopes.len() < 2 {
        return Signature::absent(NAME, "too few common size ratios among the BII estimates");
    }
    let n = slopes.len() as f64;
    let mean = slopes.iter().sum::<f64>() / n;
    let sd = (slopes.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let se = (sd / n.sqrt()).max(1e-3);
    let strength = mean.abs() / se;
    let (ratio, lo, hi, _, _) = example.expect("slopes found");
    Signature {
        statistic: NAME,
        value: mean,
        strength,
        present: strength > PRESENT,
        text: format!(
            "BII curves of the {} feeds {} on x_i/x_j: at x_i/x_j = {:.2}, B ranges {:.3}-{:.3} \
             across parent sizes; d ln B / d ln x_j = {mean:+.3} +- {se:.3} (0 if normalisable)",
            a.bii.len(),
            if strength > PRESENT {
                "fan out instead of collapsing"
            } else {
                "collapse"
            },
            ratio,
            lo,
            hi
        ),
    }
}

/// `coarse_abnormal_breakage`: the coarsest feed's first-order rate against the power law
/// through the finer feeds (D4 rates, log-log).
pub fn rate_bend(ev: &Evidence<'_>) -> Signature {
    const NAME: &str = "coarsest_rate_over_power_law";
    let Some(a) = ev.one_size else {
        return Signature::absent(NAME, "no mono-sized feeds: no first-order rates");
    };
    let mut pts: Vec<(f64, f64, f64)> = a
        .first_order
        .iter()
        .map(|f| {
            (
                f.size_mm,
                f.rate_per_min,
                f.rate_stderr.unwrap_or(0.0) / f.rate_per_min,
            )
        })
        .collect();
    pts.sort_by(|p, q| q.0.total_cmp(&p.0));
    if pts.len() < 3 {
        return Signature::absent(NAME, "fewer than 3 feed sizes: no bend can be seen");
    }
    let (coarse, rest) = pts.split_first().expect("non-empty");
    let x: Vec<f64> = rest.iter().map(|p| p.0.ln()).collect();
    let y: Vec<f64> = rest.iter().map(|p| p.1.ln()).collect();
    let Some((c0, slope, se_slope)) = line(&x, &y) else {
        return Signature::absent(NAME, "the finer feeds' rates do not define a power law");
    };
    let predicted = c0 + slope * coarse.0.ln();
    let ratio = (coarse.1.ln() - predicted).exp();
    // Extrapolation error of the line plus the coarse rate's own error.
    let mx = x.iter().sum::<f64>() / x.len() as f64;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let resid_sd = se_slope * sxx.sqrt();
    let se_pred = if resid_sd.is_finite() {
        resid_sd * (1.0 / x.len() as f64 + (coarse.0.ln() - mx).powi(2) / sxx).sqrt()
    } else {
        0.0
    };
    let se = se_pred.hypot(coarse.2).max(0.02);
    let strength = -ratio.ln() / se;
    let maximum = a.shows_rate_maximum();
    Signature {
        statistic: NAME,
        value: ratio,
        strength,
        present: strength > PRESENT || maximum,
        text: format!(
            "the coarsest feed ({} mm) breaks at {:.3} 1/min, {:.2} times the power law through \
             the finer feeds (slope {slope:.2}){}",
            fmt_size(coarse.0),
            coarse.1,
            ratio,
            if maximum {
                "; the first-order rates peak inside the tested sizes"
            } else {
                ""
            }
        ),
    }
}

/// `selection_shape`: the first-order rates (D4) of the feeds against a parabola in
/// `ln S`-`ln x`, the smoothest curve with D5's single bend: its largest residual in
/// standard errors of the rates (at least 2 % each, the repeatability of a D4 slope).
/// Needs four feed sizes or more (a parabola passes through three).
pub fn rate_roughness(ev: &Evidence<'_>) -> Signature {
    const NAME: &str = "first_order_rates_off_a_smooth_curve";
    let Some(a) = ev.one_size else {
        return Signature::absent(NAME, "no mono-sized feeds: no first-order rates");
    };
    let pts: Vec<(f64, f64, f64)> = a
        .first_order
        .iter()
        .filter(|f| f.rate_per_min > 0.0)
        .map(|f| {
            (
                f.size_mm.ln(),
                f.rate_per_min.ln(),
                (f.rate_stderr.unwrap_or(0.0) / f.rate_per_min).max(0.02),
            )
        })
        .collect();
    if pts.len() < 4 {
        return Signature::absent(
            NAME,
            "fewer than 4 feed sizes: any three rates lie on a parabola",
        );
    }
    // Weighted least squares of ln S = c0 + c1 u + c2 u^2 (normal equations, 3 x 3).
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut v = nalgebra::Vector3::<f64>::zeros();
    for &(u, y, se) in &pts {
        let row = nalgebra::Vector3::new(1.0, u, u * u);
        let w = 1.0 / (se * se);
        m += w * row * row.transpose();
        v += w * y * row;
    }
    let Some(c) = m.lu().solve(&v) else {
        return Signature::absent(NAME, "the feed sizes do not define a parabola");
    };
    let (worst, z) = pts
        .iter()
        .map(|&(u, y, se)| (u, (y - (c[0] + c[1] * u + c[2] * u * u)) / se))
        .max_by(|p, q| p.1.abs().total_cmp(&q.1.abs()))
        .expect("four or more points");
    Signature {
        statistic: NAME,
        value: z,
        strength: z.abs(),
        present: z.abs() > PRESENT,
        text: format!(
            "the first-order rate of the {} mm feed lies {:.1} standard errors off the smoothest \
             curve D5 could bend through the {} feeds' rates",
            fmt_size(worst.exp()),
            z,
            pts.len()
        ),
    }
}

/// `chipping`: fines that build up faster than the model's breakage function makes them.
/// Against a fitted first-order model the early excess of chips is partly absorbed by a
/// richer fine branch of D6, so what remains is a contrast in time: the finest class is
/// over-predicted at the first analyses (t <= 2 min) and under-predicted at the late ones
/// (t >= 10 min), as the chips accumulate. The statistic is the mean D8 residual of the
/// pan (on the noise scale) at late times minus that at early times, per test, averaged
/// over the tests and multiplied by the square root of their number.
pub fn fines_contrast(ev: &Evidence<'_>) -> Signature {
    const NAME: &str = "pan_late_minus_early_z";
    let floor = crate::diagnose::disagreement::floor_of(&ev.objective);
    let mut per_test = Vec::new();
    for (k, t) in ev.data.tests.iter().enumerate() {
        let pan = ev.data.classes(k).pan();
        if t.weights[pan] <= 0.0 {
            continue;
        }
        let z = |l: usize| {
            let p = ev.predictions.fractions(k, l)[pan];
            (t.observed[l][pan] - p) / (ev.noise * p.hypot(floor)).max(1e-12)
        };
        let mean = |ls: Vec<usize>| {
            (!ls.is_empty())
                .then(|| ls.iter().map(|&l| z(l)).sum::<f64>() / (ls.len() as f64).sqrt())
        };
        let early = mean(
            (0..t.n_times())
                .filter(|&l| t.times_min[l] <= 2.0)
                .collect(),
        );
        let late = mean(
            (0..t.n_times())
                .filter(|&l| t.times_min[l] >= 10.0)
                .collect(),
        );
        if let (Some(e), Some(l)) = (early, late) {
            per_test.push((t.id.clone(), (l - e) / 2f64.sqrt()));
        }
    }
    if per_test.is_empty() {
        return Signature::absent(
            NAME,
            "no test has pan analyses both before 2 min and after 10 min",
        );
    }
    let n = per_test.len() as f64;
    let strength = per_test.iter().map(|p| p.1).sum::<f64>() / n.sqrt();
    Signature {
        statistic: NAME,
        value: strength,
        strength,
        present: strength > PRESENT,
        text: format!(
            "the pan is {} at the first analyses and {} at the late ones (late minus early, \
             noise units: {}): fines {} than the fitted breakage function makes them",
            if strength > 0.0 {
                "over-predicted"
            } else {
                "under-predicted"
            },
            if strength > 0.0 {
                "under-predicted"
            } else {
                "over-predicted"
            },
            per_test
                .iter()
                .map(|(id, z)| format!("{id} {z:+.1}"))
                .collect::<Vec<_>>()
                .join(", "),
            if strength > 0.0 {
                "build up faster"
            } else {
                "build up slower"
            }
        ),
    }
}

/// `blend_interaction`: RMS of the D8 residuals of the blends under the additive model,
/// in units of the noise.
pub fn blend_departure(ev: &Evidence<'_>) -> Signature {
    const NAME: &str = "blend_residual_over_noise";
    let layout = ResidualLayout::new(&ev.objective, ev.data);
    if layout.sites.is_empty() {
        return Signature::absent(NAME, "no blend analyses");
    }
    let mut r = vec![0.0; layout.sites.len()];
    residuals_into(&ev.objective, &layout, ev.data, ev.predictions, &mut r);
    let m = r.len() as f64;
    let rms = (r.iter().map(|x| x * x).sum::<f64>() / m).sqrt();
    let ratio = rms / ev.noise;
    // Under pure noise, ratio^2 is about chi^2_m / m: z = (ratio^2 - 1) sqrt(m / 2).
    let strength = (ratio * ratio - 1.0) * (m / 2.0).sqrt();
    Signature {
        statistic: NAME,
        value: ratio,
        strength,
        present: strength > PRESENT && ratio > 1.2,
        text: format!(
            "the blends' measured PSDs differ from the mass-weighted PSDs of their ores ground \
             alone by {ratio:.2} times the sieving noise (RMS of {} relative residuals)",
            r.len()
        ),
    }
}
