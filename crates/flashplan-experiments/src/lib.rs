//! The experiments of SPEC 6/7: ball catching ([`catching`]: throws, the catch-ready pose, goal
//! sets, episodes) and Table I over many planners ([`table1`]).
pub mod catching;
pub use flashplan_planning::progress;
pub mod table1;
