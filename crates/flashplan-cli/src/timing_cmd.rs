//! `flashplan timing --results R.json [--method uniform|topp]`: the duration of the executed
//! curve of every successful path, by the paper's uniform torque-constrained scaling (T*) or the
//! time-optimal parametrization (TOPP-RA); `--trajectory-out` writes the sampled trajectories.
use crate::error::{CliError, CliResult};
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use flashplan_control::timing::{TimingSamples, DEFAULT_SAMPLES};
use flashplan_control::topp::{topp, ToppLimits, TrajectorySample, DEFAULT_GRID};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_robot::dynamics::DynamicsWorkspace;
use serde_json::{json, Value};

use crate::{read_text, write_output, RobotArgs};

#[derive(Args)]
pub struct TimingArgs {
    /// Results file of `flashplan plan` (paths per query id).
    #[arg(long)]
    results: PathBuf,
    /// Safety margin: Phi(T) <= alpha (0 < alpha <= 1).
    #[arg(long, default_value_t = 1.0)]
    alpha: f64,
    /// Executed curve to scale: spline (default) or polyline.
    #[arg(long, default_value = "spline")]
    curve: String,
    /// Samples K along the curve (uniform scaling).
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    samples: usize,
    /// uniform: the paper's T* (t = s T*); topp: the time-optimal parametrization of the same
    /// curve (TOPP-RA, torque limits times --alpha, velocity limits).
    #[arg(long, default_value = "uniform")]
    method: String,
    /// Grid intervals along s (topp).
    #[arg(long, default_value_t = DEFAULT_GRID)]
    grid: usize,
    /// Write the trajectories, sampled uniformly in time: {"trajectories": [{"id", "duration_s",
    /// "t", "q", "qd", "qdd"}]}.
    #[arg(long)]
    trajectory_out: Option<PathBuf>,
    /// Samples per trajectory in --trajectory-out (>= 100).
    #[arg(long, default_value_t = 200)]
    trajectory_samples: usize,
    /// Output file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn run(args: TimingArgs) -> CliResult<()> {
    let model = args.robot.load()?;
    let kind = CurveKind::parse(&args.curve).map_err(|e| format!("--curve: {e}"))?;
    let use_topp = match args.method.as_str() {
        "uniform" => false,
        "topp" => true,
        other => return Err(format!("--method: expected uniform or topp, got `{other}`").into()),
    };
    if args.trajectory_samples < 100 {
        return Err(format!("--trajectory-samples must be at least 100, got {}", args.trajectory_samples).into());
    }
    let limits = ToppLimits { torque_fraction: args.alpha, grid: args.grid, ..ToppLimits::default() };
    let text = read_text(&args.results)?;
    let v: Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: malformed JSON: {e}", args.results.display()))?;
    let list = v
        .get("results")
        .and_then(|r| r.as_array())
        .or_else(|| v.as_array())
        .ok_or_else(|| CliError::from(format!("{}: expected a results list", args.results.display())))?;
    let mut ws = DynamicsWorkspace::default();
    let mut out = Vec::new();
    let mut trajectories = Vec::new();
    for (i, r) in list.iter().enumerate() {
        let id = r
            .get("id")
            .and_then(|x| x.as_u64())
            .ok_or_else(|| CliError::from(format!("results[{i}].id: expected an integer")))?;
        if r.get("success") != Some(&Value::Bool(true)) {
            continue;
        }
        let path: Vec<flashplan_robot::JointVector> =
            serde_json::from_value(r["path"].clone()).map_err(|e| format!("results[{i}] (id {id}).path: {e}"))?;
        let curve = ExecutedCurve::through(kind, &path).map_err(|e| format!("results[{i}] (id {id}): {e}"))?;
        let t0 = Instant::now();
        let scaled = TimingSamples::new(&model, &curve, args.samples, &mut ws)
            .and_then(|s| s.solve(&model, args.alpha))
            .map_err(|e| format!("results[{i}] (id {id}): {e}"))?;
        let mut us = t0.elapsed().as_secs_f64() * 1e6;
        let mut row = json!({"id": id, "t_star": scaled.t_star, "binding_joint": scaled.binding_joint,
                        "binding": scaled.binding, "t_torque": scaled.t_torque, "t_velocity": scaled.t_velocity,
                        "knots_s": curve.s, "knots_q": curve.q, "duration_s": scaled.t_star});
        let samples: Vec<TrajectorySample> = if use_topp {
            let t0 = Instant::now();
            let profile =
                topp(&model, &curve, &limits, 0.0, &mut ws).map_err(|e| format!("results[{i}] (id {id}): {e}"))?;
            us = t0.elapsed().as_secs_f64() * 1e6;
            row["t_topp"] = json!(profile.duration());
            row["duration_s"] = json!(profile.duration());
            profile.sample(&curve, args.trajectory_samples)
        } else {
            let n = args.trajectory_samples;
            let t_star = scaled.t_star.max(1e-9);
            (0..n)
                .map(|k| {
                    let s = k as f64 / (n - 1) as f64;
                    let (q, dq, ddq) = curve.evaluate(s);
                    (s * scaled.t_star, q, dq.map(|v| v / t_star), ddq.map(|v| v / (t_star * t_star)))
                })
                .collect()
        };
        row["time_us"] = json!(us);
        if args.trajectory_out.is_some() {
            let col = |f: &dyn Fn(&TrajectorySample) -> Value| samples.iter().map(f).collect::<Vec<_>>();
            trajectories.push(json!({"id": id, "duration_s": row["duration_s"], "t": col(&|x| json!(x.0)),
                "q": col(&|x| json!(x.1)), "qd": col(&|x| json!(x.2)), "qdd": col(&|x| json!(x.3))}));
        }
        out.push(row);
    }
    if let Some(path) = &args.trajectory_out {
        let text = serde_json::to_string(&json!({"method": args.method, "trajectories": trajectories})).expect("json");
        write_output(&Some(path.clone()), &text)?;
    }
    eprintln!(
        "time-scaled {} paths ({}, end effector {}, limits {}, alpha {})",
        out.len(),
        args.method,
        model.end_effector,
        model.limit_profile,
        args.alpha
    );
    write_output(
        &args.out,
        &serde_json::to_string_pretty(
            &json!({"curve": args.curve, "method": args.method, "grid": args.grid, "alpha": args.alpha,
        "limits": model.limit_profile.name(), "end_effector": model.end_effector.name(), "paths": out}),
        )
        .expect("json"),
    )
}
