//! A converged plan re-solved on the other side of the free-lane switches
//! it stops just beside.
//!
//! The keep-right field of Eq. (5) sits at the left boundary of the
//! rightmost free lane, and a lane is taken at step j where an actor's
//! zone covers it (`Problem::step_road`). Where a step's arc length
//! crosses a zone's end, the field at that step jumps by up to K_l, and
//! the SQP's model, with the test frozen at the iterate, cannot see the
//! jump: overtakes converged with one step a few decimetres past the
//! lead zone's front end, where the home lane is free again and the field
//! charges the ego still in the passing lane, while the same plan a few
//! decimetres slower does not pay it. The oracle test's lead_only/177,
//! /281 and /89: plans within 0.9 m of the oracle's at every step, 1.3–2.3 %
//! dearer, each from one step.
//!
//! Making the test smooth in s instead (each lane's occupancy a C¹ box
//! with ramps at the zone's ends) found those plans but changed the cost
//! everywhere, and other overtakes converged to dearer minima (292 of 300
//! at best, against 296). Here the FHOCP stays as it is: a converged plan
//! whose step lies within [`REACH_M`] of a switch, where the other side's
//! field is cheaper, is solved again from itself with that step held on
//! the other side (a soft row, [`Pin`]), and the cheaper of the two plans,
//! both measured on the FHOCP, is kept.

use super::problem::{Pin, Problem, Trajectory};
use super::qp::QpModel;
use super::sqp::{self, SolveResult, SolveStats, SolveStatus};
use super::stage::{D, S};

/// How far from a step's arc length a free-lane switch is looked for [m].
const REACH_M: f64 = 1.0;

/// How far past the switch a pin holds its step [m].
const PAST_M: f64 = 0.01;

/// The least saving of the field at a step that makes it a pin.
const MIN_GAIN: f64 = 1e-3;

/// The least saving of all pins together, as a fraction of the plan's
/// cost, that is worth a re-solve: below the oracle test's 1 %, above
/// what a losing keep-lane plan behind a lead can gain (close_behind_lead
/// at 25 s: 10.8 of 3968, 0.27 %, for 6 more iterations, 5 ms).
const MIN_SAVING: f64 = 0.005;

/// SQP iterations of a re-solve: from a converged plan a reachable other
/// side takes 2–5; one that cannot be reached spent the 25 of a solve
/// (20 ms on lead_only/281, its pin at step 17 ahead of the lead zone's
/// rear, which the ego could not reach in time).
const MAX_ITER: usize = 8;

/// Re-solves an instance tries at most: every pin together, then the
/// single pins in order of their saving.
const MAX_TRIES: usize = 3;

/// `result`, or the plan re-solved from it with its steps beside a
/// free-lane switch held on the switch's cheaper side, whichever is
/// feasible and cheaper on the FHOCP. Only a converged plan is tried.
pub(crate) fn polish(pb: &Problem, result: SolveResult, qp: &mut QpModel) -> SolveResult {
    if result.stats.status != SolveStatus::Converged {
        return result;
    }
    let pins = pins(pb, &result.trajectory);
    let saving: f64 = pins.iter().map(|(_, gain)| gain).sum();
    if pins.is_empty() || saving < MIN_SAVING * result.stats.cost.abs() {
        return result;
    }
    let mut tries: Vec<Vec<Pin>> = vec![pins.iter().map(|(p, _)| *p).collect()];
    if pins.len() > 1 {
        let mut single = pins.clone();
        single.sort_by(|a, b| b.1.total_cmp(&a.1));
        tries.extend(single.into_iter().map(|(p, _)| vec![p]));
    }
    let mut best = result;
    let mut spent = best.stats;
    for set in tries.iter().take(MAX_TRIES) {
        let again = sqp::solve_pinned(pb, best.trajectory.clone(), qp, set, MAX_ITER);
        add_work(&mut spent, &again.stats);
        let better =
            again.stats.status == SolveStatus::Converged && again.stats.cost < best.stats.cost;
        if better {
            best = again;
            break;
        }
    }
    best.stats = SolveStats {
        status: best.stats.status,
        cost: best.stats.cost,
        max_violation: best.stats.max_violation,
        ..spent
    };
    best
}

/// Adds `more`'s iterations, QP solves and time to `total`.
fn add_work(total: &mut SolveStats, more: &SolveStats) {
    total.iterations += more.iterations;
    total.qp_iterations += more.qp_iterations;
    total.qp_solves += more.qp_solves;
    total.qp_fallbacks += more.qp_fallbacks;
    total.time_s += more.time_s;
}

/// The pins of trajectory `t`, each with its saving: each step with a
/// free-lane switch within [`REACH_M`] of its arc length, behind or ahead,
/// whose lateral field at its d is cheaper on the switch's other side.
fn pins(pb: &Problem, t: &Trajectory) -> Vec<(Pin, f64)> {
    let mut out = Vec::new();
    for j in 1..=pb.steps() {
        let (s, d) = (t.xi[j][S], t.xi[j][D]);
        let here = pb.step_road(j, s);
        let field_here = pb.field.at(d, &here.edges, here.d_keep).value;
        for dir in [-1.0, 1.0] {
            let there = pb.step_road(j, s + dir * REACH_M);
            if there.d_keep == here.d_keep {
                continue;
            }
            let field_there = pb.field.at(d, &here.edges, there.d_keep).value;
            if field_there > field_here - MIN_GAIN {
                continue;
            }
            let switch = switch_between(pb, j, s, s + dir * REACH_M, here.d_keep);
            let gain = field_here - field_there;
            out.push(if dir < 0.0 {
                (
                    Pin {
                        step: j,
                        lo_m: f64::NEG_INFINITY,
                        hi_m: switch - PAST_M,
                    },
                    gain,
                )
            } else {
                (
                    Pin {
                        step: j,
                        lo_m: switch + PAST_M,
                        hi_m: f64::INFINITY,
                    },
                    gain,
                )
            });
            break;
        }
    }
    out
}

/// Where, between `near` (whose keep-right boundary is `d_keep`) and
/// `far` (whose is not), step j's boundary switches: by bisection, to
/// 1e-4 m.
fn switch_between(pb: &Problem, j: usize, mut near: f64, mut far: f64, d_keep: f64) -> f64 {
    while (far - near).abs() > 1e-4 {
        let mid = 0.5 * (near + far);
        if pb.step_road(j, mid).d_keep == d_keep {
            near = mid;
        } else {
            far = mid;
        }
    }
    0.5 * (near + far)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltp::hypotheses::{initial_guesses, Hypothesis};
    use crate::ltp::ocp_qp::fixtures::with_problem;

    /// The oracle test's lead_only/177: the overtake converges with step
    /// 45 0.5 m past the lead zone's front end, at 547.2; held behind it,
    /// the same overtake costs what the oracle's does (540.4).
    #[test]
    fn an_overtake_a_step_past_the_lead_zone_is_solved_again_behind_it() {
        with_problem("overtake_one_step_past_the_lead_zone.json", |pb| {
            let (_, guess) = initial_guesses(pb, None)
                .into_iter()
                .find(|(h, _)| *h == Hypothesis::Overtake)
                .unwrap();
            let mut qp = QpModel::for_problem(pb);
            let plain = sqp::solve(pb, guess, &mut qp);
            assert_eq!(plain.stats.status, SolveStatus::Converged);
            assert!(plain.stats.cost > 545.0, "{}", plain.stats.cost);

            let found = pins(pb, &plain.trajectory);
            let at_45 = |(p, _): &(Pin, f64)| p.step == 45 && p.hi_m.is_finite();
            assert!(found.iter().any(at_45), "{found:?}");
            for (p, gain) in &found {
                // Each pin holds its step just beyond a switch of the test.
                let switch = if p.hi_m.is_finite() {
                    p.hi_m + PAST_M
                } else {
                    p.lo_m - PAST_M
                };
                let keep = |s: f64| pb.step_road(p.step, s).d_keep;
                assert_ne!(keep(switch - 1e-3), keep(switch + 1e-3), "{p:?}");
                assert!(*gain >= MIN_GAIN);
            }

            let polished = polish(pb, plain.clone(), &mut qp);
            assert_eq!(polished.stats.status, SolveStatus::Converged);
            assert!(polished.stats.cost < 540.5, "{}", polished.stats.cost);
            let t = &polished.trajectory;
            assert!(pb.violation(t, &pb.road_data(t)).0 <= pb.config.feasibility_tol);
            // The work of both solves is counted.
            assert!(polished.stats.iterations > plain.stats.iterations);
        });
    }

    /// A plan whose steps lie nowhere near a switch is returned as it is.
    #[test]
    fn a_plan_on_a_free_road_is_not_solved_again() {
        with_problem("paper_free_road.json", |pb| {
            let (_, guess) = initial_guesses(pb, None).swap_remove(0);
            let mut qp = QpModel::for_problem(pb);
            let plain = sqp::solve(pb, guess, &mut qp);
            assert!(pins(pb, &plain.trajectory).is_empty());
            let polished = polish(pb, plain.clone(), &mut qp);
            assert_eq!(polished.stats.iterations, plain.stats.iterations);
            assert_eq!(polished.stats.cost, plain.stats.cost);
        });
    }
}
