//! # General integrator for batch grinding balances
//!
//! Solves any [`GrindingKinetics`] (rates depending on time or state) at requested output
//! times. Two methods:
//!
//! - **Explicit**: Dormand-Prince 5(4) from `ode_solvers`, run segment by segment between
//!   output times with sparse output, so every reported state is a true step end (the
//!   crate's dense output extrapolates the last point and drops times that are not
//!   multiples of its increment). Stiffness detection is kept on and reported as
//!   [`SolveError::Stiff`].
//! - **Implicit**: the L-stable, linearly implicit Rosenbrock method ROS2 (order 2, W-method,
//!   embedded first-order error estimate) with the model's Jacobian. Slower per unit of
//!   accuracy, but unconditionally stable: for rates that span many orders of magnitude.
//!
//! [`Integrator::Auto`] runs the explicit method with stiffness detection; if it reports
//! stiffness it reruns it with detection off (accurate, with steps limited by stability,
//! fine for the mild stiffness of grinding, where `max S * t` rarely exceeds 1e4), and only
//! if that exceeds the step budget falls back to the implicit method, with tolerances no
//! tighter than [`IMPLICIT_MIN_TOLERANCE`] (an order-2 method cannot reach 1e-11 in
//! reasonable time). The returned [`IntegrationStats`] says which ran.
//!
//! ## References
//! - Dormand, J.R., Prince, P.J. (1980). A family of embedded Runge-Kutta formulae.
//!   J. Comput. Appl. Math. 6, 19-26.
//! - Verwer, J.G., Spee, E.J., Blom, J.G., Hundsdorfer, W. (1999). A second-order
//!   Rosenbrock method applied to photochemical dispersion problems. SIAM J. Sci. Comput.
//!   20, 1456-1480.

use crate::error::SolveError;
use crate::pbm::batch::check_times;
use crate::pbm::kinetics::GrindingKinetics;
use nalgebra::{DMatrix, DVector};
use ode_solvers::dop_shared::{IntegrationError, OutputType, System};
use ode_solvers::Dopri5;

/// Tightest relative tolerance the Auto mode asks of the order-2 implicit fallback.
pub const IMPLICIT_MIN_TOLERANCE: f64 = 1e-7;

/// Which method integrates the balance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Explicit Dormand-Prince 5(4); stiffness is an error.
    Explicit,
    /// Implicit Rosenbrock ROS2.
    Implicit,
    /// Explicit, falling back to implicit when stiffness is detected.
    #[default]
    Auto,
}

/// Tolerances and limits of the integrator. Defaults are tight enough that the explicit
/// method matches the exact linear solution to about 1e-10 on fractions of 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorSettings {
    /// Method.
    pub method: Integrator,
    /// Relative tolerance per step.
    pub relative_tolerance: f64,
    /// Absolute tolerance per step (state units; fractions of 1 for normalised PSDs).
    pub absolute_tolerance: f64,
    /// Maximum number of steps per output interval.
    pub max_steps: u32,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        Self {
            method: Integrator::Auto,
            relative_tolerance: 1e-11,
            absolute_tolerance: 1e-13,
            max_steps: 200_000,
        }
    }
}

/// What the integrator did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IntegrationStats {
    /// Accepted steps.
    pub accepted_steps: u64,
    /// Rejected steps.
    pub rejected_steps: u64,
    /// Right-hand-side evaluations.
    pub evaluations: u64,
    /// Whether the implicit method produced the result.
    pub implicit: bool,
    /// Whether the explicit method detected stiffness first (Auto mode).
    pub stiffness_detected: bool,
}

/// States at the requested times and how they were computed.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Output times \[min\].
    pub times_min: Vec<f64>,
    /// State at each output time.
    pub states: Vec<Vec<f64>>,
    /// Integration statistics.
    pub stats: IntegrationStats,
}

/// Integrates `kinetics` from `initial` (at t = 0) and returns the state at each of
/// `times_min` (non-negative, non-decreasing).
pub fn integrate(
    kinetics: &dyn GrindingKinetics,
    initial: &[f64],
    times_min: &[f64],
    settings: &IntegratorSettings,
) -> Result<Trajectory, SolveError> {
    check_times(times_min)?;
    if initial.len() != kinetics.n_states() {
        return Err(crate::error::ModelError::Dimension(format!(
            "initial state of {} entries for a model of {} states",
            initial.len(),
            kinetics.n_states()
        ))
        .into());
    }
    if let Some(v) = initial.iter().find(|v| !v.is_finite()) {
        return Err(crate::error::ModelError::Psd(format!("initial state holds {v}")).into());
    }
    match settings.method {
        Integrator::Explicit => explicit(kinetics, initial, times_min, settings, true),
        Integrator::Implicit => implicit(kinetics, initial, times_min, settings),
        Integrator::Auto => match explicit(kinetics, initial, times_min, settings, true) {
            Err(SolveError::Stiff { .. }) => {
                let mut t = match explicit(kinetics, initial, times_min, settings, false) {
                    Err(SolveError::Integration { .. }) => {
                        let relaxed = IntegratorSettings {
                            relative_tolerance: settings
                                .relative_tolerance
                                .max(IMPLICIT_MIN_TOLERANCE),
                            absolute_tolerance: settings
                                .absolute_tolerance
                                .max(IMPLICIT_MIN_TOLERANCE * 1e-2),
                            ..*settings
                        };
                        implicit(kinetics, initial, times_min, &relaxed)?
                    }
                    other => other?,
                };
                t.stats.stiffness_detected = true;
                Ok(t)
            }
            other => other,
        },
    }
}

struct OdeAdapter<'a>(&'a dyn GrindingKinetics);

impl System<f64, DVector<f64>> for OdeAdapter<'_> {
    fn system(&self, t: f64, y: &DVector<f64>, dy: &mut DVector<f64>) {
        self.0.rates_of_change(t, y.as_slice(), dy.as_mut_slice());
    }
}

fn explicit(
    kinetics: &dyn GrindingKinetics,
    initial: &[f64],
    times_min: &[f64],
    settings: &IntegratorSettings,
    detect_stiffness: bool,
) -> Result<Trajectory, SolveError> {
    let mut stats = IntegrationStats::default();
    let mut states = Vec::with_capacity(times_min.len());
    let mut y = DVector::from_column_slice(initial);
    let mut t = 0.0;
    for &t_out in times_min {
        if t_out > t {
            let mut solver = Dopri5::from_param(
                OdeAdapter(kinetics),
                t,
                t_out,
                t_out - t, // dx: unused with sparse output, but never 0
                y.clone(),
                settings.relative_tolerance,
                settings.absolute_tolerance,
                0.9,
                0.04,
                0.2,
                10.0,
                t_out - t,
                0.0,
                settings.max_steps,
                if detect_stiffness { 1000 } else { u32::MAX },
                OutputType::Sparse,
            );
            let s = solver.integrate().map_err(|e| match e {
                IntegrationError::StiffnessDetected { x } => SolveError::Stiff { time_min: x },
                IntegrationError::MaxNumStepReached { x, n_step } => SolveError::Integration {
                    time_min: x,
                    steps: n_step,
                    reason: "maximum number of steps reached".into(),
                },
                IntegrationError::StepSizeUnderflow { x } => SolveError::Integration {
                    time_min: x,
                    steps: 0,
                    reason: "step size underflow".into(),
                },
            })?;
            stats.accepted_steps += u64::from(s.accepted_steps);
            stats.rejected_steps += u64::from(s.rejected_steps);
            stats.evaluations += u64::from(s.num_eval);
            let last = solver
                .y_out()
                .last()
                .ok_or_else(|| SolveError::Integration {
                    time_min: t,
                    steps: 0,
                    reason: "no output".into(),
                })?;
            let reached = *solver.x_out().last().unwrap_or(&t);
            if (reached - t_out).abs() > 1e-9 * t_out.max(1.0) {
                return Err(SolveError::Integration {
                    time_min: reached,
                    steps: s.accepted_steps,
                    reason: format!("stopped before the output time {t_out} min"),
                });
            }
            y = last.clone();
            t = t_out;
        }
        states.push(y.iter().copied().collect());
    }
    Ok(Trajectory {
        times_min: times_min.to_vec(),
        states,
        stats,
    })
}

/// ROS2 with step control on the weighted RMS of the embedded error estimate.
fn implicit(
    kinetics: &dyn GrindingKinetics,
    initial: &[f64],
    times_min: &[f64],
    settings: &IntegratorSettings,
) -> Result<Trajectory, SolveError> {
    let n = kinetics.n_states();
    let gamma = 1.0 + std::f64::consts::FRAC_1_SQRT_2;
    let mut stats = IntegrationStats {
        implicit: true,
        ..Default::default()
    };
    let mut states = Vec::with_capacity(times_min.len());
    let mut y = initial.to_vec();
    let mut t = 0.0;
    let mut jac = DMatrix::zeros(n, n);
    let mut f0 = vec![0.0; n];
    let mut f1 = vec![0.0; n];
    let mut y1 = vec![0.0; n];
    let mut h: f64 = 1e-3;
    for &t_out in times_min {
        let mut steps = 0u32;
        while t < t_out {
            if steps >= settings.max_steps {
                return Err(SolveError::Integration {
                    time_min: t,
                    steps,
                    reason: "maximum number of implicit steps reached".into(),
                });
            }
            let h_step = h.min(t_out - t);
            kinetics.rates_of_change(t, &y, &mut f0);
            kinetics.jacobian(t, &y, &mut jac);
            stats.evaluations += 1;
            let w = DMatrix::identity(n, n) - &jac * (gamma * h_step);
            let lu = w.lu();
            let k1 = lu
                .solve(&DVector::from_column_slice(&f0))
                .ok_or_else(|| singular(t, steps))?;
            for i in 0..n {
                y1[i] = y[i] + h_step * k1[i];
            }
            kinetics.rates_of_change(t + h_step, &y1, &mut f1);
            stats.evaluations += 1;
            let rhs2 = DVector::from_fn(n, |i, _| f1[i] - 2.0 * k1[i]);
            let k2 = lu.solve(&rhs2).ok_or_else(|| singular(t, steps))?;
            let mut err = 0.0;
            for i in 0..n {
                let y_new = y[i] + h_step * (1.5 * k1[i] + 0.5 * k2[i]);
                y1[i] = y_new;
                let e = 0.5 * h_step * (k1[i] + k2[i]);
                let scale = settings.absolute_tolerance
                    + settings.relative_tolerance * y[i].abs().max(y_new.abs());
                err += (e / scale).powi(2);
            }
            let err = (err / n as f64).sqrt();
            steps += 1;
            if err <= 1.0 {
                y.copy_from_slice(&y1);
                t += h_step;
                stats.accepted_steps += 1;
            } else {
                stats.rejected_steps += 1;
            }
            let factor = if err > 0.0 { 0.8 * err.powf(-0.5) } else { 5.0 };
            h = h_step * factor.clamp(0.2, 5.0);
            if h < 1e-14 * t_out.max(1.0) {
                return Err(SolveError::Integration {
                    time_min: t,
                    steps,
                    reason: "implicit step size underflow".into(),
                });
            }
        }
        states.push(y.clone());
    }
    Ok(Trajectory {
        times_min: times_min.to_vec(),
        states,
        stats,
    })
}

fn singular(t: f64, steps: u32) -> SolveError {
    SolveError::Integration {
        time_min: t,
        steps,
        reason: "singular iteration matrix".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::batch::BatchGrinding;
    use crate::pbm::breakage::AustinBreakage;
    use crate::pbm::kinetics::{ConstantRates, VariableRateGrinding};
    use crate::pbm::selection::{AustinSelection, SelectionFunction, SizeConvention};
    use crate::sizes::SizeClasses;

    fn linear() -> (SizeClasses, BatchGrinding, Vec<f64>) {
        let c = SizeClasses::new(crate::sizes::sqrt2_series(3.35, 0.106)).unwrap();
        let m = BatchGrinding::from_functions(
            &c,
            &SelectionFunction::Austin {
                params: AustinSelection::with_maximum(0.9, 1.1, 2.5, 3.0),
                convention: SizeConvention::UpperSize,
            },
            &crate::pbm::breakage::BreakageFunction::Austin(AustinBreakage::normalisable(
                0.7, 0.85, 5.0,
            )),
        )
        .unwrap();
        let mut feed = vec![0.0; c.n_classes()];
        feed[0] = 1.0;
        (c, m, feed)
    }

    #[test]
    fn explicit_matches_exact_solution() {
        let (_, m, feed) = linear();
        let times = [0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0];
        let exact = m.solve(&feed, &times).unwrap();
        let settings = IntegratorSettings {
            method: Integrator::Explicit,
            ..Default::default()
        };
        let t = integrate(&m, &feed, &times, &settings).unwrap();
        assert!(!t.stats.implicit);
        for (a, b) in t.states.iter().zip(&exact) {
            assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-9, "{x} vs {y}");
            }
        }
    }

    #[test]
    fn implicit_matches_exact_solution_and_conserves_mass() {
        let (_, m, feed) = linear();
        let times = [1.0, 5.0];
        let exact = m.solve(&feed, &times).unwrap();
        let settings = IntegratorSettings {
            method: Integrator::Implicit,
            relative_tolerance: 1e-9,
            absolute_tolerance: 1e-11,
            ..Default::default()
        };
        let variable = VariableRateGrinding::new(
            m.breakage().clone(),
            ConstantRates(m.selection_rates().to_vec()),
        );
        for kin in [&m as &dyn GrindingKinetics, &variable] {
            let t = integrate(kin, &feed, &times, &settings).unwrap();
            assert!(t.stats.implicit);
            for (a, b) in t.states.iter().zip(&exact) {
                assert!(
                    (a.iter().sum::<f64>() - 1.0).abs() < 1e-12,
                    "mass {}",
                    a.iter().sum::<f64>()
                );
                for (x, y) in a.iter().zip(b) {
                    assert!((x - y).abs() < 1e-7, "{x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn stiffness_is_reported_and_auto_falls_back() {
        let c = SizeClasses::new(vec![2.0, 1.0, 0.5]).unwrap();
        let b = AustinBreakage::normalisable(0.5, 1.0, 4.0)
            .matrix(&c)
            .unwrap();
        let m = BatchGrinding::new(vec![1e5, 1.0, 0.3, 0.0], b).unwrap();
        let feed = [1.0, 0.0, 0.0, 0.0];
        let explicit = IntegratorSettings {
            method: Integrator::Explicit,
            ..Default::default()
        };
        let err = integrate(&m, &feed, &[30.0], &explicit).unwrap_err();
        assert!(matches!(err, SolveError::Stiff { .. }), "{err}");
        assert!(err.to_string().contains("stiff"));
        let auto = IntegratorSettings {
            relative_tolerance: 1e-8,
            absolute_tolerance: 1e-10,
            ..Default::default()
        };
        let t = integrate(&m, &feed, &[30.0], &auto).unwrap();
        assert!(t.stats.stiffness_detected && t.stats.implicit);
        let exact = m.solve(&feed, &[30.0]).unwrap();
        for (x, y) in t.states[0].iter().zip(&exact[0]) {
            assert!((x - y).abs() < 1e-6, "{x} vs {y}");
        }
    }

    #[test]
    fn output_at_time_zero_and_repeated_times() {
        let (_, m, feed) = linear();
        let t = integrate(
            &m,
            &feed,
            &[0.0, 0.0, 1.0, 1.0],
            &IntegratorSettings::default(),
        )
        .unwrap();
        assert_eq!(t.states[0], feed);
        assert_eq!(t.states[2], t.states[3]);
    }
}
