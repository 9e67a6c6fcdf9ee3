//! `DIR/sweep.json`: the spec, the tool, the totals and every case found
//! in the folder, sorted by index; written the same way by a sweep and by
//! the merge of its shards, so merged shards give the unsharded file.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::case::{CaseResult, Verdict};
use crate::error::{Error, Result};

pub const SWEEP_FILE: &str = "sweep.json";
pub const SPEC_FILE: &str = "spec.json";
pub const CASES_DIR: &str = "cases";

/// Sums over the cases.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Totals {
    pub cases: usize,
    pub pass: usize,
    /// Safe, not comfortable.
    pub uncomfortable: usize,
    pub unsafe_cases: usize,
    pub error: usize,
    pub cases_with_ego_collision: usize,
    pub ego_collisions: usize,
    pub actor_contacts: usize,
    pub zone_entries_in_bounds: usize,
    pub zone_entries_out_of_bounds: usize,
    pub soundness_violations_in_bounds: usize,
    pub soundness_violations_out_of_bounds: usize,
    pub cases_with_road_departure: usize,
    pub fallbacks_verified: usize,
    pub fallbacks_unverified: usize,
    pub cases_with_unverified_fallback: usize,
    pub cases_with_limit_breach: usize,
    pub emergency_fallbacks: usize,
    pub cases_with_out_of_bounds_actor: usize,
    pub faults_injected: usize,
    pub overtakes: usize,
}

impl Totals {
    pub fn of(cases: &[CaseResult]) -> Self {
        let mut t = Totals::default();
        for c in cases {
            t.cases += 1;
            match c.verdict {
                Verdict::Pass => t.pass += 1,
                Verdict::Uncomfortable => t.uncomfortable += 1,
                Verdict::Unsafe => t.unsafe_cases += 1,
                Verdict::Error => t.error += 1,
            }
            t.cases_with_ego_collision += usize::from(c.ego_collisions > 0);
            t.ego_collisions += c.ego_collisions;
            t.actor_contacts += c.actor_contacts;
            t.zone_entries_in_bounds += c.zone_entries_in_bounds;
            t.zone_entries_out_of_bounds += c.zone_entries_out_of_bounds;
            t.soundness_violations_in_bounds += c.soundness_violations_in_bounds;
            t.soundness_violations_out_of_bounds += c.soundness_violations_out_of_bounds;
            t.cases_with_road_departure += usize::from(c.road_departure_steps > 0);
            t.fallbacks_verified += c.fallbacks_verified;
            t.fallbacks_unverified += c.fallbacks_unverified;
            t.cases_with_unverified_fallback += usize::from(c.fallbacks_unverified > 0);
            t.cases_with_limit_breach += usize::from(!c.limit_breaches.is_empty());
            t.emergency_fallbacks += c.emergency_fallbacks;
            t.cases_with_out_of_bounds_actor += usize::from(!c.out_of_bounds_actors.is_empty());
            t.faults_injected += c.faults_injected;
            t.overtakes += usize::from(c.overtook);
        }
        t
    }
}

/// The whole `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepJson {
    pub tool: String,
    pub version: String,
    pub spec: serde_json::Value,
    pub seed: u64,
    /// Cases in the spec (a shard, or an interrupted sweep, holds fewer).
    pub spec_cases: usize,
    pub totals: Totals,
    pub cases: Vec<CaseResult>,
}

impl SweepJson {
    /// What `tvapf sweep` prints when it is done.
    pub fn one_screen(&self) -> String {
        let t = &self.totals;
        format!(
            "sweep         {} ({} of {} cases)\n\
             verdicts      {} pass, {} safe but uncomfortable, {} unsafe, {} error\n\
             safety        {} cases with an ego collision; zone entries {} (in bounds) / {} (out of bounds); soundness violations {} / {}\n\
             fallbacks     {} verified, {} unverified ({} cases)\n\
             other         {} actor–actor contacts, {} road departures, {} cases with a comfort breach ({} emergency fallbacks), {} with an actor out of its bounds, {} faults injected, {} overtakes\n",
            self.spec["name"].as_str().unwrap_or(""),
            t.cases,
            self.spec_cases,
            t.pass,
            t.uncomfortable,
            t.unsafe_cases,
            t.error,
            t.cases_with_ego_collision,
            t.zone_entries_in_bounds,
            t.zone_entries_out_of_bounds,
            t.soundness_violations_in_bounds,
            t.soundness_violations_out_of_bounds,
            t.fallbacks_verified,
            t.fallbacks_unverified,
            t.cases_with_unverified_fallback,
            t.actor_contacts,
            t.cases_with_road_departure,
            t.cases_with_limit_breach,
            t.emergency_fallbacks,
            t.cases_with_out_of_bounds_actor,
            t.faults_injected,
            t.overtakes
        )
    }
}

/// Every case result in `dir/cases`, sorted by index.
pub fn read_cases(dir: &Path) -> Result<Vec<CaseResult>> {
    let cases_dir = dir.join(CASES_DIR);
    let mut out = Vec::new();
    let entries = match std::fs::read_dir(&cases_dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(Error::io(&cases_dir, e)),
    };
    for entry in entries {
        let path = entry.map_err(|e| Error::io(&cases_dir, e))?.path();
        if path.extension().is_some_and(|x| x == "json") {
            out.push(read_case(&path)?);
        }
    }
    out.sort_by_key(|c| c.index);
    Ok(out)
}

pub fn read_case(path: &Path) -> Result<CaseResult> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_slice(&bytes)
        .map_err(|e| Error::recording(path, format!("not a case result: {e}")))
}

/// Writes `path` through a temporary name (removed on a failure).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::run_dir::write_atomic(path, bytes)
}

/// Writes `dir/sweep.json` and `dir/sweep.html` for `cases`.
pub fn write(
    dir: &Path,
    spec: &serde_json::Value,
    seed: u64,
    spec_cases: usize,
    cases: Vec<CaseResult>,
) -> Result<SweepJson> {
    let sweep = SweepJson {
        tool: "tvapf".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        spec: spec.clone(),
        seed,
        spec_cases,
        totals: Totals::of(&cases),
        cases,
    };
    let json = serde_json::to_vec_pretty(&sweep).expect("sweep serialises");
    write_atomic(&dir.join(SWEEP_FILE), &json)?;
    write_atomic(
        &dir.join(super::html::HTML_FILE),
        super::html::page(&sweep).as_bytes(),
    )?;
    Ok(sweep)
}

/// What a sweep folder says of its spec.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpecRecord {
    pub spec: serde_json::Value,
    pub seed: u64,
    pub spec_cases: usize,
}

pub fn read_spec_record(dir: &Path) -> Result<SpecRecord> {
    let path = dir.join(SPEC_FILE);
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    serde_json::from_slice(&bytes)
        .map_err(|e| Error::recording(&path, format!("not a sweep's spec record: {e}")))
}

/// `tvapf sweep merge`: the cases of every shard folder, joined into
/// `out` (cases copied, `sweep.json` and `sweep.html` written). The
/// shards must come from the same spec and share no case.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<SweepJson> {
    let first = dirs
        .first()
        .ok_or_else(|| Error::recording(out, "no shard folders to merge"))?;
    let record = read_spec_record(first)?;
    let mut cases: Vec<CaseResult> = Vec::new();
    for dir in dirs {
        let r = read_spec_record(dir)?;
        if r != record {
            return Err(Error::recording(
                dir.join(SPEC_FILE),
                format!("a different spec from {}'s", first.display()),
            ));
        }
        for c in read_cases(dir)? {
            if let Some(other) = cases.iter().find(|o| o.id == c.id) {
                return Err(Error::recording(
                    dir.join(CASES_DIR),
                    format!(
                        "case {} is in two shards (the other has it as index {})",
                        c.id, other.index
                    ),
                ));
            }
            cases.push(c);
        }
    }
    cases.sort_by_key(|c| c.index);
    let out_cases = out.join(CASES_DIR);
    std::fs::create_dir_all(&out_cases).map_err(|e| Error::io(&out_cases, e))?;
    for c in &cases {
        let json = serde_json::to_vec_pretty(c).expect("case serialises");
        write_atomic(&out_cases.join(format!("{}.json", c.id)), &json)?;
    }
    let rec = serde_json::to_vec_pretty(&record).expect("record serialises");
    write_atomic(&out.join(SPEC_FILE), &rec)?;
    write(out, &record.spec, record.seed, record.spec_cases, cases)
}
