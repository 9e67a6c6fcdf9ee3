//! What the ego knows at an LTP instance ([`Percept`]): the region it can
//! see, per lane, and the actors detected in it, with the V2X intents of
//! those that broadcast one. [`Perception`] is the seam; [`RangeSensor`]
//! is the paper's sensor (Section 6: "only the actual state of the
//! surrounding vehicles in the ego vehicle sensor range is known") with
//! what a real sensor cannot see through: the road's own geometry (a
//! curve, a crest: `roads::sight`) and other vehicles' bodies.
//!
//! One rule ties detection to the region: an actor is detected whenever
//! its footprint centre lies in the visible region of its lane (and also
//! when it is in plain sight beyond it). So a car the ego does not know
//! has its centre beyond the edge of the region, where the planner's
//! phantom stands (`planner::phantoms`), and the phantom's reachable set
//! holds it.

use nalgebra::{Isometry3, Point3};
use planner::reachable::V2xIntent;
use planner::tvapf::Actor;
use roads::{surface_point, FrenetPoint, Road, SightOptions};

use crate::world::{VehicleView, WorldView};

pub use planner::phantoms::{SightLimit, VisibleLane};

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
/// received with a fixed latency; it sees along sight lines from
/// `sight.eye_height_m` above the road at the ego's centre, which the
/// road's surface, its roadside and other vehicles' boxes may block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeSensor {
    /// [m]
    pub range_m: f64,
    /// Age of a V2X message when the planner uses it [s].
    pub v2x_latency_s: f64,
    /// The sight lines (eye = the sensor's height).
    pub sight: SightOptions,
}

/// Height of a roof-mounted sensor above the road [m].
pub const SENSOR_HEIGHT_M: f64 = 1.8;

impl RangeSensor {
    /// A sensor of `range_m` at [`SENSOR_HEIGHT_M`], `roads::sight`'s
    /// defaults otherwise.
    pub fn new(range_m: f64, v2x_latency_s: f64) -> Self {
        Self {
            range_m,
            v2x_latency_s,
            sight: SightOptions {
                eye_height_m: SENSOR_HEIGHT_M,
                ..SightOptions::default()
            },
        }
    }

    /// Per driving lane at the ego: what it sees ahead and behind.
    pub fn visible(&self, road: &Road, view: &WorldView) -> Vec<VisibleLane> {
        let occluders: Vec<&VehicleView> = view.present().map(|(_, v)| v).collect();
        self.visible_from(road, view, &self.eye(road, view), &occluders)
    }

    /// [`Self::visible`] from a given sensor among given occluders.
    fn visible_from(
        &self,
        road: &Road,
        view: &WorldView,
        eye: &Eye,
        occluders: &[&VehicleView],
    ) -> Vec<VisibleLane> {
        let ego_s = view.ego.rear.map_or(0.0, |r| r.s);
        let cs = road.cross_section(ego_s.clamp(0.0, road.length()));
        cs.driving_lanes()
            .map(|l| {
                let d = l.centre();
                let (s_to_m, limit_ahead) = self.edge_ahead(road, eye, occluders, d, ego_s);
                let (s_from_m, limit_behind) = self.range_edge(road, ego_s, false);
                VisibleLane {
                    lane_id: l.id,
                    direction: l.direction,
                    d_m: d,
                    width_m: l.width(),
                    speed_limit_mps: l.speed_limit_mps,
                    s_from_m,
                    s_to_m,
                    limit_ahead,
                    limit_behind,
                }
            })
            .collect()
    }

    /// The sensor: above the ego's footprint centre.
    fn eye(&self, road: &Road, view: &WorldView) -> Eye {
        let at = view.ego.centre.or(view.ego.rear).unwrap_or(FrenetPoint {
            s: view.ego.rear.map_or(0.0, |r| r.s),
            d: 0.0,
        });
        Eye {
            at,
            point: surface_point(road, at.s, at.d, self.sight.eye_height_m),
        }
    }

    /// Where the range (from the rear axle at `ego_s`) or the road's end
    /// ends the view toward +s (`ahead`) or −s. Behind the ego this is the
    /// whole region: nothing there stands in for a phantom, and seeing
    /// more of it only detects more.
    fn range_edge(&self, road: &Road, ego_s: f64, ahead: bool) -> (f64, SightLimit) {
        let len = road.length();
        let reach = if ahead {
            ego_s + self.range_m
        } else {
            ego_s - self.range_m
        };
        if (0.0..=len).contains(&reach) {
            (reach, SightLimit::Range)
        } else {
            (reach.clamp(0.0, len), SightLimit::RoadEnd)
        }
    }

    /// Where the view of the lane at offset `d` ends ahead, and why: the
    /// range (from the rear axle at `ego_s`), the road's end, its
    /// geometry, then the first point a vehicle hides.
    fn edge_ahead(
        &self,
        road: &Road,
        eye: &Eye,
        occluders: &[&VehicleView],
        d: f64,
        ego_s: f64,
    ) -> (f64, SightLimit) {
        let (mut far, mut limit) = self.range_edge(road, ego_s, true);
        let s0 = eye.at.s.clamp(0.0, road.length());
        let road_edge = roads::sight_limit(road, eye.at, d, true, (far - s0).abs(), &self.sight);
        if (road_edge - far).abs() > 1e-6 {
            (far, limit) = (road_edge, SightLimit::Road);
        }
        // The region runs up to the first hidden station: a vehicle seen
        // there (the one that hides what is beyond it) has its centre short
        // of it, since the stations inside its own footprint are clear.
        if let Some(hidden) = self.first_hidden(road, eye, occluders, d, s0, far) {
            (far, limit) = (hidden, SightLimit::Vehicle);
        }
        (far, limit)
    }

    /// The first station of the lane at offset `d`, stepping from `s0`
    /// toward `far`, whose target point a vehicle's box hides.
    fn first_hidden(
        &self,
        road: &Road,
        eye: &Eye,
        occluders: &[&VehicleView],
        d: f64,
        s0: f64,
        far: f64,
    ) -> Option<f64> {
        let eye_point = eye.point?;
        if occluders.is_empty() || self.sight.step_m <= 0.0 {
            return None;
        }
        let n = ((far - s0).abs() / self.sight.step_m).ceil() as usize;
        (1..=n)
            .map(|k| {
                let f = (k as f64 * self.sight.step_m / (far - s0).abs()).min(1.0);
                s0 + f * (far - s0)
            })
            .find(|&s| {
                surface_point(road, s, d, self.sight.target_height_m)
                    .is_some_and(|target| hidden(eye_point, target, occluders))
            })
    }
}

/// Where the sensor is: its foot on Π and its point in the world [m].
struct Eye {
    at: FrenetPoint,
    point: Option<[f64; 3]>,
}

/// Whether a vehicle's box blocks the sight line eye → target; a vehicle
/// whose footprint holds the target is what is seen there, not a blocker.
fn hidden(eye: [f64; 3], target: [f64; 3], occluders: &[&VehicleView]) -> bool {
    occluders.iter().any(|v| {
        let (a, b) = (to_local(&v.footprint, eye), to_local(&v.footprint, target));
        let h = v.half_extents_m;
        let holds_target = b.x.abs() <= h[0] && b.y.abs() <= h[1];
        !holds_target && segment_hits_box(a, b, h)
    })
}

/// A world point in the frame of `iso`.
fn to_local(iso: &Isometry3<f64>, p: [f64; 3]) -> Point3<f64> {
    iso.inverse_transform_point(&Point3::new(p[0], p[1], p[2]))
}

/// Slab test: whether the segment a → b (in the box's frame) meets the
/// box of half extents `h` centred at the origin.
fn segment_hits_box(a: Point3<f64>, b: Point3<f64>, h: [f64; 3]) -> bool {
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for i in 0..3 {
        let (p, q) = (a[i], b[i] - a[i]);
        if q.abs() < 1e-12 {
            if p.abs() > h[i] {
                return false;
            }
            continue;
        }
        let (u, w) = ((-h[i] - p) / q, (h[i] - p) / q);
        t0 = t0.max(u.min(w));
        t1 = t1.min(u.max(w));
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// The region that decides whether an actor at (s, d) is detected: its
/// lane's, or off the lanes the nearest lane's.
fn region_of(visible: &[VisibleLane], d: f64) -> Option<&VisibleLane> {
    visible.iter().min_by(|x, y| {
        let gap = |l: &VisibleLane| ((d - l.d_m).abs() - 0.5 * l.width_m).max(0.0);
        gap(x).total_cmp(&gap(y))
    })
}

impl Perception for RangeSensor {
    fn perceive(
        &mut self,
        road: &Road,
        view: &WorldView,
        broadcasts: &[Option<Broadcast>],
    ) -> Percept {
        let ego_s = view.ego.rear.map_or(0.0, |r| r.s);
        let eye = self.eye(road, view);
        let occluders: Vec<&VehicleView> = view.present().map(|(_, v)| v).collect();
        let visible = self.visible_from(road, view, &eye, &occluders);
        let mut actors = Vec::new();
        for (i, v) in view.present() {
            let Some(c) = v.centre else { continue };
            if (c.s - ego_s).abs() > self.range_m {
                continue;
            }
            // In the region by the rule that makes phantoms sound, or in
            // plain sight (more knowledge never hides anything).
            let in_region = region_of(&visible, c.d).is_some_and(|l| l.spans(c.s));
            let in_sight = || {
                let target = surface_point(road, c.s, c.d, self.sight.target_height_m);
                matches!((eye.point, target), (Some(e), Some(t)) if !hidden(e, t, &occluders))
                    && roads::in_sight(road, eye.at, c, &self.sight)
            };
            if !(in_region || in_sight()) {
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
            visible,
            actors,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use plant::VehicleState;
    use roads::Direction;

    /// A vehicle box of `size` [l, w, h] standing on the road with its
    /// centre at (s, d), 0.2 m above the ground.
    fn vehicle(road: &Road, id: &str, s: f64, d: f64, size: [f64; 3]) -> VehicleView {
        let p = road.path.to_cartesian(s, d).unwrap();
        let z = road.height(s, d) + 0.2 + 0.5 * size[2];
        let rot = UnitQuaternion::from_euler_angles(0.0, 0.0, p.heading);
        VehicleView {
            id: id.into(),
            state: VehicleState {
                x: p.x,
                y: p.y,
                z,
                yaw_rad: p.heading,
                pitch_rad: 0.0,
                roll_rad: 0.0,
                speed_mps: 5.0,
                steer_rad: 0.0,
                yaw_rate_rps: 0.0,
                accel_long_mps2: 0.0,
                accel_lat_mps2: 0.0,
                wheels_in_contact: 4,
            },
            footprint: Isometry3::from_parts(Translation3::new(p.x, p.y, z), rot),
            half_extents_m: size.map(|v| 0.5 * v),
            rear: Some(FrenetPoint { s: s - 1.5, d }),
            centre: Some(FrenetPoint { s, d }),
            psi_rad: 0.0,
            direction: Direction::Same,
        }
    }

    const SEDAN: [f64; 3] = [4.5, 1.8, 1.25];
    const VAN: [f64; 3] = [5.3, 2.0, 2.0];

    fn view(road: &Road, actors: Vec<VehicleView>) -> WorldView {
        WorldView {
            t_s: 0.0,
            ego: vehicle(road, "ego", 100.0, -2.0, SEDAN),
            actors: actors.into_iter().map(Some).collect(),
        }
    }

    fn oncoming(lanes: &[VisibleLane]) -> &VisibleLane {
        lanes
            .iter()
            .find(|l| l.direction == Direction::Opposite)
            .unwrap()
    }

    #[test]
    fn the_slab_test_meets_boxes_and_misses_beside_and_above() {
        let h = [2.0, 1.0, 1.0];
        let p = |x, y, z| Point3::new(x, y, z);
        assert!(segment_hits_box(p(-5.0, 0.0, 0.0), p(5.0, 0.0, 0.0), h));
        assert!(!segment_hits_box(p(-5.0, 1.5, 0.0), p(5.0, 1.5, 0.0), h));
        assert!(!segment_hits_box(p(-5.0, 0.0, 1.2), p(5.0, 0.0, 1.1), h));
        // Ends short of the box.
        assert!(!segment_hits_box(p(-5.0, 0.0, 0.0), p(-2.5, 0.0, 0.0), h));
        // Diagonal through a corner region.
        assert!(segment_hits_box(p(-3.0, -3.0, 0.0), p(3.0, 3.0, 0.0), h));
    }

    #[test]
    fn an_empty_straight_road_is_seen_to_the_range() {
        let road = Road::builtin("paper").unwrap();
        let lanes = RangeSensor::new(200.0, 0.0).visible(&road, &view(&road, vec![]));
        assert_eq!(lanes.len(), 2);
        for l in &lanes {
            assert_eq!(
                (l.s_to_m, l.limit_ahead),
                (298.5, SightLimit::Range),
                "{l:?}"
            );
            assert_eq!((l.s_from_m, l.limit_behind), (0.0, SightLimit::RoadEnd));
        }
    }

    #[test]
    fn a_van_ahead_hides_the_oncoming_lane_and_a_sedan_does_not() {
        let road = Road::builtin("paper").unwrap();
        let sensor = RangeSensor::new(300.0, 0.0);
        // 20 m ahead in the ego's lane: a sight line to the oncoming lane
        // crosses the van's side beyond about 4 × 20 m.
        let van = vehicle(&road, "L1", 120.0, -2.0, VAN);
        let lanes = sensor.visible(&road, &view(&road, vec![van]));
        let on = oncoming(&lanes);
        assert_eq!(on.limit_ahead, SightLimit::Vehicle, "{on:?}");
        assert!(on.s_to_m > 150.0 && on.s_to_m < 250.0, "{on:?}");
        let sedan = vehicle(&road, "L1", 120.0, -2.0, SEDAN);
        let lanes = sensor.visible(&road, &view(&road, vec![sedan]));
        assert_eq!(oncoming(&lanes).limit_ahead, SightLimit::Range);
    }

    #[test]
    fn an_actor_is_detected_in_its_region_and_hidden_behind_a_van() {
        let road = Road::builtin("paper").unwrap();
        let mut sensor = RangeSensor::new(300.0, 0.0);
        let van = vehicle(&road, "L1", 120.0, -2.0, VAN);
        let near = vehicle(&road, "O1", 150.0, 2.0, SEDAN);
        let far = vehicle(&road, "O2", 330.0, 2.0, SEDAN);
        let p = sensor.perceive(&road, &view(&road, vec![van, near, far]), &[]);
        let ids: Vec<_> = p.actors.iter().map(|(_, a)| a.id.as_str()).collect();
        assert_eq!(ids, ["L1", "O1"], "{:?}", p.visible);
        // Every undetected actor's centre lies beyond its lane's edge: the
        // rule that makes the phantom's set hold it.
        let on = oncoming(&p.visible);
        assert!(330.0 > on.s_to_m, "{on:?}");
    }

    #[test]
    fn the_lead_that_ends_the_view_is_itself_detected() {
        let road = Road::builtin("paper").unwrap();
        let mut sensor = RangeSensor::new(300.0, 0.0);
        for gap in [6.0, 9.0, 15.0, 40.0, 120.0] {
            let van = vehicle(&road, "L1", 100.0 + gap, -2.0, VAN);
            let p = sensor.perceive(&road, &view(&road, vec![van]), &[]);
            assert_eq!(p.actors.len(), 1, "gap {gap}: {:?}", p.visible);
            let own = p.visible.iter().find(|l| l.lane_id == -1).unwrap();
            assert_eq!(own.limit_ahead, SightLimit::Vehicle, "gap {gap}");
            assert!(own.s_to_m >= 100.0 + gap, "gap {gap}: {own:?}");
        }
    }

    #[test]
    fn a_curve_ends_the_view_round_it() {
        let road = Road::builtin("paper_curved").unwrap();
        let sensor = RangeSensor::new(400.0, 0.0);
        let limits: Vec<_> = (0..12)
            .map(|k| {
                let s = 50.0 + 100.0 * k as f64;
                let mut w = view(&road, vec![]);
                w.ego = vehicle(&road, "ego", s, -2.0, SEDAN);
                let lanes = sensor.visible(&road, &w);
                lanes.iter().map(|l| l.limit_ahead).collect::<Vec<_>>()
            })
            .collect();
        assert!(
            limits.iter().flatten().any(|l| *l == SightLimit::Road),
            "{limits:?}"
        );
    }
}
