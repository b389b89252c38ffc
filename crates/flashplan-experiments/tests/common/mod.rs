//! What the catching tests share: the task (its ready-pose optimisation takes a few seconds,
//! done once per test binary) and an RRT-Connect planner.
use std::sync::OnceLock;

use flashplan_experiments::catching::{CatchSetup, CatchTask};
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};

pub fn task() -> CatchTask {
    static TASK: OnceLock<CatchTask> = OnceLock::new();
    TASK.get_or_init(|| {
        let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
        CatchTask::new(robot, CatchSetup::default()).unwrap()
    })
    .clone()
}

pub fn rrtc() -> flashplan_planning::Classical {
    flashplan_planning::Classical::by_name("rrtconnect").unwrap()
}
