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

/// The ego's extents about its rear axle, and its wheelbase [m].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EgoShape {
    /// From the rear axle to the front bumper.
    pub front_m: f64,
    /// From the rear axle to the rear bumper.
    pub rear_m: f64,
    pub width_m: f64,
    /// From the rear axle to the front one: with the steering limit, how
    /// tightly it can turn.
    #[serde(default = "default_wheelbase")]
    pub wheelbase_m: f64,
}

fn default_wheelbase() -> f64 {
    2.7
}

impl Default for EgoShape {
    /// The shipped sedan.
    fn default() -> Self {
        Self {
            front_m: 3.65,
            rear_m: 0.85,
            width_m: 1.8,
            wheelbase_m: default_wheelbase(),
        }
    }
}

impl EgoShape {
    /// The shape of a vehicle described by its URDF.
    pub fn of(spec: &vehicles::VehicleSpec) -> Self {
        Self {
            front_m: spec.front_extent_m(),
            rear_m: spec.rear_extent_m(),
            width_m: spec.footprint.size_m[1],
            wheelbase_m: spec.wheelbase_m,
        }
    }

    /// The largest path curvature its steering allows [1/m]: a yaw rate of
    /// at most this times the speed (none at a standstill).
    pub fn curvature_max_per_m(&self, limits: &vehicles::KinematicLimits) -> f64 {
        limits.steer_max_rad.tan() / self.wheelbase_m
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
    /// Half the set's spread δs/2 [m], over which [`Zone::norm`]'s second
    /// superellipse slides.
    pub slide_m: f64,
    /// γ_s of that superellipse: Eq. (7)'s for δs = 0 [m].
    pub gamma_slide_s: f64,
    /// Whether it trims the zone's rear ([`ZoneShape::trim_rear`]).
    pub trim_rear: bool,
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

    /// The hard constraint's norm h and its gradient: the larger of
    /// [`Zone::paper_norm`] and [`Zone::swept_norm`], so the zone h < ρ is
    /// the intersection of theirs. Both contain the rectangle widened by
    /// the tracking margins (their level sets pass through its corners),
    /// so the intersection does too, and it is convex: the tangent plane of
    /// the larger norm's level set is a safe inner approximation of the
    /// outside. Eq. (7)'s alone reaches 2^{1/c} of its whole half-length
    /// beyond the set, with c = 8 4.5 % of the spread: a stopped lead that
    /// may drive off at 3 m/s spreads ~100 m over 35 s, and its zone's
    /// rear held an ego stopped 8 m behind it at the horizon's last steps,
    /// every plan infeasible, for good (sweeps/close_behind_lead.toml, 44
    /// of 144 cases). The swept one alone is up to 9 % wider across near
    /// the set's ends, and its linearisation alongside the set faces
    /// straight across (a keep-lane solve from inside a stopped lead's
    /// zone swerved to the road's edge).
    pub fn norm(&self, s: f64, d: f64, c: u32) -> Field2 {
        self.trimmed(self.paper_norm(s, d, c), s, d, c)
    }

    /// Eq. (7)'s norm `paper` at (s, d), or the swept one where the zone
    /// is trimmed and that is the larger.
    fn trimmed(&self, paper: Field2, s: f64, d: f64, c: u32) -> Field2 {
        if !self.trim_rear {
            return paper;
        }
        let swept = self.swept_norm(s, d, c);
        if paper.value >= swept.value {
            paper
        } else {
            swept
        }
    }

    /// The field whose tangent plane is the LTP's row of h ≥ ρ: Eq. (7)'s
    /// norm wherever it clears ρ by itself, else [`Zone::norm`]. Either
    /// piece's tangent plane lies below h (each is convex and at most h),
    /// so either row keeps the ego out; Eq. (7)'s, where it will do, keeps
    /// the SQP's path of the untrimmed zone, whose planes face along the
    /// lead's lane. The swept piece's tighter curve, linearised behind a
    /// lead the ego is to overtake, turned overtakes into dearer local
    /// optima (an oracle case: 149.6 → 155.5, the close-in one 259.5).
    pub fn row_norm(&self, s: f64, d: f64, c: u32, rho: f64) -> Field2 {
        let paper = self.paper_norm(s, d, c);
        if paper.value >= rho {
            paper
        } else {
            self.trimmed(paper, s, d, c)
        }
    }

    /// s less the s of the centre about which [`Zone::norm`] is
    /// homogeneous at (s, d): s_c, or the slide's rear where the swept
    /// superellipse is the larger [m].
    pub fn offset_from_centre(&self, s: f64, d: f64, c: u32) -> f64 {
        if self.trim_rear && self.swept_norm(s, d, c).value > self.paper_norm(s, d, c).value {
            self.offset_s(s)
        } else {
            s - self.s_c
        }
    }

    /// Eq. (7)'s superellipse norm h = (u^c + v^c)^{1/c}, u = (s − s_c)/γ_s,
    /// v = (d − d_o)/γ_d, and its gradient: {W_o ≤ ε} = {h ≥ ln(1/ε)^{1/c}}.
    pub fn paper_norm(&self, s: f64, d: f64, c: u32) -> Field2 {
        superellipse_norm(s - self.s_c, d - self.d_o, self.gamma_s, self.gamma_d, c)
    }

    /// The norm of the spreadless superellipse swept over the set: u from
    /// the nearest point of s_c ± δs/2 ([`Zone::offset_s`]) over
    /// γ_slide. Its level set passes through the rectangle's corners too,
    /// and reaches a fixed 2^{1/c}-fold of the spreadless half-length
    /// beyond the set. Convex: a superellipse's norm inf-convolved with a
    /// segment.
    pub fn swept_norm(&self, s: f64, d: f64, c: u32) -> Field2 {
        superellipse_norm(
            self.offset_s(s),
            d - self.d_o,
            self.gamma_slide_s,
            self.gamma_d,
            c,
        )
    }

    /// How far s lies below the rear s_c − δs/2 of the swept
    /// superellipse's slide, which runs on ahead without end (negative or
    /// zero) [m].
    pub fn offset_s(&self, s: f64) -> f64 {
        (s - self.s_c + self.slide_m).min(0.0)
    }

    /// The half-width |d − d_o| of the zone h < ρ at s [m], `None` where
    /// it does not reach s.
    pub fn half_width_at(&self, s: f64, rho: f64, c: u32) -> Option<f64> {
        let ci = c as i32;
        [
            ((s - self.s_c) / self.gamma_s).abs(),
            (self.offset_s(s) / self.gamma_slide_s).abs(),
        ]
        .into_iter()
        .take(if self.trim_rear { 2 } else { 1 })
        .map(|u| (u < rho).then(|| self.gamma_d * (rho.powi(ci) - u.powi(ci)).powf(1.0 / c as f64)))
        .try_fold(f64::INFINITY, |w, piece| Some(w.min(piece?)))
    }
}

/// The superellipse norm h = (u^c + v^c)^{1/c} of (u, v) = (a/γ_a, b/γ_b)
/// and its gradient in (a, b): convex and 1-Lipschitz in (u, v), so its
/// tangent plane is a safe, well scaled inner approximation of its
/// level set's outside.
fn superellipse_norm(a: f64, b: f64, gamma_a: f64, gamma_b: f64, c: u32) -> Field2 {
    let u = a / gamma_a;
    let v = b / gamma_b;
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
        ds: gu / gamma_a,
        dd: gv / gamma_b,
    }
}

/// Below this speed [m/s] a same-direction actor's zone is trimmed at its
/// rear ([`ZoneShape::trim_rear`]): an ego behind an actor that may be
/// stopped must itself stop behind it, and there Eq. (7)'s reach beyond
/// the set (4.5 % of its ~100 m spread) holds it for good. Behind a
/// moving actor the ego's plans end far behind the zone's rear, and Eq.
/// (7)'s zone alone keeps the SQP's paths (and its oracle agreement) as
/// they were.
pub const TRIM_BELOW_MPS: f64 = 1.0;

/// What [`Tvapf::hold_behind`] leaves between the ego and the held zone's
/// level ρ, in the superellipse norm.
const HOLD_SPARE: f64 = 1e-3;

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
    /// Whether [`Zone::norm`]'s swept superellipse trims the zone's rear:
    /// for same-direction actors, whose rear faces an ego behind them.
    pub trim_rear: bool,
    /// How far the zone is moved ahead because the ego started inside its
    /// rear ([`Tvapf::hold_behind`]; 0 otherwise) [m].
    pub rear_hold_m: f64,
}

impl ZoneShape {
    /// The zone of the set [s_min, s_max] at lateral offset `d_o`.
    pub fn zone(&self, s_min: f64, s_max: f64, d_o: f64) -> Zone {
        let slide_m = 0.5 * (s_max - s_min).abs();
        let half_s = slide_m + self.half_len_m;
        Zone {
            s_c: 0.5 * (s_min + s_max) + self.shift_m + self.rear_hold_m,
            d_o,
            half_s,
            half_d: self.half_d,
            gamma_s: 2.0 * (half_s + self.margin_s_m) / self.alpha,
            gamma_d: 2.0 * (self.half_d + self.margin_d_m) / self.alpha,
            slide_m,
            gamma_slide_s: 2.0 * (self.half_len_m + self.margin_s_m) / self.alpha,
            trim_rear: self.trim_rear,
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
                    trim_rear: a.direction == Direction::Same && a.speed_mps < TRIM_BELOW_MPS,
                    rear_hold_m: 0.0,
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

    /// Moves the zones of the stopped actors ([`ZoneShape::trim_rear`])
    /// whose rear holds an ego at (s, d) ahead, just far enough that the
    /// ego may stay where it is (h ≥ ρ at every step, with a little to
    /// spare); only for an ego that stands at least the tracking margin
    /// A_e behind the actor (the rectangle's rear is σ_s = `sigma_s_m`
    /// behind contact).
    ///
    /// An ego that stopped inside such a zone (its emergency stop behind a
    /// lead that braked) has no plan: it cannot back out, and the stopped
    /// actor's rear does not move away, so every instance fell back,
    /// unverified, for as long as the actor stood
    /// (sweeps/close_behind_lead.toml c0075, c0079 and c0083, 200
    /// fallbacks each; c0075 stood 0.57 m inside the rectangle, 2.43 m
    /// behind the lead's bumper). Held, the zone keeps the ego from getting
    /// any nearer than it is. Its level ρ then passes through the ego's
    /// point, at least A_e from contact; c = 8 keeps that level flat
    /// across the footprint's width (3.5 mm nearer at its corners on the
    /// paper's road), so an ego within A_e of the held plan (Assumption 1)
    /// does not touch the actor. The audit checks the executed ego against
    /// the same held zones.
    pub fn hold_behind(&mut self, (s, d): (f64, f64), sigma_s_m: f64) {
        let (c, rho) = (self.c, self.norm_threshold);
        let target = rho + HOLD_SPARE;
        for a in self.actors.iter_mut().filter(|a| a.shape.trim_rear) {
            let contact = a.zones[1..]
                .iter()
                .map(|z| z.s_c - z.half_s + sigma_s_m)
                .fold(f64::INFINITY, f64::min);
            // The lowest h at the ego over the steps, with the zones moved
            // ahead by m (a zone ahead of the ego's centre only).
            let lowest = |m: f64| {
                a.zones[1..]
                    .iter()
                    .map(|z| Zone {
                        s_c: z.s_c + m,
                        ..*z
                    })
                    .filter(|z| s < z.s_c)
                    .map(|z| z.norm(s, d, c).value)
                    .fold(f64::INFINITY, f64::min)
            };
            // More than any ego A_e behind contact needs.
            let max_m = sigma_s_m + a.shape.half_len_m;
            if s > contact - a.shape.margin_s_m || lowest(0.0) >= rho || lowest(max_m) < target {
                continue;
            }
            // h rises with the hold at a point behind the zone's centre.
            let (mut lo, mut hi) = (0.0, max_m);
            while hi - lo > 1e-4 {
                let mid = 0.5 * (lo + hi);
                if lowest(mid) >= target {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            a.shape.rear_hold_m += hi;
            a.zones.iter_mut().for_each(|z| z.s_c += hi);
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

    /// The field of [`lead`] alone on straight 4 m lanes.
    fn lead_field(config: &PlannerConfig) -> Tvapf {
        Tvapf::new(&[lead()], &EgoShape::default(), config, &StraightLanes(4.0))
    }

    /// A stopped lead at s = 100 m, the ego behind it `depth_m` inside the
    /// rear of its rectangle, and the field held there with σ_s =
    /// `sigma_s_m`.
    fn held_behind_stopped(depth_m: f64, sigma_s_m: f64) -> (Tvapf, Tvapf, (f64, f64)) {
        let config = PlannerConfig::default();
        let stopped = Actor::new("L1", 100.0, -2.0, 0.0, Direction::Same);
        let t = Tvapf::new(
            &[stopped],
            &EgoShape::default(),
            &config,
            &StraightLanes(4.0),
        );
        let z = t.actors[0].zones[0];
        let ego = (z.s_c - z.half_s + depth_m, -2.0);
        let mut held = t.clone();
        held.hold_behind(ego, sigma_s_m);
        (t, held, ego)
    }

    /// The least h at `ego` over the steps 1..=N.
    fn lowest_norm(t: &Tvapf, (s, d): (f64, f64)) -> f64 {
        t.actors[0].zones[1..]
            .iter()
            .map(|z| z.norm(s, d, t.c).value)
            .fold(f64::INFINITY, f64::min)
    }

    /// An ego stopped inside a stopped lead's rear: the zones move ahead
    /// just enough that it may stay, and not at all for an ego outside,
    /// one nearer than A_e to contact, or behind a moving lead.
    #[test]
    fn a_stopped_lead_s_zone_is_held_ahead_of_an_ego_inside_its_rear() {
        let sigma = PlannerConfig::default().sigma_s_m;
        let (t, held, ego) = held_behind_stopped(0.57, sigma);
        assert!(t.actors[0].shape.trim_rear);
        assert!(lowest_norm(&t, ego) < t.norm_threshold);
        let m = held.actors[0].shape.rear_hold_m;
        // The rectangle's 0.57 m and the level's reach behind it on its
        // axis, 2^(1/8)·(7.5 m + A_e) − 7.5 m (and the spare, 8 mm).
        let reach = 2f64.powf(1.0 / 8.0) * (7.5 + 0.5) - 7.5;
        assert!((m - 0.57 - reach).abs() < 0.01, "{m}");
        let spare = lowest_norm(&held, ego) - held.norm_threshold;
        assert!(spare > 0.0 && spare < 2.0 * HOLD_SPARE, "{spare}");
        // Every zone moved by the same hold, as the shape builds it.
        let a = &held.actors[0];
        for (j, (z, z0)) in a.zones.iter().zip(&t.actors[0].zones).enumerate() {
            assert!((z.s_c - z0.s_c - m).abs() < 1e-12);
            assert_eq!(
                *z,
                a.shape.zone(a.planned.s_min[j], a.planned.s_max[j], z.d_o)
            );
        }
        // Already clear, or nearer than A_e to contact: nothing moves.
        let (t, held, _) = held_behind_stopped(-5.0, sigma);
        assert_eq!(held, t);
        let a_e = t.actors[0].shape.margin_s_m;
        let (t, held, _) = held_behind_stopped(sigma - a_e + 0.01, sigma);
        assert_eq!(held, t);
        // A_e from contact: held, its level on the ego's line.
        let (_, held, ego) = held_behind_stopped(sigma - a_e - 0.01, sigma);
        let m = held.actors[0].shape.rear_hold_m;
        assert!(m > sigma, "{m}");
        assert!(lowest_norm(&held, ego) >= held.norm_threshold);
        // A moving lead's zone is not held (its rear moves away).
        let config = PlannerConfig::default();
        let t = lead_field(&config);
        let z = t.actors[0].zones[0];
        let mut held = t.clone();
        held.hold_behind((z.s_c - z.half_s + 0.5, -2.0), sigma);
        assert_eq!(held, t);
    }

    #[test]
    fn zone_corners_sit_on_the_threshold() {
        let config = PlannerConfig::default();
        let t = lead_field(&config);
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
            slide_m: 6.0,
            gamma_slide_s: 10.0,
            trim_rear: true,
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

    /// The trimmed zone keeps the widened rectangle's four corners on its
    /// threshold at any spread, changes nothing alongside or ahead of the
    /// set, and reaches the same distance behind the set's rear whatever
    /// the spread; Eq. (7)'s alone (an oncoming actor's zone) reaches 4.5 %
    /// of the spread farther.
    #[test]
    fn the_trimmed_zone_reaches_a_fixed_distance_behind_the_set() {
        let config = PlannerConfig::default();
        let t = lead_field(&config);
        let (ms, md) = (config.tracking_margin_s_m, config.tracking_margin_d_m);
        let (rho, c) = (t.norm_threshold, config.c);
        // On the axis, the distance from the rectangle's rear to h = ρ.
        let reach_behind = |z: &Zone| {
            let rear = z.s_c - z.half_s;
            let (mut lo, mut hi) = (rear - 200.0, rear);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if z.norm(mid, z.d_o, c).value >= rho {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            rear - lo
        };
        // The paper's lead is too fast to be trimmed (`TRIM_BELOW_MPS`).
        let untrimmed = t.actors[0].shape;
        assert!(!untrimmed.trim_rear);
        let shape = ZoneShape {
            trim_rear: true,
            ..untrimmed
        };
        let near = reach_behind(&shape.zone(100.0, 100.0, -2.0));
        for spread in [0.0, 20.0, 100.0] {
            let z = shape.zone(100.0, 100.0 + spread, -2.0);
            for (ks, kd) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                let s = z.s_c + ks * (z.half_s + ms);
                let d = z.d_o + kd * (z.half_d + md);
                assert!(
                    (z.norm(s, d, c).value - rho).abs() < 1e-12,
                    "spread {spread}"
                );
            }
            for (s, d) in [
                (z.s_c - z.slide_m, -1.0),
                (z.s_c, 0.5),
                (z.s_c + 40.0, -2.0),
            ] {
                assert_eq!(z.norm(s, d, c), z.paper_norm(s, d, c));
            }
            assert!((reach_behind(&z) - near).abs() < 1e-6, "spread {spread}");
            let far = reach_behind(&untrimmed.zone(100.0, 100.0 + spread, -2.0));
            assert!(
                (far - near - 0.045 * spread).abs() < 0.01 * spread + 1e-6,
                "{far} {near}"
            );
        }
    }

    #[test]
    fn spread_grows_over_the_horizon() {
        let config = PlannerConfig::default();
        let t = lead_field(&config);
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
        let t = lead_field(&paper);
        assert_eq!(
            t.actors[0].zones,
            t.actors[0].shape.zones(&t.actors[0].reach, -2.0)
        );
    }
}
