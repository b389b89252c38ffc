//! The hot runtime's batched forward (a goal set's queries at once) against its single forward.
use flashplan_learned::hot::RawOutput;
use flashplan_learned::planner::encode_query;
use flashplan_learned::ModelSource;
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::{CollisionChecker, QueryFile};

fn close(a: &[f32], b: &[f32], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= 1e-4 * (1.0 + x.abs()), "{what}[{i}]: batched {x} vs single {y}");
    }
}

#[test]
fn the_batched_forward_equals_one_forward_per_query() {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let (net, card) = ModelSource::Embedded.load_hot().unwrap();
    let file =
        QueryFile::from_path(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/queries-dev.json")))
            .unwrap();
    // Real encoded queries (the ReLU zeros the dense layers skip differ between them), in
    // batches of 1, 2 and 3.
    let mut inputs = Vec::new();
    for q in file.queries.iter().take(3) {
        let checker = CollisionChecker::new(&robot, &q.scene(file.floor_z)).unwrap();
        let mut grid = vec![0.0f32; card.network.grid_len()];
        let mut probe = vec![0.0f32; net.probe_len()];
        let context =
            encode_query(&robot, &card.network, &checker, &q.q_init, &q.q_goal, (&mut grid, &mut probe)).unwrap();
        inputs.push((context.as_flattened().to_vec(), grid));
    }
    let mut ws = net.workspace();
    let single: Vec<RawOutput> = inputs
        .iter()
        .map(|(c, g)| {
            let mut out = RawOutput::new();
            net.forward_before_detours(c, g, &mut ws, &mut out);
            out
        })
        .collect();
    assert_ne!(single[0].feasibility_logit, single[1].feasibility_logit, "distinct queries");
    for b in 1..=3 {
        let batch: Vec<(&[f32], &[f32])> = inputs[..b].iter().map(|(c, g)| (c.as_slice(), g.as_slice())).collect();
        let mut wss = vec![net.workspace(); b];
        let mut outs = vec![RawOutput::new(); b];
        net.forward_batch_before_detours(&batch, &mut wss, &mut outs);
        for (k, (o, s)) in outs.iter().zip(&single).enumerate() {
            close(&[o.feasibility_logit], &[s.feasibility_logit], &format!("batch {b} query {k} feasibility"));
            close(&o.s, &s.s, &format!("batch {b} query {k} s"));
            close(&o.q, &s.q, &format!("batch {b} query {k} q"));
            close(&o.choice, &s.choice, &format!("batch {b} query {k} choice"));
        }
    }
}
