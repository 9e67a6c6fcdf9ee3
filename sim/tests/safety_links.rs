//! Each link of the safety argument (README, "What is guaranteed") against
//! the scenario that would break it, physics in the loop:
//! 1. committed sets: the lead speeding up inside its band (to 10 m/s)
//!    and beyond it (12 m/s) mid-overtake (`sweeps/lead_speeds_up.toml`);
//! 2. sets sound on curves: `scenarios/curved_accelerating.toml`;
//! 3. sets that never invert: `scenarios/oncoming_above_class.toml`;
//! 4. the oncoming cars moved by tens to hundreds of metres at 150 and
//!    200 m sensor range (`sweeps/oncoming_grid.toml`), with phantoms;
//! 5. unseen traffic: a van before a curve hides the oncoming lane
//!    (`scenarios/van_on_curve.toml`);
//! 6. the worst case held only until the next instance (no parking):
//!    a slow lead that brakes at its limit once the ego has closed in, or
//!    switches between its limits (`sweeps/slow_lead.toml`);
//! 8. overtakes against phantoms with such a lead and a car coming from
//!    beyond the view (`sweeps/overtake_against_phantoms.toml`).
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
    // With phantoms nothing surprises the ego: no fallback at all, and
    // a metre or more to every actor.
    for c in safe_sweep_without_fallbacks("oncoming_grid", 40) {
        assert!(c["min_clearance_m"].as_f64().unwrap() >= 1.0, "{}", c["id"]);
    }
}

/// The cases of sweep `name`: `cases` of them, safe in total, and not one
/// fallback, verified or not.
fn safe_sweep_without_fallbacks(name: &str, cases: u64) -> Vec<serde_json::Value> {
    let (s, stdout) = sweep(name);
    assert_eq!(s["totals"]["cases"], cases);
    assert_safe_totals(&s["totals"], &stdout);
    let cases = s["cases"].as_array().unwrap().clone();
    for c in &cases {
        assert_eq!(c["fallbacks_verified"], 0, "{}: {stdout}", c["id"]);
        assert_eq!(c["fallbacks_unverified"], 0, "{}: {stdout}", c["id"]);
    }
    cases
}

/// One case of a shipped sweep, re-run: its audit.json and stdout.
fn sweep_case(name: &str, case: &str) -> (serde_json::Value, String) {
    let out = tmp(&format!("{name}-{case}"));
    let o = Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .arg("sweep")
        .arg(repo().join("sweeps").join(format!("{name}.toml")))
        .args(["--case", case, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    let a = json(&out.join("audit.json"));
    std::fs::remove_dir_all(&out).ok();
    (a, stdout)
}

/// 7. Without phantoms (the paper's reading), O2 first seen mid-overtake:
///    the fallbacks may not be verifiable, but they start where the ego
///    is (c0101 rear-ended L1 chasing a plan 48 m ahead of it), and the
///    controller follows a return to the lane within the yaw rate (c0108
///    left the road with the bound at 95 %).
#[test]
fn fallbacks_without_phantoms_neither_rear_end_the_lead_nor_leave_the_road() {
    for case in ["c0101", "c0108"] {
        let (a, stdout) = sweep_case("oncoming_grid_ranges", case);
        let audit = &a["audit"];
        assert_eq!(audit["collisions"]["contacts"], 0, "{case}: {stdout}");
        assert_eq!(audit["road"]["departure_steps"], 0, "{case}: {stdout}");
        assert_eq!(audit["safe"], true, "{case}: {stdout}");
    }
}

/// 8. Overtakes against phantoms: cases of `overtake_against_phantoms`
///    in which the ego overtakes a lead that switches between its limits
///    (c0091, c0112: with a car coming from 700–1500 m, first unseen) or
///    brakes at its limit once the ego is close (c0170). Each overtake
///    completes, safe, with no zone entry and every fallback verified.
#[test]
fn overtakes_against_phantoms_hold_an_adversarial_lead() {
    for case in ["c0091", "c0112", "c0170"] {
        let (a, stdout) = sweep_case("overtake_against_phantoms", case);
        let audit = &a["audit"];
        assert_eq!(a["passed"], serde_json::json!(["L1"]), "{case}: {stdout}");
        assert_eq!(audit["safe"], true, "{case}: {stdout}");
        assert_eq!(audit["collisions"]["contacts"], 0, "{case}: {stdout}");
        let ps = &audit["plan_safety"];
        assert_eq!(
            ps["zone_entries"].as_array().unwrap().len(),
            0,
            "{case}: {ps}"
        );
        assert_eq!(ps["fallbacks"], ps["fallbacks_verified"], "{case}: {ps}");
    }
}

/// A shipped scenario run with `extra` TOML appended (its URDF path made
/// absolute): the exit code and the audit.
fn run_shipped(name: &str, urdf: &str, extra: &str) -> (Option<i32>, serde_json::Value) {
    let out = tmp(&format!("{name}-{}", extra.len()));
    std::fs::create_dir_all(&out).unwrap();
    let src = std::fs::read_to_string(repo().join(format!("scenarios/{name}.toml"))).unwrap();
    let abs = repo().join(format!("vehicles/urdf/{urdf}"));
    let src = src.replace(&format!("../vehicles/urdf/{urdf}"), abs.to_str().unwrap());
    let file = out.join(format!("{name}.toml"));
    std::fs::write(&file, format!("{src}\n{extra}\n")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(out.join("run"))
        .output()
        .unwrap();
    let a = json(&out.join("run/audit.json"));
    std::fs::remove_dir_all(&out).ok();
    (o.status.code(), a)
}

/// `scenarios/van_on_curve.toml`, with `extra` TOML appended.
fn van_on_curve(extra: &str) -> (Option<i32>, serde_json::Value) {
    run_shipped("van_on_curve", "van.urdf", extra)
}

/// 5. Unseen traffic: a van before a curve hides the oncoming lane; O1
///    comes from beyond the edge of the ego's view.
#[test]
fn a_van_on_a_curve_keeps_the_ego_from_pulling_out_blind() {
    let (code, a) = van_on_curve("");
    let audit = &a["audit"];
    assert_eq!(code, Some(0), "{audit}");
    assert_eq!(audit["collisions"]["contacts"].as_u64(), Some(0));
    let ps = &audit["plan_safety"];
    assert_eq!(ps["fallbacks"], 0, "{ps}");
    assert_eq!(ps["zone_entries"].as_array().unwrap().len(), 0);
    let ph = &ps["phantoms"];
    assert!(ph["oncoming"].as_u64().unwrap() > 0, "{ph}");
    // The view of the oncoming lane ended short of the 400 m range.
    assert!(ph["min_oncoming_view_m"].as_f64().unwrap() < 250.0, "{ph}");
    // It did not pull out before O1 had passed it.
    let met = a["met"].as_array().unwrap();
    let o1 = met.iter().find(|m| m["actor"] == "O1").expect("met O1")["t_s"].as_f64();
    if let Some(left) = a["left_lane_s"].as_f64() {
        assert!(left > o1.unwrap(), "left at {left} s, O1 met at {o1:?}");
    }
    // The paper's literal reading (detected actors only) pulls out into
    // the stretch it cannot see, and the late O1 forces a fallback.
    let (_, blind) = van_on_curve("[planner.phantoms]\nenabled = false");
    let b = &blind["audit"];
    assert!(
        blind["left_lane_s"].as_f64().unwrap() < o1.unwrap(),
        "{blind}"
    );
    assert!(b["plan_safety"]["fallbacks"].as_u64().unwrap() >= 1, "{b}");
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

/// 6. No parking: held to the lead's worst case for 5 s only, the ego
///    closes in behind a slow lead; a lead that then brakes at its limit,
///    or switches between its limits at every instance, inside its bounds,
///    meets no contact and no fallback. Where the view allows it (a 3 m/s
///    lead, 400 m) the ego overtakes.
#[test]
fn a_slow_lead_is_closed_in_on_safely_and_overtaken_where_the_view_allows() {
    for c in safe_sweep_without_fallbacks("slow_lead", 24) {
        let id = &c["id"];
        // Comfortable too: the NMPC keeps to Table 1's yaw rate while
        // pulling out (a random lead's case went 14 % beyond it before).
        assert_eq!(c["verdict"], "pass", "{id}: {c}");
        assert_eq!(c["emergency_fallbacks"], 0, "{id}");
        let p = &c["params"];
        let (range, v) = (&p["sensor_range_m"], &p["actors.L1.speed_mps"]);
        let kind = &p["actors.L1.behaviour"]["kind"];
        // Closed in: within 50 m of the lead (parked, the ego stayed more
        // than 100 m behind it).
        assert!(c["min_clearance_m"].as_f64().unwrap() < 50.0, "{id}");
        if range == 400.0 && v == 3.0 && kind == "traffic" {
            assert_eq!(c["overtook"], true, "{id}");
        }
    }
}

/// 6. The same lead held to its worst case over the whole horizon (the
///    paper's reading) parks the ego ~100 m behind it for the whole run.
#[test]
fn the_paper_s_reading_parks_behind_a_slow_lead() {
    let (code, a) = run_shipped(
        "slow_lead",
        "sedan.urdf",
        "[planner]\nworst_case_window_s = 35.0",
    );
    assert_eq!(code, Some(0));
    assert!(a["left_lane_s"].is_null(), "{}", a["left_lane_s"]);
    let clearance = a["audit"]["collisions"]["min_clearance_m"]
        .as_f64()
        .unwrap();
    assert!(clearance > 80.0, "{clearance}");
}
