//! Self-collision pairs that cannot touch anywhere within the joint position limits, proved at
//! load time so that the collision checker's verdict paths can skip them.
//!
//! Why: the Panda's `panda_link5` and `panda_link7` are listed as a self-collision pair, and
//! their bounding spheres overlap in every configuration (the links are two joints apart), so a
//! checker that tests the pair walks their ~60 sphere pairs in every free configuration, ~18 %
//! of a batch check, without ever finding a contact.
//!
//! The proof: when the two groups' frames are at most two joints apart, their spheres' distances
//! depend on those joints only. The box of those joints' limits is split into cells; at a cell's
//! centre every sphere pair must clear its radius sum by more than the farthest the spheres can
//! move within the cell. A sphere centre moves at most `rho_j |dq_j|` when joint j turns by
//! `dq_j`, `rho_j` bounding its distance from joint j's axis (the frame origin the joint rotates
//! about, plus the lengths of the fixed offsets after it: rotations keep lengths), so a cell of
//! half-widths `w_j` moves it by at most `sum_j rho_j w_j`. A cell that fails is halved along its
//! widest side; a sphere pair that touches at a cell centre, or a cell budget spent, leaves the
//! pair unproved (it stays checked).
use nalgebra::{Matrix3, Vector3};

use crate::model::{CollisionSphere, Joint};

/// Clearance (m) a proof keeps beyond the motion bound: far above the f64 rounding of forward
/// kinematics (~1e-15 m) and of the f32 batch check's centres (< 1e-6 m).
pub const PROOF_MARGIN: f64 = 1e-5;

/// Cell evaluations one pair may use before it is given up on (a few milliseconds at most).
const CELL_BUDGET: usize = 20_000;

/// Smallest cell half-width (rad) before a pair is given up on.
const MIN_HALF_WIDTH: f64 = 1e-3;

/// The pairs of `pairs` (indices into the groups of `spheres`) proved never to touch within the
/// limits of `joints`, each with the smallest clearance seen at a cell centre (m).
pub fn separated_pairs(
    joints: &[Joint],
    spheres: &[CollisionSphere],
    pairs: &[(usize, usize)],
) -> Vec<((usize, usize), f64)> {
    pairs.iter().filter_map(|&pair| prove_separated(joints, spheres, pair).map(|clearance| (pair, clearance))).collect()
}

/// The frame every sphere of `group` is fixed to, if they share one (and the group has any).
fn group_frame(spheres: &[CollisionSphere], group: usize) -> Option<usize> {
    let mut frames = spheres.iter().filter(|s| s.group == group).map(|s| s.frame);
    let first = frames.next()?;
    frames.all(|f| f == first).then_some(first)
}

/// The smallest centre clearance of `pair` if the pair is proved separated over the limits.
fn prove_separated(joints: &[Joint], spheres: &[CollisionSphere], (a, b): (usize, usize)) -> Option<f64> {
    let (fa, fb) = (group_frame(spheres, a)?, group_frame(spheres, b)?);
    let ((near, fa), (far, fb)) = if fa <= fb { ((a, fa), (b, fb)) } else { ((b, fb), (a, fa)) };
    // Joints fa..fb (joint j moves frame j + 1) lie between the two frames.
    let between = &joints[fa..fb];
    if between.len() > 2 {
        return None;
    }
    let fixed: Vec<&CollisionSphere> = spheres.iter().filter(|s| s.group == near).collect();
    let moving: Vec<&CollisionSphere> = spheres.iter().filter(|s| s.group == far).collect();
    // rho[m][j]: bound on moving centre m's distance from joint j's axis, for every q: exact
    // for the last joint (the axis is its frame's z), else the fixed offsets after the joint
    // plus the centre's distance from its frame origin (rotations keep lengths).
    let rho: Vec<Vec<f64>> = moving
        .iter()
        .map(|s| {
            (0..between.len())
                .map(|j| match between[j + 1..].iter().map(|joint| joint.origin.position.norm()).sum::<f64>() {
                    _ if j + 1 == between.len() => s.center.x.hypot(s.center.y),
                    offsets => offsets + s.center.norm(),
                })
                .collect()
        })
        .collect();
    let mut stack: Vec<Vec<(f64, f64)>> = vec![between.iter().map(|j| (j.lower, j.upper)).collect()];
    let (mut cells, mut smallest) = (0usize, f64::INFINITY);
    while let Some(cell) = stack.pop() {
        cells += 1;
        if cells > CELL_BUDGET {
            return None;
        }
        let centre: Vec<f64> = cell.iter().map(|&(lo, hi)| 0.5 * (lo + hi)).collect();
        let (rotation, position) = relative_pose(between, &centre);
        // The side to halve if the cell fails: the one along which a failing centre moves most.
        let mut split: Option<(usize, f64)> = None;
        for (m, rho) in moving.iter().zip(&rho) {
            let p = rotation * m.center + position;
            let clearance =
                fixed.iter().map(|f| (p - f.center).norm() - f.radius - m.radius).fold(f64::INFINITY, f64::min);
            smallest = smallest.min(clearance);
            if clearance <= 0.0 {
                return None; // they touch here
            }
            let moves: Vec<f64> = cell.iter().zip(rho).map(|(&(lo, hi), r)| 0.5 * (hi - lo) * r).collect();
            if clearance > moves.iter().sum::<f64>() + PROOF_MARGIN {
                continue;
            }
            for (side, &by) in moves.iter().enumerate() {
                if split.is_none_or(|(_, most)| by > most) {
                    split = Some((side, by));
                }
            }
        }
        let Some((side, _)) = split else { continue };
        let (lo, hi) = cell[side];
        if 0.5 * (hi - lo) < MIN_HALF_WIDTH {
            return None;
        }
        let mid = 0.5 * (lo + hi);
        for half in [(lo, mid), (mid, hi)] {
            let mut next = cell.clone();
            next[side] = half;
            stack.push(next);
        }
    }
    Some(smallest)
}

/// The pose of the frame after `between` in the frame before it, at joint positions `q`.
fn relative_pose(between: &[Joint], q: &[f64]) -> (Matrix3<f64>, Vector3<f64>) {
    let (mut rotation, mut position) = (Matrix3::identity(), Vector3::zeros());
    for (joint, &angle) in between.iter().zip(q) {
        position += rotation * joint.origin.position;
        let (s, c) = angle.sin_cos();
        let rz = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        rotation = rotation * joint.origin.rotation * rz;
    }
    (rotation, position)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{forward_kinematics, FramePoses};
    use crate::{EndEffector, LimitProfile, RobotModel};

    fn names(robot: &RobotModel, pairs: &[((usize, usize), f64)]) -> Vec<[String; 2]> {
        let name = |g: usize| robot.collision_groups[g].clone();
        pairs.iter().map(|&((a, b), _)| [name(a), name(b)]).collect()
    }

    #[test]
    fn the_pandas_link5_and_link7_are_proved_apart_and_no_other_pair() {
        for ee in [EndEffector::Catcher, EndEffector::Hand, EndEffector::None] {
            let robot = RobotModel::panda(ee, LimitProfile::Paper).unwrap();
            assert_eq!(names(&robot, &robot.separated_self_pairs), [["panda_link5", "panda_link7"]], "{ee}");
        }
    }

    /// Independent of the proof's own kinematics: the world FK on a fine grid of the two joints
    /// between the links (the other joints at random values) never brings them into contact,
    /// and comes within a millimetre of the clearance the proof reported (it is not vacuous).
    #[test]
    fn a_separated_pair_never_touches_on_a_fine_grid_of_its_joints() {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let &((a, b), reported) = &robot.separated_self_pairs[0];
        let spheres = |g: usize| robot.spheres.iter().filter(move |s| s.group == g);
        let (j6, j7) = (&robot.joints[5], &robot.joints[6]);
        let mut q = [0.3, -0.7, 0.4, -2.0, 1.1, 0.0, 0.0];
        let mut poses = FramePoses::default();
        let mut smallest = f64::INFINITY;
        let steps = 300;
        for i in 0..=steps {
            for k in 0..=steps {
                q[5] = j6.lower + (j6.upper - j6.lower) * i as f64 / steps as f64;
                q[6] = j7.lower + (j7.upper - j7.lower) * k as f64 / steps as f64;
                forward_kinematics(&robot, &q, &mut poses);
                let world = |s: &CollisionSphere| poses.pose(s.frame).transform_point(&s.center);
                for sa in spheres(a) {
                    for sb in spheres(b) {
                        smallest = smallest.min((world(sa) - world(sb)).norm() - sa.radius - sb.radius);
                    }
                }
            }
        }
        assert!(smallest > 0.0, "the pair touches: clearance {smallest}");
        assert!(smallest < reported + 1e-3, "grid minimum {smallest} vs the proof's {reported}");
    }

    /// Spheres grown by more than the pair's clearance touch, and the proof says so; grown by
    /// less, it still proves them apart (with finer cells).
    #[test]
    fn a_pair_made_to_touch_is_not_proved_apart() {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let &((a, b), clearance) = &robot.separated_self_pairs[0];
        let grown = |by: f64| {
            let mut spheres = robot.spheres.clone();
            spheres.iter_mut().filter(|s| s.group == b).for_each(|s| s.radius += by);
            separated_pairs(&robot.joints, &spheres, &[(a, b)])
        };
        assert!(grown(clearance + 5e-4).is_empty());
        assert_eq!(grown(clearance - 5e-4).len(), 1);
    }

    #[test]
    fn pairs_more_than_two_joints_apart_are_left_to_the_checker() {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let group = |name: &str| robot.collision_groups.iter().position(|g| g == name).unwrap();
        // Link 0 and link 5 never touch in practice, but five joints lie between them.
        let pair = (group("panda_link0"), group("panda_link5"));
        assert!(robot.self_collision_pairs.contains(&pair));
        assert!(separated_pairs(&robot.joints, &robot.spheres, &[pair]).is_empty());
    }
}
