//! `tvapf sweep` end to end: a small sweep around the paper's scenario and
//! its verdicts; three shards merged give exactly the unsharded
//! `sweep.json` (wall times aside); `--resume` skips finished cases; a case
//! that times out or runs out of memory is an error case and the others go
//! on; `--case` re-runs one case with its recording.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvapf-sweep-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn tvapf(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .args(args)
        .output()
        .unwrap()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The file with every key that names a wall time dropped.
fn without_wall(v: &serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => m
            .iter()
            .filter(|(k, _)| !k.contains("wall"))
            .map(|(k, v)| (k.clone(), without_wall(v)))
            .collect(),
        serde_json::Value::Array(a) => a.iter().map(without_wall).collect(),
        _ => v.clone(),
    }
}

/// A spec over the paper's scenario, shortened, written into `dir`.
fn spec(dir: &Path, extra: &str) -> PathBuf {
    let base = repo().join("scenarios/paper_overtake.toml");
    let text = format!(
        "name = \"t\"\nbase = \"{}\"\nseed = 3\ncases = 2\n{extra}\n[set]\nduration_s = 12.0\n[grid]\n\"actors.O1.s\" = [480.0, 560.0]\n\"actors.L1.behaviour\" = [{{ kind = \"traffic\" }}, {{ kind = \"adversarial\" }}]\n[sample]\nsensor_range_m = {{ range = [150.0, 300.0] }}\n",
        base.display()
    );
    let path = dir.join("spec.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn the_smoke_sweep_runs_and_its_verdicts_hold() {
    let out = tmp("smoke");
    let o = tvapf(&[
        "sweep",
        repo().join("sweeps/smoke.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = json(&out.join("sweep.json"));
    let t = &s["totals"];
    assert_eq!(t["cases"], 20);
    assert_eq!(t["error"], 0, "{stdout}");
    // No collisions and no planner failure against in-bound actors; the
    // adversarial lead makes some runs brake hard (fallbacks), which the
    // audit counts.
    assert_eq!(t["cases_with_ego_collision"], 0, "{stdout}");
    assert_eq!(t["zone_entries_in_bounds"], 0, "{stdout}");
    assert_eq!(t["soundness_violations_in_bounds"], 0, "{stdout}");
    assert_eq!(t["actor_contacts"], 0, "{stdout}");
    assert!(t["pass"].as_u64().unwrap() >= 10, "{stdout}");
    assert!(out.join("sweep.html").exists());
    let html = std::fs::read_to_string(out.join("sweep.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("Minimum clearance"));
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn three_shards_merge_into_the_unsharded_sweep() {
    let dir = tmp("shards");
    let spec = spec(&dir, "");
    let spec = spec.to_str().unwrap();
    let whole = dir.join("whole");
    assert!(tvapf(&["sweep", spec, "--out", whole.to_str().unwrap()])
        .status
        .success());
    let mut shards = Vec::new();
    for i in 0..3 {
        let d = dir.join(format!("shard-{i}"));
        let o = tvapf(&[
            "sweep",
            spec,
            "--out",
            d.to_str().unwrap(),
            "--shard",
            &format!("{i}/3"),
            "--jobs",
            "1",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        shards.push(d.to_str().unwrap().to_string());
    }
    let merged = dir.join("merged");
    let mut args = vec!["sweep", "merge"];
    args.extend(shards.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap()]);
    let o = tvapf(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (
        json(&whole.join("sweep.json")),
        json(&merged.join("sweep.json")),
    );
    assert_eq!(a["cases"].as_array().unwrap().len(), 8);
    assert_eq!(without_wall(&a), without_wall(&b));
    // The same shard twice: a case in two shards is refused.
    let o = tvapf(&[
        "sweep",
        "merge",
        &shards[0],
        &shards[0],
        "--out",
        dir.join("dup").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("two shards"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn resume_skips_finished_cases_and_a_case_rerun_has_its_recording() {
    let dir = tmp("resume");
    let spec = spec(&dir, "");
    let spec = spec.to_str().unwrap();
    let out = dir.join("out");
    let o = tvapf(&[
        "sweep",
        spec,
        "--out",
        out.to_str().unwrap(),
        "--shard",
        "0/2",
    ]);
    assert!(o.status.success());
    let first = std::fs::metadata(out.join("cases/c0000.json"))
        .unwrap()
        .modified()
        .unwrap();
    let o = tvapf(&["sweep", spec, "--out", out.to_str().unwrap(), "--resume"]);
    assert!(o.status.success());
    assert_eq!(json(&out.join("sweep.json"))["totals"]["cases"], 8);
    let again = std::fs::metadata(out.join("cases/c0000.json"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(first, again, "a finished case was run again");
    // One case again, with its full outputs.
    let one = dir.join("one");
    let o = tvapf(&[
        "sweep",
        spec,
        "--case",
        "c0003",
        "--out",
        one.to_str().unwrap(),
    ]);
    assert!(
        o.status.code().is_some_and(|c| c <= 1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for f in ["scenario.toml", "audit.json", "run.mcap", "report.html"] {
        assert!(one.join(f).exists(), "{f}");
    }
    // Its verdict is the sweep's.
    let case = json(&out.join("cases/c0003.json"));
    let audit = json(&one.join("audit.json"));
    assert_eq!(case["verdict"] == "pass", audit["audit"]["pass"] == true);
    let o = tvapf(&[
        "sweep",
        spec,
        "--case",
        "c9999",
        "--out",
        one.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn cases_past_their_time_or_memory_limit_are_errors() {
    let dir = tmp("limits");
    for (extra, needle) in [
        // 1 ms: shorter than a worker's start-up, so no case can finish
        // within it (with 50 ms, a 12 s case of a fast build did).
        ("case_timeout_s = 0.001", "timed out"),
        ("case_memory_mb = 1", "out of memory"),
    ] {
        let spec = spec(&dir, extra);
        let out = dir.join(needle.replace(' ', "_"));
        let o = tvapf(&[
            "sweep",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = json(&out.join("sweep.json"));
        assert_eq!(s["totals"]["error"], 8, "{needle}");
        let cause = s["cases"][0]["cause"].as_str().unwrap().to_string();
        assert!(cause.contains(needle), "{cause}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_specs_exit_2_naming_the_field() {
    let dir = tmp("bad");
    let good = std::fs::read_to_string(spec(&dir, "")).unwrap();
    for (from, to, needle) in [
        ("cases = 2", "casez = 2", "casez"),
        ("\"actors.O1.s\"", "\"actors.X9.s\"", "no actor \"X9\""),
        (
            "range = [150.0, 300.0]",
            "range = [300.0, 150.0]",
            "sample.sensor_range_m",
        ),
        ("duration_s = 12.0", "duration_s = -1.0", "duration_s"),
    ] {
        let f = dir.join("bad.toml");
        std::fs::write(&f, good.replace(from, to)).unwrap();
        let o = tvapf(&[
            "sweep",
            f.to_str().unwrap(),
            "--out",
            dir.join("o").to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{from}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{from}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The worker processes whose command line names `dir`.
fn workers_in(dir: &Path) -> Vec<u32> {
    let needle = dir.to_str().unwrap();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|c| {
                let c = String::from_utf8_lossy(&c).replace('\0', " ");
                c.contains(needle) && c.contains("--worker")
            })
        })
        .collect()
}

#[test]
fn sigterm_stops_a_sweep_and_its_workers_and_resume_finishes_it() {
    let dir = tmp("sigterm");
    let spec = spec(&dir, "");
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .args([
            "sweep",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--jobs", "1"])
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while !out.join("cases/c0000.json").exists() {
        assert!(std::time::Instant::now() < deadline, "no case finished");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(err.contains("interrupted by SIGTERM after"), "{err}");
    assert!(workers_in(&out).is_empty(), "workers left running");
    let done: Vec<serde_json::Value> = std::fs::read_dir(out.join("cases"))
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            (p.extension()? == "json").then(|| json(&p))
        })
        .collect();
    assert!(!done.is_empty() && done.len() < 8, "{} cases", done.len());
    assert!(done.iter().all(|c| c["verdict"] != "error"), "{done:?}");
    let o = tvapf(&[
        "sweep",
        spec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--resume",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let all = json(&out.join("sweep.json"));
    assert_eq!(all["totals"]["cases"], 8);
    assert_eq!(all["totals"]["error"], 0, "{all}");
    std::fs::remove_dir_all(&dir).ok();
}
