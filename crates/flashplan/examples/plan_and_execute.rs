//! Plan one query with verified FlashPlan and the embedded model, time it with TOPP-RA and
//! track it in the simulator with computed torque.
//!
//! `cargo run --release -p flashplan --example plan_and_execute`
use flashplan::prelude::*;

pub fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper)?;
    let scene = Scene::new(vec![AlignedBox { center: [0.45, 0.25, 0.45], size: [0.15, 0.15, 0.3] }], -0.05)?;
    let checker = CollisionChecker::new(&robot, &scene)?;
    let q_init: JointVector = [0.0, -0.5, 0.0, -2.2, 0.0, 1.8, 0.8];
    let q_goal: JointVector = [1.1, 0.2, 0.0, -1.5, 0.0, 1.8, 0.8];

    // Plan: never an invalid plan; within the 2 ms deadline or "no plan".
    let mut planner = VerifiedPlanner::new(&ModelSource::Embedded, &robot, 2e-3)?;
    let plan = planner.plan(&checker, &q_init, &q_goal, &PlanRequest::default())?;
    if !plan.success {
        return Err(format!("no plan: {:?}", plan.status).into());
    }
    let curve = plan.executed()?;
    println!("planned in {:.0} us, {} waypoints", plan.planning_time_us, plan.path.len());

    // Time: TOPP-RA, 10 % of the torque limits left to the feedback.
    let mut ws = DynamicsWorkspace::default();
    let limits = ToppLimits { torque_fraction: 0.9, ..ToppLimits::default() };
    let profile = topp(&robot, &curve, &limits, 0.0, &mut ws)?;
    println!("time-optimal duration {:.3} s", profile.duration());

    // Execute: 1 kHz simulator, computed-torque tracking of q(s(t)).
    let mut sim = ArmSimulator::new(robot.clone(), q_init, [0.0; 7], DEFAULT_DT)?;
    let mut ctrl = Controller::new(Gains::for_model(&robot, 40.0), ControlMode::ComputedTorque { bandwidth: 40.0 });
    let mut worst: f64 = 0.0;
    for k in 0..(profile.duration() / DEFAULT_DT).ceil() as usize {
        let (s, sd, sdd) = profile.at(k as f64 * DEFAULT_DT);
        let (q, dq, ddq) = curve.evaluate(s);
        let qd: JointVector = std::array::from_fn(|i| dq[i] * sd);
        let qdd: JointVector = std::array::from_fn(|i| dq[i] * sdd + ddq[i] * sd * sd);
        let tau = ctrl.torque(&robot, &sim.q, &sim.qd, &q, &qd, &qdd);
        if sim.step(&tau, Some(&checker))? == StepEvent::Collision {
            return Err("the arm collided".into());
        }
        worst = sim.q.iter().zip(&q).fold(worst, |w, (a, b)| w.max((a - b).abs()));
    }
    println!("largest joint tracking error {worst:.4} rad");
    Ok(())
}
