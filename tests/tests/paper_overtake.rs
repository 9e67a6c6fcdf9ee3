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
            r.ego[0],
            r.ego[1],
            r.ego[3],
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
            "accel_long": a.comfort.max_abs_accel_long_mps2, "accel_lat": a.comfort.max_abs_accel_lat_mps2,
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
    // The overtake waits for O1: the ego leaves its lane only after O1 has
    // passed it, then passes L1 and ends back in its lane near the
    // reference speed.
    let o1_met = summary
        .met
        .iter()
        .find(|(id, _)| id == "O1")
        .expect("O1 met the ego")
        .1;
    let left = summary.left_lane_s.expect("the ego overtook");
    assert!(
        left > o1_met,
        "left its lane at {left} s, before O1 passed at {o1_met} s"
    );
    assert!(summary.returned_s.is_some_and(|r| r > left));
    assert_eq!(summary.passed, vec!["L1".to_string()]);
    let [_, d, _, v] = summary.final_ego;
    assert!((d + 2.0).abs() < 0.5, "ended at d = {d}");
    assert!((v - 12.0).abs() < 1.0, "ended at {v} m/s");
    // Table 1's acceleration held (the verdict allows a 10 % margin).
    assert!(a.comfort.max_abs_accel_long_mps2 <= 0.95);
    assert!(a.comfort.max_abs_accel_lat_mps2 <= 1.2);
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
    let decisions = |s: &sim::closed_loop::RunSummary| {
        s.ltp
            .iter()
            .map(|r| (r.maneuver, r.ego))
            .collect::<Vec<_>>()
    };
    assert_eq!(decisions(&a), decisions(&b));
}
