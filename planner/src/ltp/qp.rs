//! The QP subproblem of the SQP in the step Δ = z − z̄ around an iterate z̄:
//! a convex model of the cost (Gauss–Newton for the least-squares terms,
//! clipped second derivatives for the fields, a proximal term μ‖Δ‖²),
//! the linearised dynamics (Eq. 12), the input bounds, the jerk bound, the
//! speed and road bounds, the
//! TVAPF constraints linearised as tangent planes of the convex
//! superellipse norm (a safe inner approximation: a step that satisfies
//! them keeps W_o ≤ ε_o exactly), and the Safe-Stop terminal set; the
//! TVAPF and terminal rows are elastic, with L1-penalised slacks.
//!
//! The sparsity pattern depends only on N and the number of actors: it is
//! built once, and each iteration writes values in a fixed triplet order
//! scattered into the CSC arrays, so Clarabel keeps its symbolic
//! factorisation (`update_P/A/q/b`, presolve off).

use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use vehicles::models::{ContinuousModel, FrenetPointMass};

use super::problem::{stop_distance, Problem, RoadData, Trajectory};
use crate::apf;
use crate::sparse::FixedPattern;

/// Variable scales: α [m/s²], ω [rad/s], s [m], d [m], ψ [rad], ν [m/s]
/// (DESIGN.md §6: roughly halves the interior-point iterations).
const SCALE: [f64; 6] = [1.0, 0.05, 100.0, 1.0, 0.1, 10.0];

/// Structurally non-zero entries of the state block of the cost Hessian:
/// (s,s), (s,d), (d,d) from the TVAPF term, (ψ,ψ) from the proximal term,
/// (ν,ν) from the speed terms.
const HXX_ENTRIES: [(usize, usize); 5] = [(0, 0), (0, 1), (1, 1), (2, 2), (3, 3)];

/// Structurally non-zero entries of the point-mass model's discrete
/// Jacobians (Eq. 12): s⁺ and d⁺ depend on their own coordinate, ψ, ν
/// and both inputs; ψ⁺ on ψ and ω; ν⁺ on ν and α.
const A_ENTRIES: [(usize, usize); 8] = [
    (0, 0),
    (0, 2),
    (0, 3),
    (1, 1),
    (1, 2),
    (1, 3),
    (2, 2),
    (3, 3),
];
const B_ENTRIES: [(usize, usize); 6] = [(0, 0), (0, 1), (1, 0), (1, 1), (2, 1), (3, 0)];

/// Index helpers for the stage-wise variable order
/// [α₀, ω₀, ξ₁, α₁, ω₁, ξ₂, …, α_{N−1}, ω_{N−1}, ξ_N, slacks].
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    actors: usize,
}

/// The (actor, step) pairs whose TVAPF constraint can become active: those
/// where the actor's zone (with the superellipse's reach beyond its
/// rectangle) overlaps the interval of arc lengths the ego can reach at
/// that step under its speed and acceleration limits. The others hold for
/// every admissible ego trajectory, so the QP leaves them out (the
/// nonlinear check still covers every pair).
pub fn relevant_pairs(pb: &Problem) -> Vec<(usize, usize)> {
    let c = pb.config;
    let l = &pb.limits;
    let n = c.steps;
    let (mut lo, mut hi) = (pb.x0[0], pb.x0[0]);
    let (mut v_lo, mut v_hi) = (pb.x0[3], pb.x0[3]);
    let reach = 2f64.powf(1.0 / pb.tvapf.c as f64);
    let mut pairs = Vec::new();
    for j in 1..=n {
        let v_lo_next = (v_lo + l.accel_min_mps2 * c.dt_s).max(0.0);
        let v_hi_next = (v_hi + l.accel_max_mps2 * c.dt_s).min(l.speed_max_mps.max(v_hi));
        lo += 0.5 * (v_lo + v_lo_next) * c.dt_s;
        hi += 0.5 * (v_hi + v_hi_next) * c.dt_s;
        (v_lo, v_hi) = (v_lo_next, v_hi_next);
        for (i, a) in pb.tvapf.actors.iter().enumerate() {
            let z = &a.zones[j];
            let half = z.half_s * reach + 1.0;
            if z.s_c + half >= lo - 1.0 && z.s_c - half <= hi + 1.0 {
                pairs.push((i, j));
            }
        }
    }
    pairs
}

impl Layout {
    fn u(&self, j: usize, k: usize) -> usize {
        6 * j + k
    }
    /// State k of ξ_j, j ≥ 1.
    fn x(&self, j: usize, k: usize) -> usize {
        6 * (j - 1) + 2 + k
    }
    /// One elastic slack per actor, shared by its steps (an ℓ∞ relaxation:
    /// fewer variables and rows than one per step).
    fn slack(&self, i: usize) -> usize {
        6 * self.n + i
    }
    fn slack_lateral(&self) -> usize {
        6 * self.n + self.actors
    }
    fn slack_stop(&self) -> usize {
        self.slack_lateral() + 1
    }
    fn vars(&self) -> usize {
        self.slack_stop() + 1
    }
    fn scale(&self, v: usize) -> f64 {
        if v < 6 * self.n {
            SCALE[v % 6]
        } else {
            1.0
        }
    }
}

/// The QP of one instance, reused across SQP iterations.
pub struct QpModel {
    layout: Layout,
    pairs: Vec<(usize, usize)>,
    p: FixedPattern,
    a: FixedPattern,
    q: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    solver: Option<DefaultSolver<f64>>,
    settings: DefaultSettings<f64>,
    /// Interior-point iterations of the last solve.
    pub last_iterations: u32,
}

/// What the QP gives back: the step in unscaled variables, or why not.
pub enum QpOutcome {
    Step(Vec<f64>),
    Failed(SolverStatus),
}

impl QpModel {
    /// The model of `pb`, with its relevant TVAPF pairs.
    pub fn for_problem(pb: &Problem) -> Self {
        Self::new(pb.steps(), pb.tvapf.actors.len(), relevant_pairs(pb))
    }

    pub fn new(n: usize, actors: usize, pairs: Vec<(usize, usize)>) -> Self {
        let l = Layout { n, actors };
        // P: upper triangle.
        let mut pe = Vec::new();
        for j in 0..n {
            let (a, w) = (l.u(j, 0), l.u(j, 1));
            pe.extend([(a, a), (w, w)]);
            if j >= 1 {
                pe.push((l.u(j - 1, 0), a));
                pe.push((l.u(j - 1, 1), w));
            }
        }
        for j in 1..=n {
            for (r, c) in HXX_ENTRIES {
                pe.push((l.x(j, r), l.x(j, c)));
            }
            if j < n {
                pe.push((l.x(j, 3), l.u(j, 1)));
            }
        }
        let nv = l.vars();
        let p = FixedPattern::new(nv, nv, &pe);

        let mut ae = Vec::new();
        let mut row = 0;
        // Dynamics.
        for j in 0..n {
            for r in 0..4 {
                ae.push((row + r, l.x(j + 1, r)));
            }
            if j >= 1 {
                for (r, c) in A_ENTRIES {
                    ae.push((row + r, l.x(j, c)));
                }
            }
            for (r, c) in B_ENTRIES {
                ae.push((row + r, l.u(j, c)));
            }
            row += 4;
        }
        let n_eq = row;
        for j in 0..n {
            for k in 0..2 {
                ae.push((row, l.u(j, k)));
                ae.push((row + 1, l.u(j, k)));
                if k == 1 && j >= 1 {
                    // The yaw-rate bound is on the vehicle's yaw rate
                    // ω + κ(s)·ν, so curves count.
                    ae.push((row, l.x(j, 3)));
                    ae.push((row + 1, l.x(j, 3)));
                }
                row += 2;
            }
            // Jerk bound on α (Table 1); ω's rate is a comfort cost only.
            for sign_row in 0..2 {
                ae.push((row + sign_row, l.u(j, 0)));
                if j >= 1 {
                    ae.push((row + sign_row, l.u(j - 1, 0)));
                }
            }
            row += 2;
        }
        for j in 1..=n {
            for k in [3usize, 1] {
                ae.push((row, l.x(j, k)));
                ae.push((row + 1, l.x(j, k)));
                row += 2;
            }
        }
        for &(i, j) in &pairs {
            ae.push((row, l.x(j, 0)));
            ae.push((row, l.x(j, 1)));
            ae.push((row, l.slack(i)));
            row += 1;
        }
        for i in 0..actors {
            ae.push((row, l.slack(i)));
            row += 1;
        }
        // Terminal set.
        ae.push((row, l.x(n, 1)));
        ae.push((row, l.slack_lateral()));
        ae.push((row + 1, l.x(n, 1)));
        ae.push((row + 1, l.slack_lateral()));
        ae.push((row + 2, l.x(n, 2)));
        ae.push((row + 3, l.x(n, 2)));
        ae.push((row + 4, l.x(n, 3)));
        ae.push((row + 5, l.x(n, 0)));
        ae.push((row + 5, l.x(n, 3)));
        ae.push((row + 5, l.slack_stop()));
        ae.push((row + 6, l.slack_lateral()));
        ae.push((row + 7, l.slack_stop()));
        row += 8;
        let a = FixedPattern::new(row, nv, &ae);
        // Presolve off keeps the structure; the variables are scaled here,
        // and equilibration and iterative refinement cost more time than
        // they save on these QPs (measured: 0.8 vs 1.6 ms on a 420-variable
        // model).
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .equilibrate_enable(false)
            .iterative_refinement_enable(false)
            .tol_gap_abs(1e-4)
            .tol_gap_rel(1e-4)
            .tol_feas(1e-5)
            .max_iter(60)
            .build()
            .expect("valid QP settings");
        Self {
            layout: l,
            pairs,
            p,
            a,
            q: vec![0.0; nv],
            b: vec![0.0; row],
            cones: vec![
                SupportedConeT::ZeroConeT(n_eq),
                SupportedConeT::NonnegativeConeT(row - n_eq),
            ],
            solver: None,
            settings,
            last_iterations: 0,
        }
    }

    /// Fills the model at iterate `t` with proximal weight `mu` and solves.
    pub fn solve(&mut self, pb: &Problem, t: &Trajectory, rd: &RoadData, mu: f64) -> QpOutcome {
        self.fill(pb, t, rd, mu);
        self.p.scatter();
        self.a.scatter();
        let ok = match self.solver.as_mut() {
            Some(s) => {
                s.update_P(&self.p.csc).is_ok()
                    && s.update_A(&self.a.csc).is_ok()
                    && s.update_q(&self.q).is_ok()
                    && s.update_b(&self.b).is_ok()
            }
            None => false,
        };
        if !ok {
            match DefaultSolver::new(
                &self.p.csc,
                &self.q,
                &self.a.csc,
                &self.b,
                &self.cones,
                self.settings.clone(),
            ) {
                Ok(s) => self.solver = Some(s),
                Err(_) => return QpOutcome::Failed(SolverStatus::NumericalError),
            }
        }
        let solver = self.solver.as_mut().expect("solver exists");
        solver.solve();
        self.last_iterations = solver.info.iterations;
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let l = self.layout;
                QpOutcome::Step(
                    solver
                        .solution
                        .x
                        .iter()
                        .enumerate()
                        .map(|(v, x)| x * l.scale(v))
                        .collect(),
                )
            }
            other => QpOutcome::Failed(other),
        }
    }

    /// The step's input part, λ_j + Δλ_j.
    pub fn inputs_after(&self, t: &Trajectory, step: &[f64], alpha: f64) -> Vec<[f64; 2]> {
        let l = self.layout;
        (0..l.n)
            .map(|j| {
                [
                    t.lam[j][0] + alpha * step[l.u(j, 0)],
                    t.lam[j][1] + alpha * step[l.u(j, 1)],
                ]
            })
            .collect()
    }

    /// Scaled ∞-norm of the step's trajectory part.
    pub fn step_norm(&self, step: &[f64]) -> f64 {
        let l = self.layout;
        (0..6 * l.n)
            .map(|v| (step[v] / l.scale(v)).abs())
            .fold(0.0, f64::max)
    }

    /// L1 sum of the slacks of a step (how far the QP had to relax).
    pub fn slack_sum(&self, step: &[f64]) -> f64 {
        step[6 * self.layout.n..].iter().map(|v| v.max(0.0)).sum()
    }

    fn fill(&mut self, pb: &Problem, t: &Trajectory, rd: &RoadData, mu: f64) {
        let l = self.layout;
        let n = l.n;
        let c = pb.config;
        let lim = &pb.limits;
        let dt = c.dt_s;
        let sc = |v: usize| l.scale(v);
        let (p, q, a, b) = (
            &mut self.p.values,
            &mut self.q,
            &mut self.a.values,
            &mut self.b,
        );
        p.iter_mut().for_each(|x| *x = 0.0);
        q.iter_mut().for_each(|x| *x = 0.0);

        // ---- Cost model, accumulated per stage into small dense blocks.
        // Inputs: H_uu[j] (2×2 sym), cross rate terms, states H_xx[j] (4×4).
        let mut huu = vec![[[0.0; 2]; 2]; n];
        let mut hcross = vec![[0.0; 2]; n];
        let mut hxx = vec![[[0.0; 4]; 4]; n + 1];
        let mut hxw = vec![0.0; n + 1];
        let mut gu = vec![[0.0; 2]; n];
        let mut gx = vec![[0.0; 4]; n + 1];
        let cf = &pb.comfort;
        for j in 0..=n {
            let x = t.xi[j];
            let r = rd.steps[j];
            let omega = if j < n { t.lam[j][1] } else { 0.0 };
            // W_v: tracking residual (on ν_j) and lateral excess (ν_j, ω_j).
            let ((r1, _), (r2, dv2, dw2)) =
                apf::speed_cost(x[3], omega, r.v_ref, c.lateral_accel_max_mps2);
            let kv2 = 2.0 * c.k_v;
            if j >= 1 {
                hxx[j][3][3] += kv2;
                gx[j][3] += kv2 * r1;
            }
            // Lateral acceleration residuals: W_v's excess and W_c's
            // (ν ω / a_l), both Gauss–Newton in (ν_j, ω_j).
            let wl = c.k_c * cf.w_lateral / (cf.a_lat_max * cf.a_lat_max);
            let (gv, gw) = (
                kv2 * r2 * dv2 + 2.0 * wl * x[3] * omega * omega,
                kv2 * r2 * dw2 + 2.0 * wl * x[3] * x[3] * omega,
            );
            let (hvv, hvw, hww) = (
                kv2 * dv2 * dv2 + 2.0 * wl * omega * omega,
                kv2 * dv2 * dw2 + 2.0 * wl * x[3] * omega,
                kv2 * dw2 * dw2 + 2.0 * wl * x[3] * x[3],
            );
            if j >= 1 {
                gx[j][3] += gv;
                hxx[j][3][3] += hvv;
            }
            if j < n {
                gu[j][1] += gw;
                huu[j][1][1] += hww;
                if j >= 1 {
                    hxw[j] += hvw;
                }
            }
            if j >= 1 {
                // Static lateral field (Eqs. 3–5): clipped Newton in d.
                let f = pb.field.at(x[1], &r.edges, r.d_keep);
                gx[j][1] += f.d1;
                hxx[j][1][1] += f.d2.max(0.0);
                // TVAPF term K_o·O: gradient, and the PSD part ∇W∇Wᵀ/W.
                for af in &pb.tvapf.actors {
                    let w = af.zones[j].field(x[0], x[1], pb.tvapf.c);
                    if w.value > 1e-12 {
                        let k = c.k_o;
                        gx[j][0] += k * w.ds;
                        gx[j][1] += k * w.dd;
                        hxx[j][0][0] += k * w.ds * w.ds / w.value;
                        hxx[j][0][1] += k * w.ds * w.dd / w.value;
                        hxx[j][1][1] += k * w.dd * w.dd / w.value;
                    }
                }
            }
            if j < n {
                // W_c: acceleration, jerk and yaw acceleration.
                let u = t.lam[j];
                let prev = if j == 0 { pb.u_prev } else { t.lam[j - 1] };
                let wr = 2.0 * c.k_c * cf.w_yaw_rate / (cf.yaw_rate_max * cf.yaw_rate_max);
                gu[j][1] += wr * u[1];
                huu[j][1][1] += wr;
                let wa = 2.0 * c.k_c * cf.w_accel / (cf.a_max * cf.a_max);
                gu[j][0] += wa * u[0];
                huu[j][0][0] += wa;
                let wj = 2.0 * c.k_c * cf.w_jerk / (cf.jerk_step * cf.jerk_step);
                let wy = 2.0 * c.k_c * cf.w_yaw_accel / (cf.yaw_accel_step * cf.yaw_accel_step);
                for (k, w) in [(0usize, wj), (1, wy)] {
                    let diff = u[k] - prev[k];
                    gu[j][k] += w * diff;
                    huu[j][k][k] += w;
                    if j >= 1 {
                        gu[j - 1][k] -= w * diff;
                        huu[j - 1][k][k] += w;
                        hcross[j][k] -= w;
                    }
                }
            }
        }
        // Write P and q in declaration order (scaled, plus the proximal μ).
        let mut k = 0;
        for j in 0..n {
            let (ia, iw) = (l.u(j, 0), l.u(j, 1));
            p[k] = huu[j][0][0] * sc(ia) * sc(ia) + mu;
            p[k + 1] = huu[j][1][1] * sc(iw) * sc(iw) + mu;
            k += 2;
            if j >= 1 {
                p[k] = hcross[j][0] * sc(l.u(j - 1, 0)) * sc(ia);
                p[k + 1] = hcross[j][1] * sc(l.u(j - 1, 1)) * sc(iw);
                k += 2;
            }
            q[ia] = gu[j][0] * sc(ia);
            q[iw] = gu[j][1] * sc(iw);
        }
        for j in 1..=n {
            for (r, cc) in HXX_ENTRIES {
                let h = if r == cc {
                    hxx[j][r][r]
                } else {
                    hxx[j][r][cc] + hxx[j][cc][r]
                };
                p[k] = h * sc(l.x(j, r)) * sc(l.x(j, cc)) + if r == cc { mu } else { 0.0 };
                k += 1;
            }
            for r in 0..4 {
                q[l.x(j, r)] = gx[j][r] * sc(l.x(j, r));
            }
            if j < n {
                p[k] = hxw[j] * sc(l.x(j, 3)) * sc(l.u(j, 1));
                k += 1;
            }
        }
        // Slacks: L1 penalty.
        q[6 * n..].iter_mut().for_each(|v| *v = c.slack_penalty);

        // ---- Constraints, in declaration order.
        let model = FrenetPointMass;
        let mut k = 0;
        let mut row = 0;
        for j in 0..n {
            let d = model.discretise(&t.xi[j].into(), &t.lam[j].into(), dt);
            for r in 0..4 {
                a[k] = sc(l.x(j + 1, r));
                k += 1;
                // Defect of the iterate (zero for a rollout).
                b[row + r] = d.next[r] - t.xi[j + 1][r];
            }
            if j >= 1 {
                for (r, cc) in A_ENTRIES {
                    a[k] = -d.a[(r, cc)] * sc(l.x(j, cc));
                    k += 1;
                }
            }
            for (r, cc) in B_ENTRIES {
                a[k] = -d.b[(r, cc)] * sc(l.u(j, cc));
                k += 1;
            }
            row += 4;
        }
        for j in 0..n {
            let u = t.lam[j];
            let prev = if j == 0 { pb.u_prev } else { t.lam[j - 1] };
            let (lo, hi) = (
                [lim.accel_min_mps2, -lim.yaw_rate_max_rps],
                [lim.accel_max_mps2, lim.yaw_rate_max_rps],
            );
            for kk in 0..2 {
                a[k] = sc(l.u(j, kk));
                a[k + 1] = -sc(l.u(j, kk));
                k += 2;
                // The curvature term of the yaw rate (ν_j fixed for j = 0).
                let kappa = rd.steps[j].curvature;
                let turn = if kk == 1 { kappa * t.xi[j][3] } else { 0.0 };
                if kk == 1 && j >= 1 {
                    a[k] = kappa * sc(l.x(j, 3));
                    a[k + 1] = -kappa * sc(l.x(j, 3));
                    k += 2;
                }
                b[row] = hi[kk] - u[kk] - turn;
                b[row + 1] = u[kk] + turn - lo[kk];
                row += 2;
            }
            let (rate_lo, rate_hi) = (lim.jerk_min_mps3 * dt, lim.jerk_max_mps3 * dt);
            let diff = u[0] - prev[0];
            for (sgn, rr) in [(1.0, 0usize), (-1.0, 1)] {
                a[k] = sgn * sc(l.u(j, 0));
                k += 1;
                if j >= 1 {
                    a[k] = -sgn * sc(l.u(j - 1, 0));
                    k += 1;
                }
                b[row + rr] = if sgn > 0.0 {
                    rate_hi - diff
                } else {
                    diff - rate_lo
                };
            }
            row += 2;
        }
        for j in 1..=n {
            let x = t.xi[j];
            let r = rd.steps[j];
            for (kk, lo, hi) in [(3usize, 0.0, lim.speed_max_mps), (1, r.d_min, r.d_max)] {
                a[k] = sc(l.x(j, kk));
                a[k + 1] = -sc(l.x(j, kk));
                k += 2;
                b[row] = hi - x[kk];
                b[row + 1] = x[kk] - lo;
                row += 2;
            }
        }
        let rho = pb.tvapf.norm_threshold;
        for &(i, j) in &self.pairs {
            let x = t.xi[j];
            let h = pb.tvapf.actors[i].zones[j].norm(x[0], x[1], pb.tvapf.c);
            // h̄ + ∇h·Δ + σ_i ≥ ρ
            a[k] = -h.ds * sc(l.x(j, 0));
            a[k + 1] = -h.dd * sc(l.x(j, 1));
            a[k + 2] = -1.0;
            k += 3;
            b[row] = (h.value - rho).min(1e3);
            row += 1;
        }
        for _ in 0..l.actors {
            a[k] = -1.0;
            k += 1;
            b[row] = 0.0;
            row += 1;
        }
        let xn = t.xi[n];
        let term = rd.terminal;
        let (dist, slope) = stop_distance(xn[3], c);
        let vals = [
            sc(l.x(n, 1)),
            -1.0,
            -sc(l.x(n, 1)),
            -1.0,
            sc(l.x(n, 2)),
            -sc(l.x(n, 2)),
            sc(l.x(n, 3)),
            sc(l.x(n, 0)),
            slope * sc(l.x(n, 3)),
            -1.0,
            -1.0,
            -1.0,
        ];
        a[k..k + vals.len()].copy_from_slice(&vals);
        b[row] = term.d_centre + term.d_tol - xn[1];
        b[row + 1] = xn[1] - term.d_centre + term.d_tol;
        b[row + 2] = term.psi_tol - xn[2];
        b[row + 3] = term.psi_tol + xn[2];
        b[row + 4] = term.v_max - xn[3];
        b[row + 5] = (term.s_limit - xn[0] - dist).min(1e4);
        b[row + 6] = 0.0;
        b[row + 7] = 0.0;
    }
}
