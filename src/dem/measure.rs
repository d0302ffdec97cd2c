//! # Measurements: drive torque and power, charge shoulder and toe
//!
//! - [`TorqueStats`] accumulates the drive torque of every step (mean and standard
//!   deviation by Welford's update) and its averages over fixed sampling intervals (the
//!   time series). Power = mean torque x omega (DOMAIN.md section 8).
//! - [`ChargeProfile`] finds the shoulder and toe of the charge. Convention of DOMAIN.md
//!   section 8: angles counter-clockwise from 3 o'clock seen from the front, the drum
//!   turning clockwise, the charge rising on the left (shoulder near 160 deg, toe near
//!   300 deg).
//!
//! ## Shoulder and toe: exact definition
//! Over the measured revolutions, at regular sample times, every ball whose centre lies
//! in the layer within `layer_m` (default: one largest-ball diameter) of the shell adds
//! its volume to one of `bins` angular bins (by the angle of its centre about the axis).
//! The time average divided by the layer volume of a bin is the layer's solid fraction
//! phi(theta). Smoothed over three bins, its maximum phi_max lies in the bed at the
//! bottom-left. Walking from that bin towards smaller angles, the shoulder is the first
//! angle where phi falls below phi_max / 2 (linear interpolation between bin centres);
//! walking towards larger angles, the toe is the first such angle. Both are therefore
//! the angles at which the time-averaged free surface of the charge (the half-density
//! iso-line) meets the shell. Balls in flight and balls carried above the shoulder on
//! lifters are too sparse to reach phi_max / 2 and do not count.

use super::geometry::WallFrame;
use super::particles::Particles;
use serde::Serialize;

/// Running statistics of the drive torque.
#[derive(Clone, Debug, Default)]
pub struct TorqueStats {
    n: u64,
    mean: f64,
    m2: f64,
    interval_sum: f64,
    interval_n: u64,
    interval_means: Vec<f64>,
}

impl TorqueStats {
    /// Adds one step's torque [N m].
    pub fn push(&mut self, torque_nm: f64) {
        self.n += 1;
        let d = torque_nm - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (torque_nm - self.mean);
        self.interval_sum += torque_nm;
        self.interval_n += 1;
    }

    /// Closes the current sampling interval; returns its mean torque [N m] (NaN if empty).
    pub fn close_interval(&mut self) -> f64 {
        let m = if self.interval_n > 0 {
            self.interval_sum / self.interval_n as f64
        } else {
            f64::NAN
        };
        if self.interval_n > 0 {
            self.interval_means.push(m);
        }
        self.interval_sum = 0.0;
        self.interval_n = 0;
        m
    }

    /// Number of steps.
    pub fn steps(&self) -> u64 {
        self.n
    }

    /// Mean torque over all steps [N m].
    pub fn mean_nm(&self) -> f64 {
        self.mean
    }

    /// Standard deviation of the per-step torque [N m].
    pub fn step_std_nm(&self) -> f64 {
        if self.n > 1 {
            (self.m2 / (self.n - 1) as f64).sqrt()
        } else {
            0.0
        }
    }

    /// Standard deviation of the interval-averaged torque [N m]: the fluctuation a
    /// torque meter sampling at that interval would see.
    pub fn interval_std_nm(&self) -> f64 {
        let v = &self.interval_means;
        if v.len() < 2 {
            return 0.0;
        }
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    }

    /// The interval means so far [N m].
    pub fn interval_means(&self) -> &[f64] {
        &self.interval_means
    }
}

/// Time-averaged solid fraction of the layer next to the shell, by angle.
#[derive(Clone, Debug)]
pub struct ChargeProfile {
    bins: usize,
    layer_m: f64,
    volume: Vec<f64>,
    samples: u64,
    layer_bin_volume_m3: f64,
}

/// Shoulder and toe angles found by [`ChargeProfile::shoulder_toe`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ShoulderToe {
    /// Shoulder angle [deg], counter-clockwise from 3 o'clock.
    pub shoulder_deg: f64,
    /// Toe angle [deg], counter-clockwise from 3 o'clock.
    pub toe_deg: f64,
    /// Peak layer solid fraction phi_max [-].
    pub peak_solid_fraction: f64,
}

impl ChargeProfile {
    /// A profile with `bins` angular bins over a layer `layer_m` thick next to a shell
    /// of cross-section perimeter-weighted layer area `layer_area_m2` (the area of the
    /// layer in the cross-section) in a drum of length `length_m`.
    pub fn new(bins: usize, layer_m: f64, layer_area_m2: f64, length_m: f64) -> ChargeProfile {
        ChargeProfile {
            bins,
            layer_m,
            volume: vec![0.0; bins],
            samples: 0,
            layer_bin_volume_m3: layer_area_m2 * length_m / bins as f64,
        }
    }

    /// Adds one snapshot of the balls.
    pub fn sample(&mut self, p: &Particles, frame: &WallFrame) {
        let w = 360.0 / self.bins as f64;
        for (b, q) in p.body.iter().zip(&p.props) {
            if frame.shell_distance(b.x.x, b.x.y) < self.layer_m {
                let a = b.x.y.atan2(b.x.x).to_degrees().rem_euclid(360.0);
                let k = ((a / w) as usize).min(self.bins - 1);
                self.volume[k] += 4.0 / 3.0 * std::f64::consts::PI * q.radius.powi(3);
            }
        }
        self.samples += 1;
    }

    /// Number of snapshots.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Time-averaged solid fraction of the layer in each bin [-] (bin k covers
    /// [k, k+1) x 360/bins degrees).
    pub fn solid_fraction(&self) -> Vec<f64> {
        let s = self.samples.max(1) as f64;
        self.volume
            .iter()
            .map(|v| v / s / self.layer_bin_volume_m3)
            .collect()
    }

    /// Shoulder and toe (see the module docs), or `None` without samples or when the
    /// layer is everywhere above half its peak (a drum full to the top, or centrifuging).
    pub fn shoulder_toe(&self) -> Option<ShoulderToe> {
        if self.samples == 0 {
            return None;
        }
        let n = self.bins;
        let raw = self.solid_fraction();
        let phi: Vec<f64> = (0..n)
            .map(|k| (raw[(k + n - 1) % n] + raw[k] + raw[(k + 1) % n]) / 3.0)
            .collect();
        let (kmax, &pmax) = phi.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
        if pmax <= 0.0 {
            return None;
        }
        let half = 0.5 * pmax;
        let w = 360.0 / n as f64;
        let centre = |k: usize| (k as f64 + 0.5) * w;
        // towards smaller angles: shoulder
        let mut shoulder = None;
        for s in 1..n {
            let k = (kmax + n - s) % n;
            if phi[k] < half {
                let k1 = (k + 1) % n;
                let f = (half - phi[k]) / (phi[k1] - phi[k]);
                shoulder = Some(centre(k) + f * w);
                break;
            }
        }
        let mut toe = None;
        for s in 1..n {
            let k = (kmax + s) % n;
            if phi[k] < half {
                let k0 = (k + n - 1) % n;
                let f = (phi[k0] - half) / (phi[k0] - phi[k]);
                toe = Some(centre(k0) + f * w);
                break;
            }
        }
        Some(ShoulderToe {
            shoulder_deg: shoulder?.rem_euclid(360.0),
            toe_deg: toe?.rem_euclid(360.0),
            peak_solid_fraction: pmax,
        })
    }
}

/// Inclination of the charge's free surface [deg]: the angle to the horizontal of the
/// major principal axis of the balls' positions in the cross-section (mass-weighted).
/// For a bed filling less than half the drum, that axis is parallel to the free
/// surface's chord; positive when the surface rises to the left, as it does in a drum
/// turning clockwise seen from the front. In the rolling and cascading regimes this is
/// the dynamic angle of repose.
pub fn charge_inclination_deg(p: &Particles) -> f64 {
    let (mut sm, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (b, q) in p.body.iter().zip(&p.props) {
        let m = 1.0 / q.inv_mass;
        sm += m;
        sx += m * b.x.x;
        sy += m * b.x.y;
    }
    let (cx, cy) = (sx / sm, sy / sm);
    let (mut cxx, mut cyy, mut cxy) = (0.0, 0.0, 0.0);
    for (b, q) in p.body.iter().zip(&p.props) {
        let m = 1.0 / q.inv_mass;
        let (dx, dy) = (b.x.x - cx, b.x.y - cy);
        cxx += m * dx * dx;
        cyy += m * dy * dy;
        cxy += m * dx * dy;
    }
    // orientation of the major axis of the 2x2 covariance
    let angle = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    -angle.to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inclination_of_a_tilted_slab() {
        use crate::dem::vec3::Vec3;
        // a flat slab of balls along a line rising to the left at 30 degrees
        let mut p = Particles::default();
        let a = 150f64.to_radians();
        for k in 0..200 {
            let s = -0.1 + 0.001 * k as f64;
            for &o in &[-0.005, 0.0, 0.005] {
                let x = Vec3::new(s * a.cos() - o * a.sin(), s * a.sin() + o * a.cos(), 0.0);
                p.push(x, 0.002, 0.001, 0);
            }
        }
        assert!((charge_inclination_deg(&p) - 30.0).abs() < 1e-9);
    }

    #[test]
    fn torque_statistics() {
        let mut t = TorqueStats::default();
        for k in 0..100 {
            t.push(if k % 2 == 0 { 1.0 } else { 3.0 });
            if k % 10 == 9 {
                t.close_interval();
            }
        }
        assert!((t.mean_nm() - 2.0).abs() < 1e-12);
        assert!((t.step_std_nm() - (100.0f64 / 99.0).sqrt()).abs() < 1e-12);
        assert_eq!(t.interval_means().len(), 10);
        assert!(t.interval_std_nm() < 1e-12);
    }

    #[test]
    fn shoulder_and_toe_of_a_synthetic_charge() {
        use crate::dem::geometry::DrumGeometry;
        use crate::dem::vec3::Vec3;
        // balls along the shell from 160 to 300 degrees, none elsewhere
        let g = DrumGeometry::cylinder(0.3, 0.1).unwrap();
        let f = g.frame(0.0, 0.0);
        let mut p = Particles::default();
        for k in 0..1400 {
            let a = (160.0 + 0.1 * k as f64 + 0.05).to_radians();
            p.push(
                Vec3::new(0.14 * a.cos(), 0.14 * a.sin(), 0.05),
                0.005,
                0.004,
                0,
            );
        }
        let layer = 0.01;
        let area = std::f64::consts::PI * (0.15f64.powi(2) - 0.14f64.powi(2));
        let mut c = ChargeProfile::new(180, layer, area, 0.1);
        c.sample(&p, &f);
        let st = c.shoulder_toe().unwrap();
        assert!((st.shoulder_deg - 160.0).abs() < 1.5, "{st:?}");
        assert!((st.toe_deg - 300.0).abs() < 1.5, "{st:?}");
    }
}
