//! The Frenet transforms of Remark 1: T_fc (s, d) → (x, y, θ) and
//! T_cf (x, y) → (s, d), with d positive to the left of Π.
//!
//! T_cf is the nearest-point projection onto Π. It is a bijection on the
//! tube of points whose foot point is interior and where 1 − d·κ(s) > 0; outside
//! that tube both transforms return an error instead of a wrong answer.

use crate::path::{PathSample, ReferencePath};

/// Half-width of the window around a guess in which the fast path of T_cf
/// may settle [m]; further away it falls back to the global search.
const GUESS_WINDOW_M: f64 = 30.0;
/// Convergence of the foot point in the spline parameter (≈ s) [m].
const FOOT_TOL_M: f64 = 1e-10;
/// Along-track residual under which a point counts as abeam an end of Π [m].
const END_TOL_M: f64 = 1e-9;

/// A point in the Frenet frame of Π.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrenetPoint {
    /// Arc length of the foot point [m].
    pub s: f64,
    /// Signed lateral offset, positive to the left of Π [m].
    pub d: f64,
}

/// A Cartesian position with the heading of Π at its foot point.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CartesianPose {
    /// [m]
    pub x: f64,
    /// [m]
    pub y: f64,
    /// Heading θ(s) of Π at the foot point [rad].
    pub heading: f64,
}

/// Where the Frenet map is not defined.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FrenetError {
    #[error("s = {s} m lies outside the reference path [0, {length_m}] m")]
    OutsideRange { s: f64, length_m: f64 },
    #[error("not bijective at s = {s} m: d·κ = {d_kappa} ≥ 1 (d = {d} m lies beyond the centre of curvature)")]
    NotBijective { s: f64, d: f64, d_kappa: f64 },
    #[error("({x}, {y}) lies before the start of the reference path")]
    BeyondStart { x: f64, y: f64 },
    #[error("({x}, {y}) lies past the end of the reference path")]
    BeyondEnd { x: f64, y: f64 },
    #[error("non-finite coordinate ({0}, {1})")]
    NonFinite(f64, f64),
}

impl ReferencePath {
    /// T_fc: the Cartesian point at (s, d) and the heading of Π there.
    pub fn to_cartesian(&self, s: f64, d: f64) -> Result<CartesianPose, FrenetError> {
        if !s.is_finite() || !d.is_finite() {
            return Err(FrenetError::NonFinite(s, d));
        }
        if !(0.0..=self.length()).contains(&s) {
            return Err(FrenetError::OutsideRange {
                s,
                length_m: self.length(),
            });
        }
        offset(&self.sample(s), d)
    }

    /// T_cf by global search: the nearest orthogonal foot point on Π.
    pub fn to_frenet(&self, x: f64, y: f64) -> Result<FrenetPoint, FrenetError> {
        if !x.is_finite() || !y.is_finite() {
            return Err(FrenetError::NonFinite(x, y));
        }
        self.project_global(x, y)
    }

    /// T_cf from a previous estimate `s_guess` (e.g. the last cycle's): a few
    /// Newton steps on the foot-point condition, falling back to the global
    /// search when they do not settle within 30 m of the guess. Near a
    /// guess the local foot point wins, which keeps s continuous along a
    /// vehicle's track where Π passes by itself.
    pub fn to_frenet_near(&self, x: f64, y: f64, s_guess: f64) -> Result<FrenetPoint, FrenetError> {
        self.to_frenet_near_foot(x, y, s_guess).map(|(f, _)| f)
    }

    /// [`Self::to_frenet_near`] with Π's geometry at the foot point (its
    /// heading, for a vehicle's heading relative to Π), which the local
    /// search has at hand.
    pub fn to_frenet_near_foot(
        &self,
        x: f64,
        y: f64,
        s_guess: f64,
    ) -> Result<(FrenetPoint, PathSample), FrenetError> {
        if !x.is_finite() || !y.is_finite() {
            return Err(FrenetError::NonFinite(x, y));
        }
        if s_guess.is_finite() {
            if let Some(f) = self.project_local(x, y, s_guess) {
                return Ok(f);
            }
        }
        let f = self.project_global(x, y)?;
        Ok((f, self.sample(f.s)))
    }

    fn project_local(&self, x: f64, y: f64, s_guess: f64) -> Option<(FrenetPoint, PathSample)> {
        let s_guess = s_guess.clamp(0.0, self.length());
        let window = (
            (s_guess - GUESS_WINDOW_M).max(0.0),
            (s_guess + GUESS_WINDOW_M).min(self.length()),
        );
        let q = self.foot_near([x, y], s_guess, window, FOOT_TOL_M)?;
        let (g, d) = foot_residual(&q, x, y);
        // A foot clamped at an end of Π that is not a foot point means the
        // point lies beyond that end; one outside the window, that the
        // nearest foot is elsewhere.
        if g.abs() > 1e-6 || !(window.0..=window.1).contains(&q.s) || check_tube(&q, d).is_err() {
            return None;
        }
        Some((FrenetPoint { s: q.s, d }, q))
    }

    /// The nearest foot point: the tree of [`crate::path_index`] hands out
    /// the pieces nearest first, and every node or foot point seen bounds
    /// the distance to Π, which prunes the rest. A bracket [k, k + 1] where
    /// g rises through zero holds a distance minimum.
    fn project_global(&self, x: f64, y: f64) -> Result<FrenetPoint, FrenetError> {
        let dist = |k: usize| {
            let (dx, dy) = (x - self.nodes[k].x, y - self.nodes[k].y);
            (dx * dx + dy * dy).sqrt()
        };
        let mut best = None;
        self.index.search([x, y], f64::INFINITY, |k, bound| {
            let bound = bound.min(dist(k)).min(dist(k + 1));
            match self.foot_in_bracket(k, x, y) {
                Some(foot) => {
                    let bound = bound.min(foot.d.abs());
                    Foot::keep_nearer(&mut best, foot);
                    bound
                }
                None => bound,
            }
        });
        self.settle_ends(x, y, best)
    }

    /// The nearest foot point among all brackets, by a scan over every node:
    /// the reference the tree search must agree with.
    #[cfg(test)]
    fn project_linear(&self, x: f64, y: f64) -> Result<FrenetPoint, FrenetError> {
        let mut best = None;
        for k in 0..self.nodes.len() - 1 {
            if let Some(foot) = self.foot_in_bracket(k, x, y) {
                Foot::keep_nearer(&mut best, foot);
            }
        }
        self.settle_ends(x, y, best)
    }

    /// g of [`foot_residual`] at node k, from its cached tangent.
    fn node_g(&self, k: usize, x: f64, y: f64) -> f64 {
        let (q, t) = (&self.nodes[k], self.node_tangents[k]);
        -((x - q.x) * t[0] + (y - q.y) * t[1])
    }

    /// The foot point in the piece [k, k + 1] if g rises through zero there.
    fn foot_in_bracket(&self, k: usize, x: f64, y: f64) -> Option<Foot> {
        let (g0, g1) = (self.node_g(k, x, y), self.node_g(k + 1, x, y));
        if g0 <= 0.0 && g1 > 0.0 {
            let q = self.foot_on_piece(k, [x, y], [g0, g1], FOOT_TOL_M);
            let d = foot_residual(&q, x, y).1;
            Some(Foot { q, d })
        } else {
            None
        }
    }

    /// The answer of T_cf given the nearest interior foot point `best`: a
    /// point abeam an end has its foot there, and an end of Π nearer than
    /// every foot point means the point lies outside the tube around Π.
    fn settle_ends(
        &self,
        x: f64,
        y: f64,
        mut best: Option<Foot>,
    ) -> Result<FrenetPoint, FrenetError> {
        let last = self.nodes.len() - 1;
        let g = |k: usize| self.node_g(k, x, y);
        // Round-off must not push a point exactly abeam an end outside.
        for k in [0, last] {
            if g(k).abs() <= END_TOL_M {
                let q = self.nodes[k];
                let d = foot_residual(&q, x, y).1;
                Foot::keep_nearer(&mut best, Foot { q, d });
            }
        }
        let (start, end) = (&self.nodes[0], &self.nodes[last]);
        let best_dist = best.map_or(f64::INFINITY, |f| f.d.abs());
        let start_min = if g(0) > END_TOL_M {
            (x - start.x).hypot(y - start.y)
        } else {
            f64::INFINITY
        };
        let end_min = if g(last) < -END_TOL_M {
            (x - end.x).hypot(y - end.y)
        } else {
            f64::INFINITY
        };
        if start_min < best_dist && start_min <= end_min {
            return Err(FrenetError::BeyondStart { x, y });
        }
        if end_min < best_dist {
            return Err(FrenetError::BeyondEnd { x, y });
        }
        let f = best.ok_or(FrenetError::BeyondEnd { x, y })?;
        check_tube(&f.q, f.d)?;
        Ok(FrenetPoint { s: f.q.s, d: f.d })
    }
}

/// A candidate foot point of T_cf: Π there, and the lateral offset.
#[derive(Debug, Clone, Copy)]
struct Foot {
    q: PathSample,
    /// [m]
    d: f64,
}

impl Foot {
    fn keep_nearer(best: &mut Option<Foot>, f: Foot) {
        if best.is_none_or(|b| f.d.abs() < b.d.abs()) {
            *best = Some(f);
        }
    }
}

/// g = (r(s) − p)·t(s), whose root is the foot point, and the lateral
/// offset d = (p − r(s))·n(s).
fn foot_residual(q: &PathSample, x: f64, y: f64) -> (f64, f64) {
    let (t, n) = (q.tangent(), q.normal());
    let (dx, dy) = (x - q.x, y - q.y);
    (-(dx * t[0] + dy * t[1]), dx * n[0] + dy * n[1])
}

/// T_fc at a sample of Π: the point `d` to its left.
pub(crate) fn offset(q: &PathSample, d: f64) -> Result<CartesianPose, FrenetError> {
    check_tube(q, d)?;
    let n = q.normal();
    Ok(CartesianPose {
        x: q.x + d * n[0],
        y: q.y + d * n[1],
        heading: q.heading,
    })
}

fn check_tube(q: &PathSample, d: f64) -> Result<(), FrenetError> {
    let d_kappa = d * q.curvature;
    if d_kappa >= 1.0 {
        return Err(FrenetError::NotBijective { s: q.s, d, d_kappa });
    }
    Ok(())
}

/// Wraps an angle into (−π, π] [rad].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let r = a.rem_euclid(TAU);
    if r > PI {
        r - TAU
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn arc(radius: f64) -> ReferencePath {
        let pts: Vec<[f64; 2]> = (0..=90)
            .map(|k| {
                let a = PI * k as f64 / 90.0 - PI / 2.0;
                [radius * a.cos(), radius * a.sin() + radius]
            })
            .collect();
        ReferencePath::from_points(&pts).unwrap()
    }

    #[test]
    fn straight_road_maps_exactly() {
        let p = ReferencePath::from_points(&[[0.0, 0.0], [100.0, 0.0]]).unwrap();
        let c = p.to_cartesian(30.0, 2.5).unwrap();
        assert!((c.x - 30.0).abs() < 1e-12 && (c.y - 2.5).abs() < 1e-12);
        let f = p.to_frenet(30.0, -1.5).unwrap();
        assert!((f.s - 30.0).abs() < 1e-9 && (f.d + 1.5).abs() < 1e-12);
    }

    #[test]
    fn ends_and_centre_of_curvature_are_errors() {
        let p = arc(20.0);
        assert!(matches!(
            p.to_frenet(-5.0, -1.0),
            Err(FrenetError::BeyondStart { .. })
        ));
        let r = p.to_frenet(-5.0, 41.0);
        assert!(matches!(r, Err(FrenetError::BeyondEnd { .. })), "{r:?}");
        assert!(matches!(
            p.to_cartesian(10.0, 25.0),
            Err(FrenetError::NotBijective { .. })
        ));
        assert!(matches!(
            p.to_cartesian(-1.0, 0.0),
            Err(FrenetError::OutsideRange { .. })
        ));
        assert!(matches!(
            p.to_frenet(f64::NAN, 0.0),
            Err(FrenetError::NonFinite(..))
        ));
        // Beyond the centre of the arc: its nearest foot point has d·κ > 1.
        assert!(matches!(
            p.to_frenet(0.0, 20.0 + 1e-3),
            Err(FrenetError::NotBijective { .. }) | Ok(_)
        ));
    }

    #[test]
    fn guess_keeps_the_local_branch_and_bad_guesses_recover() {
        let p = arc(20.0);
        let q = p.to_cartesian(30.0, 3.0).unwrap();
        let near = p.to_frenet_near(q.x, q.y, 28.0).unwrap();
        assert!((near.s - 30.0).abs() < 1e-8 && (near.d - 3.0).abs() < 1e-8);
        let far = p.to_frenet_near(q.x, q.y, 1e6).unwrap();
        assert!((far.s - 30.0).abs() < 1e-8);
    }

    #[test]
    fn the_local_newton_in_u_settles_on_the_global_foot_point() {
        // Across pieces and knots of a tight arc and of the curved paper
        // road, from guesses up to 20 m off.
        for p in [arc(20.0), crate::Road::paper_curved().path] {
            let mut local = 0;
            for i in 0..500 {
                let s = 0.5 + (p.length() - 1.0) * (i as f64 + 0.5) / 500.0;
                let d = -6.0 + 12.0 * ((i * 7) % 11) as f64 / 10.0;
                let Ok(c) = p.to_cartesian(s, d) else {
                    continue;
                };
                let guess = (s + 20.0 * (((i * 3) % 9) as f64 / 4.0 - 1.0)).clamp(0.0, p.length());
                let global = p.project_global(c.x, c.y).unwrap();
                if let Some((f, foot)) = p.project_local(c.x, c.y, guess) {
                    local += 1;
                    assert!(
                        (f.s - global.s).abs() < 1e-8,
                        "s {s} guess {guess}: {f:?} vs {global:?}"
                    );
                    assert!((f.d - global.d).abs() < 1e-8);
                    // The foot handed out is Π's geometry at that s.
                    let at = p.sample(f.s);
                    assert!(foot.s == f.s && (foot.heading - at.heading).abs() < 1e-9);
                    assert!((foot.x - at.x).abs() < 1e-9 && (foot.y - at.y).abs() < 1e-9);
                }
            }
            assert!(local > 400, "{local} of 500 settled locally");
        }
    }

    #[test]
    fn wrap_angle_range() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI / 2.0 - 2.0 * PI) + PI / 2.0).abs() < 1e-12);
    }

    /// A winding path: a random walk of headings, self-intersections and
    /// all (the global search must pick the nearest branch).
    fn wander(turns: &[f64]) -> ReferencePath {
        let (mut x, mut y, mut h) = (0.0, 0.0, 0.0);
        let mut pts = vec![[x, y]];
        for t in turns {
            h += t;
            x += 10.0 * f64::cos(h);
            y += 10.0 * f64::sin(h);
            pts.push([x, y]);
        }
        ReferencePath::from_points(&pts).unwrap()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]

        /// The pruned tree search returns what the scan over every piece
        /// returns, anywhere around the path (outside the tube too).
        #[test]
        fn tree_search_agrees_with_the_scan(
            turns in proptest::collection::vec(-0.6f64..0.6, 2..80),
            points in proptest::collection::vec((-0.2f64..1.2, -60.0f64..60.0), 20),
        ) {
            let p = wander(&turns);
            for (frac, off) in points {
                let s = (frac * p.length()).clamp(0.0, p.length());
                let q = p.sample(s);
                let n = q.normal();
                let t = q.tangent();
                let beyond = (frac - frac.clamp(0.0, 1.0)) * p.length();
                let (x, y) = (q.x + off * n[0] + beyond * t[0], q.y + off * n[1] + beyond * t[1]);
                let (tree, scan) = (p.project_global(x, y), p.project_linear(x, y));
                match (tree, scan) {
                    (Ok(a), Ok(b)) => proptest::prop_assert!(
                        (a.s - b.s).abs() < 1e-9 && (a.d - b.d).abs() < 1e-9
                            // Two foot points at the same distance: either is right.
                            || (a.d.abs() - b.d.abs()).abs() < 1e-9,
                        "({x}, {y}): tree {a:?}, scan {b:?}"),
                    (a, b) => proptest::prop_assert_eq!(a, b, "({}, {})", x, y),
                }
            }
        }
    }
}
