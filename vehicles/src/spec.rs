//! What tvapf needs to know about a vehicle: its mass properties and
//! geometry for the physics plant, its footprint for collision checks, and
//! the kinematic limits of Table 1 for the planners.
//!
//! All positions are in the chassis frame: origin at the centre of the rear
//! axle on the ground, X forward, Y left, Z up.

/// Table 1 of the paper, per vehicle.
#[derive(
    Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
pub struct KinematicLimits {
    /// [m/s]
    pub speed_min_mps: f64,
    /// [m/s]
    pub speed_max_mps: f64,
    /// Longitudinal acceleration [m/s²].
    pub accel_min_mps2: f64,
    /// [m/s²]
    pub accel_max_mps2: f64,
    /// [m/s³]
    pub jerk_min_mps3: f64,
    /// [m/s³]
    pub jerk_max_mps3: f64,
    /// |yaw rate| bound [rad/s].
    pub yaw_rate_max_rps: f64,
    /// |steering angle| bound [rad], from the steering joints.
    pub steer_max_rad: f64,
    /// |steering rate| bound [rad/s], from the steering joints.
    pub steer_rate_max_rps: f64,
}

impl KinematicLimits {
    /// Table 1, with a steering rate of 0.6 rad/s (the paper gives none).
    pub fn paper() -> Self {
        Self {
            speed_min_mps: 0.0,
            speed_max_mps: 12.5,
            accel_min_mps2: -0.9,
            accel_max_mps2: 0.9,
            jerk_min_mps3: -0.9,
            jerk_max_mps3: 0.9,
            yaw_rate_max_rps: 4.44_f64.to_radians(),
            steer_max_rad: 24.5_f64.to_radians(),
            steer_rate_max_rps: 0.6,
        }
    }
}

/// One wheel.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct WheelSpec {
    /// The wheel's URDF link.
    pub name: String,
    /// Wheel centre at nominal ride height [m].
    pub centre_m: [f64; 3],
    /// [m]
    pub radius_m: f64,
    /// [m]
    pub width_m: f64,
    /// Turned by a steering joint.
    pub steered: bool,
    /// Peak drive torque [N·m] (the wheel joint's effort limit); 0 when the
    /// wheel is not driven.
    pub max_drive_torque_nm: f64,
}

/// The chassis box: the footprint the collision audit checks.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Footprint {
    /// Centre of the box [m].
    pub centre_m: [f64; 3],
    /// Full extents along X, Y, Z [m].
    pub size_m: [f64; 3],
}

/// Road loads: F = c_rr·m·g + ½·ρ·c_d·A·v².
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Resistance {
    pub rolling_coefficient: f64,
    pub drag_coefficient: f64,
    /// [m²]
    pub frontal_area_m2: f64,
    /// [kg/m³]
    pub air_density_kgpm3: f64,
}

impl Resistance {
    /// Resistive force at forward speed `v` [N], opposing the motion.
    pub fn force_n(&self, mass_kg: f64, v_mps: f64) -> f64 {
        let rolling = self.rolling_coefficient * mass_kg * crate::GRAVITY_MPS2;
        let aero = 0.5
            * self.air_density_kgpm3
            * self.drag_coefficient
            * self.frontal_area_m2
            * v_mps
            * v_mps;
        // Rolling resistance fades out near standstill so a parked car is
        // not pushed backwards.
        (rolling * (v_mps / 0.2).clamp(-1.0, 1.0)) + aero * v_mps.signum()
    }
}

/// Suspension, per wheel.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SuspensionSpec {
    /// Spring length with no load [m].
    pub rest_length_m: f64,
    /// Travel either side of the rest length [m].
    pub travel_m: f64,
    /// Heave natural frequency of the sprung mass [Hz].
    pub frequency_hz: f64,
    /// Heave damping ratio.
    pub damping_ratio: f64,
}

/// A vehicle as the plant, the audit and the planners see it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VehicleSpec {
    pub name: String,
    /// The file it came from.
    pub source: String,
    /// Chassis mass (wheels included in neither the body nor the rays) [kg].
    pub mass_kg: f64,
    /// Inertia tensor about the centre of mass, [ixx, iyy, izz, ixy, ixz,
    /// iyz] [kg·m²].
    pub inertia_kgm2: [f64; 6],
    /// Centre of mass [m].
    pub com_m: [f64; 3],
    pub wheels: Vec<WheelSpec>,
    /// Distance between the axles [m].
    pub wheelbase_m: f64,
    /// [m]
    pub track_front_m: f64,
    /// [m]
    pub track_rear_m: f64,
    /// Radius of the first wheel (all are equal on the shipped vehicles) [m].
    pub wheel_radius_m: f64,
    pub footprint: Footprint,
    pub limits: KinematicLimits,
    pub resistance: Resistance,
    /// Total service-brake force [N].
    pub max_brake_force_n: f64,
    /// Deceleration of a full emergency stop [m/s², magnitude]: beyond
    /// Table 1's comfort bound, within what the brakes and tyres give.
    pub emergency_decel_mps2: f64,
    /// Tyre–road friction coefficient.
    pub tyre_friction: f64,
    pub suspension: SuspensionSpec,
}

impl VehicleSpec {
    /// Peak total drive force at the contact patches [N].
    pub fn max_drive_force_n(&self) -> f64 {
        self.wheels
            .iter()
            .map(|w| w.max_drive_torque_nm / w.radius_m)
            .sum()
    }

    /// Footprint length ahead of the rear axle [m] (front overhang plus
    /// wheelbase).
    pub fn front_extent_m(&self) -> f64 {
        self.footprint.centre_m[0] + 0.5 * self.footprint.size_m[0]
    }

    /// Footprint length behind the rear axle [m].
    pub fn rear_extent_m(&self) -> f64 {
        0.5 * self.footprint.size_m[0] - self.footprint.centre_m[0]
    }
}
