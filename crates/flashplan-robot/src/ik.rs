//! Inverse kinematics: damped least squares with joint limits and random restarts, in the spirit
//! of Orocos KDL / TRAC-IK. The first attempt starts at the seed; later attempts start at
//! deterministic random configurations. Candidates must pass a caller-supplied acceptance test
//! (usually "collision-free"); among the accepted solutions the one nearest the seed (max-norm)
//! is returned first.
use nalgebra::{SMatrix, SVector, Vector3};
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::RobotError;
use crate::kinematics::{end_effector_jacobian, end_effector_pose, forward_kinematics, FramePoses};
use crate::model::RobotModel;
use crate::spatial::{is_rotation, rotation_error, Pose};
use crate::{JointVector, DOF};

/// Tunables of [`solve_ik`]; the defaults reach 1e-6 m / 1e-5 rad.
#[derive(Debug, Clone, Copy)]
pub struct IkOptions {
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// Attempts (the seed, then random restarts).
    pub max_attempts: usize,
    /// Convergence thresholds.
    pub position_tolerance: f64,
    /// Convergence threshold on the orientation error (rad).
    pub orientation_tolerance: f64,
    /// Damping lambda^2 of the least-squares step.
    pub damping: f64,
    /// Largest joint step per iteration (rad).
    pub max_step: f64,
    /// How many distinct accepted solutions to collect before stopping.
    pub solutions: usize,
    /// Solutions closer than this (max-norm, rad; at least 1e-3) count as one.
    pub distinct: f64,
    /// Looser (position m, orientation rad) bounds, TRAC-IK style: a descent that does not meet
    /// the tolerances but ends within these is kept as a near solution, and near solutions are
    /// returned only when no attempt met the tolerances (a pose just out of reach).
    pub near_tolerance: Option<(f64, f64)>,
    /// Weight of the orientation rows of the least-squares step (1 = as position, in m per
    /// rad). Below 1 the descent meets the position first and keeps the orientation error
    /// the pose leaves: for a pose at the rim of the workspace, where both cannot be met.
    pub orientation_weight: f64,
    /// Seed of the restart generator (results are deterministic).
    pub rng_seed: u64,
    /// Ignore rotation about the tool z axis (5-DoF task): for a round end effector such as the
    /// catcher only the direction of its axis matters. The orientation error is then the angle
    /// between the tool z axes.
    pub free_roll: bool,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 60,
            max_attempts: 200,
            position_tolerance: 1e-6,
            orientation_tolerance: 1e-5,
            damping: 1e-6,
            max_step: 0.4,
            solutions: 1,
            distinct: 1e-3,
            near_tolerance: None,
            orientation_weight: 1.0,
            rng_seed: 0x1c0ffee,
            free_roll: false,
        }
    }
}

/// One accepted IK solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// The joint configuration.
    pub q: JointVector,
    /// Distance of the end effector from the target position (m).
    pub position_error: f64,
    /// Angle between the end-effector and the target orientation (rad; the tool axes' angle with `free_roll`).
    pub orientation_error: f64,
}

/// Why no solution was returned.
#[derive(Debug, Clone, PartialEq)]
pub enum IkFailure {
    /// The target is farther from the shoulder than the arm reaches.
    Unreachable {
        /// Distance of the target from the shoulder (m).
        distance: f64,
        /// The arm's reach (m).
        reach: f64,
    },
    /// Solutions were found but all were rejected (e.g. in collision).
    AllRejected {
        /// Attempts that converged before rejection.
        converged: usize,
    },
    /// No attempt converged; the best residual is reported.
    NotConverged {
        /// The best attempt's position error (m).
        position_error: f64,
        /// Its orientation error (rad).
        orientation_error: f64,
    },
}

impl std::fmt::Display for IkFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IkFailure::Unreachable { distance, reach } => {
                write!(f, "unreachable: target is {distance:.3} m from the shoulder, the arm reaches {reach:.3} m")
            }
            IkFailure::AllRejected { converged } => {
                write!(f, "{converged} kinematic solutions found, all rejected (collision)")
            }
            IkFailure::NotConverged { position_error, orientation_error } => {
                write!(f, "no convergence: best residual {position_error:.2e} m, {orientation_error:.2e} rad")
            }
        }
    }
}

/// Upper bound of the distance from the shoulder (joint 2) to the end-effector frame.
pub fn reach(model: &RobotModel) -> f64 {
    let link_sum: f64 = model.joints[2..].iter().map(|j| j.origin.position.norm()).sum();
    link_sum + model.tip.position.norm()
}

/// Solves for configurations whose end-effector pose equals `target`.
///
/// `accept` filters converged candidates (return `true` to keep one). Returns the accepted
/// solutions sorted by max-norm distance to `seed`, at most `options.solutions` of them.
pub fn solve_ik(
    model: &RobotModel,
    target: &Pose,
    seed: &JointVector,
    options: &IkOptions,
    accept: impl FnMut(&JointVector) -> bool,
) -> Result<Result<Vec<IkSolution>, IkFailure>, RobotError> {
    solve_ik_seeded(model, target, std::slice::from_ref(seed), options, accept)
}

/// [`solve_ik`] with several seeds: the first attempts start at `seeds` in order (warm starts,
/// e.g. solutions of nearby poses), the rest at random configurations; solutions closer than
/// `options.distinct` (max-norm) to one already found are dropped. Sorted by distance to
/// `seeds[0]`.
pub fn solve_ik_seeded(
    model: &RobotModel,
    target: &Pose,
    seeds: &[JointVector],
    options: &IkOptions,
    mut accept: impl FnMut(&JointVector) -> bool,
) -> Result<Result<Vec<IkSolution>, IkFailure>, RobotError> {
    let Some(seed) = seeds.first() else {
        return Err(RobotError::InvalidInput { field: "seeds".into(), problem: "at least one seed is needed".into() });
    };
    if !target.position.iter().all(|v| v.is_finite()) {
        return Err(RobotError::InvalidInput { field: "position".into(), problem: "must be finite".into() });
    }
    if !is_rotation(&target.rotation, 1e-6) {
        return Err(RobotError::InvalidInput {
            field: "rotation".into(),
            problem: "not a rotation matrix (orthonormal, det +1)".into(),
        });
    }
    for s in seeds {
        model.check_configuration("seed", s)?;
    }
    let shoulder = model.joints[0].origin.position + model.joints[1].origin.position;
    let distance = (target.position - shoulder).norm();
    let reach = reach(model);
    if distance > reach {
        return Ok(Err(IkFailure::Unreachable { distance, reach }));
    }

    let lower = model.lower_limits();
    let upper = model.upper_limits();
    let mut rng = ChaCha8Rng::seed_from_u64(options.rng_seed);
    let mut poses = FramePoses::default();
    let mut found: Vec<IkSolution> = Vec::new();
    let mut near: Vec<IkSolution> = Vec::new();
    let mut converged = 0;
    let mut best = (f64::INFINITY, f64::INFINITY);
    let distinct =
        |list: &[IkSolution], q: &JointVector| list.iter().all(|f| max_distance(&f.q, q) >= options.distinct.max(1e-3));
    for attempt in 0..options.max_attempts {
        let start = if attempt < seeds.len() {
            seeds[attempt]
        } else {
            std::array::from_fn(|i| lower[i] + (upper[i] - lower[i]) * unit(&mut rng))
        };
        let Some((sol, exact)) = descend(model, target, start, options, &lower, &upper, &mut poses, &mut best) else {
            continue;
        };
        if !exact {
            if found.is_empty() && near.len() < options.solutions && distinct(&near, &sol.q) && accept(&sol.q) {
                near.push(sol);
            }
            continue;
        }
        converged += 1;
        if !distinct(&found, &sol.q) || !accept(&sol.q) {
            continue;
        }
        found.push(sol);
        if found.len() >= options.solutions {
            break;
        }
    }
    if found.is_empty() && !near.is_empty() {
        found = near;
    }
    if found.is_empty() {
        return Ok(Err(if converged > 0 {
            IkFailure::AllRejected { converged }
        } else {
            IkFailure::NotConverged { position_error: best.0, orientation_error: best.1 }
        }));
    }
    found.sort_by(|a, b| max_distance(&a.q, seed).total_cmp(&max_distance(&b.q, seed)));
    Ok(Ok(found))
}

/// Rotation vector turning axis `from` onto axis `to` (shortest arc).
fn axis_alignment_error(from: &Vector3<f64>, to: &Vector3<f64>) -> Vector3<f64> {
    let axis = from.cross(to);
    let (s, c) = (axis.norm(), from.dot(to));
    let angle = s.atan2(c);
    if s > 1e-12 {
        axis * (angle / s)
    } else if c < 0.0 {
        // Opposite axes: any perpendicular rotation by pi.
        let helper = if from.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        from.cross(&helper).normalize() * std::f64::consts::PI
    } else {
        Vector3::zeros()
    }
}

fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn max_distance(a: &JointVector, b: &JointVector) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// One damped-least-squares descent from `q`; `Some((solution, true))` when it converged within
/// the limits, `Some((last iterate, false))` when it ended within `near_tolerance` instead.
/// A joint pinned at a limit with the step pushing it outward is dropped from the Jacobian for
/// that step, so the other joints take over instead of the descent stalling at the limit.
#[allow(clippy::too_many_arguments)]
fn descend(
    model: &RobotModel,
    target: &Pose,
    mut q: JointVector,
    options: &IkOptions,
    lower: &JointVector,
    upper: &JointVector,
    poses: &mut FramePoses,
    best: &mut (f64, f64),
) -> Option<(IkSolution, bool)> {
    let zt = target.rotation.column(2).into_owned();
    // Two axes orthogonal to the target tool axis, for the 5-DoF (free roll) task.
    let helper = if zt.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = zt.cross(&helper).normalize();
    let v = zt.cross(&u);
    for _ in 0..options.max_iterations {
        forward_kinematics(model, &q, poses);
        let ee = end_effector_pose(model, poses);
        let dp: Vector3<f64> = target.position - ee.position;
        let dr = if options.free_roll {
            axis_alignment_error(&ee.rotation.column(2).into_owned(), &zt)
        } else {
            rotation_error(&target.rotation, &ee.rotation)
        };
        let (pe, oe) = (dp.norm(), dr.norm());
        if pe + oe < best.0 + best.1 {
            *best = (pe, oe);
        }
        if pe < options.position_tolerance && oe < options.orientation_tolerance {
            return Some((IkSolution { q, position_error: pe, orientation_error: oe }, true));
        }
        let mut j = end_effector_jacobian(model, poses);
        let mut dq = dls_step(&j, &dp, &dr, options, &u, &v)?;
        let mut locked = false;
        for i in 0..DOF {
            let pushes_out = (q[i] <= lower[i] && dq[i] < 0.0) || (q[i] >= upper[i] && dq[i] > 0.0);
            if pushes_out {
                j.column_mut(i).fill(0.0);
                locked = true;
            }
        }
        if locked {
            dq = dls_step(&j, &dp, &dr, options, &u, &v)?;
        }
        let norm = dq.amax();
        if norm > options.max_step {
            dq *= options.max_step / norm;
        }
        for i in 0..DOF {
            q[i] = (q[i] + dq[i]).clamp(lower[i], upper[i]);
        }
    }
    let (near_p, near_o) = options.near_tolerance?;
    forward_kinematics(model, &q, poses);
    let ee = end_effector_pose(model, poses);
    let pe = (target.position - ee.position).norm();
    let oe = if options.free_roll {
        axis_alignment_error(&ee.rotation.column(2).into_owned(), &zt)
    } else {
        rotation_error(&target.rotation, &ee.rotation)
    }
    .norm();
    (pe < near_p && oe < near_o).then_some((IkSolution { q, position_error: pe, orientation_error: oe }, false))
}

/// dq = J^T (J J^T + lambda^2 I)^-1 e, with the angular rows projected on (u, v) for free roll.
fn dls_step(
    j: &crate::Jacobian,
    dp: &Vector3<f64>,
    dr: &Vector3<f64>,
    options: &IkOptions,
    u: &Vector3<f64>,
    v: &Vector3<f64>,
) -> Option<SVector<f64, DOF>> {
    let k = options.orientation_weight;
    if options.free_roll {
        let mut j5 = SMatrix::<f64, 5, DOF>::zeros();
        for c in 0..DOF {
            let w = Vector3::new(j[(3, c)], j[(4, c)], j[(5, c)]);
            for r in 0..3 {
                j5[(r, c)] = j[(r, c)];
            }
            j5[(3, c)] = k * u.dot(&w);
            j5[(4, c)] = k * v.dot(&w);
        }
        let e = SVector::<f64, 5>::new(dp.x, dp.y, dp.z, k * u.dot(dr), k * v.dot(dr));
        let jjt: SMatrix<f64, 5, 5> = j5 * j5.transpose() + SMatrix::<f64, 5, 5>::identity() * options.damping;
        Some(j5.transpose() * jjt.cholesky()?.solve(&e))
    } else {
        let e = SVector::<f64, 6>::new(dp.x, dp.y, dp.z, k * dr.x, k * dr.y, k * dr.z);
        let mut j = *j;
        for c in 0..DOF {
            for r in 3..6 {
                j[(r, c)] *= k;
            }
        }
        let jjt: SMatrix<f64, 6, 6> = j * j.transpose() + SMatrix::<f64, 6, 6>::identity() * options.damping;
        Some(j.transpose() * jjt.cholesky()?.solve(&e))
    }
}

/// One pose's answer as `flashplan ik` writes it: the first solution and its errors, measured
/// again by forward kinematics (all solutions when more were asked for), or why there is none.
#[derive(Debug, Clone, serde::Serialize)]
pub struct IkAnswer {
    /// A solution was found.
    pub success: bool,
    /// The first solution (null on failure).
    pub q: Option<JointVector>,
    /// Its end-effector position error (m).
    pub position_error_m: Option<f64>,
    /// Its orientation error (rad, full rotation).
    pub orientation_error_rad: Option<f64>,
    /// Every solution, when more than one was asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solutions: Option<Vec<JointVector>>,
    /// Why there is no solution.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

impl IkAnswer {
    /// The answer for `target` from [`solve_ik`]'s result; `all` lists every solution.
    pub fn of(model: &RobotModel, target: &Pose, result: &Result<Vec<IkSolution>, IkFailure>, all: bool) -> IkAnswer {
        match result {
            Ok(solutions) if !solutions.is_empty() => {
                let mut poses = FramePoses::default();
                let q = solutions[0].q;
                forward_kinematics(model, &q, &mut poses);
                let ee = end_effector_pose(model, &poses);
                let pe = (target.position - ee.position).norm();
                let oe = rotation_error(&target.rotation, &ee.rotation).norm();
                IkAnswer {
                    success: true,
                    q: Some(q),
                    position_error_m: Some(pe),
                    orientation_error_rad: Some(oe),
                    solutions: all.then(|| solutions.iter().map(|s| s.q).collect()),
                    reason: None,
                }
            }
            other => IkAnswer {
                success: false,
                q: None,
                position_error_m: None,
                orientation_error_rad: None,
                solutions: None,
                reason: Some(match other {
                    Err(failure) => failure.to_string(),
                    Ok(_) => "no solution".into(),
                }),
            },
        }
    }
}
