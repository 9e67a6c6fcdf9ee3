//! What the ego knows at an LTP instance ([`Percept`]): the region it can
//! see, per lane, and the actors detected in it, with the V2X intents of
//! those that broadcast one. [`Perception`] is the seam; [`RangeSensor`]
//! is the paper's sensor: every actor whose footprint centre lies within a
//! range along Π is known by its actual state (Section 6: "only the actual
//! state of the surrounding vehicles in the ego vehicle sensor range is
//! known").

use planner::reachable::V2xIntent;
use planner::tvapf::Actor;
use roads::{Direction, Road};

use crate::world::WorldView;

/// How far along Π the ego sees in one lane: [s_from, s_to] [m].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct VisibleLane {
    pub lane_id: i32,
    pub direction: Direction,
    pub s_from_m: f64,
    pub s_to_m: f64,
}

/// What the ego knows at an instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Percept {
    pub t_s: f64,
    /// The visible region, per lane at the ego's position.
    pub visible: Vec<VisibleLane>,
    /// The detected actors (V2X intents attached), with the index of the
    /// scenario actor each one is.
    pub actors: Vec<(usize, Actor)>,
}

impl Percept {
    /// The detected actors as the planner takes them.
    pub fn planner_actors(&self) -> Vec<Actor> {
        self.actors.iter().map(|(_, a)| a.clone()).collect()
    }
}

/// A V2X message as an actor broadcasts it: its speed plan from now.
#[derive(Debug, Clone, PartialEq)]
pub struct Broadcast {
    pub speed_plan: Vec<[f64; 2]>,
}

/// What the ego can know of the world.
pub trait Perception: Send {
    /// The percept at `view.t_s`; `broadcasts[i]` is what actor i sends
    /// over V2X (`None` when it sends nothing).
    fn perceive(
        &mut self,
        road: &Road,
        view: &WorldView,
        broadcasts: &[Option<Broadcast>],
    ) -> Percept;
}

/// The paper's sensor: a range along Π around the ego, and V2X messages
/// received with a fixed latency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeSensor {
    /// [m]
    pub range_m: f64,
    /// Age of a V2X message when the planner uses it [s].
    pub v2x_latency_s: f64,
}

impl RangeSensor {
    /// [s_ego − range, s_ego + range] in every lane, within the road.
    fn visible(&self, road: &Road, ego_s: f64) -> Vec<VisibleLane> {
        let cs = road.cross_section(ego_s.clamp(0.0, road.length()));
        cs.driving_lanes()
            .map(|l| VisibleLane {
                lane_id: l.id,
                direction: l.direction,
                s_from_m: (ego_s - self.range_m).max(0.0),
                s_to_m: (ego_s + self.range_m).min(road.length()),
            })
            .collect()
    }
}

impl Perception for RangeSensor {
    fn perceive(
        &mut self,
        road: &Road,
        view: &WorldView,
        broadcasts: &[Option<Broadcast>],
    ) -> Percept {
        let ego_s = view.ego.rear.map_or(0.0, |r| r.s);
        let mut actors = Vec::new();
        for (i, v) in view.present() {
            let Some(c) = v.centre else { continue };
            if (c.s - ego_s).abs() > self.range_m {
                continue;
            }
            let mut actor = Actor::new(&v.id, c.s, c.d, v.state.speed_mps.max(0.0), v.direction);
            actor.length_m = v.length_m();
            actor.width_m = v.width_m();
            if let Some(Some(b)) = broadcasts.get(i) {
                actor.intent = Some(V2xIntent {
                    age_s: self.v2x_latency_s,
                    speed_profile: b.speed_plan.clone(),
                });
            }
            actors.push((i, actor));
        }
        Percept {
            t_s: view.t_s,
            visible: self.visible(road, ego_s),
            actors,
        }
    }
}
