//! CommonRoad scenarios: the file ([`document`]) and its lanelet network
//! as a [`Road`] ([`network`]), the same type the OpenDRIVE import and the
//! built-in roads give.

pub mod document;
pub mod network;

pub use document::{
    Document, DocumentError, GoalState, Interval, Obstacle, PlanningProblem, Shape,
};
pub use network::{road_from_document, LaneletLane, LaneletRoad};

use std::path::Path;

use crate::road::{Road, RoadError};

/// Loads a CommonRoad file's road: the lanelets along the first planning
/// problem's start (see [`network`]).
pub fn load_road(path: &Path) -> Result<Road, RoadError> {
    let doc = document::load(path).map_err(|e| RoadError::Unreadable {
        source_name: path.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(road_from_document(&doc)?.road)
}

/// `../shared/data` beside the workspace, or `TVAPF_SHARED_DATA`.
#[cfg(test)]
pub(crate) fn shared_data() -> std::path::PathBuf {
    use std::path::PathBuf;
    std::env::var_os("TVAPF_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"))
}
