//! # grindkin
//!
//! Population-balance grinding kinetics for laboratory batch ball mills, with a bundled
//! discrete-element (DEM) simulator of the grinding media.
//!
//! The library holds the science; the `grindkin` binary is a thin command-line layer over
//! it. Equations are cited by their number in the project's domain brief (D1-D14).
//!
//! Modules by concern:
//! - [`dem`]: the soft-sphere DEM of the mill charge (geometry, contact, neighbour search,
//!   integration, measurement).
#![warn(missing_docs)]

pub mod dem;
