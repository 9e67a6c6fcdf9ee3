//! The planning problem's goal and CommonRoad's cost functions, on the
//! exported KS trajectory (the one the checker judges).
//!
//! - **Goal**: a state reaches a goal state when every part that goal
//!   gives holds: its time step in the interval, its centre in one of the
//!   shapes (or on one of the lanelets), its orientation in the interval
//!   (wrap-safe), its speed in the interval (CommonRoad's
//!   `GoalRegion.is_reached`).
//! - **Costs** (commonroad_dc's `costs/partial_cost_functions.py`, weights
//!   of `costs/evaluation.py`), every integral scipy's `simpson` with dx =
//!   the time step: WX1 = 10·T + 1·V + 0.1·A + 0.1·J + 0.1·D + 10·L and
//!   SA1 = 0.1·SA + 0.1·SR + 100000·D, with T the trajectory's duration,
//!   V ∫(v_goal − v)² (v_goal the least goal velocity's start; 0 without
//!   one), A ∫(Δv/Δt)², J ∫(Δ²v/Δt²)², SA ∫δ², SR ∫(Δδ/Δt)², L ∫v, and
//!   D ∫exp(−0.2·m), m the least longitudinal distance to an obstacle
//!   ahead (centre to centre, minus w/2.5, counted within 2.8 m
//!   laterally; no obstacle ahead: no term; an obstacle whose orientation
//!   is exactly 0 does not count, as in commonroad_dc, whose route
//!   matcher skips axis-aligned boxes). tvapf measures D's distances
//!   along Π where CommonRoad's route matcher measures them along a
//!   smoothed lane centre line (0.5 % apart on ZAM_Over-1_1;
//!   `tools/commonroad_check.py` prints the official figures).

use roads::commonroad::{GoalState, Interval, Shape};
use roads::Road;
use serde::Serialize;

use super::solution::KsState;
use super::Task;

/// When the trajectory reached its goal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct GoalReached {
    /// The first state's time step that reaches a goal state.
    pub time_step: i64,
    /// Its time from the start [s].
    pub t_s: f64,
    /// Which goal state (index in the planning problem).
    pub goal: usize,
    /// The last time step that reaches one (what CommonRoad's check
    /// finds).
    pub last_time_step: i64,
}

fn angle_in(i: &Interval, a: f64) -> bool {
    // Wrap-safe: the angle, shifted by whole turns, within [lo, hi].
    let tau = std::f64::consts::TAU;
    let k = ((i.lo - a) / tau).ceil();
    let shifted = a + k * tau;
    shifted >= i.lo - 1e-12 && shifted <= i.hi + 1e-12
}

fn state_reaches(task: &Task, g: &GoalState, s: &KsState) -> bool {
    let p = [s.x, s.y];
    let time = g.time_step.is_none_or(|i| i.contains(s.time_step as f64));
    let shapes = g.shapes.is_empty() && g.lanelets.is_empty()
        || g.shapes.iter().any(|sh| sh.contains(p))
        || g.lanelets.iter().any(|id| {
            task.lanelets
                .iter()
                .any(|(l, poly)| l == id && roads::commonroad::document::in_polygon(poly, p))
        });
    let orientation = g.orientation.is_none_or(|i| angle_in(&i, s.yaw_rad));
    let velocity = g.velocity.is_none_or(|i| i.contains(s.speed_mps));
    time && shapes && orientation && velocity
}

/// When the trajectory first reaches one of the goal states.
pub fn goal_reached(task: &Task, states: &[KsState]) -> Option<GoalReached> {
    let hit = |s: &KsState| task.goals.iter().position(|g| state_reaches(task, g, s));
    let (first, goal) = states.iter().find_map(|s| hit(s).map(|g| (s, g)))?;
    let last = states.iter().rev().find(|s| hit(s).is_some())?;
    Some(GoalReached {
        time_step: first.time_step,
        t_s: (first.time_step - task.initial.time_step) as f64 * task.time_step_s,
        goal,
        last_time_step: last.time_step,
    })
}

/// scipy's `simpson` on equally spaced samples (scipy ≥ 1.11: an even
/// count takes Cartwright's correction on its last interval).
pub fn simpson(y: &[f64], dx: f64) -> f64 {
    let n = y.len();
    match n {
        0 | 1 => 0.0,
        2 => 0.5 * dx * (y[0] + y[1]),
        _ if n % 2 == 1 => {
            (0..(n - 1) / 2)
                .map(|k| y[2 * k] + 4.0 * y[2 * k + 1] + y[2 * k + 2])
                .sum::<f64>()
                * dx
                / 3.0
        }
        _ => {
            simpson(&y[..n - 1], dx)
                + dx * (5.0 / 12.0 * y[n - 1] + 8.0 / 12.0 * y[n - 2] - 1.0 / 12.0 * y[n - 3])
        }
    }
}

fn diff(y: &[f64], dt: f64) -> Vec<f64> {
    y.windows(2).map(|w| (w[1] - w[0]) / dt).collect()
}

/// One partial cost: its unweighted value and its weight.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Partial {
    pub name: String,
    pub value: f64,
    pub weight: f64,
}

/// A cost function's total and its parts.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Cost {
    pub name: String,
    pub total: f64,
    pub partials: Vec<Partial>,
}

fn cost(name: &str, parts: &[(&str, f64, f64)]) -> Cost {
    Cost {
        name: name.into(),
        total: parts.iter().map(|(_, v, w)| v * w).sum(),
        partials: parts
            .iter()
            .map(|(n, v, w)| Partial {
                name: (*n).into(),
                value: *v,
                weight: *w,
            })
            .collect(),
    }
}

/// An obstacle's state at a time step (a dynamic one is gone after its
/// last recorded state, as in CommonRoad's collision checker).
fn obstacle_at(
    o: &roads::commonroad::Obstacle,
    step: i64,
) -> Option<roads::commonroad::document::ObstacleState> {
    if o.is_static || step <= o.initial.time_step {
        return Some(o.initial);
    }
    o.trajectory.iter().find(|s| s.time_step == step).copied()
}

/// D: ∫exp(−0.2·m) over the states with an obstacle ahead.
fn distance_term(task: &Task, road: &Road, states: &[KsState]) -> f64 {
    let radius = task.vehicle.width_m / 2.5;
    let y: Vec<f64> = states
        .iter()
        .map(|s| {
            let Ok(me) = road.path.to_frenet(s.x, s.y) else {
                return 0.0;
            };
            let m = task
                .obstacles
                .iter()
                .filter(|o| !matches!(o.shape, Shape::Polygon(_)))
                .filter_map(|o| obstacle_at(o, s.time_step))
                // As commonroad_dc 2025.4 counts them: its route matcher
                // takes the obstacles' shapes that have a centre, which an
                // axis-aligned box (orientation exactly 0) has not.
                .filter(|st| st.orientation_rad != 0.0)
                .filter_map(|st| road.path.to_frenet(st.position[0], st.position[1]).ok())
                .filter(|f| (f.d - me.d).abs() < 2.8 && f.s > me.s)
                .map(|f| f.s - me.s - radius)
                .fold(f64::INFINITY, f64::min);
            (-0.2 * m).exp()
        })
        .collect();
    simpson(&y, task.time_step_s)
}

/// WX1 and SA1 of a trajectory.
pub fn costs(task: &Task, road: &Road, states: &[KsState]) -> Vec<Cost> {
    let dt = task.time_step_s;
    let v: Vec<f64> = states.iter().map(|s| s.speed_mps).collect();
    let steer: Vec<f64> = states.iter().map(|s| s.steer_rad).collect();
    let sq = |y: &[f64]| y.iter().map(|x| x * x).collect::<Vec<_>>();
    let accel = diff(&v, dt);
    let jerk = diff(&accel, dt);
    let goal_v = task
        .goals
        .iter()
        .filter_map(|g| g.velocity.map(|i| i.lo))
        .fold(f64::NAN, f64::min);
    let v_dev: Vec<f64> = v
        .iter()
        .map(|x| {
            if goal_v.is_finite() && goal_v != 0.0 {
                goal_v - x
            } else {
                0.0
            }
        })
        .collect();
    let t = states.len().saturating_sub(1) as f64 * dt;
    let d = distance_term(task, road, states);
    let (a, j) = (simpson(&sq(&accel), dt), simpson(&sq(&jerk), dt));
    let (sa, sr) = (
        simpson(&sq(&steer), dt),
        simpson(&sq(&diff(&steer, dt)), dt),
    );
    vec![
        cost(
            "WX1",
            &[
                ("T", t, 10.0),
                ("V", simpson(&sq(&v_dev), dt), 1.0),
                ("A", a, 0.1),
                ("J", j, 0.1),
                ("D", d, 0.1),
                ("L", simpson(&v, dt), 10.0),
            ],
        ),
        cost(
            "SA1",
            &[("SA", sa, 0.1), ("SR", sr, 0.1), ("D", d, 100000.0)],
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simpson_matches_scipy() {
        // scipy.integrate.simpson([1, 2, 4, 8], dx=0.5) and an odd count.
        assert!((simpson(&[1.0, 2.0, 4.0, 8.0], 0.5) - 5.083_333_333_333_333).abs() < 1e-12);
        assert!((simpson(&[0.0, 1.0, 4.0, 9.0, 16.0], 1.0) - 21.333_333_333_333_332).abs() < 1e-12);
        assert_eq!(simpson(&[3.0, 5.0], 0.1), 0.4);
    }

    #[test]
    fn orientation_intervals_are_wrap_safe() {
        let i = Interval { lo: -0.5, hi: 0.5 };
        assert!(angle_in(&i, 0.2) && angle_in(&i, 0.2 + std::f64::consts::TAU));
        assert!(!angle_in(&i, 1.0));
        let w = Interval { lo: 3.0, hi: 3.5 };
        assert!(angle_in(&w, 3.3 - std::f64::consts::TAU));
    }
}
