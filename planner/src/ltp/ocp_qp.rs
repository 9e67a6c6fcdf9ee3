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
pub const H_ENTRIES: [(usize, usize); 12] = [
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
pub const A_ENTRIES: [(usize, usize); 8] = [
    (S, S),
    (S, PSI),
    (S, V),
    (D, D),
    (D, PSI),
    (D, V),
    (PSI, PSI),
    (V, V),
];
pub const B_ENTRIES: [(usize, usize); 6] = [(S, 0), (S, 1), (D, 0), (D, 1), (PSI, 1), (V, 0)];

/// One row lo ≤ e·z ≤ hi over a stage's variables (a side may be
/// infinite). A soft row's sides each get an L1-penalised slack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub(crate) e: Sparse,
    pub lo: f64,
    pub hi: f64,
    pub soft: bool,
}

impl Row {
    pub fn entries(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.e.entries()
    }

    pub fn dot(&self, z: &VecZ) -> f64 {
        self.e.dot(z)
    }

    /// z += a·e.
    pub fn axpy(&self, a: f64, z: &mut VecZ) {
        self.e.axpy(a, z);
    }
}

/// One stage: ½zᵀHz + gᵀz, the dynamics to the next stage and the rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    pub h: MatZ,
    pub g: VecZ,
    /// ξ_{k+1} = a ξ_k + b λ_k + c (the model's part of the dynamics).
    pub a: Matrix4<f64>,
    pub b: Matrix4x2<f64>,
    pub c: Vector4<f64>,
    pub rows: Vec<Row>,
}

/// The QP of one SQP iterate, stages 0..=N.
#[derive(Debug, Clone, PartialEq)]
pub struct OcpQp {
    pub stages: Vec<Stage>,
    /// L1 penalty per unit of slack.
    pub slack_penalty: f64,
    /// Actors whose TVAPF row is kept at each stage.
    pairs_by_stage: Vec<Vec<usize>>,
}

/// The solution of the QP: the step of every state and input, and the
/// total slack the elastic rows needed.
#[derive(Debug, Clone, PartialEq)]
pub struct QpStep {
    /// Δξ_k, k = 0..=N (Δξ_0 = 0).
    pub dx: Vec<[f64; 4]>,
    /// Δλ_k, k = 0..N−1.
    pub du: Vec<[f64; 2]>,
    /// Σ of the slacks [row units].
    pub slack_sum: f64,
}

impl QpStep {
    /// λ_k + α·Δλ_k.
    pub fn inputs_after(&self, t: &Trajectory, alpha: f64) -> Vec<[f64; 2]> {
        t.lam
            .iter()
            .zip(&self.du)
            .map(|(u, d)| [u[0] + alpha * d[0], u[1] + alpha * d[1]])
            .collect()
    }

    /// ∞-norm of the step in scaled variables.
    pub fn norm(&self) -> f64 {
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
    pub fn new(n: usize, pairs: &[(usize, usize)]) -> Self {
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

    pub fn steps(&self) -> usize {
        self.stages.len() - 1
    }

    /// Writes the model at iterate `t` (road data `rd`) with proximal
    /// weight `mu`: every cost term's convex model (`cost_terms.rs`), the
    /// dynamics and every constraint's row (`constraints.rs`). The number
    /// and kind of rows of every stage depend only on N and the pairs, so
    /// Clarabel's symbolic factorisation stays valid.
    pub fn fill(&mut self, pb: &Problem, t: &Trajectory, rd: &RoadData, mu: f64) {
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
            }
            if p.state_free() {
                rows.extend(constraints::state_bounds(&p).map(|c| c.row()));
                let pairs = &self.pairs_by_stage[j];
                rows.extend(pairs.iter().map(|&i| constraints::zone_row(&p, i)));
            }
            if j == n {
                rows.extend(constraints::terminal_rows(&p, &rd.terminal));
            }
        }
    }
}

/// Checks of a step against the QP, for the solvers' tests.
#[cfg(test)]
impl OcpQp {
    /// Stage k's variables z_k of a step (the carried inputs are the
    /// previous stage's; x̃_0 and stage N's input are zero).
    pub fn stage_vars(&self, step: &QpStep, k: usize) -> VecZ {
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
    pub fn objective(&self, step: &QpStep) -> f64 {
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
    pub fn violation(&self, step: &QpStep) -> (f64, f64) {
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

    /// The bench's instances from the paper's scenario.
    pub const PAPER_INSTANCES: [&str; 4] = [
        "paper_free_road.json",
        "paper_lead_only.json",
        "paper_lead_and_oncoming.json",
        "paper_mid_overtake.json",
    ];

    pub fn load(name: &str) -> Loaded {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../examples/instances")
            .join(name);
        Instance::load(&path).unwrap()
    }

    /// The QP of every hypothesis's first SQP iterate of a shipped
    /// instance, with its inputs shifted by `du` [m/s², rad/s].
    pub fn first_qps(l: &Loaded, du: [f64; 2]) -> Vec<OcpQp> {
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
    pub fn second_qps(l: &Loaded) -> Vec<(OcpQp, OcpQp)> {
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
    pub fn assert_same_optimum(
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
