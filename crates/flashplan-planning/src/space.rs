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

/// The Halton sequence over a limit box, bases 3, 5, 7, ..., 19 (VAMP's sampler's): a
/// low-discrepancy stream whose first n points cover the box more evenly than n uniform draws.
/// The same stream for every query, so a search with it is repeatable without a seed.
///
/// Each coordinate is a counter in its base whose digits are mirrored about the radix point,
/// kept as the integer `mirrored / base^digits` (exact below 2^53): the next point adds one with
/// carries, amortized one digit per point, where the radical inverse from scratch costs a
/// division per digit (43 % of RRT-Connect's time on a search of 43k samples).
#[derive(Debug, Clone)]
pub struct Halton {
    /// Base-b digits of the index, least significant first.
    digits: [[u8; HALTON_DIGITS]; DOF],
    /// The digits mirrored: sum of digit k * base^(len - 1 - k).
    mirrored: [u64; DOF],
}

/// Digits per coordinate: enough for base 3 below 2^53 (3^33).
const HALTON_DIGITS: usize = 33;

impl Default for Halton {
    /// The sequence before its first point (index 0).
    fn default() -> Self {
        Halton { digits: [[0; HALTON_DIGITS]; DOF], mirrored: [0; DOF] }
    }
}

/// The most digits of base `b` whose b^len stays below 2^53 (so the quotient is exact).
const fn halton_len(b: u64) -> usize {
    let (mut n, mut p) = (0, 1u64);
    while n < HALTON_DIGITS && p * b < 1 << 53 {
        p *= b;
        n += 1;
    }
    n
}

/// Per coordinate, base^(len - 1 - k) for each digit k.
const HALTON_PLACE: [[u64; HALTON_DIGITS]; DOF] = {
    let mut place = [[0; HALTON_DIGITS]; DOF];
    let mut j = 0;
    while j < DOF {
        let (b, len) = (Halton::BASES[j], halton_len(Halton::BASES[j]));
        let mut k = 0;
        while k < len {
            place[j][k] = b.pow((len - 1 - k) as u32);
            k += 1;
        }
        j += 1;
    }
    place
};

/// Per coordinate, 1 / base^len.
const HALTON_SCALE: [f64; DOF] = {
    let mut scale = [0.0; DOF];
    let mut j = 0;
    while j < DOF {
        let b = Halton::BASES[j];
        scale[j] = 1.0 / b.pow(halton_len(b) as u32) as f64;
        j += 1;
    }
    scale
};

impl Halton {
    /// One prime base per joint.
    pub const BASES: [u64; DOF] = [3, 5, 7, 11, 13, 17, 19];

    /// The next point of the sequence (the first is index 1), scaled to `space`'s box.
    pub fn next(&mut self, space: &StateSpace) -> JointVector {
        std::array::from_fn(|j| {
            let b = Self::BASES[j];
            let (digits, mirrored, place) = (&mut self.digits[j], &mut self.mirrored[j], &HALTON_PLACE[j]);
            for k in 0..HALTON_DIGITS {
                if u64::from(digits[k]) + 1 < b {
                    digits[k] += 1;
                    *mirrored += place[k];
                    break;
                }
                // Digit k wraps to 0 and carries into k + 1.
                *mirrored -= (b - 1) * place[k];
                digits[k] = 0;
            }
            // Below 2^53, so exact through i64, whose conversion is one instruction (u64's is a
            // sequence on baseline x86-64: 13 % of this function's instructions).
            space.lower[j] + (space.upper[j] - space.lower[j]) * (*mirrored as i64 as f64 * HALTON_SCALE[j])
        })
    }
}

/// Uniform in [0, 1) from the top 53 bits of one word.
#[inline]
pub fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}
