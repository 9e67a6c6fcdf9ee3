//! `tvapf run` end to end: the paper's scenario passes its audit and leaves
//! its recording and report; an actor that breaks its declared bounds shows
//! up as soundness violations, in the audit and on `/audit/events`; bad
//! scenario files exit 2 naming the file and field.

use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvapf-run-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn paper_scenario_passes_and_writes_its_audit() {
    let out = tmp("paper");
    let o = Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .args(["run", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("verdict       PASS"), "{stdout}");
    let audit: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("audit.json")).unwrap()).unwrap();
    assert_eq!(audit["audit"]["pass"], true);
    assert!(audit["ltp"].as_array().unwrap().len() >= 12);
    assert!(!out.join("audit.json.part").exists());
    // The recording and the report beside it, both complete.
    for f in ["run.mcap", "report.html"] {
        assert!(out.join(f).exists(), "{f}");
        assert!(!out.join(format!("{f}.part")).exists(), "{f}.part");
        assert!(stdout.contains(f), "{stdout}");
    }
    // `tvapf report` rebuilds the same page from the recording.
    let first = std::fs::read_to_string(out.join("report.html")).unwrap();
    std::fs::remove_file(out.join("report.html")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .args(["report", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(
        std::fs::read_to_string(out.join("report.html")).unwrap(),
        first
    );
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn an_actor_beyond_its_declared_bounds_is_reported() {
    let dir = tmp("adversarial");
    let text = std::fs::read_to_string(repo().join("scenarios/paper_overtake.toml")).unwrap();
    // O1 suddenly accelerates at 2.5 m/s² to 12.5 m/s at 20 s: beyond
    // Table 1's 0.9 m/s² and the ±4 m/s envelope the planner assumes.
    let text = text
        .replace(
            "../vehicles",
            &repo().join("vehicles").display().to_string(),
        )
        .replace(
            "changes = [{ when_ego_within_m = 150.0, speed_mps = 10.0, accel_mps2 = 0.9 }]",
            "changes = [{ at_time_s = 20.0, speed_mps = 12.5, accel_mps2 = 2.5 }]",
        );
    let file = dir.join("adversarial.toml");
    std::fs::write(&file, text).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .args([
            "run",
            file.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    // The ego stays safe: the violations are O1's assumption violations,
    // not the planner's, and a note says so.
    assert_eq!(o.status.code(), Some(0), "{stdout}");
    assert!(
        stdout.contains("note:       actors outside their declared bounds: O1"),
        "{stdout}"
    );
    let audit: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("audit.json")).unwrap()).unwrap();
    let v = audit["audit"]["soundness"]["violations"]
        .as_array()
        .unwrap();
    // O1 first (what follows may break other predictions too), every one
    // by an actor outside its bounds.
    assert!(!v.is_empty() && v[0]["actor"] == "O1");
    assert_eq!(audit["audit"]["soundness"]["violations_in_bounds"], 0);
    assert!(v.iter().all(|x| x["in_bounds"] == false));
    assert_eq!(audit["audit"]["safe"], true);
    // The same findings on /audit/events, as they were made.
    let rec = sim::record::read::Recording::read(&dir.join("run.mcap")).unwrap();
    let events = rec.topic(sim::record::topics::EVENTS);
    let soundness: Vec<_> = events
        .iter()
        .filter(|e| e.msg.text("name") == "soundness")
        .collect();
    assert_eq!(soundness.len(), v.len());
    assert!(soundness.iter().all(|e| e.t_s > 20.0));
    assert_eq!(soundness[0].msg.text("file"), "O1");
    assert_ne!(rec.metadata["outcome"]["status"], "error");
    // The planner saw O1 leave the set it had committed to, and rebuilt it
    // from O1's state; the ego neither touched nor entered a zone.
    let a = &audit["audit"];
    let left = a["plan_safety"]["left_committed_sets"].as_array().unwrap();
    assert!(left.iter().any(|l| l["actor"] == "O1"), "{left:?}");
    assert_eq!(a["collisions"]["contacts"], 0);
    assert!(a["plan_safety"]["zone_entries"]
        .as_array()
        .unwrap()
        .iter()
        .all(|z| z["in_bounds"] == false));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_scenarios_exit_2() {
    let dir = tmp("bad");
    let text = std::fs::read_to_string(repo().join("scenarios/paper_overtake.toml")).unwrap();
    for (name, t, needle) in [
        (
            "unknown.toml",
            text.replace("sensor_range_m", "sensor_rnge_m"),
            "sensor_rnge_m",
        ),
        (
            "lane.toml",
            text.replacen("lane = 1", "lane = 7", 1),
            "lane",
        ),
    ] {
        let f = dir.join(name);
        std::fs::write(&f, t).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_tvapf"))
            .args(["run", f.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(name) && err.contains(needle), "{name}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
