//! Phantom actors: what may be hidden where the ego's view of a lane ends.
//!
//! The reachable sets (Eqs. 8–10) and the TVAPF (Eq. 7) cover the actors
//! the ego knows; a car beyond the edge of the visible region is not one of
//! them. For every lane whose traffic comes toward the ego, a phantom
//! oncoming vehicle stands just beyond the edge of the visible region ahead
//! and drives toward the ego at the lane's speed limit or its class's
//! maximum, whichever is greater; it gets the same reachable set and the
//! same field as a real actor, so no plan can meet a hidden car there: the
//! phantom's zone starts at the edge and its near side comes toward the
//! ego at the fastest speed a hidden car may have, and the ego, staying on
//! its side of the zone, stays clear of every car that may be beyond it.
//! For a lane of the ego's own direction whose view ends short of the
//! sensor's range because of the road itself (round a curve, over a crest),
//! a phantom stopped vehicle stands at the edge, so the Safe-Stop set
//! (Eqs. 16–17) holds against what may be stopped there.
//!
//! A detected actor of the lane's direction between the ego and the edge
//! replaces the phantom: a car hidden behind it cannot pass it in its own
//! lane, so it reaches no place the detected one does not reach first.
//! Phantoms are made afresh at each instance from that instance's view;
//! they carry no commitment (`committed.rs`) and no V2X intent.

use serde::{Deserialize, Serialize};

use crate::reachable::{ActorLimits, Direction};
use crate::tvapf::Actor;

/// Why the visible region of a lane ends where it does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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

/// Whether and how the planner adds phantoms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhantomConfig {
    /// Off reproduces the paper literally (only detected actors).
    pub enabled: bool,
    /// The phantom vehicle's size [m].
    pub length_m: f64,
    pub width_m: f64,
}

impl Default for PhantomConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            length_m: 4.8,
            width_m: 1.9,
        }
    }
}

/// The prefix of every phantom's id.
pub const PHANTOM_PREFIX: &str = "phantom";

/// The phantoms of one instance for an ego at arc length `ego_s` moving
/// toward +s, given what it sees and what it detected; `limits` are the
/// class limits a hidden vehicle obeys.
pub fn phantoms(
    visible: &[VisibleLane],
    detected: &[Actor],
    ego_s: f64,
    limits: &ActorLimits,
    config: &PhantomConfig,
) -> Vec<Actor> {
    if !config.enabled {
        return Vec::new();
    }
    visible
        .iter()
        .filter_map(|lane| phantom_of(lane, detected, ego_s, limits, config))
        .collect()
}

/// The phantom a lane needs ahead of the ego, if any.
fn phantom_of(
    lane: &VisibleLane,
    detected: &[Actor],
    ego_s: f64,
    limits: &ActorLimits,
    config: &PhantomConfig,
) -> Option<Actor> {
    let edge = lane.s_to_m;
    if lane.limit_ahead == SightLimit::RoadEnd || edge <= ego_s {
        return None;
    }
    let (direction, speed, kind) = match lane.direction {
        Direction::Opposite | Direction::Both => (
            Direction::Opposite,
            limits.speed_max_mps.max(lane.speed_limit_mps),
            "oncoming",
        ),
        Direction::Same if lane.limit_ahead == SightLimit::Road => {
            (Direction::Same, 0.0, "stopped")
        }
        Direction::Same => return None,
    };
    let in_lane = |a: &Actor| (a.d - lane.d_m).abs() < 0.5 * lane.width_m;
    let stands_in = detected.iter().any(|a| {
        !a.phantom
            && a.direction == direction
            && in_lane(a)
            && a.s > ego_s
            && a.s <= edge + config.length_m
    });
    if stands_in {
        return None;
    }
    let mut a = Actor::new(
        &format!("{PHANTOM_PREFIX}:{kind}:{}", lane.lane_id),
        edge + 0.5 * config.length_m,
        lane.d_m,
        speed,
        direction,
    );
    a.length_m = config.length_m;
    a.width_m = config.width_m;
    a.limits = *limits;
    if direction == Direction::Same {
        // Stopped, and staying so: its set is the point where it stands.
        a.limits.speed_min_mps = 0.0;
        a.limits.speed_max_mps = 0.0;
    }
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

    #[test]
    fn an_oncoming_phantom_stands_beyond_the_edge_at_the_fastest_speed() {
        let limits = ActorLimits::default();
        let p = phantoms(
            &view(SightLimit::Range),
            &[],
            100.0,
            &limits,
            &PhantomConfig::default(),
        );
        assert_eq!(p.len(), 1, "{p:?}");
        let a = &p[0];
        assert!(a.phantom && a.direction == Direction::Opposite);
        assert_eq!(a.s, 300.0 + 2.4);
        assert_eq!(a.d, 1.75);
        // The lane's limit (13.9) is above the class's (12.5).
        assert_eq!(a.speed_mps, 13.9);
    }

    #[test]
    fn the_own_lane_gets_a_stopped_phantom_only_where_the_road_hides_it() {
        let limits = ActorLimits::default();
        let c = PhantomConfig::default();
        let p = phantoms(&view(SightLimit::Road), &[], 100.0, &limits, &c);
        let stopped: Vec<_> = p
            .iter()
            .filter(|a| a.direction == Direction::Same)
            .collect();
        assert_eq!(stopped.len(), 1);
        assert_eq!(stopped[0].speed_mps, 0.0);
        assert_eq!(stopped[0].limits.speed_max_mps, 0.0);
        for limit in [SightLimit::Range, SightLimit::Vehicle, SightLimit::RoadEnd] {
            let p = phantoms(&view(limit), &[], 100.0, &limits, &c);
            assert!(
                p.iter().all(|a| a.direction == Direction::Opposite),
                "{limit:?}"
            );
        }
    }

    #[test]
    fn a_detected_oncoming_car_in_view_replaces_the_phantom_and_off_means_none() {
        let limits = ActorLimits::default();
        let c = PhantomConfig::default();
        let car = Actor::new("O1", 250.0, 1.75, 8.0, Direction::Opposite);
        assert!(phantoms(
            &view(SightLimit::Range),
            std::slice::from_ref(&car),
            100.0,
            &limits,
            &c
        )
        .is_empty());
        // Behind the ego, or in the other lane, it stands in for nothing.
        let behind = Actor::new("O1", 50.0, 1.75, 8.0, Direction::Opposite);
        let lead = Actor::new("L1", 150.0, -1.75, 5.0, Direction::Same);
        assert_eq!(
            phantoms(
                &view(SightLimit::Range),
                &[behind, lead],
                100.0,
                &limits,
                &c
            )
            .len(),
            1
        );
        let off = PhantomConfig {
            enabled: false,
            ..c
        };
        assert!(phantoms(&view(SightLimit::Road), &[], 100.0, &limits, &off).is_empty());
    }

    #[test]
    fn where_the_road_ends_in_view_nothing_is_hidden() {
        let limits = ActorLimits::default();
        let v = vec![lane(Direction::Opposite, 1.75, 300.0, SightLimit::RoadEnd)];
        assert!(phantoms(&v, &[], 100.0, &limits, &PhantomConfig::default()).is_empty());
    }
}
