//! A CommonRoad file as a [`Scenario`].
//!
//! - **Road**: `roads::commonroad::network`, the lanelets along the first
//!   planning problem's route.
//! - **Ego**: CommonRoad's vehicle type 2 (BMW 320i,
//!   `vehicles/urdf/bmw_320i.urdf`), placed at the planning problem's
//!   initial state. CommonRoad's positions are of the vehicle's centre
//!   (its centre of gravity for the KS model): the rear axle lies `b`
//!   behind it.
//! - **Obstacles**: bodies stand along Π with their footprint's centre at
//!   the obstacle's position. A static obstacle becomes a parked body
//!   whose class never moves (speed bound 0: the planner's reachable set
//!   is its footprint), its footprint the box along Π around its shape
//!   as it stands (a car parked askew takes the room its corners take). A
//!   dynamic obstacle with a recorded trajectory becomes a body of its
//!   size that replays it (`behaviour::replay`); its class is Table 1
//!   widened to the recording's speeds and accelerations, and it
//!   broadcasts the recording's speeds as V2X intent: CommonRoad's
//!   benchmarks give planners the obstacles' futures, and tvapf's V2X
//!   sets (with their uncertainty) are how the paper takes a known plan.
//! - **Planner**: the paper's, with [`LATERAL_ACCEL_MAX_MPS2`] and
//!   [`YAW_ACCEL_MAX_RPS2`] for the benchmarks' sharper manoeuvres; no
//!   phantoms and a [`SENSOR_RANGE_M`] range, since the scenario lists
//!   every vehicle there is.
//! - **Run**: from the initial time step to the end of the latest goal
//!   time interval; the desired speed is the goal's velocity interval's
//!   middle, else the initial speed.

use std::path::{Path, PathBuf};

use planner::instance::RoadRef;
use planner::reachable::Direction;
use planner::PlannerConfig;
use roads::commonroad::{document, network, Document, Obstacle, Shape};
use roads::Road;

use super::{Task, VehicleType, BMW_320I};
use crate::behaviour::idm::IdmParams;
use crate::behaviour::BehaviourSetup;
use crate::error::Error;
use crate::scenario::{ActorSetup, EgoSetup, Rates, Scenario};

/// The planner's comfort bounds on a CommonRoad run: the benchmarks ask
/// for manoeuvres the paper's 1 m/s² and 0.08 rad/s² would not allow
/// (ZAM_Over-1_1: a double lane change at 20 m/s in under 3 s), within
/// the KS model's friction circle (11.5 m/s²) with room to spare.
pub const LATERAL_ACCEL_MAX_MPS2: f64 = 5.0;
pub const YAW_ACCEL_MAX_RPS2: f64 = 0.8;
/// Every obstacle of the file is known to the planner, as CommonRoad's
/// benchmarks assume: a range past any of their maps [m].
pub const SENSOR_RANGE_M: f64 = 1000.0;

/// The ego's URDF for CommonRoad runs.
pub fn ego_urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../vehicles/urdf/bmw_320i.urdf")
}

/// The body an obstacle is given (resized to its shape).
fn obstacle_urdf() -> PathBuf {
    crate::scenario_file::default_urdf()
}

/// Reads a CommonRoad file as a scenario.
pub fn load_scenario(path: &Path) -> Result<Scenario, Error> {
    let doc = document::load(path).map_err(|e| Error::Scenario {
        path: path.to_path_buf(),
        line: e.line.map(|l| l as usize),
        field: e.element.clone(),
        message: e.message.clone(),
    })?;
    scenario_from_document(&doc, path)
}

/// A parsed CommonRoad file as a scenario (`path` is the file its road
/// is read from; the obstacles and planning problem are `doc`'s, so a
/// variant of a file can be run without writing it).
pub fn scenario_from_document(doc: &Document, path: &Path) -> Result<Scenario, Error> {
    let lanelet_road = network::road_from_document(doc)?;
    from_document(doc, path, &lanelet_road.road)
}

fn bad(path: &Path, field: &str, message: String) -> Error {
    Error::Scenario {
        path: path.to_path_buf(),
        line: None,
        field: field.to_string(),
        message,
    }
}

/// The rear axle's Frenet position of a vehicle whose centre is at `p`
/// heading `yaw`, `behind_m` behind it.
fn rear_axle(road: &Road, p: [f64; 2], yaw: f64, behind_m: f64) -> Option<(f64, f64, f64)> {
    let q = [p[0] - behind_m * yaw.cos(), p[1] - behind_m * yaw.sin()];
    let f = road.path.to_frenet(q[0], q[1]).ok()?;
    let psi = roads::wrap_angle(yaw - road.path.heading(f.s));
    Some((f.s, f.d, psi))
}

/// The Frenet position of the rear axle of a body standing along Π with
/// its footprint's centre at `p` (`behind_m` ahead of its rear axle), and
/// `yaw`'s angle to Π.
fn centre_frenet(road: &Road, p: [f64; 2], yaw: f64, behind_m: f64) -> Option<(f64, f64, f64)> {
    let f = road.path.to_frenet(p[0], p[1]).ok()?;
    let psi = roads::wrap_angle(yaw - road.path.heading(f.s));
    Some((f.s - behind_m, f.d, psi))
}

fn from_document(doc: &Document, path: &Path, road: &Road) -> Result<Scenario, Error> {
    let pp = doc
        .planning_problems
        .first()
        .ok_or_else(|| bad(path, "planningProblem", "the file has none".into()))?;
    if doc.planning_problems.len() > 1 {
        eprintln!(
            "tvapf: {}: {} planning problems; solving the first (id {})",
            path.display(),
            doc.planning_problems.len(),
            pp.id
        );
    }
    let v = BMW_320I;
    let init = &pp.initial;
    let (s, d, psi) =
        rear_axle(road, init.position, init.orientation_rad, v.b_m).ok_or_else(|| {
            bad(
                path,
                "planningProblem.initialState.position",
                "off the road".into(),
            )
        })?;
    if psi.abs() > 0.2 {
        return Err(bad(
            path,
            "planningProblem.initialState.orientation",
            format!("{psi:.3} rad from the road's heading; tvapf starts the ego along its lane"),
        ));
    }
    let end_step = pp
        .goals
        .iter()
        .filter_map(|g| g.time_step.map(|t| t.hi))
        .fold(f64::NAN, f64::max);
    if !end_step.is_finite() {
        return Err(bad(
            path,
            "goalState.time",
            "every goal needs a time interval".into(),
        ));
    }
    let duration_s = (end_step - init.time_step as f64) * doc.time_step_s;
    if duration_s <= 0.0 {
        return Err(bad(
            path,
            "goalState.time",
            format!("ends at step {end_step}, before the start"),
        ));
    }
    let desired = pp
        .goals
        .iter()
        .find_map(|g| g.velocity.map(|i| 0.5 * (i.lo + i.hi)))
        .unwrap_or(init.velocity_mps)
        .max(init.velocity_mps.min(5.0));
    let actors = doc
        .obstacles
        .iter()
        .map(|o| obstacle(o, road, doc.time_step_s, path))
        .collect::<Result<Vec<_>, _>>()?;
    let mut planner = PlannerConfig {
        desired_speed_mps: desired,
        lateral_accel_max_mps2: LATERAL_ACCEL_MAX_MPS2,
        yaw_accel_max_rps2: YAW_ACCEL_MAX_RPS2,
        ..PlannerConfig::default()
    };
    // The scenario is the whole world, and the planner knows it: nothing
    // is hidden beyond what it lists.
    planner.phantoms.enabled = false;
    Ok(Scenario {
        name: doc.benchmark_id.clone(),
        road: RoadRef::CommonRoad {
            commonroad: path.to_path_buf(),
        },
        duration_s,
        ego: EgoSetup {
            urdf: ego_urdf(),
            s,
            d,
            speed_mps: init.velocity_mps,
        },
        actors,
        sensor_range_m: SENSOR_RANGE_M,
        v2x_latency_s: 0.1,
        rates: Rates::default(),
        planner,
        nmpc: Default::default(),
        faults: Default::default(),
        audit: Default::default(),
        seed: 0,
        source: Some(path.to_path_buf()),
        commonroad: Some(task(doc, pp.id, v)),
    })
}

fn task(doc: &Document, planning_problem_id: i64, vehicle: VehicleType) -> Task {
    let pp = doc
        .planning_problems
        .iter()
        .find(|p| p.id == planning_problem_id)
        .expect("known id");
    Task {
        benchmark_id: doc.benchmark_id.clone(),
        version: doc.version.clone(),
        time_step_s: doc.time_step_s,
        planning_problem_id,
        initial: pp.initial,
        goals: pp.goals.clone(),
        vehicle,
        lanelets: doc.lanelets.iter().map(|l| (l.id, l.outline())).collect(),
        obstacles: doc.obstacles.clone(),
    }
}

/// Length and width of an obstacle's shape along and across Π [m]: the
/// bounding box, in the road's frame, of the shape turned by `psi` from
/// Π's heading (bodies stand along Π; a car parked askew takes the room
/// its corners take).
fn size(shape: &Shape, psi: f64) -> [f64; 2] {
    let (s, c) = (psi.sin().abs(), psi.cos().abs());
    match shape {
        Shape::Rectangle {
            length_m, width_m, ..
        } => [length_m * c + width_m * s, length_m * s + width_m * c],
        Shape::Circle { radius_m, .. } => [2.0 * radius_m, 2.0 * radius_m],
        Shape::Polygon(pts) => {
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for p in pts {
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            [hi[0] - lo[0], hi[1] - lo[1]]
        }
    }
}

fn obstacle(o: &Obstacle, road: &Road, dt_s: f64, path: &Path) -> Result<ActorSetup, Error> {
    let field = format!("obstacle {}", o.id);
    let spec = vehicles::load_urdf(&obstacle_urdf())?;
    // The body stands along Π with its footprint's centre at the
    // obstacle's position: its rear axle `behind` before it along Π.
    let behind = spec.footprint.centre_m[0];
    let (s, d, psi) = centre_frenet(road, o.initial.position, o.initial.orientation_rad, behind)
        .ok_or_else(|| bad(path, &field, "its position is off the road".into()))?;
    let footprint = size(&o.shape, if o.is_static { psi } else { 0.0 });
    let direction = if psi.abs() > std::f64::consts::FRAC_PI_2 {
        Direction::Opposite
    } else {
        Direction::Same
    };
    let behaviour = if o.is_static {
        BehaviourSetup::Traffic
    } else {
        BehaviourSetup::Replay {
            states: replay_states(o, road, dt_s, behind).map_err(|m| bad(path, &field, m))?,
        }
    };
    Ok(ActorSetup {
        id: format!("cr{}", o.id),
        urdf: obstacle_urdf(),
        s,
        d,
        direction,
        speed_mps: if o.is_static {
            0.0
        } else {
            o.initial.velocity_mps
        },
        changes: Vec::new(),
        idm: IdmParams::default(),
        broadcasts_intent: !o.is_static,
        behaviour,
        footprint_m: Some(footprint),
        parked: o.is_static,
    })
}

/// A dynamic obstacle's recording along Π: [t s, s m, d m, v m/s] of its
/// rear axle, from its initial state on.
pub fn replay_states(
    o: &Obstacle,
    road: &Road,
    dt_s: f64,
    behind_m: f64,
) -> Result<Vec<[f64; 4]>, String> {
    let mut out = Vec::with_capacity(o.trajectory.len() + 1);
    for st in std::iter::once(&o.initial).chain(&o.trajectory) {
        let (s, d, _) = centre_frenet(road, st.position, st.orientation_rad, behind_m)
            .ok_or_else(|| format!("its state at time step {} lies off the road", st.time_step))?;
        out.push([st.time_step as f64 * dt_s, s, d, st.velocity_mps]);
    }
    Ok(out)
}
