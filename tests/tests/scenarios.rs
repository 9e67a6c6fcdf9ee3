//! Physics in the loop: every shipped scenario passes its audit, and makes
//! the decision its situation calls for.

use std::path::PathBuf;

use sim::scenario::Scenario;
use sim::summary::RunSummary;

fn run(name: &str) -> RunSummary {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(format!("{name}.toml"));
    let summary = sim::closed_loop::run(&Scenario::load(&path).unwrap(), false).unwrap();
    let a = &summary.audit;
    eprintln!(
        "{name}: pass {} {:?}; clearance {:.2} m; left {:?} back {:?}; met {:?}; passed {:?}",
        a.pass,
        a.failures,
        a.collisions.min_clearance_m,
        summary.left_lane_s,
        summary.returned_s,
        summary.met,
        summary.passed
    );
    assert!(a.pass, "{name}: {:?}", a.failures);
    assert!(a.soundness.checks > 0 && a.plan_safety.zone_checks > 0);
    summary
}

fn met(s: &RunSummary, id: &str) -> f64 {
    s.met
        .iter()
        .find(|m| m.actor == id)
        .unwrap_or_else(|| panic!("{id} never met the ego"))
        .t_s
}

#[test]
fn fig3_overtakes_when_b_is_far_behind() {
    let s = run("fig3_overtake");
    assert!(s.passed.contains(&"A".to_string()));
    assert!(
        s.left_lane_s.unwrap() < 10.0,
        "overtook late: {:?}",
        s.left_lane_s
    );
}

#[test]
fn paper_road_with_v2x_overtakes_once_o1_has_passed() {
    let s = run("paper_overtake_v2x");
    let left = s.left_lane_s.expect("overtook");
    assert!(left > met(&s, "O1"), "left at {left} s, before O1 passed");
    assert!(s.passed.contains(&"L1".to_string()));
    assert!(s.returned_s.is_some_and(|r| r > left));
}

#[test]
fn fig3_waits_for_b_when_it_is_close() {
    let s = run("fig3_keep_lane");
    let b = met(&s, "B");
    let left = s.left_lane_s.expect("overtook once B had passed");
    assert!(
        left > b,
        "left its lane at {left} s, before B passed at {b} s"
    );
}

#[test]
fn blocked_lane_waits_for_the_oncoming_car_then_passes() {
    let s = run("blocked_lane");
    let o1 = met(&s, "O1");
    let left = s.left_lane_s.expect("passed the stopped car");
    assert!(
        left > o1,
        "left its lane at {left} s, before O1 passed at {o1} s"
    );
    assert!(s.passed.contains(&"S".to_string()));
}

#[test]
fn curved_opendrive_road_overtakes_within_the_limits() {
    let s = run("curved_opendrive");
    assert!(s.passed.contains(&"L1".to_string()));
    let l = s.audit.comfort.limits.unwrap();
    assert!(s.audit.comfort.max_abs_yaw_rate_rps <= 1.1 * l.yaw_rate_max_rps);
}

/// The blocked lane with RSS as a verdict input (`[audit]`): the ego
/// swerves around the parked S closer than RSS's braking distance, which
/// the default audit reports and this one fails on.
#[test]
fn blocked_lane_fails_only_when_rss_counts_in_the_verdict() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/blocked_lane.toml");
    let text = std::fs::read_to_string(&path).unwrap() + "\n[audit]\nrss_in_verdict = true\n";
    let sc = Scenario::parse(&text, &path).unwrap();
    assert!(sc.audit.rss_in_verdict && !sc.audit.ttc_in_verdict);
    let a = sim::closed_loop::run(&sc, false).unwrap().audit;
    let rss = &a.metrics.rss.longitudinal;
    assert!(rss.time_s > 0.0 && rss.episodes[0].actor == "S", "{rss:?}");
    assert!(!a.safe);
    assert_eq!(a.safety_failures.len(), 1, "{:?}", a.safety_failures);
    assert!(a.safety_failures[0].starts_with("RSS longitudinal:"));
    let check = a
        .checks
        .iter()
        .find(|c| c.name == "RSS longitudinal")
        .unwrap();
    assert_eq!(check.measured, Some(rss.time_s));
}

/// The rescue stage (`planner/src/ltp/rescue.rs`) in the loop, on the
/// oracle's lead_oncoming/272 (see the scenario): the first instance
/// follows on the patient retry's plan (with `rescue = false` it falls
/// back), the plant drives it, and the audit's checks of every plan
/// against every actor's set and of every contact pass.
#[test]
fn close_behind_lead_follows_on_a_rescued_plan_then_overtakes() {
    let s = run("close_behind_lead");
    let first = &s.ltp[0];
    assert_eq!(
        first.winner,
        Some(planner::ltp::Hypothesis::PatientRetry),
        "{first:?}"
    );
    assert_eq!(s.audit.collisions.contacts, 0);
    assert!(s.passed.contains(&"L".to_string()));
    assert!(s.left_lane_s.unwrap() > met(&s, "O0"));
}

/// Two cases of `sweeps/close_behind_lead.toml` that found gaps, kept as
/// tests. c0051: behind a 3 m/s lead, a keep-lane plan swings its heading
/// to brake; with the road bounds on the rear axle only its front corner
/// left the road (once the fallback braked at −4 m/s²). c0121: the
/// adversarial lead brakes at its limit; comfort braking fails, and the
/// fallback brakes at the Safe-Stop set's −4 m/s² (Eq. 16), not at the
/// emergency −6 m/s²; stopped behind the stopped lead, its fallbacks
/// counted as emergency ones, 151 of them, while every candidate was the
/// same standstill.
#[test]
fn close_behind_lead_cases_stay_on_the_road_and_brake_at_the_safe_stop_set() {
    for (id, s) in close_behind_lead_cases(&["c0051", "c0121"]) {
        let a = &s.audit;
        eprintln!(
            "{id}: safe {} {:?}; fallbacks {} ({} at the emergency deceleration)",
            a.safe, a.failures, a.plan_safety.fallbacks, a.comfort.emergency_fallbacks
        );
        assert!(a.safe, "{id}: {:?}", a.safety_failures);
        assert_eq!(a.road.departure_steps, 0, "{id}");
        assert_eq!(a.collisions.contacts, 0, "{id}");
        assert!(a.plan_safety.fallbacks > 0, "{id}: no fallback to check");
        assert_eq!(a.comfort.emergency_fallbacks, 0, "{id}");
    }
}

/// sweeps/close_behind_lead.toml's c0100 and c0121: the adversarial lead
/// stops ahead of the ego, which stops behind it. Its zone, spread over
/// ~100 m by the speed it may drive off at, reached 4.5 % of that behind
/// the lead in Eq. (7)'s shape, over the stopped ego at the horizon's
/// last steps: every plan was infeasible, and the ego sat in unverified
/// fallbacks for good, 150 of them in each case. With the zone of a
/// stopped actor trimmed at its rear (`planner::tvapf::TRIM_BELOW_MPS`)
/// it waits on plans, and every fallback it takes is verified.
#[test]
fn behind_a_lead_that_stops_the_ego_waits_on_plans_not_in_fallbacks() {
    for (id, s) in close_behind_lead_cases(&["c0100", "c0121"]) {
        let ps = &s.audit.plan_safety;
        eprintln!(
            "{id}: {} instances, {} fallbacks ({} verified)",
            s.audit.solvers.ltp_instances, ps.fallbacks, ps.fallbacks_verified
        );
        assert!(s.audit.safe, "{id}: {:?}", s.audit.safety_failures);
        assert_eq!(ps.fallbacks, ps.fallbacks_verified, "{id}");
        assert!(ps.fallbacks < 10, "{id}: {} fallbacks", ps.fallbacks);
    }
}

/// sweeps/close_behind_lead.toml's c0075: from 10 m/s, 4.8 m behind the
/// adversarial lead, the ego's emergency stop ends 2.43 m behind its
/// bumper, 0.57 m inside the rear of its zone's rectangle (σ_s = 3 m), and
/// the lead stays stopped. Every instance after that fell back unverified
/// (200 in all). sweeps/stopped_close_behind.toml's c0001: creeping at
/// 1.5 m/s, the ego stops 0.85 m from a stopped lead's bumper (200 as
/// well, also under a hold capped at σ_s). With the stopped lead's zone
/// held where the ego stands (`planner::tvapf::Tvapf::hold_behind`) it
/// waits on plans: the only fallbacks are those while it brakes, and the
/// executed plans are checked against the held zones without an entry.
#[test]
fn stopped_inside_a_stopped_lead_s_margin_the_ego_waits_on_plans() {
    let runs =
        close_behind_lead_cases(&["c0075"]).chain(sweep_cases("stopped_close_behind", &["c0001"]));
    for (id, s) in runs {
        let ps = &s.audit.plan_safety;
        eprintln!(
            "{id}: {} instances, {} fallbacks ({} verified), {} zone checks",
            s.audit.solvers.ltp_instances, ps.fallbacks, ps.fallbacks_verified, ps.zone_checks
        );
        assert!(s.audit.safe, "{id}: {:?}", s.audit.safety_failures);
        assert!(ps.fallbacks <= 20, "{id}: {} fallbacks", ps.fallbacks);
        assert!(s.audit.solvers.ltp_instances > ps.fallbacks + 5, "{id}");
        assert!(ps.zone_checks > 100, "{id}: {} zone checks", ps.zone_checks);
        assert!(ps.zone_entries.is_empty(), "{id}");
    }
}

/// The closed-loop runs of these cases of sweeps/close_behind_lead.toml.
fn close_behind_lead_cases<'a>(
    ids: &'a [&'a str],
) -> impl Iterator<Item = (&'a str, sim::summary::RunSummary)> + 'a {
    sweep_cases("close_behind_lead", ids)
}

/// The closed-loop runs of these cases of sweeps/`spec`.toml.
fn sweep_cases<'a>(
    spec: &str,
    ids: &'a [&'a str],
) -> impl Iterator<Item = (&'a str, sim::summary::RunSummary)> + 'a {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../sweeps/{spec}.toml"));
    let spec = sim::sweep::spec::Spec::load(&path).unwrap();
    ids.iter().map(move |&id| {
        let case = spec.case_by_id(id).unwrap();
        let (_, scenario) = sim::sweep::scenario(&spec, &case).unwrap();
        (id, sim::closed_loop::run(&scenario, false).unwrap())
    })
}
