//! Obstacles: axis-aligned boxes (centre + full side lengths) and the floor.
use serde::{Deserialize, Serialize};
use thiserror::Error;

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

/// A scene: boxes and the floor (top face at `floor_z`, always an obstacle).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The obstacles.
    pub boxes: Vec<AlignedBox>,
    /// Height of the floor's top face (m).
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
    #[error("floor_z must be finite, got {0}")]
    /// A non-finite floor height.
    InvalidFloor(f64),
}

impl Scene {
    /// A validated scene.
    pub fn new(boxes: Vec<AlignedBox>, floor_z: f64) -> Result<Scene, SceneError> {
        if !floor_z.is_finite() {
            return Err(SceneError::InvalidFloor(floor_z));
        }
        for (index, b) in boxes.iter().enumerate() {
            b.check().map_err(|problem| SceneError::InvalidBox { index, problem })?;
        }
        Ok(Scene { boxes, floor_z })
    }

    /// Only the floor.
    pub fn empty(floor_z: f64) -> Scene {
        Scene { boxes: Vec::new(), floor_z }
    }
}
