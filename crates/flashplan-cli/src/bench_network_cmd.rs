//! `flashplan bench network` (the `train` feature): the hot path's forward and the learned
//! planner beside burn's own forward on the same weights, and a paper-sized network
//! ([`flashplan_train::bench`]).
use std::path::PathBuf;

use clap::Args;
use flashplan_learned::ModelSource;
use flashplan_train::bench::{dump_io, network_bench, NetworkBenchSettings};

use crate::error::CliResult;
use crate::write_output;

#[derive(Args)]
pub struct NetworkBenchArgs {
    /// Fresh random-boxes-v1 queries to time (one call each, after a warm-up pass).
    #[arg(long, default_value_t = 2000)]
    queries: usize,
    /// Rounds over all the queries for the planner's best-of-rounds latencies (each query's
    /// fastest call: its own cost without the VM's preemptions; the first round is also
    /// reported alone).
    #[arg(long, default_value_t = 3)]
    rounds: usize,
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Queries also run through burn's own forward (batch 1), the framework peer.
    #[arg(long, default_value_t = 200)]
    burn_queries: usize,
    /// FlashPlan model directory (default: the embedded default model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Output file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write the encoded inputs and the hot path's raw outputs of every query
    /// (safetensors: context, grid, logit, s, q) for bench/peers/onnxruntime.py.
    #[arg(long)]
    dump: Option<PathBuf>,
}

pub fn network(args: NetworkBenchArgs) -> CliResult<()> {
    if args.queries == 0 {
        return Err("--queries must be at least 1".into());
    }
    if args.rounds == 0 {
        return Err("--rounds must be at least 1".into());
    }
    let source = ModelSource::from_option(args.model.as_deref());
    let (card, _) = source.read()?;
    let robot = crate::network_cmd::dataset_robot(&card.end_effector, &card.limits)?;
    if let Some(path) = &args.dump {
        dump_io(path, &source, &robot, args.queries, args.seed)?;
    }
    let settings = NetworkBenchSettings {
        queries: args.queries,
        seed: args.seed,
        rounds: args.rounds,
        burn_queries: args.burn_queries,
    };
    let report = network_bench(&source, &card, &robot, &settings)?;
    write_output(&args.out, &serde_json::to_string_pretty(&report).expect("json"))?;
    let (s, p) = (&report.shipped, &report.paper_sized);
    eprintln!(
        "shipped: planner median {:.1} us (p99 {:.1}, max {:.1}; probe only when needed: median {:.1}, p99 {:.1}), forward {:.1} us, burn forward {:.1} us; paper-sized: planner median {:.1} us, burn {:.1} us",
        s.planner_latency.all.median_us,
        s.planner_latency.all.p99_us,
        s.planner_latency.all.max_us,
        s.planner_latency_probe_when_needed.all.median_us,
        s.planner_latency_probe_when_needed.all.p99_us,
        s.forward_only.median_us,
        s.burn_forward_batch1.median_us,
        p.planner_latency.all.median_us,
        p.burn_forward_batch1.median_us,
    );
    Ok(())
}
