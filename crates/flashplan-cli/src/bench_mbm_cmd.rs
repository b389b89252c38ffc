//! `flashplan bench mbm`: every planner on the seven MotionBenchMaker families beside VAMP's
//! recorded figures ([`flashplan_experiments::mbm`]), with one box-plot panel per family.
use std::path::PathBuf;

use clap::Args;
use flashplan_experiments::mbm::{run_mbm_bench, FAMILIES};
use flashplan_planning::PlanRequest;
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};

use crate::error::CliResult;
use crate::plan_cmd::{make_planner, termination, write_file, LearnedArgs};
use crate::scene_cmd::Bars;

#[derive(Args)]
pub struct MbmBenchArgs {
    /// The reference directory: <family>.json (query format v2) and
    /// vamp_rrtc_mbm-summary.json (e.g. ../shared/reference/mbm).
    #[arg(long)]
    mbm: PathBuf,
    /// Output directory: summary.json, mbm.csv, latency.png (one panel per family).
    #[arg(long)]
    out: PathBuf,
    /// Comma-separated planner names.
    #[arg(long, default_value = "rrtconnect")]
    planners: String,
    /// Time limit per problem (s).
    #[arg(long, default_value_t = 2.0)]
    time_limit: f64,
    /// Seed; problem k of a family plans with seed + k.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    learned: LearnedArgs,
}

pub fn run(args: MbmBenchArgs) -> CliResult<()> {
    // MotionBenchMaker's robot: the Panda with the Franka hand.
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper)?;
    let mut planners = args
        .planners
        .split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(|n| Ok((n.to_string(), make_planner(n, &args.learned, &robot)?)))
        .collect::<CliResult<Vec<_>>>()?;
    if planners.is_empty() {
        return Err("--planners names none".into());
    }
    let request = PlanRequest { termination: termination(args.time_limit, None)?, seed: args.seed, simplify: false };
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let bench = run_mbm_bench(&args.mbm, &mut planners, &robot, &request, &mut Bars::default())?;
    for r in &bench.results {
        let (l, v) = (&r.latency, r.vamp);
        eprintln!(
            "{:>16} {:>12}: {}/{} solved (VAMP {}; {} invalid, {} certified), median {:.0} us (VAMP {:.0}), p99 {:.0} (VAMP {:.0}), max {:.0}",
            r.family,
            r.planner,
            r.solved,
            r.problems,
            v.map_or(0, |v| v.solved),
            r.invalid,
            r.certified,
            l.median_us,
            v.map_or(f64::NAN, |v| v.median_us),
            l.p99_us,
            v.map_or(f64::NAN, |v| v.p99_us),
            l.max_us,
        );
    }
    write_file(&args.out.join("summary.json"), &(serde_json::to_string_pretty(&bench).expect("json") + "\n"))?;
    write_file(&args.out.join("mbm.csv"), &bench.csv())?;
    let panels: Vec<(String, Vec<crate::plot::LatencyGroup>)> = FAMILIES
        .iter()
        .map(|f| {
            let vamp = bench.vamp_times_us.get(*f).cloned().unwrap_or_default();
            let groups = bench
                .results
                .iter()
                .filter(|r| r.family == *f)
                .map(|r| (r.planner.clone(), r.solved_times_us.clone()))
                .chain(std::iter::once(("VAMP (recorded)".to_string(), vamp)))
                .collect();
            (f.to_string(), groups)
        })
        .collect();
    crate::plot::latency_boxplot_panels(&args.out.join("latency.png"), &panels, (640, 480), 4)?;
    eprintln!("wrote {0}/summary.json, {0}/mbm.csv, {0}/latency.png", args.out.display());
    Ok(())
}
