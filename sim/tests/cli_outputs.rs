//! `tvapf run`'s output folder under stress: SIGTERM closes the recording
//! and exits 143; a killed run's `.part` files do not block the folder; a
//! second run into a folder in use is refused without touching it, and one
//! after the first replaces its outputs; a failed `--live` bind changes
//! nothing; a scenario's name never writes outside `out/`; `tvapf report`
//! refuses files that are not a finished tvapf run's recording.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, Command, Output, Stdio};

use sim::record::read::Recording;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A fresh, empty folder for one test.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvapf-outputs-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// fig3_overtake shortened to `duration_s`, renamed `name`, in `dir`.
fn short_scenario(dir: &Path, name: &str, duration_s: f64) -> PathBuf {
    short_scenario_of("fig3_overtake", 40.0, dir, name, duration_s)
}

/// Shipped scenario `base` (of `full_s` seconds) cut to `duration_s`,
/// its vehicles' URDF paths made absolute.
fn short_scenario_of(base: &str, full_s: f64, dir: &Path, name: &str, duration_s: f64) -> PathBuf {
    let text = std::fs::read_to_string(repo().join(format!("scenarios/{base}.toml"))).unwrap();
    let text = text
        .replace(
            &format!("duration_s = {full_s:.1}"),
            &format!("duration_s = {duration_s:.1}"),
        )
        .replace(&format!("name = {base:?}"), &format!("name = {name:?}"))
        .replace(
            "\"../vehicles/",
            &format!("\"{}/vehicles/", repo().display()),
        );
    assert!(text.contains(&format!("duration_s = {duration_s:.1}")));
    let file = dir.join(format!("scenario-{}.toml", sim::run_dir::folder_name(name)));
    std::fs::write(&file, text).unwrap();
    file
}

fn tvapf(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tvapf"));
    c.args(args);
    c
}

fn run_into(scenario: &Path, out: &Path) -> Output {
    tvapf(&["run"])
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The full fig3_overtake (40 s) paced at `speed`, its stderr read up to
/// the line containing `until`.
fn paced_run(out: &Path, speed: f64, until: &str) -> (Child, BufReader<ChildStderr>) {
    let mut child = tvapf(&["run"])
        .arg(repo().join("scenarios/fig3_overtake.toml"))
        .arg("--out")
        .arg(out)
        .args([
            "--live",
            "--live-port",
            "0",
            "--live-speed",
            &speed.to_string(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while err.read_line(&mut line).unwrap() > 0 && !line.contains(until) {
        line.clear();
    }
    assert!(line.contains(until), "the run ended before {until:?}");
    (child, err)
}

fn signal(child: &Child, name: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn parts(dir: &Path) -> Vec<String> {
    names(dir)
        .into_iter()
        .filter(|n| n.ends_with(".part"))
        .collect()
}

fn outcome(dir: &Path) -> BTreeMap<String, String> {
    let rec = Recording::read(&dir.join("run.mcap")).unwrap();
    assert_eq!(rec.metadata["tvapf"]["tool"], "tvapf");
    rec.metadata["outcome"].clone()
}

#[test]
fn sigterm_closes_the_recording_and_exits_143() {
    let dir = tmp("sigterm");
    // A finished run first: the interrupted one must not leave its audit
    // and report beside the new recording.
    let o = run_into(&short_scenario(&dir, "earlier", 3.0), &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(dir.join("audit.json").exists() && dir.join("report.html").exists());

    let (mut child, mut err) = paced_run(&dir, 8.0, "10.0 s of");
    signal(&child, "TERM");
    let status = child.wait().unwrap();
    let mut rest = String::new();
    err.read_to_string(&mut rest).unwrap();
    assert_eq!(status.code(), Some(143), "{rest}");
    assert!(rest.contains("interrupted by SIGTERM"), "{rest}");
    let o = outcome(&dir);
    assert_eq!(o["status"], "interrupted");
    assert!(o["failures"].contains("SIGTERM"), "{o:?}");
    let simulated: f64 = o["simulated_s"].parse().unwrap();
    assert!((10.0..40.0).contains(&simulated), "{simulated}");
    assert_eq!(parts(&dir), Vec::<String>::new());
    assert!(!dir.join("audit.json").exists() && !dir.join("report.html").exists());

    // Its report is written, and says it is incomplete.
    let r = tvapf(&["report"]).arg(&dir).output().unwrap();
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("INTERRUPTED") && html.contains("Incomplete"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_killed_runs_part_files_do_not_block_the_folder() {
    let dir = tmp("stale");
    let (mut child, _err) = paced_run(&dir, 8.0, "10.0 s of");
    signal(&child, "KILL");
    child.wait().unwrap();
    assert_eq!(parts(&dir), ["run.mcap.part"]);
    // What a run killed while writing its audit or report would leave,
    // and a file of the user's that only looks like ours.
    for f in ["audit.json.part", "report.html.part", "notes.part"] {
        std::fs::write(dir.join(f), b"half").unwrap();
    }
    let r = tvapf(&["report"]).arg(&dir).output().unwrap();
    assert_eq!(r.status.code(), Some(2));
    assert!(
        stderr(&r).contains(
            "run.mcap.part is the recording of a run that is still running or was killed"
        ),
        "{}",
        stderr(&r)
    );

    let o = run_into(&short_scenario(&dir, "after", 3.0), &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for f in ["run.mcap.part", "audit.json.part", "report.html.part"] {
        assert!(
            stderr(&o).contains(&format!("removed {}", dir.join(f).display())),
            "{}",
            stderr(&o)
        );
    }
    assert_eq!(parts(&dir), ["notes.part"]);
    assert_eq!(outcome(&dir)["status"], "pass");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_folder_in_use_is_refused_untouched() {
    let dir = tmp("concurrent");
    let other = tmp("concurrent-input");
    let second_scenario = short_scenario(&other, "second", 3.0);
    // The first run is paced (40 s at 20x) and holds the folder meanwhile.
    let (mut first, mut err) = paced_run(&dir, 20.0, "10.0 s of");
    let before = names(&dir);
    assert_eq!(before, [".tvapf.lock", "run.mcap.part"]);
    let o = run_into(&second_scenario, &dir);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let msg = stderr(&o);
    assert!(
        msg.contains(&format!(
            "{}: in use by another tvapf run (pid {})",
            dir.display(),
            first.id()
        )),
        "{msg}"
    );
    assert_eq!(names(&dir), before);

    let status = first.wait().unwrap();
    let mut rest = String::new();
    err.read_to_string(&mut rest).unwrap();
    assert_eq!(status.code(), Some(0), "{rest}");
    assert_eq!(outcome(&dir)["status"], "pass");
    let audit: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("audit.json")).unwrap()).unwrap();
    assert_eq!(audit["scenario"], "fig3_overtake");
    assert!(dir.join("report.html").exists());
    assert_eq!(parts(&dir), Vec::<String>::new());
    std::fs::remove_dir_all(&dir).ok();
    std::fs::remove_dir_all(&other).ok();
}

#[test]
fn a_failed_live_bind_leaves_the_folder_as_it_was() {
    let dir = tmp("bind");
    let later = short_scenario(&dir, "later", 2.0);
    let o = run_into(&short_scenario(&dir, "earlier", 2.0), &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let before = names(&dir);
    let audit = std::fs::read(dir.join("audit.json")).unwrap();
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let o = tvapf(&["run"])
        .arg(&later)
        .arg("--out")
        .arg(&dir)
        .args(["--live", "--live-port", &port])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("live server"), "{}", stderr(&o));
    assert_eq!(names(&dir), before);
    assert_eq!(std::fs::read(dir.join("audit.json")).unwrap(), audit);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_later_run_replaces_the_outputs_of_an_earlier_one() {
    let dir = tmp("sequential");
    let first = short_scenario(&dir, "first", 3.0);
    let second = short_scenario(&dir, "second", 2.0);
    for (file, name, duration) in [(&first, "first", "3"), (&second, "second", "2")] {
        let o = run_into(file, &dir);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let rec = Recording::read(&dir.join("run.mcap")).unwrap();
        assert_eq!(rec.metadata["tvapf"]["scenario"], name);
        assert_eq!(rec.metadata["tvapf"]["duration_s"], duration);
        let audit: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("audit.json")).unwrap()).unwrap();
        assert_eq!(audit["scenario"], name);
        let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
        assert!(html.contains(&format!("tvapf run: {name}")));
        assert_eq!(parts(&dir), Vec::<String>::new());
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn scenario_names_never_write_outside_out() {
    let root = tmp("names");
    let cwd = root.join("a").join("b");
    std::fs::create_dir_all(&cwd).unwrap();
    let absolute = root.join("abs").display().to_string();
    for (name, folder) in [
        ("../../x", "x".to_string()),
        (absolute.as_str(), sim::run_dir::folder_name(&absolute)),
        ("", "unnamed".to_string()),
    ] {
        let file = short_scenario(&root, name, 2.0);
        let o = tvapf(&["run"])
            .arg(&file)
            .current_dir(&cwd)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{name:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("is not a plain folder name"),
            "{}",
            stderr(&o)
        );
        let out = cwd.join("out").join(&folder);
        assert!(
            out.join("run.mcap").exists(),
            "{name:?} → {}",
            out.display()
        );
    }
    assert!(!root.join("x").exists() && !root.join("abs").exists());
    assert!(!cwd.join("out").join("run.mcap").exists());
    let mut folders = names(&cwd.join("out"));
    folders.sort();
    let mut expect = vec![
        "x".to_string(),
        "unnamed".to_string(),
        sim::run_dir::folder_name(&absolute),
    ];
    expect.sort();
    assert_eq!(folders, expect);
    std::fs::remove_dir_all(&root).ok();
}

/// Metadata records: each a name and its key–value pairs.
type Records<'a> = &'a [(&'a str, &'a [(&'a str, &'a str)])];

/// A closed MCAP file with the given metadata records and one JSON message.
fn write_mcap(path: &Path, metadata: Records<'_>) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    for (name, pairs) in metadata {
        let metadata = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        w.write_metadata(&mcap::records::Metadata {
            name: name.to_string(),
            metadata,
        })
        .unwrap();
    }
    let ch = w
        .add_channel(0, "/chatter", "json", &BTreeMap::new())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: ch,
        sequence: 0,
        log_time: 0,
        publish_time: 0,
    };
    w.write_to_known_channel(&header, br#"{"data":"hello"}"#)
        .unwrap();
    w.finish().unwrap();
}

#[test]
fn report_refuses_what_is_not_a_finished_tvapf_run() {
    let cases: [(&str, Records<'_>, &str); 2] = [
        (
            "foreign",
            &[("ros", &[("distro", "jazzy")])],
            "run.mcap: not a tvapf recording (no `tvapf` metadata with tool = tvapf)",
        ),
        (
            "no-outcome",
            &[("tvapf", &[("tool", "tvapf"), ("scenario", "x")])],
            "run.mcap: recording has no outcome: the run crashed or is still running",
        ),
    ];
    for (name, metadata, message) in cases {
        let dir = tmp(name);
        write_mcap(&dir.join("run.mcap"), metadata);
        let o = tvapf(&["report"]).arg(&dir).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{name}");
        assert!(stderr(&o).contains(message), "{name}: {}", stderr(&o));
        assert_eq!(names(&dir), ["run.mcap"], "{name}: nothing written");
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// Where a corrupt recording goes wrong, as `tvapf report` says it.
fn report_of(dir: &Path, bytes: &[u8]) -> (Option<i32>, String) {
    std::fs::write(dir.join("run.mcap"), bytes).unwrap();
    let o = tvapf(&["report"]).arg(dir).output().unwrap();
    assert_eq!(names(dir), ["run.mcap"], "a corrupt file gets no report");
    (o.status.code(), stderr(&o).trim().to_string())
}

#[test]
fn report_says_what_is_wrong_with_a_corrupt_recording() {
    let dir = tmp("corrupt");
    let o = run_into(&short_scenario(&dir, "corrupt", 2.0), &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let good = std::fs::read(dir.join("run.mcap")).unwrap();
    let n = good.len();
    // The footer: opcode, length, summary start, summary offset start and
    // the summary CRC, then the end magic.
    let summary_start = u64::from_le_bytes(good[n - 28..n - 20].try_into().unwrap()) as usize;
    assert!(
        summary_start > n / 2 && summary_start < n - 37,
        "{summary_start} of {n}"
    );
    let flips = [
        ("start magic", 3),
        ("header record", 20),
        ("data, 1/4", n / 4),
        ("data, 1/2", n / 2),
        ("data, 3/4", 3 * summary_start / 4),
        ("data end CRC", summary_start - 2),
        ("summary", (summary_start + n) / 2),
        ("footer: summary start", n - 25),
        ("footer: summary CRC", n - 10),
        ("end magic", n - 4),
    ];
    let cuts = [4, 100, n / 2, summary_start, n - 1];
    let mut random = vec![0u8; 4096];
    let mut x = 0x2545_f491_4f6c_dd1d_u64;
    for b in &mut random {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        *b = (x >> 24) as u8;
    }
    let case_dir = tmp("corrupt-case");
    let mut table = vec![format!(
        "recording of {n} bytes, summary at byte {summary_start}"
    )];
    for (what, at) in flips {
        let mut bad = good.clone();
        bad[at] ^= 0x08;
        let (code, msg) = report_of(&case_dir, &bad);
        table.push(format!("flip byte {at} ({what}): exit {code:?}: {msg}"));
        assert_eq!(code, Some(2), "{what}: {msg}");
    }
    for at in cuts {
        let (code, msg) = report_of(&case_dir, &good[..at]);
        table.push(format!("cut at byte {at}: exit {code:?}: {msg}"));
        assert_eq!(code, Some(2), "cut at {at}: {msg}");
        assert!(msg.contains("truncated"), "cut at {at}: {msg}");
    }
    let (code, msg) = report_of(&case_dir, &random);
    table.push(format!("4096 random bytes: exit {code:?}: {msg}"));
    assert_eq!(code, Some(2), "{msg}");
    assert!(
        msg.ends_with("run.mcap: not an MCAP file: no MCAP magic at byte 0"),
        "{msg}"
    );
    // The intact file still reports.
    std::fs::write(case_dir.join("run.mcap"), &good).unwrap();
    let o = tvapf(&["report"]).arg(&case_dir).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    eprintln!("{}", table.join("\n"));
    for d in [dir, case_dir] {
        std::fs::remove_dir_all(d).ok();
    }
}

/// `--instances` writes each LTP instance of the run as a `tvapf plan`
/// file that replays it: solved cold, an instance whose plan did not come
/// from the previous plan gives the closed loop's maneuver, winner and
/// cost again. A later run without the flag removes the folder. (The
/// blocked lane's first 12 s: an overtake, a keep-lane on a new actor's
/// event and a periodic keep-lane are solved afresh.)
#[test]
fn every_instance_of_a_run_replays_with_tvapf_plan() {
    let dir = tmp("instances");
    let scenario = short_scenario_of("blocked_lane", 50.0, &dir, "instances", 12.0);
    let o = tvapf(&["run"])
        .arg(&scenario)
        .arg("--out")
        .arg(&dir)
        .arg("--instances")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rec = Recording::read(&dir.join("run.mcap")).unwrap();
    let recorded = rec.topic("/planner/instance");
    let files = names(&dir.join("instances"));
    assert_eq!(files.len(), recorded.len(), "{files:?}");
    let mut replayed = 0;
    for (file, r) in files.iter().zip(recorded) {
        let t = r.msg.num("t_s");
        assert!(file.starts_with(&format!("t{t:07.2}_")), "{file} at {t} s");
        let plan = tvapf(&["plan"])
            .arg(dir.join("instances").join(file))
            .output()
            .unwrap();
        assert_eq!(plan.status.code(), Some(0), "{file}: {}", stderr(&plan));
        let plan: serde_json::Value = serde_json::from_slice(&plan.stdout).unwrap();
        if r.msg.text("winner") == "previous_plan" {
            continue;
        }
        replayed += 1;
        assert_eq!(plan["maneuver"], r.msg.text("maneuver"), "{file}");
        assert_eq!(plan["winner"], r.msg.text("winner"), "{file}");
        let (cost, closed_loop) = (plan["cost"].as_f64().unwrap(), r.msg.num("cost"));
        assert!(
            (cost - closed_loop).abs() <= 1e-9 * closed_loop.abs().max(1.0),
            "{file}: {cost} against {closed_loop}"
        );
    }
    assert!(
        replayed >= 2,
        "{replayed} instances not from the previous plan"
    );
    let o = run_into(&scenario, &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!dir.join("instances").exists());
}
