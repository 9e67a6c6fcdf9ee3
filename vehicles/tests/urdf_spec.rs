//! The shipped URDF vehicles, and URDFs that must be refused.

use std::path::PathBuf;

use vehicles::{load_urdf, parse_urdf, SpecError};

fn urdf(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("urdf")
        .join(name)
}

#[test]
fn sedan_matches_its_description() {
    let v = load_urdf(&urdf("sedan.urdf")).unwrap();
    assert_eq!(v.name, "sedan");
    assert_eq!(v.mass_kg, 1500.0);
    assert_eq!(v.wheels.len(), 4);
    assert!((v.wheelbase_m - 2.7).abs() < 1e-12);
    assert!((v.track_front_m - 1.56).abs() < 1e-12 && (v.track_rear_m - 1.56).abs() < 1e-12);
    assert_eq!(v.wheel_radius_m, 0.32);
    assert_eq!(v.footprint.size_m, [4.5, 1.8, 1.25]);
    assert!((v.front_extent_m() - 3.65).abs() < 1e-12 && (v.rear_extent_m() - 0.85).abs() < 1e-12);
    assert_eq!(v.com_m, [1.55, 0.0, 0.55]);
    assert_eq!(&v.inertia_kgm2[..3], &[550.0, 2400.0, 2650.0]);
    // Table 1, steering from the joints.
    let l = v.limits;
    assert_eq!((l.speed_min_mps, l.speed_max_mps), (0.0, 12.5));
    assert_eq!(
        (
            l.accel_min_mps2,
            l.accel_max_mps2,
            l.jerk_min_mps3,
            l.jerk_max_mps3
        ),
        (-0.9, 0.9, -0.9, 0.9)
    );
    assert!((l.yaw_rate_max_rps - 4.44f64.to_radians()).abs() < 1e-6);
    assert!((l.steer_max_rad - 24.5f64.to_radians()).abs() < 1e-6);
    assert_eq!(l.steer_rate_max_rps, 0.6);
    // Front-wheel drive: the steered wheels carry the torque.
    for w in &v.wheels {
        assert_eq!(w.steered, w.max_drive_torque_nm > 0.0, "{}", w.name);
        assert!(w.centre_m[2] == 0.32);
    }
    assert!((v.max_drive_force_n() - 2.0 * 1400.0 / 0.32).abs() < 1e-9);
    assert_eq!(v.max_brake_force_n, 15000.0);
}

#[test]
fn van_is_a_second_body_type() {
    let v = load_urdf(&urdf("van.urdf")).unwrap();
    assert_eq!(v.mass_kg, 2400.0);
    assert!((v.wheelbase_m - 3.3).abs() < 1e-12);
    assert_eq!(v.footprint.size_m[0], 5.3);
    for w in &v.wheels {
        assert_eq!(
            !w.steered,
            w.max_drive_torque_nm > 0.0,
            "{}: rear-wheel drive",
            w.name
        );
    }
}

fn sedan_text() -> String {
    std::fs::read_to_string(urdf("sedan.urdf")).unwrap()
}

fn refuse(xml: &str) -> String {
    let e = parse_urdf(xml, "bad.urdf").unwrap_err();
    let s = e.to_string();
    assert!(s.starts_with("bad.urdf: "), "{s}");
    s
}

#[test]
fn bad_vehicles_are_refused_naming_the_element() {
    let good = sedan_text();
    let e = refuse(
        &good
            .replace("<link name=\"chassis\">", "<link name=\"body\">")
            .replace("link=\"chassis\"", "link=\"body\""),
    );
    assert!(e.contains("no chassis link"), "{e}");

    let e = refuse(&good.replace("<mass value=\"1500\"/>", "<mass value=\"-3\"/>"));
    assert!(
        e.contains("<link name=\"chassis\"><inertial><mass value>") && e.contains("-3"),
        "{e}"
    );

    let e = refuse(&good.replace("ixx=\"550\"", "ixx=\"0\""));
    assert!(e.contains("<inertial><inertia>"), "{e}");

    let e = refuse(&good.replace("type=\"continuous\"", "type=\"fixed\""));
    assert!(e.contains("no wheels"), "{e}");

    let e = refuse(&good.replace("<cylinder radius=\"0.32\"", "<cylinder radius=\"0\""));
    assert!(e.contains("wheel radius must be positive"), "{e}");

    let e = refuse(&good.replace("accel_max=\"0.9\"", "accel_max=\"fast\""));
    assert!(
        e.contains("<tvapf><kinematic_limits accel_max>") && e.contains("not a number"),
        "{e}"
    );

    let e = refuse(&good.replace("lower=\"-0.4276057\"", "lower=\"0.1\""));
    assert!(
        e.contains("front_left_steering") && e.contains("bracket 0"),
        "{e}"
    );

    let e = refuse(&good[..good.len() / 2]);
    assert!(e.contains("not a readable URDF"), "{e}");

    let missing = load_urdf(std::path::Path::new("/nonexistent/car.urdf")).unwrap_err();
    assert!(matches!(missing, SpecError::Unreadable { .. }), "{missing}");
}

#[test]
fn missing_extension_falls_back_to_table_1() {
    let good = sedan_text();
    let start = good.find("\n  <tvapf>").unwrap();
    let end = good.find("</tvapf>").unwrap() + "</tvapf>".len();
    let stripped = format!("{}{}", &good[..start], &good[end..]);
    let v = parse_urdf(&stripped, "plain.urdf").unwrap();
    assert_eq!(v.limits.speed_max_mps, 12.5);
    assert_eq!(v.limits.accel_max_mps2, 0.9);
    assert_eq!(v.tyre_friction, 0.9);
}
