//! # Selection functions: specific breakage rates S_i [1/min]
//!
//! - [`AustinSelection`]: Austin's form (D5),
//!   `S(x) = a (x / x0)^alpha / (1 + (x / mu)^Lambda)`, `x0 = 1 mm`, with the pure power law
//!   (no coarse "abnormal" region) as the special case without the correction factor.
//! - [`SelectionFunction::Tabulated`]: one rate per class, e.g. straight from first-order
//!   plots (D4) or from a DEM collision-energy spectrum (UCM, D13).
//!
//! Which size represents a class in D5 is a convention ([`SizeConvention`]): the project
//! default is Austin's upper size `x_i = s_{i-1}` (docs/theory.md §3); Moly-Cop uses the
//! geometric mean of the class. The pan never breaks: its rate is always 0.

use crate::error::ModelError;
use crate::sizes::SizeClasses;
use serde::{Deserialize, Serialize};

/// Which size of a class enters a size-dependent selection function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SizeConvention {
    /// Upper size of the class, `x_i = s_{i-1}` (Austin; the project default).
    #[default]
    UpperSize,
    /// Geometric mean of the class bounds, `sqrt(s_{i-1} s_i)` (Moly-Cop BallParam).
    GeometricMean,
}

impl SizeConvention {
    /// The representative size \[mm\] of class `k` under this convention.
    pub fn size_mm(self, classes: &SizeClasses, k: usize) -> f64 {
        match self {
            SizeConvention::UpperSize => classes.upper_size_mm(k),
            SizeConvention::GeometricMean => classes.geometric_mean_mm(k),
        }
    }

    /// A short description for reports.
    pub fn describe(self) -> &'static str {
        match self {
            SizeConvention::UpperSize => "upper size of the class (Austin)",
            SizeConvention::GeometricMean => "geometric mean of the class (Moly-Cop)",
        }
    }
}

/// The coarse-size correction of D5: `1 / (1 + (x/mu)^Lambda)`, which makes rates peak and
/// fall for particles too large to be nipped properly by the balls.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoarseCorrection {
    /// Size where the correction factor is 0.5 \[mm\].
    pub mu_mm: f64,
    /// How fast rates fall in the abnormal region, Lambda > 0 [-].
    pub lambda: f64,
}

/// Austin's selection function (D5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AustinSelection {
    /// Selection rate at 1 mm in the normal region [1/min].
    pub a_per_min: f64,
    /// Size exponent of the normal region [-] (typically 0.5-1.5).
    pub alpha: f64,
    /// Coarse-size correction; `None` is the pure power law (normal breakage only).
    pub coarse: Option<CoarseCorrection>,
}

impl AustinSelection {
    /// Reference size `x0` of D5 \[mm\].
    pub const REFERENCE_SIZE_MM: f64 = 1.0;

    /// The pure power law `S = a x^alpha` (x in mm).
    pub fn power_law(a_per_min: f64, alpha: f64) -> Self {
        Self {
            a_per_min,
            alpha,
            coarse: None,
        }
    }

    /// The full D5 form with its coarse-size maximum.
    pub fn with_maximum(a_per_min: f64, alpha: f64, mu_mm: f64, lambda: f64) -> Self {
        Self {
            a_per_min,
            alpha,
            coarse: Some(CoarseCorrection { mu_mm, lambda }),
        }
    }

    /// Checks the parameters: `a >= 0`, all finite, `mu > 0` and `Lambda > 0`.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |what: &str, v: f64| {
            Err(ModelError::Selection(format!(
                "{what} = {v} is not allowed"
            )))
        };
        if !(self.a_per_min.is_finite() && self.a_per_min >= 0.0) {
            return bad("a [1/min] (must be >= 0)", self.a_per_min);
        }
        if !self.alpha.is_finite() {
            return bad("alpha", self.alpha);
        }
        if let Some(c) = self.coarse {
            if !(c.mu_mm.is_finite() && c.mu_mm > 0.0) {
                return bad("mu [mm] (must be > 0)", c.mu_mm);
            }
            if !(c.lambda.is_finite() && c.lambda > 0.0) {
                return bad("lambda (must be > 0)", c.lambda);
            }
        }
        Ok(())
    }

    /// Selection rate [1/min] of particles of size `size_mm` (D5).
    pub fn rate_at(&self, size_mm: f64) -> f64 {
        let normal = self.a_per_min * (size_mm / Self::REFERENCE_SIZE_MM).powf(self.alpha);
        match self.coarse {
            None => normal,
            Some(c) => normal / (1.0 + (size_mm / c.mu_mm).powf(c.lambda)),
        }
    }

    /// Size \[mm\] where the D5 curve peaks, if it has a coarse correction with
    /// `Lambda > alpha > 0`: `x_m = mu (alpha / (Lambda - alpha))^(1/Lambda)`.
    pub fn peak_size_mm(&self) -> Option<f64> {
        let c = self.coarse?;
        (self.alpha > 0.0 && c.lambda > self.alpha)
            .then(|| c.mu_mm * (self.alpha / (c.lambda - self.alpha)).powf(1.0 / c.lambda))
    }
}

/// A selection function: a rule giving each size class its breakage rate [1/min].
#[derive(Debug, Clone, PartialEq)]
pub enum SelectionFunction {
    /// Austin's D5 evaluated at each class's representative size.
    Austin {
        /// The D5 parameters.
        params: AustinSelection,
        /// Which size represents a class.
        convention: SizeConvention,
    },
    /// One rate per class [1/min], pan included or implied (it must be 0 if given).
    Tabulated {
        /// Rates per class, coarsest first.
        rates_per_min: Vec<f64>,
    },
}

impl SelectionFunction {
    /// Selection rates [1/min] of every class of `classes`, pan last (always 0).
    pub fn rates(&self, classes: &SizeClasses) -> Result<Vec<f64>, ModelError> {
        let n = classes.n_classes();
        match self {
            SelectionFunction::Austin { params, convention } => {
                params.validate()?;
                let mut rates: Vec<f64> = (0..n - 1)
                    .map(|k| params.rate_at(convention.size_mm(classes, k)))
                    .collect();
                rates.push(0.0);
                Ok(rates)
            }
            SelectionFunction::Tabulated { rates_per_min } => {
                let mut rates = rates_per_min.clone();
                if rates.len() == n - 1 {
                    rates.push(0.0);
                }
                if rates.len() != n {
                    return Err(ModelError::Dimension(format!(
                        "{} tabulated selection rates for {} classes ({} sieves + pan)",
                        rates_per_min.len(),
                        n,
                        n - 1
                    )));
                }
                if let Some((k, r)) = rates
                    .iter()
                    .enumerate()
                    .find(|(_, r)| !r.is_finite() || **r < 0.0)
                {
                    return Err(ModelError::Selection(format!(
                        "class {} ({}) has selection rate {r} 1/min; rates must be finite and >= 0",
                        k + 1,
                        classes.label(k)
                    )));
                }
                if rates[n - 1] != 0.0 {
                    return Err(ModelError::Selection(format!(
                        "the pan is a sink and cannot break, but its tabulated rate is {} 1/min",
                        rates[n - 1]
                    )));
                }
                Ok(rates)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn power_law_is_the_special_case() {
        let s = AustinSelection::power_law(0.8, 1.2);
        assert_relative_eq!(s.rate_at(1.0), 0.8);
        assert_relative_eq!(s.rate_at(2.0), 0.8 * 2f64.powf(1.2));
        assert!(s.peak_size_mm().is_none());
    }

    #[test]
    fn maximum_form_halves_at_mu_and_peaks_where_the_derivative_vanishes() {
        let s = AustinSelection::with_maximum(1.0, 1.0, 2.0, 3.0);
        assert_relative_eq!(s.rate_at(2.0), 0.5 * 2.0);
        let xm = s.peak_size_mm().unwrap();
        let h = 1e-5;
        let slope = (s.rate_at(xm + h) - s.rate_at(xm - h)) / (2.0 * h);
        assert!(slope.abs() < 1e-8, "slope at the peak {slope}");
    }

    #[test]
    fn rates_cover_every_class_and_the_pan_is_zero() {
        let c = SizeClasses::new(vec![2.0, 1.0, 0.5]).unwrap();
        let f = SelectionFunction::Austin {
            params: AustinSelection::power_law(1.0, 1.0),
            convention: SizeConvention::UpperSize,
        };
        let r = f.rates(&c).unwrap();
        assert_eq!(r.len(), 4);
        assert_relative_eq!(r[0], 2.0 * std::f64::consts::SQRT_2);
        assert_relative_eq!(r[1], 2.0);
        assert_eq!(r[3], 0.0);
        let g = SelectionFunction::Austin {
            params: AustinSelection::power_law(1.0, 1.0),
            convention: SizeConvention::GeometricMean,
        };
        assert_relative_eq!(g.rates(&c).unwrap()[1], 2f64.sqrt());
    }

    #[test]
    fn invalid_parameters_are_refused() {
        let c = SizeClasses::new(vec![2.0, 1.0]).unwrap();
        let bad = SelectionFunction::Austin {
            params: AustinSelection::with_maximum(1.0, 1.0, -1.0, 2.0),
            convention: SizeConvention::UpperSize,
        };
        assert!(bad.rates(&c).unwrap_err().to_string().contains("mu"));
        let tab = SelectionFunction::Tabulated {
            rates_per_min: vec![1.0, -0.1],
        };
        let e = tab.rates(&c).unwrap_err().to_string();
        assert!(e.contains("-0.1") && e.contains("-2.00+1.00"), "{e}");
        let pan = SelectionFunction::Tabulated {
            rates_per_min: vec![1.0, 0.5, 0.1],
        };
        assert!(pan.rates(&c).unwrap_err().to_string().contains("pan"));
    }
}
