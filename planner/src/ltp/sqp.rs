//! Sequential quadratic programming for the FHOCP: stage-wise QP models
//! from `qp.rs` and `ocp_qp.rs`, each step accepted on the nonlinear
//! problem. Iterates are always rollouts of their inputs through the
//! model (Eq. 12), so every iterate is dynamically consistent and its
//! constraint violation is measured on the true trajectory, not on the
//! QP's linearisation.

use std::time::Instant;

use super::problem::{Pin, Problem, RoadData, Trajectory};
use super::qp::{QpModel, QpOutcome};
use super::stage::V;
use crate::safe_stop::stopping_distance;

/// How one SQP solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SolveStatus {
    /// Step below tolerance and every constraint satisfied.
    Converged,
    /// Every constraint satisfied, but the iteration limit came first.
    FeasibleNotConverged,
    /// A constraint is still violated.
    Infeasible,
}

/// How one SQP solve went.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct SolveStats {
    pub status: SolveStatus,
    pub cost: f64,
    pub max_violation: f64,
    pub iterations: usize,
    pub qp_iterations: u32,
    /// QP subproblems solved.
    pub qp_solves: u32,
    /// QP solves the Riccati method handed to Clarabel.
    pub qp_fallbacks: u32,
    pub time_s: f64,
}

/// The result of one SQP solve.
#[derive(Debug, Clone)]
pub struct SolveResult {
    pub trajectory: Trajectory,
    pub stats: SolveStats,
}

/// Smallest weight of the proximal term μ‖Δ‖² (scaled variables): it
/// damps the Gauss–Newton steps; measured, it barely changes the QPs'
/// interior-point iterations but shortens the slowest overtake solves.
const MU_MIN: f64 = 0.1;

/// Small steps an infeasible solve may take before it is given up.
const SMALL_INFEASIBLE_STEPS: usize = 2;

/// Solves the FHOCP from the initial inputs of `init` (re-rolled out).
///
/// In two phases: first without the bumper rows
/// ([`RoadData::bumper_rows`]), then, if the plan it converged to puts a
/// bumper beyond the road's hard bounds, with them, from that plan. Most
/// plans keep their bumpers far inside (the heading is small), and with
/// the rows from the start the SQP's infeasible iterates took other
/// paths: an overtake whose iterates swung out to the edge before
/// their return ended infeasible (the oracle test's lead_only/293), and
/// two more cases converged 3–4 % dearer (296 → 293 of 300). The result
/// is always measured on the whole FHOCP.
pub fn solve(pb: &Problem, init: Trajectory, qp: &mut QpModel) -> SolveResult {
    solve_pinned(pb, init, qp, &[], pb.config.sqp_max_iter)
}

/// [`solve`] with the extra rows `pins` (`lane_switch.rs`) and at most
/// `max_iter` iterations; the result is measured on the FHOCP without the
/// pins.
pub fn solve_pinned(
    pb: &Problem,
    init: Trajectory,
    qp: &mut QpModel,
    pins: &[Pin],
    max_iter: usize,
) -> SolveResult {
    let start = Instant::now();
    let c = pb.config;
    let dt = c.dt_s;
    let mut t = Trajectory::rollout(pb.x0, init.lam, dt);
    let mut bumper_rows = false;
    let road_data = |t: &Trajectory, bumper_rows: bool| RoadData {
        bumper_rows,
        pins: pins.to_vec(),
        ..pb.road_data(t)
    };
    let mut rd = road_data(&t, bumper_rows);
    let (mut phi, mut violation) = merit(pb, &t, &rd);
    let mut mu = MU_MIN;
    let mut iterations = 0;
    let mut qp_iterations = 0;
    let (solves_before, fallbacks_before) = (qp.solves, qp.fallbacks);
    let mut converged = false;
    let mut relaxed_streak = 0;
    let mut streak_slack = f64::INFINITY;
    let mut small_infeasible = 0;
    // The QP of the next iteration starts from this one's multipliers
    // unless this one needed its slacks (an infeasible linearisation's
    // multipliers sit at the slack penalty and mislead the next).
    let mut warm = false;
    let mut cycle = CycleGuard::default();
    while iterations < max_iter {
        iterations += 1;
        if let Some(best) = cycle.watch(&t, phi, violation <= c.feasibility_tol, c.sqp_gain_tol) {
            // Settled at the cycle's best iterate: as below, the first
            // phase's plan goes on with the bumper rows.
            t = best;
            bumper_rows = true;
            rd = road_data(&t, bumper_rows);
            (phi, violation) = merit(pb, &t, &rd);
            if violation <= c.feasibility_tol {
                converged = true;
                break;
            }
            (warm, relaxed_streak, small_infeasible) = (false, 0, 0);
        }
        let step = match qp.solve(pb, &t, &rd, mu, warm) {
            QpOutcome::Step(s) => s,
            // The proximal weight changes the objective only: no μ makes
            // the hard rows consistent (a lead that broke its bounds
            // inside the terminal set's reach: six QPs of 80 ms in a row
            // before, out_of_bounds c0085 at 26.2 s).
            QpOutcome::Infeasible => break,
            QpOutcome::Failed => {
                mu *= 10.0;
                if mu > 1e4 {
                    break;
                }
                continue;
            }
        };
        qp_iterations += qp.last_iterations;
        warm = step.slack_sum <= c.feasibility_tol;
        let norm = step.norm();
        // A hypothesis whose QPs keep needing their slacks without making
        // headway cannot be made feasible from where it is: stop early and
        // report it infeasible. Cutting the slacks by a quarter is headway
        // and starts a new streak: an overtake from 35 m behind a 3 m/s
        // lead needs 8 relaxed QPs whose slacks fall from 0.72 to 0.009
        // before its first feasible one (scenarios/slow_lead.toml at 60 s),
        // the oracle test's lead_oncoming/96 needs 9.
        if step.slack_sum > c.feasibility_tol {
            if relaxed_streak == 0 || step.slack_sum <= 0.75 * streak_slack {
                relaxed_streak = 0;
                streak_slack = step.slack_sum;
            }
            relaxed_streak += 1;
            if relaxed_streak == c.sqp_relaxed_streak {
                break;
            }
        } else {
            relaxed_streak = 0;
        }
        // Backtracking on the merit function along the input step.
        let mut alpha = 1.0;
        let mut accepted = None;
        let threshold = phi - 1e-9 * phi.abs().max(1.0);
        for trial in 0..6 {
            let cand = Trajectory::rollout(pb.x0, step.inputs_after(&t, alpha), dt);
            let p = score(pb, &cand, &mut rd, violation);
            if p < threshold {
                accepted = Some((cand, p));
                break;
            }
            // A full step of a feasible QP that the stopping rows'
            // curvature spoiled is corrected once before the line search
            // backtracks (relaxed QPs' steps are not: in the infeasible
            // overtakes of paper_lead_and_oncoming the corrections cost
            // a third more QP iterations and saved none).
            if trial == 0 && warm {
                if let Some(rd_soc) = stopping_correction(pb, &rd, &t, &cand) {
                    if let QpOutcome::Step(soc) = qp.solve(pb, &t, &rd_soc, mu, true) {
                        qp_iterations += qp.last_iterations;
                        let cand = Trajectory::rollout(pb.x0, soc.inputs_after(&t, 1.0), dt);
                        let p = score(pb, &cand, &mut rd, violation);
                        if p < threshold {
                            accepted = Some((cand, p));
                            break;
                        }
                    }
                }
            }
            alpha *= 0.5;
        }
        let settled = match accepted {
            Some((cand, p)) => {
                let gain = phi - p;
                t = cand;
                // The discrete choices in the road data (which lane is free
                // for the keep-right field, which actor bounds the terminal
                // set, where the worst-case window's stop is) follow every
                // accepted iterate (and, from an infeasible one, every trial
                // point: above). Frozen after a few iterations (as before
                // issue 17), the SQP converged on a problem other than the
                // one its result is scored on: where the keep-right field is
                // waived moved with the trajectory, and the oracle test
                // (tests/oracle_agreement.rs) found 15 % of its instances
                // 1–5 % dearer than the oracle's and some overtakes missed.
                rd = road_data(&t, bumper_rows);
                (phi, violation) = merit(pb, &t, &rd);
                mu = (mu / 3.0).max(MU_MIN);
                // A small step ends the solve as converged only on a
                // feasible iterate: a keep-lane plan converged 1e-3 m into a
                // zone is one more iteration from feasible, not a fallback
                // (two of the oracle test's misses). On an infeasible one it
                // is given SMALL_INFEASIBLE_STEPS more tries, then ends the
                // solve as infeasible.
                let small =
                    alpha * norm < c.sqp_step_tol || gain < c.sqp_gain_tol * phi.abs().max(1.0);
                let settled = small && violation <= c.feasibility_tol;
                if small && !settled {
                    small_infeasible += 1;
                    if small_infeasible > SMALL_INFEASIBLE_STEPS {
                        break;
                    }
                }
                settled
            }
            None => {
                let settled = norm < c.sqp_step_tol && violation <= c.feasibility_tol;
                if !settled {
                    mu *= 10.0;
                    if mu > 1e4 {
                        break;
                    }
                }
                settled
            }
        };
        if settled {
            // The first phase's plan, measured with the bumper rows: it
            // either is the FHOCP's too, or the second phase starts here.
            if !bumper_rows {
                bumper_rows = true;
                rd.bumper_rows = true;
                (phi, violation) = merit(pb, &t, &rd);
            }
            if violation <= c.feasibility_tol {
                converged = true;
                break;
            }
            (warm, relaxed_streak, small_infeasible) = (false, 0, 0);
        }
    }
    let rd = pb.road_data(&t);
    let (_, viol) = merit(pb, &t, &rd);
    let feasible = viol <= c.feasibility_tol;
    SolveResult {
        stats: SolveStats {
            cost: pb.cost(&t, &rd),
            status: match (feasible, converged) {
                (true, true) => SolveStatus::Converged,
                (true, false) => SolveStatus::FeasibleNotConverged,
                _ => SolveStatus::Infeasible,
            },
            max_violation: viol,
            iterations,
            qp_iterations,
            qp_solves: qp.solves - solves_before,
            qp_fallbacks: qp.fallbacks - fallbacks_before,
            time_s: start.elapsed().as_secs_f64(),
        },
        trajectory: t,
    }
}

/// Feasible iterates that bring no gain over the best one before them,
/// after an excursion through infeasible ones, that end a solve.
const CYCLE_RETURNS: usize = 2;

/// Watches the feasible iterates of a solve for a cycle. From a feasible
/// iterate a step is scored on the iterate's road data (`score`), so it
/// can cross a discrete choice of the data (which actor bounds the
/// terminal set, where the window's stop is) into an iterate that its own
/// data finds infeasible; the next step comes back. A keep-lane solve
/// behind a 5 m/s lead on scenarios/curved_opendrive.toml's road went
/// feasible (merit 4519.4) → 0.96 infeasible → feasible (4519.4) until its
/// 25 iterations ran out, 27 ms. A feasible iterate back from such an
/// excursion that gains less than the gain test's tolerance on the best
/// feasible one before it is a return; [`CYCLE_RETURNS`] of them with no
/// gain in between end the solve at the best feasible iterate, settled in
/// the gain test's sense over the cycle. (Excursions after which the
/// feasible iterates go on descending below the best are not cycles: an
/// overtake on the same instance reached 243 from 275 after one.)
#[derive(Default)]
struct CycleGuard {
    best: Option<(f64, Trajectory)>,
    returns: usize,
    /// Whether the previous iterate was infeasible.
    away: bool,
}

impl CycleGuard {
    /// Records iterate `t` of merit `phi`; the best feasible iterate once
    /// the cycle is found (the guard then starts over).
    fn watch(
        &mut self,
        t: &Trajectory,
        phi: f64,
        feasible: bool,
        gain_tol: f64,
    ) -> Option<Trajectory> {
        let back = std::mem::replace(&mut self.away, !feasible);
        if !feasible {
            return None;
        }
        match &self.best {
            Some((best, _)) if phi < best - gain_tol * best.abs().max(1.0) => {
                self.returns = 0;
            }
            Some(_) if back => {
                self.returns += 1;
                if self.returns >= CYCLE_RETURNS {
                    let best = self.best.take().map(|(_, t)| t);
                    *self = Self::default();
                    return best;
                }
            }
            _ => {}
        }
        if self.best.as_ref().is_none_or(|(best, _)| phi < *best) {
            self.best = Some((phi, t.clone()));
        }
        None
    }
}

/// The merit of a line-search trial point `cand` from an iterate with
/// road data `rd` and violation `violation`.
///
/// From an infeasible iterate a trial point is scored on its own stopping
/// conditions (the terminal set, the window's stop; the per-step data, the
/// costly part of road data, stay the iterate's). Scored on the iterate's,
/// a step that moved the worst-case window's end across a lane boundary
/// (the lead's zone in or out of the stopping condition) was accepted and
/// then cost 20 m of violation once refreshed: the overtake solves cycled
/// every four iterations until the relaxed streak ended them
/// (paper_lead_and_oncoming: 13 iterations, now 7), and lead_only/293 of
/// the oracle test missed its overtake. From a feasible iterate it is
/// scored on the iterate's data, jumps included: on the oracle test's 300
/// cases its own data there gave 110 of the first 120 instead of 118 (the
/// line search stalls where the data's discrete choices flip the cost),
/// and refusing the steps its own data finds infeasible 289 instead of 293
/// (such a step can leave a local minimum behind the lead).
fn score(pb: &Problem, cand: &Trajectory, rd: &mut RoadData, violation: f64) -> f64 {
    if violation > pb.config.feasibility_tol {
        let trial = RoadData {
            bumper_rows: rd.bumper_rows,
            pins: std::mem::take(&mut rd.pins),
            ..pb.stops_on(cand, std::mem::take(&mut rd.steps))
        };
        let p = merit(pb, cand, &trial).0;
        (rd.steps, rd.pins) = (trial.steps, trial.pins);
        p
    } else {
        merit(pb, cand, rd).0
    }
}

/// The L1 merit φ = cost + slack_penalty · Σ violation of a trajectory,
/// and its largest violation.
fn merit(pb: &Problem, t: &Trajectory, rd: &RoadData) -> (f64, f64) {
    let (max, sum) = pb.violation(t, rd);
    (pb.cost(t, rd) + pb.config.slack_penalty * sum, max)
}

/// The iterate's road data with the stopping rows' bounds (s + D(ν) ≤
/// s_limit, Eq. 16, at the horizon's end and where the worst-case window
/// ends) tightened by what their linearisation at `t` missed at the trial
/// point `cand`: D's curvature, Δν²/(2a). Re-solved with them, the QP's
/// step is a second-order correction (Nocedal & Wright §18.3) against the
/// Maratos effect: a keep-lane solve's full steps overshot the terminal
/// row by 0.29 m and the line search took half steps, halving the
/// violation per iteration. `None` when the miss is below 1 mm.
fn stopping_correction(
    pb: &Problem,
    rd: &RoadData,
    t: &Trajectory,
    cand: &Trajectory,
) -> Option<RoadData> {
    let c = pb.config;
    let miss = |j: usize| {
        let (v0, v1) = (t.xi[j][V], cand.xi[j][V]);
        let (d0, slope) = stopping_distance(v0, c);
        stopping_distance(v1, c).0 - d0 - slope * (v1 - v0)
    };
    let at_end = miss(pb.steps());
    let at_window = rd.window.map_or(0.0, |w| miss(w.step));
    if at_end.max(at_window) < 1e-3 {
        return None;
    }
    let mut out = rd.clone();
    out.terminal.s_limit -= at_end.max(0.0);
    if let Some(w) = &mut out.window {
        w.s_limit -= at_window.max(0.0);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltp::constraints;
    use crate::ltp::hypotheses::{initial_guesses, Hypothesis};
    use crate::ltp::ocp_qp::fixtures::with_problem;
    use crate::ltp::stage::StagePoint;

    fn at(s: f64) -> Trajectory {
        Trajectory {
            xi: vec![[s, 0.0, 0.0, 0.0]],
            lam: Vec::new(),
        }
    }

    /// A guard that has watched iterates k = 0, 1, … of merits and
    /// feasibility `seen` (iterate k at s = k), none ending a cycle.
    fn fed(seen: &[(f64, bool)]) -> CycleGuard {
        let mut guard = CycleGuard::default();
        for (k, &(phi, feasible)) in seen.iter().enumerate() {
            let ended = guard.watch(&at(k as f64), phi, feasible, 1e-3);
            assert!(ended.is_none(), "{k}");
        }
        guard
    }

    /// Feasible iterates that come back from an infeasible one no better
    /// than the best before: the second ends the solve at the best.
    #[test]
    fn a_cycle_through_infeasible_iterates_ends_at_the_best_feasible_one() {
        let mut guard = fed(&[
            (4519.8, true),
            (13888.0, false),
            (4518.2, true),
            (13995.0, false),
        ]);
        let best = guard.watch(&at(4.0), 4519.5, true, 1e-3).unwrap();
        assert_eq!(best.xi[0][0], 2.0);
    }

    /// After an excursion the feasible iterates may go on down: the
    /// overtake of the same instance, 275 → infeasible → 341, 302, 243.
    /// Going below the best is headway, not a cycle.
    #[test]
    fn feasible_iterates_that_descend_below_the_best_are_no_cycle() {
        fed(&[
            (275.3, true),
            (74316.0, false),
            (549.6, false),
            (341.3, true),
            (302.5, true),
            (243.0, true),
            (183158.0, false),
            (250.0, true),
            (244.0, true),
        ]);
    }

    /// The instance of scenarios/curved_opendrive.toml at 5 s where the
    /// keep-lane solve cycled for its 25 iterations and ended infeasible
    /// (27 ms): it settles, feasible.
    #[test]
    fn a_keep_lane_solve_cycling_through_a_switch_of_its_road_data_settles() {
        with_problem("keep_lane_cycling_on_a_curve.json", |pb| {
            let (h, guess) = initial_guesses(pb, None).swap_remove(0);
            assert_eq!(h, Hypothesis::KeepLane);
            let r = solve(pb, guess, &mut QpModel::for_problem(pb));
            assert_eq!(r.stats.status, SolveStatus::Converged, "{:?}", r.stats);
            assert!(r.stats.iterations <= 15, "{:?}", r.stats);
        });
    }

    /// The correction tightens each stopping row by exactly what its
    /// linearisation missed, D(ν₁) − D(ν₀) − D′(ν₀)(ν₁ − ν₀), which D's
    /// convexity makes non-negative; a trial point at the same speeds
    /// needs none.
    #[test]
    fn the_stopping_correction_is_the_linearisation_s_miss() {
        behind_the_lead(|pb, _, t| {
            let rd = pb.road_data(&t);
            assert!(stopping_correction(pb, &rd, &t, &t).is_none());
            let mut slower = t.clone();
            for x in slower.xi.iter_mut() {
                x[V] = (x[V] - 1.0).max(0.0);
            }
            let soc = stopping_correction(pb, &rd, &t, &slower).unwrap();
            let n = pb.steps();
            let (v0, v1) = (t.xi[n][V], slower.xi[n][V]);
            let (d0, slope) = stopping_distance(v0, pb.config);
            let miss = stopping_distance(v1, pb.config).0 - d0 - slope * (v1 - v0);
            assert!(miss > 0.0);
            assert!((rd.terminal.s_limit - soc.terminal.s_limit - miss).abs() < 1e-12);
            let (w, w_soc) = (rd.window.unwrap(), soc.window.unwrap());
            assert!(w_soc.s_limit < w.s_limit);
            assert_eq!(soc.steps, rd.steps);
        });
    }

    /// Behind the paper's lead the keep-lane solve converges in three
    /// iterations (five with half steps, before the correction), to the
    /// same plan.
    #[test]
    fn the_keep_lane_solve_takes_full_steps_behind_the_lead() {
        behind_the_lead(|pb, h, guess| {
            assert_eq!(h, Hypothesis::KeepLane);
            let r = solve(pb, guess, &mut QpModel::for_problem(pb));
            assert_eq!(r.stats.status, SolveStatus::Converged, "{:?}", r.stats);
            assert!(r.stats.iterations <= 3, "{:?}", r.stats);
            assert!((r.stats.cost - 4717.8).abs() < 1.0, "{:?}", r.stats);
        });
    }

    /// With O1 oncoming neither overtake of the paper's instance is
    /// feasible, and both solves say so within 8 iterations. Scored on the
    /// iterate's stopping conditions, their line searches accepted steps
    /// that moved the window's stop across the lane boundary (20 m of
    /// violation once refreshed) and the close-in overtake cycled for 13.
    #[test]
    fn infeasible_overtakes_end_without_cycling() {
        with_problem("paper_lead_and_oncoming.json", |pb| {
            let mut overtakes = 0;
            for (h, guess) in initial_guesses(pb, None) {
                let r = solve(pb, guess, &mut QpModel::for_problem(pb));
                if h != Hypothesis::KeepLane {
                    overtakes += 1;
                    assert_eq!(r.stats.status, SolveStatus::Infeasible, "{h:?}");
                    assert!(r.stats.iterations <= 8, "{h:?}: {:?}", r.stats);
                }
            }
            assert_eq!(overtakes, 2);
        });
    }

    /// out_of_bounds c0085 at 26.2 s (a lead that broke its bounds): the
    /// first QP of each hypothesis has no point that meets its hard rows,
    /// which Clarabel certifies; the solve stops there, infeasible, where
    /// it raised the proximal weight five times over QPs no weight makes
    /// feasible (80–90 ms a hypothesis instead of 10).
    #[test]
    fn a_certified_infeasible_qp_ends_the_solve() {
        with_problem("out_of_bounds_hard_rows_infeasible.json", |pb| {
            for (h, guess) in initial_guesses(pb, None) {
                let mut qp = QpModel::for_problem(pb);
                let r = solve(pb, guess, &mut qp);
                assert_eq!(r.stats.status, SolveStatus::Infeasible, "{h:?}");
                assert_eq!(r.stats.iterations, 1, "{h:?}: {:?}", r.stats);
                assert_eq!((r.stats.qp_solves, r.stats.qp_fallbacks), (1, 1), "{h:?}");
                // No proximal weight makes it feasible.
                let rd = pb.road_data(&r.trajectory);
                let heavy = qp.solve(pb, &r.trajectory, &rd, 1e5, false);
                assert!(matches!(heavy, QpOutcome::Infeasible), "{h:?}");
            }
        });
    }

    /// Where Table 1's −0.9 m/s² barely stops the ego behind a 3 m/s lead
    /// (sweeps/close_behind_lead.toml, near c0051 at 1.0 s), the keep-lane
    /// plan swings its heading to lose arc length. Its first phase ends at
    /// d_min with ψ = −0.16 rad and the front bumper 0.28 m beyond the
    /// bound; the second phase brings the bumper back onto it, where it
    /// binds.
    #[test]
    fn a_plan_that_weaves_to_brake_keeps_its_bumpers_on_the_road() {
        with_problem("keep_lane_weaves_to_brake.json", |pb| {
            let (h, guess) = initial_guesses(pb, None).swap_remove(0);
            assert_eq!(h, Hypothesis::KeepLane);
            let r = solve(pb, guess, &mut QpModel::for_problem(pb));
            assert_eq!(r.stats.status, SolveStatus::Converged, "{:?}", r.stats);
            let rd = pb.road_data(&r.trajectory);
            let (mut worst, mut closest) = (f64::NEG_INFINITY, f64::INFINITY);
            for j in 1..=pb.steps() {
                let p = StagePoint::new(pb, &rd, &r.trajectory, j);
                for row in &constraints::state_bounds(&p)[2..] {
                    let [above, below] = row.excess();
                    worst = worst.max(above.max(below));
                    closest = closest.min(-above.max(below));
                }
            }
            assert!(
                worst <= pb.config.feasibility_tol,
                "a bumper {worst} m beyond"
            );
            assert!(closest < 0.01, "the rows never bind: {closest} m inside");
        });
    }

    /// Stopped 14 m behind a stopped lead that may drive off at 3 m/s
    /// (sweeps/close_behind_lead.toml, c0100 at 10 s): with Eq. (7)'s
    /// zone alone the lead's ~100 m of spread put the zone's rear over the
    /// ego at the horizon's last steps, and staying stopped was 0.022
    /// infeasible, at every instance from there on. The zone trimmed at
    /// its rear (`Zone::norm`) lets it wait.
    #[test]
    fn stopped_behind_a_stopped_lead_the_ego_may_wait() {
        with_problem("stopped_behind_a_lead_that_may_drive_off.json", |pb| {
            let (h, guess) = initial_guesses(pb, None).swap_remove(0);
            assert_eq!(h, Hypothesis::KeepLane);
            let lead = &pb.tvapf.actors[0];
            assert!(lead.reach.spread(pb.steps()) > 90.0);
            assert!(lead.shape.trim_rear);
            let r = solve(pb, guess, &mut QpModel::for_problem(pb));
            assert_eq!(r.stats.status, SolveStatus::Converged, "{:?}", r.stats);
        });
    }

    /// The problem of the paper's instance behind the lead, and its first
    /// hypothesis's guess.
    fn behind_the_lead(f: impl FnOnce(&Problem, Hypothesis, Trajectory)) {
        with_problem("paper_lead_only.json", |pb| {
            let (h, guess) = initial_guesses(pb, None).swap_remove(0);
            f(pb, h, guess);
        });
    }
}
