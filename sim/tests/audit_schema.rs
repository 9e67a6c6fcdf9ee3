//! `audit.json` against its published JSON Schema
//! (`sim/schemas/audit.schema.json`, generated from the types with
//! schemars): the file is up to date, a real run's audit validates
//! against it (strictly: no field the schema does not name), and the
//! README's audit section names every field of the top level and of the
//! audit.
//!
//! Regenerate the file after changing the types:
//! `TVAPF_WRITE_SCHEMA=1 cargo test -p sim --test audit_schema`.

use std::path::PathBuf;

use serde_json::Value;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn published() -> PathBuf {
    repo().join("sim/schemas/audit.schema.json")
}

#[test]
fn the_published_schema_is_the_generated_one() {
    let generated = serde_json::to_string_pretty(&sim::summary::audit_schema()).unwrap() + "\n";
    if std::env::var_os("TVAPF_WRITE_SCHEMA").is_some() {
        std::fs::write(published(), &generated).unwrap();
    }
    let on_disk = std::fs::read_to_string(published()).unwrap_or_default();
    assert!(
        on_disk == generated,
        "sim/schemas/audit.schema.json is out of date: run TVAPF_WRITE_SCHEMA=1 cargo test -p sim --test audit_schema"
    );
}

/// A strict validator for the part of JSON Schema schemars writes: `$ref`
/// into `$defs`, `type`, `properties`/`required` (objects with properties
/// are closed unless `additionalProperties` says otherwise), `items`,
/// `enum`, `const`, `oneOf`/`anyOf`, integer formats and `minimum`.
fn validate(root: &Value, schema: &Value, v: &Value, at: &str, errors: &mut Vec<String>) {
    if schema == &Value::Bool(true) {
        return;
    }
    if let Some(r) = schema["$ref"].as_str() {
        let name = r.strip_prefix("#/$defs/").expect("local refs");
        return validate(root, &root["$defs"][name], v, at, errors);
    }
    for key in ["oneOf", "anyOf"] {
        if let Some(options) = schema[key].as_array() {
            let passing = options
                .iter()
                .filter(|o| {
                    let mut e = Vec::new();
                    validate(root, o, v, at, &mut e);
                    e.is_empty()
                })
                .count();
            let ok = if key == "oneOf" {
                passing == 1
            } else {
                passing >= 1
            };
            if !ok {
                errors.push(format!("{at}: {passing} of the {key} options match {v}"));
            }
        }
    }
    if let Some(values) = schema["enum"].as_array() {
        if !values.contains(v) {
            errors.push(format!("{at}: {v} not in {values:?}"));
        }
    }
    if let Some(c) = schema.get("const") {
        if c != v {
            errors.push(format!("{at}: {v} is not {c}"));
        }
    }
    if let Some(t) = schema.get("type") {
        let types: Vec<&str> = match t {
            Value::String(s) => vec![s.as_str()],
            Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
            _ => panic!("{at}: type {t}"),
        };
        let matches = |t: &str| match t {
            "null" => v.is_null(),
            "boolean" => v.is_boolean(),
            "string" => v.is_string(),
            "number" => v.is_number(),
            "integer" => v.is_i64() || v.is_u64(),
            "array" => v.is_array(),
            "object" => v.is_object(),
            other => panic!("{at}: unknown type {other}"),
        };
        if !types.iter().any(|t| matches(t)) {
            errors.push(format!("{at}: {v} is not {types:?}"));
            return;
        }
    }
    if let (Some(min), Some(x)) = (schema["minimum"].as_f64(), v.as_f64()) {
        if x < min {
            errors.push(format!("{at}: {x} below {min}"));
        }
    }
    if let Some(items) = schema.get("items") {
        for (i, item) in v.as_array().into_iter().flatten().enumerate() {
            validate(root, items, item, &format!("{at}[{i}]"), errors);
        }
    }
    let Some(obj) = v.as_object() else { return };
    let props = schema["properties"].as_object();
    for r in schema["required"].as_array().into_iter().flatten() {
        let r = r.as_str().unwrap();
        if !obj.contains_key(r) {
            errors.push(format!("{at}: missing {r}"));
        }
    }
    for (k, val) in obj {
        let path = format!("{at}/{k}");
        match (
            props.and_then(|p| p.get(k)),
            schema.get("additionalProperties"),
        ) {
            (Some(s), _) => validate(root, s, val, &path, errors),
            (None, Some(extra)) if extra != &Value::Bool(false) => {
                validate(root, extra, val, &path, errors)
            }
            (None, _) if props.is_some() => {
                errors.push(format!("{path}: not in the schema"));
            }
            (None, _) => {}
        }
    }
}

fn errors_of(v: &Value) -> Vec<String> {
    let schema = sim::summary::audit_schema();
    let mut errors = Vec::new();
    validate(&schema, &schema, v, "", &mut errors);
    errors
}

/// A real run's audit, with events (fig3_overtake shortened).
fn a_run() -> Value {
    let mut sc =
        sim::scenario::Scenario::load(&repo().join("scenarios/fig3_overtake.toml")).unwrap();
    sc.duration_s = 12.0;
    serde_json::to_value(sim::closed_loop::run(&sc, false).unwrap()).unwrap()
}

#[test]
fn a_runs_audit_validates_and_a_broken_one_does_not() {
    let good = a_run();
    let errors = errors_of(&good);
    assert!(errors.is_empty(), "{errors:#?}");
    assert_eq!(good["tool"], "tvapf");
    assert!(good["scenario_file"]
        .as_str()
        .unwrap()
        .ends_with("fig3_overtake.toml"));
    assert!(good["planner_config"]["dt_s"].is_number());
    let checks = good["audit"]["checks"].as_array().unwrap();
    assert!(checks.len() >= 10 && checks.iter().all(|c| c["pass"] == true));
    // The validator is not a rubber stamp.
    let mut bad = good.clone();
    bad["met"][0] = serde_json::json!(["O1", 3.0]);
    bad["audit"]["comfort"]["max_abs_accel_lat_mps2"] = 0.3.into();
    bad["audit"]["checks"][0]["group"] = "style".into();
    bad["audit"].as_object_mut().unwrap().remove("safe");
    let errors = errors_of(&bad);
    for expected in [
        "/met[0]: [\"O1\",3.0] is not [\"object\"]",
        "/audit/comfort/max_abs_accel_lat_mps2: not in the schema",
        "/audit/checks[0]/group",
        "/audit: missing safe",
    ] {
        assert!(
            errors.iter().any(|e| e.starts_with(expected)),
            "{expected}: {errors:#?}"
        );
    }
}

#[test]
fn the_readme_names_every_field_of_the_audit() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let start = readme
        .find("### The audit (`audit.json`)")
        .expect("an audit section");
    let section = &readme[start..];
    let section = &section[..section[4..].find("\n### ").map_or(section.len(), |e| e + 4)];
    let schema = sim::summary::audit_schema();
    let mut missing = Vec::new();
    let fields = |v: &Value| -> Vec<String> {
        v["properties"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect()
    };
    let mut names = fields(&schema);
    for def in ["Audit", "Check", "Metrics", "Comfort"] {
        names.extend(fields(&schema["$defs"][def]));
    }
    for name in names {
        if !section.contains(&format!("`{name}`")) {
            missing.push(name);
        }
    }
    assert!(
        missing.is_empty(),
        "the README's audit section does not name {missing:?}"
    );
}
