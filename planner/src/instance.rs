//! Planning instances as JSON files: a road, the ego's state, the actors
//! and configuration overrides; `tvapf plan FILE` solves one.
//!
//! ```json
//! {
//!   "road": { "builtin": "paper" },            // or { "opendrive": "road.xodr", "road_id": "1" }
//!   "time_s": 0.0,
//!   "ego": { "s": 100.0, "d": -2.0, "psi": 0.0, "v": 8.33,
//!            "last_input": [0.0, 0.0],        // [α m/s², ω rad/s] applied before
//!            "urdf": "../../vehicles/urdf/sedan.urdf" },   // optional: shape and limits
//!   "actors": [ { "id": "L1", "s": 160.0, "d": -2.0, "speed_mps": 3.0,
//!                 "direction": "same", "length_m": 4.5, "width_m": 1.8,
//!                 "intent": { "age_s": 0.2, "speed_profile": [[0, 3], [10, 6]] } } ],
//!   "config": { "envelope_speed_dev_mps": 3.0 }  // any PlannerConfig field
//! }
//! ```
//! Relative paths are relative to the instance file. Unknown fields are
//! errors.

use std::path::{Path, PathBuf};

use roads::Road;
use serde::{Deserialize, Serialize};
use vehicles::KinematicLimits;

use crate::config::PlannerConfig;
use crate::ltp::{EgoInput, Plan};
use crate::tvapf::{Actor, EgoShape};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum RoadRef {
    /// A built-in road: "paper" or "paper_curved".
    Builtin(String),
    /// An OpenDRIVE file.
    #[serde(untagged)]
    OpenDrive {
        opendrive: PathBuf,
        road_id: Option<String>,
    },
    /// A CommonRoad scenario: the lanelets along its first planning
    /// problem's route (`roads::commonroad::network`).
    #[serde(untagged)]
    CommonRoad { commonroad: PathBuf },
}

impl RoadRef {
    /// The road, with relative file names resolved against `base`.
    pub fn load(&self, base: &Path) -> Result<Road, roads::RoadError> {
        match self {
            RoadRef::Builtin(n) => Road::builtin(n),
            RoadRef::OpenDrive { opendrive, road_id } => roads::load_road(
                &base.join(opendrive),
                road_id.as_deref(),
                roads::ImportOptions::default(),
            ),
            RoadRef::CommonRoad { commonroad } => {
                roads::commonroad::load_road(&base.join(commonroad))
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EgoSpec {
    /// [m]
    pub s: f64,
    /// [m]
    pub d: f64,
    /// Heading relative to Π [rad].
    #[serde(default)]
    pub psi: f64,
    /// [m/s]
    pub v: f64,
    /// [α m/s², ω rad/s] applied before this instance.
    #[serde(default)]
    pub last_input: [f64; 2],
    /// A URDF for the ego's footprint and limits (default: the shipped
    /// sedan's footprint and Table 1).
    #[serde(default)]
    pub urdf: Option<PathBuf>,
}

/// A planning instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Instance {
    pub road: RoadRef,
    #[serde(default)]
    pub time_s: f64,
    pub ego: EgoSpec,
    #[serde(default)]
    pub actors: Vec<Actor>,
    /// Overrides of [`PlannerConfig`] fields.
    #[serde(default)]
    pub config: serde_json::Map<String, serde_json::Value>,
}

/// A loaded instance, ready to plan.
pub struct Loaded {
    pub road: Road,
    pub ego: EgoInput,
    pub actors: Vec<Actor>,
    pub config: PlannerConfig,
    pub time_s: f64,
}

impl Instance {
    /// Reads and checks an instance file; errors name the file and field.
    pub fn load(path: &Path) -> Result<Loaded, String> {
        let name = path.display();
        let text = std::fs::read_to_string(path).map_err(|e| format!("{name}: {e}"))?;
        let inst: Instance = serde_json::from_str(&text).map_err(|e| format!("{name}: {e}"))?;
        let base = path.parent().unwrap_or(Path::new("."));
        inst.resolve(base).map_err(|e| format!("{name}: {e}"))
    }

    /// Resolves files relative to `base` and validates every field.
    pub fn resolve(&self, base: &Path) -> Result<Loaded, String> {
        let road = self.road.load(base).map_err(|e| format!("road: {e}"))?;
        let mut merged = serde_json::to_value(PlannerConfig::default()).expect("config serialises");
        for (k, v) in &self.config {
            merged[k] = v.clone();
        }
        let config: PlannerConfig =
            serde_json::from_value(merged).map_err(|e| format!("config: {e}"))?;
        config.validate().map_err(|e| format!("config: {e}"))?;
        let e = &self.ego;
        check_ego(e, &road)?;
        let (shape, limits, emergency_decel_mps2) = match &e.urdf {
            Some(p) => {
                let spec =
                    vehicles::load_urdf(&base.join(p)).map_err(|e| format!("ego.urdf: {e}"))?;
                (EgoShape::of(&spec), spec.limits, spec.emergency_decel_mps2)
            }
            None => (EgoShape::default(), KinematicLimits::paper(), 6.0),
        };
        for (i, a) in self.actors.iter().enumerate() {
            check_actor(i, a, &road)?;
        }
        Ok(Loaded {
            road,
            ego: EgoInput {
                state: [e.s, e.d, e.psi, e.v],
                last_input: e.last_input,
                shape,
                limits,
                emergency_decel_mps2,
            },
            actors: self.actors.clone(),
            config,
            time_s: self.time_s,
        })
    }
}

/// The fastest an instance's or a scenario's vehicle may be set to go
/// [m/s] (180 km/h): beyond it the physics step and the planner's horizon
/// are meaningless.
pub const MAX_SPEED_MPS: f64 = 50.0;

/// The ego's state: finite, on the road, at a road vehicle's speed, and a
/// previous input of a plausible size.
fn check_ego(e: &EgoSpec, road: &Road) -> Result<(), String> {
    for (field, v) in [("s", e.s), ("d", e.d), ("psi", e.psi), ("v", e.v)] {
        if !v.is_finite() {
            return Err(format!("ego.{field}: not a finite number"));
        }
    }
    if !(0.0..=road.length()).contains(&e.s) {
        return Err(format!(
            "ego.s: {} m is off the road [0, {:.1}] m",
            e.s,
            road.length()
        ));
    }
    if road.cross_section(e.s).lane_at(e.d).is_none() {
        return Err(format!("ego.d: {} m is off the road at s = {} m", e.d, e.s));
    }
    if !(0.0..=MAX_SPEED_MPS).contains(&e.v) {
        return Err(format!(
            "ego.v: must be in [0, {MAX_SPEED_MPS}] m/s, got {}",
            e.v
        ));
    }
    if e.psi.abs() > std::f64::consts::FRAC_PI_2 {
        return Err(format!("ego.psi: {} rad points against Π", e.psi));
    }
    let [alpha, omega] = e.last_input;
    if !(alpha.is_finite() && alpha.abs() <= 20.0 && omega.is_finite() && omega.abs() <= 2.0) {
        return Err(format!(
            "ego.last_input: [{alpha}, {omega}] is beyond [±20 m/s², ±2 rad/s]"
        ));
    }
    Ok(())
}

/// An actor: finite, on the road, with consistent limits and intent.
fn check_actor(i: usize, a: &Actor, road: &Road) -> Result<(), String> {
    let at = format!("actors[{i}] (\"{}\")", a.id);
    for (field, v) in [
        ("s", a.s),
        ("d", a.d),
        ("speed_mps", a.speed_mps),
        ("length_m", a.length_m),
        ("width_m", a.width_m),
    ] {
        if !v.is_finite() {
            return Err(format!("{at}.{field}: not a finite number"));
        }
    }
    if !(0.0..=MAX_SPEED_MPS).contains(&a.speed_mps) {
        return Err(format!(
            "{at}.speed_mps: must be in [0, {MAX_SPEED_MPS}] m/s (direction gives the sense)"
        ));
    }
    if a.length_m <= 0.0 || a.width_m <= 0.0 {
        return Err(format!("{at}: length_m and width_m must be positive"));
    }
    // A phantom fills its lane beyond the road's end; its centre may lie there.
    if !a.phantom && !(0.0..=road.length()).contains(&a.s) {
        return Err(format!(
            "{at}.s: {} m is off the road [0, {:.1}] m",
            a.s,
            road.length()
        ));
    }
    let cs = road.cross_section(a.s.clamp(0.0, road.length()));
    if cs.lane_at(a.d).is_none() {
        return Err(format!(
            "{at}.d: {} m is off the road at s = {} m",
            a.d, a.s
        ));
    }
    let l = &a.limits;
    let limits_ok = [
        l.speed_min_mps,
        l.speed_max_mps,
        l.accel_min_mps2,
        l.accel_max_mps2,
    ]
    .iter()
    .all(|v| v.is_finite())
        && 0.0 <= l.speed_min_mps
        && l.speed_min_mps <= l.speed_max_mps
        && l.accel_min_mps2 < 0.0
        && l.accel_max_mps2 > 0.0;
    if !limits_ok {
        return Err(format!(
            "{at}.limits: need finite 0 ≤ speed_min_mps ≤ speed_max_mps and accel_min_mps2 < 0 < accel_max_mps2, got {l:?}"
        ));
    }
    if let Some(intent) = &a.intent {
        if intent.speed_profile.is_empty()
            || intent
                .speed_profile
                .iter()
                .flatten()
                .any(|v| !v.is_finite())
            || !(intent.age_s.is_finite() && intent.age_s >= 0.0)
        {
            return Err(format!(
                "{at}.intent: needs finite [t, v] knots and a finite age_s ≥ 0"
            ));
        }
    }
    Ok(())
}

/// What `tvapf plan` prints: the plan's summary and Ξ* step by step (with
/// `--exhaustive`, also the oracle's winning guess and every candidate).
#[derive(Debug, Clone, Serialize)]
pub struct PlanOutput<'a> {
    #[serde(flatten)]
    pub plan: &'a Plan,
    /// Rows of (t [s], s [m], d [m], ψ [rad], v [m/s], α [m/s²], ω
    /// [rad/s]); the last row has no input.
    pub trajectory: Vec<[f64; 7]>,
    /// With `--exhaustive`: the oracle's winning guess and candidates.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub oracle: Option<OracleOutput<'a>>,
}

/// The exhaustive mode's part of `tvapf plan`'s output.
#[derive(Debug, Clone, Serialize)]
pub struct OracleOutput<'a> {
    /// `null` when no candidate was feasible.
    pub winning_guess: Option<crate::ltp::exhaustive::Guess>,
    pub candidates: &'a [crate::ltp::exhaustive::Candidate],
}

impl<'a> PlanOutput<'a> {
    /// The oracle's plan, its winning guess and its candidates.
    pub fn exhaustive(o: &'a crate::ltp::exhaustive::ExhaustivePlan) -> Self {
        Self {
            oracle: Some(OracleOutput {
                winning_guess: o.winning_guess,
                candidates: &o.candidates,
            }),
            ..Self::new(&o.plan)
        }
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a plan serialises")
    }

    pub fn new(plan: &'a Plan) -> Self {
        let t = &plan.trajectory;
        let trajectory =
            t.xi.iter()
                .enumerate()
                .map(|(j, x)| {
                    let u = t.lam.get(j).copied().unwrap_or([0.0, 0.0]);
                    [
                        plan.t0_s + j as f64 * plan.dt_s,
                        x[0],
                        x[1],
                        x[2],
                        x[3],
                        u[0],
                        u[1],
                    ]
                })
                .collect();
        Self {
            plan,
            trajectory,
            oracle: None,
        }
    }
}
