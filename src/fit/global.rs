//! # A global search phase before Levenberg-Marquardt
//!
//! Multi-start Levenberg-Marquardt ([`Fitter`]) finds the minimum of the basin each start
//! lies in. Where the objective has a false valley that the starts fall into (a weak
//! share of a strength distribution traded against its rate ratio, a parameter that
//! loses its effect at a bound and lets the fit drift there) every start can end in the
//! same wrong place. A [`GlobalSearch`] explores the whole search box first, with a
//! derivative-free solver of `argmin` run through its `Executor`, and hands the best few
//! distinct points it saw to Levenberg-Marquardt, which polishes them together with the
//! usual starts. The outcome is never worse than multi-start LM alone: the usual starts
//! are still there.
//!
//! - The search runs in the fitter's internal coordinates (log and logistic transforms,
//!   [`crate::fit::params`]), over the box spanned by every free parameter's start range
//!   widened [`SEARCH_BOX_SCALE`] times about its centre, so every trial point respects
//!   the bounds and positive quantities are searched on a log scale. The cost is the
//!   least-squares objective `sum r^2`; a point that cannot be evaluated costs what
//!   Levenberg-Marquardt would see there (every residual at [`PENALTY`]).
//! - [`GlobalMethod::ParticleSwarm`]: argmin's particle swarm over the box, seeded
//!   ([`GlobalSearch::seed`], a xoshiro256++ stream of the `rand` version argmin uses),
//!   so a run is reproducible; the swarm's evaluations run in parallel (rayon) when the
//!   fitter is parallel, which does not change the result.
//! - [`GlobalMethod::NelderMead`]: argmin's Nelder-Mead simplex from a Halton spread of
//!   starts (deterministic), each run to its iteration budget or until the simplex's
//!   costs agree.
//!
//! Progress: an `argmin` observer (`argmin::core::observers::Observe`) reads the solver state
//! after every iteration and passes the count on to the caller's [`Observer`] (a progress
//! bar in the binary), as [`FitProgress`] with [`FitStage::GlobalSearch`]. The library
//! never prints.
//!
//! ## References
//! - Zambrano-Bigiarini, M., Clerc, M., Rojas, R. (2013). Standard particle swarm
//!   optimisation 2011 at CEC-2013: a baseline for future PSO improvements. IEEE Congress
//!   on Evolutionary Computation, 2337-2344 (the swarm argmin implements).
//! - Nelder, J.A., Mead, R. (1965). A simplex method for function minimization. The
//!   Computer Journal 7, 308-313.

use crate::fit::lsq::{
    evaluate, FitOutcome, FitProgress, FitStage, Fitter, LeastSquares, Observer, PENALTY,
};
use crate::fit::params::ParameterLayout;
use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{CostFunction, Error as ArgminError, Executor, State, KV};
use argmin::solver::neldermead::NelderMead;
use argmin::solver::particleswarm::ParticleSwarm;
use nalgebra::DVector;
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// The search box spans each free parameter's start range (in internal coordinates)
/// widened this many times about its centre: an optimum somewhat outside the range the
/// starts are drawn from still lies inside the box (for a rate with start range 0.2-4
/// 1/min, the box is 0.045-18 1/min).
pub const SEARCH_BOX_SCALE: f64 = 2.0;

/// Two points of the global phase count as distinct, and are both polished, when they
/// differ by more than this share of the box's width in some internal coordinate.
pub const DISTINCT_SHARE: f64 = 0.05;

/// Edge of a Nelder-Mead start simplex along each axis, as a share of the box's width.
pub const SIMPLEX_SHARE: f64 = 0.1;

/// A Nelder-Mead run stops before its iteration budget when the standard deviation of the
/// costs at its simplex's vertices falls below this (in squared residual units: the
/// simplex has collapsed onto a minimum far more precisely than a global phase needs).
pub const SIMPLEX_SD_TOLERANCE: f64 = 1e-12;

/// Which derivative-free solver runs the global phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GlobalMethod {
    /// No global phase: multi-start Levenberg-Marquardt alone (the default).
    #[default]
    None,
    /// argmin's particle swarm over the search box.
    ParticleSwarm,
    /// argmin's Nelder-Mead from a Halton spread of starts.
    NelderMead,
}

impl GlobalMethod {
    /// A short description for reports.
    pub fn describe(self) -> &'static str {
        match self {
            GlobalMethod::None => "none",
            GlobalMethod::ParticleSwarm => "particle swarm",
            GlobalMethod::NelderMead => "Nelder-Mead from many starts",
        }
    }
}

/// The global search phase of a fit (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalSearch {
    /// Solver, or [`GlobalMethod::None`] for none.
    pub method: GlobalMethod,
    /// Particles of the swarm, or Nelder-Mead starts.
    pub population: usize,
    /// Iterations of the swarm, or of each Nelder-Mead run.
    pub max_iterations: u64,
    /// Best distinct points of the global phase polished by Levenberg-Marquardt.
    pub polish: usize,
    /// Seed of the swarm's random numbers (the same seed gives the same fit).
    pub seed: u64,
}

impl Default for GlobalSearch {
    fn default() -> Self {
        Self::none()
    }
}

impl GlobalSearch {
    /// No global phase: [`GlobalSearch::fit`] is exactly [`Fitter::fit`].
    pub fn none() -> Self {
        Self {
            method: GlobalMethod::None,
            population: 0,
            max_iterations: 0,
            polish: 0,
            seed: 0,
        }
    }

    /// A particle swarm of 32 particles for 40 iterations, its best 3 distinct points
    /// polished.
    pub fn particle_swarm() -> Self {
        Self {
            method: GlobalMethod::ParticleSwarm,
            population: 32,
            max_iterations: 40,
            polish: 3,
            seed: 20_240_917,
        }
    }

    /// Nelder-Mead from 8 starts, 150 iterations each, the best 3 distinct end points
    /// polished.
    pub fn nelder_mead() -> Self {
        Self {
            method: GlobalMethod::NelderMead,
            population: 8,
            max_iterations: 150,
            polish: 3,
            seed: 0,
        }
    }

    /// The settings of `method` ([`GlobalSearch::none`], [`GlobalSearch::particle_swarm`]
    /// or [`GlobalSearch::nelder_mead`]).
    pub fn of(method: GlobalMethod) -> Self {
        match method {
            GlobalMethod::None => Self::none(),
            GlobalMethod::ParticleSwarm => Self::particle_swarm(),
            GlobalMethod::NelderMead => Self::nelder_mead(),
        }
    }

    /// The global phase to switch on where multi-start LM is not enough: Nelder-Mead
    /// from many starts. On the false valleys of the suite's multi-modal test both
    /// solvers reach the optimum every time, the swarm with some 10 % fewer evaluations;
    /// but Nelder-Mead's end points are nearly minima already (a few times the optimum's
    /// sum of squares, against hundreds of times for the swarm's best points after its
    /// budget), so the polishing Levenberg-Marquardt converges where it otherwise runs
    /// out of evaluations (the fines-cushioning refit of the bundled malachite diagnosis
    /// converges with it and stops at the budget with the swarm or with LM alone), and it
    /// needs no random numbers at all.
    pub fn recommended() -> Self {
        Self::nelder_mead()
    }

    /// Whether a global phase runs.
    pub fn enabled(&self) -> bool {
        self.method != GlobalMethod::None && self.population > 0 && self.max_iterations > 0
    }

    /// Minimises `problem` over the free parameters of `layout`: the global phase, then
    /// `fitter`'s multi-start Levenberg-Marquardt from `starts` (empty means the layout's
    /// defaults), its spread starts and the global phase's best distinct points. Without
    /// a global phase (or free parameters) this is exactly [`Fitter::fit`].
    pub fn fit<P: LeastSquares>(
        &self,
        fitter: &Fitter,
        problem: &P,
        layout: &ParameterLayout,
        starts: &[Vec<f64>],
        observer: Option<Observer<'_>>,
    ) -> FitOutcome {
        if !self.enabled() || layout.n_free() == 0 {
            return fitter.fit(problem, layout, starts, observer);
        }
        let base = starts
            .first()
            .cloned()
            .unwrap_or_else(|| layout.default_values());
        let phase = self.search(fitter, problem, layout, &base, observer);
        let mut all: Vec<Vec<f64>> = if starts.is_empty() {
            vec![layout.default_values()]
        } else {
            starts.to_vec()
        };
        all.extend(phase.points);
        let mut outcome = fitter.fit(problem, layout, &all, observer);
        outcome.global = Some(phase.report);
        outcome
    }

    /// The global phase alone: its report and the natural vectors of its best distinct
    /// points (fixed parameters from `base`).
    fn search<P: LeastSquares>(
        &self,
        fitter: &Fitter,
        problem: &P,
        layout: &ParameterLayout,
        base: &[f64],
        observer: Option<Observer<'_>>,
    ) -> GlobalPhase {
        let bounds = SearchBox::of(layout);
        let total = match self.method {
            GlobalMethod::NelderMead => self.max_iterations * self.population as u64,
            _ => self.max_iterations,
        };
        let cost = Cost {
            problem,
            layout,
            base: base.to_vec(),
            workspaces: Mutex::new(Vec::new()),
            evaluations: AtomicUsize::new(0),
            failures: AtomicUsize::new(0),
            parallel: fitter.parallel,
            archive: None,
            progress: Progress {
                relay: Relay::default(),
                observer,
                total,
                reported: Mutex::new(0),
            },
        };
        let found = match self.method {
            GlobalMethod::ParticleSwarm => self.swarm(cost, &bounds),
            GlobalMethod::NelderMead => self.simplex_runs(cost, &bounds, layout, fitter),
            GlobalMethod::None => Found::default(),
        };
        let best_ssr = found
            .candidates
            .iter()
            .map(|c| c.1)
            .fold(f64::INFINITY, f64::min);
        let points: Vec<Vec<f64>> = bounds
            .distinct_best(found.candidates, self.polish)
            .iter()
            .map(|theta| {
                let mut v = base.to_vec();
                layout.natural_into(theta, base, &mut v);
                v
            })
            .collect();
        GlobalPhase {
            report: GlobalReport {
                method: self.method,
                iterations: found.iterations,
                evaluations: found.evaluations,
                failed_evaluations: found.failures,
                best_ssr,
                polished: points.len(),
            },
            points,
        }
    }

    /// argmin's particle swarm over `bounds`: every point it evaluates is a candidate.
    fn swarm<P: LeastSquares>(&self, mut cost: Cost<'_, '_, P>, bounds: &SearchBox) -> Found {
        cost.archive = Some(Mutex::new(Vec::new()));
        let relay = cost.progress.relay.clone();
        let solver = ParticleSwarm::new(
            (
                DVector::from_vec(bounds.lo.clone()),
                DVector::from_vec(bounds.hi.clone()),
            ),
            self.population,
        )
        .with_rng_generator(Xoshiro256PlusPlus::seed_from_u64(self.seed));
        let Ok(result) = Executor::new(cost, solver)
            .configure(|state| state.max_iters(self.max_iterations))
            .add_observer(relay, ObserverMode::Always)
            .run()
        else {
            // The cost never fails and the box is valid, so this does not happen; the
            // Levenberg-Marquardt starts run all the same.
            return Found::default();
        };
        let iterations = result.state().get_iter();
        let Some(cost) = result.problem.problem else {
            return Found::default();
        };
        Found {
            iterations,
            evaluations: cost.evaluations.into_inner(),
            failures: cost.failures.into_inner(),
            candidates: cost
                .archive
                .map(|a| a.into_inner().unwrap_or_default())
                .unwrap_or_default(),
        }
    }

    /// argmin's Nelder-Mead from a Halton spread of starts (after the fitter's own spread
    /// starts, so they differ): the end point of every run is a candidate.
    fn simplex_runs<P: LeastSquares>(
        &self,
        cost: Cost<'_, '_, P>,
        bounds: &SearchBox,
        layout: &ParameterLayout,
        fitter: &Fitter,
    ) -> Found {
        let starts: Vec<Vec<f64>> = layout
            .spread_starts(self.population, fitter.spread_starts)
            .iter()
            .map(|v| layout.internal(v))
            .collect();
        let run = |theta0: &Vec<f64>| -> Option<(Vec<f64>, f64, u64)> {
            let solver = NelderMead::new(bounds.simplex(theta0))
                .with_sd_tolerance(SIMPLEX_SD_TOLERANCE)
                .ok()?;
            let result = Executor::new(Shared(&cost), solver)
                .configure(|state| state.max_iters(self.max_iterations))
                .add_observer(cost.progress.relay.clone(), ObserverMode::Always)
                .run()
                .ok()?;
            let state = result.state();
            let end = state.get_best_param()?.as_slice().to_vec();
            Some((end, state.get_best_cost(), state.get_iter()))
        };
        let ends: Vec<(Vec<f64>, f64, u64)> = if fitter.parallel {
            starts.par_iter().filter_map(run).collect()
        } else {
            starts.iter().filter_map(run).collect()
        };
        Found {
            iterations: ends.iter().map(|e| e.2).sum(),
            evaluations: cost.evaluations.load(Ordering::Relaxed),
            failures: cost.failures.load(Ordering::Relaxed),
            candidates: ends.into_iter().map(|e| (e.0, e.1)).collect(),
        }
    }
}

/// A point of the global phase: internal coordinates of the free parameters, and its
/// sum of squares.
type Candidate = (Vec<f64>, f64);

/// What a search found.
#[derive(Default)]
struct Found {
    /// Iterations run (summed over Nelder-Mead runs).
    iterations: u64,
    /// Objective evaluations.
    evaluations: usize,
    /// Evaluations that failed.
    failures: usize,
    /// Candidate points: internal coordinates and cost.
    candidates: Vec<Candidate>,
}

/// What the global phase did, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GlobalReport {
    /// Solver.
    pub method: GlobalMethod,
    /// Iterations run (over all Nelder-Mead runs).
    pub iterations: u64,
    /// Objective evaluations.
    pub evaluations: usize,
    /// Evaluations that failed (costed at the penalty).
    pub failed_evaluations: usize,
    /// Best sum of squared residuals the global phase reached, before polishing.
    pub best_ssr: f64,
    /// Points handed to Levenberg-Marquardt.
    pub polished: usize,
}

struct GlobalPhase {
    report: GlobalReport,
    points: Vec<Vec<f64>>,
}

/// The search box in internal coordinates, free parameters in layout order.
struct SearchBox {
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl SearchBox {
    fn of(layout: &ParameterLayout) -> Self {
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        for &k in layout.free() {
            let p = &layout.parameters()[k];
            let a = p.transform.to_internal(p.start_range.0);
            let b = p.transform.to_internal(p.start_range.1);
            let (centre, half) = (0.5 * (a + b), 0.5 * (b - a).abs() * SEARCH_BOX_SCALE);
            // A start range of one point still gets a box (a unit in internal coordinates).
            let half = if half > 0.0 { half } else { 0.5 };
            lo.push(centre - half);
            hi.push(centre + half);
        }
        Self { lo, hi }
    }

    fn width(&self, d: usize) -> f64 {
        self.hi[d] - self.lo[d]
    }

    /// A start simplex at `theta0`: it and one vertex a [`SIMPLEX_SHARE`] of the box
    /// along each axis (towards the box's inside).
    fn simplex(&self, theta0: &[f64]) -> Vec<DVector<f64>> {
        let mut simplex = vec![DVector::from_column_slice(theta0)];
        for d in 0..theta0.len() {
            let mut v = theta0.to_vec();
            let step = SIMPLEX_SHARE * self.width(d);
            v[d] += if v[d] + step <= self.hi[d] {
                step
            } else {
                -step
            };
            simplex.push(DVector::from_vec(v));
        }
        simplex
    }

    /// The `n` best of `points` (lowest cost first; ties by coordinates, so the choice
    /// does not depend on the order the points arrived in) that are pairwise distinct by
    /// [`DISTINCT_SHARE`].
    fn distinct_best(&self, mut points: Vec<Candidate>, n: usize) -> Vec<Vec<f64>> {
        points.retain(|p| p.1.is_finite());
        points.sort_by(|a, b| {
            a.1.total_cmp(&b.1).then_with(|| {
                a.0.iter()
                    .zip(&b.0)
                    .map(|(x, y)| x.total_cmp(y))
                    .find(|o| o.is_ne())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
        });
        let mut chosen: Vec<Vec<f64>> = Vec::new();
        for (theta, _) in points {
            if chosen.len() >= n {
                break;
            }
            let distinct = chosen.iter().all(|c| {
                (0..theta.len()).any(|d| (theta[d] - c[d]).abs() > DISTINCT_SHARE * self.width(d))
            });
            if distinct {
                chosen.push(theta);
            }
        }
        chosen
    }
}

/// The least-squares objective as an argmin cost of the internal coordinates.
struct Cost<'a, 'o, P: LeastSquares> {
    problem: &'a P,
    layout: &'a ParameterLayout,
    base: Vec<f64>,
    /// Workspaces returned after use, one per concurrent evaluation at most.
    workspaces: Mutex<Vec<P::Workspace>>,
    evaluations: AtomicUsize,
    failures: AtomicUsize,
    parallel: bool,
    /// Every evaluated point and its cost, when kept (the swarm's candidates).
    archive: Option<Mutex<Vec<Candidate>>>,
    progress: Progress<'o>,
}

impl<P: LeastSquares> Cost<'_, '_, P> {
    /// `sum r^2` at internal coordinates `theta`, the penalty where it cannot be
    /// evaluated.
    fn ssr(&self, theta: &[f64]) -> f64 {
        self.progress.report();
        let mut values = self.base.clone();
        self.layout.natural_into(theta, &self.base, &mut values);
        let pooled = self.workspaces.lock().ok().and_then(|mut w| w.pop());
        let mut ws = pooled.unwrap_or_else(|| self.problem.workspace());
        let mut r = vec![0.0; self.problem.n_residuals()];
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        let ssr = match evaluate(self.problem, &values, &mut ws, &mut r) {
            Ok(()) => r.iter().map(|x| x * x).sum::<f64>(),
            Err(_) => f64::NAN,
        };
        if let Ok(mut pool) = self.workspaces.lock() {
            pool.push(ws);
        }
        let ssr = if ssr.is_finite() {
            ssr
        } else {
            self.failures.fetch_add(1, Ordering::Relaxed);
            r.len() as f64 * PENALTY * PENALTY
        };
        if let Some(Ok(mut archive)) = self.archive.as_ref().map(|a| a.lock()) {
            archive.push((theta.to_vec(), ssr));
        }
        ssr
    }
}

impl<P: LeastSquares> CostFunction for Cost<'_, '_, P> {
    type Param = DVector<f64>;
    type Output = f64;

    fn cost(&self, theta: &DVector<f64>) -> Result<f64, ArgminError> {
        Ok(self.ssr(theta.as_slice()))
    }

    /// The swarm's evaluations of one iteration run in parallel (rayon) when the fitter
    /// does; the result is the same either way.
    fn parallelize(&self) -> bool {
        self.parallel
    }
}

/// One [`Cost`] shared by several Nelder-Mead runs.
struct Shared<'c, 'a, 'o, P: LeastSquares>(&'c Cost<'a, 'o, P>);

impl<P: LeastSquares> CostFunction for Shared<'_, '_, '_, P> {
    type Param = DVector<f64>;
    type Output = f64;

    fn cost(&self, theta: &DVector<f64>) -> Result<f64, ArgminError> {
        Ok(self.0.ssr(theta.as_slice()))
    }
}

/// Iterations finished, as argmin's observer saw them (shared with the cost, which passes
/// them on to the caller).
#[derive(Clone, Default)]
struct Relay(Arc<AtomicU64>);

impl<I: State> Observe<I> for Relay {
    fn observe_iter(&mut self, _state: &I, _kv: &KV) -> Result<(), ArgminError> {
        self.0.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }
}

/// Passes the relay's iteration count to the caller's observer whenever it has grown.
/// argmin's observers must be `'static` and the caller's need not be, so argmin's observer
/// only counts, and the cost, which holds the caller's observer, reports at its next
/// evaluation (and [`GlobalSearch::fit`]'s Levenberg-Marquardt phase reports after it).
struct Progress<'o> {
    relay: Relay,
    observer: Option<Observer<'o>>,
    total: u64,
    /// The last count reported.
    reported: Mutex<u64>,
}

impl Progress<'_> {
    fn report(&self) {
        let Some(observer) = self.observer else {
            return;
        };
        let done = self.relay.0.load(Ordering::Relaxed).min(self.total);
        // Under the lock, so concurrent Nelder-Mead runs report in increasing order.
        let Ok(mut reported) = self.reported.lock() else {
            return;
        };
        if done > *reported {
            *reported = done;
            observer(FitProgress {
                finished: done as usize,
                total: self.total as usize,
                stage: FitStage::GlobalSearch,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::params::{Parameter, Transform};
    use std::sync::Mutex as StdMutex;

    /// `y = A sin(k t)`: the sum of squares in `k` has a local minimum every `2 pi / T`,
    /// so a start finds the minimum nearest to it.
    struct Wave {
        t: Vec<f64>,
        y: Vec<f64>,
    }

    impl LeastSquares for Wave {
        type Workspace = ();
        fn n_residuals(&self) -> usize {
            self.t.len()
        }
        fn workspace(&self) {}
        fn residuals(&self, v: &[f64], _: &mut (), out: &mut [f64]) -> Result<(), String> {
            for ((o, t), y) in out.iter_mut().zip(&self.t).zip(&self.y) {
                *o = v[0] * (v[1] * t).sin() - y;
            }
            Ok(())
        }
    }

    fn wave() -> (Wave, ParameterLayout) {
        let t: Vec<f64> = (0..120).map(|i| i as f64 * 0.1).collect();
        let y = t.iter().map(|t| 1.5 * (5.0 * t).sin()).collect();
        let layout = ParameterLayout::new(vec![
            Parameter::new("A", "-", "", Transform::Log, 1.0, (0.5, 3.0)),
            Parameter::new("k", "1/s", "", Transform::Log, 1.0, (0.5, 3.0)),
        ])
        .unwrap();
        (Wave { t, y }, layout)
    }

    #[test]
    fn without_a_global_phase_the_fit_is_plain_multi_start_lm() {
        let (p, layout) = wave();
        let fitter = Fitter::default();
        let plain = fitter.fit(&p, &layout, &[], None);
        let none = GlobalSearch::none().fit(&fitter, &p, &layout, &[], None);
        assert_eq!(plain, none);
        assert!(none.global.is_none());
        assert!(!GlobalSearch::default().enabled());
    }

    #[test]
    fn the_global_phase_finds_a_frequency_multi_start_lm_misses() {
        let (p, layout) = wave();
        let fitter = Fitter::default();
        let lm = fitter.fit(&p, &layout, &[], None);
        // Every start in k = 0.5-3 ends in a local minimum near it: far from k = 5.
        assert!(lm.best().ssr > 10.0, "{:?}", lm.best());
        for global in [GlobalSearch::particle_swarm(), GlobalSearch::nelder_mead()] {
            let out = global.fit(&fitter, &p, &layout, &[], None);
            let best = out.best();
            assert!(best.ssr < 1e-12, "{:?}: {best:?}", global.method);
            assert!((best.values[1] - 5.0).abs() < 1e-6, "{:?}", best.values);
            assert!((best.values[0] - 1.5).abs() < 1e-6, "{:?}", best.values);
            let report = out.global.unwrap();
            assert_eq!(report.method, global.method);
            assert!(report.evaluations > 0 && report.polished > 0, "{report:?}");
            assert_eq!(out.local.len(), 7 + report.polished);
        }
    }

    #[test]
    fn the_swarm_is_reproducible_serial_or_parallel_and_the_seed_matters() {
        let (p, layout) = wave();
        let parallel = Fitter::default();
        let serial = Fitter {
            parallel: false,
            ..Fitter::default()
        };
        let g = GlobalSearch::particle_swarm();
        let a = g.fit(&parallel, &p, &layout, &[], None);
        let b = g.fit(&parallel, &p, &layout, &[], None);
        let c = g.fit(&serial, &p, &layout, &[], None);
        assert_eq!(a, b);
        assert_eq!(a, c);
        let other = GlobalSearch {
            seed: g.seed + 1,
            ..g
        }
        .fit(&serial, &p, &layout, &[], None);
        assert_ne!(a.global.unwrap().best_ssr, other.global.unwrap().best_ssr);
        let nm = GlobalSearch::nelder_mead();
        assert_eq!(
            nm.fit(&parallel, &p, &layout, &[], None),
            nm.fit(&serial, &p, &layout, &[], None)
        );
    }

    #[test]
    fn the_observer_sees_the_global_iterations_then_the_starts() {
        let (p, layout) = wave();
        let seen = StdMutex::new(Vec::new());
        let observer = |progress: FitProgress| seen.lock().unwrap().push(progress);
        let g = GlobalSearch::particle_swarm();
        g.fit(&Fitter::default(), &p, &layout, &[], Some(&observer));
        let seen = seen.into_inner().unwrap();
        let global: Vec<&FitProgress> = seen
            .iter()
            .filter(|s| s.stage == FitStage::GlobalSearch)
            .collect();
        assert!(global.len() > 10, "{seen:?}");
        assert!(global.windows(2).all(|w| w[0].finished < w[1].finished));
        assert!(global
            .iter()
            .all(|s| s.total == g.max_iterations as usize && s.finished <= s.total));
        let last = seen.last().unwrap();
        assert_eq!(last.stage, FitStage::LocalStarts);
        assert_eq!((last.finished, last.total), (10, 10));
        let first_local = seen
            .iter()
            .position(|s| s.stage == FitStage::LocalStarts)
            .unwrap();
        assert!(seen[first_local..]
            .iter()
            .all(|s| s.stage == FitStage::LocalStarts));
    }

    #[test]
    fn points_that_cannot_be_evaluated_cost_the_penalty_and_are_never_chosen() {
        /// The wave, refusing k > 6.
        struct Refusing(Wave);
        impl LeastSquares for Refusing {
            type Workspace = ();
            fn n_residuals(&self) -> usize {
                self.0.n_residuals()
            }
            fn workspace(&self) {}
            fn residuals(&self, v: &[f64], w: &mut (), out: &mut [f64]) -> Result<(), String> {
                if v[1] > 6.0 {
                    return Err("k too large".into());
                }
                self.0.residuals(v, w, out)
            }
        }
        let (wave, layout) = wave();
        let p = Refusing(wave);
        let out = GlobalSearch::particle_swarm().fit(&Fitter::default(), &p, &layout, &[], None);
        let report = out.global.unwrap();
        assert!(report.failed_evaluations > 0, "{report:?}");
        assert!(
            report.best_ssr.is_finite() && report.best_ssr < 1e6,
            "{report:?}"
        );
        assert!(out.best().ssr < 1e-12, "{:?}", out.best());
    }

    #[test]
    fn the_polished_points_are_the_best_distinct_ones() {
        let bounds = SearchBox {
            lo: vec![0.0, 0.0],
            hi: vec![1.0, 10.0],
        };
        let points = vec![
            (vec![0.5, 5.0], 3.0),
            (vec![0.51, 5.1], 1.0),
            (vec![0.1, 5.0], 2.0),
            (vec![0.9, 9.0], f64::INFINITY),
            (vec![0.52, 5.2], 1.5),
            (vec![0.5, 8.0], 4.0),
        ];
        let chosen = bounds.distinct_best(points, 3);
        // 0.52/5.2 is within 5 % of the box of the best point 0.51/5.1; so is 0.5/5.0.
        assert_eq!(
            chosen,
            vec![vec![0.51, 5.1], vec![0.1, 5.0], vec![0.5, 8.0]]
        );
    }
}
