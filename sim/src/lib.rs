//! tvapf sim: scenarios, the closed loop on the Rapier plant, and (to come)
//! the audit, MCAP recording and report; the `tvapf` binary is `main.rs`.

pub mod audit;
pub mod closed_loop;
pub mod scenario;
pub mod scenario_file;
