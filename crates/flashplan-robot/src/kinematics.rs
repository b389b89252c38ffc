//! Forward kinematics and the geometric Jacobian.
use nalgebra::{Matrix3, Vector3};

use crate::model::RobotModel;
use crate::spatial::Pose;
use crate::{Jacobian, JointVector, DOF};

/// World poses of the moving frames: index 0 is the base, index i the frame after joint i.
/// Reused between calls; filling it allocates nothing.
#[derive(Debug, Clone, Copy)]
pub struct FramePoses {
    pub rotations: [Matrix3<f64>; DOF + 1],
    pub positions: [Vector3<f64>; DOF + 1],
}

impl Default for FramePoses {
    fn default() -> Self {
        FramePoses { rotations: [Matrix3::identity(); DOF + 1], positions: [Vector3::zeros(); DOF + 1] }
    }
}

impl FramePoses {
    pub fn pose(&self, frame: usize) -> Pose {
        Pose { rotation: self.rotations[frame], position: self.positions[frame] }
    }
}

/// [`joint_rotation`] from a precomputed (sin q, cos q).
#[inline(always)]
pub(crate) fn joint_rotation_sc(origin: &Matrix3<f64>, (s, c): (f64, f64)) -> Matrix3<f64> {
    let a0 = origin.column(0);
    let a1 = origin.column(1);
    Matrix3::from_columns(&[a0 * c + a1 * s, a1 * c - a0 * s, origin.column(2).into_owned()])
}

/// Fills `out` with the world pose of every moving frame at `q`.
pub fn forward_kinematics(model: &RobotModel, q: &JointVector, out: &mut FramePoses) {
    // All trigonometry first: the 7 polynomial evaluations are independent and overlap in the
    // pipeline, while the frame chain below is inherently serial.
    let sc: [(f64, f64); DOF] = std::array::from_fn(|i| crate::spatial::sin_cos(q[i]));
    for (i, (j, sc)) in model.joints.iter().zip(sc).enumerate() {
        let parent_r = out.rotations[i];
        out.positions[i + 1] = parent_r * j.origin.position + out.positions[i];
        let a = match j.signed_permutation {
            Some(p) => Matrix3::from_columns(&[
                parent_r.column(p[0].0) * p[0].1,
                parent_r.column(p[1].0) * p[1].1,
                parent_r.column(p[2].0) * p[2].1,
            ]),
            None => parent_r * j.origin.rotation,
        };
        out.rotations[i + 1] = joint_rotation_sc(&a, sc);
    }
}

/// The end-effector frame in the world, from poses filled by [`forward_kinematics`].
pub fn end_effector_pose(model: &RobotModel, poses: &FramePoses) -> Pose {
    poses.pose(DOF).compose(&model.tip)
}

/// World origins of `panda_link1` .. `panda_link8`.
pub fn link_origins(model: &RobotModel, poses: &FramePoses) -> [Vector3<f64>; DOF + 1] {
    let mut o = [Vector3::zeros(); DOF + 1];
    o[..DOF].copy_from_slice(&poses.positions[1..]);
    o[DOF] = poses.pose(DOF).transform_point(&model.flange.position);
    o
}

/// Geometric Jacobian of the end-effector frame, world-aligned (linear rows first, then angular).
pub fn end_effector_jacobian(model: &RobotModel, poses: &FramePoses) -> Jacobian {
    let p = end_effector_pose(model, poses).position;
    let mut jac = Jacobian::zeros();
    for i in 0..DOF {
        let z = poses.rotations[i + 1].column(2).into_owned();
        let lin = z.cross(&(p - poses.positions[i + 1]));
        for r in 0..3 {
            jac[(r, i)] = lin[r];
            jac[(r + 3, i)] = z[r];
        }
    }
    jac
}

impl RobotModel {
    /// Convenience wrapper of [`forward_kinematics`].
    pub fn forward_kinematics(&self, q: &JointVector, out: &mut FramePoses) {
        forward_kinematics(self, q, out)
    }

    /// Convenience wrapper of [`end_effector_pose`].
    pub fn end_effector_pose(&self, poses: &FramePoses) -> Pose {
        end_effector_pose(self, poses)
    }
}
