//! A training killed after an epoch resumes to the weights of an uninterrupted run. In its own
//! test binary, as training_determinism.rs: burn's `flex` backend draws initial weights and
//! dropout masks from one process-wide RNG, so trainings at the same time in one process (the
//! tests of one binary under `cargo test`) would interleave their draws.
mod common;
use common::tensors;
use flashplan_dataset::generate::{generate, ExpertConfig, Sample};
use flashplan_learned::NetworkConfig;
use flashplan_planning::progress::Silent;
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_train::collision_loss::CollisionLoss;
use flashplan_train::loss::LossWeights;
use flashplan_train::train::{train, LrSchedule, Tensors, TrainOptions};

/// A run killed after an epoch (here: a panic right after the epoch's resume state is
/// written) and continued with `resume` ends with the bytes of an uninterrupted run.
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
