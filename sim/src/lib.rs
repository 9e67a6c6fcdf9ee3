//! tvapf sim: scenarios, the closed loop on the Rapier plant, the audit,
//! the MCAP recording and the HTML report; the `tvapf` binary is `main.rs`.

pub mod audit;
pub mod closed_loop;
pub mod observer;
pub mod record;
pub mod report;
pub mod scenario;
pub mod scenario_file;
