//! `flashplan bench network`: the learned planner, its encoding and the allocation-free
//! forward on one thread, beside burn's own forward on the same weights (the framework peer)
//! and a paper-sized network, with the machine's own jitter at the forward's duration.
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use flashplan_learned::{
    encode_query, Candidate, LearnedPlanner, ModelCard, ModelSource, NetworkConfig, ProbeSchedule,
};
use flashplan_planning::results::Distribution;
use flashplan_planning::{PlanRequest, QueryPlanner};
use flashplan_robot::RobotModel;
use flashplan_scene::generator::{generate_queries, RandomBoxesV1};
use flashplan_scene::{CollisionChecker, QueryFile};
use serde::Serialize;

use crate::model::FlashPlanNet;
use crate::NetworkError;

/// What to time.
#[derive(Debug, Clone)]
pub struct NetworkBenchSettings {
    /// Fresh random-boxes-v1 queries (one call each, after a warm-up pass).
    pub queries: usize,
    /// Their seed.
    pub seed: u64,
    /// Rounds over all the queries for the best-of-rounds latencies.
    pub rounds: usize,
    /// Queries also run through burn's forward (batch 1).
    pub burn_queries: usize,
}

/// Percentiles of per-call times (us).
#[derive(Debug, Clone, Serialize)]
pub struct Latency {
    /// Median.
    pub median_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Slowest call.
    pub max_us: f64,
    /// p99 / median: the spread.
    pub p99_over_median: f64,
    /// Calls timed.
    pub samples: usize,
}

impl Latency {
    /// The percentiles of `v` ([`Distribution::of`]'s nearest ranks) and their spread.
    pub fn of(v: Vec<f64>) -> Latency {
        let d = Distribution::of(&v);
        Latency {
            median_us: d.median_us,
            p90_us: d.p90_us,
            p99_us: d.p99_us,
            max_us: d.max_us,
            p99_over_median: d.p99_us / d.median_us,
            samples: v.len(),
        }
    }
}

/// The planner's latency, all queries and per mode (whether the straight line was chosen).
#[derive(Debug, Clone, Serialize)]
pub struct PlannerLatency {
    /// All queries.
    #[serde(flatten)]
    pub all: Latency,
    /// Share of the queries whose straight line was chosen.
    pub line_chosen_share: f64,
    /// Those queries (None: none).
    pub line_chosen: Option<Latency>,
    /// The others.
    pub line_not_chosen: Option<Latency>,
}

/// The arithmetic chain's latency: what the machine alone varies.
#[derive(Debug, Clone, Serialize)]
pub struct MachineFloor {
    /// Its percentiles.
    #[serde(flatten)]
    pub latency: Latency,
    /// Dependent multiply-adds per call, sized to the forward's median.
    pub chain_length: u64,
}

/// The shipped model's figures.
#[derive(Debug, Clone, Serialize)]
pub struct ShippedBench {
    /// Which model.
    pub model: String,
    /// Its multiply-adds per forward.
    pub multiply_adds: usize,
    /// The whole learned planner, probe on every query (the default), first round.
    pub planner_latency: PlannerLatency,
    /// The same with the probe only when needed.
    pub planner_latency_probe_when_needed: PlannerLatency,
    /// Rounds over the queries.
    pub rounds: usize,
    /// Each query's fastest call over the rounds (the planner's own cost without preemptions).
    pub planner_latency_best_of_rounds: PlannerLatency,
    /// The same, probe only when needed.
    pub planner_latency_probe_when_needed_best_of_rounds: PlannerLatency,
    /// The forward alone.
    pub forward_only: Latency,
    /// The forward on the first query's inputs, repeated.
    pub forward_same_input_repeated: Latency,
    /// Encoding alone.
    pub encode_only: Latency,
    /// The machine's jitter at the forward's duration.
    pub machine_floor: MachineFloor,
    /// burn's forward on the same weights, batch 1.
    pub burn_forward_batch1: Latency,
}

/// The paper-sized network's figures (fresh weights: latency does not depend on their values).
#[derive(Debug, Clone, Serialize)]
pub struct PaperSizedBench {
    /// Its multiply-adds per forward.
    pub multiply_adds: usize,
    /// The whole learned planner, first round.
    pub planner_latency: PlannerLatency,
    /// The forward alone.
    pub forward_only: Latency,
    /// burn's forward, batch 1.
    pub burn_forward_batch1: Latency,
}

/// The report (`flashplan bench network`'s JSON).
#[derive(Debug, Clone, Serialize)]
pub struct NetworkBench {
    /// Queries timed.
    pub queries: usize,
    /// Their seed.
    pub seed: u64,
    /// Threads (one).
    pub threads: usize,
    /// The shipped model.
    pub shipped: ShippedBench,
    /// A paper-sized network.
    pub paper_sized: PaperSizedBench,
}

/// One probe schedule's planner latencies, all and per mode.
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

    fn summary(self) -> PlannerLatency {
        let share = self.line_chosen.len() as f64 / self.all.len() as f64;
        let mode = |v: Vec<f64>| (!v.is_empty()).then(|| Latency::of(v));
        PlannerLatency {
            all: Latency::of(self.all),
            line_chosen_share: share,
            line_chosen: mode(self.line_chosen),
            line_not_chosen: mode(self.line_not_chosen),
        }
    }
}

/// What one model's timing loop measures.
struct Timings {
    /// Every query, when needed, then the same two best of the rounds.
    planner: [PlannerLatency; 4],
    forward: Latency,
    same: Latency,
    encode: Latency,
    floor: MachineFloor,
}

/// The queries and their checkers.
struct Queries<'a> {
    robot: &'a RobotModel,
    file: QueryFile,
    checkers: Vec<CollisionChecker>,
}

/// Times the model of `source` (card `card`, robot `robot`) and a paper-sized network, on one
/// thread; `progress` is called once per timed model.
pub fn network_bench(
    source: &ModelSource,
    card: &ModelCard,
    robot: &RobotModel,
    settings: &NetworkBenchSettings,
) -> Result<NetworkBench, NetworkError> {
    if settings.queries == 0 || settings.rounds == 0 {
        return Err(NetworkError::Query("the queries and rounds must be at least 1".into()));
    }
    let qs = fresh_queries(robot, settings.queries, settings.seed)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| NetworkError::Query(format!("no thread pool: {e}")))?;
    pool.install(|| {
        let mut shipped = LearnedPlanner::new(source, robot)?;
        let t = one_thread(&qs, &mut shipped, settings.rounds)?;
        let (burn_model, _) = crate::checkpoint::load_burn(source, &crate::device())?;
        let burn_shipped = burn_forward(&qs, &burn_model, &card.network, settings.burn_queries);
        let paper_cfg = NetworkConfig::paper();
        let paper_model = FlashPlanNet::new(&paper_cfg, &crate::device());
        let dir = std::env::temp_dir().join(format!("flashplan-bench-paper-{}", std::process::id()));
        let paper_card = ModelCard::new(paper_cfg.clone(), &card.end_effector, &card.limits);
        crate::checkpoint::save(&dir, &paper_model, &paper_card)?;
        let paper = LearnedPlanner::new(&ModelSource::Dir(dir.clone()), robot);
        let _ = std::fs::remove_dir_all(&dir);
        let p = one_thread(&qs, &mut paper?, settings.rounds)?;
        let burn_paper = burn_forward(&qs, &paper_model, &paper_cfg, settings.burn_queries);
        let [whole, whole_when_needed, best, best_when_needed] = t.planner;
        let [paper_whole, ..] = p.planner;
        Ok(NetworkBench {
            queries: qs.file.queries.len(),
            seed: settings.seed,
            threads: 1,
            shipped: ShippedBench {
                model: source.describe(),
                multiply_adds: card.network.multiply_adds(),
                planner_latency: whole,
                planner_latency_probe_when_needed: whole_when_needed,
                rounds: settings.rounds,
                planner_latency_best_of_rounds: best,
                planner_latency_probe_when_needed_best_of_rounds: best_when_needed,
                forward_only: t.forward,
                forward_same_input_repeated: t.same,
                encode_only: t.encode,
                machine_floor: t.floor,
                burn_forward_batch1: burn_shipped,
            },
            paper_sized: PaperSizedBench {
                multiply_adds: paper_cfg.multiply_adds(),
                planner_latency: paper_whole,
                forward_only: p.forward,
                burn_forward_batch1: burn_paper,
            },
        })
    })
}

fn fresh_queries(robot: &RobotModel, n: usize, seed: u64) -> Result<Queries<'_>, NetworkError> {
    let bad = |e: String| NetworkError::Query(e);
    let file = generate_queries(&RandomBoxesV1::default(), robot, robot.default_floor_z, n, seed, &|| {})
        .map_err(|e| bad(e.to_string()))?;
    let checkers = file
        .queries
        .iter()
        .map(|q| CollisionChecker::new(robot, &q.scene(file.floor_z)).map_err(|e| bad(e.to_string())))
        .collect::<Result<_, _>>()?;
    Ok(Queries { robot, file, checkers })
}

fn one_thread(qs: &Queries, planner: &mut LearnedPlanner, rounds: usize) -> Result<Timings, NetworkError> {
    let (robot, file, checkers) = (qs.robot, &qs.file, &qs.checkers);
    let mut forward = Vec::new();
    let req = PlanRequest::default();
    for (q, c) in file.queries.iter().zip(checkers) {
        planner.plan(c, &q.q_init, &q.q_goal, &req)?; // warm-up
    }
    let net = planner.network().clone();
    let (mut ws, mut raw) = (net.workspace(), flashplan_learned::RawOutput::new());
    let mut grid = vec![0.0f32; net.config().grid_len()];
    let mut probe = vec![0.0f32; net.probe_len()];
    // The machine's own jitter at the forward's duration: a dependent chain of arithmetic (no
    // memory traffic, no branches that depend on data) sized to the forward's median.
    let mut warm = Vec::new();
    for (q, c) in file.queries.iter().zip(checkers).take(200) {
        let ctx = encode_query(robot, net.config(), c, &q.q_init, &q.q_goal, (&mut grid, &mut probe))?;
        let t = Instant::now();
        net.forward(ctx.as_flattened(), &grid, &probe, &mut ws, &mut raw);
        warm.push(t.elapsed().as_secs_f64());
    }
    let chain = floor_chain_length(median(&mut warm));
    // The whole planner, then its encoding, its forward alone and the arithmetic chain, query
    // by query in one loop: the machine's speed drifts over seconds, and separate loops would
    // compare different phases of it. The planner runs with each probe schedule in turn,
    // alternating query by query, over two passes so that each schedule times every query (a
    // second prediction of the same query right after the first would find the caches warm);
    // the parts are recorded in the first pass.
    let (mut encode, mut floor) = (Vec::new(), Vec::new());
    let schedules = [ProbeSchedule::EveryQuery, ProbeSchedule::WhenNeeded];
    let mut timed = [ScheduleTimes::default(), ScheduleTimes::default()];
    // Each query's fastest call per schedule over the rounds, and whether its line was chosen.
    let n = file.queries.len();
    let mut best = [vec![f64::INFINITY; n], vec![f64::INFINITY; n]];
    let mut line_chosen = vec![false; n];
    for pass in 0..2 * rounds {
        for (k, (q, c)) in file.queries.iter().zip(checkers).enumerate() {
            let i = (k + pass) % 2;
            planner.set_probe_schedule(schedules[i]);
            let t = Instant::now();
            let prediction = planner.predict(c, &q.q_init, &q.q_goal)?;
            let us = t.elapsed().as_secs_f64() * 1e6;
            line_chosen[k] = prediction.candidate == Candidate::StraightLine;
            best[i][k] = best[i][k].min(us);
            if pass >= 2 {
                continue; // the parts and the single calls come from the first round
            }
            timed[i].push(us, line_chosen[k]);
            let t = Instant::now();
            let ctx = encode_query(robot, net.config(), c, &q.q_init, &q.q_goal, (&mut grid, &mut probe))?;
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
    let ctx = encode_query(robot, net.config(), c0, &q0.q_init, &q0.q_goal, (&mut grid, &mut probe))?;
    let mut same = Vec::new();
    for _ in 0..file.queries.len() {
        let t = Instant::now();
        net.forward(ctx.as_flattened(), &grid, &probe, &mut ws, &mut raw);
        same.push(t.elapsed().as_secs_f64() * 1e6);
    }
    planner.set_probe_schedule(ProbeSchedule::default());
    let [every_query, when_needed] = timed;
    let best_of = |times: &[f64]| {
        let mut modes = ScheduleTimes::default();
        times.iter().zip(&line_chosen).for_each(|(&us, &line)| modes.push(us, line));
        modes.summary()
    };
    Ok(Timings {
        planner: [every_query.summary(), when_needed.summary(), best_of(&best[0]), best_of(&best[1])],
        forward: Latency::of(forward),
        same: Latency::of(same),
        encode: Latency::of(encode),
        floor: MachineFloor { latency: Latency::of(floor), chain_length: chain },
    })
}

/// burn's forward, batch 1, on the first `n` queries (after 10 to warm up).
fn burn_forward(qs: &Queries, model: &FlashPlanNet, config: &NetworkConfig, n: usize) -> Latency {
    let device = crate::device();
    let mut times = Vec::new();
    let mut grid = vec![0.0f32; config.grid_len()];
    let mut probe = vec![0.0f32; config.probe_len()];
    for (k, (q, c)) in qs.file.queries.iter().zip(&qs.checkers).take(n.max(1) + 10).enumerate() {
        let Ok(ctx) = encode_query(qs.robot, config, c, &q.q_init, &q.q_goal, (&mut grid, &mut probe)) else {
            continue;
        };
        let t = Instant::now();
        black_box(model.forward_one(ctx.as_flattened(), &grid, &probe, &device));
        if k >= 10 {
            times.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    Latency::of(times)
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

/// The encoded inputs and the hot path's raw outputs of `n` fresh queries (seed `seed`), as
/// safetensors at `path` (context, grid, logit, s, q, and choice, detour, probe where the
/// model has them): what `bench/peers/onnxruntime.py` compares onnxruntime against.
pub fn dump_io(path: &Path, source: &ModelSource, robot: &RobotModel, n: usize, seed: u64) -> Result<(), NetworkError> {
    use safetensors::tensor::{serialize, Dtype, TensorView};
    let qs = fresh_queries(robot, n, seed)?;
    let (net, _) = source.load_hot()?;
    let mut grid = vec![0.0f32; net.config().grid_len()];
    let mut probe = vec![0.0f32; net.probe_len()];
    let (mut ws, mut raw) = (net.workspace(), flashplan_learned::RawOutput::new());
    let (mut ctx_all, mut grid_all, mut logit, mut s_all, mut q_all) = (vec![], vec![], vec![], vec![], vec![]);
    let (mut choice_all, mut detour_all, mut probe_all) = (vec![], vec![], vec![]);
    for (q, c) in qs.file.queries.iter().zip(&qs.checkers) {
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
    let n = qs.file.queries.len();
    let cfg = net.config();
    let bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let mut tensors = vec![
        ("context", vec![n, 1, cfg.context_rows, cfg.context_cols], bytes(&ctx_all)),
        ("grid", vec![n, cfg.grid_channels(), cfg.grid, cfg.grid], bytes(&grid_all)),
        ("logit", vec![n, 1], bytes(&logit)),
        ("s", vec![n, cfg.n_points], bytes(&s_all)),
        ("q", vec![n, cfg.hypotheses, cfg.n_points, cfg.context_cols], bytes(&q_all)),
    ];
    for (name, v) in [("choice", &choice_all), ("detour", &detour_all), ("probe", &probe_all)] {
        if !v.is_empty() {
            tensors.push((name, vec![n, v.len() / n], bytes(v)));
        }
    }
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .map(|(name, shape, data)| (name.to_string(), TensorView::new(Dtype::F32, shape.clone(), data).expect("shape")))
        .collect();
    let err = |problem: String| NetworkError::ModelDir { path: path.display().to_string(), problem };
    let bytes = serialize(views, None).map_err(|e| err(format!("cannot write the dump: {e}")))?;
    flashplan_scene::io::write_atomic(path, &bytes).map_err(|e| err(format!("cannot write the dump: {e}")))
}
