//! The experiments of SPEC 6/7: ball catching ([`catching`]: throws, the catch-ready pose, goal
//! sets, episodes) Table I over many planners ([`table1`]), two planners against one deadline
//! ([`deadline`]), every planner on a query file ([`planners_bench`], Fig. 4), planning times
//! over the disk ([`spatial`], Fig. 5), the data of Figs. 6-7 ([`figures`]), MotionBenchMaker beside VAMP ([`mbm`]), and the timing loops of the robot and collision hot
//! paths ([`timing_loops`]).
#![warn(missing_docs)]

pub mod catching;
pub mod deadline;
pub mod figures;
pub mod mbm;
pub mod perception;
pub mod planners_bench;
pub mod spatial;
pub use flashplan_planning::progress;
pub mod table1;
pub mod timing_loops;
