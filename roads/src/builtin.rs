//! Roads built in code: the paper's suburban road (Section 6), a curved
//! variant, and roads through given points.
//!
//! On these two-way roads Π is the centreline between the two directions:
//! lane −1 (right, d ∈ [−4, 0] m) carries the ego's direction, lane 1
//! (left, d ∈ [0, 4] m) the oncoming traffic.

use crate::lanes::{Direction, LaneLayout, LaneSpec};
use crate::path::ReferencePath;
use crate::plan_view::{chain, fit_plan_view, GeometryKind, PlanGeometry};
use crate::road::{path_error, Road, RoadError};

/// Lane width of the paper's road [m].
pub const PAPER_LANE_WIDTH_M: f64 = 4.0;
/// Speed limit of the paper's road [m/s].
pub const PAPER_SPEED_LIMIT_MPS: f64 = 12.5;
/// Length of the paper's road [m].
pub const PAPER_LENGTH_M: f64 = 1500.0;

/// Names accepted by [`Road::builtin`].
pub const BUILTIN_NAMES: [&str; 3] = ["paper", "paper_curved", "highway"];

/// One lane each way, `width_m` wide, limited to `speed_mps`.
pub fn two_way_layout(length_m: f64, width_m: f64, speed_mps: f64) -> LaneLayout {
    LaneLayout::uniform(
        length_m,
        &[LaneSpec::driving(Direction::Opposite, width_m, speed_mps)],
        &[LaneSpec::driving(Direction::Same, width_m, speed_mps)],
    )
}

/// The plan view of the curved suburban road: 1.5 km of straights joined
/// by clothoids to a left arc (R 200 m) and a right arc (R 150 m), so κ is
/// continuous in the source geometry itself.
pub fn paper_curved_plan_view() -> Vec<PlanGeometry> {
    let spiral = |a: f64, b: f64| GeometryKind::Spiral {
        curv_start: a,
        curv_end: b,
    };
    let (k1, k2) = (1.0 / 200.0, -1.0 / 150.0);
    chain(
        0.0,
        0.0,
        0.0,
        &[
            (GeometryKind::Line, 300.0),
            (spiral(0.0, k1), 50.0),
            (GeometryKind::Arc { curvature: k1 }, 150.0),
            (spiral(k1, 0.0), 50.0),
            (GeometryKind::Line, 250.0),
            (spiral(0.0, k2), 50.0),
            (GeometryKind::Arc { curvature: k2 }, 100.0),
            (spiral(k2, 0.0), 50.0),
            (GeometryKind::Line, 500.0),
        ],
    )
}

impl Road {
    /// A built-in road by name (see [`BUILTIN_NAMES`]).
    pub fn builtin(name: &str) -> Result<Road, RoadError> {
        match name {
            "paper" => Ok(Road::paper()),
            "paper_curved" => Ok(Road::paper_curved()),
            "highway" => Ok(Road::highway()),
            _ => Err(RoadError::Unreadable {
                source_name: format!("builtin:{name}"),
                message: format!("unknown built-in road; known: {}", BUILTIN_NAMES.join(", ")),
            }),
        }
    }

    /// The paper's road (Section 6): straight, two-way, 1.5 km along +X,
    /// two 4 m lanes, 12.5 m/s.
    pub fn paper() -> Road {
        let path = ReferencePath::from_points(&[[0.0, 0.0], [PAPER_LENGTH_M, 0.0]])
            .expect("two distinct points");
        let plan_view = vec![PlanGeometry {
            s: 0.0,
            x: 0.0,
            y: 0.0,
            hdg: 0.0,
            length: PAPER_LENGTH_M,
            kind: GeometryKind::Line,
        }];
        Road::from_parts("paper", path, plan_view, None)
    }

    /// The Fig. 3 example's road: straight, 1.5 km, two 4 m lanes both
    /// along +s (lane −2 on the right, centre d = −6; lane −1 on the left,
    /// centre −2), 12.5 m/s.
    pub fn highway() -> Road {
        let mut road = Road::paper();
        road.lanes = LaneLayout::uniform(
            PAPER_LENGTH_M,
            &[],
            &[
                LaneSpec::driving(Direction::Same, PAPER_LANE_WIDTH_M, PAPER_SPEED_LIMIT_MPS),
                LaneSpec::driving(Direction::Same, PAPER_LANE_WIDTH_M, PAPER_SPEED_LIMIT_MPS),
            ],
        );
        road.id = "highway".into();
        road.name = "highway".into();
        road.source = "builtin:highway".into();
        road
    }

    /// The paper's cross-section on a curved 1.5 km road
    /// ([`paper_curved_plan_view`]).
    pub fn paper_curved() -> Road {
        let plan_view = paper_curved_plan_view();
        let (path, fit) = fit_plan_view(&plan_view).expect("valid built-in geometry");
        Road::from_parts("paper_curved", path, plan_view, Some(fit))
    }

    fn from_parts(
        name: &str,
        path: ReferencePath,
        plan_view: Vec<PlanGeometry>,
        fit: Option<crate::FitReport>,
    ) -> Road {
        let lanes = two_way_layout(path.length(), PAPER_LANE_WIDTH_M, PAPER_SPEED_LIMIT_MPS);
        Road {
            plan_view,
            fit,
            ..Road::flat(name, format!("builtin:{name}"), path, lanes)
        }
    }

    /// A flat road whose Π runs through `points`, with the given lane
    /// layout (built for Π's length by `layout`).
    pub fn through_points(
        id: &str,
        points: &[[f64; 2]],
        layout: impl FnOnce(f64) -> LaneLayout,
    ) -> Result<Road, RoadError> {
        let source = format!("points:{id}");
        let path = ReferencePath::from_points(points).map_err(|e| path_error(&source, id, e))?;
        let lanes = layout(path.length());
        Road::flat(id, source, path, lanes).validated()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_road_matches_section_6() {
        let r = Road::paper();
        assert_eq!(r.length(), 1500.0);
        let cs = r.cross_section(750.0);
        assert_eq!(cs.lanes.len(), 2);
        let right = cs.lane(-1).unwrap();
        assert_eq!(
            (right.width(), right.direction, right.speed_limit_mps),
            (4.0, Direction::Same, 12.5)
        );
        assert_eq!(cs.lane(1).unwrap().direction, Direction::Opposite);
        assert_eq!(r.path.max_abs_curvature(), 0.0);
    }

    #[test]
    fn curved_road_has_its_arcs() {
        let r = Road::paper_curved();
        assert!((r.length() - 1500.0).abs() < 1e-3);
        assert!((r.path.curvature(425.0) - 1.0 / 200.0).abs() < 1e-6);
        assert!((r.path.curvature(900.0) + 1.0 / 150.0).abs() < 1e-6);
        let fit = r.fit.unwrap();
        assert!(fit.max_position_error_m < 1e-6, "{fit:?}");
    }

    #[test]
    fn through_points_rejects_duplicates_and_roads_without_driving_lanes() {
        let e = Road::through_points("x", &[[0.0, 0.0], [0.0, 0.0]], |l| {
            two_way_layout(l, 3.5, 10.0)
        })
        .unwrap_err();
        assert!(e.to_string().contains("coincide"), "{e}");
        let e = Road::through_points("y", &[[0.0, 0.0], [10.0, 0.0]], |l| {
            LaneLayout::uniform(l, &[], &[])
        })
        .unwrap_err();
        assert!(e.to_string().contains("no driving lane"), "{e}");
        assert!(Road::builtin("nope").is_err());
    }
}
