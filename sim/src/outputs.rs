//! A run's output folder: `audit.json` always; with the `media` feature
//! also the recording `run.mcap` (and the live view) and `report.html`.
//! Every file is written under a `.part` name and renamed when complete,
//! into a folder the run holds locked ([`crate::run_dir`]).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::Result;
use crate::instance_export::{Both, InstanceExport};
use crate::observer::Observer;
use crate::run_dir::RunDir;
use crate::scenario::Scenario;
use crate::summary::RunSummary;

/// The audit's file name in a run's directory.
pub const AUDIT_FILE: &str = "audit.json";

/// The `--live` server.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// Address to bind (loopback by default).
    pub host: String,
    /// 0 picks a free port.
    pub port: u16,
    /// Simulated seconds per wall second (1 = real time).
    pub speed: f64,
    /// After the run, keep serving its final state until Ctrl-C.
    pub hold: bool,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self {
            host: "127.0.0.1".into(),
            port: 8765,
            speed: 1.0,
            hold: false,
        }
    }
}

/// What a finished run wrote.
#[derive(Debug)]
pub struct RunOutputs {
    pub summary: RunSummary,
    pub audit: PathBuf,
    pub recording: Option<PathBuf>,
    pub report: Option<PathBuf>,
    /// `--instances`: the folder of the run's LTP instances.
    pub instances: Option<PathBuf>,
}

/// What a run writes besides its audit.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Serve the run on a Foxglove WebSocket server while it runs.
    pub live: Option<LiveOptions>,
    /// Write every LTP instance as a `tvapf plan` file
    /// (`crate::instance_export`).
    pub instances: bool,
}

/// Runs `sc` (read from `scenario_file`) into `dir`, replacing a previous
/// run's outputs there; `stop` is the flag a signal handler sets to end
/// the run early.
pub fn run(
    sc: &Scenario,
    scenario_file: &Path,
    run_dir: &RunDir,
    options: RunOptions,
    stop: Arc<AtomicBool>,
) -> Result<RunOutputs> {
    let dir = run_dir.path();
    // Every input file is read before any output exists.
    let loaded = crate::closed_loop::Loaded::new(sc)?;
    let mut export = InstanceExport::new();
    #[cfg(feature = "media")]
    {
        let mut recorder =
            crate::record::Recorder::create(dir, sc, Some(scenario_file), options.live, stop)?;
        run_dir.clear_previous()?;
        let result = if options.instances {
            crate::closed_loop::run_observed(&loaded, true, &mut Both(&mut recorder, &mut export))
        } else {
            crate::closed_loop::run_observed(&loaded, true, &mut recorder)
        };
        let mcap = recorder.finish();
        let summary = match result {
            Ok(s) => s,
            Err(e) => {
                if let Ok(m) = &mcap {
                    eprintln!("tvapf run: the recording up to there: {}", m.display());
                }
                return Err(e);
            }
        };
        let recording = mcap?;
        write_solution(dir, &summary)?;
        let audit = write_audit(dir, &summary)?;
        let instances = write_instances(dir, options.instances, &export)?;
        let report = crate::report::write(dir)?;
        recorder.hold_until_stopped();
        Ok(RunOutputs {
            summary,
            audit,
            recording: Some(recording),
            report: Some(report),
            instances,
        })
    }
    #[cfg(not(feature = "media"))]
    {
        let _ = scenario_file;
        if options.live.is_some() {
            return Err(crate::Error::recording(
                dir,
                "--live needs tvapf built with the `media` feature",
            ));
        }
        run_dir.clear_previous()?;
        let mut stop = StopFlag(stop);
        let summary = if options.instances {
            crate::closed_loop::run_observed(&loaded, true, &mut Both(&mut stop, &mut export))?
        } else {
            crate::closed_loop::run_observed(&loaded, true, &mut stop)?
        };
        write_solution(dir, &summary)?;
        let audit = write_audit(dir, &summary)?;
        let instances = write_instances(dir, options.instances, &export)?;
        Ok(RunOutputs {
            summary,
            audit,
            recording: None,
            report: None,
            instances,
        })
    }
}

/// The run's instances, when asked for (`None` otherwise).
fn write_instances(dir: &Path, wanted: bool, export: &InstanceExport) -> Result<Option<PathBuf>> {
    wanted.then(|| export.write(dir)).transpose()
}

/// An observer that only ends the run when its flag is set.
pub struct StopFlag(pub Arc<AtomicBool>);

impl Observer for StopFlag {
    fn stop_requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// A CommonRoad run's `dir/solution.xml` (`crate::commonroad`).
pub fn write_solution(dir: &Path, summary: &RunSummary) -> Result<()> {
    if let Some(xml) = &summary.solution_xml {
        let target = dir.join(crate::commonroad::SOLUTION_FILE);
        crate::run_dir::write_atomic(&target, xml.as_bytes())?;
    }
    Ok(())
}

/// Writes `dir/audit.json` (through a temporary name: never half-written).
pub fn write_audit(dir: &Path, summary: &RunSummary) -> Result<PathBuf> {
    let target = dir.join(AUDIT_FILE);
    let text = serde_json::to_string_pretty(summary).expect("audit serialises");
    crate::run_dir::write_atomic(&target, text.as_bytes())?;
    Ok(target)
}
