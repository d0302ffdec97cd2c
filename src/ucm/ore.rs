//! # An ore as the UCM sees it: breakage response, progeny, capture, and where each
//! number comes from
//!
//! [`UcmOre`] is what `ore.toml` describes ([`crate::ucm::file`]): the size classes, the
//! breakage response ([`BreakageResponse`]), the progeny ([`Progeny`]), the capture model
//! ([`Capture`]), optional surface breakage ([`SurfaceBreakage`]) and the media its tests
//! were ground with. It describes its own continuous parameters the way every fitted
//! model of grindkin does ([`UcmOre::parameters`]: name, unit, meaning, bounds, current
//! value), so [`crate::ucm::calibrate()`] can fit any subset of them with the project's
//! Levenberg-Marquardt. Every parameter carries a [`Provenance`] tag: calibrated,
//! literature, derived or guess.

use crate::fit::params::{Parameter, Transform};
use crate::sizes::SizeClasses;
use crate::ucm::capture::{Capture, CaptureShare};
use crate::ucm::response::{BreakageResponse, Progeny};
use serde::Serialize;
use std::collections::BTreeMap;

/// Upper bound of the Tavares size-effect exponent `phi` a calibration may reach \[-\]:
/// the literature's ores lie at 1-2, but a fitted D5 as steep as the malachite's
/// (alpha = 12) needs a strength that grows far faster below `d0`; above about 15 the
/// rates of the finer classes are zero to machine precision anyway.
pub const PHI_MAX: f64 = 15.0;

/// Where a parameter's value comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Provenance {
    /// Fitted by `grindkin ucm calibrate` to rates measured on this ore.
    Calibrated,
    /// A published value for this or a comparable material.
    Literature,
    /// Derived from other numbers by a stated argument (geometry, a matched anchor).
    Derived,
    /// An order-of-magnitude placeholder: replace it by calibration or measurement.
    Guess,
}

impl Provenance {
    /// The tag as written in `ore.toml` and reports.
    pub fn label(self) -> &'static str {
        match self {
            Provenance::Calibrated => "calibrated",
            Provenance::Literature => "literature",
            Provenance::Derived => "derived",
            Provenance::Guess => "guess",
        }
    }
}

/// Surface breakage (abrasion, chipping) driven by the shear energy of the spectrum
/// \[derived placeholder\]: a caught bed loses `eta_s E_t / E_abr` kg of fines per event of
/// shear energy `E_t`, shared over the classes by mass (perfect mixing), so every class
/// abrades at the same specific rate `theta_c eta_s P_shear / (H E_abr)` \[1/s\]; the
/// abraded fines follow `B(y) = min(1, y / y_a)` below the fraction `y_a` of the parent's
/// lower sieve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SurfaceBreakage {
    /// Shear energy absorbed per kg of fines abraded, E_abr \[J/kg\].
    pub specific_energy_j_per_kg: f64,
    /// Share of a caught event's shear energy that works on the ore surface, eta_s \[-\].
    pub energy_share: f64,
    /// Abraded fragments are finer than this fraction of the parent size, y_a \[-\].
    pub fines_ratio: f64,
}

impl SurfaceBreakage {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.specific_energy_j_per_kg.is_finite() && self.specific_energy_j_per_kg > 0.0) {
            return Err(format!(
                "[surface] specific_energy_j_per_kg = {} must be > 0",
                self.specific_energy_j_per_kg
            ));
        }
        if !(self.energy_share > 0.0 && self.energy_share <= 1.0) {
            return Err(format!(
                "[surface] energy_share = {} must lie in (0, 1]",
                self.energy_share
            ));
        }
        if !(self.fines_ratio > 0.0 && self.fines_ratio < 1.0) {
            return Err(format!(
                "[surface] fines_ratio = {} must lie in (0, 1)",
                self.fines_ratio
            ));
        }
        Ok(())
    }
}

/// An ore's UCM description (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct UcmOre {
    /// The ore's name.
    pub name: String,
    /// Size classes the rates are computed on.
    pub classes: SizeClasses,
    /// Breakage probability against specific energy.
    pub response: BreakageResponse,
    /// Where fragments go.
    pub progeny: Progeny,
    /// Capture and energy split.
    pub capture: Capture,
    /// Optional surface breakage from the shear spectrum.
    pub surface: Option<SurfaceBreakage>,
    /// Ball sizes the ore's tests were ground with \[mm\] (checked against spectra).
    pub media_mm: Option<Vec<f64>>,
    /// Provenance of each parameter, by parameter name; missing ones are
    /// [`Provenance::Guess`].
    pub provenance: BTreeMap<String, Provenance>,
}

impl UcmOre {
    /// An ore on `classes` with every placeholder of the research note: Tavares response,
    /// t10 progeny, the monolayer capture with theta_c = 0.3, no surface breakage.
    pub fn placeholder(name: &str, classes: SizeClasses) -> Self {
        let mut provenance = BTreeMap::new();
        // docs/ucm.md's table: b' and the t-family are anchored on the thesis malachite
        // breakage function, eta follows from the bed's compliance; the rest are guesses.
        for name in ["b_prime", "t_family", "eta"] {
            provenance.insert(name.to_string(), Provenance::Derived);
        }
        Self {
            name: name.into(),
            classes,
            response: BreakageResponse::placeholder_tavares(),
            progeny: Progeny::placeholder_t10(),
            capture: Capture::placeholder(),
            surface: None,
            media_mm: None,
            provenance,
        }
    }

    /// Checks every part.
    pub fn validate(&self) -> Result<(), String> {
        self.response.validate().map_err(|e| e.to_string())?;
        self.progeny.validate().map_err(|e| e.to_string())?;
        self.capture.validate()?;
        if let Some(s) = &self.surface {
            s.validate()?;
        }
        if let Some(m) = &self.media_mm {
            if m.is_empty() || m.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
                return Err(format!(
                    "[media] ball_sizes_mm = {m:?}: give positive sizes in mm"
                ));
            }
        }
        Ok(())
    }

    /// The provenance of parameter `name`.
    pub fn provenance_of(&self, name: &str) -> Provenance {
        self.provenance
            .get(name)
            .copied()
            .unwrap_or(Provenance::Guess)
    }

    /// The continuous parameters that set the selection rates, in a fixed order, with
    /// the current values as starts: the response's, the capture's (`theta_c` or
    /// `theta_full`, `eta`, `bed_packing`, with a nip limit `nip_ratio` and
    /// `nip_exponent`) and, with surface breakage, `e_abr`. (The progeny does not change
    /// `S_i`: all fragments leave their parent's class.)
    pub fn parameters(&self) -> Vec<Parameter> {
        let ll = |lo: f64, hi: f64| Transform::LogLogistic { lo, hi };
        let mut p = Vec::new();
        match self.response {
            BreakageResponse::Tavares {
                e_inf_j_per_kg,
                d0_mm,
                phi,
                sigma,
                emax_ratio,
            } => {
                p.push(Parameter::new(
                    "e_inf",
                    "J/kg",
                    "large-size median fracture energy E_inf (Tavares)",
                    ll(1e-2, 1e6),
                    e_inf_j_per_kg,
                    (10.0, 3000.0),
                ));
                p.push(Parameter::new(
                    "d0",
                    "mm",
                    "size below which particles strengthen, d0 (Tavares)",
                    ll(1e-3, 1e4),
                    d0_mm.max(2e-3),
                    (0.5, 50.0),
                ));
                p.push(Parameter::new(
                    "phi",
                    "-",
                    "exponent of the size effect on E50 (Tavares)",
                    Transform::Logistic {
                        lo: 0.0,
                        hi: PHI_MAX,
                    },
                    phi,
                    (0.3, 2.5),
                ));
                p.push(Parameter::new(
                    "sigma",
                    "-",
                    "log-normal spread of fracture energies (Tavares)",
                    ll(0.02, 4.0),
                    sigma,
                    (0.3, 1.5),
                ));
                p.push(Parameter::new(
                    "emax_ratio",
                    "-",
                    "upper truncation Emax/E50 (Tavares)",
                    ll(1.01, 1e4),
                    emax_ratio,
                    (3.0, 50.0),
                ));
            }
            BreakageResponse::VogelPeukert {
                f_mat_kg_per_j_m,
                x_wmin_j_m_per_kg,
            } => {
                p.push(Parameter::new(
                    "f_mat",
                    "kg/(J m)",
                    "material strength f_Mat (Vogel-Peukert)",
                    ll(1e-6, 1e4),
                    f_mat_kg_per_j_m,
                    (0.05, 20.0),
                ));
                p.push(Parameter::new(
                    "x_wmin",
                    "J m/kg",
                    "threshold x W_m,min (Vogel-Peukert)",
                    ll(1e-9, 1e3),
                    x_wmin_j_m_per_kg.max(2e-9),
                    (0.01, 2.0),
                ));
            }
        }
        let (theta_name, theta) = match self.capture.share {
            CaptureShare::Fixed { theta_c } => ("theta_c", theta_c),
            CaptureShare::Filling { theta_full } => ("theta_full", theta_full),
        };
        p.push(Parameter::new(
            theta_name,
            "-",
            "share of collisions that catch ore",
            ll(1e-9, 1.0),
            theta,
            (0.01, 0.9),
        ));
        p.push(Parameter::new(
            "eta",
            "-",
            "share of the normal energy absorbed by the caught bed",
            ll(1e-4, 1.0),
            self.capture.energy_share,
            (0.1, 0.99),
        ));
        p.push(Parameter::new(
            "bed_packing",
            "-",
            "packing fraction of the caught monolayer",
            ll(0.01, 1.0),
            self.capture.bed_packing,
            (0.2, 0.8),
        ));
        if let Some(limit) = &self.capture.nip_limit {
            p.push(Parameter::new(
                "nip_ratio",
                "-",
                "size nipped with probability 1/2 per contact diameter 2 R_red",
                ll(1e-4, 10.0),
                limit.size_ratio,
                (0.01, 0.5),
            ));
            p.push(Parameter::new(
                "nip_exponent",
                "-",
                "sharpness of the nip limit Lambda_n",
                Transform::Logistic {
                    lo: 0.0,
                    hi: crate::ucm::capture::NipLimit::MAX_EXPONENT,
                },
                limit.exponent,
                (1.0, 20.0),
            ));
        }
        if let Some(s) = &self.surface {
            p.push(Parameter::new(
                "e_abr",
                "J/kg",
                "shear energy per kg abraded",
                ll(1.0, 1e12),
                s.specific_energy_j_per_kg,
                (1e3, 1e7),
            ));
        }
        p
    }

    /// Current values of [`UcmOre::parameters`], same order (a zero `d0` or `x_wmin`,
    /// outside the logarithmic bounds, shows as the bound).
    pub fn values(&self) -> Vec<f64> {
        self.parameters().iter().map(|p| p.start).collect()
    }

    /// The ore with only the parameters named in `names` set to `values` (same order):
    /// every other parameter keeps its exact value.
    pub fn with_named(&self, names: &[String], values: &[f64]) -> Self {
        let mut ore = self.clone();
        for (name, &v) in names.iter().zip(values) {
            ore.set(name, v);
        }
        ore
    }

    /// The ore with the parameters of [`UcmOre::parameters`] set to `values` (same
    /// order and length).
    pub fn with_values(&self, values: &[f64]) -> Self {
        let mut ore = self.clone();
        let names: Vec<String> = self.parameters().into_iter().map(|p| p.name).collect();
        for (name, &v) in names.iter().zip(values) {
            ore.set(name, v);
        }
        ore
    }

    /// The exact value of parameter `name`, `None` if the ore has no such parameter.
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match (&self.response, name) {
            (BreakageResponse::Tavares { e_inf_j_per_kg, .. }, "e_inf") => *e_inf_j_per_kg,
            (BreakageResponse::Tavares { d0_mm, .. }, "d0") => *d0_mm,
            (BreakageResponse::Tavares { phi, .. }, "phi") => *phi,
            (BreakageResponse::Tavares { sigma, .. }, "sigma") => *sigma,
            (BreakageResponse::Tavares { emax_ratio, .. }, "emax_ratio") => *emax_ratio,
            (
                BreakageResponse::VogelPeukert {
                    f_mat_kg_per_j_m, ..
                },
                "f_mat",
            ) => *f_mat_kg_per_j_m,
            (
                BreakageResponse::VogelPeukert {
                    x_wmin_j_m_per_kg, ..
                },
                "x_wmin",
            ) => *x_wmin_j_m_per_kg,
            (_, "theta_c") | (_, "theta_full") => match self.capture.share {
                CaptureShare::Fixed { theta_c } if name == "theta_c" => theta_c,
                CaptureShare::Filling { theta_full } if name == "theta_full" => theta_full,
                _ => return None,
            },
            (_, "eta") => self.capture.energy_share,
            (_, "bed_packing") => self.capture.bed_packing,
            (_, "nip_ratio") => self.capture.nip_limit?.size_ratio,
            (_, "nip_exponent") => self.capture.nip_limit?.exponent,
            (_, "e_abr") => self.surface?.specific_energy_j_per_kg,
            _ => return None,
        })
    }

    /// Sets parameter `name` to `value`; false if the ore has no such parameter.
    pub fn set(&mut self, name: &str, value: f64) -> bool {
        match (&mut self.response, name) {
            (BreakageResponse::Tavares { e_inf_j_per_kg, .. }, "e_inf") => *e_inf_j_per_kg = value,
            (BreakageResponse::Tavares { d0_mm, .. }, "d0") => *d0_mm = value,
            (BreakageResponse::Tavares { phi, .. }, "phi") => *phi = value,
            (BreakageResponse::Tavares { sigma, .. }, "sigma") => *sigma = value,
            (BreakageResponse::Tavares { emax_ratio, .. }, "emax_ratio") => *emax_ratio = value,
            (
                BreakageResponse::VogelPeukert {
                    f_mat_kg_per_j_m, ..
                },
                "f_mat",
            ) => *f_mat_kg_per_j_m = value,
            (
                BreakageResponse::VogelPeukert {
                    x_wmin_j_m_per_kg, ..
                },
                "x_wmin",
            ) => *x_wmin_j_m_per_kg = value,
            (_, "theta_c") | (_, "theta_full") => match &mut self.capture.share {
                CaptureShare::Fixed { theta_c } if name == "theta_c" => *theta_c = value,
                CaptureShare::Filling { theta_full } if name == "theta_full" => *theta_full = value,
                _ => return false,
            },
            (_, "eta") => self.capture.energy_share = value,
            (_, "bed_packing") => self.capture.bed_packing = value,
            (_, "nip_ratio") => match &mut self.capture.nip_limit {
                Some(l) => l.size_ratio = value,
                None => return false,
            },
            (_, "nip_exponent") => match &mut self.capture.nip_limit {
                Some(l) => l.exponent = value,
                None => return false,
            },
            (_, "e_abr") => match &mut self.surface {
                Some(s) => s.specific_energy_j_per_kg = value,
                None => return false,
            },
            _ => return false,
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_round_trip_through_values() {
        let c = SizeClasses::new(vec![2.0, 1.0]).unwrap();
        let ore = UcmOre::placeholder("x", c);
        let names: Vec<String> = ore.parameters().into_iter().map(|p| p.name).collect();
        assert_eq!(
            names,
            [
                "e_inf",
                "d0",
                "phi",
                "sigma",
                "emax_ratio",
                "theta_c",
                "eta",
                "bed_packing"
            ]
        );
        let mut v = ore.values();
        assert_eq!(v[0], 100.0);
        v[0] = 250.0;
        v[5] = 0.05;
        let changed = ore.with_values(&v);
        assert_eq!(changed.values(), v);
        assert!(matches!(
            changed.response,
            BreakageResponse::Tavares { e_inf_j_per_kg, .. } if e_inf_j_per_kg == 250.0
        ));
        assert!(!changed.clone().set("f_mat", 1.0));
        assert_eq!(changed.get("e_inf"), Some(250.0));
        assert_eq!(changed.get("theta_c"), Some(0.05));
        assert_eq!(changed.get("theta_full"), None);
        let only = ore.with_named(&["eta".to_string()], &[0.8]);
        assert_eq!(only.get("eta"), Some(0.8));
        assert_eq!(only.get("e_inf"), Some(100.0));
        assert_eq!(ore.provenance_of("e_inf"), Provenance::Guess);
        assert_eq!(ore.provenance_of("b_prime"), Provenance::Derived);
        assert_eq!(ore.provenance_of("a_pct"), Provenance::Guess);
    }
}
