//! The issue-13 workload: `grindkin diagnose` of a 4-test dataset on one thread.
//!
//! The datasets are the hidden-effect generator's coarse-size-factor cases, seeds 1 and
//! 4 (`grindkin synth hidden --effect coarse_abnormal_breakage --seed N`: four mono-sized
//! feeds, eight times 0.5-30 min, sieves 3.35-0.075 mm and the pan, 2.5 % sieving noise):
//! the slowest of the five seeds the speed target was measured on. Every candidate of
//! docs/theory.md §6 is refitted at two stages, so the run is the diagnosis's full cost.
//!
//! - `forward_evaluation`: one prediction of the baseline model (four tests by Reid D3),
//!   the unit of work and the baseline of the ratios;
//! - `diagnose_seed_1`, `diagnose_seed_4`: the whole diagnosis, candidates fitted one
//!   after another (`Settings::parallel = false`).
//!
//! Target: under 2 s per diagnosis on one thread of the project's 2-core machine. The
//! machine is a shared virtual one whose wall times vary by up to a third from run to
//! run, so report the diagnoses as ratios to `forward_evaluation` of the same run.

use criterion::{criterion_group, criterion_main, Criterion};
use grindkin::diagnose::{diagnose, effect_by_identifier, DiagnoseOptions};
use grindkin::fit::{AustinModel, FitData, ForwardModel, Predictions, ScreenWeights};
use grindkin::io::atomic::Overwrite;
use grindkin::io::dataset::Dataset;
use grindkin::synth::hidden::hidden_effect_dataset;
use std::hint::black_box;
use std::time::Duration;

fn dataset(root: &std::path::Path, seed: u64) -> Dataset {
    let effect = effect_by_identifier("coarse_abnormal_breakage").expect("a registered effect");
    let dir = root.join(format!("coarse-{seed}"));
    hidden_effect_dataset(Some(effect), seed)
        .expect("the generator runs")
        .write(&dir, Overwrite::Refuse)
        .expect("a fresh temporary folder");
    Dataset::load(&dir).expect("the generator's own dataset reads back")
}

fn bench(c: &mut Criterion) {
    let root = tempfile::tempdir().expect("a temporary folder");
    let cases: Vec<(u64, Dataset)> = [1, 4]
        .into_iter()
        .map(|s| (s, dataset(root.path(), s)))
        .collect();
    let mut options = DiagnoseOptions::default();
    options.settings.parallel = false;

    let data = FitData::from_dataset(&cases[0].1, &ScreenWeights::default(), None)
        .expect("a fittable dataset");
    let model = AustinModel::default();
    let values: Vec<f64> = model.parameters(&data).iter().map(|p| p.start).collect();
    let mut ws = model.workspace(&data);
    let mut out = Predictions::for_data(&data);
    c.bench_function("forward_evaluation", |b| {
        b.iter(|| {
            model
                .predict(black_box(&values), &data, &mut ws, &mut out)
                .expect("the default start predicts")
        })
    });

    let mut group = c.benchmark_group("diagnose_4_tests");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(30));
    for (seed, d) in &cases {
        group.bench_function(format!("diagnose_seed_{seed}"), |b| {
            b.iter(|| diagnose(black_box(d), &options, None).expect("the diagnosis runs"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
