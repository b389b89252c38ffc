//! The evaluation on expert-labelled queries with the embedded model.
use flashplan_learned::evaluation::{evaluate, label_queries, EvalCase};
use flashplan_learned::planner::EXECUTED_CURVE;
use flashplan_learned::{LearnedPlanner, ModelSource};
use flashplan_planning::progress::Silent;
use flashplan_robot::{EndEffector, LimitProfile, RobotModel};
use flashplan_scene::QueryFile;

#[test]
fn the_evaluation_counts_every_query_once_and_rejects_an_empty_set() {
    let robot = RobotModel::panda(EndEffector::Catcher, LimitProfile::Paper).unwrap();
    let mut file =
        QueryFile::from_path(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/queries-dev.json")))
            .unwrap();
    file.queries.truncate(40);
    let cases = label_queries(&robot, &file, 0.2, &mut Silent).unwrap();
    assert_eq!(cases.len(), 40);
    let mut planner = LearnedPlanner::new(&ModelSource::Embedded, &robot).unwrap();
    let e = evaluate(&mut planner, &robot, &cases, EXECUTED_CURVE, ("embedded", "dev 40"), &mut Silent).unwrap();
    assert_eq!(e.n, 40);
    assert_eq!(e.feasible_labels, cases.iter().filter(|c| c.feasible).count());
    let c = e.confusion;
    assert_eq!(c.tp + c.fp + c.tn + c.fn_, 40);
    assert_eq!(e.feasibility_accuracy, (c.tp + c.tn) as f64 / 40.0);
    let valid = e.valid_rate.unwrap();
    assert!(valid <= e.collision_free_rate.unwrap() && valid <= e.any_candidate_valid_rate.unwrap());
    assert!(e.reference_expert_labels_valid_rate.is_none(), "no expert paths for labelled queries");
    let empty: Vec<EvalCase> = Vec::new();
    let err = evaluate(&mut planner, &robot, &empty, EXECUTED_CURVE, ("embedded", "nothing"), &mut Silent).unwrap_err();
    assert!(err.to_string().contains("nothing to evaluate"));
}
