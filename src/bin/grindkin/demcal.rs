//! `grindkin dem calibrate | validate | diagnose`: the DEM against a measured mill
//! (`grindkin::demcal`). Each reads a case file and a `measured.csv`, runs the DEM on
//! the cores (one single-thread run per core by default), keeps every run in the output
//! folder's `runs/` (a rerun or a resumed kill runs only what is missing) and writes its
//! report through `grindkin::io::output`.

use crate::common::commit_output;
use anyhow::{bail, Context, Result};
use clap::Args;
use grindkin::demcal::calibrate::{calibrate, CalibrationSetup};
use grindkin::demcal::case::{CaseTemplate, RunProtocol};
use grindkin::demcal::design::{quadratic_terms, DesignKind};
use grindkin::demcal::diagnose::{diagnose, Candidate, DiagnosisSetup};
use grindkin::demcal::params::{parse_vary, LossTerm};
use grindkin::demcal::report::{
    calibration_json, calibration_text, diagnosis_json, diagnosis_text, validation_json,
    validation_text, CalibrationReport, DiagnosisReport, ValidationReport,
};
use grindkin::demcal::runs::{
    CalibrationObserver, Executor, FolderStore, MemoryStore, RunRecord, RunSpec, RunStore,
};
use grindkin::demcal::validate::{validate, ValidationSetup};
use grindkin::demcal::AngleSource;
use grindkin::io::measured::read_measured;
use grindkin::io::output::{OutputFolder, OutputOptions};
use grindkin::io::read_text;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options shared by the three commands.
#[derive(Args, Debug)]
pub struct Common {
    /// The measured table (measured.csv: one row per condition).
    #[arg(long)]
    measured: PathBuf,
    /// Print the result as JSON on stdout instead of text.
    #[arg(long)]
    json: bool,
    /// Warm-up revolutions of every run (default 1; validate: the case's own).
    #[arg(long)]
    warmup_revolutions: Option<f64>,
    /// Measured revolutions of every run (default 2; validate: the case's own).
    #[arg(long)]
    revolutions: Option<f64>,
    /// Runs side by side (default: the number of cores).
    #[arg(long, allow_negative_numbers = true)]
    workers: Option<usize>,
    /// Worker threads of each run (default 1).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    threads_per_run: usize,
    /// Write into an output folder grindkin did not make, or replace files of it the user
    /// changed. Never replaces an input.
    #[arg(long)]
    force: bool,
}

/// Arguments of `grindkin dem calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The base case (TOML): everything but the varied coefficients.
    config: PathBuf,
    /// The coefficients to fit, comma-separated, each optionally with its range:
    /// friction_ball_wall=0.3:0.9,rolling_ball_wall (contact coefficients), and
    /// no_load_torque_nm, viscous_loss_nms (drive-train terms of the measured power).
    #[arg(long)]
    vary: String,
    /// Output folder: calibrated.toml, calibration.json, pictures, runs/.
    #[arg(long)]
    out: PathBuf,
    /// Design: ccd (face-centred central composite) or lhs[:N] (Latin hypercube of N
    /// points, default twice the quadratic's terms).
    #[arg(long, default_value = "ccd")]
    design: String,
    /// Runs of the design's centre with different seeds (the run-to-run scatter).
    #[arg(long, default_value_t = 3, allow_negative_numbers = true)]
    center_repeats: usize,
    /// Most refinement runs near the optimum.
    #[arg(long, default_value_t = 2, allow_negative_numbers = true)]
    refinements: usize,
    /// Compare the measured angles with the bulk's or the end wall's (camera).
    #[arg(long, default_value = "bulk")]
    angles: String,
    /// Run-to-run scatter of the power above which a note recommends longer runs [%].
    #[arg(long, default_value_t = 0.5)]
    power_tolerance_pct: f64,
    /// The same for the shoulder [deg].
    #[arg(long, default_value_t = 1.0)]
    shoulder_tolerance_deg: f64,
    #[command(flatten)]
    common: Common,
}

/// Arguments of `grindkin dem validate`.
#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// The case (TOML) whose coefficients are validated, e.g. a calibrated.toml.
    config: PathBuf,
    /// Output folder: validation.json, pictures, runs/.
    #[arg(long)]
    out: PathBuf,
    /// Seeds per condition (2 or more also measure the scatter).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    replicates: usize,
    /// Compare the measured angles with the bulk's or the end wall's (camera).
    #[arg(long, default_value = "bulk")]
    angles: String,
    /// A no-load torque of the drive train added to the DEM power [N m].
    #[arg(long, allow_negative_numbers = true)]
    no_load_torque_nm: Option<f64>,
    /// A speed-dependent loss added to the DEM power, c omega^2 [N m s].
    #[arg(long, allow_negative_numbers = true)]
    viscous_loss_nms: Option<f64>,
    #[command(flatten)]
    common: Common,
}

/// Arguments of `grindkin dem diagnose`.
#[derive(Args, Debug)]
pub struct DiagnoseArgs {
    /// The case (TOML).
    config: PathBuf,
    /// Output folder (diagnosis.json, summary.txt, runs/); without it the runs are not kept.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seeds per condition of the baseline (0: enough for 4 degrees of freedom of the scatter, >= 2).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    replicates: usize,
    /// Seeds each candidate's runs average per condition (1: one run; more cost as many
    /// times the candidates' runs and suit rows that are means of replicate tests).
    #[arg(long, default_value_t = 1)]
    node_seeds: usize,
    /// Candidates to try (comma-separated; default all).
    #[arg(long)]
    candidates: Option<String>,
    #[command(flatten)]
    common: Common,
}

/// A progress bar over a calibration's particle-steps.
struct Bar {
    bar: ProgressBar,
    runs: usize,
    done: usize,
}

impl Bar {
    fn new() -> Result<Bar> {
        let bar = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template("{msg:>28} [{bar:30}] {percent:>3} % eta {eta}")
                .context("progress bar template")?
                .progress_chars("=> "),
        );
        Ok(Bar {
            bar,
            runs: 0,
            done: 0,
        })
    }
}

impl CalibrationObserver for Bar {
    fn stage(&mut self, text: &str) {
        self.bar.set_message(text.to_string());
    }

    fn batch(&mut self, runs: usize, reused: usize, work: f64) {
        self.runs = runs - reused;
        self.done = 0;
        self.bar.set_length((work / 1e6).max(1.0) as u64);
        self.bar.set_position(0);
        if reused > 0 {
            self.bar.println(format!(
                "{reused} of {runs} runs found in the output folder"
            ));
        }
    }

    fn progress(&mut self, done: f64) {
        self.bar.set_position((done / 1e6) as u64);
    }

    fn finished(&mut self, spec: &RunSpec, record: &RunRecord) {
        self.done += 1;
        let angle = |a: Option<f64>| a.map_or("-".into(), |v| format!("{v:.1}"));
        self.bar.println(format!(
            "  {:>3}/{:<3} {}: {:.2} W, shoulder {} deg ({:.0} s)",
            self.done,
            self.runs,
            spec.label,
            record.power_w,
            angle(record.shoulder_deg),
            record.wall_s
        ));
    }
}

fn executor(c: &Common) -> Result<Executor> {
    if c.threads_per_run == 0 || c.workers == Some(0) {
        bail!("--workers and --threads-per-run: at least 1");
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    Ok(Executor {
        workers: c.workers.unwrap_or((cores / c.threads_per_run).max(1)),
        threads_per_worker: c.threads_per_run,
    })
}

fn protocol(c: &Common) -> Result<RunProtocol> {
    let p = RunProtocol {
        warmup_revolutions: c.warmup_revolutions.unwrap_or(1.0),
        revolutions: c.revolutions.unwrap_or(2.0),
    };
    if !(p.warmup_revolutions >= 0.0 && p.revolutions > 0.0) {
        bail!("--warmup-revolutions must be >= 0 and --revolutions > 0");
    }
    Ok(p)
}

fn template(config: &Path) -> Result<CaseTemplate> {
    let text = read_text(config)?;
    CaseTemplate::parse(&text).with_context(|| format!("in {}", config.display()))
}

fn open(out: &Path, command: &str, common: &Common, config: &Path) -> Result<OutputFolder> {
    let mut options = OutputOptions::new(command, common.force)
        .inputs([config.to_path_buf(), common.measured.clone()]);
    options.resume = true;
    options.keep_staging_on_error = true;
    Ok(OutputFolder::open(out, options)?)
}

fn print(json: bool, value: serde_json::Value, text: String) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        print!("{text}");
    }
    Ok(())
}

fn design(text: &str, k: usize) -> Result<DesignKind> {
    match text.split_once(':') {
        None if text == "ccd" => Ok(DesignKind::CentralComposite),
        None if text == "lhs" => Ok(DesignKind::LatinHypercube {
            points: 2 * quadratic_terms(k),
        }),
        Some(("lhs", n)) => {
            let points: usize = n
                .parse()
                .ok()
                .filter(|&p| p >= quadratic_terms(k))
                .with_context(|| {
                    format!(
                        "--design {text}: N must be a whole number of at least {} (the terms of a quadratic in {k} coefficients)",
                        quadratic_terms(k)
                    )
                })?;
            Ok(DesignKind::LatinHypercube { points })
        }
        _ => bail!("--design {text}: write ccd, lhs or lhs:N"),
    }
}

/// `grindkin dem calibrate`.
pub fn run_calibrate(args: CalibrateArgs) -> Result<()> {
    let start = Instant::now();
    let base = template(&args.config)?;
    let table = read_measured(&args.common.measured)?;
    let vary = parse_vary(&args.vary)?;
    let k = vary
        .iter()
        .filter(|v| matches!(v.knob, grindkin::demcal::params::Knob::Contact(_)))
        .count();
    let setup = CalibrationSetup {
        base,
        table,
        design: design(&args.design, k)?,
        vary,
        center_repeats: args.center_repeats,
        protocol: protocol(&args.common)?,
        angles: AngleSource::parse(&args.angles)?,
        refinements: args.refinements,
        power_tolerance_pct: args.power_tolerance_pct,
        shoulder_tolerance_deg: args.shoulder_tolerance_deg,
        executor: executor(&args.common)?,
    };
    let out = open(&args.out, "dem calibrate", &args.common, &args.config)?;
    let (result, runs) = {
        let mut store = FolderStore::open(&out)?;
        let mut bar = Bar::new()?;
        let result = calibrate(&setup, &mut store, &mut bar);
        bar.bar.finish_and_clear();
        (result, store.runs())
    };
    let mut result = result?;
    result
        .notes
        .push(format!("wall time {:.0} s", start.elapsed().as_secs_f64()));
    commit_output(
        out,
        &CalibrationReport {
            calibration: &result,
            runs: &runs,
        },
    )?;
    print(
        args.common.json,
        calibration_json(&result),
        format!(
            "{}outputs in {}\n",
            calibration_text(&result),
            args.out.display()
        ),
    )
}

/// `grindkin dem validate`.
pub fn run_validate(args: ValidateArgs) -> Result<()> {
    let case = template(&args.config)?;
    let table = read_measured(&args.common.measured)?;
    let mut losses = Vec::new();
    if let Some(t) = args.no_load_torque_nm {
        losses.push((LossTerm::NoLoadTorque, t));
    }
    if let Some(c) = args.viscous_loss_nms {
        losses.push((LossTerm::ViscousLoss, c));
    }
    let own = args.common.warmup_revolutions.is_none() && args.common.revolutions.is_none();
    let setup = ValidationSetup {
        case,
        table,
        protocol: if own {
            None
        } else {
            Some(protocol(&args.common)?)
        },
        replicates: args.replicates.max(1),
        angles: AngleSource::parse(&args.angles)?,
        losses,
        executor: executor(&args.common)?,
    };
    let out = open(&args.out, "dem validate", &args.common, &args.config)?;
    let (result, runs) = {
        let mut store = FolderStore::open(&out)?;
        let mut bar = Bar::new()?;
        let result = validate(&setup, &mut store, &mut bar);
        bar.bar.finish_and_clear();
        (result, store.runs())
    };
    let result = result?;
    commit_output(
        out,
        &ValidationReport {
            validation: &result,
            runs: &runs,
        },
    )?;
    print(
        args.common.json,
        validation_json(&result),
        format!(
            "{}outputs in {}\n",
            validation_text(&result),
            args.out.display()
        ),
    )
}

fn candidates(text: Option<&str>) -> Result<Vec<Candidate>> {
    let Some(text) = text else {
        return Ok(Candidate::all());
    };
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|id| {
            Candidate::by_id(id).with_context(|| {
                let all: Vec<&str> = Candidate::all()
                    .into_iter()
                    .flat_map(|c| [c.id(false), c.id(true)])
                    .collect();
                format!(
                    "--candidates {id}: not a candidate; the candidates are {}",
                    all.join(", ")
                )
            })
        })
        .collect()
}

/// `grindkin dem diagnose`.
pub fn run_diagnose(args: DiagnoseArgs) -> Result<()> {
    let case = template(&args.config)?;
    let table = read_measured(&args.common.measured)?;
    let setup = DiagnosisSetup {
        case,
        table,
        protocol: protocol(&args.common)?,
        replicates: args.replicates,
        node_seeds: args.node_seeds,
        candidates: candidates(args.candidates.as_deref())?,
        executor: executor(&args.common)?,
    };
    let out = match &args.out {
        Some(dir) => Some(open(dir, "dem diagnose", &args.common, &args.config)?),
        None => None,
    };
    let mut bar = Bar::new()?;
    let (result, runs) = match &out {
        Some(folder) => {
            let mut store = FolderStore::open(folder)?;
            (diagnose(&setup, &mut store, &mut bar), store.runs())
        }
        None => {
            let mut store = MemoryStore::default();
            (diagnose(&setup, &mut store, &mut bar), Vec::new())
        }
    };
    bar.bar.finish_and_clear();
    let result = result?;
    if let Some(folder) = out {
        commit_output(
            folder,
            &DiagnosisReport {
                diagnosis: &result,
                runs: &runs,
            },
        )?;
    }
    print(
        args.common.json,
        diagnosis_json(&result),
        diagnosis_text(&result),
    )
}
