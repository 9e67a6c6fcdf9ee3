//! The QP subproblem of the SQP, stage by stage: in the step Δ = z − z̄
//! around an iterate z̄, a convex model of the cost (Gauss–Newton for the
//! least-squares terms, clipped second derivatives for the fields, a
//! proximal term μ‖Δ‖² in scaled variables), the linearised dynamics
//! (Eq. 12), the input, jerk, speed and road bounds, the TVAPF constraints
//! linearised as tangent planes of the convex superellipse norm (a safe
//! inner approximation: a step that satisfies them keeps W_o ≤ ε_o
//! exactly) and the Safe-Stop terminal set (Eqs. 16–17). The TVAPF and
//! terminal rows are elastic: each side of such a row has its own slack,
//! L1-penalised, so an infeasible linearisation still gives a step.
//!
//! The form is the optimal-control QP of structure-exploiting solvers
//! (HPIPM's OCP QP): stage k has variables z_k = [x̃_k; u_k], a dense
//! 8×8 Hessian, dynamics x̃_{k+1} = A_k x̃_k + B_k u_k + c_k and a few
//! sparse rows lo ≤ e·z_k ≤ hi. Only the model's blocks of A_k and B_k
//! (4×4 and 4×2, Eq. 12) are stored: the carried inputs' rows are
//! α₋⁺ = α, ω₋⁺ = ω. The state is augmented with the previous
//! input, x̃ = [s, d, ψ, ν, α₋, ω₋] (`stage.rs`), so the jerk bound and
//! the comfort term's rates, which couple consecutive inputs, become
//! stage-local.
//! x̃_0 is fixed (Δx̃_0 = 0) and stage N has no input.
//!
//! Two solvers read it: the Riccati interior point method of `ipm.rs`
//! and Clarabel (`qp_clarabel.rs`), which sees the same QP as one sparse
//! problem.

use nalgebra::{Matrix4, Matrix4x2, Vector4};
use vehicles::models::{ContinuousModel, FrenetPointMass};

use super::problem::{stop_distance, Problem, RoadData, Trajectory};
use super::stage::{MatZ, VecZ, ACC, ACC_PREV, D, PSI, S, SCALE, V, YAW, YAW_PREV};
use crate::apf;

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

/// One row lo ≤ Σ coef·z[idx] ≤ hi over a stage's variables (a side may
/// be infinite). A soft row's sides each get an L1-penalised slack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub idx: [usize; 3],
    pub coef: [f64; 3],
    pub nnz: usize,
    pub lo: f64,
    pub hi: f64,
    pub soft: bool,
}

impl Row {
    fn new(entries: &[(usize, f64)], lo: f64, hi: f64, soft: bool) -> Self {
        let mut r = Self {
            idx: [0; 3],
            coef: [0.0; 3],
            nnz: entries.len(),
            lo,
            hi,
            soft,
        };
        for (k, &(i, c)) in entries.iter().enumerate() {
            r.idx[k] = i;
            r.coef[k] = c;
        }
        r
    }

    pub fn entries(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..self.nnz).map(|k| (self.idx[k], self.coef[k]))
    }

    pub fn dot(&self, z: &VecZ) -> f64 {
        self.entries().map(|(i, c)| c * z[i]).sum()
    }

    /// z += a·e.
    pub fn axpy(&self, a: f64, z: &mut VecZ) {
        for (i, c) in self.entries() {
            z[i] += a * c;
        }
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
    /// weight `mu`. The number and kind of rows of every stage depend only
    /// on N and the pairs, so Clarabel's symbolic factorisation stays valid.
    pub fn fill(&mut self, pb: &Problem, t: &Trajectory, rd: &RoadData, mu: f64) {
        let n = self.steps();
        let c = pb.config;
        let lim = &pb.limits;
        let cf = &pb.comfort;
        let dt = c.dt_s;
        let model = FrenetPointMass;
        self.slack_penalty = c.slack_penalty;
        for j in 0..=n {
            let st = &mut self.stages[j];
            let (h, g) = (&mut st.h, &mut st.g);
            h.fill(0.0);
            g.fill(0.0);
            st.rows.clear();
            let x = t.xi[j];
            let r = rd.steps[j];
            let omega = if j < n { t.lam[j][1] } else { 0.0 };

            // ---- Cost.
            // W_v: tracking residual (on ν_j) and lateral excess (ν_j, ω_j).
            let ((r1, _), (r2, dv2, dw2)) =
                apf::speed_cost(x[V], omega, r.v_ref, c.lateral_accel_max_mps2);
            let kv2 = 2.0 * c.k_v;
            // Lateral acceleration residuals: W_v's excess and W_c's
            // (ν ω / a_l), both Gauss–Newton in (ν_j, ω_j).
            let wl = c.k_c * cf.w_lateral / (cf.a_lat_max * cf.a_lat_max);
            let (gv, gw) = (
                kv2 * r2 * dv2 + 2.0 * wl * x[V] * omega * omega,
                kv2 * r2 * dw2 + 2.0 * wl * x[V] * x[V] * omega,
            );
            let (hvv, hvw, hww) = (
                kv2 * dv2 * dv2 + 2.0 * wl * omega * omega,
                kv2 * dv2 * dw2 + 2.0 * wl * x[V] * omega,
                kv2 * dw2 * dw2 + 2.0 * wl * x[V] * x[V],
            );
            h[(V, V)] += kv2 + hvv;
            g[V] += kv2 * r1 + gv;
            if j < n {
                g[YAW] += gw;
                h[(YAW, YAW)] += hww;
                h[(V, YAW)] += hvw;
                h[(YAW, V)] += hvw;
            }
            if j >= 1 {
                // Static lateral field (Eqs. 3–5): clipped Newton in d.
                let f = pb.field.at(x[D], &r.edges, r.d_keep);
                g[D] += f.d1;
                h[(D, D)] += f.d2.max(0.0);
                // TVAPF term K_o·O: gradient, and the PSD part ∇W∇Wᵀ/W.
                for af in &pb.tvapf.actors {
                    let w = af.zones[j].field(x[S], x[D], pb.tvapf.c);
                    if w.value > 1e-12 {
                        let k = c.k_o;
                        g[S] += k * w.ds;
                        g[D] += k * w.dd;
                        h[(S, S)] += k * w.ds * w.ds / w.value;
                        let sd = k * w.ds * w.dd / w.value;
                        h[(S, D)] += sd;
                        h[(D, S)] += sd;
                        h[(D, D)] += k * w.dd * w.dd / w.value;
                    }
                }
            }
            if j < n {
                // W_c: acceleration, yaw rate, jerk and yaw acceleration;
                // the rates against the carried inputs.
                let u = t.lam[j];
                let prev = if j == 0 { pb.u_prev } else { t.lam[j - 1] };
                let wr = 2.0 * c.k_c * cf.w_yaw_rate / (cf.yaw_rate_max * cf.yaw_rate_max);
                g[YAW] += wr * u[1];
                h[(YAW, YAW)] += wr;
                let wa = 2.0 * c.k_c * cf.w_accel / (cf.a_max * cf.a_max);
                g[ACC] += wa * u[0];
                h[(ACC, ACC)] += wa;
                let wj = 2.0 * c.k_c * cf.w_jerk / (cf.jerk_step * cf.jerk_step);
                let wy = 2.0 * c.k_c * cf.w_yaw_accel / (cf.yaw_accel_step * cf.yaw_accel_step);
                for (k, w) in [(0usize, wj), (1, wy)] {
                    let diff = u[k] - prev[k];
                    g[ACC + k] += w * diff;
                    h[(ACC + k, ACC + k)] += w;
                    if j >= 1 {
                        g[ACC_PREV + k] -= w * diff;
                        h[(ACC_PREV + k, ACC_PREV + k)] += w;
                        h[(ACC_PREV + k, ACC + k)] -= w;
                        h[(ACC + k, ACC_PREV + k)] -= w;
                    }
                }
            }
            // Proximal term, once per variable: the carried inputs are
            // the previous stage's.
            for i in [S, D, PSI, V, ACC, YAW] {
                h[(i, i)] += mu / (SCALE[i] * SCALE[i]);
            }

            // ---- Dynamics (Eq. 12) and the defect of the iterate (zero
            // for a rollout).
            if j < n {
                let dm = model.discretise(&t.xi[j].into(), &t.lam[j].into(), dt);
                st.a = dm.a;
                st.b = dm.b;
                for i in 0..4 {
                    st.c[i] = dm.next[i] - t.xi[j + 1][i];
                }
            }

            // ---- Rows, in a fixed order.
            let rows = &mut st.rows;
            if j < n {
                let u = t.lam[j];
                let prev = if j == 0 { pb.u_prev } else { t.lam[j - 1] };
                rows.push(Row::new(
                    &[(ACC, 1.0)],
                    lim.accel_min_mps2 - u[0],
                    lim.accel_max_mps2 - u[0],
                    false,
                ));
                // The yaw-rate bound is on the vehicle's yaw rate ω + κ(s)·ν,
                // so curves count.
                let kappa = r.curvature;
                let turn = u[1] + kappa * x[V];
                rows.push(Row::new(
                    &[(YAW, 1.0), (V, kappa)],
                    -lim.yaw_rate_max_rps - turn,
                    lim.yaw_rate_max_rps - turn,
                    false,
                ));
                // Jerk bound on α (Table 1); ω's rate is a comfort cost only.
                let diff = u[0] - prev[0];
                rows.push(Row::new(
                    &[(ACC, 1.0), (ACC_PREV, -1.0)],
                    lim.jerk_min_mps3 * dt - diff,
                    lim.jerk_max_mps3 * dt - diff,
                    false,
                ));
            }
            if j >= 1 {
                rows.push(Row::new(
                    &[(V, 1.0)],
                    -x[V],
                    lim.speed_max_mps - x[V],
                    false,
                ));
                rows.push(Row::new(&[(D, 1.0)], r.d_min - x[D], r.d_max - x[D], false));
                let rho = pb.tvapf.norm_threshold;
                for &i in &self.pairs_by_stage[j] {
                    let hn = pb.tvapf.actors[i].zones[j].norm(x[S], x[D], pb.tvapf.c);
                    // h̄ + ∇h·Δ ≥ ρ; far-away rows are clipped to keep the
                    // QP's numbers in range.
                    rows.push(Row::new(
                        &[(S, hn.ds), (D, hn.dd)],
                        (rho - hn.value).max(-1e3),
                        f64::INFINITY,
                        true,
                    ));
                }
            }
            if j == n {
                let term = rd.terminal;
                let (dist, slope) = stop_distance(x[V], c);
                rows.push(Row::new(
                    &[(D, 1.0)],
                    term.d_centre - term.d_tol - x[D],
                    term.d_centre + term.d_tol - x[D],
                    true,
                ));
                rows.push(Row::new(
                    &[(PSI, 1.0)],
                    -term.psi_tol - x[PSI],
                    term.psi_tol - x[PSI],
                    false,
                ));
                rows.push(Row::new(
                    &[(V, 1.0)],
                    f64::NEG_INFINITY,
                    term.v_max - x[V],
                    false,
                ));
                rows.push(Row::new(
                    &[(S, 1.0), (V, slope)],
                    f64::NEG_INFINITY,
                    (term.s_limit - x[S] - dist).min(1e4),
                    true,
                ));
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
