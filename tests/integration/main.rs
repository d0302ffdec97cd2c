//! grindkin's integration tests, in one binary so the suite links once (ripgrep's layout).

mod cli_predict;
mod data_errors;
mod pbm_properties;
mod pbm_references;
