//! The driver of an actor: lane keeping by pure pursuit of a lane centre
//! and speed tracking with Table 1's acceleration and jerk limits, so
//! actors are physical vehicles steered the way a simple ADAS would.

use roads::{FrenetPoint, Road};

use crate::actuators::Command;
use crate::VehicleState;
use vehicles::VehicleSpec;

/// Which way along Π the actor drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Travel {
    /// Towards +s.
    Forward,
    /// Towards −s (oncoming traffic on the built-in roads).
    Backward,
}

/// Gains and lookahead of [`LaneKeepingDriver`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriverGains {
    /// Lookahead time of the pure pursuit [s].
    pub lookahead_s: f64,
    /// Shortest lookahead distance [m].
    pub min_lookahead_m: f64,
    /// Acceleration per m/s of speed error [1/s].
    pub speed_gain: f64,
}

impl Default for DriverGains {
    fn default() -> Self {
        Self {
            lookahead_s: 1.2,
            min_lookahead_m: 8.0,
            speed_gain: 0.6,
        }
    }
}

/// Keeps a lateral offset `d` along Π and tracks a speed.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneKeepingDriver {
    /// Lateral offset of the path to follow (a lane centre) [m].
    pub lane_d_m: f64,
    pub travel: Travel,
    pub gains: DriverGains,
    s_guess: Option<f64>,
    last_accel_mps2: f64,
    /// Arc length of the actor's rear axle at the last command [m].
    pub last_s_m: Option<f64>,
}

impl LaneKeepingDriver {
    pub fn new(lane_d_m: f64, travel: Travel) -> Self {
        Self {
            lane_d_m,
            travel,
            gains: DriverGains::default(),
            s_guess: None,
            last_accel_mps2: 0.0,
            last_s_m: None,
        }
    }

    /// The command that tracks `target_speed` [m/s]; `dt` [s] is the time
    /// since the last command (for the jerk limit).
    pub fn command(
        &mut self,
        road: &Road,
        spec: &VehicleSpec,
        state: &VehicleState,
        target_speed_mps: f64,
        dt: f64,
    ) -> Command {
        let accel = self.gains.speed_gain * (target_speed_mps - state.speed_mps);
        self.command_with_accel(road, spec, state, accel, dt)
    }

    /// Lane keeping with a given longitudinal acceleration [m/s²] (clamped
    /// to the vehicle's acceleration and jerk limits).
    pub fn command_with_accel(
        &mut self,
        road: &Road,
        spec: &VehicleSpec,
        state: &VehicleState,
        accel_mps2: f64,
        dt: f64,
    ) -> Command {
        let l = &spec.limits;
        let jerk =
            (accel_mps2 - self.last_accel_mps2).clamp(l.jerk_min_mps3 * dt, l.jerk_max_mps3 * dt);
        let accel = (self.last_accel_mps2 + jerk).clamp(l.accel_min_mps2, l.accel_max_mps2);
        self.command_exact(road, spec, state, None, accel)
    }

    /// Lane keeping with exactly this longitudinal acceleration [m/s²]:
    /// whoever calls shapes it (an actor's behaviour with its own limits).
    /// `rear` is the rear axle's Frenet point if the caller has it (the
    /// world's view of the same step), else the driver projects it.
    pub fn command_exact(
        &mut self,
        road: &Road,
        spec: &VehicleSpec,
        state: &VehicleState,
        rear: Option<FrenetPoint>,
        accel_mps2: f64,
    ) -> Command {
        let mut accel = accel_mps2;
        if state.speed_mps <= 0.05 && accel < 0.0 {
            // At a standstill a braking request means "stay stopped".
            accel = accel.max(-0.5);
        }
        self.last_accel_mps2 = accel;
        Command {
            accel_mps2: accel,
            steer_rad: self
                .steer(road, spec, state, rear)
                .unwrap_or(state.steer_rad),
        }
    }

    /// Pure pursuit of the point one lookahead ahead on the lane centre;
    /// `None` when the actor is off Π (it then holds its steering).
    fn steer(
        &mut self,
        road: &Road,
        spec: &VehicleSpec,
        state: &VehicleState,
        rear: Option<FrenetPoint>,
    ) -> Option<f64> {
        let f = match (rear, self.s_guess) {
            (Some(f), _) => Ok(f),
            (None, Some(g)) => road.to_frenet_near(state.x, state.y, g),
            (None, None) => road.path.to_frenet(state.x, state.y),
        }
        .ok()?;
        self.s_guess = Some(f.s);
        self.last_s_m = Some(f.s);
        let lookahead =
            (self.gains.lookahead_s * state.speed_mps.abs()).max(self.gains.min_lookahead_m);
        let sign = match self.travel {
            Travel::Forward => 1.0,
            Travel::Backward => -1.0,
        };
        let s_target = (f.s + sign * lookahead).clamp(0.0, road.length());
        let target = road.path.to_cartesian(s_target, self.lane_d_m).ok()?;
        let (dx, dy) = (target.x - state.x, target.y - state.y);
        let dist = dx.hypot(dy).max(1e-3);
        let alpha = roads::wrap_angle(dy.atan2(dx) - state.yaw_rad);
        Some((2.0 * spec.wheelbase_m * alpha.sin() / dist).atan())
    }
}
