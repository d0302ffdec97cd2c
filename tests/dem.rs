//! Integration tests of the bundled DEM (`grindkin::dem`), one binary with a module per
//! topic (one link step). Each module opens with the physics it checks.
//!
//! The suite runs as `cargo test --release`; everything here takes well under a minute
//! on two cores. Heavier checks are `#[ignore]`d with a note on how to run them.

mod dem {
    mod binary_impact;
    mod cli;
    pub mod common;
    mod config_errors;
    mod determinism;
    mod energy;
    mod examples;
    mod mill;
    mod repose;
    mod shell_ball;
}
