//! How far along a lane a driver can see from where it is, as the road's
//! own geometry allows: the sight line from the eye to a vehicle in the
//! lane must pass above the road surface (a crest hides what is beyond
//! it) and within the road's corridor widened by a roadside clearance (a
//! curve hides what is round it: trees, walls or a cutting beside the road
//! are not in the map, so whatever stands beyond the clearance is taken to
//! block the view). Other vehicles hide more; that is the sensor's part
//! (the closed loop's perception), not the road's.

use crate::frenet::FrenetPoint;
use crate::road::Road;

/// What the sight line must clear.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SightOptions {
    /// Height of the driver's eye above the road [m].
    pub eye_height_m: f64,
    /// Height above the road of the part of a vehicle that must be seen
    /// [m] (the passing-sight convention: a car's roof line).
    pub target_height_m: f64,
    /// How far beside the paved road the sight line may pass [m]; beyond
    /// it the roadside is taken to block the view.
    pub roadside_clearance_m: f64,
    /// Spacing of the points checked along the lane and along each sight
    /// line [m].
    pub step_m: f64,
}

impl Default for SightOptions {
    fn default() -> Self {
        Self {
            eye_height_m: 1.1,
            target_height_m: 1.0,
            roadside_clearance_m: 3.0,
            step_m: 4.0,
        }
    }
}

/// Below this |κ| [1/m] and this change of grade [1/m] over a stretch the
/// road hides nothing there: the check is skipped.
const FLAT_CURVATURE: f64 = 1e-6;

/// The farthest station along the lane at offset `lane_d`, from the eye at
/// `from` toward +s (`ahead`) or −s, up to `range_m` and the road's ends,
/// before the first point the road's geometry hides [m]. A straight, flat
/// stretch hides nothing and costs one pass over its curvature.
pub fn sight_limit(
    road: &Road,
    from: FrenetPoint,
    lane_d: f64,
    ahead: bool,
    range_m: f64,
    opts: &SightOptions,
) -> f64 {
    let len = road.length();
    let s0 = from.s.clamp(0.0, len);
    let end = if ahead {
        (s0 + range_m).min(len)
    } else {
        (s0 - range_m).max(0.0)
    };
    if opts.step_m <= 0.0 || !opts.step_m.is_finite() || stretch_is_flat(road, s0, end, opts.step_m)
    {
        return end;
    }
    let eye = surface_point(road, s0, from.d, opts.eye_height_m);
    let n = ((end - s0).abs() / opts.step_m).ceil() as usize;
    let mut seen = s0;
    for k in 1..=n {
        let s = s0 + (end - s0) * k as f64 / n as f64;
        let Some(target) = surface_point(road, s, lane_d, opts.target_height_m) else {
            break;
        };
        let Some(eye) = eye else { break };
        if !line_is_clear(road, eye, target, (s0, s), opts) {
            break;
        }
        seen = s;
    }
    seen
}

/// Whether the road's geometry lets the eye at `from` see the point at
/// `to` (`target_height_m` above the surface): the single sight line of
/// [`sight_limit`].
pub fn in_sight(road: &Road, from: FrenetPoint, to: FrenetPoint, opts: &SightOptions) -> bool {
    let len = road.length();
    let (a, b) = (from.s.clamp(0.0, len), to.s.clamp(0.0, len));
    if opts.step_m <= 0.0 || !opts.step_m.is_finite() || stretch_is_flat(road, a, b, opts.step_m) {
        return true;
    }
    match (
        surface_point(road, a, from.d, opts.eye_height_m),
        surface_point(road, b, to.d, opts.target_height_m),
    ) {
        (Some(eye), Some(target)) => line_is_clear(road, eye, target, (a, b), opts),
        _ => false,
    }
}

/// Whether Π is straight and its grade constant over [a, b].
fn stretch_is_flat(road: &Road, a: f64, b: f64, step_m: f64) -> bool {
    let (lo, hi) = (a.min(b), a.max(b));
    let n = ((hi - lo) / step_m).ceil().max(1.0) as usize;
    let grade = |s: f64| road.elevation.value_and_slope(s).1;
    let g0 = grade(lo);
    (0..=n).all(|k| {
        let s = lo + (hi - lo) * k as f64 / n as f64;
        road.path.curvature(s).abs() < FLAT_CURVATURE
            && (grade(s) - g0).abs() < FLAT_CURVATURE * (hi - lo).max(1.0)
            && road.superelevation.value(s).abs() < FLAT_CURVATURE
    })
}

/// The point `height_m` above the road surface at (s, d): [x, y, z] [m].
pub fn surface_point(road: &Road, s: f64, d: f64, height_m: f64) -> Option<[f64; 3]> {
    let p = road.path.to_cartesian(s, d).ok()?;
    Some([p.x, p.y, road.height(s, d) + height_m])
}

/// Whether the segment eye → target passes above the surface and within
/// the widened corridor at every sample between them; `stations` are the
/// two ends' s, the guesses for the samples' foot points.
fn line_is_clear(
    road: &Road,
    eye: [f64; 3],
    target: [f64; 3],
    stations: (f64, f64),
    opts: &SightOptions,
) -> bool {
    let length = ((target[0] - eye[0]).powi(2) + (target[1] - eye[1]).powi(2)).sqrt();
    let m = (length / opts.step_m).ceil() as usize;
    (1..m).all(|i| {
        let f = i as f64 / m as f64;
        let q = [
            eye[0] + f * (target[0] - eye[0]),
            eye[1] + f * (target[1] - eye[1]),
            eye[2] + f * (target[2] - eye[2]),
        ];
        let guess = stations.0 + f * (stations.1 - stations.0);
        let Ok(foot) = road.to_frenet_near(q[0], q[1], guess) else {
            return false;
        };
        let (lo, hi) = road.paved_extent(foot.s);
        let inside =
            foot.d >= lo - opts.roadside_clearance_m && foot.d <= hi + opts.roadside_clearance_m;
        inside && q[2] >= road.height(foot.s, foot.d.clamp(lo, hi))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::{CubicPiece, Profile};

    #[test]
    fn a_straight_flat_road_hides_nothing_up_to_the_range_and_the_ends() {
        let road = Road::paper();
        let o = SightOptions::default();
        let from = FrenetPoint { s: 100.0, d: -1.75 };
        assert_eq!(sight_limit(&road, from, 1.75, true, 200.0, &o), 300.0);
        assert_eq!(sight_limit(&road, from, 1.75, false, 200.0, &o), 0.0);
    }

    #[test]
    fn a_curve_limits_the_view_round_it_and_a_wider_clearance_sees_further() {
        let road = Road::paper_curved();
        let (s, kappa) = sharpest(&road);
        assert!(kappa.abs() > 1e-3, "paper_curved has a curve (κ = {kappa})");
        let from = FrenetPoint {
            s: (s - 150.0).max(0.0),
            d: -1.75,
        };
        let narrow = SightOptions {
            roadside_clearance_m: 0.5,
            ..SightOptions::default()
        };
        let wide = SightOptions {
            roadside_clearance_m: 50.0,
            ..SightOptions::default()
        };
        let seen_narrow = sight_limit(&road, from, 1.75, true, 400.0, &narrow);
        let seen_wide = sight_limit(&road, from, 1.75, true, 400.0, &wide);
        assert!(
            seen_narrow < from.s + 400.0,
            "the curve hides the lane: {seen_narrow}"
        );
        assert!(seen_wide > seen_narrow, "{seen_wide} vs {seen_narrow}");
        assert!(seen_narrow > from.s + 50.0, "{seen_narrow}");
    }

    #[test]
    fn a_crest_hides_what_is_beyond_it() {
        // A parabolic crest 4 m high at s = 500 m: z = 4 − (s − 500)²/20000
        // on [300, 700], flat before and after.
        let mut road = Road::paper();
        let k = 1.0 / 20000.0;
        road.elevation = Profile::new(vec![
            CubicPiece::constant(0.0, 2.0),
            CubicPiece {
                s_start: 300.0,
                a: 4.0 - 200.0 * 200.0 * k,
                b: 2.0 * 200.0 * k,
                c: -k,
                d: 0.0,
            },
            CubicPiece::constant(700.0, 2.0),
        ]);
        let o = SightOptions::default();
        let from = FrenetPoint { s: 380.0, d: -1.75 };
        let seen = sight_limit(&road, from, 1.75, true, 400.0, &o);
        // Eye 1.1 m and target 1.0 m above a parabola of curvature 2k: the
        // tangent sight distance is √(2h₁/2k) + √(2h₂/2k) ≈ 290 m, reached
        // from 120 m before the top.
        assert!(seen < 780.0 && seen > 600.0, "{seen}");
        let flat = SightOptions {
            eye_height_m: 10.0,
            ..o
        };
        assert!(sight_limit(&road, from, 1.75, true, 400.0, &flat) > seen);
    }

    fn sharpest(road: &Road) -> (f64, f64) {
        (0..(road.length() as usize))
            .map(|s| (s as f64, road.path.curvature(s as f64)))
            .fold((0.0, 0.0), |b, c| if c.1.abs() > b.1.abs() { c } else { b })
    }
}
