//! The issue-3 workload: back-calculation of D5 and D6 from a 4-test x 9-time x 14-class
//! dataset (four mono-sized feeds, the thesis's times 0.5-30 min, sieves 4.75-0.075 mm
//! and the pan), synthetic with 2.5 % sieving noise.
//!
//! - `forward_evaluation`: one evaluation of the objective (36 PSDs by Reid D3 + the D8
//!   residuals): the unit of work, and the baseline of the ratios.
//! - `backcalc_serial`: the full multi-start back-calculation with uncertainty, one thread.
//! - `backcalc`: the same with the starts in parallel (what `grindkin fit` runs).
//! - `backcalc_global_nelder_mead`, `backcalc_global_pso`: `backcalc` with the global
//!   search phase (`grindkin fit --global nelder-mead|pso`, `fit::GlobalSearch`) before
//!   the multi-start LM; their ratio to `backcalc` is what the global phase costs.
//! - `one_size`: the one-size-fraction method (D4 + D7 + D5/D6 regressions) on the same
//!   data, plus its evaluation on every distribution.
//! - `backcalc_naive_solver`: the serial back-calculation with a forward model that
//!   rebuilds D5/D6 with powers and solves through `BatchGrinding::solve` (the prediction
//!   path, which switches to the matrix exponential at a Reid amplification of 1e3): what
//!   the fit costs without the fit-specific evaluation of `AustinModel`.
//! - `free_form`, `free_form_per_feed`: `grindkin fit --selection free` (the D5 fit, then
//!   the free-form rates of D23 at seven roughness weights, each cross-validated over the
//!   nine times, then the final fit with uncertainty), and the same with a D6 per feed
//!   class (`--breakage per-feed`): the ratio to `backcalc` is what the free form costs.
//!
//! Target: `backcalc` under 50 ms on the project's 2-core machine. Report the times as
//! ratios to `forward_evaluation` measured in the same run, since the machine is shared.

use criterion::{criterion_group, criterion_main, Criterion};
use grindkin::error::SolveError;
use grindkin::fit::uncertainty::{analyse, CovarianceKind};
use grindkin::fit::{
    fit_dataset, AustinModel, BatchProblem, FitData, FitOptions, Fitter, ForwardModel,
    GlobalSearch, LeastSquares, Method, Objective, Parameter, ParameterLayout, Predictions,
    SelectionChoice,
};
use grindkin::sizes::{sqrt2_series, SizeClasses};
use grindkin::synth::study::SyntheticStudy;
use grindkin::synth::SievingNoise;
use std::hint::black_box;
use std::time::Duration;

fn data() -> FitData {
    let study = SyntheticStudy {
        classes: SizeClasses::new(sqrt2_series(4.75, 0.075)).unwrap(),
        feed_classes: vec![1, 2, 3, 4],
        times_min: SyntheticStudy::THESIS_TIMES_MIN.to_vec(),
        purity: 0.97,
        model: AustinModel::default(),
        truth: vec![0.8, 1.1, 3.0, 3.0, 0.6, 0.9, 4.5, 0.0],
        noise: SievingNoise::default(),
    };
    let data = study.generate(7).unwrap();
    assert_eq!(data.tests.len(), 4);
    assert!(data.tests.iter().all(|t| t.n_times() == 9));
    assert_eq!(data.class_sets[0].n_classes(), 14);
    data
}

/// D5/D6 rebuilt with powers and solved by the prediction path, for comparison.
struct NaiveAustin(AustinModel);

impl ForwardModel for NaiveAustin {
    type Workspace = ();
    fn describe(&self) -> String {
        "naive".into()
    }
    fn parameters(&self, data: &FitData) -> Vec<Parameter> {
        self.0.parameters(data)
    }
    fn workspace(&self, _: &FitData) {}
    fn predict(
        &self,
        values: &[f64],
        data: &FitData,
        _: &mut (),
        out: &mut Predictions,
    ) -> Result<(), SolveError> {
        for (k, t) in data.tests.iter().enumerate() {
            let batch = self.0.batch(values, data.classes(k), &data.reference)?;
            for (l, w) in batch.solve(&t.feed, &t.times_min)?.iter().enumerate() {
                out.fractions_mut(k, l).copy_from_slice(w);
            }
        }
        Ok(())
    }
}

fn bench(c: &mut Criterion) {
    let data = data();
    let mut group = c.benchmark_group("fit_4_tests_9_times_14_classes");
    group.measurement_time(Duration::from_secs(8));

    let model = AustinModel::default();
    let problem = BatchProblem::new(&model, &data, Objective::default()).unwrap();
    let values = vec![0.8, 1.1, 3.0, 3.0, 0.6, 0.9, 4.5, 0.0];
    let mut ws = problem.workspace();
    let mut r = vec![0.0; problem.n_residuals()];
    group.bench_function("forward_evaluation", |b| {
        b.iter(|| {
            problem
                .residuals(black_box(&values), &mut ws, &mut r)
                .unwrap();
            black_box(r[0])
        })
    });

    let options = FitOptions {
        selection: SelectionChoice::Full,
        ..FitOptions::default()
    };
    let serial = FitOptions {
        fitter: Fitter {
            parallel: false,
            ..Fitter::default()
        },
        ..options.clone()
    };
    group.sample_size(30);
    group.bench_function("backcalc_serial", |b| {
        b.iter(|| black_box(fit_dataset(&data, &serial, None).unwrap().ssr))
    });
    group.bench_function("backcalc", |b| {
        b.iter(|| black_box(fit_dataset(&data, &options, None).unwrap().ssr))
    });
    for (name, global) in [
        ("backcalc_global_nelder_mead", GlobalSearch::nelder_mead()),
        ("backcalc_global_pso", GlobalSearch::particle_swarm()),
    ] {
        let with_global = FitOptions {
            global,
            ..options.clone()
        };
        group.bench_function(name, |b| {
            b.iter(|| black_box(fit_dataset(&data, &with_global, None).unwrap().ssr))
        });
    }
    let free = FitOptions {
        selection: SelectionChoice::Free,
        ..options.clone()
    };
    group.sample_size(10);
    group.bench_function("free_form", |b| {
        b.iter(|| black_box(fit_dataset(&data, &free, None).unwrap().ssr))
    });
    let per_feed = FitOptions {
        per_feed_breakage: true,
        ..free
    };
    group.bench_function("free_form_per_feed", |b| {
        b.iter(|| black_box(fit_dataset(&data, &per_feed, None).unwrap().ssr))
    });
    group.sample_size(30);
    let one = FitOptions {
        method: Method::OneSize,
        ..options
    };
    group.bench_function("one_size", |b| {
        b.iter(|| black_box(fit_dataset(&data, &one, None).unwrap().ssr))
    });
    let naive = NaiveAustin(model);
    let naive_problem = BatchProblem::new(&naive, &data, Objective::default()).unwrap();
    let layout = ParameterLayout::new(naive.parameters(&data)).unwrap();
    let serial_fitter = Fitter {
        parallel: false,
        ..Fitter::default()
    };
    group.sample_size(10);
    group.bench_function("backcalc_naive_solver", |b| {
        b.iter(|| {
            let out = serial_fitter.fit(&naive_problem, &layout, &[], None);
            let u = analyse(&naive_problem, &layout, out.best(), CovarianceKind::Auto).unwrap();
            black_box((out.best().ssr, u.dof))
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
