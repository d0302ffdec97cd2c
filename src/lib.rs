//! # grindkin
//!
//! Population-balance grinding kinetics for laboratory batch ball mills, with a bundled
//! discrete-element (DEM) simulator of the grinding media.
//!
//! The library holds the science; the `grindkin` binary is a thin command-line layer over
//! it. Equations are cited by their number in the project's theory reference, docs/theory.md (D1-D14).
//!
//! Modules by concern:
//! - [`sizes`]: size classes, class fractions, cumulative passing, P80.
//! - [`pbm`]: the batch population balance (D1-D6): selection and breakage functions,
//!   the exact solver and the general integrator.
//! - [`io`]: `sieves.csv`, `dataset.toml`, `params.toml`, safe output writing.
//! - [`plot`]: line charts and heat maps as PNG + SVG.
//! - [`synth`]: realistic sieve data from known models (tests, reconstructed data sets).
//! - [`fit`]: estimating S_i and B_ij from sieve data (one-size-fraction method, BII,
//!   Moly-Cop-style back-calculation of D5/D6 through D1 and D8, uncertainty).
//! - [`blend`]: multi-component grinding of ore blends (additive, energy-split and
//!   excess-efficiency interaction models).
//! - [`diagnose`]: where model and measurement disagree, which missing physical effect
//!   of docs/theory.md §6 explains it, and how much adding it closes the gap.
//! - [`stats`]: AICc, F and chi-square tests, t, normal and sample quantiles (through
//!   `statrs`), shared by the estimators.
//! - [`quadrature`]: Gaussian rules of the normal and gamma distributions, for mixtures
//!   of particles whose rates or energies vary within a class.
//! - [`dem`]: the soft-sphere DEM of the mill charge (geometry, contact, neighbour search,
//!   integration, measurement).
//! - [`ucm`]: breakage rates from the DEM's collision-energy spectra (D13, D14), calibrated
//!   against fitted rates, predicting other mill conditions.
//! - [`demcal`]: the DEM against a measured mill: calibration of contact coefficients
//!   over designed runs and response surfaces, validation at other conditions, and a
//!   diagnosis of what the DEM misses.
#![warn(missing_docs)]

pub mod blend;
pub mod dem;
pub mod demcal;
pub mod diagnose;
pub mod error;
pub mod fit;
pub mod io;
pub mod pbm;
pub mod plot;
pub mod quadrature;
pub mod sizes;
pub mod stats;
pub mod synth;
pub mod ucm;
