//! tvapf sim: scenarios and the closed loop of the paper's Fig. 2 on the
//! Rapier plant, as parts with one job each:
//!
//! - [`world`]: the plant, the bodies, physics stepping, clearances;
//! - [`perception`]: what the ego knows (the range sensor, V2X);
//! - [`behaviour`]: how actors drive (IDM traffic, scripted changes);
//! - [`ego`]: the LTP on its [`ego::schedule`], resampling, the NMPC;
//! - [`monitors`]: the [`audit`] and the [`timeline`];
//! - [`closed_loop`]: the loop that steps them in order;
//! - [`outputs`] into a locked [`run_dir`], stopped cleanly by the
//!   [`signals`] SIGINT and SIGTERM.
//!
//! With the `media` feature (on by default): the MCAP recording and live
//! view ([`record`]) and the HTML report ([`report`]). Without it the loop
//! builds without the Foxglove SDK, tokio or plotters (a headless worker).

pub mod audit;
pub mod behaviour;
pub mod bounds;
pub mod closed_loop;
pub mod commonroad;
pub mod ego;
pub mod error;
pub mod faults;
pub mod instance_export;
pub mod monitors;
pub mod observer;
pub mod outputs;
pub mod perception;
#[cfg(feature = "media")]
pub mod record;
#[cfg(feature = "media")]
pub mod report;
pub mod rng;
pub mod run_dir;
pub mod scenario;
pub mod scenario_file;
pub mod signals;
pub mod summary;
pub mod sweep;
pub mod timeline;
pub mod world;

pub use error::{Error, Result};
