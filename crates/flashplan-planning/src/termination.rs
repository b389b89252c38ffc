//! Termination conditions (OMPL's PlannerTerminationCondition): a time limit, an iteration
//! limit, or both (whichever comes first). Planners stop at the first exact solution unless
//! they run in an anytime mode, which then uses the whole budget. A stop flag
//! ([`Termination::or_stopped`], OMPL's `plannerOrTerminationCondition` with a flag) ends a
//! search that another one has beaten.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
/// When a planner stops (OMPL's PlannerTerminationCondition): a time limit, an iteration limit, or both.
pub struct Termination {
    /// Wall-clock budget from the first check.
    pub time_limit: Option<Duration>,
    /// Iteration budget.
    pub max_iterations: Option<u64>,
    /// Stop at the first exact solution (default). Only optimizing planners (RRT*) can go on
    /// after one; with `false` they use the whole budget to improve it.
    pub first_solution: bool,
    started: Option<Instant>,
    /// Set by another thread to stop the planner as if its time were up.
    stop: Option<Arc<AtomicBool>>,
}

impl Termination {
    /// A time limit of `seconds`.
    pub fn time_limit_s(seconds: f64) -> Self {
        Termination {
            time_limit: Some(Duration::from_secs_f64(seconds.max(0.0))),
            max_iterations: None,
            first_solution: true,
            started: None,
            stop: None,
        }
    }

    /// No limit at all (a planner under it runs until it solves).
    pub fn unlimited() -> Self {
        Termination { time_limit: None, max_iterations: None, first_solution: true, started: None, stop: None }
    }

    /// An iteration limit of `n`.
    pub fn iterations(n: u64) -> Self {
        Termination { time_limit: None, max_iterations: Some(n), first_solution: true, started: None, stop: None }
    }

    /// Both limits; the first reached stops the planner.
    pub fn either(seconds: f64, iterations: u64) -> Self {
        Termination { max_iterations: Some(iterations), ..Self::time_limit_s(seconds) }
    }

    /// Keep optimizing after the first solution until a limit is reached.
    pub fn anytime(mut self) -> Self {
        self.first_solution = false;
        self
    }

    /// The same condition that also stops once `stop` is set (by another thread).
    pub fn or_stopped(mut self, stop: Arc<AtomicBool>) -> Self {
        self.stop = Some(stop);
        self
    }

    /// Starts the clock (planners are handed a started termination; a caller that runs a
    /// search itself starts its own).
    pub fn start(&mut self) {
        self.started = Some(Instant::now());
    }

    /// True when the planner must stop after `iterations` iterations. The clock is read on
    /// every call (~25 ns, a fraction of the collision check every iteration makes): reading it
    /// every 16 iterations let a 2 ms deadline overrun by up to ~0.6 ms.
    #[inline]
    pub fn should_stop(&self, iterations: u64) -> bool {
        self.iterations_spent(iterations) || self.out_of_time()
    }

    /// True when the iteration limit (if any) is reached, whatever the time: with
    /// [`Self::out_of_time`], [`Self::should_stop`] in two parts, for a loop that reads the clock
    /// less often than it counts.
    #[inline]
    pub fn iterations_spent(&self, iterations: u64) -> bool {
        self.max_iterations.is_some_and(|n| iterations >= n)
    }

    /// True when the time limit (if any) has passed, whatever the iteration count: for loops
    /// inside one iteration (RRT-Connect's connect step can take dozens of motion checks, and
    /// checked only between iterations it let a 0.5 ms deadline overrun by ~30 us median,
    /// ~80 us p90, and sometimes return a plan found after the deadline).
    /// A set stop flag ([`Self::or_stopped`]) counts as time up.
    #[inline]
    pub fn out_of_time(&self) -> bool {
        if self.stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed)) {
            return true;
        }
        match (self.time_limit, self.started) {
            (Some(limit), Some(t0)) => t0.elapsed() >= limit,
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_time_check_ignores_the_iteration_count_and_the_full_check_honours_both() {
        // Iterations spent, time left: the planner stops between iterations, but a connect step
        // already under way may go on.
        let mut spent = Termination::either(1e3, 5);
        spent.start();
        assert!(spent.should_stop(5));
        assert!(!spent.out_of_time());
        // Time spent (a zero limit), iterations left: both checks stop.
        let mut late = Termination::either(0.0, 1_000);
        late.start();
        assert!(late.out_of_time());
        assert!(late.should_stop(0));
        // No time limit never runs out of time; an unstarted clock has not started counting.
        let mut unlimited = Termination::iterations(1);
        unlimited.start();
        assert!(!unlimited.out_of_time());
        assert!(!Termination::time_limit_s(0.0).out_of_time());
    }

    #[test]
    fn a_set_stop_flag_stops_an_unlimited_search_and_a_clear_one_does_not() {
        let flag = Arc::new(AtomicBool::new(false));
        let mut t = Termination::unlimited().or_stopped(flag.clone());
        t.start();
        assert!(!t.should_stop(1_000_000));
        flag.store(true, Ordering::Relaxed);
        assert!(t.out_of_time() && t.should_stop(0));
        // Clones share the flag.
        assert!(t.clone().out_of_time());
    }
}
