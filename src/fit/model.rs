//! # Parametrised forward models of batch grinding tests
//!
//! A [`ForwardModel`] is the "problem" side of a fit, in argmin's sense: it describes its
//! parameters ([`Parameter`]: names, units, bounds, transforms, starts, which are fixed)
//! and, given natural parameter values, predicts the class fractions of every ground
//! product of every test of a [`FitData`]. It knows nothing about objectives, weights or
//! solvers: [`crate::fit::objective`] turns predictions and data into residuals and
//! [`crate::fit::lsq`] minimises them, so a new model (blend interaction, fines
//! cushioning, a two-population strength distribution, chipping) plugs into the same
//! fitter, objective and uncertainty code by implementing this trait. Models whose rates
//! depend on time or state predict with [`crate::pbm::integrate`]; linear ones with the
//! exact solver ([`crate::pbm::BatchGrinding`], Reid D3 with a matrix-exponential
//! fallback).
//!
//! [`AustinModel`] is the standard model: D1 with Austin's selection function D5 (or its
//! pure power law) and breakage function D6 (normalisable, or with delta).

use crate::error::{ModelError, SolveError};
use crate::fit::data::FitData;
use crate::fit::params::{Parameter, Transform};
use crate::fit::uncertainty::{Flag, FlagKind};
use crate::pbm::batch::{BatchGrinding, ExactMethod, ReidSolution};
use crate::pbm::breakage::{AustinBreakage, BreakageFunction};
use crate::pbm::model::OreModel;
use crate::pbm::selection::{AustinSelection, SelectionFunction, SizeConvention};
use crate::sizes::SizeClasses;

/// Predicted class fractions for every ground product of every test of a [`FitData`],
/// laid out like the data (test by test, time by time, classes pan last).
#[derive(Debug, Clone, PartialEq)]
pub struct Predictions {
    per_test: Vec<Vec<f64>>,
    n_classes: Vec<usize>,
}

impl Predictions {
    /// Zeroed predictions shaped like `data`.
    pub fn for_data(data: &FitData) -> Self {
        let n_classes: Vec<usize> = (0..data.tests.len())
            .map(|k| data.classes(k).n_classes())
            .collect();
        let per_test = data
            .tests
            .iter()
            .zip(&n_classes)
            .map(|(t, &n)| vec![0.0; n * t.n_times()])
            .collect();
        Self {
            per_test,
            n_classes,
        }
    }

    /// Predicted class fractions of test `test` at its `time`-th ground product.
    pub fn fractions(&self, test: usize, time: usize) -> &[f64] {
        let n = self.n_classes[test];
        &self.per_test[test][time * n..(time + 1) * n]
    }

    /// Mutable slot for test `test` at its `time`-th ground product.
    pub fn fractions_mut(&mut self, test: usize, time: usize) -> &mut [f64] {
        let n = self.n_classes[test];
        &mut self.per_test[test][time * n..(time + 1) * n]
    }

    /// Whether every prediction is a finite number.
    pub fn all_finite(&self) -> bool {
        self.per_test.iter().flatten().all(|v| v.is_finite())
    }
}

/// A parametrised model of batch grinding tests (see the module docs).
///
/// `values` passed to the methods are natural values of all parameters (fixed ones
/// included) in the order of [`ForwardModel::parameters`].
pub trait ForwardModel: Sync {
    /// Scratch space reused across evaluations (one per thread).
    type Workspace: Send;

    /// A one-line description for reports (e.g. "D1 + D5 (full) + D6 (normalisable)").
    fn describe(&self) -> String;

    /// The parameters, in the order of the value vectors.
    fn parameters(&self, data: &FitData) -> Vec<Parameter>;

    /// A fresh workspace for `data`.
    fn workspace(&self, data: &FitData) -> Self::Workspace;

    /// Predicts every ground product of `data` into `out`. An invalid parameter
    /// combination (e.g. some `Phi_j` outside [0, 1]) is an error, never NaN.
    fn predict(
        &self,
        values: &[f64],
        data: &FitData,
        workspace: &mut Self::Workspace,
        out: &mut Predictions,
    ) -> Result<(), SolveError>;

    /// Model-specific identifiability warnings at `values` (e.g. the D5 maximum outside
    /// the sizes the data cover). Generic ones (correlations, singular Jacobian) are
    /// added by [`crate::fit::uncertainty`].
    fn identifiability(&self, _values: &[f64], _data: &FitData) -> Vec<Flag> {
        Vec::new()
    }
}

/// Which form of D5 is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SelectionForm {
    /// `S = a x^alpha`: normal breakage only.
    PowerLaw,
    /// The full D5 with its coarse-size maximum (`mu`, `Lambda`).
    #[default]
    Full,
}

/// D1 with Austin's D5 selection and D6 breakage functions.
///
/// Parameters, in order: `a` [1/min], `alpha` [-], then for [`SelectionForm::Full`] `mu`
/// [mm] and `lambda` [-], then `phi` [-], `gamma` [-], `beta` [-], `delta` [-] (`delta`
/// fixed at 0 unless `fit_delta`). Bounds: `a, alpha, lambda, gamma, beta > 0` (log),
/// `0 < phi < 1` (logistic), `mu` inside a decade of the sieve range (log-logistic),
/// `|delta| < 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AustinModel {
    /// D5 form.
    pub selection: SelectionForm,
    /// Which size represents a class in D5.
    pub convention: SizeConvention,
    /// Fit the non-normalisability `delta` of D6 (otherwise fixed at 0).
    pub fit_delta: bool,
}

impl Default for AustinModel {
    fn default() -> Self {
        Self {
            selection: SelectionForm::Full,
            convention: SizeConvention::UpperSize,
            fit_delta: false,
        }
    }
}

/// Per class set: the test indices, a Reid workspace.
#[derive(Debug, Clone)]
pub struct AustinWorkspace {
    sets: Vec<(Vec<usize>, ReidSolution)>,
}

impl AustinModel {
    /// Number of selection parameters (2 or 4).
    pub fn n_selection(&self) -> usize {
        match self.selection {
            SelectionForm::PowerLaw => 2,
            SelectionForm::Full => 4,
        }
    }

    /// The D5 function of natural values `values`.
    pub fn selection_params(&self, values: &[f64]) -> AustinSelection {
        match self.selection {
            SelectionForm::PowerLaw => AustinSelection::power_law(values[0], values[1]),
            SelectionForm::Full => {
                AustinSelection::with_maximum(values[0], values[1], values[2], values[3])
            }
        }
    }

    /// The D6 function of natural values `values`.
    pub fn breakage_params(&self, values: &[f64]) -> AustinBreakage {
        let s = self.n_selection();
        AustinBreakage {
            phi: values[s],
            gamma: values[s + 1],
            beta: values[s + 2],
            delta: values[s + 3],
        }
    }

    /// The ore model of natural values `values` on `classes` (for `params.toml`).
    pub fn ore_model(&self, values: &[f64], classes: &SizeClasses) -> OreModel {
        OreModel {
            classes: classes.clone(),
            selection: SelectionFunction::Austin {
                params: self.selection_params(values),
                convention: self.convention,
            },
            breakage: BreakageFunction::Austin(self.breakage_params(values)),
        }
    }

    /// Selection rates [1/min] on `classes` (pan last, 0).
    pub fn rates(&self, values: &[f64], classes: &SizeClasses) -> Result<Vec<f64>, ModelError> {
        SelectionFunction::Austin {
            params: self.selection_params(values),
            convention: self.convention,
        }
        .rates(classes)
    }

    /// The batch model on `classes`, with `Phi_j` referred to the coarsest sieve of
    /// `reference` (so tests sieved on different series share one meaning of `phi`).
    pub fn batch(
        &self,
        values: &[f64],
        classes: &SizeClasses,
        reference: &SizeClasses,
    ) -> Result<BatchGrinding, ModelError> {
        let rates = self.rates(values, classes)?;
        let mut b = self.breakage_params(values);
        if b.delta != 0.0 {
            // Phi (s_j / s_ref)^-delta = [Phi (s_1 / s_ref)^-delta] (s_j / s_1)^-delta.
            b.phi *= (classes.sieves_mm()[0] / reference.sieves_mm()[0]).powf(-b.delta);
        }
        BatchGrinding::new(rates, b.matrix(classes)?)
    }

    /// The size [mm] representing class `k` in D5 under this model's convention.
    pub fn class_size_mm(&self, classes: &SizeClasses, k: usize) -> f64 {
        self.convention.size_mm(classes, k)
    }
}

impl ForwardModel for AustinModel {
    type Workspace = AustinWorkspace;

    fn describe(&self) -> String {
        format!(
            "D1 solved exactly (Reid D3), selection D5 {} at the {}, breakage D6 {}",
            match self.selection {
                SelectionForm::PowerLaw => "pure power law",
                SelectionForm::Full => "with its coarse-size maximum",
            },
            self.convention.describe(),
            if self.fit_delta {
                "non-normalisable (delta fitted)"
            } else {
                "normalisable (delta = 0)"
            }
        )
    }

    fn parameters(&self, data: &FitData) -> Vec<Parameter> {
        let sieves = data.reference.sieves_mm();
        let top = data.reference.top_mm();
        let finest = sieves[sieves.len() - 1];
        let mut p = vec![
            Parameter::new(
                "a",
                "1/min",
                "selection rate at 1 mm in the normal region (D5)",
                Transform::Log,
                1.0,
                (0.2, 4.0),
            ),
            Parameter::new(
                "alpha",
                "-",
                "size exponent of the selection function in the normal region (D5)",
                Transform::Log,
                1.0,
                (0.5, 1.6),
            ),
        ];
        if self.selection == SelectionForm::Full {
            p.push(Parameter::new(
                "mu",
                "mm",
                "size where the coarse-size correction of D5 halves the rate",
                Transform::LogLogistic {
                    lo: finest / 10.0,
                    hi: 10.0 * top,
                },
                top / 2.0,
                (top / 4.0, top),
            ));
            p.push(Parameter::new(
                "lambda",
                "-",
                "how fast rates fall above the D5 maximum (D5 Lambda)",
                Transform::Log,
                3.0,
                (1.5, 5.0),
            ));
        }
        p.push(Parameter::new(
            "phi",
            "-",
            "fraction of the progeny in the fine (gamma) branch of D6",
            Transform::Logistic { lo: 0.0, hi: 1.0 },
            0.6,
            (0.3, 0.9),
        ));
        p.push(Parameter::new(
            "gamma",
            "-",
            "exponent of the fine branch of D6",
            Transform::Log,
            0.9,
            (0.5, 1.5),
        ));
        p.push(Parameter::new(
            "beta",
            "-",
            "exponent of the coarse branch of D6",
            Transform::Log,
            4.0,
            (2.5, 7.0),
        ));
        let delta = Parameter::new(
            "delta",
            "-",
            "non-normalisability of D6: Phi_j = Phi (s_j/s_1)^-delta",
            Transform::Logistic { lo: -1.0, hi: 1.0 },
            0.0,
            (-0.15, 0.15),
        );
        p.push(if self.fit_delta {
            delta
        } else {
            delta.fixed_at(0.0)
        });
        p
    }

    fn workspace(&self, data: &FitData) -> AustinWorkspace {
        AustinWorkspace {
            sets: data
                .class_sets
                .iter()
                .enumerate()
                .map(|(c, classes)| {
                    let tests = (0..data.tests.len())
                        .filter(|&k| data.tests[k].class_set == c)
                        .collect();
                    (tests, ReidSolution::zeros(classes.n_classes()))
                })
                .collect(),
        }
    }

    fn predict(
        &self,
        values: &[f64],
        data: &FitData,
        workspace: &mut AustinWorkspace,
        out: &mut Predictions,
    ) -> Result<(), SolveError> {
        for (classes, (tests, reid)) in data.class_sets.iter().zip(workspace.sets.iter_mut()) {
            let batch = self.batch(values, classes, &data.reference)?;
            for &k in tests.iter() {
                let t = &data.tests[k];
                if batch.method() == ExactMethod::Reid {
                    batch.reid_into(&t.feed, reid);
                    for (l, &time) in t.times_min.iter().enumerate() {
                        reid.evaluate(time, out.fractions_mut(k, l));
                    }
                } else {
                    let w = batch.solve(&t.feed, &t.times_min)?;
                    for (l, w) in w.iter().enumerate() {
                        out.fractions_mut(k, l).copy_from_slice(w);
                    }
                }
            }
        }
        Ok(())
    }

    fn identifiability(&self, values: &[f64], data: &FitData) -> Vec<Flag> {
        let mut flags = Vec::new();
        if self.selection == SelectionForm::Full {
            let s = self.selection_params(values);
            // The coarsest class that ever holds material: rates above it are never seen.
            let coarsest = (0..data.tests.len())
                .map(|k| self.class_size_mm(data.classes(k), data.tests[k].first_class))
                .fold(0.0, f64::max);
            match s.peak_size_mm() {
                Some(xm) if xm <= coarsest => {}
                peak => flags.push(Flag {
                    parameters: vec!["mu".into(), "lambda".into()],
                    kind: FlagKind::NoRateMaximum,
                    message: match peak {
                        Some(xm) => format!(
                            "the fitted D5 maximum ({xm:.3} mm) lies above the coarsest class \
                             holding material ({coarsest:.3} mm): no class shows the rate \
                             maximum, so mu and lambda are not identified by these data (fit \
                             the pure power law with --selection power-law, or fix them)"
                        ),
                        None => format!(
                            "lambda ({:.3}) <= alpha ({:.3}): the fitted D5 curve has no \
                             maximum, so mu and lambda are not identified (fit the pure power \
                             law with --selection power-law, or fix them)",
                            values[3], values[1]
                        ),
                    },
                }),
            }
        }
        flags
    }
}
