//! Training is deterministic per seed, whatever the thread count. In its own test binary: burn's
//! `flex` backend draws initial weights and dropout masks from one process-wide RNG, so
//! trainings running at the same time in one process (as the tests of one binary do) would
//! interleave their draws.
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

/// A run killed after an epoch (here: a panic right after the epoch's resume state is
/// written) and continued with `resume` ends with the bytes of an uninterrupted run.
/// Every tensor of safetensors bytes, by name (the header lists them in no fixed order).
fn tensors(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    let file = safetensors::SafeTensors::deserialize(bytes).unwrap();
    let mut all: Vec<(String, Vec<u8>)> =
        file.tensors().into_iter().map(|(name, view)| (name, view.data().to_vec())).collect();
    all.sort();
    all
}

#[test]
fn a_killed_training_resumes_to_bit_identical_weights() {
    let r = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let samples: Vec<Sample> =
        generate(&r, r.default_floor_z, 40, 22, (0, 1), &ExpertConfig::default(), &|| {}).unwrap().0;
    let refs: Vec<&Sample> = samples.iter().collect();
    let network = NetworkConfig::default_model();
    let t = Tensors::from_samples(&r, &refs, &network, r.default_floor_z).unwrap();
    let opts = TrainOptions {
        network: network.clone(),
        epochs: 3,
        batch: 16,
        learning_rate: 1e-3,
        lr_schedule: LrSchedule::Cosine,
        seed: 5,
        weights: LossWeights::default(),
        collision: CollisionLoss { weight: 300.0, ..CollisionLoss::default() },
        init: None,
        resume: false,
    };
    let dir = |name: &str| {
        let d = std::env::temp_dir().join(format!("flashplan-resume-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    };
    let (whole, killed) = (dir("whole"), dir("killed"));
    train(&r, &t, &t, &opts, &whole, &mut Silent, |_| {}).unwrap();
    let stopped = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        train(&r, &t, &t, &opts, &killed, &mut Silent, |row| assert!(row.epoch < 1, "killed after epoch 1"))
    }));
    assert!(stopped.is_err(), "the run was killed");
    let state: serde_json::Value = serde_json::from_slice(&std::fs::read(killed.join("resume.json")).unwrap()).unwrap();
    assert_eq!(state["epoch"], 1, "the resume state of epoch 1 is on disk");
    let resumed = train(&r, &t, &t, &TrainOptions { resume: true, ..opts.clone() }, &killed, &mut Silent, |row| {
        assert!(row.epoch > 1, "epoch {} ran again", row.epoch)
    })
    .unwrap();
    assert_eq!(resumed.epochs.len(), 3, "the report has every epoch");
    // Every tensor bit for bit (the files' headers list them in no fixed order): the best
    // epoch's weights and the last epoch's.
    for file in ["model.safetensors", "resume-model.safetensors"] {
        let read = |d: &std::path::Path| std::fs::read(d.join(file)).unwrap();
        let (a, b) = (tensors(&read(&whole)), tensors(&read(&killed)));
        assert_eq!(a.len(), b.len());
        for ((name, x), (_, y)) in a.iter().zip(&b) {
            assert!(x == y, "{file}: {name} differs between the uninterrupted and the resumed run");
        }
    }
    let losses = |d: &std::path::Path| -> Vec<String> {
        let text = std::fs::read_to_string(d.join("metrics.csv")).unwrap();
        text.lines().map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_string()).collect()
    };
    assert_eq!(losses(&whole), losses(&killed), "metrics.csv");
    // Resuming with other options is refused, naming the cause.
    let other = TrainOptions { learning_rate: 2e-3, resume: true, ..opts.clone() };
    let err = train(&r, &t, &t, &other, &killed, &mut Silent, |_| {}).unwrap_err().to_string();
    assert!(err.contains("other options"), "{err}");
    let _ = (std::fs::remove_dir_all(&whole), std::fs::remove_dir_all(&killed));
}
