//! Trajectory resampling and synchronisation (Section 2.2): the LTP's Ξ*
//! (Frenet, 0.5 s knots, stamped with its instance's absolute time) turned
//! into χ_ref = [x, y, θ, v, δ] (rear axle, Cartesian, Eq. 18's state) at
//! any absolute time, by linear interpolation of the knots and T_fc.
//!
//! The heading reference is θ = θ_Π(s) + ψ, and the steering reference the
//! single-track angle of the planned path's curvature: with the point-mass
//! model the world yaw rate is ω + κ_Π(s)·ν cos ψ, so δ = atan(L·r/ν).
//!
//! Plans are synchronised by absolute time: a new plan takes over at the
//! first sample at or after its time stamp, even mid-way through the old
//! one; past the end of a plan the reference continues with the Safe-Stop
//! braking manoeuvre to a standstill and then holds, so no sample is ever
//! out of range.

use roads::Road;

use crate::ltp::Plan;

/// Below this speed the steering reference uses it as the speed [m/s],
/// since δ = atan(L r / v) degenerates at a standstill.
const STEER_MIN_SPEED_MPS: f64 = 0.5;

/// One reference sample: χ_ref and the feedforward input.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RefSample {
    /// Absolute time [s].
    pub t_s: f64,
    /// χ_ref = [x, y, θ, v, δ].
    pub chi: [f64; 5],
    /// Planned longitudinal acceleration [m/s²] (feedforward).
    pub accel_mps2: f64,
    /// The Frenet sample it came from: [s, d, ψ, ν].
    pub frenet: [f64; 4],
}

/// The plan being tracked and the one that will replace it.
#[derive(Debug, Clone, Default)]
pub struct ReferenceTrack {
    plans: Vec<Plan>,
    /// Braking deceleration of the tail after a plan's end [m/s², < 0].
    pub tail_decel_mps2: f64,
}

impl ReferenceTrack {
    pub fn new(tail_decel_mps2: f64) -> Self {
        Self {
            plans: Vec::new(),
            tail_decel_mps2,
        }
    }

    /// Adds a plan; it takes over from its own time stamp on. Plans older
    /// than the newest one that has started are dropped.
    pub fn push(&mut self, plan: Plan) {
        self.plans.retain(|p| p.t0_s < plan.t0_s);
        self.plans.push(plan);
    }

    /// The plan in force at `t`: the newest whose time stamp is ≤ t.
    pub fn active(&self, t_s: f64) -> Option<&Plan> {
        self.plans
            .iter()
            .rev()
            .find(|p| p.t0_s <= t_s + 1e-9)
            .or(self.plans.first())
    }

    /// Forgets plans that no sample from `t` on can use.
    pub fn prune(&mut self, t_s: f64) {
        if let Some(k) = self.plans.iter().rposition(|p| p.t0_s <= t_s + 1e-9) {
            self.plans.drain(..k);
        }
    }

    /// χ_ref at absolute time `t` on `road` for a car of wheelbase `l`.
    pub fn sample(&self, road: &Road, wheelbase_m: f64, t_s: f64) -> Option<RefSample> {
        let plan = self.active(t_s)?;
        Some(sample_plan(
            plan,
            road,
            wheelbase_m,
            t_s,
            self.tail_decel_mps2,
        ))
    }

    /// `n` samples every `dt` from `t0` (the NMPC's horizon).
    pub fn horizon(
        &self,
        road: &Road,
        wheelbase_m: f64,
        t0_s: f64,
        dt_s: f64,
        n: usize,
    ) -> Option<Vec<RefSample>> {
        (0..n)
            .map(|k| self.sample(road, wheelbase_m, t0_s + k as f64 * dt_s))
            .collect()
    }
}

/// Frenet state and input of a plan at absolute time `t`: linear between
/// knots, the Safe-Stop tail after the last one, the first knot before it.
pub fn frenet_at(plan: &Plan, t_s: f64, tail_decel_mps2: f64) -> ([f64; 4], [f64; 2]) {
    let tr = &plan.trajectory;
    let n = tr.lam.len();
    let tau = ((t_s - plan.t0_s) / plan.dt_s).max(0.0);
    if tau < n as f64 {
        let k = tau.floor() as usize;
        let f = tau - k as f64;
        let (a, b) = (tr.xi[k], tr.xi[k + 1]);
        let x = [0, 1, 2, 3].map(|i| a[i] + f * (b[i] - a[i]));
        // Inputs are held over a step (zero-order hold, Eq. 12).
        return (x, tr.lam[k]);
    }
    // Past the end: brake from the last knot to a standstill, then hold.
    let last = tr.xi[n];
    let dt = (tau - n as f64) * plan.dt_s;
    let decel = tail_decel_mps2.min(-1e-6).abs();
    let v0 = last[3].max(0.0);
    let t_stop = v0 / decel;
    let te = dt.min(t_stop);
    let dist = v0 * te - 0.5 * decel * te * te;
    let v = (v0 - decel * te).max(0.0);
    let (c, s) = (last[2].cos(), last[2].sin());
    let accel = if dt < t_stop { -decel } else { 0.0 };
    (
        [last[0] + dist * c, last[1] + dist * s, last[2], v],
        [accel, 0.0],
    )
}

/// χ_ref of a plan at absolute time `t` (see [`ReferenceTrack::sample`]).
pub fn sample_plan(
    plan: &Plan,
    road: &Road,
    wheelbase_m: f64,
    t_s: f64,
    tail_decel_mps2: f64,
) -> RefSample {
    let (x, u) = frenet_at(plan, t_s, tail_decel_mps2);
    let s = x[0].clamp(0.0, road.length());
    let q = road.path.sample(s);
    let n = q.normal();
    // Beyond the road's end (a tail that runs past it) the reference
    // continues straight along the end tangent.
    let over = x[0] - s;
    let t = q.tangent();
    let px = q.x + over * t[0] + x[1] * n[0];
    let py = q.y + over * t[1] + x[1] * n[1];
    let theta = q.heading + x[2];
    let yaw_rate = u[1] + q.curvature * x[3] * x[2].cos();
    let delta = (wheelbase_m * yaw_rate / x[3].max(STEER_MIN_SPEED_MPS)).atan();
    RefSample {
        t_s,
        chi: [px, py, theta, x[3], delta],
        accel_mps2: u[0],
        frenet: x,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltp::{Maneuver, PlanStatus, Trajectory};

    fn plan(t0: f64, x0: [f64; 4], lam: Vec<[f64; 2]>) -> Plan {
        Plan {
            t0_s: t0,
            dt_s: 0.5,
            trajectory: Trajectory::rollout(x0, lam, 0.5),
            status: PlanStatus::Converged,
            maneuver: Maneuver::KeepLane,
            winner: None,
            cost: 0.0,
            max_violation: 0.0,
            iterations: 0,
            time_s: 0.0,
            hypotheses: Vec::new(),
            fallback_verified: None,
            fallback: None,
            actors: Vec::new(),
            commit_events: Vec::new(),
            pass_closed: false,
        }
    }

    #[test]
    fn straight_road_round_trip_is_exact() {
        let road = Road::paper();
        let p = plan(10.0, [100.0, -2.0, 0.0, 10.0], vec![[0.5, 0.0]; 70]);
        let track = {
            let mut t = ReferenceTrack::new(-4.0);
            t.push(p.clone());
            t
        };
        for k in 0..=175 {
            let t = 10.0 + k as f64 * 0.2;
            let r = track.sample(&road, 2.7, t).unwrap();
            let back = road.path.to_frenet(r.chi[0], r.chi[1]).unwrap();
            assert!((back.s - r.frenet[0]).abs() < 1e-9 && (back.d - r.frenet[1]).abs() < 1e-9);
            // At the knots the sample is the plan's own state.
            if k % 5 == 0 && 2 * k / 5 <= 70 {
                let j = 2 * k / 5;
                let x = p.trajectory.xi[j];
                assert!(
                    (r.frenet[0] - x[0]).abs() < 1e-9 && (r.chi[3] - x[3]).abs() < 1e-9,
                    "knot {j}"
                );
                assert!(r.chi[2].abs() < 1e-12 && r.chi[4].abs() < 1e-12);
            }
        }
    }

    #[test]
    fn steering_reference_follows_the_path_curvature() {
        let road = Road::paper_curved();
        // Lane keeping on the R = 200 m arc: δ = atan(L/R).
        let p = plan(0.0, [425.0, -2.0, 0.0, 10.0], vec![[0.0, 0.0]; 4]);
        let r = sample_plan(&p, &road, 2.7, 0.0, -4.0);
        assert!(
            (r.chi[4] - (2.7f64 / 200.0).atan()).abs() < 1e-4,
            "{}",
            r.chi[4]
        );
    }

    #[test]
    fn a_new_plan_takes_over_at_its_time_stamp() {
        let road = Road::paper();
        let mut track = ReferenceTrack::new(-4.0);
        track.push(plan(0.0, [100.0, -2.0, 0.0, 10.0], vec![[0.0, 0.0]; 70]));
        // Replanned at 5.1 s (not on a 0.2 s sample): from a different
        // state, so the switch is visible.
        track.push(plan(5.1, [151.0, -1.0, 0.0, 12.0], vec![[0.0, 0.0]; 70]));
        let before = track.sample(&road, 2.7, 5.0).unwrap();
        assert!((before.frenet[0] - 150.0).abs() < 1e-9 && before.frenet[1] == -2.0);
        let after = track.sample(&road, 2.7, 5.2).unwrap();
        assert!((after.frenet[0] - (151.0 + 12.0 * 0.1)).abs() < 1e-9 && after.frenet[1] == -1.0);
        track.prune(5.2);
        assert_eq!(track.active(5.2).unwrap().t0_s, 5.1);
        // Samples before any plan use the first one, never panic.
        assert!(track.sample(&road, 2.7, -3.0).is_some());
    }

    #[test]
    fn past_the_end_the_tail_brakes_to_a_standstill_and_holds() {
        let road = Road::paper();
        let p = plan(0.0, [100.0, -2.0, 0.0, 8.0], vec![[0.0, 0.0]; 70]);
        let end_s = p.trajectory.xi[70][0];
        let r = sample_plan(&p, &road, 2.7, 35.0 + 1.0, -4.0);
        assert!((r.chi[3] - 4.0).abs() < 1e-9 && (r.frenet[0] - (end_s + 6.0)).abs() < 1e-9);
        let held = sample_plan(&p, &road, 2.7, 35.0 + 100.0, -4.0);
        assert_eq!(held.chi[3], 0.0);
        assert!((held.frenet[0] - (end_s + 8.0)).abs() < 1e-9);
        assert_eq!(held.accel_mps2, 0.0);
    }
}
