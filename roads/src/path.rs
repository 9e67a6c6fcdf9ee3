//! The reference path Π (Definition 1): a C² curve through Cartesian points,
//! parametrised by arc length s, with heading θ(s), curvature κ(s) and
//! dκ/ds available at any s.

use crate::path_index::PathIndex;
use crate::spline::{Cubic, CubicSpline, EndCondition, SplineEval};

/// Longest arc of the arc-length table [m]: short enough that 8-point
/// Gauss–Legendre integrates |r'| to round-off on any piece.
const MAX_PIECE_M: f64 = 2.0;
/// Spacing of the curvature table that [`ReferencePath::curvature_range`]
/// reads [m]: half the 1 m at which the TVAPF's lane stretch sampled κ
/// before the table, at no cost per query.
const KAPPA_GRID_M: f64 = 0.5;
/// Two consecutive input points closer than this are duplicates [m].
const MIN_POINT_SPACING_M: f64 = 1e-6;

/// Why a set of points cannot define a reference path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    #[error("a reference path needs at least 2 points, got {0}")]
    TooFewPoints(usize),
    #[error("point {index} is not finite ({x}, {y})")]
    NonFinitePoint { index: usize, x: f64, y: f64 },
    #[error("points {index} and {next} coincide (spacing {spacing_m:e} m); remove duplicates", next = index + 1)]
    DuplicatePoint { index: usize, spacing_m: f64 },
    #[error("path parameters must increase strictly: u[{index}] = {u} after {prev}")]
    NonIncreasingParameter { index: usize, u: f64, prev: f64 },
    #[error("end heading is not finite")]
    NonFiniteHeading,
}

/// The geometry of Π at one arc length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Arc length [m].
    pub s: f64,
    /// Position [m].
    pub x: f64,
    /// Position [m].
    pub y: f64,
    /// Heading θ of the tangent, counter-clockwise from +X [rad].
    pub heading: f64,
    /// Signed curvature κ, positive when Π turns left [1/m].
    pub curvature: f64,
    /// dκ/ds [1/m²]; piecewise continuous (it jumps at knots).
    pub dcurvature: f64,
}

impl PathSample {
    /// Unit tangent (cos θ, sin θ).
    pub fn tangent(&self) -> [f64; 2] {
        [self.heading.cos(), self.heading.sin()]
    }

    /// Unit normal to the left of the tangent: the +d direction.
    pub fn normal(&self) -> [f64; 2] {
        [-self.heading.sin(), self.heading.cos()]
    }
}

/// One arc of the arc-length table: u ∈ [u0, u1] within spline interval
/// `knot`, starting at arc length `s0`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    knot: usize,
    u0: f64,
    u1: f64,
    s0: f64,
    /// The speeds |r'(u)| at u0 and u1 [m per unit of u]: with the piece's
    /// ends they give a Hermite guess of u(s) good to ~1e-10 m.
    v0: f64,
    v1: f64,
}

/// Buckets of equal arc length over the table: the piece of an arc length
/// is then a search among the few pieces starting in its bucket instead
/// of a binary search over the whole table, which was a third of every
/// T_cf projection near a guess (the plant's vehicle views and drivers run
/// one per vehicle and physics step).
#[derive(Debug, Clone, PartialEq)]
struct PieceBuckets {
    /// Buckets per metre, about one piece per bucket [1/m].
    per_m: f64,
    /// `before[b]`: how many pieces start in buckets before b, for b up to
    /// one past the last bucket.
    before: Vec<u32>,
}

impl PieceBuckets {
    fn new(pieces: &[Piece], length_m: f64) -> Self {
        let per_m = if length_m > 0.0 {
            pieces.len() as f64 / length_m
        } else {
            0.0
        };
        let last = Self::bucket(per_m, length_m);
        let mut before = vec![0u32; last + 2];
        for p in pieces {
            before[Self::bucket(per_m, p.s0).min(last) + 1] += 1;
        }
        for b in 1..before.len() {
            before[b] += before[b - 1];
        }
        Self { per_m, before }
    }

    /// `as` saturates: a negative s or NaN falls in bucket 0.
    fn bucket(per_m: f64, s: f64) -> usize {
        (s * per_m) as usize
    }

    /// The last piece starting at or before `s`, the first when none does:
    /// what `partition_point(|p| p.s0 <= s) - 1` finds. A piece starting
    /// in an earlier bucket starts before `s`, one in a later bucket after
    /// it, so only those of `s`'s own bucket are compared.
    fn piece_at(&self, pieces: &[Piece], s: f64) -> usize {
        let b = Self::bucket(self.per_m, s).min(self.before.len() - 2);
        let (lo, hi) = (self.before[b] as usize, self.before[b + 1] as usize);
        (lo + pieces[lo..hi].partition_point(|p| p.s0 <= s)).saturating_sub(1)
    }
}

/// Π: a pair of C² cubic splines x(u), y(u) plus an exact arc-length table,
/// so every query is in s.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferencePath {
    x: CubicSpline,
    y: CubicSpline,
    pieces: Vec<Piece>,
    /// The piece holding each arc length, in O(1).
    buckets: PieceBuckets,
    length: f64,
    /// Position and unit tangent at every piece start and at the end, for
    /// the global projection search.
    pub(crate) nodes: Vec<PathSample>,
    /// The unit tangent (cos θ, sin θ) at each of `nodes`.
    pub(crate) node_tangents: Vec<[f64; 2]>,
    /// Boxes over the pieces between `nodes`, for that search.
    pub(crate) index: PathIndex,
    /// κ at every [`KAPPA_GRID_M`] from s = 0, and at L.
    kappa_grid: Vec<f64>,
}

impl ReferencePath {
    /// Π through `points` (in order), parametrised by chord length, with the
    /// end tangents of the parabola through the first and the last three
    /// points (Bessel end conditions: the ends keep their curvature instead
    /// of being forced straight).
    pub fn from_points(points: &[[f64; 2]]) -> Result<Self, PathError> {
        validate_points(points)?;
        let mut u = Vec::with_capacity(points.len());
        u.push(0.0);
        for w in points.windows(2) {
            let chord = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            u.push(u[u.len() - 1] + chord);
        }
        let xs: Vec<f64> = points.iter().map(|p| p[0]).collect();
        let ys: Vec<f64> = points.iter().map(|p| p[1]).collect();
        let x = CubicSpline::new(&u, &xs, bessel_ends(&u, &xs));
        let y = CubicSpline::new(&u, &ys, bessel_ends(&u, &ys));
        Ok(Self::from_splines(x, y))
    }

    /// Π through points sampled from a curve whose arc length at each point
    /// (`params`) and whose end headings are known, e.g. an OpenDRIVE
    /// reference line: the spline is then nearly unit-speed and its arc
    /// length matches the source's to round-off on smooth stretches.
    pub fn from_arc_length_samples(
        points: &[[f64; 2]],
        params: &[f64],
        start_heading: f64,
        end_heading: f64,
    ) -> Result<Self, PathError> {
        validate_points(points)?;
        if params.len() != points.len() {
            return Err(PathError::TooFewPoints(params.len().min(points.len())));
        }
        for i in 1..params.len() {
            if params[i].partial_cmp(&params[i - 1]) != Some(std::cmp::Ordering::Greater) {
                return Err(PathError::NonIncreasingParameter {
                    index: i,
                    u: params[i],
                    prev: params[i - 1],
                });
            }
        }
        if !start_heading.is_finite() || !end_heading.is_finite() {
            return Err(PathError::NonFiniteHeading);
        }
        let xs: Vec<f64> = points.iter().map(|p| p[0]).collect();
        let ys: Vec<f64> = points.iter().map(|p| p[1]).collect();
        let x = CubicSpline::new(
            params,
            &xs,
            EndCondition::Clamped {
                start: start_heading.cos(),
                end: end_heading.cos(),
            },
        );
        let y = CubicSpline::new(
            params,
            &ys,
            EndCondition::Clamped {
                start: start_heading.sin(),
                end: end_heading.sin(),
            },
        );
        Ok(Self::from_splines(x, y))
    }

    fn from_splines(x: CubicSpline, y: CubicSpline) -> Self {
        let knots = x.knots().to_vec();
        let mut pieces = Vec::new();
        let mut s = 0.0;
        for (i, w) in knots.windows(2).enumerate() {
            let chord = (x.eval_in(i, w[1]).y - x.eval_in(i, w[0]).y)
                .hypot(y.eval_in(i, w[1]).y - y.eval_in(i, w[0]).y);
            let n = ((chord / MAX_PIECE_M).ceil() as usize).max(1);
            for k in 0..n {
                let u0 = w[0] + (w[1] - w[0]) * k as f64 / n as f64;
                let u1 = if k + 1 == n {
                    w[1]
                } else {
                    w[0] + (w[1] - w[0]) * (k + 1) as f64 / n as f64
                };
                pieces.push(Piece {
                    knot: i,
                    u0,
                    u1,
                    s0: s,
                    v0: speed_at(&x, &y, i, u0),
                    v1: speed_at(&x, &y, i, u1),
                });
                s += speed_integral(&x, &y, i, u0, u1);
            }
        }
        let buckets = PieceBuckets::new(&pieces, s);
        let mut path = Self {
            x,
            y,
            pieces,
            buckets,
            length: s,
            nodes: Vec::new(),
            node_tangents: Vec::new(),
            index: PathIndex::default(),
            kappa_grid: Vec::new(),
        };
        path.nodes = path
            .pieces
            .iter()
            .map(|p| path.sample_at_param(p.knot, p.u0, p.s0))
            .chain(std::iter::once(path.sample(s)))
            .collect();
        path.node_tangents = path.nodes.iter().map(PathSample::tangent).collect();
        path.index = PathIndex::new(&path.nodes);
        let cells = (s / KAPPA_GRID_M).ceil() as usize;
        path.kappa_grid = (0..=cells)
            .map(|i| path.curvature((i as f64 * KAPPA_GRID_M).min(s)))
            .collect();
        path
    }

    /// Total arc length L [m].
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Geometry at arc length `s` [m], clamped into [0, L].
    pub fn sample(&self, s: f64) -> PathSample {
        let s = s.clamp(0.0, self.length);
        let (knot, u) = self.param_at(s);
        self.sample_at_param(knot, u, s)
    }

    /// Heading θ(s) [rad].
    pub fn heading(&self, s: f64) -> f64 {
        self.sample(s).heading
    }

    /// Curvature κ(s) [1/m].
    pub fn curvature(&self, s: f64) -> f64 {
        // The planner asks for κ at every step of every rollout: no
        // position or heading (an atan2) it would discard.
        let (knot, u) = self.param_at(s.clamp(0.0, self.length));
        curvature_from(&self.x.eval_in(knot, u), &self.y.eval_in(knot, u)).0
    }

    /// Least and greatest κ over [s_lo, s_hi] (clamped into [0, L]) [1/m],
    /// from the table of κ every [`KAPPA_GRID_M`], at the table's points
    /// from the last at or before s_lo to the first at or after s_hi. The
    /// reachable sets ask for it at every step of every actor (3 of every
    /// 4 instructions of their propagation when it sampled κ itself).
    pub fn curvature_range(&self, s_lo: f64, s_hi: f64) -> (f64, f64) {
        let last = self.kappa_grid.len() - 1;
        let cell = |s: f64| s.clamp(0.0, self.length) / KAPPA_GRID_M;
        let (i0, i1) = (cell(s_lo.min(s_hi)), cell(s_lo.max(s_hi)));
        let (i0, i1) = (
            (i0.floor() as usize).min(last),
            (i1.ceil() as usize).min(last),
        );
        self.kappa_grid[i0..=i1]
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &k| {
                (lo.min(k), hi.max(k))
            })
    }

    /// Largest |κ| over the path, sampled at every table node and midway
    /// between them [1/m].
    pub fn max_abs_curvature(&self) -> f64 {
        let mut max: f64 = 0.0;
        for w in self.nodes.windows(2) {
            max = max
                .max(w[0].curvature.abs())
                .max(self.sample(0.5 * (w[0].s + w[1].s)).curvature.abs());
        }
        max.max(self.nodes[self.nodes.len() - 1].curvature.abs())
    }

    /// Spline parameter u of arc length s (within [0, L]): Newton on the
    /// arc-length integral of one table piece, from the cubic Hermite
    /// interpolant of u(s) over the piece (its ends and du/ds = 1/|r'|
    /// there). Newton converges quadratically, so once a step is below
    /// 1e-6 of the piece the next iterate is within ~1e-12 of it and is
    /// taken without another integral: one integral and one speed
    /// evaluation per query on a gently winding path (1.09 on a circle of
    /// 20 m radius), where the chord guess took three of each
    /// (`param_at_inverts_the_arc_length`).
    fn param_at(&self, s: f64) -> (usize, f64) {
        let (k, mut u) = self.piece_guess(s);
        let p = self.pieces[k];
        let tol = 1e-6 * (p.u1 - p.u0);
        let (cx, cy) = (self.x.cubic(p.knot), self.y.cubic(p.knot));
        let mut s_u = p.s0 + arc(&cx, &cy, p.u0, u);
        for _ in 0..8 {
            let step = (s_u - s) / speed(&cx, &cy, u);
            let next = (u - step).clamp(p.u0, p.u1);
            if (next - u).abs() <= tol {
                return (p.knot, next);
            }
            // Each correction adds the arc over its own step only.
            s_u += arc(&cx, &cy, u, next);
            u = next;
        }
        (p.knot, u)
    }

    /// The table piece holding arc length `s` and the cubic Hermite guess of
    /// its spline parameter u(s) (`param_at` refines it).
    fn piece_guess(&self, s: f64) -> (usize, f64) {
        let k = self.buckets.piece_at(&self.pieces, s);
        let p = self.pieces[k];
        let s1 = self.pieces.get(k + 1).map_or(self.length, |n| n.s0);
        let h = s1 - p.s0;
        if h <= 0.0 {
            return (k, p.u0);
        }
        let t = ((s - p.s0) / h).clamp(0.0, 1.0);
        let (t2, t3) = (t * t, t * t * t);
        let guess = (2.0 * t3 - 3.0 * t2 + 1.0) * p.u0
            + (t3 - 2.0 * t2 + t) * h / p.v0
            + (3.0 * t2 - 2.0 * t3) * p.u1
            + (t3 - t2) * h / p.v1;
        (k, guess.clamp(p.u0, p.u1))
    }

    /// The foot point of (x, y) by Newton on the foot-point condition
    /// (r − p)·r' = 0 in the spline parameter u, from the parameter of
    /// `s_guess`, the iterate moving across table pieces as it goes: no
    /// arc-length inversion per step, one integral at the end. `None` when
    /// an iterate's piece lies wholly outside `window` (arc lengths [m]),
    /// the point is near the centre of curvature (1 − κd < 0.05), or it
    /// does not settle within `tol_m` in 12 steps.
    pub(crate) fn foot_near(
        &self,
        [x, y]: [f64; 2],
        s_guess: f64,
        window: (f64, f64),
        tol_m: f64,
    ) -> Option<PathSample> {
        let (mut k, mut u) = self.piece_guess(s_guess.clamp(0.0, self.length));
        let (u_first, u_last) = (self.pieces[0].u0, self.pieces[self.pieces.len() - 1].u1);
        for _ in 0..12 {
            let p = self.pieces[k];
            let s1 = self.pieces.get(k + 1).map_or(self.length, |n| n.s0);
            if s1 < window.0 || p.s0 > window.1 {
                return None;
            }
            let f = self.foot_condition(p.knot, u, [x, y]);
            if f.slope < 0.05 * f.speed2 {
                return None;
            }
            let next = (u - f.g / f.slope).clamp(u_first, u_last);
            if (next - u).abs() * f.speed2.sqrt() < tol_m {
                return Some(self.sample_on_piece(k, next));
            }
            if next < p.u0 || next > p.u1 {
                k = self
                    .pieces
                    .partition_point(|q| q.u0 <= next)
                    .saturating_sub(1);
            }
            u = next;
        }
        None
    }

    /// The foot point of (x, y) on the table piece from `nodes[k]` to
    /// `nodes[k + 1]`, where the foot-point condition (r − p)·r' changes
    /// sign from − to + (`g0` ≤ 0 < `g1` at its ends): Newton in the spline
    /// parameter u (no arc-length inversion per step) from the secant's
    /// root, bisection when a step leaves the bracket, and one arc-length
    /// integral at the end. `tol_u` bounds the bracket.
    pub(crate) fn foot_on_piece(
        &self,
        k: usize,
        [x, y]: [f64; 2],
        [g0, g1]: [f64; 2],
        tol_u: f64,
    ) -> PathSample {
        let p = self.pieces[k];
        let (mut a, mut b) = (p.u0, p.u1);
        let mut u = a + (b - a) * (g0 / (g0 - g1)).clamp(0.0, 1.0);
        for _ in 0..100 {
            let FootCondition { g, slope, .. } = self.foot_condition(p.knot, u, [x, y]);
            if g <= 0.0 {
                a = u;
            } else {
                b = u;
            }
            let newton = u - g / slope;
            let next = if slope > 0.0 && newton > a && newton < b {
                newton
            } else {
                0.5 * (a + b)
            };
            let done = (next - u).abs() < tol_u || b - a < tol_u;
            u = next;
            if done {
                break;
            }
        }
        self.sample_on_piece(k, u)
    }

    /// The foot-point condition g = (r(u) − p)·r'(u) of the point p on
    /// interval `knot`, its derivative in u and |r'(u)|².
    fn foot_condition(&self, knot: usize, u: f64, [x, y]: [f64; 2]) -> FootCondition {
        let (ex, ey) = (self.x.eval_in(knot, u), self.y.eval_in(knot, u));
        let (rx, ry) = (ex.y - x, ey.y - y);
        let speed2 = ex.dy * ex.dy + ey.dy * ey.dy;
        FootCondition {
            g: rx * ex.dy + ry * ey.dy,
            slope: speed2 + rx * ex.d2y + ry * ey.d2y,
            speed2,
        }
    }

    /// The geometry at parameter u of table piece `k`: its arc length by
    /// one integral from the piece's start.
    fn sample_on_piece(&self, k: usize, u: f64) -> PathSample {
        let p = self.pieces[k];
        let s = p.s0 + speed_integral(&self.x, &self.y, p.knot, p.u0, u);
        self.sample_at_param(p.knot, u, s.clamp(0.0, self.length))
    }

    fn sample_at_param(&self, knot: usize, u: f64, s: f64) -> PathSample {
        let ex = self.x.eval_in(knot, u);
        let ey = self.y.eval_in(knot, u);
        let (curvature, dcurvature) = curvature_from(&ex, &ey);
        PathSample {
            s,
            x: ex.y,
            y: ey.y,
            heading: ey.dy.atan2(ex.dy),
            curvature,
            dcurvature,
        }
    }
}

/// See [`ReferencePath::foot_condition`].
struct FootCondition {
    g: f64,
    slope: f64,
    speed2: f64,
}

fn validate_points(points: &[[f64; 2]]) -> Result<(), PathError> {
    if points.len() < 2 {
        return Err(PathError::TooFewPoints(points.len()));
    }
    for (index, p) in points.iter().enumerate() {
        if !p[0].is_finite() || !p[1].is_finite() {
            return Err(PathError::NonFinitePoint {
                index,
                x: p[0],
                y: p[1],
            });
        }
    }
    for (index, w) in points.windows(2).enumerate() {
        let spacing_m = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if spacing_m < MIN_POINT_SPACING_M {
            return Err(PathError::DuplicatePoint { index, spacing_m });
        }
    }
    Ok(())
}

/// End derivatives of the parabolas through the first and the last three
/// knots (the chord slope when there are only two).
fn bessel_ends(u: &[f64], y: &[f64]) -> EndCondition {
    let n = u.len();
    if n == 2 {
        let slope = (y[1] - y[0]) / (u[1] - u[0]);
        return EndCondition::Clamped {
            start: slope,
            end: slope,
        };
    }
    let (h0, h1) = (u[1] - u[0], u[2] - u[1]);
    let (s0, s1) = ((y[1] - y[0]) / h0, (y[2] - y[1]) / h1);
    let start = ((2.0 * h0 + h1) * s0 - h0 * s1) / (h0 + h1);
    let (ha, hb) = (u[n - 2] - u[n - 3], u[n - 1] - u[n - 2]);
    let (sa, sb) = ((y[n - 2] - y[n - 3]) / ha, (y[n - 1] - y[n - 2]) / hb);
    let end = ((2.0 * hb + ha) * sb - hb * sa) / (ha + hb);
    EndCondition::Clamped { start, end }
}

/// κ and dκ/ds of a parametric curve from its derivatives in u.
fn curvature_from(ex: &SplineEval, ey: &SplineEval) -> (f64, f64) {
    let (x1, y1, x2, y2, x3, y3) = (ex.dy, ey.dy, ex.d2y, ey.d2y, ex.d3y, ey.d3y);
    let sp2 = x1 * x1 + y1 * y1;
    let sp = sp2.sqrt();
    let cross = x1 * y2 - y1 * x2;
    let kappa = cross / (sp2 * sp);
    // dκ/du = (x'y''' − y'x''')/|r'|³ − 3 (x'y'' − y'x'')(x'x'' + y'y'')/|r'|⁵
    let dkappa_du =
        (x1 * y3 - y1 * x3) / (sp2 * sp) - 3.0 * cross * (x1 * x2 + y1 * y2) / (sp2 * sp2 * sp);
    (kappa, dkappa_du / sp)
}

fn speed_at(x: &CubicSpline, y: &CubicSpline, knot: usize, u: f64) -> f64 {
    speed(&x.cubic(knot), &y.cubic(knot), u)
}

/// |r'(u)| on one interval. Not `hypot`: the speed is near 1, far from
/// overflow, and this is the innermost loop of every query in s.
fn speed(x: &Cubic, y: &Cubic, u: f64) -> f64 {
    let (dx, dy) = (x.dy(u), y.dy(u));
    (dx * dx + dy * dy).sqrt()
}

/// ∫ |r'(u)| du over [a, b] on interval `knot`.
fn speed_integral(x: &CubicSpline, y: &CubicSpline, knot: usize, a: f64, b: f64) -> f64 {
    arc(&x.cubic(knot), &y.cubic(knot), a, b)
}

/// ∫ |r'(u)| du over [a, b] on one interval, its coefficients computed
/// once by the caller.
fn arc(x: &Cubic, y: &Cubic, a: f64, b: f64) -> f64 {
    crate::quadrature::integrate(a, b, |u| speed(x, y, u))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn circle_points(radius: f64, n: usize, sweep: f64) -> Vec<[f64; 2]> {
        (0..=n)
            .map(|k| {
                let a = sweep * k as f64 / n as f64 - PI / 2.0;
                [radius * a.cos(), radius * a.sin() + radius]
            })
            .collect()
    }

    #[test]
    fn straight_line_from_two_points() {
        let p = ReferencePath::from_points(&[[0.0, 0.0], [300.0, 400.0]]).unwrap();
        assert!((p.length() - 500.0).abs() < 1e-9);
        let m = p.sample(250.0);
        assert!((m.x - 150.0).abs() < 1e-9 && (m.y - 200.0).abs() < 1e-9);
        assert!((m.heading - (400.0f64).atan2(300.0)).abs() < 1e-12);
        assert!(m.curvature.abs() < 1e-12);
    }

    #[test]
    fn circle_arc_has_constant_curvature_and_exact_length() {
        let r = 100.0;
        let p = ReferencePath::from_points(&circle_points(r, 64, PI)).unwrap();
        assert!((p.length() - PI * r).abs() < 1e-4, "length {}", p.length());
        for k in 1..20 {
            let s = p.length() * k as f64 / 20.0;
            let q = p.sample(s);
            assert!(
                (q.curvature - 1.0 / r).abs() < 1e-5,
                "kappa {} at {s}",
                q.curvature
            );
            // arc length parametrisation: the point is at angle s / r
            let a = s / r - PI / 2.0;
            assert!((q.x - r * a.cos()).abs() < 1e-4 && (q.y - (r * a.sin() + r)).abs() < 1e-4);
        }
    }

    /// A sine of 10 m amplitude and 251 m period, every 7 m over 203 m.
    fn sine_points() -> Vec<[f64; 2]> {
        (0..30)
            .map(|k| {
                let x = k as f64 * 7.0;
                [x, 10.0 * (x / 40.0).sin()]
            })
            .collect()
    }

    #[test]
    fn curvature_is_continuous_across_knots_and_dkappa_matches_differences() {
        let pts = sine_points();
        let p = ReferencePath::from_points(&pts).unwrap();
        let h = 1e-4;
        for k in 1..200 {
            let s = p.length() * k as f64 / 200.0;
            let (a, b, c) = (p.sample(s - h), p.sample(s), p.sample(s + h));
            assert!(
                (a.curvature - c.curvature).abs() < 1e-5,
                "kappa jumps at {s}"
            );
            let fd = (c.curvature - a.curvature) / (2.0 * h);
            assert!(
                (fd - b.dcurvature).abs() < 1e-5,
                "dkappa {} vs {fd}",
                b.dcurvature
            );
            let fd_heading = (c.heading - a.heading) / (2.0 * h);
            assert!((fd_heading - b.curvature).abs() < 1e-7);
            // The planner's shortcut, which skips the position and heading.
            assert_eq!(p.curvature(s), b.curvature);
        }
        assert_eq!(p.curvature(-1.0), p.sample(0.0).curvature);
        assert_eq!(
            p.curvature(p.length() + 1.0),
            p.sample(p.length()).curvature
        );
    }

    /// The table's range over [a, b] is the least and greatest κ at its
    /// points bracketing [a, b], in either order of the ends; it holds
    /// κ(a) and κ(b) to within what κ changes over half a cell (the
    /// sine's |dκ/ds| < 1.6e-4 /m²); and ends off Π or NaN clamp, not
    /// panic.
    #[test]
    fn the_curvature_range_brackets_the_interval() {
        let p = ReferencePath::from_points(&sine_points()).unwrap();
        let h = KAPPA_GRID_M;
        for k in 0..300 {
            let a = p.length() * k as f64 / 311.0;
            let b = (a + 0.37 * k as f64 % 23.0).min(p.length());
            let (lo, hi) = p.curvature_range(a, b);
            assert_eq!((lo, hi), p.curvature_range(b, a));
            let (i0, i1) = ((a / h).floor() as usize, (b / h).ceil() as usize);
            let grid = (i0..=i1).map(|i| p.curvature((i as f64 * h).min(p.length())));
            let (glo, ghi) = grid.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), k| {
                (l.min(k), u.max(k))
            });
            assert_eq!((lo, hi), (glo, ghi), "[{a}, {b}]");
            for s in [a, b] {
                let kappa = p.curvature(s);
                assert!(kappa >= lo - 1e-4 && kappa <= hi + 1e-4, "κ({s}) = {kappa}");
            }
        }
        let ends = p.curvature_range(p.length(), p.length());
        assert_eq!(ends, p.curvature_range(p.length() + 5.0, 1e9));
        let kappa_end = p.curvature(p.length());
        assert!(ends.0 <= kappa_end && kappa_end <= ends.1);
        let (lo, hi) = p.curvature_range(f64::NAN, -3.0);
        assert_eq!((lo, hi), (p.curvature(0.0), p.curvature(0.0)));
    }

    /// Points along x with gaps from 1 mm to 30 m, so that buckets hold
    /// from none to hundreds of pieces.
    fn uneven_points(gaps_m: &[f64]) -> Vec<[f64; 2]> {
        let mut x = 0.0;
        let mut pts = vec![[0.0, 0.0]];
        for (k, g) in gaps_m.iter().enumerate() {
            x += g;
            pts.push([x, 0.3 * (k % 3) as f64]);
        }
        pts
    }

    proptest::proptest! {
        /// The bucketed lookup finds the piece the binary search over the
        /// whole table finds, at every piece start, between them, before
        /// and after Π and for NaN.
        #[test]
        fn the_buckets_find_the_piece_of_every_arc_length(
            gaps in proptest::collection::vec(
                proptest::prop_oneof![0.001f64..0.01, 0.5f64..3.0, 10.0f64..30.0], 1..40),
            t in proptest::collection::vec(-0.1f64..1.1, 50),
        ) {
            let p = ReferencePath::from_points(&uneven_points(&gaps)).unwrap();
            let reference = |s: f64| p.pieces.partition_point(|q| q.s0 <= s).saturating_sub(1);
            let starts = p.pieces.iter().map(|q| q.s0);
            let fractions = t.iter().map(|t| t * p.length());
            for s in starts.chain(fractions).chain([f64::NAN, f64::INFINITY, -1e9, p.length()]) {
                proptest::prop_assert_eq!(p.buckets.piece_at(&p.pieces, s), reference(s), "s {}", s);
            }
        }
    }

    /// The arc length from the start of the parameter `param_at` returns
    /// is the s asked for, to 1e-10 m, on a winding path (speeds of the
    /// chord-length parameter away from 1) and on a tight circle.
    #[test]
    fn param_at_inverts_the_arc_length() {
        for pts in [sine_points(), circle_points(20.0, 16, 1.5 * PI)] {
            let p = ReferencePath::from_points(&pts).unwrap();
            for k in 0..=997 {
                let s = p.length() * k as f64 / 997.0;
                let (knot, u) = p.param_at(s);
                let piece = p
                    .pieces
                    .iter()
                    .rev()
                    .find(|q| q.knot == knot && q.u0 <= u)
                    .unwrap();
                let arc = piece.s0 + speed_integral(&p.x, &p.y, knot, piece.u0, u);
                assert!((arc - s).abs() < 1e-10, "s {s}: {arc}");
            }
        }
    }

    #[test]
    fn arc_length_samples_keep_the_source_stations() {
        let r = 50.0;
        let n = 100;
        let sweep = PI / 2.0;
        let pts = circle_points(r, n, sweep);
        let params: Vec<f64> = (0..=n).map(|k| r * sweep * k as f64 / n as f64).collect();
        let p = ReferencePath::from_arc_length_samples(&pts, &params, 0.0, sweep).unwrap();
        assert!(
            (p.length() - r * sweep).abs() < 1e-7,
            "length {}",
            p.length()
        );
        assert!((p.curvature(0.0) - 1.0 / r).abs() < 1e-6);
    }

    #[test]
    fn bad_points_are_rejected_with_their_index() {
        assert_eq!(
            ReferencePath::from_points(&[[0.0, 0.0]]),
            Err(PathError::TooFewPoints(1))
        );
        assert!(matches!(
            ReferencePath::from_points(&[[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]]),
            Err(PathError::DuplicatePoint { index: 1, .. })
        ));
        assert!(matches!(
            ReferencePath::from_points(&[[0.0, 0.0], [f64::NAN, 0.0]]),
            Err(PathError::NonFinitePoint { index: 1, .. })
        ));
    }
}
