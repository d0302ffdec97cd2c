//! # Fit outputs: JSON, `params.toml` metadata, plots and the markdown summary
//!
//! - [`to_json`]: the machine-readable result of `grindkin fit --json`.
//! - [`params_metadata`]: the `[fit]` table stored in `params.toml` next to the model
//!   (method, objective, RMSE, standard errors and intervals, size convention, flags), kept
//!   as-is by [`crate::io::params`] so a fitted model carries its provenance.
//! - [`FitReport`]: the report folder ([`Report`]) with PNG + SVG plots (first-order
//!   plot per feed class with its line; S against size with the fitted curve and the
//!   point estimates; B curves; measured against predicted cumulative passing per time; a
//!   residual map of size x time), a CSV of every residual and a `summary.md` linking
//!   them.
//! - [`fitted_model`]: the model as actually fitted, in words (every output states it).

use crate::fit::data::FitData;
use crate::fit::workflow::{FitResult, Method, ParameterEstimate};
use crate::io::output::{OutputError, OutputFolder, Report};
use crate::plot::{file_stem, HeatMap, LineChart, Mark, Series};
use crate::sizes::fmt_size;
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::path::PathBuf;

fn opt(v: Option<f64>) -> Value {
    v.filter(|x| x.is_finite()).map_or(Value::Null, Value::from)
}

fn value_of(result: &FitResult, name: &str) -> Value {
    opt(result.parameter(name).map(|p| p.value))
}

/// The JSON form of a fit result (the shape `grindkin fit --json` prints).
///
/// Keys: `dataset`, `method`, `model`, `size_convention`, `selection` {`form`, `a`,
/// `alpha`, `mu`, `lambda`} (`mu`, `lambda` null for the power law; the free form, D23,
/// has `a`..`lambda` null and adds `sizes_mm`, `classes`, `rates_per_min`, `rates_ci95`,
/// `smoothness` {`chosen_weight`, `trials`} and `d5`, the D5 fit beside it), `breakage` {`phi`,
/// `gamma`, `beta`, `delta`}, `objective` (its value), `objective_kind`, `ssr`,
/// `rmse_pct`, `n_residuals`, `dof`, `stderr` {name: value or null}, `ci95` {name:
/// [lo, hi] or null}, `fixed`, `correlation` {`names`, `matrix`}, `covariance`,
/// `converged`, `status`, `starts`, `flags`, `notes`, `per_test` [{`id`, `feed_class`,
/// `s_first_order`, `s_first_order_stderr`, `rmse_pct`}], `first_order`, `bii`.
pub fn to_json(result: &FitResult, data: &FitData) -> Value {
    let mut stderr = Map::new();
    let mut ci95 = Map::new();
    for p in &result.parameters {
        stderr.insert(p.name.clone(), opt(p.stderr));
        ci95.insert(
            p.name.clone(),
            p.ci95.map_or(Value::Null, |(lo, hi)| json!([lo, hi])),
        );
    }
    let fixed: Vec<&str> = result
        .parameters
        .iter()
        .filter(|p| p.fixed)
        .map(|p| p.name.as_str())
        .collect();
    let per_test: Vec<Value> = result
        .per_test
        .iter()
        .map(|t| {
            json!({
                "id": t.id,
                "feed_class": t.feed_class,
                "s_first_order": opt(t.s_first_order),
                "s_first_order_stderr": opt(t.s_first_order_stderr),
                "rmse_pct": opt(t.rmse_pct),
                "bii_phi_gamma_beta": t.bii_phi_gamma_beta,
            })
        })
        .collect();
    let matrix: Vec<Vec<Value>> = result
        .correlation
        .iter()
        .map(|row| row.iter().map(|c| opt(*c)).collect())
        .collect();
    json!({
        "dataset": data.name,
        "method": match result.method { Method::OneSize => "one-size", Method::BackCalc => "backcalc" },
        "model": fitted_model(result),
        "size_convention": result.model.convention,
        "selection": selection_json(result, data),
        "breakage": {
            "phi": value_of(result, "phi"),
            "gamma": value_of(result, "gamma"),
            "beta": value_of(result, "beta"),
            "delta": value_of(result, "delta"),
        },
        "objective": result.objective.value(result.ssr),
        "objective_kind": result.objective.name(),
        "objective_description": result.objective.describe(),
        "ssr": result.ssr,
        "rmse_pct": result.rmse_pct,
        "n_residuals": result.n_residuals,
        "dof": result.dof,
        "stderr": stderr,
        "ci95": ci95,
        "fixed": fixed,
        "correlation": {"names": result.correlation_names, "matrix": matrix},
        "covariance": result.covariance,
        "converged": result.converged(),
        "status": result.status.describe(),
        "starts": result.starts,
        "flags": result.flags,
        "notes": result.notes,
        "per_test": per_test,
        "first_order": result.one_size.as_ref().map(|a| &a.first_order),
        "bii": result.one_size.as_ref().map(|a| &a.bii),
    })
}

/// The `selection` object of [`to_json`]: D5's parameters, and for the free form (D23)
/// also the rates per reference class with their intervals, the roughness weights tried
/// and the D5 fit beside it.
fn selection_json(result: &FitResult, data: &FitData) -> Value {
    let mut sel = json!({
        "form": result.model.selection,
        "a": value_of(result, "a"),
        "alpha": value_of(result, "alpha"),
        "mu": value_of(result, "mu"),
        "lambda": value_of(result, "lambda"),
    });
    let Some(free) = &result.free else {
        return sel;
    };
    let n = result.model.n_selection();
    let params = &result.parameters[..n];
    let d5_values = free.d5.values();
    let d5_rates = free.d5.model.rates(&d5_values, &data.reference).ok();
    sel["sizes_mm"] = json!((0..n)
        .map(|k| result.model.class_size_mm(&data.reference, k))
        .collect::<Vec<_>>());
    sel["classes"] = json!((0..n).map(|k| data.reference.label(k)).collect::<Vec<_>>());
    sel["rates_per_min"] = json!(params.iter().map(|p| p.value).collect::<Vec<_>>());
    sel["rates_ci95"] = json!(params
        .iter()
        .map(|p| p.ci95.map_or(Value::Null, |(lo, hi)| json!([lo, hi])))
        .collect::<Vec<_>>());
    sel["smoothness"] = json!({
        "chosen_weight": free.chosen_weight,
        "trials": free.trials,
    });
    sel["d5"] = json!({
        "form": free.d5.model.selection,
        "a": value_of(&free.d5, "a"),
        "alpha": value_of(&free.d5, "alpha"),
        "mu": value_of(&free.d5, "mu"),
        "lambda": value_of(&free.d5, "lambda"),
        "phi": value_of(&free.d5, "phi"),
        "gamma": value_of(&free.d5, "gamma"),
        "beta": value_of(&free.d5, "beta"),
        "rmse_pct": free.d5.rmse_pct,
        "rates_per_min": d5_rates.map(|r| r[..n].to_vec()),
        "flags": free.d5.flags,
    });
    sel
}

/// The `[fit]` metadata table written into `params.toml`.
pub fn params_metadata(result: &FitResult, data: &FitData) -> toml::Table {
    let mut t = toml::Table::new();
    t.insert("dataset".into(), data.name.clone().into());
    t.insert("source".into(), data.source.clone().into());
    t.insert(
        "method".into(),
        match result.method {
            Method::OneSize => "one-size",
            Method::BackCalc => "backcalc",
        }
        .into(),
    );
    t.insert("model".into(), fitted_model(result).into());
    t.insert("objective_kind".into(), result.objective.name().into());
    t.insert(
        "objective".into(),
        result.objective.value(result.ssr).into(),
    );
    t.insert("rmse_pct".into(), result.rmse_pct.into());
    t.insert("converged".into(), result.converged().into());
    t.insert("status".into(), result.status.describe().into());
    t.insert(
        "grindkin_version".into(),
        env!("CARGO_PKG_VERSION").to_string().into(),
    );
    let mut se = toml::Table::new();
    let mut ci = toml::Table::new();
    for p in &result.parameters {
        if let Some(s) = p.stderr.filter(|s| s.is_finite()) {
            se.insert(p.name.clone(), s.into());
        }
        if let Some((lo, hi)) = p.ci95.filter(|c| c.0.is_finite() && c.1.is_finite()) {
            ci.insert(
                p.name.clone(),
                toml::Value::Array(vec![lo.into(), hi.into()]),
            );
        }
    }
    t.insert("stderr".into(), se.into());
    t.insert("ci95".into(), ci.into());
    let fixed: Vec<toml::Value> = result
        .parameters
        .iter()
        .filter(|p| p.fixed)
        .map(|p| p.name.clone().into())
        .collect();
    t.insert("fixed".into(), fixed.into());
    let flags: Vec<toml::Value> = result
        .flags
        .iter()
        .map(|f| f.message.clone().into())
        .collect();
    t.insert("flags".into(), flags.into());
    t
}

/// A plain-text summary for the terminal.
pub fn text_summary(result: &FitResult, data: &FitData) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} fit of '{}' ({} tests, {} distributions): {}",
        match result.method {
            Method::OneSize => "One-size-fraction",
            Method::BackCalc => "Back-calculation",
        },
        data.name,
        data.tests.len(),
        data.n_distributions(),
        result.status.describe()
    );
    let _ = writeln!(s, "model: {}", fitted_model(result));
    let _ = writeln!(
        s,
        "objective ({}): {:.5}   RMSE of cumulative passing: {:.3} %",
        result.objective.name(),
        result.objective.value(result.ssr),
        result.rmse_pct
    );
    let _ = writeln!(
        s,
        "\n{:<8} {:>12} {:>11} {:>25}  unit",
        "param", "value", "std.err", "95 % interval"
    );
    for p in &result.parameters {
        let se = p
            .stderr
            .map_or_else(|| if p.fixed { "fixed".into() } else { "-".into() }, num);
        let ci = p.ci95.map_or_else(
            || "-".into(),
            |(lo, hi)| format!("[{}, {}]", num(lo), num(hi)),
        );
        let _ = writeln!(
            s,
            "{:<8} {:>12} {:>11} {:>25}  {}",
            p.name,
            num(p.value),
            se,
            ci,
            p.unit
        );
    }
    let _ = writeln!(
        s,
        "\n{:<8} {:>12} {:>12} {:>10}",
        "test", "feed class", "S (D4)", "RMSE %"
    );
    for t in &result.per_test {
        let _ = writeln!(
            s,
            "{:<8} {:>12} {:>12} {:>10}",
            t.id,
            t.feed_class.clone().unwrap_or_else(|| "-".into()),
            t.s_first_order.map_or("-".into(), |v| format!("{v:.4}")),
            t.rmse_pct.map_or("-".into(), |v| format!("{v:.3}"))
        );
    }
    for f in &result.flags {
        let _ = writeln!(s, "flag: {}", f.message);
    }
    for n in &result.notes {
        let _ = writeln!(s, "note: {n}");
    }
    s
}

/// A number for tables: 4 significant digits, scientific outside 1e-3..1e5.
pub fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if !x.is_finite() {
        format!("{x}")
    } else if (1e-3..1e5).contains(&x.abs()) {
        crate::fit::uncertainty::sig(x)
    } else {
        format!("{x:.3e}")
    }
}

/// What was fitted, in words: the model's own description (D5 form, size convention,
/// D6 form) with the breakage as actually fitted, and the parameters the user held fixed.
/// A `delta` fixed at a non-zero value makes D6 non-normalisable whatever the model was
/// set up as, so the description follows the estimate, not the option.
pub fn fitted_model(result: &FitResult) -> String {
    let described = crate::fit::model::ForwardModel::describe(&result.model);
    let delta = result.parameter("delta");
    // delta is fixed at 0 by the model itself unless it is fitted
    let user_fixed = |p: &ParameterEstimate| {
        p.fixed && (p.name != "delta" || p.value != 0.0 || result.model.fit_delta)
    };
    let breakage = delta.map(|d| match (d.fixed, d.value == 0.0) {
        (true, true) => "normalisable (delta = 0)".to_string(),
        (true, false) => format!("non-normalisable (delta fixed at {})", num(d.value)),
        (false, _) => "non-normalisable (delta fitted)".to_string(),
    });
    let mut text = match (breakage, described.split_once(", breakage D6 ")) {
        (Some(b), Some((head, _))) => format!("{head}, breakage D6 {b}"),
        // a description of another shape still gets the breakage as fitted
        (Some(b), None) if !described.contains(&b) => format!("{described}; breakage D6 {b}"),
        _ => described,
    };
    let fixed: Vec<String> = result
        .parameters
        .iter()
        .filter(|p| user_fixed(p) && p.name != "delta")
        .map(|p| format!("{} = {}", p.name, num(p.value)))
        .collect();
    if !fixed.is_empty() {
        text.push_str(&format!("; held fixed: {}", fixed.join(", ")));
    }
    text
}

/// The report folder of a fit: PNG + SVG plots (S against size, B curves, and per test
/// the first-order plot, measured against fitted cumulative passing and the residual
/// map), `residuals.csv`, `fit.json` and a `summary.md` linking them.
#[derive(Debug, Clone, Copy)]
pub struct FitReport<'a> {
    /// The fit.
    pub result: &'a FitResult,
    /// The data it was fitted to.
    pub data: &'a FitData,
}

/// Appends the markdown link of a plot to `md`.
fn link(md: &mut String, title: &str, paths: &[PathBuf; 2]) {
    let name = |p: &PathBuf| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let _ = writeln!(
        md,
        "### {title}\n\n![{title}]({}) ([SVG]({}))\n",
        name(&paths[0]),
        name(&paths[1])
    );
}

/// The header of `residuals.csv`.
const RESIDUALS_HEADER: &str =
    "test,time_min,size_mm,measured_passing_pct,predicted_passing_pct,residual_pct\n";

impl Report for FitReport<'_> {
    fn write_into(&self, out: &mut OutputFolder) -> Result<(), OutputError> {
        let mut md = String::new();
        self.overview(&mut md);
        self.flags_and_notes(&mut md);
        self.tests_table(&mut md);
        self.free_table(&mut md);
        let _ = writeln!(md, "\n## Plots\n");
        self.selection_plot(out, &mut md)?;
        self.breakage_plot(out, &mut md)?;
        let mut csv = String::from(RESIDUALS_HEADER);
        for k in 0..self.data.tests.len() {
            self.first_order_plot(out, &mut md, k)?;
            self.passing_and_residuals(out, &mut md, &mut csv, k)?;
        }
        out.write("residuals.csv", csv.as_bytes())?;
        let json =
            serde_json::to_string_pretty(&to_json(self.result, self.data)).unwrap_or_default();
        out.write("fit.json", json.as_bytes())?;
        let _ = writeln!(
            md,
            "Every residual is in [residuals.csv](residuals.csv); the full result in [fit.json](fit.json)."
        );
        out.write("summary.md", md.as_bytes())?;
        Ok(())
    }
}

impl FitReport<'_> {
    /// Title, method, the model as fitted, the objective and the parameter table.
    fn overview(&self, md: &mut String) {
        let (result, data) = (self.result, self.data);
        let _ = writeln!(md, "# Fit of `{}`\n", data.name);
        let _ = writeln!(
            md,
            "{}: {}. Model: {}.\n",
            match result.method {
                Method::OneSize => "One-size-fraction method (D4 first-order rates, D7 BII, D5/D6 regressions)",
                Method::BackCalc => "Back-calculation of D5 and D6 from every distribution (D1 solved exactly, BallParam_Batch style)",
            },
            result.status.describe(),
            fitted_model(result)
        );
        let _ = writeln!(
            md,
            "Objective `{}` = {:.5} ({}); RMSE of cumulative passing **{:.3} %** over {} residuals \
             ({} degrees of freedom). Standard errors: {:?} covariance.\n",
            result.objective.name(),
            result.objective.value(result.ssr),
            result.objective.describe(),
            result.rmse_pct,
            result.n_residuals,
            result.dof,
            result.covariance
        );
        let _ = writeln!(
            md,
            "| parameter | value | std. error | 95 % interval | unit | meaning |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|");
        for p in &result.parameters {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} |",
                p.name,
                num(p.value),
                p.stderr
                    .map_or_else(|| if p.fixed { "fixed".into() } else { "-".into() }, num),
                p.ci95.map_or_else(
                    || "-".into(),
                    |(lo, hi)| format!("{} - {}", num(lo), num(hi))
                ),
                p.unit,
                p.description
            );
        }
    }

    /// The identifiability and convergence flags and the notes, when there are any.
    fn flags_and_notes(&self, md: &mut String) {
        if !self.result.flags.is_empty() {
            let _ = writeln!(md, "\n## Flags\n");
            for f in &self.result.flags {
                let _ = writeln!(md, "- **{:?}**: {}", f.kind, f.message);
            }
        }
        if !self.result.notes.is_empty() {
            let _ = writeln!(md, "\n## Notes\n");
            for n in &self.result.notes {
                let _ = writeln!(md, "- {n}");
            }
        }
    }

    /// Per test: feed class, first-order and fitted S of the feed class, RMSE.
    fn tests_table(&self, md: &mut String) {
        let (result, data) = (self.result, self.data);
        let values = result.values();
        let _ = writeln!(md, "\n## Tests\n");
        let _ = writeln!(
            md,
            "| test | feed class | S first-order (1/min) | S fitted (1/min) | RMSE (%) |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|");
        for (k, t) in result.per_test.iter().enumerate() {
            let fitted = data.tests[k].feed_class.and_then(|j| {
                result
                    .model
                    .rates(&values, data.classes(k))
                    .ok()
                    .map(|r| r[j])
            });
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                t.id,
                t.feed_class.clone().unwrap_or_else(|| "-".into()),
                match (t.s_first_order, t.s_first_order_stderr) {
                    (Some(s), Some(e)) => format!("{s:.4} +- {e:.4}"),
                    (Some(s), None) => format!("{s:.4}"),
                    _ => "-".into(),
                },
                fitted.map_or("-".into(), |v| format!("{v:.4}")),
                t.rmse_pct.map_or("-".into(), |v| format!("{v:.3}"))
            );
        }
    }

    /// For the free-form selection function (D23): its rates per class with intervals
    /// beside D5's, and the roughness weights tried.
    fn free_table(&self, md: &mut String) {
        let (result, data) = (self.result, self.data);
        let Some(free) = &result.free else { return };
        let n = result.model.n_selection();
        let d5_rates = free
            .d5
            .model
            .rates(&free.d5.values(), &data.reference)
            .unwrap_or_default();
        let _ = writeln!(md, "\n## Free-form selection function (D23) beside D5\n");
        let _ = writeln!(
            md,
            "D5 ({}) fitted to the same data has RMSE {:.3} % passing; the free form {:.3} %.\n",
            crate::fit::model::ForwardModel::describe(&free.d5.model),
            free.d5.rmse_pct,
            result.rmse_pct
        );
        let _ = writeln!(
            md,
            "| class (mm) | S free (1/min) | 95 % interval | S of D5 (1/min) | free / D5 |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|");
        for (k, p) in result.parameters[..n].iter().enumerate() {
            let d5 = d5_rates.get(k).copied();
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                data.reference.label(k),
                num(p.value),
                p.ci95
                    .map_or("-".into(), |(lo, hi)| format!("{} - {}", num(lo), num(hi))),
                d5.map_or("-".into(), num),
                d5.filter(|d| *d > 0.0)
                    .map_or("-".into(), |d| format!("{:.2}", p.value / d))
            );
        }
        let _ = writeln!(
            md,
            "\nRoughness weights tried (leave-one-time-out cross-validation; chosen: {}):\n",
            num(free.chosen_weight)
        );
        let _ = writeln!(
            md,
            "| weight | objective, all data | held-out objective | held-out RMSE (%) |"
        );
        let _ = writeln!(md, "|---|---|---|---|");
        for t in &free.trials {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.3} |",
                num(t.weight),
                num(t.ssr),
                num(t.heldout_ssr),
                t.heldout_rmse_pct
            );
        }
    }

    /// S against size: the fitted D5 curve, its value per class and the first-order
    /// estimates (D4).
    fn selection_plot(&self, out: &mut OutputFolder, md: &mut String) -> Result<(), OutputError> {
        let (result, data) = (self.result, self.data);
        let values = result.values();
        let mut sel = LineChart {
            title: if result.free.is_some() {
                "Selection function S against size: free form (D23) beside D5".into()
            } else {
                "Selection function S against size (D5)".into()
            },
            x_label: format!("size [mm] ({})", result.model.convention.describe()),
            y_label: "S [1/min]".into(),
            x_log: true,
            y_log: true,
            ..Default::default()
        };
        let (x_lo, x_hi) = (
            data.reference.sieves_mm()[data.reference.n_sieves() - 1],
            data.reference.top_mm(),
        );
        let d5_fit = match &result.free {
            Some(free) => Some((&free.d5.model, free.d5.values(), "D5 fit, for comparison")),
            None => Some((&result.model, values.clone(), "fitted D5")),
        };
        if let Some((model, v, label)) = d5_fit {
            if let Some(d5) = model.selection_params(&v) {
                let curve: Vec<(f64, f64)> = (0..=80)
                    .map(|i| {
                        let x = (x_lo.ln() + (x_hi.ln() - x_lo.ln()) * i as f64 / 80.0).exp();
                        (x, d5.rate_at(x))
                    })
                    .collect();
                sel.series.push(Series::new(label, curve, Mark::Line, 0));
            }
        }
        let class_rates: Vec<(f64, f64)> = (0..data.reference.n_sieves())
            .filter_map(|k| {
                let x = result.model.class_size_mm(&data.reference, k);
                result
                    .model
                    .rates(&values, &data.reference)
                    .ok()
                    .map(|r| (x, r[k]))
            })
            .collect();
        let free = result.free.is_some();
        sel.series.push(Series::new(
            if free {
                "free-form rates (D23), 95 % intervals"
            } else {
                "fitted, per class"
            },
            class_rates,
            if free { Mark::LinePoints } else { Mark::Points },
            2,
        ));
        if free {
            for (k, p) in result.parameters[..result.model.n_selection()]
                .iter()
                .enumerate()
            {
                if let Some((lo, hi)) = p.ci95.filter(|(lo, hi)| *lo > 0.0 && hi.is_finite()) {
                    let x = result.model.class_size_mm(&data.reference, k);
                    sel.series
                        .push(Series::new("", vec![(x, lo), (x, hi)], Mark::Line, 2));
                }
            }
        }
        if let Some(a) = &result.one_size {
            sel.series.push(Series::new(
                "first-order estimates (D4)",
                a.first_order
                    .iter()
                    .map(|f| (f.size_mm, f.rate_per_min))
                    .collect(),
                Mark::Points,
                1,
            ));
        }
        link(md, "Selection function", &sel.save_into(out, "selection")?);
        Ok(())
    }

    /// The cumulative breakage function B (D6), per parent size when D6 is
    /// non-normalisable, with the BII estimates (D7).
    fn breakage_plot(&self, out: &mut OutputFolder, md: &mut String) -> Result<(), OutputError> {
        let (result, data) = (self.result, self.data);
        let mut brk = LineChart {
            title: "Cumulative breakage function B (D6)".into(),
            x_label: "size ratio s(i-1) / s(j)".into(),
            y_label: "B".into(),
            x_log: true,
            y_log: true,
            ..Default::default()
        };
        let b = result.model.breakage_params(&result.values());
        let s_ref = data.reference.sieves_mm()[0];
        let ratios: Vec<f64> = (0..=60)
            .map(|i| 10f64.powf(-2.5 * i as f64 / 60.0))
            .collect();
        let parents: Vec<f64> = if b.delta == 0.0 {
            vec![s_ref]
        } else {
            data.tests
                .iter()
                .enumerate()
                .filter_map(|(k, t)| t.feed_class.map(|j| data.classes(k).lower_size_mm(j)))
                .collect()
        };
        for (c, parent) in parents.iter().enumerate() {
            let phi_j = b.phi_for(*parent, s_ref);
            brk.series.push(Series::new(
                if b.delta == 0.0 {
                    "fitted D6".to_string()
                } else {
                    format!("fitted D6, parent on {} mm", fmt_size(*parent))
                },
                ratios
                    .iter()
                    .map(|&r| (r, b.cumulative_at(r, phi_j)))
                    .collect(),
                Mark::Line,
                c,
            ));
        }
        if let Some(a) = &result.one_size {
            for (c, e) in a.bii.iter().enumerate() {
                brk.series.push(Series::new(
                    format!("BII (D7) {}", e.test),
                    e.points
                        .iter()
                        .filter(|p| p.b > 0.0)
                        .map(|p| (p.size_ratio, p.b))
                        .collect(),
                    Mark::Points,
                    c + 1,
                ));
            }
        }
        link(md, "Breakage function", &brk.save_into(out, "breakage")?);
        Ok(())
    }

    /// The first-order plot of test `k`'s feed class (D4): the measured points used and
    /// not used, the D4 line and the fitted model. Nothing for a test without a
    /// mono-sized feed.
    fn first_order_plot(
        &self,
        out: &mut OutputFolder,
        md: &mut String,
        k: usize,
    ) -> Result<(), OutputError> {
        let (result, t) = (self.result, &self.data.tests[k]);
        let Some(j) = t.feed_class else {
            return Ok(());
        };
        let mut fo = LineChart {
            title: format!(
                "First-order plot, test {} (class {} mm)",
                t.id,
                self.data.classes(k).label(j)
            ),
            x_label: "grinding time [min]".into(),
            y_label: "ln(w(t) / w(0)) of the feed class".into(),
            ..Default::default()
        };
        if let Some(f) = result
            .one_size
            .as_ref()
            .and_then(|a| a.first_order.iter().find(|f| f.test == t.id))
        {
            let (used, unused): (Vec<_>, Vec<_>) =
                f.points.iter().zip(&f.used).partition(|(_, &u)| u);
            fo.series.push(Series::new(
                "measured (used)",
                used.iter().map(|(p, _)| **p).collect(),
                Mark::Points,
                0,
            ));
            if !unused.is_empty() {
                fo.series.push(Series::new(
                    "measured (below the floor, not used)",
                    unused.iter().map(|(p, _)| **p).collect(),
                    Mark::Points,
                    7,
                ));
            }
            let t_max = used.iter().map(|(p, _)| p.0).fold(0.0, f64::max);
            let shift = f.intercept - t.feed[j].ln();
            fo.series.push(Series::new(
                format!("D4 line, S = {:.4} 1/min", f.rate_per_min),
                vec![(0.0, shift), (t_max, shift - f.rate_per_min * t_max)],
                Mark::Line,
                0,
            ));
        }
        let mut model_pts = vec![(0.0, 0.0)];
        for l in 0..t.n_times() {
            let w = result.predictions.fractions(k, l)[j];
            if w > 0.0 && t.feed[j] > 0.0 && (w / t.feed[j]).ln() > -12.0 {
                model_pts.push((t.times_min[l], (w / t.feed[j]).ln()));
            }
        }
        fo.series
            .push(Series::new("fitted model", model_pts, Mark::Dashed, 1));
        let stem = format!("first_order_{}", file_stem(&t.id));
        link(
            md,
            &format!("First-order plot, test {}", t.id),
            &fo.save_into(out, &stem)?,
        );
        Ok(())
    }

    /// Measured against fitted cumulative passing of test `k` at every time, its
    /// residual map (size x time, screens of weight 0 blank), and its rows of
    /// `residuals.csv`.
    fn passing_and_residuals(
        &self,
        out: &mut OutputFolder,
        md: &mut String,
        csv: &mut String,
        k: usize,
    ) -> Result<(), OutputError> {
        let (result, t) = (self.result, &self.data.tests[k]);
        let classes = self.data.classes(k);
        let stem = file_stem(&t.id);
        let mut pass = LineChart::cumulative_passing(
            format!(
                "Cumulative passing, test {}: measured (points) and fitted (lines)",
                t.id
            ),
            Vec::new(),
        );
        let sieves = classes.sieves_mm();
        let mut heat = vec![vec![f64::NAN; t.n_times()]; classes.n_sieves()];
        // The time index addresses observations, predictions and the map's columns at once.
        #[allow(clippy::needless_range_loop)]
        for l in 0..t.n_times() {
            let pm = classes.cumulative_passing(&t.observed[l]);
            let pp = classes.cumulative_passing(result.predictions.fractions(k, l));
            let pct = |p: &[f64]| -> Vec<(f64, f64)> {
                sieves
                    .iter()
                    .zip(p)
                    .map(|(&x, &p)| (x, 100.0 * p))
                    .collect()
            };
            pass.series.push(Series::new(
                format!("{} min", t.times_min[l]),
                pct(&pm),
                Mark::Points,
                l,
            ));
            pass.series.push(Series::new("", pct(&pp), Mark::Line, l));
            for s in 0..classes.n_sieves() {
                let r = 100.0 * (pm[s] - pp[s]);
                if s >= t.first_class && t.weights[s] > 0.0 {
                    heat[s][l] = r;
                }
                let _ = writeln!(
                    csv,
                    "{},{},{},{:.6},{:.6},{:.6}",
                    t.id,
                    t.times_min[l],
                    sieves[s],
                    100.0 * pm[s],
                    100.0 * pp[s],
                    r
                );
            }
        }
        link(
            md,
            &format!("Cumulative passing, test {}", t.id),
            &pass.save_into(out, &format!("passing_{stem}"))?,
        );
        let map = HeatMap {
            title: format!(
                "Residuals, test {}: measured - fitted cumulative passing",
                t.id
            ),
            x_label: "grinding time [min]".into(),
            y_label: "sieve [mm]".into(),
            columns: t.times_min.iter().map(|x| format!("{x}")).collect(),
            rows: sieves.iter().map(|&x| fmt_size(x)).collect(),
            values: heat,
            scale: None,
            unit: "% passing".into(),
        };
        link(
            md,
            &format!("Residual map, test {}", t.id),
            &map.save_into(out, &format!("residuals_{stem}"))?,
        );
        Ok(())
    }
}
