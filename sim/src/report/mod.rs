//! `DIR/report.html`: one self-contained page (inline SVG, no scripts, no
//! network) rebuilt from the recording alone: the audit verdict and its
//! figures, the maneuver timeline, and the paper's plots: the speed
//! profile (Fig. 5A), the g-g diagram (Fig. 5B), the control inputs
//! (Fig. 5C), the road from above with the driven path and every
//! instance's plan (Fig. 4), and TVAPF snapshots over the horizon with the
//! potential field at chosen instances (Fig. 3).

pub(crate) mod plots;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plots::{MapPlot, Rect, Series, BLUE_, GREEN_, GREY, ORANGE, PALETTE, RED_};
use serde_json::Value as Json;

use crate::error::Error;
use crate::record::read::{self, Msg, Recording, Stamped};
use crate::record::{topics, MCAP_FILE};

/// The report's file name in a run's directory.
pub const REPORT_FILE: &str = "report.html";
/// At most this many Fig. 3 snapshots.
const MAX_SNAPSHOTS: usize = 4;

/// Reads `dir/run.mcap` and writes `dir/report.html` (through a temporary
/// file, so a failure leaves no half-written report). Refuses a file that
/// is not a tvapf run's recording, or one without an outcome, rather than
/// report "nothing found" of a run that never ended; an interrupted or
/// failed run's report says it covers only the simulated part.
pub fn write(dir: &Path) -> Result<PathBuf, Error> {
    let mcap = dir.join(MCAP_FILE);
    let bytes = std::fs::read(&mcap).map_err(|e| unreadable(&mcap, e))?;
    crate::record::integrity::check(&bytes).map_err(|e| Error::recording(&mcap, e))?;
    check_recording(&mcap, &read::metadata(&mcap, &bytes)?)?;
    // The report needs no transforms, and of the scene only the first
    // message, which carries the road.
    let rec = Recording::decode_selected(&mcap, &bytes, |topic, k| {
        topic != topics::TF && (topic != topics::SCENE || k == 0)
    })?;
    let html = render(&rec).map_err(|e| Error::recording(&mcap, e))?;
    let target = dir.join(REPORT_FILE);
    crate::run_dir::write_atomic(&target, html.as_bytes())?;
    Ok(target)
}

/// A missing recording beside its `.part` is a run that did not finish.
fn unreadable(mcap: &Path, e: std::io::Error) -> Error {
    let part = crate::run_dir::part_path(mcap);
    if e.kind() == std::io::ErrorKind::NotFound && part.exists() {
        return Error::recording(
            mcap,
            format!(
                "missing; {} is the recording of a run that is still running or was killed (the next run into this folder removes it)",
                part.display()
            ),
        );
    }
    Error::io(mcap, e)
}

/// Whether `meta` is a tvapf run's, with its outcome (every run that
/// ended, even by an error or a signal, writes one).
fn check_recording(path: &Path, meta: &read::Metadata) -> Result<(), Error> {
    let tool = meta.get("tvapf").and_then(|m| m.get("tool"));
    if tool.map(String::as_str) != Some("tvapf") {
        return Err(Error::recording(
            path,
            "not a tvapf recording (no `tvapf` metadata with tool = tvapf)",
        ));
    }
    if !meta
        .get("outcome")
        .is_some_and(|m| m.contains_key("status"))
    {
        return Err(Error::recording(
            path,
            "recording has no outcome: the run crashed or is still running",
        ));
    }
    Ok(())
}

/// A figure that could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("plotting: {0}")]
pub struct PlotError(pub String);

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn series(msgs: &[Stamped], f: impl Fn(&Msg) -> f64) -> Vec<(f64, f64)> {
    msgs.iter().map(|m| (m.t_s, f(&m.msg))).collect()
}

/// First-order low-pass with time constant `tau` [s], as the audit filters
/// measured accelerations.
fn filtered(points: &[(f64, f64)], tau: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(points.len());
    let mut y = None;
    let mut last_t = 0.0;
    for &(t, v) in points {
        let next = match y {
            None => v,
            Some(prev) => {
                let a = ((t - last_t) / tau).min(1.0);
                prev + (v - prev) * a
            }
        };
        y = Some(next);
        last_t = t;
        out.push((t, next));
    }
    out
}

/// The run's limits: Table 1's from the audit, the lateral comfort bound
/// from the planner config.
struct Limits {
    accel: f64,
    jerk: f64,
    yaw_rate: f64,
    steer: f64,
    lateral: f64,
}

fn limits(audit: Option<&Json>, config: Option<&Json>) -> Limits {
    let l = audit.and_then(|a| a.pointer("/audit/comfort/limits"));
    let get = |v: Option<&Json>, k: &str, d: f64| {
        v.and_then(|v| v.get(k)).and_then(Json::as_f64).unwrap_or(d)
    };
    Limits {
        accel: get(l, "accel_max_mps2", 0.9),
        jerk: get(l, "jerk_max_mps3", 0.9),
        yaw_rate: get(l, "yaw_rate_max_rps", 4.44f64.to_radians()),
        steer: get(l, "steer_max_rad", 24.5f64.to_radians()),
        lateral: get(config, "lateral_accel_max_mps2", 1.0),
    }
}

/// The whole page.
pub fn render(rec: &Recording) -> Result<String, PlotError> {
    page(rec).map_err(PlotError)
}

fn page(rec: &Recording) -> Result<String, String> {
    let audit: Option<Json> = rec
        .attachments
        .get("audit.json")
        .and_then(|b| serde_json::from_slice(b).ok());
    let meta = rec.metadata.get("tvapf").cloned().unwrap_or_default();
    let outcome = rec.metadata.get("outcome").cloned().unwrap_or_default();
    let config: Option<Json> = meta
        .get("planner_config")
        .and_then(|c| serde_json::from_str(c).ok());
    let lim = limits(audit.as_ref(), config.as_ref());
    let horizon_s = config
        .as_ref()
        .map(|c| c["dt_s"].as_f64().unwrap_or(0.5) * c["steps"].as_f64().unwrap_or(70.0))
        .unwrap_or(35.0);
    let ego = rec.topic(topics::EGO);
    let instances = rec.topic(topics::INSTANCE);

    let mut h = String::new();
    header(&mut h, &meta, &outcome);
    if let Some(a) = &audit {
        audit_table(&mut h, a);
    }
    timeline(&mut h, instances);
    events(&mut h, rec);

    fig5(&mut h, ego, &lim)?;
    // Fig. 4.
    let svg = top_view(rec, instances)?;
    figure(&mut h, "fig4", &svg, "The road from above: lane borders, the ego's driven path, the actors' paths (each in its colour), and the plan of every LTP instance (thin, dashed) with the ego's position at each instance (dots, labelled by time where there is room). The lateral axis is stretched; the next figure is at true scale.");
    if let Some(t) = audit
        .as_ref()
        .and_then(|a| a.pointer("/audit/collisions/min_clearance_t_s"))
        .and_then(Json::as_f64)
    {
        let svg = true_scale_view(rec, t)?;
        if !svg.is_empty() {
            figure(&mut h, "fig4b", &svg, &format!("At true scale around the ego at t = {t:.1} s, its closest approach to an actor: the footprints (the boxes the audit checks with Parry) of the ego (blue) and every actor, the driven paths and the lane borders."));
        }
    }
    fig3(&mut h, rec, instances, horizon_s)?;
    view_figure(&mut h, instances)?;
    let _ = write!(h, "</body></html>");
    Ok(h)
}

/// The page's head, the verdict and its failures, and the run's facts.
fn header(
    h: &mut String,
    meta: &std::collections::BTreeMap<String, String>,
    outcome: &std::collections::BTreeMap<String, String>,
) {
    let name = meta.get("scenario").cloned().unwrap_or_default();
    let status = outcome.get("status").cloned().unwrap_or("unknown".into());
    let _ = write!(
        *h,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>tvapf report: {}</title><style>{}</style></head><body>",
        esc(&name),
        CSS
    );
    let _ = write!(
        *h,
        "<h1>tvapf run: {}</h1><p class=\"verdict {}\">{}</p>",
        esc(&name),
        if status == "pass" { "pass" } else { "fail" },
        esc(&status.to_uppercase())
    );
    if status != "pass" && status != "fail" {
        let _ = write!(
            *h,
            "<p class=\"incomplete\">Incomplete: the run ended early ({}) at t = {} s; the figures and findings below cover only the simulated part.</p>",
            esc(&status),
            esc(outcome.get("simulated_s").map_or("?", |s| s))
        );
    }
    let failures = outcome.get("failures").cloned().unwrap_or_default();
    if !failures.is_empty() {
        let _ = write!(*h, "<ul class=\"failures\">");
        for f in failures.split("; ") {
            let _ = write!(*h, "<li>{}</li>", esc(f));
        }
        let _ = write!(*h, "</ul>");
    }
    let _ = write!(
        *h,
        "<p class=\"meta\">scenario file {} · tvapf {} · {} s simulated</p>",
        esc(meta.get("scenario_file").map_or("", |s| s)),
        esc(meta.get("version").map_or("", |s| s)),
        esc(outcome.get("simulated_s").map_or("?", |s| s))
    );
}

/// Figs. 5A–C: speed, g-g diagram and control inputs.
fn fig5(h: &mut String, ego: &[Stamped], lim: &Limits) -> Result<(), String> {
    let size = (900, 340);
    // Fig. 5A.
    let speed = series(ego, |m| m.num("speed_mps"));
    let svg = plots::lines(
        "Speed profile (Fig. 5A)",
        "t [s]",
        "speed [m/s]",
        &[
            Series::new("speed", speed, BLUE_),
            Series::new(
                "reference v̄",
                series(ego, |m| m.num("ref_speed_mps")),
                GREEN_,
            )
            .dashed(),
            Series::new(
                "speed limit",
                series(ego, |m| m.num("speed_limit_mps")),
                RED_,
            )
            .dashed(),
        ],
        size,
    )?;
    figure(h, "fig5a", &svg, "The ego's speed with the effective reference speed v̄ (Eqs. 1–2) and the lane's speed limit.");
    // Fig. 5B.
    let along = filtered(&series(ego, |m| m.num("accel_long_mps2")), 0.2);
    let alat = filtered(&series(ego, |m| m.num("accel_lat_mps2")), 0.2);
    let settled = |t: f64| t > 1.0;
    let gg: Vec<(f64, f64)> = along
        .iter()
        .zip(&alat)
        .filter(|(a, _)| settled(a.0))
        .map(|(a, l)| (l.1, a.1))
        .collect();
    let svg = plots::gg(&gg, lim.accel, lim.lateral, (520, 480))?;
    figure(h, "fig5b", &svg, "Measured accelerations of the plant's centre of mass (first-order filter, 0.2 s, as the audit) against Table 1's longitudinal limit and the planner's lateral comfort bound.");
    // Fig. 5C.
    let band = |pts: &[(f64, f64)], l: f64| -> Vec<Series> {
        let (t0, t1) = plots::range(pts.iter().map(|p| p.0), 0.0);
        vec![
            Series::new("limit", vec![(t0, l), (t1, l)], RED_).dashed(),
            Series::new("", vec![(t0, -l), (t1, -l)], RED_).dashed(),
        ]
    };
    let acc = series(ego, |m| m.num("accel_cmd_mps2"));
    let jerk = series(ego, |m| m.num("jerk_cmd_mps3"));
    let yaw: Vec<_> = series(ego, |m| m.num("yaw_rate_rps").to_degrees());
    let steer: Vec<_> = series(ego, |m| m.num("steer_rad").to_degrees());
    // A limit far beyond the signal would flatten it: scale to the data
    // and name the limit in the title instead.
    let panel = |title: &str, y: &str, pts: Vec<(f64, f64)>, l: f64, c| {
        let peak = pts.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
        let mut s = vec![Series::new(title, pts.clone(), c)];
        let title = if l > 3.0 * peak && peak > 0.0 {
            format!(
                "{title} (limit ±{l:.1} {}, off scale)",
                y.trim_matches(['[', ']'])
            )
        } else {
            s.extend(band(&pts, l));
            title.to_string()
        };
        (title, y.to_string(), s)
    };
    let svg = plots::stacked(
        "t [s]",
        &[
            panel("acceleration command", "[m/s²]", acc, lim.accel, BLUE_),
            panel("jerk of the command", "[m/s³]", jerk, lim.jerk, ORANGE),
            panel(
                "yaw rate (measured)",
                "[°/s]",
                yaw,
                lim.yaw_rate.to_degrees(),
                GREEN_,
            ),
            panel(
                "steering angle (measured)",
                "[°]",
                steer,
                lim.steer.to_degrees(),
                plots::PURPLE,
            ),
        ],
        (900, 880),
    )?;
    figure(h, "fig5c", &svg, "Control inputs (Fig. 5C): the NMPC's acceleration command and its rate, and the plant's yaw rate and steering angle, against Table 1.");
    Ok(())
}

/// Fig. 3: the TVAPF snapshots at the instances where the decision
/// changed, each with the potential field around the ego.
fn fig3(
    h: &mut String,
    rec: &Recording,
    instances: &[Stamped],
    horizon_s: f64,
) -> Result<(), String> {
    let _ = write!(*h, "<h2>TVAPF snapshots (Fig. 3)</h2>");
    let colours = actor_colours(rec);
    let chosen = snapshot_instances(instances);
    let grids: Vec<Option<GridData>> = chosen
        .iter()
        .map(|i| grid_at(rec, i).map(|g| g.coarsened(2)))
        .collect();
    // One colour scale for every field of the report.
    let (lo, hi) = grids
        .iter()
        .flatten()
        .flat_map(|g| g.values.iter().copied().filter(|v| v.is_finite()))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let scale = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    for (k, (inst, grid)) in chosen.into_iter().zip(&grids).enumerate() {
        let svg = snapshot(inst, &colours)?;
        let caption = format!(
            "t = {:.1} s, decision {} ({}): each actor's safety zone (Eq. 7, in the actor's colour) as predicted at prediction times τ = {} s of the {:.0} s horizon, with the plan (light blue) and the ego's planned position at that τ (blue dot).",
            inst.t_s,
            inst.msg.text("maneuver"),
            inst.msg.text("winner"),
            SNAPSHOT_TAUS_S.map(|t| format!("{t:.0}")).join(", "),
            horizon_s
        );
        figure(h, &format!("fig3-{k}"), &svg, &caption);
        if let Some(g) = grid {
            let svg = plots::heat(&g.heat(inst, scale), (900, 300))?;
            figure(h, &format!("field-{k}"), &svg, "The potential the planner sees at this instance (static field plus k_o·TVAPF at step 0, log₁₀(1 + W)), on the grid recorded on /planner/potential_field (20 m behind to 200 m ahead), with the plan over it. Every field of this report shares one colour scale.");
        }
    }
    Ok(())
}

const CSS: &str = "body{font-family:sans-serif;max-width:960px;margin:2em auto;color:#222}\
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em}\
.verdict{font-size:1.4em;font-weight:bold;padding:.3em .6em;display:inline-block;border-radius:4px}\
.pass{background:#d4f4d4;color:#125c12}.fail{background:#f8d7d7;color:#8a1111}\
.incomplete{background:#fff3cd;color:#664d03;padding:.4em .6em;border-radius:4px}\
.meta{color:#666;font-size:.9em}table{border-collapse:collapse;margin:.5em 0;font-size:.9em}\
td,th{border:1px solid #ccc;padding:.2em .5em;text-align:left}th{background:#f2f2f2}\
figure{margin:1em 0}figcaption{font-size:.85em;color:#444;max-width:900px}";

/// How far ahead of the ego each lane was seen at each instance, and the
/// phantoms standing where the view ended (`sim::perception`,
/// `planner::phantoms`).
fn view_figure(h: &mut String, instances: &[Stamped]) -> Result<(), String> {
    let mut lanes: BTreeMap<i64, Vec<(f64, f64)>> = BTreeMap::new();
    let mut phantoms = 0;
    for i in instances {
        let ego_s = i.msg.num("ego_s_m");
        for v in i.msg.msgs("visible") {
            let lane = v.num("lane_id") as i64;
            lanes
                .entry(lane)
                .or_default()
                .push((i.t_s, v.num("s_to_m") - ego_s));
        }
        phantoms += i.msg.texts("phantoms").count();
    }
    if lanes.is_empty() {
        return Ok(());
    }
    let series: Vec<Series> = lanes
        .into_iter()
        .enumerate()
        .map(|(k, (lane, pts))| {
            Series::new(&format!("lane {lane}"), pts, PALETTE[k % PALETTE.len()])
        })
        .collect();
    let svg = plots::lines(
        "The visible region: how far ahead each lane was seen",
        "t [s]",
        "view ahead of the ego [m]",
        &series,
        (900, 300),
    )?;
    let caption = format!(
        "At each LTP instance, the end of the ego's view of each lane ahead of its rear axle: the sensor's range, the road's end, a curve or crest, or another vehicle's body. {phantoms} phantom actors stood where the view of a lane ended (none when phantoms are off)."
    );
    figure(h, "view", &svg, &caption);
    Ok(())
}

fn figure(h: &mut String, id: &str, svg: &str, caption: &str) {
    let _ = write!(
        h,
        "<figure id=\"{id}\">{svg}<figcaption>{}</figcaption></figure>",
        esc(caption)
    );
}

fn audit_table(h: &mut String, s: &Json) {
    let a = &s["audit"];
    let f = |p: &str| a.pointer(p).and_then(Json::as_f64).unwrap_or(f64::NAN);
    let n = |p: &str| a.pointer(p).and_then(Json::as_u64).unwrap_or(0);
    let len = |p: &str| a.pointer(p).and_then(Json::as_array).map_or(0, Vec::len);
    let rows = [
        ("collisions", format!("{} contact steps; minimum clearance {:.2} m to {} at {:.1} s", n("/collisions/contacts"), f("/collisions/min_clearance_m"), a.pointer("/collisions/min_clearance_actor").and_then(Json::as_str).unwrap_or("-"), f("/collisions/min_clearance_t_s"))),
        ("reachable-set soundness", format!("{} checks, {} violations", n("/soundness/checks"), len("/soundness/violations"))),
        ("plan safety", format!("max plan violation {:.2e}; {} zone checks, {} entries; {} fallbacks ({} verified)", f("/plan_safety/max_plan_violation"), n("/plan_safety/zone_checks"), len("/plan_safety/zone_entries"), n("/plan_safety/fallbacks"), n("/plan_safety/fallbacks_verified"))),
        ("road", format!("min edge margin {:.2} m, {} departure steps", f("/road/min_edge_margin_m"), n("/road/departure_steps"))),
        ("comfort and limits", format!("|a_long| {:.2} m/s², |a_lat| {:.2} m/s² (0.2 s-filtered), |jerk| {:.2} m/s³, |yaw rate| {:.2} °/s, |δ| {:.1}°, max speed {:.2} m/s", f("/comfort/max_abs_accel_long_filtered_mps2"), f("/comfort/max_abs_accel_lat_filtered_mps2"), f("/comfort/max_abs_jerk_mps3"), f("/comfort/max_abs_yaw_rate_rps").to_degrees(), f("/comfort/max_abs_steer_rad").to_degrees(), f("/comfort/max_speed_mps"))),
        ("tracking", format!("lateral error max {:.3} m, rms {:.3} m", f("/tracking/max_lateral_error_m"), f("/tracking/rms_lateral_error_m"))),
        ("LTP", format!("{} instances, {} not converged, {} fallbacks, {} with the pass closed; median {:.1} ms, max {:.1} ms; {} QPs, {} handed to Clarabel", n("/solvers/ltp_instances"), n("/solvers/ltp_not_converged"), n("/solvers/ltp_fallbacks"), n("/solvers/ltp_passes_closed"), 1e3 * f("/solvers/ltp_median_s"), 1e3 * f("/solvers/ltp_max_s"), n("/solvers/ltp_qp_solves"), n("/solvers/ltp_qp_fallbacks"))),
        ("NMPC", format!("{} steps, {} fallbacks, {} QPs to Clarabel; median {:.2} ms, max {:.2} ms", n("/solvers/nmpc_steps"), n("/solvers/nmpc_fallbacks"), n("/solvers/nmpc_to_clarabel"), 1e3 * f("/solvers/nmpc_median_s"), 1e3 * f("/solvers/nmpc_max_s"))),
        ("overtake", format!("left the lane at {}, back at {}; passed {}", s["left_lane_s"].as_f64().map_or("-".into(), |t| format!("{t:.1} s")), s["returned_s"].as_f64().map_or("-".into(), |t| format!("{t:.1} s")), s["passed"].as_array().map_or(String::new(), |p| p.iter().filter_map(Json::as_str).collect::<Vec<_>>().join(", ")))),
        ("time", format!("{:.1} s simulated in {:.2} s wall ({:.0}× real time)", f("/sim_time_s"), f("/wall_time_s"), f("/real_time_factor"))),
    ];
    let commonroad = commonroad_row(s);
    let _ = write!(h, "<h2>Audit</h2><table>");
    for (k, v) in rows.into_iter().chain(commonroad) {
        let _ = write!(h, "<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(&v));
    }
    let _ = write!(h, "</table>");
}

/// A CommonRoad run's solution: its id, the goal, the costs, and how far
/// the exported trajectory lies from the driven one.
fn commonroad_row(s: &Json) -> Option<(&'static str, String)> {
    let c = s.get("commonroad")?;
    let goal = c["goal_reached"]["t_s"]
        .as_f64()
        .map_or("goal not reached".to_string(), |t| {
            format!("goal reached at {t:.1} s")
        });
    let costs: Vec<String> = c["costs"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|k| {
            format!(
                "{} {:.1}",
                k["name"].as_str().unwrap_or("?"),
                k["total"].as_f64().unwrap_or(f64::NAN)
            )
        })
        .collect();
    Some((
        "CommonRoad",
        format!(
            "{}: {goal}; {}; {} (KS trajectory within {:.3} m of the driven one)",
            c["benchmark_id"].as_str().unwrap_or("?"),
            costs.join(", "),
            c["solution_file"].as_str().unwrap_or("?"),
            c["max_position_dev_m"].as_f64().unwrap_or(f64::NAN)
        ),
    ))
}

fn timeline(h: &mut String, instances: &[Stamped]) {
    let _ = write!(h, "<h2>LTP instances</h2><table><tr><th>t [s]</th><th>decision</th><th>winner</th><th>status</th><th>lane change in [s]</th><th>cost</th><th>solve [ms]</th><th>known actors</th></tr>");
    for i in instances {
        let m = &i.msg;
        let _ = write!(
            h,
            "<tr><td>{:.1}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1}</td><td>{:.1}</td><td>{}</td></tr>",
            i.t_s,
            esc(m.text("maneuver")),
            esc(m.text("winner")),
            esc(m.text("status")),
            match m.num("lane_change_in_s") {
                x if x < 0.0 => "-".to_string(),
                x => format!("{x:.1}"),
            },
            m.num("cost"),
            1e3 * m.num("solve_time_s"),
            esc(&m.texts("known").collect::<Vec<_>>().join(", "))
        );
    }
    let _ = write!(h, "</table>");
}

fn events(h: &mut String, rec: &Recording) {
    let ev = rec.topic(topics::EVENTS);
    let _ = write!(h, "<h2>Audit events</h2>");
    if ev.is_empty() {
        let _ = write!(h, "<p>None: no collision, soundness violation, zone entry, fallback, limit breach or road departure was found.</p>");
        return;
    }
    let _ = write!(
        h,
        "<table><tr><th>t [s]</th><th>kind</th><th>message</th></tr>"
    );
    for e in ev.iter().take(200) {
        let _ = write!(
            h,
            "<tr><td>{:.2}</td><td>{}</td><td>{}</td></tr>",
            e.t_s,
            esc(e.msg.text("name")),
            esc(e.msg.text("message"))
        );
    }
    if ev.len() > 200 {
        let _ = write!(
            h,
            "<tr><td colspan=\"3\">… {} more in /audit/events</td></tr>",
            ev.len() - 200
        );
    }
    let _ = write!(h, "</table>");
}

/// The road from above (Fig. 4).
fn top_view(rec: &Recording, instances: &[Stamped]) -> Result<String, String> {
    let ego = rec.topic(topics::EGO);
    let ego_xy: Vec<(f64, f64)> = ego
        .iter()
        .map(|m| (m.msg.num("x_m"), m.msg.num("y_m")))
        .collect();
    let mut series_v = vec![Series::new("ego", ego_xy.clone(), BLUE_)];
    let mut all: Vec<(f64, f64)> = ego_xy.clone();
    let mut labels = Vec::new();
    let mut time_labels = Vec::new();
    let mut dots = Vec::new();
    for (id, c) in &actor_colours(rec) {
        let (id, c) = (id.as_str(), *c);
        let msgs = rec.topic(&topics::actor(id));
        let xy: Vec<_> = msgs
            .iter()
            .map(|m| (m.msg.num("x_m"), m.msg.num("y_m")))
            .collect();
        all.extend(xy.iter().copied());
        for i in instances {
            if let Some(m) = nearest(msgs, i.t_s) {
                let p = (m.msg.num("x_m"), m.msg.num("y_m"));
                dots.push((p, c));
            }
        }
        series_v.push(Series::new(id, xy, c));
    }
    for i in instances {
        let plan: Vec<(f64, f64)> = i
            .msg
            .msgs("plan")
            .map(|p| (p.num("x_m"), p.num("y_m")))
            .filter(|p| p.0.is_finite())
            .collect();
        series_v.push(Series::new("", plan, GREY).dashed());
        if let Some(m) = nearest(ego, i.t_s) {
            let p = (m.msg.num("x_m"), m.msg.num("y_m"));
            dots.push((p, BLUE_));
            time_labels.push((p, format!("{:.0}s", i.t_s)));
        }
    }
    let xr = plots::range(all.iter().map(|p| p.0), 0.03);
    labels.extend(spaced(time_labels, xr, 820.0));
    let road = rec.road_lines();
    // The lateral range: the road near the driven part, at least 10 m.
    let near: Vec<f64> = road
        .iter()
        .flatten()
        .filter(|p| p[0] >= xr.0 && p[0] <= xr.1)
        .map(|p| p[1])
        .chain(all.iter().map(|p| p.1))
        .collect();
    let mut yr = plots::range(near.into_iter(), 0.1);
    if yr.1 - yr.0 < 10.0 {
        let c = 0.5 * (yr.0 + yr.1);
        yr = (c - 5.0, c + 5.0);
    }
    series_v.extend(goal_series(rec));
    let p = MapPlot {
        title: "The road from above, the driven paths and the plans (Fig. 4)",
        x_desc: "x [m]",
        y_desc: "y [m]",
        x_range: xr,
        y_range: yr,
        background: road
            .into_iter()
            .map(|l| l.into_iter().map(|p| (p[0], p[1])).collect())
            .collect(),
        rects: Vec::new(),
        polygons: Vec::new(),
        series: series_v,
        dots,
        labels,
    };
    plots::map(&p, (900, 380))
}

/// A CommonRoad run's goal region, one green outline per shape (the first
/// labelled).
fn goal_series(rec: &Recording) -> Vec<Series> {
    rec.goal_lines()
        .into_iter()
        .enumerate()
        .map(|(k, l)| {
            let label = if k == 0 { "goal region" } else { "" };
            Series::new(label, l.into_iter().map(|p| (p[0], p[1])).collect(), GREEN_)
        })
        .collect()
}

/// The footprint rectangle of a `/ego/state` or `/actors/<id>/state`
/// message, in the world frame [m].
fn footprint(m: &Msg) -> Vec<(f64, f64)> {
    let (cx, cy, yaw) = (m.num("centre_x_m"), m.num("centre_y_m"), m.num("yaw_rad"));
    let (hl, hw) = (0.5 * m.num("length_m"), 0.5 * m.num("width_m"));
    let (c, s) = (yaw.cos(), yaw.sin());
    [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
        .into_iter()
        .map(|(u, v)| (cx + c * u - s * v, cy + s * u + c * v))
        .collect()
}

/// The road around the ego at `t_s` at true scale, with every vehicle's
/// footprint (Fig. 4's detail).
fn true_scale_view(rec: &Recording, t_s: f64) -> Result<String, String> {
    let size = (900, 330);
    let ego = rec.topic(topics::EGO);
    let Some(e) = nearest(ego, t_s) else {
        return Err("no ego state".into());
    };
    if e.msg.num("length_m") <= 0.0 {
        // A recording from before the footprints were recorded.
        return Ok(String::new());
    }
    let (cx, cy) = (e.msg.num("centre_x_m"), e.msg.num("centre_y_m"));
    // Equal scales: the plot area is about 830 × 250 px.
    let half_x = 45.0;
    let half_y = half_x * 250.0 / 830.0;
    let xr = (cx - half_x, cx + half_x);
    let yr = (cy - half_y, cy + half_y);
    let inside = |p: &(f64, f64)| p.0 >= xr.0 && p.0 <= xr.1;
    let path = |msgs: &[Stamped]| -> Vec<(f64, f64)> {
        msgs.iter()
            .map(|m| (m.msg.num("x_m"), m.msg.num("y_m")))
            .filter(inside)
            .collect()
    };
    let mut series = vec![Series::new("ego", path(ego), BLUE_)];
    let mut polygons = vec![(footprint(&e.msg), BLUE_)];
    let mut labels = vec![((cx, cy + 1.2), "ego".to_string())];
    for (id, c) in &actor_colours(rec) {
        let (id, c) = (id.as_str(), *c);
        let msgs = rec.topic(&topics::actor(id));
        series.push(Series::new(id, path(msgs), c));
        if let Some(a) = nearest(msgs, t_s).filter(|a| (a.t_s - e.t_s).abs() < 0.06) {
            let (ax, ay) = (a.msg.num("centre_x_m"), a.msg.num("centre_y_m"));
            if inside(&(ax, ay)) {
                polygons.push((footprint(&a.msg), c));
                labels.push(((ax, ay + 1.2), id.to_string()));
            }
        }
    }
    series.extend(goal_series(rec));
    let p = MapPlot {
        title: &format!("At true scale, t = {:.1} s", e.t_s),
        x_desc: "x [m]",
        y_desc: "y [m]",
        x_range: xr,
        y_range: yr,
        background: rec
            .road_lines()
            .into_iter()
            .map(|l| l.into_iter().map(|p| (p[0], p[1])).collect())
            .collect(),
        rects: Vec::new(),
        polygons,
        series,
        dots: Vec::new(),
        labels,
    };
    plots::map(&p, size)
}

/// The labels that keep 40 px apart along x on a plot `width_px` wide
/// over `x_range` (earlier labels win), so time labels do not overlap.
fn spaced(
    labels: Vec<((f64, f64), String)>,
    x_range: (f64, f64),
    width_px: f64,
) -> Vec<((f64, f64), String)> {
    let px_per_m = width_px / (x_range.1 - x_range.0).max(1e-9);
    let mut kept: Vec<((f64, f64), String)> = Vec::new();
    for l in labels {
        if kept
            .iter()
            .all(|k| ((k.0 .0 - l.0 .0) * px_per_m).abs() >= 40.0)
        {
            kept.push(l);
        }
    }
    kept
}

fn nearest(msgs: &[Stamped], t: f64) -> Option<&Stamped> {
    let k = msgs.partition_point(|m| m.t_s < t);
    [k.checked_sub(1), Some(k)]
        .into_iter()
        .flatten()
        .filter_map(|k| msgs.get(k))
        .min_by(|a, b| (a.t_s - t).abs().total_cmp(&(b.t_s - t).abs()))
}

/// The instances where the decision changed (the first with actors known
/// included), at most [`MAX_SNAPSHOTS`].
fn snapshot_instances(instances: &[Stamped]) -> Vec<&Stamped> {
    let mut out: Vec<&Stamped> = Vec::new();
    let mut last = "";
    for i in instances {
        let m = i.msg.text("maneuver");
        let has_actors = i.msg.texts("known").next().is_some();
        if has_actors && (m != last || out.is_empty()) {
            out.push(i);
        }
        last = m;
    }
    if out.is_empty() {
        out.extend(instances.first());
    }
    out.truncate(MAX_SNAPSHOTS);
    out
}

/// Prediction times of a Fig. 3 snapshot's panels [s].
const SNAPSHOT_TAUS_S: [f64; 4] = [0.0, 5.0, 10.0, 20.0];

/// Each actor's colour, the same in every figure (the ego is blue), by
/// id in the recording's order.
fn actor_colours(rec: &Recording) -> BTreeMap<String, plots::RGBColor> {
    rec.actor_ids()
        .into_iter()
        .enumerate()
        .map(|(k, id)| (id, plots::ACTOR_COLOURS[k % plots::ACTOR_COLOURS.len()]))
        .collect()
}

fn colour_of(colours: &BTreeMap<String, plots::RGBColor>, id: &str) -> plots::RGBColor {
    colours.get(id).copied().unwrap_or(GREY)
}

/// One Fig. 3 snapshot in Frenet coordinates: as the paper draws it, the
/// zones of every known actor at a few prediction times, each panel with
/// the plan's position at that time, on one shared s-range that holds
/// every zone drawn.
fn snapshot(inst: &Stamped, colours: &BTreeMap<String, plots::RGBColor>) -> Result<String, String> {
    let m = &inst.msg;
    let t0 = inst.t_s;
    let plan: Vec<&Msg> = m.msgs("plan").collect();
    let at_tau = |tau: f64| {
        plan.iter()
            .min_by(|a, b| {
                (a.num("t_s") - t0 - tau)
                    .abs()
                    .total_cmp(&(b.num("t_s") - t0 - tau).abs())
            })
            .map(|p| (p.num("s_m"), p.num("d_m")))
    };
    let zones_at = |tau: f64| {
        m.msgs("zones")
            .filter(move |z| (z.num("t_s") - t0 - tau).abs() < 1e-6)
    };
    let mut s_values: Vec<f64> = Vec::new();
    for tau in SNAPSHOT_TAUS_S {
        for z in zones_at(tau) {
            s_values.extend([z.num("s_lo_m"), z.num("s_hi_m")]);
        }
        s_values.extend(at_tau(tau).map(|p| p.0));
    }
    let xr = plots::range(s_values.into_iter(), 0.04);
    let borders: Vec<f64> = m.nums("lane_borders_d_m").collect();
    let yr = if borders.is_empty() {
        (-6.0, 6.0)
    } else {
        plots::range(borders.iter().copied(), 0.15)
    };
    let titles: Vec<String> = SNAPSHOT_TAUS_S
        .iter()
        .map(|tau| format!("τ = {tau:.0} s (t = {:.1} s)", t0 + tau))
        .collect();
    let plan_line: Vec<(f64, f64)> = plan.iter().map(|p| (p.num("s_m"), p.num("d_m"))).collect();
    let panels: Vec<MapPlot> = SNAPSHOT_TAUS_S
        .iter()
        .zip(&titles)
        .map(|(&tau, title)| {
            let mut rects = Vec::new();
            let mut labels = Vec::new();
            for z in zones_at(tau) {
                let actor = z.text("actor");
                rects.push(Rect {
                    x: (z.num("s_lo_m"), z.num("s_hi_m")),
                    y: (z.num("d_lo_m"), z.num("d_hi_m")),
                    color: colour_of(colours, actor),
                    alpha: 0.25,
                    outline: true,
                });
                labels.push(((z.num("s_lo_m"), z.num("d_hi_m")), actor.to_string()));
            }
            let ego = at_tau(tau);
            if let Some(p) = ego {
                labels.push((p, "ego".into()));
            }
            MapPlot {
                title,
                x_desc: "s [m]",
                y_desc: "d [m]",
                x_range: xr,
                y_range: yr,
                background: borders
                    .iter()
                    .map(|&d| vec![(xr.0, d), (xr.1, d)])
                    .collect(),
                rects,
                polygons: Vec::new(),
                series: vec![Series::new("", plan_line.clone(), plots::LIGHT_BLUE)],
                dots: ego.into_iter().map(|p| (p, BLUE_)).collect(),
                labels,
            }
        })
        .collect();
    plots::maps(&panels, 2, (900, 520))
}

/// A `/planner/potential_field` grid, decoded.
struct GridData {
    x0: f64,
    y0: f64,
    cell: (f64, f64),
    cols: usize,
    values: Vec<f64>,
}

impl GridData {
    /// Averages `k` × `k` cells into one (NaN cells left out), so the
    /// report's SVG stays small.
    fn coarsened(&self, k: usize) -> GridData {
        let rows = self.values.len() / self.cols.max(1);
        let (cols, rows_out) = (self.cols.div_ceil(k), rows.div_ceil(k));
        let mut values = Vec::with_capacity(cols * rows_out);
        for r in 0..rows_out {
            for c in 0..cols {
                let (mut sum, mut n) = (0.0, 0);
                for rr in r * k..((r + 1) * k).min(rows) {
                    for cc in c * k..((c + 1) * k).min(self.cols) {
                        let v = self.values[rr * self.cols + cc];
                        if v.is_finite() {
                            sum += v;
                            n += 1;
                        }
                    }
                }
                values.push(if n > 0 { sum / n as f64 } else { f64::NAN });
            }
        }
        GridData {
            x0: self.x0,
            y0: self.y0,
            cell: (self.cell.0 * k as f64, self.cell.1 * k as f64),
            cols,
            values,
        }
    }

    /// The heat map of this grid on the colour scale `(lo, hi)`.
    fn heat<'a>(&'a self, inst: &Stamped, (lo, hi): (f64, f64)) -> plots::Heat<'a> {
        let s0 = inst.msg.num("ego_s_m");
        let x1 = self.x0 + self.cols as f64 * self.cell.0;
        // The plan drawn in the grid's frame: straight-road approximation
        // (s − s_ego ahead, d across), exact on straight roads.
        let plan = inst
            .msg
            .msgs("plan")
            .map(|p| (p.num("s_m") - s0, p.num("d_m")))
            .filter(|p| p.0 >= self.x0 && p.0 <= x1)
            .collect();
        plots::Heat {
            title: "Potential field at the instance (log₁₀(1 + W))",
            x0: self.x0,
            y0: self.y0,
            cell: self.cell,
            cols: self.cols,
            values: &self.values,
            lo,
            hi,
            scale_title: "log₁₀(1 + W)",
            overlay: vec![Series::new("plan", plan, RED_)],
        }
    }
}

fn grid_at(rec: &Recording, inst: &Stamped) -> Option<GridData> {
    let g = rec
        .topic(topics::FIELD)
        .iter()
        .find(|g| (g.t_s - inst.t_s).abs() < 1e-6)?;
    let m = &g.msg;
    let cols = m.num("column_count") as usize;
    let stride = m.num("cell_stride") as usize;
    let field = m
        .msgs("fields")
        .find(|f| f.text("name") == "log10_1p_potential")?;
    let offset = field.num("offset") as usize;
    let data = m.bytes("data");
    if cols == 0 || stride < offset + 4 {
        return None;
    }
    let values = data
        .chunks_exact(stride)
        .map(|c| f32::from_le_bytes(c[offset..offset + 4].try_into().expect("4 bytes")) as f64)
        .collect();
    let cell = m
        .msg("cell_size")
        .map_or((1.0, 1.0), |c| (c.num("x"), c.num("y")));
    // The grid's corner in the frame at the ego's foot point on Π, as the
    // recorder lays it out.
    Some(GridData {
        x0: -crate::record::FIELD_BEHIND_M,
        y0: inst.msg.num("paved_right_d_m") - crate::record::FIELD_SIDE_MARGIN_M,
        cell,
        cols,
        values,
    })
}
