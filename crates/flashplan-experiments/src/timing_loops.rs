//! Timing loops of the robot and collision hot paths over fixed inputs (`flashplan bench robot`
//! and `bench collision`), so the peer scripts (bench/peers/) time other libraries on the same
//! inputs in the same run. Each input is timed over back-to-back calls in [`ROUNDS`] rounds
//! and keeps its fastest round (the VM's preemptions filtered out); the reports are the
//! distributions over the inputs.
use std::collections::BTreeMap;
use std::hint::black_box;
use std::time::Instant;

use flashplan_robot::dynamics::{aba, crba, gravity, rnea, DynamicsWorkspace};
use flashplan_robot::ik::{solve_ik, IkOptions};
use flashplan_robot::kinematics::{end_effector_jacobian, end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{JointVector, RobotModel};
use flashplan_scene::collision::CollisionError;
use flashplan_scene::{CollisionChecker, QueryFile, LANES};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::deadline::Distribution;

/// Rounds per input; the fastest is kept.
pub const ROUNDS: usize = 5;

/// Nearest-rank percentiles of the per-input times (ns).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NsDistribution {
    /// Median (ns).
    pub median_ns: f64,
    /// 90th percentile (ns).
    pub p90_ns: f64,
    /// 99th percentile (ns).
    pub p99_ns: f64,
    /// Maximum (ns).
    pub max_ns: f64,
    /// Inputs timed.
    pub samples: usize,
}

impl NsDistribution {
    /// The distribution of `v` (all zeros for an empty set): [`Distribution::of`]'s
    /// percentiles, in ns.
    pub fn of(v: Vec<f64>) -> NsDistribution {
        let d = Distribution::of(&v);
        NsDistribution {
            median_ns: d.median_us,
            p90_ns: d.p90_us,
            p99_ns: d.p99_us,
            max_ns: d.max_us,
            samples: v.len(),
        }
    }
}

/// Each input's time per call (ns): `reps` back-to-back calls per round, the fastest of
/// [`ROUNDS`] rounds, after one warm-up call per input.
pub fn per_input_ns<T>(inputs: &[T], reps: usize, mut f: impl FnMut(&T)) -> Vec<f64> {
    let reps = reps.max(1);
    let mut best = vec![f64::INFINITY; inputs.len()];
    inputs.iter().for_each(&mut f);
    for _ in 0..ROUNDS {
        for (x, b) in inputs.iter().zip(best.iter_mut()) {
            let t = Instant::now();
            for _ in 0..reps {
                f(x);
            }
            *b = b.min(t.elapsed().as_nanos() as f64 / reps as f64);
        }
    }
    best
}

/// [`per_input_ns`] for two functions on the same inputs, interleaved input by input, so that
/// a slow stretch of the machine slows both alike (their ratio is what is reported).
pub fn paired_ns<T>(inputs: &[T], reps: usize, mut f: impl FnMut(&T), mut g: impl FnMut(&T)) -> (Vec<f64>, Vec<f64>) {
    let reps = reps.max(1);
    let (mut best_f, mut best_g) = (vec![f64::INFINITY; inputs.len()], vec![f64::INFINITY; inputs.len()]);
    for x in inputs {
        f(x);
        g(x);
    }
    let time = |x: &T, h: &mut dyn FnMut(&T), best: &mut f64| {
        let t = Instant::now();
        for _ in 0..reps {
            h(x);
        }
        *best = best.min(t.elapsed().as_nanos() as f64 / reps as f64);
    };
    for _ in 0..ROUNDS {
        for (i, x) in inputs.iter().enumerate() {
            time(x, &mut f, &mut best_f[i]);
            time(x, &mut g, &mut best_g[i]);
        }
    }
    (best_f, best_g)
}

pub use flashplan_robot::state::RobotState;

/// `n` states uniform in the limits (velocities in +-2 rad/s, accelerations in +-5 rad/s^2,
/// torques within the limits), deterministic.
pub fn random_states(model: &RobotModel, n: usize) -> Vec<RobotState> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64);
    (0..n)
        .map(|_| RobotState {
            q: std::array::from_fn(|i| u(model.joints[i].lower, model.joints[i].upper)),
            qd: std::array::from_fn(|_| u(-2.0, 2.0)),
            qdd: std::array::from_fn(|_| u(-5.0, 5.0)),
            tau: std::array::from_fn(|i| u(-model.effort_limits[i], model.effort_limits[i])),
        })
        .collect()
}

/// The robot timings (`flashplan bench robot`'s JSON).
#[derive(Debug, Clone, Serialize)]
pub struct RobotTimings {
    /// The end effector of the model timed.
    pub end_effector: &'static str,
    /// States timed.
    pub states: usize,
    /// Per algorithm (fk, fk_jacobian, rnea, crba, gravity, aba, ik), its times.
    pub results: BTreeMap<&'static str, NsDistribution>,
}

/// Times FK, the end-effector Jacobian, RNEA, CRBA, gravity and ABA on every state (`reps`
/// calls per round), and IK (`ik_reps` calls) to the FK pose of each state from the ready
/// configuration. None for an empty list.
pub fn time_robot(model: &RobotModel, states: &[RobotState], reps: usize, ik_reps: usize) -> Option<RobotTimings> {
    if states.is_empty() {
        return None;
    }
    let mut ws = DynamicsWorkspace::default();
    let mut poses = FramePoses::default();
    let mut results = BTreeMap::new();
    let mut time = |name, f: &mut dyn FnMut(&RobotState)| {
        results.insert(name, NsDistribution::of(per_input_ns(states, reps, f)));
    };
    time("fk", &mut |s| {
        forward_kinematics(model, black_box(&s.q), &mut poses);
        black_box(end_effector_pose(model, &poses));
    });
    time("fk_jacobian", &mut |s| {
        forward_kinematics(model, black_box(&s.q), &mut poses);
        black_box(end_effector_jacobian(model, &poses));
    });
    time("rnea", &mut |s| {
        black_box(rnea(model, &mut ws, black_box(&s.q), &s.qd, &s.qdd));
    });
    time("crba", &mut |s| {
        black_box(crba(model, &mut ws, black_box(&s.q)));
    });
    time("gravity", &mut |s| {
        black_box(gravity(model, &mut ws, black_box(&s.q)));
    });
    time("aba", &mut |s| {
        black_box(aba(model, &mut ws, black_box(&s.q), &s.qd, &s.tau).ok());
    });
    let targets: Vec<_> = states
        .iter()
        .map(|s| {
            forward_kinematics(model, &s.q, &mut poses);
            end_effector_pose(model, &poses)
        })
        .collect();
    let options = IkOptions::default();
    let ik = per_input_ns(&targets, ik_reps, |t| {
        black_box(solve_ik(model, t, &model.ready_configuration, &options, |_| true).ok());
    });
    results.insert("ik", NsDistribution::of(ik));
    Some(RobotTimings { end_effector: model.end_effector.name(), states: states.len(), results })
}

/// The collision timings (`flashplan bench collision`'s JSON).
#[derive(Debug, Clone, Serialize)]
pub struct CollisionTimings {
    /// The end effector of the model timed.
    pub end_effector: &'static str,
    /// Queries of the file.
    pub queries: usize,
    /// `is_valid` on every configuration timed.
    pub is_valid_all: NsDistribution,
    /// On the collision-free ones.
    pub is_valid_valid_configs: NsDistribution,
    /// On the colliding ones.
    pub is_valid_invalid_configs: NsDistribution,
    /// `is_motion_valid` on the queries' free straight lines.
    pub is_motion_valid_valid_lines: NsDistribution,
    /// On the blocked ones.
    pub is_motion_valid_invalid_lines: NsDistribution,
    /// Configurations per batch check.
    pub batch_lanes: usize,
    /// `any_collision` on batches of collision-free configurations.
    pub any_collision_free_batch: NsDistribution,
    /// `is_valid` on each configuration of the same batches.
    pub is_valid_on_the_same_batch: NsDistribution,
}

/// Times the checks on each query of `file`: `is_valid` on q_init, q_goal and 30 random
/// configurations, the batch check on [`LANES`] collision-free ones against `is_valid` on
/// the same, and `is_motion_valid` on the straight line.
pub fn time_collision(model: &RobotModel, file: &QueryFile) -> Result<CollisionTimings, CollisionError> {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut checker = CollisionChecker::for_file(model, file)?;
    let (mut valid, mut invalid, mut line_valid, mut line_invalid) = (vec![], vec![], vec![], vec![]);
    let (mut batch, mut scalar) = (vec![], vec![]);
    for q in &file.queries {
        checker.set_scene(&q.scene(file.floor_z));
        let mut configs = vec![q.q_init, q.q_goal];
        for _ in 0..30 {
            configs.push(std::array::from_fn(|i| {
                let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
                model.joints[i].lower + (model.joints[i].upper - model.joints[i].lower) * u
            }));
        }
        let times = per_input_ns(&configs, 50, |c| {
            black_box(checker.is_valid(black_box(c)));
        });
        for (c, t) in configs.iter().zip(times) {
            if checker.is_valid(c) {
                valid.push(t)
            } else {
                invalid.push(t)
            }
        }
        let free: Vec<JointVector> = configs.iter().copied().filter(|c| checker.is_valid(c)).collect();
        let batches: Vec<[JointVector; LANES]> =
            free.chunks_exact(LANES).map(|c| std::array::from_fn(|l| c[l])).collect();
        batch.extend(per_input_ns(&batches, 20, |b| {
            black_box(checker.any_collision(black_box(b)));
        }));
        scalar.extend(per_input_ns(&batches, 20, |b| {
            black_box(b.iter().all(|c| checker.is_valid(black_box(c))));
        }));
        let line = [(q.q_init, q.q_goal)];
        let t = per_input_ns(&line, 2, |(a, b)| {
            black_box(checker.is_motion_valid(black_box(a), b));
        })[0];
        if checker.is_motion_valid(&q.q_init, &q.q_goal) {
            line_valid.push(t)
        } else {
            line_invalid.push(t)
        }
    }
    let all: Vec<f64> = valid.iter().chain(&invalid).copied().collect();
    Ok(CollisionTimings {
        end_effector: model.end_effector.name(),
        queries: file.queries.len(),
        is_valid_all: NsDistribution::of(all),
        is_valid_valid_configs: NsDistribution::of(valid),
        is_valid_invalid_configs: NsDistribution::of(invalid),
        is_motion_valid_valid_lines: NsDistribution::of(line_valid),
        is_motion_valid_invalid_lines: NsDistribution::of(line_invalid),
        batch_lanes: LANES,
        any_collision_free_batch: NsDistribution::of(batch),
        is_valid_on_the_same_batch: NsDistribution::of(scalar),
    })
}

/// The certified check against the sampled one on the same executed curves
/// (`flashplan bench certified`).
#[derive(Debug, Clone, Serialize)]
pub struct CertifiedTimings {
    /// Curves that pass the sampled check (the ones timed).
    pub curves: usize,
    /// `ExecutedCurve::is_valid` at the checker's resolution (0.02 rad).
    pub sampled: NsDistribution,
    /// `ExecutedCurve::is_certified` on the same curves.
    pub certified: NsDistribution,
    /// Median of the per-curve ratios certified / sampled.
    pub median_ratio: f64,
    /// Of the curves, those the certified check refuses.
    pub not_certified: usize,
    /// Of the curves, those with a colliding configuration at 1e-4 rad (the audit).
    pub audit_failures: usize,
    /// Of the certified curves, those the audit fails (must be 0).
    pub certified_audit_failures: usize,
    /// Configurations the certified check evaluated per curve (median), and the sampled
    /// check's (median).
    pub certified_configurations: f64,
    /// See `certified_configurations`.
    pub sampled_configurations: f64,
    /// The queries' straight lines start -> goal that the sampled check passes (most of the
    /// verified planner's answers): `is_motion_valid` against `is_motion_certified`.
    pub lines: LineTimings,
}

/// The sampled and the certified check of valid straight lines.
#[derive(Debug, Clone, Serialize)]
pub struct LineTimings {
    /// Lines timed (valid at the resolution).
    pub lines: usize,
    /// `is_motion_valid` (0.02 rad).
    pub sampled: NsDistribution,
    /// `is_motion_certified` on the same lines.
    pub certified: NsDistribution,
    /// Median of the per-line ratios certified / sampled.
    pub median_ratio: f64,
    /// Configurations the certified check evaluated per line (median).
    pub certified_configurations: f64,
    /// Of the lines, those the certified check refuses.
    pub not_certified: usize,
}

/// Times `is_motion_valid` and `is_motion_certified` on every line `(checker index, a, b)`
/// the sampled check passes.
pub fn time_certified_lines(checkers: &[CollisionChecker], lines: &[(usize, JointVector, JointVector)]) -> LineTimings {
    let valid: Vec<&(usize, JointVector, JointVector)> =
        lines.iter().filter(|(k, a, b)| checkers[*k].is_motion_valid(a, b)).collect();
    let (sampled, certified) = paired_ns(
        &valid,
        5,
        |(k, a, b)| {
            black_box(black_box(&checkers[*k]).is_motion_valid(a, b));
        },
        |(k, a, b)| {
            black_box(black_box(&checkers[*k]).is_motion_certified(a, b));
        },
    );
    let counts: Vec<Option<usize>> = valid.iter().map(|(k, a, b)| checkers[*k].certify_motion(a, b)).collect();
    LineTimings {
        lines: valid.len(),
        median_ratio: median_of(sampled.iter().zip(&certified).map(|(s, c)| c / s).collect()),
        sampled: NsDistribution::of(sampled),
        certified: NsDistribution::of(certified),
        certified_configurations: median_of(counts.iter().flatten().map(|&n| n as f64).collect()),
        not_certified: counts.iter().filter(|c| c.is_none()).count(),
    }
}

fn median_of(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Times the sampled and the certified check of every curve `(query index, curve)` that the
/// sampled check passes, in the scene of `checkers[query index]`, and audits each at 1e-4 rad.
pub fn time_certified(
    checkers: &[CollisionChecker],
    curves: &[(usize, flashplan_planning::path::ExecutedCurve)],
    lines: &[(usize, JointVector, JointVector)],
) -> CertifiedTimings {
    let valid: Vec<&(usize, flashplan_planning::path::ExecutedCurve)> =
        curves.iter().filter(|(k, c)| c.is_valid(&checkers[*k])).collect();
    let (sampled, certified) = paired_ns(
        &valid,
        5,
        |(k, c)| {
            black_box(c.is_valid(black_box(&checkers[*k])));
        },
        |(k, c)| {
            black_box(c.is_certified(black_box(&checkers[*k])));
        },
    );
    let ratios: Vec<f64> = sampled.iter().zip(&certified).map(|(s, c)| c / s).collect();
    let median = median_of;
    let certified_configurations =
        median(valid.iter().filter_map(|(k, c)| c.certify(&checkers[*k])).map(|n| n as f64).collect());
    let sampled_configurations =
        median(valid.iter().map(|(k, c)| c.dense_samples(checkers[*k].resolution()).len() as f64).collect());
    let (mut not_certified, mut audit_failures, mut certified_audit_failures) = (0, 0, 0);
    for (k, c) in &valid {
        let checker = &checkers[*k];
        let cert = c.is_certified(checker);
        let audit = c.dense_samples(1e-4).into_iter().all(|s| checker.is_valid(&c.position(s)));
        not_certified += !cert as usize;
        audit_failures += !audit as usize;
        certified_audit_failures += (cert && !audit) as usize;
    }
    CertifiedTimings {
        curves: valid.len(),
        sampled: NsDistribution::of(sampled),
        certified: NsDistribution::of(certified),
        median_ratio: median_of(ratios),
        not_certified,
        audit_failures,
        certified_audit_failures,
        certified_configurations,
        sampled_configurations,
        lines: time_certified_lines(checkers, lines),
    }
}
