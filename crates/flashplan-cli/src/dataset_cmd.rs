//! `flashplan dataset generate|merge`.
use crate::error::{CliError, CliResult};
use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand};
use flashplan_dataset::generate::{generate, Counts, ExpertConfig, Scenes};
use flashplan_dataset::store::{read, write, Meta, GENERATOR_VERSION};

use crate::scene_cmd::progress_bar;
use crate::RobotArgs;

#[derive(Subcommand)]
pub enum DatasetCommand {
    /// Label random-boxes-v1 (or --generator random-primitives-v1) queries with the RRT-Connect
    /// expert (all cores).
    Generate(GenerateArgs),
    /// Merge shards (from `--shard i/n`) into one dataset, identical to an unsharded run.
    Merge(MergeArgs),
}

#[derive(Args)]
pub struct GenerateArgs {
    /// Query ids 0..N are labelled (the few whose reduced path is invalid are dropped and counted).
    #[arg(long)]
    samples: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    out: PathBuf,
    /// `i/n`: only ids with id % n == i.
    #[arg(long)]
    shard: Option<String>,
    /// Generate in N shards, each written to OUT/shards/i-of-N as it completes, then merged
    /// into OUT: a killed run started again with the same arguments skips the shards already
    /// written and ends with the same dataset.
    #[arg(long, conflicts_with = "shard")]
    resume_shards: Option<usize>,
    /// Expert budget (RRT-Connect iterations).
    #[arg(long, default_value_t = ExpertConfig::default().max_iterations)]
    expert_iterations: u64,
    /// Expert runs on a query whose first solution detours (other seeds, same budget); the
    /// shortest shortcut path is the label (1 = a single run).
    #[arg(long, default_value_t = ExpertConfig::default().restarts)]
    expert_restarts: usize,
    /// The scenes: random-boxes-v1 (axis-aligned boxes, SPEC 2) or random-primitives-v1
    /// (rotated boxes, cylinders, capsules, spheres; the same placement).
    #[arg(long, default_value = "random-boxes-v1", value_parser = Scenes::NAMES)]
    generator: String,
    #[command(flatten)]
    robot: RobotArgs,
}

#[derive(Args)]
pub struct MergeArgs {
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Shard directories.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
}

pub fn run(cmd: DatasetCommand) -> CliResult<()> {
    match cmd {
        DatasetCommand::Generate(a) => run_generate(a),
        DatasetCommand::Merge(a) => run_merge(a),
    }
}

fn parse_shard(s: &str) -> CliResult<(usize, usize)> {
    let (i, n) = s.split_once('/').ok_or_else(|| CliError::from(format!("--shard `{s}`: expected i/n")))?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| format!("--shard `{s}`: bad i"))?,
        n.trim().parse().map_err(|_| format!("--shard `{s}`: bad n"))?,
    );
    if n == 0 || i >= n {
        return Err(format!("--shard `{s}`: need 0 <= i < n").into());
    }
    Ok((i, n))
}

fn run_generate(args: GenerateArgs) -> CliResult<()> {
    if args.samples == 0 {
        return Err("--samples must be at least 1".into());
    }
    if args.expert_restarts == 0 {
        return Err("--expert-restarts must be at least 1 (1 = a single expert run)".into());
    }
    let robot = args.robot.load()?;
    let expert = ExpertConfig {
        max_iterations: args.expert_iterations,
        restarts: args.expert_restarts,
        scenes: Scenes::parse(&args.generator)?,
        ..ExpertConfig::default()
    };
    if let Some(n) = args.resume_shards {
        if n == 0 {
            return Err("--resume-shards must be at least 1".into());
        }
        let mut dirs = Vec::new();
        for i in 0..n {
            let dir = args.out.join("shards").join(format!("{i}-of-{n}"));
            let name = format!("{i}/{n}");
            // A shard counts as done when it reads back whole with this run's settings.
            let done = read(&dir).is_ok_and(|(_, m)| {
                m.seed == args.seed
                    && m.expert == expert
                    && m.shard.as_deref() == Some(name.as_str())
                    && m.end_effector == robot.end_effector.name()
                    && m.limits == robot.limit_profile.name()
                    && m.counts.requested == (0..args.samples).filter(|id| id % n == i).count()
            });
            if done {
                eprintln!("shard {name}: already written, skipped");
            } else {
                generate_shard(&args, &robot, &expert, (i, n), &dir)?;
            }
            dirs.push(dir);
        }
        return merge(&dirs, &args.out);
    }
    let shard = args.shard.as_deref().map(parse_shard).transpose()?.unwrap_or((0, 1));
    generate_shard(&args, &robot, &expert, shard, &args.out)
}

/// Labels shard `shard` of the run and writes it into `out`.
fn generate_shard(
    args: &GenerateArgs,
    robot: &flashplan_robot::RobotModel,
    expert: &ExpertConfig,
    shard: (usize, usize),
    out: &std::path::Path,
) -> CliResult<()> {
    let expert = *expert;
    let t0 = Instant::now();
    let expected = (0..args.samples).filter(|id| id % shard.1 == shard.0).count();
    let bar = progress_bar(expected as u64, "labelling");
    let (samples, counts) =
        generate(robot, robot.default_floor_z, args.samples, args.seed, shard, &expert, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let mut times: Vec<f64> = samples.iter().map(|s| s.expert_us).collect();
    times.sort_by(f64::total_cmp);
    let meta = Meta {
        generator: GENERATOR_VERSION.to_string(),
        seed: args.seed,
        end_effector: robot.end_effector.name().into(),
        limits: robot.limit_profile.name().into(),
        floor_z: robot.default_floor_z,
        expert,
        feasible_fraction: counts.feasible as f64 / counts.samples.max(1) as f64,
        counts: counts.clone(),
        shard: (shard.1 > 1 || args.shard.is_some()).then(|| format!("{}/{}", shard.0, shard.1)),
        seconds: t0.elapsed().as_secs_f64(),
        expert_median_us: times.get(times.len() / 2).copied().unwrap_or(0.0),
    };
    write(out, &samples, &meta)?;
    eprintln!(
        "{} samples ({} feasible, {} infeasible, {} dropped; train/val/test {}/{}/{}) in {:.1} s -> {}",
        counts.samples,
        counts.feasible,
        counts.infeasible,
        counts.dropped,
        counts.train,
        counts.val,
        counts.test,
        meta.seconds,
        out.display()
    );
    Ok(())
}

fn run_merge(args: MergeArgs) -> CliResult<()> {
    merge(&args.shards, &args.out)
}

/// Merges the shard directories `shards` into `out`.
fn merge(shards: &[PathBuf], out: &std::path::Path) -> CliResult<()> {
    let mut all = Vec::new();
    let mut metas = Vec::new();
    for dir in shards {
        let (s, m) = read(dir)?;
        all.extend(s);
        metas.push(m);
    }
    let first = metas[0].clone();
    for m in &metas[1..] {
        if m.seed != first.seed
            || m.expert != first.expert
            || m.end_effector != first.end_effector
            || m.limits != first.limits
        {
            return Err("shards differ in seed, expert, end effector or limits".into());
        }
    }
    all.sort_by_key(|s| s.id);
    if all.windows(2).any(|w| w[0].id == w[1].id) {
        return Err("shards overlap (a sample id appears twice)".into());
    }
    let mut counts = Counts {
        requested: metas.iter().map(|m| m.counts.requested).sum(),
        dropped: metas.iter().map(|m| m.counts.dropped).sum(),
        ..Counts::default()
    };
    counts.tally(&all);
    let meta = Meta {
        counts: counts.clone(),
        feasible_fraction: counts.feasible as f64 / counts.samples.max(1) as f64,
        shard: None,
        seconds: metas.iter().map(|m| m.seconds).sum(),
        expert_median_us: first.expert_median_us,
        ..first
    };
    write(out, &all, &meta)?;
    eprintln!("merged {} shards: {} samples -> {}", metas.len(), counts.samples, out.display());
    Ok(())
}
