//! One ball-catching episode (SPEC 6): a throw, the catch pose's goal set, planning with
//! verified FlashPlan, TOPP-RA timing and tracking until the ball reaches the plane.
//!
//! `cargo run --release -p flashplan --example catch_a_ball`
use flashplan::experiments::catching::{episode_rng, CatchSetup, CatchTask, CatchTiming};
use flashplan::prelude::*;

pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper)?;
    let setup = CatchSetup::default();
    // The catch-ready configuration is optimised once for the disk (deterministic).
    let task = CatchTask::new(robot.clone(), setup).ok_or("no catch-ready configuration")?;
    let mut planner = VerifiedPlanner::new(&ModelSource::Embedded, &robot, 2e-3)?;

    let mut rng = episode_rng(0, 7);
    let throw = setup.baseline_throw(&mut rng);
    let scene = setup.scene(&robot, &throw, &task.q_ready, &mut rng);
    let episode = task.episode(&throw, &scene, &mut planner, CatchTiming::Topp, 7, None);
    println!(
        "|v_x| {:.1} m/s, {} goals, t_plan {:.2} ms, motion {:.3} s of {:.3} s: {:?}",
        throw.speed_x,
        episode.goals,
        1e3 * episode.t_plan,
        episode.t_star,
        episode.t_control,
        episode.outcome
    );
    if episode.goals == 0 {
        return Err("the catch pose has no IK solution".into());
    }
    Ok(())
}
