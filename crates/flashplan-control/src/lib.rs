//! Motion control (SPEC 5): torque-constrained uniform time scaling of an executed curve q(s)
//! ([`timing`]), the time-optimal parametrization of the same curve ([`mod@topp`], TOPP-RA) and the
//! joint-space controller ([`controller`]).

#![warn(missing_docs)]

pub mod controller;
pub mod timing;
pub mod topp;

pub use controller::{ControlMode, Controller, Gains};
pub use timing::{time_scale, Binding, TimeScaling, TimingError, TimingSamples};
pub use topp::{topp, ToppError, ToppLimits, ToppProfile};
