//! A recorded trajectory, replayed (a CommonRoad dynamic obstacle): the
//! actor's driver tracks the recording's arc length, speed and lateral
//! offset, [t, s, d, v] knots of its rear axle linearly interpolated.
//! After the last knot it goes on at the last speed.
//!
//! The plant is a physics body, so the replay is a tracking law, not a
//! teleport: a PD law on the arc-length error on top of the recording's
//! own acceleration. It ignores the traffic around it, as a recording
//! does; a replayed actor that a planner's mistake puts in its way is hit.

use super::{ActorBehaviour, JerkLimited};
use crate::world::{ActorCommand, VehicleView};

/// Gains of the tracking law on the arc-length and speed errors [1/s²,
/// 1/s].
const POSITION_GAIN: f64 = 1.0;
const SPEED_GAIN: f64 = 2.0;
/// Acceleration and jerk the replaying driver may use [m/s², m/s³]: a
/// recording is followed, whatever it asks.
const ACCEL_LIMIT_MPS2: f64 = 12.0;
const JERK_LIMIT_MPS3: f64 = 60.0;

/// The recording's state at time t: (s, d, v, dv/dt).
pub fn sample(states: &[[f64; 4]], t: f64) -> (f64, f64, f64, f64) {
    let n = states.len();
    if n == 0 {
        return (0.0, 0.0, 0.0, 0.0);
    }
    let last = states[n - 1];
    if t >= last[0] || n == 1 {
        // Sign of travel from the last stretch of the recording.
        let sign = if n > 1 && states[n - 2][1] > last[1] {
            -1.0
        } else {
            1.0
        };
        return (
            last[1] + sign * last[3] * (t - last[0]).max(0.0),
            last[2],
            last[3],
            0.0,
        );
    }
    let i = states.partition_point(|k| k[0] <= t).max(1);
    let (a, b) = (states[i - 1], states[i]);
    let h = (b[0] - a[0]).max(1e-9);
    let u = ((t - a[0]) / h).clamp(0.0, 1.0);
    let lerp = |k: usize| a[k] + u * (b[k] - a[k]);
    (lerp(1), lerp(2), lerp(3), (b[3] - a[3]) / h)
}

/// How far ahead a broadcast speed plan reaches [s] (the LTP's horizon).
const PLAN_HORIZON_S: f64 = 35.0;

#[derive(Debug, Clone)]
pub struct Replay {
    states: Vec<[f64; 4]>,
    /// The time of the last command [s].
    t_s: f64,
    /// +1 along +s, −1 against it.
    sign: f64,
    jerk: JerkLimited,
    limits: vehicles::KinematicLimits,
}

impl Replay {
    pub fn new(states: Vec<[f64; 4]>, sign: f64, limits: vehicles::KinematicLimits) -> Self {
        Self {
            states,
            t_s: 0.0,
            sign,
            jerk: JerkLimited::default(),
            limits: vehicles::KinematicLimits {
                accel_min_mps2: -ACCEL_LIMIT_MPS2,
                accel_max_mps2: ACCEL_LIMIT_MPS2,
                jerk_min_mps3: -JERK_LIMIT_MPS3,
                jerk_max_mps3: JERK_LIMIT_MPS3,
                ..limits
            },
        }
    }
}

impl ActorBehaviour for Replay {
    fn command(
        &mut self,
        me: &VehicleView,
        traffic: &super::Traffic<'_>,
        dt_s: f64,
    ) -> ActorCommand {
        // The command acts over the coming step: track where the
        // recording will be at its end.
        self.t_s = traffic.t_s;
        let (s, d, v, a) = sample(&self.states, traffic.t_s + dt_s);
        let my_s = me.rear.map_or(s, |r| r.s);
        let desired =
            a + POSITION_GAIN * self.sign * (s - my_s) + SPEED_GAIN * (v - me.state.speed_mps);
        ActorCommand {
            accel_mps2: self.jerk.next(desired, &self.limits, dt_s),
            lane_d_m: d,
        }
    }

    /// The recording's speeds from now on: a CommonRoad obstacle's
    /// future is part of the scenario, and the planner gets it as V2X
    /// intent (with its uncertainty) when the scenario says it broadcasts.
    fn speed_plan(&self, _me: &VehicleView) -> Option<Vec<[f64; 2]>> {
        let now = self.t_s;
        let mut plan = vec![[0.0, sample(&self.states, now).2]];
        plan.extend(
            self.states
                .iter()
                .filter(|k| k[0] > now && k[0] - now <= PLAN_HORIZON_S)
                .map(|k| [k[0] - now, k[3]]),
        );
        let last = plan[plan.len() - 1];
        if last[0] < PLAN_HORIZON_S {
            plan.push([PLAN_HORIZON_S, last[1]]);
        }
        Some(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_interpolate_and_extrapolate_at_the_last_speed() {
        let k = [
            [0.0, 10.0, -1.0, 5.0],
            [1.0, 15.0, -1.5, 5.0],
            [2.0, 21.0, -2.0, 7.0],
        ];
        let (s, d, v, a) = sample(&k, 1.5);
        assert!((s - 18.0).abs() < 1e-12 && (d + 1.75).abs() < 1e-12);
        assert!((v - 6.0).abs() < 1e-12 && (a - 2.0).abs() < 1e-12);
        let (s, _, v, a) = sample(&k, 3.0);
        assert_eq!((s, v, a), (28.0, 7.0, 0.0));
        let back = [[0.0, 50.0, 1.0, 4.0], [1.0, 46.0, 1.0, 4.0]];
        assert_eq!(sample(&back, 2.0).0, 42.0);
    }
}
