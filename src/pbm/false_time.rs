//! # Sub-populations and a common slowdown, solved exactly: Reid's form in a false time
//!
//! Two extensions of the linear batch model D1 keep it exactly solvable:
//!
//! - **Sub-populations.** The charge is a mixture of populations `p` with mass shares `q_p`
//!   (the same in every class) whose selection rates are all `m_p` times the system's: a
//!   weak and a strong share of every class (docs/theory.md §6, strength distribution).
//!   Scaling every rate of D1 by `m` leaves Reid's coefficients `a_ij` (D3) unchanged, so
//!   a population's fractions are `w_i = sum_j a_ij exp(-m_p S_j t)` and the charge's are
//!   their `q_p`-weighted sum.
//! - **A common slowdown.** All rates are divided by `1 + U`, `U = sum_i u_i w_i(t) / M`
//!   a linear function of the current class masses `w` (`M` the charge's mass): fines
//!   cushioning, `u_i = c` for the classes passing a fines size, is `S_i(t) = S_i / (1 + c
//!   F(t))`. A slowdown common to all classes only changes the clock: with the false time
//!   `theta`, `dt/dtheta = 1 + U(theta)`, the state at time `t` is the linear solution at
//!   `theta(t)` (Austin's false-time method). Because `U` is a sum of exponentials in
//!   `theta`, its integral is closed-form,
//!
//!   `t(theta) = theta + sum_p q_p sum_j g_j (1 - exp(-m_p S_j theta)) / (m_p S_j)`,
//!   `g_j = sum_i u_i a_ij / M` (`theta` itself for a zero rate),
//!
//!   and `theta(t)` is found by a bracketed Newton iteration (`t` rises with slope between
//!   1 and `1 + max u`).
//!
//! [`PopulationGrinding`] evaluates both with the accuracy policy of
//! [`crate::pbm::batch`]: Reid's form where the [`Accuracy`] asked for accepts its
//! coefficients, and otherwise the lower-triangular exponential ([`crate::pbm::expm`]):
//! per population and stepped between output times without a slowdown; with one, each
//! population's system augmented by one state, `C_p(theta) = int_0^theta u . w_p` (the
//! matrix stays lower triangular), so `t(theta) = theta + sum_p q_p C_p(theta) / M`, is
//! marched in false time by its exponential and the same Newton iteration finds `theta`
//! inside the last step from a Taylor series. The model is therefore exact on every path
//! (no ODE integrator, round-off near 1e-13); the tests check each path against the others
//! and against independent references: the general integrator, the two linear solves of
//! [`crate::pbm::effects::TwoStrengthGrinding`], the integrated
//! [`crate::pbm::effects::CushionedGrinding`] and the augmented system of
//! [`crate::pbm::effects::ChippingGrinding`].

use crate::error::{ModelError, SolveError};
use crate::pbm::batch::{Accuracy, BatchGrinding, ExactMethod, ReidSolution};
use crate::pbm::expm::{
    lower_triangular_apply, lower_triangular_exponential, lower_triangular_product,
    StepExponentials,
};

/// One sub-population of the charge: a mass share whose selection rates are all a
/// common multiple of the system's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Population {
    /// Mass share `q_p` of every class (shares of all populations sum to 1) [-].
    pub share: f64,
    /// Factor `m_p` on every selection rate [-].
    pub rate_factor: f64,
}

impl Population {
    /// The whole charge as one population with the system's own rates.
    pub const WHOLE: Population = Population {
        share: 1.0,
        rate_factor: 1.0,
    };
}

/// Reusable buffers of [`PopulationGrinding::solve_into`] for one sieve series.
#[derive(Debug, Clone)]
pub struct PopulationWorkspace {
    reid: ReidSolution,
    decay: Vec<f64>,
}

impl PopulationWorkspace {
    /// Buffers for `n` classes.
    pub fn new(n: usize) -> Self {
        Self {
            reid: ReidSolution::zeros(n),
            decay: vec![0.0; n],
        }
    }
}

/// A batch grind of a charge of [`Population`]s of one linear system (D1) with an optional
/// common slowdown (see the module docs). Built once per system; the exponentials it
/// needs on the robust path are computed on first use and shared by every feed solved
/// with it.
#[derive(Debug)]
pub struct PopulationGrinding<'s> {
    system: &'s BatchGrinding,
    populations: &'s [Population],
    slowdown: Option<&'s [f64]>,
    accuracy: Accuracy,
    /// `exp(m_p A dt)` per population, for the path without a slowdown.
    steps: Vec<StepExponentials>,
    /// The system matrix `A`, row-major, once needed.
    matrix: Option<Vec<f64>>,
    /// The augmented systems of the slowdown path and their step exponentials, once
    /// needed (`None` inside if nothing breaks).
    augmented: Option<Option<AugmentedSystems>>,
    /// [`MAX_UNIT_STEPS`] (a field so the tests can hold the doubled march equal to
    /// the unit one).
    max_unit_steps: f64,
}

impl<'s> PopulationGrinding<'s> {
    /// The charge `populations` of `system`, slowed by `1 / (1 + sum_i u_i w_i / M)` for
    /// `slowdown = Some(u)` (one weight per class, pan last), solved to `accuracy`.
    pub fn new(
        system: &'s BatchGrinding,
        populations: &'s [Population],
        slowdown: Option<&'s [f64]>,
        accuracy: Accuracy,
    ) -> Result<Self, ModelError> {
        let n = system.n_classes();
        if populations.is_empty() {
            return Err(ModelError::Dimension("a charge of no populations".into()));
        }
        if let Some(p) = populations
            .iter()
            .find(|p| !(p.share >= 0.0 && p.rate_factor >= 0.0 && p.rate_factor.is_finite()))
        {
            return Err(ModelError::Selection(format!(
                "population with share {} and rate factor {}",
                p.share, p.rate_factor
            )));
        }
        if let Some(u) = slowdown {
            if u.len() != n {
                return Err(ModelError::Dimension(format!(
                    "{} slowdown weights for {n} classes",
                    u.len()
                )));
            }
            if let Some(v) = u.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                return Err(ModelError::Selection(format!(
                    "slowdown weight {v} must be finite and >= 0"
                )));
            }
        }
        Ok(Self {
            system,
            populations,
            slowdown,
            accuracy,
            steps: Vec::new(),
            matrix: None,
            augmented: None,
            max_unit_steps: MAX_UNIT_STEPS,
        })
    }

    /// Class masses (or fractions) of the charge at every time of `times_min` \[min\]
    /// (non-decreasing) from the feed `feed` into `out` (`n_times x n`, row-major).
    pub fn solve_into(
        &mut self,
        feed: &[f64],
        times_min: &[f64],
        ws: &mut PopulationWorkspace,
        out: &mut [f64],
    ) -> Result<(), SolveError> {
        let n = self.system.n_classes();
        crate::pbm::batch::check_feed(feed, n)?;
        crate::pbm::batch::check_times(times_min)?;
        if out.len() != n * times_min.len() {
            return Err(ModelError::Dimension(format!(
                "output of {} values for {} times x {n} classes",
                out.len(),
                times_min.len()
            ))
            .into());
        }
        if ws.decay.len() != n {
            *ws = PopulationWorkspace::new(n);
        }
        self.system.reid_into(feed, &mut ws.reid);
        let reid_ok = self.system.method() == ExactMethod::Reid && self.accuracy.accepts(&ws.reid);
        match (reid_ok, self.slowdown) {
            (true, _) => self.reid_in_false_time(feed, times_min, ws, out),
            (false, None) => self.exponential_states(feed, times_min, out),
            (false, Some(u)) => self.exponential_in_false_time(u, feed, times_min, out),
        }
        Ok(())
    }

    /// Reid's form (D3) of every population, at the false time of each output time.
    fn reid_in_false_time(
        &self,
        feed: &[f64],
        times_min: &[f64],
        ws: &mut PopulationWorkspace,
        out: &mut [f64],
    ) {
        let n = self.system.n_classes();
        let rates = self.system.selection_rates();
        let reid = &ws.reid;
        let total: f64 = feed.iter().sum();
        // g_j = sum_i u_i a_ij / total: the slowdown's weight on each exponential.
        let g: Option<Vec<f64>> = self.slowdown.map(|u| {
            (0..n)
                .map(|j| (j..n).map(|i| u[i] * reid.coefficient(i, j)).sum::<f64>() / total)
                .collect()
        });
        let false_time = |theta: f64| -> (f64, f64) {
            // t(theta) and dt/dtheta.
            let g = g.as_ref().expect("only called with a slowdown");
            let mut t = theta;
            let mut slope = 1.0;
            for p in self.populations {
                for (j, &gj) in g.iter().enumerate() {
                    if gj == 0.0 {
                        continue;
                    }
                    let s = p.rate_factor * rates[j];
                    t += p.share * gj * decay_integral(s, theta);
                    slope += p.share * gj * (-s * theta).exp();
                }
            }
            (t, slope)
        };
        let max_u = self.max_weight();
        let mut theta_prev = 0.0f64;
        for (l, &time) in times_min.iter().enumerate() {
            let theta = if g.is_some() {
                theta_at(
                    time,
                    false_time_bracket(time, theta_prev, max_u),
                    false_time,
                )
            } else {
                time
            };
            theta_prev = theta;
            for (j, d) in ws.decay.iter_mut().enumerate() {
                *d = self
                    .populations
                    .iter()
                    .map(|p| p.share * (-p.rate_factor * rates[j] * theta).exp())
                    .sum();
            }
            reid.combine(&ws.decay, &mut out[l * n..(l + 1) * n]);
        }
    }

    /// Without a slowdown: the matrix exponential of each population, stepped from output
    /// time to output time (the step exponentials are kept for the next feed).
    fn exponential_states(&mut self, feed: &[f64], times_min: &[f64], out: &mut [f64]) {
        let n = self.system.n_classes();
        out.fill(0.0);
        let a = self
            .matrix
            .get_or_insert_with(|| self.system.system_matrix_row_major());
        if self.steps.len() < self.populations.len() {
            self.steps
                .resize_with(self.populations.len(), Default::default);
        }
        let mut states = vec![0.0; out.len()];
        for (p, cache) in self.populations.iter().zip(self.steps.iter_mut()) {
            let scaled: Vec<f64> = a.iter().map(|v| v * p.rate_factor).collect();
            cache.states(&scaled, n, feed, times_min, &mut states);
            for (o, v) in out.iter_mut().zip(&states) {
                *o += p.share * v;
            }
        }
    }

    /// With a slowdown, where Reid's form is not accurate enough: each population's state
    /// and its slowdown integral `C_p(theta) = int u . w_p` evolve by the augmented
    /// lower-triangular system `B_p = [[m_p A, 0], [u^T, 0]]` (size `n + 1`), so
    /// `t(theta) = theta + sum_p q_p C_p(theta) / M`. The false time is marched in steps
    /// `h` with `h ||m_p A||_inf <= 1` by one exponential `exp(B_p h)` per population
    /// (computed once for every feed), until the
    /// step that passes the output time; inside it the states are a Taylor series in the
    /// offset `e` (degree at most [`STEP_TAYLOR_DEGREE`], truncation below 1e-17 for
    /// `e <= h`),
    /// and `theta` is found by the Newton iteration of [`theta_at`] on the series of `t`.
    fn exponential_in_false_time(
        &mut self,
        u: &[f64],
        feed: &[f64],
        times_min: &[f64],
        out: &mut [f64],
    ) {
        let n = self.system.n_classes();
        let total: f64 = feed.iter().sum();
        if self.augmented.is_none() {
            let a = self
                .matrix
                .get_or_insert_with(|| self.system.system_matrix_row_major());
            self.augmented = Some(AugmentedSystems::new(a, n, self.populations, u));
        }
        if let (Some(Some(systems)), Some(&last)) = (&mut self.augmented, times_min.last()) {
            if last / systems.h > self.max_unit_steps {
                systems.double_up_to(last);
            }
        }
        let (Some(Some(systems)), true) = (&self.augmented, total > 0.0) else {
            // Nothing breaks (all rates zero), or nothing to grind: the feed throughout.
            for w in out.chunks_mut(n) {
                w.copy_from_slice(feed);
            }
            return;
        };
        let mut march =
            FalseTimeMarch::new(systems, self.populations, total, feed, self.max_unit_steps);
        let max_u = self.max_weight();
        for (l, &time) in times_min.iter().enumerate() {
            march.advance_to(time);
            march.expand();
            let theta_prev = march.theta;
            let (lo, hi) = false_time_bracket(time, theta_prev, max_u);
            let bracket = (lo, hi.min(theta_prev + march.h));
            let theta = theta_at(time, bracket, |theta| march.false_time(theta - theta_prev));
            let w = &mut out[l * n..(l + 1) * n];
            march.charge_at(theta - theta_prev, w);
        }
    }

    /// The largest slowdown weight `max_i |u_i|` (0 without a slowdown).
    fn max_weight(&self) -> f64 {
        self.slowdown
            .map_or(0.0, |u| u.iter().fold(0.0f64, |m, v| m.max(v.abs())))
    }
}

/// Highest degree of the Taylor series of `exp(B e) y` inside one step of the false-time
/// march (`e ||m_p A||_inf <= 1`: truncation below `1 / 19! = 8e-18` of the state).
pub const STEP_TAYLOR_DEGREE: usize = 18;

/// The truncation the series of the false-time march stops at, relative to the charge's
/// mass: the worst-case bound of [`STEP_TAYLOR_DEGREE`], `1 / 19!`.
pub const STEP_TAYLOR_TOLERANCE: f64 = 8.2e-18;

/// Unit steps `h` of the false-time march beyond which it takes doubled steps first: the
/// unit step is `1 / ||A||` (what the Taylor series of the last, partial step needs), so
/// a grind of 30 min at rates of 100 /min, or a stiff system a refit tries on its way,
/// would otherwise march thousands to millions of steps per output time.
pub const MAX_UNIT_STEPS: f64 = 64.0;

/// The augmented systems of the slowdown path, `B_p = [[m_p A, 0], [u^T, 0]]` per
/// population (row-major, size `m = n + 1`), the march step `h` (`h ||m_p A||_inf <= 1`
/// for every population), `exp(B_p h)` and, once a far output time needs them, the
/// doubled steps `exp(B_p h 2^j)`. They depend on the system, the populations and the
/// weights only, so every feed ground with them shares them.
#[derive(Debug)]
struct AugmentedSystems {
    m: usize,
    systems: Vec<Vec<f64>>,
    steps: Vec<Vec<f64>>,
    h: f64,
    /// `doubled[j - 1]` = `exp(B_p h 2^j)` per population, `j = 1, 2, ...`.
    doubled: Vec<Vec<Vec<f64>>>,
}

impl AugmentedSystems {
    /// The systems of `a` (`n x n`, row-major) for `populations` and weights `u`; `None`
    /// if no population breaks.
    fn new(a: &[f64], n: usize, populations: &[Population], u: &[f64]) -> Option<Self> {
        let m = n + 1;
        let systems: Vec<Vec<f64>> = populations
            .iter()
            .map(|p| {
                let mut b = vec![0.0; m * m];
                for i in 0..n {
                    for j in 0..=i {
                        b[i * m + j] = p.rate_factor * a[i * n + j];
                    }
                }
                b[n * m..n * m + n].copy_from_slice(u);
                b
            })
            .collect();
        // The step from the rates alone: the last row only integrates `u . w`, whose
        // Taylor terms are bounded by the rows above it.
        let norm = systems
            .iter()
            .map(|b| {
                (0..n)
                    .map(|i| b[i * m..i * m + i + 1].iter().map(|v| v.abs()).sum::<f64>())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        if norm == 0.0 {
            return None;
        }
        let h = 1.0 / norm;
        let mut scratch = Vec::new();
        let steps = systems
            .iter()
            .map(|b| {
                let mut e = vec![0.0; m * m];
                lower_triangular_exponential(b, m, h, &mut e, &mut scratch);
                e
            })
            .collect();
        Some(Self {
            m,
            systems,
            steps,
            h,
            doubled: Vec::new(),
        })
    }

    /// Adds doubled steps (each the square of the one before, the first the square of
    /// the unit step) until the largest spans `span` \[min of false time\].
    fn double_up_to(&mut self, span: f64) {
        let m = self.m;
        while self.h * 2f64.powi(self.doubled.len() as i32) < span {
            let last = self.doubled.last().unwrap_or(&self.steps);
            let squared: Vec<Vec<f64>> = last
                .iter()
                .map(|e| {
                    let mut c = vec![0.0; m * m];
                    lower_triangular_product(e, e, m, &mut c);
                    c
                })
                .collect();
            self.doubled.push(squared);
        }
    }
}

/// The false-time march of [`PopulationGrinding::exponential_in_false_time`]: the
/// augmented states `y_p = (w_p, C_p)` of every population at the grid point `theta`,
/// `C_p(theta) = int_0^theta u . w_p`, so `t(theta) = theta + sum_p q_p C_p(theta) / M`.
struct FalseTimeMarch<'a> {
    m: usize,
    populations: &'a [Population],
    systems: &'a [Vec<f64>],
    steps: &'a [Vec<f64>],
    h: f64,
    /// The charge's mass `M`.
    total: f64,
    theta: f64,
    states: Vec<Vec<f64>>,
    next: Vec<Vec<f64>>,
    /// Per population, the Taylor terms `v_pr` of [`Self::expand`] (`r` by `r`).
    series: Vec<Vec<f64>>,
    /// Per population, the degree at which [`Self::expand`] stopped its series.
    degrees: Vec<usize>,
    /// The Taylor coefficients of `t(theta + e) - theta - e` and of `dt/dtheta - 1`.
    t_series: Vec<f64>,
    slope_series: Vec<f64>,
    /// The doubled steps of [`AugmentedSystems`] (`doubled[j - 1]`: `h 2^j`).
    doubled: &'a [Vec<Vec<f64>>],
    /// Unit steps beyond which [`Self::advance_to`] takes doubled steps.
    max_unit_steps: f64,
}

impl<'a> FalseTimeMarch<'a> {
    /// The march of `systems` from `feed` (mass `total > 0`) at `theta = 0`, taking
    /// doubled steps towards output times more than `max_unit_steps` steps away.
    fn new(
        systems: &'a AugmentedSystems,
        populations: &'a [Population],
        total: f64,
        feed: &[f64],
        max_unit_steps: f64,
    ) -> Self {
        let m = systems.m;
        let mut y0 = feed.to_vec();
        y0.push(0.0);
        Self {
            m,
            populations,
            systems: &systems.systems,
            steps: &systems.steps,
            h: systems.h,
            total,
            theta: 0.0,
            states: vec![y0.clone(); populations.len()],
            next: vec![y0; populations.len()],
            series: vec![vec![0.0; (STEP_TAYLOR_DEGREE + 1) * m]; populations.len()],
            degrees: vec![STEP_TAYLOR_DEGREE; populations.len()],
            t_series: vec![0.0; STEP_TAYLOR_DEGREE + 1],
            slope_series: vec![0.0; STEP_TAYLOR_DEGREE + 1],
            doubled: &systems.doubled,
            max_unit_steps,
        }
    }

    /// `t` at the grid point `theta + step` if the march took the step whose
    /// exponentials (one per population) are `exponentials` (the step is kept in `next`).
    fn t_after(&mut self, exponentials: &[Vec<f64>], step: f64) -> f64 {
        let mut t = self.theta + step;
        for ((p, e), (y, z)) in self
            .populations
            .iter()
            .zip(exponentials)
            .zip(self.states.iter().zip(self.next.iter_mut()))
        {
            lower_triangular_apply(e, self.m, y, z);
            t += p.share * z[self.m - 1] / self.total;
        }
        t
    }

    /// Takes the step kept in `next` by [`Self::t_after`].
    fn take(&mut self, step: f64) {
        std::mem::swap(&mut self.states, &mut self.next);
        self.theta += step;
    }

    /// Marches whole steps while the next grid point's `t` is still below `time`; far
    /// from it (more than [`MAX_UNIT_STEPS`] steps: rates far above `1 / time`), by
    /// doubled steps first ([`Self::advance_doubled`]).
    fn advance_to(&mut self, time: f64) {
        if (time - self.theta) / self.h > self.max_unit_steps {
            self.advance_doubled(time);
        }
        let (steps, h) = (self.steps, self.h);
        while self.t_after(steps, h) < time {
            if self.theta + h == self.theta {
                // The step is below the round-off of theta (rates of 1e100 /min and more,
                // as a refit may try): t has reached `time` to working precision, and a
                // step would move the states without moving theta.
                break;
            }
            self.take(h);
        }
    }

    /// Steps of `h 2^j` (the doubled steps of [`AugmentedSystems`]), the largest first,
    /// each taken while its grid point's `t` stays below `time`: since `t` rises at
    /// least as fast as `theta`, the march reaches the last unit step before `time` in
    /// one step per level (about `log2((time - theta) / h)` of them) instead of
    /// `(time - theta) / h` unit steps.
    fn advance_doubled(&mut self, time: f64) {
        let doubled = self.doubled;
        for (level, exponentials) in doubled.iter().enumerate().rev() {
            let step = self.h * 2f64.powi(level as i32 + 1);
            if self.theta + step == self.theta {
                break;
            }
            if self.t_after(exponentials, step) < time {
                self.take(step);
            }
        }
    }

    /// The Taylor series of every population's state about the current grid point,
    /// `y_p(theta + e) = sum_r v_pr e^r` with `v_pr = B_p^r y_p / r!`, and from it the
    /// series of `t` and of its slope. Each series stops at the first degree `R` whose
    /// tail bound is below [`STEP_TAYLOR_TOLERANCE`] of the charge's mass (at most
    /// [`STEP_TAYLOR_DEGREE`]): with `e <= h` and `h ||m_p A||_inf <= 1`, the states'
    /// terms beyond `R` are bounded by `||v_pR||_inf h^R sum_k R! / (R + k)!
    /// <= ||v_pR||_inf h^R / R`, so the bound is rigorous, not a guess from the terms'
    /// look. Near-equal rates, where this path runs, need 13-15 terms, not 18.
    fn expand(&mut self) {
        let (m, n) = (self.m, self.m - 1);
        self.t_series.fill(0.0);
        self.slope_series.fill(0.0);
        let tolerance = STEP_TAYLOR_TOLERANCE * self.total;
        for (p, population) in self.populations.iter().enumerate() {
            let b = &self.systems[p];
            let terms = &mut self.series[p];
            terms[..m].copy_from_slice(&self.states[p]);
            let mut degree = STEP_TAYLOR_DEGREE;
            let mut h_power = 1.0;
            for r in 1..=STEP_TAYLOR_DEGREE {
                let (done, rest) = terms.split_at_mut(r * m);
                let term = &mut rest[..m];
                lower_triangular_apply(b, m, &done[(r - 1) * m..], term);
                term.iter_mut().for_each(|v| *v /= r as f64);
                h_power *= self.h;
                let largest = term[..n].iter().fold(0.0f64, |a, v| a.max(v.abs()));
                if largest * h_power <= tolerance * r as f64 {
                    degree = r;
                    break;
                }
            }
            self.degrees[p] = degree;
            let weight = population.share / self.total;
            for r in 0..=degree {
                let v = &terms[r * m..(r + 1) * m];
                self.t_series[r] += weight * v[n];
                // dC/dtheta = u . w: the last row of B_p.
                let rate: f64 = b[n * m..n * m + n].iter().zip(v).map(|(c, w)| c * w).sum();
                self.slope_series[r] += weight * rate;
            }
        }
    }

    /// `(t, dt/dtheta)` at `theta + e` (`0 <= e <= h`), from [`Self::expand`].
    fn false_time(&self, e: f64) -> (f64, f64) {
        let horner = |c: &[f64]| c.iter().rev().fold(0.0, |acc, v| acc * e + v);
        (
            self.theta + e + horner(&self.t_series),
            1.0 + horner(&self.slope_series),
        )
    }

    /// The charge's class masses at `theta + e` into `w`, from [`Self::expand`].
    fn charge_at(&self, e: f64, w: &mut [f64]) {
        let m = self.m;
        w.fill(0.0);
        for ((population, terms), &degree) in
            self.populations.iter().zip(&self.series).zip(&self.degrees)
        {
            for (i, o) in w.iter_mut().enumerate() {
                let value = (0..=degree)
                    .rev()
                    .fold(0.0, |acc, r| acc * e + terms[r * m + i]);
                *o += population.share * value;
            }
        }
    }
}

/// The false time `theta` in `[lo, hi]` at which `t(theta) = time`, by a bracketed
/// Newton iteration on `false_time(theta) = (t, dt/dtheta)` (`t` rising in `theta`).
fn theta_at(
    time: f64,
    (mut lo, mut hi): (f64, f64),
    mut false_time: impl FnMut(f64) -> (f64, f64),
) -> f64 {
    let mut x = 0.5 * (lo + hi);
    for _ in 0..100 {
        let (t, slope) = false_time(x);
        let f = t - time;
        if f.abs() <= 1e-14 * time.max(1.0) {
            break;
        }
        if f > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        let newton = x - f / slope;
        x = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo <= 1e-15 * hi {
            break;
        }
    }
    x
}

/// Where the false time of `time` lies: `t(theta)` rises with slope in `[1, 1 + max_u]`,
/// so `theta` is in `[time / (1 + max_u), time]`, and after `after`.
fn false_time_bracket(time: f64, after: f64, max_u: f64) -> (f64, f64) {
    (after.max(time / (1.0 + max_u)), time)
}

/// `(1 - exp(-s theta)) / s`, the integral of `exp(-s t)` over `[0, theta]` (`theta` for
/// `s = 0`), accurate for small `s theta`.
fn decay_integral(s: f64, theta: f64) -> f64 {
    if s == 0.0 {
        theta
    } else {
        -(-s * theta).exp_m1() / s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::breakage::AustinBreakage;
    use crate::pbm::effects::{
        ChippingGrinding, CushionedGrinding, GrindingModel, TwoStrengthGrinding,
    };
    use crate::pbm::integrate::{integrate, IntegratorSettings};
    use crate::pbm::kinetics::GrindingKinetics;
    use crate::pbm::selection::{AustinSelection, SelectionFunction, SizeConvention};
    use crate::sizes::{mono_size_feed, sqrt2_series, SizeClasses};

    const TIMES: [f64; 6] = [0.0, 0.5, 2.0, 5.0, 15.0, 30.0];

    fn classes() -> SizeClasses {
        SizeClasses::new(sqrt2_series(2.36, 0.075)).unwrap()
    }

    /// D1 with a power-law D5 (well separated rates: Reid is accurate), or with a peak whose
    /// two neighbouring classes share one rate (Reid refused).
    fn system(c: &SizeClasses, equal_pair: bool) -> BatchGrinding {
        let b = AustinBreakage::normalisable(0.6, 0.9, 4.5)
            .matrix(c)
            .unwrap();
        let mut rates = SelectionFunction::Austin {
            params: AustinSelection::power_law(0.8, 1.1),
            convention: SizeConvention::UpperSize,
        }
        .rates(c)
        .unwrap();
        if equal_pair {
            rates[2] = rates[1];
        }
        BatchGrinding::new(rates, b).unwrap()
    }

    /// Fines cushioning's weights: `c` on the pan (the fraction passing the finest sieve).
    fn pan_weights(c: &SizeClasses, strength: f64) -> Vec<f64> {
        let mut u = vec![0.0; c.n_classes()];
        u[c.pan()] = strength;
        u
    }

    fn two_populations(f: f64, rho: f64) -> Vec<Population> {
        let strong = 1.0 / (f * rho + 1.0 - f);
        vec![
            Population {
                share: f,
                rate_factor: strong * rho,
            },
            Population {
                share: 1.0 - f,
                rate_factor: strong,
            },
        ]
    }

    /// Populations with a common slowdown as one stacked state, for the integrator.
    struct Stacked<'s> {
        system: &'s BatchGrinding,
        populations: &'s [Population],
        weights: &'s [f64],
    }

    impl GrindingKinetics for Stacked<'_> {
        fn n_states(&self) -> usize {
            self.system.n_classes() * self.populations.len()
        }
        fn rates_of_change(&self, _time_min: f64, state: &[f64], derivative: &mut [f64]) {
            let n = self.system.n_classes();
            let total: f64 = state.iter().sum();
            let u: f64 = state
                .chunks(n)
                .flat_map(|b| b.iter().zip(self.weights).map(|(w, u)| w * u))
                .sum();
            let factor = 1.0 / (1.0 + u / total);
            for ((block, d), p) in state
                .chunks(n)
                .zip(derivative.chunks_mut(n))
                .zip(self.populations)
            {
                self.system.rates_of_change(block, d);
                d.iter_mut().for_each(|v| *v *= p.rate_factor * factor);
            }
        }
    }

    fn integrated(
        system: &BatchGrinding,
        populations: &[Population],
        u: &[f64],
        feed: &[f64],
    ) -> Vec<f64> {
        let stacked = Stacked {
            system,
            populations,
            weights: u,
        };
        let initial: Vec<f64> = populations
            .iter()
            .flat_map(|p| feed.iter().map(move |w| p.share * w))
            .collect();
        let n = system.n_classes();
        let t = integrate(&stacked, &initial, &TIMES, &IntegratorSettings::default()).unwrap();
        t.states
            .iter()
            .flat_map(|s| (0..n).map(move |i| s.chunks(n).map(|b| b[i]).sum::<f64>()))
            .collect()
    }

    /// Solves on the path the accuracy policy picks, and on the exponential false-time
    /// path whatever Reid's accuracy.
    fn both_paths(
        system: &BatchGrinding,
        populations: &[Population],
        u: &[f64],
        feed: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        let n = system.n_classes();
        let mut g =
            PopulationGrinding::new(system, populations, Some(u), Accuracy::Fitting).unwrap();
        let mut ws = PopulationWorkspace::new(n);
        let mut chosen = vec![0.0; n * TIMES.len()];
        g.solve_into(feed, &TIMES, &mut ws, &mut chosen).unwrap();
        let mut marched = vec![0.0; n * TIMES.len()];
        g.exponential_in_false_time(u, feed, &TIMES, &mut marched);
        (chosen, marched)
    }

    fn assert_close(a: &[f64], b: &[f64], tolerance: f64, what: &str) {
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() <= tolerance, "{what}, entry {k}: {x} vs {y}");
        }
    }

    fn assert_mass(states: &[f64], n: usize, mass: f64) {
        for w in states.chunks(n) {
            assert!(
                (w.iter().sum::<f64>() - mass).abs() < 1e-12,
                "mass {}",
                w.iter().sum::<f64>()
            );
        }
    }

    #[test]
    fn reid_in_false_time_and_the_exponential_march_agree_and_match_the_integrator() {
        let c = classes();
        let n = c.n_classes();
        let m = system(&c, false);
        let feed = mono_size_feed(&c, 0, 0.97);
        assert!(
            Accuracy::Final.accepts(&m.reid(&feed)),
            "Reid's path is tested"
        );
        for (populations, strength) in [
            (vec![Population::WHOLE], 3.0),
            (two_populations(0.4, 6.0), 2.0),
            (vec![Population::WHOLE], 150.0),
        ] {
            let u = pan_weights(&c, strength);
            let (reid, marched) = both_paths(&m, &populations, &u, &feed);
            assert_close(&reid, &marched, 1e-12, "Reid vs march");
            assert_close(
                &marched,
                &integrated(&m, &populations, &u, &feed),
                1e-8,
                "march vs integrator",
            );
            assert_mass(&marched, n, 1.0);
        }
    }

    /// An independent reference: with the same weight `c` on every class, `U = c` at all
    /// times (the classes always sum to the charge), so the false time is `t / (1 + c)`
    /// exactly and the slowed grind is the linear one (`BatchGrinding::solve`, no false
    /// time involved) at the rescaled times.
    #[test]
    fn a_constant_slowdown_is_the_linear_grind_at_rescaled_time_on_both_paths() {
        let c = classes();
        let n = c.n_classes();
        for equal_pair in [false, true] {
            let m = system(&c, equal_pair);
            let feed = mono_size_feed(&c, 0, 0.97);
            for strength in [0.5, 4.0, 60.0] {
                let u = vec![strength; n];
                let rescaled: Vec<f64> = TIMES.iter().map(|t| t / (1.0 + strength)).collect();
                let reference = m.solve(&feed, &rescaled).unwrap().concat();
                let (chosen, marched) = both_paths(&m, &[Population::WHOLE], &u, &feed);
                let what = format!("c = {strength}, equal pair {equal_pair}");
                assert_close(&chosen, &reference, 1e-12, &format!("chosen path, {what}"));
                assert_close(&marched, &reference, 1e-12, &format!("march, {what}"));
            }
        }
    }

    #[test]
    fn a_stiff_system_marches_in_doubled_steps_to_the_unit_march_result() {
        // A top class breaking at 1e4 /min over the others' 0.1-2 /min: 30 min are 7e5
        // unit steps of the march, which the doubled steps take in about 20.
        let c = classes();
        let n = c.n_classes();
        let normal = system(&c, false);
        let mut rates = normal.selection_rates().to_vec();
        rates[0] = 1e4;
        let m = BatchGrinding::new(rates, normal.breakage().clone()).unwrap();
        let feed = mono_size_feed(&c, 0, 0.97);
        for strength in [0.5, 4.0] {
            let u = vec![strength; n];
            let mut g =
                PopulationGrinding::new(&m, &[Population::WHOLE], Some(&u), Accuracy::Fitting)
                    .unwrap();
            let mut doubled = vec![0.0; n * TIMES.len()];
            g.exponential_in_false_time(&u, &feed, &TIMES, &mut doubled);
            g.max_unit_steps = f64::INFINITY;
            let mut unit = vec![0.0; n * TIMES.len()];
            g.exponential_in_false_time(&u, &feed, &TIMES, &mut unit);
            let what = format!("c = {strength}");
            assert_close(
                &doubled,
                &unit,
                1e-11,
                &format!("doubled against unit, {what}"),
            );
            // A constant slowdown is the linear grind at rescaled time.
            let rescaled: Vec<f64> = TIMES.iter().map(|t| t / (1.0 + strength)).collect();
            let reference = m.solve(&feed, &rescaled).unwrap().concat();
            assert_close(&doubled, &reference, 1e-11, &format!("against D1, {what}"));
            // Mass to 1e-11 (2.5e-12 measured; the unit march of 7e5 steps drifts too):
            // twenty squarings of a step exponential each add its round-off.
            let mass: f64 = feed.iter().sum();
            for march in [&doubled, &unit] {
                for w in march.chunks(n) {
                    let drift = (w.iter().sum::<f64>() - mass).abs();
                    assert!(drift < 1e-11, "{what}: mass drift {drift}");
                }
            }
        }
    }

    #[test]
    fn absurd_rates_with_a_slowdown_end_instead_of_marching_forever() {
        // Rates of 1e150 /min (a refit's excursion): the unit step is below the
        // round-off of theta after the first doubled steps; the march must still end,
        // with the top class ground out and the mass kept.
        let c = classes();
        let n = c.n_classes();
        let normal = system(&c, false);
        let rates: Vec<f64> = normal.selection_rates().iter().map(|r| r * 1e150).collect();
        let m = BatchGrinding::new(rates, normal.breakage().clone()).unwrap();
        let feed = mono_size_feed(&c, 0, 0.97);
        let u = pan_weights(&c, 50.0);
        let mut g =
            PopulationGrinding::new(&m, &[Population::WHOLE], Some(&u), Accuracy::Fitting).unwrap();
        let mut out = vec![0.0; n * TIMES.len()];
        g.exponential_in_false_time(&u, &feed, &TIMES, &mut out);
        let mass: f64 = feed.iter().sum();
        for w in out.chunks(n).skip(1) {
            assert!((w.iter().sum::<f64>() - mass).abs() < 1e-9);
            assert!(w.iter().all(|v| v.is_finite() && *v >= -1e-12), "{w:?}");
            assert!(w[0] < 1e-12, "top class left: {}", w[0]);
        }
    }

    #[test]
    fn nearly_equal_rates_with_a_slowdown_take_the_exact_march() {
        let c = classes();
        let n = c.n_classes();
        let m = system(&c, true);
        assert_eq!(m.method(), ExactMethod::MatrixExponential);
        let feed = mono_size_feed(&c, 0, 0.97);
        let populations = two_populations(0.3, 5.0);
        let u = pan_weights(&c, 4.0);
        let (chosen, marched) = both_paths(&m, &populations, &u, &feed);
        assert_eq!(chosen, marched);
        assert_close(
            &chosen,
            &integrated(&m, &populations, &u, &feed),
            1e-8,
            "march vs integrator",
        );
        assert_mass(&chosen, n, 1.0);
    }

    #[test]
    fn cushioning_equals_the_integrated_reference_model() {
        let c = classes();
        let n = c.n_classes();
        for equal_pair in [false, true] {
            let m = system(&c, equal_pair);
            let feed = mono_size_feed(&c, 1, 0.97);
            let u = pan_weights(&c, 3.0);
            let mut g =
                PopulationGrinding::new(&m, &[Population::WHOLE], Some(&u), Accuracy::Final)
                    .unwrap();
            let mut out = vec![0.0; n * TIMES.len()];
            g.solve_into(&feed, &TIMES, &mut PopulationWorkspace::new(n), &mut out)
                .unwrap();
            let finest = *c.sieves_mm().last().unwrap();
            let reference = CushionedGrinding::new(m.clone(), &c, 3.0, finest)
                .unwrap()
                .predict(&feed, &TIMES)
                .unwrap();
            assert_close(&out, &reference.concat(), 1e-8, "cushioning");
        }
    }

    #[test]
    fn populations_without_slowdown_equal_two_linear_solves_on_every_path() {
        let c = classes();
        let n = c.n_classes();
        let feed = mono_size_feed(&c, 0, 0.97);
        for equal_pair in [false, true] {
            let m = system(&c, equal_pair);
            let populations = two_populations(0.35, 8.0);
            let mut g = PopulationGrinding::new(&m, &populations, None, Accuracy::Fitting).unwrap();
            let mut out = vec![0.0; n * TIMES.len()];
            // Two feeds through one solver: the second reuses the step exponentials.
            for _ in 0..2 {
                g.solve_into(&feed, &TIMES, &mut PopulationWorkspace::new(n), &mut out)
                    .unwrap();
                let reference = TwoStrengthGrinding::new(&m, 0.35, 8.0)
                    .unwrap()
                    .predict(&feed, &TIMES)
                    .unwrap();
                assert_close(&out, &reference.concat(), 1e-12, "strength distribution");
                assert_mass(&out, n, 1.0);
            }
        }
    }

    #[test]
    fn chipping_is_its_augmented_linear_system() {
        let c = classes();
        let n = c.n_classes();
        let m = system(&c, false);
        let chips = ChippingGrinding::new(&m, &c, 0.05, 0.15).unwrap();
        let feed = mono_size_feed(&c, 0, 0.97);
        let mut g = PopulationGrinding::new(
            chips.grinding(),
            &[Population::WHOLE],
            None,
            Accuracy::Final,
        )
        .unwrap();
        let mut out = vec![0.0; n * TIMES.len()];
        g.solve_into(&feed, &TIMES, &mut PopulationWorkspace::new(n), &mut out)
            .unwrap();
        assert_close(
            &out,
            &chips.predict(&feed, &TIMES).unwrap().concat(),
            1e-13,
            "chipping",
        );
    }

    #[test]
    fn bad_populations_and_weights_are_refused() {
        let c = classes();
        let m = system(&c, false);
        assert!(PopulationGrinding::new(&m, &[], None, Accuracy::Final).is_err());
        let bad = [Population {
            share: 1.0,
            rate_factor: f64::NAN,
        }];
        assert!(PopulationGrinding::new(&m, &bad, None, Accuracy::Final).is_err());
        let u = vec![-1.0; c.n_classes()];
        assert!(
            PopulationGrinding::new(&m, &[Population::WHOLE], Some(&u), Accuracy::Final).is_err()
        );
        assert!(
            PopulationGrinding::new(&m, &[Population::WHOLE], Some(&u[1..]), Accuracy::Final)
                .is_err()
        );
    }
}
