//! The `flashplan` Python package: the runtime (robot, scenes and collision checking, every
//! planner, time scaling, simulation, catching, the CLI's files) from numpy. Every call checks
//! its inputs and raises ValueError / FileNotFoundError with the CLI's message, and releases
//! the GIL while it computes. The training framework is not compiled in.
use pyo3::prelude::*;

mod arrays;
mod catching;
mod files;
mod planning;
mod robot;
mod scene;

#[pymodule]
fn _flashplan(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<robot::Robot>()?;
    m.add_class::<scene::Scene>()?;
    m.add_class::<scene::Checker>()?;
    m.add_class::<planning::Plan>()?;
    m.add_class::<planning::Curve>()?;
    m.add_class::<planning::TimeScaling>()?;
    m.add_class::<planning::TimeOptimal>()?;
    m.add_class::<catching::Simulator>()?;
    m.add_class::<catching::Episode>()?;
    m.add_class::<files::Query>()?;
    m.add_class::<files::StoredResult>()?;
    m.add_class::<files::Dataset>()?;
    m.add_function(wrap_pyfunction!(planning::plan, m)?)?;
    m.add_function(wrap_pyfunction!(planning::plan_many, m)?)?;
    m.add_function(wrap_pyfunction!(planning::planner_names, m)?)?;
    m.add_function(wrap_pyfunction!(planning::time_scale, m)?)?;
    m.add_function(wrap_pyfunction!(planning::time_optimal, m)?)?;
    m.add_function(wrap_pyfunction!(catching::catch_episode, m)?)?;
    m.add_function(wrap_pyfunction!(files::load_queries, m)?)?;
    m.add_function(wrap_pyfunction!(files::save_queries, m)?)?;
    m.add_function(wrap_pyfunction!(files::load_results, m)?)?;
    m.add_function(wrap_pyfunction!(files::save_results, m)?)?;
    m.add_function(wrap_pyfunction!(files::load_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(scene::_time_is_valid, m)?)?;
    m.add_function(wrap_pyfunction!(planning::_time_plan, m)?)?;
    Ok(())
}
