//! A serialisable description of a road, as `tvapf road` prints it.

use crate::lanes::{Direction, LaneKind};
use crate::plan_view::FitReport;
use crate::road::{Road, RoundTripReport, TrafficRule};

/// Grid spacing in s of the round-trip check [m].
pub const ROUND_TRIP_S_STEP_M: f64 = 1.0;
/// Offsets across the paved width at each s in the round-trip check.
pub const ROUND_TRIP_D_SAMPLES: usize = 9;

#[derive(Debug, Clone, serde::Serialize)]
pub struct RoadSummary {
    pub source: String,
    pub road_id: String,
    pub name: String,
    pub length_m: f64,
    pub traffic_rule: TrafficRule,
    /// Lanes of the first lane section (s = 0), right to left.
    pub lanes: Vec<LaneSummary>,
    pub lane_sections: usize,
    pub driving_lanes_at_s0: usize,
    pub speed_limits: Vec<SpeedLimitSummary>,
    pub max_abs_curvature_per_m: f64,
    pub elevation_range_m: [f64; 2],
    pub frenet_round_trip: RoundTripReport,
    pub fit: Option<FitReport>,
    pub warnings: Vec<String>,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct LaneSummary {
    pub id: i32,
    /// "left" or "right" of Π.
    pub side: &'static str,
    pub kind: LaneKind,
    pub direction: Direction,
    pub width_at_s0_m: f64,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct SpeedLimitSummary {
    pub lane: i32,
    pub s_start_m: f64,
    pub s_end_m: f64,
    pub max_mps: f64,
    /// "file" when the road sets it, "default" otherwise.
    pub origin: &'static str,
}

impl RoadSummary {
    /// Describes `road`, running the round-trip check on its default grid.
    pub fn of(road: &Road) -> Self {
        let cs = road.cross_section(0.0);
        let lanes = cs
            .lanes
            .iter()
            .map(|l| LaneSummary {
                id: l.id,
                side: if l.id > 0 { "left" } else { "right" },
                kind: l.kind,
                direction: l.direction,
                width_at_s0_m: l.width(),
            })
            .collect();
        let mut speed_limits = Vec::new();
        for sec in &road.lanes.sections {
            for lane in sec
                .left
                .iter()
                .chain(&sec.right)
                .filter(|l| l.kind == LaneKind::Driving)
            {
                if lane.speed_limits.is_empty() {
                    speed_limits.push(SpeedLimitSummary {
                        lane: lane.id,
                        s_start_m: sec.s_start,
                        s_end_m: sec.s_end,
                        max_mps: road.lanes.default_speed_limit_mps,
                        origin: "default",
                    });
                }
                for l in &lane.speed_limits {
                    speed_limits.push(SpeedLimitSummary {
                        lane: lane.id,
                        s_start_m: l.s_start,
                        s_end_m: l.s_end,
                        max_mps: l.max_mps,
                        origin: "file",
                    });
                }
            }
        }
        let n = (road.length() / ROUND_TRIP_S_STEP_M).ceil().max(1.0) as usize;
        let (mut zmin, mut zmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..=n {
            let z = road.elevation.value(road.length() * k as f64 / n as f64);
            zmin = zmin.min(z);
            zmax = zmax.max(z);
        }
        Self {
            source: road.source.clone(),
            road_id: road.id.clone(),
            name: road.name.clone(),
            length_m: road.length(),
            traffic_rule: road.traffic_rule,
            driving_lanes_at_s0: cs.driving_lanes().count(),
            lanes,
            lane_sections: road.lanes.sections.len(),
            speed_limits,
            max_abs_curvature_per_m: road.path.max_abs_curvature(),
            elevation_range_m: [zmin, zmax],
            frenet_round_trip: road.frenet_round_trip(ROUND_TRIP_S_STEP_M, ROUND_TRIP_D_SAMPLES),
            fit: road.fit,
            warnings: road.warnings.clone(),
        }
    }
}
