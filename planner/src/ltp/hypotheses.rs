//! Structured initial guesses for the SQP (DESIGN.md §6: one local solve
//! does not decide). Each is a rollout of a simple driving policy through
//! the model, so it is dynamically consistent and within the input and
//! rate bounds; the optimisation then decides which one wins.

use roads::Direction;

use super::problem::{Input, Problem, State, Trajectory};
use super::stage::{D, PSI, S, V};
use crate::safe_stop::stopping_distance;

/// Where an initial guess came from.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    serde::Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Hypothesis {
    /// The previous plan, shifted to this instance's time.
    PreviousPlan,
    /// Stay in the ego's lane behind the worst-case rear of the lead.
    KeepLane,
    /// Change to the next lane on the left, pass the lead's worst-case
    /// front, come back.
    Overtake,
    /// Close in on the lead first (its rear beyond the worst-case window
    /// follows its prediction), then overtake as [`Hypothesis::Overtake`].
    CloseInOvertake,
    /// The least infeasible keep-lane or previous-plan solve, continued
    /// from its last iterate with more patience; solved only when no other
    /// hypothesis is feasible (`rescue.rs`).
    PatientRetry,
    /// Pull out at once and pass at three quarters of the reference speed;
    /// solved only when no other hypothesis is feasible (`rescue.rs`).
    SlowOvertake,
    /// A scripted guess of the exhaustive reference mode
    /// (`ltp::exhaustive`; its report names the script).
    Scripted,
}

impl Hypothesis {
    /// Whether it stays in the ego's lane (the regular stay guesses).
    pub(crate) fn stays(&self) -> bool {
        matches!(self, Hypothesis::PreviousPlan | Hypothesis::KeepLane)
    }

    /// Whether it passes the lead at the reference speed (the regular
    /// pass guesses).
    pub(crate) fn passes(&self) -> bool {
        matches!(self, Hypothesis::Overtake | Hypothesis::CloseInOvertake)
    }
}

/// A scripted guide policy (the exhaustive mode's grid): stay in the home
/// lane until `out_at_s`, drive in the lane centred at `d_pass_m` until
/// `back`, then return; never faster than `speed_mps`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct Script {
    /// When to leave the home lane [s after the instance]; `None` stays.
    pub out_at_s: Option<f64>,
    /// Centre of the lane to drive in [m].
    pub d_pass_m: f64,
    pub back: Back,
    /// Speed cap on the reference speed [m/s].
    pub speed_mps: f64,
}

/// When a scripted guess comes back to the home lane.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Back {
    /// Once 2 m past the worst-case front of this actor (index into the
    /// problem's actors).
    AfterPassing { actor: usize },
    /// At this time [s after the instance].
    At { t_s: f64 },
}

/// The lateral target and the car-following rule a policy applies.
#[derive(Debug, Clone, Copy)]
enum Lateral {
    Home,
    /// Pass the lead in the lane centred at `d_pass` and come back; with
    /// `close_in`, follow it until close enough to pull out
    /// ([`pull_out_now`]) first.
    PassThenHome {
        lead: usize,
        d_pass: f64,
        close_in: bool,
        /// Speed cap on the reference speed [m/s].
        v_cap: f64,
    },
    Scripted(Script),
}

/// One step of the guide policy at step j: lane keeping towards `d_target`
/// and IDM-style speed keeping at `v_target` behind `leader_rear` (if any),
/// clamped to the input and rate bounds.
fn policy(
    pb: &Problem,
    j: usize,
    x: &State,
    prev: &Input,
    (d_target, v_target): (f64, f64),
    leader: Option<(f64, f64)>,
) -> Input {
    let c = pb.config;
    let l = &pb.limits;
    let r = pb.step_road(j, x[S]);
    let v = x[V].max(0.0);
    // IDM towards v_target, with the worst-case leader's rear as the obstacle.
    let mut accel = l.accel_max_mps2 * (1.0 - (v / v_target.max(0.1)).powi(4));
    if let Some((rear, v_lead)) = leader {
        let gap = (rear - x[S]).max(0.1);
        let wanted = 2.0
            + stopping_distance(v, c).0
            + v * (v - v_lead).max(0.0) / (2.0 * 0.9f64.sqrt() * 0.9);
        accel -= l.accel_max_mps2 * (wanted / gap).powi(2);
    }
    // Lane keeping: a lateral speed towards the target, turned into a
    // heading and a yaw rate.
    let lat_speed = (0.4 * (d_target - x[D])).clamp(-0.8, 0.8);
    let psi_target = (lat_speed / v.max(1.0)).clamp(-0.25, 0.25);
    within_bounds(
        pb,
        r.curvature,
        x,
        prev,
        [accel, (psi_target - x[PSI]) / 1.5],
    )
}

/// `u` clamped to the input bounds (the vehicle's yaw rate ω + κν, with Π's
/// curvature `kappa`) and the rate bounds from `prev`.
fn within_bounds(pb: &Problem, kappa: f64, x: &State, prev: &Input, u: Input) -> Input {
    let c = pb.config;
    let l = &pb.limits;
    let dt = c.dt_s;
    let accel = u[0].clamp(l.accel_min_mps2, l.accel_max_mps2).clamp(
        prev[0] + l.jerk_min_mps3 * dt,
        prev[0] + l.jerk_max_mps3 * dt,
    );
    let v = x[V].max(0.0);
    let turn = kappa * v;
    // The steering's curvature too (`constraints::input_bounds`).
    let yaw_max = l.yaw_rate_max_rps.min(pb.ego.curvature_max_per_m(l) * v);
    let omega = u[1].clamp(-yaw_max - turn, yaw_max - turn).clamp(
        prev[1] - c.yaw_accel_max_rps2 * dt,
        prev[1] + c.yaw_accel_max_rps2 * dt,
    );
    [accel, omega]
}

/// The previous plan's input `u_ref` at a step, corrected towards its
/// state `x_ref` from the actual `x`, within the input and rate bounds.
fn track(pb: &Problem, x: &State, prev: &Input, u_ref: Input, x_ref: &State) -> Input {
    let accel = u_ref[0] + 0.05 * (x_ref[S] - x[S]) + 0.3 * (x_ref[V] - x[V]);
    let v = x[V].max(1.0);
    let psi_wanted = x_ref[PSI] + (0.2 * (x_ref[D] - x[D]) / v).clamp(-0.05, 0.05);
    let omega = u_ref[1] + 0.5 * (psi_wanted - x[PSI]);
    let kappa = pb.road.path.curvature(x[S].clamp(0.0, pb.road.length()));
    within_bounds(pb, kappa, x, prev, [accel, omega])
}

/// Time the overtake guess keeps for its lane change while it closes in
/// on the lead [s].
const PULL_OUT_LEAD_S: f64 = 3.0;

/// Whether the overtake guess leaves its lane now: when the lead's planned
/// rear is within the gap the guide policy would follow at, plus what it
/// closes in `PULL_OUT_LEAD_S`, plus a car length (at once when there is
/// no leader in the lane). Beyond the worst-case window the rear follows
/// the lead's prediction, so the ego may close in before it pulls out,
/// which the oracle prefers (issue 17: out at 8–12 s from far back).
fn pull_out_now(pb: &Problem, x: &State, leader: Option<(f64, f64)>) -> bool {
    let Some((rear, v_lead)) = leader else {
        return true;
    };
    let v = x[V].max(0.0);
    let follow = 2.0 + stopping_distance(v, pb.config).0;
    rear - x[S] <= follow + PULL_OUT_LEAD_S * (v - v_lead).max(0.0) + 5.0
}

/// The planned rear (zone rear) and speed at step j of the nearest
/// same-direction actor ahead of `s` in the lane around `d_lane`.
fn leader_at(pb: &Problem, j: usize, s: f64, d_lane: f64) -> Option<(f64, f64)> {
    let dt = pb.config.dt_s;
    pb.tvapf
        .actors
        .iter()
        .filter(|a| a.direction == Direction::Same)
        .map(|a| (a, &a.zones[j.min(a.zones.len() - 1)]))
        .filter(|(_, z)| (z.d_o - d_lane).abs() < z.half_d && z.s_c + z.half_s > s)
        .map(|(a, z)| {
            let k = (j + 1).min(a.planned.s_min.len() - 1);
            let v = if k > j {
                (a.planned.s_min[k] - a.planned.s_min[j]) / dt
            } else {
                0.0
            };
            (z.s_c - z.half_s, v)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

/// A shifted previous plan: its inputs and states from this instance on.
#[derive(Debug, Clone, Copy)]
pub struct Shifted<'a> {
    pub inputs: &'a [Input],
    /// States at the same steps as `inputs` (and one more).
    pub states: &'a [State],
}

/// Rolls out a policy from `x0`; where `fixed` (a shifted previous plan)
/// has inputs, they take precedence, with feedback towards its states: the
/// ego never starts exactly where the old plan said, and 30 s of open-loop
/// inputs from a slightly different state drift metres away (a 0.01 rad
/// heading error alone makes 3.6 m at 12 m/s), so the guess would no
/// longer be the old, feasible plan.
fn rollout_policy(pb: &Problem, lateral: Lateral, fixed: Option<Shifted<'_>>) -> Trajectory {
    let n = pb.steps();
    let dt = pb.config.dt_s;
    let mut lam = Vec::with_capacity(n);
    let mut x = pb.x0;
    let mut prev = pb.u_prev;
    // An ego already out of its lane is out (mid-manoeuvre, it does not
    // come back to pull out again).
    let home0 = pb.step_road(0, pb.x0[S]).d_home;
    let (mut out, mut passed) = ((pb.x0[D] - home0).abs() > 1.0, false);
    let model = vehicles::models::FrenetPointMass;
    let past = |actor: usize, j: usize, s: f64| {
        let z = &pb.tvapf.actors[actor].zones[j];
        s > z.s_c + z.half_s + 2.0
    };
    for j in 0..n {
        let r = pb.step_road(j, x[S]);
        let home = || (r.d_home, leader_at(pb, j, x[S], r.d_home));
        let u = if let Some(u) = fixed.and_then(|f| Some((f.inputs.get(j)?, f.states.get(j)?))) {
            track(pb, &x, &prev, *u.0, u.1)
        } else {
            let ((d_target, leader), v_target) = match lateral {
                Lateral::Home => (home(), r.v_ref),
                Lateral::PassThenHome {
                    lead,
                    d_pass,
                    close_in,
                    v_cap,
                } => {
                    let (d_home, leader) = home();
                    out |= !close_in || pull_out_now(pb, &x, leader);
                    passed |= out && past(lead, j, x[S]);
                    let v = r.v_ref.min(v_cap);
                    match (out, passed) {
                        (true, false) => ((d_pass, None), v),
                        _ => ((d_home, leader), v),
                    }
                }
                Lateral::Scripted(script) => {
                    let t = j as f64 * pb.config.dt_s;
                    let out = script.out_at_s.is_some_and(|t_out| t >= t_out);
                    passed |= out
                        && match script.back {
                            Back::AfterPassing { actor } => past(actor, j, x[S]),
                            Back::At { t_s } => t >= t_s,
                        };
                    let pass_lane = || (script.d_pass_m, leader_at(pb, j, x[S], script.d_pass_m));
                    (
                        if out && !passed { pass_lane() } else { home() },
                        r.v_ref.min(script.speed_mps),
                    )
                }
            };
            policy(pb, j, &x, &prev, (d_target, v_target), leader)
        };
        // No braking past a standstill (the guess's own rollout would run
        // backwards, and the SQP's iterates with it: a plan that waits
        // behind a stopped lead kept the heading they had swung, 0.065 rad
        // at 0 m/s), no turning faster than the car rolls.
        let u = pb.drivable(x, u);
        let next = vehicles::models::ContinuousModel::step(&model, &x.into(), &u.into(), dt);
        x = [next[S], next[D], next[PSI], next[V].max(0.0)];
        lam.push(u);
        prev = u;
    }
    Trajectory::rollout(pb.x0, lam, dt)
}

/// The rollout of a scripted guess.
pub fn scripted_guess(pb: &Problem, script: Script) -> Trajectory {
    rollout_policy(pb, Lateral::Scripted(script), None)
}

/// Largest violation (Eq. 15's units: metres, the TVAPF's normalised
/// distance) of the shifted previous plan for it to stand in for the fresh
/// hypothesis of its maneuver.
const PREVIOUS_PLAN_MAX_VIOLATION: f64 = 0.5;

/// The hypotheses worth solving for this instance. `previous` is the last
/// plan's inputs from now on and the maneuver it expressed: a previous
/// plan that stayed in lane already is the keep-lane hypothesis (warm), one
/// that overtook already is the overtake hypothesis, so the fresh rollout
/// of the same intent is left out while the previous plan is still
/// feasible; the other intent is always solved, so the decision can still
/// change.
pub fn initial_guesses(
    pb: &Problem,
    previous: Option<(Shifted<'_>, super::Maneuver)>,
) -> Vec<(Hypothesis, Trajectory)> {
    let (mut out, overtake_covered) = stay_guesses(pb, previous);
    if let (false, Some(target)) = (overtake_covered, pass_target(pb)) {
        out.extend(pass_guesses(pb, target));
    }
    out
}

/// The previous plan's and the keep-lane guesses of [`initial_guesses`],
/// and whether the previous plan stands in for the overtake hypotheses.
pub(crate) fn stay_guesses(
    pb: &Problem,
    previous: Option<(Shifted<'_>, super::Maneuver)>,
) -> (Vec<(Hypothesis, Trajectory)>, bool) {
    use super::Maneuver;
    let mut out = Vec::new();
    let (mut keep_covered, mut overtake_covered) = (false, false);
    if let Some((prev, maneuver)) = previous {
        let guess = rollout_policy(pb, Lateral::Home, Some(prev));
        // Only a previous plan that the new information left feasible is a
        // warm start for its intent: one that now runs into a zone (an
        // actor just seen, a worse prediction) is a poor start, and the
        // fresh rollout of the same intent is solved beside it.
        let (viol, _) = pb.violation(&guess, &pb.road_data(&guess));
        let still_valid = viol <= PREVIOUS_PLAN_MAX_VIOLATION;
        keep_covered = still_valid && matches!(maneuver, Maneuver::KeepLane | Maneuver::Follow);
        overtake_covered = still_valid && maneuver == Maneuver::Overtake;
        out.push((Hypothesis::PreviousPlan, guess));
    }
    if !keep_covered {
        out.push((
            Hypothesis::KeepLane,
            rollout_policy(pb, Lateral::Home, None),
        ));
    }
    (out, overtake_covered)
}

/// The overtake guesses of [`initial_guesses`]: pull out at once, and,
/// when it differs, close in on the lead first.
pub(crate) fn pass_guesses(pb: &Problem, target: PassTarget) -> Vec<(Hypothesis, Trajectory)> {
    let lateral = |close_in| Lateral::PassThenHome {
        lead: target.lead,
        d_pass: target.d_pass_m,
        close_in,
        v_cap: f64::INFINITY,
    };
    let now = rollout_policy(pb, lateral(false), None);
    let later = rollout_policy(pb, lateral(true), None);
    // Already close, both pull out at once: one guess.
    let apart = later
        .xi
        .iter()
        .zip(&now.xi)
        .any(|(a, b)| (a[D] - b[D]).abs() > 0.5);
    let mut out = Vec::new();
    if apart {
        out.push((Hypothesis::CloseInOvertake, later));
    }
    out.push((Hypothesis::Overtake, now));
    out
}

/// What the overtake hypotheses pass: the nearest same-direction actor
/// ahead in the ego's lane (index into the problem's actors), through the
/// next lane to its left (centred at `d_pass_m`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PassTarget {
    pub(crate) lead: usize,
    pub(crate) d_pass_m: f64,
}

/// The [`PassTarget`] of this instance, if there is a lead and a lane to
/// pass it in.
pub(crate) fn pass_target(pb: &Problem) -> Option<PassTarget> {
    let r0 = pb.step_road(0, pb.x0[S]);
    let cs = pb.road.cross_section(pb.x0[S]);
    let home = *cs.lane_at(r0.d_home)?;
    let pass_lane = cs
        .driving_lanes()
        .find(|l| (l.d_right - home.d_left).abs() < 1e-6)?;
    Some(PassTarget {
        lead: *ahead_in_lane(pb, &home).first()?,
        d_pass_m: pass_lane.centre(),
    })
}

/// The same-direction actors ahead of the ego in lane `home` (indices
/// into the problem's actors), nearest first.
pub(crate) fn ahead_in_lane(pb: &Problem, home: &roads::LaneSpan) -> Vec<usize> {
    let mut ahead: Vec<(usize, f64)> = pb
        .tvapf
        .actors
        .iter()
        .enumerate()
        .filter(|(_, a)| a.direction == Direction::Same && a.reach.centre(0) > pb.x0[S])
        .filter(|(_, a)| (a.zones[0].d_o - home.centre()).abs() < 0.5 * home.width())
        .map(|(k, a)| (k, a.reach.centre(0)))
        .collect();
    ahead.sort_by(|a, b| a.1.total_cmp(&b.1));
    ahead.into_iter().map(|(k, _)| k).collect()
}

/// The rescue stage's slower pass (`rescue.rs`): pull out at once and pass
/// `target`'s lead at `fraction` of the reference speed.
pub(crate) fn slow_pass_guess(pb: &Problem, target: PassTarget, fraction: f64) -> Trajectory {
    let v_ref = pb.step_road(0, pb.x0[S]).v_ref;
    let lateral = Lateral::PassThenHome {
        lead: target.lead,
        d_pass: target.d_pass_m,
        close_in: false,
        v_cap: fraction * v_ref,
    };
    rollout_policy(pb, lateral, None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltp::ocp_qp::fixtures::load;
    use crate::ltp::Ltp;

    /// Every guess is driven as a car can (`Problem::drivable`): behind a
    /// stopped lead the keep-lane guess braked past a standstill, 3.1 m/s
    /// backwards by the horizon's end, and the waiting plan the SQP reached
    /// from it kept a heading swung in place.
    #[test]
    fn the_guesses_neither_run_backwards_nor_turn_in_place() {
        for name in [
            "stopped_inside_the_rear_margin_of_a_stopped_lead.json",
            "stopped_behind_a_lead_that_may_drive_off.json",
            "paper_lead_and_oncoming.json",
        ] {
            let l = load(name);
            let ltp = Ltp::new(l.config.clone()).unwrap();
            let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
            let kappa_max = pb.ego.curvature_max_per_m(&pb.limits);
            for (h, t) in initial_guesses(&pb, None) {
                for (k, (u, x)) in t.lam.iter().zip(&t.xi).enumerate() {
                    let next = t.xi[k + 1][V];
                    assert!(next >= -1e-12, "{name} {h:?} step {k}: {next} m/s");
                    let yaw = u[1] + pb.path_turn_rps(*x);
                    let rolled = 0.5 * (x[V] + next);
                    assert!(
                        yaw.abs() <= kappa_max * rolled + 1e-12,
                        "{name} {h:?} step {k}: yaw rate {yaw} at {rolled} m/s"
                    );
                }
            }
        }
    }
}
