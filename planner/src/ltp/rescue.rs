//! The rescue stage: solved only when every hypothesis of an instance
//! ended infeasible, before the instance falls back (`fallback.rs`, a
//! braking manoeuvre). The oracle (`exhaustive.rs`) found feasible plans in
//! such instances, of two kinds the regular hypotheses give up on (issue
//! 17; README, "The oracle"):
//!
//! - **An in-lane stop that needs patience.** Arriving fast behind a lead,
//!   the keep-lane solve's QPs need their slacks for more than
//!   `sqp_relaxed_streak` iterations before its stop behind the lead's
//!   worst case becomes feasible: the regular stage gives it up after
//!   four (lead_oncoming/272: infeasible by 0.13 m after 4 iterations,
//!   feasible after 8). [`Hypothesis::PatientRetry`] continues the
//!   least infeasible keep-lane or previous-plan solve from its last
//!   iterate with the limits below.
//! - **A pass that must be slower.** 74 m behind a lead 9.6 m/s slower,
//!   no plan stops in the lane and the overtake at the reference speed
//!   stays 0.035 m inside a zone; at three quarters of it the pass fits
//!   (lead_oncoming/232, 26 iterations). [`Hypothesis::SlowOvertake`].
//!
//! Both are near misses: the regular solve they resume or slow down ended
//! within [`NEAR_MISS`] of feasible (/272: 0.13, /276: 0.03, /232's
//! overtake: 0.035). Far from it, the rescue found nothing on any instance
//! tried (`paper_fallback.json`'s keep-lane: 0.31; the out-of-bounds
//! sweep's fallbacks, 0.5–18) and only doubled the time of instances that
//! fall back anyway (out_of_bounds c0085 at 26.2 s: 190 → 380 ms), so
//! those are not rescued.
//!
//! The regular stage keeps its early exits: lifting them for every
//! hypothesis made the median instance 60 % slower for no decision that
//! changed, while here they are lifted only where the alternative is
//! emergency braking. The stage never makes a plan less safe: whatever it
//! finds is a solve of the same FHOCP, with the same hard TVAPF rows and
//! terminal set, and wins only when feasible.

use super::hypotheses::{self, Hypothesis};
use super::problem::Problem;
use super::sqp::SolveResult;
use super::{all_infeasible, solve_all};
use crate::config::PlannerConfig;

/// Relaxed QPs in a row a rescue solve may take (the oracle's).
const RELAXED_STREAK: usize = 15;

/// SQP iterations a rescue solve may take.
const MAX_ITER: usize = 40;

/// The slower pass's speed cap, as a fraction of the reference speed.
const SLOW_PASS_FRACTION: f64 = 0.75;

/// The largest violation of a regular solve that the stage takes up: its
/// largest row violation (metres on the zones and the terminal set).
const NEAR_MISS: f64 = 0.2;

/// The planner's configuration with the rescue stage's SQP limits.
pub(crate) fn config(c: &PlannerConfig) -> PlannerConfig {
    PlannerConfig {
        sqp_relaxed_streak: RELAXED_STREAK,
        sqp_max_iter: MAX_ITER.max(c.sqp_max_iter),
        ..c.clone()
    }
}

/// Solves the rescue hypotheses of an instance whose `regular` solves all
/// ended infeasible; `pb` carries [`config`].
pub(crate) fn solve(
    pb: &Problem,
    regular: &[(Hypothesis, SolveResult)],
) -> Vec<(Hypothesis, SolveResult)> {
    debug_assert!(all_infeasible(regular));
    let mut guesses = Vec::new();
    if let Some(r) = near_miss(regular, Hypothesis::stays) {
        guesses.push((Hypothesis::PatientRetry, r.trajectory.clone()));
    }
    let target = hypotheses::pass_target(pb);
    if let (Some(t), Some(_)) = (target, near_miss(regular, Hypothesis::passes)) {
        guesses.push((
            Hypothesis::SlowOvertake,
            hypotheses::slow_pass_guess(pb, t, SLOW_PASS_FRACTION),
        ));
    }
    solve_all(pb, guesses, pb.config.threads, |h| {
        *h == Hypothesis::SlowOvertake
    })
}

/// The least infeasible of the `regular` solves of hypotheses `which`
/// holds, if it ended within [`NEAR_MISS`].
fn near_miss(
    regular: &[(Hypothesis, SolveResult)],
    which: fn(&Hypothesis) -> bool,
) -> Option<&SolveResult> {
    regular
        .iter()
        .filter(|(h, _)| which(h))
        .map(|(_, r)| r)
        .min_by(|a, b| a.stats.max_violation.total_cmp(&b.stats.max_violation))
        .filter(|r| r.stats.max_violation <= NEAR_MISS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltp::{ocp_qp::fixtures, Ltp, Maneuver, Plan, PlanStatus};

    /// Plans a shipped instance with the rescue stage on or off.
    fn plan(name: &str, rescue: bool) -> Plan {
        let l = fixtures::load(name);
        let config = PlannerConfig {
            rescue,
            ..l.config.clone()
        };
        let mut ltp = Ltp::new(config).unwrap();
        ltp.plan(&l.road, &l.ego, &l.actors, l.time_s).unwrap()
    }

    fn solved(plan: &Plan) -> Vec<Hypothesis> {
        plan.hypotheses.iter().map(|h| h.hypothesis).collect()
    }

    /// The oracle test's lead_oncoming/272 and /276: the ego arrives fast
    /// behind the lead; every regular hypothesis ends infeasible, and
    /// without the stage the instance brakes. Continued with patience,
    /// the keep-lane solve stops behind the lead's worst case: a feasible
    /// plan of the same FHOCP, as the oracle found.
    #[test]
    fn a_keep_lane_given_up_too_early_is_continued_instead_of_falling_back() {
        for name in [
            "oracle_lead_oncoming_272.json",
            "oracle_lead_oncoming_276.json",
        ] {
            let without = plan(name, false);
            assert_eq!(without.status, PlanStatus::Fallback, "{name}");
            assert!(!solved(&without).contains(&Hypothesis::PatientRetry));
            let with = plan(name, true);
            assert!(with.is_feasible(), "{name}: {:?}", with.status);
            assert_eq!(with.winner, Some(Hypothesis::PatientRetry), "{name}");
            assert_eq!(with.maneuver, Maneuver::Follow, "{name}");
            assert!(with.max_violation <= with_tol(), "{name}");
        }
    }

    /// lead_oncoming/232: 74 m behind a lead 9.6 m/s slower, nothing stops
    /// in the lane and the overtake at the reference speed stays inside a
    /// zone; the slower pass is feasible, and no dearer than the oracle's
    /// winner before the re-solves across free-lane switches (159.2; with
    /// them 151.9, `lane_switch.rs`).
    #[test]
    fn an_ego_too_fast_to_stop_in_its_lane_passes_slower_instead_of_falling_back() {
        let name = "oracle_lead_oncoming_232.json";
        assert_eq!(plan(name, false).status, PlanStatus::Fallback);
        let with = plan(name, true);
        assert!(with.is_feasible(), "{:?}", with.status);
        assert_eq!(with.winner, Some(Hypothesis::SlowOvertake));
        assert_eq!(with.maneuver, Maneuver::Overtake);
        assert!(with.cost < 159.2 + 1.0, "cost {}", with.cost);
    }

    /// The stage runs only where the instance would fall back and a
    /// regular solve nearly made it: not behind the paper's van (feasible
    /// hypotheses), nor where the lead is alongside and an oncoming car
    /// 50 m ahead (the keep-lane solve 0.31 infeasible: it falls back).
    #[test]
    fn the_stage_runs_only_on_a_near_miss_before_a_fallback() {
        for name in ["paper_lead_and_oncoming.json", "paper_fallback.json"] {
            let p = plan(name, true);
            let regular = solved(&p);
            assert!(!regular.contains(&Hypothesis::PatientRetry), "{name}");
            assert!(!regular.contains(&Hypothesis::SlowOvertake), "{name}");
        }
        assert!(plan("paper_lead_and_oncoming.json", true).is_feasible());
        let hopeless = plan("paper_fallback.json", true);
        assert_eq!(hopeless.status, PlanStatus::Fallback);
        let keep = &hopeless.hypotheses[0].stats;
        assert!(keep.max_violation > NEAR_MISS, "{}", keep.max_violation);
    }

    /// A rescue solve cannot invent a plan: continued from a near miss
    /// that stays infeasible, it ends infeasible (the near-miss bound
    /// lifted on `paper_fallback.json`).
    #[test]
    fn a_rescue_solve_cannot_invent_a_plan() {
        let l = fixtures::load("paper_fallback.json");
        let ltp = Ltp::new(l.config.clone()).unwrap();
        let rescue_config = config(&l.config);
        let mut pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
        let guesses = hypotheses::initial_guesses(&pb, None);
        let mut regular = solve_all(&pb, guesses, 1, |_| false);
        assert!(all_infeasible(&regular));
        for (_, r) in &mut regular {
            r.stats.max_violation = 0.0;
        }
        pb.config = &rescue_config;
        let rescued = solve(&pb, &regular);
        assert!(rescued.iter().any(|(h, _)| *h == Hypothesis::PatientRetry));
        assert!(all_infeasible(&rescued));
    }

    fn with_tol() -> f64 {
        PlannerConfig::default().feasibility_tol
    }
}
