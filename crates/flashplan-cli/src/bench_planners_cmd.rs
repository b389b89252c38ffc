//! `flashplan bench planners` (Fig. 4): planners on the same queries, their latency files and
//! box plot ([`flashplan_experiments::planners_bench`]).
use std::path::PathBuf;

use clap::Args;
use flashplan_experiments::planners_bench::run_planners_bench;
use flashplan_planning::planners::PAPER_PLANNERS;
use flashplan_scene::QueryFile;

use crate::error::CliResult;
use crate::plan_cmd::{check_planner, checkers_per_query, make_planner, termination, write_file, LearnedArgs};
use crate::scene_cmd::Bars;
use crate::RobotArgs;

#[derive(Args)]
pub struct BenchPlannersArgs {
    /// Query file.
    #[arg(long)]
    queries: PathBuf,
    /// Comma-separated planner names, or `all` (the paper's eight and flashplan; its
    /// "solved" is "predicted feasible").
    #[arg(long, default_value = "all")]
    planners: String,
    /// Time limit per query (s).
    #[arg(long, default_value_t = 2.0)]
    time_limit: f64,
    /// Seed; query k plans with seed + k.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output directory: latency.csv, summary.csv, latency.png.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    learned: LearnedArgs,
    #[command(flatten)]
    robot: RobotArgs,
}

pub fn run_bench(args: BenchPlannersArgs) -> CliResult<()> {
    let all = args.planners == "all";
    let names: Vec<String> = if all {
        PAPER_PLANNERS.iter().chain(&["flashplan"]).map(|s| s.to_string()).collect()
    } else {
        args.planners.split(',').map(|s| s.trim().to_string()).collect()
    };
    for n in &names {
        check_planner(n)?;
    }
    let term = termination(args.time_limit, None)?;
    let robot = args.robot.load()?;
    // Every planner is built before any runs, so a model that does not fit the robot is
    // reported at once, not after the others' minutes of work. `all` leaves such a model out.
    let mut planners = Vec::new();
    for name in names {
        match make_planner(&name, &args.learned, &robot) {
            Ok(planner) => planners.push((name, planner)),
            Err(e) if all && name == "flashplan" => eprintln!("note: `all` runs without flashplan here: {e}"),
            Err(e) => return Err(e),
        }
    }
    let file = QueryFile::from_path(&args.queries)?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let checkers = checkers_per_query(&robot, &file)?;
    let bench = run_planners_bench(&mut planners, &file, &checkers, &term, args.seed, &mut Bars::default())?;
    for p in &bench.planners {
        let d = &p.latency;
        eprintln!(
            "{:>12}: {}/{} solved, median {:.0} us, p90 {:.0}, p99 {:.0}, max {:.0}",
            p.planner, p.solved, p.queries, d.median_us, d.p90_us, d.p99_us, d.max_us
        );
    }
    let groups: Vec<(String, Vec<f64>)> =
        bench.planners.iter().map(|p| (p.planner.clone(), p.solved_times_us.clone())).collect();
    write_file(&args.out.join("latency.csv"), &bench.latency_csv())?;
    write_file(&args.out.join("summary.csv"), &bench.summary_csv())?;
    let title = format!("Planning time on {} ({} queries, solved only)", file.name, file.queries.len());
    crate::plot::latency_boxplot(&args.out.join("latency.png"), &title, &groups)?;
    eprintln!("wrote {0}/latency.csv, {0}/summary.csv, {0}/latency.png", args.out.display());
    Ok(())
}
