//! `grindkin fit`: Austin S_i and B_ij from the sieve analyses of a dataset, by the
//! one-size-fraction method or a global back-calculation (BallParam_Batch style).

use crate::common::{
    commit_output, dataset_inputs, load_dataset, open_report, overwrite, parse_pair, parse_weights,
    AcceptArgs,
};
use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, ValueEnum};
use grindkin::fit::report::{params_metadata, text_summary, to_json, FitReport};
use grindkin::fit::{
    fit_dataset, CovarianceKind, FitData, FitOptions, Fitter, GlobalMethod, GlobalSearch, Method,
    Objective, ScreenWeights, SelectionChoice,
};
use grindkin::io::atomic::write_atomic;
use grindkin::io::dataset::Dataset;
use grindkin::io::output::ensure_not_an_input;
use grindkin::io::params::params_to_toml;
use grindkin::pbm::SizeConvention;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum MethodArg {
    /// First-order rates (D4) and BII breakage (D7) per mono-sized feed, then D5/D6
    /// regressions.
    OneSize,
    /// All D5 and D6 parameters at once from every distribution (D1 + D8).
    Backcalc,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ObjectiveArg {
    /// D8: weighted relative error on retained fractions (denominator floored).
    Relative,
    /// Weighted absolute error on cumulative % passing.
    Passing,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum SelectionArg {
    /// Full D5 if the first-order rates show a maximum, else the pure power law.
    Auto,
    /// Full D5 with its coarse-size maximum (mu, lambda).
    Full,
    /// Pure power law S = a x^alpha.
    PowerLaw,
    /// A free-form rate per class, held smooth by a roughness penalty whose weight is
    /// chosen by cross-validation (D23); the D5 fit is reported beside it.
    Free,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum BreakageArg {
    /// One D6 for every parent class.
    Shared,
    /// Its own D6 for every feed class of the mono-sized tests.
    PerFeed,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ConventionArg {
    /// Upper size of the class (Austin; the project default).
    Upper,
    /// Geometric mean of the class bounds (Moly-Cop).
    Geometric,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum GlobalArg {
    /// Multi-start Levenberg-Marquardt alone.
    None,
    /// argmin's particle swarm over the search box, then LM from its best points.
    Pso,
    /// argmin's Nelder-Mead from many starts, then LM from its best end points.
    NelderMead,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum CovarianceArg {
    /// Cluster-robust by sieve analysis where possible, classical otherwise.
    Auto,
    /// s^2 (J^T J)^-1.
    Classical,
    /// Cluster-robust (CR3) by sieve analysis.
    Robust,
}

/// Arguments of `grindkin fit`.
#[derive(Args, Debug)]
pub struct FitArgs {
    /// The dataset folder (dataset.toml + sieves.csv).
    dataset: PathBuf,
    /// Estimation method.
    #[arg(long, value_enum, default_value = "backcalc")]
    method: MethodArg,
    /// Write the fitted model to this params.toml (with a [fit] table of metadata).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the result as JSON on stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// Write a report folder: plots (PNG + SVG), residuals.csv, fit.json, summary.md.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Objective of the back-calculation.
    #[arg(long, value_enum, default_value = "relative")]
    objective: ObjectiveArg,
    /// Floor of D8's denominator [fraction of the sample]; 0 is the literal D8.
    #[arg(long, default_value_t = Objective::DEFAULT_FLOOR, allow_negative_numbers = true)]
    floor: f64,
    /// Form of the selection function D5.
    #[arg(long, value_enum, default_value = "auto")]
    selection: SelectionArg,
    /// Size representing a class in D5.
    #[arg(long, value_enum, default_value = "upper")]
    size_convention: ConventionArg,
    /// Fit delta (non-normalisable breakage, D6); default delta = 0.
    #[arg(long)]
    delta: bool,
    /// Breakage function D6: one for every parent (shared), or its own (phi, gamma,
    /// beta) for every feed class of the mono-sized tests, the other parents sharing one
    /// (per-feed, the thesis's per-class table; parameters phi_k, gamma_k, beta_k).
    #[arg(long, value_enum, default_value = "shared")]
    breakage: BreakageArg,
    /// Hold a parameter fixed, NAME=VALUE (repeatable or comma-separated), e.g.
    /// --fix lambda=3 --fix beta=5.
    #[arg(long, value_delimiter = ',')]
    fix: Vec<String>,
    /// Screen weight, SIZE_MM=WEIGHT (repeatable or comma-separated; SIZE "pan" or 0 for
    /// the pan; weight 0 drops a screen). Overrides [fit] screen_weights of dataset.toml.
    #[arg(long, value_delimiter = ',')]
    weight: Vec<String>,
    /// The ore to fit when the dataset holds tests of several ores.
    #[arg(long)]
    ore: Option<String>,
    /// Spread starts of the multi-start search, in addition to the one-size estimates and
    /// the defaults.
    #[arg(long, default_value_t = 6, allow_negative_numbers = true)]
    starts: usize,
    /// Covariance estimator of the standard errors.
    #[arg(long, value_enum, default_value = "auto")]
    covariance: CovarianceArg,
    /// Global search of the back-calculation before its multi-start Levenberg-Marquardt,
    /// for objectives with false valleys that every start falls into.
    #[arg(long, value_enum, default_value = "none")]
    global: GlobalArg,
    /// Replace an existing --out file; write into a --report folder not made by grindkin,
    /// or replace files of it the user changed. Never replaces an input.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    accept: AcceptArgs,
}

fn options(args: &FitArgs) -> Result<FitOptions> {
    let mut fixed = Vec::new();
    for f in &args.fix {
        fixed.push(parse_pair(f, "--fix", "lambda=3")?);
    }
    if !(args.floor.is_finite() && args.floor >= 0.0) {
        bail!(
            "--floor {}: must be a fraction >= 0 (e.g. 0.005)",
            args.floor
        );
    }
    Ok(FitOptions {
        method: match args.method {
            MethodArg::OneSize => Method::OneSize,
            MethodArg::Backcalc => Method::BackCalc,
        },
        selection: match args.selection {
            SelectionArg::Auto => SelectionChoice::Auto,
            SelectionArg::Full => SelectionChoice::Full,
            SelectionArg::PowerLaw => SelectionChoice::PowerLaw,
            SelectionArg::Free => SelectionChoice::Free,
        },
        convention: match args.size_convention {
            ConventionArg::Upper => SizeConvention::UpperSize,
            ConventionArg::Geometric => SizeConvention::GeometricMean,
        },
        fit_delta: args.delta,
        per_feed_breakage: matches!(args.breakage, BreakageArg::PerFeed),
        objective: match args.objective {
            ObjectiveArg::Relative => Objective::RelativeRetained { floor: args.floor },
            ObjectiveArg::Passing => Objective::AbsolutePassing,
        },
        fixed,
        fitter: Fitter {
            spread_starts: args.starts,
            ..Fitter::default()
        },
        covariance: match args.covariance {
            CovarianceArg::Auto => CovarianceKind::Auto,
            CovarianceArg::Classical => CovarianceKind::Classical,
            CovarianceArg::Robust => CovarianceKind::ClusterRobust,
        },
        global: GlobalSearch::of(match args.global {
            GlobalArg::None => GlobalMethod::None,
            GlobalArg::Pso => GlobalMethod::ParticleSwarm,
            GlobalArg::NelderMead => GlobalMethod::NelderMead,
        }),
        ..FitOptions::default()
    })
}

fn weights(args: &FitArgs, dataset: &Dataset) -> Result<ScreenWeights> {
    Ok(ScreenWeights::from_dataset(dataset).with_overrides(&parse_weights(&args.weight)?))
}

/// Runs `grindkin fit`.
pub fn run(args: FitArgs) -> Result<()> {
    let opts = options(&args)?;
    let dataset = load_dataset(&args.dataset, &args.accept)?;
    let data = FitData::from_dataset(&dataset, &weights(&args, &dataset)?, args.ore.as_deref())?;
    // Check the outputs before the work, so a refused output does not waste a fit.
    let inputs = dataset_inputs(&args.dataset);
    if let Some(out) = &args.out {
        ensure_not_an_input(out, &inputs)?;
        if out.exists() && !args.force {
            bail!(
                "{} exists; refusing to overwrite it (pass --force to replace it)",
                out.display()
            );
        }
    }
    let report = open_report(
        args.report.as_deref(),
        "fit --report",
        args.force,
        &args.dataset,
    )?;

    let bar = if opts.method == Method::BackCalc {
        let b = ProgressBar::with_draw_target(
            Some(opts.fitter.spread_starts as u64 + 2),
            ProgressDrawTarget::stderr(),
        );
        b.set_style(
            ProgressStyle::with_template("fitting {bar:30} {pos}/{len} starts {elapsed}")
                .map_err(|e| anyhow!("{e}"))?,
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let observer = |p: grindkin::fit::FitProgress| {
        bar.set_length(p.total as u64);
        bar.set_position(p.finished as u64);
    };
    let result = fit_dataset(&data, &opts, Some(&observer))?;
    bar.finish_and_clear();

    if let Some(folder) = report {
        let report = FitReport {
            result: &result,
            data: &data,
        };
        commit_output(folder, &report)?;
    }
    if let Some(out) = &args.out {
        let model = result.model.ore_model(&result.values(), &data.reference);
        let text = params_to_toml(&model, Some(&params_metadata(&result, &data)));
        write_atomic(out, text.as_bytes(), overwrite(args.force))
            .with_context(|| format!("writing the fitted model to {}", out.display()))?;
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&to_json(&result, &data))?
        );
    } else {
        print!("{}", text_summary(&result, &data));
        if let Some(out) = &args.out {
            println!("model written to {}", out.display());
        }
        if let Some(dir) = &args.report {
            println!("report written to {}", dir.join("summary.md").display());
        }
    }
    Ok(())
}
