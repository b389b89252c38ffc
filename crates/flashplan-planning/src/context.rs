//! The planning context: the state space plus validity and motion checking, with counters
//! (OMPL's SpaceInformation with its StateValidityChecker and MotionValidator).
use flashplan_robot::JointVector;
use flashplan_scene::CollisionChecker;

use crate::space::StateSpace;

/// What a planner works with during one call: the checker, the state space and its counters.
pub struct PlanningContext<'a> {
    /// The scene's collision checker.
    pub checker: &'a CollisionChecker,
    /// The joint-limit box.
    pub space: StateSpace,
    /// Configurations checked, including the samples inside motion checks.
    pub validity_checks: u64,
    /// Motions checked.
    pub motion_checks: u64,
}

impl<'a> PlanningContext<'a> {
    /// A context with zeroed counters.
    pub fn new(checker: &'a CollisionChecker) -> Self {
        PlanningContext { checker, space: StateSpace::new(checker.robot()), validity_checks: 0, motion_checks: 0 }
    }

    #[inline]
    /// The checker's verdict on `q`, counted.
    pub fn is_valid(&mut self, q: &JointVector) -> bool {
        self.validity_checks += 1;
        self.checker.is_valid(q)
    }

    /// Straight motion whose endpoints are already known valid (the usual case in trees).
    #[inline]
    pub fn is_motion_valid(&mut self, a: &JointVector, b: &JointVector) -> bool {
        self.motion_checks += 1;
        self.validity_checks += self.checker.motion_segments(a, b).saturating_sub(1) as u64;
        self.checker.is_interior_valid(a, b)
    }

    /// A tree extension from the valid `from` to `to`: `is_valid(to) && is_motion_valid(from, to)`
    /// in one batched check ([`CollisionChecker::is_extension_valid`]), counted as both.
    #[inline]
    pub fn is_extension_valid(&mut self, from: &JointVector, to: &JointVector) -> bool {
        self.motion_checks += 1;
        self.validity_checks += self.checker.motion_segments(from, to) as u64;
        self.checker.is_extension_valid(from, to)
    }

    /// Walks the straight motion from the valid state `a` towards `b` at the checker's resolution
    /// and returns the last valid sample before the first invalid one (`b` itself when the whole
    /// motion is valid), or None when not even the first step is valid: OMPL's
    /// `checkMotion(s1, s2, lastValid)`.
    pub fn last_valid(&mut self, a: &JointVector, b: &JointVector) -> Option<JointVector> {
        self.motion_checks += 1;
        let n = self.checker.motion_segments(a, b);
        let mut last = None;
        for k in 1..=n {
            let q = StateSpace::interpolate(a, b, k as f64 / n as f64);
            self.validity_checks += 1;
            if !self.checker.is_valid(&q) {
                break;
            }
            last = Some(q);
        }
        last
    }

    /// Clearance (m) for clearance-based costs (TRRT, BiTRRT).
    pub fn clearance(&mut self, q: &JointVector) -> f64 {
        self.validity_checks += 1;
        self.checker.clearance(q)
    }
}
