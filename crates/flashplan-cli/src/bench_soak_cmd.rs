//! `flashplan bench soak`: fresh random-boxes-v1 queries through every planner, each answer
//! checked at the resolution, certified in continuous time and, where it is not certified,
//! audited at 1e-4 rad; panics caught and counted per query; resident memory reported at the
//! start, the end and its peak between chunks of queries (generated chunk by chunk, so a run of
//! 10^6 queries holds one chunk at a time).
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use clap::Args;
use flashplan_planning::PlanRequest;
use flashplan_robot::RobotModel;
use flashplan_scene::{generate_queries, CollisionChecker, RandomBoxesV1};
use serde::Serialize;

use crate::error::CliResult;
use crate::plan_cmd::{make_planner, termination, LearnedArgs};
use crate::scene_cmd::progress_bar;
use crate::{write_output, RobotArgs};

#[derive(Args)]
pub struct SoakArgs {
    /// Fresh queries per planner.
    #[arg(long, default_value_t = 100_000)]
    queries: usize,
    /// Fresh queries through flashplan-verified.
    #[arg(long, default_value_t = 1_000_000)]
    verified_queries: usize,
    /// Comma-separated planners, or `all` (every classical planner and flashplan-verified).
    #[arg(long, default_value = "all")]
    planners: String,
    /// Time limit per query of the classical planners (s).
    #[arg(long, default_value_t = 0.002)]
    time_limit: f64,
    /// Seed of the queries (chunk c uses seed + c) and the planners (query k: seed + k).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Queries generated at a time.
    #[arg(long, default_value_t = 1000)]
    chunk: usize,
    /// Output file (JSON; default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The classical planners (and the verified planner's fallback) plan with the certified
    /// motion validator (`plan --certified-motions`).
    #[arg(long)]
    certified_motions: bool,
    #[command(flatten)]
    robot: RobotArgs,
    #[command(flatten)]
    learned: LearnedArgs,
}

/// One planner's soak.
#[derive(Debug, Default, Serialize)]
struct PlannerSoak {
    planner: String,
    queries: usize,
    solved: usize,
    /// Answers whose executed curve fails the check at the resolution (0.02 rad).
    invalid_sampled: usize,
    /// Answers that pass it but are not certified in continuous time.
    not_certified: usize,
    /// Of those, the ones a 1e-4 rad audit finds a collision in (true thin contacts).
    audit_failures: usize,
    /// Planning calls that returned an error or panicked (query ids of the first ten).
    errors: usize,
    panics: usize,
    failing_ids: Vec<u64>,
    /// The query ids (0-based over the run) of the first ten invalid answers at 0.02 rad.
    invalid_ids: Vec<u64>,
    /// Resident memory (MiB) at the planner's start, at its end and at its peak between chunks.
    rss_start_mib: f64,
    rss_end_mib: f64,
    rss_peak_mib: f64,
    /// Resident memory after each chunk that completes a tenth of the queries (a high-water
    /// mark that then stays is one large allocation the allocator keeps; a leak keeps climbing).
    rss_tenths_mib: Vec<f64>,
    seconds: f64,
}

/// Resident memory of this process (MiB; 0 where /proc is missing).
fn rss_mib() -> f64 {
    let pages = std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1).and_then(|v| v.parse::<f64>().ok()))
        .unwrap_or(0.0);
    pages * 4096.0 / (1024.0 * 1024.0)
}

pub fn run(args: SoakArgs) -> CliResult<()> {
    if args.chunk == 0 {
        return Err("--chunk must be at least 1".into());
    }
    let robot = args.robot.load()?;
    let names: Vec<String> = if args.planners == "all" {
        let mut n: Vec<String> = flashplan_planning::PLANNER_NAMES.iter().map(|s| s.to_string()).collect();
        n.push("flashplan-verified".into());
        n
    } else {
        args.planners.split(',').map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect()
    };
    let mut report = Vec::new();
    for name in &names {
        let count = if name == "flashplan-verified" { args.verified_queries } else { args.queries };
        report.push(soak(&args, &robot, name, count)?);
    }
    write_output(&args.out, &serde_json::to_string_pretty(&report).expect("json"))
}

fn soak(args: &SoakArgs, robot: &RobotModel, name: &str, count: usize) -> CliResult<PlannerSoak> {
    let mut planner = make_planner(name, &args.learned, robot)?;
    let request = PlanRequest { termination: termination(args.time_limit, None)?, seed: args.seed, simplify: false };
    let floor = robot.default_floor_z;
    let mut s = PlannerSoak { planner: name.into(), rss_start_mib: rss_mib(), ..PlannerSoak::default() };
    s.rss_peak_mib = s.rss_start_mib;
    let started = std::time::Instant::now();
    let bar = progress_bar(count as u64, name);
    let mut checker: Option<CollisionChecker> = None;
    for (c, first) in (0..count).step_by(args.chunk).enumerate() {
        let n = args.chunk.min(count - first);
        let file = generate_queries(&RandomBoxesV1::default(), robot, floor, n, args.seed + c as u64, &|| {})?;
        for (k, q) in file.queries.iter().enumerate() {
            let scene = q.scene(floor);
            let checker = match &mut checker {
                Some(ch) => {
                    ch.set_scene(&scene);
                    ch
                }
                None => checker.insert(CollisionChecker::new(robot, &scene)?),
            };
            // The planner's motion validator as asked; the verdicts below sample and certify
            // on their own.
            checker.set_certified_motions(args.certified_motions);
            let req = PlanRequest { seed: args.seed + (first + k) as u64, ..request.clone() };
            let id = (first + k) as u64;
            s.queries += 1;
            let answer = catch_unwind(AssertUnwindSafe(|| planner.plan(checker, &q.q_init, &q.q_goal, &req)));
            checker.set_certified_motions(false);
            match answer {
                Ok(Ok(r)) if r.success => {
                    s.solved += 1;
                    let curve = r.executed().ok().filter(|c| c.is_valid(checker));
                    let Some(curve) = curve else {
                        s.invalid_sampled += 1;
                        if s.invalid_ids.len() < 10 {
                            s.invalid_ids.push(id);
                        }
                        continue;
                    };
                    if !curve.is_certified(checker) {
                        s.not_certified += 1;
                        let audit = curve.dense_samples(1e-4).into_iter().all(|t| checker.is_valid(&curve.position(t)));
                        s.audit_failures += !audit as usize;
                    }
                }
                Ok(Ok(_)) => {}
                Ok(Err(_)) => {
                    s.errors += 1;
                    if s.failing_ids.len() < 10 {
                        s.failing_ids.push(id);
                    }
                }
                Err(_) => {
                    s.panics += 1;
                    if s.failing_ids.len() < 10 {
                        s.failing_ids.push(id);
                    }
                }
            }
            bar.inc(1);
        }
        let rss = rss_mib();
        s.rss_peak_mib = s.rss_peak_mib.max(rss);
        if (first + n) * 10 / count > first * 10 / count {
            s.rss_tenths_mib.push(rss);
        }
    }
    bar.finish_and_clear();
    s.rss_end_mib = rss_mib();
    s.seconds = started.elapsed().as_secs_f64();
    eprintln!(
        "{name}: {} queries, {} solved, {} invalid at 0.02 rad, {} not certified ({} fail the 1e-4 rad audit), {} errors, {} panics; RSS {:.1} -> {:.1} MiB (peak {:.1})",
        s.queries, s.solved, s.invalid_sampled, s.not_certified, s.audit_failures, s.errors, s.panics, s.rss_start_mib, s.rss_end_mib, s.rss_peak_mib
    );
    let tenths: Vec<String> = s.rss_tenths_mib.iter().map(|r| format!("{r:.1}")).collect();
    eprintln!("{name}: RSS after each tenth of the queries (MiB): {}", tenths.join(", "));
    Ok(s)
}
