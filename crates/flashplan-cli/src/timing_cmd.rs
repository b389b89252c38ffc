//! `flashplan timing --results R.json`: T* of the executed curve of every successful path.
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use flashplan_control::timing::{TimingSamples, DEFAULT_SAMPLES};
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
    /// Samples K along the curve.
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    samples: usize,
    /// Output file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn run(args: TimingArgs) -> Result<(), String> {
    let model = args.robot.load()?;
    let kind = CurveKind::parse(&args.curve).map_err(|e| format!("--curve: {e}"))?;
    let text = read_text(&args.results)?;
    let v: Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: malformed JSON: {e}", args.results.display()))?;
    let list = v
        .get("results")
        .and_then(|r| r.as_array())
        .or_else(|| v.as_array())
        .ok_or_else(|| format!("{}: expected a results list", args.results.display()))?;
    let mut ws = DynamicsWorkspace::default();
    let mut out = Vec::new();
    for (i, r) in list.iter().enumerate() {
        let id = r.get("id").and_then(|x| x.as_u64()).ok_or_else(|| format!("results[{i}].id: expected an integer"))?;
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
        out.push(json!({"id": id, "t_star": scaled.t_star, "binding_joint": scaled.binding_joint,
                        "binding": scaled.binding, "t_torque": scaled.t_torque, "t_velocity": scaled.t_velocity,
                        "knots_s": curve.s, "knots_q": curve.q, "time_us": us}));
    }
    eprintln!(
        "time-scaled {} paths (end effector {}, limits {}, alpha {})",
        out.len(),
        model.end_effector,
        model.limit_profile,
        args.alpha
    );
    write_output(
        &args.out,
        &serde_json::to_string_pretty(&json!({"curve": args.curve, "alpha": args.alpha,
        "limits": model.limit_profile.name(), "end_effector": model.end_effector.name(), "paths": out}))
        .expect("json"),
    )
}
