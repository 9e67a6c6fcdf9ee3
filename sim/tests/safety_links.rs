//! Each link of the safety argument (README, "What is guaranteed") against
//! the scenario that would break it, physics in the loop:
//! 1. committed sets: the lead speeding up inside its band (to 10 m/s)
//!    and beyond it (12 m/s) mid-overtake (`sweeps/lead_speeds_up.toml`);
//! 2. sets sound on curves: `scenarios/curved_accelerating.toml`;
//! 3. sets that never invert: `scenarios/oncoming_above_class.toml`;
//! 4. the oncoming cars moved by tens to hundreds of metres at 150 and
//!    200 m sensor range (`sweeps/oncoming_grid.toml`).
//!
//! Each: no ego contact, no contact between actors, no zone entry and no
//! soundness violation by an actor within its declared bounds.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvapf-links-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Runs a shipped sweep; returns its sweep.json and stdout.
fn sweep(name: &str) -> (serde_json::Value, String) {
    let out = tmp(name);
    let o = Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .arg("sweep")
        .arg(repo().join("sweeps").join(format!("{name}.toml")))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = json(&out.join("sweep.json"));
    std::fs::remove_dir_all(&out).ok();
    (s, stdout)
}

fn assert_safe_totals(t: &serde_json::Value, what: &str) {
    for key in [
        "error",
        "unsafe_cases",
        "cases_with_ego_collision",
        "actor_contacts",
        "zone_entries_in_bounds",
        "soundness_violations_in_bounds",
        "cases_with_road_departure",
    ] {
        assert_eq!(t[key], 0, "{what}: {key}");
    }
}

#[test]
fn committed_sets_hold_a_lead_that_speeds_up_mid_overtake() {
    let (s, stdout) = sweep("lead_speeds_up");
    assert_safe_totals(&s["totals"], &stdout);
    for c in s["cases"].as_array().unwrap() {
        let to_12 = c["params"]["actors.L1.changes"][0]["speed_mps"] == 12.0;
        let out = c["out_of_bounds_actors"].as_array().unwrap();
        // Only the lead at 12 m/s leaves its band (±4 m/s about the 6 m/s
        // it is seen at), and only its sets are broken.
        assert_eq!(out.iter().any(|a| a == "L1"), to_12, "{}", c["id"]);
        if !to_12 {
            assert_eq!(c["soundness_violations_out_of_bounds"], 0, "{}", c["id"]);
        }
    }
}

#[test]
fn the_oncoming_grid_is_safe_at_150_and_200_m() {
    let (s, stdout) = sweep("oncoming_grid");
    assert_eq!(s["totals"]["cases"], 40);
    assert_safe_totals(&s["totals"], &stdout);
}

fn run(name: &str) -> serde_json::Value {
    let out = tmp(name);
    let o = Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .arg("run")
        .arg(repo().join("scenarios").join(format!("{name}.toml")))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let a = json(&out.join("audit.json"));
    std::fs::remove_dir_all(&out).ok();
    a
}

#[test]
fn sets_on_a_curve_hold_an_actor_accelerating_at_its_limit() {
    let a = run("curved_accelerating");
    let audit = &a["audit"];
    assert_eq!(audit["safe"], true);
    assert!(audit["soundness"]["checks"].as_u64().unwrap() > 500);
    assert_eq!(
        audit["soundness"]["violations"].as_array().unwrap().len(),
        0
    );
    assert_eq!(audit["actor_contacts"]["contacts"], 0);
    // O1 accelerated at its limit and stayed within its bounds.
    let o1 = &audit["actor_bounds"].as_array().unwrap()[1];
    assert_eq!(o1["id"], "O1");
    assert!(o1["out_of_bounds_s"].is_null(), "{o1}");
}

#[test]
fn an_actor_above_its_class_speed_is_flagged_and_kept_clear_of() {
    let a = run("oncoming_above_class");
    let audit = &a["audit"];
    assert_eq!(audit["safe"], true);
    assert_eq!(audit["collisions"]["contacts"], 0);
    assert_eq!(audit["soundness"]["violations_in_bounds"], 0);
    let o1 = &audit["actor_bounds"].as_array().unwrap()[1];
    assert!(
        o1["reason"].as_str().unwrap().contains("above its class"),
        "{o1}"
    );
}
