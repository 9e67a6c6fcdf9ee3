//! A road: Π, its lanes, its elevation, and where it came from.

use crate::frenet::{FrenetError, FrenetPoint};
use crate::lanes::{CrossSection, LaneLayout, LaneSection};
use crate::path::{PathError, ReferencePath};
use crate::plan_view::{FitReport, PlanGeometry};
use crate::profile::Profile;

/// Why a road could not be built or loaded. Every variant names its source
/// (a file path, or `builtin:NAME`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoadError {
    #[error("{source_name}: {message}")]
    Unreadable {
        source_name: String,
        message: String,
    },
    #[error("{source_name}: no road with id \"{road}\"; the file has: {available}")]
    NoSuchRoad {
        source_name: String,
        road: String,
        available: String,
    },
    #[error("{source_name}: road \"{road}\": {message}")]
    Invalid {
        source_name: String,
        road: String,
        message: String,
    },
    #[error("{source_name}: road \"{road}\": reference path: {error}")]
    Path {
        source_name: String,
        road: String,
        error: PathError,
    },
}

/// Which side of the road carries traffic along +s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrafficRule {
    RightHand,
    LeftHand,
}

/// Π plus everything the planner and the physics world need to know about
/// the road around it.
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    /// The road's id (OpenDRIVE `<road id>`, or the built-in's name).
    pub id: String,
    pub name: String,
    /// File path, or `builtin:NAME`.
    pub source: String,
    pub path: ReferencePath,
    pub lanes: LaneLayout,
    /// Height of Π above the world's z = 0 [m], as a function of s.
    pub elevation: Profile,
    /// Roll of the cross-section about Π, positive when the road falls to
    /// the right [rad] (OpenDRIVE's superelevation).
    pub superelevation: Profile,
    /// The analytic geometry Π was fitted to, when there is one.
    pub plan_view: Vec<PlanGeometry>,
    /// How closely Π follows `plan_view`.
    pub fit: Option<FitReport>,
    pub traffic_rule: TrafficRule,
    /// What the importer noticed but could read past.
    pub warnings: Vec<String>,
}

/// The outcome of a Frenet round-trip check over a grid.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct RoundTripReport {
    /// Largest |(s, d) → T_fc → T_cf − (s, d)| [m].
    pub max_error_m: f64,
    /// Grid points checked.
    pub points: usize,
    /// Grid points where either transform returned an error.
    pub failures: usize,
    /// Spacing of the grid in s [m].
    pub s_step_m: f64,
    /// Offsets checked across the road at each s.
    pub d_samples: usize,
}

impl Road {
    /// A flat right-hand-traffic road along `path` with `lanes` and no
    /// analytic plan view (not yet validated).
    pub(crate) fn flat(id: &str, source: String, path: ReferencePath, lanes: LaneLayout) -> Road {
        Road {
            id: id.to_string(),
            name: id.to_string(),
            source,
            path,
            lanes,
            elevation: Profile::default(),
            superelevation: Profile::default(),
            plan_view: Vec::new(),
            fit: None,
            traffic_rule: TrafficRule::RightHand,
            warnings: Vec::new(),
        }
    }

    /// Assembles a road and checks that it can carry traffic: no lane of
    /// negative width, and a driving lane of positive width somewhere. A
    /// lane section without one is a warning (the planner treats it as off
    /// the road, see [`Road::drivable_end_m`]).
    pub(crate) fn validated(mut self) -> Result<Self, RoadError> {
        let invalid = |message: String| RoadError::Invalid {
            source_name: self.source.clone(),
            road: self.id.clone(),
            message,
        };
        if let Some(message) = crate::opendrive_check::negative_width(&self.lanes) {
            return Err(invalid(message));
        }
        let bare: Vec<&LaneSection> = self
            .lanes
            .sections
            .iter()
            .filter(|sec| !self.lanes.section_drivable(sec))
            .collect();
        if bare.len() == self.lanes.sections.len() {
            return Err(invalid("no driving lane of positive width".into()));
        }
        let warnings: Vec<String> = bare
            .iter()
            .map(|sec| {
                format!(
                    "no driving lane of positive width on s = {} to {} m",
                    sec.s_start, sec.s_end
                )
            })
            .collect();
        self.warnings.extend(warnings);
        Ok(self)
    }

    /// Where the last lane section with a driving lane ends [m]: the
    /// planner's road ends there even when Π goes on.
    pub fn drivable_end_m(&self) -> f64 {
        self.lanes
            .drivable_end_m()
            .map_or(0.0, |s| s.min(self.length()))
    }

    /// See [`LaneLayout::nearest_drivable_s`].
    pub fn nearest_drivable_s(&self, s: f64) -> Option<f64> {
        self.lanes.nearest_drivable_s(s)
    }

    /// Arc length of Π [m].
    pub fn length(&self) -> f64 {
        self.path.length()
    }

    /// The lanes at s.
    pub fn cross_section(&self, s: f64) -> CrossSection {
        self.lanes.cross_section(s)
    }

    /// Height of the road surface at (s, d) [m].
    pub fn height(&self, s: f64, d: f64) -> f64 {
        self.elevation.value(s) + d * self.superelevation.value(s).tan()
    }

    /// T_cf near a guess; see [`ReferencePath::to_frenet_near`].
    pub fn to_frenet_near(&self, x: f64, y: f64, s_guess: f64) -> Result<FrenetPoint, FrenetError> {
        self.path.to_frenet_near(x, y, s_guess)
    }

    /// Lateral extent of all lanes at s: (rightmost boundary, leftmost
    /// boundary) [m].
    pub fn paved_extent(&self, s: f64) -> (f64, f64) {
        let cs = self.cross_section(s);
        let lo = cs
            .lanes
            .iter()
            .map(|l| l.d_right)
            .fold(f64::INFINITY, f64::min);
        let hi = cs
            .lanes
            .iter()
            .map(|l| l.d_left)
            .fold(f64::NEG_INFINITY, f64::max);
        if lo.is_finite() {
            (lo, hi)
        } else {
            (0.0, 0.0)
        }
    }

    /// Checks T_cf ∘ T_fc = id on a grid: every `s_step_m` along Π, and
    /// `d_samples` offsets spread over the paved width at each s, using the
    /// global search of T_cf (no guess).
    pub fn frenet_round_trip(&self, s_step_m: f64, d_samples: usize) -> RoundTripReport {
        let n = (self.length() / s_step_m).ceil().max(1.0) as usize;
        let mut report = RoundTripReport {
            s_step_m,
            d_samples,
            ..RoundTripReport::default()
        };
        for i in 0..=n {
            let s = self.length() * i as f64 / n as f64;
            // T_fc at s for every offset: one sample of Π.
            let q = self.path.sample(s);
            let (lo, hi) = self.paved_extent(s);
            for j in 0..d_samples {
                let d = if d_samples == 1 {
                    0.0
                } else {
                    lo + (hi - lo) * j as f64 / (d_samples - 1) as f64
                };
                report.points += 1;
                let back = crate::frenet::offset(&q, d).and_then(|c| self.path.to_frenet(c.x, c.y));
                match back {
                    Ok(f) => report.max_error_m = report.max_error_m.max((f.s - s).hypot(f.d - d)),
                    Err(_) => report.failures += 1,
                }
            }
        }
        report
    }
}

pub(crate) fn path_error(source: &str, road: &str, error: PathError) -> RoadError {
    RoadError::Path {
        source_name: source.to_string(),
        road: road.to_string(),
        error,
    }
}
