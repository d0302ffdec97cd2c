//! # Fitting blend interactions from batch tests
//!
//! The workflow behind `grindkin blend`:
//!
//! 1. **Pure ores.** Every ore that appears in a blend needs its own pure tests; each is
//!    fitted with [`crate::fit::fit_dataset`] (D5 + D6 back-calculation by default), which
//!    gives the components' `S` and `B`.
//! 2. **Blend tests.** Every blend test becomes a fit target: its whole-sample analyses
//!    (the usual case) and, where the `component` column resolves them, each component's
//!    own PSD (normalised to that component), which pins down how the energy was shared.
//! 3. **Interaction.** [`InteractionModel`] is a [`ForwardModel`] whose parameters are the
//!    interaction parameters only (the ores' `S` and `B` are held at their pure-test
//!    values): the energy-split exponent `theta` and one excess-efficiency coefficient
//!    `beta_km` per pair of ores present together in some blend
//!    ([`InteractionForm::EnergySplit`]), or the pair coefficients alone
//!    ([`InteractionForm::Excess`], the simpler empirical form). Both are fitted with the
//!    same multi-start Levenberg-Marquardt, objective and Jacobian uncertainty as `fit`.
//! 4. **Judgement.** The additive model (all parameters 0) is the null hypothesis. An
//!    extra-sum-of-squares F test of each interaction form against it says whether the
//!    data show an interaction at all ([`SIGNIFICANCE`]); AICc picks the better form.
//!    Per blend: RMSE of cumulative % passing of the additive and the interaction model,
//!    the measured top-class first-order rate against both predictions, and the error the
//!    additive assumption makes in the time to reach the blend's measured P80.

use crate::error::{ModelError, SolveError};
use crate::fit::data::{FitData, FitError, FitTest, ScreenWeights};
use crate::fit::lsq::Fitter;
use crate::fit::model::{AustinModel, ForwardModel, GivenParameters, Predictions};
use crate::fit::objective::{passing_rmse_pct, BatchProblem};
use crate::fit::params::{Parameter, ParameterLayout, Transform};
use crate::fit::uncertainty::{self, CovarianceKind, Flag};
use crate::fit::workflow::{fit_dataset, FitOptions, FitResult};
use crate::io::dataset::Dataset;
use crate::pbm::blend::{Blend, BlendComponent, Interaction};
use crate::pbm::{Accuracy, BatchGrinding, BatchWorkspace};
use crate::sizes::{first_feed_class, SizeClasses};
use crate::stats::{aicc, nested_f_test, NestedFTest};
use serde::Serialize;

/// Significance level of the F test of an interaction against additivity (1 %): an
/// interaction is only reported when the data make additivity implausible.
pub const SIGNIFICANCE: f64 = 0.01;

/// Smallest change of some component's rates, `max |f_k - 1|` over the blend tests, that
/// counts as an interaction (3 %). With hundreds of screens an F test flags departures far
/// too small to matter, and the pure-ore models' own errors (which the F test does not
/// account for; only the intervals do) produce departures of 1-2 % on additive blends;
/// below 3 % the interaction changes grinding times by less than a sieve analysis can
/// resolve, so additivity is reported as adequate.
pub const MIN_RATE_EFFECT: f64 = 0.03;

/// Which interaction law is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InteractionForm {
    /// Energy split (`theta`) plus pairwise excess efficiency (`beta_km`).
    EnergySplit,
    /// Pairwise excess efficiency only (`theta = 0`): the empirical form.
    Excess,
}

impl InteractionForm {
    /// Both forms.
    pub const ALL: [InteractionForm; 2] = [InteractionForm::EnergySplit, InteractionForm::Excess];

    /// A short name for reports and JSON.
    pub fn name(self) -> &'static str {
        match self {
            InteractionForm::EnergySplit => "energy_split",
            InteractionForm::Excess => "excess",
        }
    }
}

/// What one fit target of the blend data is: a blend's whole sample, or one component.
#[derive(Debug, Clone, PartialEq)]
struct Case {
    /// Index of the blend test (into [`BlendData::blends`]).
    blend: usize,
    /// `None`: the whole sample; `Some(p)`: component `p` of the blend alone, normalised.
    component: Option<usize>,
}

/// One blend test as the study sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct BlendTest {
    /// Test id.
    pub id: String,
    /// Indices of its ores (into the study's ore list).
    pub ores: Vec<usize>,
    /// Their mass shares.
    pub shares: Vec<f64>,
    /// Index of its size classes in the fit data's class sets.
    pub class_set: usize,
    /// Class whose rates define each ore's grindability (the feed's top class).
    pub feed_class: usize,
    /// Feed of each component as class fractions (each summing to 1): its own time-0
    /// analysis if resolved, else the whole blend's feed.
    pub feeds: Vec<Vec<f64>>,
    /// Index of the whole-sample target in the fit data.
    pub total_target: usize,
}

/// The blend tests prepared for fitting: a [`FitData`] whose tests are the fit targets
/// (whole samples first, then resolved components), and what each target is.
#[derive(Debug, Clone, PartialEq)]
pub struct BlendData {
    /// The targets as fit data (ids `blend-B` for whole samples, `blend-B/S` for a
    /// resolved component).
    pub data: FitData,
    /// The blend tests.
    pub blends: Vec<BlendTest>,
    cases: Vec<Case>,
}

/// Prepares the blend tests of `dataset` for fitting, with `ores` the sorted ore names.
/// The whole-sample targets are prepared exactly as `fit` prepares tests
/// ([`FitData::from_dataset_where`]); resolved components are added after them.
pub fn blend_data(
    dataset: &Dataset,
    weights: &ScreenWeights,
    ores: &[String],
) -> Result<BlendData, FitError> {
    let totals = FitData::from_dataset_where(dataset, weights, &|spec| spec.is_blend())?;
    let mut components = Vec::new();
    let mut blends = Vec::new();
    let mut cases: Vec<Case> = (0..totals.tests.len())
        .map(|blend| Case {
            blend,
            component: None,
        })
        .collect();
    for (blend_index, (t, total)) in dataset
        .tests()
        .into_iter()
        .filter(|t| t.spec.is_blend())
        .zip(&totals.tests)
        .enumerate()
    {
        debug_assert_eq!(t.spec.id, total.id);
        let (names, shares): (Vec<&String>, Vec<f64>) = t
            .spec
            .composition
            .iter()
            .filter(|(_, &x)| x > 0.0)
            .map(|(n, &x)| (n, x))
            .unzip();
        let ore_idx: Vec<usize> = names
            .iter()
            .map(|n| {
                ores.iter()
                    .position(|o| o == *n)
                    .expect("ores cover every blend")
            })
            .collect();
        let mut feeds = vec![total.feed.clone(); names.len()];
        for (p, name) in names.iter().enumerate() {
            let own: Vec<_> = t
                .sieves
                .component_samples
                .iter()
                .filter(|s| s.component.as_deref() == Some(name.as_str()))
                .collect();
            if let Some(f) = own.iter().find(|s| s.time_min == 0.0) {
                feeds[p] = f.fractions();
            }
            let ground: Vec<_> = own.iter().filter(|s| s.time_min > 0.0).collect();
            if ground.is_empty() {
                continue;
            }
            components.push(FitTest {
                id: format!("{}/{name}", total.id),
                feed: feeds[p].clone(),
                feed_class: None,
                times_min: ground.iter().map(|s| s.time_min).collect(),
                observed: ground.iter().map(|s| s.fractions()).collect(),
                first_class: first_feed_class(&feeds[p]),
                closure: vec![1.0; ground.len()],
                composition: std::iter::once(((*name).clone(), 1.0)).collect(),
                ..total.clone()
            });
            cases.push(Case {
                blend: blend_index,
                component: Some(p),
            });
        }
        blends.push(BlendTest {
            id: total.id.clone(),
            ores: ore_idx,
            shares,
            class_set: total.class_set,
            feed_class: total.feed_class.unwrap_or(total.first_class),
            feeds,
            total_target: blend_index,
        });
    }
    let mut tests = totals.tests.clone();
    tests.extend(components);
    let mut data = FitData::new(&dataset.spec.name, totals.class_sets.clone(), tests)?;
    data.source = totals.source.clone();
    data.notes = totals.notes.clone();
    data.notes.push(format!(
        "{} blend test(s); pure-ore tests fitted separately",
        blends.len()
    ));
    Ok(BlendData {
        data,
        blends,
        cases,
    })
}

/// The interaction parameters of blend tests as a [`ForwardModel`] (see the module docs).
#[derive(Debug, Clone)]
pub struct InteractionModel {
    /// Ore names, sorted.
    pub ores: Vec<String>,
    /// Each ore's batch model per class set of the blend data: `models[class_set][ore]`.
    models: Vec<Vec<BatchGrinding>>,
    /// Pairs of ores (indices, `a < b`) that appear together in some blend.
    pub pairs: Vec<(usize, usize)>,
    /// The law.
    pub form: InteractionForm,
    blends: Vec<BlendTest>,
    cases: Vec<Case>,
    /// Each ore's fitted model, for the uncertainty its parameters carry into the
    /// interaction's (two-step estimation).
    sources: Vec<OreSource>,
    class_sets: Vec<SizeClasses>,
}

/// An ore's pure-test fit as the interaction model needs it.
#[derive(Debug, Clone)]
struct OreSource {
    model: AustinModel,
    reference: SizeClasses,
    /// Natural values of all parameters.
    values: Vec<f64>,
    /// Indices of the free, determined parameters and their names.
    free: Vec<(usize, String)>,
    /// Covariance of those (natural units).
    covariance: Vec<Vec<f64>>,
}

impl OreSource {
    fn of(fit: &FitResult, reference: &SizeClasses) -> Self {
        let free: Vec<(usize, String)> = fit
            .parameters
            .iter()
            .enumerate()
            .filter(|(_, p)| !p.fixed && p.stderr.is_some_and(|s| s.is_finite() && s > 0.0))
            .map(|(k, p)| (k, p.name.clone()))
            .collect();
        let at = |name: &str| fit.correlation_names.iter().position(|n| n == name);
        let covariance = free
            .iter()
            .map(|(a, na)| {
                free.iter()
                    .map(|(b, nb)| {
                        let (sa, sb) = (
                            fit.parameters[*a].stderr.unwrap_or(0.0),
                            fit.parameters[*b].stderr.unwrap_or(0.0),
                        );
                        let rho = if a == b {
                            1.0
                        } else {
                            match (at(na), at(nb)) {
                                (Some(i), Some(j)) => fit.correlation[i][j].unwrap_or(0.0),
                                _ => 0.0,
                            }
                        };
                        rho * sa * sb
                    })
                    .collect()
            })
            .collect();
        Self {
            model: fit.model,
            reference: reference.clone(),
            values: fit.values(),
            free,
            covariance,
        }
    }
}

impl InteractionModel {
    /// The model of `form` on `blend` for ores fitted as `ore_fits`.
    pub fn new(
        ore_fits: &[(String, FitResult, SizeClasses)],
        blend: &BlendData,
        form: InteractionForm,
    ) -> Result<Self, ModelError> {
        let mut models = Vec::new();
        for classes in &blend.data.class_sets {
            let mut row = Vec::new();
            for (_, fit, reference) in ore_fits {
                row.push(fit.model.batch(&fit.values(), classes, reference)?);
            }
            models.push(row);
        }
        let mut pairs = Vec::new();
        for b in &blend.blends {
            for x in 0..b.ores.len() {
                for y in x + 1..b.ores.len() {
                    let p = (b.ores[x].min(b.ores[y]), b.ores[x].max(b.ores[y]));
                    if !pairs.contains(&p) {
                        pairs.push(p);
                    }
                }
            }
        }
        pairs.sort_unstable();
        Ok(Self {
            ores: ore_fits.iter().map(|(n, _, _)| n.clone()).collect(),
            models,
            pairs,
            form,
            blends: blend.blends.clone(),
            cases: blend.cases.clone(),
            sources: ore_fits
                .iter()
                .map(|(_, fit, reference)| OreSource::of(fit, reference))
                .collect(),
            class_sets: blend.data.class_sets.clone(),
        })
    }

    /// The same model with ore `o`'s parameters at natural `values`.
    fn with_ore_values(&self, o: usize, values: &[f64]) -> Result<Self, ModelError> {
        let mut m = self.clone();
        let src = &self.sources[o];
        for (c, classes) in self.class_sets.iter().enumerate() {
            m.models[c][o] = src.model.batch(values, classes, &src.reference)?;
        }
        Ok(m)
    }

    /// Number of parameters.
    pub fn n_parameters(&self) -> usize {
        self.pairs.len() + usize::from(self.form == InteractionForm::EnergySplit)
    }

    /// The [`Interaction`] of natural parameter values `values`.
    pub fn interaction(&self, values: &[f64]) -> Interaction {
        let mut i = Interaction::additive();
        let mut k = 0;
        if self.form == InteractionForm::EnergySplit {
            i.theta = values[0];
            k = 1;
        }
        for (&(a, b), &beta) in self.pairs.iter().zip(&values[k..]) {
            i.pair_excess
                .insert(Interaction::pair(&self.ores[a], &self.ores[b]), beta);
        }
        i
    }

    /// Rate factors `f_k` of blend test `b` under `interaction`.
    pub fn rate_factors(&self, b: &BlendTest, interaction: &Interaction) -> Vec<f64> {
        let names: Vec<&str> = b.ores.iter().map(|&o| self.ores[o].as_str()).collect();
        let grindability: Vec<f64> = b.ores.iter().map(|&o| self.grindability(b, o)).collect();
        interaction.rate_factors(&names, &grindability, &b.shares)
    }

    /// Grindability of ore `o` in blend test `b`: its rate in the feed's top class [1/min].
    pub fn grindability(&self, b: &BlendTest, o: usize) -> f64 {
        self.models[b.class_set][o].selection_rates()[b.feed_class]
    }

    fn pair_name(&self, a: usize, b: usize) -> String {
        let (x, y) = Interaction::pair(&self.ores[a], &self.ores[b]);
        format!("beta_{x}_{y}")
    }
}

/// Workspace of [`InteractionModel`]: solver buffers.
pub struct InteractionWorkspace {
    batch: BatchWorkspace,
    component: Vec<f64>,
    total: Vec<f64>,
}

impl ForwardModel for InteractionModel {
    type Workspace = InteractionWorkspace;

    fn describe(&self) -> String {
        match self.form {
            InteractionForm::EnergySplit => "blend components with their pure-ore S and B, rates scaled by \
                kappa(x) e_k: energy split e_k = G_k^-theta / sum_m x_m G_m^-theta and pairwise excess \
                efficiency kappa = 1 + sum beta_km x_k x_m"
                .into(),
            InteractionForm::Excess => "blend components with their pure-ore S and B, rates scaled by the \
                excess efficiency kappa = 1 + sum beta_km x_k x_m (no energy split)"
                .into(),
        }
    }

    fn parameters(&self, _data: &FitData) -> Vec<Parameter> {
        let mut p = Vec::new();
        if self.form == InteractionForm::EnergySplit {
            p.push(Parameter::new(
                "theta",
                "-",
                "energy-split exponent: a component's share of the breakage energy goes as its \
                 grindability^-theta (theta > 0: the harder ore takes more)",
                Transform::Logistic { lo: -4.0, hi: 8.0 },
                0.0,
                (-1.0, 3.0),
            ));
        }
        for &(a, b) in &self.pairs {
            p.push(Parameter::new(
                &self.pair_name(a, b),
                "-",
                "pairwise excess efficiency: kappa = 1 + beta x_k x_m (beta > 0 synergy, < 0 cushioning)",
                Transform::Logistic { lo: -3.9, hi: 4.0 },
                0.0,
                (-1.0, 1.0),
            ));
        }
        p
    }

    /// Every free parameter of every ore's pure-test fit, with the covariance of that
    /// fit (ores fitted on separate tests are independent): the interaction is fitted
    /// with them held fixed, and their uncertainty widens its intervals.
    fn given_parameters(&self) -> Option<GivenParameters<Self>> {
        let mut names = Vec::new();
        let mut perturbed = Vec::new();
        let mut blocks = Vec::new();
        for (o, src) in self.sources.iter().enumerate() {
            let mut kept = Vec::new();
            for (j, (k, name)) in src.free.iter().enumerate() {
                // a hundredth of a standard error: well inside the bounds and the
                // linear range, well above round-off
                let step = 0.01 * src.covariance[j][j].sqrt();
                let moved = |sign: f64| {
                    let mut v = src.values.clone();
                    v[*k] += sign * step;
                    self.with_ore_values(o, &v)
                };
                if let (Ok(up), Ok(down)) = (moved(1.0), moved(-1.0)) {
                    names.push(format!("{}.{name}", self.ores[o]));
                    perturbed.push((up, down, step));
                    kept.push(j);
                }
            }
            blocks.push((kept, &src.covariance));
        }
        if perturbed.is_empty() {
            return None;
        }
        let n = perturbed.len();
        let mut covariance = vec![vec![0.0; n]; n];
        let mut at = 0;
        for (kept, cov) in blocks {
            for (a, &ja) in kept.iter().enumerate() {
                for (b, &jb) in kept.iter().enumerate() {
                    covariance[at + a][at + b] = cov[ja][jb];
                }
            }
            at += kept.len();
        }
        Some(GivenParameters {
            names,
            perturbed,
            covariance,
        })
    }

    fn workspace(&self, data: &FitData) -> InteractionWorkspace {
        InteractionWorkspace {
            batch: BatchWorkspace::new(data.reference.n_classes()),
            component: Vec::new(),
            total: Vec::new(),
        }
    }

    fn predict(
        &self,
        values: &[f64],
        data: &FitData,
        ws: &mut InteractionWorkspace,
        out: &mut Predictions,
    ) -> Result<(), SolveError> {
        let interaction = self.interaction(values);
        let factors: Vec<Vec<f64>> = self
            .blends
            .iter()
            .map(|b| self.rate_factors(b, &interaction))
            .collect();
        for (k, (case, test)) in self.cases.iter().zip(&data.tests).enumerate() {
            let b = &self.blends[case.blend];
            let n = data.classes(k).n_classes();
            let times = &test.times_min;
            ws.component.resize(n * times.len(), 0.0);
            ws.total.clear();
            ws.total.resize(n * times.len(), 0.0);
            for (p, (&o, &f)) in b.ores.iter().zip(&factors[case.blend]).enumerate() {
                if case.component.is_some_and(|c| c != p) {
                    continue;
                }
                if !(f.is_finite() && f > 0.0) {
                    return Err(ModelError::Selection(format!(
                        "the interaction gives ore '{}' in {} a rate factor {f}: it would not grind",
                        self.ores[o], b.id
                    ))
                    .into());
                }
                let base = &self.models[b.class_set][o];
                let scaled = BatchGrinding::new(
                    base.selection_rates().iter().map(|s| s * f).collect(),
                    base.breakage().clone(),
                )?;
                scaled.solve_into_with_accuracy(
                    Accuracy::Fitting,
                    &b.feeds[p],
                    times,
                    &mut ws.batch,
                    &mut ws.component,
                )?;
                let weight = if case.component.is_some() {
                    1.0
                } else {
                    b.shares[p]
                };
                for (t, v) in ws.total.iter_mut().zip(&ws.component) {
                    *t += weight * v;
                }
            }
            for l in 0..times.len() {
                out.fractions_mut(k, l)
                    .copy_from_slice(&ws.total[l * n..(l + 1) * n]);
            }
        }
        Ok(())
    }
}

/// Options of a blend study.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BlendOptions {
    /// How the pure ores are fitted (objective, D5 form, ...).
    pub ore_fit: FitOptions,
    /// Screen weights (as for `fit`).
    pub weights: ScreenWeights,
    /// The multi-start fitter of the interaction.
    pub fitter: Fitter,
}

/// One fitted interaction parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InteractionParameter {
    /// Name (`theta`, `beta_L_S`, ...).
    pub name: String,
    /// Estimate [-].
    pub value: f64,
    /// Standard error [-], including the uncertainty of the ores' own fits, which the
    /// interaction takes as given (two-step estimation).
    pub stderr: Option<f64>,
    /// The part of the standard error due to the blend tests alone, as if the ores'
    /// parameters were exact [-]: far below `stderr`, more pure-ore tests would help
    /// more than more blend tests.
    pub stderr_blend_data: Option<f64>,
    /// 95 % interval [-].
    pub ci95: Option<(f64, f64)>,
}

/// A fitted interaction law and its test against additivity.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InteractionFit {
    /// The law.
    pub form: InteractionForm,
    /// Its parameters.
    pub parameters: Vec<InteractionParameter>,
    /// Sum of squared residuals of the objective.
    pub ssr: f64,
    /// RMSE of cumulative % passing over all blend targets [%].
    pub rmse_pct: f64,
    /// F statistic of the extra sum of squares against additivity.
    pub f_statistic: f64,
    /// Its p-value (small: additivity is rejected).
    pub p_value: f64,
    /// Corrected Akaike information criterion (lower is better; additivity's is in
    /// [`BlendStudy::aicc_additive`]).
    pub aicc: f64,
    /// Whether additivity is rejected at [`SIGNIFICANCE`] with an effect of at least
    /// [`MIN_RATE_EFFECT`] on some component's rates.
    pub significant: bool,
    /// Largest change of a component's rates over the blend tests, `max |f_k - 1|` [-].
    pub max_rate_effect: f64,
    /// Whether the fit converged.
    pub converged: bool,
    /// Identifiability and quality flags.
    pub flags: Vec<Flag>,
    /// Natural values of the parameters, model order.
    #[serde(skip)]
    pub values: Vec<f64>,
    /// Predictions at the estimates.
    #[serde(skip)]
    pub predictions: Predictions,
}

/// The verdict on one blend test.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlendTestResult {
    /// Test id.
    pub id: String,
    /// Composition, as (ore, share).
    pub composition: Vec<(String, f64)>,
    /// RMSE of cumulative % passing of the additive prediction [%].
    pub rmse_additive_pct: f64,
    /// RMSE of cumulative % passing of the chosen model (additive if none is significant) [%].
    pub rmse_interaction_pct: f64,
    /// First-order rate of the feed class measured on the blend [1/min] (D4).
    pub top_rate_measured: Option<f64>,
    /// Its standard error [1/min].
    pub top_rate_stderr: Option<f64>,
    /// The same estimator on the additive prediction [1/min].
    pub top_rate_additive: Option<f64>,
    /// The same estimator on the chosen model's prediction [1/min].
    pub top_rate_interaction: Option<f64>,
    /// Rate factors `f_k` of the chosen model, per ore.
    pub rate_factors: Vec<(String, f64)>,
    /// Relative error of the additive model in the grinding time to reach the P80 the
    /// chosen model gives at the last tested time [%] (negative: additivity promises the
    /// target too early).
    pub additive_time_error_pct: Option<f64>,
    /// What the blend does, in words.
    pub finding: String,
}

/// Everything `grindkin blend` reports.
#[derive(Debug, Clone)]
pub struct BlendStudy {
    /// The ores with their pure-test fits and the classes those were fitted on.
    pub ores: Vec<(String, FitResult, SizeClasses)>,
    /// The blend data.
    pub blend: BlendData,
    /// The fitted interaction laws.
    pub fits: Vec<InteractionFit>,
    /// Index into `fits` of the chosen law: the significant one with the lowest AICc.
    pub chosen: Option<usize>,
    /// Sum of squared residuals of the additive model.
    pub ssr_additive: f64,
    /// RMSE of cumulative % passing of the additive model over all targets [%].
    pub rmse_additive_pct: f64,
    /// AICc of the additive model.
    pub aicc_additive: f64,
    /// Predictions of the additive model.
    pub additive_predictions: Predictions,
    /// Per blend test.
    pub blends: Vec<BlendTestResult>,
    /// Notes.
    pub notes: Vec<String>,
}

impl BlendStudy {
    /// The chosen interaction law and its parameters (additive if none is significant).
    pub fn interaction(&self) -> Result<Interaction, ModelError> {
        match self.chosen {
            Some(c) => Ok(
                InteractionModel::new(&self.ores, &self.blend, self.fits[c].form)?
                    .interaction(&self.fits[c].values),
            ),
            None => Ok(Interaction::additive()),
        }
    }

    /// Predictions of the chosen model on the blend data.
    pub fn chosen_predictions(&self) -> &Predictions {
        match self.chosen {
            Some(c) => &self.fits[c].predictions,
            None => &self.additive_predictions,
        }
    }

    /// The ores as blend components on `classes`.
    pub fn components(&self, classes: &SizeClasses) -> Vec<BlendComponent> {
        self.ores
            .iter()
            .map(|(name, fit, _)| BlendComponent {
                name: name.clone(),
                model: fit.model.ore_model(&fit.values(), classes),
            })
            .collect()
    }

    /// The blend of `composition` (ore, share) on the classes of the first blend test.
    pub fn blend_of(&self, composition: &[(String, f64)]) -> Result<Blend, FitError> {
        let classes = &self.blend.data.class_sets[self.blend.blends[0].class_set];
        let all = self.components(classes);
        let mut components = Vec::new();
        let mut shares = Vec::new();
        for (name, x) in composition {
            let c = all.iter().find(|c| &c.name == name).ok_or_else(|| {
                FitError::Options(format!(
                    "--composition names ore '{name}', which has no pure test here; the ores are {}",
                    self.ores.iter().map(|o| o.0.as_str()).collect::<Vec<_>>().join(", ")
                ))
            })?;
            components.push(c.clone());
            shares.push(*x);
        }
        Ok(Blend::new(components, shares)?)
    }
}

/// Runs the whole blend study on `dataset` (see the module docs).
pub fn study_blends(dataset: &Dataset, options: &BlendOptions) -> Result<BlendStudy, FitError> {
    let blend_specs: Vec<_> = dataset.spec.tests.iter().filter(|t| t.is_blend()).collect();
    if blend_specs.is_empty() {
        return Err(FitError::Dataset {
            file: dataset.dir.display().to_string(),
            message: "no blend tests: a blend test has a composition with two or more ores".into(),
        });
    }
    let mut ore_names: Vec<String> = Vec::new();
    for b in &blend_specs {
        for (ore, &x) in &b.composition {
            if x > 0.0 && !ore_names.contains(ore) {
                if !dataset
                    .spec
                    .tests
                    .iter()
                    .any(|t| t.pure_ore() == Some(ore.as_str()))
                {
                    return Err(FitError::Test {
                        file: dataset.dir.join("dataset.toml").display().to_string(),
                        test: b.id.clone(),
                        message: format!("its composition names ore '{ore}', which has no pure test to fit its S and B"),
                    });
                }
                ore_names.push(ore.clone());
            }
        }
    }
    ore_names.sort();
    let mut ores = Vec::new();
    for name in &ore_names {
        let data = FitData::from_dataset(dataset, &options.weights, Some(name))?;
        let fit = fit_dataset(&data, &options.ore_fit, None)?;
        ores.push((name.clone(), fit, data.reference.clone()));
    }
    let blend = blend_data(dataset, &options.weights, &ore_names)?;
    let objective = options.ore_fit.objective;
    let mut notes = blend.data.notes.clone();

    // The additive model: any form at all-zero parameters.
    let additive_model = InteractionModel::new(&ores, &blend, InteractionForm::Excess)?;
    let additive_problem =
        BatchProblem::new(&additive_model, &blend.data, objective).map_err(FitError::Options)?;
    let zeros = vec![0.0; additive_model.n_parameters()];
    let additive_predictions = additive_problem
        .predict(&zeros)
        .map_err(FitError::StartFailed)?;
    let n_res = crate::fit::lsq::LeastSquares::n_residuals(&additive_problem);
    let ssr_additive = sum_of_squares(&additive_problem, &zeros)?;
    let (rmse_additive_pct, additive_per_test) =
        passing_rmse_pct(&blend.data, &additive_predictions);
    let aicc_additive = aicc(ssr_additive, n_res, 0);

    let mut fits = Vec::new();
    for form in InteractionForm::ALL {
        let model = InteractionModel::new(&ores, &blend, form)?;
        let problem =
            BatchProblem::new(&model, &blend.data, objective).map_err(FitError::Options)?;
        let layout =
            ParameterLayout::new(model.parameters(&blend.data)).map_err(FitError::Options)?;
        let outcome = options
            .fitter
            .fit(&problem, &layout, &[layout.default_values()], None);
        let best = outcome.best().clone();
        let p = layout.n_free();
        let unc = uncertainty::analyse(&problem, &layout, &best, CovarianceKind::Auto).ok();
        let predictions = problem
            .predict(&best.values)
            .map_err(FitError::StartFailed)?;
        let (rmse_pct, _) = passing_rmse_pct(&blend.data, &predictions);
        let dof = n_res.saturating_sub(p).max(1);
        let NestedFTest {
            f_statistic,
            p_value,
        } = nested_f_test(ssr_additive, best.ssr, p, dof);
        let parameters = layout
            .parameters()
            .iter()
            .enumerate()
            .map(|(k, par)| InteractionParameter {
                name: par.name.clone(),
                value: best.values[k],
                stderr: unc.as_ref().and_then(|u| u.stderr[k]),
                stderr_blend_data: unc.as_ref().and_then(|u| u.stderr_own_data[k]),
                ci95: unc.as_ref().and_then(|u| u.ci95[k]),
            })
            .collect();
        let interaction = model.interaction(&best.values);
        let max_rate_effect = blend
            .blends
            .iter()
            .flat_map(|b| model.rate_factors(b, &interaction))
            .map(|f| (f - 1.0).abs())
            .fold(0.0, f64::max);
        fits.push(InteractionFit {
            form,
            max_rate_effect,
            parameters,
            ssr: best.ssr,
            rmse_pct,
            f_statistic,
            p_value,
            aicc: aicc(best.ssr, n_res, p),
            significant: p_value < SIGNIFICANCE && max_rate_effect >= MIN_RATE_EFFECT,
            converged: best.status.converged(),
            flags: unc.map(|u| u.flags).unwrap_or_default(),
            values: best.values.clone(),
            predictions,
        });
    }
    let chosen = fits
        .iter()
        .enumerate()
        .filter(|(_, f)| f.significant && f.converged)
        .min_by(|a, b| a.1.aicc.total_cmp(&b.1.aicc))
        .map(|(k, _)| k);
    if chosen.is_none() {
        notes.push(format!(
            "no interaction law improves on additivity significantly (F test at {:.0} % with at least \
             {:.0} % effect on a component's rates): the blends grind as the mass-weighted sum of \
             their ores at this noise level",
            100.0 * SIGNIFICANCE,
            100.0 * MIN_RATE_EFFECT
        ));
    }
    let mut study = BlendStudy {
        ores,
        blend,
        fits,
        chosen,
        ssr_additive,
        rmse_additive_pct,
        aicc_additive,
        additive_predictions,
        blends: Vec::new(),
        notes,
    };
    study.blends = judge_blends(&study, &additive_per_test)?;
    Ok(study)
}

fn sum_of_squares<M: ForwardModel>(
    problem: &BatchProblem<'_, M>,
    values: &[f64],
) -> Result<f64, FitError> {
    use crate::fit::lsq::LeastSquares;
    let mut ws = problem.workspace();
    let mut r = vec![0.0; problem.n_residuals()];
    problem
        .residuals(values, &mut ws, &mut r)
        .map_err(FitError::StartFailed)?;
    Ok(r.iter().map(|x| x * x).sum())
}

/// First-order top-class rates (D4) of every whole-sample target of `data` whose feed
/// class is known, when the observations are replaced by `predictions` (or kept).
fn top_rates(data: &FitData, predictions: Option<&Predictions>) -> Vec<Option<(f64, Option<f64>)>> {
    let mut d = data.clone();
    if let Some(p) = predictions {
        for (k, t) in d.tests.iter_mut().enumerate() {
            for (l, o) in t.observed.iter_mut().enumerate() {
                o.copy_from_slice(p.fractions(k, l));
            }
        }
    }
    let analysis = crate::fit::one_size::analyse(
        &d,
        crate::pbm::SizeConvention::UpperSize,
        &Default::default(),
    )
    .ok();
    d.tests
        .iter()
        .map(|t| {
            analysis
                .as_ref()
                .and_then(|a| a.first_order.iter().find(|f| f.test == t.id))
                .map(|f| (f.rate_per_min, f.rate_stderr))
        })
        .collect()
}

fn judge_blends(
    study: &BlendStudy,
    additive_rmse: &[Option<f64>],
) -> Result<Vec<BlendTestResult>, FitError> {
    let data = &study.blend.data;
    let chosen = study.chosen_predictions();
    let (_, chosen_rmse) = passing_rmse_pct(data, chosen);
    let measured = top_rates(data, None);
    let additive = top_rates(data, Some(&study.additive_predictions));
    let modelled = top_rates(data, Some(chosen));
    let interaction = study.interaction()?;
    let model = InteractionModel::new(&study.ores, &study.blend, InteractionForm::Excess)?;
    let mut out = Vec::new();
    for b in &study.blend.blends {
        let k = b.total_target;
        let composition: Vec<(String, f64)> = b
            .ores
            .iter()
            .zip(&b.shares)
            .map(|(&o, &x)| (study.ores[o].0.clone(), x))
            .collect();
        let factors = model.rate_factors(b, &interaction);
        // Time error of additivity: time for the additive blend to reach the P80 the
        // chosen model reaches at the last tested time.
        let classes = data.classes(k).clone();
        let last_time = *data.tests[k].times_min.last().expect("ground products");
        let components: Vec<BlendComponent> = b
            .ores
            .iter()
            .map(|&o| {
                let (name, fit, _) = &study.ores[o];
                BlendComponent {
                    name: name.clone(),
                    model: fit.model.ore_model(&fit.values(), &classes),
                }
            })
            .collect();
        let blend = Blend::new(components, b.shares.clone())?;
        let at_last = blend
            .predict(&interaction, &b.feeds, &[last_time])
            .map_err(|e| FitError::StartFailed(e.to_string()))?;
        let target = classes.passing_size_mm(&at_last.total[0], 0.8);
        let time_error = match target {
            Some(p80) => {
                let t_int = blend
                    .time_to_p80(&interaction, &b.feeds, p80, 10.0 * last_time)
                    .ok()
                    .flatten();
                let t_add = blend
                    .time_to_p80(
                        &crate::pbm::blend::Interaction::additive(),
                        &b.feeds,
                        p80,
                        10.0 * last_time,
                    )
                    .ok()
                    .flatten();
                match (t_int, t_add) {
                    (Some(i), Some(a)) => Some(100.0 * (a - i) / i),
                    _ => None,
                }
            }
            None => None,
        };
        let m = measured[k];
        let a = additive[k].map(|x| x.0);
        let grindability: Vec<f64> = b.ores.iter().map(|&o| model.grindability(b, o)).collect();
        let finding = describe_blend(b, &composition, m, a, &grindability, &factors);
        out.push(BlendTestResult {
            id: b.id.clone(),
            composition,
            rmse_additive_pct: additive_rmse[k].unwrap_or(f64::NAN),
            rmse_interaction_pct: chosen_rmse[k].unwrap_or(f64::NAN),
            top_rate_measured: m.map(|x| x.0),
            top_rate_stderr: m.and_then(|x| x.1),
            top_rate_additive: a,
            top_rate_interaction: modelled[k].map(|x| x.0),
            rate_factors: b
                .ores
                .iter()
                .zip(&factors)
                .map(|(&o, &f)| (study.ores[o].0.clone(), f))
                .collect(),
            additive_time_error_pct: time_error,
            finding,
        });
    }
    Ok(out)
}

/// What a blend does, in words: its top-class rate against additivity, and how the
/// fitted interaction shares the energy between its ores.
fn describe_blend(
    b: &BlendTest,
    composition: &[(String, f64)],
    measured: Option<(f64, Option<f64>)>,
    additive: Option<f64>,
    grindability: &[f64],
    factors: &[f64],
) -> String {
    let mix: Vec<String> = composition
        .iter()
        .map(|(n, x)| format!("{:.0} % {n}", 100.0 * x))
        .collect();
    let mut text = format!("{} ({})", b.id, mix.join(" + "));
    if let (Some((m, se)), Some(a)) = (measured, additive) {
        let se = se.unwrap_or(0.0);
        let diff = 100.0 * (m - a) / a;
        let fastest_alone = grindability
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        text.push_str(&if m > a + 2.0 * se {
            format!(
                ": synergistic, its feed class breaks at {m:.3} 1/min against {a:.3} 1/min if additive ({diff:+.1} %){}",
                if m > fastest_alone { ", faster than any of its ores alone" } else { "" }
            )
        } else if m < a - 2.0 * se {
            format!(": breaks slower than additive, {m:.3} against {a:.3} 1/min ({diff:+.1} %)")
        } else {
            format!(": top-class rate {m:.3} against {a:.3} 1/min if additive ({diff:+.1} %, within 2 standard errors)")
        });
    }
    let hardest =
        (0..grindability.len()).min_by(|&x, &y| grindability[x].total_cmp(&grindability[y]));
    if let Some(h) = hardest {
        if factors.iter().any(|f| (f - 1.0).abs() > 0.01) {
            let parts: Vec<String> = composition
                .iter()
                .zip(factors)
                .map(|((n, _), f)| format!("{n} x{f:.2}"))
                .collect();
            let leans = factors[h] > 1.0
                && factors
                    .iter()
                    .enumerate()
                    .all(|(k, &f)| k == h || f < factors[h]);
            text.push_str(&format!(
                ". Fitted rates relative to each ore alone: {}{}",
                parts.join(", "),
                if leans { format!(": the harder ore {} takes the larger share of the energy, the blend leans to it", composition[h].0) } else { String::new() }
            ));
        }
    }
    text
}

/// A what-if prediction for any composition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WhatIf {
    /// Composition (ore, share).
    pub composition: Vec<(String, f64)>,
    /// Sieves \[mm\].
    pub sieves_mm: Vec<f64>,
    /// Times \[min\].
    pub times_min: Vec<f64>,
    /// Class fractions per time with the chosen interaction (pan last).
    pub fractions: Vec<Vec<f64>>,
    /// The same with the additive model.
    pub fractions_additive: Vec<Vec<f64>>,
    /// P80 per time \[mm\] with the chosen interaction.
    pub p80_mm: Vec<Option<f64>>,
    /// Target P80 \[mm\].
    pub target_p80_mm: Option<f64>,
    /// Grinding time to reach the target with the chosen interaction \[min\].
    pub time_to_target_min: Option<f64>,
    /// The same with the additive model \[min\].
    pub time_to_target_additive_min: Option<f64>,
    /// For a binary blend: time to target against the share of the first ore.
    pub ratio_curve: Vec<RatioPoint>,
}

/// One point of the time-to-target curve of a binary blend.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RatioPoint {
    /// Share of the first ore of the composition [-].
    pub share: f64,
    /// Time to the target with the chosen interaction \[min\].
    pub time_interaction_min: Option<f64>,
    /// Time to the target if additive \[min\].
    pub time_additive_min: Option<f64>,
}

/// Predicts the blend `composition` fed as class `feed_class` (all feed in it) at `times`,
/// and the time to reach `target_p80_mm` if given (searched up to `max_time_min`).
pub fn what_if(
    study: &BlendStudy,
    composition: &[(String, f64)],
    feed_class: usize,
    times_min: &[f64],
    target_p80_mm: Option<f64>,
    max_time_min: f64,
) -> Result<WhatIf, FitError> {
    let blend = study.blend_of(composition)?;
    let classes = blend.classes().clone();
    if feed_class >= classes.n_sieves() {
        return Err(FitError::Options(format!(
            "feed class {feed_class} is not a class of {classes}"
        )));
    }
    let mut feed = vec![0.0; classes.n_classes()];
    feed[feed_class] = 1.0;
    let feeds = vec![feed; composition.len()];
    let interaction = study.interaction()?;
    let additive = Interaction::additive();
    let solve = |e: SolveError| FitError::StartFailed(e.to_string());
    let p = blend
        .predict(&interaction, &feeds, times_min)
        .map_err(solve)?;
    let q = blend.predict(&additive, &feeds, times_min).map_err(solve)?;
    let p80_mm = p
        .total
        .iter()
        .map(|w| classes.passing_size_mm(w, 0.8))
        .collect();
    let (mut t_int, mut t_add) = (None, None);
    let mut ratio_curve = Vec::new();
    if let Some(target) = target_p80_mm {
        t_int = blend
            .time_to_p80(&interaction, &feeds, target, max_time_min)
            .map_err(solve)?;
        t_add = blend
            .time_to_p80(&additive, &feeds, target, max_time_min)
            .map_err(solve)?;
        if composition.len() == 2 {
            for step in 0..=20 {
                let x = step as f64 / 20.0;
                let pair = vec![
                    (composition[0].0.clone(), x),
                    (composition[1].0.clone(), 1.0 - x),
                ];
                let b = study.blend_of(&pair)?;
                let ti = b
                    .time_to_p80(&interaction, &feeds, target, max_time_min)
                    .map_err(solve)?;
                let ta = b
                    .time_to_p80(&additive, &feeds, target, max_time_min)
                    .map_err(solve)?;
                ratio_curve.push(RatioPoint {
                    share: x,
                    time_interaction_min: ti,
                    time_additive_min: ta,
                });
            }
        }
    }
    Ok(WhatIf {
        composition: composition.to_vec(),
        sieves_mm: classes.sieves_mm().to_vec(),
        times_min: times_min.to_vec(),
        fractions: p.total,
        fractions_additive: q.total,
        p80_mm,
        target_p80_mm,
        time_to_target_min: t_int,
        time_to_target_additive_min: t_add,
        ratio_curve,
    })
}
