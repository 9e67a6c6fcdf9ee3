//! tvapf vehicles: vehicle descriptions from URDF, the prediction models of
//! the planners (Eqs. (11)–(12) and (18)–(19)), and the Rapier physics
//! plant that stands in for the paper's Vehicle Dynamics Blockset.

pub mod models;
pub mod spec;
pub mod urdf;

pub use plant::{Command, Plant, PlantConfig, PlantError, VehicleId, VehicleState};
pub use spec::{Footprint, KinematicLimits, Resistance, SuspensionSpec, VehicleSpec, WheelSpec};
pub use urdf::{load_urdf, parse_urdf, SpecError};

/// Standard gravity [m/s²].
pub const GRAVITY_MPS2: f64 = 9.81;
pub mod plant;
