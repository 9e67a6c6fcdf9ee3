//! The FHOCP's stage variables: stage j of the horizon has
//! z_j = [x̃_j; u_j] = [s, d, ψ, ν, α₋, ω₋, α, ω], the state ξ_j of Eq.
//! (11) augmented with the previous input, so that the jerk bound and the
//! comfort term's rates, which couple consecutive inputs, are stage-local.
//! Here are their names, sizes and scales, the sparse linear forms the
//! cost terms (`cost_terms.rs`) and constraints (`constraints.rs`) are
//! written in, and a stage at an iterate ([`StagePoint`]), which both read
//! and the QP (`ocp_qp.rs`) linearises around.

use nalgebra::{SMatrix, SVector};

use super::problem::{Problem, RoadData, StepRoad, Trajectory};

/// Augmented state size (s, d, ψ, ν, α₋, ω₋).
pub(crate) const NX: usize = 6;
/// Input size (α, ω).
pub(crate) const NU: usize = 2;
/// Stage variables [x̃; u].
pub(crate) const NZ: usize = NX + NU;

/// Local indices of a stage's variables; the first four are also those
/// of ξ = [s, d, ψ, ν].
pub(crate) const S: usize = 0;
pub(crate) const D: usize = 1;
pub(crate) const PSI: usize = 2;
pub(crate) const V: usize = 3;
/// The previous stage's α and ω, carried in the state.
pub(crate) const ACC_PREV: usize = 4;
pub(crate) const YAW_PREV: usize = 5;
pub(crate) const ACC: usize = 6;
pub(crate) const YAW: usize = 7;

/// Variable scales: s [m], d [m], ψ [rad], ν [m/s], then α [m/s²] and ω
/// [rad/s] (twice: carried and current). Clarabel solves in these scaled
/// variables (DESIGN.md §6: roughly halves its interior-point iterations);
/// the proximal term and the step norm are measured in them.
pub(crate) const SCALE: [f64; NZ] = [100.0, 1.0, 0.1, 10.0, 1.0, 0.05, 1.0, 0.05];

pub(crate) type VecZ = SVector<f64, NZ>;
pub(crate) type MatZ = SMatrix<f64, NZ, NZ>;
pub(crate) type VecX = SVector<f64, NX>;
pub(crate) type MatX = SMatrix<f64, NX, NX>;

/// A linear form Σ c·z[i] over at most two of a stage's variables: a
/// constraint's gradient, a QP row, a cost term's direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sparse {
    idx: [usize; 2],
    coef: [f64; 2],
    len: usize,
}

impl Sparse {
    pub(crate) fn new(entries: &[(usize, f64)]) -> Self {
        let mut e = Self {
            idx: [0; 2],
            coef: [0.0; 2],
            len: entries.len(),
        };
        for (k, &(i, c)) in entries.iter().enumerate() {
            e.idx[k] = i;
            e.coef[k] = c;
        }
        e
    }

    pub(crate) fn entries(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..self.len).map(|k| (self.idx[k], self.coef[k]))
    }

    // `dot`, `axpy` and `add_outer_each` read both slots, an unused one
    // with its zero coefficient (adding a zero changes no value), with no
    // loop on `len`: the interior point method's passes over the rows
    // call them a thousand times an iteration.

    pub(crate) fn dot(&self, z: &VecZ) -> f64 {
        self.coef[0] * z[self.idx[0]] + self.coef[1] * z[self.idx[1]]
    }

    /// z += a·e.
    pub(crate) fn axpy(&self, a: f64, z: &mut VecZ) {
        z[self.idx[0]] += a * self.coef[0];
        z[self.idx[1]] += a * self.coef[1];
    }

    /// h += w·e·eᵀ, entry by entry (h[a][b] and h[b][a] each from its own
    /// product, as the Riccati factorisation has always added them).
    pub(crate) fn add_outer_each(&self, w: f64, h: &mut MatZ) {
        for a in 0..2 {
            for b in 0..2 {
                h[(self.idx[a], self.idx[b])] += w * self.coef[a] * self.coef[b];
            }
        }
    }

    /// a·e.
    pub(crate) fn scaled(mut self, a: f64) -> Self {
        self.coef.iter_mut().for_each(|c| *c *= a);
        self
    }

    /// h += w·e·eᵀ, exactly symmetric.
    pub(crate) fn add_outer(&self, w: f64, h: &mut MatZ) {
        for (k, (a, ca)) in self.entries().enumerate() {
            for (b, cb) in self.entries().skip(k) {
                let v = w * ca * cb;
                h[(a, b)] += v;
                if a != b {
                    h[(b, a)] += v;
                }
            }
        }
    }
}

/// Stage j of the FHOCP at an iterate: the values of its variables and
/// the data its cost terms and constraints read.
#[derive(Clone, Copy)]
pub(crate) struct StagePoint<'a> {
    pub pb: &'a Problem<'a>,
    /// The road data of step j, frozen at the iterate.
    pub road: &'a StepRoad,
    pub j: usize,
    /// z_j: ξ_j, the previous input (at j = 0 the one applied before the
    /// instance, a constant) and λ_j (zero at j = N, which has none).
    pub z: VecZ,
    /// [`RoadData::bumper_rows`].
    pub bumper_rows: bool,
}

impl<'a> StagePoint<'a> {
    pub(crate) fn new(pb: &'a Problem<'a>, rd: &'a RoadData, t: &Trajectory, j: usize) -> Self {
        let mut z = VecZ::zeros();
        z.fixed_rows_mut::<4>(S).copy_from_slice(&t.xi[j]);
        let prev = if j == 0 { pb.u_prev } else { t.lam[j - 1] };
        z.fixed_rows_mut::<2>(ACC_PREV).copy_from_slice(&prev);
        if j < pb.steps() {
            z.fixed_rows_mut::<2>(ACC).copy_from_slice(&t.lam[j]);
        }
        Self {
            pb,
            road: &rd.steps[j],
            j,
            z,
            bumper_rows: rd.bumper_rows,
        }
    }

    /// Whether the stage has an input (j < N).
    pub(crate) fn has_input(&self) -> bool {
        self.j < self.pb.steps()
    }

    /// Whether ξ_j and the carried input are variables (j ≥ 1: ξ_0 and
    /// the input before the instance are given).
    pub(crate) fn state_free(&self) -> bool {
        self.j >= 1
    }
}

/// Stage points and finite differences for the linearisation's tests.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::*;
    use crate::ltp::ocp_qp::fixtures::load;
    use crate::ltp::Ltp;

    impl StagePoint<'_> {
        /// Whether variable `i` of the stage is free: the partial
        /// derivatives a stage's terms and rows have.
        pub(crate) fn is_free(&self, i: usize) -> bool {
            if i < NX {
                self.state_free()
            } else {
                self.has_input()
            }
        }

        /// The point with z[i] moved by `dz`.
        pub(crate) fn moved(&self, i: usize, dz: f64) -> Self {
            let mut p = *self;
            p.z[i] += dz;
            p
        }
    }

    /// Calls `f` with a point of stage j of the paper's lead-and-oncoming
    /// instance, drawn from `u` (eight numbers in [0, 1]): (s, d) within
    /// 1.5 half-sizes of actor `actor`'s zone at step j, ψ within ±0.3 rad,
    /// ν in [0.5, 16] m/s, α, α₋ in [−4, 2] m/s², ω, ω₋ within ±0.3 rad/s.
    pub(crate) fn with_point(j: usize, actor: usize, u: [f64; NZ], f: impl FnOnce(&StagePoint)) {
        let l = load("paper_lead_and_oncoming.json");
        let ltp = Ltp::new(l.config.clone()).unwrap();
        let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
        let zone = pb.tvapf.actors[actor % pb.tvapf.actors.len()].zones[j];
        let span = |u: f64, lo: f64, hi: f64| lo + u * (hi - lo);
        let z = VecZ::from([
            span(u[0], -1.5, 1.5) * zone.half_s + zone.s_c,
            span(u[1], -1.5, 1.5) * zone.half_d + zone.d_o,
            span(u[2], -0.3, 0.3),
            span(u[3], 0.5, 16.0),
            span(u[4], -4.0, 2.0),
            span(u[5], -0.3, 0.3),
            span(u[6], -4.0, 2.0),
            span(u[7], -0.3, 0.3),
        ]);
        let road = pb.step_road(j, z[S]);
        let mut p = StagePoint {
            pb: &pb,
            road: &road,
            j,
            z,
            bumper_rows: true,
        };
        if !p.has_input() {
            p.z.fixed_rows_mut::<NU>(ACC).fill(0.0);
        }
        f(&p);
    }

    impl Sparse {
        pub(crate) fn dense(&self) -> VecZ {
            let mut v = VecZ::zeros();
            self.axpy(1.0, &mut v);
            v
        }
    }

    /// Each (value, gradient) that `items` gives at `p` has as its
    /// gradient the central difference of its value in every free variable
    /// of `p` (zero in those it lists no entry for).
    pub(crate) fn assert_gradients(
        p: &StagePoint,
        items: impl Fn(&StagePoint) -> Vec<(f64, Sparse)>,
    ) {
        let base = items(p);
        for i in (0..NZ).filter(|&i| p.is_free(i)) {
            let h = 1e-6 * SCALE[i];
            let (plus, minus) = (items(&p.moved(i, h)), items(&p.moved(i, -h)));
            for (k, (_, grad)) in base.iter().enumerate() {
                let fd = (plus[k].0 - minus[k].0) / (2.0 * h);
                let g = grad.dense()[i];
                assert!(close(g, fd, 1e-6), "item {k} ∂/∂z[{i}]: {g} vs {fd}");
            }
        }
    }

    /// The central difference of f at 0 with step h.
    pub(crate) fn central(f: impl Fn(f64) -> f64, h: f64) -> f64 {
        (f(h) - f(-h)) / (2.0 * h)
    }

    /// The Hessian of f(z) over the free variables of `p`, by second
    /// differences with steps `rel`·SCALE.
    pub(crate) fn hessian(p: &StagePoint, rel: f64, f: impl Fn(&StagePoint) -> f64) -> MatZ {
        let mut hess = MatZ::zeros();
        let free: Vec<usize> = (0..NZ).filter(|&i| p.is_free(i)).collect();
        for &a in &free {
            for &b in &free {
                let (ha, hb) = (rel * SCALE[a], rel * SCALE[b]);
                let at = |da: f64, db: f64| f(&p.moved(a, da).moved(b, db));
                hess[(a, b)] = if a == b {
                    (f(&p.moved(a, ha)) - 2.0 * f(p) + f(&p.moved(a, -ha))) / (ha * ha)
                } else {
                    (at(ha, hb) - at(ha, -hb) - at(-ha, hb) + at(-ha, -hb)) / (4.0 * ha * hb)
                };
            }
        }
        hess
    }

    /// `m` on the free variables of `p` only (a term's entries on a fixed
    /// variable are inert).
    pub(crate) fn free_part(p: &StagePoint, mut m: MatZ) -> MatZ {
        for i in (0..NZ).filter(|&i| !p.is_free(i)) {
            m.row_mut(i).fill(0.0);
            m.column_mut(i).fill(0.0);
        }
        m
    }

    /// |got − want| ≤ tol·max(1, |want|).
    pub(crate) fn close(got: f64, want: f64, tol: f64) -> bool {
        (got - want).abs() <= tol * want.abs().max(1.0)
    }
}
