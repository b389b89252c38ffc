//! Small rigid-transform helpers on nalgebra fixed-size types (no allocation).
use nalgebra::{Matrix3, Rotation3, Vector3};

/// A rigid pose: rotation and position of a frame in its parent (usually the world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub rotation: Matrix3<f64>,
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
        Pose {
            rotation: self.rotation * other.rotation,
            position: self.rotation * other.position + self.position,
        }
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
