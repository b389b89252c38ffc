//! `flashplan bench network` (the `train` feature): the hot path's forward and the learned
//! planner beside burn's own forward on the same weights, and a paper-sized network.
use crate::error::CliResult;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use serde_json::{json, Value};

use flashplan_robot::RobotModel;
use flashplan_scene::{CollisionChecker, QueryFile};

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

/// Percentiles of per-call times in microseconds.
fn summarize_us(mut v: Vec<f64>) -> Value {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    json!({"median_us": q(0.5), "p90_us": q(0.9), "p99_us": q(0.99), "max_us": q(1.0),
           "p99_over_median": q(0.99) / q(0.5), "samples": v.len()})
}

/// One probe schedule's planner latencies, all and per mode (whether the line was chosen).
#[derive(Default)]
struct ScheduleTimes {
    all: Vec<f64>,
    line_chosen: Vec<f64>,
    line_not_chosen: Vec<f64>,
}

impl ScheduleTimes {
    fn push(&mut self, us: f64, line_chosen: bool) {
        self.all.push(us);
        if line_chosen { &mut self.line_chosen } else { &mut self.line_not_chosen }.push(us);
    }

    fn summary(self) -> Value {
        let share = self.line_chosen.len() as f64 / self.all.len() as f64;
        let mode = |v: Vec<f64>| if v.is_empty() { Value::Null } else { summarize_us(v) };
        let mut all = summarize_us(self.all);
        all["line_chosen_share"] = json!(share);
        all["line_chosen"] = mode(self.line_chosen);
        all["line_not_chosen"] = mode(self.line_not_chosen);
        all
    }
}

pub fn network(args: NetworkBenchArgs) -> CliResult<()> {
    use flashplan_learned::{encode_query, LearnedPlanner, ModelSource, NetworkConfig, ProbeSchedule};
    use flashplan_planning::{PlanRequest, QueryPlanner};
    use flashplan_scene::generator::{generate_queries, RandomBoxesV1};
    use flashplan_train::model::FlashPlanNet;

    if args.queries == 0 {
        return Err("--queries must be at least 1".into());
    }
    let source = ModelSource::from_option(args.model.as_deref());
    let (card, _) = source.read()?;
    let robot = crate::network_cmd::dataset_robot(&card.end_effector, &card.limits)?;
    let file =
        generate_queries(&RandomBoxesV1::default(), &robot, robot.default_floor_z, args.queries, args.seed, &|| {})?;
    let checkers = crate::plan_cmd::checkers_per_query(&robot, &file)?;
    // Everything below on this thread only.
    // The planner (every query, when needed, then the same two best of the rounds), forward,
    // same input repeated, encode, machine floor.
    type Timings = ([Value; 4], Value, Value, Value, Value);
    if args.rounds == 0 {
        return Err("--rounds must be at least 1".into());
    }
    let rounds = args.rounds;
    let one_thread = |planner: &mut LearnedPlanner| -> CliResult<Timings> {
        let mut forward = Vec::new();
        let req = PlanRequest::default();
        for (q, c) in file.queries.iter().zip(&checkers) {
            planner.plan(c, &q.q_init, &q.q_goal, &req)?;
            // warm-up
        }
        let net = planner.network().clone();
        let (mut ws, mut raw) = (net.workspace(), flashplan_learned::RawOutput::new());
        let mut grid = vec![0.0f32; net.config().grid_len()];
        let mut probe = vec![0.0f32; net.probe_len()];
        // The machine's own jitter at the forward's duration: a dependent chain of arithmetic
        // (no memory traffic, no branches that depend on data) sized to the forward's median.
        let mut warm = Vec::new();
        for (q, c) in file.queries.iter().zip(&checkers).take(200) {
            let ctx = encode_query(&robot, net.config(), c, &q.q_init, &q.q_goal, (&mut grid, &mut probe))?;
            let t = Instant::now();
            net.forward(ctx.as_flattened(), &grid, &probe, &mut ws, &mut raw);
            warm.push(t.elapsed().as_secs_f64());
        }
        let chain = floor_chain_length(median(&mut warm));
        // The whole planner, then its encoding, its forward alone and the arithmetic chain,
        // query by query in one loop: the machine's speed drifts over seconds, and separate
        // loops would compare different phases of it. The planner runs with each probe
        // schedule in turn, alternating query by query, over two passes so that each schedule
        // times every query (a second prediction of the same query right after the first
        // would find the caches warm); the parts are recorded in the first pass.
        let (mut encode, mut floor) = (Vec::new(), Vec::new());
        let schedules = [ProbeSchedule::EveryQuery, ProbeSchedule::WhenNeeded];
        let mut timed = [ScheduleTimes::default(), ScheduleTimes::default()];
        // Each query's fastest call per schedule over the rounds, and whether its line was chosen.
        let n = file.queries.len();
        let mut best = [vec![f64::INFINITY; n], vec![f64::INFINITY; n]];
        let mut line_chosen = vec![false; n];
        for pass in 0..2 * rounds {
            for (k, (q, c)) in file.queries.iter().zip(&checkers).enumerate() {
                let i = (k + pass) % 2;
                planner.set_probe_schedule(schedules[i]);
                let t = Instant::now();
                let prediction = planner.predict(c, &q.q_init, &q.q_goal)?;
                let us = t.elapsed().as_secs_f64() * 1e6;
                line_chosen[k] = prediction.candidate == flashplan_learned::Candidate::StraightLine;
                best[i][k] = best[i][k].min(us);
                if pass >= 2 {
                    continue; // the parts and the single calls come from the first round
                }
                timed[i].push(us, line_chosen[k]);
                let t = Instant::now();
                let ctx = encode_query(&robot, net.config(), c, &q.q_init, &q.q_goal, (&mut grid, &mut probe))?;
                let encoded = t.elapsed().as_secs_f64() * 1e6;
                let t = Instant::now();
                net.forward(ctx.as_flattened(), &grid, &probe, &mut ws, &mut raw);
                let forwarded = t.elapsed().as_secs_f64() * 1e6;
                let t = Instant::now();
                black_box(arithmetic_chain(chain));
                if pass == 0 {
                    floor.push(t.elapsed().as_secs_f64() * 1e6);
                    encode.push(encoded);
                    forward.push(forwarded);
                }
            }
        }
        // The first query's inputs, repeated: what is left of the spread is the machine's.
        let (q0, c0) = (&file.queries[0], &checkers[0]);
        let ctx = encode_query(&robot, net.config(), c0, &q0.q_init, &q0.q_goal, (&mut grid, &mut probe))?;
        let mut same = Vec::new();
        for _ in 0..file.queries.len() {
            let t = Instant::now();
            net.forward(ctx.as_flattened(), &grid, &probe, &mut ws, &mut raw);
            same.push(t.elapsed().as_secs_f64() * 1e6);
        }
        planner.set_probe_schedule(ProbeSchedule::default());
        let [every_query, when_needed] = timed;
        let mut floor = summarize_us(floor);
        floor["chain_length"] = json!(chain);
        let best_of = |times: &[f64]| {
            let mut modes = ScheduleTimes::default();
            times.iter().zip(&line_chosen).for_each(|(&us, &line)| modes.push(us, line));
            modes.summary()
        };
        let planner_latency = [every_query.summary(), when_needed.summary(), best_of(&best[0]), best_of(&best[1])];
        Ok((planner_latency, summarize_us(forward), summarize_us(same), summarize_us(encode), floor))
    };
    let burn_forward = |model: &FlashPlanNet, model_config: &NetworkConfig| -> Value {
        let device = flashplan_train::device();
        let mut times = Vec::new();
        let mut grid = vec![0.0f32; model_config.grid_len()];
        let mut probe = vec![0.0f32; model_config.probe_len()];
        for (k, (q, c)) in file.queries.iter().zip(&checkers).take(args.burn_queries.max(1) + 10).enumerate() {
            let ctx = encode_query(&robot, model_config, c, &q.q_init, &q.q_goal, (&mut grid, &mut probe))
                .expect("encoded above");
            let t = Instant::now();
            black_box(model.forward_one(ctx.as_flattened(), &grid, &probe, &device));
            if k >= 10 {
                times.push(t.elapsed().as_secs_f64() * 1e6); // the first 10 warm up
            }
        }
        summarize_us(times)
    };
    if let Some(path) = &args.dump {
        dump_inputs(path, &source, &robot, &file, &checkers)?;
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().map_err(|e| e.to_string())?;
    let report = pool.install(|| -> CliResult<Value> {
        let mut shipped = LearnedPlanner::new(&source, &robot)?;
        let ([whole, whole_when_needed, best, best_when_needed], forward, same, encode, floor) =
            one_thread(&mut shipped)?;
        let (burn_model, _) = flashplan_train::checkpoint::load_burn(&source, &flashplan_train::device())?;
        let burn_shipped = burn_forward(&burn_model, &card.network);
        // Paper-sized: freshly initialized weights (latency does not depend on their values).
        let paper_cfg = NetworkConfig::paper();
        let paper_model = FlashPlanNet::new(&paper_cfg, &flashplan_train::device());
        let dir = std::env::temp_dir().join(format!("flashplan-bench-paper-{}", std::process::id()));
        flashplan_train::checkpoint::save(
            &dir,
            &paper_model,
            &flashplan_learned::ModelCard::new(paper_cfg.clone(), &card.end_effector, &card.limits),
        )?;
        let mut paper = LearnedPlanner::new(&ModelSource::Dir(dir.clone()), &robot)?;
        let ([paper_whole, ..], paper_forward, _, _, _) = one_thread(&mut paper)?;
        let burn_paper = burn_forward(&paper_model, &paper_cfg);
        let _ = std::fs::remove_dir_all(&dir);
        Ok(json!({
            "queries": file.queries.len(), "seed": args.seed, "threads": 1,
            "shipped": {"model": source.describe(), "multiply_adds": card.network.multiply_adds(),
                        "planner_latency": whole, "planner_latency_probe_when_needed": whole_when_needed,
                        "rounds": rounds, "planner_latency_best_of_rounds": best,
                        "planner_latency_probe_when_needed_best_of_rounds": best_when_needed,
                        "forward_only": forward, "forward_same_input_repeated": same,
                        "encode_only": encode, "machine_floor": floor,
                        "burn_forward_batch1": burn_shipped},
            "paper_sized": {"multiply_adds": paper_cfg.multiply_adds(), "planner_latency": paper_whole,
                            "forward_only": paper_forward, "burn_forward_batch1": burn_paper},
        }))
    })?;
    write_output(&args.out, &serde_json::to_string_pretty(&report).expect("json"))?;
    let m = |v: &Value| v["median_us"].as_f64().unwrap_or(f64::NAN);
    eprintln!(
        "shipped: planner median {:.1} us (p99 {:.1}, max {:.1}; probe only when needed: median {:.1}, p99 {:.1}), forward {:.1} us, burn forward {:.1} us; paper-sized: planner median {:.1} us, burn {:.1} us",
        m(&report["shipped"]["planner_latency"]),
        report["shipped"]["planner_latency"]["p99_us"].as_f64().unwrap_or(f64::NAN),
        report["shipped"]["planner_latency"]["max_us"].as_f64().unwrap_or(f64::NAN),
        m(&report["shipped"]["planner_latency_probe_when_needed"]),
        report["shipped"]["planner_latency_probe_when_needed"]["p99_us"].as_f64().unwrap_or(f64::NAN),
        m(&report["shipped"]["forward_only"]),
        m(&report["shipped"]["burn_forward_batch1"]),
        m(&report["paper_sized"]["planner_latency"]),
        m(&report["paper_sized"]["burn_forward_batch1"]),
    );
    Ok(())
}

/// The median of `v` (sorts it).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `n` dependent multiply-adds: work whose duration nothing but the machine can vary.
fn arithmetic_chain(n: u64) -> f64 {
    let (mut a, b) = (black_box(1.0f64), black_box(1.000_000_1f64));
    for _ in 0..n {
        a = a.mul_add(b, 1e-9);
    }
    a
}

/// The [`arithmetic_chain`] length that takes about `seconds` (median of a few timings).
fn floor_chain_length(seconds: f64) -> u64 {
    const PROBE: u64 = 100_000;
    let mut times: Vec<f64> = (0..15)
        .map(|_| {
            let t = Instant::now();
            black_box(arithmetic_chain(PROBE));
            t.elapsed().as_secs_f64()
        })
        .collect();
    ((seconds / median(&mut times).max(1e-9)) * PROBE as f64).round().max(1.0) as u64
}

/// Encoded inputs and hot-path outputs of every query, as safetensors.
fn dump_inputs(
    path: &std::path::Path,
    source: &flashplan_learned::ModelSource,
    robot: &RobotModel,
    file: &QueryFile,
    checkers: &[CollisionChecker],
) -> CliResult<()> {
    use flashplan_learned::encode_query;
    use safetensors::tensor::{serialize_to_file, Dtype, TensorView};
    let (net, _) = source.load_hot()?;
    let mut grid = vec![0.0f32; net.config().grid_len()];
    let mut probe = vec![0.0f32; net.probe_len()];
    let (mut ws, mut raw) = (net.workspace(), flashplan_learned::RawOutput::new());
    let (mut ctx_all, mut grid_all, mut logit, mut s_all, mut q_all) = (vec![], vec![], vec![], vec![], vec![]);
    let (mut choice_all, mut detour_all, mut probe_all) = (vec![], vec![], vec![]);
    for (q, c) in file.queries.iter().zip(checkers) {
        let ctx = encode_query(robot, net.config(), c, &q.q_init, &q.q_goal, (&mut grid, &mut probe))?;
        net.forward(ctx.as_flattened(), &grid, &probe, &mut ws, &mut raw);
        ctx_all.extend_from_slice(ctx.as_flattened());
        grid_all.extend_from_slice(&grid);
        probe_all.extend_from_slice(&probe);
        logit.push(raw.feasibility_logit);
        s_all.extend_from_slice(&raw.s);
        q_all.extend_from_slice(&raw.q);
        choice_all.extend_from_slice(&raw.choice);
        detour_all.extend_from_slice(&raw.detour);
    }
    let n = file.queries.len();
    let cfg = net.config();
    let bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let mut tensors = vec![
        ("context", vec![n, 1, cfg.context_rows, cfg.context_cols], bytes(&ctx_all)),
        ("grid", vec![n, cfg.grid_channels(), cfg.grid, cfg.grid], bytes(&grid_all)),
        ("logit", vec![n, 1], bytes(&logit)),
        ("s", vec![n, cfg.n_points], bytes(&s_all)),
        ("q", vec![n, cfg.hypotheses, cfg.n_points, cfg.context_cols], bytes(&q_all)),
    ];
    if !choice_all.is_empty() {
        tensors.push(("choice", vec![n, choice_all.len() / n], bytes(&choice_all)));
    }
    if !detour_all.is_empty() {
        tensors.push(("detour", vec![n, detour_all.len() / n], bytes(&detour_all)));
    }
    if !probe_all.is_empty() {
        tensors.push(("probe", vec![n, probe_all.len() / n], bytes(&probe_all)));
    }
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .map(|(name, shape, data)| (name.to_string(), TensorView::new(Dtype::F32, shape.clone(), data).expect("shape")))
        .collect();
    Ok(serialize_to_file(views, None, path).map_err(|e| format!("cannot write {}: {e}", path.display()))?)
}
