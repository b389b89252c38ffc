//! The experiments of SPEC 6/7; first of all ball catching ([`catching`]).
pub mod catching;
