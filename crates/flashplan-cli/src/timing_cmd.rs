//! `flashplan timing --results R.json [--method uniform|topp]`: the duration of the executed
//! curve of every successful path, by the paper's uniform torque-constrained scaling (T*) or the
//! time-optimal parametrization (TOPP-RA); `--trajectory-out` writes the sampled trajectories.
use crate::error::{CliError, CliResult};
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use flashplan_control::timing::{PathTiming, TimingReport, TimingSamples, TrajectoryFile, DEFAULT_SAMPLES};
use flashplan_control::topp::{topp, SampledTrajectory, ToppLimits, TrajectorySample, DEFAULT_GRID};
use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_robot::dynamics::DynamicsWorkspace;
use serde_json::Value;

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
        let us = t0.elapsed().as_secs_f64() * 1e6;
        let mut row = PathTiming::uniform(id, &curve, &scaled, us);
        let samples: Vec<TrajectorySample> = if use_topp {
            let t0 = Instant::now();
            let profile =
                topp(&model, &curve, &limits, 0.0, &mut ws).map_err(|e| format!("results[{i}] (id {id}): {e}"))?;
            row.time_us = t0.elapsed().as_secs_f64() * 1e6;
            row.t_topp = Some(profile.duration());
            row.duration_s = profile.duration();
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
        if args.trajectory_out.is_some() {
            trajectories.push(SampledTrajectory::new(id, row.duration_s, &samples));
        }
        out.push(row);
    }
    if let Some(path) = &args.trajectory_out {
        let file = TrajectoryFile { method: args.method.clone(), trajectories };
        write_output(&Some(path.clone()), &serde_json::to_string(&file).expect("json"))?;
    }
    eprintln!(
        "time-scaled {} paths ({}, end effector {}, limits {}, alpha {})",
        out.len(),
        args.method,
        model.end_effector,
        model.limit_profile,
        args.alpha
    );
    let report = TimingReport {
        curve: args.curve.clone(),
        method: args.method.clone(),
        grid: args.grid,
        alpha: args.alpha,
        limits: model.limit_profile.name().into(),
        end_effector: model.end_effector.name().into(),
        paths: out,
    };
    write_output(&args.out, &serde_json::to_string_pretty(&report).expect("json"))
}
