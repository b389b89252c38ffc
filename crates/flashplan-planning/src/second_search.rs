//! The verified planner's second search: RRT-Connect on another core, started as soon as the
//! straight line fails, so that it searches while the network infers and its candidates are
//! checked, and then beside the fallback's own search (guided by the failed candidates, which
//! the second search cannot wait for); the first of the two to find a path stops the other.
//! The path is then reduced and certified in two halves, this thread the first and the
//! planner's thread the second (`Race::reduce`); where this thread has not finished when the
//! planner's has, the planner's does the first half too, and whichever finishes it first gives
//! it. At most one job waits for the thread: an answer beyond that (the thread lagging while
//! something else holds its core) runs without a second search. (The second search certifying
//! its own path at once, while the network stage still ran, slowed that stage by ~25 us and
//! gained the p99 half as much: docs/decisions.md.)
//!
//! The thread is started on first use and lives as long as its planner. It runs at the lowest
//! scheduling priority (Linux `SCHED_IDLE`), so that whatever else the machine runs preempts it
//! and not the planner's thread, and the planner never waits for it: a search it no longer
//! needs is stopped by a flag. After a search it spins for [`SPIN`] before it sleeps, so that
//! a planner called back to back hands the next job over in ~0.5 us instead of a wake-up (~18 us
//! on a 2-core VM), while one called at 100 Hz keeps the other core busy ~2 % of the time.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use flashplan_robot::JointVector;
use flashplan_scene::CollisionChecker;

use crate::planners::rrt_connect::RrtConnect;
use crate::verified::{reduced, Search};
use crate::{PlanRequest, Termination};

/// How long the thread spins for the next job after a search before it sleeps (2 ms and no spin
/// at all measured the same p99 on fresh queries: docs/decisions.md).
pub const SPIN: Duration = Duration::from_micros(200);

/// One search to run: its own copy of the scene, ends and settings, and its answer's deadline.
struct Job {
    checker: CollisionChecker,
    settings: RrtConnect,
    q_init: JointVector,
    goals: Vec<JointVector>,
    seed: u64,
    deadline: Instant,
    /// Certify the pieces it reduces (until then) or check them sampled (None).
    certify: Option<Instant>,
    race: Arc<Shared>,
}

/// What one race's two threads share.
#[derive(Default)]
struct Shared {
    /// The second search found `path` (the planner's own search stops on it).
    found: Arc<AtomicBool>,
    path: Mutex<Option<Vec<JointVector>>>,
    /// The second search stops on it (the planner's found a path, or the race is over).
    stop: Arc<AtomicBool>,
    /// The planner's answer is done: this thread goes back to waiting for jobs.
    over: AtomicBool,
    /// A piece of the answer's path for this thread to reduce and check, and its answer.
    piece: Mutex<Option<Vec<JointVector>>>,
    piece_asked: AtomicBool,
    piece_done: AtomicBool,
    reduced: Mutex<Option<(Vec<JointVector>, Vec<usize>)>>,
}

/// Paths with at least this many points are reduced in two halves, one per thread.
const SPLIT_POINTS: usize = 4;

/// The thread that runs second searches, one at a time.
pub(crate) struct SecondSearch {
    /// At most one job waits: where the thread lags behind (something else holds its core),
    /// an answer runs without a second search rather than queueing copies of its scene.
    jobs: SyncSender<Job>,
}

/// A running second search; dropped, it stops.
pub(crate) struct Race(Arc<Shared>);

impl SecondSearch {
    /// Starts the thread; None where it cannot be started.
    pub(crate) fn start() -> Option<SecondSearch> {
        let (jobs, inbox) = sync_channel(1);
        std::thread::Builder::new().name("flashplan-second-search".into()).spawn(move || serve(inbox)).ok()?;
        Some(SecondSearch { jobs })
    }

    /// A search from `q_init` to any of `goals` (all valid) until `deadline`, seeded apart from
    /// the planner's own search.
    pub(crate) fn race(
        &mut self,
        checker: &CollisionChecker,
        settings: &RrtConnect,
        (q_init, goals): (&JointVector, Vec<JointVector>),
        seed: u64,
        (deadline, certify): (Instant, Option<Instant>),
    ) -> Option<Race> {
        let race = Arc::new(Shared::default());
        let job = Job {
            checker: checker.clone(),
            settings: settings.clone(),
            q_init: *q_init,
            goals,
            seed,
            deadline,
            certify,
            race: race.clone(),
        };
        self.jobs.try_send(job).ok()?;
        Some(Race(race))
    }
}

impl Race {
    /// Set once the second search has found a path: the planner's own search stops on it.
    pub(crate) fn found_flag(&self) -> Arc<AtomicBool> {
        self.0.found.clone()
    }

    /// The second search's path (valid as a polyline at the checker's resolution, as any
    /// searched path), if it found one.
    pub(crate) fn path(&self) -> Option<Vec<JointVector>> {
        if !self.0.found.load(Ordering::Acquire) {
            return None;
        }
        self.0.path.lock().ok()?.take()
    }

    /// `path` (a searched one) reduced and checked as [`reduced`] does, certified until
    /// `certify` when set, in two halves where it is long enough: the first half by the second
    /// search's thread (its search stopped first), unless this thread finishes the second half
    /// and then the first before it does. The point between the halves stays.
    pub(crate) fn reduce(
        &self,
        checker: &CollisionChecker,
        path: &[JointVector],
        certify: Option<Instant>,
    ) -> (Vec<JointVector>, Vec<usize>) {
        let shared = &self.0;
        shared.stop.store(true, Ordering::Release);
        if path.len() < SPLIT_POINTS {
            return reduced(checker, path, certify, &|| false);
        }
        // The first half to the other thread: at the same index it is the cheaper one (the
        // goal tree's end of a searched path certifies slower), and that thread the slower.
        let m = path.len() / 2;
        if let Ok(mut piece) = shared.piece.lock() {
            *piece = Some(path[..=m].to_vec());
            shared.piece_asked.store(true, Ordering::Release);
        }
        let (second, second_refused) = reduced(checker, &path[m..], certify, &|| false);
        let done = || shared.piece_done.load(Ordering::Acquire);
        let theirs = || shared.reduced.lock().ok().and_then(|mut r| r.take());
        let cut_short = std::cell::Cell::new(false);
        let (mut out, mut refused) = match done().then(theirs).flatten() {
            Some(theirs) => theirs,
            None => {
                let mine = reduced(checker, &path[..=m], certify, &|| {
                    cut_short.set(done());
                    cut_short.get()
                });
                match (cut_short.get(), done().then(theirs).flatten()) {
                    (_, Some(theirs)) => theirs,
                    (false, None) => mine,
                    // Cut short with nothing to show: this thread's own, whole.
                    (true, None) => reduced(checker, &path[..=m], certify, &|| false),
                }
            }
        };
        let offset = out.len() - 1;
        out.extend_from_slice(&second[1..]);
        refused.extend(second_refused.iter().map(|k| k + offset));
        (out, refused)
    }
}

impl Drop for Race {
    fn drop(&mut self) {
        self.0.stop.store(true, Ordering::Release);
        self.0.over.store(true, Ordering::Release);
    }
}

fn serve(inbox: Receiver<Job>) {
    lowest_priority();
    let mut idle_since = Instant::now();
    loop {
        let job = match inbox.try_recv() {
            Ok(job) => job,
            Err(TryRecvError::Disconnected) => return,
            Err(TryRecvError::Empty) if idle_since.elapsed() < SPIN => {
                std::hint::spin_loop();
                continue;
            }
            Err(TryRecvError::Empty) => match inbox.recv() {
                Ok(job) => job,
                Err(_) => return,
            },
        };
        run(job);
        idle_since = Instant::now();
    }
}

fn run(job: Job) {
    let race = &job.race;
    let over = || race.over.load(Ordering::Relaxed);
    let left = job.deadline.saturating_duration_since(Instant::now());
    if over() || left.is_zero() {
        return;
    }
    let request = PlanRequest { termination: Termination::unlimited(), seed: job.seed, simplify: false };
    let (goal, others) = job.goals.split_first().expect("a race has a goal");
    let stop = Some(race.stop.clone());
    let mut search = Search::new(&job.settings, &job.checker, &job.q_init, goal, others, left, &request, stop);
    if let Some(path) = search.run(None) {
        if let Ok(mut p) = race.path.lock() {
            *p = Some(path);
            race.found.store(true, Ordering::Release);
        }
    }
    // Then half of the answer's reduction, if the planner asks for it before it is done.
    while !over() {
        if race.piece_asked.load(Ordering::Acquire) {
            let Some(piece) = race.piece.lock().ok().and_then(|mut p| p.take()) else {
                return;
            };
            let answer = reduced(&job.checker, &piece, job.certify, &over);
            if let (false, Ok(mut r)) = (over(), race.reduced.lock()) {
                *r = Some(answer);
                race.piece_done.store(true, Ordering::Release);
            }
            return;
        }
        std::hint::spin_loop();
    }
}

/// This thread yields to every other (Linux `SCHED_IDLE`; elsewhere it keeps its priority).
fn lowest_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: sched_setscheduler on the calling thread (pid 0) with a valid parameter; lowering
    // the priority needs no privilege, and a failure only leaves it as it was.
    unsafe {
        let param = libc::sched_param { sched_priority: 0 };
        libc::sched_setscheduler(0, libc::SCHED_IDLE, &param);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flashplan_robot::kinematics::{end_effector_pose, forward_kinematics, FramePoses};
    use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
    use flashplan_scene::{AlignedBox, Scene};

    const A: JointVector = [-1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];
    const B: JointVector = [1.2, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8];

    /// A box on the end effector's way from A to B, and a searched path around it with at
    /// least `SPLIT_POINTS` points.
    fn scene_and_path() -> (CollisionChecker, Vec<JointVector>) {
        let m = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        let mut poses = FramePoses::default();
        forward_kinematics(&m, &[0.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8], &mut poses);
        let p = end_effector_pose(&m, &poses).position;
        let blocker = AlignedBox { center: [p.x, p.y, p.z], size: [0.15, 0.15, 0.15] };
        let checker = CollisionChecker::new(&m, &Scene::new(vec![blocker], m.default_floor_z).unwrap()).unwrap();
        let request = PlanRequest { termination: Termination::iterations(100_000), seed: 3, simplify: false };
        let mut path = crate::plan("rrtconnect", &checker, &A, &B, &request).unwrap().path;
        // Densified so that it splits (every point on the searched polyline).
        while path.len() < 2 * SPLIT_POINTS {
            path = path
                .windows(2)
                .flat_map(|w| [w[0], std::array::from_fn(|j| (w[0][j] + w[1][j]) / 2.0)])
                .chain(path.last().copied())
                .collect();
        }
        (checker, path)
    }

    /// What `reduce` must give: a certified polyline through a subsequence of the path's points
    /// from its first to its last, keeping the point between the halves.
    fn assert_reduced(
        checker: &CollisionChecker,
        path: &[JointVector],
        (out, refused): &(Vec<JointVector>, Vec<usize>),
    ) {
        assert!(refused.is_empty(), "a searched path around a box certifies");
        assert_eq!((out[0], *out.last().unwrap()), (path[0], *path.last().unwrap()));
        assert!(out.contains(&path[path.len() / 2]), "the point between the halves stays");
        let mut rest = path.iter();
        assert!(out.iter().all(|q| rest.any(|p| p == q)), "a subsequence of the path's points");
        assert!(out.len() < path.len(), "reduced");
        assert!(checker.is_polyline_certified(out));
    }

    #[test]
    fn a_race_reduces_a_path_in_two_halves_as_one_thread_would() {
        let (checker, path) = scene_and_path();
        let certify = Some(Instant::now() + Duration::from_secs(60));
        let mut second = SecondSearch::start().unwrap();
        // A live race: its search finds a path (or is stopped), then takes the first half.
        let deadline = Instant::now() + Duration::from_secs(60);
        let race = second.race(&checker, &RrtConnect::default(), (&A, vec![B]), 1, (deadline, certify)).unwrap();
        let split = race.reduce(&checker, &path, certify);
        assert_reduced(&checker, &path, &split);
        drop(race);
        // A race whose search never ran (its deadline had passed): the planner's thread does
        // both halves, and the answer is the same.
        // (The thread takes a job when it gets its core: until then the one queued job, the
        // dropped race's, leaves no room for another.)
        let past = Instant::now();
        let idle = std::iter::repeat_with(|| {
            std::thread::sleep(Duration::from_millis(1));
            second.race(&checker, &RrtConnect::default(), (&A, vec![B]), 1, (past, certify))
        })
        .take(10_000)
        .flatten()
        .next()
        .expect("the thread took the queued job within 10 s");
        let alone = idle.reduce(&checker, &path, certify);
        assert_eq!(alone, split, "the same halves whichever thread reduced them");
        // Short paths are not split.
        let short = idle.reduce(&checker, &path[..3], certify);
        assert_eq!(short, reduced(&checker, &path[..3], certify, &|| false));
        drop(idle);
        // A live race holds the thread until it is dropped; at most one more job waits, and an
        // answer beyond that runs without a second search (no copies of the scene pile up).
        let mut start = || second.race(&checker, &RrtConnect::default(), (&A, vec![B]), 1, (deadline, certify));
        let live = std::iter::repeat_with(|| {
            std::thread::sleep(Duration::from_millis(1));
            start()
        })
        .take(10_000)
        .flatten()
        .next()
        .expect("the thread took the queued job within 10 s");
        let (waiting, beyond) = (start(), start());
        assert!(waiting.is_none() || beyond.is_none(), "a busy thread takes no more than one job in wait");
        drop(live);
    }
}
