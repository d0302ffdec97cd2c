//! # Grinding kinetics with rates that depend on time or state
//!
//! The exact solver ([`crate::pbm::batch`]) covers D1 with constant rates. Physical effects
//! that a first-order model misses make rates depend on the grinding time or on the state
//! of the charge: fines cushioning (`S_i(t) = S_i / (1 + c F(t))`, docs/theory.md §6), blends
//! whose components share the mill's energy, rates from a DEM spectrum that evolves. Those
//! models implement [`GrindingKinetics`] and are solved by [`crate::pbm::integrate()`].
//!
//! [`VariableRateGrinding`] is the common case: a fixed breakage distribution `b` with
//! selection rates supplied by a [`SelectionRates`] model at every instant,
//! `dw_i/dt = -S_i(t, w) w_i + sum_{j<i} b_ij S_j(t, w) w_j`.

use crate::pbm::batch::BatchGrinding;
use crate::pbm::breakage::BreakageMatrix;
use nalgebra::DMatrix;

/// The right-hand side of a batch grinding balance, `dy/dt = f(t, y)`, `t` in minutes.
///
/// `y` holds class masses (or fractions); several components (blends) may be stacked in
/// one state vector. Implementations must conserve the mass of each component: the
/// derivative summed over the classes of a component is zero.
pub trait GrindingKinetics: Sync {
    /// Length of the state vector.
    fn n_states(&self) -> usize;

    /// Writes `dy/dt` [mass unit / min] at time `time_min` and state `state`.
    fn rates_of_change(&self, time_min: f64, state: &[f64], derivative: &mut [f64]);

    /// The Jacobian `df/dy` [1/min] for implicit integration. The default uses forward
    /// differences; mass-conserving models should override it with a form whose columns
    /// sum exactly to zero so implicit steps conserve mass to round-off.
    fn jacobian(&self, time_min: f64, state: &[f64], jacobian: &mut DMatrix<f64>) {
        let n = self.n_states();
        let mut f0 = vec![0.0; n];
        let mut f1 = vec![0.0; n];
        let mut y = state.to_vec();
        self.rates_of_change(time_min, state, &mut f0);
        for j in 0..n {
            let h = 1e-8 * (1.0 + state[j].abs());
            y[j] = state[j] + h;
            self.rates_of_change(time_min, &y, &mut f1);
            y[j] = state[j];
            for i in 0..n {
                jacobian[(i, j)] = (f1[i] - f0[i]) / h;
            }
        }
    }
}

impl GrindingKinetics for BatchGrinding {
    fn n_states(&self) -> usize {
        self.n_classes()
    }

    fn rates_of_change(&self, _time_min: f64, state: &[f64], derivative: &mut [f64]) {
        BatchGrinding::rates_of_change(self, state, derivative);
    }

    fn jacobian(&self, _time_min: f64, _state: &[f64], jacobian: &mut DMatrix<f64>) {
        jacobian.copy_from(&self.system_matrix());
    }
}

/// Selection rates [1/min] that may depend on the grinding time and on the current state.
pub trait SelectionRates: Sync {
    /// Writes the selection rate of every class (pan last, 0) at `time_min` for the
    /// class masses `state`.
    fn selection_rates(&self, time_min: f64, state: &[f64], rates: &mut [f64]);
}

/// Batch grinding with a fixed breakage distribution and selection rates from a
/// [`SelectionRates`] model: D1 with `S_i = S_i(t, w)`.
#[derive(Debug, Clone)]
pub struct VariableRateGrinding<R> {
    breakage: BreakageMatrix,
    rates: R,
}

impl<R: SelectionRates> VariableRateGrinding<R> {
    /// The model with breakage distribution `breakage` and rate model `rates`.
    pub fn new(breakage: BreakageMatrix, rates: R) -> Self {
        Self { breakage, rates }
    }

    /// The rate model.
    pub fn rate_model(&self) -> &R {
        &self.rates
    }

    /// `dw = (b - I) x` for the breakage flux `x_k = S_k w_k`, computed in place: `flux`
    /// holds `x` on entry and the derivative on return (rows from the bottom up, so each
    /// uses only original entries above it).
    fn apply_breakage(&self, flux: &mut [f64]) {
        let n = flux.len();
        let b = self.breakage.distribution_row_major();
        for i in (0..n).rev() {
            let row = &b[i * n..i * n + i];
            let birth: f64 = row.iter().zip(&flux[..i]).map(|(c, x)| c * x).sum();
            flux[i] = birth - flux[i];
        }
    }
}

impl<R: SelectionRates> GrindingKinetics for VariableRateGrinding<R> {
    fn n_states(&self) -> usize {
        self.breakage.n_classes()
    }

    fn rates_of_change(&self, time_min: f64, state: &[f64], derivative: &mut [f64]) {
        self.rates.selection_rates(time_min, state, derivative);
        for (d, w) in derivative.iter_mut().zip(state) {
            *d *= w;
        }
        self.apply_breakage(derivative);
    }

    /// `J = (b - I) M` with `M = d(S∘w)/dw` by forward differences on the rates only; the
    /// `(b - I)` factor keeps every column sum at zero, so implicit steps conserve mass.
    fn jacobian(&self, time_min: f64, state: &[f64], jacobian: &mut DMatrix<f64>) {
        let n = self.n_states();
        let mut flux0 = vec![0.0; n];
        let mut flux1 = vec![0.0; n];
        self.rates.selection_rates(time_min, state, &mut flux0);
        for (f, w) in flux0.iter_mut().zip(state) {
            *f *= w;
        }
        let mut y = state.to_vec();
        let mut column = vec![0.0; n];
        for j in 0..n {
            let h = 1e-7 * (1.0 + state[j].abs());
            y[j] = state[j] + h;
            self.rates.selection_rates(time_min, &y, &mut flux1);
            y[j] = state[j];
            for k in 0..n {
                let flux = flux1[k] * if k == j { state[k] + h } else { state[k] };
                column[k] = (flux - flux0[k]) / h;
            }
            self.apply_breakage(&mut column);
            for i in 0..n {
                jacobian[(i, j)] = column[i];
            }
        }
    }
}

/// Constant rates as a [`SelectionRates`] model: the linear case, useful to check the
/// general integrator against the exact solver.
#[derive(Debug, Clone)]
pub struct ConstantRates(pub Vec<f64>);

impl SelectionRates for ConstantRates {
    fn selection_rates(&self, _time_min: f64, _state: &[f64], rates: &mut [f64]) {
        rates.copy_from_slice(&self.0);
    }
}
