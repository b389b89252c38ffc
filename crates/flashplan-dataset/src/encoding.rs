//! Network inputs, one implementation for training and inference:
//! - the context tensor, CONTEXT_ROWS x 7: row 0 q_init and row 1 q_goal normalized to [-1, 1]
//!   by the joint limits, rows 2.. one box each as centre xyz, size xyz (m) and a presence flag
//!   (zeros for absent boxes);
//! - the top-down occupancy grid, GRID x GRID over [-1, 1] m in x (columns) and y (rows): a cell
//!   is 1 when its centre lies inside a box's x-y footprint (any height), else 0.
//!
//! Scenes with more than MAX_BOXES boxes are rejected, never truncated.
use flashplan_robot::{JointVector, RobotModel, DOF};
use flashplan_scene::AlignedBox;
use thiserror::Error;

use crate::{CONTEXT_ROWS, GRID, MAX_BOXES};

#[derive(Debug, Error, PartialEq)]
pub enum EncodeError {
    #[error("the scene has {0} boxes; the network encodes at most {MAX_BOXES}")]
    TooManyBoxes(usize),
    #[error("{0}: non-finite value")]
    NonFinite(&'static str),
}

pub type Context = [[f32; DOF]; CONTEXT_ROWS];

/// q normalized to [-1, 1] by the joint limits.
pub fn normalize(robot: &RobotModel, q: &JointVector) -> [f32; DOF] {
    std::array::from_fn(|i| {
        let (lo, hi) = (robot.joints[i].lower, robot.joints[i].upper);
        (2.0 * (q[i] - lo) / (hi - lo) - 1.0) as f32
    })
}

/// Inverse of [`normalize`].
pub fn denormalize(robot: &RobotModel, x: &[f32; DOF]) -> JointVector {
    std::array::from_fn(|i| {
        let (lo, hi) = (robot.joints[i].lower, robot.joints[i].upper);
        lo + (x[i] as f64 + 1.0) * 0.5 * (hi - lo)
    })
}

pub fn encode_context(
    robot: &RobotModel,
    q_init: &JointVector,
    q_goal: &JointVector,
    boxes: &[AlignedBox],
) -> Result<Context, EncodeError> {
    if boxes.len() > MAX_BOXES {
        return Err(EncodeError::TooManyBoxes(boxes.len()));
    }
    if q_init.iter().chain(q_goal).any(|v| !v.is_finite()) {
        return Err(EncodeError::NonFinite("q_init/q_goal"));
    }
    if boxes.iter().any(|b| b.center.iter().chain(&b.size).any(|v| !v.is_finite())) {
        return Err(EncodeError::NonFinite("boxes"));
    }
    let mut c = [[0.0f32; DOF]; CONTEXT_ROWS];
    c[0] = normalize(robot, q_init);
    c[1] = normalize(robot, q_goal);
    for (k, b) in boxes.iter().enumerate() {
        let row = &mut c[2 + k];
        for a in 0..3 {
            row[a] = b.center[a] as f32;
            row[3 + a] = b.size[a] as f32;
        }
        row[6] = 1.0;
    }
    Ok(c)
}

/// Occupancy grid, row-major: index = row (y) * GRID + column (x).
pub fn encode_grid(boxes: &[AlignedBox]) -> Vec<f32> {
    let mut g = vec![0.0f32; GRID * GRID];
    encode_grid_into(boxes, &mut g);
    g
}

/// [`encode_grid`] into a reused buffer of GRID x GRID cells (the planning hot path).
pub fn encode_grid_into(boxes: &[AlignedBox], g: &mut [f32]) {
    assert_eq!(g.len(), GRID * GRID, "grid buffer must hold {GRID} x {GRID} cells");
    g.fill(0.0);
    let cell = 2.0 / GRID as f64;
    for b in boxes {
        let (lo, hi) = (b.min(), b.max());
        for row in 0..GRID {
            let y = -1.0 + (row as f64 + 0.5) * cell;
            if y < lo[1] || y > hi[1] {
                continue;
            }
            for col in 0..GRID {
                let x = -1.0 + (col as f64 + 0.5) * cell;
                if x >= lo[0] && x <= hi[0] {
                    g[row * GRID + col] = 1.0;
                }
            }
        }
    }
}
