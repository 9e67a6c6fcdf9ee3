//! The actuator loops of a real vehicle, run every physics step: they turn
//! the motion controller's commands (longitudinal acceleration, steering
//! angle) into engine or brake force and a wheel angle.

use vehicles::VehicleSpec;
use vehicles::GRAVITY_MPS2;

/// What a motion controller asks of the vehicle.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Command {
    /// Longitudinal acceleration [m/s²].
    pub accel_mps2: f64,
    /// Steering angle of the equivalent single-track front wheel [rad].
    pub steer_rad: f64,
}

/// Gains of the speed loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLoopGains {
    /// [1/s]: acceleration per m/s of speed error.
    pub kp: f64,
    /// [1/s²]
    pub ki: f64,
    /// Largest speed error the reference may build up [m/s].
    pub max_error_mps: f64,
}

impl Default for SpeedLoopGains {
    fn default() -> Self {
        Self {
            kp: 2.0,
            ki: 0.8,
            max_error_mps: 1.0,
        }
    }
}

/// Below this speed with no drive demand the brakes hold the car [m/s].
pub const HOLD_SPEED_MPS: f64 = 0.05;

/// Forces at the wheels for one physics step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WheelForces {
    /// Total longitudinal force wanted at the contact patches [N]; positive
    /// drives, negative brakes.
    pub total_n: f64,
    /// Hold the car still with the brakes (at standstill).
    pub hold: bool,
}

/// Commanded acceleration → wheel force: feedforward m·a plus the road
/// loads, plus a PI on the error between the speed the commands imply and
/// the measured speed; saturated by the drive and brake limits.
#[derive(Debug, Clone, PartialEq)]
pub struct LongitudinalActuator {
    pub gains: SpeedLoopGains,
    /// The speed the integrated commands imply [m/s].
    reference_mps: Option<f64>,
    integral: f64,
}

impl LongitudinalActuator {
    pub fn new(gains: SpeedLoopGains) -> Self {
        Self {
            gains,
            reference_mps: None,
            integral: 0.0,
        }
    }

    /// One step of `dt` [s] at measured forward speed `v` [m/s] on a road
    /// whose slope along the car is `grade` [rad, uphill positive].
    pub fn update(
        &mut self,
        spec: &VehicleSpec,
        accel_mps2: f64,
        v_mps: f64,
        grade_rad: f64,
        dt: f64,
    ) -> WheelForces {
        let g = self.gains;
        let reference = self.reference_mps.unwrap_or(v_mps) + accel_mps2 * dt;
        // The reference never runs ahead of reality by more than the limit:
        // saturation and standstill do not wind it up.
        let reference = reference
            .clamp(v_mps - g.max_error_mps, v_mps + g.max_error_mps)
            .max(0.0);
        self.reference_mps = Some(reference);
        let error = reference - v_mps;
        if accel_mps2 <= 0.0 && reference <= HOLD_SPEED_MPS && v_mps.abs() <= HOLD_SPEED_MPS {
            self.integral = 0.0;
            return WheelForces {
                total_n: 0.0,
                hold: true,
            };
        }
        let m = spec.mass_kg;
        let feedforward =
            m * accel_mps2 + spec.resistance.force_n(m, v_mps) + m * GRAVITY_MPS2 * grade_rad.sin();
        let unclamped = feedforward + m * (g.kp * error + g.ki * self.integral);
        let (lo, hi) = (-spec.max_brake_force_n, spec.max_drive_force_n());
        let total = unclamped.clamp(lo, hi);
        // Conditional integration: no wind-up while saturated.
        if total == unclamped || (unclamped > hi && error < 0.0) || (unclamped < lo && error > 0.0)
        {
            self.integral += error * dt;
        }
        WheelForces {
            total_n: total,
            hold: false,
        }
    }
}

/// Commanded steering → wheel angle, moving at most at the steering
/// joints' rate and stopping at their limits.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SteeringActuator {
    /// Current single-track steering angle [rad].
    pub angle_rad: f64,
}

impl SteeringActuator {
    pub fn update(&mut self, spec: &VehicleSpec, command_rad: f64, dt: f64) -> f64 {
        let l = &spec.limits;
        let target = command_rad.clamp(-l.steer_max_rad, l.steer_max_rad);
        let step = l.steer_rate_max_rps * dt;
        self.angle_rad += (target - self.angle_rad).clamp(-step, step);
        self.angle_rad
    }
}

/// Ackermann angles of the left and right front wheels for single-track
/// angle δ on a car of wheelbase `l` and track `t` [rad].
pub fn ackermann(delta: f64, l: f64, t: f64) -> (f64, f64) {
    if delta.abs() < 1e-9 {
        return (delta, delta);
    }
    let r = l / delta.tan();
    ((l / (r - 0.5 * t)).atan(), (l / (r + 0.5 * t)).atan())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sedan() -> VehicleSpec {
        vehicles::load_urdf(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/urdf/sedan.urdf"),
        )
        .unwrap()
    }

    #[test]
    fn steering_is_rate_and_angle_limited() {
        let spec = sedan();
        let mut s = SteeringActuator::default();
        let a = s.update(&spec, 1.0, 0.1);
        assert!((a - 0.06).abs() < 1e-12);
        for _ in 0..100 {
            s.update(&spec, 1.0, 0.1);
        }
        assert!((s.angle_rad - spec.limits.steer_max_rad).abs() < 1e-12);
    }

    #[test]
    fn feedforward_matches_mass_times_acceleration_on_the_flat() {
        let spec = sedan();
        let mut a = LongitudinalActuator::new(SpeedLoopGains::default());
        let f = a.update(&spec, 0.9, 10.0, 0.0, 0.01);
        let expect = 1500.0 * 0.9 + spec.resistance.force_n(1500.0, 10.0);
        assert!(
            (f.total_n - expect).abs() < 1500.0 * 2.0 * 0.01,
            "{f:?} vs {expect}"
        );
        assert!(!f.hold);
        let mut b = LongitudinalActuator::new(SpeedLoopGains::default());
        assert!(b.update(&spec, 0.0, 0.0, 0.0, 0.01).hold);
        assert_eq!(
            b.update(&spec, -12.0, 10.0, 0.0, 0.01).total_n,
            -spec.max_brake_force_n
        );
    }

    #[test]
    fn ackermann_inner_wheel_turns_more() {
        let (l, r) = ackermann(0.1, 2.7, 1.56);
        assert!(l > 0.1 && r < 0.1 && r > 0.0);
        // Both wheels point at the same centre of the turn.
        let radius = 2.7 / 0.1f64.tan();
        assert!((2.7 / l.tan() - (radius - 0.78)).abs() < 1e-9);
        assert_eq!(ackermann(0.0, 2.7, 1.56), (0.0, 0.0));
    }
}
