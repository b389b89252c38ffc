//! The experiments of SPEC 6/7: ball catching ([`catching`]: throws, the catch-ready pose, goal
//! sets, episodes) Table I over many planners ([`table1`]), and two planners against one deadline
//! ([`deadline`]).
#![warn(missing_docs)]

pub mod catching;
pub mod deadline;
pub use flashplan_planning::progress;
pub mod table1;
