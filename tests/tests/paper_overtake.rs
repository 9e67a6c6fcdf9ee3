//! Physics in the loop: the paper's Section 6 scenario end to end on the
//! Rapier plant (LTP, resampling, NMPC, actuators, physics).

use sim::scenario::Scenario;

#[test]
fn paper_overtake_closed_loop() {
    let summary = sim::closed_loop::run(&Scenario::paper_overtake()).unwrap();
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
    eprintln!(
        "collisions {}, min clearance {:.2} m ({} at {:.1} s), passed {:?}, final {:?}, nmpc fallbacks {}/{}, max lateral error {:.3} m, |a_long| {:.2}, |a_lat| {:.2}, real-time factor {:.1}",
        summary.collisions,
        summary.min_clearance_m,
        summary.min_clearance_actor,
        summary.min_clearance_t_s,
        summary.passed,
        summary.final_ego,
        summary.nmpc_fallbacks,
        summary.nmpc_steps,
        summary.max_lateral_error_m,
        summary.max_abs_accel_long_mps2,
        summary.max_abs_accel_lat_mps2,
        summary.real_time_factor
    );
    eprintln!(
        "met {:?}, left its lane at {:?}, raw |a_lat| {:.2}",
        summary.met, summary.left_lane_s, summary.max_abs_accel_lat_raw_mps2
    );
    assert_eq!(
        summary.collisions, 0,
        "collision at {:?}",
        summary.first_contact_s
    );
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
    assert_eq!(summary.nmpc_fallbacks, 0);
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
    assert_eq!(summary.passed, vec!["L1".to_string()]);
    let [_, d, _, v] = summary.final_ego;
    assert!((d + 2.0).abs() < 0.5, "ended at d = {d}");
    assert!((v - 12.0).abs() < 1.0, "ended at {v} m/s");
    // Table 1 acceleration limits (the plant's measured accelerations, with
    // a margin for the suspension's pitch transients).
    assert!(summary.max_abs_accel_long_mps2 < 1.5);
    assert!(summary.max_abs_accel_lat_mps2 < 1.5);
}

#[test]
fn the_same_scenario_gives_the_same_run() {
    let a = sim::closed_loop::run(&Scenario::paper_overtake()).unwrap();
    let b = sim::closed_loop::run(&Scenario::paper_overtake()).unwrap();
    assert_eq!(a.final_ego, b.final_ego);
    assert_eq!(a.min_clearance_m, b.min_clearance_m);
    let decisions = |s: &sim::closed_loop::RunSummary| {
        s.ltp
            .iter()
            .map(|r| (r.maneuver, r.ego))
            .collect::<Vec<_>>()
    };
    assert_eq!(decisions(&a), decisions(&b));
}
