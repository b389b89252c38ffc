//! Build a scene by hand, check configurations against it, and plan with any planner by name.
//!
//! `cargo run --release -p flashplan --example build_a_scene`
use flashplan::prelude::*;

pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper)?;
    // A table top and a post on it (axis-aligned boxes: centre and full side lengths, m).
    let table = AlignedBox { center: [0.6, 0.0, 0.2], size: [0.5, 0.8, 0.04] };
    let post = AlignedBox { center: [0.55, 0.0, 0.45], size: [0.06, 0.06, 0.5] };
    let scene = Scene::new(vec![table, post], -0.05)?;
    let checker = CollisionChecker::new(&robot, &scene)?;

    let q_left: JointVector = [0.7, 0.3, 0.0, -1.8, 0.0, 2.1, 0.8];
    let q_right: JointVector = [-0.7, 0.3, 0.0, -1.8, 0.0, 2.1, 0.8];
    println!("left valid: {}, right valid: {}", checker.is_valid(&q_left), checker.is_valid(&q_right));
    println!("straight line valid: {}", checker.is_motion_valid(&q_left, &q_right));

    // Any planner by name; the verified one with a 50 ms deadline instead of 2 ms, so that a
    // loaded machine (the tests run the examples side by side) still plans.
    let options = flashplan::learned::LearnedOptions { deadline_s: 0.05, ..Default::default() };
    for name in ["rrtconnect", "flashplan-verified"] {
        let mut planner = flashplan::learned::planner_by_name(name, &options, &robot)?;
        let plan =
            planner.plan(&checker, &q_left, &q_right, &PlanRequest { simplify: true, ..PlanRequest::default() })?;
        let valid = plan.success && plan.executed()?.is_valid(&checker);
        println!("{name}: success {}, {:.0} us, executed curve valid {valid}", plan.success, plan.planning_time_us);
        if !valid {
            return Err(format!("{name} found no valid plan").into());
        }
    }
    Ok(())
}
