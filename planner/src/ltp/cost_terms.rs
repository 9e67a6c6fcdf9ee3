//! The FHOCP's cost J (Eqs. 13–14), term by term: each term's value at a
//! stage of an iterate, its gradient in the stage's variables (`stage.rs`)
//! and the convex model of its Hessian that the SQP's QP uses, in one
//! place. [`Problem::cost`] sums the values; `OcpQp::fill` adds the
//! models.
//!
//! Every term is, to second order, a function φ of one linear form v·z of
//! the stage's variables: it gives its value, v, the slope φ′ and the
//! curvature φ″ ≥ 0, so its gradient is φ′·v and its Hessian model φ″·v·vᵀ
//! (positive semidefinite).
//! - The least-squares residuals w·r² of K_v·W_v (Eq. 2) and K_c·W_c:
//!   v = ∇r, φ′ = 2wr, φ″ = 2w, Gauss–Newton (exact where r is linear).
//! - The lateral field K_b·W_b + K_l·W_l (Eqs. 3–5), a function of d:
//!   v = e_d, φ″ its second derivative clipped at zero.
//! - Each actor's K_o·W_o (Eqs. 7 and 14), W_o = exp(−g(s, d)): v = ∇W_o,
//!   φ′ = K_o, φ″ = K_o/W_o, the exact second-order model of W_o with its
//!   exponent g linearised. It leaves out −K_o·W_o·∇²g, which is negative
//!   semidefinite (g = u^c + v^c is convex): the model is at least as
//!   curved as the term.

use super::problem::{Problem, RoadData, Trajectory};
use super::stage::{MatZ, Sparse, StagePoint, VecZ, ACC, ACC_PREV, D, S, V, YAW, YAW_PREV};
use crate::apf;
use crate::tvapf::ActorField;

/// Which term of Eq. (13) a [`Term`] belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum TermKind {
    /// K_v·W_v (Eq. 2): speed tracking and lateral-acceleration excess.
    Speed,
    /// K_b·W_b + K_l·W_l (Eqs. 3–5).
    LateralField,
    /// K_o·W_o of one actor (Eqs. 7, 14).
    Zone,
    /// K_c·W_c: lateral acceleration, yaw rate, acceleration, jerk, yaw
    /// acceleration.
    Comfort,
}

impl TermKind {
    /// A function of the position (s, d) alone.
    pub(crate) fn is_field(self) -> bool {
        matches!(self, Self::LateralField | Self::Zone)
    }
}

/// One cost term at a stage: its value and its second-order model
/// φ′·v·Δ + ½φ″·(v·Δ)² in the step Δ of the stage's variables.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Term {
    pub kind: TermKind,
    pub value: f64,
    /// v.
    pub dir: Sparse,
    /// φ′.
    pub slope: f64,
    /// φ″ ≥ 0.
    pub curvature: f64,
}

impl Term {
    /// The gradient φ′·v and the Hessian model φ″·v·vᵀ, dense.
    #[cfg(test)]
    pub(crate) fn dense(&self) -> (VecZ, MatZ) {
        let (mut h, mut g) = (MatZ::zeros(), VecZ::zeros());
        self.add_to(&mut h, &mut g);
        (g, h)
    }

    /// Adds the model to a stage's Hessian and gradient.
    pub(crate) fn add_to(&self, h: &mut MatZ, g: &mut VecZ) {
        self.dir.axpy(self.slope, g);
        self.dir.add_outer(self.curvature, h);
    }
}

/// A weighted least-squares residual: the term w·r², with ∇r.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Residual {
    pub weight: f64,
    pub r: f64,
    pub dr: Sparse,
}

impl Residual {
    /// w·r² with its Gauss–Newton model.
    pub(crate) fn term(&self, kind: TermKind) -> Term {
        Term {
            kind,
            value: self.weight * self.r * self.r,
            dir: self.dr,
            slope: 2.0 * self.weight * self.r,
            curvature: 2.0 * self.weight,
        }
    }
}

/// K_v·W_v (Eq. 2, one-sided, [`apf::speed_cost`]): the tracking residual
/// ν − v̄ and the lateral-acceleration excess relu(|νω| − a_l,max).
pub(crate) fn speed(p: &StagePoint) -> [Residual; 2] {
    let c = p.pb.config;
    let ((r1, dv1), (r2, dv2, dw2)) =
        apf::speed_cost(p.z[V], p.z[YAW], p.road.v_ref, c.lateral_accel_max_mps2);
    let excess = if p.has_input() {
        Sparse::new(&[(V, dv2), (YAW, dw2)])
    } else {
        Sparse::new(&[(V, dv2)])
    };
    [(r1, Sparse::new(&[(V, dv1)])), (r2, excess)].map(|(r, dr)| Residual {
        weight: c.k_v,
        r,
        dr,
    })
}

/// K_c·W_c at a stage with an input, as weighted residuals: lateral
/// acceleration ν·ω over a_l,max, ω over ω_max (keeps the heading still
/// where ν·ω vanishes, at low speed), α over a_max, the jerk Δα over
/// j_max·T_s and the yaw acceleration Δω over ω̇_max·T_s, the rates
/// against the carried inputs.
pub(crate) fn comfort(p: &StagePoint) -> [Residual; 5] {
    let cf = &p.pb.comfort;
    let z = &p.z;
    let (v, omega) = (z[V], z[YAW]);
    let a = cf.a_lat_max;
    let rate = |i: usize, prev: usize, step: f64| {
        let dr = if p.state_free() {
            Sparse::new(&[(i, 1.0 / step), (prev, -1.0 / step)])
        } else {
            Sparse::new(&[(i, 1.0 / step)])
        };
        ((z[i] - z[prev]) / step, dr)
    };
    [
        (
            cf.w_lateral,
            (v * omega / a, Sparse::new(&[(V, omega / a), (YAW, v / a)])),
        ),
        (
            cf.w_yaw_rate,
            (
                omega / cf.yaw_rate_max,
                Sparse::new(&[(YAW, 1.0 / cf.yaw_rate_max)]),
            ),
        ),
        (
            cf.w_accel,
            (z[ACC] / cf.a_max, Sparse::new(&[(ACC, 1.0 / cf.a_max)])),
        ),
        (cf.w_jerk, rate(ACC, ACC_PREV, cf.jerk_step)),
        (cf.w_yaw_accel, rate(YAW, YAW_PREV, cf.yaw_accel_step)),
    ]
    .map(|(w, (r, dr))| Residual {
        weight: p.pb.config.k_c * w,
        r,
        dr,
    })
}

/// K_b·W_b + K_l·W_l (Eqs. 3–5) at d, with the road's edges and the
/// keep-right boundary of the step: Newton in d, the curvature clipped at
/// zero.
pub(crate) fn lateral_field(p: &StagePoint) -> Term {
    let f = p.pb.field.at(p.z[D], &p.road.edges, p.road.d_keep);
    Term {
        kind: TermKind::LateralField,
        value: f.value,
        dir: Sparse::new(&[(D, 1.0)]),
        slope: f.d1,
        curvature: f.d2.max(0.0),
    }
}

/// Below this W_o the zone term has no model (its gradient is then below
/// ~1e-10, and K_o/W_o would overflow).
const ZONE_MODEL_MIN: f64 = 1e-12;

/// K_o·W_o (Eq. 7) of one actor's zone at step j, at (s, d).
pub(crate) fn zone(p: &StagePoint, actor: &ActorField) -> Term {
    let k = p.pb.config.k_o;
    let w = actor.zones[p.j].field(p.z[S], p.z[D], p.pb.tvapf.c);
    let (dir, slope, curvature) = if w.value > ZONE_MODEL_MIN {
        (Sparse::new(&[(S, w.ds), (D, w.dd)]), k, k / w.value)
    } else {
        (Sparse::new(&[]), 0.0, 0.0)
    };
    Term {
        kind: TermKind::Zone,
        value: k * w.value,
        dir,
        slope,
        curvature,
    }
}

/// Calls `f` with every term of Eq. (13)'s summand at stage `p`: K_v·W_v,
/// the lateral field, K_o·W_o of every actor (their sum is K_o·O(j), Eq.
/// 14) and, where the stage has an input, K_c·W_c.
pub(crate) fn for_each(p: &StagePoint, mut f: impl FnMut(Term)) {
    for r in speed(p) {
        f(r.term(TermKind::Speed));
    }
    f(lateral_field(p));
    for a in &p.pb.tvapf.actors {
        f(zone(p, a));
    }
    if p.has_input() {
        for r in comfort(p) {
            f(r.term(TermKind::Comfort));
        }
    }
}

impl Problem<'_> {
    /// The cost J of Eq. (13) on a trajectory, with road data `rd`.
    pub fn cost(&self, t: &Trajectory, rd: &RoadData) -> f64 {
        let mut total = 0.0;
        for j in 0..=self.steps() {
            for_each(&StagePoint::new(self, rd, t, j), |term| {
                total += term.value;
            });
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use proptest::array::uniform8;
    use proptest::prelude::*;

    use super::*;
    use crate::ltp::stage::fixtures::{
        assert_gradients, central, close, free_part, hessian, with_point,
    };
    use crate::ltp::stage::{NZ, SCALE};

    fn terms(p: &StagePoint) -> Vec<Term> {
        let mut all = Vec::new();
        for_each(p, |t| all.push(t));
        all
    }

    fn residuals(p: &StagePoint) -> Vec<Residual> {
        let mut all = speed(p).to_vec();
        if p.has_input() {
            all.extend(comfort(p));
        }
        all
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Every term's gradient is the central difference of its value in
        /// each free variable of its stage (zero in those it does not
        /// list), and its curvature is not negative.
        #[test]
        fn every_term_s_gradient_is_the_derivative_of_its_value(
            j in 0..=70usize, actor in 0..2usize, u in uniform8(0.0f64..1.0)
        ) {
            with_point(j, actor, u, |p| {
                assert_gradients(p, |q| {
                    terms(q).iter().map(|t| (t.value, t.dir.scaled(t.slope))).collect()
                });
                assert!(terms(p).iter().all(|t| t.curvature >= 0.0));
            });
        }

        /// Gauss–Newton: each least-squares term's model is 2w·∇r∇rᵀ, with
        /// ∇r the central difference of its residual, and it is the term's
        /// Hessian but for 2w·r·∇²r: exact where r is linear.
        #[test]
        fn the_least_squares_models_are_gauss_newton(
            j in 0..=70usize, u in uniform8(0.0f64..1.0)
        ) {
            with_point(j, 0, u, |p| {
                let a_l = p.pb.config.lateral_accel_max_mps2;
                // Away from the kink of the lateral excess, relu(|νω| − a_l).
                if ((p.z[V] * p.z[YAW]).abs() - a_l).abs() < 1e-2 {
                    return;
                }
                for (k, res) in residuals(p).iter().enumerate() {
                    let r_at = |q: &StagePoint| residuals(q)[k].r;
                    for i in (0..NZ).filter(|&i| p.is_free(i)) {
                        let fd = central(|h| r_at(&p.moved(i, h * SCALE[i])), 1e-6) / SCALE[i];
                        let dr = res.dr.dense()[i];
                        assert!(close(dr, fd, 1e-7), "residual {k} ∂/∂z[{i}]: {dr} vs {fd}");
                    }
                    let model = free_part(p, res.term(TermKind::Speed).dense().1);
                    let value = hessian(p, 1e-3, |q| residuals(q)[k].term(TermKind::Speed).value);
                    let r_hess = hessian(p, 1e-3, r_at);
                    let w = res.weight;
                    let scale = model.amax().max(1.0);
                    let rest = value - model - 2.0 * w * res.r * r_hess;
                    assert!(rest.amax() < 1e-5 * scale, "residual {k}: {rest}");
                    if r_hess.amax() == 0.0 {
                        assert!((value - model).amax() < 1e-5 * scale);
                    }
                }
            });
        }

        /// The lateral field's curvature is its second derivative in d,
        /// clipped at zero.
        #[test]
        fn the_lateral_field_is_clipped_newton(j in 1..=70usize, u in uniform8(0.0f64..1.0)) {
            with_point(j, 0, u, |p| {
                let t = lateral_field(p);
                let d2 = hessian(p, 1e-4, |q| lateral_field(q).value)[(D, D)];
                assert!(close(t.curvature, d2.max(0.0), 1e-5), "{} vs {d2}", t.curvature);
            });
        }

        /// Each zone's model is K_o·∇W∇Wᵀ/W (∇W the central difference of
        /// W): convex, and at least as curved as the term itself.
        #[test]
        fn the_zone_model_is_convex_and_bounds_the_zone_s_curvature(
            j in 1..=70usize, actor in 0..2usize, u in uniform8(0.0f64..1.0)
        ) {
            with_point(j, actor, u, |p| {
                let a = &p.pb.tvapf.actors[actor];
                let k = p.pb.config.k_o;
                let t = zone(p, a);
                let w = t.value / k;
                if w <= ZONE_MODEL_MIN {
                    return;
                }
                let grad_w = |i: usize| central(|h| zone(&p.moved(i, h), a).value / k, 1e-6);
                let (_, model) = t.dense();
                let outer = |x: usize, y: usize| k * grad_w(x) * grad_w(y) / w;
                let scale = model.amax().max(1.0);
                for (x, y) in [(S, S), (S, D), (D, D)] {
                    assert!((model[(x, y)] - outer(x, y)).abs() < 1e-6 * scale);
                }
                let exact = hessian(p, 1e-4, |q| zone(q, a).value);
                let gap = model.fixed_view::<2, 2>(S, S) - exact.fixed_view::<2, 2>(S, S);
                let tol = 1e-4 * scale;
                assert!(gap[(0, 0)] > -tol && gap[(1, 1)] > -tol, "{gap}");
                assert!(gap.determinant() > -tol * scale, "{gap}");
            });
        }
    }
}
