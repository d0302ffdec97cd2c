//! # The batch population balance
//!
//! - [`selection`]: selection functions S_i (Austin D5, tabulated).
//! - [`breakage`]: breakage functions B_ij / b_ij (Austin D6, tabulated) and their
//!   validated matrix (D2).
//! - [`batch`]: the exact solution of the linear batch equation D1 (Reid D3, matrix
//!   exponential).
//! - [`expm`]: the exponential of a lower-triangular matrix (scaling and squaring,
//!   stepped between output times), the robust path of the exact solvers.
//! - [`blend`]: several ores ground together, each component's rates scaled by an
//!   interaction factor (energy split, excess efficiency).
//! - [`false_time`]: a charge of sub-populations with a common slowdown, solved exactly
//!   (Reid's form in a false time, or the exponential of an augmented system).
//! - [`kinetics`]: models whose rates depend on time or state.
//! - [`integrate()`]: the general integrator for those models.
//! - [`model`]: an ore model (classes + selection + breakage) and its predictions.
//! - [`effects`]: effects beyond first-order grinding (fines cushioning, strength
//!   distribution, chipping) as forward models.

pub mod batch;
pub mod blend;
pub mod breakage;
pub mod effects;
pub mod expm;
pub mod false_time;
pub mod integrate;
pub mod kinetics;
pub mod model;
pub mod selection;

pub use batch::{Accuracy, BatchGrinding, BatchWorkspace, ExactMethod, ReidSolution};
pub use breakage::{AustinBreakage, BreakageFunction, BreakageMatrix};
pub use false_time::{Population, PopulationGrinding, PopulationWorkspace};
pub use integrate::{integrate, Integrator, IntegratorSettings, Trajectory};
pub use kinetics::{GrindingKinetics, SelectionRates, VariableRateGrinding};
pub use model::{OreModel, Prediction};
pub use selection::{AustinSelection, CoarseCorrection, SelectionFunction, SizeConvention};
