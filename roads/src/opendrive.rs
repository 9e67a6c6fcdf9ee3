//! OpenDRIVE import through the `xodr` crate (pinned at 0.8.0).
//!
//! xodr parses and validates the file and bakes its lanes; its raw records
//! (plan view, lane widths, lane offsets, elevation) are only reachable
//! through its `serde` feature, so each road is read back from its serde
//! form into the mirror structs below. Π is then fitted to the f64 plan
//! view ([`crate::plan_view`]), not to xodr's f32 polylines, so κ comes from
//! the analytic geometry.
//!
//! Speed limits come from xodr's baked stretches (lane `<speed>`, else
//! road-type `<speed>`, converted to m/s); where the file sets none, the
//! [`ImportOptions::default_speed_limit_mps`] holds.

use std::path::Path;

use serde::Deserialize;

use crate::lanes::{Direction, Lane, LaneKind, LaneLayout, LaneSection, SpeedLimit};
use crate::opendrive_check as check;
use crate::plan_view::{fit_plan_view, PlanGeometry};
use crate::profile::{CubicPiece, Profile};
use crate::road::{path_error, Road, RoadError, TrafficRule};

/// Choices the file leaves open.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImportOptions {
    /// Limit on lanes where the file gives none [m/s]. Default: the paper's
    /// 12.5 m/s.
    pub default_speed_limit_mps: f64,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            default_speed_limit_mps: crate::builtin::PAPER_SPEED_LIMIT_MPS,
        }
    }
}

/// Loads one road of an OpenDRIVE file: `road_id` (its `<road id>`), or the
/// first road when `None`.
pub fn load_road(
    path: &Path,
    road_id: Option<&str>,
    options: ImportOptions,
) -> Result<Road, RoadError> {
    let source = path.display().to_string();
    let xml = std::fs::read_to_string(path).map_err(|e| RoadError::Unreadable {
        source_name: source.clone(),
        message: e.to_string(),
    })?;
    load_road_str(&xml, &source, road_id, options)
}

/// Like [`load_road`], from the file's text; `source` names it in errors.
pub fn load_road_str(
    xml: &str,
    source: &str,
    road_id: Option<&str>,
    options: ImportOptions,
) -> Result<Road, RoadError> {
    let unreadable = |message: String| RoadError::Unreadable {
        source_name: source.to_string(),
        message,
    };
    // xodr's own reason loses the record at fault; ours names it.
    let fault = |road_id: Option<&str>, strict: bool| {
        check::record_fault(xml, road_id, strict).map(|(road, message)| RoadError::Invalid {
            source_name: source.to_string(),
            road,
            message,
        })
    };
    let (net, provenance) = xodr::load_str_with_provenance(xml)
        .map_err(|e| fault(road_id, true).unwrap_or_else(|| unreadable(e.to_string())))?;
    let road = match road_id {
        Some(id) => net.road_by_od_id(id).ok_or_else(|| {
            fault(road_id, true).unwrap_or_else(|| RoadError::NoSuchRoad {
                source_name: source.to_string(),
                road: id.to_string(),
                available: road_ids(&net),
            })
        })?,
        None => net
            .roads()
            .first()
            .ok_or_else(|| unreadable("the file has no usable road".into()))?,
    };
    let id = road.od_id().to_string();
    if let Some(e) = fault(Some(&id), false) {
        return Err(e);
    }
    let invalid = |message: String| RoadError::Invalid {
        source_name: source.to_string(),
        road: id.clone(),
        message,
    };
    let raw: RawRoad = serde_json::to_value(road)
        .and_then(serde_json::from_value)
        .map_err(|e| invalid(format!("unexpected xodr record layout: {e}")))?;

    let plan_view = raw.geoms;
    if plan_view.is_empty() {
        return Err(invalid("no usable <planView> geometry".into()));
    }
    let (path, fit) = fit_plan_view(&plan_view).map_err(|e| path_error(source, &id, e))?;

    let mut sections = Vec::new();
    for sec in raw.sections.iter().filter(|s| s.layer == "Permanent") {
        let lane = |g: &RawLaneGeom| -> Lane {
            let baked = sec
                .lanes
                .iter()
                .find(|(od, _)| *od == g.id)
                .and_then(|&(_, lid)| net.lane(xodr::LaneId(lid)));
            let (kind, direction) = match baked {
                Some(l) => (lane_kind(l.kind), direction(l.direction)),
                None => (LaneKind::None, Direction::Both),
            };
            let speed_limits = match baked {
                Some(l) => speed_stretches(&net, l, &sec.stations),
                None => Vec::new(),
            };
            let (width, border) = match &g.extent {
                RawExtent::Width(c) => (profile(c, sec.start), None),
                RawExtent::Border(c) => (Profile::default(), Some(profile(c, sec.start))),
            };
            Lane {
                id: g.id,
                kind,
                direction,
                width,
                outer_border: border,
                speed_limits,
            }
        };
        sections.push(LaneSection {
            s_start: sec.start,
            s_end: sec.end,
            left: sec.left.iter().map(lane).collect(),
            right: sec.right.iter().map(lane).collect(),
        });
    }
    if sections.is_empty() {
        return Err(invalid("no <laneSection>".into()));
    }
    sections.sort_by(|a, b| a.s_start.total_cmp(&b.s_start));

    let lanes = LaneLayout {
        offset: Profile::new(raw.lane_offsets.iter().map(|c| c.piece(0.0)).collect()),
        sections,
        road_speed_limits: Vec::new(),
        default_speed_limit_mps: options.default_speed_limit_mps,
    };
    let warnings = provenance
        .warnings
        .iter()
        .filter(|w| w.road_id() == id)
        .map(|w| w.to_string())
        .collect();
    Road {
        id: id.clone(),
        name: road.name().to_string(),
        source: source.to_string(),
        path,
        lanes,
        elevation: Profile::new(raw.elevations.iter().map(|c| c.piece(0.0)).collect()),
        superelevation: Profile::new(raw.superelevations.iter().map(|c| c.piece(0.0)).collect()),
        plan_view,
        fit: Some(fit),
        traffic_rule: if raw.rule == "LeftHand" {
            TrafficRule::LeftHand
        } else {
            TrafficRule::RightHand
        },
        warnings,
    }
    .validated()
}

/// The `<road id>`s of a network, comma separated.
fn road_ids(net: &xodr::RoadNetwork) -> String {
    let ids: Vec<String> = net
        .roads()
        .iter()
        .map(|r| format!("\"{}\"", r.od_id()))
        .collect();
    if ids.is_empty() {
        "no roads".into()
    } else {
        ids.join(", ")
    }
}

fn profile(cubics: &[RawCubic], section_start: f64) -> Profile {
    Profile::new(cubics.iter().map(|c| c.piece(section_start)).collect())
}

fn lane_kind(t: xodr::LaneType) -> LaneKind {
    use xodr::LaneType as T;
    match t {
        T::Driving
        | T::Bidirectional
        | T::Entry
        | T::Exit
        | T::OnRamp
        | T::OffRamp
        | T::ConnectingRamp
        | T::SlipLane => LaneKind::Driving,
        T::Bus | T::Taxi | T::Hov | T::Restricted | T::RoadWorks | T::Tram | T::Rail => {
            LaneKind::Restricted
        }
        T::Shoulder => LaneKind::Shoulder,
        T::Border | T::Curb => LaneKind::Border,
        T::Stop => LaneKind::Stop,
        T::Parking => LaneKind::Parking,
        T::Sidewalk => LaneKind::Sidewalk,
        T::Biking => LaneKind::Biking,
        T::Median => LaneKind::Median,
        T::None => LaneKind::None,
        _ => LaneKind::Other,
    }
}

fn direction(d: xodr::Direction) -> Direction {
    match d {
        xodr::Direction::Forward => Direction::Same,
        xodr::Direction::Backward => Direction::Opposite,
        _ => Direction::Both,
    }
}

/// xodr's speed stretches of one lane, from distances along the lane's
/// centreline back to road s (its centreline vertices sit at `stations`).
fn speed_stretches(
    net: &xodr::RoadNetwork,
    lane: &xodr::Lane,
    stations: &[f64],
) -> Vec<SpeedLimit> {
    let pts = lane.center.points();
    let mut arc = Vec::with_capacity(pts.len());
    let mut acc = 0.0f64;
    for (k, p) in pts.iter().enumerate() {
        if k > 0 {
            acc += f64::from(pts[k - 1].distance_to(*p));
        }
        arc.push(acc);
    }
    let to_station = |a: f32| {
        let a = f64::from(a);
        let i = arc
            .partition_point(|&x| x <= a)
            .saturating_sub(1)
            .min(arc.len().saturating_sub(2));
        if arc.len() < 2 || stations.len() != arc.len() {
            return stations.first().copied().unwrap_or(0.0);
        }
        let f = ((a - arc[i]) / (arc[i + 1] - arc[i]).max(1e-12)).clamp(0.0, 1.0);
        stations[i] + f * (stations[i + 1] - stations[i])
    };
    net.speed_limits()
        .iter()
        .filter(|a| a.lane == lane.id)
        .map(|a| SpeedLimit {
            s_start: to_station(a.from),
            s_end: to_station(a.to),
            max_mps: match a.value {
                xodr::SpeedLimit::Max(v) => f64::from(v),
                _ => f64::MAX,
            },
        })
        .collect()
}

// Mirrors of xodr 0.8.0's serde form of `Road` (fields it has and we do not
// read are ignored).

#[derive(Deserialize)]
struct RawRoad {
    rule: String,
    geoms: Vec<PlanGeometry>,
    elevations: Vec<RawCubic>,
    superelevations: Vec<RawCubic>,
    lane_offsets: Vec<RawCubic>,
    sections: Vec<RawSection>,
}

/// `a + b·ds + c·ds² + d·ds³` from `start` (section-relative for lane
/// widths, absolute for the road's profiles).
#[derive(Deserialize)]
struct RawCubic {
    start: f64,
    a: f64,
    b: f64,
    c: f64,
    d: f64,
}

impl RawCubic {
    fn piece(&self, base: f64) -> CubicPiece {
        CubicPiece {
            s_start: base + self.start,
            a: self.a,
            b: self.b,
            c: self.c,
            d: self.d,
        }
    }
}

#[derive(Deserialize)]
struct RawSection {
    layer: String,
    start: f64,
    end: f64,
    stations: Vec<f64>,
    left: Vec<RawLaneGeom>,
    right: Vec<RawLaneGeom>,
    lanes: Vec<(i32, usize)>,
}

#[derive(Deserialize)]
struct RawLaneGeom {
    id: i32,
    extent: RawExtent,
}

#[derive(Deserialize)]
enum RawExtent {
    Width(Vec<RawCubic>),
    Border(Vec<RawCubic>),
}
