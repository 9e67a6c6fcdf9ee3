//! The QP subproblem of the SQP, stage by stage: in the step Δ = z − z̄
//! around an iterate z̄, the convex model of every cost term
//! (`cost_terms.rs`: Gauss–Newton for the least-squares terms, clipped
//! second derivatives for the lateral field, the TVAPF with its exponent
//! linearised) plus a proximal term μ‖Δ‖² in scaled variables, the
//! linearised dynamics (Eq. 12) and every constraint's row
//! (`constraints.rs`): the input, jerk, yaw-rate, speed and road bounds,
//! the TVAPF constraints as tangent planes of the convex superellipse norm
//! (a safe inner approximation: a step that satisfies them keeps
//! W_o ≤ ε_o exactly) and the Safe-Stop terminal set (Eqs. 16–17). The
//! TVAPF and terminal rows are elastic: each side of such a row has its own
//! slack, L1-penalised, so an infeasible linearisation still gives a step.
//!
//! The form is the optimal-control QP of structure-exploiting solvers
//! (HPIPM's OCP QP): stage k has variables z_k = [x̃_k; u_k] (`stage.rs`:
//! the state augmented with the previous input), a dense 8×8 Hessian,
//! dynamics x̃_{k+1} = A_k x̃_k + B_k u_k + c_k and a few sparse rows
//! lo ≤ e·z_k ≤ hi. Only the model's blocks of A_k and B_k (4×4 and 4×2,
//! Eq. 12) are stored: the carried inputs' rows are α₋⁺ = α, ω₋⁺ = ω.
//! x̃_0 is fixed (Δx̃_0 = 0) and stage N has no input.
//!
//! Two solvers read it: the Riccati interior point method of `ipm.rs`
//! and Clarabel (`qp_clarabel.rs`), which sees the same QP as one sparse
//! problem.

use nalgebra::{Matrix4, Matrix4x2, Vector4};
use vehicles::models::{ContinuousModel, FrenetPointMass};

use super::problem::{Problem, RoadData, Trajectory};
use super::stage::{
    MatZ, Sparse, StagePoint, VecZ, ACC, ACC_PREV, D, PSI, S, SCALE, V, YAW, YAW_PREV,
};
use super::{constraints, cost_terms};

/// Structurally non-zero entries of a stage Hessian (upper triangle): the
/// TVAPF's (s,s), (s,d), (d,d); (ψ,ψ) from the proximal term; (ν,ν) and
/// (ν,ω) from the speed and lateral-acceleration terms; the inputs and
/// their rates against the carried inputs.
pub(crate) const H_ENTRIES: [(usize, usize); 12] = [
    (S, S),
    (S, D),
    (D, D),
    (PSI, PSI),
    (V, V),
    (V, YAW),
    (ACC_PREV, ACC_PREV),
    (ACC_PREV, ACC),
    (YAW_PREV, YAW_PREV),
    (YAW_PREV, YAW),
    (ACC, ACC),
    (YAW, YAW),
];

/// Structurally non-zero entries of the point-mass model's discrete
/// Jacobians (Eq. 12): s⁺ and d⁺ depend on their own coordinate, ψ, ν and
/// both inputs; ψ⁺ on ψ and ω; ν⁺ on ν and α. The carried inputs'
/// rows of B are the identity and A has none.
pub(crate) const A_ENTRIES: [(usize, usize); 8] = [
    (S, S),
    (S, PSI),
    (S, V),
    (D, D),
    (D, PSI),
    (D, V),
    (PSI, PSI),
    (V, V),
];
pub(crate) const B_ENTRIES: [(usize, usize); 6] =
    [(S, 0), (S, 1), (D, 0), (D, 1), (PSI, 1), (V, 0)];

/// One row lo ≤ e·z ≤ hi over a stage's variables (a side may be
/// infinite). A soft row's sides each get an L1-penalised slack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Row {
    pub(crate) e: Sparse,
    pub(crate) lo: f64,
    pub(crate) hi: f64,
    pub(crate) soft: bool,
}

impl Row {
    pub(crate) fn entries(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.e.entries()
    }

    pub(crate) fn dot(&self, z: &VecZ) -> f64 {
        self.e.dot(z)
    }

    /// z += a·e.
    pub(crate) fn axpy(&self, a: f64, z: &mut VecZ) {
        self.e.axpy(a, z);
    }
}

/// One stage: ½zᵀHz + gᵀz, the dynamics to the next stage and the rows.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Stage {
    pub(crate) h: MatZ,
    pub(crate) g: VecZ,
    /// ξ_{k+1} = a ξ_k + b λ_k + c (the model's part of the dynamics).
    pub(crate) a: Matrix4<f64>,
    pub(crate) b: Matrix4x2<f64>,
    pub(crate) c: Vector4<f64>,
    pub(crate) rows: Vec<Row>,
}

/// The QP of one SQP iterate, stages 0..=N.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct OcpQp {
    pub(crate) stages: Vec<Stage>,
    /// L1 penalty per unit of slack.
    pub(crate) slack_penalty: f64,
    /// Actors whose TVAPF row is kept at each stage.
    pairs_by_stage: Vec<Vec<usize>>,
}

/// The solution of the QP: the step of every state and input, and the
/// total slack the elastic rows needed.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct QpStep {
    /// Δξ_k, k = 0..=N (Δξ_0 = 0).
    pub(crate) dx: Vec<[f64; 4]>,
    /// Δλ_k, k = 0..N−1.
    pub(crate) du: Vec<[f64; 2]>,
    /// Σ of the slacks [row units].
    pub(crate) slack_sum: f64,
}

impl QpStep {
    /// λ_k + α·Δλ_k.
    pub(crate) fn inputs_after(&self, t: &Trajectory, alpha: f64) -> Vec<[f64; 2]> {
        t.lam
            .iter()
            .zip(&self.du)
            .map(|(u, d)| [u[0] + alpha * d[0], u[1] + alpha * d[1]])
            .collect()
    }

    /// ∞-norm of the step in scaled variables.
    pub(crate) fn norm(&self) -> f64 {
        let x = self
            .dx
            .iter()
            .flat_map(|d| (0..4).map(|i| (d[i] / SCALE[i]).abs()));
        let u = self
            .du
            .iter()
            .flat_map(|d| (0..2).map(|i| (d[i] / SCALE[ACC + i]).abs()));
        x.chain(u).fold(0.0, f64::max)
    }
}

impl OcpQp {
    /// An empty model for N steps with the TVAPF rows of `pairs`
    /// ((actor, step) pairs, see [`super::qp::relevant_pairs`]).
    pub(crate) fn new(n: usize, pairs: &[(usize, usize)]) -> Self {
        let mut pairs_by_stage = vec![Vec::new(); n + 1];
        for &(i, j) in pairs {
            pairs_by_stage[j].push(i);
        }
        let stage = Stage {
            h: MatZ::zeros(),
            g: VecZ::zeros(),
            a: Matrix4::zeros(),
            b: Matrix4x2::zeros(),
            c: Vector4::zeros(),
            rows: Vec::new(),
        };
        Self {
            stages: vec![stage; n + 1],
            slack_penalty: 0.0,
            pairs_by_stage,
        }
    }

    pub(crate) fn steps(&self) -> usize {
        self.stages.len() - 1
    }

    /// Writes the model at iterate `t` (road data `rd`) with proximal
    /// weight `mu`: every cost term's convex model (`cost_terms.rs`), the
    /// dynamics and every constraint's row (`constraints.rs`). The number
    /// and kind of rows of every stage depend only on N and the pairs, so
    /// Clarabel's symbolic factorisation stays valid.
    pub(crate) fn fill(&mut self, pb: &Problem, t: &Trajectory, rd: &RoadData, mu: f64) {
        let n = self.steps();
        self.slack_penalty = pb.config.slack_penalty;
        for j in 0..=n {
            let p = StagePoint::new(pb, rd, t, j);
            let st = &mut self.stages[j];
            st.h.fill(0.0);
            st.g.fill(0.0);
            st.rows.clear();

            // ---- Cost (Eq. 13). ξ_0 is fixed: at stage 0 the fields, functions
            // of (s, d) alone, are constants; the other terms involve λ_0
            // (their entries on ν_0 are inert).
            cost_terms::for_each(&p, |term| {
                if p.state_free() || !term.kind.is_field() {
                    term.add_to(&mut st.h, &mut st.g);
                }
            });
            // Proximal term, once per variable: the carried inputs are the
            // previous stage's.
            for i in [S, D, PSI, V, ACC, YAW] {
                st.h[(i, i)] += mu / (SCALE[i] * SCALE[i]);
            }

            // ---- Dynamics (Eq. 12) and the defect of the iterate (zero for
            // a rollout).
            if p.has_input() {
                let dm =
                    FrenetPointMass.discretise(&t.xi[j].into(), &t.lam[j].into(), pb.config.dt_s);
                st.a = dm.a;
                st.b = dm.b;
                for i in 0..4 {
                    st.c[i] = dm.next[i] - t.xi[j + 1][i];
                }
            }

            // ---- Rows (Eq. 15), in a fixed order.
            let rows = &mut st.rows;
            if p.has_input() {
                rows.extend(constraints::input_bounds(&p).map(|c| c.row()));
                rows.extend(constraints::lateral_accel_bound(&p).map(|c| c.row()));
            }
            if p.state_free() {
                rows.extend(constraints::state_bounds(&p).map(|c| c.row()));
                let pairs = &self.pairs_by_stage[j];
                rows.extend(pairs.iter().map(|&i| constraints::zone_row(&p, i)));
            }
            if let Some(w) = rd.window.as_ref().filter(|w| w.step == j) {
                rows.push(constraints::stoppable_row(&p, w.s_limit));
            }
            if j == n {
                rows.extend(constraints::terminal_rows(&p, &rd.terminal));
            }
            let pins = rd.pins.iter().filter(|pin| pin.step == j);
            rows.extend(pins.map(|pin| constraints::pinned(&p, pin).row()));
        }
    }
}

/// Checks of a step against the QP, for the solvers' tests.
#[cfg(test)]
impl OcpQp {
    /// Stage k's variables z_k of a step (the carried inputs are the
    /// previous stage's; x̃_0 and stage N's input are zero).
    pub(crate) fn stage_vars(&self, step: &QpStep, k: usize) -> VecZ {
        let mut z = VecZ::zeros();
        if k >= 1 {
            z.fixed_rows_mut::<4>(0).copy_from_slice(&step.dx[k]);
            z[ACC_PREV] = step.du[k - 1][0];
            z[YAW_PREV] = step.du[k - 1][1];
        }
        if k < self.steps() {
            z[ACC] = step.du[k][0];
            z[YAW] = step.du[k][1];
        }
        z
    }

    /// The QP's objective at a step, with the least slacks the step
    /// needs (ρ times the soft rows' violation).
    pub(crate) fn objective(&self, step: &QpStep) -> f64 {
        let quad: f64 = (0..=self.steps())
            .map(|k| {
                let (st, z) = (&self.stages[k], self.stage_vars(step, k));
                0.5 * z.dot(&(st.h * z)) + st.g.dot(&z)
            })
            .sum();
        quad + self.slack_penalty * self.violation(step).1
    }

    /// The largest violation of the dynamics and of the hard rows at a
    /// step, and the total violation of the soft rows.
    pub(crate) fn violation(&self, step: &QpStep) -> (f64, f64) {
        let n = self.steps();
        let (mut hard, mut soft) = (0.0f64, 0.0);
        for k in 0..=n {
            let (st, z) = (&self.stages[k], self.stage_vars(step, k));
            if k < n {
                let x = Vector4::from_column_slice(&step.dx[k]);
                let u = nalgebra::Vector2::from_column_slice(&step.du[k]);
                let next = st.a * x + st.b * u + st.c;
                for i in 0..4 {
                    hard = hard.max((next[i] - step.dx[k + 1][i]).abs());
                }
            }
            for r in &st.rows {
                let v = r.dot(&z);
                let excess = (r.lo - v).max(v - r.hi).max(0.0);
                if r.soft {
                    soft += excess;
                } else {
                    hard = hard.max(excess);
                }
            }
        }
        (hard, soft)
    }
}

/// QPs of the shipped instances, shared by the solvers' tests.
#[cfg(test)]
pub(crate) mod fixtures {
    use std::path::PathBuf;

    use super::{OcpQp, QpStep};
    use crate::instance::{Instance, Loaded};
    use crate::ltp::hypotheses::initial_guesses;
    use crate::ltp::qp::relevant_pairs;
    use crate::ltp::{Ltp, Trajectory};

    /// The problem of a shipped instance.
    pub(crate) fn with_problem(name: &str, f: impl FnOnce(&crate::ltp::Problem)) {
        let l = load(name);
        let ltp = Ltp::new(l.config.clone()).unwrap();
        f(&ltp.problem(&l.road, &l.ego, &l.actors).unwrap());
    }

    /// The bench's instances from the paper's scenario.
    pub(crate) const PAPER_INSTANCES: [&str; 4] = [
        "paper_free_road.json",
        "paper_lead_only.json",
        "paper_lead_and_oncoming.json",
        "paper_mid_overtake.json",
    ];

    pub(crate) fn load(name: &str) -> Loaded {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../examples/instances")
            .join(name);
        Instance::load(&path).unwrap()
    }

    /// The QP of every hypothesis's first SQP iterate of a shipped
    /// instance, with its inputs shifted by `du` [m/s², rad/s].
    pub(crate) fn first_qps(l: &Loaded, du: [f64; 2]) -> Vec<OcpQp> {
        let ltp = Ltp::new(l.config.clone()).unwrap();
        let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
        initial_guesses(&pb, None)
            .into_iter()
            .map(|(_, g)| {
                let lam = g.lam.iter().map(|u| [u[0] + du[0], u[1] + du[1]]).collect();
                let t = Trajectory::rollout(pb.x0, lam, pb.config.dt_s);
                let rd = pb.road_data(&t);
                let mut qp = OcpQp::new(pb.steps(), &relevant_pairs(&pb));
                qp.fill(&pb, &t, &rd, 0.1);
                qp
            })
            .collect()
    }

    /// For every hypothesis of a shipped instance whose first QP needs no
    /// slack: that QP, and the QP at the iterate its full step leads to
    /// (the SQP's second QP).
    pub(crate) fn second_qps(l: &Loaded) -> Vec<(OcpQp, OcpQp)> {
        let ltp = Ltp::new(l.config.clone()).unwrap();
        let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
        let qp_at = |t: &Trajectory| {
            let mut qp = OcpQp::new(pb.steps(), &relevant_pairs(&pb));
            qp.fill(&pb, t, &pb.road_data(t), 0.1);
            qp
        };
        initial_guesses(&pb, None)
            .into_iter()
            .filter_map(|(_, g)| {
                let first = qp_at(&g);
                let step = crate::ltp::ipm::Ipm::default().solve(&first).ok()?;
                (step.slack_sum <= pb.config.feasibility_tol).then(|| {
                    let next =
                        Trajectory::rollout(pb.x0, step.inputs_after(&g, 1.0), pb.config.dt_s);
                    (first, qp_at(&next))
                })
            })
            .collect()
    }

    /// `ours` reaches the objective of `reference` within `rel_tol`
    /// (relative, or absolute below 1) and satisfies the dynamics and hard
    /// rows to `hard_tol`, its slacks covering the soft rows' violation (to
    /// the fast Clarabel's feasibility tolerance).
    pub(crate) fn assert_same_optimum(
        qp: &OcpQp,
        ours: &QpStep,
        reference: &QpStep,
        rel_tol: f64,
        hard_tol: f64,
    ) {
        let (f, f_ref) = (qp.objective(ours), qp.objective(reference));
        assert!(
            (f - f_ref).abs() <= rel_tol * f_ref.abs().max(1.0),
            "objective {f} vs the reference's {f_ref}"
        );
        let (hard, soft) = qp.violation(ours);
        assert!(hard < hard_tol, "hard violation {hard}");
        let slack = ours.slack_sum;
        assert!(soft <= slack + 1e-4 * slack.max(1.0), "{soft} > {slack}");
    }
}

/// The QP's model against finite differences of the FHOCP it linearises
/// (`cost_terms.rs` and `constraints.rs` test each term and constraint
/// alone): at random iterates of the shipped instances, the gradient
/// against [`Problem::cost`], the Hessian where its model is exact, and
/// the rows against the constraint values they are offsets of.
#[cfg(test)]
mod tests {
    use nalgebra::SymmetricEigen;
    use proptest::collection::vec;
    use proptest::prelude::*;

    use super::fixtures::{load, PAPER_INSTANCES};
    use super::*;
    use crate::config::PlannerConfig;
    use crate::ltp::hypotheses::initial_guesses;
    use crate::ltp::qp::relevant_pairs;
    use crate::ltp::stage::fixtures::close;
    use crate::ltp::stage::{NU, NX, NZ};
    use crate::ltp::Ltp;

    /// Calls `f` at every hypothesis's guess of a shipped instance with
    /// its inputs shifted by `noise` (one pair a step), rolled out, with
    /// the road data there.
    fn at_iterates(
        name: &str,
        noise: &[(f64, f64)],
        mut f: impl FnMut(&Problem, &Trajectory, &RoadData),
    ) {
        let l = load(name);
        // The plain linearisation everywhere: the oncoming zones' side
        // planes are tangent planes, not derivatives (their own tests are
        // in constraints.rs).
        let config = PlannerConfig {
            oncoming_side_planes: false,
            ..l.config.clone()
        };
        let ltp = Ltp::new(config).unwrap();
        let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
        assert_eq!(noise.len(), pb.steps());
        for (_, g) in initial_guesses(&pb, None) {
            let lam = g.lam.iter().zip(noise);
            let lam = lam.map(|(u, e)| [u[0] + e.0, u[1] + e.1]).collect();
            let t = Trajectory::rollout(pb.x0, lam, pb.config.dt_s);
            f(&pb, &t, &pb.road_data(&t));
        }
    }

    fn filled(pb: &Problem, t: &Trajectory, rd: &RoadData, mu: f64) -> OcpQp {
        let mut qp = OcpQp::new(pb.steps(), &relevant_pairs(pb));
        qp.fill(pb, t, rd, mu);
        qp
    }

    /// The trajectory's free variables (j, i): the states i of steps
    /// 1..=N and the inputs i (ACC, YAW) of steps 0..N.
    fn variables(n: usize) -> impl Iterator<Item = (usize, usize)> {
        let states = (1..=n).flat_map(|j| [S, D, PSI, V].map(|i| (j, i)));
        states.chain((0..n).flat_map(|j| [ACC, YAW].map(|i| (j, i))))
    }

    /// `t` with variable (j, i) moved by h, the other states kept.
    fn moved(t: &Trajectory, j: usize, i: usize, h: f64) -> Trajectory {
        let mut t = t.clone();
        match i {
            ACC | YAW => t.lam[j][i - ACC] += h,
            _ => t.xi[j][i] += h,
        }
        t
    }

    /// The (stage, local index) entries of variable (j, i): a state's is
    /// its stage's; an input's is its stage's and the next stage's carried
    /// input.
    fn entries(n: usize, j: usize, i: usize) -> Vec<(usize, usize)> {
        match i {
            ACC | YAW if j < n => vec![(j, i), (j + 1, i - ACC + ACC_PREV)],
            _ => vec![(j, i)],
        }
    }

    /// dJ/dλ_k along the rollout from the QP's stage gradients and
    /// dynamics: the adjoint recursion p_k = g_x̃,k + Ãᵀp_{k+1}, with
    /// Ã = [A 0; 0 0] and B̃ = [B; I].
    fn rollout_gradient(qp: &OcpQp) -> Vec<[f64; 2]> {
        let n = qp.steps();
        let mut p = qp.stages[n].g.fixed_rows::<NX>(S).into_owned();
        let mut out = vec![[0.0; 2]; n];
        for k in (0..n).rev() {
            let st = &qp.stages[k];
            let (p4, carried) = (p.fixed_rows::<4>(S), p.fixed_rows::<NU>(ACC_PREV));
            let du = st.g.fixed_rows::<NU>(ACC) + st.b.transpose() * p4 + carried;
            out[k] = [du[0], du[1]];
            let ap = st.a.transpose() * p4;
            p = st.g.fixed_rows::<NX>(S).into_owned();
            p.fixed_rows_mut::<4>(S).zip_apply(&ap, |a, b| *a += b);
        }
        out
    }

    /// The central difference of `f` at 0 with step h, or `None` where f
    /// is not smooth at that scale (a kink of a clamp or of the field's
    /// cut-off between −h and h): there the step-h and step-h/4 differences
    /// disagree and neither is a derivative to compare with.
    fn smooth_fd(f: impl Fn(f64) -> f64, h: f64) -> Option<f64> {
        let fd = |h: f64| (f(h) - f(-h)) / (2.0 * h);
        let (coarse, fine) = (fd(h), fd(0.25 * h));
        close(coarse, fine, 1e-5).then_some(coarse)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]

        /// The QP's gradient is that of Problem::cost: per variable at a
        /// fixed trajectory (an input's is its stage's entry plus the next
        /// stage's carried one), and along the rollout through the QP's
        /// dynamics (which tests A_k and B_k).
        #[test]
        fn the_qp_gradient_is_the_cost_s(
            instance in 0..4usize, noise in vec((-0.5f64..0.5, -0.03f64..0.03), 70)
        ) {
            at_iterates(PAPER_INSTANCES[instance], &noise, |pb, t, rd| {
                let (n, dt) = (pb.steps(), pb.config.dt_s);
                let qp = filled(pb, t, rd, 0.1);
                let (mut checked, mut kinks) = (0, 0);
                for (j, i) in variables(n) {
                    let cost = |h: f64| pb.cost(&moved(t, j, i, h), rd);
                    checked += 1;
                    let Some(fd) = smooth_fd(cost, 1e-5 * SCALE[i]) else {
                        kinks += 1;
                        continue;
                    };
                    let g: f64 = entries(n, j, i).iter().map(|&(k, l)| qp.stages[k].g[l]).sum();
                    assert!(close(g, fd, 1e-5), "∂J/∂z_{j}[{i}]: {g} vs {fd}");
                }
                // Kinks are rare: the check is not vacuous.
                assert!(kinks * 50 <= checked, "{kinks} of {checked} variables at a kink");
                for (j, g) in rollout_gradient(&qp).iter().enumerate() {
                    for (k, &g) in g.iter().enumerate() {
                        let cost = |h: f64| {
                            let mut lam = t.lam.clone();
                            lam[j][k] += h;
                            pb.cost(&Trajectory::rollout(pb.x0, lam, dt), rd)
                        };
                        let Some(fd) = smooth_fd(cost, 1e-5 * SCALE[ACC + k]) else { continue };
                        assert!(close(g, fd, 1e-5), "dJ/dλ_{j}[{k}]: {g} vs {fd}");
                    }
                }
            });
        }

        /// With μ = 0 every stage's Hessian is PSD, has no entry outside
        /// H_ENTRIES (all Clarabel reads), and is the cost's where its model
        /// is exact: in ν_j, α_j and ω_j, and between consecutive α and
        /// consecutive ω, the terms are quadratic (relu(|νω| − a_l)²
        /// piecewise so). μ adds μ/SCALE² to each variable's diagonal once.
        #[test]
        fn the_qp_hessian_is_psd_and_the_cost_s_where_exact(
            instance in 0..4usize, noise in vec((-0.5f64..0.5, -0.03f64..0.03), 70)
        ) {
            at_iterates(PAPER_INSTANCES[instance], &noise, |pb, t, rd| {
                let n = pb.steps();
                let (qp, prox) = (filled(pb, t, rd, 0.0), filled(pb, t, rd, 0.3));
                for (st, sp) in qp.stages.iter().zip(&prox.stages) {
                    let scale = st.h.amax().max(1.0);
                    let min = SymmetricEigen::new(st.h).eigenvalues.min();
                    assert!(min > -1e-9 * scale, "eigenvalue {min}");
                    for (a, b) in (0..NZ).flat_map(|a| (0..NZ).map(move |b| (a, b))) {
                        let listed = H_ENTRIES.contains(&(a.min(b), a.max(b)));
                        assert!(listed || st.h[(a, b)] == 0.0, "H[({a}, {b})] = {}", st.h[(a, b)]);
                        let mu = if a == b && a != ACC_PREV && a != YAW_PREV {
                            0.3 / (SCALE[a] * SCALE[a])
                        } else {
                            0.0
                        };
                        assert!(close(sp.h[(a, b)] - st.h[(a, b)], mu, 1e-12));
                    }
                }
                let a_l = pb.config.lateral_accel_max_mps2;
                let kinked = |t: &Trajectory, j: usize| {
                    let omega = if j < n { t.lam[j][1] } else { 0.0 };
                    (t.xi[j][V] * omega).abs() > a_l
                };
                let pairs = variables(n).filter(|&(_, i)| matches!(i, V | ACC | YAW));
                let pairs = pairs.map(|v| (v, v)).chain((1..n).flat_map(|j| {
                    [ACC, YAW].map(|i| ((j - 1, i), (j, i)))
                }));
                for ((ja, ia), (jb, ib)) in pairs {
                    let (ha, hb) = (1e-2 * SCALE[ia], 1e-2 * SCALE[ib]);
                    let at = |da: f64, db: f64| moved(&moved(t, ja, ia, da), jb, ib, db);
                    let corners = [(ha, hb), (ha, -hb), (-ha, hb), (-ha, -hb)];
                    let corners = corners.map(|(a, b)| at(a, b));
                    if corners.iter().any(|c| (ja..=jb).any(|j| kinked(c, j) != kinked(t, j))) {
                        continue;
                    }
                    let [pp, pm, mp, mm] = corners.map(|c| pb.cost(&c, rd));
                    let fd = (pp - pm - mp + mm) / (4.0 * ha * hb);
                    // The stage entries both variables share.
                    let mut h = 0.0;
                    for (ka, la) in entries(n, ja, ia) {
                        for (kb, lb) in entries(n, jb, ib) {
                            if ka == kb {
                                h += qp.stages[ka].h[(la, lb)];
                            }
                        }
                    }
                    assert!(
                        close(h, fd, 1e-6),
                        "∂²J/∂z_{ja}[{ia}]∂z_{jb}[{ib}]: {h} vs {fd}"
                    );
                }
            });
        }

        /// Every row's coefficients are the derivatives of its constraint:
        /// the central differences of its offsets lo − c(z) (or hi − c(z))
        /// over QPs filled at iterates moved in each variable, the road
        /// data frozen; a row that does not list a variable does not move
        /// with it. (The rows clipped to keep the QP's numbers in range are
        /// left out, the inert ones, and ν_N where the iterate's is not
        /// positive.)
        #[test]
        fn the_qp_rows_are_the_constraints_linearised(
            instance in 0..4usize, noise in vec((-0.5f64..0.5, -0.03f64..0.03), 70)
        ) {
            at_iterates(PAPER_INSTANCES[instance], &noise, |pb, t, rd| {
                let n = pb.steps();
                let qp = filled(pb, t, rd, 0.1);
                let offset = |r: &Row| if r.lo.is_finite() { r.lo } else { r.hi };
                let clipped = |r: &Row| r.lo == -1e3 || r.hi == 1e4;
                // An inert row (both bounds infinite, left out of the QP).
                let inert = |r: &Row| !r.lo.is_finite() && !r.hi.is_finite();
                let mut kinks = 0;
                for (j, i) in variables(n) {
                    let h = 1e-5 * SCALE[i];
                    // Below ν = 0 the stopping distance D(ν) of Eq. (16) is
                    // flat, and the terminal row keeps its slope at 0⁺.
                    let m = pb.config.window_steps();
                    if i == V && (j == n || j == m) && t.xi[j][V] <= h {
                        continue;
                    }
                    let (plus, minus) = (
                        filled(pb, &moved(t, j, i, h), rd, 0.1),
                        filled(pb, &moved(t, j, i, -h), rd, 0.1),
                    );
                    let mine = entries(n, j, i);
                    let mut halves = None;
                    for (k, st) in qp.stages.iter().enumerate() {
                        let local = mine.iter().find(|e| e.0 == k).map(|e| e.1);
                        for (r, row) in st.rows.iter().enumerate() {
                            let (p, m) = (&plus.stages[k].rows[r], &minus.stages[k].rows[r]);
                            if [row, p, m].into_iter().any(|r| clipped(r) || inert(r)) {
                                continue;
                            }
                            let fd = -(offset(p) - offset(m)) / (2.0 * h);
                            let coef = local.map_or(0.0, |l| {
                                row.entries().filter(|e| e.0 == l).map(|e| e.1).sum()
                            });
                            if close(coef, fd, 1e-6) {
                                continue;
                            }
                            // Behind a same-direction actor, where a zone's
                            // norm is the narrow swept superellipse's (γ of a
                            // few metres, power 8), the difference's h² error
                            // outgrows the tolerance: Richardson's
                            // extrapolation with ±h/2 removes it. And within
                            // h of the kink where that norm meets Eq. (7)'s
                            // the central difference is the mean of the
                            // pieces' slopes: there the one-sided ones part
                            // by the jump at any step, where on a smooth row
                            // they part in proportion to it.
                            let half = halves.get_or_insert_with(|| {
                                (
                                    filled(pb, &moved(t, j, i, 0.5 * h), rd, 0.1),
                                    filled(pb, &moved(t, j, i, -0.5 * h), rd, 0.1),
                                )
                            });
                            let (hp, hm) = (&half.0.stages[k].rows[r], &half.1.stages[k].rows[r]);
                            let fd_half = -(offset(hp) - offset(hm)) / h;
                            if close(coef, (4.0 * fd_half - fd) / 3.0, 1e-6) {
                                continue;
                            }
                            let spread = |p: &Row, m: &Row, step: f64| {
                                ((offset(p) - offset(row)) - (offset(row) - offset(m))).abs() / step
                            };
                            let kink = spread(hp, hm, 0.5 * h) > 0.75 * spread(p, m, h);
                            assert!(
                                kink,
                                "stage {k} row {r} ∂/∂z_{j}[{i}]: {coef} vs {fd}, extrapolated {}",
                                (4.0 * fd_half - fd) / 3.0
                            );
                            kinks += 1;
                        }
                    }
                }
                // A kink is met where an iterate lies within h of it: at
                // most a few rows.
                assert!(kinks <= 4, "{kinks} rows at a kink");
            });
        }
    }
}
