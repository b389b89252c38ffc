//! Every example runs and succeeds.
#[path = "../examples/build_a_scene.rs"]
mod build_a_scene;
#[path = "../examples/catch_a_ball.rs"]
mod catch_a_ball;
#[path = "../examples/plan_and_execute.rs"]
mod plan_and_execute;

#[test]
fn plan_and_execute_runs() {
    plan_and_execute::main().unwrap();
}

#[test]
fn build_a_scene_runs() {
    build_a_scene::main().unwrap();
}

#[test]
fn catch_a_ball_runs() {
    catch_a_ball::main().unwrap();
}
