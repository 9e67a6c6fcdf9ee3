//! A CommonRoad lanelet network as one [`Road`]: the lanelets the ego
//! drives along from its planning problem's start, with the lanes beside
//! them.
//!
//! - **Route**: the lanelet under the ego's initial position, extended
//!   through its predecessors and successors. A lanelet on the route that
//!   belongs to an `<intersection>`, or forks into several successors, is
//!   an error: tvapf drives one road, without junctions.
//! - **Π**: at each lanelet of the route, the left bound of the leftmost
//!   lanelet driving the ego's way beside it (walking `adjacentLeft` with
//!   `drivingDir="same"`), so that, as in OpenDRIVE for right-hand
//!   traffic, the ego's direction lies right of Π (lanes −1, −2, …) and
//!   oncoming lanes left of it (1, 2, …). On a two-way road that is the
//!   centre line, as on the paper's road.
//! - **Lanes**: one lane section per route lanelet. Walking outwards from Π
//!   (`adjacentRight` on either side: an oncoming lanelet's right is the
//!   ego's left), each lane's outer boundary is its lanelet's right bound
//!   projected onto Π (T_cf), resampled every [`KNOT_SPACING_M`] and
//!   linearly interpolated ([`crate::Lane::outer_border`]).
//! - **Open ends**: a CommonRoad map ends where its authors stopped
//!   drawing, not where the road does. Π and the first and last
//!   cross-sections go on straight for [`OPEN_START_M`] before the route
//!   and [`OPEN_END_M`] after it, so that neither the physics world under
//!   a vehicle that starts at the map's edge nor the LTP's 35 s horizon
//!   (which would otherwise have to stop at the map's end) runs out of
//!   road. What the checker's road-boundary check sees is the map itself:
//!   a solution that leaves it fails there.
//! - **Speed limits**: 2018b's `<speedLimit>`, 2020a's sign 274 (its value
//!   in m/s); a limit holds from its lanelet on along the route, for every
//!   lane driving the ego's way. Where the file sets none:
//!   [`default_speed_limit_mps`] by lanelet type.

use crate::commonroad::document::{in_polygon, Document, Lanelet};
use crate::lanes::{Direction, Lane, LaneKind, LaneLayout, LaneSection, SpeedLimit};
use crate::path::ReferencePath;
use crate::profile::{CubicPiece, Profile};
use crate::road::{path_error, Road, RoadError};

/// Spacing of the knots of the lanes' boundary profiles along Π [m].
pub const KNOT_SPACING_M: f64 = 1.0;

/// How far the road goes on beyond the map, before and after the route
/// [m]: past a vehicle's rear at the map's edge, and the reach of the
/// LTP's 35 s horizon at 100 km/h.
pub const OPEN_START_M: f64 = 50.0;
pub const OPEN_END_M: f64 = 1000.0;
/// Spacing of Π's points on the open ends [m].
const OPEN_SPACING_M: f64 = 10.0;

/// Least spacing of the points Π is fitted through [m]: the files' 1 m
/// polylines, rounded to 0.1 mm, would otherwise put their rounding into
/// Π's curvature.
const PI_POINT_SPACING_M: f64 = 2.0;

/// Which lanelet is which lane of which section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneletLane {
    pub lanelet: i64,
    pub section: usize,
    pub lane_id: i32,
}

/// The road with where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneletRoad {
    pub road: Road,
    /// The ego's lanelets, in driving order.
    pub route: Vec<i64>,
    /// Every lanelet placed as a lane.
    pub lanes: Vec<LaneletLane>,
}

impl LaneletRoad {
    /// The lane a lanelet became, in the section holding s, if any.
    pub fn lane_of(&self, lanelet: i64, s: f64) -> Option<i32> {
        let sec = self
            .road
            .lanes
            .sections
            .iter()
            .position(|sec| s >= sec.s_start && s <= sec.s_end)?;
        self.lanes
            .iter()
            .find(|l| l.lanelet == lanelet && l.section == sec)
            .map(|l| l.lane_id)
    }
}

/// The limit where the file sets none [m/s]: German practice by lanelet
/// type (130 km/h on motorways, the advisory speed; 50 km/h in town;
/// 100 km/h elsewhere).
pub fn default_speed_limit_mps(types: &[String]) -> f64 {
    let any = |names: &[&str]| types.iter().any(|t| names.contains(&t.as_str()));
    if any(&[
        "highway",
        "interstate",
        "mainCarriageWay",
        "accessRamp",
        "exitRamp",
    ]) {
        130.0 / 3.6
    } else if any(&["urban"]) {
        50.0 / 3.6
    } else {
        100.0 / 3.6
    }
}

/// The lanelets that are not for cars become lanes of another kind; so
/// does a ramp beside the route (an access or exit lane is for the
/// traffic that enters or leaves: the ego, driving through, keeps off it,
/// and its keep-right field does not pull it there).
fn lane_kind(l: &Lanelet, on_route: bool) -> LaneKind {
    let any = |names: &[&str]| l.types.iter().any(|t| names.contains(&t.as_str()));
    if !on_route && any(&["accessRamp", "exitRamp"]) {
        LaneKind::Restricted
    } else if any(&["sidewalk", "crosswalk"]) {
        LaneKind::Sidewalk
    } else if any(&["bicycleLane"]) {
        LaneKind::Biking
    } else if any(&["busLane", "restricted"]) {
        LaneKind::Restricted
    } else {
        LaneKind::Driving
    }
}

struct Builder<'d> {
    doc: &'d Document,
}

impl<'d> Builder<'d> {
    fn invalid(&self, message: String) -> RoadError {
        RoadError::Invalid {
            source_name: self.doc.source.clone(),
            road: "lanelet network".into(),
            message,
        }
    }

    fn lanelet(&self, id: i64, from: i64) -> Result<&'d Lanelet, RoadError> {
        self.doc.lanelet(id).ok_or_else(|| {
            self.invalid(format!(
                "lanelet {from} refers to lanelet {id}, which the file does not have"
            ))
        })
    }

    /// The lanelet under the ego's start, driving within 90° of its heading.
    fn start(&self) -> Result<&'d Lanelet, RoadError> {
        let pp = self.doc.planning_problems.first().ok_or_else(|| {
            self.invalid("no <planningProblem>: the road is built along the ego's route".into())
        })?;
        let p = pp.initial.position;
        let (sh, ch) = pp.initial.orientation_rad.sin_cos();
        self.doc
            .lanelets
            .iter()
            .find(|l| {
                let (a, b) = (l.left[0], l.left[l.left.len() - 1]);
                in_polygon(&l.outline(), p) && (b[0] - a[0]) * ch + (b[1] - a[1]) * sh > 0.0
            })
            .ok_or_else(|| {
                self.invalid(format!(
                    "planning problem {}: its initial position ({}, {}) lies on no lanelet driving its way",
                    pp.id, p[0], p[1]
                ))
            })
    }

    fn check_drivable(&self, l: &Lanelet) -> Result<(), RoadError> {
        if let Some((id, _)) = self
            .doc
            .intersections
            .iter()
            .find(|(_, ls)| ls.contains(&l.id))
        {
            return Err(self.invalid(format!(
                "lanelet {} on the ego's route belongs to intersection {id}: intersections are not supported (tvapf drives one road without junctions)",
                l.id
            )));
        }
        if l.successors.len() > 1 {
            return Err(self.invalid(format!(
                "lanelet {} on the ego's route forks into lanelets {:?}: junctions are not supported (tvapf drives one road without junctions)",
                l.id, l.successors
            )));
        }
        Ok(())
    }

    /// The route through the start, its predecessors first.
    fn route(&self, start: &'d Lanelet) -> Result<Vec<&'d Lanelet>, RoadError> {
        let mut route = vec![start];
        let mut at = start;
        while let Some(&p) = at.predecessors.first() {
            let prev = self.lanelet(p, at.id)?;
            if route.iter().any(|l| l.id == prev.id) || prev.successors.len() > 1 {
                break;
            }
            route.insert(0, prev);
            at = prev;
        }
        let mut at = start;
        while let Some(&n) = at.successors.first() {
            self.check_drivable(at)?;
            let next = self.lanelet(n, at.id)?;
            if route.iter().any(|l| l.id == next.id) {
                break;
            }
            route.push(next);
            at = next;
        }
        self.check_drivable(at)?;
        Ok(route)
    }

    /// From `l`, the neighbours one side, while `keep` says so.
    fn walk(
        &self,
        l: &'d Lanelet,
        next: impl Fn(&Lanelet) -> Option<crate::commonroad::document::Adjacent>,
        keep: bool,
    ) -> Result<Vec<&'d Lanelet>, RoadError> {
        let mut out: Vec<&Lanelet> = Vec::new();
        let mut at = l;
        while let Some(a) = next(at) {
            if a.same_direction != keep {
                break;
            }
            let n = self.lanelet(a.id, at.id)?;
            if n.id == l.id || out.iter().any(|o| o.id == n.id) {
                break;
            }
            out.push(n);
            at = n;
        }
        Ok(out)
    }

    /// The lanelets across the road at one route lanelet: the ego's way
    /// from Π outwards (leftmost first), then the oncoming ones.
    fn cross_section(
        &self,
        r: &'d Lanelet,
    ) -> Result<(Vec<&'d Lanelet>, Vec<&'d Lanelet>), RoadError> {
        let leftmost = self
            .walk(r, |l| l.adjacent_left, true)?
            .last()
            .copied()
            .unwrap_or(r);
        let mut right = vec![leftmost];
        right.extend(self.walk(leftmost, |l| l.adjacent_right, true)?);
        let mut left = Vec::new();
        if let Some(a) = leftmost.adjacent_left.filter(|a| !a.same_direction) {
            let first = self.lanelet(a.id, leftmost.id)?;
            left.push(first);
            left.extend(self.walk(first, |l| l.adjacent_right, true)?);
        }
        Ok((right, left))
    }
}

/// Π through the left bounds of `leftmost`, in order.
fn reference_points(leftmost: &[&Lanelet]) -> Vec<[f64; 2]> {
    let mut pts: Vec<[f64; 2]> = Vec::new();
    let mut last_id = None;
    for l in leftmost {
        if last_id == Some(l.id) {
            continue;
        }
        last_id = Some(l.id);
        for &p in &l.left {
            match pts.last() {
                Some(q) if (p[0] - q[0]).hypot(p[1] - q[1]) < PI_POINT_SPACING_M => {}
                _ => pts.push(p),
            }
        }
        // Each lanelet's end is kept, so that the next one's start joins it.
        let end = l.left[l.left.len() - 1];
        if pts.last() != Some(&end) {
            if pts.len() > 1 {
                let q = pts[pts.len() - 1];
                if (end[0] - q[0]).hypot(end[1] - q[1]) < 0.5 * PI_POINT_SPACING_M {
                    pts.pop();
                }
            }
            pts.push(end);
        }
    }
    pts
}

/// `pts` with straight continuations of `before_m` and `after_m` along
/// its end segments.
fn open_ends(pts: &[[f64; 2]], before_m: f64, after_m: f64) -> Vec<[f64; 2]> {
    let unit = |a: [f64; 2], b: [f64; 2]| {
        let l = (b[0] - a[0]).hypot(b[1] - a[1]).max(1e-12);
        [(b[0] - a[0]) / l, (b[1] - a[1]) / l]
    };
    let n = pts.len();
    let (t0, t1) = (unit(pts[0], pts[1]), unit(pts[n - 2], pts[n - 1]));
    let steps = |len: f64| (len / OPEN_SPACING_M).ceil() as usize;
    let mut out: Vec<[f64; 2]> = (1..=steps(before_m))
        .rev()
        .map(|k| {
            let l = before_m * k as f64 / steps(before_m) as f64;
            [pts[0][0] - l * t0[0], pts[0][1] - l * t0[1]]
        })
        .collect();
    out.extend_from_slice(pts);
    out.extend((1..=steps(after_m)).map(|k| {
        let l = after_m * k as f64 / steps(after_m) as f64;
        [pts[n - 1][0] + l * t1[0], pts[n - 1][1] + l * t1[1]]
    }));
    out
}

/// The lateral offset of a polyline along Π on [s_a, s_b], as a profile
/// with knots every [`KNOT_SPACING_M`].
fn offset_profile(
    path: &ReferencePath,
    line: &[[f64; 2]],
    s_a: f64,
    s_b: f64,
) -> Option<Vec<(f64, f64)>> {
    // Densify so that a bound drawn with few points still follows Π.
    let mut sd: Vec<(f64, f64)> = Vec::new();
    for w in line.windows(2) {
        let len = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        let n = (len / KNOT_SPACING_M).ceil().max(1.0) as usize;
        for k in 0..n {
            let t = k as f64 / n as f64;
            let p = [
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
            ];
            if let Ok(f) = path.to_frenet(p[0], p[1]) {
                sd.push((f.s, f.d));
            }
        }
    }
    if let Some(p) = line.last() {
        if let Ok(f) = path.to_frenet(p[0], p[1]) {
            sd.push((f.s, f.d));
        }
    }
    sd.retain(|(s, _)| *s >= s_a - KNOT_SPACING_M && *s <= s_b + KNOT_SPACING_M);
    sd.sort_by(|a, b| a.0.total_cmp(&b.0));
    if sd.is_empty() {
        return None;
    }
    let n = ((s_b - s_a) / KNOT_SPACING_M).ceil().max(1.0) as usize;
    Some(
        (0..=n)
            .map(|k| {
                let s = s_a + (s_b - s_a) * k as f64 / n as f64;
                (s, interp(&sd, s))
            })
            .collect(),
    )
}

/// Piecewise-linear profile through knots.
fn linear(knots: &[(f64, f64)]) -> Profile {
    Profile::new(
        knots
            .windows(2)
            .map(|w| CubicPiece {
                s_start: w[0].0,
                a: w[0].1,
                b: (w[1].1 - w[0].1) / (w[1].0 - w[0].0),
                c: 0.0,
                d: 0.0,
            })
            .collect(),
    )
}

/// The limit a lanelet sets itself [m/s].
fn own_limit(doc: &Document, l: &Lanelet) -> Option<f64> {
    l.speed_limit_mps.or_else(|| {
        l.traffic_signs.iter().find_map(|id| {
            doc.traffic_signs
                .iter()
                .find(|t| t.id == *id)?
                .elements
                .iter()
                .find(|(code, _)| code == "274")
                .and_then(|(_, v)| *v)
        })
    })
}

/// Builds the road along the first planning problem's route.
pub fn road_from_document(doc: &Document) -> Result<LaneletRoad, RoadError> {
    let b = Builder { doc };
    let start = b.start()?;
    let route = b.route(start)?;
    let stacks = route
        .iter()
        .map(|r| b.cross_section(r))
        .collect::<Result<Vec<_>, _>>()?;
    let leftmost: Vec<&Lanelet> = stacks.iter().map(|(right, _)| right[0]).collect();
    let points = open_ends(&reference_points(&leftmost), OPEN_START_M, OPEN_END_M);
    let source = doc.source.clone();
    let id = if doc.benchmark_id.is_empty() {
        "commonroad".to_string()
    } else {
        doc.benchmark_id.clone()
    };
    let path = ReferencePath::from_points(&points).map_err(|e| path_error(&source, &id, e))?;
    let length = path.length();
    // Section starts: where each route lanelet's left bound begins.
    let mut starts = vec![0.0];
    for r in &route[1..] {
        let s = path
            .to_frenet(r.left[0][0], r.left[0][1])
            .map(|f| f.s)
            .unwrap_or(length)
            .clamp(starts[starts.len() - 1], length);
        starts.push(s);
    }
    let route_ids: Vec<i64> = route.iter().map(|l| l.id).collect();
    let mut sections = Vec::new();
    let mut lanes = Vec::new();
    let mut limit: Option<f64> = None;
    for (i, (right, left)) in stacks.iter().enumerate() {
        let (s_a, s_b) = (starts[i], starts.get(i + 1).copied().unwrap_or(length));
        if s_b - s_a < 1e-6 {
            continue;
        }
        limit = right.iter().find_map(|l| own_limit(doc, l)).or(limit);
        let mut side = |stack: &[&Lanelet],
                        sign: f64,
                        direction: Direction|
         -> Result<Vec<Lane>, RoadError> {
            let mut inner = vec![(s_a, 0.0), (s_b, 0.0)];
            let mut out = Vec::new();
            for (k, l) in stack.iter().enumerate() {
                let knots = offset_profile(&path, &l.right, s_a, s_b).ok_or_else(|| {
                    b.invalid(format!(
                        "lanelet {}: its right bound does not run beside Π on s = {s_a:.1} to {s_b:.1} m",
                        l.id
                    ))
                })?;
                let widths: Vec<(f64, f64)> = knots
                    .iter()
                    .map(|&(s, d)| (s, (sign * (d - interp(&inner, s))).max(0.0)))
                    .collect();
                let lane_id = if sign > 0.0 {
                    k as i32 + 1
                } else {
                    -(k as i32) - 1
                };
                let max_mps = match direction {
                    Direction::Same => limit,
                    _ => own_limit(doc, l),
                }
                .unwrap_or_else(|| default_speed_limit_mps(&l.types));
                out.push(Lane {
                    id: lane_id,
                    kind: lane_kind(l, route_ids.contains(&l.id)),
                    direction,
                    width: linear(&widths),
                    outer_border: Some(linear(&knots)),
                    speed_limits: vec![SpeedLimit {
                        s_start: s_a,
                        s_end: s_b,
                        max_mps,
                    }],
                });
                lanes.push(LaneletLane {
                    lanelet: l.id,
                    section: sections.len(),
                    lane_id,
                });
                inner = knots;
            }
            Ok(out)
        };
        let right_lanes = side(right, -1.0, Direction::Same)?;
        let left_lanes = side(left, 1.0, Direction::Opposite)?;
        sections.push(LaneSection {
            s_start: s_a,
            s_end: s_b,
            left: left_lanes,
            right: right_lanes,
        });
    }
    let default_speed_limit_mps = default_speed_limit_mps(&start.types);
    let lanes_layout = LaneLayout {
        offset: Profile::default(),
        sections,
        road_speed_limits: Vec::new(),
        default_speed_limit_mps,
    };
    let road = Road::flat(&id, source, path, lanes_layout).validated()?;
    Ok(LaneletRoad {
        road,
        route: route.iter().map(|l| l.id).collect(),
        lanes,
    })
}

/// Linear interpolation in (s, value) knots sorted by s, held beyond the
/// ends.
fn interp(knots: &[(f64, f64)], s: f64) -> f64 {
    let i = knots.partition_point(|(x, _)| *x < s);
    if i == 0 {
        return knots[0].1;
    }
    if i == knots.len() {
        return knots[knots.len() - 1].1;
    }
    let ((s0, d0), (s1, d1)) = (knots[i - 1], knots[i]);
    d0 + (d1 - d0) * (s - s0) / (s1 - s0).max(1e-12)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commonroad::document;

    fn road(name: &str) -> LaneletRoad {
        let path = crate::commonroad::shared_data()
            .join("commonroad")
            .join(name);
        road_from_document(&document::load(&path).unwrap()).unwrap()
    }

    /// Every lanelet bound point of a placed lane lies on that lane's
    /// boundary in the road's cross-section.
    fn bounds_match(r: &LaneletRoad, doc: &Document, tol_m: f64) {
        for ll in &r.lanes {
            let l = doc.lanelet(ll.lanelet).unwrap();
            let sec = &r.road.lanes.sections[ll.section];
            for p in &l.right {
                let Ok(f) = r.road.path.to_frenet(p[0], p[1]) else {
                    continue;
                };
                if f.s < sec.s_start + 0.5 || f.s > sec.s_end - 0.5 {
                    continue;
                }
                let span = *r.road.cross_section(f.s).lane(ll.lane_id).unwrap();
                let outer = if ll.lane_id < 0 {
                    span.d_right
                } else {
                    span.d_left
                };
                assert!(
                    (outer - f.d).abs() < tol_m,
                    "lanelet {} at s {}: {} vs {}",
                    l.id,
                    f.s,
                    outer,
                    f.d
                );
            }
        }
    }

    #[test]
    fn two_way_rural_road_has_the_paper_layout() {
        let r = road("ZAM_Over-1_1.xml");
        assert_eq!(r.route, vec![1000]);
        let map = 200.0 + OPEN_START_M + OPEN_END_M;
        assert!((r.road.length() - map).abs() < 5.0, "{}", r.road.length());
        // Beyond the map, the last cross-section goes on.
        let end = r.road.cross_section(r.road.length() - 1.0);
        assert!(
            (end.lane(-1).unwrap().width() - 3.25).abs() < 0.02,
            "{end:?}"
        );
        let cs = r.road.cross_section(60.0 + OPEN_START_M);
        let (ego, oncoming) = (cs.lane(-1).unwrap(), cs.lane(1).unwrap());
        assert_eq!(
            (ego.direction, oncoming.direction),
            (Direction::Same, Direction::Opposite)
        );
        assert!(
            (ego.width() - 3.25).abs() < 0.02 && (oncoming.width() - 3.25).abs() < 0.02,
            "{cs:?}"
        );
        assert_eq!(ego.speed_limit_mps, 23.0);
        let doc =
            document::load(&crate::commonroad::shared_data().join("commonroad/ZAM_Over-1_1.xml"))
                .unwrap();
        bounds_match(&r, &doc, 0.02);
        // The ego starts mid-lane.
        let p = doc.planning_problems[0].initial.position;
        let f = r.road.path.to_frenet(p[0], p[1]).unwrap();
        assert!((f.d - ego.centre()).abs() < 0.05, "{f:?}");
    }

    #[test]
    fn highway_lanes_lie_right_of_pi_with_the_sign_from_its_lanelet_on() {
        let r = road("DEU_Test-1_1_T-1.xml");
        assert_eq!(r.route, vec![1, 3]);
        assert!((r.road.length() - 150.0 - OPEN_START_M - OPEN_END_M).abs() < 1e-6);
        let before = r.road.cross_section(40.0 + OPEN_START_M);
        let after = r.road.cross_section(100.0 + OPEN_START_M);
        assert_eq!(before.lanes.len(), 2);
        assert!(
            (before.lane(-2).unwrap().centre() + 6.0).abs() < 1e-6,
            "{before:?}"
        );
        assert_eq!(before.lane(-1).unwrap().direction, Direction::Same);
        assert!((before.lane(-1).unwrap().speed_limit_mps - 130.0 / 3.6).abs() < 1e-9);
        assert!((after.lane(-2).unwrap().speed_limit_mps - 16.666_666_666_666_668).abs() < 1e-9);
        assert!((after.lane(-1).unwrap().speed_limit_mps - 16.666_666_666_666_668).abs() < 1e-9);
        assert_eq!(r.lane_of(3, 100.0 + OPEN_START_M), Some(-2));
    }

    #[test]
    fn the_ramp_is_a_third_lane_where_it_runs_beside_the_carriageway() {
        let r = road("ZAM-Ramp-1_1-T-1.xml");
        assert_eq!(r.route, vec![5, 6, 7, 8]);
        assert_eq!(r.road.cross_section(10.0 + OPEN_START_M).lanes.len(), 2);
        let mid = r.road.cross_section(100.0 + OPEN_START_M);
        assert_eq!(mid.lanes.len(), 3, "{mid:?}");
        assert!((mid.lane(-3).unwrap().width() - 3.5).abs() < 1e-6);
        // The ramp beside the route is not a lane for the ego.
        assert_eq!(mid.lane(-3).unwrap().kind, LaneKind::Restricted);
        assert_eq!(mid.driving_lanes().count(), 2);
        assert_eq!(r.road.cross_section(200.0 + OPEN_START_M).lanes.len(), 2);
        let doc = document::load(
            &crate::commonroad::shared_data().join("commonroad/ZAM-Ramp-1_1-T-1.xml"),
        )
        .unwrap();
        bounds_match(&r, &doc, 0.02);
    }

    #[test]
    fn a_start_off_the_lanelets_and_a_junction_are_clear_errors() {
        let path = crate::commonroad::shared_data().join("commonroad/ZAM_Over-1_1.xml");
        let mut doc = document::load(&path).unwrap();
        doc.planning_problems[0].initial.position = [500.0, 500.0];
        let e = road_from_document(&doc).unwrap_err().to_string();
        assert!(
            e.contains("lies on no lanelet") && e.contains("ZAM_Over-1_1.xml"),
            "{e}"
        );
        let mut doc = document::load(&path).unwrap();
        doc.intersections.push((77, vec![1000]));
        let e = road_from_document(&doc).unwrap_err().to_string();
        assert!(
            e.contains("intersection 77") && e.contains("not supported"),
            "{e}"
        );
        let mut doc = document::load(&path).unwrap();
        doc.planning_problems.clear();
        assert!(road_from_document(&doc)
            .unwrap_err()
            .to_string()
            .contains("no <planningProblem>"));
    }
}
