//! The Rapier plant against the kinematic single-track model (Eqs. 18–19),
//! and its behaviour standing still and on elevated roads.

use std::path::PathBuf;

use nalgebra::{Vector2, Vector5};
use plant::driver::{LaneKeepingDriver, Travel};
use plant::{Command, Plant, PlantConfig, VehicleId, VehicleState};
use roads::{MeshOptions, Road};
use vehicles::models::{ContinuousModel, KinematicSingleTrack};
use vehicles::{load_urdf, VehicleSpec};

fn vehicle(file: &str) -> VehicleSpec {
    load_urdf(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../vehicles/urdf")
            .join(file),
    )
    .unwrap()
}

fn sedan() -> VehicleSpec {
    vehicle("sedan.urdf")
}

/// Every shipped body type.
const BODIES: [&str; 2] = ["sedan.urdf", "van.urdf"];

/// The paper's road with a wide flat apron, so manoeuvres that leave the
/// lanes still have ground.
fn pad(margin_m: f64) -> (Road, Plant) {
    let road = Road::paper();
    let config = PlantConfig {
        mesh: MeshOptions {
            margin_m,
            max_spacing_m: 5.0,
            ..MeshOptions::default()
        },
        ..PlantConfig::default()
    };
    let plant = Plant::new(&road, config).unwrap();
    (road, plant)
}

fn spawn(plant: &mut Plant, spec: VehicleSpec, x: f64, y: f64, speed: f64) -> VehicleId {
    let pose = plant.ground_pose(&spec, x, y, 0.0).unwrap();
    plant.add_vehicle(spec, pose, speed).unwrap()
}

/// Runs the plant and the kinematic model side by side with the same
/// inputs (the commanded acceleration and the plant's steering actuator
/// angle), returning both trajectories sampled every step.
fn side_by_side(
    plant: &mut Plant,
    id: VehicleId,
    seconds: f64,
    mut command: impl FnMut(f64, &VehicleState) -> Command,
) -> Vec<(f64, VehicleState, Vector5<f64>)> {
    let dt = plant.config().dt_s;
    let model = KinematicSingleTrack {
        wheelbase_m: plant.spec(id).wheelbase_m,
    };
    let mut out = Vec::new();
    let first = plant.state(id);
    let mut x = Vector5::new(
        first.x,
        first.y,
        first.yaw_rad,
        first.speed_mps,
        first.steer_rad,
    );
    let n = (seconds / dt).round() as usize;
    for k in 0..n {
        let t = k as f64 * dt;
        let now = plant.state(id);
        let c = command(t, &now);
        plant.set_command(id, c);
        plant.step();
        let after = plant.state(id);
        // Same acceleration, same steering angle as the plant's actuator.
        x[4] = now.steer_rad;
        let w = (after.steer_rad - now.steer_rad) / dt;
        x = model.step(&x, &Vector2::new(c.accel_mps2, w), dt);
        x[4] = after.steer_rad;
        out.push((t + dt, after, x));
    }
    out
}

#[test]
fn straight_acceleration_to_12_mps() {
    for body in BODIES {
        straight_acceleration(body);
    }
}

fn straight_acceleration(body: &str) {
    let (_, mut plant) = pad(2.0);
    let id = spawn(&mut plant, vehicle(body), 20.0, -2.0, 0.0);
    let run = side_by_side(&mut plant, id, 14.0, |_, s| Command {
        accel_mps2: if s.speed_mps < 12.0 { 0.9 } else { 0.0 },
        steer_rad: 0.0,
    });
    let mut worst: f64 = 0.0;
    for (t, p, k) in &run {
        assert!(p.speed_mps.is_finite());
        if k[3] > 1.0 {
            worst = worst.max((p.speed_mps - k[3]).abs() / k[3]);
        } else {
            assert!(
                (p.speed_mps - k[3]).abs() < 0.05,
                "t = {t}: {} vs {}",
                p.speed_mps,
                k[3]
            );
        }
    }
    let (_, last, _) = run.last().unwrap();
    eprintln!(
        "{body} accel: worst relative speed error {worst:.4}, final {:.3} m/s",
        last.speed_mps
    );
    assert!(worst < 0.02, "speed error {worst}");
    assert!((last.speed_mps - 12.0).abs() < 0.25, "{}", last.speed_mps);
    assert!(last.y.abs() - 2.0 < 0.05, "drifted sideways to {}", last.y);
}

#[test]
fn constant_steer_at_10_mps() {
    for body in BODIES {
        constant_steer(body);
    }
}

fn constant_steer(body: &str) {
    let (_, mut plant) = pad(60.0);
    let id = spawn(&mut plant, vehicle(body), 200.0, -2.0, 10.0);
    let spec = plant.spec(id).clone();
    // At Table 1's yaw-rate limit: v·tan δ / L = 4.44 deg/s.
    let delta = (spec.limits.yaw_rate_max_rps * spec.wheelbase_m / 10.0).atan();
    let run = side_by_side(&mut plant, id, 10.0, |_, _| Command {
        accel_mps2: 0.0,
        steer_rad: delta,
    });
    let (mut worst_rate, mut worst_path): (f64, f64) = (0.0, 0.0);
    for (t, p, k) in &run {
        let kin_rate = k[3] * k[4].tan() / spec.wheelbase_m;
        if *t > 1.0 {
            worst_rate = worst_rate.max((p.yaw_rate_rps - kin_rate).abs() / kin_rate.abs());
        }
        worst_path = worst_path.max((p.x - k[0]).hypot(p.y - k[1]));
    }
    eprintln!(
        "{body} steer: worst yaw-rate error {worst_rate:.4}, worst path error {worst_path:.3} m"
    );
    assert!(worst_rate < 0.05, "yaw rate error {worst_rate}");
    assert!(worst_path < 0.5, "path error {worst_path}");
}

#[test]
fn lane_change_at_12_mps() {
    for body in BODIES {
        lane_change(body);
    }
}

fn lane_change(body: &str) {
    let (_, mut plant) = pad(10.0);
    let id = spawn(&mut plant, vehicle(body), 100.0, -2.0, 12.0);
    let spec = plant.spec(id).clone();
    // One sine period of steering moves a kinematic car 4 m left in 6 s.
    let period = 6.0;
    let amp = 4.0 * 2.0 * std::f64::consts::PI * spec.wheelbase_m / (144.0 * period * period);
    assert!(
        12.0 * amp / spec.wheelbase_m < spec.limits.yaw_rate_max_rps,
        "within Table 1"
    );
    let run = side_by_side(&mut plant, id, 10.0, |t, _| Command {
        accel_mps2: 0.0,
        steer_rad: if t < period {
            amp * (2.0 * std::f64::consts::PI * t / period).sin()
        } else {
            0.0
        },
    });
    let mut worst: f64 = 0.0;
    for (_, p, k) in &run {
        worst = worst.max((p.y - k[1]).abs());
    }
    let (_, last, k) = run.last().unwrap();
    eprintln!(
        "{body} lane change: worst lateral error {worst:.3} m, plant y {:.3}, kinematic y {:.3}",
        last.y, k[1]
    );
    assert!(worst < 0.2, "lateral error {worst}");
    assert!((last.y - 2.0).abs() < 0.5, "ended at y = {}", last.y);
}

#[test]
fn parked_car_stays_put_for_60_s() {
    for body in BODIES {
        parked(body);
    }
}

fn parked(body: &str) {
    let (_, mut plant) = pad(2.0);
    let id = spawn(&mut plant, vehicle(body), 50.0, -2.0, 0.0);
    // Settle the suspension first: the start pose is the static ride
    // height, so this only damps round-off.
    for _ in 0..100 {
        plant.step();
    }
    let start = plant.state(id);
    for _ in 0..6000 {
        plant.step();
        let s = plant.state(id);
        assert!(s.chi().iter().all(|v| v.is_finite()), "NaN in {s:?}");
    }
    let end = plant.state(id);
    let drift = (end.x - start.x).hypot(end.y - start.y);
    eprintln!(
        "{body} parked: drift {drift:.2e} m, z {:.4} → {:.4}",
        start.z, end.z
    );
    assert!(drift < 0.01, "drifted {drift} m");
    assert_eq!(end.wheels_in_contact, 4);
}

/// Drives the lane centre at `speed` and checks the car stays on the
/// surface: four wheels down, the chassis at the road's height.
fn stays_on_surface(road: &Road, lane_d: f64, s0: f64, speed: f64, seconds: f64) {
    let mut plant = Plant::new(road, PlantConfig::default()).unwrap();
    let spec = sedan();
    let start = road.path.to_cartesian(s0, lane_d).unwrap();
    let pose = plant
        .ground_pose(&spec, start.x, start.y, start.heading)
        .unwrap();
    let id = plant.add_vehicle(spec.clone(), pose, speed).unwrap();
    let mut driver = LaneKeepingDriver::new(lane_d, Travel::Forward);
    let dt = plant.config().dt_s;
    let (mut worst_dz, mut worst_d): (f64, f64) = (0.0, 0.0);
    let (mut zmin, mut zmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..(seconds / dt) as usize {
        let state = plant.state(id);
        let cmd = driver.command(road, &spec, &state, speed, dt);
        plant.set_command(id, cmd);
        plant.step();
        let s = plant.state(id);
        assert!(s.chi().iter().all(|v| v.is_finite()), "NaN at step {k}");
        let f = road.path.to_frenet(s.x, s.y).unwrap();
        if f.s > road.length() - 10.0 {
            break;
        }
        if k > 100 {
            assert_eq!(
                s.wheels_in_contact, 4,
                "{}: a wheel left the ground at s = {:.1}",
                road.source, f.s
            );
            worst_dz = worst_dz.max((s.z - road.height(f.s, f.d)).abs());
            worst_d = worst_d.max((f.d - lane_d).abs());
        }
        zmin = zmin.min(s.z);
        zmax = zmax.max(s.z);
    }
    eprintln!(
        "{}: chassis within {worst_dz:.3} m of the surface, {worst_d:.3} m of the lane centre, z in [{zmin:.2}, {zmax:.2}]",
        road.source
    );
    assert!(worst_dz < 0.1, "chassis {worst_dz} m off the surface");
    assert!(worst_d < 0.5, "left the lane centre by {worst_d} m");
}

#[test]
fn stays_on_the_crest_road() {
    let road = roads::load_road(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../roads/data/crest.xodr"),
        None,
        Default::default(),
    )
    .unwrap();
    stays_on_surface(&road, -2.0, 20.0, 12.5, 60.0);
}

#[test]
fn stays_on_e6mini_with_its_elevation() {
    let dir = std::env::var_os("TVAPF_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"));
    let road = roads::load_road(
        &dir.join("opendrive/esmini/e6mini.xodr"),
        None,
        Default::default(),
    )
    .unwrap();
    let lane = road.cross_section(0.0).lane(-3).unwrap().centre();
    stays_on_surface(&road, lane, 20.0, 12.5, 50.0);
}

#[test]
fn oncoming_actor_keeps_its_lane_and_speed() {
    let road = Road::paper();
    let mut plant = Plant::new(&road, PlantConfig::default()).unwrap();
    let spec = vehicle("van.urdf");
    let pose = plant
        .ground_pose(&spec, 900.0, 2.0, std::f64::consts::PI)
        .unwrap();
    let id = plant.add_vehicle(spec.clone(), pose, 6.0).unwrap();
    let mut driver = LaneKeepingDriver::new(2.0, Travel::Backward);
    let dt = plant.config().dt_s;
    let mut worst_d: f64 = 0.0;
    for k in 0..3000 {
        let state = plant.state(id);
        let cmd = driver.command(&road, &spec, &state, 8.0, dt);
        assert!(cmd.accel_mps2 <= spec.limits.accel_max_mps2 + 1e-12);
        plant.set_command(id, cmd);
        plant.step();
        if k > 100 {
            worst_d = worst_d.max((plant.state(id).y - 2.0).abs());
        }
    }
    let end = plant.state(id);
    eprintln!(
        "oncoming: lane error {worst_d:.3} m, speed {:.3} m/s, x {:.1}",
        end.speed_mps, end.x
    );
    assert!(worst_d < 0.1, "left its lane centre by {worst_d} m");
    assert!((end.speed_mps - 8.0).abs() < 0.1, "speed {}", end.speed_mps);
    assert!(end.x < 900.0 - 30.0 * 6.0, "drove towards -s");
    // The footprint follows the chassis: centred ahead of the rear axle.
    let (fp, half) = plant.footprint(id);
    assert_eq!(half, [2.65, 1.0, 1.0]);
    let ahead = fp.translation.vector.x - end.x;
    assert!(
        (ahead + 1.65).abs() < 0.05,
        "footprint centre {ahead} m from the rear axle"
    );
}

/// Every point of the paper's road has ground under it, mesh edges and
/// vertices included (a ray exactly onto an edge can slip between two
/// triangles; vehicles placed there could not be put down).
#[test]
fn there_is_ground_on_every_mesh_edge() {
    let road = Road::paper();
    let plant = Plant::new(&road, PlantConfig::default()).unwrap();
    // Found by a sweep: an oncoming sedan and a van placed here.
    for (s, d, yaw, file) in [
        (435.999564, 2.0, std::f64::consts::PI, "sedan.urdf"),
        (355.999605, -2.0, 0.0, "van.urdf"),
    ] {
        let c = road.path.to_cartesian(s, d).unwrap();
        plant
            .ground_pose(&vehicle(file), c.x, c.y, c.heading + yaw)
            .unwrap_or_else(|e| panic!("{file} at s = {s}: {e}"));
    }
    let near = |k: i32| [0.0, 4.4e-4, -4.4e-4, 1e-6, -1e-6].map(|e| f64::from(k) + e);
    for s in (1..1500).flat_map(near) {
        for d in [-3.5, -2.0, -1.15, 0.0, 1.22, 2.0, 2.78, 3.5] {
            let c = road.path.to_cartesian(s, d).unwrap();
            assert!(
                plant.ground_height(c.x, c.y).is_some(),
                "no ground at s = {s}, d = {d}"
            );
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
    /// The cheap bound that spares far pairs the box–box query never puts
    /// a clearance above its exact value, and below the threshold the
    /// exact value is what comes back (the audit's least clearance and
    /// contacts rest on it).
    #[test]
    fn the_clearance_bound_is_below_the_exact_clearance(
        x in 0.0f64..30.0,
        y in -4.0f64..4.0,
        yaw in -1.0f64..1.0,
        threshold in 0.0f64..20.0,
    ) {
        let (_, mut plant) = pad(8.0);
        let a = spawn(&mut plant, sedan(), 100.0, -2.0, 0.0);
        let pose = plant.ground_pose(&vehicle("van.urdf"), 95.0 + x, y, yaw).unwrap();
        let b = plant.add_vehicle(vehicle("van.urdf"), pose, 0.0).unwrap();
        let exact = plant.clearance_m(a, b);
        let got = plant.clearance_above_m(a, b, threshold);
        proptest::prop_assert!(got <= exact + 1e-6, "{got} > {exact}");
        if got <= threshold {
            proptest::prop_assert_eq!(got, exact);
        } else {
            proptest::prop_assert!(exact > threshold - 1e-6);
        }
    }
}
