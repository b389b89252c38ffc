//! Scenes: axis-aligned boxes (centre + full side lengths), the other obstacles of query format
//! v2 ([`crate::obstacle`]) and the floor (optional: [`NO_FLOOR`]).
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::obstacle::Obstacle;

/// An axis-aligned box given by its centre and FULL side lengths (SPEC 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AlignedBox {
    /// Centre (m).
    pub center: [f64; 3],
    /// Side lengths along x, y, z (m), > 0.
    pub size: [f64; 3],
}

impl AlignedBox {
    /// The corner with the smallest coordinates.
    pub fn min(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.center[i] - 0.5 * self.size[i])
    }
    /// The corner with the largest coordinates.
    pub fn max(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.center[i] + 0.5 * self.size[i])
    }
    /// Squared distance from a point to the box (0 inside).
    pub fn distance_squared(&self, p: [f64; 3]) -> f64 {
        let (lo, hi) = (self.min(), self.max());
        (0..3).map(|i| (lo[i] - p[i]).max(0.0).max(p[i] - hi[i]).powi(2)).sum()
    }
    /// Rejects non-finite centres and non-positive or non-finite sizes.
    pub fn check(&self) -> Result<(), String> {
        if let Some(v) = self.center.iter().find(|v| !v.is_finite()) {
            return Err(format!("center has a non-finite value {v}"));
        }
        if let Some(v) = self.size.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return Err(format!("size must be finite and > 0, got {v}"));
        }
        Ok(())
    }
}

/// `floor_z` of a scene without a floor (`"floor_z": null` in a query file): no sphere is
/// ever below it.
pub const NO_FLOOR: f64 = f64::NEG_INFINITY;

/// A scene: axis-aligned boxes, other obstacles and the floor (top face at `floor_z`; none at
/// [`NO_FLOOR`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The axis-aligned boxes (the fast path).
    pub boxes: Vec<AlignedBox>,
    /// Rotated boxes, cylinders, capsules and spheres.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<Obstacle>,
    /// Height of the floor's top face (m), or [`NO_FLOOR`].
    pub floor_z: f64,
}

#[derive(Debug, Error, PartialEq)]
/// Why a scene is rejected.
pub enum SceneError {
    /// A box with a non-finite centre or a non-positive size.
    #[error("boxes[{index}]: {problem}")]
    InvalidBox {
        /// The box's index in the scene.
        index: usize,
        /// What is wrong with it.
        problem: String,
    },
    /// An obstacle with a non-finite value, a bad size or rotation.
    #[error("obstacles[{index}]: {problem}")]
    InvalidObstacle {
        /// The obstacle's index in the scene.
        index: usize,
        /// What is wrong with it.
        problem: String,
    },
    #[error("floor_z must be finite (or no floor), got {0}")]
    /// A NaN or +infinite floor height.
    InvalidFloor(f64),
}

impl Scene {
    /// A validated scene of axis-aligned boxes.
    pub fn new(boxes: Vec<AlignedBox>, floor_z: f64) -> Result<Scene, SceneError> {
        Scene::with_obstacles(boxes, Vec::new(), floor_z)
    }

    /// A validated scene with any obstacles (`floor_z` may be [`NO_FLOOR`]).
    pub fn with_obstacles(boxes: Vec<AlignedBox>, obstacles: Vec<Obstacle>, floor_z: f64) -> Result<Scene, SceneError> {
        if !(floor_z.is_finite() || floor_z == NO_FLOOR) {
            return Err(SceneError::InvalidFloor(floor_z));
        }
        for (index, b) in boxes.iter().enumerate() {
            b.check().map_err(|problem| SceneError::InvalidBox { index, problem })?;
        }
        for (index, o) in obstacles.iter().enumerate() {
            o.check().map_err(|problem| SceneError::InvalidObstacle { index, problem })?;
        }
        Ok(Scene { boxes, obstacles, floor_z })
    }

    /// Only the floor.
    pub fn empty(floor_z: f64) -> Scene {
        Scene { boxes: Vec::new(), obstacles: Vec::new(), floor_z }
    }
}
