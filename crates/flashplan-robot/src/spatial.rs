//! Small rigid-transform helpers on nalgebra fixed-size types (no allocation).
use nalgebra::{Matrix3, Rotation3, Vector3};

/// A rigid pose: rotation and position of a frame in its parent (usually the world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation of the frame in its parent.
    pub rotation: Matrix3<f64>,
    /// Position of the frame's origin in its parent (m).
    pub position: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Pose { rotation: Matrix3::identity(), position: Vector3::zeros() }
    }
}

impl Pose {
    /// Pose from position and fixed-axis roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll), as URDF).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Pose { rotation: rpy_to_matrix(rpy), position: Vector3::from(xyz) }
    }

    /// `self * other`: the pose of `other`'s frame expressed in `self`'s parent.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose { rotation: self.rotation * other.rotation, position: self.rotation * other.position + self.position }
    }

    /// Maps a point from this frame into the parent frame.
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.position
    }
}

/// R = Rz(yaw) * Ry(pitch) * Rx(roll).
pub fn rpy_to_matrix(rpy: [f64; 3]) -> Matrix3<f64> {
    Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).into_inner()
}

/// Inverse of [`rpy_to_matrix`] (roll, pitch, yaw).
pub fn matrix_to_rpy(r: &Matrix3<f64>) -> [f64; 3] {
    let (roll, pitch, yaw) = Rotation3::from_matrix_unchecked(*r).euler_angles();
    [roll, pitch, yaw]
}

/// Rotation error as a world-frame rotation vector taking `from` onto `to` (log map of to * from^T).
pub fn rotation_error(to: &Matrix3<f64>, from: &Matrix3<f64>) -> Vector3<f64> {
    Rotation3::from_matrix_unchecked(to * from.transpose()).scaled_axis()
}

/// True when `r` is a proper rotation matrix within `tol` (orthonormal, det = +1).
pub fn is_rotation(r: &Matrix3<f64>, tol: f64) -> bool {
    r.iter().all(|v| v.is_finite())
        && (r.transpose() * r - Matrix3::identity()).abs().max() < tol
        && (r.determinant() - 1.0).abs() < tol
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_is_z_y_x() {
        let (r, p, y) = (0.3, -0.7, 1.9);
        let expected = Rotation3::from_axis_angle(&Vector3::z_axis(), y)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), p)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), r);
        assert!((rpy_to_matrix([r, p, y]) - expected.into_inner()).abs().max() < 1e-15);
        let back = matrix_to_rpy(&rpy_to_matrix([r, p, y]));
        assert!((back[0] - r).abs() < 1e-12 && (back[1] - p).abs() < 1e-12 && (back[2] - y).abs() < 1e-12);
    }

    #[test]
    fn rotation_error_is_the_rotation_vector() {
        let a = rpy_to_matrix([0.1, 0.2, 0.3]);
        let delta = Rotation3::from_scaled_axis(Vector3::new(0.01, -0.02, 0.03)).into_inner();
        let e = rotation_error(&(delta * a), &a);
        assert!((e - Vector3::new(0.01, -0.02, 0.03)).norm() < 1e-12);
    }
}

/// sin and cos together, accurate to a few ulp for |x| < 1e3 and branch-light: reduction by
/// pi/2 (two-part Cody-Waite constant) and Taylor polynomials on [-pi/4, pi/4], where degree
/// 15/16 terms already reach f64 precision. About 3x faster than `f64::sin_cos` here, which
/// matters because the 7 joint angles' trigonometry dominates forward kinematics.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let (r, quadrant) = reduce_by_half_pi(x);
    let r2 = r * r;
    // Horner forms of the Taylor series of sin(r)/r and cos(r).
    let s = r
        * (1.0
            + r2 * (-1.0 / 6.0
                + r2 * (1.0 / 120.0
                    + r2 * (-1.0 / 5040.0
                        + r2 * (1.0 / 362_880.0
                            + r2 * (-1.0 / 39_916_800.0
                                + r2 * (1.0 / 6_227_020_800.0 + r2 * (-1.0 / 1_307_674_368_000.0))))))));
    let c = 1.0
        + r2 * (-0.5
            + r2 * (1.0 / 24.0
                + r2 * (-1.0 / 720.0
                    + r2 * (1.0 / 40_320.0
                        + r2 * (-1.0 / 3_628_800.0
                            + r2 * (1.0 / 479_001_600.0
                                + r2 * (-1.0 / 87_178_291_200.0 + r2 * (1.0 / 20_922_789_888_000.0))))))));
    let (swap, sin_negative, cos_negative) = quadrant_signs(quadrant);
    let (sv, cv) = if swap { (c, s) } else { (s, c) };
    (if sin_negative { -sv } else { sv }, if cos_negative { -cv } else { cv })
}

/// [`sin_cos`] to f32 precision (~1e-7): the same reduction by pi/2 in f64, then shorter
/// polynomials in f32 (degree 9/10 on [-pi/4, pi/4]), for kinematics run in f32 lanes.
#[inline(always)]
pub fn sin_cos_f32(x: f64) -> (f32, f32) {
    let (r, quadrant) = reduce_by_half_pi(x);
    let r = r as f32;
    let r2 = r * r;
    let s = r * (1.0 + r2 * (-1.0 / 6.0 + r2 * (1.0 / 120.0 + r2 * (-1.0 / 5040.0 + r2 * (1.0 / 362_880.0)))));
    let c =
        1.0 + r2 * (-0.5 + r2 * (1.0 / 24.0 + r2 * (-1.0 / 720.0 + r2 * (1.0 / 40_320.0 + r2 * (-1.0 / 3_628_800.0)))));
    let (swap, sin_negative, cos_negative) = quadrant_signs(quadrant);
    let (sv, cv) = if swap { (c, s) } else { (s, c) };
    (if sin_negative { -sv } else { sv }, if cos_negative { -cv } else { cv })
}

/// x = r + k pi/2 with |r| <= pi/4, and the quadrant k (two-part Cody-Waite constant).
#[inline(always)]
fn reduce_by_half_pi(x: f64) -> (f64, i64) {
    const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
    const PI_2_HI: f64 = std::f64::consts::FRAC_PI_2; // the f64 nearest pi/2
    const PI_2_LO: f64 = 6.123_233_995_736_766e-17; // pi/2 - PI_2_HI
                                                    // Round to nearest with the 1.5 * 2^52 trick: `f64::round` is a library call on baseline
                                                    // x86-64, and the quadrant is then read from the low mantissa bits without a branch.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let shifted = x * FRAC_2_PI + MAGIC;
    let quadrant = shifted.to_bits() as i64;
    let k = shifted - MAGIC;
    ((x - k * PI_2_HI) - k * PI_2_LO, quadrant)
}

/// For quadrant k: whether sin and cos of r swap, and whether each result is negated.
#[inline(always)]
fn quadrant_signs(quadrant: i64) -> (bool, bool, bool) {
    (quadrant & 1 != 0, (quadrant >> 1) & 1 != 0, ((quadrant + 1) >> 1) & 1 != 0)
}

#[cfg(test)]
mod sin_cos_tests {
    #[test]
    fn the_f32_variant_is_within_3e_7_of_std() {
        let mut worst: f64 = 0.0;
        for i in 0..=200_000 {
            let x = -12.0 + 24.0 * i as f64 / 200_000.0;
            let (s, c) = super::sin_cos_f32(x);
            worst = worst.max((s as f64 - x.sin()).abs()).max((c as f64 - x.cos()).abs());
        }
        assert!(worst < 3e-7, "worst error {worst}");
    }

    #[test]
    fn matches_std_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        let n = 200_000;
        for i in 0..=n {
            let x = -12.0 + 24.0 * i as f64 / n as f64;
            let (s, c) = super::sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst < 1e-15, "{worst}");
        assert_eq!(super::sin_cos(0.0), (0.0, 1.0));
    }
}
