//! # Objectives: residuals between measured and predicted size distributions
//!
//! [`Objective`] says how a prediction is compared with a sieve analysis:
//!
//! - [`Objective::RelativeRetained`] (default): the weighted relative error on retained
//!   fractions of D8, `phi = sum_i w_i ((F_i - R_i) / R_i)^2`, summed over every screen of
//!   every ground product of every test (`F` measured, `R` predicted fraction retained on
//!   screen `i`). Its denominator carries a floor, `sqrt(R^2 + floor^2)`: above a few
//!   tenths of a percent of the sample this is D8 exactly; on near-empty screens, where a
//!   relative error explodes on a few hundredths of a gram, it turns into an absolute
//!   error scaled by the floor. This is the variance model of real sieving (a relative
//!   error of 2-3 % plus an absolute weighing and brushing error) and keeps a single
//!   near-empty screen from dominating. `floor = 0` is the literal D8.
//! - [`Objective::AbsolutePassing`]: the absolute error on cumulative % passing at every
//!   sieve, the other common choice.
//!
//! Whatever the objective, the RMSE of cumulative % passing ([`passing_rmse_pct`]) is
//! reported so fits compare across objectives (the thesis's 2.4 % is this number).
//! Classes above the coarsest one holding feed material never hold material and carry no
//! information; they are left out of residuals and degrees of freedom. Screens of weight
//! 0 are left out too.
//!
//! [`BatchProblem`] joins a [`ForwardModel`], the data and an objective into a
//! [`LeastSquares`] problem for [`crate::fit::lsq::Fitter`].

use crate::fit::data::FitData;
use crate::fit::lsq::{GivenSensitivity, LeastSquares};
use crate::fit::model::{ForwardModel, Predictions};
use serde::Serialize;

/// How measured and predicted distributions are compared.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Objective {
    /// D8: weighted relative error on retained fractions, denominator floored.
    RelativeRetained {
        /// Floor of the denominator [fraction of the sample], default
        /// [`Objective::DEFAULT_FLOOR`].
        floor: f64,
    },
    /// Weighted absolute error on cumulative passing [% passing].
    AbsolutePassing,
}

impl Default for Objective {
    fn default() -> Self {
        Objective::RelativeRetained {
            floor: Self::DEFAULT_FLOOR,
        }
    }
}

impl Objective {
    /// Default floor of D8's denominator: 0.5 % of the sample (2.5 g of a 500 g sample),
    /// about where a weighing and brushing error of ~0.05 g equals a 2-3 % relative error.
    pub const DEFAULT_FLOOR: f64 = 0.005;

    /// A short name for reports and JSON.
    pub fn name(&self) -> &'static str {
        match self {
            Objective::RelativeRetained { .. } => "relative_retained",
            Objective::AbsolutePassing => "absolute_passing",
        }
    }

    /// A description with the formula.
    pub fn describe(&self) -> String {
        match self {
            Objective::RelativeRetained { floor } => format!(
                "D8: sum w ((F - R) / sqrt(R^2 + floor^2))^2 x 100 % on retained fractions, \
                 floor = {floor}"
            ),
            Objective::AbsolutePassing => {
                "sum w (P_measured - P_predicted)^2 on cumulative % passing".into()
            }
        }
    }

    /// The reported objective value for a sum of squared residuals `ssr`: D8 in % for the
    /// relative objective (`100 ssr`), `ssr` in (% passing)^2 for the passing one.
    pub fn value(&self, ssr: f64) -> f64 {
        match self {
            Objective::RelativeRetained { .. } => 100.0 * ssr,
            Objective::AbsolutePassing => ssr,
        }
    }

    fn check(&self) -> Result<(), String> {
        match self {
            Objective::RelativeRetained { floor } if !(floor.is_finite() && *floor >= 0.0) => {
                Err(format!("the D8 floor {floor} must be finite and >= 0"))
            }
            _ => Ok(()),
        }
    }
}

/// One residual's place in the data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ResidualSite {
    /// Test index.
    pub test: usize,
    /// Ground-product index of the test.
    pub time: usize,
    /// Class (retained objective) or sieve (passing objective) index.
    pub screen: usize,
}

/// The residual layout of an objective on a dataset: which (test, time, screen) each
/// residual is, with its weight.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualLayout {
    /// Residual sites, in order.
    pub sites: Vec<ResidualSite>,
    /// `sqrt(weight)` of each site.
    pub root_weights: Vec<f64>,
}

impl ResidualLayout {
    /// The layout of `objective` on `data` (screens of weight 0 and classes above the
    /// feed left out).
    pub fn new(objective: &Objective, data: &FitData) -> Self {
        let mut sites = Vec::new();
        let mut root_weights = Vec::new();
        for (k, t) in data.tests.iter().enumerate() {
            let screens = match objective {
                Objective::RelativeRetained { .. } => data.classes(k).n_classes(),
                Objective::AbsolutePassing => data.classes(k).n_sieves(),
            };
            for l in 0..t.n_times() {
                for s in t.first_class..screens {
                    let w = t.weights[s];
                    if w > 0.0 {
                        sites.push(ResidualSite {
                            test: k,
                            time: l,
                            screen: s,
                        });
                        root_weights.push(w.sqrt());
                    }
                }
            }
        }
        Self {
            sites,
            root_weights,
        }
    }
}

/// Cumulative passing of sieve `s` (fraction) from class fractions: sum of classes below.
fn passing(fractions: &[f64], s: usize) -> f64 {
    fractions[s + 1..].iter().sum()
}

/// Writes the residuals of `objective` for `predictions` against `data` into `out`.
pub fn residuals_into(
    objective: &Objective,
    layout: &ResidualLayout,
    data: &FitData,
    predictions: &Predictions,
    out: &mut [f64],
) {
    for ((site, rw), o) in layout
        .sites
        .iter()
        .zip(&layout.root_weights)
        .zip(out.iter_mut())
    {
        let measured = &data.tests[site.test].observed[site.time];
        let predicted = predictions.fractions(site.test, site.time);
        *o = rw
            * match objective {
                Objective::RelativeRetained { floor } => {
                    let f = measured[site.screen];
                    let r = predicted[site.screen];
                    let den = (r * r + floor * floor).sqrt();
                    if den > 0.0 {
                        (f - r) / den
                    } else if f == r {
                        0.0
                    } else {
                        // Literal D8 on a screen predicted empty but holding material.
                        f64::INFINITY
                    }
                }
                Objective::AbsolutePassing => {
                    100.0 * (passing(measured, site.screen) - passing(predicted, site.screen))
                }
            };
    }
}

/// RMSE of cumulative % passing [%] over every sieve of nonzero weight below the feed of
/// every ground product, unweighted; and the same per test (`None` for a test with no
/// such sieve).
pub fn passing_rmse_pct(data: &FitData, predictions: &Predictions) -> (f64, Vec<Option<f64>>) {
    let mut total = (0.0, 0usize);
    let mut per_test = Vec::with_capacity(data.tests.len());
    for (k, t) in data.tests.iter().enumerate() {
        let mut acc = (0.0, 0usize);
        let n_sieves = data.classes(k).n_sieves();
        for l in 0..t.n_times() {
            let cm = data.classes(k).cumulative_passing(&t.observed[l]);
            let cp = data
                .classes(k)
                .cumulative_passing(predictions.fractions(k, l));
            for s in t.first_class..n_sieves {
                if t.weights[s] > 0.0 {
                    acc.0 += (100.0 * (cm[s] - cp[s])).powi(2);
                    acc.1 += 1;
                }
            }
        }
        total.0 += acc.0;
        total.1 += acc.1;
        per_test.push((acc.1 > 0).then(|| (acc.0 / acc.1 as f64).sqrt()));
    }
    let rmse = if total.1 > 0 {
        (total.0 / total.1 as f64).sqrt()
    } else {
        0.0
    };
    (rmse, per_test)
}

/// A forward model, data and objective as a least-squares problem.
#[derive(Debug, Clone)]
pub struct BatchProblem<'a, M: ForwardModel> {
    /// The model.
    pub model: &'a M,
    /// The data.
    pub data: &'a FitData,
    /// The objective.
    pub objective: Objective,
    /// The residual layout.
    pub layout: ResidualLayout,
}

impl<'a, M: ForwardModel> BatchProblem<'a, M> {
    /// The problem of fitting `model` to `data` under `objective`.
    pub fn new(model: &'a M, data: &'a FitData, objective: Objective) -> Result<Self, String> {
        objective.check()?;
        let layout = ResidualLayout::new(&objective, data);
        if layout.sites.is_empty() {
            return Err("no screen with nonzero weight is left to fit".into());
        }
        Ok(Self {
            model,
            data,
            objective,
            layout,
        })
    }

    /// The residuals of `model` (this problem's, or a variant of it) at `values`.
    fn residuals_of(
        &self,
        model: &M,
        values: &[f64],
        ws: &mut M::Workspace,
        predictions: &mut Predictions,
        out: &mut [f64],
    ) -> Result<(), String> {
        model
            .predict(values, self.data, ws, predictions)
            .map_err(|e| e.to_string())?;
        let n_data = self.layout.sites.len();
        residuals_into(
            &self.objective,
            &self.layout,
            self.data,
            predictions,
            &mut out[..n_data],
        );
        model.penalties(values, self.data, &mut out[n_data..]);
        Ok(())
    }

    /// Predictions at natural values `values` (all parameters).
    pub fn predict(&self, values: &[f64]) -> Result<Predictions, String> {
        let mut ws = self.model.workspace(self.data);
        let mut p = Predictions::for_data(self.data);
        self.model
            .predict(values, self.data, &mut ws, &mut p)
            .map_err(|e| e.to_string())?;
        if !p.all_finite() {
            return Err("the model predicted a non-finite fraction".into());
        }
        Ok(p)
    }
}

impl<M: ForwardModel> LeastSquares for BatchProblem<'_, M> {
    type Workspace = (M::Workspace, Predictions);

    /// The data's residuals, then the model's penalty residuals (D23).
    fn n_residuals(&self) -> usize {
        self.layout.sites.len() + self.model.n_penalties(self.data)
    }

    fn workspace(&self) -> Self::Workspace {
        (
            self.model.workspace(self.data),
            Predictions::for_data(self.data),
        )
    }

    fn residuals(
        &self,
        values: &[f64],
        workspace: &mut Self::Workspace,
        out: &mut [f64],
    ) -> Result<(), String> {
        let (ws, predictions) = workspace;
        self.residuals_of(self.model, values, ws, predictions, out)
    }

    /// One group per sieve analysis (test and time): its screens share the sample's
    /// normalisation and handling errors; each penalty residual is a group of its own.
    fn clusters(&self) -> Option<Vec<usize>> {
        let mut ids = Vec::with_capacity(self.n_residuals());
        let mut last = None;
        let mut g = 0;
        for s in &self.layout.sites {
            let key = (s.test, s.time);
            if last.is_some_and(|l| l != key) {
                g += 1;
            }
            last = Some(key);
            ids.push(g);
        }
        for _ in 0..self.model.n_penalties(self.data) {
            g += 1;
            ids.push(g);
        }
        Some(ids)
    }

    /// Central differences of the residuals over the model's given parameters
    /// ([`ForwardModel::given_parameters`]); a parameter whose perturbed model cannot be
    /// evaluated is left out (its column and covariance dropped).
    fn given_sensitivity(&self, values: &[f64]) -> Option<GivenSensitivity> {
        let given = self.model.given_parameters()?;
        let m = self.n_residuals();
        let mut columns = Vec::new();
        let mut kept = Vec::new();
        let (mut up, mut down) = (vec![0.0; m], vec![0.0; m]);
        let mut predictions = Predictions::for_data(self.data);
        let mut eval = |model: &M, out: &mut [f64]| {
            let mut ws = model.workspace(self.data);
            self.residuals_of(model, values, &mut ws, &mut predictions, out)
        };
        for (k, (plus, minus, step)) in given.perturbed.iter().enumerate() {
            if eval(plus, &mut up).is_ok() && eval(minus, &mut down).is_ok() {
                columns.push(
                    up.iter()
                        .zip(&down)
                        .map(|(a, b)| (a - b) / (2.0 * step))
                        .collect::<Vec<f64>>(),
                );
                kept.push(k);
            }
        }
        if kept.is_empty() {
            return None;
        }
        Some(GivenSensitivity {
            jacobian: nalgebra::DMatrix::from_fn(m, kept.len(), |i, c| columns[c][i]),
            covariance: nalgebra::DMatrix::from_fn(kept.len(), kept.len(), |a, b| {
                given.covariance[kept[a]][kept[b]]
            }),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::data::FitTest;
    use crate::fit::lsq::evaluate;
    use crate::fit::model::AustinModel;
    use crate::sizes::SizeClasses;

    /// One test, classes 2.36 / 1.70 / 1.18 / pan, feed in class 1, one ground product.
    fn data(weights: Vec<f64>) -> FitData {
        let c = SizeClasses::new(vec![2.36, 1.70, 1.18]).unwrap();
        let t = FitTest {
            id: "T".into(),
            class_set: 0,
            feed: vec![0.0, 1.0, 0.0, 0.0],
            feed_class: Some(1),
            times_min: vec![1.0],
            observed: vec![vec![0.0, 0.5, 0.3, 0.2]],
            weights,
            first_class: 1,
            closure: vec![1.0],
            composition: Default::default(),
        };
        FitData::new("t", vec![c], vec![t]).unwrap()
    }

    fn predictions(d: &FitData, w: [f64; 4]) -> Predictions {
        let mut p = Predictions::for_data(d);
        p.fractions_mut(0, 0).copy_from_slice(&w);
        p
    }

    #[test]
    fn layout_leaves_out_empty_classes_above_the_feed_and_dropped_screens() {
        let d = data(vec![1.0, 1.0, 0.0, 0.5]);
        let l = ResidualLayout::new(&Objective::default(), &d);
        let screens: Vec<usize> = l.sites.iter().map(|s| s.screen).collect();
        assert_eq!(screens, vec![1, 3]);
        assert!((l.root_weights[1] - 0.5f64.sqrt()).abs() < 1e-15);
        let l = ResidualLayout::new(&Objective::AbsolutePassing, &d);
        assert_eq!(
            l.sites.iter().map(|s| s.screen).collect::<Vec<_>>(),
            vec![1]
        );
    }

    #[test]
    fn d8_with_and_without_its_floor() {
        let d = data(vec![1.0; 4]);
        let p = predictions(&d, [0.0, 0.4, 0.35, 0.25]);
        let literal = Objective::RelativeRetained { floor: 0.0 };
        let l = ResidualLayout::new(&literal, &d);
        let mut r = vec![0.0; l.sites.len()];
        residuals_into(&literal, &l, &d, &p, &mut r);
        assert!((r[0] - 0.1 / 0.4).abs() < 1e-15);
        assert!((r[1] - (-0.05 / 0.35)).abs() < 1e-15);
        // A floor far above the fractions turns D8 into an absolute error / floor.
        let floored = Objective::RelativeRetained { floor: 10.0 };
        residuals_into(&floored, &l, &d, &p, &mut r);
        assert!((r[0] - 0.1 / (0.16f64 + 100.0).sqrt()).abs() < 1e-15);
        // Passing: sieve 1.70 passes 0.5 measured, 0.6 predicted.
        let pass = Objective::AbsolutePassing;
        let lp = ResidualLayout::new(&pass, &d);
        let mut rp = vec![0.0; lp.sites.len()];
        residuals_into(&pass, &lp, &d, &p, &mut rp);
        assert!((rp[0] - 100.0 * (0.5 - 0.6)).abs() < 1e-12);
        assert!((rp[1] - 100.0 * (0.2 - 0.25)).abs() < 1e-12);
        assert_eq!(
            passing_rmse_pct(&d, &predictions(&d, [0.0, 0.5, 0.3, 0.2])).0,
            0.0
        );
    }

    #[test]
    fn the_literal_d8_on_an_empty_prediction_is_an_error_not_a_nan() {
        // The power law with a = 0 predicts no breakage at all: screens holding material
        // are predicted empty, where (F - R)/R is infinite.
        let d = data(vec![1.0; 4]);
        let model = AustinModel {
            selection: crate::fit::model::SelectionForm::PowerLaw,
            ..AustinModel::default()
        };
        let problem =
            BatchProblem::new(&model, &d, Objective::RelativeRetained { floor: 0.0 }).unwrap();
        let mut ws = problem.workspace();
        let mut r = vec![0.0; problem.n_residuals()];
        let e = evaluate(&problem, &[0.0, 1.0, 0.6, 0.9, 4.0, 0.0], &mut ws, &mut r).unwrap_err();
        assert!(e.contains("inf"), "{e}");
        assert!(
            BatchProblem::new(&model, &d, Objective::RelativeRetained { floor: -1.0 }).is_err()
        );
    }
}
