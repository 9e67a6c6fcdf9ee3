//! The LTP decides by optimising: the paper's Fig. 3 highway pair and its
//! two-way road with oncoming traffic, plus the verified fallback.

use planner::ltp::{EgoInput, Ltp, Maneuver, Plan, PlanStatus};
use planner::reachable::Direction;
use planner::tvapf::{Actor, EgoShape, Tvapf};
use planner::PlannerConfig;
use roads::{LaneLayout, LaneSpec, Road};

fn actor(id: &str, s: f64, d: f64, v: f64, direction: Direction) -> Actor {
    Actor::new(id, s, d, v, direction)
}

fn ego(s: f64, d: f64, v: f64) -> EgoInput {
    EgoInput::new([s, d, 0.0, v])
}

/// Two lanes, both along +s (lane −2 on the right, centre d = −6; lane −1
/// on the left, centre −2).
fn highway() -> Road {
    Road::through_points("highway", &[[0.0, 0.0], [2000.0, 0.0]], |l| {
        LaneLayout::uniform(
            l,
            &[],
            &[
                LaneSpec::driving(Direction::Same, 4.0, 12.5),
                LaneSpec::driving(Direction::Same, 4.0, 12.5),
            ],
        )
    })
    .unwrap()
}

/// The plan's footprint rectangles never touch any actor's TVAPF zone.
fn outside_every_zone(plan: &Plan, road: &Road, actors: &[Actor]) {
    let config = PlannerConfig::default();
    let t = Tvapf::new(actors, &EgoShape::default(), &config, road);
    for (j, x) in plan.trajectory.xi.iter().enumerate() {
        // Feasible to the SQP's tolerance; the rectangles strictly.
        assert!(
            t.violation(j, x[0], x[1]) <= config.feasibility_tol,
            "step {j}: inside a zone at {x:?}: {}",
            t.violation(j, x[0], x[1])
        );
        for a in &t.actors {
            assert!(
                !a.zones[j].contains(x[0], x[1]),
                "step {j}: in {}'s rectangle",
                a.id
            );
        }
    }
}

fn report(name: &str, plan: &Plan) {
    eprintln!(
        "{name}: {:?} {:?} via {:?}, cost {:.1}, violation {:.1e}, {:.1} ms",
        plan.status,
        plan.maneuver,
        plan.winner,
        plan.cost,
        plan.max_violation,
        plan.time_s * 1e3
    );
}

/// Fig. 3's highway: the ego at 12 m/s in the right lane 60 m behind A
/// (6 m/s), B in the left lane at `b_s` [m] (12.5 m/s).
fn fig3(b_s: f64, config: PlannerConfig, name: &str) -> (Road, [Actor; 2], Plan) {
    let road = highway();
    let actors = [
        actor("A", 160.0, -6.0, 6.0, Direction::Same),
        actor("B", b_s, -2.0, 12.5, Direction::Same),
    ];
    let mut ltp = Ltp::new(config).unwrap();
    let plan = ltp
        .plan(&road, &ego(100.0, -6.0, 12.0), &actors, 0.0)
        .unwrap();
    report(name, &plan);
    (road, actors, plan)
}

#[test]
fn fig3_overtakes_when_b_is_far_behind() {
    let (road, actors, plan) = fig3(-200.0, PlannerConfig::default(), "fig3 far");
    assert_eq!(plan.status, PlanStatus::Converged);
    assert_eq!(plan.maneuver, Maneuver::Overtake);
    outside_every_zone(&plan, &road, &actors);
    // Back in the right lane by the end (terminal set).
    let last = plan.trajectory.xi.last().unwrap();
    assert!((last[1] + 6.0).abs() < 0.31, "ends at d = {}", last[1]);
}

/// Held to B's worst case over the whole horizon (the paper's reading),
/// B could be dawdling beside A at any time, so the ego stays behind A.
#[test]
fn fig3_keeps_lane_when_b_is_close() {
    let config = PlannerConfig {
        worst_case_window_s: 35.0,
        ..PlannerConfig::default()
    };
    let (road, actors, plan) = fig3(95.0, config, "fig3 close");
    assert!(matches!(
        plan.status,
        PlanStatus::Converged | PlanStatus::FeasibleNotConverged
    ));
    assert_eq!(plan.maneuver, Maneuver::Follow);
    outside_every_zone(&plan, &road, &actors);
    for x in &plan.trajectory.xi {
        assert!((x[1] + 6.0).abs() < 1.0, "left the right lane: {x:?}");
    }
}

/// Held to B's worst case only for the first 5 s (the default window),
/// the ego lets B pass, then pulls out behind it: while it is in the left
/// lane it stays behind B's constant-speed position, and within the window
/// it does not leave its lane while B could be beside it.
#[test]
fn fig3_with_b_close_overtakes_behind_b_after_the_window() {
    let config = PlannerConfig::default();
    let (road, actors, plan) = fig3(95.0, config.clone(), "fig3 close, windowed");
    assert_eq!(plan.status, PlanStatus::Converged);
    assert_eq!(plan.maneuver, Maneuver::Overtake);
    outside_every_zone(&plan, &road, &actors);
    let mut out = false;
    for (j, x) in plan.trajectory.xi.iter().enumerate() {
        let t = j as f64 * config.dt_s;
        if x[1] > -4.0 {
            out = true;
            assert!(t > config.worst_case_window_s, "out at {t} s: {x:?}");
            assert!(x[0] < 95.0 + 12.5 * t - 4.5, "beside B at {t} s: {x:?}");
        }
    }
    assert!(out);
}

#[test]
fn two_way_road_waits_for_the_oncoming_car_then_overtakes() {
    let road = Road::paper();
    let lead = actor("L1", 160.0, -2.0, 3.0, Direction::Same);
    let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
    // O1 oncoming within overtaking sight distance.
    let near = [
        lead.clone(),
        actor("O1", 400.0, 2.0, 8.0, Direction::Opposite),
    ];
    let plan = ltp
        .plan(&road, &ego(100.0, -2.0, 8.33), &near, 0.0)
        .unwrap();
    report("oncoming near", &plan);
    assert_eq!(plan.maneuver, Maneuver::Follow);
    outside_every_zone(&plan, &road, &near);
    for x in &plan.trajectory.xi {
        assert!(x[1] < -0.5, "moved into the oncoming lane: {x:?}");
    }
    // Once O1 has passed the ego, the overtake is on.
    let passed = [lead, actor("O1", 60.0, 2.0, 8.0, Direction::Opposite)];
    let plan = ltp
        .plan(&road, &ego(100.0, -2.0, 8.33), &passed, 5.0)
        .unwrap();
    report("oncoming passed", &plan);
    assert_eq!(plan.maneuver, Maneuver::Overtake);
    outside_every_zone(&plan, &road, &passed);
}

#[test]
fn no_feasible_plan_gives_the_safe_stop_fallback() {
    let road = Road::paper();
    let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
    // A feasible first instance: an empty road.
    let first = ltp.plan(&road, &ego(100.0, -2.0, 12.0), &[], 0.0).unwrap();
    assert_eq!(first.status, PlanStatus::Converged);
    // Then a stopped car appears 10 m ahead with oncoming traffic beside:
    // nothing can avoid its zone.
    let blocked = [
        actor("S", 125.0, -2.0, 0.0, Direction::Same),
        actor("O", 140.0, 2.0, 10.0, Direction::Opposite),
    ];
    let plan = ltp
        .plan(&road, &ego(106.0, -2.0, 12.0), &blocked, 0.5)
        .unwrap();
    report("blocked", &plan);
    assert_eq!(plan.status, PlanStatus::Fallback);
    assert_eq!(plan.maneuver, Maneuver::Stop);
    assert!(plan.fallback_verified.is_some());
    let last = plan.trajectory.xi.last().unwrap();
    assert!(
        last[3] < 1e-6,
        "the fallback ends stopped, at {} m/s",
        last[3]
    );
    // The previous plan's continuation runs into the newly seen car, so
    // the fallback is the immediate Safe-Stop from the current state, and
    // the check says it cannot avoid the zone either.
    assert_eq!(plan.trajectory.xi[0], [106.0, -2.0, 0.0, 12.0]);
    assert_eq!(plan.fallback_verified, Some(false));
}

/// 300 m of straight road whose second lane section (from s = 150 m) has
/// shoulders only.
fn road_that_stops_being_drivable() -> Road {
    let lane = |id: i32, kind: &str| {
        format!(
            r#"<lane id="{id}" type="{kind}"><width sOffset="0" a="3.5" b="0" c="0" d="0"/></lane>"#
        )
    };
    let section = |s: f64, kind: &str| {
        format!(
            r#"<laneSection s="{s}"><left>{}</left><center><lane id="0" type="none"/></center><right>{}</right></laneSection>"#,
            lane(1, kind),
            lane(-1, kind)
        )
    };
    let xml = format!(
        r#"<OpenDRIVE><header revMajor="1" revMinor="6"/>
<road id="1" length="300" junction="-1" rule="RHT">
<planView><geometry s="0" x="0" y="0" hdg="0" length="300"><line/></geometry></planView>
<lanes>{}{}</lanes></road></OpenDRIVE>"#,
        section(0.0, "driving"),
        section(150.0, "shoulder")
    );
    roads::load_road_str(&xml, "ends_drivable", None, roads::ImportOptions::default()).unwrap()
}

#[test]
fn the_road_ends_where_its_last_driving_lane_ends() {
    let road = road_that_stops_being_drivable();
    assert!((road.drivable_end_m() - 150.0).abs() < 1e-9);
    assert!(
        road.warnings.iter().any(|w| w.contains("no driving lane")),
        "{:?}",
        road.warnings
    );
    let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
    for s0 in [60.0, 120.0] {
        let plan = ltp.plan(&road, &ego(s0, -1.75, 8.0), &[], 0.0).unwrap();
        report("ends drivable", &plan);
        let front = EgoShape::default().front_m;
        let end = plan.trajectory.xi.last().unwrap();
        assert!(
            end[0] + front <= 150.0 + 1e-3 && end[3] < 0.5,
            "from s = {s0}: ends at {end:?}"
        );
    }
}

/// With `lateral_accel_bound_mps2`, the plan's lateral acceleration
/// ν·(ω + κν) stays within it at every stage: a vehicle whose yaw-rate
/// bound allows sharp swerves (CommonRoad's BMW 320i, 0.5 rad/s) pulling
/// out at 12 m/s round a van stopped 30 m ahead asks 2.4 m/s² without
/// it, and keeps to 1.5 m/s² with it.
#[test]
fn the_lateral_acceleration_bound_holds_at_every_stage() {
    let urdf =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../vehicles/urdf/bmw_320i.urdf");
    let plan_with = |bound: Option<f64>| {
        let inst: planner::instance::Instance = serde_json::from_value(serde_json::json!({
            "road": {"builtin": "paper"},
            "ego": {"s": 100.0, "d": -2.0, "v": 12.0, "urdf": urdf},
            "actors": [{"id": "V", "s": 130.0, "d": -2.0, "speed_mps": 0.0,
                        "direction": "same", "length_m": 5.3, "width_m": 2.0}],
            "config": {"phantoms": {"enabled": false}, "lateral_accel_bound_mps2": bound}
        }))
        .unwrap();
        let l = inst.resolve(std::path::Path::new(".")).unwrap();
        let mut ltp = Ltp::new(l.config.clone()).unwrap();
        let plan = ltp.plan(&l.road, &l.ego, &l.actors, 0.0).unwrap();
        report(&format!("lateral bound {bound:?}"), &plan);
        let lateral: Vec<f64> = plan
            .trajectory
            .lam
            .iter()
            .zip(&plan.trajectory.xi)
            .map(|(u, x)| (x[3] * (u[1] + l.road.path.curvature(x[0]) * x[3])).abs())
            .collect();
        (plan, lateral.into_iter().fold(0.0, f64::max))
    };
    let (free, free_max) = plan_with(None);
    assert_eq!(free.maneuver, Maneuver::Overtake);
    assert!(
        free_max > 2.0,
        "without the bound the plan asks {free_max:.2} m/s²"
    );
    let (bounded, bounded_max) = plan_with(Some(1.5));
    assert_eq!(bounded.maneuver, Maneuver::Overtake);
    assert!(bounded_max <= 1.5 + 1e-3, "{bounded_max:.4} m/s²");
}
