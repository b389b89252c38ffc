//! The verified planner with synthetic proposers: which stage answers, what is checked and
//! skipped, the infeasible cut-off, goal sets, and never an invalid plan.
use std::sync::{Arc, Mutex};

use flashplan_planning::path::{CurveKind, ExecutedCurve};
use flashplan_planning::verified::{Proposal, ProposedPath, Proposer, Verified, INFEASIBLE_SCORE};
use flashplan_planning::{plan, PlanRequest, PlanStatus, QueryPlanner, Stage, Termination};
use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
use flashplan_robot::{EndEffector, JointVector, LimitProfile, RobotModel};
use flashplan_scene::{AlignedBox, CollisionChecker, Scene};

const A: JointVector = [-1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
const B: JointVector = [1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
const MID: JointVector = [0.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];

fn robot() -> RobotModel {
    RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap()
}

/// A box on the end effector's way from A to B: the straight line and the polyline through
/// MID collide.
fn blocked_scene() -> CollisionChecker {
    let m = robot();
    let mut poses = FramePoses::default();
    forward_kinematics(&m, &MID, &mut poses);
    let p = end_effector_pose(&m, &poses).position;
    let blocker = AlignedBox { center: [p.x, p.y, p.z], size: [0.15, 0.15, 0.15] };
    let checker = CollisionChecker::new(&m, &Scene::new(vec![blocker], m.default_floor_z).unwrap()).unwrap();
    assert!(checker.is_valid(&A) && checker.is_valid(&B) && !checker.is_motion_valid(&A, &B));
    checker
}

/// Budgets in iterations, so that which stage answers does not depend on the machine.
fn request(iterations: u64) -> PlanRequest {
    PlanRequest { termination: Termination::either(30.0, iterations), seed: 1, simplify: false }
}

fn path(q: Vec<JointVector>) -> ProposedPath {
    let n = q.len();
    ProposedPath { s: (0..n).map(|i| i as f64 / (n - 1) as f64).collect(), q, detour: false, blocked: false }
}

/// A valid path from A to B around the box (RRT-Connect's).
fn valid_path(checker: &CollisionChecker) -> ProposedPath {
    let r = plan("rrtconnect", checker, &A, &B, &request(100_000)).unwrap();
    assert!(r.success);
    path(r.path)
}

/// The path through the box.
fn colliding_path() -> ProposedPath {
    path(vec![A, MID, B])
}

/// What the planner asked its proposer.
#[derive(Default, Debug)]
struct Calls {
    propose: usize,
    propose_goals: usize,
    unchecked_below: Vec<f64>,
}

/// Answers every query with the same proposal (None: nothing to propose) and records the calls.
struct Fixed {
    proposal: Option<Proposal>,
    calls: Arc<Mutex<Calls>>,
}

impl Proposer for Fixed {
    fn propose(&mut self, _: &CollisionChecker, _: &JointVector, _: &JointVector) -> Option<Proposal> {
        self.calls.lock().unwrap().propose += 1;
        self.proposal.clone()
    }

    fn propose_goals(&mut self, _: &CollisionChecker, _: &JointVector, goals: &[JointVector]) -> Option<Vec<Proposal>> {
        self.calls.lock().unwrap().propose_goals += 1;
        // Only the proposal's own goal (its last point) gets its candidates.
        let p = self.proposal.clone()?;
        Some(
            goals
                .iter()
                .map(|g| match p.candidates.first() {
                    Some(c) if c.q.last() == Some(g) => p.clone(),
                    _ => Proposal { feasibility: p.feasibility, candidates: vec![] },
                })
                .collect(),
        )
    }

    fn set_unchecked_below(&mut self, score: f64) {
        self.calls.lock().unwrap().unchecked_below.push(score);
    }
}

fn verified(proposal: Option<Proposal>) -> (Verified<Fixed>, Arc<Mutex<Calls>>) {
    let calls = Arc::new(Mutex::new(Calls::default()));
    let proposer = Fixed { proposal, calls: calls.clone() };
    (Verified::new("verified", proposer, 30.0).unwrap(), calls)
}

fn proposal(feasibility: f64, candidates: Vec<ProposedPath>) -> Option<Proposal> {
    Some(Proposal { feasibility, candidates })
}

/// Every returned plan is valid on the curve it reports.
fn assert_valid(r: &flashplan_planning::PlanResult, checker: &CollisionChecker) {
    assert!(r.success, "{:?}", r.status);
    let curve = r.executed().unwrap();
    assert!(curve.is_valid(checker), "stage {:?} returned an invalid plan", r.stage);
}

#[test]
fn the_first_valid_candidate_answers_in_the_proposers_order() {
    let checker = blocked_scene();
    let valid = valid_path(&checker);
    let (mut first, _) = verified(proposal(0.9, vec![valid.clone(), colliding_path()]));
    let r = first.plan(&checker, &A, &B, &request(10)).unwrap();
    assert_valid(&r, &checker);
    assert_eq!(r.stage, Some(Stage::Network));
    assert_eq!(r.path, valid.q);
    assert_eq!(r.times.as_deref(), Some(valid.s.as_slice()), "a candidate keeps its times");
    assert_eq!(r.feasibility, Some(0.9));
    assert_eq!(r.planner, "verified");

    let (mut second, _) = verified(proposal(0.9, vec![colliding_path(), valid.clone()]));
    let r = second.plan(&checker, &A, &B, &request(10)).unwrap();
    assert_valid(&r, &checker);
    assert_eq!(r.stage, Some(Stage::NetworkAlternative));
    assert_eq!(r.path, valid.q);

    let detour = ProposedPath { detour: true, ..valid.clone() };
    let (mut third, _) = verified(proposal(0.9, vec![colliding_path(), detour]));
    assert_eq!(third.plan(&checker, &A, &B, &request(10)).unwrap().stage, Some(Stage::NetworkDetour));
}

#[test]
fn blocked_candidates_are_skipped_and_the_fallback_searches() {
    let checker = blocked_scene();
    let blocked = ProposedPath { blocked: true, ..valid_path(&checker) };
    let (mut planner, _) = verified(proposal(0.9, vec![colliding_path(), blocked]));
    let r = planner.plan(&checker, &A, &B, &request(100_000)).unwrap();
    assert_valid(&r, &checker);
    assert_eq!(r.stage, Some(Stage::Fallback), "a blocked candidate is never returned, even a valid one");
}

#[test]
fn without_a_proposal_the_fallback_answers() {
    let checker = blocked_scene();
    let (mut planner, calls) = verified(None);
    let r = planner.plan(&checker, &A, &B, &request(100_000)).unwrap();
    assert_valid(&r, &checker);
    assert_eq!(r.stage, Some(Stage::Fallback));
    assert_eq!(r.feasibility, None);
    assert_eq!(calls.lock().unwrap().propose, 1);
}

#[test]
fn the_searches_run_with_the_rrt_connect_settings_they_are_given() {
    use flashplan_planning::planners::rrt_connect::{Connect, RrtConnect};
    let checker = blocked_scene();
    let (mut planner, _) = verified(None);
    assert_eq!(planner.search().range, 0.0, "RRT-Connect's defaults unless set");
    let plain = planner.plan(&checker, &A, &B, &request(100_000)).unwrap();
    assert_valid(&plain, &checker);
    // An answer's own chains and direct check replace the settings' ones.
    planner.set_search(RrtConnect { start_chain: vec![MID], ..RrtConnect::vamp() });
    let s = planner.search();
    assert_eq!(
        (s.range, s.connect, s.halton, s.start_chain.len(), s.check_direct),
        (1.0, Connect::FromNew, true, 0, false)
    );
    let (mut seeds, mut paths) = (Vec::new(), Vec::new());
    for seed in 1..4 {
        let r = planner.plan(&checker, &A, &B, &PlanRequest { seed, ..request(100_000) }).unwrap();
        assert_valid(&r, &checker);
        assert_eq!(r.stage, Some(Stage::Fallback));
        seeds.push(seed);
        paths.push(r.path);
    }
    assert_ne!(paths[0], plain.path, "VAMP's search finds another path");
    assert!(paths.iter().all(|p| *p == paths[0]), "and the same one for seeds {seeds:?}: its samples are Halton's");
}

#[test]
fn below_the_infeasible_score_no_candidate_is_checked() {
    let checker = blocked_scene();
    let valid = valid_path(&checker);
    let (mut planner, calls) = verified(proposal(INFEASIBLE_SCORE / 2.0, vec![valid]));
    assert_eq!(calls.lock().unwrap().unchecked_below, vec![INFEASIBLE_SCORE], "the proposer is told the cut-off");
    let r = planner.plan(&checker, &A, &B, &request(100_000)).unwrap();
    // The fallback's budget is wall-clock time: it may solve the query or give up, but never
    // through the skipped candidate.
    if r.success {
        assert_valid(&r, &checker);
        assert_eq!(r.stage, Some(Stage::Fallback));
    } else {
        assert_eq!(r.status, PlanStatus::PredictedInfeasible);
        assert!(r.path.is_empty());
    }
    // Turned off, the same proposal answers.
    planner.set_infeasible_cutoff(0.0, 0.0).unwrap();
    assert_eq!(calls.lock().unwrap().unchecked_below.last(), Some(&0.0));
    assert_eq!(planner.plan(&checker, &A, &B, &request(10)).unwrap().stage, Some(Stage::Network));
}

#[test]
fn the_straight_line_and_invalid_ends_need_no_proposal() {
    let checker = blocked_scene();
    let (mut planner, calls) = verified(proposal(0.9, vec![colliding_path()]));
    let m = robot();
    let free = CollisionChecker::new(&m, &Scene::empty(m.default_floor_z)).unwrap();
    let r = planner.plan(&free, &A, &B, &request(10)).unwrap();
    assert_eq!((r.stage, r.path.clone()), (Some(Stage::StraightLine), vec![A, B]));
    let inside = MID;
    assert!(!checker.is_valid(&inside));
    let r = planner.plan(&checker, &A, &inside, &request(10)).unwrap();
    assert_eq!(r.status, PlanStatus::InvalidGoal);
    let r = planner.plan(&checker, &inside, &B, &request(10)).unwrap();
    assert_eq!(r.status, PlanStatus::InvalidStart);
    assert!(!r.success && r.path.is_empty());
    assert_eq!(calls.lock().unwrap().propose, 0);
    let nan = [f64::NAN; 7];
    assert!(planner.plan(&checker, &A, &nan, &request(10)).is_err());
}

#[test]
fn a_passed_deadline_gives_no_plan_never_an_unchecked_one() {
    let checker = blocked_scene();
    let calls = Arc::new(Mutex::new(Calls::default()));
    let proposer = Fixed { proposal: proposal(0.9, vec![colliding_path()]), calls };
    let mut planner = Verified::new("verified", proposer, 1e-9).unwrap();
    let r = planner.plan(&checker, &A, &B, &request(100_000)).unwrap();
    assert!(!r.success && r.path.is_empty() && r.stage.is_none());
    assert_eq!(r.status, PlanStatus::Timeout);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let proposer = Fixed { proposal: None, calls: Arc::default() };
        assert!(Verified::new("verified", proposer, bad).is_err(), "deadline {bad}");
    }
}

#[test]
fn a_goal_set_is_proposed_in_one_batch() {
    let checker = blocked_scene();
    // A second goal, also behind the box; the proposal reaches only it.
    let mut b2 = B;
    b2[6] -= 0.3;
    assert!(checker.is_valid(&b2) && !checker.is_motion_valid(&A, &b2));
    let valid = valid_path(&checker);
    let mut to_b2 = valid.clone();
    *to_b2.q.last_mut().unwrap() = b2;
    assert!(ExecutedCurve::from_predicted(CurveKind::Polyline, &to_b2.s, &to_b2.q).unwrap().is_valid(&checker));
    let (mut planner, calls) = verified(proposal(0.9, vec![to_b2]));
    let r = planner.plan_goals(&checker, &A, &[B, b2], &request(10)).unwrap();
    assert_valid(&r, &checker);
    assert_eq!(r.path.last(), Some(&b2));
    assert_eq!(r.stage, Some(Stage::Network));
    let c = calls.lock().unwrap();
    assert_eq!((c.propose_goals, c.propose), (1, 0), "one batch, no single proposals");
    assert!(r.stage_us.iter().any(|(s, _)| *s == Stage::NetworkBatch));
    drop(c);
    assert!(planner.plan_goals(&checker, &A, &[], &request(10)).is_err());
}

/// A tiny box where the end effector passes between two 0.02 rad samples of A -> B: the
/// sampled check passes the straight line, a 1e-4 rad check does not.
fn thin_contact_scene() -> CollisionChecker {
    let m = robot();
    let free = CollisionChecker::new(&m, &Scene::new(vec![], m.default_floor_z).unwrap()).unwrap();
    let n = free.motion_segments(&A, &B);
    for k in 0..n {
        let t = (k as f64 + 0.5) / n as f64;
        let mid: JointVector = std::array::from_fn(|j| A[j] + (B[j] - A[j]) * t);
        let spheres = free.spheres_at(&mid);
        for &(c, r) in spheres.iter().rev().take(6) {
            for dir in [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]] {
                let at: [f64; 3] = std::array::from_fn(|i| c[i] + dir[i] * (r - 2e-4));
                let tiny = AlignedBox { center: at, size: [1e-4; 3] };
                let checker = CollisionChecker::new(&m, &Scene::new(vec![tiny], m.default_floor_z).unwrap()).unwrap();
                let fine_ok = (0..=20_000).all(|i| {
                    let u = i as f64 / 20_000.0;
                    checker.is_valid(&std::array::from_fn(|j| A[j] + (B[j] - A[j]) * u))
                });
                if checker.is_motion_valid(&A, &B) && !fine_ok {
                    return checker;
                }
            }
        }
    }
    panic!("no thin contact found on A -> B");
}

#[test]
fn a_certified_search_goes_around_a_contact_between_the_samples() {
    use flashplan_planning::planners::rrt_connect::RrtConnect;
    use flashplan_planning::verified::certified_search;
    let checker = thin_contact_scene();
    assert!(checker.is_motion_valid(&A, &B) && !checker.is_motion_certified(&A, &B));
    let time = std::time::Duration::from_secs(30);
    for settings in [RrtConnect::default(), RrtConnect::vamp()] {
        let path = certified_search(&settings, &checker, &A, &B, time, &request(100_000)).unwrap();
        assert_eq!((path[0], *path.last().unwrap()), (A, B));
        assert!(path.len() > 2, "not the straight segment through the contact");
        assert!(checker.is_polyline_certified(&path), "certified by construction");
    }
    // No time: no path.
    assert!(certified_search(&RrtConnect::default(), &checker, &A, &B, std::time::Duration::ZERO, &request(100_000))
        .is_none());
}

#[test]
fn certified_plans_refuse_contacts_between_samples_and_the_sampled_mode_does_not() {
    let checker = thin_contact_scene();
    assert!(!checker.is_motion_certified(&A, &B));
    // The straight line, also proposed as the network's candidate: certified, both are
    // refused and the fallback answers with a certified plan.
    let (mut certified, _) = verified(proposal(0.9, vec![path(vec![A, B])]));
    assert!(certified.certified(), "certified by default");
    let r = certified.plan(&checker, &A, &B, &request(100_000)).unwrap();
    assert_valid(&r, &checker);
    assert_eq!(r.stage, Some(Stage::Fallback));
    assert!(r.executed().unwrap().is_certified(&checker));
    assert!(r.stage_us.iter().any(|(s, _)| *s == Stage::Certify), "the searched path's certification is timed");
    let reduced = flashplan_planning::path::reduce(&r.path, |a, b| checker.is_motion_certified(a, b));
    assert_eq!(reduced, (r.path.clone(), vec![]), "the searched path is returned reduced, every segment certified");
    assert!(r.certified, "the result says it is certified");
    // Sampled (as the classical planners check): the straight line passes.
    let (mut sampled, _) = verified(proposal(0.9, vec![path(vec![A, B])]));
    sampled.set_certified(false);
    let r = sampled.plan(&checker, &A, &B, &request(100_000)).unwrap();
    assert_eq!(r.stage, Some(Stage::StraightLine));
    assert!(!r.executed().unwrap().is_certified(&checker));
    assert!(!r.certified);
}

/// [`Fixed`] that takes `delay` to propose (a slow network).
struct Slow {
    fixed: Fixed,
    delay: std::time::Duration,
}

impl Proposer for Slow {
    fn propose(&mut self, checker: &CollisionChecker, a: &JointVector, b: &JointVector) -> Option<Proposal> {
        std::thread::sleep(self.delay);
        self.fixed.propose(checker, a, b)
    }
}

fn slow(second_search: bool) -> Verified<Slow> {
    let fixed = Fixed { proposal: proposal(0.9, vec![colliding_path()]), calls: Arc::default() };
    let mut planner =
        Verified::new("verified", Slow { fixed, delay: std::time::Duration::from_millis(200) }, 30.0).unwrap();
    planner.set_second_search(second_search);
    planner
}

/// A time budget only (the second search does not race requests with an iteration limit).
fn timed(seed: u64) -> PlanRequest {
    PlanRequest { termination: Termination::time_limit_s(30.0), seed, simplify: false }
}

#[test]
fn the_second_search_answers_when_it_finds_a_path_while_the_network_is_slow() {
    let checker = blocked_scene();
    // While the proposer takes 200 ms, the second search (another thread, the lowest priority:
    // a busy test machine can hold it back, so a few tries) finds a path; the candidate
    // collides, the fallback finds the race over and the answer is the second search's path,
    // reduced and certified as the fallback's would be.
    let mut planner = slow(true);
    assert!(planner.second_search());
    let mut stages = vec![];
    for seed in 0..10 {
        let r = planner.plan(&checker, &A, &B, &timed(seed)).unwrap();
        assert_valid(&r, &checker);
        assert!(r.certified && r.executed().unwrap().is_certified(&checker));
        assert_eq!((r.path[0], *r.path.last().unwrap()), (A, B));
        stages.push(r.stage.unwrap());
        if r.stage == Some(Stage::SecondSearch) {
            assert!(r.stage_us.iter().any(|(s, _)| *s == Stage::Certify), "certified by the planner's thread");
            break;
        }
    }
    assert_eq!(stages.last(), Some(&Stage::SecondSearch), "stages {stages:?}");
    // Off, or with an iteration budget (machine-independent answers), the fallback answers.
    let mut one_core = slow(false);
    assert_eq!(one_core.plan(&checker, &A, &B, &timed(0)).unwrap().stage, Some(Stage::Fallback));
    assert_eq!(planner.plan(&checker, &A, &B, &request(100_000)).unwrap().stage, Some(Stage::Fallback));
}
