//! # Running a case: fill, settle, warm up, measure
//!
//! [`prepare`] turns a validated [`DemCase`] into a [`DemWorld`]: ball counts per size
//! from the mass, count or filling (D10), overlap-free placement, contact laws with the
//! (optionally reduced) moduli, the time step as a fraction of the Rayleigh time (D12).
//! [`run_case`] then
//! 1. lets the balls settle under gravity with the drum at rest for `settle_s`;
//! 2. turns the drum clockwise (seen from the front) at the case's speed (D9) for the
//!    warm-up revolutions, optionally extended until two successive revolutions give
//!    the same mean torque within `steady_state_tolerance` (steady state detected);
//! 3. measures over the given revolutions: drive torque each step (mean, std, time
//!    series), power = torque x omega, the charge profile for shoulder and toe, and the
//!    contact events (passed to the caller's handler and summed for an energy check).
//!
//! Progress reaches the caller through [`RunObserver`]; the library does no I/O.
//!
//! ```no_run
//! use grindkin::dem::config::DemCase;
//! use grindkin::dem::events::{ContactEvent, ContactEventHandler, PairKind};
//! use grindkin::dem::run::{run_case, NoProgress};
//!
//! /// Collects the impact energy of every ball-ball contact of the measured window.
//! struct Impacts(Vec<f64>);
//!
//! impl ContactEventHandler for Impacts {
//!     fn handle_contact_event(&mut self, e: &ContactEvent) {
//!         if e.kind == PairKind::BallBall {
//!             self.0.push(e.impact_energy_j);
//!         }
//!     }
//! }
//!
//! let text = std::fs::read_to_string("examples/dem/thesis_no_lifters.toml")?;
//! let case = DemCase::from_toml_str(&text)?;
//! let mut impacts = Impacts(Vec::new());
//! let out = run_case(&case, &mut NoProgress, &mut impacts)?;
//! println!("{:.1} W, {} ball-ball impacts", out.summary.power_w, impacts.0.len());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::config::{DemCase, TimeStep};
use super::contact::ContactCoefficients;
use super::events::{ContactEvent, ContactEventHandler, EventTotals, NoEvents};
use super::fill::{filling_of, place_balls, size_classes, FillError};
use super::material::{effective_youngs_modulus, hertz_contact_duration_s};
use super::measure::{charge_inclination_deg, ChargeProfile, TorqueStats, PROFILE_INTERVAL_S};
use super::particles::SizeClass;
use super::vec3::Vec3;
use super::world::{ContactSetup, ContactTable, DemWorld, StageTimes, StepError, WorldParams};
use serde::Serialize;
use std::f64::consts::PI;
use std::time::Instant;

/// Phase of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Balls settle, drum at rest.
    Settle,
    /// Drum turning, not yet measured.
    Warmup,
    /// Drum turning, measured.
    Measure,
}

/// Receives progress (the binary draws a progress bar with it).
pub trait RunObserver {
    /// A phase starts; it will simulate about `duration_s` seconds.
    fn phase_started(&mut self, _phase: Phase, _duration_s: f64) {}
    /// `done_s` simulated seconds of the current phase are done.
    fn progress(&mut self, _phase: Phase, _done_s: f64) {}
}

/// An observer that ignores progress.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoProgress;

impl RunObserver for NoProgress {}

/// Errors of a run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// Invalid configuration.
    #[error(transparent)]
    Config(#[from] super::config::ConfigError),
    /// The charge could not be made or placed.
    #[error(transparent)]
    Fill(#[from] FillError),
    /// The simulation failed.
    #[error("at t = {time_s:.4} s: {source}")]
    Step {
        /// Simulated time \[s\].
        time_s: f64,
        /// What happened.
        source: StepError,
    },
}

/// One row of the time series: averages over one sampling interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Sample {
    /// Simulated time at the end of the interval \[s\].
    pub time_s: f64,
    /// Phase.
    pub phase: Phase,
    /// Drum revolutions since rotation started.
    pub drum_revolutions: f64,
    /// Mean drive torque over the interval [N m].
    pub torque_nm: f64,
    /// Mean drive power over the interval \[W\].
    pub power_w: f64,
    /// Kinetic energy of the charge at the end of the interval \[J\].
    pub kinetic_energy_j: f64,
    /// Touching ball-ball pairs at the end of the interval.
    pub ball_contacts: usize,
    /// Touching ball-wall contacts at the end of the interval.
    pub wall_contacts: usize,
}

/// Contact-event totals over the measured window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EventSummary {
    /// Events that ended in the window, per kind [ball-ball, ball-shell, ball-lifter,
    /// ball-end-wall].
    pub count: [u64; 4],
    /// Event rate [1/s] over all kinds.
    pub rate_per_s: f64,
    /// Energy dissipated by finished events per unit time \[W\]; in steady state it
    /// should be close to the drive power (contacts straddling the window ends make up
    /// the difference).
    pub dissipation_w: f64,
    /// Share of the dissipation by normal damping, tangential and rolling work.
    pub dissipation_share_normal_tangential_rolling: [f64; 3],
}

/// Shoulder and toe found with one layer depth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LayerAngles {
    /// Layer depth in largest-ball diameters.
    pub layer_diameters: u32,
    /// Shoulder \[deg\].
    pub shoulder_deg: Option<f64>,
    /// Toe \[deg\].
    pub toe_deg: Option<f64>,
}

/// Everything a run reports (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunSummary {
    /// The case's title.
    pub title: Option<String>,
    /// Mean drive power over the measured revolutions \[W\].
    pub power_w: f64,
    /// Mean drive torque [N m].
    pub torque_nm: f64,
    /// Standard deviation of the torque averaged over `sample_interval_s` [N m].
    pub torque_std_nm: f64,
    /// Standard deviation of the per-step torque [N m].
    pub torque_step_std_nm: f64,
    /// Relative change of the mean torque between the first and second half of the
    /// measured window (a steady-state check).
    pub torque_drift: f64,
    /// Shoulder angle \[deg\] counter-clockwise from 3 o'clock (null if not found).
    pub shoulder_deg: Option<f64>,
    /// Toe angle \[deg\] counter-clockwise from 3 o'clock (null if not found).
    pub toe_deg: Option<f64>,
    /// Shoulder and toe \[deg\] with near-shell layers of 1 to 5 ball diameters (the
    /// standard definition uses 4); the 1-diameter layer's shoulder is where the
    /// outermost monolayer leaves the shell.
    pub angle_sensitivity: Vec<LayerAngles>,
    /// Mean inclination of the charge's free surface (dynamic angle of repose in the
    /// rolling and cascading regimes) \[deg\], see `measure::charge_inclination_deg`.
    pub charge_inclination_deg: f64,
    /// Number of balls.
    pub balls: usize,
    /// Ball sizes and counts.
    pub size_classes: Vec<SizeClass>,
    /// Charge mass \[kg\].
    pub ball_mass_kg: f64,
    /// Ball filling J of D10 [-].
    pub filling_j: f64,
    /// Drum speed \[rpm\].
    pub rpm: f64,
    /// Critical speed (D9) \[rpm\].
    pub critical_speed_rpm: f64,
    /// Diameter used in D9 \[m\] (the polygon's equal-area diameter).
    pub critical_speed_diameter_m: f64,
    /// Speed as a fraction of critical.
    pub speed_fraction_critical: f64,
    /// Time step \[s\].
    pub dt_s: f64,
    /// Time step as a fraction of the Rayleigh time.
    pub dt_fraction_rayleigh: f64,
    /// Rayleigh time (D12) of the smallest ball, reduced modulus \[s\].
    pub rayleigh_time_s: f64,
    /// Leapfrog stability limit of the stiffest contact, 2/omega_max \[s\].
    pub stability_limit_s: f64,
    /// Steps per Hertz contact of the shortest contact at the largest expected impact
    /// speed (accuracy indicator; 10 or more is comfortable).
    pub steps_per_fastest_contact: f64,
    /// Factor applied to the Young's and shear moduli of balls and wall.
    pub shear_modulus_scale: f64,
    /// Ball Young's modulus used \[Pa\].
    pub youngs_modulus_ball_pa: f64,
    /// Wall Young's modulus used \[Pa\].
    pub youngs_modulus_wall_pa: f64,
    /// Ball-ball coefficients.
    pub ball_ball: ContactCoefficients,
    /// Ball-wall coefficients.
    pub ball_wall: ContactCoefficients,
    /// Placement seed.
    pub seed: u64,
    /// Total simulated time \[s\].
    pub simulated_s: f64,
    /// Settling time \[s\].
    pub settle_s: f64,
    /// Kinetic energy at the end of settling \[J\].
    pub settle_kinetic_energy_j: f64,
    /// Warm-up revolutions actually run.
    pub warmup_revolutions: f64,
    /// True if the warm-up stopped on the steady-state criterion.
    pub steady_state_detected: Option<bool>,
    /// Measured revolutions.
    pub revolutions: f64,
    /// Measured time \[s\].
    pub measured_s: f64,
    /// Time steps taken.
    pub steps: u64,
    /// Wall-clock time of the time stepping \[s\].
    pub wall_s: f64,
    /// Wall-clock time of filling and setup \[s\].
    pub setup_s: f64,
    /// Process CPU time, if the caller measured it \[s\].
    pub cpu_s: Option<f64>,
    /// balls x steps / wall_s.
    pub particle_steps_per_s: f64,
    /// Worker threads.
    pub threads: usize,
    /// Neighbour-list rebuilds.
    pub neighbour_rebuilds: u64,
    /// Cell re-sorts of the balls.
    pub resorts: u64,
    /// Mean touching ball-ball pairs over the measured window.
    pub mean_ball_contacts: f64,
    /// Mean touching ball-wall contacts over the measured window.
    pub mean_wall_contacts: f64,
    /// Mean number of pairs in the neighbour list over the measured window.
    pub mean_listed_pairs: f64,
    /// Wall contacts lost because a ball touched too many wall elements (should be 0).
    pub dropped_wall_contacts: u64,
    /// Contact events of the measured window.
    pub events: EventSummary,
    /// Time per stage \[s\].
    pub stage_times: StageTimes,
}

/// A run's outputs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunOutput {
    /// Summary.
    pub summary: RunSummary,
    /// Time series.
    pub samples: Vec<Sample>,
    /// Charge profile: (bin centre \[deg\], occupancy of the four-diameter layer next to
    /// the shell relative to its 210-270 degree plateau [-]).
    pub charge_profile: Vec<(f64, f64)>,
    /// The charge at the end of the measured window.
    pub snapshot: ChargeSnapshot,
}

/// The state of the charge at one instant, for pictures (the front view of the
/// charge) and for checks.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChargeSnapshot {
    /// Simulated time \[s\].
    pub time_s: f64,
    /// Drum angle, counter-clockwise positive (the drum turns clockwise) \[rad\].
    pub drum_angle_rad: f64,
    /// Speed of the shell's inscribed circle, omega R [m/s]: the scale of ball speeds.
    pub tip_speed_m_s: f64,
    /// Every ball.
    pub balls: Vec<BallState>,
}

/// One ball in a [`ChargeSnapshot`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BallState {
    /// Centre, x (to 3 o'clock seen from the front) \[m\].
    pub x_m: f64,
    /// Centre, y (up) \[m\].
    pub y_m: f64,
    /// Centre, z (axial, from the back end wall) \[m\].
    pub z_m: f64,
    /// Radius \[m\].
    pub radius_m: f64,
    /// Speed of the centre [m/s].
    pub speed_m_s: f64,
}

impl ChargeSnapshot {
    /// The current state of `world`.
    pub fn of(world: &DemWorld) -> ChargeSnapshot {
        let p = world.particles();
        ChargeSnapshot {
            time_s: world.time_s(),
            drum_angle_rad: world.drum_angle_rad(),
            tip_speed_m_s: world.drum_omega_z().abs() * world.geometry().inscribed_radius_m(),
            balls: p
                .body
                .iter()
                .zip(&p.props)
                .map(|(b, q)| BallState {
                    x_m: b.x.x,
                    y_m: b.x.y,
                    z_m: b.x.z,
                    radius_m: q.radius,
                    speed_m_s: b.v.norm(),
                })
                .collect(),
        }
    }
}

/// A case turned into a world, ready to run.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The world, balls placed at rest.
    pub world: DemWorld,
    /// Sizes and counts.
    pub classes: Vec<SizeClass>,
    /// Time step \[s\].
    pub dt_s: f64,
    /// Drum speed [rad/s].
    pub omega_rad_s: f64,
    /// Setup wall time \[s\].
    pub setup_s: f64,
}

/// Builds the world of a case (fills and places the balls).
pub fn prepare(case: &DemCase) -> Result<Prepared, RunError> {
    let t0 = Instant::now();
    let dt = case.time_step_s()?;
    let classes = size_classes(
        &case.sizes,
        case.ball.density_kg_m3,
        case.amount,
        &case.geometry,
    )?;
    let particles = place_balls(&case.geometry, &classes, case.seed, 0.02)?;
    let law_classes: Vec<(f64, f64)> = classes
        .iter()
        .map(|c| (c.diameter_m / 2.0, c.mass_kg))
        .collect();
    let laws = ContactTable::new(&ContactSetup {
        classes: &law_classes,
        ball: case.ball_material(),
        wall: case.wall_material(),
        ball_ball: case.ball_ball,
        ball_wall: case.ball_wall,
        rolling: case.rolling,
        lever: case.lever,
    });
    let params = WorldParams {
        dt_s: dt,
        gravity: Vec3::new(0.0, -9.81, 0.0),
        skin_m: case.skin_m(),
        sort_interval_steps: 200,
    };
    let world = DemWorld::new(case.geometry.clone(), particles, laws, params);
    Ok(Prepared {
        world,
        classes,
        dt_s: dt,
        omega_rad_s: case.rpm() * PI / 30.0,
        setup_s: t0.elapsed().as_secs_f64(),
    })
}

struct Tee<'a> {
    totals: &'a mut EventTotals,
    user: &'a mut dyn ContactEventHandler,
}

impl ContactEventHandler for Tee<'_> {
    fn handle_contact_event(&mut self, e: &ContactEvent) {
        self.totals.handle_contact_event(e);
        self.user.handle_contact_event(e);
    }
}

/// Runs a case; contact events of the measured window go to `events`.
pub fn run_case(
    case: &DemCase,
    observer: &mut dyn RunObserver,
    events: &mut dyn ContactEventHandler,
) -> Result<RunOutput, RunError> {
    let prepared = prepare(case)?;
    run_prepared(case, prepared, observer, events)
}

/// Runs an already prepared case (see [`run_case`]).
pub fn run_prepared(
    case: &DemCase,
    prepared: Prepared,
    observer: &mut dyn RunObserver,
    events: &mut dyn ContactEventHandler,
) -> Result<RunOutput, RunError> {
    let Prepared {
        mut world,
        classes,
        dt_s: dt,
        omega_rad_s: omega,
        setup_s,
    } = prepared;
    let n = world.particles().len();
    let steps_per_sample = ((case.sample_interval_s / dt).round() as u64).max(1);
    let steps_per_rev = 2.0 * PI / omega / dt;
    let settle_steps = (case.settle_s / dt).round() as u64;
    let warm_steps = (case.warmup_revolutions * steps_per_rev).round() as u64;
    let meas_steps = ((case.revolutions * steps_per_rev).round() as u64).max(1);
    let profile_every = ((PROFILE_INTERVAL_S / dt).round() as u64).max(1);

    let mut samples = Vec::new();
    let mut interval = TorqueStats::default();
    let t_loop = Instant::now();
    let step_err = |w: &DemWorld, e: StepError| RunError::Step {
        time_s: w.time_s(),
        source: e,
    };

    // a step with bookkeeping of the time series
    let mut do_step = |world: &mut DemWorld,
                       phase: Phase,
                       handler: &mut dyn ContactEventHandler,
                       rot_start: u64,
                       samples: &mut Vec<Sample>|
     -> Result<super::world::StepReport, RunError> {
        let r = world.step(handler).map_err(|e| step_err(world, e))?;
        interval.push(r.drive_torque_nm);
        if world.steps().is_multiple_of(steps_per_sample) {
            let tq = interval.close_interval();
            let w = -world.drum_omega_z();
            samples.push(Sample {
                time_s: world.time_s(),
                phase,
                drum_revolutions: if phase == Phase::Settle {
                    0.0
                } else {
                    (world.steps() - rot_start) as f64 / steps_per_rev
                },
                torque_nm: tq,
                power_w: tq * w,
                kinetic_energy_j: r.kinetic_energy_j,
                ball_contacts: r.ball_contacts,
                wall_contacts: r.wall_contacts,
            });
        }
        Ok(r)
    };

    // 1. settle
    observer.phase_started(Phase::Settle, settle_steps as f64 * dt);
    let mut settle_ke = 0.0;
    for k in 0..settle_steps {
        let r = do_step(&mut world, Phase::Settle, &mut NoEvents, 0, &mut samples)?;
        settle_ke = r.kinetic_energy_j;
        if k % 200 == 0 {
            observer.progress(Phase::Settle, (k + 1) as f64 * dt);
        }
    }

    // 2. warm up
    world.set_drum_omega_z(-omega);
    let rotation_start_step = world.steps();
    let max_warm_steps =
        (case.max_warmup_revolutions.max(case.warmup_revolutions) * steps_per_rev).round() as u64;
    observer.phase_started(Phase::Warmup, warm_steps as f64 * dt);
    // one warm-up step, counted in `done`; returns its drive torque
    let mut warm_step = |world: &mut DemWorld, done: &mut u64| -> Result<f64, RunError> {
        let r = do_step(
            world,
            Phase::Warmup,
            &mut NoEvents,
            rotation_start_step,
            &mut samples,
        )?;
        *done += 1;
        if done.is_multiple_of(200) {
            observer.progress(Phase::Warmup, *done as f64 * dt);
        }
        Ok(r.drive_torque_nm)
    };
    let mut done = 0u64;
    while done < warm_steps {
        warm_step(&mut world, &mut done)?;
    }
    let mut steady = None;
    if let Some(tol) = case.steady_state_tolerance {
        let rev = steps_per_rev.round() as u64;
        let mut prev: Option<f64> = None;
        steady = Some(false);
        while done + rev <= max_warm_steps {
            let mut s = TorqueStats::default();
            for _ in 0..rev {
                s.push(warm_step(&mut world, &mut done)?);
            }
            let m = s.mean_nm();
            if let Some(p) = prev {
                if ((m - p) / p).abs() < tol {
                    steady = Some(true);
                    break;
                }
            }
            prev = Some(m);
        }
    }
    let warmup_revolutions = done as f64 / steps_per_rev;

    // 3. measure
    observer.phase_started(Phase::Measure, meas_steps as f64 * dt);
    let mut stats = TorqueStats::default();
    let mut halves = [TorqueStats::default(), TorqueStats::default()];
    let d_max = case.sizes.iter().map(|s| s.0).fold(0.0, f64::max);
    let mut profile = ChargeProfile::new(4.0 * d_max);
    // the same profile over layers of 1 to 5 ball diameters (sensitivity of the angles)
    let mut layers: Vec<ChargeProfile> = (1..=5)
        .map(|k| ChargeProfile::new(k as f64 * d_max))
        .collect();
    let mut totals = EventTotals::default();
    let (mut sum_bc, mut sum_wc, mut sum_lp) = (0.0, 0.0, 0.0);
    let (mut incl_sum, mut incl_n) = (0.0, 0u64);
    let t_meas = world.time_s();
    {
        let mut tee = Tee {
            totals: &mut totals,
            user: events,
        };
        for k in 0..meas_steps {
            let r = do_step(
                &mut world,
                Phase::Measure,
                &mut tee,
                rotation_start_step,
                &mut samples,
            )?;
            stats.push(r.drive_torque_nm);
            halves[(2 * k / meas_steps) as usize].push(r.drive_torque_nm);
            sum_bc += r.ball_contacts as f64;
            sum_wc += r.wall_contacts as f64;
            sum_lp += r.listed_pairs as f64;
            if k % steps_per_sample == steps_per_sample - 1 {
                stats.close_interval();
            }
            if k % profile_every == 0 {
                let frame = world.wall_frame();
                profile.sample(world.particles(), &frame);
                for l in layers.iter_mut() {
                    l.sample(world.particles(), &frame);
                }
                incl_sum += charge_inclination_deg(world.particles());
                incl_n += 1;
            }
            if k % 200 == 0 {
                observer.progress(Phase::Measure, (k + 1) as f64 * dt);
            }
        }
    }
    let wall_s = t_loop.elapsed().as_secs_f64();
    let measured_s = world.time_s() - t_meas;

    let st = profile.shoulder_toe();
    let torque = stats.mean_nm();
    let dissipated = totals.dissipated_j();
    let parts = [
        totals.normal_j.iter().sum::<f64>(),
        totals.tangential_j.iter().sum::<f64>(),
        totals.rolling_j.iter().sum::<f64>(),
    ];
    let share = parts.map(|p| {
        if dissipated != 0.0 {
            p / dissipated
        } else {
            0.0
        }
    });
    let ball_mass: f64 = classes.iter().map(|c| c.count as f64 * c.mass_kg).sum();
    let solid: f64 = classes
        .iter()
        .map(|c| c.count as f64 * PI / 6.0 * c.diameter_m.powi(3))
        .sum();
    let (limit, _) = case.stability_limit_s();
    let steps_per_fastest_contact = fastest_contact_s(case) / dt;
    let w = world.params();
    let summary = RunSummary {
        title: case.title.clone(),
        power_w: torque * omega,
        torque_nm: torque,
        torque_std_nm: stats.interval_std_nm(),
        torque_step_std_nm: stats.step_std_nm(),
        torque_drift: (halves[1].mean_nm() - halves[0].mean_nm()) / torque,
        shoulder_deg: st.map(|s| s.shoulder_deg),
        toe_deg: st.map(|s| s.toe_deg),
        angle_sensitivity: layers
            .iter()
            .enumerate()
            .map(|(k, l)| {
                let a = l.shoulder_toe();
                LayerAngles {
                    layer_diameters: k as u32 + 1,
                    shoulder_deg: a.map(|x| x.shoulder_deg),
                    toe_deg: a.map(|x| x.toe_deg),
                }
            })
            .collect(),
        charge_inclination_deg: incl_sum / incl_n.max(1) as f64,
        balls: n,
        size_classes: classes.clone(),
        ball_mass_kg: ball_mass,
        filling_j: filling_of(solid, case.geometry.mill_volume_m3()),
        rpm: case.rpm(),
        critical_speed_rpm: case.geometry.critical_speed_rpm(),
        critical_speed_diameter_m: case.geometry.critical_speed_diameter_m(),
        speed_fraction_critical: case.rpm() / case.geometry.critical_speed_rpm(),
        dt_s: w.dt_s,
        dt_fraction_rayleigh: match case.time_step {
            TimeStep::FractionRayleigh(f) => f,
            TimeStep::Seconds(s) => s / case.rayleigh_time_s(),
        },
        rayleigh_time_s: case.rayleigh_time_s(),
        stability_limit_s: limit,
        steps_per_fastest_contact,
        shear_modulus_scale: case.shear_modulus_scale,
        youngs_modulus_ball_pa: case.ball_material().youngs_modulus_pa,
        youngs_modulus_wall_pa: case.wall_material().youngs_modulus_pa,
        ball_ball: case.ball_ball,
        ball_wall: case.ball_wall,
        seed: case.seed,
        simulated_s: world.time_s(),
        settle_s: settle_steps as f64 * dt,
        settle_kinetic_energy_j: settle_ke,
        warmup_revolutions,
        steady_state_detected: steady,
        revolutions: meas_steps as f64 / steps_per_rev,
        measured_s,
        steps: world.steps(),
        wall_s,
        setup_s,
        cpu_s: None,
        particle_steps_per_s: n as f64 * world.steps() as f64 / wall_s,
        threads: rayon::current_num_threads(),
        neighbour_rebuilds: world.neighbour_list().rebuilds,
        resorts: world.neighbour_list().sorts,
        mean_ball_contacts: sum_bc / meas_steps as f64,
        mean_wall_contacts: sum_wc / meas_steps as f64,
        mean_listed_pairs: sum_lp / meas_steps as f64,
        dropped_wall_contacts: world.dropped_wall_contacts(),
        events: EventSummary {
            count: totals.count,
            rate_per_s: totals.count.iter().sum::<u64>() as f64 / measured_s,
            dissipation_w: dissipated / measured_s,
            dissipation_share_normal_tangential_rolling: share,
        },
        stage_times: world.stage_times(),
    };
    let charge_profile = profile
        .occupancy()
        .iter()
        .enumerate()
        .map(|(k, &f)| (k as f64 + 0.5, f))
        .collect();
    Ok(RunOutput {
        summary,
        samples,
        charge_profile,
        snapshot: ChargeSnapshot::of(&world),
    })
}

/// Duration of the shortest Hertz contact (smallest ball, ball-ball or ball-wall) at
/// the largest expected impact speed \[s\].
pub fn fastest_contact_s(case: &DemCase) -> f64 {
    let b = case.ball_material();
    let w = case.wall_material();
    let v = case.max_impact_speed_m_s();
    let mut t = f64::INFINITY;
    for &(d, _) in &case.sizes {
        let m = super::material::sphere_mass_kg(d, b.density_kg_m3);
        t = t
            .min(hertz_contact_duration_s(
                m / 2.0,
                d / 4.0,
                effective_youngs_modulus(&b, &b),
                v,
            ))
            .min(hertz_contact_duration_s(
                m,
                d / 2.0,
                effective_youngs_modulus(&b, &w),
                v,
            ));
    }
    t
}
