//! Any number in any scenario field, finite or not, is either refused with
//! an error that names the field, or runs: never a panic. The base holds
//! every numeric field the format has (rates, scripted changes, IDM,
//! behaviours, faults, planner and NMPC overrides, nested ones too); a case
//! replaces one of them with a hostile or random value.

use std::path::PathBuf;

use proptest::prelude::*;
use sim::scenario::Scenario;

const BASE: &str = r#"
name = "fuzz"
duration_s = 2.0
sensor_range_m = 200.0
v2x_latency_s = 0.1
seed = 3

[road]
builtin = "paper"

[ego]
lane = -1
s = 100.0
speed_mps = 8.0

[[actors]]
id = "L1"
lane = -1
s = 140.0
speed_mps = 3.0
broadcasts_intent = true
idm = { time_headway_s = 1.5, min_gap_m = 2.0, accel_exponent = 4.0, desired_speed_mps = 5.0, max_accel_mps2 = 1.0, comfort_decel_mps2 = 2.0 }
[[actors.changes]]
at_time_s = 0.5
speed_mps = 4.0
accel_mps2 = 1.0
[[actors.changes]]
when_ego_within_m = 30.0
speed_mps = 2.0
accel_mps2 = -1.0

[[actors]]
id = "O1"
lane = 1
s = 400.0
speed_mps = 8.0
behaviour = { kind = "random", hold_s = [1.0, 3.0] }

[[actors]]
id = "O2"
lane = 1
s = 600.0
speed_mps = 8.0
behaviour = { kind = "out_of_bounds", strategy = "oncoming", speed_max_mps = 15.0, accel_max_mps2 = 3.0, accel_min_mps2 = -8.0 }

[rates]
physics_dt_s = 0.01
nmpc_period_s = 0.2
ltp_period_s = 1.0
record_period_s = 0.1

[faults]
ltp_fail_rate = 0.1
ltp_fail_at_s = [1.0]
ltp_late_rate = 0.1
ltp_late_by_s = 0.2
v2x_loss_rate = 0.1
v2x_extra_latency_s = 0.1
"#;

/// The base with the planner's and the NMPC's numeric settings spelt out,
/// from their defaults, so that every one of them can be hit.
fn base() -> toml::Table {
    let mut t: toml::Table = toml::from_str(BASE).unwrap();
    let numeric = |mut v: serde_json::Value| -> toml::Value {
        // TOML has no null: unset options stay unset.
        if let Some(m) = v.as_object_mut() {
            m.retain(|_, x| !x.is_null());
        }
        let text = toml::to_string(&v).unwrap();
        toml::Value::Table(toml::from_str(&text).unwrap())
    };
    let planner = serde_json::to_value(planner::PlannerConfig::default()).unwrap();
    let nmpc = serde_json::to_value(planner::nmpc::NmpcConfig::default()).unwrap();
    t.insert("planner".into(), numeric(planner));
    t.insert("nmpc".into(), numeric(nmpc));
    t
}

/// Paths to every number in `v` (indices for arrays).
fn numeric_paths(v: &toml::Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push(prefix.clone()),
        toml::Value::Table(t) => {
            for (k, v) in t {
                prefix.push(k.clone());
                numeric_paths(v, prefix, out);
                prefix.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                prefix.push(i.to_string());
                numeric_paths(v, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn slot<'a>(v: &'a mut toml::Value, path: &[String]) -> &'a mut toml::Value {
    path.iter().fold(v, |v, k| match v {
        toml::Value::Table(t) => t.get_mut(k).unwrap(),
        toml::Value::Array(a) => &mut a[k.parse::<usize>().unwrap()],
        _ => unreachable!("paths end at numbers"),
    })
}

fn hostile() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        Just(toml::Value::Float(f64::NAN)),
        Just(toml::Value::Float(f64::INFINITY)),
        Just(toml::Value::Float(f64::NEG_INFINITY)),
        Just(toml::Value::Float(0.0)),
        Just(toml::Value::Float(-0.0)),
        Just(toml::Value::Float(1e-300)),
        Just(toml::Value::Float(1e300)),
        Just(toml::Value::Float(-1e300)),
        Just(toml::Value::Integer(0)),
        Just(toml::Value::Integer(-1)),
        Just(toml::Value::Integer(i64::MAX)),
        Just(toml::Value::Integer(i64::MIN)),
        (-1e4f64..1e4).prop_map(toml::Value::Float),
        (-1000i64..1000).prop_map(toml::Value::Integer),
    ]
}

/// The scenario with the number at `path` replaced, and its parse.
fn mutated(
    base: &toml::Table,
    path: &[String],
    value: toml::Value,
) -> (String, Result<Scenario, sim::Error>) {
    let mut v = toml::Value::Table(base.clone());
    *slot(&mut v, path) = value;
    let text = toml::to_string(&v).unwrap();
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/fuzz.toml");
    let parsed = Scenario::parse(&text, &file);
    (text, parsed)
}

fn paths() -> Vec<Vec<String>> {
    let mut out = Vec::new();
    numeric_paths(&toml::Value::Table(base()), &mut Vec::new(), &mut out);
    out
}

/// The base and its numeric fields, built once; field `k` set to `value`.
fn pick(
    k: prop::sample::Index,
    value: toml::Value,
) -> (Vec<String>, String, Result<Scenario, sim::Error>) {
    static BASE: std::sync::OnceLock<(toml::Table, Vec<Vec<String>>)> = std::sync::OnceLock::new();
    let (base, paths) = BASE.get_or_init(|| (base(), paths()));
    let path = paths[k.index(paths.len())].clone();
    let (text, parsed) = mutated(base, &path, value);
    (path, text, parsed)
}

#[test]
fn the_base_runs_and_every_field_is_reachable() {
    let (_, parsed) = mutated(&base(), &["seed".into()], toml::Value::Integer(4));
    sim::closed_loop::run(&parsed.unwrap(), false).unwrap();
    let paths = paths();
    assert!(paths.len() > 80, "{} numeric fields", paths.len());
    for needle in ["physics_dt_s", "accel_mps2", "hold_s", "ltp_fail_at_s"] {
        assert!(
            paths.iter().any(|p| p.iter().any(|k| k == needle)),
            "{needle}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, failure_persistence: None, ..ProptestConfig::default() })]

    /// Parsing never panics; a refusal names a field (or the TOML's line).
    #[test]
    fn any_number_anywhere_is_parsed_or_refused(k in any::<prop::sample::Index>(), value in hostile()) {
        let (path, _, parsed) = pick(k, value);
        if let Err(e) = parsed {
            let msg = e.to_string();
            prop_assert!(msg.contains("fuzz.toml"), "{path:?}: {msg}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    /// What is accepted also runs (its first 2 s) without a panic: the run
    /// ends, or fails with an error.
    #[test]
    fn what_is_accepted_runs(k in any::<prop::sample::Index>(), value in hostile()) {
        let (path, text, parsed) = pick(k, value);
        if let Ok(mut sc) = parsed {
            sc.duration_s = sc.duration_s.min(2.0);
            // A panic fails the case (proptest catches it); an error is an
            // answer.
            if let Err(e) = sim::closed_loop::run(&sc, false) {
                prop_assert!(!e.to_string().is_empty(), "{path:?}:\n{text}");
            }
        }
    }
}

/// Found by `what_is_accepted_runs` (a random seed in CI): an LTP step of
/// 1e300 s passed the checks and the planner's bounds became NaN.
#[test]
fn a_huge_planner_step_is_refused_not_run() {
    let (_, parsed) = mutated(
        &base(),
        &["planner".into(), "dt_s".into()],
        toml::Value::Float(1e300),
    );
    let e = parsed.expect_err("refused").to_string();
    assert!(e.contains("dt_s must be at most 2 s"), "{e}");
}
