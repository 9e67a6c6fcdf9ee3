//! The FHOCP of Eqs. (13)–(15) for one LTP instance: its data and the road
//! data along a trajectory. Its cost, term by term, is in `cost_terms.rs`
//! ([`Problem::cost`]), its constraints in `constraints.rs`
//! ([`Problem::violation`]); the SQP (`sqp.rs`) builds its QP models from
//! both.

use roads::{Direction, LaneKind, Road};
use vehicles::models::{ContinuousModel, FrenetPointMass};
use vehicles::KinematicLimits;

use super::stage::{D, S, V};
use crate::apf::{self, Comfort, StaticField};
use crate::config::PlannerConfig;
use crate::safe_stop::{TerminalSet, WindowStop};
use crate::tvapf::{EgoShape, Tvapf};

/// ξ = [s, d, ψ, ν] (Eq. 11).
pub type State = [f64; 4];
/// λ = [α, ω].
pub type Input = [f64; 2];

/// A trajectory over the horizon: states ξ_0..ξ_N and inputs λ_0..λ_{N−1}.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub xi: Vec<State>,
    pub lam: Vec<Input>,
}

impl Trajectory {
    /// Integrates `lam` from `x0` with the discretised model (Eq. 12), so the
    /// result is dynamically consistent.
    pub fn rollout(x0: State, lam: Vec<Input>, dt: f64) -> Self {
        let m = FrenetPointMass;
        let mut xi = Vec::with_capacity(lam.len() + 1);
        xi.push(x0);
        for u in &lam {
            let x = *xi.last().unwrap();
            let n = m.step(&x.into(), &(*u).into(), dt);
            xi.push([n[0], n[1], n[2], n[3]]);
        }
        Self { xi, lam }
    }
}

/// Road quantities at one step, evaluated at the iterate's s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRoad {
    /// Carriageway edges [m].
    pub edges: roads::RoadEdges,
    /// Left boundary of the rightmost free lane (the keep-right field's h_c
    /// reference) [m].
    pub d_keep: f64,
    /// Centre of the ego's own (rightmost same-direction) lane [m].
    pub d_home: f64,
    /// Effective reference speed (Eq. 1 without its yaw term) [m/s].
    pub v_ref: f64,
    /// Hard lateral bounds on the ego's reference point [m].
    pub d_min: f64,
    pub d_max: f64,
    /// Curvature of Π [1/m].
    pub curvature: f64,
}

/// The road data of every step and the terminal set, evaluated at one
/// iterate. The SQP freezes them while it tries a step, so its merit
/// function does not jump when a lane's "free" status flips between the
/// iterate and a trial point.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadData {
    pub steps: Vec<StepRoad>,
    pub terminal: TerminalSet,
    /// `None` when the worst-case window spans the horizon.
    pub window: Option<WindowStop>,
    /// Whether the bumper rows hold the footprint's axis within the hard
    /// lateral bounds ([`super::constraints::state_bounds`]). Always on in
    /// the FHOCP; the SQP turns them off for its first phase only
    /// (`sqp.rs`).
    pub bumper_rows: bool,
    /// Steps whose arc length a re-solve holds on one side of a free-lane
    /// switch (`lane_switch.rs`); none in the FHOCP itself.
    pub pins: Vec<Pin>,
}

/// lo_m ≤ s ≤ hi_m at `step` (one side may be infinite): an extra, soft
/// row of a re-solve, not a constraint of the FHOCP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pin {
    pub step: usize,
    /// [m]
    pub lo_m: f64,
    /// [m]
    pub hi_m: f64,
}

/// Everything one instance needs, fixed while it is solved.
pub struct Problem<'a> {
    pub road: &'a Road,
    pub config: &'a PlannerConfig,
    pub limits: KinematicLimits,
    pub ego: EgoShape,
    pub x0: State,
    /// The input applied before this instance (for the rate bounds), its
    /// acceleration clamped to Table 1's bounds.
    pub u_prev: Input,
    /// The ego's emergency deceleration [m/s², magnitude].
    pub emergency_decel_mps2: f64,
    /// The actors as posed (within their committed bands).
    pub actors: Vec<crate::tvapf::Actor>,
    /// Where the road's last section with a driving lane ends [m].
    pub drivable_end_m: f64,
    pub tvapf: Tvapf,
    pub field: StaticField,
    pub comfort: Comfort,
}

impl<'a> Problem<'a> {
    pub fn steps(&self) -> usize {
        self.config.steps
    }

    /// Road data at arc length `s` for step `j` (the free-lane test uses
    /// the TVAPF zones at that step).
    pub fn step_road(&self, j: usize, s: f64) -> StepRoad {
        let home_lane = |cs: &roads::CrossSection| {
            cs.rightmost_lane(Direction::Same, |_| true)
                .or_else(|| cs.driving_lanes().next())
                .copied()
        };
        let s = s.clamp(0.0, self.road.length());
        let at = |s: f64| {
            let cs = self.road.cross_section(s);
            home_lane(&cs).map(|home| (s, cs, home))
        };
        // Off every driving lane (beyond the road's end, or on a stretch
        // without one): the data of the nearest drivable station before
        // it, else of the ego's own station, which has a lane (`new`).
        let (s, cs, home) = at(s)
            .or_else(|| self.road.nearest_drivable_s(s).and_then(at))
            .or_else(|| at(self.x0[S]))
            .expect("the ego's own station has a driving lane");
        let edges = cs.edges_near(home.centre()).unwrap_or(roads::RoadEdges {
            d_right: home.d_right,
            d_left: home.d_left,
        });
        let blocked = |lane: &roads::LaneSpan| {
            self.tvapf.actors.iter().any(|a| {
                let z = &a.zones[j.min(a.zones.len() - 1)];
                (s - z.s_c).abs() < z.half_s && (lane.centre() - z.d_o).abs() < z.half_d
            })
        };
        let keep = cs
            .driving_lanes()
            .filter(|l| l.d_right >= edges.d_right - 1e-9 && l.d_left <= edges.d_left + 1e-9)
            .filter(|l| l.kind == LaneKind::Driving)
            .find(|l| !blocked(l))
            .map_or(home.d_left, |l| l.d_left);
        let half_w = 0.5 * self.ego.width_m + self.config.road_edge_margin_m;
        let curvature = self.road.path.curvature(s);
        StepRoad {
            edges,
            d_keep: keep,
            d_home: home.centre(),
            v_ref: reference_speed(self.config, &self.limits, curvature, home.speed_limit_mps),
            d_min: edges.d_right + half_w,
            d_max: edges.d_left - half_w,
            curvature,
        }
    }

    /// Input `u` at state `x` as a car can drive it over a step:
    /// braking no further than a standstill within the step (the model's
    /// position would run backwards), and the vehicle's yaw rate ω + κν (ω is
    /// the heading's rate against Π, κ its curvature) within the yaw-rate
    /// limit and, as the car turns only as it rolls, within the steering
    /// limit's curvature times the speed.
    ///
    /// The LTP's model turns the heading at any speed (ψ̇ = ω). Candidates that
    /// turned it at a standstill, and replayed plans whose braking ran the
    /// position backwards past a standstill, were checked, and handed to the
    /// controller, as motions no car makes; the controller, which cannot turn
    /// in place, drove off to follow. sweeps/out_of_bounds.toml c0093:
    /// stopped 0.23 rad askew behind a lead that had braked beyond its
    /// bounds, the ego accelerated to 5 m/s in fallbacks and left the road by
    /// 1.4 m. The SQP's initial guesses are driven so too
    /// (`hypotheses.rs`).
    pub(crate) fn drivable(&self, x: State, u: Input) -> Input {
        let dt = self.config.dt_s;
        let v = x[V].max(0.0);
        let a = if v + u[0] * dt < 0.0 { -v / dt } else { u[0] };
        let rolled_mps = (v + 0.5 * a * dt).max(0.0);
        let turn_max = self
            .limits
            .yaw_rate_max_rps
            .min(self.ego.curvature_max_per_m(&self.limits) * rolled_mps);
        let turn = self.path_turn_rps(x);
        [a, u[1].clamp(-turn_max - turn, turn_max - turn)]
    }

    /// κν at state `x`: the yaw rate of following Π at its speed, which the
    /// vehicle's yaw rate ω + κν adds to ω (the heading's rate against Π)
    /// [rad/s].
    pub(crate) fn path_turn_rps(&self, x: State) -> f64 {
        self.road
            .path
            .curvature(x[S].clamp(0.0, self.road.length()))
            * x[V].max(0.0)
    }

    /// The potential the planner sees at step `j` at (s, d): the static
    /// field (Eqs. 3–5) plus k_o times the TVAPF (Eq. 7), without the speed
    /// and comfort terms, which depend on the motion, not the place. `r`
    /// is [`Problem::step_road`] at s or a nearby arc length (it changes
    /// slowly along s), so many points can share it.
    pub fn potential(&self, r: &StepRoad, j: usize, s: f64, d: f64) -> f64 {
        self.field.at(d, &r.edges, r.d_keep).value + self.config.k_o * self.tvapf.total(j, s, d)
    }

    /// The terminal set of Eq. (17) seen from the iterate's final state.
    pub fn terminal_set(&self, x_n: &State) -> TerminalSet {
        let n = self.steps();
        let r = self.step_road(n, x_n[S]);
        let lane_half = 0.5
            * self
                .road
                .cross_section(x_n[S].clamp(0.0, self.road.length()))
                .lane_at(r.d_home)
                .map_or(4.0, |l| l.width());
        let mut s_limit = self.drivable_end_m - self.ego.front_m;
        for a in &self.tvapf.actors {
            if a.direction != Direction::Same {
                continue;
            }
            let z = &a.zones[n];
            if (z.d_o - r.d_home).abs() < lane_half && x_n[S] < z.s_c {
                // The worst-case rear of the actor, minus both clearances.
                let rear = z.s_c - z.half_s;
                s_limit = s_limit.min(rear);
            }
        }
        TerminalSet {
            d_centre: r.d_home,
            d_tol: self.config.terminal_d_tol_m,
            psi_tol: self.config.terminal_psi_tol_rad,
            v_max: self.config.terminal_speed_max_mps,
            s_limit,
        }
    }

    /// Road data along a trajectory.
    pub fn road_data(&self, t: &Trajectory) -> RoadData {
        let steps = (0..=self.steps())
            .map(|j| self.step_road(j, t.xi[j][S]))
            .collect();
        self.stops_on(t, steps)
    }

    /// Road data with `steps` (another trajectory's) and the stopping
    /// conditions of `t`: the terminal set and the worst-case window's stop,
    /// the choices that jump when `t` crosses a lane boundary.
    pub fn stops_on(&self, t: &Trajectory, steps: Vec<StepRoad>) -> RoadData {
        RoadData {
            steps,
            terminal: self.terminal_set(&t.xi[self.steps()]),
            window: self.window_stop(t),
            bumper_rows: true,
            pins: Vec::new(),
        }
    }

    /// The stopping condition where the worst-case window ends, seen from
    /// the iterate's state there.
    pub fn window_stop(&self, t: &Trajectory) -> Option<WindowStop> {
        let m = self.config.window_steps();
        if m >= self.steps() {
            return None;
        }
        let x = &t.xi[m];
        let s_limit = self
            .tvapf
            .actors
            .iter()
            .filter(|a| a.direction == Direction::Same)
            .map(|a| &a.zones[m])
            .filter(|z| (z.d_o - x[D]).abs() < z.half_d && x[S] < z.s_c)
            .map(|z| z.s_c - z.half_s)
            .fold(self.drivable_end_m - self.ego.front_m, f64::min);
        Some(WindowStop { step: m, s_limit })
    }
}

/// The effective reference speed v̄ at arc length `s` with the lane's speed
/// limit `limit_mps` (Eqs. 1–2): the desired speed, capped by the limit, the
/// vehicle's maximum and the lateral-acceleration bound on Π's curvature,
/// and also slow enough that following that curvature leaves room within
/// the yaw-rate bound (Table 1 bounds the vehicle's yaw rate ω + κν, not
/// only ω). [m/s]
pub fn reference_speed_at(
    road: &Road,
    config: &PlannerConfig,
    limits: &KinematicLimits,
    s: f64,
    limit_mps: f64,
) -> f64 {
    reference_speed(config, limits, road.path.curvature(s), limit_mps)
}

/// [`reference_speed_at`] on a curvature `kappa` [1/m] already known. [m/s]
fn reference_speed(
    config: &PlannerConfig,
    limits: &KinematicLimits,
    kappa: f64,
    limit_mps: f64,
) -> f64 {
    apf::reference_speed(
        config.desired_speed_mps,
        limit_mps.min(limits.speed_max_mps),
        kappa,
        config.lateral_accel_max_mps2,
    )
    .min(0.8 * limits.yaw_rate_max_rps / kappa.abs().max(1e-9))
}
