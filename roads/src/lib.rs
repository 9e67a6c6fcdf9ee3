//! tvapf roads: the reference path Π, its Frenet frame, lane layout, speed
//! limits and OpenDRIVE import (paper Section 2.1).

pub mod builtin;
pub mod commonroad;
pub mod frenet;
pub mod lanes;
pub mod mesh;
pub mod opendrive;
mod opendrive_check;
pub mod path;
mod path_index;
pub mod plan_view;
pub mod profile;
mod quadrature;
pub mod road;
pub mod sight;
pub mod spline;
pub mod summary;

pub use frenet::{wrap_angle, CartesianPose, FrenetError, FrenetPoint};
pub use lanes::{
    h_c, CrossSection, Direction, Lane, LaneKind, LaneLayout, LaneSection, LaneSpan, LaneSpec,
    RoadEdges, SpeedLimit,
};
pub use mesh::{MeshOptions, SurfaceMesh};
pub use opendrive::{load_road, load_road_str, ImportOptions};
pub use path::{PathError, PathSample, ReferencePath};
pub use plan_view::{fit_plan_view, FitReport, GeometryKind, PlanGeometry};
pub use profile::{CubicPiece, Profile};
pub use road::{Road, RoadError, RoundTripReport, TrafficRule};
pub use sight::{in_sight, sight_limit, surface_point, SightOptions};
pub use summary::RoadSummary;
