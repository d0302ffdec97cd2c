//! Helpers shared by the subcommands: argument parsing and output.

use anyhow::{bail, Context, Result};
use grindkin::io::atomic::Overwrite;

/// Parses a comma-separated list of grinding times in minutes.
pub fn parse_times(text: &str) -> Result<Vec<f64>> {
    let mut times = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let t: f64 = part
            .parse()
            .with_context(|| format!("--times: '{part}' is not a number of minutes"))?;
        if !t.is_finite() || t < 0.0 {
            bail!("--times: {t} min is not a valid grinding time (must be >= 0)");
        }
        times.push(t);
    }
    if times.is_empty() {
        bail!("--times: give at least one grinding time, e.g. --times 0.5,1,2,5");
    }
    if times.windows(2).any(|w| w[1] < w[0]) {
        bail!("--times: list the times in increasing order (got {text})");
    }
    Ok(times)
}

/// The overwrite mode of a `--force` flag.
pub fn overwrite(force: bool) -> Overwrite {
    if force {
        Overwrite::Replace
    } else {
        Overwrite::Refuse
    }
}

/// Prints data warnings to stderr.
pub fn print_warnings<W: std::fmt::Display>(warnings: &[W]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}
