//! Expert dataset generation (SPEC 4): random-boxes-v1 (or random-primitives-v1: rotated boxes,
//! cylinders, capsules, spheres) queries labelled by RRT-Connect with a fixed ITERATION budget
//! (wall-clock budgets would make labels depend on the machine).
//! - failure: infeasible, all path points q_init, s_i = i / (N - 1);
//! - success: shortcut, RDP (tolerance 0.05 rad), re-timed by normalized arc length; shorter
//!   paths are padded by repeating the last point at s = 1, longer ones reduced to N by RDP with
//!   a target count; a reduced path must still be valid (polyline at the checker's resolution),
//!   else the sample is dropped and counted.
//!
//! Sample `id` depends only on (seed, id): the output is identical for any thread count, and
//! shards (`id % n == i`) merge into the same dataset.
use flashplan_planning::path::{self, arc_length_times};
use flashplan_planning::{plan, PlanRequest, Termination};
use flashplan_robot::{JointVector, RobotModel};
use flashplan_scene::obstacle::Core;
use flashplan_scene::{
    AlignedBox, CollisionChecker, GeneratorError, Obstacle, RandomBoxesV1, RandomPrimitivesV1, Scene, SceneError,
    SceneGenerator,
};
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::encoding::{encode_context, encode_grid, Context, Shapes};
use crate::N_POINTS;

/// The expert planner: RRT-Connect swapping its trees every iteration, as OMPL does (and as
/// `rrtconnect` did before it balanced its trees), so the shipped model's data stays
/// reproducible. `flashplan eval --queries` labels with it too.
pub const EXPERT: &str = "rrtconnect-alternating";

/// The expert's fixed budget and the path post-processing.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct ExpertConfig {
    /// The expert's iteration budget per query.
    pub max_iterations: u64,
    /// Shortcut attempts on the expert's path.
    pub shortcut_attempts: usize,
    /// Ramer-Douglas-Peucker tolerance of the path reduction (rad).
    pub rdp_tolerance: f64,
    /// Expert runs (other seeds, same budget) on a query the first run solved with a detour;
    /// the shortest shortcut path is the label. 1 = the single run of SPEC 4. RRT-Connect's
    /// detours are random; the network imitates their mean, and the mean of detours around
    /// both sides of a box goes through it. The shortest of several is nearly a function of
    /// the scene, so the labels of similar scenes agree (measured with K = 4: easier targets,
    /// but no more collision-free predictions, docs/NETWORK.md).
    #[serde(default = "one")]
    pub restarts: usize,
    /// The scenes the queries come from.
    #[serde(default)]
    pub scenes: Scenes,
}

fn one() -> usize {
    1
}

impl Default for ExpertConfig {
    fn default() -> Self {
        ExpertConfig {
            max_iterations: 20_000,
            shortcut_attempts: 100,
            rdp_tolerance: 0.05,
            restarts: 1,
            scenes: Scenes::RandomBoxesV1,
        }
    }
}

/// The scene generator a data set's queries come from (meta.json's `expert.scenes`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Scenes {
    /// Axis-aligned boxes (SPEC 2; the shipped model's data).
    #[default]
    RandomBoxesV1,
    /// The same placement, each obstacle a rotated box, a cylinder, a capsule or a sphere.
    RandomPrimitivesV1,
}

impl Scenes {
    /// The names, in the order of the variants.
    pub const NAMES: [&'static str; 2] = ["random-boxes-v1", "random-primitives-v1"];

    /// The generator called `name`, with an error naming the valid ones.
    pub fn parse(name: &str) -> Result<Scenes, String> {
        match name {
            "random-boxes-v1" => Ok(Scenes::RandomBoxesV1),
            "random-primitives-v1" => Ok(Scenes::RandomPrimitivesV1),
            other => Err(format!("unknown scene generator `{other}` (valid: {})", Self::NAMES.join(", "))),
        }
    }

    fn query(
        self,
        robot: &RobotModel,
        floor_z: f64,
        seed: u64,
        id: u64,
    ) -> Result<flashplan_scene::Query, GeneratorError> {
        match self {
            Scenes::RandomBoxesV1 => RandomBoxesV1::default().query(robot, floor_z, seed, id),
            Scenes::RandomPrimitivesV1 => RandomPrimitivesV1::default().query(robot, floor_z, seed, id),
        }
    }
}

/// The part of a data set a sample belongs to (serialized as `train`, `val`, `test`; stored in
/// samples.safetensors as 0, 1, 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// 80 % of the ids (training).
    Train,
    /// 10 % (validation: threshold tuning, early stopping).
    Val,
    /// 10 % (test: held out for the evaluation).
    Test,
}

impl Split {
    /// Every split, in the order of their codes.
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];

    /// The split's name (`train`, `val`, `test`).
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }

    /// The split called `name`.
    pub fn parse(name: &str) -> Result<Split, SplitError> {
        Split::ALL.into_iter().find(|s| s.name() == name).ok_or_else(|| SplitError::Unknown(name.to_string()))
    }

    /// The value stored in samples.safetensors.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The split stored as `code`.
    pub fn from_code(code: u8) -> Result<Split, SplitError> {
        Split::ALL.get(code as usize).copied().ok_or(SplitError::Code(code))
    }
}

/// A split name or stored code that is none of the three.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SplitError {
    #[error("unknown split `{0}` (expected train, val or test)")]
    /// No split has this name.
    Unknown(String),
    #[error("split code {0} (expected 0 train, 1 val or 2 test)")]
    /// A stored code other than 0, 1, 2.
    Code(u8),
}

/// 80/10/10 by id.
pub fn split_of(id: u64) -> Split {
    match id % 10 {
        8 => Split::Val,
        9 => Split::Test,
        _ => Split::Train,
    }
}

/// One labelled sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The query id in its scene generator.
    pub id: u64,
    /// Train, val or test (by id).
    pub split: Split,
    /// The expert solved the query.
    pub feasible: bool,
    /// The network's context input.
    pub context: Context,
    /// The occupancy grid (GRID x GRID).
    pub grid: Vec<f32>,
    /// Normalized times of the path points, 0 to 1.
    pub s: [f32; N_POINTS],
    /// Path points in radians.
    pub q: [JointVector; N_POINTS],
    /// Start configuration.
    pub q_init: JointVector,
    /// Goal configuration.
    pub q_goal: JointVector,
    /// The scene's boxes.
    pub boxes: Vec<AlignedBox>,
    /// Its other obstacles (random-primitives-v1).
    pub obstacles: Vec<Obstacle>,
    /// Expert planning time (us); not part of the stored tensors (machine-dependent).
    pub expert_us: f64,
}

/// What labelling one id gave.
#[derive(Debug, Clone)]
pub enum Labelled {
    /// A sample for the data set.
    Sample(Box<Sample>),
    /// Reduced to N points the path was no longer valid.
    Dropped {
        /// The query id.
        id: u64,
    },
}

impl Sample {
    /// The sample's scene (its boxes checked as [`Scene::new`] does, its obstacles as given).
    pub fn scene(&self, floor_z: f64) -> Result<Scene, SceneError> {
        let mut scene = Scene::new(self.boxes.clone(), floor_z)?;
        scene.obstacles.clone_from(&self.obstacles);
        Ok(scene)
    }

    /// The obstacles prepared for the encodings ([`Shapes`]'s cores).
    pub fn cores(&self) -> Vec<Core> {
        self.obstacles.iter().map(Obstacle::core).collect()
    }
}

/// Labels query `id` (seed) of the expert configuration's scene generator.
pub fn label(
    robot: &RobotModel,
    floor_z: f64,
    seed: u64,
    id: u64,
    expert: &ExpertConfig,
) -> Result<Labelled, GeneratorError> {
    let query = expert.scenes.query(robot, floor_z, seed, id)?;
    let scene = query.scene(floor_z);
    let checker = CollisionChecker::new(robot, &scene).map_err(|e| GeneratorError::Collision(e.to_string()))?;
    let shapes = Shapes::of(&checker);
    let req = PlanRequest {
        termination: Termination::iterations(expert.max_iterations),
        seed: seed ^ id.rotate_left(17),
        simplify: false,
    };
    let mut result = plan(EXPERT, &checker, &query.q_init, &query.q_goal, &req).expect("the expert exists");
    let context =
        encode_context(robot, &query.q_init, &query.q_goal, shapes).expect("the generators place at most 6 obstacles");
    let mut sample = Sample {
        id,
        split: split_of(id),
        feasible: result.success,
        context,
        grid: encode_grid(shapes),
        s: std::array::from_fn(|i| i as f32 / (N_POINTS - 1) as f32),
        q: [query.q_init; N_POINTS],
        q_init: query.q_init,
        q_goal: query.q_goal,
        boxes: query.boxes.clone(),
        obstacles: query.obstacles.clone(),
        expert_us: result.planning_time_us,
    };
    if !result.success {
        return Ok(Labelled::Sample(Box::new(sample)));
    }
    let mut ctx = flashplan_planning::PlanningContext::new(&checker);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ id);
    let mut short = path::shortcut(&mut ctx, &result.path, expert.shortcut_attempts, &mut rng);
    // A straight label needs no second opinion; a detour takes the shortest of the runs.
    for run in 1..expert.restarts.max(1) {
        if short.len() <= 2 {
            break;
        }
        let req = PlanRequest { seed: req.seed ^ (run as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15), ..req.clone() };
        result = plan(EXPERT, &checker, &query.q_init, &query.q_goal, &req).expect("the expert exists");
        sample.expert_us += result.planning_time_us;
        if result.success {
            let other = path::shortcut(&mut ctx, &result.path, expert.shortcut_attempts, &mut rng);
            if path::length(&other) < path::length(&short) {
                short = other;
            }
        }
    }
    let mut reduced = path::rdp(&short, expert.rdp_tolerance);
    if reduced.len() > N_POINTS {
        reduced = path::rdp_to_count(&short, N_POINTS);
        if !path::is_polyline_valid(&checker, &reduced) {
            return Ok(Labelled::Dropped { id });
        }
    }
    let times = arc_length_times(&reduced);
    // Pad by repeating the last point at s = 1.
    let last = reduced.len() - 1;
    sample.q = std::array::from_fn(|k| reduced[k.min(last)]);
    sample.s = std::array::from_fn(|k| if k <= last { times[k] as f32 } else { 1.0 });
    Ok(Labelled::Sample(Box::new(sample)))
}

/// Counts and timings of a generation run.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Counts {
    /// Ids asked for.
    pub requested: usize,
    /// Samples written.
    pub samples: usize,
    /// Of those, solved by the expert.
    pub feasible: usize,
    /// Of those, not solved.
    pub infeasible: usize,
    /// Ids dropped (the reduced path was invalid).
    pub dropped: usize,
    /// Samples in the train split.
    pub train: usize,
    /// Samples in the val split.
    pub val: usize,
    /// Samples in the test split.
    pub test: usize,
}

/// Labels ids 0..n (those of shard `i` of `shards` when sharded) on all cores.
pub fn generate(
    robot: &RobotModel,
    floor_z: f64,
    n: usize,
    seed: u64,
    shard: (usize, usize),
    expert: &ExpertConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<Sample>, Counts), GeneratorError> {
    let (i, shards) = shard;
    let ids: Vec<u64> = (0..n as u64).filter(|id| (*id as usize) % shards.max(1) == i).collect();
    let labelled: Vec<Labelled> = ids
        .par_iter()
        .map(|&id| {
            let l = label(robot, floor_z, seed, id, expert);
            progress();
            l
        })
        .collect::<Result<_, _>>()?;
    let mut counts = Counts { requested: ids.len(), ..Counts::default() };
    let mut samples = Vec::with_capacity(labelled.len());
    for l in labelled {
        match l {
            Labelled::Dropped { .. } => counts.dropped += 1,
            Labelled::Sample(s) => samples.push(*s),
        }
    }
    counts.tally(&samples);
    Ok((samples, counts))
}

impl Counts {
    /// Recounts the samples, the feasible ones and each split.
    pub fn tally(&mut self, samples: &[Sample]) {
        self.samples = samples.len();
        self.feasible = samples.iter().filter(|s| s.feasible).count();
        self.infeasible = self.samples - self.feasible;
        self.train = samples.iter().filter(|s| s.split == Split::Train).count();
        self.val = samples.iter().filter(|s| s.split == Split::Val).count();
        self.test = samples.iter().filter(|s| s.split == Split::Test).count();
    }
}
