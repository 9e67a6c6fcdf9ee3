//! OpenDRIVE import against the files' own numbers, and bad input.

mod common;

use roads::{Direction, ImportOptions, LaneKind, Road, RoadError};

/// (id, direction, width [m]) of a driving lane.
type DrivingLane = (i32, Direction, f64);

/// The driving lanes at s, right to left.
fn driving(road: &Road, s: f64) -> Vec<DrivingLane> {
    road.cross_section(s)
        .driving_lanes()
        .map(|l| (l.id, l.direction, (l.width() * 1e6).round() / 1e6))
        .collect()
}

fn load(path: &std::path::Path) -> Road {
    roads::load_road(path, None, ImportOptions::default()).unwrap()
}

#[test]
fn esmini_first_roads_have_their_driving_lanes() {
    use Direction::{Opposite as O, Same as S};
    let expect: [(&str, Vec<DrivingLane>); 4] = [
        ("curve_r100.xodr", vec![(-1, S, 3.07), (1, O, 3.07)]),
        (
            "e6mini.xodr",
            vec![
                (-4, S, 3.9),
                (-3, S, 3.5),
                (-2, S, 3.65),
                (2, O, 3.65),
                (3, O, 3.5),
                (4, O, 3.9),
            ],
        ),
        ("straight_500m.xodr", vec![(-1, S, 3.07), (1, O, 3.07)]),
        (
            "two_plus_one.xodr",
            vec![(-1, S, 3.5), (1, O, 3.5), (2, O, 3.5)],
        ),
    ];
    for (file, lanes) in expect {
        let road = load(&common::esmini(file));
        assert_eq!(driving(&road, 0.0), lanes, "{file}");
        assert!(road.warnings.is_empty(), "{file}: {:?}", road.warnings);
    }
}

#[test]
fn two_plus_one_lane_sections_and_offset() {
    let road = load(&common::esmini("two_plus_one.xodr"));
    assert_eq!(road.lanes.sections.len(), 5);
    // Middle section: two lanes along +s, the centre line shifted 3.5 m left.
    use Direction::{Opposite as O, Same as S};
    assert_eq!(
        driving(&road, 250.0),
        vec![(-2, S, 3.5), (-1, S, 3.5), (1, O, 3.5)]
    );
    let cs = road.cross_section(250.0);
    let l1 = cs.lane(-1).unwrap();
    assert!((l1.d_right - 0.0).abs() < 1e-12 && (l1.d_left - 3.5).abs() < 1e-12);
    // Transition: lane 1 narrows by its cubic, a + c·ds² + d·ds³.
    let ds: f64 = 20.0;
    let w = 3.5 - 0.0042 * ds * ds + 5.6e-5 * ds.powi(3);
    assert!((road.cross_section(125.0 + ds).lane(1).unwrap().width() - w).abs() < 1e-12);
    // The carriageway spans every driving lane; h_l, h_r follow from d.
    let e = cs.edges_near(1.0).unwrap();
    assert!((e.d_right + 3.5).abs() < 1e-12 && (e.d_left - 7.0).abs() < 1e-12);
}

#[test]
fn e6mini_has_elevation_and_a_median() {
    let road = load(&common::esmini("e6mini.xodr"));
    let zs: Vec<f64> = (0..100)
        .map(|k| road.elevation.value(k as f64 * 14.0))
        .collect();
    assert!(zs.iter().cloned().fold(f64::NEG_INFINITY, f64::max) > 1.0);
    assert!(zs.iter().cloned().fold(f64::INFINITY, f64::min) < -1.0);
    let cs = road.cross_section(100.0);
    // The border lanes ±1 split the road into two carriageways.
    let right = cs.edges_near(cs.lane(-2).unwrap().centre()).unwrap();
    assert!((right.d_left - cs.lane(-1).unwrap().d_right).abs() < 1e-12);
    assert_eq!(cs.lane(1).unwrap().kind, LaneKind::Border);
    let mesh = road.surface_mesh(&roads::MeshOptions::default()).unwrap();
    // Ribs follow the elevation profile: the rib's centre vertex sits on Π.
    let v = mesh.vertices[2];
    assert!((v[2] - road.elevation.value(0.0)).abs() < 1e-9);
}

#[test]
fn shipped_paper_roads_match_the_built_in_ones() {
    for (file, builtin) in [
        ("paper_suburban.xodr", Road::paper()),
        ("paper_suburban_curved.xodr", Road::paper_curved()),
    ] {
        let road = load(&common::shipped(file));
        assert!((road.length() - builtin.length()).abs() < 1e-6, "{file}");
        for k in 0..=150 {
            let s = builtin.length() * k as f64 / 150.0;
            let (a, b) = (road.path.sample(s), builtin.path.sample(s));
            assert!((a.x - b.x).hypot(a.y - b.y) < 1e-6, "{file} at {s}");
            assert!((a.curvature - b.curvature).abs() < 1e-9, "{file} at {s}");
            let (ca, cb) = (road.cross_section(s), builtin.cross_section(s));
            assert_eq!(driving(&road, s), driving(&builtin, s), "{file}");
            for (la, lb) in ca.driving_lanes().zip(cb.driving_lanes()) {
                assert!(
                    (la.speed_limit_mps - lb.speed_limit_mps).abs() < 1e-5,
                    "{file}"
                );
            }
        }
    }
}

fn err_of(xml: &str) -> RoadError {
    roads::load_road_str(xml, "test.xodr", None, ImportOptions::default()).unwrap_err()
}

#[test]
fn bad_files_give_errors_that_name_them() {
    let missing = roads::load_road(
        std::path::Path::new("/nonexistent/road.xodr"),
        None,
        ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(missing.starts_with("/nonexistent/road.xodr:"), "{missing}");

    let good = std::fs::read_to_string(common::shipped("paper_suburban.xodr")).unwrap();
    let truncated = err_of(&good[..good.len() / 2]).to_string();
    assert!(
        truncated.starts_with("test.xodr:") && truncated.contains("XML"),
        "{truncated}"
    );

    let mismatched = err_of(&good.replacen("</planView>", "</planVieww>", 1)).to_string();
    assert!(mismatched.contains("planVieww"), "{mismatched}");

    let no_driving = good.replace("type=\"driving\"", "type=\"sidewalk\"");
    let e = err_of(&no_driving);
    assert!(matches!(e, RoadError::Invalid { .. }), "{e}");
    assert!(e.to_string().contains("no driving lane"), "{e}");

    let e =
        roads::load_road_str(&good, "test.xodr", Some("42"), ImportOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("no road with id \"42\"") && e.to_string().contains("\"1\""),
        "{e}"
    );

    let no_geometry = good.replace(
        "length=\"1500.0\">\n                <line/>",
        "length=\"-1\">\n                <line/>",
    );
    let e = err_of(&no_geometry).to_string();
    assert!(e.contains("test.xodr"), "{e}");
}

#[test]
fn speed_limits_come_from_the_file_in_si_units() {
    let road = load(&common::shipped("paper_suburban.xodr"));
    let cs = road.cross_section(10.0);
    assert!((cs.lane(-1).unwrap().speed_limit_mps - 12.5).abs() < 1e-5);
    // A file without limits falls back to the documented default.
    let road = roads::load_road(
        &common::esmini("straight_500m.xodr"),
        None,
        ImportOptions {
            default_speed_limit_mps: 8.0,
        },
    )
    .unwrap();
    assert_eq!(
        road.cross_section(10.0).lane(-1).unwrap().speed_limit_mps,
        8.0
    );
}
