//! Criterion benches of is_valid and is_motion_valid on the public dev set (hand, as VAMP).
//! `cargo bench -p flashplan-scene`; per-configuration distributions: `flashplan bench collision`.
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{CollisionChecker, QueryFile};

fn benches(c: &mut Criterion) {
    let file = QueryFile::from_json(include_str!("../../../data/queries-dev.json")).unwrap();
    for ee in [EndEffector::Hand, EndEffector::Catcher] {
        let model = RobotModel::panda(ee, LimitProfile::Paper).unwrap();
        let checkers: Vec<(CollisionChecker, JointVector, JointVector)> = file
            .queries
            .iter()
            .map(|q| (CollisionChecker::new(&model, &q.scene(file.floor_z)).unwrap(), q.q_init, q.q_goal))
            .collect();
        let mut i = 0;
        c.bench_function(&format!("is_valid/{ee}"), |b| {
            b.iter(|| {
                i = (i + 1) % (2 * checkers.len());
                let (ch, a, g) = &checkers[i / 2];
                black_box(ch.is_valid(black_box(if i % 2 == 0 { a } else { g })))
            })
        });
        let mut i = 0;
        c.bench_function(&format!("is_motion_valid/{ee}"), |b| {
            b.iter(|| {
                i = (i + 1) % checkers.len();
                let (ch, a, g) = &checkers[i];
                black_box(ch.is_motion_valid(black_box(a), black_box(g)))
            })
        });
    }
}

criterion_group!(collision, benches);
criterion_main!(collision);
