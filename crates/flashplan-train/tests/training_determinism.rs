//! Training is deterministic per seed, whatever the thread count. In its own test binary: burn's
//! `flex` backend draws initial weights and dropout masks from one process-wide RNG, so
//! trainings running at the same time in one process (as the tests of one binary do) would
//! interleave their draws.
mod common;
use common::tensors;
use flashplan_dataset::generate::{generate, ExpertConfig, Sample};
use flashplan_learned::NetworkConfig;
use flashplan_planning::progress::Silent;
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_train::collision_loss::CollisionLoss;
use flashplan_train::loss::LossWeights;
use flashplan_train::train::{train, LrSchedule, Tensors, TrainOptions};

#[test]
fn training_is_identical_on_one_and_two_threads() {
    let r = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let samples: Vec<Sample> =
        generate(&r, r.default_floor_z, 48, 21, (0, 1), &ExpertConfig::default(), &|| {}).unwrap().0;
    let refs: Vec<&Sample> = samples.iter().collect();
    // The shipped sizes (burn's parallel kernels engage on them), with the collision term on.
    let network = NetworkConfig::default_model();
    let t = Tensors::from_samples(&r, &refs, &network, r.default_floor_z).unwrap();
    let run = |threads: usize| -> (Vec<u8>, String) {
        let dir = std::env::temp_dir().join(format!("flashplan-train-det-{}-{threads}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let opts = TrainOptions {
            network: network.clone(),
            epochs: 2,
            batch: 16,
            learning_rate: 1e-3,
            lr_schedule: LrSchedule::Cosine,
            seed: 4,
            weights: LossWeights::default(),
            collision: CollisionLoss { weight: 300.0, ..CollisionLoss::default() },
            init: None,
            resume: false,
        };
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| train(&r, &t, &t, &opts, &dir, &mut Silent, |_| {})).unwrap();
        let weights = std::fs::read(dir.join("model.safetensors")).unwrap();
        // Losses and accuracies per epoch (the last column, seconds, differs).
        let metrics: String = std::fs::read_to_string(dir.join("metrics.csv"))
            .unwrap()
            .lines()
            .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_string() + "\n")
            .collect();
        let _ = std::fs::remove_dir_all(&dir);
        (weights, metrics)
    };
    let (w1, m1) = run(1);
    let (w2, m2) = run(2);
    assert_eq!(m1, m2, "metrics differ between one and two threads");
    let (a, b) = (tensors(&w1), tensors(&w2));
    assert_eq!(a.len(), b.len());
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "weights {name} differ between one and two threads");
    }
    assert_eq!(m1.lines().count(), 3, "header + 2 epochs:\n{m1}");
}
