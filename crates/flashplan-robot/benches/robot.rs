//! Criterion benches of the robot hot paths on the Pinocchio fixture states (catcher).
//! `cargo bench -p flashplan-robot`; the peer comparison is bench/peers/pinocchio_dynamics.py.
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use flashplan_robot::dynamics::{aba, crba, rnea, DynamicsWorkspace};
use flashplan_robot::ik::{solve_ik, IkOptions};
use flashplan_robot::kinematics::{end_effector_jacobian, end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    variants: std::collections::HashMap<String, Vec<State>>,
}

#[derive(Deserialize)]
struct State {
    q: JointVector,
    qd: JointVector,
    qdd: JointVector,
    tau: JointVector,
}

fn states() -> Vec<State> {
    let text = include_str!("../../../tests/fixtures/pinocchio_dynamics.json");
    let mut f: Fixture = serde_json::from_str(text).unwrap();
    f.variants.remove("catcher").unwrap()
}

fn benches(c: &mut Criterion) {
    let model = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let states = states();
    let mut ws = DynamicsWorkspace::default();
    let mut poses = FramePoses::default();
    let mut i = 0;
    let mut next = || {
        i = (i + 1) % states.len();
        &states[i]
    };
    c.bench_function("fk", |b| {
        b.iter(|| {
            forward_kinematics(&model, black_box(&next().q), &mut poses);
            black_box(end_effector_pose(&model, &poses))
        })
    });
    c.bench_function("fk_jacobian", |b| {
        b.iter(|| {
            forward_kinematics(&model, black_box(&next().q), &mut poses);
            black_box(end_effector_jacobian(&model, &poses))
        })
    });
    c.bench_function("rnea", |b| {
        b.iter(|| {
            let s = next();
            black_box(rnea(&model, &mut ws, black_box(&s.q), &s.qd, &s.qdd))
        })
    });
    c.bench_function("crba", |b| b.iter(|| black_box(*crba(&model, &mut ws, black_box(&next().q)))));
    c.bench_function("aba", |b| {
        b.iter(|| {
            let s = next();
            black_box(aba(&model, &mut ws, black_box(&s.q), &s.qd, &s.tau).unwrap())
        })
    });
    let targets: Vec<_> = states
        .iter()
        .map(|s| {
            forward_kinematics(&model, &s.q, &mut poses);
            end_effector_pose(&model, &poses)
        })
        .collect();
    let mut k = 0;
    c.bench_function("ik", |b| {
        b.iter(|| {
            k = (k + 1) % targets.len();
            black_box(
                solve_ik(&model, &targets[k], &model.ready_configuration, &IkOptions::default(), |_| true).unwrap(),
            )
        })
    });
}

criterion_group!(robot, benches);
criterion_main!(robot);
