//! Traffic: the Intelligent Driver Model (Treiber, Hennecke & Helbing,
//! "Congested traffic states in empirical observations and microscopic
//! simulations", Phys. Rev. E 62, 2000):
//!
//!   a = a_max·[1 − (v/v₀)^δ − (s*/s)²],  s* = s₀ + max(0, v·T + v·Δv / (2√(a_max·b)))
//!
//! with s the bumper-to-bumper gap to the leader and Δv the closing speed.
//! The leader is the nearest vehicle ahead whose footprint overlaps the
//! actor's lane, the ego included, and a vehicle coming head-on in that
//! lane counts too (its speed along the actor's travel is negative), so a
//! default actor never rear-ends another actor or a stopped ego. Normal
//! driving stays within the actor's class limits (a_max and b are its
//! Table 1 bounds, the jerk its jerk bound); only when the model asks for
//! more braking than the class allows does the actor brake beyond it, up
//! to its vehicle's emergency deceleration — an emergency the audit sees
//! as that actor leaving its declared bounds.

use serde::{Deserialize, Serialize};
use vehicles::KinematicLimits;

use super::{ActorBehaviour, Driving, JerkLimited, Leader, Traffic};
use crate::world::{ActorCommand, VehicleView};

/// Jerk of an emergency braking manoeuvre [m/s³] (the NMPC's for the
/// ego's Safe-Stop).
pub const EMERGENCY_JERK_MPS3: f64 = 10.0;

/// The IDM's parameters; every field may be set per actor in a scenario
/// (`[actors.idm]`). Defaults: Treiber's T, s₀ and δ; a_max and b from
/// the actor's class limits; v₀ its initial speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdmParams {
    /// Desired speed v₀ [m/s]; `None`: the actor's initial speed.
    pub desired_speed_mps: Option<f64>,
    /// Desired time headway T [s].
    pub time_headway_s: f64,
    /// Jam distance s₀ [m].
    pub min_gap_m: f64,
    /// Acceleration exponent δ.
    pub accel_exponent: f64,
    /// Maximum acceleration a_max [m/s²]; `None`: the class's accel_max.
    pub max_accel_mps2: Option<f64>,
    /// Comfortable deceleration b [m/s², magnitude]; `None`: the class's
    /// |accel_min|.
    pub comfort_decel_mps2: Option<f64>,
}

impl Default for IdmParams {
    fn default() -> Self {
        Self {
            desired_speed_mps: None,
            time_headway_s: 1.5,
            min_gap_m: 2.0,
            accel_exponent: 4.0,
            max_accel_mps2: None,
            comfort_decel_mps2: None,
        }
    }
}

impl IdmParams {
    /// Checks ranges; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let opt = [
            ("desired_speed_mps", self.desired_speed_mps, true),
            ("max_accel_mps2", self.max_accel_mps2, false),
            ("comfort_decel_mps2", self.comfort_decel_mps2, false),
        ];
        for (name, v, zero_ok) in opt {
            if let Some(v) = v {
                if !(v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0))) {
                    return Err(format!("{name}: must be positive, got {v}"));
                }
            }
        }
        for (name, v) in [
            ("time_headway_s", self.time_headway_s),
            ("min_gap_m", self.min_gap_m),
            ("accel_exponent", self.accel_exponent),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name}: must be positive, got {v}"));
            }
        }
        Ok(())
    }
}

/// The IDM with its parameters resolved for one actor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    pub v0_mps: f64,
    pub t_s: f64,
    pub s0_m: f64,
    pub delta: f64,
    pub a_mps2: f64,
    pub b_mps2: f64,
}

impl Model {
    pub fn new(p: &IdmParams, limits: &KinematicLimits, initial_speed_mps: f64) -> Self {
        Self {
            v0_mps: p.desired_speed_mps.unwrap_or(initial_speed_mps),
            t_s: p.time_headway_s,
            s0_m: p.min_gap_m,
            delta: p.accel_exponent,
            a_mps2: p.max_accel_mps2.unwrap_or(limits.accel_max_mps2),
            b_mps2: p
                .comfort_decel_mps2
                .unwrap_or(-limits.accel_min_mps2)
                .max(1e-3),
        }
    }

    /// The free-road term a_max·(1 − (v/v₀)^δ); a desired speed of 0 is a
    /// parked car that brakes to a standstill and stays.
    pub fn free_road(&self, v: f64) -> f64 {
        if self.v0_mps > 1e-6 {
            self.a_mps2 * (1.0 - (v.max(0.0) / self.v0_mps).powf(self.delta))
        } else if v > 0.05 {
            -self.b_mps2
        } else {
            0.0
        }
    }

    /// (s*/s)²: the interaction with the leader.
    pub fn interaction(&self, v: f64, leader: &Leader) -> f64 {
        let dv = v - leader.speed_mps;
        let s_star = self.s0_m
            + (v * self.t_s + v * dv / (2.0 * (self.a_mps2 * self.b_mps2).sqrt())).max(0.0);
        let z = s_star / leader.gap_m.max(0.1);
        z * z
    }

    /// The IDM's acceleration [m/s²].
    pub fn accel(&self, v: f64, leader: Option<&Leader>) -> f64 {
        self.free_road(v) - leader.map_or(0.0, |l| self.a_mps2 * self.interaction(v, l))
    }
}

/// Applies `desired` with the class limits, or, when it asks for more
/// braking than the class allows, as an emergency: down to the vehicle's
/// emergency deceleration at the emergency jerk.
pub fn shape(
    jerk: &mut JerkLimited,
    desired: f64,
    class: &KinematicLimits,
    emergency_decel_mps2: f64,
    dt: f64,
) -> f64 {
    if desired >= class.accel_min_mps2 && jerk.accel_mps2 >= class.accel_min_mps2 - 1e-9 {
        return jerk.next(desired, class, dt);
    }
    let emergency = KinematicLimits {
        accel_min_mps2: -emergency_decel_mps2.max(-class.accel_min_mps2),
        jerk_min_mps3: -EMERGENCY_JERK_MPS3,
        jerk_max_mps3: EMERGENCY_JERK_MPS3,
        ..*class
    };
    jerk.next(desired, &emergency, dt)
}

/// Traffic following the IDM at its desired speed.
#[derive(Debug, Clone)]
pub struct Idm {
    pub drive: Driving,
}

impl Idm {
    pub fn new(drive: Driving) -> Self {
        Self { drive }
    }
}

impl ActorBehaviour for Idm {
    fn command(&mut self, me: &VehicleView, traffic: &Traffic<'_>, dt_s: f64) -> ActorCommand {
        let leader = self.drive.leader(me, traffic);
        let desired = self.drive.model.accel(me.state.speed_mps, leader.as_ref());
        self.drive.command(desired, dt_s)
    }

    fn speed_plan(&self, me: &VehicleView) -> Option<Vec<[f64; 2]>> {
        let m = &self.drive.model;
        Some(ramp_plan(me.state.speed_mps.max(0.0), m.v0_mps, m.a_mps2))
    }
}

/// A speed plan that ramps from `v` to `target` at `accel` and holds.
pub fn ramp_plan(v: f64, target: f64, accel: f64) -> Vec<[f64; 2]> {
    let ramp = (target - v).abs() / accel.max(1e-6);
    vec![[0.0, v], [ramp.max(1e-3), target]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> Model {
        Model::new(&IdmParams::default(), &KinematicLimits::paper(), 10.0)
    }

    #[test]
    fn free_road_keeps_the_desired_speed() {
        let m = model();
        assert_eq!(m.accel(10.0, None), 0.0);
        assert!(m.accel(5.0, None) > 0.8);
        assert!(m.accel(11.0, None) < 0.0);
    }

    #[test]
    fn equilibrium_gap_and_braking_for_a_stopped_leader() {
        let m = model();
        // Following a leader at the same speed: the equilibrium gap is
        // (s0 + vT)/sqrt(1 − (v/v0)^δ); at v = v0/2, s ≈ 17.5 m.
        let v = 5.0;
        let s_e = (2.0 + v * 1.5) / (1.0 - 0.5_f64.powi(4)).sqrt();
        let lead = Leader {
            gap_m: s_e,
            speed_mps: v,
        };
        assert!(m.accel(v, Some(&lead)).abs() < 1e-9);
        // A stopped car 30 m ahead at 10 m/s: s* = 2 + 15 + 100/1.8, brake
        // hard (beyond the class, an emergency).
        let stopped = Leader {
            gap_m: 30.0,
            speed_mps: 0.0,
        };
        assert!(m.accel(10.0, Some(&stopped)) < -4.0);
    }

    #[test]
    fn shaping_keeps_the_class_limits_unless_braking_hard() {
        let class = KinematicLimits::paper();
        let mut j = JerkLimited::default();
        // Jerk-limited at 0.9 m/s³ towards +0.9.
        let a = shape(&mut j, 0.9, &class, 6.0, 0.1);
        assert!((a - 0.09).abs() < 1e-12);
        // An emergency: jerk 10 m/s³, down to −6 m/s².
        let mut j = JerkLimited::default();
        let mut a = 0.0;
        for _ in 0..20 {
            a = shape(&mut j, -20.0, &class, 6.0, 0.1);
        }
        assert!((a + 6.0).abs() < 1e-12, "{a}");
    }
}
