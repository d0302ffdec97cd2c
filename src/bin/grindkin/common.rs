//! Helpers shared by the subcommands: argument parsing and output.

use anyhow::{anyhow, bail, Context, Result};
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

/// Parses `NAME=VALUE` of option `flag` (the error shows `example`).
pub fn parse_pair(text: &str, flag: &str, example: &str) -> Result<(String, f64)> {
    let (name, value) = text
        .split_once('=')
        .ok_or_else(|| anyhow!("{flag} {text}: expected NAME=VALUE, e.g. {flag} {example}"))?;
    let v: f64 = value
        .trim()
        .parse()
        .map_err(|_| anyhow!("{flag} {text}: '{value}' is not a number"))?;
    Ok((name.trim().to_string(), v))
}

/// Parses `--weight SIZE_MM=WEIGHT` values (`pan` or 0 for the pan) into `(size_mm,
/// weight)` overrides of [`grindkin::fit::ScreenWeights`].
pub fn parse_weights(values: &[String]) -> Result<Vec<(f64, f64)>> {
    let mut more = Vec::new();
    for w in values {
        let (size, weight) = parse_pair(w, "--weight", "0.063=0.5")?;
        let size_mm = if size.eq_ignore_ascii_case("pan") {
            0.0
        } else {
            size.parse::<f64>().map_err(|_| {
                anyhow!("--weight {w}: '{size}' is not a sieve size in mm (or 'pan')")
            })?
        };
        more.push((size_mm, weight));
    }
    Ok(more)
}
