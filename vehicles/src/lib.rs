//! tvapf vehicles: vehicle descriptions from URDF and the prediction models
//! of the planners (Eqs. (11)–(12) and (18)–(19)). No physics engine: the
//! Rapier plant that stands in for the paper's Vehicle Dynamics Blockset is
//! the `plant` crate, so the planner builds without it.

pub mod models;
pub mod spec;
pub mod urdf;

pub use spec::{Footprint, KinematicLimits, Resistance, SuspensionSpec, VehicleSpec, WheelSpec};
pub use urdf::{load_urdf, parse_urdf, SpecError};

/// Standard gravity [m/s²].
pub const GRAVITY_MPS2: f64 = 9.81;
