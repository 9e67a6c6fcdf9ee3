//! `tvapf road` end to end: the binary on every shipped and esmini road.

use std::path::PathBuf;
use std::process::{Command, Output};

fn tvapf(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .args(args)
        .output()
        .expect("tvapf runs")
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn esmini(name: &str) -> String {
    let dir = std::env::var_os("TVAPF_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("../shared/data"));
    dir.join("opendrive/esmini")
        .join(name)
        .display()
        .to_string()
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

#[test]
fn describes_every_road() {
    let mut files: Vec<String> = [
        "curve_r100.xodr",
        "e6mini.xodr",
        "straight_500m.xodr",
        "two_plus_one.xodr",
    ]
    .iter()
    .map(|f| esmini(f))
    .collect();
    for f in ["paper_suburban.xodr", "paper_suburban_curved.xodr"] {
        files.push(repo().join("roads/data").join(f).display().to_string());
    }
    for f in &files {
        let v = json(&tvapf(&["road", f]));
        assert!(v["length_m"].as_f64().unwrap() > 400.0, "{f}");
        assert!(v["driving_lanes_at_s0"].as_u64().unwrap() >= 2, "{f}");
        let rt = &v["frenet_round_trip"];
        assert_eq!(rt["failures"].as_u64(), Some(0), "{f}");
        assert!(rt["max_error_m"].as_f64().unwrap() < 1e-6, "{f}");
        assert!(rt["points"].as_u64().unwrap() > 1000, "{f}");
        for lane in v["lanes"].as_array().unwrap() {
            assert!(lane["width_at_s0_m"].as_f64().unwrap() >= 0.0);
            assert!(["left", "right"].contains(&lane["side"].as_str().unwrap()));
        }
    }
}

#[test]
fn builtin_paper_road() {
    let v = json(&tvapf(&["road", "--builtin", "paper"]));
    assert_eq!(v["length_m"].as_f64(), Some(1500.0));
    assert_eq!(v["max_abs_curvature_per_m"].as_f64(), Some(0.0));
    let lanes = v["lanes"].as_array().unwrap();
    assert_eq!(lanes.len(), 2);
    assert_eq!(lanes[0]["id"], -1);
    assert_eq!(lanes[0]["direction"], "same");
    assert_eq!(lanes[1]["direction"], "opposite");
    assert_eq!(v["speed_limits"][0]["max_mps"].as_f64(), Some(12.5));
    let curved = json(&tvapf(&["road", "--builtin", "paper_curved"]));
    let kmax = curved["max_abs_curvature_per_m"].as_f64().unwrap();
    assert!((kmax - 1.0 / 150.0).abs() < 1e-4, "{kmax}");
}

#[test]
fn selects_a_road_by_id() {
    let f = esmini("straight_500m.xodr");
    let v = json(&tvapf(&["road", &f, "--road", "1"]));
    assert_eq!(v["road_id"], "1");
}

#[test]
fn bad_input_exits_2_naming_the_file() {
    let tmp = std::env::temp_dir().join(format!("tvapf-cli-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let truncated = tmp.join("truncated.xodr");
    let text = std::fs::read_to_string(repo().join("roads/data/paper_suburban.xodr")).unwrap();
    std::fs::write(&truncated, &text[..text.len() / 3]).unwrap();
    let no_driving = tmp.join("no_driving.xodr");
    std::fs::write(
        &no_driving,
        text.replace("type=\"driving\"", "type=\"sidewalk\""),
    )
    .unwrap();
    let cases = [
        (vec!["road", "/nonexistent/x.xodr"], "/nonexistent/x.xodr"),
        (vec!["road", truncated.to_str().unwrap()], "truncated.xodr"),
        (
            vec!["road", no_driving.to_str().unwrap()],
            "no driving lane",
        ),
        (vec!["road", "--builtin", "moon"], "unknown built-in road"),
    ];
    for (args, needle) in cases {
        let out = tvapf(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?} printed a partial result");
    }
    let f = esmini("straight_500m.xodr");
    let out = tvapf(&["road", &f, "--road", "nope"]);
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&tmp).ok();
}

/// Each hostile record of an OpenDRIVE file is refused (exit 2) with the
/// file, the road, the record's line, the attribute and its value.
#[test]
fn bad_records_are_named_with_line_attribute_and_value() {
    let tmp = std::env::temp_dir().join(format!("tvapf-cli-records-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let text = std::fs::read_to_string(repo().join("roads/data/crest.xodr")).unwrap();
    let geometry = r#"hdg="0.0" length="600.0""#;
    let width = r#"<width sOffset="0.0" a="4.0""#;
    let cases = [
        (
            "geom_len_0",
            geometry,
            r#"hdg="0.0" length="0""#,
            r#"line 12: <geometry> length = "0": must be a number above 0"#,
        ),
        (
            "geom_len_neg",
            geometry,
            r#"hdg="0.0" length="-100""#,
            r#"<geometry> length = "-100": must be a number above 0"#,
        ),
        (
            "geom_len_nan",
            geometry,
            r#"hdg="0.0" length="NaN""#,
            r#"<geometry> length = "NaN": not a finite number"#,
        ),
        (
            "hdg_inf",
            geometry,
            r#"hdg="inf" length="600.0""#,
            r#"<geometry> hdg = "inf": not a finite number"#,
        ),
        (
            "road_len_0",
            r#"length="600.0" id="1""#,
            r#"length="0" id="1""#,
            r#"line 8: <road> length = "0": must be a number above 0"#,
        ),
        (
            "width_nan",
            width,
            r#"<width sOffset="0.0" a="NaN""#,
            r#"<width> a = "NaN": not a finite number"#,
        ),
        (
            "width_neg",
            width,
            r#"<width sOffset="0.0" a="-4.0""#,
            "lane 1 of the lane section at s = 0 m has width -4.0000 m",
        ),
        (
            "width_0",
            width,
            r#"<width sOffset="0.0" a="0.0""#,
            "no driving lane of positive width",
        ),
    ];
    for (name, from, to, needle) in cases {
        assert!(text.contains(from), "{name}");
        let file = tmp.join(format!("{name}.xodr"));
        std::fs::write(&file, text.replace(from, to)).unwrap();
        let out = tvapf(&["road", file.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(&format!("{name}.xodr: road \"1\": ")) && err.contains(needle),
            "{name}: {err}"
        );
        assert!(out.stdout.is_empty(), "{name} printed a partial result");
    }
    std::fs::remove_dir_all(&tmp).ok();
}
