//! Physics in the loop: the paper's Section 6 scenario end to end on the
//! Rapier plant (LTP, resampling, NMPC, actuators, physics), with its audit.

use sim::scenario::Scenario;

#[test]
fn paper_overtake_closed_loop() {
    let summary = sim::closed_loop::run(&Scenario::paper_overtake(), false).unwrap();
    for r in &summary.ltp {
        eprintln!(
            "t {:>4.1} s  {:?} {:?} via {:?}  ego s {:.1} d {:.2} v {:.2}  known {:?}  {:.1} ms",
            r.t_s,
            r.status,
            r.maneuver,
            r.winner,
            r.ego.s_m,
            r.ego.d_m,
            r.ego.speed_mps,
            r.known,
            r.solve_time_s * 1e3
        );
    }
    let a = &summary.audit;
    eprintln!(
        "{}",
        serde_json::to_string_pretty(&serde_json::json!({
            "pass": a.pass, "failures": a.failures, "collisions": a.collisions,
            "soundness_checks": a.soundness.checks, "soundness_violations": a.soundness.violations.len(),
            "zone_checks": a.plan_safety.zone_checks, "zone_entries": a.plan_safety.zone_entries.len(),
            "min_edge_margin_m": a.road.min_edge_margin_m, "tracking": a.tracking, "solvers": a.solvers,
            "accel_long": a.comfort.max_abs_accel_long_filtered_mps2, "accel_lat": a.comfort.max_abs_accel_lat_filtered_mps2,
            "metrics": a.metrics,
            "jerk": a.comfort.max_abs_jerk_mps3, "yaw_rate": a.comfort.max_abs_yaw_rate_rps,
            "met": summary.met, "left": summary.left_lane_s, "returned": summary.returned_s,
            "passed": summary.passed, "final": summary.final_ego, "real_time_factor": a.real_time_factor,
        }))
        .unwrap()
    );
    assert!(a.pass, "audit failed: {:?}", a.failures);
    assert_eq!(a.collisions.contacts, 0);
    assert!(a.soundness.checks > 100 && a.soundness.violations.is_empty());
    assert!(a.plan_safety.zone_checks > 100 && a.plan_safety.zone_entries.is_empty());
    // Every instance found a feasible plan; the NMPC never fell back.
    for r in &summary.ltp {
        assert!(
            matches!(
                r.status,
                planner::ltp::PlanStatus::Converged
                    | planner::ltp::PlanStatus::FeasibleNotConverged
            ),
            "instance at {} s: {:?}",
            r.t_s,
            r.status
        );
    }
    assert_eq!(a.solvers.nmpc_fallbacks, 0);
    // O1 drives off the start of the road at about 56 s and leaves the
    // world there (no NaN states, no fall off the road's edge).
    let o1_left = summary.left_world.iter().find(|l| l.actor == "O1");
    assert!(
        o1_left.is_some_and(|l| (50.0..60.0).contains(&l.t_s)),
        "{:?}",
        summary.left_world
    );
    assert_eq!(a.actor_contacts.contacts, 0);
    // The paper's narrative (Section 6). The LTP learns of L1 and O1 at
    // 15 s (200 m range, no V2X).
    let first_known = |id: &str| {
        summary
            .ltp
            .iter()
            .find(|r| r.known.iter().any(|k| k == id))
            .map(|r| r.t_s)
    };
    assert_eq!(first_known("L1"), Some(15.0));
    assert_eq!(first_known("O1"), Some(15.0));
    // At 20 and 25 s it delays the overtake: each plan stays in lane for
    // at least this instance's 5 s (following, or a lane change planned
    // for later); at 30 s the overtake is planned ("even the worst case
    // prediction ... allows the ego to perform the overtake"), its lane
    // change some seconds on.
    for r in summary
        .ltp
        .iter()
        .filter(|r| (20.0..=30.0).contains(&r.t_s))
    {
        let wait = if r.t_s < 29.0 { 5.0 } else { 4.0 };
        assert!(
            r.lane_change_in_s.is_none_or(|dt| dt >= wait),
            "at {} s the plan changes lane in {:?} s",
            r.t_s,
            r.lane_change_in_s
        );
    }
    // It slows behind L1 meanwhile (the paper: to 8.6 m/s).
    let left = summary.left_lane_s.expect("the ego overtook");
    let v_min = a
        .comfort
        .speed_profile
        .iter()
        .filter(|p| (15.0..left).contains(&p.t_s))
        .map(|p| p.speed_mps)
        .fold(f64::INFINITY, f64::min);
    assert!((6.0..10.0).contains(&v_min), "slowed to {v_min} m/s");
    // It leaves its lane only after O1 has passed, passes L1, and is back
    // in its lane by 55 s; O2 is known during the overtake and passes the
    // ego after it is back.
    let met = |id: &str| {
        summary
            .met
            .iter()
            .find(|m| m.actor == id)
            .unwrap_or_else(|| panic!("{id} never met the ego"))
            .t_s
    };
    assert!(
        left > met("O1"),
        "left its lane at {left} s, before O1 passed"
    );
    let back = summary.returned_s.expect("back in its lane");
    assert!(back > left && back <= 55.0, "back at {back} s");
    assert!(summary
        .ltp
        .iter()
        .any(|r| r.t_s < back && r.t_s > left - 5.0 && r.known.iter().any(|k| k == "O2")));
    assert!(met("O2") > back, "O2 passed at {} s", met("O2"));
    assert_eq!(summary.passed, vec!["L1".to_string()]);
    let (d, v) = (summary.final_ego.d_m, summary.final_ego.speed_mps);
    assert!((d + 2.0).abs() < 0.5, "ended at d = {d}");
    assert!((v - 12.0).abs() < 1.0, "ended at {v} m/s");
    // Table 1's acceleration held (the verdict allows a 10 % margin).
    assert!(a.comfort.max_abs_accel_long_filtered_mps2 <= 0.95);
    assert!(a.comfort.max_abs_accel_lat_filtered_mps2 <= 1.2);
}

#[test]
fn the_same_scenario_gives_the_same_run() {
    let a = sim::closed_loop::run(&Scenario::paper_overtake(), false).unwrap();
    let b = sim::closed_loop::run(&Scenario::paper_overtake(), false).unwrap();
    assert_eq!(a.final_ego, b.final_ego);
    assert_eq!(
        a.audit.collisions.min_clearance_m,
        b.audit.collisions.min_clearance_m
    );
    let decisions = |s: &sim::summary::RunSummary| {
        s.ltp
            .iter()
            .map(|r| (r.maneuver, r.ego))
            .collect::<Vec<_>>()
    };
    assert_eq!(decisions(&a), decisions(&b));
}
