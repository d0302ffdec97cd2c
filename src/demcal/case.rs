//! # A case file as an editable table
//!
//! A calibration runs the base case at every measured condition and design point, each
//! time with a few keys changed. [`CaseTemplate`] keeps the case as its TOML table and
//! makes each change as a key edit; [`CaseTemplate::case`] validates the result with the
//! DEM's own parser ([`DemCase::from_toml_str`]), so a calibration can never run a case
//! `grindkin dem run` would refuse, and [`CaseTemplate::text`] is a complete case file
//! (the form of `calibrated.toml`).

use super::CalError;
use crate::dem::config::{ConfigError, DemCase};
use crate::io::measured::{MeasuredCharge, MeasuredRow, MeasuredShape, MeasuredTable};
use toml::{Table, Value};

/// The warm-up and measured revolutions of every calibration run, and the settling.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RunProtocol {
    /// Warm-up revolutions before measuring.
    pub warmup_revolutions: f64,
    /// Measured revolutions.
    pub revolutions: f64,
}

/// A case as a TOML table, edited key by key.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseTemplate {
    table: Table,
}

impl CaseTemplate {
    /// The case in `text`, which must be a valid case file.
    pub fn parse(text: &str) -> Result<CaseTemplate, ConfigError> {
        DemCase::from_toml_str(text)?;
        let table: Table = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        Ok(CaseTemplate { table })
    }

    /// The validated case.
    pub fn case(&self) -> Result<DemCase, ConfigError> {
        DemCase::from_toml_str(&self.text())
    }

    /// The case file's text.
    pub fn text(&self) -> String {
        toml::to_string(&self.table).expect("a TOML table always serialises")
    }

    fn sub(&mut self, table: &str) -> &mut Table {
        let entry = self
            .table
            .entry(table.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        if !entry.is_table() {
            *entry = Value::Table(Table::new());
        }
        entry.as_table_mut().expect("made a table above")
    }

    /// Sets `[table] key = value`.
    pub fn set(&mut self, table: &str, key: &str, value: Value) {
        self.sub(table).insert(key.to_string(), value);
    }

    /// Removes `[table] key`.
    pub fn remove(&mut self, table: &str, key: &str) {
        self.sub(table).remove(key);
    }

    /// The number at `[table] key`, if it is one.
    pub fn number(&self, table: &str, key: &str) -> Option<f64> {
        match self.table.get(table)?.get(key)? {
            Value::Float(f) => Some(*f),
            Value::Integer(i) => Some(*i as f64),
            _ => None,
        }
    }

    /// Sets the title.
    pub fn set_title(&mut self, title: &str) {
        self.table
            .insert("title".into(), Value::String(title.to_string()));
    }

    /// This case with `[table] key = value`.
    pub fn with(&self, table: &str, key: &str, value: Value) -> CaseTemplate {
        let mut t = self.clone();
        t.set(table, key, value);
        t
    }

    /// This case with the run lengths of `protocol` (a fixed warm-up: the steady-state
    /// extension is removed so every run of a design has the same length).
    pub fn with_protocol(&self, protocol: &RunProtocol) -> CaseTemplate {
        let mut t = self.clone();
        t.set(
            "run",
            "warmup_revolutions",
            Value::Float(protocol.warmup_revolutions),
        );
        t.set("run", "revolutions", Value::Float(protocol.revolutions));
        t.remove("run", "steady_state_tolerance");
        t.remove("run", "max_warmup_revolutions");
        t
    }

    /// This case with placement seed `seed`.
    pub fn with_seed(&self, seed: u64) -> CaseTemplate {
        self.with("run", "seed", Value::Integer(seed as i64))
    }

    /// The placement seed (1 if not given).
    pub fn seed(&self) -> u64 {
        self.number("run", "seed").map_or(1, |s| s as u64)
    }

    /// This case at the condition of measured row `row`: its charge, speed, lifters and
    /// shell; a message says what is missing for it.
    pub fn for_row(&self, row: &MeasuredRow) -> Result<CaseTemplate, String> {
        let mut t = self.clone();
        for key in ["mass_kg", "count", "filling"] {
            t.remove("balls", key);
        }
        match row.charge {
            MeasuredCharge::MassKg(m) => t.set("balls", "mass_kg", Value::Float(m)),
            MeasuredCharge::Filling(j) => t.set("balls", "filling", Value::Float(j)),
        }
        t.remove("run", "speed_fraction_critical");
        t.set("run", "rpm", Value::Float(row.speed.rpm()));
        if let Some(n) = row.lifters {
            t.set("drum", "lifters", Value::Integer(n as i64));
            if n > 0 {
                for key in ["lifter_height_m", "lifter_width_m"] {
                    if t.number("drum", key).is_none() {
                        return Err(format!(
                            "lifters = {n}, but the base case has no drum.{key}: give the \
                             lifters' size in the base case"
                        ));
                    }
                }
            }
        }
        match row.shape {
            None => {}
            Some(MeasuredShape::Cylinder) => {
                t.set("drum", "shape", Value::String("cylinder".into()));
                t.remove("drum", "sides");
                if t.number("drum", "diameter_m").is_none() {
                    return Err(
                        "shape = cylinder, but the base case gives its polygon by side_m: give \
                         drum.diameter_m in the base case"
                            .into(),
                    );
                }
                t.remove("drum", "side_m");
            }
            Some(MeasuredShape::Polygon(sides)) => {
                t.set("drum", "shape", Value::String("polygon".into()));
                if let Some(n) = sides {
                    t.set("drum", "sides", Value::Integer(n as i64));
                    if t.number("drum", "side_m").is_some() {
                        return Err(format!(
                            "sides = {n}, but the base case gives its polygon by side_m: give \
                             drum.diameter_m (the equal-area diameter) in the base case"
                        ));
                    }
                } else if t.number("drum", "sides").is_none() {
                    return Err("shape = polygon needs sides (in the row or the base case)".into());
                }
            }
        }
        t.case().map_err(|e| e.to_string())?;
        Ok(t)
    }
}

/// A distinct DEM condition of a measured table and the rows measured at it.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    /// The base case at the condition, with the calibration's run protocol.
    pub template: CaseTemplate,
    /// Indices of its rows in the table.
    pub rows: Vec<usize>,
    /// The ids of its rows, joined by `+`.
    pub label: String,
}

/// The distinct conditions of `table`'s rows on `base` run with `protocol`, and the
/// condition of each row.
pub fn conditions(
    base: &CaseTemplate,
    table: &MeasuredTable,
    protocol: &RunProtocol,
) -> Result<(Vec<Condition>, Vec<usize>), CalError> {
    let mut out: Vec<Condition> = Vec::new();
    let mut of_row = Vec::with_capacity(table.rows.len());
    for (r, row) in table.rows.iter().enumerate() {
        let t = base
            .for_row(row)
            .map_err(|message| CalError::Condition {
                file: table.file.display().to_string(),
                line: row.line,
                row: row.id.clone(),
                message,
            })?
            .with_protocol(protocol);
        match out.iter().position(|c| c.template == t) {
            Some(c) => {
                out[c].rows.push(r);
                out[c].label = format!("{}+{}", out[c].label, row.id);
                of_row.push(c);
            }
            None => {
                out.push(Condition {
                    template: t,
                    rows: vec![r],
                    label: row.id.clone(),
                });
                of_row.push(out.len() - 1);
            }
        }
    }
    Ok((out, of_row))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::config::Speed;
    use crate::io::measured::MeasuredSpeed;

    const BASE: &str = r#"
title = "small"
[drum]
diameter_m = 0.2
length_m = 0.06
[balls]
diameter_m = 0.01
density = 7800.0
youngs_modulus = 2.08e11
poisson = 0.3
count = 300
[wall]
density = 1522.0
youngs_modulus = 3.33e11
poisson = 0.5
[contact]
restitution_ball_ball = 0.75
restitution_ball_wall = 0.45
friction_ball_ball = 0.5
friction_ball_wall = 0.65
rolling_ball_ball = 0.02
rolling_ball_wall = 0.01
[run]
speed_fraction_critical = 0.75
shear_modulus_scale = 1e-3
"#;

    fn row() -> MeasuredRow {
        MeasuredRow {
            id: "a".into(),
            line: 2,
            charge: MeasuredCharge::MassKg(1.2),
            speed: MeasuredSpeed::FractionOf {
                fraction: 0.7,
                critical_speed_rpm: 100.0,
            },
            lifters: None,
            shape: None,
            power_w: 1.0,
            shoulder_deg: None,
            toe_deg: None,
            power_sd_w: None,
            shoulder_sd_deg: None,
            toe_sd_deg: None,
            replicates: None,
        }
    }

    #[test]
    fn a_row_sets_charge_and_speed_and_the_text_is_a_case_file() {
        let t = CaseTemplate::parse(BASE).unwrap();
        let r = t.for_row(&row()).unwrap().with_seed(7);
        let case = r.case().unwrap();
        assert_eq!(case.speed, Speed::Rpm(70.0));
        assert_eq!(case.seed, 7);
        assert_eq!(
            case.amount,
            crate::dem::fill::ChargeAmount::MassKg(1.2),
            "{}",
            r.text()
        );
        assert_eq!(DemCase::from_toml_str(&r.text()).unwrap(), case);
        // lifters need their size in the base case
        let mut with_lifters = row();
        with_lifters.lifters = Some(4);
        let e = t.for_row(&with_lifters).unwrap_err();
        assert!(e.contains("drum.lifter_height_m"), "{e}");
    }
}
