//! Criterion bench: the shipped model's forward for one query, three queries one after the
//! other, and the same three as one batch (a goal set's best goals in the verified planner).
//! `cargo bench -p flashplan-learned`.
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use flashplan_learned::hot::RawOutput;
use flashplan_learned::planner::encode_query;
use flashplan_learned::ModelSource;
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{CollisionChecker, QueryFile};

fn benches(c: &mut Criterion) {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let (net, card) = ModelSource::Embedded.load_hot().unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/queries-dev.json");
    let file = QueryFile::from_path(std::path::Path::new(path)).unwrap();
    let inputs: Vec<(Vec<f32>, Vec<f32>)> = file
        .queries
        .iter()
        .take(3)
        .map(|q| {
            let checker = CollisionChecker::new(&robot, &q.scene(file.floor_z)).unwrap();
            let mut grid = vec![0.0f32; card.network.grid_len()];
            let mut probe = vec![0.0f32; net.probe_len()];
            let ctx = encode_query(&robot, &card.network, &checker, &q.q_init, &q.q_goal, (&mut grid, &mut probe));
            (ctx.unwrap().as_flattened().to_vec(), grid)
        })
        .collect();
    let mut ws = net.workspace();
    let mut out = RawOutput::new();
    c.bench_function("forward_one_query", |b| {
        b.iter(|| net.forward_before_detours(black_box(&inputs[0].0), &inputs[0].1, &mut ws, &mut out))
    });
    c.bench_function("forward_three_queries_in_turn", |b| {
        b.iter(|| {
            for (ctx, grid) in &inputs {
                net.forward_before_detours(black_box(ctx), grid, &mut ws, &mut out);
            }
        })
    });
    let batch: Vec<(&[f32], &[f32])> = inputs.iter().map(|(c, g)| (c.as_slice(), g.as_slice())).collect();
    let mut wss = vec![net.workspace(); 3];
    let mut outs = vec![RawOutput::new(); 3];
    c.bench_function("forward_three_queries_batched", |b| {
        b.iter(|| net.forward_batch_before_detours(black_box(&batch), &mut wss, &mut outs))
    });
}

criterion_group!(forward, benches);
criterion_main!(forward);
