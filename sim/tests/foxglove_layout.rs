//! The shipped Foxglove layout (`sim/foxglove/tvapf_layout.json`) uses
//! only panel types and config keys that the panels read. The lists are
//! the panels' saved-config types in Lichtblick, the open-source twin of
//! Foxglove (lichtblick-suite/lichtblick, `packages/suite-base/src/`):
//! `panels/index.ts` (types), `ThreeDeeRender/IRenderer.ts`, `camera.ts`,
//! `settings.ts`, `renderables/colorMode.ts`, `FoxgloveGrid.ts`,
//! `Grids.ts`, `panels/Plot/utils/config.ts`,
//! `panels/StateTransitions/types.ts`, `panels/RawMessages/types.ts`,
//! `panels/Log/types.ts`, `util/layout.ts` (the title key;
//! Foxglove's is `foxglovePanelTitle`) and
//! `context/CurrentLayoutContext/actions.ts` (the top level).

use serde_json::Value;

const TITLES: [&str; 2] = ["foxglovePanelTitle", "lichtblickPanelTitle"];

fn layout() -> Value {
    let path =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("foxglove/tvapf_layout.json");
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Every key of `v` is in `allowed` (or is a title key).
fn keys_in(what: &str, v: &Value, allowed: &[&str]) {
    for k in v
        .as_object()
        .unwrap_or_else(|| panic!("{what}: not an object"))
        .keys()
    {
        assert!(
            allowed.contains(&k.as_str()) || TITLES.contains(&k.as_str()),
            "{what}: unknown key {k:?}"
        );
    }
}

fn one_of(what: &str, v: &Value, allowed: &[&str]) {
    let s = v.as_str().unwrap_or_else(|| panic!("{what}: not a string"));
    assert!(allowed.contains(&s), "{what}: {s:?} is none of {allowed:?}");
}

fn three_d(id: &str, c: &Value) {
    keys_in(
        id,
        c,
        &[
            "cameraState",
            "followMode",
            "followTf",
            "scene",
            "transforms",
            "topics",
            "layers",
            "publish",
            "imageMode",
        ],
    );
    keys_in(
        &format!("{id}.cameraState"),
        &c["cameraState"],
        &[
            "distance",
            "perspective",
            "phi",
            "thetaOffset",
            "target",
            "targetOffset",
            "targetOrientation",
            "fovy",
            "near",
            "far",
        ],
    );
    one_of(
        &format!("{id}.followMode"),
        &c["followMode"],
        &["follow-pose", "follow-position", "follow-none"],
    );
    keys_in(
        &format!("{id}.scene"),
        &c["scene"],
        &[
            "enableStats",
            "backgroundColor",
            "labelScaleFactor",
            "ignoreColladaUpAxis",
            "meshUpAxis",
            "mainLightMode",
            "directionalLightIntensity",
            "hemisphereLightIntensity",
            "syncCamera",
            "topicsVisible",
            "transforms",
        ],
    );
    for (topic, t) in c["topics"].as_object().unwrap() {
        let what = format!("{id}.topics[{topic}]");
        // BaseSettings, ColorModeSettings and the grid's own keys.
        keys_in(
            &what,
            t,
            &[
                "visible",
                "frameLocked",
                "colorMode",
                "flatColor",
                "colorField",
                "gradient",
                "colorMap",
                "explicitAlpha",
                "minValue",
                "maxValue",
            ],
        );
        assert_eq!(
            t["visible"], true,
            "{what}: a topic is drawn only when visible"
        );
        if let Some(m) = t.get("colorMode") {
            one_of(&what, m, &["flat", "gradient", "colormap", "rgba-fields"]);
        }
        if let Some(m) = t.get("colorMap") {
            one_of(&what, m, &["turbo", "rainbow"]);
        }
    }
    for (key, l) in c["layers"].as_object().unwrap() {
        let what = format!("{id}.layers[{key}]");
        keys_in(
            &what,
            l,
            &[
                "visible",
                "frameLocked",
                "instanceId",
                "layerId",
                "label",
                "order",
                "frameId",
                "size",
                "divisions",
                "lineWidth",
                "color",
                "position",
                "rotation",
            ],
        );
        assert_eq!(l["instanceId"], key.as_str(), "{what}");
        one_of(&what, &l["layerId"], &["foxglove.Grid"]);
    }
}

fn paths(id: &str, c: &Value, allowed: &[&str]) {
    for p in c["paths"].as_array().unwrap() {
        keys_in(&format!("{id}.paths"), p, allowed);
        one_of(
            &format!("{id}.paths.timestampMethod"),
            &p["timestampMethod"],
            &["receiveTime", "headerStamp"],
        );
    }
}

fn plot(id: &str, c: &Value) {
    keys_in(
        id,
        c,
        &[
            "paths",
            "minXValue",
            "maxXValue",
            "minYValue",
            "maxYValue",
            "showLegend",
            "legendDisplay",
            "showPlotValuesInLegend",
            "showXAxisLabels",
            "showYAxisLabels",
            "isSynced",
            "xAxisVal",
            "xAxisPath",
            "followingViewWidth",
            "sidebarDimension",
        ],
    );
    paths(
        id,
        c,
        &[
            "value",
            "enabled",
            "color",
            "label",
            "timestampMethod",
            "showLine",
            "lineSize",
        ],
    );
    one_of(
        &format!("{id}.legendDisplay"),
        &c["legendDisplay"],
        &["floating", "top", "left", "none"],
    );
    one_of(
        &format!("{id}.xAxisVal"),
        &c["xAxisVal"],
        &["timestamp", "index", "custom", "currentCustom"],
    );
}

fn state_transitions(id: &str, c: &Value) {
    keys_in(
        id,
        c,
        &[
            "isSynced",
            "paths",
            "xAxisMaxValue",
            "xAxisMinValue",
            "xAxisRange",
            "showPoints",
        ],
    );
    paths(
        id,
        c,
        &["color", "value", "label", "enabled", "timestampMethod"],
    );
}

fn raw_messages(id: &str, c: &Value) {
    keys_in(
        id,
        c,
        &[
            "diffEnabled",
            "diffMethod",
            "diffTopicPath",
            "expansion",
            "showFullMessageForDiff",
            "topicPath",
            "fontSize",
        ],
    );
    if let Some(e) = c.get("expansion").filter(|e| e.is_string()) {
        one_of(&format!("{id}.expansion"), e, &["all", "none"]);
    }
}

fn log(id: &str, c: &Value) {
    keys_in(
        id,
        c,
        &["searchTerms", "minLogLevel", "topicToRender", "nameFilter"],
    );
    let level = c["minLogLevel"].as_u64().unwrap();
    assert!(
        (1..=5).contains(&level),
        "{id}: minLogLevel {level} (DEBUG 1 … FATAL 5)"
    );
}

#[test]
fn every_panel_type_and_config_key_is_one_the_panels_read() {
    let l = layout();
    keys_in(
        "layout",
        &l,
        &[
            "configById",
            "layout",
            "globalVariables",
            "playbackConfig",
            "userNodes",
            "version",
        ],
    );
    let mut types = Vec::new();
    for (id, c) in l["configById"].as_object().unwrap() {
        let kind = id.split('!').next().unwrap();
        match kind {
            "3D" => three_d(id, c),
            "Plot" => plot(id, c),
            "StateTransitions" => state_transitions(id, c),
            "RawMessages" => raw_messages(id, c),
            "RosOut" => log(id, c),
            other => panic!("{id}: no panel of type {other:?}"),
        }
        // A title is written for both apps, or not at all.
        assert_eq!(c.get(TITLES[0]), c.get(TITLES[1]), "{id}: titles differ");
        types.push(kind);
    }
    assert!(types.contains(&"RosOut"), "the audit events' log panel");
}

#[test]
fn the_mosaic_places_every_panel_once() {
    fn leaves<'a>(n: &'a Value, out: &mut Vec<&'a str>) {
        match n {
            Value::String(s) => out.push(s),
            Value::Object(m) => {
                for k in m.keys() {
                    assert!(
                        ["direction", "first", "second", "splitPercentage"].contains(&k.as_str()),
                        "mosaic key {k}"
                    );
                }
                leaves(&n["first"], out);
                leaves(&n["second"], out);
            }
            _ => panic!("mosaic node {n}"),
        }
    }
    let l = layout();
    let mut placed = Vec::new();
    leaves(&l["layout"], &mut placed);
    placed.sort();
    let mut ids: Vec<&str> = l["configById"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    ids.sort();
    assert_eq!(placed, ids);
}
