//! The `random-boxes-v1` scene generator (SPEC 2), deterministic from one seed on every machine
//! and thread count: query `id` draws from its own ChaCha8 stream (seed, stream = id), uniform
//! numbers are built from raw 64-bit words (no version-dependent sampling code) and angles use
//! `libm`'s portable sin/cos.
use flashplan_robot::{JointVector, RobotModel, DOF};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use thiserror::Error;

use crate::collision::CollisionChecker;
use crate::query::{Query, QueryFile};
use crate::scene::{AlignedBox, Scene};

/// Parameters of random-boxes-v1; [`Default`] is the specification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomBoxesV1 {
    /// Fewest boxes per scene.
    pub min_boxes: usize,
    /// Most boxes per scene.
    pub max_boxes: usize,
    /// Range of each box side (m).
    pub side: (f64, f64),
    /// Range of a box centre's distance from the base axis (m).
    pub radius: (f64, f64),
    /// Range of a box centre's height (m).
    pub height: (f64, f64),
    /// Probability that a scene's first box is an obstructor (near and low, in the arm's way).
    pub obstructor_probability: f64,
    /// An obstructor's distance from the base axis (m).
    pub obstructor_radius: (f64, f64),
    /// An obstructor's centre height (m).
    pub obstructor_height: (f64, f64),
    /// The fixed base, kept free of boxes: a cylinder of this radius up to this height.
    pub base_radius: f64,
    /// Height of that cylinder (m).
    pub base_height: f64,
    /// Rejection-sampling budget for one valid configuration.
    pub max_attempts: usize,
    /// Scenes that leave no valid q_init or q_goal within `max_attempts` are redrawn from the
    /// same stream (so deterministically) up to this many times, then reported as an error.
    pub max_redraws: usize,
}

impl Default for RandomBoxesV1 {
    fn default() -> Self {
        RandomBoxesV1 {
            min_boxes: 1,
            max_boxes: 6,
            side: (0.05, 0.35),
            radius: (0.25, 0.85),
            height: (0.05, 1.0),
            obstructor_probability: 0.3,
            obstructor_radius: (0.15, 0.35),
            obstructor_height: (0.0, 0.35),
            base_radius: 0.12,
            base_height: 0.35,
            max_attempts: 100_000,
            max_redraws: 8,
        }
    }
}

#[derive(Debug, Error, PartialEq)]
/// Why a query cannot be generated.
pub enum GeneratorError {
    /// Every sample of a configuration collided.
    #[error("query {id}: no valid {what} found in {attempts} samples (the scene blocks the robot)")]
    NoValidConfiguration {
        /// The query.
        id: u64,
        /// `q_init` or `q_goal`.
        what: &'static str,
        /// Samples drawn.
        attempts: usize,
    },
    #[error("collision model: {0}")]
    /// The robot's collision model was rejected.
    Collision(String),
}

/// Uniform in [lo, hi) from the top 53 bits of one word.
fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    lo + (hi - lo) * u
}

impl RandomBoxesV1 {
    /// True when the box reaches into the base cylinder.
    pub fn hits_base(&self, b: &AlignedBox) -> bool {
        let (lo, hi) = (b.min(), b.max());
        let dx = lo[0].max(0.0f64.min(hi[0]));
        let dy = lo[1].max(0.0f64.min(hi[1]));
        dx * dx + dy * dy < self.base_radius * self.base_radius && lo[2] < self.base_height
    }

    fn draw_box(&self, rng: &mut ChaCha8Rng, obstructor: bool) -> AlignedBox {
        loop {
            let size = [uniform(rng, self.side), uniform(rng, self.side), uniform(rng, self.side)];
            let (radius, z) = if obstructor {
                (uniform(rng, self.obstructor_radius), uniform(rng, self.obstructor_height))
            } else {
                (uniform(rng, self.radius), uniform(rng, self.height))
            };
            let angle = uniform(rng, (0.0, std::f64::consts::TAU));
            let b = AlignedBox { center: [radius * libm::cos(angle), radius * libm::sin(angle), z], size };
            if !self.hits_base(&b) {
                return b;
            }
        }
    }

    /// The first boxes drawn for scene `id`, and the stream positioned for drawing its
    /// configurations (a query whose scene had to be redrawn has other boxes: see [`Self::query`]).
    pub fn scene(&self, seed: u64, id: u64) -> (Vec<AlignedBox>, ChaCha8Rng) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(id);
        let boxes = self.draw_boxes(&mut rng);
        (boxes, rng)
    }

    fn draw_boxes(&self, rng: &mut ChaCha8Rng) -> Vec<AlignedBox> {
        let span = (self.max_boxes - self.min_boxes + 1) as f64;
        let k = self.min_boxes + ((uniform(rng, (0.0, span)) as usize).min(self.max_boxes - self.min_boxes));
        let obstructor = uniform(rng, (0.0, 1.0)) < self.obstructor_probability;
        (0..k).map(|i| self.draw_box(rng, obstructor && i == 0)).collect()
    }

    /// Query `id`: a scene plus valid q_init and q_goal drawn uniformly within the joint limits.
    /// A scene that leaves no valid configuration to draw (rare: 1 of the first 52,000 ids of
    /// seed 1, boxes around the arm) is redrawn from the same stream, up to `max_redraws` times.
    pub fn query(&self, robot: &RobotModel, floor_z: f64, seed: u64, id: u64) -> Result<Query, GeneratorError> {
        let (mut boxes, mut rng) = self.scene(seed, id);
        let mut redraws = 0;
        loop {
            match self.configurations(robot, floor_z, &boxes, &mut rng, id) {
                Ok((q_init, q_goal)) => return Ok(Query { id, boxes, obstacles: Vec::new(), q_init, q_goal }),
                Err(GeneratorError::NoValidConfiguration { .. }) if redraws < self.max_redraws => {
                    redraws += 1;
                    boxes = self.draw_boxes(&mut rng);
                }
                Err(e) => return Err(e),
            }
        }
    }

    fn configurations(
        &self,
        robot: &RobotModel,
        floor_z: f64,
        boxes: &[AlignedBox],
        rng: &mut ChaCha8Rng,
        id: u64,
    ) -> Result<(JointVector, JointVector), GeneratorError> {
        let scene = Scene { boxes: boxes.to_vec(), obstacles: Vec::new(), floor_z };
        let checker = CollisionChecker::new(robot, &scene).map_err(|e| GeneratorError::Collision(e.to_string()))?;
        let lower = robot.lower_limits();
        let upper = robot.upper_limits();
        let mut draw = |what: &'static str| -> Result<JointVector, GeneratorError> {
            for _ in 0..self.max_attempts {
                let q: JointVector = std::array::from_fn(|i| uniform(rng, (lower[i], upper[i])));
                if checker.is_valid(&q) {
                    return Ok(q);
                }
            }
            Err(GeneratorError::NoValidConfiguration { id, what, attempts: self.max_attempts })
        };
        let q_init = draw("q_init")?;
        let q_goal = draw("q_goal")?;
        Ok((q_init, q_goal))
    }
}

/// `count` queries (ids 0..count) of random-boxes-v1 on all cores; identical for any thread
/// count. `progress` is called once per finished query.
pub fn generate_queries(
    generator: &RandomBoxesV1,
    robot: &RobotModel,
    floor_z: f64,
    count: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<QueryFile, GeneratorError> {
    let queries = (0..count as u64)
        .into_par_iter()
        .map(|id| {
            let q = generator.query(robot, floor_z, seed, id);
            progress();
            q
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(QueryFile {
        name: format!("random-boxes-v1-seed{seed}"),
        seed,
        robot: "panda".into(),
        floor_z,
        joint_limits: (0..DOF).map(|i| [robot.joints[i].lower, robot.joints[i].upper]).collect(),
        queries,
    })
}
