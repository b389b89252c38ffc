//! The scene generators: `random-boxes-v1` (SPEC 2) and `random-primitives-v1` (its placement
//! rules, each obstacle a rotated box, a cylinder, a capsule or a sphere), deterministic from
//! one seed on every machine and thread count: query `id` draws from its own ChaCha8 stream (seed, stream = id), uniform
//! numbers are built from raw 64-bit words (no version-dependent sampling code) and angles use
//! `libm`'s portable sin/cos.
use flashplan_robot::{JointVector, RobotModel, DOF};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use thiserror::Error;

use crate::collision::CollisionChecker;
use crate::obstacle::Obstacle;
use crate::query::{Query, QueryFile};
use crate::scene::{AlignedBox, Scene};

/// A scene generator: query `id` of a seed, the same on every machine.
pub trait SceneGenerator: Sync {
    /// The generator's name (the query file's `name` starts with it).
    fn name(&self) -> &'static str;
    /// Query `id`: a scene plus valid q_init and q_goal.
    fn query(&self, robot: &RobotModel, floor_z: f64, seed: u64, id: u64) -> Result<Query, GeneratorError>;
}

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
        let (boxes, rng) = self.scene(seed, id);
        let mut draw = |rng: &mut ChaCha8Rng| (self.draw_boxes(rng), Vec::new());
        self.query_with(robot, floor_z, (boxes, Vec::new()), rng, id, &mut draw)
    }

    /// A query from the first scene drawn and the stream after it, redrawing with `redraw`.
    #[allow(clippy::type_complexity)]
    fn query_with(
        &self,
        robot: &RobotModel,
        floor_z: f64,
        (mut boxes, mut obstacles): (Vec<AlignedBox>, Vec<Obstacle>),
        mut rng: ChaCha8Rng,
        id: u64,
        redraw: &mut dyn FnMut(&mut ChaCha8Rng) -> (Vec<AlignedBox>, Vec<Obstacle>),
    ) -> Result<Query, GeneratorError> {
        let mut redraws = 0;
        loop {
            let scene = Scene { boxes, obstacles, floor_z };
            match self.configurations(robot, &scene, &mut rng, id) {
                Ok((q_init, q_goal)) => {
                    return Ok(Query {
                        id,
                        boxes: scene.boxes,
                        obstacles: scene.obstacles,
                        q_init,
                        q_goal,
                        straight_line_valid: None,
                    })
                }
                Err(GeneratorError::NoValidConfiguration { .. }) if redraws < self.max_redraws => {
                    redraws += 1;
                    (boxes, obstacles) = redraw(&mut rng);
                }
                Err(e) => return Err(e),
            }
        }
    }

    fn configurations(
        &self,
        robot: &RobotModel,
        scene: &Scene,
        rng: &mut ChaCha8Rng,
        id: u64,
    ) -> Result<(JointVector, JointVector), GeneratorError> {
        let checker = CollisionChecker::new(robot, scene).map_err(|e| GeneratorError::Collision(e.to_string()))?;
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

impl SceneGenerator for RandomBoxesV1 {
    fn name(&self) -> &'static str {
        "random-boxes-v1"
    }
    fn query(&self, robot: &RobotModel, floor_z: f64, seed: u64, id: u64) -> Result<Query, GeneratorError> {
        RandomBoxesV1::query(self, robot, floor_z, seed, id)
    }
}

/// random-primitives-v1: random-boxes-v1's placement rules and counts, each obstacle drawn as
/// a rotated box (three sides in the box side range), a cylinder or a capsule (radius half a
/// side, length a side), or a sphere (radius half a side), in equal shares, with a uniform
/// random rotation; obstacles whose bounding sphere reaches the base cylinder are redrawn.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RandomPrimitivesV1 {
    /// The placement rules (random-boxes-v1's by default).
    pub placement: RandomBoxesV1,
}

impl RandomPrimitivesV1 {
    fn draw_obstacle(&self, rng: &mut ChaCha8Rng, obstructor: bool) -> Obstacle {
        let p = &self.placement;
        loop {
            let (radius, z) = if obstructor {
                (uniform(rng, p.obstructor_radius), uniform(rng, p.obstructor_height))
            } else {
                (uniform(rng, p.radius), uniform(rng, p.height))
            };
            let angle = uniform(rng, (0.0, std::f64::consts::TAU));
            let center = [radius * libm::cos(angle), radius * libm::sin(angle), z];
            // A uniform rotation (Shoemake's subgroup algorithm).
            let (u1, u2, u3) = (uniform(rng, (0.0, 1.0)), uniform(rng, (0.0, 1.0)), uniform(rng, (0.0, 1.0)));
            let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
            let (t2, t3) = (std::f64::consts::TAU * u2, std::f64::consts::TAU * u3);
            let quaternion_xyzw = [a * libm::sin(t2), a * libm::cos(t2), b * libm::sin(t3), b * libm::cos(t3)];
            let side = |rng: &mut ChaCha8Rng| uniform(rng, p.side);
            let o = match (uniform(rng, (0.0, 4.0)) as usize).min(3) {
                0 => Obstacle::Box { center, size: [side(rng), side(rng), side(rng)], quaternion_xyzw },
                1 => Obstacle::Cylinder { center, radius: 0.5 * side(rng), length: side(rng), quaternion_xyzw },
                2 => Obstacle::Capsule { center, radius: 0.5 * side(rng), length: side(rng), quaternion_xyzw },
                _ => Obstacle::Sphere { center, radius: 0.5 * side(rng) },
            };
            let reach = o.core().bounding_radius();
            let xy = (center[0] * center[0] + center[1] * center[1]).sqrt();
            if !(xy - reach < p.base_radius && z - reach < p.base_height) {
                return o;
            }
        }
    }

    fn draw_obstacles(&self, rng: &mut ChaCha8Rng) -> Vec<Obstacle> {
        let p = &self.placement;
        let span = (p.max_boxes - p.min_boxes + 1) as f64;
        let k = p.min_boxes + ((uniform(rng, (0.0, span)) as usize).min(p.max_boxes - p.min_boxes));
        let obstructor = uniform(rng, (0.0, 1.0)) < p.obstructor_probability;
        (0..k).map(|i| self.draw_obstacle(rng, obstructor && i == 0)).collect()
    }
}

impl SceneGenerator for RandomPrimitivesV1 {
    fn name(&self) -> &'static str {
        "random-primitives-v1"
    }
    fn query(&self, robot: &RobotModel, floor_z: f64, seed: u64, id: u64) -> Result<Query, GeneratorError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(id);
        let obstacles = self.draw_obstacles(&mut rng);
        let mut draw = |rng: &mut ChaCha8Rng| (Vec::new(), self.draw_obstacles(rng));
        self.placement.query_with(robot, floor_z, (Vec::new(), obstacles), rng, id, &mut draw)
    }
}

/// `count` queries (ids 0..count) of `generator` on all cores; identical for any thread
/// count. `progress` is called once per finished query.
pub fn generate_queries(
    generator: &dyn SceneGenerator,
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
        name: format!("{}-seed{seed}", generator.name()),
        seed,
        robot: "panda".into(),
        floor_z,
        joint_limits: (0..DOF).map(|i| [robot.joints[i].lower, robot.joints[i].upper]).collect(),
        queries,
    })
}
