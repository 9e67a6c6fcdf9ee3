//! What the closed loop shows the outside while it runs: a frame of every
//! vehicle at the record period, each LTP instance with the problem it
//! solved, and the audit's findings as they are made. The recorder (MCAP,
//! live view) is one observer; a run without outputs uses [`NoObserver`].

use nalgebra::Isometry3;
use planner::ltp::{Plan, Problem};
use planner::reachable::Direction;
use planner::tvapf::Actor;
use plant::VehicleState;
use roads::Road;

use crate::audit::AuditEvent;
use crate::error::Error;
use crate::scenario::Scenario;
use crate::summary::RunSummary;
use crate::world::VehicleView;

/// One vehicle at a recorded instant.
#[derive(Debug, Clone)]
pub struct VehicleFrame {
    pub id: String,
    /// The footprint box's centre and orientation in the world frame.
    pub footprint: Isometry3<f64>,
    /// Half extents of the box [m].
    pub half_extents_m: [f64; 3],
    pub state: VehicleState,
    /// Arc length and lateral offset of the rear axle [m] (NaN off Π).
    pub s_m: f64,
    pub d_m: f64,
    /// The same of the footprint's centre [m].
    pub centre_s_m: f64,
    pub centre_d_m: f64,
    /// Heading relative to Π's tangent at s [rad].
    pub psi_rad: f64,
    pub direction: Direction,
}

impl VehicleFrame {
    /// The footprint's length along the body [m].
    pub fn length_m(&self) -> f64 {
        2.0 * self.half_extents_m[0]
    }

    /// Gap along Π from this vehicle's footprint to `other`'s: positive
    /// when `other` is ahead, negative behind, 0 while they overlap
    /// along Π [m].
    pub fn gap_to(&self, other: &VehicleFrame) -> f64 {
        let between = other.centre_s_m - self.centre_s_m;
        let half = 0.5 * (self.length_m() + other.length_m());
        between.signum() * (between.abs() - half).max(0.0)
    }

    /// The frame of a vehicle of the world.
    pub fn of(v: &VehicleView) -> Self {
        let s = |p: Option<roads::FrenetPoint>| p.map_or(f64::NAN, |p| p.s);
        let d = |p: Option<roads::FrenetPoint>| p.map_or(f64::NAN, |p| p.d);
        Self {
            id: v.id.clone(),
            footprint: v.footprint,
            half_extents_m: v.half_extents_m,
            state: v.state,
            s_m: s(v.rear),
            d_m: d(v.rear),
            centre_s_m: s(v.centre),
            centre_d_m: d(v.centre),
            psi_rad: v.psi_rad,
            direction: v.direction,
        }
    }
}

/// The loop at a recorded instant.
#[derive(Debug, Clone)]
pub struct Frame<'a> {
    /// Simulation time [s].
    pub t_s: f64,
    pub ego: VehicleFrame,
    pub actors: Vec<VehicleFrame>,
    /// The NMPC's acceleration command and its rate [m/s², m/s³].
    pub accel_cmd_mps2: f64,
    pub jerk_cmd_mps3: f64,
    /// The effective reference speed v̄ and the lane's speed limit at the
    /// ego (Eqs. 1–2) [m/s].
    pub ref_speed_mps: f64,
    pub speed_limit_mps: f64,
    /// The NMPC's lateral tracking error [m].
    pub lateral_error_m: f64,
    /// The NMPC's last predicted states χ = [x, y, ψ, v, δ].
    pub nmpc_prediction: &'a [[f64; 5]],
}

/// One LTP instance: what the planner knew, the problem it posed and the
/// plan it returned.
pub struct InstanceFrame<'a> {
    pub t_s: f64,
    pub plan: &'a Plan,
    /// The problem as posed from the ego's state: its TVAPF and fields.
    pub problem: &'a Problem<'a>,
    pub known: &'a [Actor],
    /// What the ego saw of each lane.
    pub visible: &'a [crate::perception::VisibleLane],
    /// Ego state [s, d, ψ, ν].
    pub ego: [f64; 4],
    /// When the plan first leaves the ego's own lane, from the instance
    /// [s]; `None` when it stays in it.
    pub lane_change_in_s: Option<f64>,
}

/// Receives the loop's frames, instances and findings, in time order.
pub trait Observer {
    fn on_start(&mut self, _road: &Road, _scenario: &Scenario) {}
    fn on_frame(&mut self, _frame: &Frame<'_>) {}
    fn on_instance(&mut self, _instance: &InstanceFrame<'_>) {}
    fn on_event(&mut self, _event: &AuditEvent) {}
    /// An actor left the world at an end of the road.
    fn on_actor_left(&mut self, _t_s: f64, _id: &str) {}
    /// The run ended, with its summary or the reason it stopped.
    fn on_finish(&mut self, _outcome: Result<&RunSummary, &Error>) {}
    /// Polled every physics step: the loop stops early when true.
    fn stop_requested(&self) -> bool {
        false
    }
}

/// A run without outputs.
pub struct NoObserver;

impl Observer for NoObserver {}
