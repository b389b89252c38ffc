//! Training the FlashPlan network (SPEC 4; the paper's sections III.C-E) with burn:
//! - [`model`]: the burn model (training and the reference forward);
//! - [`loss`] and [`collision_loss`]: the weighted multi-task loss and its collision term;
//! - [`train`]: the training loop (Adam, metrics, best checkpoint by validation loss);
//! - [`detour_library`]: the detour library (k-means of the training labels) and its row labels;
//! - [`checkpoint`]: saving and loading the burn model as a model directory;
//! - [`bench`](mod@bench): the learned planner's latency beside burn's forward (`flashplan bench network`).
//!
//! The weights it writes are planned with by `flashplan-learned`, which does not depend on burn.

#![warn(missing_docs)]

pub mod bench;
pub mod checkpoint;
pub mod collision_loss;
pub mod detour_library;
pub mod loss;
pub mod model;
pub mod train;

pub use flashplan_learned::NetworkError;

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
