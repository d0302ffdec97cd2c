//! # Reading and writing grindkin's data formats
//!
//! - [`sieves`]: `sieves.csv`, the sieve analyses (`test,time_min,size_mm,retained_g`
//!   and an optional `component`).
//! - [`dataset`]: `dataset.toml` (tests, feeds, compositions, mill conditions) and the
//!   dataset folder that pairs it with `sieves.csv`.
//! - [`params`]: `params.toml`, a breakage model (selection, breakage, sizes).
//! - [`atomic`]: outputs written to a temporary file and renamed, never clobbering a
//!   user's file by accident.
//!
//! Every reading error is a [`DataError`] naming the file, and where known the line, the
//! test and the offending value.

pub mod atomic;
pub mod dataset;
pub mod params;
pub mod sieves;

use std::fmt;
use std::path::{Path, PathBuf};

/// A problem in an input file, with where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct DataError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line, when the problem is on one line.
    pub line: Option<u64>,
    /// The test id, when the problem belongs to one test.
    pub test: Option<String>,
    /// What is wrong, with the offending value.
    pub message: String,
}

impl DataError {
    /// A problem in `file` with no more precise location.
    pub fn new(file: &Path, message: impl Into<String>) -> Self {
        Self {
            file: file.to_path_buf(),
            line: None,
            test: None,
            message: message.into(),
        }
    }

    /// Adds the line.
    pub fn at_line(mut self, line: u64) -> Self {
        self.line = Some(line);
        self
    }

    /// Adds the test id.
    pub fn in_test(mut self, test: &str) -> Self {
        self.test = Some(test.to_string());
        self
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if let Some(test) = &self.test {
            write!(f, ": test '{test}'")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for DataError {}

/// A notice about input data that does not stop the work (e.g. sample losses), to be
/// shown to the user.
#[derive(Debug, Clone, PartialEq)]
pub struct DataWarning {
    /// The file.
    pub file: PathBuf,
    /// The test id.
    pub test: Option<String>,
    /// What was noticed and what was done about it.
    pub message: String,
}

impl fmt::Display for DataWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(test) = &self.test {
            write!(f, ": test '{test}'")?;
        }
        write!(f, ": {}", self.message)
    }
}

/// The 1-based line of byte offset `offset` in `text`.
pub(crate) fn line_of_offset(text: &str, offset: usize) -> u64 {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count() as u64
        + 1
}

/// A TOML parse error as a [`DataError`] with its line.
pub(crate) fn toml_error(file: &Path, text: &str, err: &toml::de::Error) -> DataError {
    let mut e = DataError::new(file, err.message().to_string());
    if let Some(span) = err.span() {
        e = e.at_line(line_of_offset(text, span.start));
    }
    e
}
