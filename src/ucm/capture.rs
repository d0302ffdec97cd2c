//! # Capture: the ore caught between two colliding bodies, and its share of the energy
//!
//! The DEM tracks the balls only; ore particles (0.1-5 mm) are far smaller and ride in
//! the voids. Each collision nips a small bed of ore between the contacting surfaces.
//! The model here is the geometric monolayer of the research behind `docs/ucm.md`
//! \[derived placeholder\]:
//!
//! - the gap between two spheres at radius `r` from the contact axis is
//!   `h(r) = r^2 / (2 R_red)`, `R_red = R_1 R_2 / (R_1 + R_2)` (ball on a wall:
//!   `R_red = R`, [`reduced_radius_m`]);
//! - a particle of size `d` is nipped where `h <= xi d`, so over a disc of radius
//!   `r_c^2 = 2 R_red xi d`;
//! - a monolayer of packing `phi_b` and density `rho_s` on that disc weighs
//!   `M*(d) = 2 pi phi_b rho_s xi R_red d^2` ([`Capture::captured_mass_kg`]);
//! - only a share `theta_c` of events catch ore at all ([`CaptureShare`]: fixed, or
//!   proportional to the interstitial filling `U` of D10 up to a full bed, `U = 1`);
//! - the share `eta` of an event's dissipated normal energy `E` that goes into the bed is
//!   split among the caught particles: by default equally, each particle absorbing
//!   `e = eta E / M*` \[J/kg\] ([`EnergySplit::Equal`]); optionally log-normally about that
//!   mean ([`EnergySplit::LogNormal`], evaluated by 7-point Gauss-Hermite quadrature);
//! - which contact pairs catch ore is a choice ([`Capture::pairs`], all four by default):
//!   ball-ball and ball-liner events are kept apart throughout;
//! - optionally, particles too big to be nipped ([`NipLimit`], docs/theory.md §9.4, D22): a
//!   caught particle of size `d` is stressed with probability
//!   `Q = 1 / (1 + (d / d_nip)^Lambda_n)`, `d_nip = r_n 2 R_red`, Austin's coarse-size
//!   correction of D5 made a property of each collision's geometry, so it follows the
//!   media (a larger ball, or a wall, nips larger particles) and not the speed.
//!
//! With perfect mixing, class `i`'s share of the bed is its share `w_i` of the hold-up, so
//! the frequency with which a given class-`i` particle is caught in bin `k` is
//! `lambda_i^DEM(E_k) = f_k theta_c M*(d_i) / H` (`H` the ore hold-up), independent of
//! the size distribution: the coupled balance stays first order (docs/theory.md D14).

use crate::ucm::spectrum::ContactPair;
use serde::Serialize;

/// Bed porosity of D10 (docs/theory.md §5) used for the interstitial filling \[-\].
pub const BED_POROSITY: f64 = 0.4;

/// How many events catch ore.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum CaptureShare {
    /// A fixed share `theta_c` of all events catch ore \[-\].
    Fixed {
        /// Share of events that catch ore, theta_c \[-\] (0-1).
        theta_c: f64,
    },
    /// `theta_c = theta_full min(U, 1)`: with the voids of the ball bed partly filled
    /// (U < 1) only that share of contacts finds ore; above U = 1 the bed is full and
    /// the extra ore only dilutes (`1/H` in `lambda^DEM`) \[derived placeholder\].
    Filling {
        /// Share of events catching ore when the voids are just full, U = 1 \[-\].
        theta_full: f64,
    },
}

/// How a collision's bed energy is shared among the caught particles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum EnergySplit {
    /// Every caught particle absorbs the mean `eta E / M*`.
    Equal,
    /// Particle energies log-normal about the mean (mean preserved), spread `sigma`.
    LogNormal {
        /// Log-normal spread of particle energies \[-\].
        sigma: f64,
    },
}

/// Particles too big to be nipped (see the module docs): the share of caught particles
/// of size `d` that the contact actually stresses, `Q = 1 / (1 + (d / d_nip)^Lambda_n)`
/// with `d_nip = size_ratio * 2 R_red` \[derived: Austin's D5 maximum, as a nip
/// geometry\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NipLimit {
    /// `r_n = d_nip / (2 R_red)`: the size nipped with probability 1/2, per metre of the
    /// contact's equivalent diameter (2 R_red: the ball's diameter against a wall, half
    /// of it between two equal balls) \[-\].
    pub size_ratio: f64,
    /// `Lambda_n`: how sharply the nipped share falls above `d_nip` \[-\] (Austin's
    /// Lambda, 2-20 in the fits of ores).
    pub exponent: f64,
}

impl NipLimit {
    /// Upper bound of the exponent accepted \[-\]: above it `Q` is a step.
    pub const MAX_EXPONENT: f64 = 50.0;

    /// The share `Q` \[-\] of caught particles of size `size_mm` \[mm\] stressed by a
    /// contact of reduced radius `reduced_radius_m` \[m\].
    pub fn nipped_share(&self, reduced_radius_m: f64, size_mm: f64) -> f64 {
        let d_nip_mm = 1e3 * self.size_ratio * 2.0 * reduced_radius_m;
        1.0 / (1.0 + (size_mm / d_nip_mm).powf(self.exponent))
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.size_ratio.is_finite() && self.size_ratio > 0.0) {
            return Err(format!(
                "[capture] nip_limit_ratio = {} must be > 0",
                self.size_ratio
            ));
        }
        if !(self.exponent.is_finite()
            && self.exponent > 0.0
            && self.exponent <= Self::MAX_EXPONENT)
        {
            return Err(format!(
                "[capture] nip_limit_exponent = {} must lie in (0, {}]",
                self.exponent,
                Self::MAX_EXPONENT
            ));
        }
        Ok(())
    }
}

/// The capture model of one ore in one mill (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Capture {
    /// Packing fraction of the caught monolayer, phi_b \[-\].
    pub bed_packing: f64,
    /// Density of the ore's solid, rho_s \[kg/m^3\].
    pub ore_density_kg_m3: f64,
    /// Nip factor xi: a particle is caught where the gap is below xi d \[-\].
    pub nip_factor: f64,
    /// Share of an event's normal dissipated energy that goes into the bed, eta \[-\].
    pub energy_share: f64,
    /// Share of events catching ore.
    pub share: CaptureShare,
    /// Split of the bed energy among particles.
    pub split: EnergySplit,
    /// The contact pairs that catch ore (ordered as [`ContactPair::ALL`]).
    pub pairs: [bool; 4],
    /// Particles too big to be nipped: `None` nips every caught particle.
    pub nip_limit: Option<NipLimit>,
}

impl Capture {
    /// The research note's defaults: phi_b = 0.5, rho_s = 2700 kg/m^3, xi = 1, eta = 1,
    /// theta_c = 0.3 (fixed), equal split, every pair catches ore \[placeholder\].
    pub fn placeholder() -> Self {
        Self {
            bed_packing: 0.5,
            ore_density_kg_m3: 2700.0,
            nip_factor: 1.0,
            energy_share: 1.0,
            share: CaptureShare::Fixed { theta_c: 0.3 },
            split: EnergySplit::Equal,
            pairs: [true; 4],
            nip_limit: None,
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), String> {
        let unit_interval = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 && v <= 1.0 {
                Ok(())
            } else {
                Err(format!("[capture] {name} = {v} must lie in (0, 1]"))
            }
        };
        unit_interval("bed_packing", self.bed_packing)?;
        unit_interval("energy_share", self.energy_share)?;
        match self.share {
            CaptureShare::Fixed { theta_c } => unit_interval("theta_c", theta_c)?,
            CaptureShare::Filling { theta_full } => unit_interval("theta_full", theta_full)?,
        }
        for (name, v) in [
            ("ore_density_kg_m3", self.ore_density_kg_m3),
            ("nip_factor", self.nip_factor),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("[capture] {name} = {v} must be > 0"));
            }
        }
        if let EnergySplit::LogNormal { sigma } = self.split {
            if !(sigma.is_finite() && (0.0..=3.0).contains(&sigma)) {
                return Err(format!(
                    "[capture] split sigma = {sigma} must lie in [0, 3]"
                ));
            }
        }
        if let Some(limit) = &self.nip_limit {
            limit.validate()?;
        }
        if !self.pairs.iter().any(|&p| p) {
            return Err("[capture] pairs: at least one contact pair must catch ore".into());
        }
        Ok(())
    }

    /// Whether events of `pair` catch ore.
    pub fn catches(&self, pair: ContactPair) -> bool {
        self.pairs[pair.index()]
    }

    /// `M*(d) = 2 pi phi_b rho_s xi R_red d^2` \[kg\]: the ore mass caught by one event of
    /// reduced radius `reduced_radius_m` when the bed is of size `size_mm`.
    pub fn captured_mass_kg(&self, reduced_radius_m: f64, size_mm: f64) -> f64 {
        let d = 1e-3 * size_mm;
        2.0 * std::f64::consts::PI
            * self.bed_packing
            * self.ore_density_kg_m3
            * self.nip_factor
            * reduced_radius_m
            * d
            * d
    }

    /// The share \[-\] of caught particles of size `size_mm` \[mm\] a contact of reduced
    /// radius `reduced_radius_m` \[m\] stresses: 1 without a [`NipLimit`].
    pub fn nipped_share(&self, reduced_radius_m: f64, size_mm: f64) -> f64 {
        self.nip_limit
            .map_or(1.0, |l| l.nipped_share(reduced_radius_m, size_mm))
    }

    /// Mean specific energy `eta E / M*` \[J/kg\] absorbed by the caught ore of mass
    /// `captured_kg` from an event dissipating `energy_j` \[J\].
    pub fn specific_energy_j_per_kg(&self, energy_j: f64, captured_kg: f64) -> f64 {
        self.energy_share * energy_j / captured_kg
    }

    /// `theta_c` \[-\] at the interstitial filling `interstitial_filling` (needed only by
    /// [`CaptureShare::Filling`]; an error says so when it is unknown).
    pub fn share_of_events(&self, interstitial_filling: Option<f64>) -> Result<f64, String> {
        match self.share {
            CaptureShare::Fixed { theta_c } => Ok(theta_c),
            CaptureShare::Filling { theta_full } => match interstitial_filling {
                Some(u) if u.is_finite() && u > 0.0 => Ok(theta_full * u.min(1.0)),
                Some(u) => Err(format!("the interstitial filling U = {u} must be > 0")),
                None => Err(
                    "the capture share follows the interstitial filling U (share = \"filling\"), \
                     but U is unknown: the run's summary.json gives no drum length or ball \
                     filling; use share = \"fixed\" with theta_c"
                        .into(),
                ),
            },
        }
    }

    /// The energy split as quadrature nodes `(weight, factor)`: a particle absorbs
    /// `factor` times the mean specific energy with probability `weight` (weights sum to
    /// 1, `sum weight * factor = 1`).
    pub fn split_nodes(&self) -> Vec<(f64, f64)> {
        match self.split {
            EnergySplit::Equal => vec![(1.0, 1.0)],
            EnergySplit::LogNormal { sigma: 0.0 } => vec![(1.0, 1.0)],
            EnergySplit::LogNormal { sigma } => {
                // Scaled by the rule's own mean of exp(sigma z), so the energy is
                // conserved exactly.
                crate::quadrature::lognormal_rule(7, sigma)
                    .iter()
                    .map(|q| (q.weight, q.value))
                    .collect()
            }
        }
    }
}

/// Reduced radius of curvature of a contact \[m\]: `R_a R_b / (R_a + R_b)` for two balls of
/// diameters `ball_m` and `partner_m` \[m\], the ball's radius against a wall (`None`).
pub fn reduced_radius_m(ball_m: f64, partner_m: Option<f64>) -> f64 {
    let ra = 0.5 * ball_m;
    match partner_m {
        Some(db) => {
            let rb = 0.5 * db;
            ra * rb / (ra + rb)
        }
        None => ra,
    }
}

/// The interstitial filling U of D10 \[-\]: the bulk volume of `holdup_kg` of ore
/// (solid density `ore_density_kg_m3`, bed porosity [`BED_POROSITY`]) over the voids
/// of a ball bed filling the share `filling_j` of a drum of `drum_volume_m3`.
/// Example: 4.43 kg at 2700 kg/m^3 in the thesis mill (0.0342 m^3, J = 0.3) is U = 0.67.
pub fn interstitial_filling(
    holdup_kg: f64,
    ore_density_kg_m3: f64,
    drum_volume_m3: f64,
    filling_j: f64,
) -> f64 {
    let e = BED_POROSITY;
    let powder_bulk_m3 = holdup_kg / (ore_density_kg_m3 * (1.0 - e));
    powder_bulk_m3 / (e * filling_j * drum_volume_m3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn captured_mass_matches_the_worked_numbers() {
        let c = Capture::placeholder();
        // 2 mm ore between two 12.15 mm balls: R_red = 3.04 mm, M* = 0.10 g (the note).
        let r = reduced_radius_m(0.01215, Some(0.01215));
        assert_relative_eq!(r, 0.0030375, epsilon = 1e-12);
        let m = c.captured_mass_kg(r, 2.0);
        assert_relative_eq!(
            m,
            2.0 * std::f64::consts::PI * 0.5 * 2700.0 * r * 4e-6,
            epsilon = 1e-15
        );
        assert!((m - 1.03e-4).abs() < 1e-6, "{m}");
        // A 1e-3 J event gives about 9.7 J/kg.
        assert!((c.specific_energy_j_per_kg(1e-3, m) - 9.7).abs() < 0.1);
        // Against a wall the same ball catches twice the mass.
        assert_relative_eq!(
            c.captured_mass_kg(reduced_radius_m(0.01215, None), 2.0),
            2.0 * m,
            epsilon = 1e-15
        );
    }

    #[test]
    fn the_lognormal_split_preserves_the_mean_and_has_its_spread() {
        let c = Capture {
            split: EnergySplit::LogNormal { sigma: 0.5 },
            ..Capture::placeholder()
        };
        let nodes = c.split_nodes();
        let w: f64 = nodes.iter().map(|n| n.0).sum();
        let mean: f64 = nodes.iter().map(|n| n.0 * n.1).sum();
        let var_log: f64 = nodes.iter().map(|n| n.0 * (n.1.ln() + 0.125).powi(2)).sum();
        assert_relative_eq!(w, 1.0, epsilon = 1e-14);
        assert_relative_eq!(mean, 1.0, epsilon = 1e-12);
        assert_relative_eq!(var_log, 0.25, epsilon = 1e-10);
    }

    #[test]
    fn the_nip_limit_halves_at_its_size_and_follows_the_contact_geometry() {
        let limit = NipLimit {
            size_ratio: 0.1,
            exponent: 4.0,
        };
        let c = Capture {
            nip_limit: Some(limit),
            ..Capture::placeholder()
        };
        // A 25 mm ball on a wall: 2 R_red = 25 mm, d_nip = 2.5 mm.
        let wall = reduced_radius_m(0.025, None);
        assert_relative_eq!(c.nipped_share(wall, 2.5), 0.5, epsilon = 1e-14);
        assert_relative_eq!(c.nipped_share(wall, 5.0), 1.0 / 17.0, epsilon = 1e-14);
        // Two 25 mm balls: half the equivalent diameter, so 2.5 mm is nipped 1 in 17.
        let balls = reduced_radius_m(0.025, Some(0.025));
        assert_relative_eq!(c.nipped_share(balls, 2.5), 1.0 / 17.0, epsilon = 1e-14);
        assert_relative_eq!(Capture::placeholder().nipped_share(balls, 50.0), 1.0);
        for bad in [0.0, -1.0, f64::NAN] {
            let l = NipLimit {
                size_ratio: bad,
                ..limit
            };
            assert!(l.validate().is_err());
        }
        let steep = NipLimit {
            exponent: 60.0,
            ..limit
        };
        assert!(steep.validate().unwrap_err().contains("nip_limit_exponent"));
    }

    #[test]
    fn the_filling_share_follows_u_up_to_a_full_bed() {
        let u = interstitial_filling(
            4.43,
            2700.0,
            std::f64::consts::PI / 4.0 * 0.35 * 0.35 * 0.355,
            0.3,
        );
        assert!((u - 0.667).abs() < 0.005, "U = {u}");
        let c = Capture {
            share: CaptureShare::Filling { theta_full: 0.4 },
            ..Capture::placeholder()
        };
        assert_relative_eq!(c.share_of_events(Some(0.5)).unwrap(), 0.2);
        assert_relative_eq!(c.share_of_events(Some(1.7)).unwrap(), 0.4);
        assert!(c
            .share_of_events(None)
            .unwrap_err()
            .contains("U is unknown"));
        assert!(Capture {
            bed_packing: 1.5,
            ..Capture::placeholder()
        }
        .validate()
        .is_err());
    }
}
