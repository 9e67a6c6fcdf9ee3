//! Phantom actors: what may be hidden where the ego's view of a lane ends.
//!
//! The reachable sets (Eqs. 8–10) and the TVAPF (Eq. 7) cover the actors
//! the ego knows; a car beyond the edge of the visible region is not one of
//! them. For every lane whose traffic comes toward the ego, a phantom
//! oncoming "vehicle" fills the lane from the edge of the visible region
//! ahead to as far as the ego could drive within the horizon (`reach_m`),
//! and may drive toward the ego at up to the lane's speed limit or its
//! class's maximum, whichever is greater, or stand still. Its set (Eqs.
//! 8–10, the full speed range, not an envelope about a measured speed)
//! then holds every car that may be beyond the edge, however many: each is
//! at s(t) ∈ [edge − v_max·t, edge + reach], which is the phantom's body
//! swept over its set, and its field (Eq. 7) is a real actor's. A phantom
//! of a car's length would not do: once its near side had gone by, the
//! lane behind it would look empty although a second hidden car may come.
//! The perception detects an actor whenever its centre lies in the visible
//! region of its lane (`sim::perception`), so a hidden car's centre is
//! beyond the edge.
//!
//! For a lane of the ego's own direction whose view ends short of the
//! sensor's range because of the road itself (round a curve, over a crest),
//! a phantom stopped vehicle stands at the edge, so the Safe-Stop set
//! (Eqs. 16–17) holds against what may be stopped there.
//!
//! A detected actor does not remove the phantom of its lane: the phantom
//! stands where the view ends, behind every detected car, for the car that
//! may follow it unseen. When the car a phantom stood for comes into view
//! it is a real actor inside the region, and the phantom has moved on to
//! the new edge. Phantoms are made afresh at each instance from that
//! instance's view; they carry no commitment (`committed.rs`) and no V2X
//! intent.

use serde::{Deserialize, Serialize};

use crate::reachable::{ActorLimits, Direction};
use crate::tvapf::Actor;

/// Why the visible region of a lane ends where it does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SightLimit {
    /// The sensor's range.
    Range,
    /// The road ends there.
    RoadEnd,
    /// The road's own geometry: a curve or a crest (`roads::sight`).
    Road,
    /// Another vehicle's body.
    Vehicle,
}

/// How far along one lane the ego sees, ahead and behind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct VisibleLane {
    pub lane_id: i32,
    /// The lane's direction of travel relative to Π.
    pub direction: Direction,
    /// Offset of the lane's centre at the ego [m].
    pub d_m: f64,
    /// Width of the lane at the ego [m].
    pub width_m: f64,
    /// Speed limit of the lane at the ego [m/s].
    pub speed_limit_mps: f64,
    /// [s_from, s_to]: what the ego sees of the lane [m].
    pub s_from_m: f64,
    pub s_to_m: f64,
    /// Why the view ends at `s_to_m` (ahead) and at `s_from_m` (behind).
    pub limit_ahead: SightLimit,
    pub limit_behind: SightLimit,
}

impl VisibleLane {
    /// Whether a point at (s, d) lies in this lane's visible region.
    pub fn sees(&self, s: f64, d: f64) -> bool {
        (d - self.d_m).abs() <= 0.5 * self.width_m && self.spans(s)
    }

    /// Whether station s lies in [s_from, s_to] (to rounding).
    pub fn spans(&self, s: f64) -> bool {
        s >= self.s_from_m - 1e-9 && s <= self.s_to_m + 1e-9
    }
}

/// Whether and how the planner adds phantoms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhantomConfig {
    /// Off reproduces the paper literally (only detected actors).
    pub enabled: bool,
    /// The phantom vehicle's size [m]: its width, and the length it has
    /// at the least.
    pub length_m: f64,
    pub width_m: f64,
    /// The class limits a hidden vehicle obeys (Table 1); an oncoming
    /// phantom's top speed is raised to the lane's limit where that is
    /// higher.
    pub limits: ActorLimits,
}

impl Default for PhantomConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            length_m: 4.8,
            width_m: 1.9,
            limits: ActorLimits::default(),
        }
    }
}

impl PhantomConfig {
    /// Checks ranges; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let l = &self.limits;
        let checks = [
            (
                "phantoms.length_m",
                self.length_m > 0.0 && self.length_m.is_finite(),
            ),
            (
                "phantoms.width_m",
                self.width_m > 0.0 && self.width_m.is_finite(),
            ),
            (
                "phantoms.limits.speed_max_mps",
                l.speed_max_mps.is_finite() && l.speed_max_mps >= l.speed_min_mps.max(0.0),
            ),
            (
                "phantoms.limits.accel_min_mps2",
                l.accel_min_mps2.is_finite() && l.accel_min_mps2 < 0.0,
            ),
            (
                "phantoms.limits.accel_max_mps2",
                l.accel_max_mps2.is_finite() && l.accel_max_mps2 > 0.0,
            ),
        ];
        match checks.iter().find(|(_, ok)| !ok) {
            Some((field, _)) => Err(format!("{field}: out of range in {self:?}")),
            None => Ok(()),
        }
    }
}

/// A phantom's braking limit [m/s²]: its set's far side stays put (it
/// covers a hidden car standing there), within 14²/(2·50) ≈ 2 m.
pub const PHANTOM_DECEL_MPS2: f64 = -50.0;

/// The prefix of every phantom's id.
pub const PHANTOM_PREFIX: &str = "phantom";

/// Where the ego is and how far it may go: what the phantoms must cover.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoReach {
    /// Arc length of the ego [m]; it drives toward +s.
    pub s_m: f64,
    /// The farthest beyond the edge a hidden car matters: what the ego
    /// can drive within the horizon [m].
    pub reach_m: f64,
}

impl EgoReach {
    /// For a horizon of `horizon_s` at speeds up to `speed_max_mps`.
    pub fn new(s_m: f64, horizon_s: f64, speed_max_mps: f64) -> Self {
        Self {
            s_m,
            reach_m: horizon_s * speed_max_mps,
        }
    }
}

/// The phantoms of one instance, given what the ego sees.
pub fn phantoms(visible: &[VisibleLane], ego: EgoReach, config: &PhantomConfig) -> Vec<Actor> {
    if !config.enabled {
        return Vec::new();
    }
    visible
        .iter()
        .filter_map(|lane| phantom_of(lane, ego, config))
        .collect()
}

/// `detected` with the phantoms of `visible` after them.
pub fn with_phantoms(
    detected: &[Actor],
    visible: &[VisibleLane],
    ego: EgoReach,
    config: &PhantomConfig,
) -> Vec<Actor> {
    let mut all = detected.to_vec();
    all.extend(phantoms(visible, ego, config));
    all
}

/// The phantom a lane needs ahead of the ego, if any.
fn phantom_of(lane: &VisibleLane, ego: EgoReach, config: &PhantomConfig) -> Option<Actor> {
    let edge = lane.s_to_m;
    if lane.limit_ahead == SightLimit::RoadEnd || edge <= ego.s_m {
        return None;
    }
    let mut limits = config.limits;
    let (direction, speed, kind) = match lane.direction {
        Direction::Opposite | Direction::Both => {
            let top = limits.speed_max_mps.max(lane.speed_limit_mps);
            limits.speed_max_mps = top;
            (Direction::Opposite, top, "oncoming")
        }
        Direction::Same if lane.limit_ahead == SightLimit::Road => {
            // Stopped, and staying so: its set is the point where it stands.
            limits.speed_min_mps = 0.0;
            limits.speed_max_mps = 0.0;
            (Direction::Same, 0.0, "stopped")
        }
        Direction::Same => return None,
    };
    limits.speed_min_mps = 0.0;
    // Its set is the union over every hidden car's speed: the near side
    // comes at the top speed from the start, and the far side stays
    // where it is (a car that is stopped there), which a braking limit
    // far beyond any car's gives.
    limits.accel_min_mps2 = PHANTOM_DECEL_MPS2;
    // From the edge to where the ego's reach ends, and a car's length at
    // the least.
    let length = (ego.s_m + ego.reach_m - edge).max(0.0) + config.length_m;
    let mut a = Actor::new(
        &format!("{PHANTOM_PREFIX}:{kind}:{}", lane.lane_id),
        edge + 0.5 * length,
        lane.d_m,
        speed,
        direction,
    );
    a.length_m = length;
    a.width_m = config.width_m;
    a.limits = limits;
    a.phantom = true;
    Some(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lane(direction: Direction, d_m: f64, s_to_m: f64, limit_ahead: SightLimit) -> VisibleLane {
        VisibleLane {
            lane_id: if d_m > 0.0 { 1 } else { -1 },
            direction,
            d_m,
            width_m: 3.5,
            speed_limit_mps: 13.9,
            s_from_m: 0.0,
            s_to_m,
            limit_ahead,
            limit_behind: SightLimit::Range,
        }
    }

    fn view(limit_own: SightLimit) -> Vec<VisibleLane> {
        vec![
            lane(Direction::Same, -1.75, 300.0, limit_own),
            lane(Direction::Opposite, 1.75, 300.0, SightLimit::Range),
        ]
    }

    const EGO: EgoReach = EgoReach {
        s_m: 100.0,
        reach_m: 400.0,
    };

    #[test]
    fn an_oncoming_phantom_stands_at_the_edge_with_the_full_speed_range() {
        let p = phantoms(&view(SightLimit::Range), EGO, &PhantomConfig::default());
        assert_eq!(p.len(), 1, "{p:?}");
        let a = &p[0];
        assert!(a.phantom && a.direction == Direction::Opposite);
        // It fills the lane from the edge to the ego's reach (500 m).
        assert!((a.s - 0.5 * a.length_m - 300.0).abs() < 1e-9, "{a:?}");
        assert!((a.s + 0.5 * a.length_m - 504.8).abs() < 1e-9, "{a:?}");
        assert_eq!(a.d, 1.75);
        // The lane's limit (13.9) is above the class's (12.5).
        assert_eq!(a.speed_mps, 13.9);
        assert_eq!(a.limits.speed_max_mps, 13.9);
        // A hidden car may also stand still: no envelope about 13.9.
        assert_eq!(a.speed_band(3.0), (0.0, 13.9));
    }

    #[test]
    fn the_own_lane_gets_a_stopped_phantom_only_where_the_road_hides_it() {
        let c = PhantomConfig::default();
        let p = phantoms(&view(SightLimit::Road), EGO, &c);
        let stopped: Vec<_> = p
            .iter()
            .filter(|a| a.direction == Direction::Same)
            .collect();
        assert_eq!(stopped.len(), 1);
        assert_eq!(stopped[0].speed_mps, 0.0);
        assert_eq!(stopped[0].speed_band(3.0), (0.0, 0.0));
        for limit in [SightLimit::Range, SightLimit::Vehicle, SightLimit::RoadEnd] {
            let p = phantoms(&view(limit), EGO, &c);
            assert!(
                p.iter().all(|a| a.direction == Direction::Opposite),
                "{limit:?}"
            );
        }
    }

    #[test]
    fn detected_cars_keep_the_phantom_behind_them_and_off_means_none() {
        let c = PhantomConfig::default();
        let car = Actor::new("O1", 250.0, 1.75, 8.0, Direction::Opposite);
        let all = with_phantoms(
            std::slice::from_ref(&car),
            &view(SightLimit::Range),
            EGO,
            &c,
        );
        assert_eq!(all.len(), 2);
        assert_eq!(all[0], car);
        assert!(all[1].phantom && (all[1].s - 0.5 * all[1].length_m - 300.0).abs() < 1e-9);
        let off = PhantomConfig {
            enabled: false,
            ..c
        };
        assert!(phantoms(&view(SightLimit::Road), EGO, &off).is_empty());
    }

    #[test]
    fn where_the_road_ends_in_view_nothing_is_hidden() {
        let v = vec![lane(Direction::Opposite, 1.75, 300.0, SightLimit::RoadEnd)];
        assert!(phantoms(&v, EGO, &PhantomConfig::default()).is_empty());
        // Nor beyond a view that ends behind the ego.
        let v = vec![lane(Direction::Opposite, 1.75, 90.0, SightLimit::Vehicle)];
        assert!(phantoms(&v, EGO, &PhantomConfig::default()).is_empty());
    }

    #[test]
    fn sees_is_the_lane_and_the_interval() {
        let l = lane(Direction::Opposite, 1.75, 300.0, SightLimit::Range);
        assert!(l.sees(300.0, 1.75) && l.sees(0.0, 0.1));
        assert!(!l.sees(300.1, 1.75) && !l.sees(100.0, -0.1));
    }

    #[test]
    fn the_config_is_checked_by_field() {
        let mut c = PhantomConfig::default();
        assert!(c.validate().is_ok());
        c.limits.accel_min_mps2 = f64::NAN;
        assert!(c
            .validate()
            .unwrap_err()
            .contains("phantoms.limits.accel_min_mps2"));
        c = PhantomConfig {
            length_m: 0.0,
            ..Default::default()
        };
        assert!(c.validate().unwrap_err().contains("phantoms.length_m"));
    }
}
