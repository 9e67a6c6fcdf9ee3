//! The prediction models of the two optimal control problems, discretised
//! for the solvers with exact Jacobians.
//!
//! Both are integrated with the classical 4th-order Runge–Kutta scheme under
//! a zero-order hold on the input over one sample (the paper discretises
//! with ZOH), with the Jacobians of the discrete map propagated through the
//! four stages, so they are the exact derivatives of the map the solver
//! uses. Measured against 2000 substeps (the tests): at Table 1's rates the
//! local error of one step is 1.4e-8 m for the point mass (0.5 s) and
//! 1.2e-6 m for the single-track model (0.2 s); at three times the
//! yaw-rate limit the latter grows to 1.9e-5 m, far below the NMPC's
//! tracking tolerance.

mod point_mass;
mod rk4;
mod single_track;

pub use point_mass::FrenetPointMass;
pub use rk4::{ContinuousModel, Discretised};
pub use single_track::KinematicSingleTrack;
