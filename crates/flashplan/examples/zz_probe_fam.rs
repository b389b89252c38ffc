use flashplan::planning::planners::rrt_connect::RrtConnect;
use flashplan::prelude::*;
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let (fam, reps): (&str, usize) = (&a[1], a[2].parse()?);
    let robot = RobotModel::panda(EndEffector::Hand, LimitProfile::Paper)?;
    let file = flashplan::scene::QueryFile::from_path(std::path::Path::new(&format!("../shared/reference/mbm/{fam}.json")))?;
    let rob = file.robot_for(&robot)?;
    let checkers: Vec<_> = file.queries.iter().map(|q| CollisionChecker::new(&rob, &q.scene(file.floor_z)).unwrap()).collect();
    let mut times = vec![f64::INFINITY; file.queries.len()];
    for _ in 0..reps {
        for (k, q) in file.queries.iter().enumerate() {
            let req = PlanRequest { termination: Termination::time_limit_s(2.0), seed: 0, simplify: false };
            let r = flashplan::planning::plan_uncertified(&mut RrtConnect::vamp(), &checkers[k], &q.q_init, &q.q_goal, &req)?;
            times[k] = times[k].min(r.planning_time_us);
        }
    }
    times.sort_by(f64::total_cmp);
    println!("{fam}: best-of-{reps} median {:.0} p99 {:.0}", times[times.len() / 2], times[times.len() * 99 / 100 - 1]);
    Ok(())
}
