//! # Discrete-element simulation of the grinding media
//!
//! Placeholder: the engine lands with the DEM issue.
