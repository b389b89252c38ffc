//! The FlashPlan network (SPEC 4; the paper's sections III.C-E):
//! - [`config`]: the sizes, saved as `config.json` beside the weights;
//! - [`detours`]: the detour library the detour head scores;
//! - [`model`]: the burn model (training and the reference forward);
//! - [`loss`]: the weighted multi-task loss;
//! - [`train`]: the training loop (Adam, metrics, best checkpoint by validation loss);
//! - [`hot`]: the allocation-free eval forward of the planning hot path, over the same weights;
//! - [`store`]: model directories (`config.json` + `model.safetensors`) and the embedded
//!   default model;
//! - [`planner`]: post-processing and the learned planner behind the planning interface;
//! - [`verified`]: the verified planner (validate, repair, deadline; never an invalid plan).
//!
//! Burn lives in this crate only, so the rest of the workspace builds without it.

pub mod collision_loss;
pub mod config;
pub mod detours;
pub mod hot;
pub mod loss;
pub mod model;
pub mod planner;
pub mod store;
pub mod train;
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

#[derive(Debug, Error)]
pub enum NetworkError {
    #[error("network configuration: {0}")]
    Config(String),
    #[error("model weights: {0}")]
    Weights(String),
    #[error("model directory {path}: {problem}")]
    ModelDir { path: String, problem: String },
    #[error("dataset: {0}")]
    Dataset(String),
    #[error("query: {0}")]
    Query(String),
}

/// The burn device used for training and the reference forward: burn's pure-Rust CPU backend
/// (or CUDA with the `cuda` feature when a GPU is present).
pub fn device() -> burn::tensor::Device {
    #[cfg(feature = "cuda")]
    {
        burn::tensor::Device::cuda(0)
    }
    #[cfg(not(feature = "cuda"))]
    {
        burn::tensor::Device::flex()
    }
}
