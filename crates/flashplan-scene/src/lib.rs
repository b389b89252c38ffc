//! Scenes and collision checking for the Panda: axis-aligned boxes, rotated boxes, cylinders,
//! capsules and spheres ([`obstacle`]) and an optional floor ([`scene`]), a data-oriented sphere collision checker with motion validation
//! ([`collision`]), the `random-boxes-v1` scene generator ([`generator`]) and the query file
//! format shared by every command ([`query`]); [`io`] writes files whole or not at all.

#![warn(missing_docs)]

pub mod collision;
pub mod generator;
pub mod io;
pub mod obstacle;
pub mod query;
pub mod scene;

pub use collision::{CertifiedPath, CollisionChecker, Contact, ContactKind, DEFAULT_MOTION_RESOLUTION, LANES};
pub use generator::{generate_queries, GeneratorError, RandomBoxesV1, RandomPrimitivesV1, SceneGenerator};
pub use obstacle::Obstacle;
pub use query::{Query, QueryFile, QueryFileError};
pub use scene::{AlignedBox, Scene, SceneError, NO_FLOOR};
