//! Planning with a trained FlashPlan network (SPEC 4-5; the paper's sections III.C-E), without
//! the training framework:
//! - [`config`]: the network sizes, saved as `config.json` beside the weights;
//! - [`store`]: model directories (`config.json` + `model.safetensors`) and the embedded
//!   default model;
//! - [`hot`]: the allocation-free forward pass over the safetensors weights;
//! - [`detours`]: the rows of the detour library the detour head scores, and their probe;
//! - [`planner`]: query encoding, post-processing and the learned planner behind
//!   [`flashplan_planning::QueryPlanner`];
//! - [`evaluation`]: the network's metrics on a dataset split or labelled queries;
//! - [`verified`]: the verified planner (validate, repair, fallback search, deadline; never an
//!   invalid plan).
//!
//! Training (the burn model, losses, the training loop, building the detour library) lives in
//! `flashplan-train`.

#![warn(missing_docs)]

pub mod config;
pub mod detours;
pub mod evaluation;
pub mod hot;
pub mod planner;
pub mod store;
pub mod verified;

use thiserror::Error;

pub use config::{NetworkConfig, PathTargets};
pub use hot::{HotNetwork, RawOutput, Workspace};
pub use planner::{
    encode_query, planner_by_name, planner_names, post_process, Candidate, CandidatePath, Candidates, LearnedOptions,
    LearnedPlanner, ProbeSchedule, Trajectory,
};
pub use store::{ModelCard, ModelSource};
pub use verified::VerifiedPlanner;

/// What can go wrong loading or running a network.
#[derive(Debug, Error)]
pub enum NetworkError {
    #[error("network configuration: {0}")]
    /// A malformed or inconsistent network configuration.
    Config(String),
    #[error("model weights: {0}")]
    /// Weights missing, misshaped or unreadable.
    Weights(String),
    #[error("model directory {path}: {problem}")]
    /// A model directory that cannot be used.
    ModelDir {
        /// The directory (or the embedded model's description).
        path: String,
        /// What is wrong with it.
        problem: String,
    },
    #[error("dataset: {0}")]
    /// A dataset that cannot be used.
    Dataset(String),
    #[error("query: {0}")]
    /// A query the network cannot take (e.g. more boxes than it encodes).
    Query(String),
    #[error("planning: {0}")]
    /// A planning call or a verified-planner setting that failed.
    Plan(#[from] flashplan_planning::PlanError),
}
