//! The recording end to end: a closed-loop run writes an MCAP file that
//! reads back with the `mcap` crate with the expected channels, schemas and
//! message counts, whose decoded messages match the run; the report is
//! rebuilt from it alone; a run stopped early still leaves a closed file.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use sim::record::read::Recording;
use sim::record::{topics, Recorder, MCAP_FILE};
use sim::scenario::Scenario;

fn scenario(name: &str) -> (Scenario, PathBuf) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    (Scenario::load(&path).unwrap(), path)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tvapf-rec-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn snake(v: impl serde::Serialize) -> String {
    serde_json::to_value(v)
        .unwrap()
        .as_str()
        .unwrap()
        .to_string()
}

fn raw_summary(path: &Path) -> mcap::Summary {
    let bytes = std::fs::read(path).unwrap();
    mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section")
}

#[test]
fn the_recording_reads_back_and_matches_the_run() {
    let (mut sc, path) = scenario("fig3_overtake");
    sc.duration_s = 12.0;
    let dir = tmp("fig3");
    let stop = Arc::new(AtomicBool::new(false));
    let mut rec = Recorder::create(&dir, &sc, Some(&path), None, stop).unwrap();
    let loaded = sim::closed_loop::Loaded::new(&sc).unwrap();
    let summary = sim::closed_loop::run_observed(&loaded, false, &mut rec).unwrap();
    let file = rec.finish().unwrap();
    assert_eq!(file, dir.join(MCAP_FILE));
    assert!(!dir.join(format!("{MCAP_FILE}.part")).exists());

    // The header names the writing library (the SDK sets it); tvapf's own
    // version is in the `tvapf` metadata record.
    let bytes = std::fs::read(&file).unwrap();
    match mcap::read::LinearReader::new(&bytes).unwrap().next() {
        Some(Ok(mcap::records::Record::Header(h))) => {
            assert!(h.library.starts_with("foxglove-sdk"), "{}", h.library)
        }
        other => panic!("the first record is not a header: {other:?}"),
    }
    sim::record::integrity::check(&bytes).unwrap();

    // Channels, schemas and counts as the mcap crate sees them.
    let raw = raw_summary(&file);
    let stats = raw.stats.as_ref().expect("statistics");
    let mut by_topic = std::collections::BTreeMap::new();
    for (id, ch) in &raw.channels {
        let schema = ch.schema.as_ref().expect("every channel has a schema");
        assert_eq!(ch.message_encoding, "protobuf", "{}", ch.topic);
        assert_eq!(schema.encoding, "protobuf", "{}", ch.topic);
        by_topic.insert(
            ch.topic.clone(),
            (schema.name.clone(), stats.channel_message_counts[id]),
        );
    }
    // One frame at t = 0, then one every record period.
    let frames = 1 + (sc.duration_s / sc.rates.record_period_s).round() as u64;
    let vehicles = 1 + sc.actors.len() as u64;
    let instances = summary.ltp.len() as u64;
    let expect = |topic: &str, schema: &str, count: u64| {
        let (s, n) = by_topic
            .get(topic)
            .unwrap_or_else(|| panic!("{topic} missing: {by_topic:?}"));
        assert!(s.ends_with(schema), "{topic}: schema {s}");
        assert_eq!(*n, count, "{topic}");
    };
    expect(topics::TF, "foxglove.FrameTransform", frames * vehicles);
    expect(topics::SCENE, "foxglove.SceneUpdate", frames + instances);
    expect(topics::FIELD, "foxglove.Grid", instances);
    expect(topics::INSTANCE, "Instance", instances);
    expect(topics::EGO, "EgoState", frames);
    for a in &sc.actors {
        expect(&topics::actor(&a.id), "ActorState", frames);
    }
    // A run that passes has nothing on /audit/events.
    assert!(summary.audit.pass);
    assert!(!by_topic.contains_key(topics::EVENTS));

    // Every field the shipped Foxglove layout plots exists in its schema.
    let layout: serde_json::Value = serde_json::from_slice(
        &std::fs::read(
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../sim/foxglove/tvapf_layout.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let mut checked = 0;
    for (id, panel) in layout["configById"].as_object().unwrap() {
        let paths = panel["paths"].as_array().into_iter().flatten();
        let topics_used = paths
            .map(|p| p["value"].as_str().unwrap().to_string())
            .chain(panel["topicPath"].as_str().map(|t| format!("{t}.")))
            .chain(panel["topicToRender"].as_str().map(|t| format!("{t}.")));
        for value in topics_used {
            let (topic, field) = value.split_once('.').unwrap();
            if topic == topics::EVENTS {
                continue; // written only when the audit finds something
            }
            let ch = raw
                .channels
                .values()
                .find(|c| c.topic == topic)
                .unwrap_or_else(|| panic!("{id}: {topic} is not recorded"));
            let schema = ch.schema.as_ref().unwrap();
            let d = sim::record::read::Decoder::new(&schema.name, &schema.data).unwrap();
            assert!(
                field.is_empty() || d.field_names().iter().any(|f| f == field),
                "{id}: {value}"
            );
            checked += 1;
        }
    }
    assert!(checked >= 12, "{checked} layout paths checked");

    // Decoded messages match the run.
    let r = Recording::read(&file).unwrap();
    for topic in [topics::TF, topics::SCENE, topics::EGO] {
        assert_eq!(r.topic(topic)[0].t_s, 0.0, "{topic} starts at t = 0");
    }
    let last = &r.topic(topics::EGO).last().unwrap().msg;
    let fe = summary.final_ego;
    assert!(
        (last.num("s_m") - fe.s_m).abs() < 1e-9,
        "{} vs {}",
        last.num("s_m"),
        fe.s_m
    );
    assert!((last.num("d_m") - fe.d_m).abs() < 1e-9);
    assert!((last.num("speed_mps") - fe.speed_mps).abs() < 1e-9);
    assert!((r.topic(topics::EGO).last().unwrap().t_s - sc.duration_s).abs() < 1e-6);
    let got: Vec<(f64, String, String)> = r
        .topic(topics::INSTANCE)
        .iter()
        .map(|m| {
            (
                m.t_s,
                m.msg.text("maneuver").into(),
                m.msg.text("status").into(),
            )
        })
        .collect();
    let want: Vec<(f64, String, String)> = summary
        .ltp
        .iter()
        .map(|l| (l.t_s, snake(l.maneuver), snake(l.status)))
        .collect();
    assert_eq!(got, want);
    let first = &r.topic(topics::INSTANCE)[0].msg;
    assert_eq!(first.msgs("plan").count(), sc.planner.steps + 1);
    assert!(first
        .msgs("zones")
        .all(|z| z.num("s_lo_m") <= z.num("s_hi_m")));
    // The ego's last transform: the footprint centre, one wheelbase-ish
    // ahead of the rear axle along the heading.
    let tf = r
        .topic(topics::TF)
        .iter()
        .rev()
        .find(|m| m.msg.text("child_frame_id") == "ego")
        .unwrap();
    let p = tf.msg.xyz("translation").unwrap();
    let ahead = (p[0] - last.num("x_m")) * last.num("yaw_rad").cos()
        + (p[1] - last.num("y_m")) * last.num("yaw_rad").sin();
    assert!(
        (0.5..3.5).contains(&ahead),
        "footprint centre {ahead} m ahead"
    );
    assert_eq!(r.road_lines().len(), 4, "two lanes, two borders each");

    // Metadata and attachments.
    assert_eq!(r.metadata["tvapf"]["scenario"], sc.name);
    assert_eq!(r.metadata["tvapf"]["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(r.metadata["outcome"]["status"], "pass");
    let audit: serde_json::Value = serde_json::from_slice(&r.attachments["audit.json"]).unwrap();
    assert_eq!(audit["audit"]["pass"], true);
    assert!(r.attachments.contains_key("fig3_overtake.toml"));

    // The report, from the file alone.
    let path = sim::report::write(&dir).unwrap();
    let html = std::fs::read_to_string(path).unwrap();
    for id in ["fig5a", "fig5b", "fig5c", "fig4", "fig3-0", "field-0"] {
        assert!(html.contains(&format!("id=\"{id}\"")), "{id} missing");
    }
    assert!(html.contains("PASS"));
    assert!(
        !html.contains("src=") && !html.contains("<script"),
        "self-contained"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_run_stopped_early_leaves_a_closed_recording() {
    let (sc, path) = scenario("fig3_overtake");
    let dir = tmp("stopped");
    let stop = Arc::new(AtomicBool::new(true));
    let mut rec = Recorder::create(&dir, &sc, Some(&path), None, stop).unwrap();
    let loaded = sim::closed_loop::Loaded::new(&sc).unwrap();
    let err = sim::closed_loop::run_observed(&loaded, false, &mut rec).unwrap_err();
    assert!(matches!(err, sim::Error::Interrupted { .. }), "{err}");
    let file = rec.finish().unwrap();
    let r = Recording::read(&file).unwrap();
    assert_eq!(r.metadata["outcome"]["status"], "interrupted");
    let events = r.topic(topics::EVENTS);
    assert_eq!(events.len(), 1);
    assert_eq!(events[0].msg.text("name"), "run_error");
    assert!(!r.attachments.contains_key("audit.json"));
    // And the report says so instead of failing.
    let html = sim::report::render(&r).unwrap();
    assert!(html.contains("INTERRUPTED"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_missing_or_truncated_recording_is_an_error_naming_the_file() {
    let dir = tmp("bad");
    let e = sim::report::write(&dir).unwrap_err();
    assert!(
        e.to_string().contains("run.mcap") && e.exit_code() == 2,
        "{e}"
    );
    std::fs::write(dir.join(MCAP_FILE), b"\x89MCAP0\r\n garbage").unwrap();
    let e = sim::report::write(&dir).unwrap_err();
    assert!(
        e.to_string().contains("run.mcap") && e.exit_code() == 2,
        "{e}"
    );
    assert!(!dir.join("report.html").exists());
    std::fs::remove_dir_all(&dir).ok();
}
