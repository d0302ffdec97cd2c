//! # Cross-validation along grinding time
//!
//! The analyses of each grinding time are held out in turn (of every test at once), the
//! model is refitted on the other times and predicts the held-out ones. Used by the
//! diagnosis to judge an effect out of sample and by the free-form selection function
//! (D23) to choose its roughness weight.

use crate::fit::data::FitData;
use crate::fit::lsq::{evaluate, Fitter, LeastSquares, LmSettings};
use crate::fit::model::ForwardModel;
use crate::fit::objective::{passing_rmse_pct, BatchProblem, Objective};
use crate::fit::params::ParameterLayout;
use serde::Serialize;

/// Leave-one-time-out prediction errors of a model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Heldout {
    /// Sum of squared residuals (objective units) of every analysis predicted by the
    /// model fitted without the analyses of its grinding time.
    pub ssr: f64,
    /// RMSE of cumulative % passing of those predictions [%].
    pub rmse_pct: f64,
    /// Folds (grinding times held out).
    pub folds: usize,
}

/// Number of cumulative-passing sites of test `k` (sieves of nonzero weight below the
/// feed, at every time), as in [`passing_rmse_pct`].
fn passing_sites(data: &FitData, k: usize) -> usize {
    let t = &data.tests[k];
    let n_sieves = data.classes(k).n_sieves();
    t.n_times()
        * (t.first_class..n_sieves)
            .filter(|&s| t.weights[s] > 0.0)
            .count()
}

/// `data` split at grinding time `time`: the training data without the analyses at that
/// time (a test with no other time keeps it), and the held-out data with only them (a
/// test without that time keeps its first analysis at weight 0). Every test stays, so
/// models that pair tests with their own structure (blend targets) apply unchanged.
pub fn split_at_time(data: &FitData, time: f64) -> (FitData, FitData) {
    let mut train = data.clone();
    let mut held = data.clone();
    for (tr, he) in train.tests.iter_mut().zip(held.tests.iter_mut()) {
        let at = tr.times_min.iter().position(|&t| t == time);
        let held_out = match at {
            Some(l) if tr.n_times() > 1 => {
                tr.times_min.remove(l);
                tr.observed.remove(l);
                tr.closure.remove(l);
                true
            }
            _ => false,
        };
        let keep = at.unwrap_or(0);
        he.times_min = vec![he.times_min[keep]];
        he.observed = vec![he.observed[keep].clone()];
        he.closure = vec![he.closure[keep]];
        if !held_out {
            he.weights.iter_mut().for_each(|w| *w = 0.0);
        }
    }
    (train, held)
}

/// Leave-one-time-out errors of `model` on `data`: the analyses of each grinding time
/// are held out in turn (of every test at once), the model is refitted on the other
/// times from `values`, and the held-out analyses' residuals are summed. Holding out
/// times keeps every feed size in the training data, so an effect of the D5 or D6 form
/// is judged on interpolation in time rather than on extrapolation to a feed size its
/// bend was never fitted to (with three or four feed sizes, leaving out the coarsest
/// makes the coarse-size maximum unidentified and any prediction of that feed wild).
pub fn leave_one_time_out<M: ForwardModel>(
    model: &M,
    data: &FitData,
    layout: &ParameterLayout,
    values: &[f64],
    objective: Objective,
    lm: LmSettings,
) -> Result<Heldout, String> {
    let fitter = Fitter {
        lm,
        spread_starts: 0,
        parallel: false,
    };
    let mut ssr = 0.0;
    let mut squares = 0.0;
    let mut count = 0usize;
    let mut folds = 0;
    for time in data.distinct_times_min() {
        let (train, held) = split_at_time(data, time);
        let Ok(problem) = BatchProblem::new(model, &train, objective) else {
            continue;
        };
        let Ok(held_problem) = BatchProblem::new(model, &held, objective) else {
            continue;
        };
        let fold = fitter.fit(&problem, layout, &[values.to_vec()], None);
        let best = fold.best();
        let fold_values = if best.ssr.is_finite() {
            best.values.clone()
        } else {
            values.to_vec()
        };
        let mut ws = held_problem.workspace();
        let mut r = vec![0.0; held_problem.n_residuals()];
        evaluate(&held_problem, &fold_values, &mut ws, &mut r)?;
        // The data's residuals only: a model's penalty terms are no prediction error.
        ssr += r[..held_problem.layout.sites.len()]
            .iter()
            .map(|x| x * x)
            .sum::<f64>();
        let predictions = held_problem.predict(&fold_values)?;
        let (_, per_test) = passing_rmse_pct(&held, &predictions);
        for (k, e) in per_test.iter().enumerate() {
            if let Some(e) = e {
                let n = passing_sites(&held, k);
                squares += e * e * n as f64;
                count += n;
            }
        }
        folds += 1;
    }
    Ok(Heldout {
        ssr,
        rmse_pct: if count > 0 {
            (squares / count as f64).sqrt()
        } else {
            f64::NAN
        },
        folds,
    })
}
