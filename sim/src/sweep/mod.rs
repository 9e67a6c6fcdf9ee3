//! `tvapf sweep`: empirical safety validation over many scenarios made
//! from one base scenario ([`spec`]), each case run in a worker process on
//! every core ([`runner`]), its findings kept ([`case`]) and summed
//! ([`summary`], [`html`]); shards of a sweep run apart (on a batch
//! scheduler, `deploy/`) merge into the same result.

pub mod case;
pub mod html;
pub mod runner;
pub mod spec;
pub mod summary;

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use case::CaseResult;
use spec::{Case, Spec};

use crate::error::{Error, Result};
use crate::scenario::Scenario;

/// The case's scenario, checked like any scenario file (named after the
/// spec, its paths relative to the spec's folder).
pub fn scenario(spec: &Spec, case: &Case) -> Result<(String, Scenario)> {
    let text = spec.scenario_text(case)?;
    // Errors name the spec and the case; relative paths are the spec's.
    let path = std::path::PathBuf::from(format!("{} (case {})", spec.path.display(), case.id));
    let sc = Scenario::parse(&text, &path)?;
    Ok((text, sc))
}

/// Runs one case in this process, headless.
pub fn run_in_process(spec: &Spec, case: &Case) -> CaseResult {
    let start = Instant::now();
    let run = scenario(spec, case).and_then(|(_, sc)| crate::closed_loop::run(&sc, false));
    let wall = start.elapsed().as_secs_f64();
    match run {
        Ok(summary) => CaseResult::of_run(case, &summary, wall),
        Err(e) => CaseResult::error(case, e.to_string(), wall),
    }
}

fn case_or_err(spec: &Spec, id: &str) -> Result<Case> {
    spec.case_by_id(id).ok_or_else(|| Error::Scenario {
        path: spec.path.clone(),
        line: None,
        field: "--case".into(),
        message: format!(
            "no case {id} (the spec has {}: {} … {})",
            spec.total(),
            spec.id(0),
            spec.id(spec.total().saturating_sub(1))
        ),
    })
}

/// `--worker`: runs case `id` and writes `out/cases/<id>.json`; with
/// `record`, also its recording and report in `out/recordings/<id>/`.
pub fn worker(spec: &Spec, id: &str, out: &Path, record: bool) -> Result<CaseResult> {
    let case = case_or_err(spec, id)?;
    let result = if record {
        let dir = out.join("recordings").join(id);
        let start = Instant::now();
        // No signal handler here: a worker stopped by a signal leaves no
        // result, so that `--resume` runs its case again.
        match rerun_case(spec, &case, &dir, Arc::new(AtomicBool::new(false))) {
            Ok(o) => CaseResult::of_run(&case, &o.summary, start.elapsed().as_secs_f64()),
            Err(e) => CaseResult::error(&case, e.to_string(), start.elapsed().as_secs_f64()),
        }
    } else {
        run_in_process(spec, &case)
    };
    let json = out.join(summary::CASES_DIR).join(format!("{id}.json"));
    if let Some(parent) = json.parent() {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    summary::write_atomic(
        &json,
        &serde_json::to_vec_pretty(&result).expect("case serialises"),
    )?;
    Ok(result)
}

/// `--case ID --out DIR`: runs one case with its full outputs (audit,
/// recording and report, as `tvapf run` writes them) and its scenario file
/// in `DIR/scenario.toml`; `stop` ends it early, as for `tvapf run`.
pub fn rerun(
    spec: &Spec,
    id: &str,
    out: &Path,
    stop: Arc<AtomicBool>,
) -> Result<crate::outputs::RunOutputs> {
    let case = case_or_err(spec, id)?;
    rerun_case(spec, &case, out, stop)
}

fn rerun_case(
    spec: &Spec,
    case: &Case,
    out: &Path,
    stop: Arc<AtomicBool>,
) -> Result<crate::outputs::RunOutputs> {
    let (text, sc) = scenario(spec, case)?;
    // Locked before scenario.toml is written: a run refused because the
    // folder is in use changes nothing in it.
    let dir = crate::run_dir::RunDir::lock(out)?;
    let file = out.join("scenario.toml");
    summary::write_atomic(&file, text.as_bytes())?;
    crate::outputs::run(&sc, &file, &dir, Default::default(), stop)
}
