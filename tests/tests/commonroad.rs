//! Physics in the loop on CommonRoad's scenarios: each runs from its XML,
//! keeps clear of every obstacle, reaches its goal, and exports a KS
//! trajectory the drivability checker can rebuild (every state the KS
//! step of the one before with an input inside the checker's bounds).
//! `tools/commonroad_check.py` then has the checker itself judge the
//! solutions (`.ci/run`, after the tests).

use std::path::PathBuf;

use sim::commonroad::solution::{ks_step, KsState};
use sim::commonroad::{Task, BMW_320I};
use sim::scenario::Scenario;
use sim::summary::RunSummary;

fn scenario(name: &str) -> PathBuf {
    std::env::var_os("TVAPF_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"))
        .join("commonroad")
        .join(format!("{name}.xml"))
}

fn run(name: &str) -> (Scenario, RunSummary, sim::commonroad::Outcome, Vec<KsState>) {
    let sc = Scenario::load(&scenario(name)).unwrap();
    let summary = sim::closed_loop::run(&sc, false).unwrap();
    let task = sc.commonroad.as_ref().expect("a CommonRoad scenario");
    let outcome = summary.commonroad.clone().expect("the run's solution");
    assert!(summary
        .solution_xml
        .as_ref()
        .is_some_and(|x| x.contains("<ksTrajectory")));
    let fit = sim::commonroad::solution::fit_ks(task, &summary.ego_trace, sc.duration_s);
    let a = &summary.audit;
    eprintln!(
        "{name}: safe {} {:?}; clearance {:.2} m; goal {:?}; KS within {:.3} m",
        a.safe,
        a.failures,
        a.collisions.min_clearance_m,
        outcome.goal_reached,
        outcome.max_position_dev_m
    );
    (sc, summary, outcome, fit.states)
}

/// The checker's test of one transition: some input in its box whose KS
/// step lands within 2 cm and 0.03 rad; the exporter's own input must.
fn assert_ks_consistent(task: &Task, states: &[KsState], inputs: &[[f64; 2]]) {
    let v = task.vehicle;
    for (k, u) in inputs.iter().enumerate() {
        let (a, b) = (&states[k], &states[k + 1]);
        assert!(u[0].abs() <= v.steer_rate_max_rps + 1e-9, "step {k}: {u:?}");
        assert!(u[1] <= v.accel_bound_mps2(a.speed_mps) + 1e-9 && u[1] >= -v.accel_max_mps2);
        let rear = |s: &KsState| {
            [
                s.x - v.b_m * s.yaw_rad.cos(),
                s.y - v.b_m * s.yaw_rad.sin(),
                s.steer_rad,
                s.speed_mps,
                s.yaw_rad,
            ]
        };
        let next = ks_step(&v, &rear(a), *u, task.time_step_s);
        let want = rear(b);
        assert!((next[0] - want[0]).abs() < 0.02 && (next[1] - want[1]).abs() < 0.02);
        assert!((next[4] - want[4]).abs() < 0.03, "step {k}");
    }
}

#[test]
fn rural_road_passes_the_blocking_obstacle_and_reaches_the_goal() {
    let (sc, s, outcome, states) = run("ZAM_Over-1_1");
    assert!(s.audit.safe, "{:?}", s.audit.failures);
    assert_eq!(s.audit.collisions.contacts, 0);
    assert!(s.passed.contains(&"cr1402".to_string()));
    let goal = outcome.goal_reached.expect("reached the goal");
    assert!(goal.t_s <= 3.0, "{goal:?}");
    let task = sc.commonroad.as_ref().unwrap();
    let fit = sim::commonroad::solution::fit_ks(task, &s.ego_trace, sc.duration_s);
    assert_ks_consistent(task, &states, &fit.inputs);
    // The export follows what the plant drove.
    assert!(
        outcome.max_position_dev_m < 0.1,
        "{}",
        outcome.max_position_dev_m
    );
    assert_eq!(states.len(), 31);
    assert_eq!(task.vehicle, BMW_320I);
    let wx1 = &outcome.costs[0];
    assert_eq!(wx1.name, "WX1");
    assert!(wx1.total > 0.0 && wx1.total.is_finite());
}

#[test]
fn highway_passes_the_parked_car_ahead_of_the_one_behind() {
    let (sc, s, outcome, states) = run("DEU_Test-1_1_T-1");
    assert!(s.audit.safe, "{:?}", s.audit.failures);
    assert_eq!(s.audit.collisions.contacts, 0);
    assert!(s.left_lane_s.is_some() && s.returned_s.is_some());
    let goal = outcome
        .goal_reached
        .expect("reached the goal lanelet in time");
    assert!((3.5..=4.0).contains(&goal.t_s), "{goal:?}");
    let task = sc.commonroad.as_ref().unwrap();
    let fit = sim::commonroad::solution::fit_ks(task, &s.ego_trace, sc.duration_s);
    assert_ks_consistent(task, &states, &fit.inputs);
}

#[test]
fn ramp_merge_keeps_off_the_ramp_and_reaches_the_goal() {
    let (_sc, s, outcome, _) = run("ZAM-Ramp-1_1-T-1");
    assert!(s.audit.safe, "{:?}", s.audit.failures);
    assert_eq!(s.audit.road.departure_steps, 0);
    assert!(outcome.goal_reached.is_some());
}

#[test]
fn a_malformed_commonroad_file_names_itself_and_the_element() {
    let dir = std::env::temp_dir().join(format!("tvapf-cr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.xml");
    let text = std::fs::read_to_string(scenario("ZAM_Over-1_1"))
        .unwrap()
        .replace(
            "<velocity>\n            <exact>20</exact>",
            "<velocity>\n            <exact>fast</exact>",
        );
    std::fs::write(&bad, text).unwrap();
    let e = Scenario::load(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.xml") && e.contains("not a number"), "{e}");
    let junction = dir.join("junction.xml");
    let text = std::fs::read_to_string(scenario("DEU_Test-1_1_T-1"))
        .unwrap()
        .replace(
            "<successor ref=\"3\"/>",
            "<successor ref=\"3\"/><successor ref=\"4\"/>",
        );
    std::fs::write(&junction, text).unwrap();
    let e = Scenario::load(&junction).unwrap_err().to_string();
    assert!(e.contains("forks") && e.contains("not supported"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// ZAM_Over-1_1 with its obstacle moved along the road and the ego's
/// speed changed: the overtake stays safe, with no contact and no zone
/// entry. Outside this grid (README, "CommonRoad scenarios"): the
/// obstacle 10 m nearer at 17 m/s and more is a collision no plan within
/// the planner's bounds avoids, and 5 m nearer at 20–23 m/s (or the
/// file's position at 23 m/s) the NMPC's lateral error in the sharper
/// swerve (0.5–0.65 m) takes the ego into the obstacle's zone, though not
/// into the obstacle.
#[test]
fn the_blocking_obstacle_moved_and_the_ego_faster_or_slower_stays_safe() {
    let path = scenario("ZAM_Over-1_1");
    let doc = roads::commonroad::document::load(&path).unwrap();
    let road = roads::commonroad::road_from_document(&doc).unwrap().road;
    let o = &doc.obstacles[0];
    let f = road
        .path
        .to_frenet(o.initial.position[0], o.initial.position[1])
        .unwrap();
    let mut failures = Vec::new();
    for (dx, speeds) in [
        (0.0, &[14.0, 17.0, 20.0][..]),
        (5.0, &[14.0, 17.0, 20.0, 23.0]),
        (10.0, &[14.0, 17.0, 20.0, 23.0]),
        (20.0, &[14.0, 17.0, 20.0, 23.0]),
        (-5.0, &[14.0, 17.0]),
    ] {
        for &v in speeds {
            let mut variant = doc.clone();
            let pose = road.path.to_cartesian(f.s + dx, f.d).unwrap();
            let st = &mut variant.obstacles[0].initial;
            st.position = [pose.x, pose.y];
            st.orientation_rad = pose.heading;
            variant.planning_problems[0].initial.velocity_mps = v;
            let sc = sim::commonroad::scenario::scenario_from_document(&variant, &path).unwrap();
            let s = sim::closed_loop::run(&sc, false).unwrap();
            let a = &s.audit;
            if !a.safe || a.collisions.contacts > 0 {
                failures.push(format!("dx {dx} m, {v} m/s: {:?}", a.failures));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
