//! # Diagnosis: where model and measurement disagree, and which missing effect explains it
//!
//! The workflow behind `grindkin diagnose` (issue 6):
//!
//! 1. **Baseline.** The simplest model of the family: first-order kinetics (D1), power-law
//!    selection (D5 without its coarse-size factor), normalisable breakage (D6, `delta =
//!    0`), no surface breakage; for blends, additivity (every ore grinds as it does
//!    alone). Each ore's pure tests are fitted by the back-calculation of `grindkin fit`
//!    ([`crate::fit::fit_dataset`]).
//! 2. **Disagreement** ([`disagreement`]): the residual map (test x time x sieve, on
//!    cumulative % passing), the noise (from the user, or estimated from the data by
//!    pseudo-residuals along time), a test of the residuals against it, and the worst
//!    regions in words.
//! 3. **Candidates** ([`effect`]): every effect of docs/theory.md §6 as a model extension
//!    ([`model::EffectModel`]), with its diagnostic [`signature`] and a refit.
//! 4. **Choice** ([`select`]): an effect is accepted if its F test against the current
//!    model is significant at 0.1 %, it removes at least 10 % of the sum of squares and
//!    changes some predicted cumulative passing by at least 1 % passing, and its
//!    leave-one-time-out error, penalised by AICc, beats the current model's; the best
//!    accepted one is added and the others are tried on top of it. If nothing passes,
//!    the answer is `none`: the simple model is adequate at this noise.
//! 5. **Report** ([`report`]): the named effects with their explanation and fitted
//!    parameters with uncertainty, the gap before and after (RMSE per test and overall),
//!    residual maps before and after as PNG/SVG, and JSON.
//!
//! Effects are tested per ore on its pure tests; `blend_interaction` on the blend tests,
//! with every ore's own model held fixed.

pub mod disagreement;
pub mod effect;
pub mod error;
pub mod model;
pub mod report;
pub mod select;
pub mod signature;

pub use crate::pbm::false_time::Population;
pub use disagreement::{Disagreement, NoiseEstimate, NoiseSource, Region, TestMap};
pub use effect::{all_effects, effect_by_identifier, family_of, Effect, Kinetics, Scope};
pub use error::DiagnoseError;
pub use model::EffectModel;
pub use select::{Candidate, Comparison, Heldout, ModelFit, Settings, Stage};
pub use signature::{Evidence, Signature};

use crate::blend::fit::blend_data;
use crate::diagnose::disagreement::Panel;
use crate::fit::data::{FitData, FitError, ScreenWeights};
use crate::fit::lsq::Fitter;
use crate::fit::model::{AustinModel, ForwardModel, SelectionForm};
use crate::fit::params::Parameter;
use crate::fit::uncertainty::Flag;
use crate::fit::workflow::{
    fit_dataset, FitOptions, FitResult, ParameterEstimate, SelectionChoice,
};
use crate::io::dataset::Dataset;
use rayon::prelude::*;
use serde::Serialize;

/// Options of a diagnosis.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnoseOptions {
    /// Screen weights (as for `grindkin fit`).
    pub weights: ScreenWeights,
    /// How candidates are fitted and judged.
    pub settings: Settings,
    /// The sieving noise as the relative standard deviation of a screen's mass [%]
    /// (e.g. 2.5); `None` estimates it from the data.
    pub noise_pct: Option<f64>,
    /// Spread starts of the baseline fits (as `grindkin fit --starts`).
    pub baseline_starts: usize,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        Self {
            weights: ScreenWeights::default(),
            settings: Settings::default(),
            noise_pct: None,
            baseline_starts: 4,
        }
    }
}

/// Progress of a diagnosis, for an observer (a progress bar in the binary).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Candidate refits finished so far.
    pub finished: usize,
    /// Candidate refits known so far.
    pub total: usize,
}

/// One candidate effect as judged at one stage.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateRecord {
    /// The effect's identifier.
    pub effect: &'static str,
    /// Where it was tested: the ore's name, or `blends`.
    pub group: String,
    /// Stage: 1 for the first effect, 2 for one on top of it.
    pub stage: usize,
    /// The effects already in the model it extends.
    pub on_top_of: Vec<&'static str>,
    /// RMSE of cumulative % passing of the refit on all the group's tests [%].
    pub rmse_pct: f64,
    /// RMSE of the leave-one-time-out predictions [%] (only for candidates passing the
    /// significance screen).
    pub heldout_rmse_pct: Option<f64>,
    /// AICc of the leave-one-time-out sum of squares (lower is better).
    pub score: Option<f64>,
    /// The same for the model it extends.
    pub current_score: Option<f64>,
    /// The F test and gain against the model it extends.
    pub comparison: Comparison,
    /// Whether it was accepted (significant, out-of-sample better, best of its stage).
    pub accepted: bool,
    /// Its signature in the data.
    pub signature: Signature,
    /// Why it was or was not accepted.
    pub verdict: String,
    /// Convergence of its refit.
    pub status: String,
}

/// An accepted effect.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FoundEffect {
    /// Identifier of the candidate (docs/theory.md §6): the form of the effect
    /// [`FoundEffect::family`] names.
    pub effect: &'static str,
    /// Where it was found: the ore's name, or `blends`.
    pub group: String,
    /// What it is, in plain language.
    pub explanation: &'static str,
    /// The model extension.
    pub extension: &'static str,
    /// The extension's fitted parameters with standard errors and 95 % intervals
    /// (cluster-robust).
    pub parameters: Vec<ParameterEstimate>,
    /// Every parameter of the final model of the group.
    pub model_parameters: Vec<ParameterEstimate>,
    /// Names of the final model's free parameters, the rows and columns of
    /// `model_correlation`.
    #[serde(skip)]
    pub model_correlation_names: Vec<String>,
    /// Correlation matrix of the final model's free parameters.
    #[serde(skip)]
    pub model_correlation: Vec<Vec<f64>>,
    /// Identifiability flags of the final model.
    pub flags: Vec<Flag>,
    /// RMSE of the group before and after adding it [%].
    pub rmse_before_pct: f64,
    /// After [%].
    pub rmse_after_pct: f64,
    /// Its F test.
    pub comparison: Comparison,
    /// The stage it was accepted at (1: first effect).
    pub stage: usize,
    /// Its signature.
    pub signature: Signature,
}

/// The result of a diagnosis.
#[derive(Debug, Clone)]
pub struct Diagnosis {
    /// Dataset name.
    pub dataset: String,
    /// Accepted effects, in the order found.
    pub effects: Vec<FoundEffect>,
    /// Every candidate at every stage.
    pub candidates: Vec<CandidateRecord>,
    /// The noise the residuals are judged against.
    pub noise: NoiseEstimate,
    /// The baseline's disagreement with the data.
    pub before: Disagreement,
    /// The final model's.
    pub after: Disagreement,
    /// RMSE of cumulative % passing of the baseline over all tests [%].
    pub baseline_rmse_pct: f64,
    /// The same of the final model [%].
    pub final_rmse_pct: f64,
    /// Per test: `(group, test, baseline RMSE, final RMSE)` [%].
    pub per_test: Vec<(String, String, Option<f64>, Option<f64>)>,
    /// Description of the baseline and final model of each group.
    pub models: Vec<(String, String, String)>,
    /// Notes about choices made.
    pub notes: Vec<String>,
    /// Whether the final model still fails the noise test with a residual variance above
    /// [`UNEXPLAINED_VARIANCE_RATIO`] x the noise, or an RMSE of cumulative passing above
    /// [`UNEXPLAINED_RMSE_RATIO`] x the noise's: a misfit the effects found (or none) do
    /// not explain, so the named effects may be stand-ins for something outside the
    /// effects of docs/theory.md §6. The notes then say "unexplained" and where the
    /// largest disagreements sit.
    pub misfit_left: bool,
}

/// Residual variance of the final model over the noise variance above which (with a
/// failed noise test) a misfit is reported as left unexplained: 1.5. The noise is
/// estimated from the data and a misfit inflates the estimate, so the ratio to it is
/// kind: two log-normal strength cases fitted by a gamma distribution and a time factor
/// left 1.78 and 1.68 x the noise made in passing RMSE at variance ratios of 2.24 and
/// 1.71 to their estimates (3.78 % and 2.92 % against 2.5 % made). A right model leaves
/// at most 1.27 over the calibration runs.
pub const UNEXPLAINED_VARIANCE_RATIO: f64 = 1.5;

/// RMSE of cumulative % passing of the final model over the RMSE the noise alone would
/// leave ([`Disagreement::passing_rmse_ratio`]) above which (with a failed noise test) a
/// misfit is reported as left unexplained: the 1.5. The D8 variance ratio alone
/// can stay below 2.25 while the passing RMSE is twice the noise's (a time-factor slowdown
/// fitted by fines cushioning: 2.18 and 2.13), because D8 weighs the fine screens where the
/// passing misfit is small.
pub const UNEXPLAINED_RMSE_RATIO: f64 = 1.5;

/// A noise estimated from the data above this relative standard deviation of a screen's
/// mass [-] is suspect: routine sieving repeats to 2-3 %, so 3 % is the top of what
/// sieving alone makes, and a misfit that curves along time inflates the pseudo-residuals
/// (a log-normal strength distribution fitted by cushioning and two strengths: 5.0 %
/// estimated against 2.5 % made; fitted by a gamma distribution and a time factor: 3.78 %,
/// with a D8 variance ratio of 2.24 to that inflated noise). With a failed noise test the
/// misfit is then reported as left, whatever the ratios to that noise say.
pub const SUSPECT_NOISE: f64 = 0.03;

impl Diagnosis {
    /// The first effect found, named as the effect it is a form of
    /// ([`effect::Effect::family`]), or `none`.
    pub fn effect(&self) -> &'static str {
        self.effects.first().map_or("none", |e| e.family())
    }

    /// The effects found, in order, each named as the effect it is a form of.
    pub fn named(&self) -> Vec<&'static str> {
        self.effects.iter().map(|e| e.family()).collect()
    }

    /// Identifiers of the candidates found (the forms), in order.
    pub fn identifiers(&self) -> Vec<&'static str> {
        self.effects.iter().map(|e| e.effect).collect()
    }
}

impl FoundEffect {
    /// The effect this one is a form of ([`effect::Effect::family`]).
    pub fn family(&self) -> &'static str {
        effect::family_of(self.effect)
    }
}

impl CandidateRecord {
    /// The effect this candidate is a form of ([`effect::Effect::family`]).
    pub fn family(&self) -> &'static str {
        effect::family_of(self.effect)
    }
}

/// An observer of progress.
pub type Observer<'a> = &'a (dyn Fn(Progress) + Sync);

struct Counter<'a> {
    observer: Option<Observer<'a>>,
    finished: std::sync::atomic::AtomicUsize,
    total: std::sync::atomic::AtomicUsize,
}

impl Counter<'_> {
    fn add(&self, n: usize) {
        self.total
            .fetch_add(n, std::sync::atomic::Ordering::Relaxed);
        self.report();
    }
    fn done(&self) {
        self.finished
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.report();
    }
    fn report(&self) {
        if let Some(o) = self.observer {
            o(Progress {
                finished: self.finished.load(std::sync::atomic::Ordering::Relaxed),
                total: self.total.load(std::sync::atomic::Ordering::Relaxed),
            });
        }
    }
}

/// The outcome of the stages of one group.
struct GroupOutcome {
    /// The current model's predictions at each stage (the evidence of its signatures).
    stage_predictions: Vec<crate::fit::model::Predictions>,
    /// First-order plots and BII of the group's mono-sized feeds.
    one_size: Option<crate::fit::one_size::OneSizeAnalysis>,
    baseline: Panel,
    last: Panel,
    found: Vec<FoundEffect>,
    records: Vec<CandidateRecord>,
    baseline_description: String,
    final_description: String,
}

/// The baseline fit of one ore: `grindkin fit`'s back-calculation with the power law and
/// `delta = 0`.
fn baseline_fit(data: &FitData, options: &DiagnoseOptions) -> Result<FitResult, DiagnoseError> {
    let fit_options = FitOptions {
        selection: SelectionChoice::PowerLaw,
        fit_delta: false,
        objective: options.settings.objective,
        fitter: Fitter {
            spread_starts: options.baseline_starts,
            lm: options.settings.lm,
            parallel: options.settings.parallel,
        },
        ..FitOptions::default()
    };
    Ok(fit_dataset(data, &fit_options, None)?)
}

/// The baseline Austin model.
pub fn baseline_model() -> AustinModel {
    AustinModel {
        selection: SelectionForm::PowerLaw,
        ..AustinModel::default()
    }
}

/// Parameters of `after` that are new or newly free relative to `before`.
fn new_parameters(before: &[Parameter], after: &[Parameter]) -> Vec<String> {
    after
        .iter()
        .filter(|p| !p.fixed && !before.iter().any(|q| q.name == p.name && !q.fixed))
        .map(|p| p.name.clone())
        .collect()
}

/// A candidate fitted at one stage: the effect and its refit (or why it failed).
type Fitted<'a> = (
    &'a dyn Effect,
    Result<Box<dyn Candidate<'a> + 'a>, DiagnoseError>,
);

/// Refits every candidate of `effects` that applies at `stage` (whose current fit is
/// `current`): the plain ones (in parallel if the settings say so), then each refinement
/// ([`Effect::refines`]) only where the candidate it refines passes the screen and is
/// not refused.
fn fit_candidates<'a>(
    stage: &Stage<'a>,
    effects: &[&'a dyn Effect],
    current: &ModelFit,
    data: &FitData,
    settings: &Settings,
    counter: &Counter<'_>,
) -> Vec<Fitted<'a>> {
    let refit = |e: &&'a dyn Effect| {
        let r = select::refit(*e, stage, settings);
        counter.done();
        r.transpose().map(|fitted| (*e, fitted))
    };
    let (plain, refinements): (Vec<&'a dyn Effect>, Vec<&'a dyn Effect>) =
        effects.iter().partition(|e| e.refines().is_none());
    let mut fitted: Vec<Fitted<'a>> = if settings.parallel {
        plain.par_iter().filter_map(refit).collect()
    } else {
        plain.iter().filter_map(refit).collect()
    };
    for e in refinements {
        let shows = fitted.iter().any(|(simpler, f)| {
            Some(simpler.identifier()) == e.refines()
                && refusal(*simpler, f, current, data).is_none()
                && f.as_ref()
                    .is_ok_and(|c| select::judge(data, current, c.fit(), settings).significant)
        });
        if shows {
            fitted.extend(refit(&e));
        } else {
            counter.done();
        }
    }
    fitted
}

/// A candidate of one stage with its judgement.
struct Judged<'a> {
    effect: &'a dyn Effect,
    fitted: Result<Box<dyn Candidate<'a> + 'a>, DiagnoseError>,
    comparison: Option<Comparison>,
    heldout: Option<Heldout>,
    score: Option<f64>,
}

/// Runs the stages of one group (an ore or the blends) from its baseline `current`.
#[allow(clippy::too_many_arguments)]
fn run_stages<'a>(
    group: &str,
    mut stage: Stage<'a>,
    mut current: Box<dyn Candidate<'a> + 'a>,
    one_size: Option<&crate::fit::one_size::OneSizeAnalysis>,
    effects: &[&'a dyn Effect],
    options: &DiagnoseOptions,
    counter: &Counter<'_>,
) -> Result<GroupOutcome, DiagnoseError> {
    let settings = &options.settings;
    let data = stage.data().clone();
    let mut baseline = current.fit().clone();
    let mut current_heldout: Option<Heldout> = None;
    let mut records = Vec::new();
    let mut found = Vec::new();
    let mut on_top: Vec<&'static str> = Vec::new();
    let mut stage_predictions = Vec::new();
    for level in 1..=settings.max_effects {
        counter.add(effects.len());
        let fitted = fit_candidates(&stage, effects, current.fit(), &data, settings, counter);
        if fitted.is_empty() {
            break;
        }
        // The current model refitted from every candidate's optimum (its own parameters
        // taken from there): a candidate must not win by having found a better optimum
        // of the model it extends.
        let projected: Vec<Vec<(String, f64)>> = fitted
            .iter()
            .filter_map(|(_, f)| f.as_ref().ok())
            .map(|c| {
                c.fit()
                    .parameters
                    .iter()
                    .zip(&c.fit().values)
                    .map(|(p, &v)| (p.name.clone(), v))
                    .collect()
            })
            .collect();
        if let Some(better) = current.improved_from(&projected, settings)? {
            current = better;
            current_heldout = None;
            if level == 1 {
                baseline = current.fit().clone();
            }
            if let Stage::Ore { values, .. } = &mut stage {
                *values = current.fit().values.clone();
            }
        }
        let mut judged: Vec<Judged<'a>> = fitted
            .into_iter()
            .map(|(effect, fitted)| {
                let comparison = fitted
                    .as_ref()
                    .ok()
                    .map(|c| select::judge(&data, current.fit(), c.fit(), settings));
                Judged {
                    effect,
                    fitted,
                    comparison,
                    heldout: None,
                    score: None,
                }
            })
            .collect();
        // Cross-validate the candidates that pass the screen and are not refused (only
        // those can be chosen), and the current model.
        let refusals: Vec<Option<String>> = judged
            .iter()
            .map(|j| refusal(j.effect, &j.fitted, current.fit(), &data))
            .collect();
        for (j, refused) in judged.iter_mut().zip(&refusals) {
            let (Ok(c), Some(cmp)) = (&j.fitted, &j.comparison) else {
                continue;
            };
            if !cmp.significant || refused.is_some() {
                continue;
            }
            if current_heldout.is_none() {
                current_heldout = Some(current.heldout(settings)?);
            }
            let h = c.heldout(settings)?;
            j.score = Some(select::score(&h, c.fit().n_residuals, c.fit().n_free));
            j.heldout = Some(h);
        }
        let current_score = current_heldout
            .as_ref()
            .map(|h| select::score(h, current.fit().n_residuals, current.fit().n_free));
        let eligible: Vec<usize> = judged
            .iter()
            .enumerate()
            .filter(|(k, _)| refusals[*k].is_none())
            .filter(|(_, j)| {
                j.score
                    .is_some_and(|s| current_score.is_some_and(|c| s < c))
            })
            .map(|(k, _)| k)
            .collect();
        let mut winner = eligible.iter().copied().min_by(|&a, &b| {
            let score = |k: usize| judged[k].score.unwrap_or(f64::INFINITY);
            score(a).total_cmp(&score(b))
        });
        // Parsimony: a more general extension wins over an eligible special case of it
        // only if it passes the acceptance test against that special case too.
        let mut displaced: Option<(usize, &'static str)> = None;
        if let Some(w) = winner {
            let simpler = eligible.iter().copied().find(|&k| {
                judged[w].effect.generalises(judged[k].effect.identifier())
                    && match (&judged[k].fitted, &judged[w].fitted) {
                        (Ok(special), Ok(general)) => {
                            !select::judge(&data, special.fit(), general.fit(), settings)
                                .significant
                        }
                        _ => false,
                    }
            });
            if let Some(k) = simpler {
                displaced = Some((w, judged[k].effect.identifier()));
                winner = simpler;
            }
        }
        stage_predictions.push(current.fit().predictions.clone());
        for (k, j) in judged.iter().enumerate() {
            let accepted = winner == Some(k);
            let verdict = match (&refusals[k], j.score, current_score, displaced) {
                (_, _, _, Some((d, special))) if d == k => format!(
                    "scores best out of sample, but its special case {special} explains the \
                     data as well (not significant against it), so the simpler one is named"
                ),
                (Some(why), ..) if j.comparison.is_some_and(|c| c.significant) => why.clone(),
                _ => verdict(j, accepted, current_score, settings),
            };
            let (rmse_pct, status) = match &j.fitted {
                Ok(c) => (c.fit().rmse_pct, c.fit().status.clone()),
                Err(e) => (f64::NAN, format!("refit failed: {e}")),
            };
            records.push(CandidateRecord {
                effect: j.effect.identifier(),
                group: group.to_string(),
                stage: level,
                on_top_of: on_top.clone(),
                rmse_pct,
                heldout_rmse_pct: j.heldout.map(|h| h.rmse_pct),
                score: j.score,
                current_score,
                comparison: j.comparison.unwrap_or(Comparison {
                    extra_parameters: 0,
                    f_statistic: 0.0,
                    p_value: 1.0,
                    gain: 0.0,
                    max_change_pct: 0.0,
                    significant: false,
                }),
                accepted,
                signature: Signature::pending(),
                verdict,
                status,
            });
        }
        let Some(w) = winner else { break };
        let j = judged.swap_remove(w);
        let cand = j.fitted.expect("the winner was fitted");
        let select::Estimates {
            parameters: model_parameters,
            flags,
            correlation_names: model_correlation_names,
            correlation: model_correlation,
        } = cand.estimates()?;
        let names = new_parameters(&current.fit().parameters, &cand.fit().parameters);
        let comparison = records
            .iter()
            .rev()
            .find(|r| r.accepted)
            .expect("recorded above")
            .comparison;
        found.push(FoundEffect {
            effect: j.effect.identifier(),
            group: group.to_string(),
            explanation: j.effect.explanation(),
            extension: j.effect.extension(),
            parameters: model_parameters
                .iter()
                .filter(|p| names.contains(&p.name))
                .cloned()
                .collect(),
            model_parameters,
            model_correlation_names,
            model_correlation,
            flags,
            rmse_before_pct: current.fit().rmse_pct,
            rmse_after_pct: cand.fit().rmse_pct,
            comparison,
            stage: level,
            signature: Signature::pending(),
        });
        on_top.push(j.effect.identifier());
        current_heldout = j.heldout;
        let more = match &mut stage {
            Stage::Ore {
                model,
                values,
                data: stage_data,
                ..
            } => {
                *model = model.with(j.effect, stage_data);
                *values = cand.fit().values.clone();
                true
            }
            Stage::Blend { .. } => false,
        };
        current = cand;
        if !more {
            break;
        }
        // Stepwise both ways: an earlier effect that the new one makes redundant leaves.
        if let Stage::Ore {
            model,
            values,
            data: stage_data,
            ..
        } = &mut stage
        {
            loop {
                let earlier: Vec<&'static str> = found
                    .iter()
                    .take(found.len().saturating_sub(1))
                    .map(|f| f.effect)
                    .collect();
                let history: Vec<(String, f64)> = found
                    .iter()
                    .flat_map(|f| f.model_parameters.iter().map(|p| (p.name.clone(), p.value)))
                    .collect();
                let Some((k, reduced, why)) = redundant_effect(
                    stage_data,
                    model,
                    current.as_ref(),
                    &earlier,
                    &history,
                    settings,
                )?
                else {
                    break;
                };
                let gone = found.remove(k);
                on_top.retain(|e| *e != gone.effect);
                records.push(dropped_record(
                    group,
                    level,
                    &on_top,
                    &gone,
                    reduced.fit(),
                    why,
                ));
                let effects: Vec<&'a dyn Effect> = model
                    .effects
                    .iter()
                    .copied()
                    .filter(|e| e.identifier() != gone.effect)
                    .collect();
                *model = EffectModel::new(baseline_model(), effects, stage_data);
                *values = reduced.fit().values.clone();
                // The last effect's model (what a blend stage takes over) is now the
                // reduced one.
                if let Some(last) = found.last_mut() {
                    let e = reduced.estimates()?;
                    last.model_parameters = e.parameters;
                    last.model_correlation_names = e.correlation_names;
                    last.model_correlation = e.correlation;
                    last.flags = e.flags;
                    last.rmse_after_pct = reduced.fit().rmse_pct;
                }
                current = reduced;
                current_heldout = None;
            }
        }
    }
    Ok(GroupOutcome {
        stage_predictions,
        one_size: one_size.cloned(),
        baseline: Panel {
            group: group.to_string(),
            data: data.clone(),
            predictions: baseline.predictions.clone(),
            n_free: baseline.n_free,
        },
        last: Panel {
            group: group.to_string(),
            data,
            predictions: current.fit().predictions.clone(),
            n_free: current.fit().n_free,
        },
        found,
        records,
        baseline_description: baseline.description.clone(),
        final_description: current.fit().description.clone(),
    })
}

/// Why a candidate that passed the screen and scores better out of sample is still
/// refused, if it is: an own parameter stuck on a bound of its range (a failed
/// extension: the form is bent to its limit to follow something else, not a finding), or
/// a fit that lowers the objective but raises the RMSE of cumulative passing (the
/// reported gap must never grow).
fn refusal(
    effect: &dyn Effect,
    candidate: &Result<Box<dyn Candidate<'_> + '_>, DiagnoseError>,
    current: &ModelFit,
    data: &FitData,
) -> Option<String> {
    let fit = candidate.as_ref().ok()?.fit();
    for own in effect.parameters(data) {
        let Some(k) = fit.parameters.iter().position(|p| p.name == own.name) else {
            continue;
        };
        let p = &fit.parameters[k];
        if p.fixed {
            continue;
        }
        let theta = p.transform.to_internal(fit.values[k]);
        if theta.abs() > crate::fit::uncertainty::AT_BOUND_THETA {
            let (lo, hi) = p.transform.bounds();
            return Some(format!(
                "failed extension: {} = {} is stuck on a bound of its range ({lo}, {hi}), so \
                 the form is bent to its limit rather than describing the data",
                p.name,
                crate::fit::uncertainty::sig(fit.values[k])
            ));
        }
    }
    if fit.rmse_pct > current.rmse_pct {
        return Some(format!(
            "lowers the objective but raises the RMSE of cumulative passing ({:.3} % against \
             {:.3} %)",
            fit.rmse_pct, current.rmse_pct
        ));
    }
    None
}

/// Of the `earlier` effects (those found before the last one), the first that no longer
/// earns its place in `model` (the current model `current`): the model without it,
/// refitted from the current values (missing ones from `history`, parameter values of
/// earlier models by name, later entries first), is not significantly worse by
/// [`select::judge`] or no worse out of sample. Returns its index in `earlier`, the
/// reduced fit and why.
#[allow(clippy::type_complexity)]
fn redundant_effect<'a>(
    data: &'a FitData,
    model: &EffectModel<'a>,
    current: &(dyn Candidate<'a> + 'a),
    earlier: &[&'static str],
    history: &[(String, f64)],
    settings: &Settings,
) -> Result<Option<(usize, Box<dyn Candidate<'a> + 'a>, String)>, DiagnoseError> {
    let by_name: Vec<(String, f64)> = history
        .iter()
        .cloned()
        .chain(
            current
                .fit()
                .parameters
                .iter()
                .zip(&current.fit().values)
                .map(|(p, &v)| (p.name.clone(), v)),
        )
        .collect();
    for (k, gone) in earlier.iter().enumerate() {
        let effects: Vec<&'a dyn Effect> = model
            .effects
            .iter()
            .copied()
            .filter(|e| e.identifier() != *gone)
            .collect();
        let reduced = EffectModel::new(baseline_model(), effects, data);
        let params = reduced.parameters(data);
        let values: Vec<f64> = params
            .iter()
            .map(|p| {
                by_name
                    .iter()
                    .rev()
                    .find(|(n, _)| *n == p.name)
                    .map_or(p.start, |(_, v)| *v)
            })
            .collect();
        let Ok(fit) = select::current_ore(data, &reduced, &values, settings) else {
            continue;
        };
        let cmp = select::judge(data, fit.fit(), current.fit(), settings);
        let why = if !cmp.significant {
            Some(format!(
                "dropped: with the later effects in the model it is no longer significant \
                 (F = {:.2}, p = {:.1e}, removes {:.1} % of the sum of squares)",
                cmp.f_statistic,
                cmp.p_value,
                100.0 * cmp.gain
            ))
        } else {
            let with = current.heldout(settings)?;
            let without = fit.heldout(settings)?;
            let s_with = select::score(&with, current.fit().n_residuals, current.fit().n_free);
            let s_without = select::score(&without, fit.fit().n_residuals, fit.fit().n_free);
            (s_without <= s_with).then(|| {
                format!(
                    "dropped: with the later effects in the model it no longer predicts better \
                     out of sample (leave-one-time-out AICc {s_without:.1} without it, \
                     {s_with:.1} with it)"
                )
            })
        };
        if let Some(why) = why {
            return Ok(Some((k, fit, why)));
        }
    }
    Ok(None)
}

/// The record of an effect dropped by the backward step.
fn dropped_record(
    group: &str,
    level: usize,
    on_top: &[&'static str],
    gone: &FoundEffect,
    reduced: &ModelFit,
    why: String,
) -> CandidateRecord {
    CandidateRecord {
        effect: gone.effect,
        group: group.to_string(),
        stage: level,
        on_top_of: on_top.to_vec(),
        rmse_pct: reduced.rmse_pct,
        heldout_rmse_pct: None,
        score: None,
        current_score: None,
        comparison: gone.comparison,
        accepted: false,
        signature: Signature::pending(),
        verdict: why,
        status: reduced.status.clone(),
    }
}

/// Why a candidate was or was not accepted, in words.
fn verdict(
    j: &Judged<'_>,
    accepted: bool,
    current_score: Option<f64>,
    settings: &Settings,
) -> String {
    let (Ok(c), Some(cmp)) = (&j.fitted, &j.comparison) else {
        return "the refit failed".into();
    };
    if accepted {
        return format!(
            "accepted: F = {:.1} (p = {:.1e}), removes {:.0} % of the sum of squares, best \
             out-of-sample score",
            cmp.f_statistic,
            cmp.p_value,
            100.0 * cmp.gain
        );
    }
    if !c.fit().converged {
        return format!("its refit did not converge ({})", c.fit().status);
    }
    if cmp.p_value >= settings.significance {
        return format!(
            "not significant: F = {:.2}, p = {:.2e} (level {:.0e})",
            cmp.f_statistic, cmp.p_value, settings.significance
        );
    }
    if cmp.gain < settings.min_gain {
        return format!(
            "significant (p = {:.1e}) but removes only {:.1} % of the sum of squares (at \
             least {:.0} % needed)",
            cmp.p_value,
            100.0 * cmp.gain,
            100.0 * settings.min_gain
        );
    }
    if cmp.max_change_pct < settings.min_change_pct {
        return format!(
            "significant (p = {:.1e}) but changes no prediction by more than {:.2} % passing \
             (at least {} % needed, the repeatability of a sieve analysis)",
            cmp.p_value, cmp.max_change_pct, settings.min_change_pct
        );
    }
    match (j.score, current_score) {
        (Some(s), Some(c)) if s >= c => format!(
            "significant in sample but no better out of sample (leave-one-time-out AICc {s:.1} \
             against {c:.1})"
        ),
        _ => "significant, but another effect scores better out of sample".into(),
    }
}

/// A copy of `baseline` (an Austin fit) with the D5/D6 forms, values and correlations
/// of the ore's final model `found`, so the blend interaction uses them (and carries
/// their uncertainty into its own).
fn austin_result(baseline: &FitResult, model: AustinModel, found: &FoundEffect) -> FitResult {
    let mut r = baseline.clone();
    r.model = model;
    r.parameters = found.model_parameters.clone();
    r.correlation_names = found.model_correlation_names.clone();
    r.correlation = found
        .model_correlation
        .iter()
        .map(|row| row.iter().map(|&c| Some(c)).collect())
        .collect();
    r
}

/// Diagnoses `dataset` (see the module docs). `observer` sees the candidate refits.
pub fn diagnose(
    dataset: &Dataset,
    options: &DiagnoseOptions,
    observer: Option<Observer<'_>>,
) -> Result<Diagnosis, DiagnoseError> {
    if let Some(x) = options.noise_pct {
        if !(x.is_finite() && x > 0.0) {
            return Err(DiagnoseError::Options(format!(
                "--noise-pct {x}: the sieving noise must be a positive percentage (e.g. 2.5)"
            )));
        }
    }
    let counter = Counter {
        observer,
        finished: 0.into(),
        total: 0.into(),
    };
    let settings = &options.settings;
    let mut ores: Vec<String> = dataset
        .spec
        .tests
        .iter()
        .filter_map(|t| t.pure_ore().map(str::to_string))
        .collect();
    ores.sort();
    ores.dedup();
    if ores.is_empty() {
        return Err(FitError::Dataset {
            file: dataset.dir.display().to_string(),
            message: "every test is a blend: a diagnosis needs pure tests of each ore".into(),
        }
        .into());
    }
    let has_blends = dataset.spec.tests.iter().any(|t| t.is_blend());
    let mut notes = Vec::new();

    // Baselines, and the data of each group.
    let mut ore_data = Vec::new();
    for ore in &ores {
        let data = FitData::from_dataset(dataset, &options.weights, Some(ore))?;
        let fit = baseline_fit(&data, options)?;
        ore_data.push((ore.clone(), data, fit));
    }
    let ore_effects: Vec<&'static dyn Effect> = all_effects()
        .into_iter()
        .filter(|e| e.scope() == Scope::Ore)
        .collect();
    let mut outcomes: Vec<GroupOutcome> = Vec::new();
    for (ore, data, fit) in &ore_data {
        let model = EffectModel::new(baseline_model(), vec![], data);
        let current = select::current_ore(data, &model, &fit.values(), settings)?;
        let stage = Stage::Ore {
            ore: ore.clone(),
            data,
            model,
            values: fit.values(),
        };
        outcomes.push(run_stages(
            ore,
            stage,
            current,
            fit.one_size.as_ref(),
            &ore_effects,
            options,
            &counter,
        )?);
    }

    if has_blends {
        let mut ore_fits = Vec::new();
        for ((ore, data, fit), outcome) in ore_data.iter().zip(&outcomes) {
            let result = match outcome.found.last() {
                None => fit.clone(),
                Some(f) => {
                    let kinetic = outcome.found.iter().any(|e| {
                        effect_by_identifier(e.effect).is_some_and(|x| x.kinetics().is_some())
                    });
                    if kinetic {
                        notes.push(format!(
                            "ore {ore}: the blend interaction is tested with the ore's D5/D6 \
                             baseline; its {} is not carried into the blend predictions",
                            outcome
                                .found
                                .iter()
                                .map(|e| e.effect)
                                .collect::<Vec<_>>()
                                .join(" + ")
                        ));
                        fit.clone()
                    } else {
                        let mut model = baseline_model();
                        for e in &outcome.found {
                            if let Some(x) = effect_by_identifier(e.effect) {
                                x.configure(&mut model, data);
                            }
                        }
                        austin_result(fit, model, f)
                    }
                }
            };
            ore_fits.push((ore.clone(), result, data.reference.clone()));
        }
        let blend = blend_data(dataset, &options.weights, &ores)?;
        let current = select::additive_blends(&blend, &ore_fits, settings)?;
        let stage = Stage::Blend {
            blend: &blend,
            ores: &ore_fits,
        };
        let blend_effects: Vec<&'static dyn Effect> = all_effects()
            .into_iter()
            .filter(|e| e.scope() == Scope::Blend)
            .collect();
        let mut outcome = run_stages(
            "blends",
            stage,
            current,
            None,
            &blend_effects,
            options,
            &counter,
        )?;
        // The baseline of the whole dataset predicts the blends from the ores' baselines;
        // the blend candidates started from the ores' final models.
        let baseline_ores: Vec<_> = ore_data
            .iter()
            .map(|(ore, data, fit)| (ore.clone(), fit.clone(), data.reference.clone()))
            .collect();
        let additive = select::additive_blends(&blend, &baseline_ores, settings)?;
        outcome.baseline.predictions = additive.fit().predictions.clone();
        outcome.baseline_description = additive.fit().description.clone();
        outcomes.push(outcome);
    }

    let before_panels: Vec<Panel> = outcomes.iter().map(|o| o.baseline.clone()).collect();
    let after_panels: Vec<Panel> = outcomes.iter().map(|o| o.last.clone()).collect();
    // The noise: given, or from the pseudo-residuals of the final model (whose misfit,
    // if any is left, inflates them least).
    let noise = match options.noise_pct {
        Some(x) => NoiseEstimate {
            relative_sd: x / 100.0,
            source: NoiseSource::User,
            n_pseudo_residuals: 0,
        },
        None => disagreement::estimate_noise(&after_panels, &settings.objective),
    };
    if !(noise.relative_sd.is_finite() && noise.relative_sd > 0.0) {
        return Err(DiagnoseError::Options(
            "the noise cannot be estimated from these data (fewer than three grinding times \
             per test, or an exact fit); give it with --noise-pct"
                .into(),
        ));
    }
    for o in outcomes.iter_mut() {
        let signature = |effect: &str, stage: usize| {
            let evidence = Evidence {
                data: &o.last.data,
                predictions: &o.stage_predictions[stage - 1],
                one_size: o.one_size.as_ref(),
                noise: noise.relative_sd,
                objective: settings.objective,
            };
            effect_by_identifier(effect)
                .map(|e| e.signature(&evidence))
                .unwrap_or_else(Signature::pending)
        };
        for r in o.records.iter_mut() {
            r.signature = signature(r.effect, r.stage);
        }
        for f in o.found.iter_mut() {
            f.signature = signature(f.effect, f.stage);
        }
    }
    let before = disagreement::disagreement(&before_panels, &noise, &settings.objective);
    let after = disagreement::disagreement(&after_panels, &noise, &settings.objective);
    let (baseline_rmse_pct, per_before) = disagreement::pooled_rmse(&before_panels);
    let (final_rmse_pct, per_after) = disagreement::pooled_rmse(&after_panels);
    let per_test = per_before
        .into_iter()
        .zip(per_after)
        .map(|((g, t, b), (_, _, a))| (g, t, b, a))
        .collect();
    let mut effects = Vec::new();
    let mut candidates = Vec::new();
    let mut models = Vec::new();
    for o in outcomes {
        models.push((
            o.baseline.group.clone(),
            o.baseline_description.clone(),
            o.final_description.clone(),
        ));
        effects.extend(o.found);
        candidates.extend(o.records);
    }
    let suspect_noise =
        noise.source == NoiseSource::PseudoResiduals && noise.relative_sd > SUSPECT_NOISE;
    let misfit_left = !after.consistent_with_noise
        && (after.variance_ratio > UNEXPLAINED_VARIANCE_RATIO
            || after.passing_rmse_ratio > UNEXPLAINED_RMSE_RATIO
            || suspect_noise);
    if suspect_noise {
        notes.push(format!(
            "the noise estimated from the data, {:.2} %, is above the 2-3 % of routine \
             sieving: a misfit that curves along time inflates it, so the ratios to it are \
             too kind; give the sieving noise with --noise-pct",
            100.0 * noise.relative_sd
        ));
    }
    let where_left: String = after
        .regions
        .iter()
        .take(3)
        .map(|r| r.text.as_str())
        .collect::<Vec<_>>()
        .join("; ");
    let rule = format!(
        "F test at {} with at least {:.0} % of the sum of squares removed, a change of at \
         least {} % passing, and a better leave-one-time-out score",
        settings.significance,
        100.0 * settings.min_gain,
        settings.min_change_pct
    );
    match (effects.is_empty(), misfit_left) {
        (true, false) => notes.push(format!(
            "no effect is significant ({rule}): the simple model is adequate at this noise"
        )),
        (true, true) => notes.push(format!(
            "unexplained: no effect is significant ({rule}), yet the baseline leaves {:.1} x \
             the noise variance ({:.2} x its RMSE of cumulative passing): the data hold a \
             misfit none of the candidate effects describes. Largest disagreements: \
             {where_left}",
            after.variance_ratio, after.passing_rmse_ratio
        )),
        (false, true) => notes.push(format!(
            "unexplained: the final model still leaves {:.1} x the noise variance ({:.2} x \
             its RMSE of cumulative passing): the data hold something the effects found do \
             not describe. They are the best of the candidates, not necessarily the physics: \
             the last one may be standing in for it (check the flags of its parameters, e.g. \
             values outside the range of ores). Largest disagreements: {where_left}",
            after.variance_ratio, after.passing_rmse_ratio
        )),
        (false, false) => {}
    }
    Ok(Diagnosis {
        dataset: dataset.spec.name.clone(),
        effects,
        candidates,
        noise,
        before,
        after,
        baseline_rmse_pct,
        final_rmse_pct,
        per_test,
        models,
        notes,
        misfit_left,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::effect::{
        CoarseAbnormalBreakage, FinesCushioning, NonNormalizableBreakage, PerParentBreakage,
        SelectionShape,
    };
    use crate::io::atomic::Overwrite;
    use crate::synth::hidden::hidden_effect_dataset;

    /// Rates that do not follow D5 (seed 3 of `selection_shape`'s generator), as fit data.
    fn shape_data(dir: &std::path::Path) -> FitData {
        hidden_effect_dataset(Some(&SelectionShape), 3)
            .unwrap()
            .write(dir, Overwrite::Refuse)
            .unwrap();
        let ds = Dataset::load(dir).unwrap();
        FitData::from_dataset(&ds, &ScreenWeights::from_dataset(&ds), None).unwrap()
    }

    /// `model` fitted to `data` from the free-form fit's values (parameters it lacks at
    /// their null or default values).
    fn fitted<'a>(
        data: &'a FitData,
        model: &EffectModel<'a>,
        settings: &Settings,
    ) -> Box<dyn Candidate<'a> + 'a> {
        let free = fit_dataset(
            data,
            &FitOptions {
                selection: SelectionChoice::Free,
                ..FitOptions::default()
            },
            None,
        )
        .unwrap();
        let nulls: Vec<(&str, f64)> = model
            .effects
            .iter()
            .flat_map(|e| e.null_values(data))
            .collect();
        let values: Vec<f64> = model
            .parameters(data)
            .iter()
            .map(|p| {
                free.parameter(&p.name)
                    .map(|e| e.value)
                    .or_else(|| nulls.iter().find(|(n, _)| *n == p.name).map(|(_, v)| *v))
                    .unwrap_or(p.start)
            })
            .collect();
        select::current_ore(data, model, &values, settings).unwrap()
    }

    #[test]
    fn an_earlier_effect_the_later_one_contains_is_dropped_and_a_needed_one_stays() {
        let tmp = tempfile::tempdir().unwrap();
        let data = shape_data(&tmp.path().join("shape"));
        let settings = Settings::default();
        // coarse_abnormal_breakage, then selection_shape on top: the free form has every
        // bend of D5's coarse-size factor, so the first one no longer earns its place.
        let both = EffectModel::new(
            baseline_model(),
            vec![&CoarseAbnormalBreakage, &SelectionShape],
            &data,
        );
        let current = fitted(&data, &both, &settings);
        let (k, reduced, why) = redundant_effect(
            &data,
            &both,
            current.as_ref(),
            &["coarse_abnormal_breakage"],
            &[],
            &settings,
        )
        .unwrap()
        .expect("coarse_abnormal_breakage is redundant under selection_shape");
        assert_eq!(k, 0);
        assert!(why.starts_with("dropped"), "{why}");
        assert!(
            reduced.fit().rmse_pct <= current.fit().rmse_pct * 1.01,
            "{} vs {}",
            reduced.fit().rmse_pct,
            current.fit().rmse_pct
        );
        // selection_shape, then fines cushioning on top (not in these data): the free
        // form is what fits them, so it stays.
        let needed = EffectModel::new(
            baseline_model(),
            vec![&SelectionShape, &FinesCushioning],
            &data,
        );
        let current = fitted(&data, &needed, &settings);
        let kept = redundant_effect(
            &data,
            &needed,
            current.as_ref(),
            &["selection_shape"],
            &[],
            &settings,
        )
        .unwrap();
        assert!(kept.is_none(), "{:?}", kept.map(|k| k.2));
    }

    /// One form of an effect at a time: with D7's `Phi_j` trend in the model, its
    /// per-class form is not tried on top (it would name the same effect twice), while
    /// on the baseline it is.
    #[test]
    fn a_second_form_of_an_effect_in_the_model_is_not_tried() {
        let tmp = tempfile::tempdir().unwrap();
        let data = shape_data(&tmp.path().join("shape"));
        let settings = Settings::default();
        let stage = |effects: Vec<&'static dyn Effect>| {
            let model = EffectModel::new(baseline_model(), effects, &data);
            let values = model.parameters(&data).iter().map(|p| p.start).collect();
            Stage::Ore {
                ore: "shape".into(),
                data: &data,
                model,
                values,
            }
        };
        let on_trend = stage(vec![&NonNormalizableBreakage]);
        assert!(select::extend_ore(&PerParentBreakage, &on_trend, &settings)
            .unwrap()
            .is_none());
        let on_baseline = stage(vec![]);
        assert!(
            select::extend_ore(&PerParentBreakage, &on_baseline, &settings)
                .unwrap()
                .is_some()
        );
    }
}
