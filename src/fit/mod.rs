//! # Estimating Austin S_i and B_ij from batch sieve data
//!
//! The job users do most: turn the sieve analyses of laboratory batch tests into ore
//! breakage parameters (D5 selection, D6 breakage) they can trust, with honest
//! uncertainty. The pieces follow argmin's separation of problem and solver:
//!
//! - [`data`]: a dataset as the estimators see it ([`FitData`]): measured feeds, ground
//!   products as class fractions, mono-sized feed classes, per-screen weights
//!   ([`ScreenWeights`]), and the checks on bad input.
//! - [`params`]: how a model describes its parameters ([`Parameter`]: name, unit, bounds,
//!   [`Transform`], start, fixed) and the map to the fitter's unbounded coordinates.
//! - [`model`]: the [`ForwardModel`] trait (parameters in, predicted distributions of every
//!   test and time out) and the standard [`AustinModel`] (D1 + D5 + D6, solved exactly).
//!   New models (blend interactions, fines cushioning, strength distributions, chipping)
//!   implement this trait and reuse everything else.
//! - [`objective`]: residuals of predictions against data ([`Objective`]: D8's weighted
//!   relative error on retained fractions, or absolute error on cumulative passing),
//!   the RMSE of cumulative % passing, and [`BatchProblem`], which joins a model, data
//!   and objective into a least-squares problem.
//! - [`lsq`]: the solver, Levenberg-Marquardt with multi-start ([`Fitter`]), never
//!   letting a failed evaluation through as NaN.
//! - [`crossval`]: leave-one-time-out prediction errors ([`Heldout`]).
//! - [`global`]: an optional global search phase before LM ([`GlobalSearch`]: argmin's
//!   particle swarm or Nelder-Mead from many starts, run through argmin's `Executor`),
//!   for objectives with false valleys that every multi-start point falls into.
//! - [`uncertainty`]: standard errors, 95 % intervals and correlations from the Jacobian
//!   at the optimum, and identifiability [`Flag`]s.
//! - [`one_size`]: the one-size-fraction method (first-order plots D4, BII D7, and the
//!   D5/D6 regressions).
//! - [`workflow`]: the two methods behind `grindkin fit` ([`fit_dataset`]).
//! - [`report`]: JSON, `params.toml` metadata, plots and the markdown summary.

pub mod crossval;
pub mod data;
pub mod global;
pub mod lsq;
pub mod model;
pub mod objective;
pub mod one_size;
pub mod params;
pub mod report;
pub mod uncertainty;
pub mod workflow;

pub use crossval::{leave_one_time_out, Heldout};
pub use data::{FitData, FitError, FitTest, ScreenWeights};
pub use global::{GlobalMethod, GlobalReport, GlobalSearch};
pub use lsq::{
    ConvergenceStatus, FitOutcome, FitProgress, FitStage, Fitter, LeastSquares, LmSettings,
    LocalFit,
};
pub use model::{AustinModel, ForwardModel, Predictions, SelectionForm};
pub use objective::{passing_rmse_pct, BatchProblem, Objective};
pub use one_size::{OneSizeAnalysis, OneSizeSettings};
pub use params::{Parameter, ParameterLayout, Transform};
pub use uncertainty::{CovarianceKind, Flag, FlagKind, Uncertainty};
pub use workflow::{fit_dataset, FitOptions, FitResult, Method, SelectionChoice};
