//! The lane layout of a road: lanes with width, driving direction and
//! speed limit along s, and the distances h_l, h_r, h_c of Eqs. (3)–(5) as
//! analytic functions of d (the remark after Eq. (5)).
//!
//! Lanes follow OpenDRIVE's numbering: 1, 2, … to the left of Π counted
//! outwards, −1, −2, … to the right. Π itself is the road's reference line
//! (for the built-in two-way roads: the centreline between the two
//! directions). The ego always drives towards +s.

use crate::profile::Profile;

/// What a lane is for; only [`LaneKind::Driving`] lanes carry traffic and
/// bound the carriageway.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LaneKind {
    Driving,
    Shoulder,
    Border,
    Stop,
    Parking,
    Sidewalk,
    Biking,
    Median,
    Restricted,
    None,
    Other,
}

/// Driving direction of a lane relative to Π.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    serde::Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Traffic moves towards +s (the same way as Π).
    Same,
    /// Traffic moves towards −s (oncoming for the ego).
    Opposite,
    /// Either way (e.g. a shared centre lane).
    Both,
}

/// A speed limit that holds on [s_start, s_end).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpeedLimit {
    /// [m]
    pub s_start: f64,
    /// [m]
    pub s_end: f64,
    /// [m/s]
    pub max_mps: f64,
}

/// One lane of one lane section.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Lane {
    /// OpenDRIVE lane id: > 0 left of Π, < 0 right of Π.
    pub id: i32,
    pub kind: LaneKind,
    pub direction: Direction,
    /// Width as a function of s (absolute s along Π) [m].
    pub width: Profile,
    /// When set, the lane's outer boundary lies at this d(s) instead
    /// (OpenDRIVE `<border>`, which the lane offset does not move) [m].
    #[serde(default)]
    pub outer_border: Option<Profile>,
    /// Limits set on this lane, sorted by s (absolute s along Π).
    pub speed_limits: Vec<SpeedLimit>,
}

/// A stretch of road with a fixed set of lanes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LaneSection {
    /// [m]
    pub s_start: f64,
    /// [m]
    pub s_end: f64,
    /// Lanes 1, 2, … from Π outwards to the left.
    pub left: Vec<Lane>,
    /// Lanes −1, −2, … from Π outwards to the right.
    pub right: Vec<Lane>,
}

/// The lanes of a whole road.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LaneLayout {
    /// Lateral shift of the lane centre line (lane 0) from Π [m].
    pub offset: Profile,
    /// Sorted by `s_start`, contiguous, covering [0, L].
    pub sections: Vec<LaneSection>,
    /// Road-wide limits (OpenDRIVE's road type speed), sorted by s.
    pub road_speed_limits: Vec<SpeedLimit>,
    /// The limit where neither the lane nor the road sets one [m/s].
    pub default_speed_limit_mps: f64,
}

/// A lane's lateral extent at one s.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LaneSpan {
    pub id: i32,
    pub kind: LaneKind,
    pub direction: Direction,
    /// Lateral coordinate of the lane's right boundary [m].
    pub d_right: f64,
    /// Lateral coordinate of the lane's left boundary [m].
    pub d_left: f64,
    /// [m/s]
    pub speed_limit_mps: f64,
}

impl LaneSpan {
    /// [m]
    pub fn width(&self) -> f64 {
        self.d_left - self.d_right
    }

    /// Lateral coordinate of the lane centre [m].
    pub fn centre(&self) -> f64 {
        0.5 * (self.d_left + self.d_right)
    }

    pub fn contains(&self, d: f64) -> bool {
        d >= self.d_right && d < self.d_left
    }
}

/// The road's edges around a carriageway: a contiguous run of driving
/// lanes, e.g. both directions of a two-way road, or one side of a road
/// with a median.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RoadEdges {
    /// Lateral coordinate of the right road edge [m].
    pub d_right: f64,
    /// Lateral coordinate of the left road edge [m].
    pub d_left: f64,
}

impl RoadEdges {
    /// h_l of Eq. (3): distance from d to the left road edge, positive
    /// inside the road [m].
    pub fn h_left(&self, d: f64) -> f64 {
        self.d_left - d
    }

    /// h_r of Eq. (3): distance from d to the right road edge, positive
    /// inside the road [m].
    pub fn h_right(&self, d: f64) -> f64 {
        d - self.d_right
    }

    pub fn width(&self) -> f64 {
        self.d_left - self.d_right
    }
}

/// h_c of Eq. (5): signed distance from d to the left boundary of `lane`
/// (the rightmost free lane), positive when d lies to its right [m].
pub fn h_c(d: f64, lane: &LaneSpan) -> f64 {
    lane.d_left - d
}

/// All lanes at one s, ordered from right to left.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CrossSection {
    /// [m]
    pub s: f64,
    pub lanes: Vec<LaneSpan>,
}

impl CrossSection {
    /// The lane that holds d (boundaries belong to the lane on their left).
    pub fn lane_at(&self, d: f64) -> Option<&LaneSpan> {
        self.lanes.iter().find(|l| l.contains(d))
    }

    pub fn lane(&self, id: i32) -> Option<&LaneSpan> {
        self.lanes.iter().find(|l| l.id == id)
    }

    pub fn driving_lanes(&self) -> impl DoubleEndedIterator<Item = &LaneSpan> {
        self.lanes
            .iter()
            .filter(|l| l.kind == LaneKind::Driving && l.width() > 0.0)
    }

    /// Edges of the carriageway that holds d, or of the nearest one when d
    /// is off every driving lane; `None` when there is no driving lane.
    pub fn edges_near(&self, d: f64) -> Option<RoadEdges> {
        let mut runs: Vec<RoadEdges> = Vec::new();
        for l in self.driving_lanes() {
            match runs.last_mut() {
                Some(r) if (l.d_right - r.d_left).abs() < 1e-9 => r.d_left = l.d_left,
                _ => runs.push(RoadEdges {
                    d_right: l.d_right,
                    d_left: l.d_left,
                }),
            }
        }
        let gap = |r: &RoadEdges| (r.d_right - d).max(d - r.d_left).max(0.0);
        runs.into_iter().min_by(|a, b| gap(a).total_cmp(&gap(b)))
    }

    /// The rightmost driving lane that carries traffic in `direction`
    /// (right as seen by that traffic) and that `free` accepts: the lane
    /// whose left boundary defines h_c.
    pub fn rightmost_lane(
        &self,
        direction: Direction,
        mut free: impl FnMut(&LaneSpan) -> bool,
    ) -> Option<&LaneSpan> {
        let mut lanes = self
            .driving_lanes()
            .filter(|l| l.direction == direction || l.direction == Direction::Both);
        match direction {
            Direction::Opposite => lanes.rev().find(|l| free(l)),
            _ => lanes.find(|l| free(l)),
        }
    }
}

/// Spacing of the stations at which a lane section is sampled for checks
/// along it [m].
pub const SECTION_STATION_M: f64 = 1.0;

impl LaneSection {
    /// Stations every [`SECTION_STATION_M`] over the section, both ends
    /// included.
    pub fn stations(&self) -> impl DoubleEndedIterator<Item = f64> + '_ {
        let len = (self.s_end - self.s_start).max(0.0);
        let n = (len / SECTION_STATION_M).ceil().max(1.0) as usize;
        (0..=n).map(move |k| self.s_start + len * k as f64 / n as f64)
    }
}

impl LaneLayout {
    /// The section that holds s (the first or last one outside [0, L]).
    pub fn section_at(&self, s: f64) -> &LaneSection {
        let k = self.sections.partition_point(|sec| sec.s_start <= s);
        &self.sections[k.saturating_sub(1)]
    }

    /// Whether a driving lane of positive width crosses s.
    pub fn drivable_at(&self, s: f64) -> bool {
        self.cross_section(s).driving_lanes().next().is_some()
    }

    /// Whether a driving lane of positive width crosses `sec` at one of its
    /// stations.
    pub fn section_drivable(&self, sec: &LaneSection) -> bool {
        sec.stations().any(|s| self.drivable_at(s))
    }

    /// The drivable station nearest to s at or before it, else the first
    /// after it; `None` on a road without a driving lane.
    pub fn nearest_drivable_s(&self, s: f64) -> Option<f64> {
        let k = self.sections.partition_point(|sec| sec.s_start <= s);
        let before = self.sections[..k]
            .iter()
            .rev()
            .flat_map(|sec| sec.stations().rev().filter(move |&t| t <= s));
        let after = self.sections[k.saturating_sub(1)..]
            .iter()
            .flat_map(|sec| sec.stations().filter(move |&t| t > s));
        before.chain(after).find(|&t| self.drivable_at(t))
    }

    /// Where the last section with a driving lane ends [m].
    pub fn drivable_end_m(&self) -> Option<f64> {
        self.sections
            .iter()
            .rev()
            .find(|sec| self.section_drivable(sec))
            .map(|sec| sec.s_end)
    }

    /// Lane boundaries, kinds, directions and limits at s.
    pub fn cross_section(&self, s: f64) -> CrossSection {
        let sec = self.section_at(s);
        let centre = self.offset.value(s);
        let mut lanes = Vec::with_capacity(sec.left.len() + sec.right.len());
        let mut d = centre;
        for lane in &sec.right {
            let outer = match &lane.outer_border {
                Some(b) => b.value(s).min(d),
                None => d - lane.width.value(s).max(0.0),
            };
            lanes.push(self.span(lane, s, outer, d));
            d = outer;
        }
        lanes.reverse();
        let mut d = centre;
        for lane in &sec.left {
            let outer = match &lane.outer_border {
                Some(b) => b.value(s).max(d),
                None => d + lane.width.value(s).max(0.0),
            };
            lanes.push(self.span(lane, s, d, outer));
            d = outer;
        }
        CrossSection { s, lanes }
    }

    fn span(&self, lane: &Lane, s: f64, d_right: f64, d_left: f64) -> LaneSpan {
        LaneSpan {
            id: lane.id,
            kind: lane.kind,
            direction: lane.direction,
            d_right,
            d_left,
            speed_limit_mps: self.speed_limit(lane, s),
        }
    }

    /// The lane's own limit at s, else the road's, else the default [m/s].
    pub fn speed_limit(&self, lane: &Lane, s: f64) -> f64 {
        let find = |limits: &[SpeedLimit]| {
            limits
                .iter()
                .find(|l| s >= l.s_start && s < l.s_end)
                .map(|l| l.max_mps)
        };
        find(&lane.speed_limits)
            .or_else(|| find(&self.road_speed_limits))
            .unwrap_or(self.default_speed_limit_mps)
    }

    /// Every lane id that occurs, with its side, for reports.
    pub fn lane_ids(&self) -> Vec<i32> {
        let mut ids: Vec<i32> = self
            .sections
            .iter()
            .flat_map(|s| s.left.iter().chain(&s.right).map(|l| l.id))
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// The widest driving carriageway over all s, sampled every `step_m`
    /// [m]; used for the half width in round-trip checks and mesh extents.
    pub fn max_abs_lateral(&self, length_m: f64, step_m: f64) -> f64 {
        let n = (length_m / step_m).ceil().max(1.0) as usize;
        (0..=n)
            .map(|k| {
                let cs = self.cross_section(length_m * k as f64 / n as f64);
                cs.lanes
                    .iter()
                    .map(|l| l.d_left.abs().max(l.d_right.abs()))
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    }
}

/// The description of one lane of a uniform cross-section, for building
/// roads in code.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneSpec {
    pub kind: LaneKind,
    pub direction: Direction,
    /// [m]
    pub width_m: f64,
    /// [m/s]
    pub speed_limit_mps: f64,
}

impl LaneSpec {
    /// A driving lane.
    pub fn driving(direction: Direction, width_m: f64, speed_limit_mps: f64) -> Self {
        Self {
            kind: LaneKind::Driving,
            direction,
            width_m,
            speed_limit_mps,
        }
    }
}

impl LaneLayout {
    /// One section over [0, `length_m`] with constant-width lanes: `left`
    /// from Π outwards to the left, `right` from Π outwards to the right.
    pub fn uniform(length_m: f64, left: &[LaneSpec], right: &[LaneSpec]) -> Self {
        let lane = |id: i32, spec: &LaneSpec| Lane {
            id,
            kind: spec.kind,
            direction: spec.direction,
            width: Profile::constant(0.0, spec.width_m),
            outer_border: None,
            speed_limits: vec![SpeedLimit {
                s_start: 0.0,
                s_end: length_m,
                max_mps: spec.speed_limit_mps,
            }],
        };
        let default = left
            .iter()
            .chain(right)
            .map(|l| l.speed_limit_mps)
            .fold(f64::INFINITY, f64::min);
        Self {
            offset: Profile::default(),
            sections: vec![LaneSection {
                s_start: 0.0,
                s_end: length_m,
                left: left
                    .iter()
                    .enumerate()
                    .map(|(k, s)| lane(k as i32 + 1, s))
                    .collect(),
                right: right
                    .iter()
                    .enumerate()
                    .map(|(k, s)| lane(-(k as i32) - 1, s))
                    .collect(),
            }],
            road_speed_limits: Vec::new(),
            default_speed_limit_mps: if default.is_finite() { default } else { 0.0 },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_way() -> LaneLayout {
        LaneLayout::uniform(
            1500.0,
            &[LaneSpec::driving(Direction::Opposite, 4.0, 12.5)],
            &[LaneSpec::driving(Direction::Same, 4.0, 12.5)],
        )
    }

    #[test]
    fn two_way_cross_section_and_distances() {
        let cs = two_way().cross_section(700.0);
        assert_eq!(
            cs.lanes.iter().map(|l| l.id).collect::<Vec<_>>(),
            vec![-1, 1]
        );
        let right = cs.lane(-1).unwrap();
        assert_eq!(
            (right.d_right, right.d_left, right.centre()),
            (-4.0, 0.0, -2.0)
        );
        let edges = cs.edges_near(-2.0).unwrap();
        assert_eq!((edges.d_right, edges.d_left), (-4.0, 4.0));
        assert_eq!(edges.h_left(-2.0), 6.0);
        assert_eq!(edges.h_right(-2.0), 2.0);
        let target = cs.rightmost_lane(Direction::Same, |_| true).unwrap();
        assert_eq!(target.id, -1);
        // In a two-lane road h_c is the distance from the centreline.
        assert_eq!(h_c(-2.0, target), 2.0);
        assert_eq!(h_c(1.0, target), -1.0);
        assert_eq!(
            cs.rightmost_lane(Direction::Opposite, |_| true).unwrap().id,
            1
        );
        assert_eq!(cs.lane_at(-0.5).unwrap().id, -1);
        assert_eq!(cs.lane_at(0.0).unwrap().id, 1);
        assert!(cs.lane_at(4.5).is_none());
    }

    #[test]
    fn rightmost_free_lane_skips_blocked_lanes() {
        let layout = LaneLayout::uniform(
            100.0,
            &[],
            &[
                LaneSpec::driving(Direction::Same, 3.5, 30.0),
                LaneSpec::driving(Direction::Same, 3.5, 30.0),
            ],
        );
        let cs = layout.cross_section(10.0);
        assert_eq!(cs.rightmost_lane(Direction::Same, |_| true).unwrap().id, -2);
        let free = cs.rightmost_lane(Direction::Same, |l| l.id != -2).unwrap();
        assert_eq!(free.id, -1);
        assert_eq!(h_c(-5.25, free), 5.25);
    }

    #[test]
    fn median_splits_carriageways() {
        let mut layout = two_way();
        let border = Lane {
            id: 1,
            kind: LaneKind::Border,
            direction: Direction::Both,
            width: Profile::constant(0.0, 1.0),
            outer_border: None,
            speed_limits: vec![],
        };
        let sec = &mut layout.sections[0];
        let mut opposite = sec.left.remove(0);
        opposite.id = 2;
        sec.left = vec![border, opposite];
        let cs = layout.cross_section(0.0);
        let e = cs.edges_near(-1.0).unwrap();
        assert_eq!((e.d_right, e.d_left), (-4.0, 0.0));
        let e = cs.edges_near(3.0).unwrap();
        assert_eq!((e.d_right, e.d_left), (1.0, 5.0));
    }
}
