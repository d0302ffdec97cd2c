//! `grindkin predict`: the product size distribution of a batch grind (D1) for a feed and
//! a list of grinding times.

use crate::common::{overwrite, parse_times, print_warnings, AcceptArgs};
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use grindkin::io::output::ensure_not_an_input;
use grindkin::io::params::read_params;
use grindkin::io::sieves::read_sieves_with;
use grindkin::io::Acceptance;
use grindkin::pbm::{OreModel, Prediction};
use grindkin::plot::{LineChart, Mark, Series};
use grindkin::sizes::{fmt_size, SizeClasses};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Arguments of `grindkin predict`.
#[derive(Args, Debug)]
pub struct PredictArgs {
    /// The ore model (params.toml, as written by `grindkin fit`).
    params: PathBuf,
    /// The feed: a size class of the model such as -2.36+1.70 (all feed in that class), or
    /// a test id whose time-0 analysis in --data is the feed.
    #[arg(long, allow_hyphen_values = true)]
    feed: String,
    /// Dataset folder or sieves.csv holding the test named by --feed.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Grinding times in minutes, comma-separated and increasing, e.g. 0.5,1,2,5.
    #[arg(long, allow_hyphen_values = true)]
    times: String,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Plot cumulative passing against size: writes <stem>.png and <stem>.svg.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Replace existing plot files (never an input).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    accept: AcceptArgs,
}

/// The JSON output of `grindkin predict`.
#[derive(Serialize)]
struct PredictJson<'a> {
    sieves_mm: &'a [f64],
    times_min: &'a [f64],
    /// Class mass fractions per time, pan last.
    fractions: &'a [Vec<f64>],
    /// Cumulative fraction passing each sieve per time.
    cumulative_passing: Vec<Vec<f64>>,
    /// P80 per time [mm]; null where 80 % passing lies inside the pan.
    p80_mm: Vec<Option<f64>>,
    /// P50 per time [mm].
    p50_mm: Vec<Option<f64>>,
    feed: &'a str,
}

/// The class of `classes` named by a feed spec like `-2.36+1.70`; `None` if `spec` is not
/// written as a class (it may then name a test).
pub(crate) fn feed_class(classes: &SizeClasses, spec: &str) -> Option<Result<usize>> {
    let rest = spec.strip_prefix('-')?;
    let (top, bottom) = rest.split_once('+')?;
    let parse = |s: &str| {
        s.parse::<f64>()
            .map_err(|_| anyhow!("--feed {spec}: '{s}' is not a size in mm"))
    };
    Some((|| {
        let (top, bottom) = (parse(top)?, parse(bottom)?);
        classes.class_between(top, bottom).ok_or_else(|| {
            let labels: Vec<String> = (0..classes.n_sieves()).map(|k| classes.label(k)).collect();
            anyhow!(
                "--feed {spec}: the model has no such class; its classes are {}",
                labels.join(", ")
            )
        })
    })())
}

/// The time-0 analysis of test `id` in `data` as class fractions on `classes`.
pub(crate) fn feed_from_test(
    classes: &SizeClasses,
    id: &str,
    data: Option<&Path>,
    accept: Acceptance,
) -> Result<Vec<f64>> {
    let data = data.ok_or_else(|| {
        anyhow!("--feed {id} is not a size class like -2.36+1.70, so it names a test: give --data <dataset folder or sieves.csv>")
    })?;
    let path = if data.is_dir() {
        data.join("sieves.csv")
    } else {
        data.to_path_buf()
    };
    let sieves = read_sieves_with(&path, accept)?;
    let own: Vec<_> = sieves
        .warnings
        .iter()
        .filter(|w| w.test.as_deref() == Some(id))
        .collect();
    print_warnings(&own);
    let test = sieves.test(id).ok_or_else(|| {
        let ids: Vec<&str> = sieves.tests.iter().map(|t| t.id.as_str()).collect();
        anyhow!(
            "{}: no test '{id}' (tests: {})",
            path.display(),
            ids.join(", ")
        )
    })?;
    let feed = test.feed();
    let model_sieves = classes.sieves_mm();
    let same = feed.sieves_mm.len() == model_sieves.len()
        && feed
            .sieves_mm
            .iter()
            .zip(model_sieves)
            .all(|(a, b)| (a - b).abs() <= 1e-9 * a.max(*b));
    if !same {
        bail!(
            "{}: test '{id}' was sieved on {:?} mm but the model uses {:?} mm; predict on the model's sieves",
            path.display(),
            feed.sieves_mm,
            model_sieves
        );
    }
    Ok(feed.fractions())
}

pub fn run(args: PredictArgs) -> Result<()> {
    let params = read_params(&args.params)?;
    let model = params.model;
    let times = parse_times(&args.times)?;
    let feed = match feed_class(&model.classes, &args.feed) {
        Some(class) => {
            let mut f = vec![0.0; model.classes.n_classes()];
            f[class?] = 1.0;
            f
        }
        None => feed_from_test(
            &model.classes,
            &args.feed,
            args.data.as_deref(),
            args.accept.acceptance(),
        )?,
    };
    let prediction = model
        .predict(&feed, &times)
        .with_context(|| format!("predicting with {}", args.params.display()))?;
    let classes = &model.classes;
    let passing: Vec<Vec<f64>> = prediction
        .fractions
        .iter()
        .map(|w| classes.cumulative_passing(w))
        .collect();
    let p80: Vec<Option<f64>> = prediction
        .fractions
        .iter()
        .map(|w| classes.passing_size_mm(w, 0.8))
        .collect();
    let p50: Vec<Option<f64>> = prediction
        .fractions
        .iter()
        .map(|w| classes.passing_size_mm(w, 0.5))
        .collect();
    if args.json {
        let json = PredictJson {
            sieves_mm: classes.sieves_mm(),
            times_min: &prediction.times_min,
            fractions: &prediction.fractions,
            cumulative_passing: passing.clone(),
            p80_mm: p80,
            p50_mm: p50,
            feed: &args.feed,
        };
        println!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        print!("{}", table(&model, &prediction, &passing, &p80, &args.feed));
    }
    if let Some(stem) = &args.plot {
        let stem = stem.with_extension("");
        let mut inputs = vec![args.params.clone()];
        inputs.extend(
            args.data
                .iter()
                .flat_map(|d| [d.clone(), d.join("sieves.csv")]),
        );
        for ext in ["png", "svg"] {
            ensure_not_an_input(&stem.with_extension(ext), &inputs)?;
        }
        let series = prediction
            .times_min
            .iter()
            .zip(&prediction.fractions)
            .enumerate()
            .map(|(k, (t, w))| {
                Series::new(
                    format!("{t} min"),
                    classes.passing_curve_pct(w),
                    Mark::LinePoints,
                    k,
                )
            })
            .collect();
        let chart = LineChart::cumulative_passing(
            format!("Predicted batch grind, feed {}", args.feed),
            series,
        );
        let [png, svg] = chart.save(&stem, overwrite(args.force))?;
        eprintln!("wrote {} and {}", png.display(), svg.display());
    }
    Ok(())
}

fn table(
    model: &OreModel,
    p: &Prediction,
    passing: &[Vec<f64>],
    p80: &[Option<f64>],
    feed: &str,
) -> String {
    let classes = &model.classes;
    let mut out = format!("Predicted batch grind, feed {feed} ({classes})\n\n");
    let header: String = p
        .times_min
        .iter()
        .map(|t| format!("{:>10}", format!("{t} min")))
        .collect();
    out.push_str(&format!("{:<16}{header}\n", "class [mm]   %"));
    for k in 0..classes.n_classes() {
        let row: String = p
            .fractions
            .iter()
            .map(|w| format!("{:>10.3}", 100.0 * w[k]))
            .collect();
        out.push_str(&format!("{:<16}{row}\n", classes.label(k)));
    }
    out.push_str(&format!("\n{:<16}{header}\n", "passing [%]"));
    for (k, s) in classes.sieves_mm().iter().enumerate() {
        let row: String = passing
            .iter()
            .map(|c| format!("{:>10.3}", 100.0 * c[k]))
            .collect();
        out.push_str(&format!("{:<16}{row}\n", fmt_size(*s)));
    }
    let row: String = p80
        .iter()
        .map(|v| v.map_or(format!("{:>10}", "< pan"), |x| format!("{x:>10.4}")))
        .collect();
    out.push_str(&format!("\n{:<16}{row}\n", "P80 [mm]"));
    out
}
