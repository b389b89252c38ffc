//! Motion control (SPEC 5): torque-constrained time scaling of an executed curve q(s)
//! ([`timing`]) and the joint-space PD controller with gravity compensation ([`controller`]).

pub mod controller;
pub mod timing;

pub use controller::{ControlMode, Controller, Gains};
pub use timing::{time_scale, Binding, TimeScaling, TimingError, TimingSamples};
