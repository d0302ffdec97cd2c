//! # Error types of the modelling core
//!
//! One enum per concern, as the library's convention: [`ModelError`] for invalid model
//! definitions (sizes, selection and breakage functions, distributions) and [`SolveError`]
//! for failures of a solver on a valid model. I/O errors with file and line context live
//! in [`crate::io`].

use thiserror::Error;

/// A model definition that is physically or mathematically invalid.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    /// The sieve list or class definition is invalid.
    #[error("size classes: {0}")]
    Sizes(String),
    /// A size distribution is invalid (wrong length, negative or non-finite entries).
    #[error("size distribution: {0}")]
    Psd(String),
    /// A selection function is invalid (negative rate, bad parameter).
    #[error("selection function: {0}")]
    Selection(String),
    /// A breakage function or matrix is invalid (B not monotone, b not summing to 1, ...).
    #[error("breakage function: {0}")]
    Breakage(String),
    /// Sizes of the parts of a model do not match each other.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
}

/// A solver failed on a valid model.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SolveError {
    /// The model itself is invalid.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The explicit integrator detected stiffness; the message says where and what to do.
    #[error(
        "the grinding equations became stiff at t = {time_min:.4} min (rates far apart); \
         use the exact linear solver or the implicit integrator (Integrator::Implicit)"
    )]
    Stiff {
        /// Grinding time where stiffness was detected \[min\].
        time_min: f64,
    },
    /// The integrator needed more steps than allowed.
    #[error("the integrator stopped at t = {time_min:.4} min after {steps} steps: {reason}")]
    Integration {
        /// Grinding time where it stopped \[min\].
        time_min: f64,
        /// Steps taken.
        steps: u32,
        /// What went wrong.
        reason: String,
    },
    /// A requested output time is invalid (negative, not finite, or not increasing).
    #[error("grinding times must be finite, non-negative and increasing: got {0}")]
    Times(String),
    /// The solution left the physical domain (negative mass, mass not conserved).
    #[error("the solution is unphysical: {0}")]
    Unphysical(String),
}
