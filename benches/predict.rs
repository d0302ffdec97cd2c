//! `predict` workload of the PBM core: 14 size classes x 10 grinding times.
//!
//! - `reid_solve_into`: the fitter's inner loop: Reid coefficients for one feed plus the
//!   10 PSDs, into reused buffers (the model is built once).
//! - `reid_evaluate_only`: the 10 PSDs from existing coefficients (n exponentials and
//!   n^2/2 multiply-adds each: the floor of the method).
//! - `build_and_solve`: everything `grindkin predict` computes: selection rates, the
//!   validated breakage matrix, Reid, 10 PSDs.
//! - `matrix_exponential`: the robust path on the same case, the baseline of the ratios.
//! - `triangular_kernels/*`: the kernels of that path on the same system matrix: one
//!   triangular product, one product with a vector, one `exp(A 0.5 min)`, and the states
//!   at the 10 times from it ([`grindkin::pbm::expm`]).

use criterion::{criterion_group, criterion_main, Criterion};
use grindkin::pbm::expm;
use grindkin::pbm::{
    AustinBreakage, AustinSelection, BatchGrinding, BatchWorkspace, BreakageFunction, ExactMethod,
    SelectionFunction, SizeConvention,
};
use grindkin::sizes::{sqrt2_series, SizeClasses};
use std::hint::black_box;

fn setup() -> (
    SizeClasses,
    SelectionFunction,
    BreakageFunction,
    Vec<f64>,
    Vec<f64>,
) {
    let classes = SizeClasses::new(sqrt2_series(4.75, 0.075)).unwrap();
    assert_eq!(classes.n_classes(), 14);
    let selection = SelectionFunction::Austin {
        params: AustinSelection::with_maximum(0.9, 1.1, 2.5, 3.0),
        convention: SizeConvention::UpperSize,
    };
    let breakage = BreakageFunction::Austin(AustinBreakage::normalisable(0.8, 0.9, 5.1));
    let mut feed = vec![0.0; classes.n_classes()];
    feed[1] = 0.97;
    feed[2] = 0.03;
    let times = vec![0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0];
    (classes, selection, breakage, feed, times)
}

fn bench(c: &mut Criterion) {
    let (classes, selection, breakage, feed, times) = setup();
    let model = BatchGrinding::from_functions(&classes, &selection, &breakage).unwrap();
    assert_eq!(model.method_for(&feed), ExactMethod::Reid);
    let n = classes.n_classes();
    let mut group = c.benchmark_group("predict_14_classes_10_times");
    let mut ws = BatchWorkspace::new(n);
    let mut out = vec![0.0; n * times.len()];
    group.bench_function("reid_solve_into", |b| {
        b.iter(|| {
            model
                .solve_into(black_box(&feed), black_box(&times), &mut ws, &mut out)
                .unwrap()
        })
    });
    let mut reid = model.reid(&feed);
    let mut w = vec![0.0; n];
    group.bench_function("reid_evaluate_only", |b| {
        b.iter(|| {
            for &t in &times {
                reid.evaluate(black_box(t), &mut w);
            }
            black_box(&w);
        })
    });
    group.bench_function("build_and_solve", |b| {
        b.iter(|| {
            let m =
                BatchGrinding::from_functions(black_box(&classes), &selection, &breakage).unwrap();
            m.solve(black_box(&feed), &times).unwrap()
        })
    });
    group.bench_function("matrix_exponential", |b| {
        b.iter(|| {
            model
                .solve_with(ExactMethod::MatrixExponential, black_box(&feed), &times)
                .unwrap()
        })
    });
    group.finish();

    let a = model.system_matrix_row_major();
    let mut kernels = c.benchmark_group("triangular_kernels_14_classes");
    let mut product = vec![0.0; n * n];
    kernels.bench_function("product", |b| {
        b.iter(|| expm::lower_triangular_product(black_box(&a), &a, n, &mut product))
    });
    let mut y = vec![0.0; n];
    kernels.bench_function("apply", |b| {
        b.iter(|| expm::lower_triangular_apply(black_box(&a), n, &feed, &mut y))
    });
    let (mut e, mut scratch) = (vec![0.0; n * n], Vec::new());
    kernels.bench_function("exponential_half_minute", |b| {
        b.iter(|| expm::lower_triangular_exponential(black_box(&a), n, 0.5, &mut e, &mut scratch))
    });
    kernels.bench_function("stepped_states_10_times", |b| {
        b.iter(|| {
            expm::StepExponentials::default().states(black_box(&a), n, &feed, &times, &mut out)
        })
    });
    kernels.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
