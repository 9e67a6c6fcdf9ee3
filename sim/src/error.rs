//! The errors of `sim`, one enum, and the one place they become the CLI's
//! exit codes.

use std::path::PathBuf;

/// Why a scenario could not be loaded or run, or an output not written.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scenario file that is unreadable or invalid: the field (and line,
    /// when known) and what is wrong with it.
    #[error("{}", scenario_message(path, *line, field, message))]
    Scenario {
        path: PathBuf,
        line: Option<usize>,
        /// The offending field, e.g. `actors[1] ("O1").lane`.
        field: String,
        message: String,
    },
    /// A road that could not be loaded.
    #[error("road: {0}")]
    Road(#[from] roads::RoadError),
    /// A vehicle description that could not be loaded.
    #[error("vehicle: {0}")]
    Vehicle(#[from] vehicles::SpecError),
    /// The physics world refused the road or a vehicle.
    #[error("physics plant: {0}")]
    Plant(#[from] plant::PlantError),
    /// A planner configuration or instance that cannot be posed.
    #[error("planner: {0}")]
    Planner(#[from] planner::ltp::PlanError),
    /// The run stopped at `t_s`: the ego left the road, an instance could
    /// not be posed.
    #[error("t = {t_s:.2} s: {message}")]
    Run { t_s: f64, message: String },
    /// Stopped at `t_s` by a signal (which one: [`crate::signals`]) or a
    /// caller's stop flag.
    #[error("interrupted{} at t = {t_s:.2} s", crate::signals::by())]
    Interrupted { t_s: f64 },
    /// A sweep stopped by a signal: its finished cases are kept.
    #[error("interrupted{} after {done} of {todo} cases; the finished ones are kept (--resume runs the rest)", crate::signals::by())]
    SweepInterrupted { done: usize, todo: usize },
    /// An output folder another live run holds (its lock file).
    #[error("{}: in use by another tvapf run{}; wait for it to end or choose another --out", path.display(), holder.map_or(String::new(), |p| format!(" (pid {p})")))]
    InUse { path: PathBuf, holder: Option<u32> },
    /// A file or folder could not be written or read.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A recording that is missing, corrupt or not tvapf's.
    #[error("{}: {message}", path.display())]
    Recording { path: PathBuf, message: String },
}

fn scenario_message(
    path: &std::path::Path,
    line: Option<usize>,
    field: &str,
    message: &str,
) -> String {
    let line = line.map_or(String::new(), |l| format!("line {l}: "));
    let field = if field.is_empty() {
        String::new()
    } else {
        format!("{field}: ")
    };
    format!("{}: {line}{field}{message}", path.display())
}

impl Error {
    /// The `tvapf` exit code: 2 for bad input (and a folder in use), 1 for
    /// a run that stopped on an error, 128 + the signal for an interrupted
    /// run (130 SIGINT, 143 SIGTERM).
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Scenario { .. }
            | Error::Road(_)
            | Error::Vehicle(_)
            | Error::Plant(_)
            | Error::Planner(_)
            | Error::Io { .. }
            | Error::Recording { .. }
            | Error::InUse { .. } => 2,
            Error::Run { .. } => 1,
            Error::Interrupted { .. } | Error::SweepInterrupted { .. } => {
                crate::signals::exit_code()
            }
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn recording(path: impl Into<PathBuf>, message: impl std::fmt::Display) -> Self {
        Error::Recording {
            path: path.into(),
            message: message.to_string(),
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_file_line_and_field() {
        let e = Error::Scenario {
            path: "s.toml".into(),
            line: Some(3),
            field: "ego.s".into(),
            message: "off the road".into(),
        };
        assert_eq!(e.to_string(), "s.toml: line 3: ego.s: off the road");
        assert_eq!(e.exit_code(), 2);
        let e = Error::Scenario {
            path: "s.toml".into(),
            line: None,
            field: "duration_s".into(),
            message: "must be positive".into(),
        };
        assert_eq!(e.to_string(), "s.toml: duration_s: must be positive");
        assert_eq!(Error::Interrupted { t_s: 1.0 }.exit_code(), 130);
        let run = Error::Run {
            t_s: 2.5,
            message: "ego off the road".into(),
        };
        assert_eq!(run.exit_code(), 1);
        assert_eq!(run.to_string(), "t = 2.50 s: ego off the road");
        let busy = Error::InUse {
            path: "out/x".into(),
            holder: Some(42),
        };
        assert!(busy
            .to_string()
            .starts_with("out/x: in use by another tvapf run (pid 42)"));
        assert_eq!(busy.exit_code(), 2);
    }
}
