//! # Breakage functions: where broken material goes
//!
//! - The cumulative breakage function `B_ij` (D2) is the fraction of the primary progeny of
//!   parent class `j` that passes the **top of daughter class `i`** (`i > j`), so
//!   `B_{j+1,j} = 1` (docs/theory.md §3 size convention).
//! - The breakage distribution `b_ij = B_ij - B_{i+1,j}` is the fraction that lands in
//!   class `i`; for the pan `b_{n,j} = B_{n,j}`. Columns of `b` sum to 1: breakage
//!   conserves mass.
//! - [`AustinBreakage`] is Austin's D6,
//!   `B_ij = Phi_j (s_{i-1}/s_j)^gamma + (1 - Phi_j)(s_{i-1}/s_j)^beta`,
//!   `Phi_j = min(1, Phi (s_j/s_1)^(-delta))`; `delta = 0` is the normalisable case.
//!
//! [`BreakageMatrix`] holds a validated `B` and `b`. It refuses (never renormalises)
//! anything that is not a distribution: `B` outside [0, 1], `B` increasing down a column,
//! `B_{j+1,j} != 1`, negative `b`, or columns of `b` not summing to 1 within 1e-12.
//! Silent renormalisation would hide a wrong model.

use crate::error::ModelError;
use crate::sizes::SizeClasses;
use serde::{Deserialize, Serialize};

/// Tolerance on the column sums of `b` and on `B_{j+1,j} = 1`.
pub const COLUMN_SUM_TOLERANCE: f64 = 1e-12;

/// Austin's cumulative breakage function (D6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AustinBreakage {
    /// Fraction of the progeny in the fine (gamma) branch for the top class, 0 <= Phi <= 1.
    pub phi: f64,
    /// Exponent of the fine branch (slope of B at fine sizes) [-], typically 0.5-1.5.
    pub gamma: f64,
    /// Exponent of the coarse branch [-], typically 2.5-6.
    pub beta: f64,
    /// Non-normalisability: `Phi_j = Phi (s_j / s_1)^(-delta)`; 0 means B depends only on
    /// the size ratio [-].
    pub delta: f64,
}

impl AustinBreakage {
    /// A normalisable Austin breakage function (`delta = 0`).
    pub fn normalisable(phi: f64, gamma: f64, beta: f64) -> Self {
        Self {
            phi,
            gamma,
            beta,
            delta: 0.0,
        }
    }

    /// `Phi_j` of the parent class retained on sieve `parent_sieve_mm`, given the coarsest
    /// sieve `top_sieve_mm` (`s_1`): `min(1, Phi (s_j/s_1)^-delta)` (docs/theory.md §6.3
    /// (a)). The saturation at 1 (every fragment on the fine branch) is reached over the
    /// fine parents when `delta > 0` is strong.
    pub fn phi_for(&self, parent_sieve_mm: f64, top_sieve_mm: f64) -> f64 {
        if self.delta == 0.0 {
            self.phi
        } else {
            (self.phi * (parent_sieve_mm / top_sieve_mm).powf(-self.delta)).min(1.0)
        }
    }

    /// `B` at a size ratio `ratio = s_{i-1}/s_j <= 1` for a parent with fine fraction `phi_j`.
    pub fn cumulative_at(&self, ratio: f64, phi_j: f64) -> f64 {
        phi_j * ratio.powf(self.gamma) + (1.0 - phi_j) * ratio.powf(self.beta)
    }

    /// Checks that the parameters describe a distribution: finite, `0 <= Phi <= 1`,
    /// `gamma > 0`, `beta > 0`.
    pub fn validate(&self) -> Result<(), ModelError> {
        let all_finite = [self.phi, self.gamma, self.beta, self.delta]
            .iter()
            .all(|v| v.is_finite());
        if !all_finite {
            return Err(ModelError::Breakage(format!(
                "parameters must be finite: {self:?}"
            )));
        }
        if !(0.0..=1.0).contains(&self.phi) {
            return Err(ModelError::Breakage(format!(
                "phi = {} is outside [0, 1]",
                self.phi
            )));
        }
        if self.gamma <= 0.0 {
            return Err(ModelError::Breakage(format!(
                "gamma = {} must be > 0",
                self.gamma
            )));
        }
        if self.beta <= 0.0 {
            return Err(ModelError::Breakage(format!(
                "beta = {} must be > 0",
                self.beta
            )));
        }
        Ok(())
    }

    /// The validated breakage matrix on `classes`. Fails if some `Phi_j` leaves [0, 1]
    /// (possible with `delta != 0` over a wide size range).
    pub fn matrix(&self, classes: &SizeClasses) -> Result<BreakageMatrix, ModelError> {
        self.validate()?;
        let n = classes.n_classes();
        let s = classes.sieves_mm();
        let mut cumulative = vec![0.0; n * n];
        for j in 0..n - 1 {
            let phi_j = self.phi_for(s[j], s[0]);
            if !(0.0..=1.0).contains(&phi_j) {
                return Err(ModelError::Breakage(format!(
                    "Phi_j = {phi_j:.4} for parent class {} ({}) is outside [0, 1] \
                     (phi = {}, delta = {})",
                    j + 1,
                    classes.label(j),
                    self.phi,
                    self.delta
                )));
            }
            for i in j + 1..n {
                let ratio = classes.upper_size_mm(i) / s[j];
                cumulative[i * n + j] = self.cumulative_at(ratio, phi_j);
            }
        }
        BreakageMatrix::from_cumulative(n, cumulative)
    }
}

/// A breakage function: a rule giving the breakage matrix on a set of size classes.
#[derive(Debug, Clone, PartialEq)]
pub enum BreakageFunction {
    /// Austin's D6.
    Austin(AustinBreakage),
    /// Tabulated cumulative breakage: for each parent class `j` (all but the pan), the
    /// values `B_{j+1,j} (= 1), B_{j+2,j}, ..., B_{n,j}` down to the pan.
    Tabulated {
        /// One column per parent class, coarsest parent first.
        columns: Vec<Vec<f64>>,
    },
}

impl BreakageFunction {
    /// A D6 of its own for every parent: parent `j` (retained on sieve `s_j` \[mm\])
    /// breaks by the [`AustinBreakage`] `d6(j)` gives, `B_ij = cumulative_at(x_i / s_j,
    /// phi)` with `x_i` the upper size of class `i` and `phi` that D6's own (already
    /// the parent's `Phi_j`). `d6` may refuse a parent (its error is returned). Tabulated.
    pub fn per_parent(
        classes: &SizeClasses,
        mut d6: impl FnMut(usize) -> Result<AustinBreakage, ModelError>,
    ) -> Result<BreakageFunction, ModelError> {
        let n = classes.n_classes();
        let s = classes.sieves_mm();
        let columns = (0..n - 1)
            .map(|j| {
                let b = d6(j)?;
                Ok((j + 1..n)
                    .map(|i| b.cumulative_at(classes.upper_size_mm(i) / s[j], b.phi))
                    .collect())
            })
            .collect::<Result<Vec<Vec<f64>>, ModelError>>()?;
        Ok(BreakageFunction::Tabulated { columns })
    }

    /// The validated breakage matrix of this function on `classes`.
    pub fn matrix(&self, classes: &SizeClasses) -> Result<BreakageMatrix, ModelError> {
        match self {
            BreakageFunction::Austin(a) => a.matrix(classes),
            BreakageFunction::Tabulated { columns } => {
                let n = classes.n_classes();
                if columns.len() != n - 1 {
                    return Err(ModelError::Dimension(format!(
                        "{} tabulated breakage columns for {} parent classes",
                        columns.len(),
                        n - 1
                    )));
                }
                let mut cumulative = vec![0.0; n * n];
                for (j, col) in columns.iter().enumerate() {
                    if col.len() != n - 1 - j {
                        return Err(ModelError::Dimension(format!(
                            "breakage column of parent class {} ({}) has {} values; it needs \
                             {} (B of every class below it, down to the pan)",
                            j + 1,
                            classes.label(j),
                            col.len(),
                            n - 1 - j
                        )));
                    }
                    for (offset, &v) in col.iter().enumerate() {
                        cumulative[(j + 1 + offset) * n + j] = v;
                    }
                }
                BreakageMatrix::from_cumulative(n, cumulative)
            }
        }
    }
}

/// A validated breakage matrix on `n` classes (pan last): cumulative `B` and distribution
/// `b`, both lower triangular (`i > j`), stored row-major `[i * n + j]`.
#[derive(Debug, Clone, PartialEq)]
pub struct BreakageMatrix {
    n: usize,
    cumulative: Vec<f64>,
    distribution: Vec<f64>,
}

impl BreakageMatrix {
    /// From cumulative values `B_ij` (row-major `n x n`; only `i > j` is read). Validates
    /// (see module docs) and derives `b` by D2.
    pub fn from_cumulative(n: usize, cumulative: Vec<f64>) -> Result<Self, ModelError> {
        if cumulative.len() != n * n || n < 2 {
            return Err(ModelError::Dimension(format!(
                "cumulative breakage has {} entries for {n} classes",
                cumulative.len()
            )));
        }
        let mut clean = vec![0.0; n * n];
        let mut distribution = vec![0.0; n * n];
        for j in 0..n - 1 {
            let first = cumulative[(j + 1) * n + j];
            if (first - 1.0).abs() > COLUMN_SUM_TOLERANCE {
                return Err(ModelError::Breakage(format!(
                    "B[{}][{}] = {first}: all progeny of class {} must pass its own lower \
                     sieve, so B_(j+1,j) = 1",
                    j + 2,
                    j + 1,
                    j + 1
                )));
            }
            for i in j + 1..n {
                let v = cumulative[i * n + j];
                if !v.is_finite()
                    || !(-COLUMN_SUM_TOLERANCE..=1.0 + COLUMN_SUM_TOLERANCE).contains(&v)
                {
                    return Err(ModelError::Breakage(format!(
                        "B[{}][{}] = {v} is outside [0, 1]",
                        i + 1,
                        j + 1
                    )));
                }
                if i > j + 1 && v > cumulative[(i - 1) * n + j] + COLUMN_SUM_TOLERANCE {
                    return Err(ModelError::Breakage(format!(
                        "B increases down column {}: B[{}][{}] = {} < B[{}][{}] = {v}; the \
                         fraction passing a smaller size cannot be larger",
                        j + 1,
                        i,
                        j + 1,
                        cumulative[(i - 1) * n + j],
                        i + 1,
                        j + 1
                    )));
                }
                clean[i * n + j] = v;
            }
            for i in j + 1..n {
                let below = if i + 1 < n {
                    clean[(i + 1) * n + j]
                } else {
                    0.0
                };
                distribution[i * n + j] = clean[i * n + j] - below;
            }
        }
        let m = Self {
            n,
            cumulative: clean,
            distribution,
        };
        m.check_distribution()?;
        Ok(m)
    }

    /// From the distribution `b_ij` directly (row-major `n x n`, `i > j` read). Validates
    /// non-negativity and unit column sums; never renormalises.
    pub fn from_distribution(n: usize, distribution: Vec<f64>) -> Result<Self, ModelError> {
        if distribution.len() != n * n || n < 2 {
            return Err(ModelError::Dimension(format!(
                "breakage distribution has {} entries for {n} classes",
                distribution.len()
            )));
        }
        let mut clean = vec![0.0; n * n];
        let mut cumulative = vec![0.0; n * n];
        for j in 0..n - 1 {
            let mut acc = 0.0;
            for i in (j + 1..n).rev() {
                let v = distribution[i * n + j];
                clean[i * n + j] = v;
                acc += v;
                cumulative[i * n + j] = acc;
            }
        }
        let m = Self {
            n,
            cumulative,
            distribution: clean,
        };
        m.check_distribution()?;
        Ok(m)
    }

    fn check_distribution(&self) -> Result<(), ModelError> {
        let n = self.n;
        for j in 0..n - 1 {
            let mut sum = 0.0;
            for i in j + 1..n {
                let v = self.distribution[i * n + j];
                if !v.is_finite() || v < -COLUMN_SUM_TOLERANCE {
                    return Err(ModelError::Breakage(format!(
                        "b[{}][{}] = {v} is negative: breakage cannot create negative mass",
                        i + 1,
                        j + 1
                    )));
                }
                sum += v;
            }
            if (sum - 1.0).abs() > COLUMN_SUM_TOLERANCE {
                return Err(ModelError::Breakage(format!(
                    "column {} of b sums to {sum:.15} (must be 1 within {COLUMN_SUM_TOLERANCE:e}): \
                     breakage must conserve mass",
                    j + 1
                )));
            }
        }
        Ok(())
    }

    /// Number of size classes (pan included).
    pub fn n_classes(&self) -> usize {
        self.n
    }

    /// `b_ij`: fraction of broken class-`j` material that lands in class `i` (0 unless `i > j`).
    #[inline]
    pub fn distribution(&self, i: usize, j: usize) -> f64 {
        self.distribution[i * self.n + j]
    }

    /// `B_ij`: fraction of the progeny of class `j` passing the top of class `i` (0 unless `i > j`).
    pub fn cumulative(&self, i: usize, j: usize) -> f64 {
        self.cumulative[i * self.n + j]
    }

    /// The distribution `b` as a row-major `n x n` slice (strictly lower triangular).
    pub fn distribution_row_major(&self) -> &[f64] {
        &self.distribution
    }

    /// The cumulative column `B_{j+1..n, j}` of parent `j`, i.e. the B curve of that feed
    /// class, starting with `B_{j+1,j} = 1`.
    pub fn cumulative_column(&self, j: usize) -> Vec<f64> {
        (j + 1..self.n).map(|i| self.cumulative(i, j)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn classes() -> SizeClasses {
        SizeClasses::new(crate::sizes::sqrt2_series(2.36, 0.075)).unwrap()
    }

    #[test]
    fn austin_matrix_follows_the_convention_and_conserves_mass() {
        let c = classes();
        let a = AustinBreakage::normalisable(0.6, 0.9, 4.0);
        let m = a.matrix(&c).unwrap();
        let n = c.n_classes();
        for j in 0..n - 1 {
            assert_relative_eq!(m.cumulative(j + 1, j), 1.0, epsilon = 1e-15);
            let sum: f64 = (j + 1..n).map(|i| m.distribution(i, j)).sum();
            assert_relative_eq!(sum, 1.0, epsilon = 1e-12);
        }
        // Hand check of one entry: B_31 for sieves 2.36, 1.70, 1.18...: ratio s_2/s_0
        // (0-based: upper size of class 2 is the sieve 1.70, parent 0 on 2.36).
        let r: f64 = 1.70 / 2.36;
        assert_relative_eq!(
            m.cumulative(2, 0),
            0.6 * r.powf(0.9) + 0.4 * r.powf(4.0),
            epsilon = 1e-15
        );
    }

    #[test]
    fn normalisable_b_depends_only_on_the_size_ratio_on_a_geometric_series() {
        let c = SizeClasses::new((0..8).map(|k| 2.0 * 0.5f64.sqrt().powi(k)).collect()).unwrap();
        let m = AustinBreakage::normalisable(0.5, 1.0, 3.5)
            .matrix(&c)
            .unwrap();
        assert_relative_eq!(m.distribution(3, 1), m.distribution(5, 3), epsilon = 1e-14);
        let nn = AustinBreakage {
            delta: 0.2,
            ..AustinBreakage::normalisable(0.5, 1.0, 3.5)
        };
        let m2 = nn.matrix(&c).unwrap();
        assert!((m2.distribution(3, 1) - m2.distribution(5, 3)).abs() > 1e-4);
    }

    #[test]
    fn invalid_tables_are_refused_not_renormalised() {
        let c = SizeClasses::new(vec![2.0, 1.0, 0.5]).unwrap();
        // Increasing down the column.
        let e = BreakageFunction::Tabulated {
            columns: vec![vec![1.0, 0.3, 0.4], vec![1.0, 0.2], vec![1.0]],
        }
        .matrix(&c)
        .unwrap_err()
        .to_string();
        assert!(e.contains("increases down column 1"), "{e}");
        // B above 1.
        let e = BreakageFunction::Tabulated {
            columns: vec![vec![1.0, 1.2, 0.1], vec![1.0, 0.2], vec![1.0]],
        }
        .matrix(&c)
        .unwrap_err()
        .to_string();
        assert!(e.contains("outside [0, 1]"), "{e}");
        // First entry not 1.
        let e = BreakageFunction::Tabulated {
            columns: vec![vec![0.9, 0.3, 0.1], vec![1.0, 0.2], vec![1.0]],
        }
        .matrix(&c)
        .unwrap_err()
        .to_string();
        assert!(e.contains("B_(j+1,j) = 1"), "{e}");
        // b columns not summing to one.
        let n = 4;
        let mut b = vec![0.0; n * n];
        b[n] = 0.5;
        b[2 * n] = 0.4;
        b[2 * n + 1] = 1.0;
        b[3 * n + 2] = 1.0;
        let e = BreakageMatrix::from_distribution(n, b.clone())
            .unwrap_err()
            .to_string();
        assert!(e.contains("column 1 of b sums to 0.9"), "{e}");
        b[3 * n] = 0.2;
        b[2 * n] = -0.1;
        b[n] = 0.9;
        let e = BreakageMatrix::from_distribution(n, b)
            .unwrap_err()
            .to_string();
        assert!(e.contains("negative"), "{e}");
        // A strong delta saturates Phi_j at 1: the finest parent's B is then the fine
        // branch alone, (s_{i-1}/s_j)^gamma.
        let strong = AustinBreakage {
            delta: 2.0,
            ..AustinBreakage::normalisable(0.8, 1.0, 4.0)
        };
        let s = c.sieves_mm();
        let j = c.n_classes() - 2;
        assert_eq!(strong.phi_for(s[j], s[0]), 1.0);
        assert!(strong.phi_for(s[0], s[0]) == 0.8);
        let m = strong.matrix(&c).unwrap();
        let column = m.cumulative_column(j);
        let ratio = c.upper_size_mm(j + 1) / s[j];
        assert!((column[0] - ratio.powf(1.0)).abs() < 1e-15, "{column:?}");
    }

    #[test]
    fn tabulated_and_distribution_constructors_agree() {
        let c = classes();
        let m = AustinBreakage::normalisable(0.7, 0.8, 5.0)
            .matrix(&c)
            .unwrap();
        let columns: Vec<Vec<f64>> = (0..c.n_classes() - 1)
            .map(|j| m.cumulative_column(j))
            .collect();
        let t = BreakageFunction::Tabulated { columns }.matrix(&c).unwrap();
        let d =
            BreakageMatrix::from_distribution(c.n_classes(), m.distribution_row_major().to_vec())
                .unwrap();
        for (x, y) in t
            .distribution_row_major()
            .iter()
            .zip(m.distribution_row_major())
        {
            assert_relative_eq!(x, y, epsilon = 1e-15);
        }
        for (x, y) in d
            .distribution_row_major()
            .iter()
            .zip(m.distribution_row_major())
        {
            assert_relative_eq!(x, y, epsilon = 1e-15);
        }
    }
}
