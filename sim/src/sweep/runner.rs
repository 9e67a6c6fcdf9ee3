//! Running the cases of a sweep on every core, each in a worker process of
//! its own (`tvapf sweep SPEC --case ID --out DIR --worker`), so that a
//! case that panics, hangs past its time limit or runs out of memory
//! becomes an `error` case with its message and the others go on. Each
//! finished case is written as it completes (`DIR/cases/<id>.json`), so
//! `--resume` skips the cases already in the folder.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::case::{CaseResult, Verdict};
use super::spec::{Case, Spec};
use super::summary::{self, SpecRecord, SweepJson, CASES_DIR, SPEC_FILE};
use crate::error::{Error, Result};

/// Which cases keep their recording and report (`DIR/recordings/<id>/`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Keep {
    #[default]
    None,
    /// Failing and error cases (re-run with the recording: runs are
    /// deterministic).
    Failing,
    All,
}

#[derive(Debug, Clone)]
pub struct Options {
    /// Worker processes at once.
    pub jobs: usize,
    /// `Some((i, n))`: only the cases whose index % n == i.
    pub shard: Option<(usize, usize)>,
    /// Skip the cases already in the folder.
    pub resume: bool,
    pub keep: Keep,
    /// Draw a progress bar on stderr.
    pub progress: bool,
    /// The tvapf binary that runs the workers.
    pub exe: PathBuf,
    /// Set by SIGINT or SIGTERM: the running workers are stopped, no new
    /// case starts, and the interrupted cases leave no result (so
    /// `--resume` runs them again).
    pub stop: Arc<AtomicBool>,
}

/// How often a running worker is checked [s].
const POLL_S: f64 = 0.02;

/// Runs `spec` (its shard) into `out` and writes `out/sweep.json` and
/// `out/sweep.html` over every case the folder then holds.
pub fn run(spec: &Spec, out: &Path, o: &Options) -> Result<SweepJson> {
    let cases_dir = out.join(CASES_DIR);
    std::fs::create_dir_all(&cases_dir).map_err(|e| Error::io(&cases_dir, e))?;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| Error::io(&logs, e))?;
    let record = SpecRecord {
        spec: spec.json.clone(),
        seed: spec.seed,
        spec_cases: spec.total(),
    };
    if let Ok(existing) = summary::read_spec_record(out) {
        if existing != record {
            return Err(Error::recording(
                out.join(SPEC_FILE),
                "the folder holds another sweep's cases",
            ));
        }
    }
    let rec = serde_json::to_vec_pretty(&record).expect("record serialises");
    summary::write_atomic(&out.join(SPEC_FILE), &rec)?;
    let todo: Vec<Case> = spec
        .all_cases()
        .into_iter()
        .filter(|c| o.shard.is_none_or(|(i, n)| c.index % n == i))
        .filter(|c| !(o.resume && cases_dir.join(format!("{}.json", c.id)).exists()))
        .collect();
    let bar = progress_bar(o.progress, todo.len());
    let counts: [AtomicUsize; 4] = Default::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(o.jobs.max(1))
        .build()
        .map_err(|e| Error::recording(out, format!("thread pool: {e}")))?;
    pool.install(|| {
        todo.par_iter().for_each(|case| {
            let Some(r) = run_case(spec, case, out, o) else {
                return;
            };
            let k = match r.verdict {
                Verdict::Pass => 0,
                Verdict::Uncomfortable => 1,
                Verdict::Unsafe => 2,
                Verdict::Error => 3,
            };
            counts[k].fetch_add(1, Ordering::Relaxed);
            let [p, c, u, e] = counts.each_ref().map(|c| c.load(Ordering::Relaxed));
            bar.set_message(format!(
                "pass {p} · uncomfortable {c} · unsafe {u} · error {e}"
            ));
            bar.inc(1);
        });
    });
    bar.finish();
    if o.stop.load(Ordering::Relaxed) {
        let done: usize = counts.iter().map(|c| c.load(Ordering::Relaxed)).sum();
        return Err(Error::SweepInterrupted {
            done,
            todo: todo.len(),
        });
    }
    summary::write(
        out,
        &record.spec,
        record.seed,
        record.spec_cases,
        summary::read_cases(out)?,
    )
}

fn progress_bar(on: bool, n: usize) -> indicatif::ProgressBar {
    if !on {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(n as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{bar:30} {pos}/{len} cases  {msg}  [{elapsed_precise} < {eta_precise}]",
    ) {
        bar.set_style(style);
    }
    bar
}

/// One case in its worker; with `Keep::Failing` a case that did not pass
/// runs again with its recording. `None` once the sweep is stopped.
fn run_case(spec: &Spec, case: &Case, out: &Path, o: &Options) -> Option<CaseResult> {
    let record = o.keep == Keep::All;
    let r = run_worker(spec, case, out, o, record)?;
    if o.keep == Keep::Failing && r.verdict != Verdict::Pass && !r.crashed() {
        return run_worker(spec, case, out, o, true);
    }
    Some(r)
}

impl CaseResult {
    /// Whether the worker itself died (no point running it again).
    fn crashed(&self) -> bool {
        self.verdict == Verdict::Error
            && self
                .cause
                .as_deref()
                .is_some_and(|c| c.starts_with("worker"))
    }
}

/// Runs one worker to its end, or kills it when the sweep is stopped
/// (`None`: nothing written, the case stays to do).
fn run_worker(
    spec: &Spec,
    case: &Case,
    out: &Path,
    o: &Options,
    record: bool,
) -> Option<CaseResult> {
    if o.stop.load(Ordering::Relaxed) {
        return None;
    }
    let start = Instant::now();
    let json = out.join(CASES_DIR).join(format!("{}.json", case.id));
    let log = out.join("logs").join(format!("{}.log", case.id));
    let failed = |cause: String| {
        let r = CaseResult::error(case, cause, start.elapsed().as_secs_f64());
        let bytes = serde_json::to_vec_pretty(&r).expect("case serialises");
        if let Err(e) = summary::write_atomic(&json, &bytes) {
            eprintln!("tvapf sweep: {e}");
        }
        r
    };
    let Ok(log_file) = File::create(&log) else {
        return Some(failed(format!(
            "worker: cannot write its log {}",
            log.display()
        )));
    };
    let mut cmd = Command::new(&o.exe);
    cmd.arg("sweep")
        .arg(&spec.path)
        .args(["--case", &case.id, "--out"])
        .arg(out)
        .arg("--worker")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(log_file);
    if record {
        cmd.arg("--record");
    }
    let mut child = match cmd.spawn() {
        Ok(c) => c,
        Err(e) => {
            return Some(failed(format!(
                "worker: could not start {}: {e}",
                o.exe.display()
            )))
        }
    };
    let limit_kb = spec.case_memory_mb * 1024;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) => {}
            Err(e) => return Some(failed(format!("worker: {e}"))),
        }
        if o.stop.load(Ordering::Relaxed) {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        let why = if start.elapsed().as_secs_f64() > spec.case_timeout_s {
            Some(format!(
                "worker: timed out after {:.0} s",
                spec.case_timeout_s
            ))
        } else {
            rss_kb(child.id()).filter(|&kb| kb > limit_kb).map(|kb| {
                format!(
                    "worker: out of memory ({} MB > {} MB)",
                    kb / 1024,
                    spec.case_memory_mb
                )
            })
        };
        if let Some(why) = why {
            let _ = child.kill();
            let _ = child.wait();
            return Some(failed(why));
        }
        std::thread::sleep(Duration::from_secs_f64(POLL_S));
    };
    // A worker that died of the signal that stops the sweep (Ctrl-C
    // reaches the whole process group) has no result to record.
    if !status.success() && o.stop.load(Ordering::Relaxed) {
        return None;
    }
    Some(match (status.success(), summary::read_case(&json)) {
        (true, Ok(r)) => r,
        (true, Err(e)) => failed(format!("worker: no result: {e}")),
        (false, _) => failed(format!("worker: {status}: {}", log_tail(&log))),
    })
}

/// Resident memory of a process [kB] (Linux).
fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// The panic message in a worker's log, else its last line.
fn log_tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if let Some(k) = lines.iter().position(|l| l.contains("panicked at")) {
        let msg = lines.get(k + 1).map_or("", |m| m.trim());
        return format!("{} {msg}", lines[k].trim());
    }
    lines
        .last()
        .map_or("no output".into(), |l| l.trim().to_string())
}
