//! `flashplan bench robot|collision`: timing loops over fixed inputs, printed as JSON, so peer
//! scripts (bench/peers/) can time other libraries on the same inputs in the same run.
use crate::error::CliResult;
use std::path::PathBuf;

use clap::{Args, Subcommand};
use flashplan_experiments::deadline::{run_deadline_bench, DeadlineBench, DeadlineOptions};
use flashplan_experiments::timing_loops::{random_states, time_collision, time_robot, RobotState};
use flashplan_planning::Stage;
use flashplan_robot::state::states_from_json;
use flashplan_scene::QueryFile;
use serde::Serialize;

use crate::{read_text, write_output, RobotArgs};

#[derive(Subcommand)]
pub enum BenchCommand {
    /// FK, Jacobian, RNEA, CRBA, gravity, ABA and IK on a list of states.
    Robot(RobotBenchArgs),
    /// is_valid and is_motion_valid on the configurations and straight lines of a query file.
    Collision(CollisionBenchArgs),
    /// The certified (continuous-time) check of executed curves against the sampled one on
    /// the same curves, with a 1e-4 rad audit of each.
    Certified(CertifiedBenchArgs),
    /// Every planner on every query, single-threaded: latency.csv, summary.csv, latency.png.
    Planners(crate::bench_planners_cmd::BenchPlannersArgs),
    /// The learned planner's single-query latency (encode + forward + post-process), one
    /// thread, for the shipped model and the paper-sized configuration, beside burn's forward.
    #[cfg(feature = "train")]
    Network(crate::bench_network_cmd::NetworkBenchArgs),
    /// flashplan-verified beside RRT-Connect at the same deadline, same queries, same run:
    /// stage shares, whole-answer latency, dense validation of every returned plan.
    Verified(VerifiedBenchArgs),
    /// Planners on the seven MotionBenchMaker families beside VAMP's recorded figures:
    /// summary.json, mbm.csv, latency.png (one panel per family).
    Mbm(crate::bench_mbm_cmd::MbmBenchArgs),
    /// Fresh queries through every planner, each answer checked, certified and audited;
    /// panics counted; resident memory at the start, the end and its peak.
    Soak(crate::bench_soak_cmd::SoakArgs),
}

#[derive(Args)]
pub struct VerifiedBenchArgs {
    /// Query file.
    #[arg(long)]
    queries: PathBuf,
    /// Output directory: summary.json, answers.csv, latency.png (box plots) and
    /// latency_tail.png (the share of answers slower than t), the last two of the first round.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rounds over all the queries, the same seeds each time (only the timing differs):
    /// success and invalid plans per round and in all, and each query's fastest answer (the
    /// planner's own cost without the VM's preemptions); the first round is reported alone.
    #[arg(long, default_value_t = 1)]
    rounds: usize,
    #[command(flatten)]
    learned: crate::plan_cmd::LearnedArgs,
    #[command(flatten)]
    robot: RobotArgs,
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

#[derive(Args)]
pub struct CertifiedBenchArgs {
    /// Query file.
    #[arg(long)]
    queries: PathBuf,
    /// Planner whose executed curves are checked: `flashplan` (the network's 8-point
    /// trajectories, as predicted) or any classical planner (its paths on the spline).
    #[arg(long, default_value = "flashplan")]
    planner: String,
    /// Time limit per query of a classical planner (s).
    #[arg(long, default_value_t = 1.0)]
    time_limit: f64,
    /// Output file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
    #[command(flatten)]
    learned: crate::plan_cmd::LearnedArgs,
}

pub fn run(cmd: BenchCommand) -> CliResult<()> {
    match cmd {
        BenchCommand::Robot(a) => robot(a),
        BenchCommand::Collision(a) => collision(a),
        BenchCommand::Certified(a) => certified(a),
        BenchCommand::Planners(a) => crate::bench_planners_cmd::run_bench(a),
        #[cfg(feature = "train")]
        BenchCommand::Network(a) => crate::bench_network_cmd::network(a),
        BenchCommand::Verified(a) => verified(a),
        BenchCommand::Mbm(a) => crate::bench_mbm_cmd::run(a),
        BenchCommand::Soak(a) => crate::bench_soak_cmd::run(a),
    }
}

fn robot(args: RobotBenchArgs) -> CliResult<()> {
    let model = args.robot.load()?;
    let states: Vec<RobotState> = match &args.states {
        Some(p) => states_from_json(&read_text(p)?).map_err(|e| format!("{}: {e}", p.display()))?,
        None => random_states(&model, 64),
    };
    let report = time_robot(&model, &states, 2000, 20).ok_or("no states to time")?;
    write_output(&args.out, &serde_json::to_string_pretty(&report).expect("json"))
}

fn collision(args: CollisionBenchArgs) -> CliResult<()> {
    let model = args.robot.load()?;
    let report = time_collision(&model, &QueryFile::from_path(&args.queries)?)?;
    write_output(&args.out, &serde_json::to_string_pretty(&report).expect("json"))
}

fn certified(args: CertifiedBenchArgs) -> CliResult<()> {
    let model = args.robot.load()?;
    let file = QueryFile::from_path(&args.queries)?;
    let checkers = crate::plan_cmd::checkers_per_query(&model, &file)?;
    let mut planner = crate::plan_cmd::make_planner(&args.planner, &args.learned, &model)?;
    let request = flashplan_planning::PlanRequest {
        termination: crate::plan_cmd::termination(args.time_limit, None)?,
        seed: 0,
        simplify: false,
    };
    let mut curves = Vec::new();
    for (k, q) in file.queries.iter().enumerate() {
        let r = planner.plan(&checkers[k], &q.q_init, &q.q_goal, &request)?;
        if r.success {
            curves.push((k, r.executed()?));
        }
    }
    let lines: Vec<_> = file.queries.iter().enumerate().map(|(k, q)| (k, q.q_init, q.q_goal)).collect();
    let report = flashplan_experiments::timing_loops::time_certified(&checkers, &curves, &lines);
    write_output(&args.out, &serde_json::to_string_pretty(&report).expect("json"))
}

/// summary.json: the benchmark and the verified planner's settings.
#[derive(Serialize)]
struct VerifiedSummary<'a> {
    #[serde(flatten)]
    bench: &'a DeadlineBench,
    model: String,
    infeasible_below: f64,
    infeasible_budget_s: f64,
    search_first_s: f64,
    guide_bias: f64,
    guide_radius: f64,
    end_effector: &'static str,
    note: &'static str,
}

fn verified(args: VerifiedBenchArgs) -> CliResult<()> {
    use std::fmt::Write as _;

    if args.rounds == 0 {
        return Err("--rounds must be at least 1".into());
    }
    let robot = args.robot.load()?;
    let file = QueryFile::from_path(&args.queries)?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let mut planners = [
        crate::plan_cmd::make_planner("flashplan-verified", &args.learned, &robot)?,
        crate::plan_cmd::make_planner("rrtconnect", &args.learned, &robot)?,
    ];
    let options = DeadlineOptions { deadline_s: args.learned.deadline, rounds: args.rounds, seed: args.seed };
    let bench = run_deadline_bench(&robot, &file, &mut planners, &options, &mut crate::scene_cmd::Bars::default())?;
    let mut csv = String::from("round,id,planner,success,status,stage,answer_us,plan_valid,feasibility,stage_us\n");
    for a in &bench.answers {
        let stage_us: Vec<String> = a.stage_us.iter().map(|(s, us)| format!("{s}:{us:.1}")).collect();
        let _ = writeln!(
            csv,
            "{},{},{},{},{:?},{},{:.2},{},{},{}",
            a.round,
            a.id,
            a.planner,
            a.success,
            a.status,
            a.stage.map_or("", Stage::name),
            a.answer_us,
            a.plan_valid,
            a.feasibility.map(|f| format!("{f:.4}")).unwrap_or_default(),
            stage_us.join("|")
        );
    }
    let summary = VerifiedSummary {
        bench: &bench,
        model: args.learned.options().model.describe(),
        infeasible_below: args.learned.infeasible_below,
        infeasible_budget_s: args.learned.infeasible_budget,
        search_first_s: args.learned.search_first,
        guide_bias: args.learned.guide_bias,
        guide_radius: args.learned.guide_radius,
        end_effector: robot.end_effector.name(),
        note: "solved, answer_latency(_solved), verified_stage_share: the first round; answer_latency: over the queries with valid start and goal (failures count at their deadline); answer_latency_best_of_rounds: each such query's fastest answer over the rounds (the planner's own cost without the VM's preemptions); solved_by_one_only: per round; RRT-Connect's times exclude its curve certification",
    };
    let text = serde_json::to_string_pretty(&summary).expect("json") + "\n";
    crate::plan_cmd::write_file(&args.out.join("summary.json"), &text)?;
    crate::plan_cmd::write_file(&args.out.join("answers.csv"), &csv)?;
    let groups: Vec<(String, Vec<f64>)> =
        bench.planners.iter().map(|p| p.planner.clone()).zip(bench.first_round_times.iter().cloned()).collect();
    let title = format!("Whole-answer latency, {} queries, deadline {} ms", bench.queries, args.learned.deadline * 1e3);
    crate::plot::latency_boxplot(&args.out.join("latency.png"), &title, &groups)?;
    crate::plot::latency_tail(&args.out.join("latency_tail.png"), &title, &groups)?;
    for p in &bench.planners {
        let (l, s) = (&p.answer_latency, &p.answer_latency_solved);
        eprintln!(
            "{:>18}: solved {}/{} ({} within the deadline), invalid returned {}, latency median {:.0} us, p90 {:.0}, p99 {:.0}, max {:.0}; solved only: median {:.0}, p99 {:.0}",
            p.planner, p.solved, bench.answerable, p.solved_within_deadline, p.invalid_plans_returned,
            l.median_us, l.p90_us, l.p99_us, l.max_us, s.median_us, s.p99_us,
        );
        if args.rounds > 1 {
            let per_round: Vec<String> = p
                .rounds
                .iter()
                .map(|r| format!("{} / p99 {:.0}", r.solved_within_deadline, r.answer_latency.p99_us))
                .collect();
            eprintln!(
                "{:>18}  {} rounds: solved in time / p99 (us) {}; all rounds {} solved, {} invalid; best of rounds median {:.0}, p99 {:.0}",
                "",
                args.rounds,
                per_round.join(", "),
                p.solved_within_deadline_all_rounds,
                p.invalid_plans_returned_all_rounds,
                p.answer_latency_best_of_rounds.median_us,
                p.answer_latency_best_of_rounds.p99_us,
            );
        }
    }
    eprintln!("stages (first round): {}", serde_json::to_string(&bench.stage_share).unwrap_or_default());
    let n = &bench.network_solved;
    eprintln!(
        "answers the network stage solved: {}, its inference median {:.1} us, its dense check median {:.1} us ({:.2}x)",
        n.answers, n.network_us.median_us, n.network_check_us.median_us, n.check_over_network_median,
    );
    let only: Vec<String> = bench.solved_by_one_only.iter().map(|(k, v)| format!("{k} {}", v.len())).collect();
    eprintln!("solved within the deadline by one only (all rounds): {} (summary.json lists them)", only.join(", "));
    Ok(())
}
