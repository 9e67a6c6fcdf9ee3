//! Scenario files (TOML): the documented format of `scenarios/*.toml`.
//! Unknown fields, a lane that does not exist and an actor placed off the
//! road are errors that name the file, the field (and for syntax errors
//! the line).

use std::path::{Path, PathBuf};

use planner::instance::{RoadRef, MAX_SPEED_MPS};
use planner::nmpc::NmpcConfig;
use planner::reachable::Direction;
use planner::PlannerConfig;
use roads::Road;
use serde::Deserialize;

use crate::behaviour::idm::IdmParams;
use crate::behaviour::BehaviourSetup;
use crate::error::Error;
use crate::faults::FaultConfig;
use crate::scenario::{ActorSetup, EgoSetup, Rates, Scenario, SpeedChange, Trigger};

/// What is wrong with one field of a scenario file (the file is named by
/// [`Error::Scenario`]).
#[derive(Debug, Clone, PartialEq)]
struct FieldError {
    line: Option<usize>,
    field: String,
    message: String,
}

fn field_err(field: impl Into<String>, message: impl Into<String>) -> FieldError {
    FieldError {
        line: None,
        field: field.into(),
        message: message.into(),
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: String,
    duration_s: f64,
    #[serde(default = "default_range")]
    sensor_range_m: f64,
    #[serde(default = "default_latency")]
    v2x_latency_s: f64,
    road: RoadFile,
    ego: VehicleFile,
    #[serde(default)]
    actors: Vec<ActorFile>,
    #[serde(default)]
    rates: Option<RatesFile>,
    #[serde(default)]
    planner: toml::Table,
    #[serde(default)]
    nmpc: toml::Table,
    #[serde(default)]
    faults: FaultConfig,
    #[serde(default)]
    audit: crate::audit::AuditConfig,
    #[serde(default)]
    seed: u64,
}

fn default_range() -> f64 {
    200.0
}

fn default_latency() -> f64 {
    0.1
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RoadFile {
    builtin: Option<String>,
    opendrive: Option<PathBuf>,
    road_id: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct VehicleFile {
    #[serde(default)]
    urdf: Option<PathBuf>,
    lane: toml::Spanned<i32>,
    s: toml::Spanned<f64>,
    speed_mps: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ActorFile {
    id: String,
    #[serde(default)]
    urdf: Option<PathBuf>,
    lane: toml::Spanned<i32>,
    s: toml::Spanned<f64>,
    speed_mps: f64,
    #[serde(default)]
    changes: Vec<ChangeFile>,
    #[serde(default)]
    broadcasts_intent: bool,
    #[serde(default)]
    idm: IdmParams,
    #[serde(default)]
    behaviour: BehaviourSetup,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ChangeFile {
    at_time_s: Option<f64>,
    when_ego_within_m: Option<f64>,
    speed_mps: f64,
    accel_mps2: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RatesFile {
    physics_dt_s: f64,
    nmpc_period_s: f64,
    ltp_period_s: f64,
    #[serde(default = "default_record_period_s")]
    record_period_s: f64,
    #[serde(default = "yes")]
    event_replanning: bool,
}

fn yes() -> bool {
    true
}

fn default_record_period_s() -> f64 {
    Rates::default().record_period_s
}

/// The shipped sedan, the default vehicle.
pub fn default_urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../vehicles/urdf/sedan.urdf")
}

impl Scenario {
    /// Reads a scenario file: TOML, or a CommonRoad scenario (`.xml`,
    /// [`crate::commonroad`]).
    pub fn load(path: &Path) -> Result<Scenario, Error> {
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("xml"))
        {
            return crate::commonroad::load_scenario(path);
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    /// Parses scenario text read from `path` (which errors name; relative
    /// paths in it are relative to its folder).
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, Error> {
        let base = path.parent().unwrap_or(Path::new("."));
        let mut sc = parse(text, base).map_err(|e| Error::Scenario {
            path: path.to_path_buf(),
            line: e.line,
            field: e.field,
            message: e.message,
        })?;
        sc.source = Some(path.to_path_buf());
        Ok(sc)
    }
}

fn parse(text: &str, base: &Path) -> Result<Scenario, FieldError> {
    let line_of =
        |span: std::ops::Range<usize>| text[..span.start.min(text.len())].matches('\n').count() + 1;
    let f: ScenarioFile = toml::from_str(text).map_err(|e| FieldError {
        line: e.span().map(&line_of),
        field: String::new(),
        message: e.message().trim_end().to_string(),
    })?;
    let road_ref = match (&f.road.builtin, &f.road.opendrive) {
        (Some(b), None) => RoadRef::Builtin(b.clone()),
        (None, Some(p)) => RoadRef::OpenDrive {
            opendrive: base.join(p),
            road_id: f.road.road_id.clone(),
        },
        _ => {
            return Err(field_err(
                "road",
                "give exactly one of `builtin` and `opendrive`",
            ))
        }
    };
    let road =
        crate::scenario::load_road(&road_ref).map_err(|e| field_err("road", e.to_string()))?;
    check(&f)?;
    f.faults.validate().map_err(|e| field_err("faults", e))?;
    let urdf = |u: &Option<PathBuf>| u.as_ref().map_or_else(default_urdf, |p| base.join(p));
    let (ego_d, ego_direction) = lane_centre(&road, "ego", &f.ego.lane, &f.ego.s, &line_of)?;
    check_ego(&road, &f.ego, ego_direction, &line_of)?;
    let actors = f
        .actors
        .iter()
        .enumerate()
        .map(|(i, a)| actor(&road, i, a, &urdf, &line_of))
        .collect::<Result<_, _>>()?;
    check_ids(&f.actors)?;
    let rates = rates(f.rates.as_ref())?;
    let planner = overrides::<PlannerConfig>("planner", &f.planner)?;
    check_window(&planner, &rates)?;
    Ok(Scenario {
        name: f.name,
        road: road_ref,
        duration_s: f.duration_s,
        ego: EgoSetup {
            urdf: urdf(&f.ego.urdf),
            s: *f.ego.s.get_ref(),
            d: ego_d,
            speed_mps: f.ego.speed_mps,
        },
        actors,
        sensor_range_m: f.sensor_range_m,
        v2x_latency_s: f.v2x_latency_s,
        rates,
        planner,
        nmpc: overrides::<NmpcConfig>("nmpc", &f.nmpc)?,
        faults: f.faults,
        audit: f.audit,
        seed: f.seed,
        source: None,
        commonroad: None,
    })
}

/// The scalar fields of the file's top level.
fn check(f: &ScenarioFile) -> Result<(), FieldError> {
    if !(f.duration_s.is_finite() && f.duration_s > 0.0) {
        return Err(field_err(
            "duration_s",
            format!("must be positive, got {}", f.duration_s),
        ));
    }
    if !(f.v2x_latency_s.is_finite() && f.v2x_latency_s >= 0.0) {
        return Err(field_err(
            "v2x_latency_s",
            format!("must be ≥ 0, got {}", f.v2x_latency_s),
        ));
    }
    if !(f.sensor_range_m.is_finite() && f.sensor_range_m > 0.0) {
        return Err(field_err(
            "sensor_range_m",
            format!("must be positive, got {}", f.sensor_range_m),
        ));
    }
    Ok(())
}

/// Room the ego needs before the road's end at the start [m].
const EGO_ROOM_M: f64 = 10.0;

/// The ego drives toward +s in a lane of that direction, with room ahead.
fn check_ego(
    road: &Road,
    ego: &VehicleFile,
    direction: Direction,
    line_of: &dyn Fn(std::ops::Range<usize>) -> usize,
) -> Result<(), FieldError> {
    check_speed("ego.speed_mps", ego.speed_mps)?;
    if direction == Direction::Opposite {
        return Err(FieldError {
            line: Some(line_of(ego.lane.span())),
            field: "ego.lane".into(),
            message: format!(
                "lane {} carries traffic toward −s; the ego drives toward +s",
                ego.lane.get_ref()
            ),
        });
    }
    let s = *ego.s.get_ref();
    if s > road.length() - EGO_ROOM_M {
        return Err(FieldError {
            line: Some(line_of(ego.s.span())),
            field: "ego.s".into(),
            message: format!(
                "{s} m leaves less than {EGO_ROOM_M} m of the {:.1} m road ahead",
                road.length()
            ),
        });
    }
    Ok(())
}

/// Actor ids name their topics and match predictions to truth: unique.
fn check_ids(actors: &[ActorFile]) -> Result<(), FieldError> {
    for (i, a) in actors.iter().enumerate() {
        if let Some(j) = actors[..i].iter().position(|b| b.id == a.id) {
            return Err(field_err(
                format!("actors[{i}].id"),
                format!("\"{}\" is also the id of actors[{j}]", a.id),
            ));
        }
        if a.id == "ego" || a.id.starts_with(planner::phantoms::PHANTOM_PREFIX) {
            return Err(field_err(
                format!("actors[{i}].id"),
                format!("\"{}\" is reserved", a.id),
            ));
        }
    }
    Ok(())
}

fn actor(
    road: &Road,
    i: usize,
    a: &ActorFile,
    urdf: &dyn Fn(&Option<PathBuf>) -> PathBuf,
    line_of: &dyn Fn(std::ops::Range<usize>) -> usize,
) -> Result<ActorSetup, FieldError> {
    let at = format!("actors[{i}] (\"{}\")", a.id);
    let (d, direction) = lane_centre(road, &at, &a.lane, &a.s, line_of)?;
    check_speed(&format!("{at}.speed_mps"), a.speed_mps)?;
    a.idm
        .validate()
        .map_err(|e| field_err(format!("{at}.idm"), e))?;
    a.behaviour
        .validate()
        .map_err(|e| field_err(format!("{at}.behaviour"), e))?;
    let mut changes = Vec::new();
    for (k, c) in a.changes.iter().enumerate() {
        let field = |name: &str| format!("{at}.changes[{k}].{name}");
        let trigger = match (c.at_time_s, c.when_ego_within_m) {
            (Some(t), None) => {
                check_nonneg(&field("at_time_s"), t)?;
                Trigger::AtTime(t)
            }
            (None, Some(m)) => {
                check_nonneg(&field("when_ego_within_m"), m)?;
                Trigger::EgoWithin(m)
            }
            _ => {
                return Err(field_err(
                    format!("{at}.changes[{k}]"),
                    "give exactly one of `at_time_s` and `when_ego_within_m`",
                ))
            }
        };
        check_speed(&field("speed_mps"), c.speed_mps)?;
        if !(c.accel_mps2.is_finite() && c.accel_mps2 != 0.0) {
            return Err(field_err(
                field("accel_mps2"),
                format!("must be finite and non-zero, got {}", c.accel_mps2),
            ));
        }
        changes.push(SpeedChange {
            trigger,
            speed_mps: c.speed_mps,
            accel_mps2: c.accel_mps2.abs(),
        });
    }
    Ok(ActorSetup {
        id: a.id.clone(),
        urdf: urdf(&a.urdf),
        s: *a.s.get_ref(),
        d,
        direction,
        speed_mps: a.speed_mps,
        changes,
        idm: a.idm,
        behaviour: a.behaviour.clone(),
        broadcasts_intent: a.broadcasts_intent,
        footprint_m: None,
        parked: false,
    })
}

fn rates(r: Option<&RatesFile>) -> Result<Rates, FieldError> {
    let Some(r) = r else {
        return Ok(Rates::default());
    };
    // The physics step bounds the others from below; each period is
    // within the range the loop is built for.
    let dt = r.physics_dt_s;
    for (field, v, lo, hi) in [
        ("rates.physics_dt_s", dt, 1e-4, 0.05),
        ("rates.nmpc_period_s", r.nmpc_period_s, dt, 1.0),
        ("rates.ltp_period_s", r.ltp_period_s, r.nmpc_period_s, 30.0),
        ("rates.record_period_s", r.record_period_s, dt, 10.0),
    ] {
        if !(v.is_finite() && v >= lo - 1e-12 && v <= hi) {
            return Err(field_err(
                field,
                format!("must be in [{lo}, {hi}] s, got {v}"),
            ));
        }
    }
    Ok(Rates {
        physics_dt_s: r.physics_dt_s,
        nmpc_period_s: r.nmpc_period_s,
        ltp_period_s: r.ltp_period_s,
        record_period_s: r.record_period_s,
        event_replanning: r.event_replanning,
    })
}

/// The plan is held to the worst case until the next instance at least:
/// a worst-case window shorter than the LTP period would leave the plan
/// being executed unchecked against it (README "What is guaranteed").
fn check_window(planner: &PlannerConfig, rates: &Rates) -> Result<(), FieldError> {
    let window = planner.window_steps() as f64 * planner.dt_s;
    if window + 1e-9 < rates.ltp_period_s.min(planner.horizon_s()) {
        return Err(field_err(
            "planner.worst_case_window_s",
            format!(
                "must be at least rates.ltp_period_s ({} s), got {} s",
                rates.ltp_period_s, planner.worst_case_window_s
            ),
        ));
    }
    Ok(())
}

/// A config's defaults with the file's `[section]` overrides by name.
fn overrides<T>(section: &str, table: &toml::Table) -> Result<T, FieldError>
where
    T: Default + serde::Serialize + serde::de::DeserializeOwned + Validate,
{
    let mut merged = serde_json::to_value(T::default()).expect("config serialises");
    for (k, v) in table {
        merged[k] = serde_json::to_value(v)
            .map_err(|e| field_err(format!("{section}.{k}"), e.to_string()))?;
    }
    let config: T =
        serde_json::from_value(merged).map_err(|e| field_err(section, e.to_string()))?;
    config.check().map_err(|e| field_err(section, e))?;
    Ok(config)
}

/// A config section that checks its own ranges.
trait Validate {
    fn check(&self) -> Result<(), String>;
}

impl Validate for PlannerConfig {
    fn check(&self) -> Result<(), String> {
        self.validate()
    }
}

impl Validate for NmpcConfig {
    fn check(&self) -> Result<(), String> {
        self.validate()
    }
}

fn check_speed(field: &str, v: f64) -> Result<(), FieldError> {
    if v.is_finite() && (0.0..=MAX_SPEED_MPS).contains(&v) {
        Ok(())
    } else {
        Err(field_err(
            field,
            format!("must be in [0, {MAX_SPEED_MPS}] m/s, got {v}"),
        ))
    }
}

/// A non-negative, finite number.
fn check_nonneg(field: &str, v: f64) -> Result<(), FieldError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(field_err(field, format!("must be finite and ≥ 0, got {v}")))
    }
}

/// The centre and direction of lane `id` at s, or an error naming `at`
/// and the line of the offending value.
fn lane_centre(
    road: &Road,
    at: &str,
    lane: &toml::Spanned<i32>,
    s: &toml::Spanned<f64>,
    line: &dyn Fn(std::ops::Range<usize>) -> usize,
) -> Result<(f64, Direction), FieldError> {
    let (id, s_m) = (*lane.get_ref(), *s.get_ref());
    let err = |span: std::ops::Range<usize>, field: &str, message: String| FieldError {
        line: Some(line(span)),
        field: format!("{at}.{field}"),
        message,
    };
    if !(s_m.is_finite() && (0.0..=road.length()).contains(&s_m)) {
        return Err(err(
            s.span(),
            "s",
            format!("{s_m} m is off the road [0, {:.1}] m", road.length()),
        ));
    }
    let cs = road.cross_section(s_m);
    let found = cs.lane(id).ok_or_else(|| {
        let ids: Vec<String> = cs.driving_lanes().map(|l| l.id.to_string()).collect();
        err(
            lane.span(),
            "lane",
            format!(
                "no lane {id} at s = {s_m} m (driving lanes: {})",
                ids.join(", ")
            ),
        )
    })?;
    if found.kind != roads::LaneKind::Driving {
        return Err(err(
            lane.span(),
            "lane",
            format!("lane {id} is not a driving lane"),
        ));
    }
    Ok((found.centre(), found.direction))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> String {
        std::fs::read_to_string(
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper_overtake_v2x.toml"),
        )
        .unwrap()
    }

    fn base() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper_overtake_v2x.toml")
    }

    #[test]
    fn the_shipped_file_is_the_paper_scenario() {
        let s = Scenario::paper_overtake();
        assert_eq!(s.actors.len(), 3);
        assert_eq!(s.sensor_range_m, 200.0);
        assert!(
            s.actors.iter().all(|a| !a.broadcasts_intent),
            "no V2X, as in the paper"
        );
        assert_eq!(s.planner.envelope_speed_dev_mps, 4.0);
        let s = Scenario::parse(&shipped(), &base()).unwrap();
        assert_eq!(s.actors.len(), 3);
        assert_eq!(s.actors[1].direction, Direction::Opposite);
        assert_eq!((s.ego.d, s.actors[1].d), (-2.0, 2.0));
        assert_eq!(s.planner.v2x_sigma_growth_mps_per_s, 0.02);
        assert!(s.actors[0].broadcasts_intent && !s.actors[2].broadcasts_intent);
        assert_eq!(s.v2x_latency_s, 0.1);
    }

    #[test]
    fn bad_files_name_the_field() {
        let bad = |from: &str, to: &str| {
            assert!(shipped().contains(from), "{from}");
            Scenario::parse(&shipped().replacen(from, to, 1), &base())
                .expect_err(from)
                .to_string()
        };
        let text = shipped();
        let o1_lane_line = text[..text.find("lane = 1\ns = 560.0").unwrap()]
            .matches('\n')
            .count()
            + 1;
        let e = bad("sensor_range_m", "sensor_rang_m");
        assert!(e.contains("sensor_rang_m") && e.contains("line"), "{e}");
        let e = bad("lane = 1\ns = 560.0", "lane = 3\ns = 560.0");
        assert!(
            e.contains("actors[1] (\"O1\").lane")
                && e.contains("no lane 3")
                && e.contains(&format!("line {o1_lane_line}:")),
            "{e}"
        );
        let e = bad("s = 560.0", "s = 5600.0");
        assert!(
            e.contains("actors[1] (\"O1\").s") && e.contains("off the road"),
            "{e}"
        );
        let e = bad(
            "v2x_sigma_growth_mps_per_s = 0.02",
            "v2x_sigma_growth_mps_per_s = -1.0",
        );
        assert!(
            e.contains("planner") && e.contains("v2x_sigma_growth_mps_per_s"),
            "{e}"
        );
        let e = bad("builtin = \"paper\"", "builtin = \"moon\"");
        assert!(e.contains("road"), "{e}");
    }

    /// Issue 13's hostile inputs: each an error naming the field, none a
    /// panic or a run that silently never does what it says.
    #[test]
    fn hostile_values_are_errors_naming_the_field() {
        let bad = |from: &str, to: &str| {
            assert!(shipped().contains(from), "{from}");
            Scenario::parse(&shipped().replacen(from, to, 1), &base())
                .expect_err(to)
                .to_string()
        };
        let cases = [
            (
                "accel_mps2 = 0.9 }]",
                "accel_mps2 = nan }]",
                "changes[0].accel_mps2",
            ),
            (
                "accel_mps2 = 0.9 }]",
                "accel_mps2 = inf }]",
                "changes[0].accel_mps2",
            ),
            (
                "when_ego_within_m = 350.0",
                "when_ego_within_m = nan",
                "when_ego_within_m",
            ),
            ("at_time_s = 0.0", "at_time_s = inf", "at_time_s"),
            ("at_time_s = 0.0", "at_time_s = -1.0", "at_time_s"),
            ("speed_mps = 8.33", "speed_mps = 1000.0", "ego.speed_mps"),
            ("lane = -1\ns = 20.0", "lane = 1\ns = 20.0", "ego.lane"),
            ("s = 20.0", "s = 1500.0", "ego.s"),
            ("id = \"O2\"", "id = \"L1\"", "actors[2].id"),
            ("id = \"O2\"", "id = \"phantom:x\"", "actors[2].id"),
            (
                "physics_dt_s = 0.01",
                "physics_dt_s = 0.5",
                "rates.physics_dt_s",
            ),
            (
                "physics_dt_s = 0.01",
                "physics_dt_s = 1e-7",
                "rates.physics_dt_s",
            ),
        ];
        for (from, to, field) in cases {
            let e = bad(from, to);
            assert!(e.contains(field), "{to}: {e}");
        }
        let rates = |nmpc: &str| {
            let text = shipped();
            let i = text.find("[rates]").unwrap();
            let j = text[i..].find("nmpc_period_s").unwrap() + i;
            let k = text[j..].find('\n').unwrap() + j;
            format!("{}nmpc_period_s = {nmpc}{}", &text[..j], &text[k..])
        };
        for nmpc in ["0.001", "100.0"] {
            let e = Scenario::parse(&rates(nmpc), &base())
                .unwrap_err()
                .to_string();
            assert!(e.contains("rates.nmpc_period_s"), "{nmpc}: {e}");
        }
    }

    #[test]
    fn nmpc_idm_and_seed_sections() {
        let text = format!(
            "seed = 7\n{}\n[nmpc]\nsteps = 12\nq = [1.0, 1.0, 10.0, 1.0, 1.0]\n",
            shipped()
        );
        let text = text.replacen(
            "broadcasts_intent = true",
            "broadcasts_intent = true\nidm = { time_headway_s = 2.0, desired_speed_mps = 5.0 }",
            1,
        );
        let s = Scenario::parse(&text, &base()).unwrap();
        assert_eq!((s.seed, s.nmpc.steps, s.nmpc.q[2]), (7, 12, 10.0));
        assert_eq!(s.nmpc.dt_s, 0.2, "unset fields keep their defaults");
        assert_eq!(s.actors[0].idm.time_headway_s, 2.0);
        assert_eq!(s.actors[0].idm.desired_speed_mps, Some(5.0));
        let bad = Scenario::parse(&text.replace("steps = 12", "steps = 0"), &base())
            .unwrap_err()
            .to_string();
        assert!(bad.contains("nmpc") && bad.contains("steps"), "{bad}");
        let bad = Scenario::parse(&text.replace("steps = 12", "stepz = 12"), &base())
            .unwrap_err()
            .to_string();
        assert!(bad.contains("stepz"), "{bad}");
        let bad = Scenario::parse(
            &text.replace("time_headway_s = 2.0", "time_headway_s = -1.0"),
            &base(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            bad.contains("idm") && bad.contains("time_headway_s"),
            "{bad}"
        );
    }
}
