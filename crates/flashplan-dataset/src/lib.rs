//! The FlashPlan network's data (SPEC 4): the input encodings used by training and inference
//! alike ([`encoding`]), and expert datasets labelled by RRT-Connect ([`generate`]) stored as
//! safetensors + meta.json ([`store`]).
#![warn(missing_docs)]

pub mod encoding;
pub mod generate;
pub mod store;

/// Path points per trajectory (SPEC 4 baseline).
pub const N_POINTS: usize = 8;
/// Boxes the context tensor holds.
pub const MAX_BOXES: usize = 6;
/// Rows of the context tensor: q_init, q_goal, one per box.
pub const CONTEXT_ROWS: usize = 2 + MAX_BOXES;
/// Occupancy grid cells per side, over [-1, 1] m in x and y.
pub const GRID: usize = 64;
