//! # Breakage rates from mill mechanics: the UCM coupling of DEM spectra to the PBM
//!
//! The DEM ([`crate::dem`]) says how often the balls collide and with what energy; the
//! PBM ([`crate::pbm`]) needs the selection rates `S_i` and breakage distribution `b_ij`
//! of an ore. This module joins them in the manner of Powell's Unified Comminution Model
//! and Tavares' mechanistic model (docs/theory.md D13, D14): each collision catches a
//! small bed of ore ([`capture`]), gives it a specific energy, and the ore's breakage
//! response ([`response`]) says how likely a particle is to break at that energy and
//! where its fragments go. Summing over the spectrum ([`rates`]) gives `S_i` and `b_ij`,
//! and the batch solver gives the product. A few ore and capture parameters are
//! calibrated at one mill condition against rates fitted from batch tests
//! ([`calibrate()`]); the calibrated ore then predicts other conditions from their spectra.
//!
//! - [`spectrum`]: a DEM run's collision-energy spectra (`spectra.csv`, `summary.json`)
//!   and their checks (no events, wrong units, energy balance, media).
//! - [`response`]: breakage probability (Vogel-Peukert, Tavares) and progeny (t10 with a
//!   t-family, or Austin's B).
//! - [`capture`]: the caught monolayer, the share of events catching ore, the energy split.
//! - [`ore`]: [`UcmOre`], the ore as the UCM sees it, describing its own parameters with
//!   their provenance; [`mod@file`] reads and writes it as `ore.toml`.
//! - [`rates`]: `S_i` and `b_ij` from a spectrum (D13), and D14 kept bin by bin.
//! - [`mod@predict`]: PSDs through the batch solver, time to a target P80, energy per tonne.
//! - [`mod@calibrate`]: fitting the ore and capture parameters to fitted rates, with
//!   uncertainty and identifiability flags.
//! - [`report`]: the report folders of `grindkin ucm` (plots, CSV, JSON).
//!
//! The model, every parameter with its provenance, and the workflow: `docs/ucm.md`.

pub mod calibrate;
pub mod capture;
pub mod file;
pub mod ore;
pub mod predict;
pub mod rates;
pub mod report;
pub mod response;
pub mod spectrum;

pub use calibrate::{calibrate, Calibration, CalibrationSettings, RateTarget};
pub use capture::{Capture, CaptureShare, EnergySplit};
pub use ore::{Provenance, SurfaceBreakage, UcmOre};
pub use predict::{predict, time_to_p80, UcmPrediction};
pub use rates::{BinResolved, Charge, UcmRates};
pub use response::{BreakageResponse, Progeny, TFamily};
pub use spectrum::{
    CollisionSpectrum, ContactPair, EnergyKind, MillRun, SpectrumBin, SpectrumError,
};

use crate::error::{ModelError, SolveError};
use crate::io::DataError;
use thiserror::Error;

/// What can go wrong in the UCM coupling.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum UcmError {
    /// A spectrum that cannot be used.
    #[error(transparent)]
    Spectrum(#[from] SpectrumError),
    /// A problem in an input file (ore.toml, params.toml, a dataset).
    #[error(transparent)]
    Data(#[from] DataError),
    /// An invalid model (sizes, breakage matrix).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The batch solver failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// The ore hold-up is not a positive mass.
    #[error(
        "the ore hold-up is {0} kg: it must be the positive mass of ore in the mill (rates \
         scale as 1/H: each particle is caught less often when there is more ore)"
    )]
    Holdup(f64),
    /// Any other invalid input, with what is wrong.
    #[error("{0}")]
    Input(String),
}
