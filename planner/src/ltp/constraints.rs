//! The FHOCP's constraints (Eq. 15, with the Safe-Stop terminal set of
//! Eqs. 16–17), each in one place: its value at a stage of an iterate, its
//! bounds and its gradient in the stage's variables (`stage.rs`).
//! [`Problem::violation`] measures them on a trajectory; `OcpQp::fill`
//! linearises them into the QP's rows.

use super::ocp_qp::Row;
use super::problem::{Pin, Problem, RoadData, Trajectory};
use super::stage::{Sparse, StagePoint, ACC, ACC_PREV, D, PSI, S, V, YAW};
use crate::safe_stop::{stopping_distance, TerminalSet};
use crate::tvapf::EgoShape;

/// lo ≤ c(z) ≤ hi at a stage (a side may be infinite): c and ∇c at the
/// iterate. A soft constraint's row in the QP is elastic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Constraint {
    pub value: f64,
    pub grad: Sparse,
    pub lo: f64,
    pub hi: f64,
    pub soft: bool,
}

impl Constraint {
    fn new(value: f64, grad: &[(usize, f64)], lo: f64, hi: f64, soft: bool) -> Self {
        Self {
            value,
            grad: Sparse::new(grad),
            lo,
            hi,
            soft,
        }
    }

    /// How far c lies above hi and below lo (positive where violated).
    pub(crate) fn excess(&self) -> [f64; 2] {
        [self.value - self.hi, self.lo - self.value]
    }

    /// The QP row lo − c̄ ≤ ∇c·Δ ≤ hi − c̄.
    pub(crate) fn row(&self) -> Row {
        Row {
            e: self.grad,
            lo: self.lo - self.value,
            hi: self.hi - self.value,
            soft: self.soft,
        }
    }
}

/// λ_j ∈ A_λ and Δλ_j ∈ A_Δλ at a stage with an input (Table 1): α within
/// its bounds; the vehicle's yaw rate ω + κ(s)·ν, not only ω, within ±ω_max,
/// so curves count; the jerk α − α₋ within [j_min, j_max]·T_s (ω's rate is
/// a comfort cost only).
///
/// And the yaw rate within what the steering allows at the step's speed:
/// |ω + κν| ≤ κ_max·ν, κ_max = tan δ_max / L
/// ([`EgoShape::curvature_max_per_m`]), two one-sided rows that bind below
/// ω_max/κ_max (0.46 m/s for the sedan). The point-mass model of Eq. (12)
/// turns the heading at any speed; plans stopped behind a stopped lead
/// turned it in place (15 of 63 converged plans of five close_behind_lead
/// cases, by up to 0.020 rad/s), which the controller can only follow by
/// driving (a fallback that did drove off the road, out_of_bounds c0093).
/// The rows are inert (infinite bounds, left out of the QP) where the
/// iterate is faster than twice that speed, where the yaw-rate row
/// implies them: present at every speed, they moved two overtakes of the
/// oracle test to dearer local minima (lead_only/261 and /285, at 8–11
/// m/s, where they never bind; 296 → 294 of 300).
pub(crate) fn input_bounds(p: &StagePoint) -> [Constraint; 5] {
    let (l, z) = (&p.pb.limits, &p.z);
    let dt = p.pb.config.dt_s;
    let kappa = p.road.curvature;
    let steer = p.pb.ego.curvature_max_per_m(l);
    let bound = if z[V] < 2.0 * l.yaw_rate_max_rps / steer {
        0.0
    } else {
        f64::INFINITY
    };
    [
        Constraint::new(
            z[ACC],
            &[(ACC, 1.0)],
            l.accel_min_mps2,
            l.accel_max_mps2,
            false,
        ),
        Constraint::new(
            z[YAW] + kappa * z[V],
            &[(YAW, 1.0), (V, kappa)],
            -l.yaw_rate_max_rps,
            l.yaw_rate_max_rps,
            false,
        ),
        Constraint::new(
            z[ACC] - z[ACC_PREV],
            &[(ACC, 1.0), (ACC_PREV, -1.0)],
            l.jerk_min_mps3 * dt,
            l.jerk_max_mps3 * dt,
            false,
        ),
        Constraint::new(
            z[YAW] + (kappa - steer) * z[V],
            &[(YAW, 1.0), (V, kappa - steer)],
            f64::NEG_INFINITY,
            bound,
            false,
        ),
        Constraint::new(
            z[YAW] + (kappa + steer) * z[V],
            &[(YAW, 1.0), (V, kappa + steer)],
            -bound,
            f64::INFINITY,
            false,
        ),
    ]
}

/// The vehicle's lateral acceleration ν·(ω + κ(s)·ν) within
/// `lateral_accel_bound_mps2`, when the configuration sets one
/// (linearised at the iterate, as the zone rows are).
pub(crate) fn lateral_accel_bound(p: &StagePoint) -> Option<Constraint> {
    let a = p.pb.config.lateral_accel_bound_mps2?;
    let (z, kappa) = (&p.z, p.road.curvature);
    Some(Constraint::new(
        z[V] * (z[YAW] + kappa * z[V]),
        &[(V, z[YAW] + 2.0 * kappa * z[V]), (YAW, z[V])],
        -a,
        a,
        false,
    ))
}

/// ξ_j ∈ A_ξ at j ≥ 1: 0 ≤ ν ≤ ν_max, and the footprint within the
/// road's hard lateral bounds: the reference point (the rear axle), and
/// the axis at both bumpers, d − r·sin ψ and d + f·sin ψ. The bounds
/// already keep half the width off the edges, and a corner lies at most
/// w/2·cos ψ ≤ w/2 beside its bumper's point, so the two bumper rows hold
/// every corner on the road, exactly at ψ = 0. On the axle alone, a
/// keep-lane plan that swung its heading to lose arc length (ds/dt =
/// ν cos ψ/(1 − κd)) sat at d_min with ψ = −0.16 rad and its front corner
/// 0.46 m beyond the edge (sweeps/close_behind_lead.toml, c0051 at
/// 1.0 s; in `examples/instances/keep_lane_weaves_to_brake.json` the
/// front bumper 0.28 m beyond the bound). The axle's row is implied by the bumpers' (it lies between
/// them) and stays for the SQP's first phase, which leaves the bumper
/// rows out ([`StagePoint::bumper_rows`]: their bounds are then
/// infinite, and the QP drops such a row).
pub(crate) fn state_bounds(p: &StagePoint) -> [Constraint; 4] {
    let z = &p.z;
    let (lo, hi) = if p.bumper_rows {
        (p.road.d_min, p.road.d_max)
    } else {
        (f64::NEG_INFINITY, f64::INFINITY)
    };
    let [rear, front] = bumpers(&p.pb.ego, z[D], z[PSI])
        .map(|(d, slope)| Constraint::new(d, &[(D, 1.0), (PSI, slope)], lo, hi, false));
    [
        Constraint::new(z[V], &[(V, 1.0)], 0.0, p.pb.limits.speed_max_mps, false),
        Constraint::new(z[D], &[(D, 1.0)], p.road.d_min, p.road.d_max, false),
        rear,
        front,
    ]
}

/// The footprint's axis at the rear and the front bumper of an ego at
/// (d, ψ): d − r·sin ψ and d + f·sin ψ [m], each with its derivative in ψ.
pub(crate) fn bumpers(ego: &EgoShape, d: f64, psi: f64) -> [(f64, f64); 2] {
    let (sin, cos) = psi.sin_cos();
    [-ego.rear_m, ego.front_m].map(|l| (d + l * sin, l * cos))
}

/// O(j) ≤ ε_o (Eqs. 14–15) for actor `i`, as W_o,i ≤ ε_o/n_o in the
/// superellipse norm of its zone: h_i(s, d) ≥ ρ, soft.
pub(crate) fn zone_clearance(p: &StagePoint, i: usize) -> Constraint {
    let tv = &p.pb.tvapf;
    zone_field(p, tv.actors[i].zones[p.j].norm(p.z[S], p.z[D], tv.c))
}

/// h ≥ ρ for a field h of the zone at the stage's point.
fn zone_field(p: &StagePoint, h: crate::tvapf::Field2) -> Constraint {
    let tv = &p.pb.tvapf;
    Constraint::new(
        h.value,
        &[(S, h.ds), (D, h.dd)],
        tv.norm_threshold,
        f64::INFINITY,
        true,
    )
}

/// The row of [`zone_clearance`]: a tangent plane of the convex norm's
/// level set h = ρ, a safe inner approximation of the zone's outside;
/// far-away rows are clipped to keep the QP's numbers in range.
///
/// Which tangent plane is a choice. h is positively homogeneous, so the
/// linearisation h̄ + ∇h·Δ ≥ ρ is the plane at the point where the ray
/// from the zone's centre through the iterate meets the boundary. Along
/// the zone's axis (d = d_o) that plane faces along s only: an ego that
/// returns late from an overtake and runs into an oncoming zone is told
/// to fall back, never to move over, since ∂h/∂d = 0 there. For an
/// oncoming actor's zone, whose lane the ego only borrows, the row is
/// instead [`lateral_plane`]'s when that way out is the shorter one.
/// Inside the zone of a same-direction actor the radial plane stays: its
/// side face would hold a returning ego beside the lead rather than let
/// it pull in ahead (an oracle case went from 304 to 976 that way).
pub(crate) fn zone_row(p: &StagePoint, i: usize) -> Row {
    let oncoming = p.pb.tvapf.actors[i].direction == roads::Direction::Opposite;
    let plane = (oncoming && p.pb.config.oncoming_side_planes)
        .then(|| lateral_plane(p, i))
        .flatten();
    let mut row = plane
        .unwrap_or_else(|| {
            let tv = &p.pb.tvapf;
            let zone = &tv.actors[i].zones[p.j];
            zone_field(p, zone.row_norm(p.z[S], p.z[D], tv.c, tv.norm_threshold))
        })
        .row();
    row.lo = row.lo.max(-1e3);
    row
}

/// For an iterate inside actor `i`'s zone: the tangent plane at the
/// boundary point straight across it (the same s, on the nearer side that
/// is within the road's hard bounds), if that point is nearer in metres
/// than the radial one (from the centre of the norm that is the larger
/// at the iterate, about which it is homogeneous). As a row it reads
/// ρ + ∇h(b)·(z − b) ≥ ρ at that point b, and by convexity it implies
/// h ≥ ρ wherever it holds.
fn lateral_plane(p: &StagePoint, i: usize) -> Option<Constraint> {
    let tv = &p.pb.tvapf;
    let zone = &tv.actors[i].zones[p.j];
    let (s, d) = (p.z[S], p.z[D]);
    let rho = tv.norm_threshold;
    let h = zone.norm(s, d, tv.c).value;
    let ds = zone.offset_from_centre(s, d, tv.c);
    if !(h > 0.0 && h < rho) {
        return None;
    }
    let across_m = zone.half_width_at(s, rho, tv.c)?;
    let radial_m = (rho / h - 1.0) * ds.hypot(d - zone.d_o);
    let d_edge = [zone.d_o + across_m, zone.d_o - across_m]
        .into_iter()
        .filter(|e| (p.road.d_min..=p.road.d_max).contains(e))
        .min_by(|a, b| (a - d).abs().total_cmp(&(b - d).abs()))?;
    if (d_edge - d).abs() >= radial_m {
        return None;
    }
    let g = zone.norm(s, d_edge, tv.c);
    Some(Constraint::new(
        rho + g.dd * (d - d_edge),
        &[(S, g.ds), (D, g.dd)],
        rho,
        f64::INFINITY,
        true,
    ))
}

/// ξ_N ∈ A_ξ,f (Eq. 17): |d − d_centre| ≤ ε_d (soft), |ψ| ≤ ε_ψ,
/// 0 ≤ ν ≤ ν_ter, and [`stoppable`] before s_limit.
pub(crate) fn terminal(p: &StagePoint, set: &TerminalSet) -> [Constraint; 4] {
    let z = &p.z;
    [
        Constraint::new(
            z[D],
            &[(D, 1.0)],
            set.d_centre - set.d_tol,
            set.d_centre + set.d_tol,
            true,
        ),
        Constraint::new(z[PSI], &[(PSI, 1.0)], -set.psi_tol, set.psi_tol, false),
        Constraint::new(z[V], &[(V, 1.0)], 0.0, set.v_max, false),
        stoppable(p, set.s_limit),
    ]
}

/// s + D(ν) ≤ s_limit (soft), D of Eq. (16): the terminal set's stopping
/// condition, and the same where the worst-case window ends.
pub(crate) fn stoppable(p: &StagePoint, s_limit: f64) -> Constraint {
    let z = &p.z;
    let (dist, slope) = stopping_distance(z[V], p.pb.config);
    Constraint::new(
        z[S] + dist,
        &[(S, 1.0), (V, slope)],
        f64::NEG_INFINITY,
        s_limit,
        true,
    )
}

/// The row of [`stoppable`], its bound clipped to keep the QP's numbers
/// in range: the terminal set's, and the window's
/// (`safe_stop::WindowStop`) at its step.
pub(crate) fn stoppable_row(p: &StagePoint, s_limit: f64) -> Row {
    let mut row = stoppable(p, s_limit).row();
    row.hi = row.hi.min(1e4);
    row
}

/// A re-solve's [`Pin`] at its step (soft).
pub(crate) fn pinned(p: &StagePoint, pin: &Pin) -> Constraint {
    Constraint::new(p.z[S], &[(S, 1.0)], pin.lo_m, pin.hi_m, true)
}

/// The rows of [`terminal`]: ν ≥ 0 is stage N's speed row already.
pub(crate) fn terminal_rows(p: &StagePoint, set: &TerminalSet) -> [Row; 4] {
    let mut rows = terminal(p, set).map(|c| c.row());
    rows[2].lo = f64::NEG_INFINITY;
    rows[3] = stoppable_row(p, set.s_limit);
    rows
}

impl Problem<'_> {
    /// The largest violation of any constraint of Eq. (15) on a trajectory
    /// (metres for positions and the TVAPF's normalised distance, SI units
    /// otherwise), and the L1 sum used by the merit function; the terminal
    /// set counts once, by its largest violation.
    pub fn violation(&self, t: &Trajectory, rd: &RoadData) -> (f64, f64) {
        let n = self.steps();
        let (mut max, mut sum) = (0.0f64, 0.0);
        let mut add = |v: f64| {
            let v = v.max(0.0);
            max = max.max(v);
            sum += v;
        };
        for j in 0..n {
            let p = StagePoint::new(self, rd, t, j);
            input_bounds(&p)
                .iter()
                .chain(lateral_accel_bound(&p).iter())
                .flat_map(|c| c.excess())
                .for_each(&mut add);
        }
        for j in 1..=n {
            let p = StagePoint::new(self, rd, t, j);
            state_bounds(&p)
                .iter()
                .flat_map(|c| c.excess())
                .for_each(&mut add);
            for i in 0..self.tvapf.actors.len() {
                zone_clearance(&p, i)
                    .excess()
                    .into_iter()
                    .for_each(&mut add);
            }
        }
        if let Some(w) = &rd.window {
            let p = StagePoint::new(self, rd, t, w.step);
            stoppable(&p, w.s_limit)
                .excess()
                .into_iter()
                .for_each(&mut add);
        }
        for pin in &rd.pins {
            let p = StagePoint::new(self, rd, t, pin.step);
            pinned(&p, pin).excess().into_iter().for_each(&mut add);
        }
        let p = StagePoint::new(self, rd, t, n);
        let terminal = terminal(&p, &rd.terminal);
        add(terminal.iter().flat_map(|c| c.excess()).fold(0.0, f64::max));
        (max, sum)
    }
}

#[cfg(test)]
mod tests {
    use proptest::array::uniform8;
    use proptest::prelude::*;

    use super::*;
    use crate::ltp::ocp_qp::fixtures::load;
    use crate::ltp::stage::fixtures::{assert_gradients, with_point};
    use crate::ltp::stage::VecZ;
    use crate::ltp::Ltp;

    /// Every constraint of a stage, in a fixed order.
    fn all(p: &StagePoint, set: &TerminalSet) -> Vec<Constraint> {
        let mut cs = Vec::new();
        if p.has_input() {
            cs.extend(input_bounds(p));
            cs.extend(lateral_accel_bound(p));
        }
        if p.state_free() {
            cs.extend(state_bounds(p));
            cs.extend((0..p.pb.tvapf.actors.len()).map(|i| zone_clearance(p, i)));
        }
        if !p.has_input() {
            cs.extend(terminal(p, set));
        }
        cs
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Every constraint's gradient is the central difference of its
        /// value in each free variable of its stage (zero in those it does
        /// not list).
        #[test]
        fn every_constraint_s_gradient_is_the_derivative_of_its_value(
            j in 0..=70usize, actor in 0..2usize, u in uniform8(0.0f64..1.0)
        ) {
            with_point(j, actor, u, |p| {
                let set = p.pb.terminal_set(&[p.z[S], p.z[D], p.z[PSI], p.z[V]]);
                assert_gradients(p, |q| all(q, &set).iter().map(|c| (c.value, c.grad)).collect());
            });
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// The oncoming zone's lateral plane is a tangent plane of its
        /// level set h = ρ: it touches the boundary and lies below h
        /// everywhere (so its row, wherever it holds, keeps the ego out of
        /// the zone), and it demands less than the radial plane at the
        /// iterate only where it is the nearer way out.
        #[test]
        fn the_lateral_plane_is_a_tangent_plane_below_the_norm(
            j in 1..=70usize, u in uniform8(0.0f64..1.0), probe in uniform8(-3.0f64..3.0)
        ) {
            with_point(j, 1, u, |p| {
                let Some(c) = lateral_plane(p, 1) else { return };
                let tv = &p.pb.tvapf;
                let zone = &tv.actors[1].zones[p.j];
                let g = c.grad.dense();
                let plane = |s: f64, d: f64| c.value + g[S] * (s - p.z[S]) + g[D] * (d - p.z[D]);
                let h = |s: f64, d: f64| zone.norm(s, d, tv.c).value;
                for k in 0..4 {
                    let s = zone.s_c + probe[2 * k] * zone.half_s;
                    let d = zone.d_o + probe[2 * k + 1] * zone.half_d;
                    assert!(plane(s, d) <= h(s, d) + 1e-9, "({s}, {d}): {} > {}", plane(s, d), h(s, d));
                }
                // Where it touches: the same s, the boundary across.
                let d_edge = p.z[D] + (tv.norm_threshold - c.value) / g[D];
                assert!((h(p.z[S], d_edge) - tv.norm_threshold).abs() < 1e-9);
                assert!(d_edge >= p.road.d_min && d_edge <= p.road.d_max);
            });
        }

        /// A lead's zone trimmed at its rear (the larger of two superellipse
        /// norms, `Zone::norm`; the paper's lead is too fast for it, so the
        /// test trims its zones) is convex: the tangent plane at any iterate
        /// of its norm, and of the row's (`Zone::row_norm`), lies below the
        /// norm everywhere, across the kink where the two norms meet too,
        /// so the row keeps the ego out.
        #[test]
        fn the_trimmed_zone_s_linearisation_lies_below_its_norm(
            j in 1..=70usize, u in uniform8(0.0f64..1.0), probe in uniform8(-3.0f64..3.0)
        ) {
            with_point(j, 0, u, |p| {
                let tv = &p.pb.tvapf;
                let zone = crate::tvapf::Zone { trim_rear: true, ..tv.actors[0].zones[p.j] };
                let (s0, d0) = (p.z[S], p.z[D]);
                let h = |s: f64, d: f64| zone.norm(s, d, tv.c).value;
                for f in [zone.norm(s0, d0, tv.c), zone.row_norm(s0, d0, tv.c, tv.norm_threshold)] {
                    let plane = |s: f64, d: f64| f.value + f.ds * (s - s0) + f.dd * (d - d0);
                    for k in 0..4 {
                        let s = zone.s_c + probe[2 * k] * zone.half_s;
                        let d = zone.d_o + probe[2 * k + 1] * zone.half_d;
                        assert!(plane(s, d) <= h(s, d) + 1e-9, "({s}, {d}): {} > {}", plane(s, d), h(s, d));
                    }
                }
            });
        }
    }

    /// An ego on the oncoming car's lane centre inside its zone: the
    /// radial plane has no lateral part (∂h/∂d = 0), the row the QP gets
    /// moves it over to its own side of the road.
    #[test]
    fn on_an_oncoming_zone_s_axis_the_row_points_back_across() {
        let (j, actor) = (20, 1);
        with_point(j, actor, [0.5; 8], |p| {
            let tv = &p.pb.tvapf;
            let zone = tv.actors[actor].zones[j];
            assert_eq!(tv.actors[actor].direction, roads::Direction::Opposite);
            let mut q = *p;
            q.z[S] = zone.s_c - 0.8 * zone.half_s;
            q.z[D] = zone.d_o;
            let radial = zone_clearance(&q, actor);
            assert!(radial.value < tv.norm_threshold);
            assert_eq!(radial.grad.dense()[D], 0.0);
            let row = zone_row(&q, actor);
            assert!(row.e.dense()[D] < 0.0, "{row:?}");
            // The lead's zone keeps its radial row.
            let lead = tv.actors[0].zones[j];
            q.z[S] = lead.s_c - 0.8 * lead.half_s;
            q.z[D] = lead.d_o;
            assert_eq!(zone_row(&q, 0), zone_clearance(&q, 0).row());
        });
    }

    /// The terminal set by hand (Eqs. 16–17): with τ = 0.5 s, j = 10 m/s³
    /// and a = 4 m/s² the ego stops from 10 m/s in 10·(0.5 + 0.4 + 1.25) =
    /// 21.5 m.
    #[test]
    fn the_terminal_set_by_hand() {
        let l = load("paper_free_road.json");
        let ltp = Ltp::new(l.config.clone()).unwrap();
        let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
        let set = TerminalSet {
            d_centre: -2.0,
            d_tol: 0.3,
            psi_tol: 0.05,
            v_max: 12.5,
            s_limit: 500.0,
        };
        let road = pb.step_road(pb.steps(), 400.0);
        let worst = |x: [f64; 4]| {
            let mut z = VecZ::zeros();
            z.fixed_rows_mut::<4>(S).copy_from_slice(&x);
            let p = StagePoint {
                pb: &pb,
                road: &road,
                j: pb.steps(),
                z,
                bumper_rows: true,
            };
            terminal(&p, &set)
                .iter()
                .flat_map(|c| c.excess())
                .fold(0.0, f64::max)
        };
        assert_eq!(worst([400.0, -2.1, 0.01, 10.0]), 0.0);
        assert!((worst([480.0, -2.0, 0.0, 10.0]) - (480.0 + 21.5 - 500.0)).abs() < 1e-9);
        assert!((worst([400.0, -2.5, 0.0, 10.0]) - 0.2).abs() < 1e-9);
        assert!((worst([400.0, -2.0, -0.08, 10.0]) - 0.03).abs() < 1e-9);
        assert!((worst([400.0, -2.0, 0.0, 13.0]) - 0.5).abs() < 1e-9);
        assert!((worst([400.0, -2.0, 0.0, -1.0]) - 1.0).abs() < 1e-9);
    }
}
