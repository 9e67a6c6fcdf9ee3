//! Builders of the `/scene` entities (Foxglove SceneUpdate) in the world
//! frame: the road's lane borders, the vehicles, the TVAPF zones over the
//! horizon, the LTP's plan and the NMPC's prediction. Plain functions from
//! the loop's data to messages; the recorder decides when to send them.

use foxglove::schemas::{
    line_primitive::Type as LineType, Color, CubePrimitive, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, TextPrimitive, Timestamp, Vector3,
};
use nalgebra::{Isometry3, UnitQuaternion};
use planner::reachable::Direction;
use roads::Road;

use crate::observer::VehicleFrame;

/// The frame every scene entity lives in.
pub const WORLD: &str = "world";

/// Entity ids the report and tests look for.
pub const ROAD_ENTITY: &str = "road";
/// A CommonRoad planning problem's goal region, beside the road.
pub const GOAL_ENTITY: &str = "goal";
pub const PLAN_ENTITY: &str = "plan";
pub const NMPC_ENTITY: &str = "nmpc";
/// Prefix of one entity per actor's zones; the actor's id follows.
pub const ZONE_PREFIX: &str = "tvapf/";
/// Prefix of one entity per vehicle; its id follows.
pub const VEHICLE_PREFIX: &str = "vehicle/";

/// Seconds of prediction per box drawn: the horizon's zones every 2 s, as
/// in the paper's Fig. 3 (every 0.5 s step would pile up 70 boxes).
pub const ZONE_EVERY_S: f64 = 2.0;
/// Zones are lifted by this much per second of prediction time, so the
/// horizon reads as a space-time stack and the boxes do not z-fight [m/s].
pub const ZONE_LIFT_MPS: f64 = 0.05;

pub fn timestamp(t_s: f64) -> Timestamp {
    let ns = (t_s.max(0.0) * 1e9).round() as u64;
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

pub fn pose(iso: &Isometry3<f64>) -> Pose {
    let p = iso.translation.vector;
    let q = iso.rotation;
    Pose {
        position: Some(Vector3 {
            x: p.x,
            y: p.y,
            z: p.z,
        }),
        orientation: Some(Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }),
    }
}

fn yaw_pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    pose(&Isometry3::from_parts(
        nalgebra::Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
    ))
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// Prediction time τ ∈ [0, horizon] as RGB in [0, 1], from blue (now) to
/// red (the horizon's end): the one colour scale of the scene and the
/// report.
pub fn time_rgb(tau_s: f64, horizon_s: f64) -> [f64; 3] {
    let u = (tau_s / horizon_s.max(1e-9)).clamp(0.0, 1.0);
    [
        0.15 + 0.85 * u,
        0.35 + 0.3 * (1.0 - (2.0 * u - 1.0).abs()),
        1.0 - 0.85 * u,
    ]
}

/// [`time_rgb`] as a scene colour.
pub fn time_color(tau_s: f64, horizon_s: f64, alpha: f64) -> Color {
    let [r, g, b] = time_rgb(tau_s, horizon_s);
    color(r, g, b, alpha)
}

fn entity(id: String, t_s: f64) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(t_s)),
        frame_id: WORLD.into(),
        id,
        ..SceneEntity::default()
    }
}

fn line_strip(points: Vec<Point3>, thickness_m: f64, c: Color) -> LinePrimitive {
    LinePrimitive {
        r#type: LineType::LineStrip as i32,
        pose: Some(yaw_pose(0.0, 0.0, 0.0, 0.0)),
        thickness: thickness_m,
        scale_invariant: false,
        points,
        color: Some(c),
        ..LinePrimitive::default()
    }
}

/// The lane borders as line strips, sampled every `step_m` along s: each
/// lane's two borders, broken where the lane does not exist.
pub fn road_entity(road: &Road, step_m: f64) -> SceneEntity {
    let mut e = entity(ROAD_ENTITY.into(), 0.0);
    let n = (road.length() / step_m).ceil().max(1.0) as usize;
    let ids = road.lanes.lane_ids();
    for id in ids {
        for side in [0, 1] {
            let mut strip: Vec<Point3> = Vec::new();
            let flush = |strip: &mut Vec<Point3>, e: &mut SceneEntity| {
                if strip.len() > 1 {
                    e.lines.push(line_strip(
                        std::mem::take(strip),
                        0.12,
                        color(0.9, 0.9, 0.9, 1.0),
                    ));
                }
                strip.clear();
            };
            for i in 0..=n {
                let s = (i as f64 * step_m).min(road.length());
                let cs = road.cross_section(s);
                let Some(lane) = cs.lane(id) else {
                    flush(&mut strip, &mut e);
                    continue;
                };
                let d = if side == 0 { lane.d_right } else { lane.d_left };
                match road.path.to_cartesian(s, d) {
                    Ok(c) => strip.push(Point3 {
                        x: c.x,
                        y: c.y,
                        z: road.height(s, d) + 0.02,
                    }),
                    Err(_) => flush(&mut strip, &mut e),
                }
            }
            flush(&mut strip, &mut e);
        }
    }
    e
}

/// A CommonRoad planning problem's goal region: each goal shape's and
/// goal lanelet's outline, closed, in green, with a label.
pub fn goal_entity(road: &Road, task: &crate::commonroad::Task) -> SceneEntity {
    let mut e = entity(GOAL_ENTITY.into(), 0.0);
    let outlines = task.goals.iter().flat_map(|g| {
        g.shapes.iter().map(|s| s.outline()).chain(
            g.lanelets
                .iter()
                .filter_map(|id| task.lanelets.iter().find(|(l, _)| l == id))
                .map(|(_, poly)| poly.clone()),
        )
    });
    for outline in outlines {
        let z = |p: [f64; 2]| {
            road.path
                .to_frenet(p[0], p[1])
                .map_or(0.0, |f| road.height(f.s, f.d))
                + 0.04
        };
        let mut points: Vec<Point3> = outline
            .iter()
            .map(|&p| Point3 {
                x: p[0],
                y: p[1],
                z: z(p),
            })
            .collect();
        if let Some(first) = points.first().cloned() {
            points.push(first);
        }
        e.lines
            .push(line_strip(points, 0.2, color(0.1, 0.75, 0.2, 1.0)));
    }
    e
}

/// A vehicle as its footprint box with a label above it.
pub fn vehicle_entity(v: &VehicleFrame, is_ego: bool, t_s: f64) -> SceneEntity {
    let mut e = entity(format!("{VEHICLE_PREFIX}{}", v.id), t_s);
    let c = if is_ego {
        color(0.2, 0.5, 1.0, 0.9)
    } else if v.direction == Direction::Opposite {
        color(0.9, 0.25, 0.2, 0.9)
    } else {
        color(1.0, 0.6, 0.1, 0.9)
    };
    let h = v.half_extents_m;
    e.cubes.push(CubePrimitive {
        pose: Some(pose(&v.footprint)),
        size: Some(Vector3 {
            x: 2.0 * h[0],
            y: 2.0 * h[1],
            z: 2.0 * h[2],
        }),
        color: Some(c),
    });
    let p = v.footprint.translation.vector;
    e.texts.push(TextPrimitive {
        pose: Some(yaw_pose(p.x, p.y, p.z + h[2] + 1.0, 0.0)),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: Some(color(1.0, 1.0, 1.0, 1.0)),
        text: format!("{} {:.1} m/s", v.id, v.state.speed_mps),
    });
    e
}

/// A box in Frenet coordinates, [s_lo, s_hi] × [d_lo, d_hi], drawn as a
/// cube centred at its centre and turned to Π's heading there.
pub fn frenet_box(
    road: &Road,
    (s_lo, s_hi): (f64, f64),
    (d_lo, d_hi): (f64, f64),
    z_m: f64,
    c: Color,
) -> Option<CubePrimitive> {
    let sc = 0.5 * (s_lo + s_hi);
    let dc = 0.5 * (d_lo + d_hi);
    let p = road
        .path
        .to_cartesian(sc.clamp(0.0, road.length()), dc)
        .ok()?;
    Some(CubePrimitive {
        pose: Some(yaw_pose(p.x, p.y, road.height(sc, dc) + z_m, p.heading)),
        size: Some(Vector3 {
            x: (s_hi - s_lo).max(0.01),
            y: (d_hi - d_lo).max(0.01),
            z: 0.04,
        }),
        color: Some(c),
    })
}

/// How much of a phantom's zone (it fills its lane to the ego's reach) is
/// outlined behind its near edge [m].
pub const PHANTOM_OUTLINE_M: f64 = 30.0;

/// One actor's zones over the horizon, `zones` as (τ [s], s range, d
/// range): translucent boxes coloured by prediction time, or for a
/// phantom (`planner::phantoms`) the outline of each zone's near part in
/// magenta, fading with prediction time.
pub fn zone_entity(
    road: &Road,
    (actor, phantom): (&str, bool),
    t_s: f64,
    horizon_s: f64,
    zones: impl Iterator<Item = (f64, (f64, f64), (f64, f64))>,
) -> SceneEntity {
    let mut e = entity(format!("{ZONE_PREFIX}{actor}"), t_s);
    for (tau, s, d) in zones {
        let z = 0.05 + ZONE_LIFT_MPS * tau;
        if phantom {
            let s = (s.0, s.1.min(s.0 + PHANTOM_OUTLINE_M));
            let fade = 1.0 - 0.7 * (tau / horizon_s.max(1e-9)).clamp(0.0, 1.0);
            let pts = frenet_outline(road, s, d, z);
            if pts.len() > 1 {
                e.lines
                    .push(line_strip(pts, 0.15, color(0.85, 0.1, 0.75, fade)));
            }
        } else if let Some(b) = frenet_box(road, s, d, z, time_color(tau, horizon_s, 0.18)) {
            e.cubes.push(b);
        }
    }
    e
}

/// The id of the visible-region entity.
pub const VIEW_ENTITY: &str = "view";

/// What the ego sees of each lane: a green line along the lane's centre
/// from `s_from` to `s_to`, ended by a bar across the lane where the view
/// ends ahead.
pub fn view_entity(road: &Road, t_s: f64, lanes: &[(f64, f64, f64, f64)]) -> SceneEntity {
    let mut e = entity(VIEW_ENTITY.into(), t_s);
    let green = color(0.2, 0.85, 0.3, 0.9);
    for &(d, width, s_from, s_to) in lanes {
        let n = ((s_to - s_from) / 5.0).ceil().max(1.0) as usize;
        let along: Vec<_> = (0..=n)
            .filter_map(|k| {
                surface(
                    road,
                    s_from + (s_to - s_from) * k as f64 / n as f64,
                    d,
                    0.12,
                )
            })
            .collect();
        e.lines.push(line_strip(along, 0.12, green));
        let bar: Vec<_> = [d - 0.5 * width, d + 0.5 * width]
            .iter()
            .filter_map(|&dd| surface(road, s_to, dd, 0.12))
            .collect();
        e.lines.push(line_strip(bar, 0.3, green));
    }
    e
}

/// The point `z_m` above the road at (s, d), within Π.
fn surface(road: &Road, s: f64, d: f64, z_m: f64) -> Option<Point3> {
    let [x, y, z] = roads::surface_point(road, s.clamp(0.0, road.length()), d, z_m)?;
    Some(Point3 { x, y, z })
}

/// A Frenet rectangle's outline following the road, closed.
fn frenet_outline(
    road: &Road,
    (s_lo, s_hi): (f64, f64),
    (d_lo, d_hi): (f64, f64),
    z_m: f64,
) -> Vec<Point3> {
    let n = ((s_hi - s_lo) / 5.0).ceil().max(1.0) as usize;
    let at = |k: usize| s_lo + (s_hi - s_lo) * k as f64 / n as f64;
    let right = (0..=n).map(|k| (at(k), d_lo));
    let left = (0..=n).rev().map(|k| (at(k), d_hi));
    right
        .chain(left)
        .chain(std::iter::once((s_lo, d_lo)))
        .filter_map(|(s, d)| surface(road, s, d, z_m))
        .collect()
}

/// A trajectory as a line strip, coloured by prediction time when
/// `horizon_s` is given, in `fixed` otherwise; points are (τ [s], x, y, z).
pub fn path_entity(
    id: &str,
    t_s: f64,
    points: &[(f64, f64, f64, f64)],
    horizon_s: Option<f64>,
    fixed: (f64, f64, f64),
) -> SceneEntity {
    let mut e = entity(id.into(), t_s);
    let pts = points
        .iter()
        .map(|&(_, x, y, z)| Point3 { x, y, z })
        .collect();
    let mut line = line_strip(pts, 0.25, color(fixed.0, fixed.1, fixed.2, 1.0));
    if let Some(h) = horizon_s {
        line.colors = points
            .iter()
            .map(|&(tau, ..)| time_color(tau, h, 1.0))
            .collect();
    }
    e.lines.push(line);
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_split_seconds_and_nanoseconds() {
        let t = timestamp(12.345_678_9);
        let ns = foxglove::ToUnixNanos::to_unix_nanos(&t);
        assert_eq!(ns, 12_345_678_900);
    }

    #[test]
    fn time_colours_run_from_blue_to_red() {
        let now = time_color(0.0, 35.0, 1.0);
        let end = time_color(35.0, 35.0, 1.0);
        assert!(now.b > 0.9 && now.r < 0.2);
        assert!(end.r > 0.9 && end.b < 0.2);
    }

    #[test]
    fn the_road_entity_draws_every_lane_border() {
        let road = Road::builtin("paper").unwrap();
        let e = road_entity(&road, 5.0);
        let lanes = road.lanes.lane_ids().len();
        assert_eq!(e.lines.len(), 2 * lanes);
        let n = (road.length() / 5.0).ceil() as usize + 1;
        assert!(e.lines.iter().all(|l| l.points.len() == n));
    }

    #[test]
    fn frenet_boxes_sit_on_the_road_at_their_centre() {
        let road = Road::builtin("paper_curved").unwrap();
        let b = frenet_box(
            &road,
            (100.0, 110.0),
            (-1.0, 1.0),
            0.0,
            time_color(0.0, 1.0, 1.0),
        )
        .unwrap();
        let p = b.pose.unwrap().position.unwrap();
        let c = road.path.to_cartesian(105.0, 0.0).unwrap();
        assert!((p.x - c.x).abs() < 1e-9 && (p.y - c.y).abs() < 1e-9);
        assert!((b.size.unwrap().x - 10.0).abs() < 1e-12);
    }
}
