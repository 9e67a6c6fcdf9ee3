//! `tvapf plan` end to end on the shipped instances, and on bad ones.

use std::path::PathBuf;
use std::process::{Command, Output};

fn tvapf(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .args(args)
        .output()
        .expect("tvapf runs")
}

fn instance(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/instances")
        .join(name)
        .display()
        .to_string()
}

fn plan_with(args: &[&str], name: &str) -> serde_json::Value {
    let file = instance(name);
    let out = tvapf(&[args, &[file.as_str()]].concat());
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}

fn plan(name: &str) -> serde_json::Value {
    plan_with(&["plan"], name)
}

#[test]
fn the_exhaustive_mode_lists_its_candidates_and_is_never_dearer() {
    // The oracle's guesses include the fast planner's, so it is never
    // dearer.
    let name = "paper_lead_only.json";
    let fast = plan(name);
    let oracle = plan_with(&["plan", "--exhaustive"], name);
    assert_eq!(oracle["maneuver"], "overtake");
    let cost = |v: &serde_json::Value| v["cost"].as_f64().unwrap();
    assert!(
        cost(&oracle) <= cost(&fast) + 1e-9,
        "{} > {}",
        cost(&oracle),
        cost(&fast)
    );
    let candidates = oracle["candidates"].as_array().unwrap();
    assert!(candidates.len() > 30, "{}", candidates.len());
    assert!(candidates
        .iter()
        .any(|c| c["guess"].get("script").is_some() && c["maneuver"] == "follow"));
    assert!(candidates.iter().any(|c| c["guess"]["fast"] == "overtake"));
    // The winning guess names a candidate with the plan's cost.
    let won = &oracle["winning_guess"];
    assert!(candidates
        .iter()
        .any(|c| &c["guess"] == won && (cost(c) - cost(&oracle)).abs() < 1e-9));
    assert!(fast.get("candidates").is_none() && fast.get("winning_guess").is_none());
    // With nothing feasible, there is no winning guess and the plan is the
    // same checked fallback.
    let stuck = plan_with(&["plan", "--exhaustive"], "paper_fallback.json");
    assert_eq!(stuck["status"], "fallback");
    assert!(stuck["winning_guess"].is_null());
    assert!(!stuck["candidates"].as_array().unwrap().is_empty());
}

#[test]
fn shipped_instances_plan_with_the_expected_decisions() {
    for (name, maneuver) in [
        ("paper_free_road.json", "keep_lane"),
        ("paper_lead_only.json", "overtake"),
        ("paper_lead_and_oncoming.json", "follow"),
        ("paper_mid_overtake.json", "return"),
        ("fig3_overtake.json", "overtake"),
        ("v2x_lead.json", "overtake"),
    ] {
        let v = plan(name);
        assert_eq!(v["maneuver"], maneuver, "{name}");
        assert!(
            ["converged", "feasible_not_converged"].contains(&v["status"].as_str().unwrap()),
            "{name}: {}",
            v["status"]
        );
        assert!(v["max_violation"].as_f64().unwrap() < 1e-3, "{name}");
        let rows = v["trajectory"].as_array().unwrap();
        assert_eq!(rows.len(), 71, "{name}");
        assert_eq!(rows[0].as_array().unwrap().len(), 7);
        for h in v["hypotheses"].as_array().unwrap() {
            assert!(h["time_s"].as_f64().unwrap() > 0.0);
        }
        assert!(v["time_s"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn bad_instances_exit_2_naming_the_file_and_field() {
    let dir = std::env::temp_dir().join(format!("tvapf-plan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sedan = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../vehicles/urdf/sedan.urdf");
    let good = std::fs::read_to_string(instance("paper_lead_only.json"))
        .unwrap()
        .replace("../../vehicles/urdf/sedan.urdf", sedan.to_str().unwrap());
    let cases = [
        (
            "unknown.json",
            good.replacen("\"actors\"", "\"actorz\"", 1),
            "actorz",
        ),
        (
            "off_road.json",
            good.replacen(
                "\"d\": -2.0,\n      \"speed_mps\"",
                "\"d\": 40.0,\n      \"speed_mps\"",
                1,
            ),
            "actors[0]",
        ),
        (
            "config.json",
            good.replacen("\"actors\"", "\"config\": {\"c\": 3},\n  \"actors\"", 1),
            "config",
        ),
        (
            "truncated.json",
            good[..good.len() / 2].to_string(),
            "truncated.json",
        ),
        (
            "urdf.json",
            good.replacen("sedan.urdf", "missing.urdf", 1),
            "ego.urdf",
        ),
        // Issue 13's accepted-but-wrong instances.
        ("ego_v_neg.json", good.replacen("\"v\": 8.33", "\"v\": -5.0", 1), "ego.v"),
        ("ego_v_huge.json", good.replacen("\"v\": 8.33", "\"v\": 1e6", 1), "ego.v"),
        ("ego_d.json", good.replacen("\"d\": -2.0", "\"d\": 50.0", 1), "ego.d"),
        (
            "actor_s.json",
            good.replacen("\"s\": 160.0", "\"s\": 9000.0", 1),
            "actors[0] (\"L1\").s",
        ),
        (
            "last_input.json",
            good.replacen("0.0,\n      0.0\n    ]", "1e9,\n      -1e9\n    ]", 1),
            "ego.last_input",
        ),
        (
            "limits.json",
            good.replacen(
                "\"width_m\": 1.8",
                "\"width_m\": 1.8, \"limits\": {\"speed_min_mps\": 20.0, \"speed_max_mps\": -5.0, \"accel_min_mps2\": -0.9, \"accel_max_mps2\": 0.9}",
                1,
            ),
            "limits",
        ),
        (
            "limits_unknown.json",
            good.replacen(
                "\"width_m\": 1.8",
                "\"width_m\": 1.8, \"limits\": {\"speed_min_mps\": 0.0, \"speed_max_mps\": 12.5, \"accel_min_mps2\": -0.9, \"accel_max_mps2\": 0.9, \"jerk\": 1.0}",
                1,
            ),
            "jerk",
        ),
    ];
    for (file, text, needle) in cases {
        let path = dir.join(file);
        std::fs::write(&path, text).unwrap();
        let out = tvapf(&["plan", path.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{file}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(file) && err.contains(needle), "{file}: {err}");
        assert!(out.stdout.is_empty());
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// With the lead alongside and an oncoming car 50 m ahead no hypothesis is
/// feasible: the plan is the fallback, every candidate checked over its
/// whole duration and reported, and none claimed safe when none is.
#[test]
fn an_instance_with_no_feasible_hypothesis_gets_a_checked_fallback() {
    let v = plan("paper_fallback.json");
    assert_eq!(v["status"], "fallback");
    assert_eq!(v["maneuver"], "stop");
    let fb = &v["fallback"];
    let candidates = fb["candidates"].as_array().expect("candidates");
    assert!(candidates.len() >= 6, "{fb}");
    let chosen = candidates
        .iter()
        .find(|c| c["name"] == fb["chosen"])
        .expect("the chosen one is among them");
    assert_eq!(fb["verified"], false, "an oncoming car 50 m ahead: {fb}");
    assert_eq!(v["fallback_verified"], false);
    // Unverified: the one of largest clearance.
    let best = candidates
        .iter()
        .map(|c| c["min_clearance_m"].as_f64().unwrap())
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(chosen["min_clearance_m"].as_f64().unwrap(), best);
}

/// A phantom (`planner::phantoms`) is an actor of an instance like any
/// other (`"phantom": true`): its zone fills the oncoming lane beyond O1,
/// and the plan keeps to its own lane wherever the phantom may be.
#[test]
fn an_instance_with_a_phantom_plans_clear_of_its_zone() {
    let v = plan("paper_phantom.json");
    assert_eq!(v["status"], "converged", "{v}");
    // Trajectory rows: [t, s, d, ψ, ν, a, ω].
    for row in v["trajectory"].as_array().expect("trajectory") {
        let (s, d) = (row[1].as_f64().unwrap(), row[2].as_f64().unwrap());
        assert!(d < 0.0, "in the oncoming lane at s = {s}: {d}");
    }
}
