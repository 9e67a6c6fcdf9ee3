//! A scenario as a plain value: the road, the ego, the actors and their
//! behaviours, perception and the loop's rates. Kept a value so that
//! sweeps can generate them (DESIGN.md §7); the TOML file format comes
//! with the scenario issue.

use std::path::PathBuf;

use planner::instance::RoadRef;
use planner::reachable::Direction;
use planner::PlannerConfig;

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
    pub changes: Vec<SpeedChange>,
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
}

impl Default for Rates {
    /// 100 Hz physics, Table 2's NMPC and LTP periods.
    fn default() -> Self {
        Self {
            physics_dt_s: 0.01,
            nmpc_period_s: 0.2,
            ltp_period_s: 5.0,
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
    pub rates: Rates,
    pub planner: PlannerConfig,
}

fn urdf(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../vehicles/urdf")
        .join(name)
}

impl Scenario {
    /// Section 6 of the paper: the suburban two-way road, the ego entering
    /// at 8.33 m/s (reference 12 m/s), L1 300 m ahead at 3 m/s that speeds
    /// up to 6 m/s, O1 oncoming that accelerates from 6 to 10 m/s as the
    /// ego closes in, O2 behind it at 8 m/s. The paper's LTP learns of L1
    /// and the oncoming cars together at 15 s, when O1 is some 600 m away:
    /// its actor information comes from the infrastructure (Fig. 2), so the
    /// range here is 650 m. The no-V2X envelope is ±0.5 m/s around each
    /// measured speed: with ±2 m/s the worst-case lead keeps the ego so far
    /// back that no overtake fits in the 35 s horizon (DESIGN.md §6).
    pub fn paper_overtake() -> Self {
        let planner = PlannerConfig {
            desired_speed_mps: 12.0,
            envelope_speed_dev_mps: 0.5,
            ..PlannerConfig::default()
        };
        Self {
            name: "paper_overtake".into(),
            road: RoadRef::Builtin("paper".into()),
            duration_s: 60.0,
            ego: EgoSetup {
                urdf: urdf("sedan.urdf"),
                s: 20.0,
                d: -2.0,
                speed_mps: 8.33,
            },
            actors: vec![
                ActorSetup {
                    id: "L1".into(),
                    urdf: urdf("van.urdf"),
                    s: 320.0,
                    d: -2.0,
                    direction: Direction::Same,
                    speed_mps: 3.0,
                    changes: vec![SpeedChange {
                        trigger: Trigger::EgoWithin(250.0),
                        speed_mps: 6.0,
                        accel_mps2: 0.9,
                    }],
                },
                ActorSetup {
                    id: "O1".into(),
                    urdf: urdf("sedan.urdf"),
                    s: 560.0,
                    d: 2.0,
                    direction: Direction::Opposite,
                    speed_mps: 6.0,
                    changes: vec![SpeedChange {
                        trigger: Trigger::EgoWithin(350.0),
                        speed_mps: 10.0,
                        accel_mps2: 0.9,
                    }],
                },
                ActorSetup {
                    id: "O2".into(),
                    urdf: urdf("sedan.urdf"),
                    s: 1400.0,
                    d: 2.0,
                    direction: Direction::Opposite,
                    speed_mps: 8.0,
                    changes: Vec::new(),
                },
            ],
            sensor_range_m: 650.0,
            rates: Rates::default(),
            planner,
        }
    }
}
