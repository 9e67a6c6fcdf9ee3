//! A sweep spec (TOML): a base scenario, the parameters to vary, and how.
//!
//! ```toml
//! name = "overtake_adversarial"
//! base = "../scenarios/paper_overtake.toml"   # relative to the spec
//! seed = 2026
//! cases = 10            # cases per grid point (the total without a grid)
//! [set]                 # the same for every case
//! "planner.threads" = 1
//! [grid]                # every combination, in this order
//! "actors.O1.s" = [450.0, 510.0]
//! [sample]              # drawn per case from its own seed
//! "actors.O2.s" = { range = [800.0, 1100.0] }
//! "actors.L1.behaviour" = { values = [{ kind = "traffic" }, { kind = "adversarial" }] }
//! ```
//!
//! A key is a path into the scenario file: a top-level field
//! (`sensor_range_m`), a field of a section (`rates.ltp_period_s`,
//! `planner.envelope_speed_dev_mps`, `faults.ltp_fail_rate`), a field of
//! the actor with that id (`actors.L1.speed_mps`, `actors.L1.idm.min_gap_m`;
//! `actors.O2.present = false` removes it), `road` (a whole `[road]`
//! table), or `v2x` (`broadcasts_intent` of every actor). Each case is the
//! base scenario with its values set, checked like any scenario file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::Error;
use crate::rng::Rng;

/// How a sampled parameter is drawn.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Dist {
    /// Uniform in [lo, hi].
    Range([f64; 2]),
    /// One of these, uniformly.
    Values(Vec<toml::Value>),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    name: String,
    base: PathBuf,
    #[serde(default)]
    seed: u64,
    #[serde(default = "one")]
    cases: usize,
    #[serde(default)]
    set: toml::Table,
    #[serde(default)]
    grid: toml::Table,
    #[serde(default)]
    sample: BTreeMap<String, Dist>,
    /// Wall-clock limit of one case [s].
    #[serde(default = "default_timeout_s")]
    case_timeout_s: f64,
    /// Memory limit of one case [MB].
    #[serde(default = "default_memory_mb")]
    case_memory_mb: u64,
}

fn one() -> usize {
    1
}

fn default_timeout_s() -> f64 {
    600.0
}

fn default_memory_mb() -> u64 {
    4096
}

/// A parsed sweep spec.
#[derive(Debug, Clone)]
pub struct Spec {
    pub name: String,
    /// The spec file.
    pub path: PathBuf,
    /// The base scenario file and its text.
    pub base: PathBuf,
    pub base_text: String,
    pub seed: u64,
    /// Cases per grid point.
    pub cases: usize,
    pub set: Vec<(String, toml::Value)>,
    pub grid: Vec<(String, Vec<toml::Value>)>,
    pub sample: Vec<(String, Dist)>,
    pub case_timeout_s: f64,
    pub case_memory_mb: u64,
    /// The spec as written, for `sweep.json`.
    pub json: serde_json::Value,
}

/// One case: its index, stable id, the values it sets and its seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub index: usize,
    pub id: String,
    pub params: Vec<(String, toml::Value)>,
    /// The case's scenario seed.
    pub seed: u64,
}

fn spec_err(path: &Path, field: &str, message: impl Into<String>) -> Error {
    Error::Scenario {
        path: path.to_path_buf(),
        line: None,
        field: field.to_string(),
        message: message.into(),
    }
}

impl Spec {
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let f: SpecFile = toml::from_str(&text).map_err(|e| Error::Scenario {
            path: path.to_path_buf(),
            line: e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1),
            field: String::new(),
            message: e.message().trim_end().to_string(),
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let base = dir.join(&f.base);
        let base_text = std::fs::read_to_string(&base).map_err(|e| Error::io(&base, e))?;
        if f.cases == 0 {
            return Err(spec_err(path, "cases", "must be at least 1"));
        }
        if !(f.case_timeout_s.is_finite() && f.case_timeout_s > 0.0) {
            return Err(spec_err(path, "case_timeout_s", "must be positive"));
        }
        let mut grid = Vec::new();
        for (k, v) in &f.grid {
            match v.as_array() {
                Some(a) if !a.is_empty() => grid.push((k.clone(), a.clone())),
                _ => {
                    return Err(spec_err(
                        path,
                        &format!("grid.{k}"),
                        "must be a non-empty list",
                    ))
                }
            }
        }
        for (k, d) in &f.sample {
            let ok = match d {
                Dist::Range([lo, hi]) => lo.is_finite() && hi.is_finite() && lo <= hi,
                Dist::Values(v) => !v.is_empty(),
            };
            if !ok {
                return Err(spec_err(
                    path,
                    &format!("sample.{k}"),
                    "an empty list or a range with lo > hi",
                ));
            }
        }
        let json = serde_json::json!({
            "name": f.name,
            "base": f.base,
            "seed": f.seed,
            "cases": f.cases,
            "set": f.set,
            "grid": f.grid,
            "sample": f.sample,
        });
        let spec = Self {
            name: f.name,
            path: path.to_path_buf(),
            base,
            base_text,
            seed: f.seed,
            cases: f.cases,
            set: f.set.into_iter().collect(),
            grid,
            sample: f.sample.into_iter().collect(),
            case_timeout_s: f.case_timeout_s,
            case_memory_mb: f.case_memory_mb,
            json,
        };
        // A bad key or value shows in the first case: refuse the spec then;
        // a value that only some cases draw makes those cases errors.
        if let Some(c) = spec.all_cases().first() {
            super::scenario(&spec, c)?;
        }
        Ok(spec)
    }

    /// How many cases the spec has.
    pub fn total(&self) -> usize {
        self.grid.iter().map(|(_, v)| v.len()).product::<usize>() * self.cases
    }

    /// Every case, in index order.
    pub fn all_cases(&self) -> Vec<Case> {
        (0..self.total()).map(|i| self.case(i)).collect()
    }

    /// The id of case `index`: zero-padded so ids sort like indices.
    pub fn id(&self, index: usize) -> String {
        let width = self.total().saturating_sub(1).to_string().len().max(4);
        format!("c{index:0width$}")
    }

    /// The case with this id.
    pub fn case_by_id(&self, id: &str) -> Option<Case> {
        let index: usize = id.strip_prefix('c')?.parse().ok()?;
        (index < self.total() && self.id(index) == id).then(|| self.case(index))
    }

    /// Case `index`: its grid point, then its draws.
    pub fn case(&self, index: usize) -> Case {
        let seed = Rng::stream(self.seed, &format!("case {index}")).next_u64();
        let mut params = Vec::new();
        let mut point = index / self.cases;
        for (k, values) in self.grid.iter().rev() {
            params.push((k.clone(), values[point % values.len()].clone()));
            point /= values.len();
        }
        params.reverse();
        let mut rng = Rng::stream(seed, "parameters");
        for (k, d) in &self.sample {
            let v = match d {
                Dist::Range([lo, hi]) => toml::Value::Float(round(rng.uniform(*lo, *hi))),
                Dist::Values(v) => v[rng.index(v.len())].clone(),
            };
            params.push((k.clone(), v));
        }
        Case {
            index,
            id: self.id(index),
            params,
            seed,
        }
    }

    /// The case's scenario file: the base with the spec's `set` and the
    /// case's values, its paths made absolute, named `<spec>-<id>`.
    pub fn scenario_text(&self, case: &Case) -> Result<String, Error> {
        let err = |field: &str, m: String| spec_err(&self.path, field, m);
        let mut doc: toml::Table = toml::from_str(&self.base_text)
            .map_err(|e| spec_err(&self.base, "", e.message().to_string()))?;
        absolutize(&mut doc, self.base.parent().unwrap_or(Path::new(".")));
        doc.insert(
            "planner".into(),
            doc.get("planner")
                .cloned()
                .unwrap_or_else(|| toml::Value::Table(Default::default())),
        );
        if let Some(t) = doc.get_mut("planner").and_then(|p| p.as_table_mut()) {
            // One planner thread a case: the sweep runs cases in parallel.
            t.entry("threads").or_insert(toml::Value::Integer(1));
        }
        let spec_dir = self.path.parent().unwrap_or(Path::new("."));
        // Actors are removed last, so the values set on them don't fail.
        let (removals, values): (Vec<_>, Vec<_>) = self
            .set
            .iter()
            .chain(&case.params)
            .partition(|(k, _)| k.ends_with(".present"));
        for (k, v) in values.into_iter().chain(removals) {
            set(&mut doc, k, v.clone(), spec_dir).map_err(|m| err(k, m))?;
        }
        doc.insert("name".into(), format!("{}-{}", self.name, case.id).into());
        doc.insert(
            "seed".into(),
            toml::Value::Integer(case.seed as i64 & i64::MAX),
        );
        toml::to_string(&doc).map_err(|e| err("", e.to_string()))
    }
}

/// A drawn number, rounded to 1e-6 so it prints and reads back exactly.
fn round(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// `p` made absolute (against the working folder), as text.
fn absolute(p: &Path) -> String {
    std::path::absolute(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

/// Makes the scenario's file paths (URDFs, an OpenDRIVE road) absolute.
fn absolutize(doc: &mut toml::Table, dir: &Path) {
    let fix = |t: &mut toml::Table, key: &str| {
        if let Some(toml::Value::String(p)) = t.get(key) {
            let abs = absolute(&dir.join(p));
            t.insert(key.into(), abs.into());
        }
    };
    if let Some(t) = doc.get_mut("road").and_then(|v| v.as_table_mut()) {
        fix(t, "opendrive");
    }
    if let Some(t) = doc.get_mut("ego").and_then(|v| v.as_table_mut()) {
        fix(t, "urdf");
    }
    if let Some(a) = doc.get_mut("actors").and_then(|v| v.as_array_mut()) {
        for t in a.iter_mut().filter_map(|v| v.as_table_mut()) {
            fix(t, "urdf");
        }
    }
}

/// Sets `path` to `value` in the scenario document.
fn set(
    doc: &mut toml::Table,
    path: &str,
    value: toml::Value,
    spec_dir: &Path,
) -> Result<(), String> {
    let parts: Vec<&str> = path.split('.').collect();
    match parts.as_slice() {
        ["v2x"] => {
            let on = value.as_bool().ok_or("v2x: true or false")?;
            for a in actors(doc)? {
                a.insert("broadcasts_intent".into(), on.into());
            }
            Ok(())
        }
        ["road"] => {
            let mut t = value
                .as_table()
                .cloned()
                .ok_or("road: a table ({ builtin = ... } or { opendrive = ... })")?;
            if let Some(toml::Value::String(p)) = t.get("opendrive") {
                let abs = absolute(&spec_dir.join(p));
                t.insert("opendrive".into(), abs.into());
            }
            doc.insert("road".into(), toml::Value::Table(t));
            Ok(())
        }
        ["actors", id, "present"] => {
            if value.as_bool().ok_or("present: true or false")? {
                return Ok(());
            }
            let list = doc
                .get_mut("actors")
                .and_then(|v| v.as_array_mut())
                .ok_or("no actors")?;
            let before = list.len();
            list.retain(|a| a.get("id").and_then(|i| i.as_str()) != Some(id));
            if list.len() == before {
                return Err(format!("no actor \"{id}\""));
            }
            Ok(())
        }
        ["actors", id, rest @ ..] if !rest.is_empty() => {
            let actor = actors(doc)?
                .into_iter()
                .find(|a| a.get("id").and_then(|i| i.as_str()) == Some(id))
                .ok_or_else(|| format!("no actor \"{id}\""))?;
            set_in(actor, rest, value)
        }
        _ => set_in(doc, &parts, value),
    }
}

fn actors(doc: &mut toml::Table) -> Result<Vec<&mut toml::Table>, String> {
    Ok(doc
        .get_mut("actors")
        .and_then(|v| v.as_array_mut())
        .ok_or("the scenario has no actors")?
        .iter_mut()
        .filter_map(|v| v.as_table_mut())
        .collect())
}

/// Sets a dotted path inside a table, creating the tables on the way.
fn set_in(t: &mut toml::Table, parts: &[&str], value: toml::Value) -> Result<(), String> {
    let (last, head) = parts.split_last().ok_or("an empty key")?;
    let mut cur = t;
    for p in head {
        cur = cur
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()))
            .as_table_mut()
            .ok_or_else(|| format!("{p} is not a table"))?;
    }
    cur.insert(last.to_string(), value);
    Ok(())
}
