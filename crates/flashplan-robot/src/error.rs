//! Errors of the robot crate.
use thiserror::Error;

/// Everything that can go wrong when loading a robot description or evaluating the model.
#[derive(Debug, Error)]
pub enum RobotError {
    /// The URDF text could not be parsed at all (XML or a required attribute).
    #[error("URDF parse error: {0}")]
    UrdfParse(String),
    /// An element of the description has an invalid field.
    #[error("robot description: {element}: field `{field}`: {problem}")]
    Description {
        /// The element (link, joint, sphere) that holds the field.
        element: String,
        /// The field's name.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The configuration file beside the URDF is malformed.
    #[error("robot configuration: {0}")]
    Config(String),
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// An input vector is wrong (length, NaN/inf, out of limits).
    #[error("{field}: {problem}")]
    InvalidInput {
        /// The argument's name.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The mass matrix was not positive definite (only with a broken description).
    #[error("mass matrix is not positive definite at this configuration")]
    SingularMassMatrix,
}

impl RobotError {
    pub(crate) fn description(
        element: impl Into<String>,
        field: impl Into<String>,
        problem: impl Into<String>,
    ) -> Self {
        RobotError::Description { element: element.into(), field: field.into(), problem: problem.into() }
    }
}
