//! # An ore's breakage model on a sieve series
//!
//! [`OreModel`] bundles what `params.toml` describes: the size classes, the selection
//! function (D5 or tabulated) and the breakage function (D6 or tabulated). It builds the
//! linear batch model (D1) and predicts product size distributions.

use crate::error::{ModelError, SolveError};
use crate::pbm::batch::BatchGrinding;
use crate::pbm::breakage::BreakageFunction;
use crate::pbm::selection::SelectionFunction;
use crate::sizes::SizeClasses;

/// An ore's breakage model: size classes, selection and breakage functions.
#[derive(Debug, Clone, PartialEq)]
pub struct OreModel {
    /// The size classes the model is evaluated on.
    pub classes: SizeClasses,
    /// Selection function S_i [1/min].
    pub selection: SelectionFunction,
    /// Breakage function B_ij.
    pub breakage: BreakageFunction,
}

/// A predicted batch grind: class fractions at each time.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Grinding times \[min\].
    pub times_min: Vec<f64>,
    /// Class mass fractions per time, pan last, each summing to 1.
    pub fractions: Vec<Vec<f64>>,
}

impl OreModel {
    /// The linear batch model (D1) of this ore, validated.
    pub fn batch(&self) -> Result<BatchGrinding, ModelError> {
        BatchGrinding::from_functions(&self.classes, &self.selection, &self.breakage)
    }

    /// Predicted class fractions at `times_min` for a feed given as class masses or
    /// fractions (normalised here).
    pub fn predict(&self, feed: &[f64], times_min: &[f64]) -> Result<Prediction, SolveError> {
        let feed = self.classes.fractions_from_retained(feed)?;
        let fractions = self.batch()?.solve(&feed, times_min)?;
        Ok(Prediction {
            times_min: times_min.to_vec(),
            fractions,
        })
    }
}
