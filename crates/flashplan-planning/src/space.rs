//! The joint-space state space: limits, L2 distance, interpolation, uniform sampling.
use flashplan_robot::{JointVector, RobotModel, DOF};
use rand_chacha::rand_core::Rng;
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone, Copy)]
/// The joint-limit box with OMPL's RealVectorStateSpace metric.
pub struct StateSpace {
    /// Lower joint limits.
    pub lower: JointVector,
    /// Upper joint limits.
    pub upper: JointVector,
}

impl StateSpace {
    /// The robot's joint-limit box.
    pub fn new(robot: &RobotModel) -> Self {
        StateSpace { lower: robot.lower_limits(), upper: robot.upper_limits() }
    }

    /// Euclidean distance (OMPL's RealVectorStateSpace metric).
    #[inline]
    pub fn distance(a: &JointVector, b: &JointVector) -> f64 {
        Self::distance_squared(a, b).sqrt()
    }

    #[inline]
    /// Squared Euclidean distance.
    pub fn distance_squared(a: &JointVector, b: &JointVector) -> f64 {
        let mut s = 0.0;
        for i in 0..DOF {
            let d = a[i] - b[i];
            s += d * d;
        }
        s
    }

    #[inline]
    /// a + t (b - a).
    pub fn interpolate(a: &JointVector, b: &JointVector, t: f64) -> JointVector {
        std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
    }

    /// The point at most `range` from `from` towards `to`.
    #[inline]
    pub fn steer(from: &JointVector, to: &JointVector, range: f64) -> JointVector {
        let d = Self::distance(from, to);
        if d <= range {
            *to
        } else {
            Self::interpolate(from, to, range / d)
        }
    }

    /// Diagonal of the joint-limit box (OMPL's `getMaximumExtent`).
    pub fn maximum_extent(&self) -> f64 {
        Self::distance(&self.lower, &self.upper)
    }

    /// `goal` with probability `goal_bias`, else a uniform sample (OMPL's goal biasing).
    pub fn sample_goal_biased(&self, goal: &JointVector, goal_bias: f64, rng: &mut ChaCha8Rng) -> JointVector {
        if unit(rng) < goal_bias {
            *goal
        } else {
            self.sample_uniform(rng)
        }
    }

    /// A configuration uniform in the box.
    pub fn sample_uniform(&self, rng: &mut ChaCha8Rng) -> JointVector {
        std::array::from_fn(|i| self.lower[i] + (self.upper[i] - self.lower[i]) * unit(rng))
    }

    /// Uniform in the box of half-width `radius` around `center`, clamped to the limits.
    pub fn sample_near(&self, center: &JointVector, radius: f64, rng: &mut ChaCha8Rng) -> JointVector {
        std::array::from_fn(|i| (center[i] + radius * (2.0 * unit(rng) - 1.0)).clamp(self.lower[i], self.upper[i]))
    }
}

/// Uniform in [0, 1) from the top 53 bits of one word.
#[inline]
pub fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}
