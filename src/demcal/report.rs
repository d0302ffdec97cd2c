//! # The output folders of `dem calibrate`, `dem validate` and `dem diagnose`
//!
//! Each is a [`Report`] written through [`crate::io::output::OutputFolder`] (staged,
//! locked, moved into place when complete, with a manifest):
//!
//! - [`CalibrationReport`]: `calibrated.toml` (a complete case file `grindkin dem run`
//!   accepts), `calibration.json`, `summary.txt`, the response surfaces along each
//!   coefficient through the optimum (`surface_<coefficient>_<quantity>.png/.svg`), for
//!   two or more coefficients the maps of (model - measured) / noise over the first two
//!   (`map_<quantity>.png/.svg`), predicted against measured
//!   (`predicted_<quantity>.png/.svg`), and every DEM run in `runs/<key>.json`;
//! - [`ValidationReport`]: `validation.json`, `summary.txt`, predicted against measured,
//!   `runs/`;
//! - [`DiagnosisReport`]: `diagnosis.json`, `summary.txt`, `runs/`.
//!
//! `runs/` is the cache of the folder: a calibration, validation or diagnosis writing
//! into the same folder again reads it back ([`super::runs::FolderStore`]) and runs
//! only what it does not hold.

use super::calibrate::{Calibration, DesignRun, PointResult};
use super::design::Role;
use super::diagnose::DemDiagnosis;
use super::runs::StoredRun;
use super::validate::Validation;
use super::Quantity;
use crate::io::output::{OutputError, OutputFolder, Report};
use crate::plot::{HeatMap, Legend, LineChart, Mark, Series};
use serde_json::{json, Value};
use std::fmt::Write as _;

fn failed(out: &OutputFolder, name: &str, e: impl std::fmt::Display) -> OutputError {
    OutputError::Failed {
        path: out.target().join(name),
        message: e.to_string(),
    }
}

fn write_json(out: &mut OutputFolder, name: &str, value: &Value) -> Result<(), OutputError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| failed(out, name, e))?;
    out.write(name, text.as_bytes())?;
    Ok(())
}

/// Writes every kept run as `runs/<key>.json`.
fn write_runs(out: &mut OutputFolder, runs: &[StoredRun]) -> Result<(), OutputError> {
    for r in runs {
        let name = format!("runs/{}.json", r.key);
        let text = serde_json::to_string_pretty(r).map_err(|e| failed(out, &name, e))?;
        out.write(&name, text.as_bytes())?;
    }
    Ok(())
}

/// A number as JSON (non-finite as null).
fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

fn opt(v: Option<f64>) -> Value {
    v.map_or(Value::Null, num)
}

/// The JSON of the rows (`points` of a calibration, `rows` of a validation).
pub fn points_json(points: &[PointResult]) -> Value {
    Value::Array(
        points
            .iter()
            .map(|p| {
                json!({
                    "id": p.id,
                    "power_w_measured": num(p.power_w_measured),
                    "power_w_model": num(p.power_w_model),
                    "shoulder_deg_measured": opt(p.shoulder_deg_measured),
                    "shoulder_deg_model": opt(p.shoulder_deg_model),
                    "toe_deg_measured": opt(p.toe_deg_measured),
                    "toe_deg_model": opt(p.toe_deg_model),
                })
            })
            .collect(),
    )
}

/// The JSON of a calibration (`calibration.json`, `dem calibrate --json`).
///
/// Keys: `parameters` {name: value}, `stderr` {name: standard error or null},
/// `estimates` [{`name`, `unit`, `value`, `stderr`, `ci95`, `range`, `at_bound`,
/// `description`}], `objective` (chi^2 at the final runs), `objective_surface`,
/// `observations`, `runs` (DEM runs used), `reused_runs`, `points` [{`id`,
/// `power_w_measured`, `power_w_model`, `shoulder_deg_measured`, `shoulder_deg_model`,
/// `toe_deg_measured`, `toe_deg_model`}], `scatter` {`power_w`, `shoulder_deg`,
/// `toe_deg`, `dof`}, `protocol`, `angles`, `conditions`, `design` [{`condition`,
/// `role`, `replicate`, `values`, `key`, `power_w`, `shoulder_deg`, `toe_deg`,
/// `end_wall_shoulder_deg`, `wall_s`}], `notes`.
pub fn calibration_json(c: &Calibration) -> Value {
    let parameters: serde_json::Map<String, Value> = c
        .parameters
        .iter()
        .map(|p| (p.name.clone(), num(p.value)))
        .collect();
    let stderr: serde_json::Map<String, Value> = c
        .parameters
        .iter()
        .map(|p| (p.name.clone(), opt(p.stderr)))
        .collect();
    json!({
        "parameters": parameters,
        "stderr": stderr,
        "estimates": c.parameters,
        "objective": num(c.objective),
        "objective_surface": num(c.objective_surface),
        "observations": c.observations,
        "runs": c.runs,
        "reused_runs": c.reused_runs,
        "points": points_json(&c.points),
        "scatter": scatter_json(&c.scatter),
        "pure_scatter": scatter_json(&c.pure_scatter),
        "protocol": c.protocol,
        "angles": c.angles.name(),
        "conditions": c.conditions,
        "design": c.design.iter().map(design_json).collect::<Vec<_>>(),
        "notes": c.notes,
    })
}

fn scatter_json(s: &super::noise::Scatter) -> Value {
    json!({
        "power_w": opt(s.sd[0]),
        "shoulder_deg": opt(s.sd[1]),
        "toe_deg": opt(s.sd[2]),
        "dof": s.dof,
    })
}

fn design_json(d: &DesignRun) -> Value {
    json!({
        "condition": d.condition,
        "role": d.role,
        "replicate": d.replicate,
        "values": d.values,
        "key": d.key,
        "power_w": num(d.record.power_w),
        "shoulder_deg": opt(d.record.shoulder_deg),
        "toe_deg": opt(d.record.toe_deg),
        "end_wall_shoulder_deg": opt(d.record.end_wall_shoulder_deg),
        "wall_s": num(d.record.wall_s),
    })
}

/// The JSON of a validation (`validation.json`, `dem validate --json`): `rows` (as the
/// calibration's `points`), `power_rms_pct`, `shoulder_rms_deg`, `toe_rms_deg`,
/// `scatter`, `angles`, `runs`, `reused_runs`.
pub fn validation_json(v: &Validation) -> Value {
    json!({
        "rows": points_json(&v.rows),
        "power_rms_pct": num(v.power_rms_pct),
        "shoulder_rms_deg": opt(v.shoulder_rms_deg),
        "toe_rms_deg": opt(v.toe_rms_deg),
        "scatter": scatter_json(&v.scatter),
        "angles": v.angles.name(),
        "runs": v.runs,
        "reused_runs": v.reused_runs,
    })
}

/// The JSON of a diagnosis (`diagnosis.json`, `dem diagnose --json`), the shape of the
/// PBM diagnosis: `effect`, `effects`, `baseline_rms_pct`, `final_rms_pct`,
/// `candidates`, and `baseline_shoulder_rms_deg`, `final_shoulder_rms_deg`,
/// `baseline_chi2`, `final_chi2`, `baseline_p_value`, `consistent_with_noise`, `rows`,
/// `disagreement`, `scatter`, `replicates`, `runs`, `reused_runs`, `notes`.
pub fn diagnosis_json(d: &DemDiagnosis) -> Value {
    let mut v = serde_json::to_value(d).unwrap_or(Value::Null);
    if let Some(m) = v.as_object_mut() {
        m.insert("scatter".into(), scatter_json(&d.scatter));
    }
    v
}

fn estimate_line(p: &super::calibrate::Estimate) -> String {
    let unit = if p.unit == "-" {
        String::new()
    } else {
        format!(" {}", p.unit)
    };
    match (p.stderr, p.ci95) {
        (Some(se), Some((lo, hi))) => format!(
            "{} = {:.4}{unit} +- {:.2e} (95 %: {:.4} to {:.4}){}",
            p.name,
            p.value,
            se,
            lo,
            hi,
            if p.at_bound {
                ", at the end of its range"
            } else {
                ""
            }
        ),
        _ => format!("{} = {:.4}{unit} (not determined)", p.name, p.value),
    }
}

fn points_text(s: &mut String, points: &[PointResult]) {
    let _ = writeln!(
        s,
        "{:<16} {:>10} {:>10} {:>8} {:>8} {:>8} {:>8}",
        "row", "P meas W", "P model W", "sh meas", "sh model", "toe meas", "toe mod"
    );
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
    for p in points {
        let _ = writeln!(
            s,
            "{:<16} {:>10.2} {:>10.2} {:>8} {:>8} {:>8} {:>8}",
            p.id,
            p.power_w_measured,
            p.power_w_model,
            f(p.shoulder_deg_measured),
            f(p.shoulder_deg_model),
            f(p.toe_deg_measured),
            f(p.toe_deg_model)
        );
    }
}

fn scatter_text(s: &super::noise::Scatter) -> String {
    let f = |v: Option<f64>, u: &str| v.map_or("-".to_string(), |x| format!("{x:.3} {u}"));
    format!(
        "run-to-run scatter (one run): power {}, shoulder {}, toe {} (dof {:?})",
        f(s.sd[0], "W"),
        f(s.sd[1], "deg"),
        f(s.sd[2], "deg"),
        s.dof
    )
}

/// The text summary of a calibration.
pub fn calibration_text(c: &Calibration) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "calibration ({} angles), {} measured values, {} DEM runs ({} reused)",
        c.angles.name(),
        c.observations,
        c.runs,
        c.reused_runs
    );
    for p in &c.parameters {
        let _ = writeln!(s, "  {}", estimate_line(p));
    }
    let _ = writeln!(
        s,
        "objective chi^2 = {:.2} at the final runs ({:.2} on the surfaces)",
        c.objective, c.objective_surface
    );
    let _ = writeln!(s, "{} [noise used]", scatter_text(&c.scatter));
    let _ = writeln!(s, "{} [centre repeats]", scatter_text(&c.pure_scatter));
    points_text(&mut s, &c.points);
    for n in &c.notes {
        let _ = writeln!(s, "note: {n}");
    }
    s
}

/// The text summary of a validation.
pub fn validation_text(v: &Validation) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "validation ({} angles), {} DEM runs ({} reused)",
        v.angles.name(),
        v.runs,
        v.reused_runs
    );
    points_text(&mut s, &v.rows);
    let f = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.2} deg"));
    let _ = writeln!(
        s,
        "power RMS {:.2} %, shoulder RMS {}, toe RMS {}",
        v.power_rms_pct,
        f(v.shoulder_rms_deg),
        f(v.toe_rms_deg)
    );
    if v.scatter.sd.iter().any(Option::is_some) {
        let _ = writeln!(s, "{}", scatter_text(&v.scatter));
    }
    s
}

/// The text summary of a diagnosis.
pub fn diagnosis_text(d: &DemDiagnosis) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "DEM diagnosis: {} measured values, {} DEM runs ({} reused)",
        d.observations, d.runs, d.reused_runs
    );
    let _ = writeln!(s, "{}", scatter_text(&d.scatter));
    for line in &d.disagreement {
        let _ = writeln!(s, "  {line}");
    }
    let _ = writeln!(
        s,
        "baseline: chi^2 = {:.1} for {} values (p = {:.2e}): {}",
        d.baseline_chi2,
        d.observations,
        d.baseline_p_value,
        if d.consistent_with_noise {
            "within the noise"
        } else {
            "more than the noise explains"
        }
    );
    let _ = writeln!(s, "effect: {}", d.effect);
    for e in &d.effects {
        let _ = writeln!(s, "  {} (stage {}): {}", e.effect, e.stage, e.explanation);
        for p in &e.parameters {
            let _ = writeln!(s, "    {}", estimate_line(p));
        }
        if !e.indistinguishable_from.is_empty() {
            let _ = writeln!(
                s,
                "    explains the measurements no better than {}: these measurements \
                 cannot tell them apart",
                e.indistinguishable_from.join(", ")
            );
        }
    }
    let f = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.2} deg"));
    let _ = writeln!(
        s,
        "gap: power RMS {:.2} % -> {:.2} %, shoulder RMS {} -> {}",
        d.baseline_rms_pct,
        d.final_rms_pct,
        f(d.baseline_shoulder_rms_deg),
        f(d.final_shoulder_rms_deg)
    );
    let _ = writeln!(s, "candidates:");
    for c in &d.candidates {
        let params: Vec<String> = c
            .parameters
            .iter()
            .map(|p| format!("{} = {:.4}", p.name, p.value))
            .collect();
        let _ = writeln!(
            s,
            "  [{}] {:<22} score {:>9.2} {:<28} {}",
            c.stage,
            c.effect,
            c.score,
            params.join(", "),
            c.verdict
        );
    }
    for n in &d.notes {
        let _ = writeln!(s, "note: {n}");
    }
    s
}

/// Predicted against measured for `q`, with the 1:1 line.
fn predicted_chart(points: &[PointResult], q: Quantity) -> Option<LineChart> {
    let pairs: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| match q {
            Quantity::Power => Some((p.power_w_measured, p.power_w_model)),
            Quantity::Shoulder => Some((p.shoulder_deg_measured?, p.shoulder_deg_model?)),
            Quantity::Toe => Some((p.toe_deg_measured?, p.toe_deg_model?)),
        })
        .collect();
    if pairs.is_empty() {
        return None;
    }
    let (lo, hi) = pairs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.0.min(p.1)), hi.max(p.0.max(p.1)))
        });
    let pad = (0.05 * (hi - lo)).max(if q == Quantity::Power { 0.02 * hi } else { 2.0 });
    let (lo, hi) = (lo - pad, hi + pad);
    Some(LineChart {
        title: format!("{}: DEM against measured", q.name()),
        x_label: format!("measured {} [{}]", q.name(), q.unit()),
        y_label: format!("DEM {} [{}]", q.name(), q.unit()),
        x_range: Some((lo, hi)),
        y_range: Some((lo, hi)),
        series: vec![
            Series::new("1:1", vec![(lo, lo), (hi, hi)], Mark::Dashed, 7),
            Series::new("conditions", pairs, Mark::Points, 0),
        ],
        legend: Legend::LowerRight,
        ..Default::default()
    })
}

/// The surface of `q` at condition 0 along coefficient `i` through the optimum, with
/// the measured value, the runs on that axis of the design and the direct runs.
fn slice_chart(c: &Calibration, i: usize, q: Quantity) -> Option<LineChart> {
    let surface = &c.surfaces.iter().find(|s| s.0 == 0 && s.1 == q)?.2;
    let v = &c.varied[i];
    let k = c.coded_optimum.len();
    let curve: Vec<(f64, f64)> = (0..=60)
        .map(|j| {
            let mut x = c.coded_optimum.clone();
            x[i] = -1.0 + 2.0 * j as f64 / 60.0;
            (v.natural(x[i]), surface.value(&x))
        })
        .collect();
    let value = |d: &DesignRun| super::noise::model_value(&d.record, q, c.angles);
    let on_axis: Vec<(f64, f64)> = c
        .design
        .iter()
        .filter(|d| d.condition == 0 && (0..k).all(|j| j == i || d.coded[j].abs() < 1e-9))
        .filter(|d| matches!(d.role, Role::Axial | Role::Center))
        .filter_map(|d| Some((d.values[i], value(d)?)))
        .collect();
    let direct: Vec<(f64, f64)> = c
        .design
        .iter()
        .filter(|d| d.condition == 0 && matches!(d.role, Role::Refinement | Role::Final))
        .filter_map(|d| Some((d.values[i], value(d)?)))
        .collect();
    let (lo, hi) = (v.natural(-1.0), v.natural(1.0));
    let mut series = vec![
        Series::new("surface through the optimum", curve, Mark::Line, 0),
        Series::new(
            "design runs on this axis (others at the centre)",
            on_axis,
            Mark::Points,
            2,
        ),
        Series::new("direct runs near the optimum", direct, Mark::Points, 1),
    ];
    let row = c.points.first()?;
    let measured = match q {
        Quantity::Power => Some(row.power_w_measured),
        Quantity::Shoulder => row.shoulder_deg_measured,
        Quantity::Toe => row.toe_deg_measured,
    };
    if let Some(m) = measured {
        series.push(Series::new(
            format!("measured ({})", row.id),
            vec![(lo, m), (hi, m)],
            Mark::Dashed,
            7,
        ));
    }
    Some(LineChart {
        title: format!(
            "{} at {}: response surface along {}",
            q.name(),
            c.conditions[0],
            v.knob.name()
        ),
        x_label: format!("{} [{}]", v.knob.name(), v.knob.unit()),
        y_label: format!("{} [{}]", q.name(), q.unit()),
        x_log: v.logarithmic,
        x_range: Some((lo, hi)),
        series,
        legend: Legend::UpperRight,
        ..Default::default()
    })
}

/// (surface - measured) / noise of `q` at the first row over the first two coefficients
/// (the others at the optimum): the calibration's solution lies where the maps of
/// power and shoulder are both near zero.
fn map_chart(c: &Calibration, q: Quantity) -> Option<HeatMap> {
    if c.coded_optimum.len() < 2 {
        return None;
    }
    let surface = &c.surfaces.iter().find(|s| s.0 == 0 && s.1 == q)?.2;
    let row = c.points.first()?;
    let measured = match q {
        Quantity::Power => row.power_w_measured,
        Quantity::Shoulder => row.shoulder_deg_measured?,
        Quantity::Toe => row.toe_deg_measured?,
    };
    let noise = c.scatter.sd[q.index()]?;
    let n = 11;
    let grid: Vec<f64> = (0..n)
        .map(|j| -1.0 + 2.0 * j as f64 / (n - 1) as f64)
        .collect();
    let (a, b) = (&c.varied[0], &c.varied[1]);
    let values = grid
        .iter()
        .rev()
        .map(|&y| {
            grid.iter()
                .map(|&x| {
                    let mut p = c.coded_optimum.clone();
                    p[0] = x;
                    p[1] = y;
                    (surface.value(&p) - measured) / noise
                })
                .collect()
        })
        .collect();
    Some(HeatMap {
        title: format!(
            "{}: (surface - measured) / run-to-run scatter at {}",
            q.name(),
            row.id
        ),
        x_label: a.knob.name().to_string(),
        y_label: b.knob.name().to_string(),
        columns: grid
            .iter()
            .map(|&x| crate::plot::tick_label(a.natural(x)))
            .collect(),
        rows: grid
            .iter()
            .rev()
            .map(|&y| crate::plot::tick_label(b.natural(y)))
            .collect(),
        values,
        scale: None,
        unit: "noise units".into(),
    })
}

/// The output folder of `dem calibrate`.
#[derive(Debug, Clone, Copy)]
pub struct CalibrationReport<'a> {
    /// The calibration.
    pub calibration: &'a Calibration,
    /// Every run kept (written to `runs/`).
    pub runs: &'a [StoredRun],
}

impl Report for CalibrationReport<'_> {
    fn write_into(&self, out: &mut OutputFolder) -> Result<(), OutputError> {
        let c = self.calibration;
        out.write("calibrated.toml", c.calibrated_case.as_bytes())?;
        write_json(out, "calibration.json", &calibration_json(c))?;
        out.write("summary.txt", calibration_text(c).as_bytes())?;
        let quantities: Vec<Quantity> = Quantity::ALL
            .into_iter()
            .filter(|q| c.surfaces.iter().any(|s| s.1 == *q))
            .collect();
        for &q in &quantities {
            for i in 0..c.coded_optimum.len() {
                if let Some(chart) = slice_chart(c, i, q) {
                    chart.save_into(
                        out,
                        &format!("surface_{}_{}", c.varied[i].knob.name(), q.name()),
                    )?;
                }
            }
            if let Some(map) = map_chart(c, q) {
                map.save_into(out, &format!("map_{}", q.name()))?;
            }
            if let Some(chart) = predicted_chart(&c.points, q) {
                chart.save_into(out, &format!("predicted_{}", q.name()))?;
            }
        }
        write_runs(out, self.runs)
    }
}

/// The output folder of `dem validate`.
#[derive(Debug, Clone, Copy)]
pub struct ValidationReport<'a> {
    /// The validation.
    pub validation: &'a Validation,
    /// Every run kept.
    pub runs: &'a [StoredRun],
}

impl Report for ValidationReport<'_> {
    fn write_into(&self, out: &mut OutputFolder) -> Result<(), OutputError> {
        let v = self.validation;
        write_json(out, "validation.json", &validation_json(v))?;
        out.write("summary.txt", validation_text(v).as_bytes())?;
        for q in Quantity::ALL {
            if let Some(chart) = predicted_chart(&v.rows, q) {
                chart.save_into(out, &format!("predicted_{}", q.name()))?;
            }
        }
        write_runs(out, self.runs)
    }
}

/// The output folder of `dem diagnose --out`.
#[derive(Debug, Clone, Copy)]
pub struct DiagnosisReport<'a> {
    /// The diagnosis.
    pub diagnosis: &'a DemDiagnosis,
    /// Every run kept.
    pub runs: &'a [StoredRun],
}

impl Report for DiagnosisReport<'_> {
    fn write_into(&self, out: &mut OutputFolder) -> Result<(), OutputError> {
        write_json(out, "diagnosis.json", &diagnosis_json(self.diagnosis))?;
        out.write("summary.txt", diagnosis_text(self.diagnosis).as_bytes())?;
        write_runs(out, self.runs)
    }
}
