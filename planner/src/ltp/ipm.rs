//! A primal-dual interior point method for the stage-wise QP of
//! `ocp_qp.rs` that solves its Newton systems by a Riccati recursion over
//! the stages, as HPIPM does: O(N) work in small dense blocks instead of a
//! general sparse LDLᵀ factorisation of the whole KKT matrix.
//!
//! Each one-sided inequality r_i(z) = e_i·z_k − f_i ≥ 0 has a slack
//! t_i ≥ 0 and a multiplier λ_i ≥ 0; a soft one adds the elastic slack
//! σ_i ≥ 0 (r_i + σ_i = t_i), penalised by ρ, with multiplier ν_i. The
//! Newton system eliminates t, λ, σ and ν row by row, which leaves an
//! equality-constrained LQ problem whose Hessian gains Σ e eᵀ/W_i with
//! W_i = t_i/λ_i + σ_i/ν_i: the Riccati recursion solves it, and its
//! value-function gradients are the dynamics multipliers' steps. Steps
//! are Mehrotra predictor–corrector from Mehrotra's starting point, with
//! separate primal and dual step lengths; the predictor and the corrector
//! share one factorisation. A two-sided row's two inequalities share one
//! dot product and one rank-one update of their stage's Hessian.
//!
//! The QP model (`qp.rs`) hands a QP this method fails on to Clarabel.

use nalgebra::{Matrix2, Matrix4, SMatrix, Vector2, Vector4};

use super::ocp_qp::{OcpQp, QpStep, Row, Stage};
use super::stage::{MatX, MatZ, VecX, VecZ, ACC, ACC_PREV, D, NU, NX, PSI, S, V, YAW};

type MatUX = SMatrix<f64, NU, NX>;

/// Added to every W_i: caps a row's weight 1/W at 1e8, which near the
/// solution (t → 0) would otherwise reach 1e12 and more and magnify the
/// rounding of Δz in Δλ = (β − e·Δz)/W beyond the dual tolerance.
const REG: f64 = 1e-8;

/// The floor on a warm start's slacks and multipliers: low enough to keep
/// what the previous solve learnt (which rows are active), high enough to
/// stay away from the boundary. On the paper's instances 1e-2 took the
/// fewest iterations of 1e-1, 3e-2, 1e-2 and 1e-3.
const WARM_FLOOR: f64 = 1e-2;

/// Why the method stopped without a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum IpmError {
    /// The iteration limit came first.
    MaxIterations,
    /// A Riccati pivot was not positive definite, or a value not finite.
    Numerical,
}

/// Tolerances and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct IpmSettings {
    pub(crate) max_iter: u32,
    /// On the ∞-norm of the primal residuals (dynamics, rows).
    pub(crate) tol_primal: f64,
    /// On the ∞-norm of the dual residuals (stationarity, slacks), times
    /// 1 + ‖g‖∞.
    pub(crate) tol_dual: f64,
    /// On the mean complementarity t·λ, σ·ν, times 1 + ‖g‖∞.
    pub(crate) tol_complementarity: f64,
    /// Fraction of the distance to the boundary a step may take.
    pub(crate) step_fraction: f64,
}

impl Default for IpmSettings {
    /// The SQP's: a QP step is a search direction that the line search
    /// accepts on the nonlinear problem and the next iterate's QP revises,
    /// so its multipliers need not be exact. The primal tolerance stays
    /// tight (the step must satisfy the linearised rows); the dual and
    /// complementarity ones are a hundred times [`IpmSettings::accurate`]'s,
    /// which leaves a QP's objective within about 4e-4 of its optimum. On
    /// the eleven instances of `examples/instances` that took 12 % fewer
    /// interior-point iterations (1793 → 1580) for the same decisions and
    /// costs within 0.1; the oracle test's 300 cases went from 289 to 292
    /// agreeing, none lost.
    fn default() -> Self {
        Self {
            tol_dual: 1e-4,
            tol_complementarity: 1e-5,
            ..Self::accurate()
        }
    }
}

impl IpmSettings {
    /// Tolerances at which the method matches an accurate Clarabel solve
    /// to 1e-5 (the tests of this file).
    pub(crate) fn accurate() -> Self {
        Self {
            max_iter: 50,
            tol_primal: 1e-6,
            tol_dual: 1e-6,
            tol_complementarity: 1e-7,
            step_fraction: 0.995,
        }
    }
}

/// A row of the QP as the method sees it: inequality `first` is
/// row·z_stage − f ≥ 0, with `row` negated if it has no lower bound, and a
/// second one (`sides` = 2) is −row·z_stage − f ≥ 0. Both share one dot
/// product and one rank-one update of the stage's Hessian.
#[derive(Debug, Clone, Copy)]
struct Span {
    stage: usize,
    row: Row,
    first: usize,
    sides: usize,
}

/// One one-sided inequality: its constant and whether it is soft, its
/// slacks and multipliers, residuals and step, in one record, so that a
/// row's passes read their sides together and index nothing else.
#[derive(Debug, Clone, Copy, Default)]
struct Side {
    f: f64,
    soft: bool,
    /// Slack t and multiplier λ; a soft side's elastic slack σ and its
    /// multiplier ν.
    t: f64,
    lam: f64,
    sig: f64,
    nu: f64,
    /// Residuals of the row (r + σ − t) and of the slack (ρ − λ − ν).
    rp: f64,
    rs: f64,
    /// Newton step.
    dt: f64,
    dlam: f64,
    dsig: f64,
    dnu: f64,
    /// The row weight 1/W, and 1/λ, 1/ν, 1/t, 1/σ at the factorisation
    /// (shared by its two directions); the right-hand side β.
    winv: f64,
    lam_inv: f64,
    nu_inv: f64,
    t_inv: f64,
    sig_inv: f64,
    beta: f64,
    /// Complementarity residuals r_t = tλ − τ, r_s = σν − τ of the
    /// direction being computed (plus the corrector's second-order terms).
    rt: f64,
    rsn: f64,
}

/// x̃⁺ − c = A x̃ + B u: the model's block, and the carried inputs.
fn dynamics(st: &Stage, x: &VecX, u: &Vector2<f64>) -> VecX {
    let m = st.a * x.fixed_rows::<4>(0) + st.b * u;
    VecX::new(m[0], m[1], m[2], m[3], u[0], u[1])
}

/// (Aᵀw, Bᵀw).
fn dynamics_t(st: &Stage, w: &VecX) -> (Vector4<f64>, Vector2<f64>) {
    let w4 = w.fixed_rows::<4>(0);
    (
        st.a.transpose() * w4,
        st.b.transpose() * w4 + w.fixed_rows::<NU>(ACC_PREV),
    )
}

/// The iterate of the interior point method and its workspace, reused
/// across solves.
#[derive(Default)]
pub(crate) struct Ipm {
    pub(crate) settings: IpmSettings,
    rows: Vec<Span>,
    sides: Vec<Side>,
    z: Vec<VecZ>,
    /// Multiplier of the dynamics from stage k to k + 1.
    pi: Vec<VecX>,
    // Residuals: stationarity, dynamics (the rows' are in `sides`).
    rd: Vec<VecZ>,
    rb: Vec<VecX>,
    // Newton step.
    dz: Vec<VecZ>,
    dpi: Vec<VecX>,
    // Riccati factorisation: value Hessians P_k, gains K_k, R̄_k⁻¹, and
    // the reduced Hessians H̃_k.
    p: Vec<MatX>,
    k: Vec<MatUX>,
    rinv: Vec<Matrix2<f64>>,
    hred: Vec<MatZ>,
    // Vector pass.
    pvec: Vec<VecX>,
    kff: Vec<Vector2<f64>>,
    gred: Vec<VecZ>,
    /// Interior-point iterations of the last solve.
    pub(crate) iterations: u32,
    /// The multipliers of the last converged solve, for a warm start.
    warm_lam: Vec<f64>,
    warm_nu: Vec<f64>,
}

impl Ipm {
    pub(crate) fn new(settings: IpmSettings) -> Self {
        Self {
            settings,
            ..Default::default()
        }
    }

    /// Solves `qp` from a cold start.
    pub(crate) fn solve(&mut self, qp: &OcpQp) -> Result<QpStep, IpmError> {
        self.solve_from(qp, false)
    }

    /// Solves `qp` from the multipliers of the last converged solve, if
    /// it had the same rows (the next QP of the same SQP: its steps are
    /// relative to the new iterate, so z starts at zero again), with the
    /// slacks of `qp`'s rows at z = 0; every value floored at
    /// [`WARM_FLOOR`]. Cold without such a solve.
    pub(crate) fn solve_warm(&mut self, qp: &OcpQp) -> Result<QpStep, IpmError> {
        self.solve_from(qp, true)
    }

    fn solve_from(&mut self, qp: &OcpQp, warm: bool) -> Result<QpStep, IpmError> {
        let n = qp.steps();
        self.init(qp);
        let m = self.sides.len();
        let n_comp = (m + self.sides.iter().filter(|q| q.soft).count()).max(1) as f64;
        self.iterations = 0;
        // The dual residuals and the complementarity are measured against
        // the size of the cost's gradient.
        let dual_scale = 1.0 + qp.stages.iter().map(|st| st.g.amax()).fold(0.0, f64::max);
        let s = self.settings;
        let (tol_p, tol_d, tol_mu) = (
            s.tol_primal,
            s.tol_dual * dual_scale,
            s.tol_complementarity * dual_scale,
        );
        let mut almost_solution: Option<QpStep> = None;
        let warm = warm && self.warm_lam.len() == m;
        if warm {
            self.warm_point();
        }
        // Only a converged solve is a warm start.
        self.warm_lam.clear();
        self.warm_nu.clear();
        if !warm {
            self.residuals(qp);
            self.factor(qp)?;
            self.start_point(qp);
        }
        loop {
            let (res_p, res_d, comp) = self.residuals(qp);
            let mu = comp / n_comp;
            if !(res_p.is_finite() && res_d.is_finite() && mu.is_finite()) {
                return Err(IpmError::Numerical);
            }
            if res_p <= tol_p && res_d <= tol_d && mu <= tol_mu {
                self.warm_lam.extend(self.sides.iter().map(|q| q.lam));
                self.warm_nu.extend(self.sides.iter().map(|q| q.nu));
                return Ok(self.step(n));
            }
            // Near the solution the reduced Hessian's condition grows
            // with 1/μ: when the method cannot go on, the last iterate
            // within a hundred times the tolerances is taken (Clarabel's
            // "almost solved").
            if res_p <= 100.0 * tol_p && res_d <= 100.0 * tol_d && mu <= 100.0 * tol_mu {
                almost_solution = Some(self.step(n));
            }
            let failed = if self.iterations >= s.max_iter {
                Some(IpmError::MaxIterations)
            } else {
                self.factor(qp).err()
            };
            if let Some(e) = failed {
                return almost_solution.ok_or(e);
            }
            self.iterations += 1;

            // Predictor: the affine direction (τ = 0).
            let (ap, ad) = self.direction(qp, None);
            let (ap, ad) = (ap.min(1.0), ad.min(1.0));
            let mu_aff: f64 = self
                .sides
                .iter()
                .map(|q| {
                    (q.t + ap * q.dt) * (q.lam + ad * q.dlam)
                        + (q.sig + ap * q.dsig) * (q.nu + ad * q.dnu)
                })
                .sum();
            let centring = (mu_aff / n_comp / mu).clamp(0.0, 1.0).powi(3);
            // Corrector: second-order term and centring, same factorisation.
            let (ap, ad) = self.direction(qp, Some(centring * mu));
            // Separate primal and dual step lengths: a blocking dual
            // (a TVAPF row's λ near ρ) does not hold up the primal step.
            let (alpha, alpha_d) = (
                (s.step_fraction * ap).min(1.0),
                (s.step_fraction * ad).min(1.0),
            );
            for k in 0..=n {
                self.z[k] += alpha * self.dz[k];
            }
            for k in 0..n {
                self.pi[k] += alpha_d * self.dpi[k];
            }
            for q in &mut self.sides {
                q.t += alpha * q.dt;
                q.lam += alpha_d * q.dlam;
                q.sig += alpha * q.dsig;
                q.nu += alpha_d * q.dnu;
            }
        }
    }

    /// Mehrotra's starting point (Nocedal & Wright, §16.6): the affine
    /// step from the cold start taken whole in z and π, and the slacks and
    /// multipliers at their magnitudes after it, at least one. From the
    /// cold start itself, linearisations far outside the hard rows (a
    /// rollout whose speed goes below zero by tens of m/s) stalled within
    /// 50 iterations; from this point none of the test grid's QPs does,
    /// and the grid needs a third fewer iterations.
    fn start_point(&mut self, qp: &OcpQp) {
        let n = qp.steps();
        self.direction(qp, None);
        for k in 0..=n {
            self.z[k] += self.dz[k];
        }
        for k in 0..n {
            self.pi[k] += self.dpi[k];
        }
        let floor = 1.0;
        for q in &mut self.sides {
            q.t = (q.t + q.dt).abs().max(floor);
            q.lam = (q.lam + q.dlam).abs().max(floor);
            if q.soft {
                q.sig = (q.sig + q.dsig).abs().max(floor);
                q.nu = (q.nu + q.dnu).abs().max(floor);
            }
        }
    }

    /// The warm starting point of [`Ipm::solve_warm`].
    fn warm_point(&mut self) {
        let warm = self.warm_lam.iter().zip(&self.warm_nu);
        for (q, (&lam, &nu)) in self.sides.iter_mut().zip(warm) {
            let r = -q.f;
            q.lam = lam.max(WARM_FLOOR);
            if q.soft {
                q.nu = nu.max(WARM_FLOOR);
                q.sig = (-r).max(WARM_FLOOR);
                q.t = (r + q.sig).max(WARM_FLOOR);
            } else {
                q.t = r.max(WARM_FLOOR);
            }
        }
    }

    /// The current iterate as a step of the SQP.
    fn step(&self, n: usize) -> QpStep {
        QpStep {
            dx: self.z.iter().map(|z| [z[S], z[D], z[PSI], z[V]]).collect(),
            du: self.z[..n].iter().map(|z| [z[ACC], z[YAW]]).collect(),
            slack_sum: self.sides.iter().map(|q| q.sig).sum(),
        }
    }

    /// The inequalities of `qp` and a cold, centred starting point: z = 0,
    /// every slack t ≥ 1 with t·λ = 1; a soft row's elastic slack starts
    /// centred too (σ·ν = 1 with ν = ρ − λ, dual feasible), or at the
    /// row's violation plus one if it is violated at z = 0. A hard row
    /// violated at z = 0 starts primal infeasible.
    fn init(&mut self, qp: &OcpQp) {
        let n = qp.steps();
        self.rows.clear();
        self.sides.clear();
        for (stage, st) in qp.stages.iter().enumerate() {
            for r in &st.rows {
                let first = self.sides.len();
                let mut row = *r;
                if !r.lo.is_finite() {
                    row.e = row.e.scaled(-1.0);
                }
                for f in [r.lo, -r.hi].into_iter().filter(|f| f.is_finite()) {
                    self.sides.push(Side {
                        f,
                        soft: r.soft,
                        ..Side::default()
                    });
                }
                let sides = self.sides.len() - first;
                if sides > 0 {
                    self.rows.push(Span {
                        stage,
                        row,
                        first,
                        sides,
                    });
                }
            }
        }
        let rho = qp.slack_penalty;
        for q in &mut self.sides {
            let r = -q.f;
            q.t = r.max(1.0);
            q.lam = 1.0 / q.t;
            if q.soft {
                q.nu = (rho - q.lam).max(q.lam);
                q.sig = if r < 0.0 { 1.0 - r } else { 1.0 / q.nu };
            }
        }
        for (v, len) in [
            (&mut self.z, n + 1),
            (&mut self.rd, n + 1),
            (&mut self.dz, n + 1),
            (&mut self.gred, n + 1),
        ] {
            v.clear();
            v.resize(len, VecZ::zeros());
        }
        for (v, len) in [
            (&mut self.pi, n),
            (&mut self.rb, n),
            (&mut self.dpi, n),
            (&mut self.pvec, n + 1),
        ] {
            v.clear();
            v.resize(len, VecX::zeros());
        }
        self.p.resize(n + 1, MatX::zeros());
        self.k.resize(n, MatUX::zeros());
        self.rinv.resize(n, Matrix2::zeros());
        self.hred.resize(n + 1, MatZ::zeros());
        self.kff.resize(n, Vector2::zeros());
    }

    /// Fills the residuals. Returns the largest magnitudes of the primal
    /// and of the dual ones, and the total complementarity.
    fn residuals(&mut self, qp: &OcpQp) -> (f64, f64, f64) {
        let n = qp.steps();
        let rho = qp.slack_penalty;
        let (mut res_p, mut res_d, mut comp) = (0.0f64, 0.0f64, 0.0);
        for k in 0..=n {
            let st = &qp.stages[k];
            let mut rd = st.h * self.z[k] + st.g;
            if k < n {
                let (ax, bx) = dynamics_t(st, &self.pi[k]);
                for i in 0..4 {
                    rd[i] += ax[i];
                }
                rd[ACC] += bx[0];
                rd[YAW] += bx[1];
                let u = self.z[k].fixed_rows::<NU>(ACC).into_owned();
                let mut rb = dynamics(st, &self.z[k].fixed_rows::<NX>(0).into_owned(), &u)
                    - self.z[k + 1].fixed_rows::<NX>(0);
                for i in 0..4 {
                    rb[i] += st.c[i];
                }
                res_p = res_p.max(rb.amax());
                self.rb[k] = rb;
            }
            if k >= 1 {
                for i in 0..NX {
                    rd[i] -= self.pi[k - 1][i];
                }
            }
            self.rd[k] = rd;
        }
        for q in &self.rows {
            let v = q.row.dot(&self.z[q.stage]);
            let mut lam = 0.0;
            for (s, sign) in self.sides[q.first..q.first + q.sides]
                .iter_mut()
                .zip([1.0, -1.0])
            {
                s.rp = sign * v - s.f + s.sig - s.t;
                res_p = res_p.max(s.rp.abs());
                lam += sign * s.lam;
                comp += s.t * s.lam;
                if q.row.soft {
                    s.rs = rho - s.lam - s.nu;
                    res_d = res_d.max(s.rs.abs());
                    comp += s.sig * s.nu;
                }
            }
            q.row.axpy(-lam, &mut self.rd[q.stage]);
        }
        // Stage 0's state and stage N's input are fixed.
        self.rd[0].fixed_rows_mut::<NX>(0).fill(0.0);
        self.rd[n].fixed_rows_mut::<NU>(ACC).fill(0.0);
        for rd in &self.rd {
            res_d = res_d.max(rd.amax());
        }
        (res_p, res_d, comp)
    }

    /// Row weights 1/W and the Riccati factorisation of the reduced LQ,
    /// with the dynamics' block structure: A = [a 0; 0 0], B = [b; I].
    fn factor(&mut self, qp: &OcpQp) -> Result<(), IpmError> {
        let n = qp.steps();
        for k in 0..=n {
            self.hred[k] = qp.stages[k].h;
        }
        for q in &self.rows {
            let mut wi = 0.0;
            for s in &mut self.sides[q.first..q.first + q.sides] {
                s.lam_inv = 1.0 / s.lam;
                s.t_inv = 1.0 / s.t;
                let mut w = s.t * s.lam_inv;
                if q.row.soft {
                    s.nu_inv = 1.0 / s.nu;
                    s.sig_inv = 1.0 / s.sig;
                    w += s.sig * s.nu_inv;
                }
                s.winv = 1.0 / (w + REG);
                wi += s.winv;
            }
            q.row.e.add_outer_each(wi, &mut self.hred[q.stage]);
        }
        self.p[n] = self.hred[n].fixed_view::<NX, NX>(0, 0).into_owned();
        for k in (0..n).rev() {
            let st = &qp.stages[k];
            let h = &self.hred[k];
            let pn = &self.p[k + 1];
            // PB = P[:, 0..4] b + P[:, 4..6].
            let pb: SMatrix<f64, NX, NU> =
                pn.fixed_view::<NX, 4>(0, 0) * st.b + pn.fixed_view::<NX, NU>(0, ACC_PREV);
            let rbar: Matrix2<f64> = h.fixed_view::<NU, NU>(ACC, ACC)
                + st.b.transpose() * pb.fixed_view::<4, 2>(0, 0)
                + pb.fixed_view::<NU, NU>(ACC_PREV, 0);
            let det = rbar[(0, 0)] * rbar[(1, 1)] - rbar[(0, 1)] * rbar[(1, 0)];
            if !(rbar[(0, 0)] > 0.0 && det > 0.0 && det.is_finite()) {
                return Err(IpmError::Numerical);
            }
            let rinv = Matrix2::new(rbar[(1, 1)], -rbar[(0, 1)], -rbar[(1, 0)], rbar[(0, 0)]) / det;
            self.rinv[k] = rinv;
            if k == 0 {
                break;
            }
            // S̄ = H_ux + BᵀPA, Q̄ = H_xx + AᵀPA: A touches the first four
            // states only.
            let mut sbar: MatUX = h.fixed_view::<NU, NX>(ACC, 0).into_owned();
            let bpa = pb.fixed_view::<4, 2>(0, 0).transpose() * st.a;
            let mut head = sbar.fixed_view_mut::<NU, 4>(0, 0);
            head += bpa;
            let kk = -(rinv * sbar);
            let mut qbar: MatX = h.fixed_view::<NX, NX>(0, 0).into_owned();
            let apa: Matrix4<f64> = st.a.transpose() * pn.fixed_view::<4, 4>(0, 0) * st.a;
            let mut head = qbar.fixed_view_mut::<4, 4>(0, 0);
            head += apa;
            let p = qbar + sbar.transpose() * kk;
            self.p[k] = 0.5 * (p + p.transpose());
            self.k[k] = kk;
        }
        Ok(())
    }

    /// The Newton direction with the factorisation of [`Ipm::factor`]:
    /// the predictor's (τ = 0) for `corrector` None, else the corrector's
    /// with centring τ. (Iterative refinement of the stationarity rows
    /// changed no solve of the test grid once 1/W was capped by `REG`, so
    /// there is none.) Returns the largest primal and dual steps keeping
    /// t, σ and λ, ν positive (∞ if none limits them).
    fn direction(&mut self, qp: &OcpQp, corrector: Option<f64>) -> (f64, f64) {
        // The complementarity residuals, β and the reduced gradient
        // g̃ = r_d − Σ e β / W. The corrector's r_t = tλ + Δt_aff·Δλ_aff − τ
        // reads the predictor's step before `rows_step` overwrites it.
        self.gred.copy_from_slice(&self.rd);
        for q in &self.rows {
            let soft = q.row.soft;
            let mut a = 0.0;
            for (s, sign) in self.sides[q.first..q.first + q.sides]
                .iter_mut()
                .zip([1.0, -1.0])
            {
                let (mut rt, mut rsn) = (s.t * s.lam, 0.0);
                if soft {
                    rsn = s.sig * s.nu;
                }
                if let Some(tau) = corrector {
                    rt += s.dt * s.dlam - tau;
                    if soft {
                        rsn += s.dsig * s.dnu - tau;
                    }
                }
                s.rt = rt;
                s.rsn = rsn;
                let mut beta = -s.rp - rt * s.lam_inv;
                if soft {
                    beta += (rsn + s.sig * s.rs) * s.nu_inv;
                }
                s.beta = beta;
                a += sign * beta * s.winv;
            }
            q.row.axpy(-a, &mut self.gred[q.stage]);
        }
        self.lq_solve(qp);
        self.rows_step()
    }

    /// Solves the reduced LQ problem with gradient `gred` and the dynamics
    /// residuals into `dz` and `dpi`.
    fn lq_solve(&mut self, qp: &OcpQp) {
        let n = qp.steps();
        // Backward pass: w = P r_b + p, r̄ = g̃_u + Bᵀw, kff = −R̄⁻¹r̄,
        // p_k = g̃_x + Aᵀw + Kᵀr̄.
        self.pvec[n] = self.gred[n].fixed_rows::<NX>(0).into_owned();
        for k in (0..n).rev() {
            let st = &qp.stages[k];
            let w = self.p[k + 1] * self.rb[k] + self.pvec[k + 1];
            let (aw, bw) = dynamics_t(st, &w);
            let rbar: Vector2<f64> = self.gred[k].fixed_rows::<NU>(ACC) + bw;
            self.kff[k] = -(self.rinv[k] * rbar);
            if k >= 1 {
                let mut p = self.gred[k].fixed_rows::<NX>(0) + self.k[k].transpose() * rbar;
                for i in 0..4 {
                    p[i] += aw[i];
                }
                self.pvec[k] = p;
            }
        }
        // Forward pass from Δx̃_0 = 0; Δπ_k = P_{k+1}Δx̃_{k+1} + p_{k+1}.
        self.dz[0] = VecZ::zeros();
        for k in 0..n {
            let st = &qp.stages[k];
            let x = self.dz[k].fixed_rows::<NX>(0).into_owned();
            let u = if k == 0 {
                self.kff[0]
            } else {
                self.k[k] * x + self.kff[k]
            };
            self.dz[k].fixed_rows_mut::<NU>(ACC).copy_from(&u);
            let xn = dynamics(st, &x, &u) + self.rb[k];
            let next = &mut self.dz[k + 1];
            next.fixed_rows_mut::<NX>(0).copy_from(&xn);
            next.fixed_rows_mut::<NU>(ACC).fill(0.0);
            self.dpi[k] = self.p[k + 1] * xn + self.pvec[k + 1];
        }
    }

    /// The rows' steps from `dz`: Δλ = (β − e·Δz)/W, then Δt, Δν, Δσ from
    /// the complementarity and slack rows; returns the largest primal and
    /// dual steps keeping t, σ and λ, ν positive.
    fn rows_step(&mut self) -> (f64, f64) {
        // The steps are 1 / max(−Δv/v) over the primal and the dual
        // values v: a product and a maximum a side, with the reciprocals
        // `factor` keeps, instead of a test whose outcome the data make
        // unpredictable and a division where the limit tightened (3–4 %
        // off the six shipped instances' planning time, single-threaded).
        let (mut rp, mut rd) = (0.0f64, 0.0f64);
        for q in &self.rows {
            let d = q.row.dot(&self.dz[q.stage]);
            for (s, sign) in self.sides[q.first..q.first + q.sides]
                .iter_mut()
                .zip([1.0, -1.0])
            {
                let dl = (s.beta - sign * d) * s.winv;
                s.dlam = dl;
                s.dt = -(s.rt + s.t * dl) * s.lam_inv;
                rp = rp.max(-s.dt * s.t_inv);
                rd = rd.max(-dl * s.lam_inv);
                if q.row.soft {
                    let dn = s.rs - dl;
                    s.dnu = dn;
                    s.dsig = -(s.rsn + s.sig * dn) * s.nu_inv;
                    rp = rp.max(-s.dsig * s.sig_inv);
                    rd = rd.max(-dn * s.nu_inv);
                }
            }
        }
        let step = |r: f64| if r > 0.0 { 1.0 / r } else { f64::INFINITY };
        (step(rp), step(rd))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltp::ocp_qp::fixtures::{
        assert_same_optimum, first_qps, load, second_qps, PAPER_INSTANCES,
    };
    use crate::ltp::qp_clarabel::ClarabelQp;

    /// The Riccati method agrees with an accurate Clarabel solve: the
    /// same optimum, or both fail.
    fn agree(qp: &OcpQp) {
        let mut ipm = Ipm::new(IpmSettings::accurate());
        match ClarabelQp::accurate(qp).solve(qp) {
            Ok(reference) => {
                assert_same_optimum(qp, &ipm.solve(qp).unwrap(), &reference, 1e-5, 1e-5)
            }
            Err(_) => assert!(ipm.solve(qp).is_err(), "Clarabel found it infeasible"),
        }
    }

    #[test]
    fn the_riccati_method_matches_clarabel_on_the_paper_instances() {
        for name in PAPER_INSTANCES {
            for qp in first_qps(&load(name), [0.0, 0.0]) {
                agree(&qp);
            }
        }
    }

    /// The SQP's looser dual tolerances still leave every QP's step
    /// primal feasible to 1e-5 and its objective within 1e-3 of the
    /// optimum, at and away from the guesses.
    #[test]
    fn the_sqp_settings_stay_near_the_optimum() {
        for name in PAPER_INSTANCES {
            let l = load(name);
            for d in [[0.0, 0.0], [-0.6, 0.01], [0.6, -0.01]] {
                for qp in first_qps(&l, d) {
                    let Ok(reference) = ClarabelQp::accurate(&qp).solve(&qp) else {
                        continue;
                    };
                    let step = Ipm::new(IpmSettings::default()).solve(&qp).unwrap();
                    assert_same_optimum(&qp, &step, &reference, 1e-3, 1e-5);
                }
            }
        }
    }

    /// Iterates away from the guesses, on a fixed grid: active input
    /// bounds, violated TVAPF and road rows, rollouts whose speed goes
    /// below zero by tens of m/s, and some QPs infeasible.
    #[test]
    fn the_riccati_method_matches_clarabel_away_from_the_guesses() {
        let l = load("paper_lead_and_oncoming.json");
        for da in [-1.0, -0.6, -0.3, -0.1, 0.0, 0.1, 0.3, 0.6, 1.0] {
            for dw in [-0.03, -0.01, -0.003, 0.0, 0.003, 0.01, 0.03] {
                for qp in first_qps(&l, [da, dw]) {
                    agree(&qp);
                }
            }
        }
    }

    /// The SQP's second QP, warm from the multipliers of its first, reaches
    /// the same optimum in fewer iterations than from a cold start.
    #[test]
    fn a_warm_start_reaches_the_same_optimum_sooner() {
        let (mut cold_its, mut warm_its, mut pairs) = (0, 0, 0);
        for name in PAPER_INSTANCES {
            for (first, second) in second_qps(&load(name)) {
                pairs += 1;
                let reference = ClarabelQp::accurate(&second).solve(&second).unwrap();
                let mut ipm = Ipm::new(IpmSettings::accurate());
                ipm.solve(&second).unwrap();
                cold_its += ipm.iterations;
                ipm.solve(&first).unwrap();
                let warm = ipm.solve_warm(&second).unwrap();
                warm_its += ipm.iterations;
                // The accurate settings stop at a mean complementarity of
                // 1e-7·(1 + ‖g‖∞) over some 2000 sides: an objective gap of
                // up to ~1e-5 relative (paper_lead_only's: 1.02e-5).
                assert_same_optimum(&second, &warm, &reference, 2e-5, 1e-5);
            }
        }
        let counts = format!("{pairs} QPs: warm {warm_its} vs cold {cold_its} iterations");
        eprintln!("{counts}");
        assert!(pairs >= 4 && warm_its < cold_its, "{counts}");
    }

    #[test]
    fn contradictory_hard_rows_are_an_error_not_a_panic() {
        let mut qp = first_qps(&load("paper_lead_only.json"), [0.0, 0.0]).swap_remove(0);
        let row = &mut qp.stages[10].rows[0];
        (row.lo, row.hi) = (1.0, -1.0);
        assert!(Ipm::new(IpmSettings::default()).solve(&qp).is_err());
        qp.stages[3].g[0] = f64::NAN;
        assert_eq!(
            Ipm::new(IpmSettings::default()).solve(&qp).err(),
            Some(IpmError::Numerical)
        );
    }
}
