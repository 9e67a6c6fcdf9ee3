//! The monitors of a run: the safety audit ([`Auditor`]) and the maneuver
//! [`Timeline`], fed from the world after every physics step and from the
//! ego stack at every LTP instance and NMPC step.

use planner::nmpc::NmpcOutput;
use planner::tvapf::Actor;
use roads::{Direction, Road};

use crate::audit::metrics::Body;
use crate::audit::{AuditEvent, Auditor, EventKind};
use crate::ego::Instance;
use crate::summary::LtpRecord;
use crate::timeline::Timeline;
use crate::world::{VehicleView, World, WorldView};

/// Physics steps before the comfort checks start (the plant settles on
/// its suspension at t = 0) [s].
const SETTLE_S: f64 = 1.0;

/// Pairs of actors are checked for contact when their centres are within
/// their half diagonals plus this [m].
const ACTOR_CHECK_MARGIN_M: f64 = 1.0;

pub struct Monitors {
    pub auditor: Auditor,
    pub timeline: Timeline,
}

impl Monitors {
    pub fn new(auditor: Auditor, actors: usize) -> Self {
        Self {
            auditor,
            timeline: Timeline::new(actors),
        }
    }

    /// An LTP instance: its predictions for the later checks, and the
    /// timeline's record.
    pub fn on_instance(
        &mut self,
        road: &Road,
        instance: &Instance<'_>,
        known: &[Actor],
        ltp_period_s: f64,
        trigger: crate::ego::Trigger,
    ) -> &LtpRecord {
        let plan = &instance.plan;
        self.auditor.on_view(instance.ego[0], &instance.visible);
        self.auditor.on_instance(
            instance.t_s,
            plan.dt_s,
            ltp_period_s,
            &instance.problem.tvapf,
            plan,
        );
        self.timeline.on_instance(
            road,
            instance.t_s,
            instance.ego,
            plan,
            (known, &instance.visible),
            trigger,
        )
    }

    pub fn on_nmpc(&mut self, out: &NmpcOutput, period_s: f64) {
        self.auditor.on_nmpc(out, period_s);
    }

    /// After the physics step that ended at `view.t_s`.
    pub fn after_step(&mut self, world: &World<'_>, view: &WorldView) {
        let t = view.t_s;
        let dt = world.dt_s();
        let road = world.road();
        for (id, reason) in self.auditor.bounds.after_step(view, dt) {
            let message = format!("{id} left its declared bounds: {reason}");
            self.auditor
                .event(t, EventKind::OutOfBounds, Some(&id), message);
        }
        // Only the least clearance and contacts are audited: a pair whose
        // bound is above both needs no exact distance.
        for (i, dist) in world.ego_clearances(self.auditor.clearance_resolved_below_m()) {
            let id = &view.actors[i].as_ref().expect("present").id;
            self.auditor.on_clearance(t, id, dist);
        }
        for (i, j, dist) in world.actor_clearances(ACTOR_CHECK_MARGIN_M) {
            let id = |k: usize| view.actors[k].as_ref().expect("present").id.as_str();
            self.auditor.on_actor_clearance(t, id(i), id(j), dist);
        }
        let ego = view.ego.rear.expect("the view checks the ego is on Π");
        let actor_s: Vec<(&str, f64)> = view
            .present()
            .filter_map(|(_, a)| Some((a.id.as_str(), a.centre?.s)))
            .collect();
        self.auditor
            .check_predictions(t, 0.5 * dt, &actor_s, (ego.s, ego.d));
        self.timeline.after_step(road, view);
        let cs = road.cross_section(ego.s);
        if let Some(ego_body) = metrics_body(&view.ego) {
            let actors: Vec<Body> = view
                .present()
                .filter_map(|(_, a)| metrics_body(a))
                .collect();
            let own_lane = cs
                .lane_at(ego_body.d_m)
                .is_some_and(|l| l.direction == Direction::Same);
            self.auditor
                .metrics
                .on_step(t, dt, &ego_body, &actors, own_lane);
        }
        let margin = footprint_edge_margin(road, &view.ego, ego.s);
        self.auditor.on_step(
            t,
            dt,
            &view.ego.state,
            margin,
            cs.lane_at(ego.d).map(|l| l.id),
            t > SETTLE_S + dt + 1e-9,
        );
    }

    pub fn on_left_world(&mut self, id: &str, t_s: f64) {
        self.timeline.on_left_world(id, t_s);
    }

    pub fn drain_events(&mut self) -> Vec<AuditEvent> {
        self.auditor.drain_events()
    }
}

/// A vehicle at its footprint centre, as the metrics take it.
fn metrics_body(v: &VehicleView) -> Option<Body<'_>> {
    let c = v.centre?;
    Some(Body {
        id: &v.id,
        s_m: c.s,
        d_m: c.d,
        v_s_mps: v.speed_along_s_mps(),
        v_d_mps: v.state.speed_mps * v.psi_rad.sin(),
        length_m: v.length_m(),
        width_m: v.width_m(),
    })
}

/// The speed limit the ego drives under: its own lane's, else the lane it
/// is in [m/s].
pub fn speed_limit_at(road: &Road, s: f64, d: f64, fallback_mps: f64) -> f64 {
    let cs = road.cross_section(s);
    cs.rightmost_lane(Direction::Same, |_| true)
        .or(cs.lane_at(d))
        .map_or(fallback_mps, |l| l.speed_limit_mps)
}

/// The least distance from a corner of the vehicle's footprint to the
/// nearer edge of the carriageway under that corner, negative beyond it
/// [m]: a vehicle turned across its lane swings its corners out, which
/// the rear axle's offset alone does not show (CommonRoad's road-boundary
/// check found a 5 cm departure an axle-based margin had put at +0.2 m).
pub fn footprint_edge_margin(road: &Road, v: &VehicleView, s_guess: f64) -> f64 {
    let [hx, hy, _] = v.half_extents_m;
    [(hx, hy), (hx, -hy), (-hx, hy), (-hx, -hy)]
        .into_iter()
        .map(|(u, w)| {
            let c = v.footprint * nalgebra::Point3::new(u, w, 0.0);
            let Ok(f) = road.to_frenet_near(c.x, c.y, s_guess) else {
                return f64::NEG_INFINITY;
            };
            road.cross_section(f.s)
                .edges_near(f.d)
                .map_or(f64::NEG_INFINITY, |e| (e.d_left - f.d).min(f.d - e.d_right))
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Vector3};
    use plant::VehicleState;

    /// A 4.8 m × 1.8 m car on the paper's road (Π along x, the
    /// carriageway d ∈ [−4, 4] m) with its centre at d and heading `yaw`.
    fn car(d: f64, yaw: f64) -> VehicleView {
        let (x, y) = (300.0, d);
        VehicleView {
            id: "ego".into(),
            state: VehicleState {
                x,
                y,
                z: 0.0,
                yaw_rad: yaw,
                pitch_rad: 0.0,
                roll_rad: 0.0,
                speed_mps: 10.0,
                steer_rad: 0.0,
                yaw_rate_rps: 0.0,
                accel_long_mps2: 0.0,
                accel_lat_mps2: 0.0,
                wheels_in_contact: 4,
            },
            footprint: Isometry3::new(Vector3::new(x, y, 0.0), Vector3::new(0.0, 0.0, yaw)),
            half_extents_m: [2.4, 0.9, 0.7],
            rear: None,
            centre: None,
            psi_rad: yaw,
            direction: roads::Direction::Same,
        }
    }

    #[test]
    fn a_corner_swung_out_of_the_road_is_a_departure_the_centre_does_not_show() {
        let road = Road::paper();
        let c = road.path.to_cartesian(300.0, -2.6).unwrap();
        assert!((c.x - 300.0).abs() < 1e-9 && (c.y + 2.6).abs() < 1e-9);
        // Straight in its lane: the margin is the gap beside it.
        let m = footprint_edge_margin(&road, &car(-2.0, 0.0), 300.0);
        assert!((m - 1.1).abs() < 1e-6, "{m}");
        // Turned 0.35 rad to the left near the right edge: the centre's
        // side is 0.5 m inside, the rear right corner 0.269 m beyond.
        let yaw: f64 = 0.35;
        let turned = car(-2.6, yaw);
        let centre_side = turned.footprint.translation.y - turned.half_extents_m[1] + 4.0;
        assert!(centre_side > 0.49, "{centre_side}");
        let corner_d = -2.6 - 2.4 * yaw.sin() - 0.9 * yaw.cos();
        let m = footprint_edge_margin(&road, &turned, 300.0);
        assert!(
            (m - (corner_d + 4.0)).abs() < 1e-6,
            "{m} vs {}",
            corner_d + 4.0
        );
        assert!(m < -0.26);
    }
}
