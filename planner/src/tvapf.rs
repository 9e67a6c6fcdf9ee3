//! The Time-Varying APF (Section 3.3): for each actor and each step j of
//! the horizon, the uncertain prediction vector Δ_i = [δs, s_o] (Eq. 6)
//! from its reachable set (Eqs. 8–10), and the field W_o (Eq. 7) around
//! the safety zone it implies.
//!
//! The safety zone at step j is the set of ego reference points (rear-axle
//! centre) whose footprint could touch the actor there, plus clearances:
//! longitudinally s ∈ [s_min − l_o/2 − f, s_max + l_o/2 + r] widened by σ_s,
//! with f and r the ego's extents ahead of and behind its rear axle;
//! laterally |d − d_o| ≤ l_W/2 + w_e/2 + σ_d, with l_W the actor's lane
//! width (the paper's lateral occupancy). With half-sizes H_s, H_d the
//! field is
//!
//!   W_o = exp(−(u^c + v^c)),  u = (s − s_c)/γ_s,  v = (d − d_o)/γ_d,
//!   γ_s = H_s·2/α,  γ_d = H_d·2/α,  α = 2·(ln(n_o/ε_o)/2)^{1/c},
//!
//! i.e. γ_s = (δs + σ)/α_s in the paper's form with σ the whole margin.
//! The boundary condition fixing α: the level set W_o = ε_o/n_o passes
//! through the four corners of the zone's rectangle, so the hard
//! constraint W_o ≤ ε_o/n_o for every actor keeps the ego out of every
//! rectangle and implies O(j) = Σ_i W_o,i ≤ ε_o (Eqs. 14–15).

use serde::{Deserialize, Serialize};

use crate::config::PlannerConfig;
use crate::reachable::{
    envelope_band, windowed_rear, ActorLimits, Direction, ReachableSet, SpeedBounds, Straight,
    Stretch, V2xIntent,
};

/// What the APF block knows about one actor at planning time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actor {
    pub id: String,
    /// Arc length of the actor's centre [m].
    pub s: f64,
    /// Lateral offset of its centre [m].
    pub d: f64,
    /// Speed along its direction of travel [m/s].
    pub speed_mps: f64,
    /// Measured acceleration [m/s²] (informative; the envelope covers it).
    #[serde(default)]
    pub accel_mps2: f64,
    /// Travel relative to Π: "same" or "opposite".
    pub direction: Direction,
    /// [m]
    #[serde(default = "default_length")]
    pub length_m: f64,
    /// [m]
    #[serde(default = "default_width")]
    pub width_m: f64,
    /// Class limits of its speed and acceleration.
    #[serde(default)]
    pub limits: ActorLimits,
    /// A received intent, when V2X is on for this actor.
    #[serde(default)]
    pub intent: Option<V2xIntent>,
    /// The speed band its earlier sets were planned against [m/s]: the
    /// no-V2X envelope is intersected with it, so successive sets nest
    /// (see [`crate::committed`]).
    #[serde(default)]
    pub band_mps: Option<[f64; 2]>,
    /// A vehicle that may be hidden where the ego's view ends
    /// (`phantoms.rs`), not a detected one.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub phantom: bool,
}

impl Actor {
    /// An actor of the default size (the shipped sedan's) with Table 1
    /// limits and no V2X intent.
    pub fn new(id: &str, s: f64, d: f64, speed_mps: f64, direction: Direction) -> Self {
        Self {
            id: id.to_string(),
            s,
            d,
            speed_mps,
            accel_mps2: 0.0,
            direction,
            length_m: default_length(),
            width_m: default_width(),
            limits: ActorLimits::default(),
            intent: None,
            band_mps: None,
            phantom: false,
        }
    }

    /// Its no-V2X speed band: the envelope about its measured speed,
    /// within its committed band when that still holds its speed.
    /// A phantom's band is its whole speed range: a hidden car's speed
    /// is not measured (`phantoms.rs`).
    pub fn speed_band(&self, deviation_mps: f64) -> (f64, f64) {
        if self.phantom {
            return (self.limits.speed_min_mps, self.limits.speed_max_mps);
        }
        let (lo, hi) = envelope_band(self.speed_mps, deviation_mps, &self.limits);
        match self.band_mps {
            Some([blo, bhi]) if lo.max(blo) <= hi.min(bhi) => (lo.max(blo), hi.min(bhi)),
            _ => (lo, hi),
        }
    }
}

/// What the TVAPF needs of the road around an actor.
pub trait ActorRoad {
    /// Width of the actor's lane [m] (the paper's l_W).
    fn lane_width_m(&self, a: &Actor) -> f64;
    /// How the actor's lane stretches distance along Π (Eq. 8 on curves).
    fn stretch<'a>(&'a self, a: &Actor) -> Box<dyn Stretch + 'a>;
}

/// Straight lanes of one width (tests, instances on a straight Π).
pub struct StraightLanes(pub f64);

impl ActorRoad for StraightLanes {
    fn lane_width_m(&self, _a: &Actor) -> f64 {
        self.0
    }

    fn stretch<'a>(&'a self, _a: &Actor) -> Box<dyn Stretch + 'a> {
        Box::new(Straight)
    }
}

/// The largest heading of an actor to its lane that lane keeping allows
/// [rad]: its cos bounds the slowest progress along the lane.
pub const LANE_HEADING_MAX_RAD: f64 = 0.05;

/// A lane [d_lo, d_hi] of a road: ds_Π/ds_lane = cos ψ / (1 − κ d).
struct LaneStretch<'a> {
    road: &'a roads::Road,
    d: [f64; 2],
    /// Π is one straight line (κ ≡ 0): no curvature to sample.
    straight: bool,
}

impl Stretch for LaneStretch<'_> {
    fn range(&self, s_lo: f64, s_hi: f64) -> (f64, f64) {
        if self.straight {
            return (LANE_HEADING_MAX_RAD.cos(), 1.0);
        }
        // 1/(1 − κd) grows with κd: its extremes over the lane are at the
        // extremes of κ and the lane's edges.
        let (k_lo, k_hi) = self.road.path.curvature_range(s_lo, s_hi);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for kappa in [k_lo, k_hi] {
            for d in self.d {
                let f = 1.0 / (1.0 - kappa * d).max(0.1);
                lo = lo.min(f);
                hi = hi.max(f);
            }
        }
        (lo * LANE_HEADING_MAX_RAD.cos(), hi)
    }
}

impl ActorRoad for roads::Road {
    fn lane_width_m(&self, a: &Actor) -> f64 {
        self.cross_section(a.s.clamp(0.0, self.length()))
            .lane_at(a.d)
            .map_or(4.0, |l| l.width())
    }

    fn stretch<'a>(&'a self, a: &Actor) -> Box<dyn Stretch + 'a> {
        let cs = self.cross_section(a.s.clamp(0.0, self.length()));
        let d = cs
            .lane_at(a.d)
            .map_or([a.d - 2.0, a.d + 2.0], |l| [l.d_right, l.d_left]);
        let straight = matches!(
            self.plan_view.as_slice(),
            [g] if matches!(g.kind, roads::GeometryKind::Line)
        );
        Box::new(LaneStretch {
            road: self,
            d,
            straight,
        })
    }
}

fn default_length() -> f64 {
    4.5
}

fn default_width() -> f64 {
    1.8
}

/// The ego's extents about its rear axle [m].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EgoShape {
    /// From the rear axle to the front bumper.
    pub front_m: f64,
    /// From the rear axle to the rear bumper.
    pub rear_m: f64,
    pub width_m: f64,
}

impl Default for EgoShape {
    /// The shipped sedan.
    fn default() -> Self {
        Self {
            front_m: 3.65,
            rear_m: 0.85,
            width_m: 1.8,
        }
    }
}

/// The safety zone of one actor at one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Zone {
    /// Centre of the zone in s [m].
    pub s_c: f64,
    /// Lateral centre d_o [m].
    pub d_o: f64,
    /// Half-sizes of the rectangle [m].
    pub half_s: f64,
    pub half_d: f64,
    /// γ_s, γ_d of Eq. (7) [m].
    pub gamma_s: f64,
    pub gamma_d: f64,
}

/// Value and gradient of a field in (s, d).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Field2 {
    pub value: f64,
    pub ds: f64,
    pub dd: f64,
}

impl Zone {
    /// Whether the ego reference point (s, d) lies in the rectangle.
    pub fn contains(&self, s: f64, d: f64) -> bool {
        (s - self.s_c).abs() < self.half_s && (d - self.d_o).abs() < self.half_d
    }

    /// W_o of Eq. (7) and its gradient.
    pub fn field(&self, s: f64, d: f64, c: u32) -> Field2 {
        let u = (s - self.s_c) / self.gamma_s;
        let v = (d - self.d_o) / self.gamma_d;
        let ci = c as i32;
        let g = u.powi(ci) + v.powi(ci);
        let w = (-g).exp();
        Field2 {
            value: w,
            ds: -w * c as f64 * u.powi(ci - 1) / self.gamma_s,
            dd: -w * c as f64 * v.powi(ci - 1) / self.gamma_d,
        }
    }

    /// The superellipse norm h = (u^c + v^c)^{1/c} and its gradient: convex
    /// and 1-Lipschitz in (u, v), so its tangent plane is a safe, well
    /// scaled inner approximation of {W_o ≤ ε} = {h ≥ ln(1/ε)^{1/c}}.
    pub fn norm(&self, s: f64, d: f64, c: u32) -> Field2 {
        let u = (s - self.s_c) / self.gamma_s;
        let v = (d - self.d_o) / self.gamma_d;
        let m = u.abs().max(v.abs()).max(1e-300);
        let (un, vn) = (u / m, v / m);
        let ci = c as i32;
        let sum = un.powi(ci) + vn.powi(ci);
        let h = m * sum.powf(1.0 / c as f64);
        // ∂h/∂u = (u/h)^{c−1}
        let gu = (u / h).powi(ci - 1);
        let gv = (v / h).powi(ci - 1);
        Field2 {
            value: h,
            ds: gu / self.gamma_s,
            dd: gv / self.gamma_d,
        }
    }
}

/// How an actor's reachable set becomes its zones (the safety zone of the
/// module's docs): lateral half-size, the longitudinal half-size beyond
/// the set's spread, the shift from the actor's centre to the ego's rear
/// axle, and α.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ZoneShape {
    pub half_d: f64,
    pub half_len_m: f64,
    pub shift_m: f64,
    pub alpha: f64,
    /// The tracking margins A_e: γ is set by the rectangle widened by them.
    pub margin_s_m: f64,
    pub margin_d_m: f64,
}

impl ZoneShape {
    /// The zone of the set [s_min, s_max] at lateral offset `d_o`.
    pub fn zone(&self, s_min: f64, s_max: f64, d_o: f64) -> Zone {
        let half_s = 0.5 * (s_max - s_min).abs() + self.half_len_m;
        Zone {
            s_c: 0.5 * (s_min + s_max) + self.shift_m,
            d_o,
            half_s,
            half_d: self.half_d,
            gamma_s: 2.0 * (half_s + self.margin_s_m) / self.alpha,
            gamma_d: 2.0 * (self.half_d + self.margin_d_m) / self.alpha,
        }
    }

    /// The zones of every step of `reach`.
    pub fn zones(&self, reach: &ReachableSet, d_o: f64) -> Vec<Zone> {
        (0..reach.s_min.len())
            .map(|j| self.zone(reach.s_min[j], reach.s_max[j], d_o))
            .collect()
    }
}

/// One actor's prediction over the horizon: Δ_i (Eq. 6) and its zones.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActorField {
    pub id: String,
    pub direction: Direction,
    /// Whether the bounds came from a V2X intent.
    pub v2x: bool,
    /// Measured above its class's maximum speed: its measured speed is its
    /// upper bound (an actor outside its declared bounds).
    pub above_class: bool,
    /// A phantom (`phantoms.rs`): never committed.
    pub phantom: bool,
    /// The speed band of its no-V2X set [m/s].
    pub band_mps: [f64; 2],
    pub shape: ZoneShape,
    /// Its reachable set (Eqs. 8–10): the worst case, what the fallback,
    /// the commitments and the audit hold it to.
    pub reach: ReachableSet,
    /// The set the plan is held to: `reach` over the worst-case window,
    /// then, for a detected same-direction actor without V2X, the
    /// windowed rear of [`windowed_rear`]; `reach` itself otherwise.
    #[serde(skip)]
    pub planned: ReachableSet,
    /// Zones of `planned` for j = 0..=N.
    pub zones: Vec<Zone>,
}

/// The TVAPF of all actors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tvapf {
    pub actors: Vec<ActorField>,
    /// Exponent c.
    pub c: u32,
    /// Threshold on each actor's W_o: ε_o / n_o.
    pub epsilon_each: f64,
    /// The same threshold on the superellipse norm: ln(1/ε_each)^{1/c}.
    pub norm_threshold: f64,
}

impl Tvapf {
    /// Builds the fields of `actors` on `road`.
    pub fn new(
        actors: &[Actor],
        ego: &EgoShape,
        config: &PlannerConfig,
        road: &dyn ActorRoad,
    ) -> Self {
        let n = actors.len().max(1) as f64;
        let epsilon_each = config.epsilon_o / n;
        let rho = (1.0 / epsilon_each).ln();
        let alpha = 2.0 * (rho / 2.0).powf(1.0 / config.c as f64);
        let fields = actors
            .iter()
            .map(|a| {
                let (bounds, v2x) = match a.intent.as_ref().and_then(|i| {
                    SpeedBounds::from_intent(
                        i,
                        a.speed_mps,
                        config.v2x_speed_sigma_mps,
                        config.v2x_sigma_growth_mps_per_s,
                        &a.limits,
                        config.dt_s,
                        config.steps,
                    )
                }) {
                    Some(mut b) => {
                        // The same slack as the no-V2X bands'.
                        let m = config.band_margin_mps;
                        b.lo.iter_mut().for_each(|v| *v = (*v - m).max(0.0));
                        b.hi.iter_mut().for_each(|v| *v += m);
                        (b, true)
                    }
                    None => {
                        let (lo, hi) = a.speed_band(config.envelope_speed_dev_mps);
                        let m = config.band_margin_mps;
                        (
                            SpeedBounds::band(((lo - m).max(0.0), hi + m), config.steps),
                            false,
                        )
                    }
                };
                let reach = ReachableSet::propagate_along(
                    a.s,
                    a.speed_mps,
                    a.direction,
                    &bounds,
                    &a.limits,
                    config.dt_s,
                    &*road.stretch(a),
                );
                let half_d = 0.5 * road.lane_width_m(a).max(a.width_m)
                    + 0.5 * ego.width_m
                    + config.sigma_d_m;
                // The band as committed (without the margin, which would
                // otherwise widen it at every instance).
                let band_mps = if v2x {
                    [bounds.lo[0], bounds.hi[0]]
                } else {
                    let (lo, hi) = a.speed_band(config.envelope_speed_dev_mps);
                    [lo, hi]
                };
                let shape = ZoneShape {
                    half_d,
                    half_len_m: 0.5 * (a.length_m + ego.front_m + ego.rear_m) + config.sigma_s_m,
                    shift_m: 0.5 * (ego.rear_m - ego.front_m),
                    alpha,
                    margin_s_m: config.tracking_margin_s_m,
                    margin_d_m: config.tracking_margin_d_m,
                };
                let planned = if v2x || a.phantom || a.direction != Direction::Same {
                    reach.clone()
                } else {
                    let (lo, hi) = a.speed_band(config.envelope_speed_dev_mps);
                    let v = a.speed_mps.clamp(lo, hi);
                    let nominal = ReachableSet::propagate_along(
                        a.s,
                        v,
                        a.direction,
                        &SpeedBounds::band((v, v), config.steps),
                        &a.limits,
                        config.dt_s,
                        &*road.stretch(a),
                    );
                    windowed_rear(&reach, &nominal.s_min, config.window_steps())
                };
                let zones = shape.zones(&planned, a.d);
                ActorField {
                    id: a.id.clone(),
                    direction: a.direction,
                    v2x,
                    above_class: !a.phantom && a.speed_mps > a.limits.speed_max_mps + 1e-9,
                    phantom: a.phantom,
                    band_mps,
                    shape,
                    reach,
                    planned,
                    zones,
                }
            })
            .collect();
        Self {
            actors: fields,
            c: config.c,
            epsilon_each,
            norm_threshold: rho.powf(1.0 / config.c as f64),
        }
    }

    /// O(j) of Eq. (14) at (s, d).
    pub fn total(&self, j: usize, s: f64, d: f64) -> f64 {
        self.actors
            .iter()
            .map(|a| a.zones[j].field(s, d, self.c).value)
            .sum()
    }

    /// The largest violation of W_o,i ≤ ε_o/n_o at step j, in units of the
    /// superellipse norm (0 when satisfied).
    pub fn violation(&self, j: usize, s: f64, d: f64) -> f64 {
        self.actors
            .iter()
            .map(|a| (self.norm_threshold - a.zones[j].norm(s, d, self.c).value).max(0.0))
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lead() -> Actor {
        Actor::new("L1", 100.0, -2.0, 6.0, Direction::Same)
    }

    #[test]
    fn zone_corners_sit_on_the_threshold() {
        let config = PlannerConfig::default();
        let t = Tvapf::new(
            &[lead()],
            &EgoShape::default(),
            &config,
            &StraightLanes(4.0),
        );
        let z = t.actors[0].zones[0];
        // j = 0: no spread; half length = (4.5 + 4.5)/2 + 3 = 7.5 m, half
        // width = 2 + 0.9 + 0.4 = 3.3 m; centre shifted by (0.85 − 3.65)/2.
        assert!((z.half_s - 7.5).abs() < 1e-12 && (z.half_d - 3.3).abs() < 1e-12);
        assert!((z.s_c - (100.0 - 1.4)).abs() < 1e-12);
        // The threshold passes through the corners of the rectangle widened
        // by the tracking margins A_e.
        let (ms, md) = (config.tracking_margin_s_m, config.tracking_margin_d_m);
        let corner = z
            .field(z.s_c + z.half_s + ms, z.d_o + z.half_d + md, config.c)
            .value;
        assert!((corner - config.epsilon_o).abs() < 1e-12, "{corner}");
        let n = z
            .norm(z.s_c + z.half_s + ms, z.d_o - z.half_d - md, config.c)
            .value;
        assert!((n - t.norm_threshold).abs() < 1e-12);
        // An ego within A_e of the constraint stays out of the rectangle.
        assert!(t.violation(0, z.s_c + z.half_s, z.d_o + z.half_d) > 0.0);
        // Inside the rectangle the constraint is violated, beyond it not.
        assert!(t.violation(0, 100.0, -2.0) > 0.0);
        assert_eq!(t.violation(0, 100.0, 2.0), 0.0);
        assert_eq!(t.violation(0, 80.0, -2.0), 0.0);
        // Ego touching the lead's rear bumper: s + 3.65 = 100 − 2.25.
        assert!(z.contains(100.0 - 2.25 - 3.65 + 0.01, -2.0));
    }

    #[test]
    fn norm_gradient_matches_differences() {
        let z = Zone {
            s_c: 10.0,
            d_o: -2.0,
            half_s: 20.0,
            half_d: 3.0,
            gamma_s: 15.0,
            gamma_d: 2.5,
        };
        for (s, d) in [(30.0, 0.5), (-5.0, -4.0), (12.0, 1.0)] {
            let f = z.norm(s, d, 8);
            let h = 1e-6;
            let ds = (z.norm(s + h, d, 8).value - z.norm(s - h, d, 8).value) / (2.0 * h);
            let dd = (z.norm(s, d + h, 8).value - z.norm(s, d - h, 8).value) / (2.0 * h);
            assert!((f.ds - ds).abs() < 1e-6 && (f.dd - dd).abs() < 1e-6);
            let w = z.field(s, d, 8);
            let ws = (z.field(s + h, d, 8).value - z.field(s - h, d, 8).value) / (2.0 * h);
            assert!((w.ds - ws).abs() < 1e-6);
        }
    }

    #[test]
    fn spread_grows_over_the_horizon() {
        let config = PlannerConfig::default();
        let t = Tvapf::new(
            &[lead()],
            &EgoShape::default(),
            &config,
            &StraightLanes(4.0),
        );
        let a = &t.actors[0];
        assert!(!a.v2x);
        assert!(a.reach.spread(70) > a.reach.spread(10) + 50.0);
        // The zones are the worst case over the window (5 s, 10 steps);
        // beyond it the rear follows the lead's constant-speed prediction.
        let m = config.window_steps();
        assert_eq!(
            a.zones[m],
            a.shape.zone(a.reach.s_min[m], a.reach.s_max[m], -2.0)
        );
        let rear = |j: usize| a.zones[j].s_c - a.zones[j].half_s;
        assert!(rear(70) > rear(m) + 6.0 * 29.0, "{} {}", rear(70), rear(m));
        let paper = PlannerConfig {
            worst_case_window_s: 35.0,
            ..config
        };
        let t = Tvapf::new(&[lead()], &EgoShape::default(), &paper, &StraightLanes(4.0));
        assert_eq!(
            t.actors[0].zones,
            t.actors[0].shape.zones(&t.actors[0].reach, -2.0)
        );
    }
}
