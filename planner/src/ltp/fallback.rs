//! The Safe-Stop fallback of Section 4, for an instance where no hypothesis
//! is feasible: candidate braking manoeuvres, each checked over its whole
//! duration (to a standstill and beyond, while actors keep coming) against
//! every actor's committed sets — ahead, alongside, behind and oncoming.
//!
//! Candidates, in order of preference (the first verified one wins):
//! - `keep`: the rest of the fallback in force, when the last instance
//!   fell back too (no switching between manoeuvres while one is safe);
//! - `continue`: the rest of the last feasible plan, then braking to a
//!   standstill (the recursive-feasibility argument's own fallback);
//! - `home_behind`: braking while steering back into the ego's own lane
//!   (behind the actor alongside);
//! - `home_ahead`: holding speed while steering back into the own lane
//!   (ahead of the actor alongside), then braking;
//! - `stay`: braking in the lane the ego is in;
//!
//! each at comfort braking (Table 1's deceleration and jerk), then at the
//! Safe-Stop set's (Eq. 16, the braking the recursive-feasibility argument
//! provides for), then at the vehicle's emergency deceleration (its URDF's
//! `<brakes emergency_decel>`). An actor behind the ego in its direction is taken
//! to react: after the Safe-Stop reaction time τ (Eq. 16) it brakes at its
//! own class limit, the most its declared bounds let it. So an emergency
//! stop that a follower braking at its limit would run into is rejected,
//! and comfort braking wins where it is safe. With no verified candidate
//! the one with the largest minimum clearance to every actor's zone is
//! taken, and the plan says it is not verified.

use serde::Serialize;
use vehicles::models::{ContinuousModel, FrenetPointMass};

use super::constraints::bumpers;
use super::problem::{Problem, Trajectory};
use super::stage::{D, PSI, S, V};
use super::Plan;
use crate::reachable::Direction;
use crate::tvapf::{Actor, Tvapf};

/// Seconds a stopped candidate is still checked for, as actors come.
const HOLD_S: f64 = 10.0;

/// One candidate's check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateCheck {
    pub name: String,
    /// Out of every zone and on the road over its whole duration.
    pub verified: bool,
    /// The most its rear axle or a bumper lies beyond the FHOCP's lateral
    /// bounds, or its front past the drivable end, over its duration (0:
    /// within them) [m].
    pub off_road_m: f64,
    /// Least separation from any actor's zone rectangle over its duration
    /// (negative: inside) [m].
    pub min_clearance_m: f64,
    /// When it is at a standstill, from the instance [s].
    pub stop_s: f64,
    /// Its strongest deceleration [m/s²].
    pub peak_decel_mps2: f64,
}

/// How hard a candidate brakes, the gentlest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BrakingTier {
    /// Table 1's deceleration and jerk.
    Comfort,
    /// The Safe-Stop set's (Eq. 16: `stop_decel_mps2`, `stop_jerk_mps3`),
    /// the braking the recursive-feasibility argument provides for: the
    /// plan's window stop (`safe_stop::WindowStop`) and its terminal set
    /// are stoppable at it.
    SafeStop,
    /// The vehicle's emergency deceleration (its URDF's `<brakes
    /// emergency_decel>`), at the Safe-Stop jerk.
    Emergency,
}

/// How the fallback went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FallbackReport {
    pub chosen: String,
    pub verified: bool,
    /// How the chosen candidate brakes.
    pub braking: BrakingTier,
    /// Whether it brakes at the emergency deceleration.
    pub emergency: bool,
    pub candidates: Vec<CandidateCheck>,
}

/// Where a candidate steers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Steer {
    /// Back into the ego's own lane.
    Home,
    /// Along the centre of the lane that holds this offset.
    Lane(f64),
}

/// When a candidate brakes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Brake {
    Now,
    /// Once back within 0.5 m of its own lane's centre.
    AtHome,
}

/// A candidate's braking: deceleration and jerk [m/s², m/s³, magnitudes].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Braking {
    decel: f64,
    jerk: f64,
}

/// The fallback trajectory for `pb` at `time_s` and how it was chosen.
pub(crate) fn fallback(
    pb: &Problem,
    last_feasible: Option<&Plan>,
    last_fallback: Option<&Plan>,
    time_s: f64,
) -> (Trajectory, FallbackReport) {
    let c = pb.config;
    let comfort = Braking {
        decel: -pb.limits.accel_min_mps2,
        jerk: -pb.limits.jerk_min_mps3,
    };
    let emergency = Braking {
        decel: pb.emergency_decel_mps2.max(comfort.decel),
        jerk: c.stop_jerk_mps3,
    };
    let safe_stop = Braking {
        decel: (-c.stop_decel_mps2).clamp(comfort.decel, emergency.decel),
        jerk: c.stop_jerk_mps3,
    };
    let braking_of = |tier| match tier {
        BrakingTier::Comfort => comfort,
        BrakingTier::SafeStop => safe_stop,
        BrakingTier::Emergency => emergency,
    };
    let now = Trajectory {
        xi: vec![pb.x0],
        lam: Vec::new(),
    };
    let rest_of = |p: &Plan| rest_from(pb, p, time_s);
    let rest = last_feasible.and_then(rest_of);
    let x0 = pb.x0;
    let lane = pb
        .road
        .cross_section(x0[S].clamp(0.0, pb.road.length()))
        .lane_at(x0[D])
        .map_or(x0[D], |l| l.centre());
    let mut candidates: Vec<(String, Trajectory, BrakingTier)> = Vec::new();
    if let Some((p, r)) = last_fallback.and_then(|p| Some((p, rest_of(p)?))) {
        let tier = p
            .fallback
            .as_ref()
            .map_or(BrakingTier::Comfort, |f| f.braking);
        let t = stop_after(pb, r, Steer::Home, Brake::Now, braking_of(tier));
        candidates.push(("keep".to_string(), t, tier));
    }
    // The Safe-Stop tier only where it lies strictly between the others.
    let tiers = [
        (BrakingTier::Comfort, "comfort"),
        (BrakingTier::SafeStop, "safe_stop"),
        (BrakingTier::Emergency, "emergency"),
    ]
    .into_iter()
    .filter(|&(tier, _)| {
        tier != BrakingTier::SafeStop
            || (comfort.decel < safe_stop.decel && safe_stop.decel < emergency.decel)
    });
    for (tier, tag) in tiers {
        let braking = braking_of(tier);
        if let Some(r) = &rest {
            let t = stop_after(pb, r.clone(), Steer::Home, Brake::Now, braking);
            candidates.push((format!("continue_{tag}"), t, tier));
        }
        for (name, steer, brake) in [
            ("home_behind", Steer::Home, Brake::Now),
            ("home_ahead", Steer::Home, Brake::AtHome),
            ("stay", Steer::Lane(lane), Brake::Now),
        ] {
            let t = stop_after(pb, now.clone(), steer, brake, braking);
            candidates.push((format!("{name}_{tag}"), t, tier));
        }
    }
    let longest = candidates
        .iter()
        .map(|(_, t, _)| t.xi.len())
        .max()
        .unwrap_or(1);
    let sets = long_sets(pb, longest - 1 + (HOLD_S / c.dt_s).ceil() as usize);
    let checks: Vec<CandidateCheck> = candidates
        .iter()
        .map(|(name, t, _)| check(pb, &sets, name, t))
        .collect();
    let pick = pick(&checks, c.road_edge_margin_m);
    let (name, trajectory, tier) = candidates.swap_remove(pick);
    let report = FallbackReport {
        chosen: name,
        verified: checks[pick].verified,
        braking: tier,
        emergency: tier == BrakingTier::Emergency,
        candidates: checks,
    };
    (trajectory, report)
}

/// The candidate taken: the first verified one; with none, of those that
/// stay on the road the one of largest clearance, and only then the rest.
/// A candidate is on the road within `edge_margin_m` beyond the FHOCP's
/// bounds: they keep that margin off the edge, and preferring the strict
/// bounds took −4 m/s² stops over comfortable ones a few centimetres past
/// them (oncoming_grid_ranges c0012, c0052).
/// Of equal clearances the first, the gentlest braking: `max_by` alone
/// took the last, so a stopped ego behind a stopped lead (every candidate
/// the same standstill) counted as braking at the emergency deceleration,
/// 150 times in a run (close_behind_lead c0121). By clearance alone the
/// pick took candidates that drove off the road (out_of_bounds c0093).
fn pick(checks: &[CandidateCheck], edge_margin_m: f64) -> usize {
    let on_road = |k: &CandidateCheck| k.off_road_m <= edge_margin_m;
    checks.iter().position(|k| k.verified).unwrap_or_else(|| {
        (0..checks.len())
            .rev()
            .max_by(|&a, &b| {
                let (ka, kb) = (&checks[a], &checks[b]);
                on_road(ka)
                    .cmp(&on_road(kb))
                    .then(ka.min_clearance_m.total_cmp(&kb.min_clearance_m))
            })
            .expect("a candidate")
    })
}

/// The rest of plan `p` from `time_s`, driven from where the ego is: its
/// inputs (held over each of its steps) replayed from `pb.x0`. Slicing the
/// plan's own states instead would check, and hand the controller, a
/// trajectory that starts wherever the plan expected the ego to be: after
/// a fallback has run for a while, tens of metres from the ego, and, with
/// instances closer together than the plan's steps, never advancing. Not
/// `Trajectory::rollout`: replayed from a slower state, the plan's braking
/// would pass a standstill, so the speed stops at zero.
fn rest_from(pb: &Problem, p: &Plan, time_s: f64) -> Option<Trajectory> {
    let dt = pb.config.dt_s;
    let offset = time_s - p.t0_s;
    let lam = &p.trajectory.lam;
    if !(offset >= 0.0 && offset < lam.len() as f64 * dt) {
        return None;
    }
    let mut t = Trajectory {
        xi: vec![pb.x0],
        lam: Vec::new(),
    };
    let mut j = 0;
    while let Some(u) = lam.get(((offset + j as f64 * dt) / dt + 1e-9).floor() as usize) {
        let x = *t.xi.last().expect("a start state");
        let u = pb.drivable(x, *u);
        let nx = ContinuousModel::step(&FrenetPointMass, &x.into(), &u.into(), dt);
        t.xi.push([nx[0], nx[1], nx[2], nx[3].max(0.0)]);
        t.lam.push(u);
        j += 1;
    }
    Some(t)
}

/// Extends `t` by a braking manoeuvre to a standstill (jerk-limited to
/// `braking`, steering as `steer` says, braking when `brake` says) and pads
/// it to at least the horizon.
fn stop_after(
    pb: &Problem,
    mut t: Trajectory,
    steer: Steer,
    brake: Brake,
    braking: Braking,
) -> Trajectory {
    let c = pb.config;
    let model = FrenetPointMass;
    let mut x = *t.xi.last().expect("a start state");
    let mut accel = t.lam.last().map_or(pb.u_prev[0], |u| u[0]).min(0.0);
    let mut braking_started = brake == Brake::Now;
    while t.lam.len() < c.steps || x[V] > 1e-9 {
        let v = x[V];
        let j = t.lam.len().min(c.steps);
        let d_home = pb.step_road(j, x[S]).d_home;
        let target = match steer {
            Steer::Home => d_home,
            Steer::Lane(d) => d,
        };
        braking_started |= (x[D] - d_home).abs() < 0.5;
        let wanted = if braking_started { -braking.decel } else { 0.0 };
        accel = accel + (wanted - accel).clamp(-braking.jerk * c.dt_s, braking.jerk * c.dt_s);
        let psi_target = (0.4 * (target - x[D]) / v.max(1.0)).clamp(-0.25, 0.25);
        let u = pb.drivable(x, [accel, (psi_target - x[PSI]) / 2.0]);
        let nx = ContinuousModel::step(&model, &x.into(), &u.into(), c.dt_s);
        x = [nx[0], nx[1], nx[2], nx[3].max(0.0)];
        t.lam.push(u);
        t.xi.push(x);
        if t.lam.len() > 10 * c.steps {
            break;
        }
    }
    t
}

/// Every actor's zones over `steps` steps (past the horizon), with the
/// actors behind the ego in its direction braking at their class limit
/// after the reaction time: from its farthest (accelerating until it
/// reacts, then braking) to its nearest (braking at once), to a standstill
/// — its speed band does not bind an actor that brakes for a car stopping
/// ahead of it.
fn long_sets(pb: &Problem, steps: usize) -> Tvapf {
    let mut config = pb.config.clone();
    config.steps = steps.max(pb.config.steps);
    let mut sets = Tvapf::new(&pb.actors, &pb.ego, &config, pb.road);
    for (f, a) in sets.actors.iter_mut().zip(&pb.actors) {
        if a.direction == Direction::Opposite || a.s >= pb.x0[S] {
            continue;
        }
        let far = braking_profile(a, config.stop_reaction_s, config.dt_s, config.steps);
        let near = braking_profile(a, 0.0, config.dt_s, config.steps);
        for j in 0..f.reach.s_min.len() {
            let lo = f.reach.s_min[j].min(near[j]);
            f.reach.s_max[j] = f.reach.s_max[j].min(far[j]).max(lo);
            f.reach.s_min[j] = lo;
        }
        f.zones = f.shape.zones(&f.reach, a.d);
    }
    sets.hold_behind((pb.x0[S], pb.x0[D]), pb.config.sigma_s_m);
    sets
}

/// The farthest an actor gets that accelerates at its limit for
/// `reaction_s`, then brakes at its limit to a standstill [m], per step.
fn braking_profile(a: &Actor, reaction_s: f64, dt: f64, steps: usize) -> Vec<f64> {
    let l = &a.limits;
    let (mut s, mut v) = (a.s, a.speed_mps.max(0.0));
    let sub = 10;
    let h = dt / sub as f64;
    let mut out = vec![s];
    for j in 0..steps {
        for k in 0..sub {
            let t = (j * sub + k) as f64 * h;
            let acc = if t < reaction_s {
                l.accel_max_mps2
            } else {
                l.accel_min_mps2
            };
            let nv = (v + acc * h).clamp(0.0, v.max(l.speed_max_mps));
            s += 0.5 * (v + nv) * h;
            v = nv;
        }
        out.push(s);
    }
    out
}

/// The check of one candidate against `sets` and the road: the FHOCP's
/// lateral bounds (on the rear axle and both bumpers, as
/// `constraints::state_bounds`) and where it stops being drivable (the
/// ego's front stays short of the end).
fn check(pb: &Problem, sets: &Tvapf, name: &str, t: &Trajectory) -> CandidateCheck {
    // The zones reach past the longest candidate; with no actor, the
    // candidate itself is checked to its end.
    let n = sets
        .actors
        .first()
        .map_or(t.xi.len() - 1, |a| a.zones.len() - 1);
    let mut worst: f64 = 0.0;
    let mut off_road: f64 = 0.0;
    let mut clearance = f64::INFINITY;
    let last = *t.xi.last().expect("a state");
    for j in 1..=n.max(1) {
        let p = t.xi.get(j).copied().unwrap_or(last);
        if !sets.actors.is_empty() {
            worst = worst.max(sets.violation(j, p[S], p[D]));
            for a in &sets.actors {
                let z = &a.zones[j];
                let sep = ((p[S] - z.s_c).abs() - z.half_s).max((p[D] - z.d_o).abs() - z.half_d);
                clearance = clearance.min(sep);
            }
        }
        let r = pb.step_road(j.min(pb.steps()), p[S]);
        let [(rear, _), (front, _)] = bumpers(&pb.ego, p[D], p[PSI]);
        for d in [p[D], rear, front] {
            off_road = off_road.max(d - r.d_max).max(r.d_min - d);
        }
        off_road = off_road.max(p[S] + pb.ego.front_m - pb.drivable_end_m);
    }
    let tol = pb.config.feasibility_tol;
    let stop =
        t.xi.iter()
            .position(|x| x[V] < 1e-6)
            .unwrap_or(t.xi.len() - 1);
    CandidateCheck {
        name: name.to_string(),
        verified: worst.max(off_road) <= tol,
        off_road_m: off_road,
        min_clearance_m: clearance,
        stop_s: stop as f64 * pb.config.dt_s,
        peak_decel_mps2: t.lam.iter().map(|u| -u[0]).fold(0.0, f64::max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(name: &str, verified: bool, off_road_m: f64, clearance_m: f64) -> CandidateCheck {
        CandidateCheck {
            name: name.into(),
            verified,
            off_road_m,
            min_clearance_m: clearance_m,
            stop_s: 0.0,
            peak_decel_mps2: 0.0,
        }
    }

    #[test]
    fn the_pick_takes_the_first_verified_then_the_road_then_the_clearance() {
        let verified = [
            check("a", false, 0.0, 5.0),
            check("b", true, 0.0, 0.5),
            check("c", true, 0.0, 1.0),
        ];
        assert_eq!(pick(&verified, 0.1), 1);
        // None verified: the one that stays on the road, though nearer;
        // within the edge margin past the bounds is on the road.
        let unverified = [
            check("off", false, 0.5, 3.0),
            check("on", false, 0.05, -0.5),
            check("on_nearer", false, 0.0, -1.0),
        ];
        assert_eq!(pick(&unverified, 0.1), 1);
        // All off the road: by clearance; of equals the first.
        let off = [
            check("x", false, 0.5, -1.0),
            check("y", false, 0.3, 2.0),
            check("z", false, 0.2, 2.0),
        ];
        assert_eq!(pick(&off, 0.1), 1);
    }
}
