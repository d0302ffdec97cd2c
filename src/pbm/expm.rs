//! # The exponential of a lower-triangular matrix
//!
//! The linear batch equation D1, `dw/dt = A w` with `A = (b - I) diag(S)`, has a
//! lower-triangular system matrix (breakage only sends mass to finer classes), so
//! `w(t) = exp(A t) w(0)` and every power and product of `A` stays lower triangular.
//! This module evaluates that exponential for the batch solvers
//! ([`crate::pbm::batch`] and the diagnosis's effect models) wherever Reid's closed form
//! (D3) is not accurate enough:
//!
//! - [`lower_triangular_exponential`]: scaling and squaring. `M = A t / 2^s` with
//!   `||M||_inf <= 1/2`, Horner's rule for the Taylor polynomial of degree
//!   [`TAYLOR_DEGREE`] (truncation below 2.3e-17), `s` squarings, each followed by the
//!   exact diagonal `exp(a_ii t 2^(j - s))` (Al-Mohy & Higham 2009): the round-off of the
//!   diagonal, which squaring would double every time, never feeds the entries below it.
//!   Products of lower-triangular matrices cost `n^3/6` multiply-adds, so this is an
//!   order of magnitude faster than nalgebra's general Pade exponential, which it matches
//!   to 1e-13 (tested against it).
//! - [`StepExponentials`]: the states at a list of output times. When the times are whole
//!   multiples of a common step (0.5 min for the usual 0.5, 1, 2, 5, ... 30 min), one
//!   `exp(A step)` is computed and squared into the ladder `exp(A step 2^k)`, and the
//!   interval to each next time takes one ladder rung per binary digit of its number of
//!   steps (13 products with a vector for those eight times instead of 60); otherwise one
//!   exponential per distinct interval. `exp(A (t1 + t2)) = exp(A t2) exp(A t1)` holds
//!   exactly for one matrix, so stepping changes only round-off.
//! - [`lower_triangular_product`], [`lower_triangular_apply`]: the kernels. They sum
//!   four rows (or columns) as independent chains in the plain loop's order, relying on
//!   the zeros stored above the diagonal, so they give the plain loop's values exactly in
//!   about three quarters of its time (`cargo bench --bench predict`).
//!
//! Matrices are row-major `n x n` slices (`a[i * n + j]`), the layout of
//! [`crate::pbm::BatchGrinding::system_matrix_row_major`].
//!
//! ## References
//! - Higham, N.J. (2005). The scaling and squaring method for the matrix exponential
//!   revisited. SIAM J. Matrix Anal. Appl. 26, 1179-1193.
//! - Al-Mohy, A.H., Higham, N.J. (2009). A new scaling and squaring algorithm for the
//!   matrix exponential. SIAM J. Matrix Anal. Appl. 31, 970-989.

/// Most steps of the common time step [`StepExponentials::states`] takes before it
/// exponentiates each distinct output interval instead.
const MAX_COMMON_STEPS: u64 = 4000;

/// Exponentials `exp(A dt)` of one lower-triangular matrix `A` by step `dt`, each
/// computed once ([`lower_triangular_exponential`]).
#[derive(Debug, Clone, Default)]
pub struct StepExponentials {
    steps: Vec<(f64, Vec<f64>)>,
    /// `exp(A step 2^k)`, `k = 0, 1, ...`, with the step of the first (see `ladder`).
    ladder: Vec<(f64, Vec<f64>)>,
    scratch: Vec<f64>,
}

/// The largest step dividing every interval of `times_min`, with the number of such
/// steps to the last time; `None` if that number is too large or a time is not a whole
/// number of micro-minutes (1e-6 min) up to round-off. The round-off allowed is a few
/// units in the last place: accepting more would move an output time (a time of
/// 1.5709469 min taken as 1.570947 misplaces the state by `S dt`, 1e-9 of the feed).
fn common_step(times_min: &[f64]) -> Option<(f64, u64)> {
    let units: Vec<u64> = times_min
        .iter()
        .map(|&t| {
            let u = (t * 1e6).round();
            ((u / 1e6 - t).abs() <= 4.0 * f64::EPSILON * t).then_some(u as u64)
        })
        .collect::<Option<_>>()?;
    let gcd = |mut a: u64, mut b: u64| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let g = units.iter().fold(0, |g, &u| gcd(g, u));
    let last = *units.last()?;
    // Divided, not multiplied by the inexact 1e-6: 0.1 min comes out as 0.1.
    (g > 0 && last / g <= MAX_COMMON_STEPS).then(|| (g as f64 / 1e6, last / g))
}

impl StepExponentials {
    /// `exp(A dt)` (row-major) of the `n x n` row-major lower-triangular `a`, computed on
    /// first use. All calls must pass the same `a`.
    pub fn get(&mut self, a: &[f64], n: usize, dt: f64) -> &[f64] {
        let k = match self.steps.iter().position(|(d, _)| *d == dt) {
            Some(k) => k,
            None => {
                let mut e = vec![0.0; n * n];
                lower_triangular_exponential(a, n, dt, &mut e, &mut self.scratch);
                self.steps.push((dt, e));
                self.steps.len() - 1
            }
        };
        &self.steps[k].1
    }

    /// `exp(A step 2^k)` for `k = 0..=levels`: the first computed by
    /// [`lower_triangular_exponential`], each next one its square with the diagonal
    /// recomputed exactly: the arithmetic `lower_triangular_exponential` itself does for
    /// a longer step (more squarings of a scaled Taylor polynomial, Al-Mohy & Higham's
    /// exact diagonal after each), so a level is as accurate as its direct exponential.
    fn ladder(&mut self, a: &[f64], n: usize, step: f64, levels: usize) -> &[(f64, Vec<f64>)] {
        if self.ladder.first().is_some_and(|(d, _)| *d != step) {
            self.ladder.clear();
        }
        if self.ladder.is_empty() {
            let e = self.get(a, n, step).to_vec();
            self.ladder.push((step, e));
        }
        while self.ladder.len() <= levels {
            let (d, last) = self.ladder.last().expect("the first level is there");
            let d = 2.0 * d;
            let mut squared = vec![0.0; n * n];
            lower_triangular_product(last, last, n, &mut squared);
            for i in 0..n {
                squared[i * n + i] = (a[i * n + i] * d).exp();
            }
            self.ladder.push((d, squared));
        }
        &self.ladder[..=levels]
    }

    /// `exp(A t) w0` for every time of `times_min` (non-decreasing) into `out` (`n_times
    /// x n`, row-major). When the times are multiples of a common step (0.5 min for the
    /// usual 0.5, 1, 2, 5, ... 30 min) the interval to each next time, `k` steps, is
    /// taken as one product per binary digit of `k` with the ladder `exp(A step 2^j)`
    /// (each the square of the one before): for 0.5, 1, 2, 5, 10, 15, 20, 30 min, 13
    /// triangular products with a vector and 4 squarings instead of 60 products. Otherwise
    /// one exponential per distinct interval. `exp(A (t1 + t2)) = exp(A t2) exp(A t1)`
    /// holds exactly for one matrix, so only round-off changes.
    pub fn states(&mut self, a: &[f64], n: usize, w0: &[f64], times_min: &[f64], out: &mut [f64]) {
        let mut w = w0.to_vec();
        let mut next = vec![0.0; n];
        let common = common_step(times_min);
        let mut previous = 0.0;
        let mut at_step = 0u64;
        for (&t, o) in times_min.iter().zip(out.chunks_mut(n)) {
            match common {
                Some((step, _)) => {
                    let target = (t / step).round() as u64;
                    let k = target - at_step;
                    if k > 0 {
                        let levels = (u64::BITS - 1 - k.leading_zeros()) as usize;
                        for (j, (_, e)) in self.ladder(a, n, step, levels).iter().enumerate() {
                            if k >> j & 1 == 1 {
                                lower_triangular_apply(e, n, &w, &mut next);
                                std::mem::swap(&mut w, &mut next);
                            }
                        }
                    }
                    at_step = target;
                }
                None => {
                    let e = self.get(a, n, t - previous);
                    lower_triangular_apply(e, n, &w, &mut next);
                    std::mem::swap(&mut w, &mut next);
                }
            }
            previous = t;
            o.copy_from_slice(&w);
        }
    }
}

/// Rows (of `y = L x`) or columns (of `C = X Y`) the triangular kernels treat at once:
/// that many independent sums per pass instead of one long chain of dependent additions.
const BLOCK: usize = 4;

/// `y = L x` for a row-major lower-triangular `n x n` matrix `L` (its upper triangle
/// stored as zeros, as every matrix of this module is).
///
/// Rows are summed four at a time, each in its own order `j = 0, 1, ..., i` (the
/// zeros above the diagonal add nothing), so the result is the plain row-by-row sum bit
/// for bit while the processor runs four independent chains of additions.
pub fn lower_triangular_apply(l: &[f64], n: usize, x: &[f64], y: &mut [f64]) {
    let mut i0 = 0;
    while i0 + BLOCK <= n {
        let mut acc = [0.0; BLOCK];
        let rows: [&[f64]; BLOCK] = std::array::from_fn(|r| &l[(i0 + r) * n..(i0 + r) * n + n]);
        for (j, xj) in x.iter().enumerate().take(i0 + BLOCK) {
            for r in 0..BLOCK {
                acc[r] += rows[r][j] * xj;
            }
        }
        y[i0..i0 + BLOCK].copy_from_slice(&acc);
        i0 += BLOCK;
    }
    for (i, yi) in y.iter_mut().enumerate().take(n).skip(i0) {
        *yi = l[i * n..i * n + i + 1]
            .iter()
            .zip(x)
            .map(|(a, b)| a * b)
            .sum();
    }
}

/// `c = x y` for row-major lower-triangular `n x n` matrices (upper triangles stored as
/// zeros; `c` lower triangular too, its upper triangle set to zero).
///
/// Each row of `c` is built four columns at a time, `c_ij = sum_{k=j0..i} x_ik
/// y_kj` for the block starting at `j0` (the terms with `k < j` are products with the
/// zeros above `y`'s diagonal and add nothing), so every entry is summed in the order
/// `k = j, ..., i` of the plain triple loop, bit for bit, in independent chains.
pub fn lower_triangular_product(x: &[f64], y: &[f64], n: usize, c: &mut [f64]) {
    for i in 0..n {
        c[i * n + i + 1..(i + 1) * n].fill(0.0);
        let row_x = &x[i * n..i * n + i + 1];
        let mut j0 = 0;
        while j0 <= i {
            if j0 + BLOCK <= n {
                let mut acc = [0.0; BLOCK];
                for (k, xik) in row_x.iter().enumerate().skip(j0) {
                    let yk = &y[k * n + j0..k * n + j0 + BLOCK];
                    for r in 0..BLOCK {
                        acc[r] += xik * yk[r];
                    }
                }
                let end = (j0 + BLOCK).min(i + 1);
                // (An element loop: `copy_from_slice` of a variable length this short
                // is a library `memmove` call, a quarter of the kernel's time.)
                for (cij, v) in c[i * n + j0..i * n + end].iter_mut().zip(acc) {
                    *cij = v;
                }
            } else {
                for j in j0..=i {
                    c[i * n + j] = (j..=i).map(|k| row_x[k] * y[k * n + j]).sum();
                }
            }
            j0 += BLOCK;
        }
    }
}

/// Degree of the Taylor polynomial of [`lower_triangular_exponential`]: with the scaled
/// matrix's infinity norm at most 1/2 its truncation error is below
/// `0.5^15 / 15! = 2.3e-17`.
pub const TAYLOR_DEGREE: usize = 14;

/// `exp(A t)` of the row-major lower-triangular `n x n` matrix `a` into `out`, by scaling
/// and squaring: `M = A t / 2^s` with `||M||_inf <= 1/2`, its Taylor polynomial of degree
/// [`TAYLOR_DEGREE`] by the Paterson-Stockmeyer scheme (the powers `M^2, M^3, M^4`, then
/// Horner's rule in `M^4` over blocks of four terms: 6 matrix products instead of
/// Horner's 14), then `s` squarings. Products of lower-triangular matrices stay lower
/// triangular (n^3/6 multiplications each) and nothing is allocated beyond `scratch`; for
/// the batch system matrices of D1 this is an order of magnitude faster than a general
/// Pade exponential, and agrees with it to 1e-13 for rates up to 80 1/min over 30 min
/// (tested). The diagonal, `exp(a_ii t)`, is recomputed exactly after every squaring; in
/// that stiffest case it is then closer to the exact value than nalgebra's Pade result
/// (1e-17 against 1.5e-14 off).
///
/// Paterson, M.S., Stockmeyer, L.J. (1973). On the number of nonscalar multiplications
/// necessary to evaluate polynomials. SIAM Journal on Computing 2, 60-66.
pub fn lower_triangular_exponential(
    a: &[f64],
    n: usize,
    t: f64,
    out: &mut [f64],
    scratch: &mut Vec<f64>,
) {
    let norm = (0..n)
        .map(|i| a[i * n..i * n + i + 1].iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
        * t.abs();
    let squarings = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scale = t / 2f64.powi(squarings);
    let nn = n * n;
    scratch.resize(5 * nn, 0.0);
    let (powers, work) = scratch.split_at_mut(4 * nn);
    // powers = [M, M^2, M^3, M^4].
    for (mi, ai) in powers[..nn].iter_mut().zip(a) {
        *mi = ai * scale;
    }
    {
        let (m1, rest) = powers.split_at_mut(nn);
        let (m2, rest) = rest.split_at_mut(nn);
        let (m3, m4) = rest.split_at_mut(nn);
        lower_triangular_product(m1, m1, n, m2);
        lower_triangular_product(m2, m1, n, m3);
        lower_triangular_product(m2, m2, n, m4);
    }
    // Taylor coefficients 1/k!, k = 0..=TAYLOR_DEGREE.
    let mut coefficients = [0.0; TAYLOR_DEGREE + 1];
    coefficients[0] = 1.0;
    for k in 1..=TAYLOR_DEGREE {
        coefficients[k] = coefficients[k - 1] / k as f64;
    }
    // Block q: B_q = sum_{r=0}^{3} c_{4q+r} M^r (M^0 = I), added into the lower
    // triangle of `target`.
    let add_block = |q: usize, powers: &[f64], target: &mut [f64]| {
        for r in 1..4 {
            let k = 4 * q + r;
            if k > TAYLOR_DEGREE {
                break;
            }
            let c = coefficients[k];
            let power = &powers[(r - 1) * nn..r * nn];
            for i in 0..n {
                let row = i * n..i * n + i + 1;
                for (t, m) in target[row.clone()].iter_mut().zip(&power[row]) {
                    *t += c * m;
                }
            }
        }
        if 4 * q <= TAYLOR_DEGREE {
            for i in 0..n {
                target[i * n + i] += coefficients[4 * q];
            }
        }
    };
    let blocks = TAYLOR_DEGREE / 4;
    // Every product writes into the other of two buffers, `out` and `work`; starting in
    // the right one lands the last product in `out` with no copy.
    let products = blocks + squarings as usize;
    let (mut current, mut next): (&mut [f64], &mut [f64]) = if products.is_multiple_of(2) {
        (out, work)
    } else {
        (work, out)
    };
    current.fill(0.0);
    add_block(blocks, powers, current);
    for q in (0..blocks).rev() {
        lower_triangular_product(&powers[3 * nn..], current, n, next);
        std::mem::swap(&mut current, &mut next);
        add_block(q, powers, current);
    }
    // Squarings, each followed by the exact diagonal of exp(A t 2^(j - s)) (the
    // exponentials of the diagonal of A): squaring doubles the relative round-off of the
    // diagonal every time, and with it the error it feeds into the entries below
    // (Al-Mohy & Higham 2009, recomputing the diagonal of triangular matrices).
    for j in 1..=squarings {
        lower_triangular_product(current, current, n, next);
        std::mem::swap(&mut current, &mut next);
        let step = t / 2f64.powi(squarings - j);
        for i in 0..n {
            current[i * n + i] = (a[i * n + i] * step).exp();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::breakage::{AustinBreakage, BreakageMatrix};
    use crate::sizes::SizeClasses;
    use nalgebra::{DMatrix, DVector};

    /// D1's system matrix `A = (b - I) diag(S)`, row-major and dense.
    fn system(rates: &[f64], b: &BreakageMatrix) -> (Vec<f64>, DMatrix<f64>) {
        let n = rates.len();
        let dense = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                -rates[i]
            } else if i > j {
                rates[j] * b.distribution(i, j)
            } else {
                0.0
            }
        });
        let row_major = (0..n * n).map(|k| dense[(k / n, k % n)]).collect();
        (row_major, dense)
    }

    #[test]
    fn stepped_states_equal_direct_exponentials() {
        let classes = SizeClasses::new(crate::sizes::sqrt2_series(2.36, 0.15)).unwrap();
        let b = AustinBreakage::normalisable(0.6, 0.9, 4.5)
            .matrix(&classes)
            .unwrap();
        let n = classes.n_classes();
        let mut rates: Vec<f64> = (0..n - 1).map(|k| 2.0 * 0.6f64.powi(k as i32)).collect();
        rates.push(0.0);
        let (a, dense) = system(&rates, &b);
        let feed = crate::sizes::mono_size_feed(&classes, 0, 0.97);
        assert_eq!(common_step(&[0.5, 1.0, 2.0, 5.0, 30.0]), Some((0.5, 60)));
        assert_eq!(common_step(&[0.3, 0.7]), Some((0.1, 7)));
        assert_eq!(common_step(&[1.0, 1e5]), None);
        // Thirds of an arbitrary time are no micro-minute grid: not rounded onto one
        // (proptest found 1.5709469 min stepped as 1.570947, 8.6e-10 off).
        let t_max = 4.71284065165893;
        assert_eq!(common_step(&[t_max / 3.0, t_max]), None);
        for times in [
            vec![0.5, 1.0, 2.0, 5.0, 10.0, 30.0],
            vec![0.0, 0.37, 2.9, 2.9, 11.3],
            vec![1.0, 9000.0],
            vec![t_max / 3.0, t_max],
            // 3,998 common steps: a ladder of 12 levels, taken at 9 of its digits.
            vec![0.5, 1999.5],
        ] {
            let mut out = vec![0.0; n * times.len()];
            StepExponentials::default().states(&a, n, &feed, &times, &mut out);
            for (t, w) in times.iter().zip(out.chunks(n)) {
                let reference = (&dense * *t).exp() * DVector::from_column_slice(&feed);
                for (x, y) in w.iter().zip(reference.iter()) {
                    assert!((x - y).abs() < 1e-13, "t = {t}: {x} vs {y}");
                }
            }
        }
    }

    /// The blocked kernels against the plain loops, for every size from 1 to 17 (whole
    /// blocks, tails and the single last row): equal values, not merely close ones.
    #[test]
    fn blocked_kernels_give_the_plain_loops_values() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(777);
        let mut uniform = || rng.random_range(-0.5..0.5);
        for n in 1..=17 {
            let mut lower = || {
                let mut m = vec![0.0; n * n];
                for i in 0..n {
                    for j in 0..=i {
                        m[i * n + j] = uniform();
                    }
                }
                m
            };
            let (x, y) = (lower(), lower());
            let v: Vec<f64> = (0..n).map(|k| k as f64 - 0.3 * n as f64).collect();
            let mut c = vec![f64::NAN; n * n];
            lower_triangular_product(&x, &y, n, &mut c);
            let mut applied = vec![f64::NAN; n];
            lower_triangular_apply(&x, n, &v, &mut applied);
            for i in 0..n {
                for j in 0..n {
                    let plain: f64 = if j <= i {
                        (j..=i).fold(0.0, |acc, k| acc + x[i * n + k] * y[k * n + j])
                    } else {
                        0.0
                    };
                    assert_eq!(c[i * n + j], plain, "n = {n}, c[{i}][{j}]");
                }
                let plain = (0..=i).fold(0.0, |acc, j| acc + x[i * n + j] * v[j]);
                assert_eq!(applied[i], plain, "n = {n}, y[{i}]");
            }
        }
    }

    #[test]
    fn every_level_of_the_ladder_is_the_direct_exponential_of_its_step() {
        let classes = SizeClasses::new(crate::sizes::sqrt2_series(2.36, 0.15)).unwrap();
        let b = AustinBreakage::normalisable(0.6, 0.9, 4.5)
            .matrix(&classes)
            .unwrap();
        let n = classes.n_classes();
        // Near-equal rates (where the fits leave Reid's form), and stiff ones.
        for scale in [0.14, 80.0] {
            let mut rates: Vec<f64> = (0..n - 1)
                .map(|k| scale * (1.0 - 3e-4 * k as f64))
                .collect();
            rates.push(0.0);
            let (a, _) = system(&rates, &b);
            let mut steps = StepExponentials::default();
            let ladder = steps.ladder(&a, n, 0.5, 8).to_vec();
            assert_eq!(ladder.len(), 9);
            let (mut direct, mut scratch) = (vec![0.0; n * n], Vec::new());
            for (k, (dt, e)) in ladder.iter().enumerate() {
                assert_eq!(*dt, 0.5 * 2f64.powi(k as i32));
                lower_triangular_exponential(&a, n, *dt, &mut direct, &mut scratch);
                for (x, y) in e.iter().zip(&direct) {
                    assert!(
                        (x - y).abs() <= 1e-14 * (1.0 + y.abs()),
                        "rates {scale}/min, level {k}: {x} vs {y}"
                    );
                }
            }
            // Another step starts another ladder.
            assert_eq!(steps.ladder(&a, n, 0.25, 0)[0].0, 0.25);
        }
    }

    #[test]
    fn the_triangular_exponential_equals_the_pade_exponential() {
        let classes = SizeClasses::new(crate::sizes::sqrt2_series(3.35, 0.075)).unwrap();
        let b = AustinBreakage::normalisable(0.6, 0.9, 4.5)
            .matrix(&classes)
            .unwrap();
        let n = classes.n_classes();
        // Rates spanning decades, a flat peak with nearly equal rates, and stiff ones.
        let cases: Vec<Vec<f64>> = vec![
            (0..n - 1).map(|k| 3.0 * 0.7f64.powi(k as i32)).collect(),
            (0..n - 1)
                .map(|k| 0.4 - 0.001 * (k as f64 - 3.0).powi(2))
                .collect(),
            (0..n - 1).map(|k| 80.0 * 0.3f64.powi(k as i32)).collect(),
        ];
        for mut rates in cases {
            rates.push(0.0);
            let (a, dense) = system(&rates, &b);
            for t in [0.0, 0.5, 3.0, 30.0] {
                let mut e = vec![0.0; n * n];
                lower_triangular_exponential(&a, n, t, &mut e, &mut Vec::new());
                let reference = (&dense * t).exp();
                for i in 0..n {
                    for j in 0..n {
                        let d = (e[i * n + j] - reference[(i, j)]).abs();
                        assert!(
                            d < 1e-13,
                            "t = {t}, ({i}, {j}): {} vs {}",
                            e[i * n + j],
                            reference[(i, j)]
                        );
                    }
                }
            }
        }
    }
}
