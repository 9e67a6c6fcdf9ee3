//! Longitudinal reachable sets of an actor over the horizon (Eqs. 8–10):
//! the least and greatest arc length it can reach at each LTP step, given
//! bounds on its speed and acceleration, propagated with saturation.
//!
//! The bounds come from one of two sources: with no V2X, an envelope
//! around the measured speed within the actor's class limits; with V2X, a
//! received intent (a planned speed profile) widened by an uncertainty
//! that grows with the message's age and with the prediction time.
//!
//! Propagation integrates the extreme speed profiles exactly (a ramp at
//! the acceleration bound until the speed bound, then the bound), so the
//! sets hold for actors moving in continuous time, not only for the
//! Euler steps of Eq. (8): the property test `reachable_sound.rs` drives
//! random admissible trajectories through them.
//!
//! Eq. (8) advances s at the actor's speed, which holds only along Π
//! itself: an actor in a lane at offset d, heading ψ to its lane, moves
//! along Π at ds/dt = v cos ψ / (1 − κ d). [`ReachableSet::propagate_along`]
//! takes the extremes of that stretch over each step's stretch of road
//! (a [`Stretch`]), so the sets stay sound on curves and at every offset.
//!
//! The bounds never invert: an actor measured above its class's maximum
//! speed keeps its measured speed as its upper bound (and the TVAPF says
//! it is above its class).

use serde::{Deserialize, Serialize};

/// Which way an actor drives along Π.
pub use roads::Direction;

/// An actor's dynamic limits (its class: Table 1 for the shipped
/// vehicles).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActorLimits {
    /// [m/s]
    pub speed_min_mps: f64,
    /// [m/s]
    pub speed_max_mps: f64,
    /// [m/s², negative]
    pub accel_min_mps2: f64,
    /// [m/s²]
    pub accel_max_mps2: f64,
}

impl From<&vehicles::KinematicLimits> for ActorLimits {
    /// A vehicle's class: its speed and acceleration bounds.
    fn from(l: &vehicles::KinematicLimits) -> Self {
        Self {
            speed_min_mps: l.speed_min_mps,
            speed_max_mps: l.speed_max_mps,
            accel_min_mps2: l.accel_min_mps2,
            accel_max_mps2: l.accel_max_mps2,
        }
    }
}

impl Default for ActorLimits {
    /// Table 1.
    fn default() -> Self {
        Self {
            speed_min_mps: 0.0,
            speed_max_mps: 12.5,
            accel_min_mps2: -0.9,
            accel_max_mps2: 0.9,
        }
    }
}

/// A received V2X intent: the actor's planned speed over time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct V2xIntent {
    /// Age of the message at planning time [s] (latency included).
    pub age_s: f64,
    /// (t [s] from the message's time stamp, speed [m/s]) knots, linearly
    /// interpolated and held after the last knot.
    pub speed_profile: Vec<[f64; 2]>,
}

impl V2xIntent {
    /// Planned speed `t` seconds after the message's time stamp.
    pub fn speed_at(&self, t: f64) -> Option<f64> {
        let p = &self.speed_profile;
        let first = p.first()?;
        if t <= first[0] {
            return Some(first[1]);
        }
        for w in p.windows(2) {
            if t <= w[1][0] {
                let f = (t - w[0][0]) / (w[1][0] - w[0][0]).max(1e-12);
                return Some(w[0][1] + f * (w[1][1] - w[0][1]));
            }
        }
        p.last().map(|k| k[1])
    }
}

/// Speed bounds at each LTP step j = 0..=N, along the actor's direction
/// of travel [m/s]; linear in time between steps.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedBounds {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

/// The no-V2X speed band of an actor measured at `speed_mps`: ± the
/// deviation within the class's speed range, and never below the measured
/// speed on top (an actor above its class keeps its speed as its bound).
pub fn envelope_band(speed_mps: f64, deviation_mps: f64, limits: &ActorLimits) -> (f64, f64) {
    let lo = (speed_mps - deviation_mps)
        .max(limits.speed_min_mps)
        .min(speed_mps.max(limits.speed_min_mps));
    let hi = (speed_mps + deviation_mps)
        .min(limits.speed_max_mps)
        .max(speed_mps)
        .max(lo);
    (lo, hi)
}

impl SpeedBounds {
    /// No V2X: the measured speed ± `deviation`, within the class limits.
    pub fn envelope(
        speed_mps: f64,
        deviation_mps: f64,
        limits: &ActorLimits,
        steps: usize,
    ) -> Self {
        Self::band(envelope_band(speed_mps, deviation_mps, limits), steps)
    }

    /// A constant band [lo, hi] over the horizon.
    pub fn band((lo, hi): (f64, f64), steps: usize) -> Self {
        Self {
            lo: vec![lo; steps + 1],
            hi: vec![hi.max(lo); steps + 1],
        }
    }

    /// V2X: the intent ± σ(t) with σ = σ₀ + growth·(age + t), within the
    /// class limits; step j is at t = j·dt after planning time. The bounds
    /// also always contain the measured speed at j = 0.
    pub fn from_intent(
        intent: &V2xIntent,
        speed_mps: f64,
        sigma0_mps: f64,
        growth_mps_per_s: f64,
        limits: &ActorLimits,
        dt_s: f64,
        steps: usize,
    ) -> Option<Self> {
        let mut lo = Vec::with_capacity(steps + 1);
        let mut hi = Vec::with_capacity(steps + 1);
        for j in 0..=steps {
            let t = j as f64 * dt_s;
            let plan = intent.speed_at(intent.age_s + t)?;
            let sigma = sigma0_mps + growth_mps_per_s * (intent.age_s + t);
            let mut l = (plan - sigma).max(limits.speed_min_mps);
            let mut h = (plan + sigma).min(limits.speed_max_mps);
            if j == 0 {
                l = l.min(speed_mps);
                h = h.max(speed_mps);
            }
            lo.push(l.min(h));
            hi.push(h.max(l));
        }
        Some(Self { lo, hi })
    }
}

/// [s_min(j), s_max(j)] for j = 0..=N [m].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReachableSet {
    pub s_min: Vec<f64>,
    pub s_max: Vec<f64>,
}

/// How an actor's lane stretches distance along Π: the least and
/// greatest ds_Π/ds_lane = cos ψ / (1 − κ d) over the actor's lane for
/// Π between two arc lengths.
pub trait Stretch {
    fn range(&self, s_lo: f64, s_hi: f64) -> (f64, f64);
}

/// A lane along a straight Π (or Π itself): no stretch.
pub struct Straight;

impl Stretch for Straight {
    fn range(&self, _s_lo: f64, _s_hi: f64) -> (f64, f64) {
        (1.0, 1.0)
    }
}

impl ReachableSet {
    /// Propagates an actor at arc length `s0` moving at `speed` [m/s]
    /// along `direction` on a straight lane (ds/dt = v), with per-step
    /// speed bounds and the class acceleration bounds, over
    /// `bounds.lo.len() − 1` steps of `dt`.
    pub fn propagate(
        s0: f64,
        speed_mps: f64,
        direction: Direction,
        bounds: &SpeedBounds,
        limits: &ActorLimits,
        dt_s: f64,
    ) -> Self {
        Self::propagate_along(s0, speed_mps, direction, bounds, limits, dt_s, &Straight)
    }

    /// [`ReachableSet::propagate`] along a lane that `stretch` maps onto
    /// Π: each step's distance in the lane is stretched by the greatest
    /// (for the far bound) or least (near bound) ds_Π/ds_lane over the
    /// stretch of Π that profile covers in that step.
    pub fn propagate_along(
        s0: f64,
        speed_mps: f64,
        direction: Direction,
        bounds: &SpeedBounds,
        limits: &ActorLimits,
        dt_s: f64,
        stretch: &dyn Stretch,
    ) -> Self {
        let steps = bounds.lo.len() - 1;
        let sign = if direction == Direction::Opposite {
            -1.0
        } else {
            1.0
        };
        let (mut fast_v, mut slow_v) = (speed_mps.max(0.0), speed_mps.max(0.0));
        let (mut far, mut near) = (vec![s0; steps + 1], vec![s0; steps + 1]);
        // Between steps the bounds are linear in time: over one step the
        // speed may reach the larger cap and the smaller floor of its ends.
        for j in 0..steps {
            let cap = bounds.hi[j].max(bounds.hi[j + 1]);
            let floor = bounds.lo[j].min(bounds.lo[j + 1]);
            let (dist, v) = ramp_to_cap(fast_v, limits.accel_max_mps2, cap, dt_s);
            fast_v = v;
            // The stretch over the Π it covers, which itself depends on
            // the stretch: one fixed-point pass from the lane distance.
            let f0 = stretch
                .range(
                    far[j].min(far[j] + sign * dist),
                    far[j].max(far[j] + sign * dist),
                )
                .1;
            let (a, b) = sorted(far[j], far[j] + sign * dist * f0.max(1.0) * 1.05);
            far[j + 1] = far[j] + sign * dist * stretch.range(a, b).1.max(f0);
            let (dist, v) = ramp_to_floor(slow_v, limits.accel_min_mps2, floor, dt_s);
            slow_v = v;
            let (a, b) = sorted(near[j], near[j] + sign * dist);
            near[j + 1] = near[j] + sign * dist * stretch.range(a, b).0;
        }
        if sign > 0.0 {
            Self {
                s_min: near,
                s_max: far,
            }
        } else {
            Self {
                s_min: far,
                s_max: near,
            }
        }
    }

    /// Eq. (9): the spread δs(j).
    pub fn spread(&self, j: usize) -> f64 {
        (self.s_max[j] - self.s_min[j]).abs()
    }

    /// Eq. (10): the centre s_o(j).
    pub fn centre(&self, j: usize) -> f64 {
        0.5 * (self.s_max[j] + self.s_min[j])
    }

    /// Whether `s` lies in the set at step j (with tolerance `tol`).
    pub fn contains(&self, j: usize, s: f64, tol: f64) -> bool {
        s >= self.s_min[j] - tol && s <= self.s_max[j] + tol
    }
}

/// The set a plan is held to (`PlannerConfig::worst_case_window_s`):
/// the worst case `worst` over the first `window` steps, and beyond them a
/// rear where the actor could be had it followed `nominal` (its positions
/// at a constant speed) until `window` steps before and then braked at
/// its worst, i.e. the worst case of a window re-observed at every step.
/// Only the rear moves (ahead of the worst case); the front stays the
/// worst case. For actors travelling along +s.
pub fn windowed_rear(worst: &ReachableSet, nominal: &[f64], window: usize) -> ReachableSet {
    let n = worst.s_min.len() - 1;
    let m = window.min(n);
    let brake = worst.s_min[m] - worst.s_min[0];
    let s_min = (0..=n)
        .map(|j| {
            if j <= m {
                worst.s_min[j]
            } else {
                (nominal[j - m] + brake)
                    .max(worst.s_min[j])
                    .min(worst.s_max[j])
            }
        })
        .collect();
    ReachableSet {
        s_min,
        s_max: worst.s_max.clone(),
    }
}

fn sorted(a: f64, b: f64) -> (f64, f64) {
    (a.min(b), a.max(b))
}

/// Distance and end speed over `dt` of the fastest profile: accelerate at
/// `a` until the speed reaches `cap`, then hold it (an actor already above
/// the cap is at the cap: the speed bound holds by assumption).
fn ramp_to_cap(v0: f64, a: f64, cap: f64, dt: f64) -> (f64, f64) {
    if v0 >= cap {
        return (cap * dt, cap);
    }
    let t_ramp = if a > 0.0 {
        ((cap - v0) / a).min(dt)
    } else {
        dt
    };
    let v_ramp = v0 + a.max(0.0) * t_ramp;
    (
        v0 * t_ramp + 0.5 * a.max(0.0) * t_ramp * t_ramp + v_ramp * (dt - t_ramp),
        v_ramp,
    )
}

/// Distance and end speed over `dt` of the slowest profile: decelerate at
/// `a` (< 0) until the speed reaches `floor`, then hold it.
fn ramp_to_floor(v0: f64, a: f64, floor: f64, dt: f64) -> (f64, f64) {
    if v0 <= floor {
        return (floor * dt, floor);
    }
    let t_ramp = if a < 0.0 {
        ((floor - v0) / a).min(dt)
    } else {
        dt
    };
    let v_ramp = v0 + a.min(0.0) * t_ramp;
    (
        v0 * t_ramp + 0.5 * a.min(0.0) * t_ramp * t_ramp + v_ramp * (dt - t_ramp),
        v_ramp,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_of_a_slow_lead() {
        // Lead at 6 m/s, ±3 m/s, ±0.9 m/s²: after 35 s the slowest has
        // braked to 3 m/s in 3.33 s, the fastest sped up to 9 m/s.
        let limits = ActorLimits::default();
        let b = SpeedBounds::envelope(6.0, 3.0, &limits, 70);
        let r = ReachableSet::propagate(100.0, 6.0, Direction::Same, &b, &limits, 0.5);
        let t1 = 3.0 / 0.9;
        let slow = 6.0 * t1 - 0.45 * t1 * t1 + 3.0 * (35.0 - t1);
        let fast = 6.0 * t1 + 0.45 * t1 * t1 + 9.0 * (35.0 - t1);
        assert!(
            (r.s_min[70] - (100.0 + slow)).abs() < 1e-9,
            "{}",
            r.s_min[70]
        );
        assert!(
            (r.s_max[70] - (100.0 + fast)).abs() < 1e-9,
            "{}",
            r.s_max[70]
        );
        assert!((r.spread(70) - (fast - slow)).abs() < 1e-9);
        assert!((r.centre(70) - (100.0 + 6.0 * 35.0)).abs() < 1e-9);
        assert_eq!((r.s_min[0], r.s_max[0]), (100.0, 100.0));
    }

    /// A lead at 3 m/s (band [0, 6], −0.9 m/s²) stops 5 m on in its worst
    /// case; with a 5 s window its rear at 35 s is where it stops if it
    /// brakes at 30 s: 3·30 + 5 m ahead, not 5 m.
    #[test]
    fn the_windowed_rear_of_a_slow_lead() {
        let limits = ActorLimits::default();
        let b = SpeedBounds::envelope(3.0, 3.0, &limits, 70);
        let worst = ReachableSet::propagate(100.0, 3.0, Direction::Same, &b, &limits, 0.5);
        let nominal = ReachableSet::propagate(
            100.0,
            3.0,
            Direction::Same,
            &SpeedBounds::band((3.0, 3.0), 70),
            &limits,
            0.5,
        );
        let w = windowed_rear(&worst, &nominal.s_min, 10);
        let stop = 9.0 / 1.8;
        assert!((worst.s_min[70] - (100.0 + stop)).abs() < 1e-9);
        assert_eq!(w.s_min[..=10], worst.s_min[..=10]);
        assert!(
            (w.s_min[70] - (100.0 + 90.0 + stop)).abs() < 1e-9,
            "{}",
            w.s_min[70]
        );
        assert_eq!(w.s_max, worst.s_max);
        assert!(w.s_min.windows(2).all(|p| p[1] >= p[0]));
    }

    #[test]
    fn oncoming_actor_moves_towards_minus_s() {
        let limits = ActorLimits::default();
        let b = SpeedBounds::envelope(8.0, 0.0, &limits, 10);
        let r = ReachableSet::propagate(500.0, 8.0, Direction::Opposite, &b, &limits, 0.5);
        assert!((r.s_min[10] - 460.0).abs() < 1e-9 && (r.s_max[10] - 460.0).abs() < 1e-9);
        let b = SpeedBounds::envelope(8.0, 2.0, &limits, 10);
        let r = ReachableSet::propagate(500.0, 8.0, Direction::Opposite, &b, &limits, 0.5);
        assert!(r.s_min[10] < 460.0 && r.s_max[10] > 460.0);
    }

    #[test]
    fn v2x_intent_narrows_the_set() {
        let limits = ActorLimits::default();
        let intent = V2xIntent {
            age_s: 0.2,
            speed_profile: vec![[0.0, 6.0], [10.0, 10.0]],
        };
        let v2x = SpeedBounds::from_intent(&intent, 6.0, 0.3, 0.05, &limits, 0.5, 70).unwrap();
        let env = SpeedBounds::envelope(6.0, 3.0, &limits, 70);
        let a = ReachableSet::propagate(0.0, 6.0, Direction::Same, &v2x, &limits, 0.5);
        let b = ReachableSet::propagate(0.0, 6.0, Direction::Same, &env, &limits, 0.5);
        assert!(
            a.spread(70) < 0.5 * b.spread(70),
            "{} vs {}",
            a.spread(70),
            b.spread(70)
        );
        // The intent accelerates to 10 m/s: its centre runs ahead of 6 m/s.
        assert!(a.centre(70) > 6.0 * 35.0 + 50.0);
        assert_eq!(intent.speed_at(20.0), Some(10.0));
        assert_eq!(intent.speed_at(5.0), Some(8.0));
    }
}
