//! `grindkin blend`: ore blends measured against additive and interaction models, and
//! what-if predictions for any composition.

use crate::common::{commit_output, load_dataset, open_report, parse_times, AcceptArgs};
use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, ValueEnum};
use grindkin::blend::fit::{study_blends, what_if, BlendOptions};
use grindkin::blend::report::{to_json, to_text, BlendReport};
use grindkin::fit::SelectionChoice;
use std::path::PathBuf;

/// D5 form of the pure-ore fits.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Selection {
    /// Full D5 if the data call for it (a visible maximum, or an F test), else the power law.
    Auto,
    /// The pure power law.
    PowerLaw,
    /// The full D5 with its coarse-size maximum.
    Full,
}

/// Arguments of `grindkin blend`.
#[derive(Args, Debug)]
pub struct BlendArgs {
    /// Dataset folder with pure-ore tests and blend tests.
    dataset: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Write a report folder (markdown + PNG/SVG plots + JSON).
    #[arg(long)]
    report: Option<PathBuf>,
    /// What-if composition, e.g. S=0.4,L=0.2,N=0.4 (shares sum to 1).
    #[arg(long)]
    composition: Option<String>,
    /// Target P80 [mm] for the what-if: the grinding time to reach it is reported.
    #[arg(long, allow_negative_numbers = true)]
    target_p80: Option<f64>,
    /// Times [min] of the what-if PSDs (default: the blend tests' times).
    #[arg(long, allow_hyphen_values = true)]
    times: Option<String>,
    /// Longest grinding time searched for the target [min].
    #[arg(long, default_value_t = 240.0, allow_negative_numbers = true)]
    max_time: f64,
    /// D5 form of the pure-ore fits.
    #[arg(long, value_enum, default_value_t = Selection::Auto)]
    selection: Selection,
    /// Write into a --report folder not made by grindkin, or replace files of it the user
    /// changed. Never replaces an input.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    accept: AcceptArgs,
}

fn parse_composition(text: &str) -> Result<Vec<(String, f64)>> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, x) = part
            .split_once('=')
            .ok_or_else(|| anyhow!("--composition: '{part}' is not ORE=SHARE (e.g. S=0.4)"))?;
        let x: f64 = x
            .trim()
            .parse()
            .with_context(|| format!("--composition: share '{x}' of {name} is not a number"))?;
        if !(0.0..=1.0).contains(&x) {
            bail!("--composition: share {x} of {name} is outside [0, 1]");
        }
        out.push((name.trim().to_string(), x));
    }
    let sum: f64 = out.iter().map(|p| p.1).sum();
    if out.is_empty() || (sum - 1.0).abs() > 1e-6 {
        bail!("--composition {text}: the shares sum to {sum}, not 1");
    }
    Ok(out)
}

pub fn run(args: BlendArgs) -> Result<()> {
    let dataset = load_dataset(&args.dataset, &args.accept)?;
    let composition = args
        .composition
        .as_deref()
        .map(parse_composition)
        .transpose()?;
    if args.target_p80.is_some() && composition.is_none() {
        bail!("--target-p80 needs --composition (the blend to grind to it)");
    }
    if let Some(t) = args.target_p80 {
        if !(t.is_finite() && t > 0.0) {
            bail!("--target-p80 {t}: the target must be a positive size in mm");
        }
    }
    if !(args.max_time.is_finite() && args.max_time > 0.0) {
        bail!(
            "--max-time {}: the longest grinding time searched must be a positive number of minutes",
            args.max_time
        );
    }
    let times = args.times.as_deref().map(parse_times).transpose()?;
    let report = open_report(
        args.report.as_deref(),
        "blend --report",
        args.force,
        &args.dataset,
    )?;
    let mut options = BlendOptions::default();
    options.ore_fit.selection = match args.selection {
        Selection::Auto => SelectionChoice::Auto,
        Selection::PowerLaw => SelectionChoice::PowerLaw,
        Selection::Full => SelectionChoice::Full,
    };
    let study = study_blends(&dataset, &options)?;
    let what = match &composition {
        Some(c) => {
            let first = &study.blend.blends[0];
            let times = match &times {
                Some(t) => t.clone(),
                None => study.blend.data.tests[first.total_target].times_min.clone(),
            };
            Some(what_if(
                &study,
                c,
                first.feed_class,
                &times,
                args.target_p80,
                args.max_time,
            )?)
        }
        None => None,
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&to_json(&study, what.as_ref()))?
        );
    } else {
        print!("{}", to_text(&study, what.as_ref()));
    }
    if let (Some(folder), Some(dir)) = (report, &args.report) {
        let report = BlendReport {
            study: &study,
            what_if: what.as_ref(),
        };
        commit_output(folder, &report)?;
        eprintln!("wrote the report to {}", dir.join("summary.md").display());
    }
    Ok(())
}
