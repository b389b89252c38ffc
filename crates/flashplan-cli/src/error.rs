//! What a command fails with: a library's error, kept as its source, or a problem with the
//! command line or the files it names. `main` prints it after `error: ` and exits with 2.
use thiserror::Error;

/// A failed command.
#[derive(Debug, Error)]
pub enum CliError {
    /// A problem with the arguments or the files (the message names the argument or file).
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Robot(#[from] flashplan_robot::RobotError),
    #[error(transparent)]
    Scene(#[from] flashplan_scene::SceneError),
    #[error(transparent)]
    QueryFile(#[from] flashplan_scene::QueryFileError),
    #[error(transparent)]
    Generator(#[from] flashplan_scene::GeneratorError),
    #[error(transparent)]
    Collision(#[from] flashplan_scene::collision::CollisionError),
    #[error(transparent)]
    Plan(#[from] flashplan_planning::PlanError),
    #[error(transparent)]
    Curve(#[from] flashplan_planning::path::CurveError),
    #[error(transparent)]
    Results(#[from] flashplan_planning::results::ResultsError),
    #[error(transparent)]
    PlanFile(#[from] flashplan_planning::results::PlanFileError),
    #[error(transparent)]
    Timing(#[from] flashplan_control::timing::TimingError),
    #[error(transparent)]
    Topp(#[from] flashplan_control::topp::ToppError),
    #[error(transparent)]
    Sim(#[from] flashplan_sim::SimError),
    #[error(transparent)]
    Encode(#[from] flashplan_dataset::encoding::EncodeError),
    #[error(transparent)]
    Split(#[from] flashplan_dataset::generate::SplitError),
    #[error(transparent)]
    Store(#[from] flashplan_dataset::store::StoreError),
    #[error(transparent)]
    Network(#[from] flashplan_learned::NetworkError),
    #[error(transparent)]
    Catch(#[from] flashplan_experiments::catching::CatchError),
    #[error(transparent)]
    Figure(#[from] flashplan_experiments::figures::FigureError),
    #[error(transparent)]
    Mbm(#[from] flashplan_experiments::mbm::MbmError),
    #[error(transparent)]
    Import(#[from] flashplan_experiments::mbm::ImportError),
}

impl From<String> for CliError {
    fn from(message: String) -> CliError {
        CliError::Usage(message)
    }
}

impl From<&str> for CliError {
    fn from(message: &str) -> CliError {
        CliError::Usage(message.to_string())
    }
}

/// A command's result.
pub type CliResult<T> = Result<T, CliError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn library_errors_keep_their_message_and_their_type() {
        let plan = flashplan_planning::PlanError::UnknownPlanner("nope".into());
        let message = plan.to_string();
        let e: CliError = plan.into();
        assert!(matches!(e, CliError::Plan(flashplan_planning::PlanError::UnknownPlanner(_))));
        assert_eq!(e.to_string(), message, "transparent: the library's message as it was");
        let usage: CliError = format!("--speed: expected lo,hi, got `{}`", "7").into();
        assert!(matches!(usage, CliError::Usage(_)));
        assert_eq!(usage.to_string(), "--speed: expected lo,hi, got `7`");
    }
}
