//! # Sweeps: many cases of one mill, one folder each, resumable
//!
//! A sweep file (`sweep.toml`) names a base case (a case file's path, relative to the
//! sweep file, or inline `[base.drum]`, `[base.balls]`, ... tables), optional `[set]`
//! overrides (dotted keys applied to every case) and `[axes]`, whose cartesian product
//! is the list of cases:
//!
//! ```toml
//! base = "../../examples/dem/thesis_6_lifters.toml"
//!
//! [set]                          # every case
//! "run.revolutions" = 2.0
//!
//! [geometry]                     # sizes the shape and lifter axes need (optional)
//! cylinder_diameter_m = 0.350    # default: the base drum's diameter_m
//! polygon_diameter_m = 0.334     # equal-area diameter of the polygons
//! # lifter_height_m, lifter_width_m: default the base case's
//!
//! [axes]                         # varied in this order, the last fastest:
//! shape = ["cylinder", "hexagon"]          # cylinder | polygon-N | square .. dodecagon
//! lifters = [0, 6]
//! filling = [0.28]                         # J of D10 (replaces mass_kg / count)
//! # "run.seed" = [1, 2]                    # any dotted key of the case file
//! speed_fraction_critical = [0.55, 0.75, 0.95]   # (replaces rpm)
//! ```
//!
//! Each case becomes a normal `dem run` output folder `<out>/<name>` (the name made of
//! its axis values, `hexagon_lifters-6_J-0.28_speed-0.55`), written as a unit through
//! [`crate::io::output::OutputFolder`], with its generated `case.toml`. `<out>/cases.csv`
//! lists the expanded cases (index, folder, axis values): the SLURM array index of
//! [`slurm`] and [`summary::collect`] read it. A case whose folder is complete (manifest verified,
//! [`crate::io::output::verify_complete`]) and holds the same `case.toml` is finished and
//! never run again; any other case runs (a killed case's leftovers are cleaned by its
//! output folder). The summary of a sweep ([`summary`]) is built from the case folders
//! alone, so a sweep run here and one filled by a scheduler's array tasks give the same.
//!
//! Like [`super::report`], this module writes files only through
//! [`crate::io::output`] and [`crate::io::atomic`].

pub mod slurm;
pub mod spec;
pub mod summary;

pub use spec::{parse_sweep, Axis, AxisValue, Sweep, SweepCase};

use super::events::NoEvents;
use super::report::{file_names, DemReport};
use super::run::{run_case, RunError, RunObserver};
use crate::io::atomic::{write_atomic, Overwrite};
use crate::io::output::{verify_complete, OutputError, OutputFolder, OutputOptions, Report};
use std::path::{Path, PathBuf};

/// The generated case file in every case folder.
pub const CASE_TOML: &str = "case.toml";
/// The expanded case list in a sweep's folder.
pub const CASES_CSV: &str = "cases.csv";
/// The summary folder inside a sweep's folder.
pub const SUMMARY_DIR: &str = "summary";

/// Why a sweep could not be read, run or collected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// The sweep file (or its base case) is wrong.
    #[error("{}: {message}", file.display())]
    Spec {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A case's folder could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A case failed to run.
    #[error("case {name}: {source}")]
    Run {
        /// The case's folder name.
        name: String,
        /// What happened.
        source: RunError,
    },
    /// A sweep folder holds something it should not.
    #[error("{}: {message}", path.display())]
    Folder {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

fn folder_error(path: &Path, message: impl Into<String>) -> SweepError {
    SweepError::Folder {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Where a case stands in its sweep folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CaseStatus {
    /// Complete and verified, with this case's `case.toml`: skipped.
    Finished,
    /// Complete, but made from another `case.toml` (the sweep file changed): replaced
    /// only with `--force`.
    OtherCase,
    /// Missing, or left unfinished by a killed run: runs.
    Unfinished,
}

/// The status of `case` in sweep folder `dir`.
pub fn case_status(dir: &Path, case: &SweepCase) -> CaseStatus {
    let folder = dir.join(&case.name);
    if verify_complete(&folder).is_err() {
        return CaseStatus::Unfinished;
    }
    match std::fs::read_to_string(folder.join(CASE_TOML)) {
        Ok(text) if text == case.case_toml => CaseStatus::Finished,
        _ => CaseStatus::OtherCase,
    }
}

/// The text of `cases.csv`: `index,case,<axis>...` and one row per case.
pub fn cases_csv(sweep: &Sweep) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    let header = ["index", "case"]
        .into_iter()
        .map(str::to_string)
        .chain(sweep.axes.iter().map(|a| a.name.clone()));
    // writing CSV into memory cannot fail
    let _ = w.write_record(header);
    for c in &sweep.cases {
        let row = [c.index.to_string(), c.name.clone()]
            .into_iter()
            .chain(c.axes.iter().map(|(_, v)| v.clone()));
        let _ = w.write_record(row);
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

/// Writes `<dir>/cases.csv` (creating `dir`): nothing to do if it already lists these
/// cases; refused if it lists another sweep's, unless `force`. Concurrent writers of
/// one sweep (array tasks) write the same bytes through a rename, so any order is safe.
pub fn write_case_list(dir: &Path, sweep: &Sweep, force: bool) -> Result<(), SweepError> {
    std::fs::create_dir_all(dir).map_err(|e| folder_error(dir, format!("creating it: {e}")))?;
    let path = dir.join(CASES_CSV);
    let text = cases_csv(sweep);
    if let Ok(old) = std::fs::read_to_string(&path) {
        if old == text {
            return Ok(());
        }
        if !force {
            return Err(folder_error(
                &path,
                "lists the cases of another sweep; give another --out, or --force to make \
                 this folder this sweep's (finished cases of the same name are then replaced)",
            ));
        }
    }
    write_atomic(&path, text.as_bytes(), Overwrite::Replace)
        .map_err(|e| folder_error(&path, e.to_string()))
}

/// A case's output folder: the files of [`DemReport`] and the generated `case.toml`.
struct CaseReport<'a> {
    dem: DemReport<'a>,
    case_toml: &'a str,
}

impl Report for CaseReport<'_> {
    fn write_into(&self, out: &mut OutputFolder) -> Result<(), OutputError> {
        self.dem.write_into(out)?;
        out.write(CASE_TOML, self.case_toml.as_bytes())?;
        Ok(())
    }
}

/// How a sweep's cases run.
#[derive(Clone, Debug)]
pub struct CaseOptions {
    /// The sweep file and the base case: inputs no output may replace.
    pub inputs: Vec<PathBuf>,
    /// Worker threads of each case.
    pub threads: usize,
    /// Replace finished folders of another case, and write into folders grindkin did
    /// not make.
    pub force: bool,
}

/// What [`run_sweep_case`] did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CaseRun {
    /// Ran the case; its folder.
    Ran(PathBuf),
    /// Another process (a second sweep, an array task) finished the case meanwhile;
    /// its folder, untouched.
    AlreadyFinished(PathBuf),
}

/// Runs `case` of a sweep into `<dir>/<case.name>` and moves the folder into place; the
/// observer sees its progress. The case runs in a rayon pool of `options.threads` of its
/// own. With the folder locked, the case is checked once more: one another process
/// finished since the plan is left as it is.
///
/// Checkpoint hook: when `dem run` gains checkpoints, open the folder with
/// [`OutputOptions::resume`] and [`OutputOptions::keep_staging_on_error`] set and hand
/// the folder's scratch space ([`OutputFolder::scratch_dir`]) to the run, so a killed
/// case continues from its last checkpoint instead of from the start; nothing else of
/// the sweep changes (a case is finished only when its folder is committed).
pub fn run_sweep_case(
    dir: &Path,
    case: &SweepCase,
    options: &CaseOptions,
    observer: &mut (dyn RunObserver + Send),
) -> Result<CaseRun, SweepError> {
    let target = dir.join(&case.name);
    let mut planned = file_names();
    planned.push(CASE_TOML.to_string());
    let folder = OutputFolder::open(
        &target,
        OutputOptions::new("dem sweep", options.force)
            .inputs(options.inputs.iter())
            .planned(planned),
    )?;
    if case_status(dir, case) == CaseStatus::Finished {
        return Ok(CaseRun::AlreadyFinished(target));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.threads.max(1))
        .build()
        .map_err(|e| folder_error(&target, format!("starting the worker threads: {e}")))?;
    let output = pool
        .install(|| run_case(&case.case, observer, &mut NoEvents))
        .map_err(|source| SweepError::Run {
            name: case.name.clone(),
            source,
        })?;
    let report = CaseReport {
        dem: DemReport {
            case: &case.case,
            output: &output,
        },
        case_toml: &case.case_toml,
    };
    let mut folder = folder;
    report.write_into(&mut folder)?;
    Ok(CaseRun::Ran(folder.commit()?))
}

/// One row of `cases.csv`: (index, folder name, axis values).
pub type CaseListRow = (usize, String, Vec<String>);

/// Reads `<dir>/cases.csv`: the header's axis names and each case's row.
pub fn read_case_list(dir: &Path) -> Result<(Vec<String>, Vec<CaseListRow>), SweepError> {
    let path = dir.join(CASES_CSV);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        folder_error(
            &path,
            format!("{e}: not a sweep folder (grindkin dem sweep writes cases.csv first)"),
        )
    })?;
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header = r
        .headers()
        .map_err(|e| folder_error(&path, e.to_string()))?
        .clone();
    if header.len() < 3 || &header[0] != "index" || &header[1] != "case" {
        return Err(folder_error(
            &path,
            "expected the columns index,case,<axis>...",
        ));
    }
    let axes = header.iter().skip(2).map(str::to_string).collect();
    let mut cases = Vec::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| folder_error(&path, e.to_string()))?;
        let index = rec[0].parse().map_err(|_| {
            folder_error(
                &path,
                format!("line {}: index '{}' is not a number", line + 2, &rec[0]),
            )
        })?;
        cases.push((
            index,
            rec[1].to_string(),
            rec.iter().skip(2).map(str::to_string).collect(),
        ));
    }
    Ok((axes, cases))
}
