//! # Gaussian quadrature of a distribution: nodes and weights for mixtures
//!
//! Where a model averages over a continuous distribution (rates or energies that vary
//! among the particles of one class), the average is a weighted sum over a few nodes.
//! The rules here are Gaussian: an `n`-node rule integrates every polynomial of degree
//! up to `2n - 1` against the density exactly, so the mean of the multiplier is kept.
//! They are computed by the Golub-Welsch algorithm (the nodes are the eigenvalues of
//! the Jacobi matrix of the orthogonal polynomials' three-term recurrence, the weights
//! the squared first components of its eigenvectors), so one function serves every
//! order and, for the gamma rule, every shape a fit asks for.
//!
//! - [`normal_rule`]: a standard normal variable (probabilists' Gauss-Hermite), and
//!   [`lognormal_rule`] the log-normal multiplier of mean 1 it gives;
//! - [`gamma_rule`]: a gamma variable of mean 1 and shape `k` (generalised
//!   Gauss-Laguerre, `alpha = k - 1`), coefficient of variation `1 / sqrt(k)`.
//!
//! ## References
//! - Golub, G.H., Welsch, J.H. (1969). Calculation of Gauss quadrature rules.
//!   Mathematics of Computation 23, 221-230.
//! - Abramowitz, M., Stegun, I.A. (1964). Handbook of Mathematical Functions, tables
//!   25.9 (Laguerre) and 25.10 (Hermite), the tables the unit tests check against.

use nalgebra::{DMatrix, SymmetricEigen};

/// One node of a rule: the value of the variable and its probability weight (the
/// weights of a rule sum to 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Node {
    /// The variable's value at the node [unit of the variable].
    pub value: f64,
    /// Its probability weight [-].
    pub weight: f64,
}

/// The Gaussian rule of the Jacobi matrix with `diagonal` and `off_diagonal` (one
/// shorter), for a density of total mass 1: nodes in increasing order.
fn golub_welsch(diagonal: &[f64], off_diagonal: &[f64]) -> Vec<Node> {
    let n = diagonal.len();
    let jacobi = DMatrix::from_fn(n, n, |i, j| {
        if i == j {
            diagonal[i]
        } else if i + 1 == j {
            off_diagonal[i]
        } else if j + 1 == i {
            off_diagonal[j]
        } else {
            0.0
        }
    });
    let eigen = SymmetricEigen::new(jacobi);
    let mut nodes: Vec<Node> = (0..n)
        .map(|k| Node {
            value: eigen.eigenvalues[k],
            weight: eigen.eigenvectors[(0, k)].powi(2),
        })
        .collect();
    let total: f64 = nodes.iter().map(|q| q.weight).sum();
    nodes.iter_mut().for_each(|q| q.weight /= total);
    nodes.sort_by(|a, b| a.value.total_cmp(&b.value));
    nodes
}

/// The `n`-node Gaussian rule of a standard normal variable `z` (probabilists'
/// Gauss-Hermite: `He_{k+1} = z He_k - k He_{k-1}`). `n >= 1`; weights sum to 1.
pub fn normal_rule(n: usize) -> Vec<Node> {
    let n = n.max(1);
    let off: Vec<f64> = (1..n).map(|k| (k as f64).sqrt()).collect();
    golub_welsch(&vec![0.0; n], &off)
}

/// The `n`-node rule of a log-normal multiplier `exp(sigma z)` [-] scaled to mean 1: the
/// normal rule's nodes `z` mapped, each value divided by the rule's own mean of
/// `exp(sigma z)` (`exp(sigma^2 / 2)` up to the quadrature error), so the weighted mean
/// of the values is 1 to round-off. Weights as [`normal_rule`]'s.
pub fn lognormal_rule(n: usize, sigma: f64) -> Vec<Node> {
    let mut nodes: Vec<Node> = normal_rule(n)
        .iter()
        .map(|q| Node {
            value: (sigma * q.value).exp(),
            weight: q.weight,
        })
        .collect();
    let mean: f64 = nodes.iter().map(|q| q.weight * q.value).sum();
    nodes.iter_mut().for_each(|q| q.value /= mean);
    nodes
}

/// The `n`-node Gaussian rule of a gamma variable of mean 1 and shape `shape` (> 0),
/// i.e. coefficient of variation `1 / sqrt(shape)` [-]: the generalised Gauss-Laguerre
/// rule of `alpha = shape - 1`, nodes divided by `shape`. `None` for a shape that is not
/// positive and finite.
pub fn gamma_rule(n: usize, shape: f64) -> Option<Vec<Node>> {
    if !(shape > 0.0 && shape.is_finite()) {
        return None;
    }
    let n = n.max(1);
    let alpha = shape - 1.0;
    let diagonal: Vec<f64> = (0..n).map(|k| 2.0 * k as f64 + alpha + 1.0).collect();
    let off: Vec<f64> = (1..n)
        .map(|k| (k as f64 * (k as f64 + alpha)).sqrt())
        .collect();
    let mut nodes = golub_welsch(&diagonal, &off);
    nodes.iter_mut().for_each(|q| q.value /= shape);
    Some(nodes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Abramowitz & Stegun table 25.10 (physicists' Hermite, n = 7): `x_k`, `w_k`;
    /// the probabilists' node is `sqrt(2) x_k`, its weight `w_k / sqrt(pi)`.
    const AS_HERMITE_7: [(f64, f64); 4] = [
        (0.0, 0.810_264_617_556_807_3),
        (0.816_287_882_858_964_7, 0.425_607_252_610_127_8),
        (1.673_551_628_767_471_4, 0.054_515_582_819_127_03),
        (2.651_961_356_835_233_4, 0.000_971_781_245_099_519_2),
    ];

    #[test]
    fn the_normal_rule_is_abramowitz_and_stegun_table_25_10() {
        let rule = normal_rule(7);
        assert_eq!(rule.len(), 7);
        for (k, &(x, w)) in AS_HERMITE_7.iter().enumerate() {
            let q = rule[3 + k];
            let z = std::f64::consts::SQRT_2 * x;
            assert!((q.value - z).abs() < 1e-13, "node {k}: {} vs {z}", q.value);
            let p = w / std::f64::consts::PI.sqrt();
            assert!(
                (q.weight - p).abs() < 1e-14,
                "weight {k}: {} vs {p}",
                q.weight
            );
            // Symmetric.
            assert!((rule[3 - k].value + q.value).abs() < 1e-13);
        }
    }

    #[test]
    fn the_normal_rule_integrates_the_moments_and_the_lognormal_mean() {
        for n in [1, 2, 5, 7, 12] {
            let rule = normal_rule(n);
            let moment = |p: i32| rule.iter().map(|q| q.weight * q.value.powi(p)).sum::<f64>();
            assert!((moment(0) - 1.0).abs() < 1e-14, "n = {n}");
            if n >= 2 {
                assert!((moment(2) - 1.0).abs() < 1e-13, "n = {n}");
            }
            if n >= 3 {
                assert!((moment(4) - 3.0).abs() < 1e-12, "n = {n}");
            }
        }
        // E exp(sigma z) = exp(sigma^2 / 2): to 1e-6 with 12 nodes at sigma = 1.
        let rule = normal_rule(12);
        let mean: f64 = rule.iter().map(|q| q.weight * q.value.exp()).sum();
        assert!((mean - 0.5f64.exp()).abs() < 1e-6, "{mean}");
    }

    #[test]
    fn the_lognormal_rule_has_mean_one_and_the_normal_rules_weights() {
        let (n, sigma) = (5, 1.2);
        let rule = lognormal_rule(n, sigma);
        let normal = normal_rule(n);
        let mean: f64 = rule.iter().map(|q| q.weight * q.value).sum();
        assert!((mean - 1.0).abs() < 1e-14, "{mean}");
        for (q, z) in rule.iter().zip(&normal) {
            assert_eq!(q.weight, z.weight);
            // Ratios of values are those of exp(sigma z).
            let ratio = q.value / rule[n / 2].value;
            assert!((ratio - (sigma * z.value).exp()).abs() < 1e-12 * ratio.max(1.0));
        }
    }

    /// Abramowitz & Stegun table 25.9 (Laguerre, alpha = 0, n = 4): the shape-1 rule.
    #[test]
    fn the_gamma_rule_of_shape_one_is_abramowitz_and_stegun_table_25_9() {
        let table = [
            (0.322_547_689_619_392, 0.603_154_104_341_634),
            (1.745_761_101_158_347, 0.357_418_692_437_800),
            (4.536_620_296_921_128, 0.038_887_908_515_005),
            (9.395_070_912_301_133, 0.000_539_294_705_561),
        ];
        let rule = gamma_rule(4, 1.0).unwrap();
        for (q, (x, w)) in rule.iter().zip(table) {
            assert!((q.value - x).abs() < 1e-12, "{} vs {x}", q.value);
            assert!((q.weight - w).abs() < 1e-12, "{} vs {w}", q.weight);
        }
    }

    #[test]
    fn the_gamma_rule_keeps_mean_and_variance_and_matches_the_laplace_transform() {
        for shape in [0.3, 1.0, 2.5, 40.0, 1e6] {
            let rule = gamma_rule(7, shape).unwrap();
            let moment = |p: i32| rule.iter().map(|q| q.weight * q.value.powi(p)).sum::<f64>();
            assert!((moment(0) - 1.0).abs() < 1e-13, "shape {shape}");
            assert!(
                (moment(1) - 1.0).abs() < 1e-10,
                "shape {shape}: {}",
                moment(1)
            );
            let variance = moment(2) - moment(1).powi(2);
            assert!(
                (variance - 1.0 / shape).abs() < 1e-9 * (1.0 + 1.0 / shape),
                "shape {shape}: {variance}"
            );
            assert!(rule.iter().all(|q| q.value > 0.0));
        }
        // E exp(-s m) = (1 + s / k)^-k, the survival of a class with gamma rates.
        let (shape, s) = (2.0, 1.5);
        let rule = gamma_rule(12, shape).unwrap();
        let survival: f64 = rule.iter().map(|q| q.weight * (-s * q.value).exp()).sum();
        let exact = (1.0 + s / shape).powf(-shape);
        assert!((survival - exact).abs() < 1e-8, "{survival} vs {exact}");
        assert!(gamma_rule(5, 0.0).is_none());
        assert!(gamma_rule(5, f64::NAN).is_none());
    }
}
