//! # Reporting a diagnosis: text, JSON and a report folder
//!
//! - [`to_text`]: the summary `grindkin diagnose` prints: the noise, the baseline's
//!   disagreement and its worst regions in words, the candidates of every stage, the
//!   effects found with their explanation and parameters, and the gap before and after.
//! - [`to_json`]: the same as JSON (`--json`), with at least `effect`, `effects`,
//!   `baseline_rmse_pct`, `final_rmse_pct`, `candidates` [{`effect`, `rmse_pct`,
//!   `heldout_rmse_pct`, `score`, `accepted`, ...}] and `disagreement` (issue 6).
//! - [`DiagnosisReport`]: a folder ([`Report`]) with `summary.md`, `diagnosis.json`, `residuals.csv` and
//!   the residual maps of every test before and after (PNG + SVG, one colour scale per
//!   test so the gap visibly shrinks).

use crate::diagnose::disagreement::{Disagreement, Region, TestMap};
use crate::diagnose::{CandidateRecord, Diagnosis, FoundEffect};
use crate::fit::workflow::ParameterEstimate;
use crate::io::output::{OutputError, OutputFolder, Report};
use crate::plot::{file_stem, HeatMap};
use crate::sizes::fmt_size;
use serde_json::{json, Value};
use std::fmt::Write as _;

fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

fn opt(x: Option<f64>) -> Value {
    x.map_or(Value::Null, num)
}

fn parameter_json(p: &ParameterEstimate) -> Value {
    json!({
        "name": p.name,
        "unit": p.unit,
        "description": p.description,
        "value": num(p.value),
        "stderr": opt(p.stderr),
        "ci95": p.ci95.map_or(Value::Null, |(a, b)| json!([a, b])),
        "fixed": p.fixed,
    })
}

fn effect_json(e: &FoundEffect) -> Value {
    json!({
        "effect": e.family(),
        "form": e.effect,
        "group": e.group,
        "explanation": e.explanation,
        "extension": e.extension,
        "parameters": e.parameters.iter().map(parameter_json).collect::<Vec<_>>(),
        "model_parameters": e.model_parameters.iter().map(parameter_json).collect::<Vec<_>>(),
        "flags": e.flags,
        "rmse_before_pct": num(e.rmse_before_pct),
        "rmse_after_pct": num(e.rmse_after_pct),
        "f_statistic": num(e.comparison.f_statistic),
        "p_value": num(e.comparison.p_value),
        "gain": num(e.comparison.gain),
        "max_change_pct": num(e.comparison.max_change_pct),
        "signature": e.signature,
    })
}

fn candidate_json(c: &CandidateRecord) -> Value {
    json!({
        "effect": c.family(),
        "form": c.effect,
        "group": c.group,
        "stage": c.stage,
        "on_top_of": c.on_top_of,
        "rmse_pct": num(c.rmse_pct),
        "heldout_rmse_pct": opt(c.heldout_rmse_pct),
        "score": opt(c.score),
        "current_score": opt(c.current_score),
        "accepted": c.accepted,
        "extra_parameters": c.comparison.extra_parameters,
        "f_statistic": num(c.comparison.f_statistic),
        "p_value": num(c.comparison.p_value),
        "gain": num(c.comparison.gain),
        "max_change_pct": num(c.comparison.max_change_pct),
        "significant": c.comparison.significant,
        "signature": c.signature,
        "verdict": c.verdict,
        "status": c.status,
    })
}

fn region_json(r: &Region) -> Value {
    json!({
        "group": r.group,
        "test": r.test,
        "sizes": r.sizes,
        "times": r.times,
        "sieve_range_mm": [r.sieve_range_mm.0, r.sieve_range_mm.1],
        "time_range_min": [r.time_range_min.0, r.time_range_min.1],
        "z": num(r.z),
        "worst_residual_pct": num(r.worst_residual_pct),
        "text": r.text,
    })
}

fn noise_test_json(d: &Disagreement) -> Value {
    json!({
        "variance_ratio": num(d.variance_ratio),
        "p_value": num(d.p_value),
        "consistent_with_noise": d.consistent_with_noise,
        "passing_rmse_ratio": num(d.passing_rmse_ratio),
        "regions": d.regions.len(),
    })
}

/// The JSON form of a diagnosis (the shape `grindkin diagnose --json` prints).
///
/// Keys: `dataset`, `effect` (first effect found or `none`), `effects` [{`effect` (the
/// effect, as [`crate::diagnose::Effect::family`] names it), `form` (the candidate that
/// found it, one formulation of the effect), `group`, `explanation`, `extension`, `parameters` [{`name`, `unit`, `value`, `stderr`,
/// `ci95`}], `model_parameters`, `rmse_before_pct`, `rmse_after_pct`, `f_statistic`,
/// `p_value`, `gain`, `signature`}], `baseline_rmse_pct`, `final_rmse_pct`, `per_test`
/// [{`group`, `test`, `baseline_rmse_pct`, `final_rmse_pct`}], `noise` {`relative_sd_pct`,
/// `source`, `n_pseudo_residuals`}, `baseline_vs_noise` and `final_vs_noise`
/// {`variance_ratio`, `p_value`, `consistent_with_noise`, `passing_rmse_ratio`},
/// `candidates` [{`effect`, `form`,
/// `group`, `stage`, `rmse_pct`, `heldout_rmse_pct`, `score`, `accepted`, `f_statistic`,
/// `p_value`, `gain`, `max_change_pct`, `signature`, `verdict`}], `disagreement` (the
/// baseline's regions) and `disagreement_after` [{`test`, `sizes`, `times`, `z`,
/// `worst_residual_pct`, `text`}], `models`, `misfit_left` (the final model still leaves
/// a misfit beyond the noise, see [`Diagnosis::misfit_left`]), `notes`.
pub fn to_json(d: &Diagnosis) -> Value {
    json!({
        "dataset": d.dataset,
        "effect": d.effect(),
        "effects": d.effects.iter().map(effect_json).collect::<Vec<_>>(),
        "baseline_rmse_pct": num(d.baseline_rmse_pct),
        "final_rmse_pct": num(d.final_rmse_pct),
        "per_test": d.per_test.iter().map(|(g, t, b, a)| json!({
            "group": g,
            "test": t,
            "baseline_rmse_pct": opt(*b),
            "final_rmse_pct": opt(*a),
        })).collect::<Vec<_>>(),
        "noise": {
            "relative_sd_pct": num(100.0 * d.noise.relative_sd),
            "source": d.noise.source,
            "n_pseudo_residuals": d.noise.n_pseudo_residuals,
        },
        "baseline_vs_noise": noise_test_json(&d.before),
        "final_vs_noise": noise_test_json(&d.after),
        "candidates": d.candidates.iter().map(candidate_json).collect::<Vec<_>>(),
        "disagreement": d.before.regions.iter().map(region_json).collect::<Vec<_>>(),
        "disagreement_after": d.after.regions.iter().map(region_json).collect::<Vec<_>>(),
        "models": d.models.iter().map(|(g, b, f)| json!({
            "group": g,
            "baseline": b,
            "final": f,
        })).collect::<Vec<_>>(),
        "misfit_left": d.misfit_left,
        "notes": d.notes,
    })
}

fn pct(x: Option<f64>) -> String {
    x.filter(|v| v.is_finite())
        .map_or("-".into(), |v| format!("{v:.3}"))
}

fn parameter_line(p: &ParameterEstimate) -> String {
    let unit = if p.unit == "-" {
        String::new()
    } else {
        format!(" {}", p.unit)
    };
    match (p.stderr, p.ci95) {
        (Some(se), Some((lo, hi))) => format!(
            "{} = {}{unit} +- {} (95 %: {} to {}): {}",
            p.name,
            crate::fit::report::num(p.value),
            crate::fit::report::num(se),
            crate::fit::report::num(lo),
            crate::fit::report::num(hi),
            p.description
        ),
        _ => format!(
            "{} = {}{unit} (not determined by these data): {}",
            p.name,
            crate::fit::report::num(p.value),
            p.description
        ),
    }
}

fn noise_line(what: &str, d: &Disagreement) -> String {
    format!(
        "{what}: residual variance {:.2} x the noise (p = {:.1e}): {}",
        d.variance_ratio,
        d.p_value,
        if d.consistent_with_noise {
            "consistent with the measurement noise"
        } else {
            "more than the noise explains"
        }
    )
}

/// The text summary of a diagnosis.
pub fn to_text(d: &Diagnosis) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "diagnosis of {}", d.dataset);
    let _ = writeln!(
        s,
        "noise: {:.2} % relative error per screen ({})",
        100.0 * d.noise.relative_sd,
        match d.noise.source {
            crate::diagnose::NoiseSource::User => "given with --noise-pct".to_string(),
            crate::diagnose::NoiseSource::PseudoResiduals => format!(
                "estimated from {} pseudo-residuals along time of the final model",
                d.noise.n_pseudo_residuals
            ),
        }
    );
    let _ = writeln!(
        s,
        "\nbaseline: first-order kinetics, power-law D5, normalisable D6, no chipping; blends \
         additive"
    );
    let _ = writeln!(
        s,
        "  RMSE {:.3} % passing; {}",
        d.baseline_rmse_pct,
        noise_line("residuals", &d.before)
    );
    if d.before.regions.is_empty() {
        let _ = writeln!(s, "  no region of the residual map departs from the noise");
    } else {
        let _ = writeln!(s, "  where it disagrees (worst first):");
        for r in d.before.regions.iter().take(8) {
            let _ = writeln!(s, "  - {}", r.text);
        }
        if d.before.regions.len() > 8 {
            let _ = writeln!(s, "  - ... {} more regions", d.before.regions.len() - 8);
        }
    }
    let mut last: Option<(String, usize)> = None;
    for c in &d.candidates {
        let key = (c.group.clone(), c.stage);
        if last.as_ref() != Some(&key) {
            let _ = writeln!(
                s,
                "\ncandidates for {}, stage {}{}:",
                c.group,
                c.stage,
                if c.on_top_of.is_empty() {
                    " (on the baseline)".to_string()
                } else {
                    format!(" (on top of {})", c.on_top_of.join(" + "))
                }
            );
            let _ = writeln!(
                s,
                "  {:<26} {:>7} {:>9} {:>9} {:>8} {:>5} {:>7}  verdict",
                "effect", "RMSE %", "held-out", "F", "p", "gain", "max dP"
            );
            last = Some(key);
        }
        let _ = writeln!(
            s,
            "  {:<26} {:>7} {:>9} {:>9.1} {:>8.1e} {:>4.0}% {:>6.2}%  {}",
            c.effect,
            pct(Some(c.rmse_pct)),
            pct(c.heldout_rmse_pct),
            c.comparison.f_statistic,
            c.comparison.p_value,
            100.0 * c.comparison.gain,
            c.comparison.max_change_pct,
            c.verdict
        );
    }
    if d.effects.is_empty() && !d.misfit_left {
        let _ = writeln!(
            s,
            "\neffect: none. No candidate improves on the baseline significantly: the simple \
             model is adequate at this noise."
        );
    } else if d.effects.is_empty() {
        let _ = writeln!(
            s,
            "\neffect: none of the candidates. No candidate improves on the baseline significantly, \
             but its residuals exceed the noise: the data hold something else."
        );
    }
    for e in &d.effects {
        let form = if e.family() == e.effect {
            String::new()
        } else {
            format!(", in the form {}", e.effect)
        };
        let _ = writeln!(s, "\neffect found: {}{form} ({})", e.family(), e.group);
        let _ = writeln!(s, "  {}", e.explanation);
        let _ = writeln!(s, "  extension: {}", e.extension);
        let _ = writeln!(s, "  signature: {}", e.signature.text);
        for p in &e.parameters {
            let _ = writeln!(s, "  {}", parameter_line(p));
        }
        let _ = writeln!(
            s,
            "  RMSE of the {} tests {:.3} -> {:.3} % passing (F = {:.1}, p = {:.1e})",
            e.group,
            e.rmse_before_pct,
            e.rmse_after_pct,
            e.comparison.f_statistic,
            e.comparison.p_value
        );
        for f in &e.flags {
            let _ = writeln!(s, "  flag: {}", f.message);
        }
    }
    let _ = writeln!(s, "\nthe gap (RMSE of cumulative % passing):");
    let _ = writeln!(
        s,
        "  all tests: {:.3} -> {:.3} %",
        d.baseline_rmse_pct, d.final_rmse_pct
    );
    for (g, t, b, a) in &d.per_test {
        let _ = writeln!(s, "  {g}/{t}: {} -> {} %", pct(*b), pct(*a));
    }
    let _ = writeln!(s, "  {}", noise_line("final model", &d.after));
    if !d.after.regions.is_empty() {
        let _ = writeln!(s, "  regions still departing from the noise:");
        for r in d.after.regions.iter().take(5) {
            let _ = writeln!(s, "  - {}", r.text);
        }
    }
    for n in &d.notes {
        let _ = writeln!(s, "note: {n}");
    }
    s
}

fn heat_map(map: &TestMap, when: &str, scale: f64) -> HeatMap {
    // Rows: the sieves that carry residuals, coarse to fine.
    let rows: Vec<usize> = (0..map.sieves_mm.len())
        .filter(|&s| map.residual_pct[s].iter().any(|v| v.is_finite()))
        .collect();
    HeatMap {
        title: format!(
            "{when}: measured - predicted cumulative passing, {} {}",
            map.group, map.test
        ),
        x_label: "grinding time [min]".into(),
        y_label: "sieve [mm]".into(),
        columns: map.times_min.iter().map(|t| format!("{t}")).collect(),
        rows: rows.iter().map(|&s| fmt_size(map.sieves_mm[s])).collect(),
        values: rows.iter().map(|&s| map.residual_pct[s].clone()).collect(),
        scale: Some(scale),
        unit: "% passing".into(),
    }
}

/// The report folder of a diagnosis ([`Report`]): `summary.md`, `diagnosis.json`,
/// `residuals.csv` and the residual maps before and after of every test.
#[derive(Debug, Clone, Copy)]
pub struct DiagnosisReport<'a> {
    /// The diagnosis.
    pub diagnosis: &'a Diagnosis,
}

impl Report for DiagnosisReport<'_> {
    fn write_into(&self, out: &mut OutputFolder) -> Result<(), OutputError> {
        let d = self.diagnosis;
        let mut md = String::new();
        let _ = writeln!(md, "# Diagnosis of `{}`\n", d.dataset);
        let _ = writeln!(md, "```text\n{}```\n", to_text(d));
        let _ = writeln!(md, "## Residual maps before and after\n");
        let _ = writeln!(
            md,
            "Measured minus predicted cumulative % passing by sieve (rows) and grinding time \
             (columns); red: the model under-predicts passing (breaks too little), blue: it \
             over-predicts (breaks too much). Both maps of a test share one colour scale.\n"
        );
        let mut csv = String::from(
            "group,test,time_min,sieve_mm,baseline_residual_pct,baseline_z,final_residual_pct,final_z\n",
        );
        for (before, after) in d.before.maps.iter().zip(&d.after.maps) {
            maps_before_and_after(out, &mut md, before, after)?;
            residual_rows(&mut csv, before, after);
        }
        out.write("summary.md", md.as_bytes())?;
        out.write("residuals.csv", csv.as_bytes())?;
        let text = serde_json::to_string_pretty(&to_json(d)).unwrap_or_default();
        out.write("diagnosis.json", text.as_bytes())?;
        Ok(())
    }
}

/// A test's residual maps before and after on one colour scale, linked from `md`.
fn maps_before_and_after(
    out: &mut OutputFolder,
    md: &mut String,
    before: &TestMap,
    after: &TestMap,
) -> Result<(), OutputError> {
    let scale = before
        .residual_pct
        .iter()
        .flatten()
        .chain(after.residual_pct.iter().flatten())
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-6);
    let stem = format!("{}_{}", file_stem(&before.group), file_stem(&before.test));
    let _ = writeln!(
        md,
        "### {} {}: RMSE {} -> {} % passing\n",
        before.group,
        before.test,
        pct(before.rmse_pct),
        pct(after.rmse_pct)
    );
    for (map, when, name) in [
        (before, "baseline", "before"),
        (after, "final model", "after"),
    ] {
        let files =
            heat_map(map, when, scale).save_into(out, &format!("residuals_{name}_{stem}"))?;
        let _ = writeln!(
            md,
            "![{when}]({}) ([SVG]({}))\n",
            files[0].file_name().unwrap_or_default().to_string_lossy(),
            files[1].file_name().unwrap_or_default().to_string_lossy()
        );
    }
    Ok(())
}

/// A test's rows of `residuals.csv`: every residual before and after, with its z-score.
fn residual_rows(csv: &mut String, before: &TestMap, after: &TestMap) {
    for (s, sieve) in before.sieves_mm.iter().enumerate() {
        for (l, t) in before.times_min.iter().enumerate() {
            let b = before.residual_pct[s][l];
            if !b.is_finite() {
                continue;
            }
            let _ = writeln!(
                csv,
                "{},{},{t},{sieve},{b:.5},{:.4},{:.5},{:.4}",
                before.group, before.test, before.z[s][l], after.residual_pct[s][l], after.z[s][l]
            );
        }
    }
}
