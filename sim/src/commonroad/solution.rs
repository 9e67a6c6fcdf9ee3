//! The driven trajectory as a CommonRoad solution (`solution.xml`).
//!
//! CommonRoad's drivability checker rebuilds, for every pair of
//! consecutive states, a constant input (steering rate, acceleration)
//! within the vehicle type's bounds whose kinematic single-track (KS)
//! motion over one time step lands within 2 cm and 0.03 rad of the next
//! state. The physics plant's trajectory is not a KS trajectory (its
//! tyres slip, its body rolls), so exporting it as driven would be
//! rejected for the model's error, not the planner's.
//!
//! What is exported is the **KS trajectory that tracks the driven one**:
//! from the planning problem's initial state, at each time step a small
//! tracking controller picks the input (within the checker's bounds: the
//! steering rate, the acceleration bound that falls above v_switch, the
//! friction circle) that keeps the KS vehicle on the driven centre
//! position and heading over the next few steps, and the KS model is
//! integrated exactly (RK4, ten substeps) with it. The exported states
//! are therefore KS-consistent by construction, and how far they lie from
//! the driven trajectory is measured and reported
//! ([`KsFit::max_position_dev_m`], in the audit's `commonroad` section):
//! the checker's collision and road checks then judge a trajectory within
//! that distance of what the plant drove.
//!
//! States are of the vehicle's centre (its centre of gravity, `b` ahead
//! of the rear axle), as CommonRoad's solution format wants.

use super::{Task, VehicleType};

/// The ego's pose and speed at one recorded instant (rear axle).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TraceSample {
    /// [s]
    pub t_s: f64,
    /// Rear-axle position [m].
    pub x: f64,
    /// [m]
    pub y: f64,
    /// [rad]
    pub yaw_rad: f64,
    /// [m/s]
    pub speed_mps: f64,
}

/// One state of a KS trajectory, CommonRoad's `ksState`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct KsState {
    /// Centre position [m].
    pub x: f64,
    /// [m]
    pub y: f64,
    /// Front-wheel steering angle [rad].
    pub steer_rad: f64,
    /// [m/s]
    pub speed_mps: f64,
    /// [rad]
    pub yaw_rad: f64,
    pub time_step: i64,
}

/// The exported trajectory and how closely it follows the driven one.
#[derive(Debug, Clone, PartialEq)]
pub struct KsFit {
    pub states: Vec<KsState>,
    /// Inputs between consecutive states: [steering rate rad/s,
    /// acceleration m/s²].
    pub inputs: Vec<[f64; 2]>,
    /// Largest distance between an exported centre and the driven one at
    /// the same time [m].
    pub max_position_dev_m: f64,
    /// Largest heading difference [rad].
    pub max_heading_dev_rad: f64,
}

/// Steps the tracking controller looks ahead, holding its input, and
/// the weight of each: the next state counts most, the later ones keep
/// it from steering into a corner it cannot leave.
const LOOKAHEAD_STEPS: usize = 3;
const LOOKAHEAD_WEIGHTS: [f64; LOOKAHEAD_STEPS] = [1.0, 0.3, 0.1];
/// Weight of the heading error against the position error [m²/rad²].
const HEADING_WEIGHT: f64 = 4.0;
/// Weight of the speed error [s²].
const SPEED_WEIGHT: f64 = 0.05;
/// RK4 substeps per time step.
const SUBSTEPS: usize = 10;

/// KS state at the rear axle: [x, y, δ, v, ψ].
type Ks = [f64; 5];

fn ks_rhs(v: &VehicleType, s: &Ks, u: [f64; 2]) -> Ks {
    [
        s[3] * s[4].cos(),
        s[3] * s[4].sin(),
        u[0],
        u[1],
        s[3] / v.wheelbase_m() * s[2].tan(),
    ]
}

/// One time step of the KS model with a constant input (RK4).
pub fn ks_step(v: &VehicleType, s: &Ks, u: [f64; 2], dt: f64) -> Ks {
    let h = dt / SUBSTEPS as f64;
    let mut x = *s;
    let add = |a: &Ks, k: &Ks, f: f64| -> Ks { std::array::from_fn(|i| a[i] + f * k[i]) };
    for _ in 0..SUBSTEPS {
        let k1 = ks_rhs(v, &x, u);
        let k2 = ks_rhs(v, &add(&x, &k1, 0.5 * h), u);
        let k3 = ks_rhs(v, &add(&x, &k2, 0.5 * h), u);
        let k4 = ks_rhs(v, &add(&x, &k3, h), u);
        x = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    x
}

/// The input box at a state, shrunk by a margin the checker's rounding
/// cannot cross: the steering rate, and the acceleration within both the
/// v_switch bound and the friction circle.
fn input_box(v: &VehicleType, s: &Ks) -> ([f64; 2], [f64; 2]) {
    let margin = 0.999;
    let yaw_rate = s[3] / v.wheelbase_m() * s[2].tan();
    let lat = s[3] * yaw_rate;
    let circle = (v.accel_max_mps2.powi(2) - lat * lat).max(0.0).sqrt();
    let up = v.accel_bound_mps2(s[3]).min(circle) * margin;
    let down = v.accel_max_mps2.min(circle) * margin;
    let steer = v.steer_rate_max_rps * margin;
    ([-steer, -down], [steer, up])
}

fn wrap(a: f64) -> f64 {
    roads::wrap_angle(a)
}

/// The driven centre pose and speed at time t, interpolated: [x, y, ψ, v].
fn driven_at(v: &VehicleType, trace: &[TraceSample], t: f64) -> [f64; 4] {
    let i = trace
        .partition_point(|p| p.t_s <= t)
        .clamp(1, trace.len().max(2) - 1);
    let (a, b) = (trace[i - 1], trace[i.min(trace.len() - 1)]);
    let u = if b.t_s > a.t_s {
        ((t - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let yaw = a.yaw_rad + u * wrap(b.yaw_rad - a.yaw_rad);
    let x = a.x + u * (b.x - a.x);
    let y = a.y + u * (b.y - a.y);
    [
        x + v.b_m * yaw.cos(),
        y + v.b_m * yaw.sin(),
        yaw,
        a.speed_mps + u * (b.speed_mps - a.speed_mps),
    ]
}

fn centre(v: &VehicleType, s: &Ks) -> [f64; 2] {
    [s[0] + v.b_m * s[4].cos(), s[1] + v.b_m * s[4].sin()]
}

/// The tracking cost of holding `u` from `s` over the look-ahead.
fn tracking_cost(v: &VehicleType, s: &Ks, u: [f64; 2], targets: &[[f64; 4]], dt: f64) -> f64 {
    let mut x = *s;
    let mut cost = 0.0;
    for (tgt, w) in targets.iter().zip(LOOKAHEAD_WEIGHTS) {
        x = ks_step(v, &x, u, dt);
        let c = centre(v, &x);
        cost += w
            * ((c[0] - tgt[0]).powi(2)
                + (c[1] - tgt[1]).powi(2)
                + HEADING_WEIGHT * wrap(x[4] - tgt[2]).powi(2)
                + SPEED_WEIGHT * (x[3] - tgt[3]).powi(2));
    }
    cost
}

/// The input in the box that minimises the tracking cost: projected
/// Gauss–Newton on the two inputs (finite-difference gradient and
/// Hessian), from the previous input.
fn best_input(v: &VehicleType, s: &Ks, targets: &[[f64; 4]], dt: f64, start: [f64; 2]) -> [f64; 2] {
    let (lo, hi) = input_box(v, s);
    let clamp = |u: [f64; 2]| [u[0].clamp(lo[0], hi[0]), u[1].clamp(lo[1], hi[1])];
    let f = |u: [f64; 2]| tracking_cost(v, s, u, targets, dt);
    let h = [1e-4, 1e-3];
    let mut u = clamp(start);
    let mut fu = f(u);
    for _ in 0..12 {
        let mut g = [0.0; 2];
        let mut hess = [[0.0; 2]; 2];
        for i in 0..2 {
            let mut up = u;
            up[i] += h[i];
            let mut dn = u;
            dn[i] -= h[i];
            let (fp, fm) = (f(up), f(dn));
            g[i] = (fp - fm) / (2.0 * h[i]);
            hess[i][i] = ((fp - 2.0 * fu + fm) / (h[i] * h[i])).max(1e-9);
        }
        let mut pp = u;
        pp[0] += h[0];
        pp[1] += h[1];
        let mut mm = u;
        mm[0] -= h[0];
        mm[1] -= h[1];
        let mut pm = u;
        pm[0] += h[0];
        pm[1] -= h[1];
        let mut mp = u;
        mp[0] -= h[0];
        mp[1] += h[1];
        hess[0][1] = (f(pp) - f(pm) - f(mp) + f(mm)) / (4.0 * h[0] * h[1]);
        hess[1][0] = hess[0][1];
        let det = hess[0][0] * hess[1][1] - hess[0][1] * hess[1][0];
        let step = if det > 1e-12 {
            [
                -(hess[1][1] * g[0] - hess[0][1] * g[1]) / det,
                -(hess[0][0] * g[1] - hess[1][0] * g[0]) / det,
            ]
        } else {
            [-g[0] / hess[0][0], -g[1] / hess[1][1]]
        };
        // Backtracking on the projected step.
        let mut t = 1.0;
        let mut improved = false;
        while t > 1e-3 {
            let cand = clamp([u[0] + t * step[0], u[1] + t * step[1]]);
            let fc = f(cand);
            if fc < fu {
                let moved = (cand[0] - u[0]).abs() + (cand[1] - u[1]).abs();
                u = cand;
                fu = fc;
                improved = moved > 1e-9;
                break;
            }
            t *= 0.5;
        }
        if !improved {
            break;
        }
    }
    u
}

/// The KS trajectory that tracks `trace` from the planning problem's
/// initial state, one state per time step of `task` up to `duration_s`.
pub fn fit_ks(task: &Task, trace: &[TraceSample], duration_s: f64) -> KsFit {
    let v = task.vehicle;
    let initial = &task.initial;
    let dt = task.time_step_s;
    let n = (duration_s / dt + 1e-6).floor() as usize;
    let yaw0 = initial.orientation_rad;
    let mut x: Ks = [
        initial.position[0] - v.b_m * yaw0.cos(),
        initial.position[1] - v.b_m * yaw0.sin(),
        0.0,
        initial.velocity_mps,
        yaw0,
    ];
    let state = |x: &Ks, k: usize| {
        let c = centre(&v, x);
        KsState {
            x: c[0],
            y: c[1],
            steer_rad: x[2],
            speed_mps: x[3],
            yaw_rad: x[4],
            time_step: initial.time_step + k as i64,
        }
    };
    let mut fit = KsFit {
        states: vec![state(&x, 0)],
        inputs: Vec::with_capacity(n),
        max_position_dev_m: 0.0,
        max_heading_dev_rad: 0.0,
    };
    if trace.is_empty() {
        return fit;
    }
    let mut u = [0.0, 0.0];
    for k in 0..n {
        // The look-ahead ends with the run: the trace stops there, the
        // vehicle does not.
        let targets: Vec<[f64; 4]> = (1..=LOOKAHEAD_STEPS.min(n - k))
            .map(|j| driven_at(&v, trace, (k + j) as f64 * dt))
            .collect();
        u = best_input(&v, &x, &targets, dt, u);
        x = ks_step(&v, &x, u, dt);
        // Steering within its bounds, as the checker's model clamps it.
        x[2] = x[2].clamp(-v.steer_max_rad, v.steer_max_rad);
        fit.inputs.push(u);
        let st = state(&x, k + 1);
        let d = targets[0];
        fit.max_position_dev_m = fit.max_position_dev_m.max((st.x - d[0]).hypot(st.y - d[1]));
        fit.max_heading_dev_rad = fit.max_heading_dev_rad.max(wrap(st.yaw_rad - d[2]).abs());
        fit.states.push(st);
    }
    fit
}

/// `KS<type>:<cost>:<scenario id>:<version>`.
pub fn benchmark_id(task: &Task, cost_function: &str) -> String {
    format!(
        "KS{}:{cost_function}:{}:{}",
        task.vehicle.id, task.benchmark_id, task.version
    )
}

/// The solution file's text: one `ksTrajectory` for the planning problem.
pub fn solution_xml(task: &Task, states: &[KsState]) -> String {
    let mut out = String::from("<?xml version=\"1.0\" ?>\n");
    out.push_str(&format!(
        "<CommonRoadSolution benchmark_id=\"{}\">\n",
        benchmark_id(task, "WX1")
    ));
    out.push_str(&format!(
        "  <ksTrajectory planningProblem=\"{}\">\n",
        task.planning_problem_id
    ));
    for s in states {
        out.push_str(&format!(
            "    <ksState>\n      <x>{:?}</x>\n      <y>{:?}</y>\n      <steeringAngle>{:?}</steeringAngle>\n      <velocity>{:?}</velocity>\n      <orientation>{:?}</orientation>\n      <time>{}</time>\n    </ksState>\n",
            s.x, s.y, s.steer_rad, s.speed_mps, s.yaw_rad, s.time_step
        ));
    }
    out.push_str("  </ksTrajectory>\n</CommonRoadSolution>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commonroad::BMW_320I;

    fn task() -> Task {
        Task {
            benchmark_id: "ZAM_Test-1_1".into(),
            version: "2020a".into(),
            time_step_s: 0.1,
            planning_problem_id: 7,
            initial: roads::commonroad::document::InitialState {
                position: [BMW_320I.b_m, 0.0],
                orientation_rad: 0.0,
                velocity_mps: 15.0,
                time_step: 0,
            },
            goals: Vec::new(),
            vehicle: BMW_320I,
            lanelets: Vec::new(),
            obstacles: Vec::new(),
        }
    }

    /// A KS trajectory traced at 20 Hz is fitted exactly where its input
    /// is steady and within 2 cm where its steering rate flips (the
    /// look-ahead holds one input), with every input inside the checker's
    /// box and every state the KS step of the one before.
    #[test]
    fn a_ks_trajectory_is_fitted_to_itself() {
        let v = BMW_320I;
        let mut x: Ks = [0.0, 0.0, 0.0, 15.0, 0.0];
        let mut trace = Vec::new();
        let dt = 0.05;
        for k in 0..=60 {
            let t = k as f64 * dt;
            trace.push(TraceSample {
                t_s: t,
                x: x[0],
                y: x[1],
                yaw_rad: x[4],
                speed_mps: x[3],
            });
            let steer_rate = if t < 1.0 {
                0.1
            } else if t < 2.0 {
                -0.1
            } else {
                0.0
            };
            x = ks_step(&v, &x, [steer_rate, 0.5], dt);
        }
        let fit = fit_ks(&task(), &trace, 3.0);
        assert_eq!(fit.states.len(), 31);
        assert!(fit.max_position_dev_m < 0.02, "{}", fit.max_position_dev_m);
        assert!((fit.inputs[3][0] - 0.1).abs() < 1e-6 && (fit.inputs[3][1] - 0.5).abs() < 1e-6);
        for (k, u) in fit.inputs.iter().enumerate() {
            let s0 = &fit.states[k];
            let back: Ks = [
                s0.x - v.b_m * s0.yaw_rad.cos(),
                s0.y - v.b_m * s0.yaw_rad.sin(),
                s0.steer_rad,
                s0.speed_mps,
                s0.yaw_rad,
            ];
            let (lo, hi) = input_box(&v, &back);
            assert!(u[0] >= lo[0] && u[0] <= hi[0] && u[1] >= lo[1] && u[1] <= hi[1]);
            // The next state is the KS step from this one.
            let next = ks_step(&v, &back, *u, 0.1);
            let c = centre(&v, &next);
            let s1 = &fit.states[k + 1];
            assert!((c[0] - s1.x).hypot(c[1] - s1.y) < 1e-9);
        }
    }

    #[test]
    fn the_solution_names_model_vehicle_cost_scenario_and_version() {
        let s = KsState {
            x: 1.5,
            y: -2.0,
            steer_rad: 0.0,
            speed_mps: 20.0,
            yaw_rad: 0.03495,
            time_step: 0,
        };
        let xml = solution_xml(&task(), &[s]);
        assert!(
            xml.contains("benchmark_id=\"KS2:WX1:ZAM_Test-1_1:2020a\""),
            "{xml}"
        );
        assert!(xml.contains("<ksTrajectory planningProblem=\"7\">"));
        assert!(
            xml.contains("<velocity>20.0</velocity>") && xml.contains("<time>0</time>"),
            "{xml}"
        );
    }
}
