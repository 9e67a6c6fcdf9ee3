//! A scenario as a plain value: the road, the ego, the actors and their
//! behaviours, perception and the loop's rates. Kept a value so that
//! sweeps can generate them (DESIGN.md §7); `scenario_file.rs` reads them
//! from TOML.

use std::path::PathBuf;

use planner::instance::RoadRef;
use planner::nmpc::NmpcConfig;
use planner::reachable::Direction;
use planner::PlannerConfig;
use roads::Road;

use crate::behaviour::idm::IdmParams;
use crate::behaviour::BehaviourSetup;
use crate::faults::FaultConfig;

/// When an actor changes speed.
#[derive(Debug, Clone, PartialEq)]
pub enum Trigger {
    /// At this simulation time [s].
    AtTime(f64),
    /// When the ego's rear axle comes within this distance along s [m].
    EgoWithin(f64),
}

/// "Accelerate at `accel` to `speed` when `trigger`."
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedChange {
    pub trigger: Trigger,
    /// [m/s]
    pub speed_mps: f64,
    /// [m/s², magnitude]
    pub accel_mps2: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ActorSetup {
    pub id: String,
    pub urdf: PathBuf,
    /// Arc length of the rear axle at t = 0 [m].
    pub s: f64,
    /// Lateral offset of its lane centre [m].
    pub d: f64,
    pub direction: Direction,
    /// Initial speed [m/s].
    pub speed_mps: f64,
    /// Scripted speed changes, layered on its IDM (none: plain IDM
    /// traffic at its initial speed).
    pub changes: Vec<SpeedChange>,
    /// Its car-following model's parameters.
    pub idm: IdmParams,
    /// How it drives (IDM traffic by default).
    pub behaviour: BehaviourSetup,
    /// Broadcasts its intent (its current speed plan) over V2X.
    pub broadcasts_intent: bool,
    /// Its footprint's length and width instead of its URDF's [m] (a
    /// CommonRoad obstacle's shape).
    pub footprint_m: Option<[f64; 2]>,
    /// Never moves, and its class says so: its speed bound is 0, so the
    /// planner's reachable set is its footprint (a static obstacle).
    pub parked: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct EgoSetup {
    pub urdf: PathBuf,
    pub s: f64,
    pub d: f64,
    pub speed_mps: f64,
}

/// The rates of the multi-rate loop [s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates {
    pub physics_dt_s: f64,
    pub nmpc_period_s: f64,
    pub ltp_period_s: f64,
    /// Period of the recorded frames (poses, states, scene) [s].
    pub record_period_s: f64,
    /// Replan between periods when an event calls for it (ego/schedule.rs).
    pub event_replanning: bool,
}

impl Default for Rates {
    /// 100 Hz physics, Table 2's NMPC and LTP periods.
    fn default() -> Self {
        Self {
            physics_dt_s: 0.01,
            nmpc_period_s: 0.2,
            ltp_period_s: 5.0,
            record_period_s: 0.05,
            event_replanning: true,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub road: RoadRef,
    pub duration_s: f64,
    pub ego: EgoSetup,
    pub actors: Vec<ActorSetup>,
    /// Actors farther than this along s are unknown to the planner [m].
    pub sensor_range_m: f64,
    /// Age of a V2X message when the planner uses it [s].
    pub v2x_latency_s: f64,
    pub rates: Rates,
    pub planner: PlannerConfig,
    pub nmpc: NmpcConfig,
    /// Injected faults (none by default).
    pub faults: FaultConfig,
    /// Which reported metrics count in the verdict (none by default).
    pub audit: crate::audit::AuditConfig,
    /// Seed of every random choice in the run (random behaviours, faults):
    /// a run is a pure function of its scenario, seed included.
    pub seed: u64,
    /// The file it was read from (`None` for one built in code).
    pub source: Option<PathBuf>,
    /// The CommonRoad planning problem it solves, when read from one.
    pub commonroad: Option<crate::commonroad::Task>,
}

/// The road a scenario or instance names.
pub fn load_road(r: &RoadRef) -> Result<Road, roads::RoadError> {
    r.load(std::path::Path::new(""))
}

impl Scenario {
    /// Section 6 of the paper: the shipped `scenarios/paper_overtake.toml`.
    pub fn paper_overtake() -> Self {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        Self::load(&dir.join("paper_overtake.toml")).expect("the shipped scenario is valid")
    }
}
