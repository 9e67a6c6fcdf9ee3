//! The recording's own message types, encoded as protobuf by
//! `foxglove::Encode` (the schema travels in the file, so Foxglove's Plot
//! and Raw Messages panels read every field by name). Units are in the
//! field names. The derived schema numbers fields in declaration order:
//! append new fields at the end so old recordings stay readable.

use foxglove::Encode;

/// `/ego/state`: the ego at a recorded instant.
#[derive(Debug, Clone, Default, Encode)]
pub struct EgoState {
    pub t_s: f64,
    /// Frenet coordinates of the rear-axle reference point [m].
    pub s_m: f64,
    pub d_m: f64,
    /// Heading relative to Π's tangent [rad].
    pub psi_rad: f64,
    /// World position of the rear axle [m] and heading [rad].
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
    pub speed_mps: f64,
    /// Measured accelerations of the centre of mass [m/s²].
    pub accel_long_mps2: f64,
    pub accel_lat_mps2: f64,
    pub yaw_rate_rps: f64,
    pub steer_rad: f64,
    /// The NMPC's commands: acceleration and its rate (the jerk) [m/s², m/s³].
    pub accel_cmd_mps2: f64,
    pub jerk_cmd_mps3: f64,
    /// The effective reference speed v̄ (Eqs. 1–2) and the lane's limit [m/s].
    pub ref_speed_mps: f64,
    pub speed_limit_mps: f64,
    /// The NMPC's lateral tracking error [m].
    pub lateral_error_m: f64,
    /// The footprint's centre in Frenet and world coordinates [m], and
    /// its length and width [m].
    pub centre_s_m: f64,
    pub centre_d_m: f64,
    pub centre_x_m: f64,
    pub centre_y_m: f64,
    pub length_m: f64,
    pub width_m: f64,
}

/// `/actors/<id>/state`: one actor at a recorded instant.
#[derive(Debug, Clone, Default, Encode)]
pub struct ActorState {
    pub t_s: f64,
    pub id: String,
    /// "same" or "opposite" to Π's direction.
    pub direction: String,
    /// Frenet coordinates of the rear axle [m], as the ego's.
    pub s_m: f64,
    pub d_m: f64,
    /// World position of the rear axle [m] and heading [rad].
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
    pub speed_mps: f64,
    pub accel_long_mps2: f64,
    /// Gap along Π from the ego's footprint to this actor's: positive
    /// ahead, negative behind, 0 while they overlap along Π [m].
    pub gap_m: f64,
    /// Measured lateral acceleration [m/s²], yaw rate [rad/s] and
    /// steering angle [rad].
    pub accel_lat_mps2: f64,
    pub yaw_rate_rps: f64,
    pub steer_rad: f64,
    /// Heading relative to Π's tangent [rad] (about π when opposite).
    pub psi_rad: f64,
    /// The footprint's centre in Frenet and world coordinates [m] (the
    /// actor's reference point in the TVAPF, Eq. 7), and its length and
    /// width [m].
    pub centre_s_m: f64,
    pub centre_d_m: f64,
    pub centre_x_m: f64,
    pub centre_y_m: f64,
    pub length_m: f64,
    pub width_m: f64,
}

/// One step of a planned trajectory Ξ* (Eq. 12's state and input).
#[derive(Debug, Clone, Default, Encode)]
pub struct PlanStep {
    pub t_s: f64,
    pub s_m: f64,
    pub d_m: f64,
    pub psi_rad: f64,
    pub speed_mps: f64,
    pub x_m: f64,
    pub y_m: f64,
    /// Inputs α [m/s²] and ω [rad/s] (0 at the last step).
    pub accel_mps2: f64,
    pub yaw_rate_rps: f64,
}

/// One actor's TVAPF safety zone at one prediction step (Eqs. 7–10).
#[derive(Debug, Clone, Default, Encode)]
pub struct ZoneStep {
    pub actor: String,
    /// Absolute time of the step [s].
    pub t_s: f64,
    /// The reachable set [s_min, s_max] of the actor's centre [m].
    pub s_min_m: f64,
    pub s_max_m: f64,
    /// The zone's box in Frenet coordinates [m].
    pub s_lo_m: f64,
    pub s_hi_m: f64,
    pub d_lo_m: f64,
    pub d_hi_m: f64,
}

/// One hypothesis's solve at an instance.
#[derive(Debug, Clone, Default, Encode)]
pub struct HypothesisSolve {
    pub hypothesis: String,
    pub status: String,
    pub cost: f64,
    pub max_violation: f64,
    pub iterations: u32,
    pub qp_iterations: u32,
    /// QP solves the Riccati method handed to Clarabel.
    pub qp_fallbacks: u32,
    pub time_s: f64,
}

/// What the ego saw of one lane at an instance: [s_from, s_to] along Π and
/// why the view ends there ("range", "road_end", "road", "vehicle").
#[derive(Debug, Clone, Default, Encode)]
pub struct VisibleRegion {
    pub lane_id: i32,
    pub s_from_m: f64,
    pub s_to_m: f64,
    pub limit_ahead: String,
    pub limit_behind: String,
}

/// `/planner/instance`: one LTP instance.
#[derive(Debug, Clone, Default, Encode)]
pub struct Instance {
    pub t_s: f64,
    pub maneuver: String,
    /// The winning hypothesis ("" for a fallback).
    pub winner: String,
    pub status: String,
    pub cost: f64,
    pub max_violation: f64,
    pub iterations: u32,
    pub solve_time_s: f64,
    /// Actors the planner knew of.
    pub known: Vec<String>,
    /// The phantoms it added where the view ends (their zones are in
    /// `zones` under these ids).
    pub phantoms: Vec<String>,
    /// What the ego saw of each lane.
    pub visible: Vec<VisibleRegion>,
    pub ego_s_m: f64,
    pub ego_d_m: f64,
    pub ego_speed_mps: f64,
    pub hypotheses: Vec<HypothesisSolve>,
    /// No plan could get past the lead: the overtake hypotheses were left
    /// out (planner/src/ltp/pass_gate.rs).
    pub pass_closed: bool,
    pub plan: Vec<PlanStep>,
    pub zones: Vec<ZoneStep>,
    /// The road at the ego's s: every lane border, right to left, and the
    /// paved extent [m].
    pub lane_borders_d_m: Vec<f64>,
    pub paved_right_d_m: f64,
    pub paved_left_d_m: f64,
    /// When the plan first leaves the ego's lane, from the instance; −1
    /// when it stays in it [s].
    pub lane_change_in_s: f64,
}
