//! Verified FlashPlan: the network as the [`Proposer`] of
//! [`flashplan_planning::verified::Verified`], which checks its candidates, repairs and
//! searches within a deadline and never returns an invalid plan (stages and defaults there).
use std::ops::{Deref, DerefMut};

use flashplan_planning::verified::{Proposal, ProposedPath, Proposer, Verified};
use flashplan_planning::{PlanError, PlanRequest, PlanResult, QueryPlanner};
use flashplan_robot::{JointVector, RobotModel};
use flashplan_scene::CollisionChecker;

pub use flashplan_planning::verified::{
    updated_estimate, GuideSettings, InfeasibleCutoff, DEFAULT_DEADLINE_S, ESTIMATE_LIFETIME, GUIDE_BIAS, GUIDE_RADIUS,
    INFEASIBLE_BUDGET_S, INFEASIBLE_SCORE, LOCAL_REPAIR_BUDGET_S, NETWORK_GOALS, NETWORK_HEADROOM, SEARCH_FIRST_S,
    STAGES,
};

use crate::planner::{Candidate, Candidates, LearnedPlanner, Trajectory};
use crate::store::ModelSource;
use crate::NetworkError;

/// `flashplan-verified`: [`Verified`] around the learned planner, which scores every candidate
/// (the alternatives and detours are checked in turn when the chosen one is invalid). Its
/// settings are [`Verified`]'s, reached through `Deref`.
pub struct VerifiedPlanner(Verified<LearnedPlanner>);

impl VerifiedPlanner {
    /// The planner with the model of `source` and a deadline of `deadline_s` seconds.
    pub fn new(source: &ModelSource, robot: &RobotModel, deadline_s: f64) -> Result<VerifiedPlanner, NetworkError> {
        VerifiedPlanner::from_learned(LearnedPlanner::new(source, robot)?, deadline_s)
    }

    /// Wraps an already loaded learned planner.
    pub fn from_learned(mut learned: LearnedPlanner, deadline_s: f64) -> Result<VerifiedPlanner, NetworkError> {
        learned.set_candidates(Candidates::All);
        Ok(VerifiedPlanner(Verified::new("flashplan-verified", learned, deadline_s)?))
    }
}

impl Deref for VerifiedPlanner {
    type Target = Verified<LearnedPlanner>;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl DerefMut for VerifiedPlanner {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.0
    }
}

impl QueryPlanner for VerifiedPlanner {
    fn name(&self) -> &str {
        self.0.name()
    }

    fn plan(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        q_goal: &JointVector,
        request: &PlanRequest,
    ) -> Result<PlanResult, PlanError> {
        self.0.plan(checker, q_init, q_goal, request)
    }

    fn plan_goals(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        goals: &[JointVector],
        request: &PlanRequest,
    ) -> Result<PlanResult, PlanError> {
        self.0.plan_goals(checker, q_init, goals, request)
    }
}

/// The network's prediction as candidates: the chosen one first, then the others in the
/// choice head's order, without the straight line (the verified planner checks it first);
/// detours the probe marks as blocked (`probe[k] == 1`) are flagged.
fn proposal(t: Trajectory, probe: &[f32]) -> Proposal {
    let chosen = crate::planner::CandidatePath { candidate: t.candidate, s: t.s, q: t.q };
    let candidates = std::iter::once(chosen)
        .chain(t.alternatives)
        .filter(|c| c.candidate != Candidate::StraightLine)
        .map(|c| ProposedPath {
            detour: matches!(c.candidate, Candidate::Detour(_)),
            blocked: matches!(c.candidate, Candidate::Detour(k) if probe.get(k) == Some(&1.0)),
            s: c.s,
            q: c.q,
        })
        .collect();
    Proposal { feasibility: t.feasibility, candidates }
}

impl Proposer for LearnedPlanner {
    fn propose(&mut self, checker: &CollisionChecker, q_init: &JointVector, q_goal: &JointVector) -> Option<Proposal> {
        let t = self.predict(checker, q_init, q_goal).ok()?;
        Some(proposal(t, self.last_probe()))
    }

    /// One batched forward for all goals ([`LearnedPlanner::predict_goals`]).
    fn propose_goals(
        &mut self,
        checker: &CollisionChecker,
        q_init: &JointVector,
        goals: &[JointVector],
    ) -> Option<Vec<Proposal>> {
        let ts = self.predict_goals(checker, q_init, goals).ok()?;
        Some(ts.into_iter().enumerate().map(|(k, t)| proposal(t, self.batch_probe(k))).collect())
    }

    /// The probe that orders the candidates is skipped below `score`.
    fn set_unchecked_below(&mut self, score: f64) {
        self.set_probe_floor(score);
    }
}
