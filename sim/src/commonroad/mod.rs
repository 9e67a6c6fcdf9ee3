//! CommonRoad scenarios in, CommonRoad solutions out.
//!
//! - [`scenario`]: a CommonRoad file (`roads::commonroad::document`) as a
//!   [`Scenario`]: its lanelet network as the road, its planning problem
//!   as the ego, its obstacles as bodies in the physics world.
//! - [`solution`]: the driven trajectory as a CommonRoad solution
//!   (`solution.xml`), the goal check and the cost functions the audit
//!   reports.

pub mod goal;
pub mod scenario;
pub mod solution;

pub use scenario::load_scenario;

/// A vehicle type of CommonRoad's vehicle models (the parameters the
/// solution's kinematic single-track model and its footprint use).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, schemars::JsonSchema)]
pub struct VehicleType {
    /// CommonRoad's id (the `2` of "KS2").
    pub id: u8,
    pub name: &'static str,
    /// [m]
    pub length_m: f64,
    /// [m]
    pub width_m: f64,
    /// Centre of gravity to the front axle [m].
    pub a_m: f64,
    /// Centre of gravity to the rear axle [m].
    pub b_m: f64,
    /// |δ| bound [rad].
    pub steer_max_rad: f64,
    /// |δ̇| bound [rad/s].
    pub steer_rate_max_rps: f64,
    /// [m/s²]
    pub accel_max_mps2: f64,
    /// Above this speed the acceleration bound falls as 1/v [m/s].
    pub v_switch_mps: f64,
    /// [m/s]
    pub speed_min_mps: f64,
    /// [m/s]
    pub speed_max_mps: f64,
}

/// CommonRoad's vehicle type 2, the BMW 320i (parameters_vehicle2 of the
/// CommonRoad vehicle models); tvapf's `vehicles/urdf/bmw_320i.urdf`.
pub const BMW_320I: VehicleType = VehicleType {
    id: 2,
    name: "BMW_320i",
    length_m: 4.508,
    width_m: 1.610,
    a_m: 1.156_195_706_4,
    b_m: 1.422_717_093_6,
    steer_max_rad: 1.066,
    steer_rate_max_rps: 0.4,
    accel_max_mps2: 11.5,
    v_switch_mps: 7.319,
    speed_min_mps: -13.9,
    speed_max_mps: 50.8,
};

impl VehicleType {
    /// [m]
    pub fn wheelbase_m(&self) -> f64 {
        self.a_m + self.b_m
    }

    /// The acceleration bound at speed v (CommonRoad's
    /// `acceleration_constraints`) [m/s²].
    pub fn accel_bound_mps2(&self, v_mps: f64) -> f64 {
        if v_mps > self.v_switch_mps {
            self.accel_max_mps2 * self.v_switch_mps / v_mps
        } else {
            self.accel_max_mps2
        }
    }
}

/// What a CommonRoad run needs beyond a [`Scenario`]: the planning
/// problem it solves and how to write its solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The file's `benchmarkID`.
    pub benchmark_id: String,
    /// The file's format version ("2018b", "2020a").
    pub version: String,
    /// [s]
    pub time_step_s: f64,
    pub planning_problem_id: i64,
    /// The ego's initial state (its time step starts the solution).
    pub initial: roads::commonroad::document::InitialState,
    pub goals: Vec<roads::commonroad::GoalState>,
    pub vehicle: VehicleType,
    /// The lanelets and their polygons, for goals given as lanelets.
    pub lanelets: Vec<(i64, Vec<[f64; 2]>)>,
    /// The file's obstacles, for the cost functions' distance term.
    pub obstacles: Vec<roads::commonroad::Obstacle>,
}

/// The solution file's name in a run's directory.
pub const SOLUTION_FILE: &str = "solution.xml";

/// What a CommonRoad run produced, for the audit.
#[derive(Debug, Clone, serde::Serialize, schemars::JsonSchema)]
pub struct Outcome {
    /// The solution's `benchmark_id` (`KS2:WX1:<scenario>:<version>`).
    pub benchmark_id: String,
    /// The solution file, in the run's directory.
    pub solution_file: String,
    pub planning_problem: i64,
    /// States exported (one per time step, the initial one included).
    pub states: usize,
    /// When the exported trajectory reached its goal (`None`: never).
    pub goal_reached: Option<goal::GoalReached>,
    /// WX1 and SA1 of the exported trajectory.
    pub costs: Vec<goal::Cost>,
    /// How far the exported KS trajectory lies from the driven one: the
    /// largest centre distance [m] and heading difference [rad].
    pub max_position_dev_m: f64,
    pub max_heading_dev_rad: f64,
}

/// The solution of a run: its outcome and the solution file's text.
pub fn solve(
    task: &Task,
    road: &roads::Road,
    trace: &[solution::TraceSample],
    duration_s: f64,
) -> (Outcome, String) {
    let fit = solution::fit_ks(task, trace, duration_s);
    let xml = solution::solution_xml(task, &fit.states);
    let outcome = Outcome {
        benchmark_id: solution::benchmark_id(task, "WX1"),
        solution_file: SOLUTION_FILE.into(),
        planning_problem: task.planning_problem_id,
        states: fit.states.len(),
        goal_reached: goal::goal_reached(task, &fit.states),
        costs: goal::costs(task, road, &fit.states),
        max_position_dev_m: fit.max_position_dev_m,
        max_heading_dev_rad: fit.max_heading_dev_rad,
    };
    (outcome, xml)
}
