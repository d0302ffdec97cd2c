//! `grindkin ucm ...`: breakage rates from the DEM's collision spectra (docs/ucm.md).
//!
//! - `ucm predict`: S_i and b_ij of an ore (ore.toml) in the mill of one DEM run, and the
//!   batch grind of a feed through the exact solver;
//! - `ucm calibrate`: the ore's few response and capture parameters fitted so its rates
//!   at the reference run match the rates of a `grindkin fit` params.toml, written as
//!   ore.toml with their uncertainty;
//! - `ucm compare`: several runs side by side (rates, time and energy to a target P80).

use crate::common::{commit_output, load_dataset, open_output, overwrite, parse_times, AcceptArgs};
use crate::predict::{feed_class, feed_from_test};
use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, Subcommand};
use grindkin::fit::lsq::FitProgress;
use grindkin::io::atomic::write_atomic;
use grindkin::io::dataset::Dataset;
use grindkin::io::output::{ensure_not_an_input, OutputFolder};
use grindkin::io::params::read_params;
use grindkin::pbm::OreModel;
use grindkin::sizes::SizeClasses;
use grindkin::synth::study::SyntheticStudy;
use grindkin::ucm::calibrate::{
    calibrate, default_free, nip_limit_start, CalibrationSettings, RateTarget,
};
use grindkin::ucm::file::{ore_to_toml, read_ore};
use grindkin::ucm::predict::{compare, condition, ConditionOutcome};
use grindkin::ucm::report::{compare_table, CalibrationReport, CompareReport, ReportContent};
use grindkin::ucm::{Charge, CollisionSpectrum, ContactPair, Progeny, UcmOre, UcmPrediction};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// UCM subcommands.
#[derive(Subcommand)]
pub enum UcmCommand {
    /// Rates of an ore in the mill of a DEM run, and the product of a batch grind.
    Predict(PredictArgs),
    /// Fit an ore's response and capture parameters so its rates at a reference DEM run
    /// match the rates of a `grindkin fit` params.toml.
    Calibrate(CalibrateArgs),
    /// Several DEM runs (speed, filling, lifters, drum shape) side by side: rates, time
    /// and energy to a target P80.
    Compare(CompareArgs),
}

/// The feed and charge options every subcommand shares.
#[derive(Args, Debug)]
pub struct FeedArgs {
    /// Ore in the mill [kg] (the hold-up of the batch test).
    #[arg(long)]
    holdup_kg: f64,
    /// The feed: a size class such as -2.36+2.00 (all feed in that class), or a test id
    /// whose time-0 analysis in --data is the feed.
    #[arg(long, allow_hyphen_values = true)]
    feed: String,
    /// Dataset folder or sieves.csv holding the test named by --feed.
    #[arg(long)]
    data: Option<PathBuf>,
    #[command(flatten)]
    accept: AcceptArgs,
}

/// Arguments of `grindkin ucm predict`.
#[derive(Args, Debug)]
pub struct PredictArgs {
    /// A `grindkin dem run` output folder (spectra.csv + summary.json).
    #[arg(long)]
    spectra: PathBuf,
    /// The ore (ore.toml, e.g. as written by `grindkin ucm calibrate`).
    #[arg(long)]
    ore: PathBuf,
    #[command(flatten)]
    feed: FeedArgs,
    /// Grinding times in minutes, comma-separated and increasing, e.g. 0.5,1,2,5.
    #[arg(long)]
    times: String,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// Arguments of `grindkin ucm calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The reference `grindkin dem run` folder: the mill the batch tests were ground in.
    #[arg(long)]
    spectra: PathBuf,
    /// The rates to match: a params.toml written by `grindkin fit`.
    #[arg(long)]
    fit: PathBuf,
    /// Write the calibrated ore here (ore.toml).
    #[arg(long)]
    out: PathBuf,
    /// Ore in the mill during the batch tests [kg].
    #[arg(long)]
    holdup_kg: f64,
    /// The dataset the fit was made from (its mono-sized feed classes are the classes
    /// with data); default: the dataset named in the fit's [fit] source.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Start from this ore.toml (its classes must be the fit's) instead of the research
    /// note's placeholders with the fit's breakage function as progeny.
    #[arg(long)]
    start: Option<PathBuf>,
    /// Parameters to calibrate, comma-separated (default theta_c,e_inf,d0 for a Tavares
    /// response, theta_c,f_mat,x_wmin for Vogel-Peukert); the others stay fixed.
    #[arg(long, value_delimiter = ',')]
    free: Vec<String>,
    /// Add a nip limit (particles too big to be nipped, docs/ucm.md) to the start ore
    /// if it has none, started from the fit's D5 maximum (mu, Lambda); name
    /// nip_ratio and nip_exponent in --free to calibrate them.
    #[arg(long)]
    nip_limit: bool,
    /// Write a report folder (rates against the fit, spectrum, reference grind).
    #[arg(long)]
    report: Option<PathBuf>,
    #[command(flatten)]
    accept: AcceptArgs,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Replace an existing --out file and write into a report folder grindkin did not make.
    #[arg(long)]
    force: bool,
}

/// Arguments of `grindkin ucm compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// `grindkin dem run` output folders, one per mill condition.
    #[arg(long, num_args = 1.., required = true)]
    spectra: Vec<PathBuf>,
    /// The ore (ore.toml).
    #[arg(long)]
    ore: PathBuf,
    #[command(flatten)]
    feed: FeedArgs,
    /// Target P80 [mm].
    #[arg(long)]
    target_p80: f64,
    /// Grinding times of the predicted PSDs [min] (default: the thesis's 0.5-30 min).
    #[arg(long)]
    times: Option<String>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Write a report folder (table, rates, spectra and PSD plots).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write into a report folder grindkin did not make.
    #[arg(long)]
    force: bool,
}

pub fn run(cmd: UcmCommand) -> Result<()> {
    match cmd {
        UcmCommand::Predict(a) => run_predict(a),
        UcmCommand::Calibrate(a) => run_calibrate(a),
        UcmCommand::Compare(a) => run_compare(a),
    }
}

/// The feed of `args` as class fractions on `classes`, and the class it names (if any).
fn feed_of(classes: &SizeClasses, args: &FeedArgs) -> Result<(Vec<f64>, Option<usize>)> {
    match feed_class(classes, &args.feed) {
        Some(class) => {
            let class = class?;
            let mut f = vec![0.0; classes.n_classes()];
            f[class] = 1.0;
            Ok((f, Some(class)))
        }
        None => Ok((
            feed_from_test(
                classes,
                &args.feed,
                args.data.as_deref(),
                args.accept.acceptance(),
            )?,
            None,
        )),
    }
}

/// Reads a run folder's spectra and checks its media against the ore's; a note when the
/// ore names no media.
fn spectrum_for(
    dir: &Path,
    ore: &UcmOre,
    ore_file: &str,
    notes: &mut Vec<String>,
) -> Result<CollisionSpectrum> {
    let s = CollisionSpectrum::read(dir)?;
    match &ore.media_mm {
        Some(m) => s.check_media(m, ore_file)?,
        None => notes.push(format!(
            "{ore_file} names no [media]: the balls of {} were not checked against the ore's tests",
            dir.display()
        )),
    }
    let balance = s.energy_balance();
    if !balance.closes() {
        notes.push(format!("{}: {}", s.source.display(), balance.describe()));
    }
    Ok(s)
}

fn by_pair_json(p: &UcmPrediction) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for pair in ContactPair::ALL {
        m.insert(
            pair.label().into(),
            json!(p.rates.body_by_pair_per_min[pair.index()]),
        );
    }
    serde_json::Value::Object(m)
}

fn prediction_json(ore: &UcmOre, s: &CollisionSpectrum, p: &UcmPrediction) -> serde_json::Value {
    let c = &ore.classes;
    let labels: Vec<String> = (0..c.n_classes()).map(|k| c.label(k)).collect();
    // B_(j+1..n, j) per parent class j, as params.toml's tabulated columns.
    let cumulative: Vec<Vec<f64>> = (0..c.pan())
        .map(|j| p.rates.breakage.cumulative_column(j))
        .collect();
    json!({
        "spectra": s.source.display().to_string(),
        "run": s.label(),
        "power_w": s.run.power_w,
        "energy_balance": s.energy_balance(),
        "holdup_kg": p.rates.holdup_kg,
        "share_of_events": p.rates.share_of_events,
        "interstitial_filling": p.rates.interstitial_filling,
        "sieves_mm": c.sieves_mm(),
        "class_labels": labels,
        "sizes_mm": p.rates.sizes_mm,
        "selection_per_min": p.rates.selection_per_min,
        "selection_by_pair_per_min": by_pair_json(p),
        "surface_per_min": p.rates.surface_per_min,
        "breaking_energy_j_per_kg": p.rates.breaking_energy_j_per_kg,
        "e50_j_per_kg": p.rates.e50_j_per_kg,
        "breakage_cumulative_columns": cumulative,
        "times_min": p.times_min,
        "fractions": p.fractions,
        "p80_mm": p.p80_mm,
    })
}

fn prediction_table(ore: &UcmOre, s: &CollisionSpectrum, p: &UcmPrediction) -> String {
    let c = &ore.classes;
    let mut t = format!(
        "UCM rates of {} in '{}' (hold-up {} kg, theta_c = {:.4})\n{}\n\n",
        ore.name,
        s.label(),
        p.rates.holdup_kg,
        p.rates.share_of_events,
        s.energy_balance().describe()
    );
    let _ = writeln!(
        t,
        "{:<16}{:>10}{:>14}{:>14}{:>14}{:>12}",
        "class [mm]", "d [mm]", "S [1/min]", "ball-ball", "ball-wall", "e [J/kg]"
    );
    for k in 0..c.n_classes() {
        let r = &p.rates;
        let bb = r.body_by_pair_per_min[0][k];
        let wall: f64 = (1..4).map(|q| r.body_by_pair_per_min[q][k]).sum();
        let _ = writeln!(
            t,
            "{:<16}{:>10.3}{:>14.4e}{:>14.4e}{:>14.4e}{:>12.1}",
            c.label(k),
            r.sizes_mm[k],
            r.selection_per_min[k],
            bb,
            wall,
            r.breaking_energy_j_per_kg[k]
        );
    }
    let _ = writeln!(t, "\n{:<16}{:>12}", "time [min]", "P80 [mm]");
    for (time, p80) in p.times_min.iter().zip(&p.p80_mm) {
        let _ = writeln!(
            t,
            "{:<16}{:>12}",
            time,
            p80.map_or("< pan".into(), |x| format!("{x:.4}"))
        );
    }
    t
}

fn run_predict(args: PredictArgs) -> Result<()> {
    let ore = read_ore(&args.ore)?.ore;
    let times = parse_times(&args.times)?;
    let charge = Charge::new(args.feed.holdup_kg)?;
    let (feed, _) = feed_of(&ore.classes, &args.feed)?;
    let mut notes = Vec::new();
    let spectrum = spectrum_for(
        &args.spectra,
        &ore,
        &args.ore.display().to_string(),
        &mut notes,
    )?;
    let p = grindkin::ucm::predict(&ore, &spectrum, &charge, &feed, &times).with_context(|| {
        format!(
            "predicting {} with {}",
            args.ore.display(),
            spectrum.source.display()
        )
    })?;
    if args.json {
        let mut j = prediction_json(&ore, &spectrum, &p);
        j["feed"] = json!(args.feed.feed);
        j["notes"] = json!(notes);
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        print!("{}", prediction_table(&ore, &spectrum, &p));
        for n in &notes {
            eprintln!("note: {n}");
        }
    }
    Ok(())
}

/// The dataset behind a fit: `--data`, or the `[fit] source` of params.toml (as given,
/// then relative to the params file's folder).
fn fit_dataset(
    data: Option<&Path>,
    fit_file: &Path,
    metadata: Option<&toml::Table>,
    accept: &AcceptArgs,
) -> Result<Dataset> {
    if let Some(d) = data {
        return load_dataset(d, accept);
    }
    let source = metadata
        .and_then(|m| m.get("source"))
        .and_then(|s| s.as_str())
        .ok_or_else(|| {
            anyhow!(
                "{} names no dataset ([fit] source): give --data <dataset> so the classes \
                 with data (its mono-sized feed classes) are known",
                fit_file.display()
            )
        })?;
    let candidates = [
        PathBuf::from(source),
        fit_file.parent().unwrap_or(Path::new(".")).join(source),
    ];
    for c in &candidates {
        if c.join("dataset.toml").is_file() {
            return load_dataset(c, accept);
        }
    }
    bail!(
        "{}: its dataset '{source}' ([fit] source) is not found here; give --data <dataset>",
        fit_file.display()
    )
}

/// The fit's rates at the mono-sized feed classes of `dataset`.
fn rate_target(model: &OreModel, dataset: &Dataset) -> Result<RateTarget> {
    let rates = model.selection.rates(&model.classes)?;
    let mut classes = Vec::new();
    for t in &dataset.spec.tests {
        let (Some(top), Some(bottom)) = (t.feed_top_mm, t.feed_bottom_mm) else {
            continue;
        };
        if let Some(k) = model.classes.class_between(top, bottom) {
            if k < model.classes.pan() && !classes.contains(&k) {
                classes.push(k);
            }
        }
    }
    classes.sort_unstable();
    if classes.is_empty() {
        bail!(
            "{}: no mono-sized feed class of the tests is a class of the fit, so no fitted rate \
             is backed by data",
            dataset.dir.display()
        );
    }
    Ok(RateTarget {
        rates_per_min: classes.iter().map(|&k| rates[k]).collect(),
        classes,
    })
}

/// The ore to start from: --start, or the placeholders on the fit's classes with the
/// fit's breakage function as progeny and the dataset's media.
fn start_ore(args: &CalibrateArgs, model: &OreModel, dataset: &Dataset) -> Result<UcmOre> {
    if let Some(p) = &args.start {
        let ore = read_ore(p)?.ore;
        if ore.classes != model.classes {
            bail!(
                "{}: its classes ({}) are not the fit's ({}); calibrate on the fit's sieves",
                p.display(),
                ore.classes,
                model.classes
            );
        }
        return Ok(ore);
    }
    let mut ore = UcmOre::placeholder(&dataset.spec.name, model.classes.clone());
    if let grindkin::pbm::BreakageFunction::Austin(a) = model.breakage {
        ore.progeny = Progeny::Austin(a);
        for name in ["phi", "gamma", "beta", "delta"] {
            ore.provenance.insert(
                format!("progeny_{name}"),
                grindkin::ucm::Provenance::Calibrated,
            );
        }
    }
    ore.media_mm = dataset
        .spec
        .mill
        .as_ref()
        .map(|m| m.ball_sizes_mm.clone())
        .filter(|m| !m.is_empty());
    Ok(ore)
}

fn calibration_table(cal: &grindkin::ucm::Calibration, classes: &SizeClasses) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "calibration: {} (dof {}), largest rate error {:.1} %, rms log residual {:.4}\n",
        cal.status.describe(),
        cal.dof,
        100.0 * cal.max_relative_error,
        cal.rms_log_residual
    );
    let _ = writeln!(
        t,
        "{:<14}{:>12}{:>12}{:>26}  {:<10}provenance",
        "param", "value", "std.err", "95 % interval", "unit"
    );
    for e in &cal.estimates {
        let _ = writeln!(
            t,
            "{:<14}{:>12.4e}{:>12}{:>26}  {:<10}{}",
            e.name,
            e.value,
            if e.fixed {
                "fixed".into()
            } else {
                e.stderr.map_or("-".into(), |s| format!("{s:.3e}"))
            },
            e.ci95
                .map_or("-".into(), |(a, b)| format!("[{a:.3e}, {b:.3e}]")),
            e.unit,
            e.provenance.label()
        );
    }
    let _ = writeln!(
        t,
        "\n{:<16}{:>14}{:>14}{:>10}",
        "class [mm]", "S fit", "S UCM", "error"
    );
    for (k, &c) in cal.target.classes.iter().enumerate() {
        let _ = writeln!(
            t,
            "{:<16}{:>14.4}{:>14.4}{:>9.1} %",
            classes.label(c),
            cal.target.rates_per_min[k],
            cal.ucm_rates_per_min[k],
            100.0 * cal.relative_errors[k]
        );
    }
    for f in &cal.flags {
        let _ = writeln!(t, "flag: {}", f.message);
    }
    t
}

fn calibration_metadata(
    cal: &grindkin::ucm::Calibration,
    args: &CalibrateArgs,
    s: &CollisionSpectrum,
    classes: &SizeClasses,
) -> toml::Table {
    let mut t = toml::Table::new();
    t.insert(
        "reference_spectra".into(),
        s.source.display().to_string().into(),
    );
    t.insert("reference_run".into(), s.label().into());
    t.insert("fit".into(), args.fit.display().to_string().into());
    t.insert("holdup_kg".into(), args.holdup_kg.into());
    t.insert(
        "energy_balance".into(),
        s.energy_balance().describe().into(),
    );
    t.insert("status".into(), cal.status.describe().into());
    t.insert("dof".into(), (cal.dof as i64).into());
    t.insert("max_relative_error".into(), cal.max_relative_error.into());
    t.insert("rms_log_residual".into(), cal.rms_log_residual.into());
    let labels: Vec<toml::Value> = cal
        .target
        .classes
        .iter()
        .map(|&c| classes.label(c).into())
        .collect();
    t.insert("classes".into(), labels.into());
    t.insert(
        "fitted_per_min".into(),
        cal.target.rates_per_min.clone().into(),
    );
    t.insert("ucm_per_min".into(), cal.ucm_rates_per_min.clone().into());
    let mut se = toml::Table::new();
    let mut ci = toml::Table::new();
    for e in &cal.estimates {
        if let Some(s) = e.stderr {
            se.insert(e.name.clone(), s.into());
        }
        if let Some((a, b)) = e.ci95 {
            ci.insert(e.name.clone(), vec![a, b].into());
        }
    }
    t.insert("stderr".into(), se.into());
    t.insert("ci95".into(), ci.into());
    let flags: Vec<toml::Value> = cal.flags.iter().map(|f| f.message.clone().into()).collect();
    t.insert("flags".into(), flags.into());
    t
}

fn run_calibrate(args: CalibrateArgs) -> Result<()> {
    let mode = overwrite(args.force);
    // Check the outputs before the work, so a refused output does not waste a calibration.
    let mut inputs = spectra_inputs(std::slice::from_ref(&args.spectra));
    inputs.push(args.fit.clone());
    inputs.extend(args.start.clone());
    inputs.extend(
        args.data
            .iter()
            .flat_map(|d| crate::common::dataset_inputs(d)),
    );
    ensure_not_an_input(&args.out, &inputs)?;
    if args.out.exists() && !args.force {
        bail!(
            "{} exists; refusing to overwrite it (pass --force to replace it)",
            args.out.display()
        );
    }
    let report = report_folder(
        args.report.as_deref(),
        "ucm calibrate --report",
        args.force,
        std::slice::from_ref(&args.spectra),
        inputs,
    )?;
    let charge = Charge::new(args.holdup_kg)?;
    let params = read_params(&args.fit)?;
    let model = params.model;
    let dataset = fit_dataset(
        args.data.as_deref(),
        &args.fit,
        params.fit_metadata.as_ref(),
        &args.accept,
    )?;
    let target = rate_target(&model, &dataset)?;
    let mut start = start_ore(&args, &model, &dataset)?;
    let mut notes = Vec::new();
    let origin = match &args.start {
        Some(p) => p.display().to_string(),
        None => format!(
            "{} (its [mill] ball_sizes_mm)",
            dataset.dir.join("dataset.toml").display()
        ),
    };
    let spectrum = spectrum_for(&args.spectra, &start, &origin, &mut notes)?;
    if args.nip_limit && start.capture.nip_limit.is_none() {
        let limit = nip_limit_start(&model.selection, &model.classes, &spectrum);
        notes.push(format!(
            "nip limit started at nip_ratio = {:.4}, nip_exponent = {:.2} (from the fit's D5)",
            limit.size_ratio, limit.exponent
        ));
        start.capture.nip_limit = Some(limit);
        for name in ["nip_ratio", "nip_exponent"] {
            start
                .provenance
                .insert(name.into(), grindkin::ucm::Provenance::Derived);
        }
    }
    let free = if args.free.is_empty() {
        default_free(&start)
    } else {
        args.free.clone()
    };
    let bar = ProgressBar::with_draw_target(Some(8), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("calibrating {bar:30} {pos}/{len} starts {elapsed}")
            .map_err(|e| anyhow!("{e}"))?,
    );
    let observer = |p: FitProgress| {
        bar.set_length(p.total as u64);
        bar.set_position(p.finished as u64);
    };
    let settings = CalibrationSettings {
        observer: Some(&observer),
        ..Default::default()
    };
    let cal = calibrate(&start, &spectrum, &charge, &target, &free, &settings)?;
    bar.finish_and_clear();
    let comment = format!(
        "UCM ore calibrated by grindkin ucm calibrate against {} at the DEM run {} (hold-up {} kg).\n\
         Parameters tagged \"calibrated\" were fitted; the rest keep their provenance (docs/ucm.md).",
        args.fit.display(),
        spectrum.source.display(),
        args.holdup_kg
    );
    let meta = calibration_metadata(&cal, &args, &spectrum, &model.classes);
    write_atomic(
        &args.out,
        ore_to_toml(&cal.ore, Some(&meta), &comment).as_bytes(),
        mode,
    )
    .with_context(|| format!("writing the calibrated ore to {}", args.out.display()))?;
    let times = SyntheticStudy::THESIS_TIMES_MIN.to_vec();
    let feed_class = cal.target.classes[0];
    let mut feed = vec![0.0; model.classes.n_classes()];
    feed[feed_class] = 1.0;
    let reference = condition(&cal.ore, &spectrum, &charge, &feed, &times, None)?;
    let fitted_rates = model.selection.rates(&model.classes)?;
    let j = json!({
        "calibration": cal,
        "ore_file": args.out.display().to_string(),
        "energy_balance": spectrum.energy_balance(),
        "reference": prediction_json(&cal.ore, &spectrum, &reference.prediction),
        "notes": notes,
    });
    let text = calibration_table(&cal, &model.classes);
    if let Some(folder) = report {
        let fitted: Vec<Option<f64>> = (0..model.classes.n_classes())
            .map(|k| (k < model.classes.pan()).then(|| fitted_rates[k]))
            .collect();
        let summary = format!(
            "# UCM calibration: {}\n\nReference run: {} ({})\n\nEnergy balance: {}\n\n```\n{text}```\n",
            cal.ore.name,
            spectrum.label(),
            spectrum.source.display(),
            spectrum.energy_balance().describe()
        );
        let content = ReportContent {
            classes: &model.classes,
            feed: &feed,
            json: &j,
            summary: &summary,
        };
        let report = CalibrationReport {
            content,
            calibration: &cal,
            reference: &reference,
            spectrum: &spectrum,
            fitted_per_class: &fitted,
        };
        commit_output(folder, &report)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        print!("{text}");
        println!("ore written to {}", args.out.display());
        for n in &notes {
            eprintln!("note: {n}");
        }
    }
    Ok(())
}

/// The files of the spectra folders a command reads.
fn spectra_inputs(spectra: &[PathBuf]) -> Vec<PathBuf> {
    spectra
        .iter()
        .flat_map(|d| ["summary.json", "spectra.csv", "case.json"].map(|f| d.join(f)))
        .collect()
}

/// Opens the `--report` folder `report` of `command` (if asked for) before the work.
/// A spectra folder is refused even with `--force`: a report there would replace, on
/// its next run, the DEM run's own files.
fn report_folder(
    report: Option<&Path>,
    command: &str,
    force: bool,
    spectra: &[PathBuf],
    inputs: Vec<PathBuf>,
) -> Result<Option<OutputFolder>> {
    let Some(dir) = report else { return Ok(None) };
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let r = canon(dir);
    if let Some(s) = spectra.iter().find(|s| canon(s) == r) {
        bail!(
            "--report {}: that is a spectra folder; write the report into a folder of its own",
            s.display()
        );
    }
    Ok(Some(open_output(dir, command, force, inputs, Vec::new())?))
}

fn outcome_json(o: &ConditionOutcome) -> serde_json::Value {
    json!({
        "label": o.label,
        "spectra": o.source,
        "power_w": o.power_w,
        "speed_fraction_critical": o.speed_fraction_critical,
        "filling_j": o.filling_j,
        "energy_balance": o.energy_balance,
        "selection_per_min": o.prediction.rates.selection_per_min,
        "selection_by_pair_per_min": by_pair_json(&o.prediction),
        "share_of_events": o.prediction.rates.share_of_events,
        "interstitial_filling": o.prediction.rates.interstitial_filling,
        "time_to_target_min": o.time_to_target_min,
        "energy_to_target_kwh_per_t": o.energy_to_target_kwh_per_t,
        "times_min": o.prediction.times_min,
        "p80_mm": o.prediction.p80_mm,
        "fractions": o.prediction.fractions,
    })
}

fn run_compare(args: CompareArgs) -> Result<()> {
    let mut inputs = spectra_inputs(&args.spectra);
    inputs.push(args.ore.clone());
    let report = report_folder(
        args.report.as_deref(),
        "ucm compare --report",
        args.force,
        &args.spectra,
        inputs,
    )?;
    let ore = read_ore(&args.ore)?.ore;
    let charge = Charge::new(args.feed.holdup_kg)?;
    let (feed, feed_class) = feed_of(&ore.classes, &args.feed)?;
    let times = match &args.times {
        Some(t) => parse_times(t)?,
        None => SyntheticStudy::THESIS_TIMES_MIN.to_vec(),
    };
    let mut notes = Vec::new();
    let ore_file = args.ore.display().to_string();
    let spectra: Vec<CollisionSpectrum> = args
        .spectra
        .iter()
        .map(|d| spectrum_for(d, &ore, &ore_file, &mut notes))
        .collect::<Result<_>>()?;
    let outcomes = compare(&ore, &spectra, &charge, &feed, &times, args.target_p80)?;
    let c = &ore.classes;
    let j = json!({
        "ore": ore.name,
        "feed": args.feed.feed,
        "holdup_kg": args.feed.holdup_kg,
        "target_p80_mm": args.target_p80,
        "sieves_mm": c.sieves_mm(),
        "class_labels": (0..c.n_classes()).map(|k| c.label(k)).collect::<Vec<_>>(),
        "sizes_mm": (0..c.n_classes()).map(|k| c.geometric_mean_mm(k)).collect::<Vec<_>>(),
        "conditions": outcomes.iter().map(outcome_json).collect::<Vec<_>>(),
        "notes": notes,
    });
    let table = compare_table(c, feed_class, &outcomes, args.target_p80);
    if let Some(folder) = report {
        let mut summary = format!(
            "# UCM comparison: {}\n\nFeed {}, hold-up {} kg, target P80 {} mm. Energy = DEM drive power x time / hold-up.\n\n{table}\n",
            ore.name, args.feed.feed, args.feed.holdup_kg, args.target_p80
        );
        for o in &outcomes {
            let _ = writeln!(summary, "- {}: {}", o.label, o.energy_balance.describe());
        }
        let content = ReportContent {
            classes: c,
            feed: &feed,
            json: &j,
            summary: &summary,
        };
        let report = CompareReport {
            content,
            outcomes: &outcomes,
            spectra: &spectra,
        };
        commit_output(folder, &report)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        print!("{table}");
        for n in &notes {
            eprintln!("note: {n}");
        }
    }
    Ok(())
}
