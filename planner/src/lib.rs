//! tvapf planner: the APF block (static fields, Eqs. 1–5; the TVAPF,
//! Eqs. 6–10), the Local Trajectory Planner (Eqs. 11–17), resampling, and
//! the NMPC motion controller (Eqs. 18–22). Knows nothing of Rapier.

pub mod apf;
pub mod committed;
pub mod config;
pub mod instance;
pub mod ltp;
pub mod nmpc;
pub mod oracle_cases;
pub mod phantoms;
pub mod reachable;
pub mod resample;
pub mod safe_stop;
mod sparse;
pub mod tvapf;

pub use config::PlannerConfig;
