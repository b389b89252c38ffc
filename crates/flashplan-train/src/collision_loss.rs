//! The collision term of the training loss (our addition to SPEC 4's five terms): the mean
//! penetration cost ([`CollisionChecker::penetration`]) along the polyline through the
//! prediction (the verified planner's check; the executed spline passes through the same
//! points), q_init -> predicted interior points -> q_goal, plus the squared excess of those
//! points beyond the joint limits (in normalized units, where the limits are +-1; the segments
//! between points within the limits stay within them). The expert's detours are random, so
//! imitating them with MSE averages detours into paths through the obstacles; this term
//! tells the network where the obstacles are.
//!
//! The cost is not a burn operation: it and its gradient with respect to the predicted points
//! are computed here (in parallel, with the collision model) and enter the autodiff graph as
//! the surrogate sum(q * G), whose gradient with respect to q is exactly G.
use flashplan_dataset::encoding::denormalize;
use flashplan_planning::space::StateSpace;
use flashplan_robot::{JointVector, RobotModel, DOF};
use flashplan_scene::{AlignedBox, CollisionChecker, Obstacle, Scene};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Weight and shape of the collision term. `weight` 0 turns it off (the paper's loss).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CollisionLoss {
    /// Weight of the term in the loss (0 = off).
    pub weight: f64,
    /// Distance (m) below which a sphere is penalized: a little clearance makes the dense check
    /// at the motion resolution pass.
    pub margin: f64,
    /// Configurations evaluated per segment of the polyline.
    pub samples_per_segment: usize,
}

impl Default for CollisionLoss {
    fn default() -> Self {
        CollisionLoss { weight: 0.0, margin: 0.02, samples_per_segment: 4 }
    }
}

/// The scene and fixed endpoints of one sample, for the collision term.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleScene {
    /// The sample's boxes.
    pub boxes: Vec<AlignedBox>,
    /// Its other obstacles: in the validity verdict; the penetration cost is the boxes',
    /// the floor's and the robot's own.
    pub obstacles: Vec<Obstacle>,
    /// Start configuration.
    pub q_init: JointVector,
    /// Goal configuration.
    pub q_goal: JointVector,
    /// Infeasible samples have no path to keep out of collision.
    pub feasible: bool,
}

/// Mean penetration cost over the `rows` samples (predicted normalized points `q`, row-major
/// [rows, N, 7]) and its gradient with respect to `q`, divided by `rows` (the batch mean).
/// Endpoints are pinned by post-processing, so their gradient is 0.
pub fn collision_cost(
    robot: &RobotModel,
    floor_z: f64,
    scenes: &[&SampleScene],
    q: &[f32],
    config: &CollisionLoss,
) -> (f64, Vec<f32>) {
    let rows = collision_costs(robot, floor_z, scenes, q, config);
    (rows.costs.iter().sum::<f64>() / scenes.len().max(1) as f64, rows.grad)
}

/// [`collision_costs`]' answer, one entry per row.
#[derive(Debug, Clone, PartialEq)]
pub struct RowCosts {
    /// Each row's cost (infeasible samples: 0).
    pub costs: Vec<f64>,
    /// Whether the row's polyline is valid: densely collision-free at the checker's resolution
    /// (the check the planner runs) and within the joint limits (infeasible samples: false).
    pub valid: Vec<bool>,
    /// The gradient, as [`collision_cost`]'s.
    pub grad: Vec<f32>,
}

/// [`collision_cost`] with each row's own cost and validity verdict (a cost of 0 does not mean
/// valid: the margin is a clearance, and the robot's own links come within it at rest).
pub fn collision_costs(
    robot: &RobotModel,
    floor_z: f64,
    scenes: &[&SampleScene],
    q: &[f32],
    config: &CollisionLoss,
) -> RowCosts {
    let rows = scenes.len();
    let n = q.len() / (rows.max(1) * DOF);
    let half_range: [f64; DOF] = std::array::from_fn(|i| 0.5 * (robot.joints[i].upper - robot.joints[i].lower));
    let empty = Scene { boxes: Vec::new(), obstacles: Vec::new(), floor_z };
    let base = CollisionChecker::new(robot, &empty).expect("the robot model builds a checker");
    let per_sample: Vec<(f64, bool, Vec<f32>)> = scenes
        .par_iter()
        .enumerate()
        .map_init(
            || base.clone(),
            |checker, (b, scene)| {
                let mut grad = vec![0.0f32; n * DOF];
                if !scene.feasible || n < 2 {
                    return (0.0, false, grad);
                }
                checker.set_scene(&Scene { boxes: scene.boxes.clone(), obstacles: scene.obstacles.clone(), floor_z });
                let points: Vec<JointVector> = (0..n)
                    .map(|k| match k {
                        0 => scene.q_init,
                        k if k == n - 1 => scene.q_goal,
                        k => {
                            let row: [f32; DOF] = std::array::from_fn(|j| q[(b * n + k) * DOF + j]);
                            denormalize(robot, &row)
                        }
                    })
                    .collect();
                let m = config.samples_per_segment.max(1);
                let count = ((n - 1) * m) as f64;
                let mut cost = 0.0;
                let mut g_points = vec![[0.0f64; DOF]; n];
                for k in 0..n - 1 {
                    for j in 0..m {
                        let t = j as f64 / m as f64;
                        let c = StateSpace::interpolate(&points[k], &points[k + 1], t);
                        let (cc, g) = checker.penetration(&c, config.margin);
                        if cc == 0.0 {
                            continue;
                        }
                        cost += cc;
                        for d in 0..DOF {
                            g_points[k][d] += (1.0 - t) * g[d];
                            g_points[k + 1][d] += t * g[d];
                        }
                    }
                }
                for k in 1..n - 1 {
                    for d in 0..DOF {
                        // d q_rad / d q_normalized = half the joint range.
                        grad[k * DOF + d] = (g_points[k][d] * half_range[d] / count / rows as f64) as f32;
                    }
                }
                let mut excess_cost = 0.0;
                for k in 1..n - 1 {
                    for d in 0..DOF {
                        let x = q[(b * n + k) * DOF + d] as f64;
                        let excess = x.abs() - 1.0;
                        if excess > 0.0 {
                            excess_cost += excess * excess;
                            grad[k * DOF + d] += (2.0 * excess * x.signum() / rows as f64) as f32;
                        }
                    }
                }
                let valid = checker.is_polyline_valid(&points) && points.iter().all(|p| robot.within_limits(p));
                (cost / count + excess_cost, valid, grad)
            },
        )
        .collect();
    RowCosts {
        costs: per_sample.iter().map(|r| r.0).collect(),
        valid: per_sample.iter().map(|r| r.1).collect(),
        grad: per_sample.into_iter().flat_map(|r| r.2).collect(),
    }
}
