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
//! The regular stage keeps its early exits: lifting them for every
//! hypothesis made the median instance 60 % slower for no decision that
//! changed, while here they are lifted only where the alternative is
//! emergency braking. The stage never makes a plan less safe: whatever it
//! finds is a solve of the same FHOCP, with the same hard TVAPF rows and
//! terminal set, and wins only when feasible.

use super::hypotheses::{self, Hypothesis};
use super::problem::Problem;
use super::sqp::{SolveResult, SolveStatus};
use super::{solve_all, stay_hypothesis};
use crate::config::PlannerConfig;

/// Relaxed QPs in a row a rescue solve may take (the oracle's).
const RELAXED_STREAK: usize = 15;

/// SQP iterations a rescue solve may take.
const MAX_ITER: usize = 40;

/// The slower pass's speed cap, as a fraction of the reference speed.
const SLOW_PASS_FRACTION: f64 = 0.75;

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
    debug_assert!(regular
        .iter()
        .all(|(_, r)| r.stats.status == SolveStatus::Infeasible));
    let mut guesses = Vec::new();
    let stay = regular
        .iter()
        .filter(|(h, _)| stay_hypothesis(h))
        .min_by(|a, b| a.1.stats.max_violation.total_cmp(&b.1.stats.max_violation));
    if let Some((_, r)) = stay {
        guesses.push((Hypothesis::PatientRetry, r.trajectory.clone()));
    }
    if let Some(t) = hypotheses::pass_target(pb) {
        guesses.push((
            Hypothesis::SlowOvertake,
            hypotheses::slow_pass_guess(pb, t, SLOW_PASS_FRACTION),
        ));
    }
    solve_all(pb, guesses, pb.config.threads, |h| {
        *h == Hypothesis::SlowOvertake
    })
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
    /// zone; the slower pass is feasible (the oracle's winner, 159.2).
    #[test]
    fn an_ego_too_fast_to_stop_in_its_lane_passes_slower_instead_of_falling_back() {
        let name = "oracle_lead_oncoming_232.json";
        assert_eq!(plan(name, false).status, PlanStatus::Fallback);
        let with = plan(name, true);
        assert!(with.is_feasible(), "{:?}", with.status);
        assert_eq!(with.winner, Some(Hypothesis::SlowOvertake));
        assert_eq!(with.maneuver, Maneuver::Overtake);
        assert!((with.cost - 159.2).abs() < 1.0, "cost {}", with.cost);
    }

    /// The stage runs only where the instance would fall back: not behind
    /// the paper's van (feasible hypotheses), and where nothing is
    /// feasible (the lead alongside, an oncoming car 50 m ahead) it is
    /// solved, finds nothing, and the instance still falls back.
    #[test]
    fn the_stage_runs_only_before_a_fallback_and_cannot_invent_a_plan() {
        let feasible = plan("paper_lead_and_oncoming.json", true);
        assert!(feasible.is_feasible());
        let regular = solved(&feasible);
        assert!(!regular.contains(&Hypothesis::PatientRetry));
        assert!(!regular.contains(&Hypothesis::SlowOvertake));
        let hopeless = plan("paper_fallback.json", true);
        assert_eq!(hopeless.status, PlanStatus::Fallback);
        assert!(solved(&hopeless).contains(&Hypothesis::PatientRetry));
        assert!(hopeless
            .hypotheses
            .iter()
            .all(|h| h.stats.status == SolveStatus::Infeasible));
    }

    fn with_tol() -> f64 {
        PlannerConfig::default().feasibility_tol
    }
}
