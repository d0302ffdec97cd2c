//! # Filling the mill: how many balls of each size, and where
//!
//! The charge is given by a ball-size distribution by mass (one size, or e.g. the
//! grinding tests' 38/25/19 mm at 30/40/30 %) and one of
//! - a total mass \[kg\];
//! - a ball count (split by number in the proportions the mass fractions imply);
//! - a ball filling J (D10): the bed of balls at porosity eps = 0.4 occupies the
//!   fraction J of the mill volume, so the balls' solid volume is J (1 - eps) V_mill.
//!
//! Balls are placed by random sequential addition, largest first: uniform random
//! positions inside the drum (clear of the shell, the lifters and the end walls by a
//! small gap), rejected if they overlap an earlier ball. They start at rest and settle
//! under gravity before the drum turns ([`super::run`]).

use super::geometry::{DrumGeometry, WallHit, MAX_WALL_HITS};
use super::material::sphere_mass_kg;
use super::particles::{Particles, SizeClass};
use super::vec3::Vec3;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

/// Bed porosity of D10.
pub const BED_POROSITY: f64 = 0.4;

/// How much charge to put in the mill.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChargeAmount {
    /// Total ball mass \[kg\].
    MassKg(f64),
    /// Total number of balls.
    Count(usize),
    /// Ball filling J of D10 (fraction of the mill volume taken by the bed at
    /// porosity 0.4).
    Filling(f64),
}

/// Failures while filling.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FillError {
    /// The amount gives no ball at all.
    #[error("the charge ({amount}) holds no ball of the given sizes")]
    Empty {
        /// The requested amount, as written.
        amount: String,
    },
    /// More balls than fit in the mill.
    #[error("the charge does not fit: {what}")]
    DoesNotFit {
        /// Explanation with numbers.
        what: String,
    },
}

/// Ball filling J (D10) of `ball_volume_m3` of solid balls in a mill of
/// `mill_volume_m3`.
pub fn filling_of(ball_volume_m3: f64, mill_volume_m3: f64) -> f64 {
    ball_volume_m3 / mill_volume_m3 / (1.0 - BED_POROSITY)
}

/// Number of balls per size for a size distribution `sizes` = [(diameter \[m\], mass
/// fraction)] (fractions summing to 1), ball density `density_kg_m3`, and `amount`.
pub fn size_classes(
    sizes: &[(f64, f64)],
    density_kg_m3: f64,
    amount: ChargeAmount,
    geometry: &DrumGeometry,
) -> Result<Vec<SizeClass>, FillError> {
    let masses: Vec<f64> = sizes
        .iter()
        .map(|&(d, _)| sphere_mass_kg(d, density_kg_m3))
        .collect();
    let by_mass = |total: f64| -> Vec<usize> {
        sizes
            .iter()
            .zip(&masses)
            .map(|(&(_, f), &m)| (total * f / m).round() as usize)
            .collect()
    };
    let counts: Vec<usize> = match amount {
        ChargeAmount::MassKg(m) => by_mass(m),
        ChargeAmount::Filling(j) => {
            let mill = geometry.mill_volume_m3();
            if j > 1.0 {
                return Err(FillError::DoesNotFit {
                    what: format!(
                        "filling = {j}: a bed of porosity {BED_POROSITY} fills the whole mill at J = 1"
                    ),
                });
            }
            by_mass(j * (1.0 - BED_POROSITY) * mill * density_kg_m3)
        }
        ChargeAmount::Count(n) => {
            // number fractions proportional to mass fraction / ball mass; largest
            // remainder rounding so that the counts add up to n
            let w: Vec<f64> = sizes
                .iter()
                .zip(&masses)
                .map(|(&(_, f), &m)| f / m)
                .collect();
            let sw: f64 = w.iter().sum();
            let exact: Vec<f64> = w.iter().map(|x| x / sw * n as f64).collect();
            let mut c: Vec<usize> = exact.iter().map(|x| x.floor() as usize).collect();
            let mut rest = n - c.iter().sum::<usize>();
            let mut order: Vec<usize> = (0..c.len()).collect();
            order.sort_by(|&a, &b| {
                (exact[b] - exact[b].floor())
                    .total_cmp(&(exact[a] - exact[a].floor()))
                    .then(a.cmp(&b))
            });
            for &k in order.iter().cycle() {
                if rest == 0 {
                    break;
                }
                c[k] += 1;
                rest -= 1;
            }
            c
        }
    };
    if counts.iter().sum::<usize>() == 0 {
        return Err(FillError::Empty {
            amount: format!("{amount:?}"),
        });
    }
    let classes: Vec<SizeClass> = sizes
        .iter()
        .zip(&masses)
        .zip(&counts)
        .map(|((&(d, _), &m), &n)| SizeClass {
            diameter_m: d,
            mass_kg: m,
            count: n,
        })
        .collect();
    let solid: f64 = classes
        .iter()
        .map(|c| c.count as f64 * std::f64::consts::PI / 6.0 * c.diameter_m.powi(3))
        .sum();
    let j = filling_of(solid, geometry.mill_volume_m3());
    let free = geometry.free_volume_m3();
    if solid / (1.0 - BED_POROSITY) > free {
        return Err(FillError::DoesNotFit {
            what: format!(
                "{} balls of {:.3} m^3 make a bed of {:.4} m^3 at porosity {BED_POROSITY} (J = {j:.3}), \
                 more than the {free:.4} m^3 free inside the drum",
                classes.iter().map(|c| c.count).sum::<usize>(),
                solid,
                solid / (1.0 - BED_POROSITY)
            ),
        });
    }
    Ok(classes)
}

/// Places the balls of `classes` in `geometry` without overlaps (random sequential
/// addition, largest balls first, seeded with `seed`). Each ball keeps a clearance of
/// `gap_fraction` of its radius to walls and other balls. Ball size class k of
/// `classes` becomes contact-law class k.
pub fn place_balls(
    geometry: &DrumGeometry,
    classes: &[SizeClass],
    seed: u64,
    gap_fraction: f64,
) -> Result<Particles, FillError> {
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(seed);
    let frame = geometry.frame(0.0, 0.0);
    let rc = geometry.circumscribed_radius_m();
    let len = geometry.length_m;
    let r_max = classes
        .iter()
        .map(|c| c.diameter_m / 2.0)
        .fold(0.0f64, f64::max);
    let cell = 2.0 * r_max * (1.0 + gap_fraction);
    let nxy = ((2.0 * rc / cell).floor() as usize).max(1);
    let nz = ((len / cell).floor() as usize).max(1);
    let (cxy, cz) = (2.0 * rc / nxy as f64, len / nz as f64);
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); nxy * nxy * nz];
    let cell_of = |p: Vec3| -> [usize; 3] {
        [
            (((p.x + rc) / cxy) as usize).min(nxy - 1),
            (((p.y + rc) / cxy) as usize).min(nxy - 1),
            ((p.z / cz) as usize).min(nz - 1),
        ]
    };
    let mut order: Vec<usize> = (0..classes.len()).collect();
    order.sort_by(|&a, &b| classes[b].diameter_m.total_cmp(&classes[a].diameter_m));
    let total: usize = classes.iter().map(|c| c.count).sum();
    let mut p = Particles::default();
    let mut hits = [WallHit::default(); MAX_WALL_HITS];
    let max_attempts = 200_000usize;
    for &k in &order {
        let c = classes[k];
        let r = c.diameter_m / 2.0;
        let clear = r * (1.0 + gap_fraction);
        for _ in 0..c.count {
            let mut placed = false;
            for _ in 0..max_attempts {
                let x = Vec3::new(
                    rng.random_range(-rc..rc),
                    rng.random_range(-rc..rc),
                    if geometry.periodic {
                        rng.random_range(0.0..len)
                    } else {
                        rng.random_range(clear..(len - clear).max(clear + 1e-12))
                    },
                );
                // inside the shell, clear of the lifters and end walls (z is drawn
                // clear of the end walls already)
                if frame.hits(x, clear, &mut hits) > 0 {
                    continue;
                }
                let cc = cell_of(x);
                let mut ok = true;
                'search: for dz in -1i64..=1 {
                    let mut z = cc[2] as i64 + dz;
                    if geometry.periodic {
                        z = z.rem_euclid(nz as i64);
                    } else if z < 0 || z >= nz as i64 {
                        continue;
                    }
                    for dy in -1i64..=1 {
                        let y = cc[1] as i64 + dy;
                        if y < 0 || y >= nxy as i64 {
                            continue;
                        }
                        for dx in -1i64..=1 {
                            let xx = cc[0] as i64 + dx;
                            if xx < 0 || xx >= nxy as i64 {
                                continue;
                            }
                            let cell = (z as usize * nxy + y as usize) * nxy + xx as usize;
                            for &o in &grid[cell] {
                                let ob = &p.body[o as usize];
                                let mut d = ob.x - x;
                                if geometry.periodic {
                                    d.z -= len * (d.z / len).round();
                                }
                                let need = (p.props[o as usize].radius + r) * (1.0 + gap_fraction);
                                if d.norm2() < need * need {
                                    ok = false;
                                    break 'search;
                                }
                            }
                        }
                    }
                }
                if ok {
                    let id = p.push(x, r, c.mass_kg, k as u32);
                    grid[(cc[2] * nxy + cc[1]) * nxy + cc[0]].push(id);
                    placed = true;
                    break;
                }
            }
            if !placed {
                return Err(FillError::DoesNotFit {
                    what: format!(
                        "placed only {} of {total} balls without overlap; the solid fraction of the \
                         free volume was {:.3} (random placement jams near 0.3-0.38): lower the filling",
                        p.len(),
                        p.props
                            .iter()
                            .map(|q| 4.0 / 3.0 * std::f64::consts::PI * q.radius.powi(3))
                            .sum::<f64>()
                            / geometry.free_volume_m3()
                    ),
                });
            }
        }
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drum() -> DrumGeometry {
        DrumGeometry::cylinder(0.35, 0.355).unwrap()
    }

    #[test]
    fn thesis_charge_is_5324_balls() {
        let c = size_classes(
            &[(0.01215, 1.0)],
            7800.0,
            ChargeAmount::MassKg(39.0),
            &drum(),
        )
        .unwrap();
        assert_eq!(c[0].count, 5324);
    }

    #[test]
    fn grinding_mix_by_mass() {
        let sizes = [(0.038, 0.3), (0.025, 0.4), (0.019, 0.3)];
        let c = size_classes(&sizes, 7800.0, ChargeAmount::MassKg(48.0), &drum()).unwrap();
        let total: f64 = c.iter().map(|k| k.count as f64 * k.mass_kg).sum();
        assert!((total - 48.0).abs() / 48.0 < 0.01, "{total}");
        for (k, s) in c.iter().zip(&sizes) {
            let share = k.count as f64 * k.mass_kg / total;
            assert!((share - s.1).abs() < 0.01, "{share} vs {}", s.1);
        }
        let by_count = size_classes(&sizes, 7800.0, ChargeAmount::Count(1000), &drum()).unwrap();
        assert_eq!(by_count.iter().map(|k| k.count).sum::<usize>(), 1000);
    }

    #[test]
    fn filling_round_trip() {
        let g = drum();
        let c = size_classes(&[(0.01215, 1.0)], 7800.0, ChargeAmount::Filling(0.3), &g).unwrap();
        let v = c[0].count as f64 * std::f64::consts::PI / 6.0 * 0.01215f64.powi(3);
        assert!((filling_of(v, g.mill_volume_m3()) - 0.3).abs() < 1e-3);
    }

    #[test]
    fn overfilling_is_rejected() {
        let err = size_classes(
            &[(0.01215, 1.0)],
            7800.0,
            ChargeAmount::Filling(1.2),
            &drum(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("filling = 1.2"), "{err}");
        let err = size_classes(
            &[(0.01215, 1.0)],
            7800.0,
            ChargeAmount::MassKg(500.0),
            &drum(),
        )
        .unwrap_err();
        assert!(matches!(err, FillError::DoesNotFit { .. }));
    }

    #[test]
    fn placement_has_no_overlaps_and_stays_inside() {
        let g = DrumGeometry::cylinder(0.2, 0.1)
            .unwrap()
            .with_lifters(4, 0.01, 0.02)
            .unwrap();
        let c = size_classes(
            &[(0.02, 0.5), (0.01, 0.5)],
            7800.0,
            ChargeAmount::Filling(0.3),
            &g,
        )
        .unwrap();
        let p = place_balls(&g, &c, 11, 0.01).unwrap();
        assert_eq!(p.len(), c.iter().map(|k| k.count).sum::<usize>());
        let frame = g.frame(0.0, 0.0);
        let mut hits = [WallHit::default(); MAX_WALL_HITS];
        for a in 0..p.len() {
            let (xa, ra) = (p.body[a].x, p.props[a].radius);
            assert_eq!(frame.hits(xa, ra, &mut hits), 0);
            for b in a + 1..p.len() {
                let rb = p.props[b].radius;
                assert!((p.body[b].x - xa).norm() >= ra + rb);
            }
        }
        // same seed, same placement
        let q = place_balls(&g, &c, 11, 0.01).unwrap();
        assert_eq!(p.body, q.body);
    }
}
