//! Criterion bench: time scaling of one executed curve (K = 200 samples, closed form), and the
//! paper's binary search on the same samples. `cargo bench -p flashplan-control`.
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use flashplan_control::timing::{time_scale, time_scale_bisection, TimingSamples, DEFAULT_SAMPLES};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_robot::dynamics::DynamicsWorkspace;
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};

fn benches(c: &mut Criterion) {
    let m = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let path = [
        [-1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8],
        [0.4, 0.6, -0.5, -2.2, 0.3, 2.4, 1.0],
        [1.2, -0.2, 0.4, -1.2, 0.5, 1.6, -0.3],
    ];
    let curve = ExecutedCurve::through(CurveKind::Spline, &path).unwrap();
    let mut ws = DynamicsWorkspace::default();
    c.bench_function("time_scale_exact_k200", |b| {
        b.iter(|| black_box(time_scale(&m, black_box(&curve), 1.0, &mut ws).unwrap()))
    });
    let samples = TimingSamples::new(&m, &curve, DEFAULT_SAMPLES, &mut ws).unwrap();
    c.bench_function("time_scale_bisection_on_samples", |b| {
        b.iter(|| black_box(time_scale_bisection(black_box(&samples), &m, 1.0, 1e-6).unwrap()))
    });
}

criterion_group!(timing, benches);
criterion_main!(timing);
