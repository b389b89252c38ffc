//! `flashplan bench robot|collision`: timing loops over fixed inputs, printed as JSON, so peer
//! scripts (bench/peers/) can time other libraries on the same inputs in the same run.
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand};
use flashplan_robot::dynamics::{aba, crba, gravity, rnea, DynamicsWorkspace};
use flashplan_robot::ik::{solve_ik, IkOptions};
use flashplan_robot::kinematics::{end_effector_jacobian, end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::model::joint_vector;
use flashplan_robot::JointVector;
use flashplan_scene::{CollisionChecker, QueryFile, Scene};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

use crate::{read_text, write_output, RobotArgs};

#[derive(Subcommand)]
pub enum BenchCommand {
    /// FK, Jacobian, RNEA, CRBA, gravity, ABA and IK on a list of states.
    Robot(RobotBenchArgs),
    /// is_valid and is_motion_valid on the configurations and straight lines of a query file.
    Collision(CollisionBenchArgs),
    /// Every planner on every query, single-threaded: latency.csv, summary.csv, latency.png.
    Planners(crate::plan_cmd::BenchPlannersArgs),
}

#[derive(Args)]
pub struct RobotBenchArgs {
    /// JSON list of {"q", "qd", "qdd", "tau"} (e.g. tests/fixtures states); default: 64 random states.
    #[arg(long)]
    states: Option<PathBuf>,
    /// Output file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

#[derive(Args)]
pub struct CollisionBenchArgs {
    /// Query file; every query's q_init, q_goal and 30 random configurations are timed.
    #[arg(long)]
    queries: PathBuf,
    /// Output file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn run(cmd: BenchCommand) -> Result<(), String> {
    match cmd {
        BenchCommand::Robot(a) => robot(a),
        BenchCommand::Collision(a) => collision(a),
        BenchCommand::Planners(a) => crate::plan_cmd::run_bench(a),
    }
}

/// Distribution over inputs of the time per call (ns): each input is timed over `reps`
/// back-to-back calls, in `ROUNDS` rounds, keeping its fastest round (filters VM noise).
fn time_per_input<T>(inputs: &[T], reps: usize, f: impl FnMut(&T)) -> Value {
    summarize(per_input_ns(inputs, reps, f))
}

const ROUNDS: usize = 5;

fn per_input_ns<T>(inputs: &[T], reps: usize, mut f: impl FnMut(&T)) -> Vec<f64> {
    let mut best = vec![f64::INFINITY; inputs.len()];
    inputs.iter().for_each(&mut f); // warm-up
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

fn summarize(mut v: Vec<f64>) -> Value {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    json!({"median_ns": q(0.5), "p90_ns": q(0.9), "p99_ns": q(0.99), "max_ns": q(1.0), "samples": v.len()})
}

struct State {
    q: JointVector,
    qd: JointVector,
    qdd: JointVector,
    tau: JointVector,
}

fn robot(args: RobotBenchArgs) -> Result<(), String> {
    let model = args.robot.load()?;
    let states: Vec<State> = match &args.states {
        Some(p) => {
            let v: Value =
                serde_json::from_str(&read_text(p)?).map_err(|e| format!("{}: malformed JSON: {e}", p.display()))?;
            let list = v.as_array().ok_or("states: expected a JSON list")?;
            let get = |s: &Value, i: usize, k: &str| -> Result<JointVector, String> {
                let nums: Vec<f64> =
                    s[k].as_array().map(|a| a.iter().filter_map(|x| x.as_f64()).collect()).unwrap_or_default();
                joint_vector(&format!("states[{i}].{k}"), &nums).map_err(|e| e.to_string())
            };
            list.iter()
                .enumerate()
                .map(|(i, s)| {
                    Ok(State {
                        q: get(s, i, "q")?,
                        qd: get(s, i, "qd")?,
                        qdd: get(s, i, "qdd")?,
                        tau: get(s, i, "tau")?,
                    })
                })
                .collect::<Result<_, String>>()?
        }
        None => {
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            let mut u = |lo: f64, hi: f64| lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64);
            (0..64)
                .map(|_| State {
                    q: std::array::from_fn(|i| u(model.joints[i].lower, model.joints[i].upper)),
                    qd: std::array::from_fn(|_| u(-2.0, 2.0)),
                    qdd: std::array::from_fn(|_| u(-5.0, 5.0)),
                    tau: std::array::from_fn(|i| u(-model.effort_limits[i], model.effort_limits[i])),
                })
                .collect()
        }
    };
    if states.is_empty() {
        return Err("no states to time".into());
    }
    let mut ws = DynamicsWorkspace::default();
    let mut poses = FramePoses::default();
    let reps = 2000;
    let mut results = serde_json::Map::new();
    results.insert(
        "fk".into(),
        time_per_input(&states, reps, |s| {
            forward_kinematics(&model, black_box(&s.q), &mut poses);
            black_box(end_effector_pose(&model, &poses));
        }),
    );
    results.insert(
        "fk_jacobian".into(),
        time_per_input(&states, reps, |s| {
            forward_kinematics(&model, black_box(&s.q), &mut poses);
            black_box(end_effector_jacobian(&model, &poses));
        }),
    );
    results.insert(
        "rnea".into(),
        time_per_input(&states, reps, |s| {
            black_box(rnea(&model, &mut ws, black_box(&s.q), &s.qd, &s.qdd));
        }),
    );
    results.insert(
        "crba".into(),
        time_per_input(&states, reps, |s| {
            black_box(crba(&model, &mut ws, black_box(&s.q)));
        }),
    );
    results.insert(
        "gravity".into(),
        time_per_input(&states, reps, |s| {
            black_box(gravity(&model, &mut ws, black_box(&s.q)));
        }),
    );
    results.insert(
        "aba".into(),
        time_per_input(&states, reps, |s| {
            black_box(aba(&model, &mut ws, black_box(&s.q), &s.qd, &s.tau).ok());
        }),
    );
    // IK: targets from FK of the states, seeded at the ready configuration; one call per sample.
    let targets: Vec<_> = states
        .iter()
        .map(|s| {
            forward_kinematics(&model, &s.q, &mut poses);
            end_effector_pose(&model, &poses)
        })
        .collect();
    let options = IkOptions::default();
    results.insert(
        "ik".into(),
        time_per_input(&targets, 20, |t| {
            black_box(solve_ik(&model, t, &model.ready_configuration, &options, |_| true).ok());
        }),
    );
    let report = json!({"end_effector": model.end_effector.name(), "states": states.len(), "results": results});
    write_output(&args.out, &serde_json::to_string_pretty(&report).expect("json"))
}

fn collision(args: CollisionBenchArgs) -> Result<(), String> {
    let model = args.robot.load()?;
    let file = QueryFile::from_path(&args.queries).map_err(|e| e.to_string())?;
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut checker = CollisionChecker::new(&model, &Scene::empty(file.floor_z)).map_err(|e| e.to_string())?;
    let (mut valid_times, mut invalid_times, mut motion_valid, mut motion_invalid) = (vec![], vec![], vec![], vec![]);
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
                valid_times.push(t)
            } else {
                invalid_times.push(t)
            }
        }
        let line = [(q.q_init, q.q_goal)];
        let t = per_input_ns(&line, 2, |(a, b)| {
            black_box(checker.is_motion_valid(black_box(a), b));
        })[0];
        if checker.is_motion_valid(&q.q_init, &q.q_goal) {
            motion_valid.push(t)
        } else {
            motion_invalid.push(t)
        }
    }
    let mut all = valid_times.clone();
    all.extend(&invalid_times);
    let report = json!({
        "end_effector": model.end_effector.name(),
        "queries": file.queries.len(),
        "is_valid_all": summarize(all),
        "is_valid_valid_configs": summarize(valid_times),
        "is_valid_invalid_configs": summarize(invalid_times),
        "is_motion_valid_valid_lines": summarize(motion_valid),
        "is_motion_valid_invalid_lines": summarize(motion_invalid),
    });
    write_output(&args.out, &serde_json::to_string_pretty(&report).expect("json"))
}
