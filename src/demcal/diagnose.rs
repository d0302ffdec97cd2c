//! # Diagnosis: which missing effect explains where the DEM and the mill disagree
//!
//! The DEM analogue of `grindkin diagnose` (same shape of answer: `effect`, `effects`,
//! `baseline_rms_pct`, `final_rms_pct`, `candidates`):
//!
//! 1. **Baseline.** Every measured condition run with the case as it is, `replicates`
//!    seeds each; their scatter is the run-to-run noise.
//! 2. **Disagreement.** `chi^2 = sum ((measured - model) / noise)^2` over every measured
//!    value, tested against the noise (`chi^2 / n` against F(n, dof of the scatter)); if
//!    it passes at [`NOISE_LEVEL`], the answer is `none`. The errors are also told in
//!    words: by quantity, and how they change with filling and speed.
//! 3. **Candidates**, each fitted (its parameters with intervals) and scored by
//!    `chi^2 + 2 k` (k parameters). Each is evaluated as cheaply as its physics allows:
//!    - `drive_train_loss`: a no-load torque T0 in the measured power (a torque sensor on
//!      the drive shaft also measures the drum's bearings and seals, docs/theory.md
//!      §8.9): `P = P_DEM + T0 omega`, linear in T0: no new runs;
//!    - `speed_dependent_loss`: `P = P_DEM + (T0 + c omega) omega` (needs two speeds): no
//!      new runs;
//!    - `camera_shoulder`: the measured angles are those of the first layer at the front
//!      end wall, as a camera sees them (docs/theory.md §8.2): another measurement of
//!      the same runs, no parameter, no new runs. Its noise is the end-wall angles' own
//!      scatter (1.5-4 times the bulk's), and its score adds `2 ln` of that ratio per
//!      value, the rest of -2 log likelihood when the noise differs;
//!    - `critical_speed_basis`: the measurements' speeds quoted against another
//!      critical speed (the thesis's 73.19 rpm is D9 on 0.334 m, not 0.350 m,
//!      docs/theory.md §5.1): the true speed is `s` times the quoted one; the speed
//!      changes nothing of the settled charge, so two runs per condition at
//!      `s = 1 -+ 3 %` from the baseline's charge, interpolated (quadratic through the
//!      baseline);
//!    - `drum_diameter`: the drum's diameter off: runs at `D (1 -+ 3 %)`, each settling its
//!      own charge, interpolated;
//!    - `friction_ball_ball`, `friction_ball_wall`, `rolling_ball_ball`,
//!      `rolling_ball_wall`: a contact coefficient off: runs at the value x/ f and x f
//!      (f = 3 for rolling, 1.5 for friction) from the baseline's settled charge,
//!      interpolated on log scale;
//!    - `periodic_slice` (the case has end walls) or `end_walls` (it is a slice): the
//!      other boundary: one run per condition.
//!
//!    Interpolated candidates are fitted on a fine grid of their coordinate (up to
//!    [`MAX_STEPS`] steps from the baseline, [`GEOMETRY_MAX_STEPS`] for speed and
//!    diameter), their 95 % interval from the profile of chi^2, each
//!    value weighed with the noise of one direct run (the interpolant's own variance
//!    grows away from the runs, and weighing with it would favour the far ends of the
//!    grid, where a value is least known). Every one of them whose score could still
//!    win is then run at its fitted value ("verified") and scored on those runs, so the
//!    effect named always rests on direct runs. Each candidate run is one seed per
//!    condition, or the mean of `node_seeds` seeds (the baseline's first ones), its
//!    noise then that of the mean.
//! 4. **Choice.** The best-scoring candidate is accepted if the baseline fails the noise
//!    test and its score beats the baseline's by [`MIN_SCORE_GAIN`]; then the no-run
//!    candidates (drive-train loss, camera angles) are tried on top of it the same way.

use super::calibrate::Estimate;
use super::case::{conditions, CaseTemplate, Condition, RunProtocol};
use super::noise::{observations, Observation, Scatter};
use super::params::ContactKey;
use super::runs::{CalibrationObserver, Executor, RunRecord, RunSpec, RunStore};
use super::{AngleSource, CalError, Quantity};
use crate::fit::uncertainty::CONFIDENCE_LEVEL;
use crate::io::measured::{MeasuredCharge, MeasuredTable};
use crate::stats::student_t_two_sided;
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, FisherSnedecor};
use toml::Value;

/// The baseline passes the noise test at this level (p value of chi^2 / n).
pub const NOISE_LEVEL: f64 = 0.01;
/// A candidate must lower the score chi^2 + 2k by at least this to be accepted (strong
/// evidence on the scale of the AIC).
pub const MIN_SCORE_GAIN: f64 = 10.0;
/// Candidates whose score is within this of the accepted one's are named with it as
/// indistinguishable on these measurements: the score of a candidate at its true value
/// fluctuates with the noise by about sqrt(2 n) (3.5 for six values), so a lead of less
/// than this is not evidence (Burnham and Anderson's AIC scale: within 2 both are well
/// supported, 4-7 the second considerably less).
pub const AMBIGUITY_MARGIN: f64 = 4.0;
/// Relative step of the speed and diameter candidates' runs.
pub const GEOMETRY_STEP: f64 = 0.03;
/// The contact candidates are fitted up to this many steps from the baseline.
pub const MAX_STEPS: f64 = 2.0;
/// The speed and diameter candidates are fitted up to this many steps (9 %): a drum
/// quoted as 0.15 m that is 0.16 m is 6.7 % off, and the thesis's two critical speeds
/// differ by 2.4 %. Beyond the runs at -+ 1 step the verifying runs carry the fit.
pub const GEOMETRY_MAX_STEPS: f64 = 3.0;
/// A verifying run this close to a node (in steps) is not made a node: the slope
/// between two close runs is mostly their noise.
pub const MIN_NODE_SPACING: f64 = 0.5;
/// Degrees of freedom of the scatter the default baseline replicates aim at (seeds per
/// condition = 1 + this / conditions, at least 2). The noise test compares chi^2 / n
/// with F(n, dof): with 4 dof its 1 % point is 15 times the noise variance for six
/// values, with 9 dof 5.8 times and with 21 dof 3.8 times. And every score and tie rests
/// on the scatter: estimated from 9 dof it is uncertain by 24 % (1 sd), from 21 dof by
/// 15 %. With 9 (4 seeds at 3 conditions) the 600-ball test mill's baseline put the
/// power's scatter at 0.23 % where 117 dof of other seed groups give 0.37 % (a 5 %
/// chance), and every diagnosis of that mill weighed power 2.6 times too heavily.
pub const MIN_SCATTER_DOF: usize = 20;

/// A candidate effect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Candidate {
    /// A no-load torque in the measured power.
    DriveTrainLoss,
    /// A no-load torque and a viscous loss.
    SpeedDependentLoss,
    /// The angles of the first layer at the front end wall.
    CameraShoulder,
    /// The speeds quoted against another critical speed.
    CriticalSpeedBasis,
    /// The drum's diameter off.
    DrumDiameter,
    /// A contact coefficient off.
    Contact(ContactKey),
    /// The other boundary (slice or end walls).
    Boundary,
}

impl Candidate {
    /// Every candidate, in the order they are reported.
    pub fn all() -> Vec<Candidate> {
        vec![
            Candidate::DriveTrainLoss,
            Candidate::SpeedDependentLoss,
            Candidate::CameraShoulder,
            Candidate::CriticalSpeedBasis,
            Candidate::DrumDiameter,
            Candidate::Contact(ContactKey::FrictionBallBall),
            Candidate::Contact(ContactKey::FrictionBallWall),
            Candidate::Contact(ContactKey::RollingBallBall),
            Candidate::Contact(ContactKey::RollingBallWall),
            Candidate::Boundary,
        ]
    }

    /// Identifier (`periodic` says whether the case is a periodic slice).
    pub fn id(self, periodic: bool) -> &'static str {
        match self {
            Candidate::DriveTrainLoss => "drive_train_loss",
            Candidate::SpeedDependentLoss => "speed_dependent_loss",
            Candidate::CameraShoulder => "camera_shoulder",
            Candidate::CriticalSpeedBasis => "critical_speed_basis",
            Candidate::DrumDiameter => "drum_diameter",
            Candidate::Contact(c) => c.key(),
            Candidate::Boundary if periodic => "end_walls",
            Candidate::Boundary => "periodic_slice",
        }
    }

    /// The candidate named `id`.
    pub fn by_id(id: &str) -> Option<Candidate> {
        Candidate::all()
            .into_iter()
            .find(|c| c.id(false) == id || c.id(true) == id)
    }

    /// What it is, in plain words.
    pub fn explanation(self, periodic: bool) -> &'static str {
        match self {
            Candidate::DriveTrainLoss => "the measured power includes a constant no-load torque of the drive train (bearings, seals) that the DEM's charge power lacks",
            Candidate::SpeedDependentLoss => "the measured power includes a drive-train loss that grows with speed",
            Candidate::CameraShoulder => "the measured angles are those of the first layer of balls at the front end wall, as a camera sees them, not those of the bulk",
            Candidate::CriticalSpeedBasis => "the measurements' speeds are quoted against another critical speed than the one used to turn them into rpm",
            Candidate::DrumDiameter => "the drum's diameter differs from the case's",
            Candidate::Contact(ContactKey::FrictionBallBall) => "the ball-ball friction coefficient is off",
            Candidate::Contact(ContactKey::FrictionBallWall) => "the ball-wall friction coefficient is off",
            Candidate::Contact(ContactKey::RollingBallBall) => "the ball-ball rolling resistance is off",
            Candidate::Contact(ContactKey::RollingBallWall) => "the ball-wall rolling resistance is off",
            Candidate::Contact(_) => "a contact coefficient is off",
            Candidate::Boundary if periodic => "the mill's end walls matter: the periodic slice misses them",
            Candidate::Boundary => "the measured mill behaves like a long drum: the case's end walls hold the charge back more than the rig's",
        }
    }

    /// How it is evaluated.
    pub fn evaluation(self) -> &'static str {
        match self {
            Candidate::DriveTrainLoss | Candidate::SpeedDependentLoss => {
                "no new runs: an additive power term, linear least squares on the baseline runs"
            }
            Candidate::CameraShoulder => {
                "no new runs: the end-wall angles of the baseline runs"
            }
            Candidate::CriticalSpeedBasis => {
                "two runs per condition at speed x (1 -+ 3 %) from the baseline's settled charge, interpolated; verified by a run at the fitted speed"
            }
            Candidate::DrumDiameter => {
                "two runs per condition at diameter x (1 -+ 3 %), each settled anew, interpolated; verified by a run at the fitted diameter"
            }
            Candidate::Contact(_) => {
                "two runs per condition at the coefficient / f and x f (f = 3 rolling, 1.5 friction) from the baseline's settled charge, interpolated on log scale; verified by a run at the fitted value"
            }
            Candidate::Boundary => "one run per condition with the other boundary",
        }
    }

    /// Whether it needs no runs and composes with any other effect.
    fn runless(self) -> bool {
        matches!(
            self,
            Candidate::DriveTrainLoss | Candidate::SpeedDependentLoss | Candidate::CameraShoulder
        )
    }
}

/// What to diagnose and how.
#[derive(Debug, Clone)]
pub struct DiagnosisSetup {
    /// The case.
    pub case: CaseTemplate,
    /// The measurements.
    pub table: MeasuredTable,
    /// Run lengths of every run.
    pub protocol: RunProtocol,
    /// Seeds per condition of the baseline (0: enough for [`MIN_SCATTER_DOF`] degrees of
    /// freedom of the scatter, at least 2).
    pub replicates: usize,
    /// Seeds each candidate's runs average per condition (0 or 1: one run). More seeds
    /// cost that many times the candidates' runs and narrow the model side's noise; worth
    /// it when the measured rows are themselves means of replicate tests.
    pub node_seeds: usize,
    /// The candidates to try.
    pub candidates: Vec<Candidate>,
    /// How runs are spread over the cores.
    pub executor: Executor,
}

/// The model values of one condition: the mean of its runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ConditionValues {
    /// Drive power \[W\].
    pub power_w: f64,
    /// Bulk shoulder and toe \[deg\].
    pub bulk: [Option<f64>; 2],
    /// End-wall shoulder and toe \[deg\].
    pub end_wall: [Option<f64>; 2],
    /// Drum speed [rad/s].
    pub omega_rad_s: f64,
    /// Runs averaged.
    pub runs: usize,
}

impl ConditionValues {
    fn of(records: &[RunRecord]) -> ConditionValues {
        let mean = |f: &dyn Fn(&RunRecord) -> Option<f64>| {
            let v: Vec<f64> = records.iter().filter_map(f).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        ConditionValues {
            power_w: mean(&|r| Some(r.power_w)).unwrap_or(f64::NAN),
            bulk: [mean(&|r| r.shoulder_deg), mean(&|r| r.toe_deg)],
            end_wall: [
                mean(&|r| r.end_wall_shoulder_deg),
                mean(&|r| r.end_wall_toe_deg),
            ],
            omega_rad_s: records.first().map_or(0.0, RunRecord::omega_rad_s),
            runs: records.len(),
        }
    }

    fn value(&self, q: Quantity, camera: bool) -> Option<f64> {
        let angles = if camera { &self.end_wall } else { &self.bulk };
        match q {
            Quantity::Power => Some(self.power_w),
            Quantity::Shoulder => angles[0],
            Quantity::Toe => angles[1],
        }
    }
}

/// A model of the measurements: condition values, the angles compared, drive-train terms.
#[derive(Debug, Clone, PartialEq)]
struct Model {
    values: Vec<ConditionValues>,
    /// Extra variance of each condition's values relative to one run's (interpolation).
    variance_factor: Vec<f64>,
    camera: bool,
    /// T0 [N m] and c [N m s].
    loss: (f64, f64),
    /// An interpolated candidate's runs and fit (until verified).
    interpolation: Option<Interpolation>,
}

/// One candidate as fitted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateResult {
    /// Identifier.
    pub effect: String,
    /// What it is.
    pub explanation: String,
    /// How it was evaluated.
    pub evaluation: String,
    /// Stage: 1 for the first effect, 2 on top of it.
    pub stage: usize,
    /// Its fitted parameters.
    pub parameters: Vec<Estimate>,
    /// chi^2 of the fit (on verified runs if verified).
    pub chi2: f64,
    /// chi^2 + 2 k (for the camera's noisier end-wall angles, plus 2 ln of the ratio
    /// of its noise to the bulk view's per value: -2 log likelihood up to a constant).
    pub score: f64,
    /// RMS power error [%].
    pub power_rms_pct: f64,
    /// RMS shoulder error \[deg\].
    pub shoulder_rms_deg: Option<f64>,
    /// Whether direct runs at the fitted value confirmed the interpolation (None: needed
    /// none).
    pub verified: Option<bool>,
    /// Accepted.
    pub accepted: bool,
    /// Why or why not.
    pub verdict: String,
}

/// An accepted effect.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FoundEffect {
    /// Identifier.
    pub effect: String,
    /// What it is.
    pub explanation: String,
    /// Its parameters with standard errors and 95 % intervals.
    pub parameters: Vec<Estimate>,
    /// RMS power error before and after adding it [%].
    pub rms_before_pct: f64,
    /// After [%].
    pub rms_after_pct: f64,
    /// RMS shoulder error before \[deg\].
    pub shoulder_rms_before_deg: Option<f64>,
    /// After \[deg\].
    pub shoulder_rms_after_deg: Option<f64>,
    /// Stage (1: first).
    pub stage: usize,
    /// Other candidates that explain the measurements about as well (score within
    /// [`AMBIGUITY_MARGIN`]): the measurements cannot tell them apart.
    pub indistinguishable_from: Vec<String>,
}

/// Measured, baseline and final values of one row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiagnosisRow {
    /// The row's id.
    pub id: String,
    /// Quantity.
    pub quantity: Quantity,
    /// Measured value.
    pub measured: f64,
    /// The baseline DEM's.
    pub baseline: Option<f64>,
    /// The final model's.
    pub final_model: Option<f64>,
    /// (measured - baseline) / noise.
    pub z_baseline: Option<f64>,
}

/// The result of a diagnosis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemDiagnosis {
    /// The first effect found, or `none`.
    pub effect: String,
    /// Accepted effects in order.
    pub effects: Vec<FoundEffect>,
    /// RMS power error of the baseline [%].
    pub baseline_rms_pct: f64,
    /// Of the final model [%].
    pub final_rms_pct: f64,
    /// RMS shoulder error of the baseline \[deg\].
    pub baseline_shoulder_rms_deg: Option<f64>,
    /// Of the final model \[deg\].
    pub final_shoulder_rms_deg: Option<f64>,
    /// chi^2 of the baseline.
    pub baseline_chi2: f64,
    /// chi^2 of the final model.
    pub final_chi2: f64,
    /// Measured values.
    pub observations: usize,
    /// p value of the baseline's noise test.
    pub baseline_p_value: f64,
    /// Whether the baseline agrees within the noise.
    pub consistent_with_noise: bool,
    /// Every candidate.
    pub candidates: Vec<CandidateResult>,
    /// The run-to-run scatter (angles of the bulk).
    pub scatter: Scatter,
    /// The run-to-run scatter with the angles of the end-wall layer, the noise of the
    /// camera candidate (the few balls next to the wall scatter 1.5-4 times more than
    /// the bulk).
    pub end_wall_scatter: Scatter,
    /// Seeds per condition of the baseline.
    pub replicates: usize,
    /// Seeds each candidate run averaged per condition.
    pub node_seeds: usize,
    /// Per row and quantity.
    pub rows: Vec<DiagnosisRow>,
    /// Where they disagree, in words.
    pub disagreement: Vec<String>,
    /// Runs used.
    pub runs: usize,
    /// Of which found in the store.
    pub reused_runs: usize,
    /// Notes.
    pub notes: Vec<String>,
}

/// The work of a diagnosis.
struct Work<'a> {
    setup: &'a DiagnosisSetup,
    conditions: Vec<Condition>,
    of_row: Vec<usize>,
    observations: Vec<Observation>,
    scatter: Scatter,
    end_wall_scatter: Scatter,
    replicates: usize,
    periodic: bool,
    runs: usize,
    reused: usize,
    store: &'a mut dyn RunStore,
    observer: &'a mut dyn CalibrationObserver,
}

/// A candidate's runs: the settle and run case of each condition at coordinate `u`.
type Variant = dyn Fn(&CaseTemplate, f64) -> Result<(CaseTemplate, CaseTemplate), String>;

impl Work<'_> {
    /// Runs one spec per condition built by `variant` at `u` (seed offset `replicate`);
    /// the records per condition, or why it cannot run.
    fn run_variant(
        &mut self,
        what: &str,
        variant: &Variant,
        u: f64,
        replicate: u64,
    ) -> Result<Result<Vec<RunRecord>, String>, CalError> {
        let mut specs = Vec::new();
        for c in &self.conditions {
            let t = c.template.with_seed(c.template.seed() + replicate);
            let (settle, case) = match variant(&t, u) {
                Ok(x) => x,
                Err(e) => return Ok(Err(e)),
            };
            if let Err(e) = case.case() {
                return Ok(Err(e.to_string()));
            }
            specs.push(RunSpec::new(
                format!("{what} at {}", c.label),
                &settle,
                &case,
            )?);
        }
        let batch = self.setup.executor.run(&specs, self.store, self.observer)?;
        self.runs += specs.len();
        self.reused += batch.reused;
        Ok(Ok(batch.records))
    }

    /// Seeds a candidate's runs average per condition (at least 1).
    fn node_seeds(&self) -> usize {
        self.setup.node_seeds.max(1)
    }

    /// The condition values of `variant` at `u`, each the mean of [`Work::node_seeds`]
    /// runs (seed offsets 0, 1, ...: the baseline's own first seeds, so a candidate and
    /// the baseline share their random placements), or why it cannot run.
    fn candidate_values(
        &mut self,
        what: &str,
        variant: &Variant,
        u: f64,
    ) -> Result<Result<Vec<ConditionValues>, String>, CalError> {
        let mut per_condition: Vec<Vec<RunRecord>> = vec![Vec::new(); self.conditions.len()];
        for r in 0..self.node_seeds() as u64 {
            match self.run_variant(what, variant, u, r)? {
                Ok(records) => {
                    for (c, rec) in records.into_iter().enumerate() {
                        per_condition[c].push(rec);
                    }
                }
                Err(e) => return Ok(Err(e)),
            }
        }
        Ok(Ok(per_condition
            .iter()
            .map(|g| ConditionValues::of(g))
            .collect()))
    }

    /// chi^2 of `model` and its per-observation residuals.
    fn chi2(&self, model: &Model) -> f64 {
        self.observations
            .iter()
            .map(|o| {
                let c = self.of_row[o.row];
                match self.predict(model, o) {
                    Some(m) => ((o.measured - m) / self.noise(o, model, c)).powi(2),
                    None => 0.0,
                }
            })
            .sum()
    }

    fn predict(&self, model: &Model, o: &Observation) -> Option<f64> {
        let v = &model.values[self.of_row[o.row]];
        let y = v.value(o.quantity, model.camera)?;
        Some(if o.quantity == Quantity::Power {
            y + (model.loss.0 + model.loss.1 * v.omega_rad_s) * v.omega_rad_s
        } else {
            y
        })
    }

    /// Noise of one observation of condition `c` by `model`: the run-to-run scatter of
    /// what the model compares (bulk or end-wall angles; the power's as a share of the
    /// measured power, [`Scatter::power_cv`]) times its variance factor, and the
    /// measurement's.
    fn noise(&self, o: &Observation, model: &Model, c: usize) -> f64 {
        let scatter = if model.camera && o.quantity != Quantity::Power {
            &self.end_wall_scatter
        } else {
            &self.scatter
        };
        let run = match (o.quantity, scatter.power_cv) {
            (Quantity::Power, Some(cv)) => cv * o.measured,
            _ => scatter.of(o.quantity).unwrap_or(1.0),
        };
        let measured = o.value_sd(run);
        (run * run * model.variance_factor[c] + measured * measured).sqrt()
    }

    /// Twice the log of the ratio of `model`'s noise to the bulk view's, summed over
    /// the observations: what -2 log(likelihood) adds to chi^2 when a model compares
    /// noisier values (the camera's end-wall angles), so that its larger noise is not
    /// taken as a better fit. Zero for the bulk view.
    fn noise_penalty(&self, model: &Model) -> f64 {
        if !model.camera {
            return 0.0;
        }
        let bulk = Model {
            camera: false,
            ..model.clone()
        };
        self.observations
            .iter()
            .map(|o| {
                let c = self.of_row[o.row];
                2.0 * (self.noise(o, model, c) / self.noise(o, &bulk, c)).ln()
            })
            .sum()
    }

    /// RMS power error [%] and shoulder error \[deg\] of `model`.
    fn rms(&self, model: &Model) -> (f64, Option<f64>) {
        let (mut p, mut s) = (Vec::new(), Vec::new());
        for o in &self.observations {
            let Some(m) = self.predict(model, o) else {
                continue;
            };
            match o.quantity {
                Quantity::Power => p.push(100.0 * (m - o.measured) / o.measured),
                Quantity::Shoulder => s.push(m - o.measured),
                Quantity::Toe => {}
            }
        }
        let rms = |v: &[f64]| {
            (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
        };
        (rms(&p).unwrap_or(f64::NAN), rms(&s))
    }
}

/// Runs a diagnosis; runs are taken from and kept in `store`.
pub fn diagnose(
    setup: &DiagnosisSetup,
    store: &mut dyn RunStore,
    observer: &mut dyn CalibrationObserver,
) -> Result<DemDiagnosis, CalError> {
    let (conds, of_row) = conditions(&setup.case, &setup.table, &setup.protocol)?;
    let periodic = setup.case.case().map_err(CalError::Case)?.geometry.periodic;
    let replicates = if setup.replicates > 0 {
        setup.replicates
    } else {
        2.max(1 + MIN_SCATTER_DOF.div_ceil(conds.len()))
    };
    let mut work = Work {
        setup,
        conditions: conds,
        of_row,
        observations: observations(&setup.table),
        scatter: Scatter {
            sd: [None; 3],
            dof: [0; 3],
            power_cv: None,
        },
        end_wall_scatter: Scatter {
            sd: [None; 3],
            dof: [0; 3],
            power_cv: None,
        },
        replicates,
        periodic,
        runs: 0,
        reused: 0,
        store,
        observer,
    };
    let baseline = baseline(&mut work)?;
    let baseline_chi2 = work.chi2(&baseline);
    let n = work.observations.len();
    let dof = work
        .scatter
        .dof
        .iter()
        .copied()
        .filter(|&d| d > 0)
        .min()
        .unwrap_or(1);
    let p_value = FisherSnedecor::new(n as f64, dof as f64)
        .map_or(f64::NAN, |f| 1.0 - f.cdf(baseline_chi2 / n as f64));
    let consistent = p_value > NOISE_LEVEL;
    let mut candidates = Vec::new();
    let mut effects = Vec::new();
    let mut current = baseline.clone();
    let mut current_score = baseline_chi2;
    work.observer.stage("candidates");
    let mut first = evaluate_all(&mut work, &baseline)?;
    let best = first
        .iter()
        .enumerate()
        .filter(|(_, (r, _))| r.verdict.is_empty())
        .min_by(|a, b| a.1 .0.score.total_cmp(&b.1 .0.score))
        .map(|(i, _)| i);
    let mut chosen: Option<Candidate> = None;
    for (i, (r, _)) in first.iter_mut().enumerate() {
        judge(r, Some(i) == best, consistent, current_score);
    }
    if let Some(i) = best.filter(|&i| first[i].0.accepted) {
        let (r, m) = first[i].clone();
        effects.push(found(&work, &r, &current, &m, 1, &first));
        current = m;
        current_score = r.score;
        chosen = Candidate::by_id(&first[i].0.effect);
    }
    candidates.extend(first.into_iter().map(|(r, _)| r));
    if let Some(c) = chosen {
        let second = stage_two(&mut work, c, &current, current_score)?;
        let best2 = second
            .iter()
            .enumerate()
            .min_by(|a, b| a.1 .0.score.total_cmp(&b.1 .0.score))
            .map(|(i, _)| i);
        let mut second = second;
        for (i, (r, _)) in second.iter_mut().enumerate() {
            judge(r, Some(i) == best2, false, current_score);
        }
        if let Some(i) = best2.filter(|&i| second[i].0.accepted) {
            let (r, m) = second[i].clone();
            effects.push(found(&work, &r, &current, &m, 2, &second));
            current = m;
        }
        candidates.extend(second.into_iter().map(|(r, _)| r));
    }
    let final_chi2 = work.chi2(&current);
    let (b_rms, b_srms) = work.rms(&baseline);
    let (f_rms, f_srms) = work.rms(&current);
    let rows = rows_of(&work, &baseline, &current);
    let disagreement = describe(&work, &baseline);
    let mut notes = vec![format!(
        "{replicates} seeds per condition in the baseline; without power_sd_w / shoulder_sd_deg \
         one measurement is taken to scatter like one DEM run, and a row's mean of `replicates` \
         measurements by that over the square root of their count"
    )];
    if consistent {
        notes.push(format!(
            "the baseline agrees with the measurements within the noise (chi^2 = {baseline_chi2:.1} \
             for {n} values, p = {p_value:.3}): no effect is needed"
        ));
    }
    Ok(DemDiagnosis {
        effect: effects
            .first()
            .map_or("none".to_string(), |e| e.effect.clone()),
        effects,
        baseline_rms_pct: b_rms,
        final_rms_pct: f_rms,
        baseline_shoulder_rms_deg: b_srms,
        final_shoulder_rms_deg: f_srms,
        baseline_chi2,
        final_chi2,
        observations: n,
        baseline_p_value: p_value,
        consistent_with_noise: consistent,
        candidates,
        scatter: work.scatter.clone(),
        end_wall_scatter: work.end_wall_scatter.clone(),
        replicates,
        node_seeds: work.node_seeds(),
        rows,
        disagreement,
        runs: work.runs,
        reused_runs: work.reused,
        notes,
    })
}

/// Marks `r` accepted or says why not.
fn judge(r: &mut CandidateResult, best: bool, consistent: bool, current_score: f64) {
    if !r.verdict.is_empty() {
        return;
    }
    let gain = current_score - r.score;
    r.accepted = best && !consistent && gain >= MIN_SCORE_GAIN;
    r.verdict = if r.accepted {
        format!("accepted: lowers chi^2 + 2k by {gain:.1}, the most of all candidates")
    } else if consistent {
        "not needed: the model agrees with the measurements within the noise".into()
    } else if gain < MIN_SCORE_GAIN {
        format!("rejected: lowers chi^2 + 2k by {gain:.1} (< {MIN_SCORE_GAIN})")
    } else {
        format!("rejected: lowers chi^2 + 2k by {gain:.1}, but another candidate does better")
    };
}

fn found(
    work: &Work,
    r: &CandidateResult,
    before: &Model,
    after: &Model,
    stage: usize,
    rivals: &[(CandidateResult, Model)],
) -> FoundEffect {
    let (b, bs) = work.rms(before);
    let (a, as_) = work.rms(after);
    FoundEffect {
        effect: r.effect.clone(),
        explanation: r.explanation.clone(),
        parameters: r.parameters.clone(),
        rms_before_pct: b,
        rms_after_pct: a,
        shoulder_rms_before_deg: bs,
        shoulder_rms_after_deg: as_,
        stage,
        indistinguishable_from: rivals
            .iter()
            .map(|(c, _)| c)
            .filter(|c| !c.verdict.starts_with("not applicable"))
            .filter(|c| !same_effect(&c.effect, &r.effect))
            .filter(|c| c.score - r.score < AMBIGUITY_MARGIN)
            .fold(Vec::<String>::new(), |mut named, c| {
                // one name per effect: the constant loss stands for the speed-dependent
                if !named.iter().any(|n| same_effect(n, &c.effect)) {
                    named.push(c.effect.clone());
                }
                named
            }),
    }
}

/// Whether candidates `a` and `b` are one effect (the speed-dependent loss contains the
/// constant one).
fn same_effect(a: &str, b: &str) -> bool {
    let loss = |x: &str| x == "drive_train_loss" || x == "speed_dependent_loss";
    a == b || (loss(a) && loss(b))
}

/// The baseline runs, their scatter and the baseline model.
fn baseline(work: &mut Work) -> Result<Model, CalError> {
    work.observer.stage("baseline");
    let mut per_condition: Vec<Vec<RunRecord>> = vec![Vec::new(); work.conditions.len()];
    let same: &Variant = &|t, _| Ok((t.clone(), t.clone()));
    for r in 0..work.replicates as u64 {
        let records = work
            .run_variant("baseline", same, 0.0, r)?
            .map_err(|e| CalError::Options(format!("the base case at a condition: {e}")))?;
        for (c, rec) in records.into_iter().enumerate() {
            per_condition[c].push(rec);
        }
    }
    let groups: Vec<Vec<&RunRecord>> = per_condition.iter().map(|g| g.iter().collect()).collect();
    work.scatter = Scatter::estimate(&groups, AngleSource::Bulk);
    work.end_wall_scatter = Scatter::estimate(&groups, AngleSource::EndWall);
    for q in Quantity::ALL {
        if work.observations.iter().any(|o| o.quantity == q) && work.scatter.of(q).is_none() {
            return Err(CalError::Options(format!(
                "the baseline runs found no {} to compare with (the charge may centrifuge)",
                q.name()
            )));
        }
    }
    let reps = work.replicates as f64;
    Ok(Model {
        values: per_condition
            .iter()
            .map(|g| ConditionValues::of(g))
            .collect(),
        variance_factor: vec![1.0 / reps; work.conditions.len()],
        camera: false,
        loss: (0.0, 0.0),
        interpolation: None,
    })
}

/// Fits and scores every candidate on top of the baseline.
fn evaluate_all(
    work: &mut Work,
    baseline: &Model,
) -> Result<Vec<(CandidateResult, Model)>, CalError> {
    let mut out = Vec::new();
    for &c in &work.setup.candidates.clone() {
        let r = match c {
            Candidate::DriveTrainLoss => loss_candidate(work, c, baseline, false),
            Candidate::SpeedDependentLoss => loss_candidate(work, c, baseline, true),
            Candidate::CameraShoulder => camera_candidate(work, c, baseline),
            Candidate::Boundary => boundary_candidate(work, c, baseline)?,
            _ => interpolated_candidate(work, c, baseline)?,
        };
        out.push(r);
    }
    verify_best(work, &mut out)?;
    Ok(out)
}

/// The no-run candidates on top of the accepted `first`.
fn stage_two(
    work: &mut Work,
    first: Candidate,
    current: &Model,
    _score: f64,
) -> Result<Vec<(CandidateResult, Model)>, CalError> {
    let mut out = Vec::new();
    for &c in &work.setup.candidates.clone() {
        if c == first || !c.runless() {
            continue;
        }
        if matches!(
            (first, c),
            (Candidate::DriveTrainLoss, Candidate::SpeedDependentLoss)
                | (Candidate::SpeedDependentLoss, Candidate::DriveTrainLoss)
        ) {
            continue;
        }
        let (mut r, m) = match c {
            Candidate::CameraShoulder => camera_candidate(work, c, current),
            _ => loss_candidate(work, c, current, c == Candidate::SpeedDependentLoss),
        };
        r.stage = 2;
        out.push((r, m));
    }
    Ok(out)
}

fn estimate(
    name: &str,
    unit: &str,
    description: &str,
    value: f64,
    se: Option<f64>,
    ci: Option<(f64, f64)>,
    range: (f64, f64),
) -> Estimate {
    Estimate {
        name: name.to_string(),
        unit: unit.to_string(),
        description: description.to_string(),
        value,
        stderr: se,
        ci95: ci,
        range,
        at_bound: false,
    }
}

fn result(work: &Work, c: Candidate, model: &Model, parameters: Vec<Estimate>) -> CandidateResult {
    let chi2 = work.chi2(model);
    let (p, s) = work.rms(model);
    CandidateResult {
        effect: c.id(work.periodic).to_string(),
        explanation: c.explanation(work.periodic).to_string(),
        evaluation: c.evaluation().to_string(),
        stage: 1,
        score: chi2 + 2.0 * parameters.len() as f64 + work.noise_penalty(model),
        parameters,
        chi2,
        power_rms_pct: p,
        shoulder_rms_deg: s,
        verified: None,
        accepted: false,
        verdict: String::new(),
    }
}

fn not_applicable(
    work: &Work,
    c: Candidate,
    base: &Model,
    why: String,
) -> (CandidateResult, Model) {
    let r = CandidateResult {
        effect: c.id(work.periodic).to_string(),
        explanation: c.explanation(work.periodic).to_string(),
        evaluation: c.evaluation().to_string(),
        stage: 1,
        parameters: Vec::new(),
        chi2: f64::NAN,
        score: f64::INFINITY,
        power_rms_pct: f64::NAN,
        shoulder_rms_deg: None,
        verified: None,
        accepted: false,
        verdict: format!("not applicable: {why}"),
    };
    (r, base.clone())
}

/// The drive-train loss on top of `base`: T0 (and c) by linear least squares on the
/// power residuals, each >= 0.
fn loss_candidate(
    work: &Work,
    c: Candidate,
    base: &Model,
    viscous: bool,
) -> (CandidateResult, Model) {
    let power: Vec<&Observation> = work
        .observations
        .iter()
        .filter(|o| o.quantity == Quantity::Power)
        .collect();
    let mut speeds: Vec<f64> = power
        .iter()
        .map(|o| base.values[work.of_row[o.row]].omega_rad_s)
        .collect();
    speeds.sort_by(f64::total_cmp);
    speeds.dedup_by(|a, b| (*a - *b).abs() < 1e-6 * b.abs());
    if viscous && speeds.len() < 2 {
        return not_applicable(
            work,
            c,
            base,
            "needs conditions at two or more speeds".into(),
        );
    }
    // rows: weight, omega, residual (measured - model without loss)
    let rows: Vec<(f64, f64, f64)> = power
        .iter()
        .map(|o| {
            let cnd = work.of_row[o.row];
            let v = &base.values[cnd];
            let w = 1.0 / work.noise(o, base, cnd).powi(2);
            let model = v.power_w + (base.loss.0 + base.loss.1 * v.omega_rad_s) * v.omega_rad_s;
            (w, v.omega_rad_s, o.measured - model)
        })
        .collect();
    let basis = |om: f64| if viscous { vec![om, om * om] } else { vec![om] };
    let p = if viscous { 2 } else { 1 };
    let (theta, cov) = nonnegative_lsq(&rows, &basis, p);
    let mut model = base.clone();
    model.loss.0 += theta[0];
    if viscous {
        model.loss.1 += theta[1];
    }
    let dof = work.scatter.dof[0].max(1) as f64;
    let t = student_t_two_sided(CONFIDENCE_LEVEL, dof);
    let names = [
        (
            "no_load_torque_nm",
            "N m",
            "no-load torque T0 of the drive train",
        ),
        (
            "viscous_loss_nms",
            "N m s",
            "speed-dependent loss c (torque c omega)",
        ),
    ];
    let params = (0..p)
        .map(|k| {
            let se = cov[k].map(f64::sqrt);
            let (n, u, d) = names[k];
            estimate(
                n,
                u,
                d,
                theta[k],
                se,
                se.map(|s| (theta[k] - t * s, theta[k] + t * s)),
                (0.0, f64::INFINITY),
            )
        })
        .collect();
    (result(work, c, &model, params), model)
}

/// Weighted least squares of `rows` (weight, omega, residual) on `basis(omega)` with
/// every coefficient >= 0 (a negative one is fixed at 0 and the others refitted).
/// Returns the coefficients and their variances (None when fixed at 0).
fn nonnegative_lsq(
    rows: &[(f64, f64, f64)],
    basis: &dyn Fn(f64) -> Vec<f64>,
    p: usize,
) -> (Vec<f64>, Vec<Option<f64>>) {
    let mut free: Vec<usize> = (0..p).collect();
    loop {
        let q = free.len();
        let mut a = nalgebra::DMatrix::<f64>::zeros(q, q);
        let mut b = nalgebra::DVector::<f64>::zeros(q);
        for &(w, om, r) in rows {
            let f = basis(om);
            for (i, &fi) in free.iter().enumerate() {
                b[i] += w * f[fi] * r;
                for (j, &fj) in free.iter().enumerate() {
                    a[(i, j)] += w * f[fi] * f[fj];
                }
            }
        }
        let Some(inv) = a.clone().try_inverse() else {
            return (vec![0.0; p], vec![None; p]);
        };
        let x = &inv * &b;
        if let Some(neg) = (0..q)
            .filter(|&i| x[i] < 0.0)
            .min_by(|&i, &j| x[i].total_cmp(&x[j]))
        {
            free.remove(neg);
            if free.is_empty() {
                return (vec![0.0; p], vec![None; p]);
            }
            continue;
        }
        let mut theta = vec![0.0; p];
        let mut var = vec![None; p];
        for (i, &fi) in free.iter().enumerate() {
            theta[fi] = x[i];
            var[fi] = Some(inv[(i, i)]);
        }
        return (theta, var);
    }
}

/// The camera candidate: the end-wall angles of the same runs.
fn camera_candidate(work: &Work, c: Candidate, base: &Model) -> (CandidateResult, Model) {
    if work.periodic {
        return not_applicable(work, c, base, "a periodic slice has no end wall".into());
    }
    if !work
        .observations
        .iter()
        .any(|o| o.quantity != Quantity::Power)
    {
        return not_applicable(work, c, base, "no angles were measured".into());
    }
    let mut model = base.clone();
    model.camera = true;
    (result(work, c, &model, Vec::new()), model)
}

/// The boundary candidate: one run per condition with the other boundary.
fn boundary_candidate(
    work: &mut Work,
    c: Candidate,
    base: &Model,
) -> Result<(CandidateResult, Model), CalError> {
    let to = !work.periodic;
    let variant: &Variant = &move |t, _| {
        let x = t.with("drum", "periodic", Value::Boolean(to));
        Ok((x.clone(), x))
    };
    let values = match work.candidate_values(c.id(work.periodic), variant, 0.0)? {
        Ok(v) => v,
        Err(e) => return Ok(not_applicable(work, c, base, e)),
    };
    let mut model = base.clone();
    model.variance_factor = vec![1.0 / work.node_seeds() as f64; values.len()];
    model.values = values;
    let mut r = result(work, c, &model, Vec::new());
    r.verified = Some(true);
    Ok((r, model))
}

/// The parameter of an interpolated candidate at coordinate `u`, and its description.
struct Axis {
    name: &'static str,
    unit: &'static str,
    description: &'static str,
    /// Natural value at u.
    value: Box<dyn Fn(f64) -> f64>,
    /// The cases (settle, run) at u.
    variant: Box<Variant>,
    /// The fit's reach either side of the baseline [steps].
    max_steps: f64,
}

fn axis(work: &Work, c: Candidate) -> Result<Axis, String> {
    let case = work.setup.case.clone();
    match c {
        Candidate::CriticalSpeedBasis => Ok(Axis {
            name: "speed_factor",
            unit: "-",
            description: "true speed / quoted speed (the quoted critical speed over the one the speeds were really quoted against)",
            value: Box::new(|u| 1.0 + GEOMETRY_STEP * u),
            variant: Box::new(|t, u| {
                let rpm = t.number("run", "rpm").ok_or("no rpm")?;
                Ok((t.clone(), t.with("run", "rpm", Value::Float(rpm * (1.0 + GEOMETRY_STEP * u)))))
            }),
            max_steps: GEOMETRY_MAX_STEPS,
        }),
        Candidate::DrumDiameter => {
            let key = if case.number("drum", "diameter_m").is_some() { "diameter_m" } else { "side_m" };
            let d0 = case.number("drum", key).ok_or("the case gives no drum size")?;
            Ok(Axis {
                name: if key == "diameter_m" { "drum_diameter_m" } else { "drum_side_m" },
                unit: "m",
                description: "the drum's diameter (for a polygon given by its side: the side)",
                value: Box::new(move |u| d0 * (1.0 + GEOMETRY_STEP * u)),
                variant: Box::new(move |t, u| {
                    let x = t.with("drum", key, Value::Float(d0 * (1.0 + GEOMETRY_STEP * u)));
                    Ok((x.clone(), x))
                }),
                max_steps: GEOMETRY_MAX_STEPS,
            })
        }
        Candidate::Contact(k) => {
            let v0 = case.number("contact", k.key()).ok_or("no such coefficient")?;
            // rolling resistances are known to within a factor of ten at best (the
            // thesis prints 0.01 and 0.02 swapped; users try 0.01 to 0.1): +- 2 steps of
            // a factor 3 spans 1/9 to 9 times the case's value
            let f: f64 = if k.logarithmic() { 3.0 } else { 1.5 };
            let value = move |u: f64| if v0 > 0.0 { v0 * f.powf(u) } else { (u.max(0.0)) * 0.01 };
            Ok(Axis {
                name: k.key(),
                unit: "-",
                description: k.description(),
                value: Box::new(value),
                variant: Box::new(move |t, u| Ok((t.clone(), t.with("contact", k.key(), Value::Float(value(u)))))),
                max_steps: MAX_STEPS,
            })
        }
        _ => Err("not an interpolated candidate".into()),
    }
}

/// An interpolated candidate's fit before it is verified.
#[derive(Debug, Clone, PartialEq)]
struct Interpolation {
    /// The runs it interpolates.
    nodes: Nodes,
    /// The fitted coordinate.
    u: f64,
    /// Its score with the interpolation's own variance in the noise: what a direct run
    /// could score if the interpolation erred by its typical amount in its favour.
    optimistic_score: f64,
}

/// An interpolated candidate's direct runs: the condition values at three coordinates.
#[derive(Debug, Clone, PartialEq)]
struct Nodes {
    /// The coordinates.
    u: [f64; 3],
    /// The condition values at each.
    values: [Vec<ConditionValues>; 3],
    /// Runs averaged in each.
    runs: [f64; 3],
    /// Runs a verifying value averages: the noise the fit weighs each value with.
    verifying_runs: f64,
}

impl Nodes {
    /// Lagrange weights of the three nodes at `u`.
    fn weights(&self, u: f64) -> [f64; 3] {
        let [a, b, c] = self.u;
        [
            (u - b) * (u - c) / ((a - b) * (a - c)),
            (u - a) * (u - c) / ((b - a) * (b - c)),
            (u - a) * (u - b) / ((c - a) * (c - b)),
        ]
    }

    /// Variance of the interpolated value at `u` relative to one run's.
    fn variance_factor(&self, u: f64) -> f64 {
        let l = self.weights(u);
        (0..3).map(|j| l[j] * l[j] / self.runs[j]).sum()
    }

    /// The model at coordinate `u`: each value the quadratic through the three nodes,
    /// with the noise of a direct value there (the one that verifies it, the mean of
    /// `verifying_runs` runs).
    fn model_at(&self, base: &Model, u: f64) -> Model {
        let l = self.weights(u);
        let mut m = base.clone();
        for k in 0..base.values.len() {
            let v = [&self.values[0][k], &self.values[1][k], &self.values[2][k]];
            let pick = |f: &dyn Fn(&ConditionValues) -> Option<f64>| {
                Some(l[0] * f(v[0])? + l[1] * f(v[1])? + l[2] * f(v[2])?)
            };
            m.values[k] = ConditionValues {
                power_w: pick(&|x| Some(x.power_w)).unwrap_or(f64::NAN),
                bulk: [pick(&|x| x.bulk[0]), pick(&|x| x.bulk[1])],
                end_wall: [pick(&|x| x.end_wall[0]), pick(&|x| x.end_wall[1])],
                omega_rad_s: pick(&|x| Some(x.omega_rad_s)).unwrap_or(f64::NAN),
                runs: 0,
            };
            m.variance_factor[k] = 1.0 / self.verifying_runs;
        }
        m
    }

    /// The new node at `u` (values `values`, a direct value of `verifying_runs` runs)
    /// and the two of these nearest it (each at least [`MIN_NODE_SPACING`] away).
    fn around(&self, u: f64, values: Vec<ConditionValues>) -> Nodes {
        let mut all: Vec<(f64, Vec<ConditionValues>, f64)> = (0..3)
            .map(|j| (self.u[j], self.values[j].clone(), self.runs[j]))
            .filter(|(x, _, _)| (x - u).abs() >= MIN_NODE_SPACING)
            .collect();
        all.sort_by(|p, q| (p.0 - u).abs().total_cmp(&(q.0 - u).abs()));
        all.truncate(2);
        all.push((u, values, self.verifying_runs));
        all.sort_by(|p, q| p.0.total_cmp(&q.0));
        let mut nodes = Nodes {
            u: [0.0; 3],
            values: [Vec::new(), Vec::new(), Vec::new()],
            runs: [1.0; 3],
            verifying_runs: self.verifying_runs,
        };
        for (j, (x, v, n)) in all.into_iter().enumerate() {
            nodes.u[j] = x;
            nodes.values[j] = v;
            nodes.runs[j] = n;
        }
        nodes
    }
}

/// The coordinates of the fitting grid: `max_steps` either side in 1/100 steps.
fn grid(max_steps: f64) -> Vec<f64> {
    let n = (200.0 * max_steps).round() as usize;
    (0..=n)
        .map(|i| -max_steps + 2.0 * max_steps * i as f64 / n as f64)
        .collect()
}

/// The fit of an interpolated candidate on [`grid`] through `nodes`: its coordinate,
/// the parameter with its profile intervals, and the model there.
fn grid_fit(work: &Work, axis: &Axis, base: &Model, nodes: &Nodes) -> (f64, Estimate, Model) {
    let grid = grid(axis.max_steps);
    let chi: Vec<f64> = grid
        .iter()
        .map(|&u| work.chi2(&nodes.model_at(base, u)))
        .collect();
    let (ibest, &best) = chi
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .expect("a grid");
    let u = grid[ibest];
    let dof = work
        .scatter
        .dof
        .iter()
        .copied()
        .filter(|&d| d > 0)
        .min()
        .unwrap_or(1) as f64;
    let t = student_t_two_sided(CONFIDENCE_LEVEL, dof);
    let within = |limit: f64| {
        let lo = (0..=ibest)
            .rev()
            .take_while(|&i| chi[i] <= best + limit)
            .last()
            .unwrap_or(ibest);
        let hi = (ibest..grid.len())
            .take_while(|&i| chi[i] <= best + limit)
            .last()
            .unwrap_or(ibest);
        (grid[lo], grid[hi])
    };
    let (s_lo, s_hi) = within(1.0);
    let (c_lo, c_hi) = within(t * t);
    let value = (axis.value)(u);
    let se = ((axis.value)(s_hi) - (axis.value)(s_lo)).abs() / 2.0;
    let mut est = estimate(
        axis.name,
        axis.unit,
        axis.description,
        value,
        Some(se),
        Some(((axis.value)(c_lo), (axis.value)(c_hi))),
        ((axis.value)(-axis.max_steps), (axis.value)(axis.max_steps)),
    );
    est.at_bound = ibest == 0 || ibest == grid.len() - 1;
    (u, est, nodes.model_at(base, u))
}

/// An interpolated candidate: runs at u = -1 and 1, the fit on a grid of u through them
/// and the baseline.
fn interpolated_candidate(
    work: &mut Work,
    c: Candidate,
    base: &Model,
) -> Result<(CandidateResult, Model), CalError> {
    let axis = match axis(work, c) {
        Ok(a) => a,
        Err(e) => return Ok(not_applicable(work, c, base, e)),
    };
    let mut runs = Vec::new();
    for u in [-1.0, 1.0] {
        match work.candidate_values(c.id(work.periodic), axis.variant.as_ref(), u)? {
            Ok(v) => runs.push(v),
            Err(e) => return Ok(not_applicable(work, c, base, e)),
        }
    }
    let hi = runs.pop().expect("two runs");
    let lo = runs.pop().expect("two runs");
    let seeds = work.node_seeds() as f64;
    let nodes = Nodes {
        u: [-1.0, 0.0, 1.0],
        values: [lo, base.values.clone(), hi],
        runs: [seeds, work.replicates as f64, seeds],
        verifying_runs: seeds,
    };
    let (u, est, mut model) = grid_fit(work, &axis, base, &nodes);
    let mut optimistic = model.clone();
    optimistic.variance_factor = vec![nodes.variance_factor(u); model.values.len()];
    let optimistic_score = work.chi2(&optimistic) + 2.0;
    model.interpolation = Some(Interpolation {
        nodes,
        u,
        optimistic_score,
    });
    let mut r = result(work, c, &model, vec![est]);
    r.verified = Some(false);
    Ok((r, model))
}

/// A fitted coordinate is run again after refinement when it moves by more than this
/// (in steps).
pub const REFINE_STEP: f64 = 0.1;

/// Runs the interpolated candidates at their fitted values and rescores them on those
/// runs, best first: every one that could still win, that is whose score with the
/// interpolation's variance in the noise beats the best verified or run-free one.
/// Unless it lies within [`MIN_NODE_SPACING`] of a run (where the interpolation
/// stands), the run at the fitted value becomes a node of the interpolation, the fit is
/// redone through it and the two nodes nearest it, and if that moves the value by more than
/// [`REFINE_STEP`] it is run once more there. The effect named then always rests on
/// direct runs near its fitted value, whose interpolation error is the largest beyond
/// the first runs (an effect of 6 % with runs at -+ 3 %).
fn verify_best(work: &mut Work, out: &mut [(CandidateResult, Model)]) -> Result<(), CalError> {
    loop {
        let best_verified = out
            .iter()
            .filter(|(r, _)| r.verified != Some(false) && r.verdict.is_empty())
            .map(|(r, _)| r.score)
            .fold(f64::INFINITY, f64::min);
        let pending = out
            .iter()
            .enumerate()
            .filter(|(_, (r, m))| {
                r.verified == Some(false)
                    && r.verdict.is_empty()
                    && m.interpolation
                        .as_ref()
                        .is_some_and(|f| f.optimistic_score.min(r.score) < best_verified)
            })
            .min_by(|a, b| a.1 .0.score.total_cmp(&b.1 .0.score))
            .map(|(i, _)| i);
        let Some(i) = pending else { return Ok(()) };
        let c = Candidate::by_id(&out[i].0.effect).expect("a known candidate");
        let axis = axis(work, c).map_err(CalError::Options)?;
        let Interpolation { nodes, u, .. } = out[i]
            .1
            .interpolation
            .clone()
            .expect("an interpolated candidate");
        // the candidate's model without its interpolation: the grid's models and the
        // verified one are made from it, and need not carry the nodes along
        let base = Model {
            interpolation: None,
            ..out[i].1.clone()
        };
        let run_at = |work: &mut Work, u: f64| {
            let u = (u * 1e4).round() / 1e4;
            work.candidate_values(
                &format!("{} verification", out[i].0.effect),
                axis.variant.as_ref(),
                u,
            )
            .and_then(|r| r.map_err(CalError::Options))
        };
        let first = run_at(work, u)?;
        let near_a_node = nodes.u.iter().any(|x| (x - u).abs() < MIN_NODE_SPACING);
        let (values, est) = if near_a_node {
            // the interpolation is good this close to a run: it stands, scored on the run
            (first, out[i].0.parameters[0].clone())
        } else {
            let refined = nodes.around(u, first.clone());
            let (u2, est, _) = grid_fit(work, &axis, &base, &refined);
            if (u2 - u).abs() > REFINE_STEP {
                (run_at(work, u2)?, est)
            } else {
                (first, est)
            }
        };
        let mut model = base;
        model.values = values;
        model.variance_factor = vec![1.0 / work.node_seeds() as f64; model.values.len()];
        let mut r = result(work, c, &model, vec![est]);
        r.verified = Some(true);
        out[i] = (r, model);
    }
}

fn rows_of(work: &Work, baseline: &Model, last: &Model) -> Vec<DiagnosisRow> {
    work.observations
        .iter()
        .map(|o| {
            let c = work.of_row[o.row];
            let b = work.predict(baseline, o);
            DiagnosisRow {
                id: o.id.clone(),
                quantity: o.quantity,
                measured: o.measured,
                baseline: b,
                final_model: work.predict(last, o),
                z_baseline: b.map(|m| (o.measured - m) / work.noise(o, baseline, c)),
            }
        })
        .collect()
}

/// The baseline's disagreement in words: per quantity, the mean error and its z, and
/// how it changes with the charge and with speed.
fn describe(work: &Work, baseline: &Model) -> Vec<String> {
    let mut out = Vec::new();
    for q in Quantity::ALL {
        let obs: Vec<&Observation> = work
            .observations
            .iter()
            .filter(|o| o.quantity == q)
            .collect();
        if obs.is_empty() {
            continue;
        }
        let errs: Vec<(f64, f64, &Observation)> = obs
            .iter()
            .filter_map(|o| {
                let c = work.of_row[o.row];
                let m = work.predict(baseline, o)?;
                let e = if q == Quantity::Power {
                    100.0 * (m - o.measured) / o.measured
                } else {
                    m - o.measured
                };
                Some((e, (o.measured - m) / work.noise(o, baseline, c), *o))
            })
            .collect();
        let n = errs.len() as f64;
        let mean = errs.iter().map(|e| e.0).sum::<f64>() / n;
        let rms_z = (errs.iter().map(|e| e.1 * e.1).sum::<f64>() / n).sqrt();
        let unit = if q == Quantity::Power { "%" } else { "deg" };
        out.push(format!(
            "{}: the DEM is {:+.2} {unit} off on average over {} rows ({:.1} x the noise, RMS)",
            q.name(),
            mean,
            errs.len(),
            rms_z
        ));
        for (what, key) in [("speed", 0usize), ("charge", 1)] {
            let mut pts: Vec<(f64, f64)> = errs
                .iter()
                .map(|(e, _, o)| {
                    let row = &work.setup.table.rows[o.row];
                    let x = if key == 0 {
                        row.speed.rpm()
                    } else {
                        match row.charge {
                            MeasuredCharge::MassKg(m) => m,
                            MeasuredCharge::Filling(j) => j,
                        }
                    };
                    (x, *e)
                })
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            if let (Some(lo), Some(hi)) = (pts.first(), pts.last()) {
                if hi.0 > lo.0 * 1.001 {
                    out.push(format!(
                        "{}: {:+.2} {unit} at the lowest {what}, {:+.2} {unit} at the highest",
                        q.name(),
                        lo.1,
                        hi.1
                    ));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One condition's values with power `p` and bulk shoulder `s`.
    fn values(p: f64, s: f64) -> Vec<ConditionValues> {
        vec![ConditionValues {
            power_w: p,
            bulk: [Some(s), None],
            end_wall: [None, None],
            omega_rad_s: 8.0,
            runs: 1,
        }]
    }

    fn base() -> Model {
        Model {
            values: values(0.0, 0.0),
            variance_factor: vec![0.25],
            camera: false,
            loss: (0.0, 0.0),
            interpolation: None,
        }
    }

    #[test]
    fn the_interpolation_is_exact_for_a_quadratic_at_any_three_nodes() {
        let f = |u: f64| 2.0 - 0.5 * u + 0.3 * u * u;
        let g = |u: f64| 150.0 + 4.0 * u;
        let u = [-1.0, 0.4, 2.5];
        let nodes = Nodes {
            u,
            values: u.map(|x| values(f(x), g(x))),
            runs: [1.0, 4.0, 1.0],
            verifying_runs: 1.0,
        };
        for x in [-2.0, -0.3, 1.1, 3.0] {
            let m = nodes.model_at(&base(), x);
            assert!((m.values[0].power_w - f(x)).abs() < 1e-12);
            assert!((m.values[0].bulk[0].unwrap() - g(x)).abs() < 1e-12);
            assert_eq!(m.values[0].bulk[1], None);
            // weighed with one direct run's noise, whatever the distance from the nodes
            assert_eq!(m.variance_factor, vec![1.0]);
        }
        // verified by means of three seeds, each value is weighed with their noise
        let three = Nodes {
            verifying_runs: 3.0,
            ..nodes.clone()
        };
        assert!((three.model_at(&base(), 0.7).variance_factor[0] - 1.0 / 3.0).abs() < 1e-15);
        // at a node the variance is that node's: 1 / runs
        assert!((nodes.variance_factor(0.4) - 0.25).abs() < 1e-12);
        assert!((nodes.variance_factor(-1.0) - 1.0).abs() < 1e-12);
        // beyond them it grows: at 4 the weights are 54/49, -125/49 and 120/49, so
        // 2916/2401 + 15625/(4 2401) + 14400/2401 = 8.8389
        assert!((nodes.variance_factor(4.0) - 8.838921282798832).abs() < 1e-12);
    }

    #[test]
    fn a_new_node_keeps_the_two_nearest_that_are_at_least_the_spacing_away() {
        let nodes = Nodes {
            u: [-1.0, 0.0, 1.0],
            values: [values(1.0, 0.0), values(2.0, 0.0), values(3.0, 0.0)],
            runs: [1.0, 4.0, 1.0],
            verifying_runs: 1.0,
        };
        // 1.8: the nearest two are 1 and 0
        let n = nodes.around(1.8, values(9.0, 0.0));
        assert_eq!(n.u, [0.0, 1.0, 1.8]);
        assert_eq!(n.runs, [4.0, 1.0, 1.0]);
        assert_eq!(n.values[2][0].power_w, 9.0);
        // -0.7 is within MIN_NODE_SPACING of -1, which is then left out
        let n = nodes.around(-0.7, values(9.0, 0.0));
        assert_eq!(n.u, [-0.7, 0.0, 1.0]);
        // a new node of two-seed means counts as two runs
        let two = Nodes {
            verifying_runs: 2.0,
            ..nodes
        };
        assert_eq!(two.around(1.8, values(9.0, 0.0)).runs, [4.0, 1.0, 2.0]);
    }
}
