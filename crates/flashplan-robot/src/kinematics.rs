//! Forward kinematics and the geometric Jacobian.
use std::mem::MaybeUninit;

use nalgebra::{Matrix3, Vector3};

use crate::model::RobotModel;
use crate::spatial::Pose;
use crate::{Jacobian, JointVector, DOF};

/// World poses of the moving frames: index 0 is the base, index i the frame after joint i.
/// Reused between calls; filling it allocates nothing.
#[derive(Debug, Clone, Copy)]
pub struct FramePoses {
    /// Rotation of each frame in the world.
    pub rotations: [Matrix3<f64>; DOF + 1],
    /// Origin of each frame in the world (m).
    pub positions: [Vector3<f64>; DOF + 1],
}

impl Default for FramePoses {
    fn default() -> Self {
        FramePoses { rotations: [Matrix3::identity(); DOF + 1], positions: [Vector3::zeros(); DOF + 1] }
    }
}

impl FramePoses {
    /// The pose of `frame` (0 = base, i = after joint i).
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

/// A lane value type of [`forward_kinematics_lanes_of`]: `f64` (bit-identical to
/// [`forward_kinematics`]) or `f32` (twice the lanes per SIMD register, for filters that
/// tolerate ~1e-6 m of error).
pub trait LaneReal:
    Copy + std::ops::Add<Output = Self> + std::ops::Sub<Output = Self> + std::ops::Mul<Output = Self>
{
    /// Additive identity.
    const ZERO: Self;
    /// Multiplicative identity.
    const ONE: Self;
    /// The nearest value of this type.
    fn from_f64(v: f64) -> Self;
    /// (sin x, cos x) in this type.
    fn sin_cos(x: f64) -> (Self, Self);
}

impl LaneReal for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    #[inline(always)]
    fn from_f64(v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn sin_cos(x: f64) -> (f64, f64) {
        crate::spatial::sin_cos(x)
    }
}

impl LaneReal for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    #[inline(always)]
    fn from_f64(v: f64) -> f32 {
        v as f32
    }
    #[inline(always)]
    fn sin_cos(x: f64) -> (f32, f32) {
        crate::spatial::sin_cos_f32(x)
    }
}

/// World poses of the moving frames of `L` configurations at once, lane-minor:
/// `r[frame][3 * row + col][lane]`, `p[frame][row][lane]` (frame 0 is the base).
#[derive(Debug, Clone, Copy)]
pub struct LanePosesOf<T, const L: usize> {
    /// Rotation entries per frame, row-major, then lane.
    pub r: [[[T; L]; 9]; DOF + 1],
    /// Position entries per frame, then lane (m).
    pub p: [[[T; L]; 3]; DOF + 1],
}

/// [`LanePosesOf`] in f64, as [`forward_kinematics_lanes`] fills it.
pub type LanePoses<const L: usize> = LanePosesOf<f64, L>;

/// Forward kinematics of `L` configurations with every step a loop over the lanes (so it
/// vectorizes). Per lane it performs [`forward_kinematics`]'s operations in the same order, so
/// the frames are bit-identical (tested), and batch and scalar collision checks agree exactly.
#[inline(always)]
pub fn forward_kinematics_lanes<const L: usize>(model: &RobotModel, qs: &[JointVector; L]) -> LanePoses<L> {
    forward_kinematics_lanes_of::<f64, L>(model, qs)
}

/// [`forward_kinematics_lanes`] in the lane type `T` ([`LaneReal::sin_cos`], then every product
/// and sum of the frame chain in `T`).
#[inline(always)]
pub fn forward_kinematics_lanes_of<T: LaneReal, const L: usize>(
    model: &RobotModel,
    qs: &[JointVector; L],
) -> LanePosesOf<T, L> {
    let mut out = MaybeUninit::uninit();
    *forward_kinematics_lanes_into(model, qs, &mut out)
}

/// [`forward_kinematics_lanes_of`] written into `out` (left uninitialized by the caller): a
/// batch collision check calls it ~10^5 times per planning second, and zeroing then copying
/// the 3 KB of poses cost ~5 % of RRT-Connect's time.
// Index loops over lane-minor arrays are the point: they are what vectorizes.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
pub fn forward_kinematics_lanes_into<'a, T: LaneReal, const L: usize>(
    model: &RobotModel,
    qs: &[JointVector; L],
    out: &'a mut MaybeUninit<LanePosesOf<T, L>>,
) -> &'a LanePosesOf<T, L> {
    // All trigonometry first: the polynomial evaluations are independent and overlap in the
    // pipeline, while the frame chain below is inherently serial.
    let mut sin = [[T::ZERO; L]; DOF];
    let mut cos = [[T::ZERO; L]; DOF];
    for i in 0..DOF {
        for l in 0..L {
            let (s, c) = T::sin_cos(qs[l][i]);
            sin[i][l] = s;
            cos[i][l] = c;
        }
    }
    let o = out.as_mut_ptr();
    // SAFETY: frames are written through `o` as places, frame i + 1 after frame i; the only
    // references taken are to frame i once it is written, and no write overlaps them; every
    // element of every frame is written before `assume_init_ref`.
    unsafe {
        (*o).r[0] = [[T::ZERO; L]; 9];
        for d in [0, 4, 8] {
            (*o).r[0][d] = [T::ONE; L];
        }
        (*o).p[0] = [[T::ZERO; L]; 3];
        for (i, j) in model.joints.iter().enumerate() {
            // References to frame i (written): copying it out cost a `memmove` call per joint.
            let r = &*std::ptr::addr_of!((*o).r[i]);
            let parent_p = &*std::ptr::addr_of!((*o).p[i]);
            let jo = &j.origin;
            let op = [T::from_f64(jo.position.x), T::from_f64(jo.position.y), T::from_f64(jo.position.z)];
            let mut p = [[T::ZERO; L]; 3];
            for row in 0..3 {
                for l in 0..L {
                    p[row][l] = r[3 * row][l] * op[0]
                        + r[3 * row + 1][l] * op[1]
                        + r[3 * row + 2][l] * op[2]
                        + parent_p[row][l];
                }
            }
            (*o).p[i + 1] = p;
            // A = R_parent * R_origin: a signed column permutation for the Panda's joints.
            let mut a = [[T::ZERO; L]; 9];
            match j.signed_permutation {
                Some(perm) => {
                    for row in 0..3 {
                        for (col, &(src, sign)) in perm.iter().enumerate() {
                            let sign = T::from_f64(sign);
                            for l in 0..L {
                                a[3 * row + col][l] = r[3 * row + src][l] * sign;
                            }
                        }
                    }
                }
                None => {
                    for row in 0..3 {
                        for col in 0..3 {
                            let (o0, o1, o2) = (jo.rotation[(0, col)], jo.rotation[(1, col)], jo.rotation[(2, col)]);
                            let (o0, o1, o2) = (T::from_f64(o0), T::from_f64(o1), T::from_f64(o2));
                            for l in 0..L {
                                a[3 * row + col][l] =
                                    r[3 * row][l] * o0 + r[3 * row + 1][l] * o1 + r[3 * row + 2][l] * o2;
                            }
                        }
                    }
                }
            }
            // R = A * Rz(q): column 0 = a0 c + a1 s, column 1 = a1 c - a0 s, column 2 = a2.
            let mut rot = [[T::ZERO; L]; 9];
            for row in 0..3 {
                for l in 0..L {
                    let (a0, a1) = (a[3 * row][l], a[3 * row + 1][l]);
                    rot[3 * row][l] = a0 * cos[i][l] + a1 * sin[i][l];
                    rot[3 * row + 1][l] = a1 * cos[i][l] - a0 * sin[i][l];
                    rot[3 * row + 2][l] = a[3 * row + 2][l];
                }
            }
            (*o).r[i + 1] = rot;
        }
        // `model.joints` has DOF entries: frames 0..=DOF are all written.
        out.assume_init_ref()
    }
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
