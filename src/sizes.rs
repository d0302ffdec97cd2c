//! # Size classes and size distributions
//!
//! The size convention of the whole project (docs/theory.md §1 and §3):
//!
//! - Sieves `s_1 > s_2 > ... > s_m` (apertures, mm) need not form a sqrt(2) series.
//! - Class `k` (1-based in the brief, 0-based here) is the material **retained on sieve
//!   `s_k`**; its upper size is the sieve above, `s_{k-1}`. For the top class the upper size
//!   is `s_0 = s_1 * sqrt(2)` unless the data give it.
//! - The last class is the **pan** (everything passing the finest sieve). It never breaks
//!   further: it is a sink.
//!
//! A size distribution is carried as **class mass fractions** `w_k` (summing to 1 over all
//! classes including the pan). Cumulative passing `P_k` is the fraction finer than sieve
//! `s_k`; cumulative retained is `R_k = 1 - P_k`. Percentile sizes such as P80 are
//! interpolated linearly in `ln(size)` between neighbouring sieves.
//!
//! Feed classes: [`mono_size_feed`] is a narrow feed class as it comes off the sieve
//! shaker, [`first_feed_class`] the coarsest class a measured feed holds material in.

use crate::error::ModelError;
use std::fmt;

/// A set of size classes defined by a strictly decreasing list of sieve apertures, with
/// the pan as the last class.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeClasses {
    /// Sieve apertures \[mm\], strictly decreasing, all positive. Class `k` is retained on
    /// `sieves_mm[k]`; the pan is class `sieves_mm.len()`.
    sieves_mm: Vec<f64>,
    /// Upper size of the top class \[mm\] (`s_0`), greater than `sieves_mm[0]`.
    top_mm: f64,
}

impl SizeClasses {
    /// Size classes from a strictly decreasing sieve list \[mm\]; the top class's upper size
    /// is taken as `s_1 * sqrt(2)` (docs/theory.md §3).
    pub fn new(sieves_mm: Vec<f64>) -> Result<Self, ModelError> {
        let top = sieves_mm.first().copied().unwrap_or(f64::NAN) * std::f64::consts::SQRT_2;
        Self::with_top(sieves_mm, top)
    }

    /// Size classes from a strictly decreasing sieve list \[mm\] with an explicit upper size
    /// \[mm\] of the top class (for example the top of a feed that passed a coarser sieve).
    pub fn with_top(sieves_mm: Vec<f64>, top_mm: f64) -> Result<Self, ModelError> {
        if sieves_mm.is_empty() {
            return Err(ModelError::Sizes("the sieve list is empty".into()));
        }
        for (k, &s) in sieves_mm.iter().enumerate() {
            if !s.is_finite() || s <= 0.0 {
                return Err(ModelError::Sizes(format!(
                    "sieve {} has aperture {s} mm; apertures must be positive and finite",
                    k + 1
                )));
            }
            if k > 0 && s >= sieves_mm[k - 1] {
                return Err(ModelError::Sizes(format!(
                    "sieves must be strictly decreasing, but sieve {} ({s} mm) follows {} mm",
                    k + 1,
                    sieves_mm[k - 1]
                )));
            }
        }
        if !top_mm.is_finite() || top_mm <= sieves_mm[0] {
            return Err(ModelError::Sizes(format!(
                "the top size {top_mm} mm must exceed the coarsest sieve {} mm",
                sieves_mm[0]
            )));
        }
        Ok(Self { sieves_mm, top_mm })
    }

    /// Sieve apertures \[mm\], coarsest first (the pan is implied, not listed).
    pub fn sieves_mm(&self) -> &[f64] {
        &self.sieves_mm
    }

    /// Number of sieves (the number of classes minus the pan).
    pub fn n_sieves(&self) -> usize {
        self.sieves_mm.len()
    }

    /// Number of size classes including the pan.
    pub fn n_classes(&self) -> usize {
        self.sieves_mm.len() + 1
    }

    /// Index of the pan class (the last class, a sink).
    pub fn pan(&self) -> usize {
        self.sieves_mm.len()
    }

    /// Upper size of the top class \[mm\].
    pub fn top_mm(&self) -> f64 {
        self.top_mm
    }

    /// Upper size \[mm\] of class `k`: the sieve above it (`s_{k-1}`), or the top size.
    pub fn upper_size_mm(&self, k: usize) -> f64 {
        if k == 0 {
            self.top_mm
        } else {
            self.sieves_mm[k - 1]
        }
    }

    /// Lower size \[mm\] of class `k`: the sieve it is retained on; 0 for the pan.
    pub fn lower_size_mm(&self, k: usize) -> f64 {
        self.sieves_mm.get(k).copied().unwrap_or(0.0)
    }

    /// Geometric mean size \[mm\] of class `k` (Moly-Cop's characteristic size). For the pan,
    /// whose lower size is zero, the finest sieve divided by the square root of the last
    /// sieve ratio is used (the geometric mean of an imagined next class).
    pub fn geometric_mean_mm(&self, k: usize) -> f64 {
        if k < self.n_sieves() {
            (self.upper_size_mm(k) * self.lower_size_mm(k)).sqrt()
        } else {
            let m = self.n_sieves();
            let ratio = self.upper_size_mm(m - 1) / self.sieves_mm[m - 1];
            self.sieves_mm[m - 1] / ratio.sqrt()
        }
    }

    /// Human-readable class label in sieve notation, e.g. `-2.36+1.70` (mm); the pan is
    /// `-0.075` (passing the finest sieve).
    pub fn label(&self, k: usize) -> String {
        if k < self.n_sieves() {
            format!(
                "-{}+{}",
                fmt_size(self.upper_size_mm(k)),
                fmt_size(self.lower_size_mm(k))
            )
        } else {
            format!("-{}", fmt_size(self.sieves_mm[self.n_sieves() - 1]))
        }
    }

    /// Index of the class bounded by `upper_mm` above and `lower_mm` below (matched to
    /// 0.1 % relative), for a feed given as a class such as `-2.36+1.70`.
    pub fn class_between(&self, upper_mm: f64, lower_mm: f64) -> Option<usize> {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-3 * a.abs().max(b.abs());
        (0..self.n_sieves()).find(|&k| {
            close(self.upper_size_mm(k), upper_mm) && close(self.lower_size_mm(k), lower_mm)
        })
    }

    /// Index of the class retained on the sieve of aperture `size_mm` (matched to 0.1 %),
    /// or the pan for `size_mm == 0`.
    pub fn class_on_sieve(&self, size_mm: f64) -> Option<usize> {
        if size_mm == 0.0 {
            return Some(self.pan());
        }
        self.sieves_mm
            .iter()
            .position(|&s| (s - size_mm).abs() <= 1e-3 * s)
    }

    /// Class mass fractions from masses retained per class (any unit, pan last). Errors if
    /// the length is wrong, a mass is negative or not finite, or the total is zero.
    pub fn fractions_from_retained(&self, retained: &[f64]) -> Result<Vec<f64>, ModelError> {
        self.check_len(retained.len())?;
        if let Some((k, m)) = retained
            .iter()
            .enumerate()
            .find(|(_, m)| !m.is_finite() || **m < 0.0)
        {
            return Err(ModelError::Psd(format!(
                "class {} ({}) has retained mass {m}; masses must be finite and non-negative",
                k + 1,
                self.label(k)
            )));
        }
        let total: f64 = retained.iter().sum();
        if total <= 0.0 {
            return Err(ModelError::Psd("the sample has zero total mass".into()));
        }
        Ok(retained.iter().map(|m| m / total).collect())
    }

    /// Cumulative fraction passing each sieve (length `n_sieves`), from class fractions
    /// (length `n_classes`): `P_k = sum_{i>k} w_i`. Summed from the pan upwards so that fine
    /// sieves keep full relative precision.
    pub fn cumulative_passing(&self, fractions: &[f64]) -> Vec<f64> {
        debug_assert_eq!(fractions.len(), self.n_classes());
        let mut passing = vec![0.0; self.n_sieves()];
        let mut acc = 0.0;
        for k in (0..self.n_sieves()).rev() {
            acc += fractions[k + 1];
            passing[k] = acc;
        }
        passing
    }

    /// The cumulative-passing curve as (size \[mm\], passing [%]) points from the top size
    /// (100 %) down the sieves: what PSD plots draw.
    pub fn passing_curve_pct(&self, fractions: &[f64]) -> Vec<(f64, f64)> {
        let mut pts = vec![(self.top_mm, 100.0)];
        pts.extend(
            self.sieves_mm
                .iter()
                .zip(self.cumulative_passing(fractions))
                .map(|(&s, p)| (s, 100.0 * p)),
        );
        pts
    }

    /// Cumulative fraction retained on each sieve (length `n_sieves`): `R_k = sum_{i<=k} w_i`.
    pub fn cumulative_retained(&self, fractions: &[f64]) -> Vec<f64> {
        debug_assert_eq!(fractions.len(), self.n_classes());
        let mut retained = vec![0.0; self.n_sieves()];
        let mut acc = 0.0;
        for k in 0..self.n_sieves() {
            acc += fractions[k];
            retained[k] = acc;
        }
        retained
    }

    /// Class fractions from cumulative passing at each sieve (length `n_sieves`, fractions
    /// of 1, non-increasing down the sieve stack, at most 1).
    pub fn fractions_from_passing(&self, passing: &[f64]) -> Result<Vec<f64>, ModelError> {
        if passing.len() != self.n_sieves() {
            return Err(ModelError::Psd(format!(
                "{} cumulative-passing values for {} sieves",
                passing.len(),
                self.n_sieves()
            )));
        }
        let mut fractions = Vec::with_capacity(self.n_classes());
        let mut above = 1.0;
        for (k, &p) in passing.iter().enumerate() {
            if !(0.0..=above + 1e-12).contains(&p) {
                return Err(ModelError::Psd(format!(
                    "cumulative passing {p} at sieve {} mm is outside [0, {above}]",
                    self.sieves_mm[k]
                )));
            }
            fractions.push((above - p).max(0.0));
            above = p;
        }
        fractions.push(above);
        Ok(fractions)
    }

    /// Size \[mm\] that a fraction `passing` (e.g. 0.8 for P80) of the mass passes,
    /// interpolated linearly in `ln(size)` between the sieves that bracket it (the top size
    /// counts as 100 % passing). `None` when the fraction lies below what the finest sieve
    /// passes (the answer is inside the pan, where nothing can be interpolated) or when
    /// `passing` is outside (0, 1).
    pub fn passing_size_mm(&self, fractions: &[f64], passing: f64) -> Option<f64> {
        if !(passing > 0.0 && passing < 1.0) {
            return None;
        }
        let cum = self.cumulative_passing(fractions);
        let mut upper_size = self.top_mm;
        let mut upper_pass = 1.0;
        for (k, &p) in cum.iter().enumerate() {
            let size = self.sieves_mm[k];
            if p <= passing {
                if upper_pass - p <= 0.0 {
                    return Some(size);
                }
                let u = (passing - p) / (upper_pass - p);
                return Some((size.ln() + u * (upper_size.ln() - size.ln())).exp());
            }
            upper_size = size;
            upper_pass = p;
        }
        None
    }

    fn check_len(&self, n: usize) -> Result<(), ModelError> {
        if n == self.n_classes() {
            Ok(())
        } else {
            Err(ModelError::Psd(format!(
                "{n} class values for {} classes ({} sieves and the pan)",
                self.n_classes(),
                self.n_sieves()
            )))
        }
    }
}

impl fmt::Display for SizeClasses {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let list: Vec<String> = self.sieves_mm.iter().map(|&s| fmt_size(s)).collect();
        write!(
            f,
            "{} classes: sieves {} mm + pan",
            self.n_classes(),
            list.join(", ")
        )
    }
}

/// A sieve size \[mm\] printed the way sieve series are written: 2 decimals above 0.1 mm,
/// 3 below, trailing zeros kept to two places (`1.70`, `0.425`, `0.075`).
pub fn fmt_size(size_mm: f64) -> String {
    if size_mm >= 0.1 {
        let s = format!("{size_mm:.3}");
        let t = s.trim_end_matches('0');
        let dec = t.split('.').nth(1).map_or(0, str::len);
        if dec < 2 {
            format!("{size_mm:.2}")
        } else {
            t.to_string()
        }
    } else {
        format!("{size_mm:.3}")
    }
}

/// The standard sqrt(2) series of test-sieve apertures \[mm\] from `coarsest_mm` down to
/// (and including) the first aperture not below `finest_mm`, using the ISO 565 / ASTM E11
/// nominal values where a series value lies within 2 % of one.
pub fn sqrt2_series(coarsest_mm: f64, finest_mm: f64) -> Vec<f64> {
    const NOMINAL: [f64; 28] = [
        16.0, 11.2, 8.0, 5.6, 4.75, 4.0, 3.35, 2.80, 2.36, 2.00, 1.70, 1.40, 1.18, 1.00, 0.850,
        0.710, 0.600, 0.500, 0.425, 0.355, 0.300, 0.250, 0.212, 0.180, 0.150, 0.106, 0.075, 0.053,
    ];
    let mut out = Vec::new();
    let mut x = coarsest_mm;
    while x >= finest_mm * 0.98 {
        let nominal = NOMINAL
            .iter()
            .copied()
            .find(|&n| (n - x).abs() <= 0.02 * x)
            .unwrap_or(x);
        out.push(nominal);
        x /= std::f64::consts::SQRT_2;
    }
    out
}

/// Share of the feed below which a class counts as empty when finding the coarsest class
/// holding feed material (0.1 %: a few stray particles above the feed class carry no
/// information about breakage).
pub const FEED_PRESENCE: f64 = 1e-3;

/// The first class of `feed` (class fractions) holding at least [`FEED_PRESENCE`].
pub fn first_feed_class(feed: &[f64]) -> usize {
    feed.iter().position(|&w| w >= FEED_PRESENCE).unwrap_or(0)
}

/// Class fractions of a narrow feed class `class` as prepared on a sieve shaker: a share
/// `purity` (e.g. 0.97) in the class, 80 % of the rest in the next finer class (sieving a
/// narrow class leaves mostly near-size undersize behind) and the remainder spread evenly
/// over the finer classes and the pan.
pub fn mono_size_feed(classes: &SizeClasses, class: usize, purity: f64) -> Vec<f64> {
    let n = classes.n_classes();
    let mut f = vec![0.0; n];
    f[class] = purity;
    let rest = 1.0 - purity;
    if class + 1 < n {
        let finer = n - class - 1;
        if finer == 1 {
            f[class + 1] += rest;
        } else {
            f[class + 1] += 0.8 * rest;
            for v in f.iter_mut().skip(class + 2) {
                *v += 0.2 * rest / (finer - 1) as f64;
            }
        }
    } else {
        f[class] = 1.0;
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn classes() -> SizeClasses {
        SizeClasses::new(vec![2.36, 1.70, 1.18, 0.85]).unwrap()
    }

    #[test]
    fn class_bounds_follow_the_convention() {
        let c = classes();
        assert_eq!(c.n_classes(), 5);
        assert_relative_eq!(c.upper_size_mm(0), 2.36 * std::f64::consts::SQRT_2);
        assert_eq!(c.upper_size_mm(1), 2.36);
        assert_eq!(c.lower_size_mm(1), 1.70);
        assert_eq!(c.lower_size_mm(4), 0.0);
        assert_eq!(c.label(1), "-2.36+1.70");
        assert_eq!(c.label(4), "-0.85");
        assert_eq!(c.class_between(2.36, 1.7), Some(1));
        assert_eq!(c.class_on_sieve(0.0), Some(4));
        assert_eq!(c.class_on_sieve(1.18), Some(2));
    }

    #[test]
    fn conversions_round_trip() {
        let c = classes();
        let w = c
            .fractions_from_retained(&[10.0, 30.0, 25.0, 20.0, 15.0])
            .unwrap();
        let p = c.cumulative_passing(&w);
        assert_relative_eq!(p[0], 0.9, epsilon = 1e-15);
        assert_relative_eq!(p[3], 0.15, epsilon = 1e-15);
        let r = c.cumulative_retained(&w);
        for k in 0..4 {
            assert_relative_eq!(p[k] + r[k], 1.0, epsilon = 1e-15);
        }
        let back = c.fractions_from_passing(&p).unwrap();
        for k in 0..5 {
            assert_relative_eq!(back[k], w[k], epsilon = 1e-15);
        }
    }

    #[test]
    fn p80_is_log_linear_between_sieves() {
        let c = classes();
        // 90 % passes 2.36, 60 % passes 1.70: 80 % lies a third of the way down in ln(x).
        let w = c.fractions_from_passing(&[0.9, 0.6, 0.3, 0.1]).unwrap();
        let p80 = c.passing_size_mm(&w, 0.8).unwrap();
        let expected =
            (1.70f64.ln() + (0.8 - 0.6) / (0.9 - 0.6) * (2.36f64.ln() - 1.70f64.ln())).exp();
        assert_relative_eq!(p80, expected, epsilon = 1e-12);
        // Between the top size and the first sieve.
        let p95 = c.passing_size_mm(&w, 0.95).unwrap();
        assert!(p95 > 2.36 && p95 < c.top_mm());
        // Inside the pan: no answer rather than an extrapolated guess.
        assert!(c.passing_size_mm(&w, 0.05).is_none());
    }

    #[test]
    fn bad_sieve_lists_are_refused() {
        assert!(SizeClasses::new(vec![]).is_err());
        let e = SizeClasses::new(vec![2.0, 2.0]).unwrap_err().to_string();
        assert!(e.contains("strictly decreasing"), "{e}");
        assert!(SizeClasses::new(vec![2.0, -1.0]).is_err());
        assert!(SizeClasses::with_top(vec![2.0, 1.0], 1.5).is_err());
        let e = classes()
            .fractions_from_retained(&[1.0, -2.0, 0.0, 0.0, 0.0])
            .unwrap_err();
        assert!(e.to_string().contains("-2.36+1.70"), "{e}");
    }

    #[test]
    fn sqrt2_series_uses_nominal_apertures() {
        let s = sqrt2_series(4.75, 0.075);
        assert_eq!(&s[..5], &[4.75, 3.35, 2.36, 1.70, 1.18]);
        assert_eq!(*s.last().unwrap(), 0.075);
        assert_eq!(fmt_size(0.425), "0.425");
        assert_eq!(fmt_size(1.7), "1.70");
        assert_eq!(fmt_size(0.075), "0.075");
    }
}
