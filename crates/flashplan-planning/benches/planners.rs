//! Criterion benches: each planner on a fixed slice of the dev set (hand, as VAMP), the
//! executed-curve dense validation, and the search tree's nearest neighbour beside a plain scan. `cargo bench -p flashplan-planning`; the full latency
//! distributions come from `flashplan bench planners`.
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_planning::planners::PAPER_PLANNERS;
use flashplan_planning::space::StateSpace;
use flashplan_planning::tree::Tree;
use flashplan_planning::{plan, PlanRequest, Termination};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{CollisionChecker, QueryFile};

fn benches(c: &mut Criterion) {
    let file = QueryFile::from_json(include_str!("../../../data/queries-dev.json")).unwrap();
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper).unwrap();
    let problems: Vec<_> = file
        .queries
        .iter()
        .take(20)
        .map(|q| (CollisionChecker::new(&robot, &q.scene(file.floor_z)).unwrap(), q.q_init, q.q_goal))
        .collect();
    let mut group = c.benchmark_group("plan");
    group.sample_size(10);
    for name in PAPER_PLANNERS {
        let mut k = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                k = (k + 1) % problems.len();
                let (checker, qi, qg) = &problems[k];
                let req = PlanRequest { termination: Termination::time_limit_s(1.0), seed: k as u64, simplify: false };
                black_box(plan(name, checker, qi, qg, &req).unwrap())
            })
        });
    }
    group.finish();
    let solved: Vec<_> = problems
        .iter()
        .filter_map(|(checker, qi, qg)| {
            let r = plan("rrtconnect", checker, qi, qg, &PlanRequest::default()).unwrap();
            r.success.then(|| (checker, ExecutedCurve::through(CurveKind::Polyline, &r.path).unwrap()))
        })
        .collect();
    let mut k = 0;
    c.bench_function("executed_curve_dense_validation", |b| {
        b.iter(|| {
            k = (k + 1) % solved.len();
            black_box(solved[k].1.is_valid(solved[k].0))
        })
    });
    // Nearest neighbour in trees of the sizes hard queries reach, against the plain scan of
    // `distance_squared` over the same states (the peer: same answer, tested in tree.rs).
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 5.0 - 2.5
    };
    for size in [100, 1_000, 10_000] {
        let mut tree = Tree::with_root(std::array::from_fn(|_| uniform()));
        while tree.len() < size {
            tree.add(std::array::from_fn(|_| uniform()), 0);
        }
        let targets: Vec<_> = (0..64).map(|_| std::array::from_fn(|_| uniform())).collect::<Vec<_>>();
        let mut k = 0;
        c.bench_function(&format!("nearest/tree/{size}"), |b| {
            b.iter(|| {
                k = (k + 1) % targets.len();
                black_box(tree.nearest(black_box(&targets[k])))
            })
        });
        c.bench_function(&format!("nearest/plain_scan/{size}"), |b| {
            b.iter(|| {
                k = (k + 1) % targets.len();
                let q = black_box(&targets[k]);
                let mut best = (0, f64::INFINITY);
                for (i, s) in tree.states().iter().enumerate() {
                    let d = StateSpace::distance_squared(s, q);
                    if d < best.1 {
                        best = (i, d);
                    }
                }
                black_box(best.0)
            })
        });
    }
}

criterion_group!(planners, benches);
criterion_main!(planners);
