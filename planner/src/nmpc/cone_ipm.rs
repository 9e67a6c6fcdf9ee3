//! A dense primal–dual interior point method for the NMPC's condensed QP
//! (`condensed.rs`): a few tens of variables, two-sided linear rows whose
//! coefficients span a contiguous range of columns, and at most one
//! second-order cone (the terminal error constraint, Eq. 21).
//!
//!   min ½zᵀHz + fᵀz  s.t.  lo_i ≤ g_i·z ≤ hi_i,  h_c − G_c z ∈ Q,
//!
//! with Q = {(x₀, x₁): ‖x₁‖ ≤ x₀}. Each finite bound is a side with its
//! slack and multiplier. It is the method of Vandenberghe's "The CVXOPT
//! linear and quadratic cone program solvers" (2010) without the
//! homogeneous embedding: Nesterov–Todd scaling W (W λ = W⁻¹ s = v),
//! Mehrotra's predictor–corrector with one factorisation per iteration,
//! and the Newton system reduced to (H + GᵀW⁻²G) Δz = r, a dense
//! Cholesky of n×n with one step of iterative refinement. A row's two
//! sides share one rank-one update of that matrix, and the cone adds
//! β⁻²(2ppᵀ − G_cᵀJG_c), one more. At the NMPC's n = 21 an iteration is
//! a few thousand flops, less than Clarabel spends on its sparse LDLᵀ of
//! the 279-row KKT system of the same QP in its stage-wise form.
//!
//! Without the embedding the method cannot certify infeasibility: a QP it
//! does not solve (the iteration limit, two steps in a row of less than
//! 1e-3, a pivot that is not positive) is an error, and the NMPC hands
//! that QP to Clarabel.

/// The largest cone the method takes (the NMPC's has 7 rows).
pub(crate) const MAX_CONE: usize = 16;

/// Why the method stopped without a solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum IpmFailure {
    /// The iteration limit came first (infeasible, or badly conditioned).
    MaxIterations,
    /// Two steps in a row moved less than 1e-3 of the way.
    Stalled,
    /// A pivot was not positive, or a value not finite.
    Numerical,
}

/// Tolerances and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct IpmSettings {
    pub(crate) max_iter: u32,
    /// On the ∞-norms of the primal residual (times 1 + ‖h‖∞) and of the
    /// dual residual (times 1 + ‖f‖∞).
    pub(crate) tol_feas: f64,
    /// On the duality gap sᵀλ: below `tol_gap_abs` + `tol_gap_rel`·|objective|.
    pub(crate) tol_gap_abs: f64,
    pub(crate) tol_gap_rel: f64,
    /// Fraction of the distance to the cone's boundary a step may take.
    pub(crate) step_fraction: f64,
}

impl Default for IpmSettings {
    fn default() -> Self {
        Self {
            max_iter: 40,
            tol_feas: 1e-8,
            tol_gap_abs: 1e-7,
            tol_gap_rel: 1e-7,
            step_fraction: 0.99,
        }
    }
}

/// The QP's data; its buffers keep their capacity from one QP to the next.
#[derive(Debug, Clone, Default)]
pub(crate) struct ConeQp {
    pub(crate) n: usize,
    /// H, n×n row-major, symmetric (both triangles written).
    pub(crate) h: Vec<f64>,
    pub(crate) f: Vec<f64>,
    /// Row i, lo_i ≤ g_i·z ≤ hi_i: coefficients `coef[offset[i]..offset[i + 1]]`
    /// on the columns from `first_col[i]` on. An infinite bound is no side.
    first_col: Vec<usize>,
    offset: Vec<usize>,
    coef: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// The cone's rows G_c (k×n, row-major) and h_c; k = 0 without a cone.
    pub(crate) cone_g: Vec<f64>,
    pub(crate) cone_h: Vec<f64>,
}

impl ConeQp {
    /// An empty QP in `n` variables with a cone of `k` rows (0: none).
    pub(crate) fn reset(&mut self, n: usize, k: usize) {
        self.n = n;
        self.h.clear();
        self.h.resize(n * n, 0.0);
        self.f.clear();
        self.f.resize(n, 0.0);
        self.first_col.clear();
        self.offset.clear();
        self.offset.push(0);
        self.coef.clear();
        self.lo.clear();
        self.hi.clear();
        self.cone_g.clear();
        self.cone_g.resize(k * n, 0.0);
        self.cone_h.clear();
        self.cone_h.resize(k, 0.0);
    }

    /// Adds the row lo ≤ Σ_j coef[j]·z[first_col + j] ≤ hi (either bound
    /// may be infinite).
    pub(crate) fn push_row(&mut self, first_col: usize, coef: &[f64], lo: f64, hi: f64) {
        debug_assert!(first_col + coef.len() <= self.n);
        self.first_col.push(first_col);
        self.coef.extend_from_slice(coef);
        self.offset.push(self.coef.len());
        self.lo.push(lo);
        self.hi.push(hi);
    }

    pub(crate) fn rows(&self) -> usize {
        self.lo.len()
    }

    fn cone_rows(&self) -> usize {
        self.cone_h.len()
    }

    #[inline]
    fn row(&self, i: usize) -> (usize, &[f64]) {
        (
            self.first_col[i],
            &self.coef[self.offset[i]..self.offset[i + 1]],
        )
    }

    #[inline]
    fn row_dot(&self, i: usize, z: &[f64]) -> f64 {
        let (c, g) = self.row(i);
        dot(g, &z[c..c + g.len()])
    }

    /// z += a·g_i.
    #[inline]
    fn row_axpy(&self, i: usize, a: f64, z: &mut [f64]) {
        let (c, g) = self.row(i);
        for (zj, gj) in z[c..c + g.len()].iter_mut().zip(g) {
            *zj += a * gj;
        }
    }

    /// Side 2i is g_i·z ≤ hi_i, side 2i + 1 is −g_i·z ≤ −lo_i: its
    /// right-hand side, if it has one.
    #[inline]
    fn side_rhs(&self, side: usize) -> Option<f64> {
        let i = side / 2;
        let b = if side.is_multiple_of(2) {
            self.hi[i]
        } else {
            -self.lo[i]
        };
        b.is_finite().then_some(b)
    }

    /// ½zᵀHz + fᵀz.
    #[cfg(test)]
    pub(crate) fn objective(&self, z: &[f64]) -> f64 {
        let n = self.n;
        let hz: f64 = (0..n)
            .map(|i| z[i] * dot(&self.h[i * n..(i + 1) * n], z))
            .sum();
        0.5 * hz + dot(&self.f, z)
    }

    /// The largest violation of a row or of the cone at `z`.
    #[cfg(test)]
    pub(crate) fn violation(&self, z: &[f64]) -> f64 {
        let rows = (0..self.rows()).map(|i| {
            let gz = self.row_dot(i, z);
            (gz - self.hi[i]).max(self.lo[i] - gz)
        });
        let k = self.cone_rows();
        let cone = (k > 0).then(|| {
            let s: Vec<f64> = (0..k)
                .map(|r| self.cone_h[r] - dot(&self.cone_g[r * self.n..(r + 1) * self.n], z))
                .collect();
            norm(&s[1..]) - s[0]
        });
        rows.chain(cone).fold(0.0, f64::max)
    }
}

/// The same QP solved by Clarabel at tight tolerances: the reference for
/// the method where Clarabel does not solve the NMPC's stage-wise form
/// (its objective holds constants of −8e5 there, and it stalls on them).
#[cfg(test)]
pub(crate) fn clarabel_reference(qp: &ConeQp) -> Option<Vec<f64>> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    };
    let n = qp.n;
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    for a in 0..n {
        for b in a..n {
            if qp.h[a * n + b] != 0.0 {
                pi.push(a);
                pj.push(b);
                pv.push(qp.h[a * n + b]);
            }
        }
    }
    let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = 0;
    for i in 0..qp.rows() {
        let (c, g) = qp.row(i);
        for (bound, sign) in [(qp.hi[i], 1.0), (-qp.lo[i], -1.0)] {
            if bound.is_finite() {
                for (j, gj) in g.iter().enumerate() {
                    ai.push(row);
                    aj.push(c + j);
                    av.push(sign * gj);
                }
                b.push(bound);
                row += 1;
            }
        }
    }
    let n_lin = row;
    for r in 0..qp.cone_rows() {
        for j in 0..n {
            if qp.cone_g[r * n + j] != 0.0 {
                ai.push(row);
                aj.push(j);
                av.push(qp.cone_g[r * n + j]);
            }
        }
        b.push(qp.cone_h[r]);
        row += 1;
    }
    let p = CscMatrix::new_from_triplets(n, n, pi, pj, pv);
    let a = CscMatrix::new_from_triplets(row, n, ai, aj, av);
    let cones = [
        SupportedConeT::NonnegativeConeT(n_lin),
        SupportedConeT::SecondOrderConeT(qp.cone_rows()),
    ];
    // As the stage-wise reference: looser tolerances where the tight ones
    // stall (a proptest start, in its regressions file, made no progress at
    // feasibility 1e-10 or 1e-8 and solved at 1e-6; its inputs still agree
    // with the dense solution's to `check`'s tolerance).
    [(1e-10, 1e-10), (1e-8, 1e-8), (1e-7, 1e-6)]
        .into_iter()
        .find_map(|(tol, feas)| {
            let settings = DefaultSettingsBuilder::default()
                .verbose(false)
                .tol_gap_abs(tol)
                .tol_gap_rel(tol)
                .tol_feas(feas)
                .max_iter(200)
                .build()
                .expect("valid settings");
            let mut solver = DefaultSolver::new(&p, &qp.f, &a, &b, &cones, settings).ok()?;
            solver.solve();
            matches!(
                solver.solution.status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            )
            .then(|| solver.solution.x.clone())
        })
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn inf_norm(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// The Nesterov–Todd scaling of the second-order cone at (s, λ), W with
/// Wλ = W⁻¹s: W² = β²(2 w wᵀ − J), J = diag(1, −I), wᵀJw = 1, and W its
/// hyperbolic square root (CVXOPT's §4.2).
#[derive(Debug, Clone, Default)]
struct SocScaling {
    beta: f64,
    w: Vec<f64>,
}

impl SocScaling {
    /// None when s or λ is not inside the cone.
    fn compute(&mut self, s: &[f64], lam: &[f64]) -> Option<()> {
        let s_det = s[0] * s[0] - dot(&s[1..], &s[1..]);
        let l_det = lam[0] * lam[0] - dot(&lam[1..], &lam[1..]);
        if !(s_det > 0.0 && l_det > 0.0 && s[0] > 0.0 && lam[0] > 0.0) {
            return None;
        }
        let (sn, ln) = (s_det.sqrt(), l_det.sqrt());
        let sl = dot(s, lam) / (sn * ln);
        let gamma = ((1.0 + sl) / 2.0).sqrt();
        self.w.clear();
        self.w.push((s[0] / sn + lam[0] / ln) / (2.0 * gamma));
        self.w
            .extend((1..s.len()).map(|i| (s[i] / sn - lam[i] / ln) / (2.0 * gamma)));
        self.beta = (s_det / l_det).sqrt().sqrt();
        Some(())
    }

    /// out = W x, W = β [[w₀, w₁ᵀ], [w₁, I + w₁w₁ᵀ/(1 + w₀)]].
    fn apply(&self, x: &[f64], out: &mut [f64]) {
        self.apply_signed(x, out, 1.0);
        out.iter_mut().for_each(|v| *v *= self.beta);
    }

    /// out = W⁻¹ x: the same with w₁ negated, divided by β.
    fn apply_inv(&self, x: &[f64], out: &mut [f64]) {
        self.apply_signed(x, out, -1.0);
        out.iter_mut().for_each(|v| *v /= self.beta);
    }

    /// Jw.
    fn jw(&self) -> [f64; MAX_CONE] {
        let mut jw = [0.0; MAX_CONE];
        for (i, w) in self.w.iter().enumerate() {
            jw[i] = if i == 0 { *w } else { -w };
        }
        jw
    }

    /// out = W⁻² x = β⁻²(2 Jw (Jw)ᵀx − Jx).
    fn apply_inv2(&self, x: &[f64], out: &mut [f64]) {
        let jw = self.jw();
        let jwx: f64 = x.iter().zip(&jw).map(|(a, b)| a * b).sum();
        let b2 = 1.0 / (self.beta * self.beta);
        for i in 0..x.len() {
            let jx = if i == 0 { x[0] } else { -x[i] };
            out[i] = b2 * (2.0 * jw[i] * jwx - jx);
        }
    }

    /// [[w₀, ±w₁ᵀ], [±w₁, I + w₁w₁ᵀ/(1 + w₀)]] x.
    fn apply_signed(&self, x: &[f64], out: &mut [f64], sign: f64) {
        let (w0, w1) = (self.w[0], &self.w[1..]);
        let w1x = dot(w1, &x[1..]);
        out[0] = w0 * x[0] + sign * w1x;
        let c = sign * x[0] + w1x / (1.0 + w0);
        for i in 1..x.len() {
            out[i] = x[i] + c * w1[i - 1];
        }
    }
}

/// x∘y = (xᵀy, x₀y₁ + y₀x₁), the cone's Jordan product.
fn soc_product(x: &[f64], y: &[f64], out: &mut [f64]) {
    out[0] = dot(x, y);
    for i in 1..x.len() {
        out[i] = x[0] * y[i] + y[0] * x[i];
    }
}

/// The z with x∘z = y, for x inside the cone.
fn soc_divide(x: &[f64], y: &[f64], out: &mut [f64]) {
    let det = x[0] * x[0] - dot(&x[1..], &x[1..]);
    let z0 = (x[0] * y[0] - dot(&x[1..], &y[1..])) / det;
    out[0] = z0;
    for i in 1..x.len() {
        out[i] = (y[i] - z0 * x[i]) / x[0];
    }
}

/// The largest α with x + α d in the cone (x inside it), or ∞.
fn soc_max_step(x: &[f64], d: &[f64]) -> f64 {
    // q(α) = (x₀ + αd₀)² − ‖x₁ + αd₁‖² = aα² + 2bα + c, c > 0: the step
    // ends at q's first positive root, or where x₀ + αd₀ turns negative.
    let a = d[0] * d[0] - dot(&d[1..], &d[1..]);
    let b = x[0] * d[0] - dot(&x[1..], &d[1..]);
    let c = x[0] * x[0] - dot(&x[1..], &x[1..]);
    let mut alpha = if d[0] < 0.0 {
        -x[0] / d[0]
    } else {
        f64::INFINITY
    };
    let disc = b * b - a * c;
    if disc >= 0.0 {
        // Stable roots: r₁ = −(b + sign(b)√disc)/a, r₂ = c/(a r₁).
        let t = -(b + b.signum() * disc.sqrt());
        for root in [t / a, c / t] {
            if root.is_finite() && root > 0.0 {
                alpha = alpha.min(root);
            }
        }
    }
    alpha
}

/// In-place Cholesky of the n×n row-major `m` (its lower triangle),
/// with the reciprocals of the diagonal in `inv_diag`; false if a pivot
/// is not positive.
fn cholesky(m: &mut [f64], inv_diag: &mut Vec<f64>, n: usize) -> bool {
    inv_diag.clear();
    for i in 0..n {
        let (done, rest) = m.split_at_mut(i * n);
        let row = &mut rest[..n];
        for j in 0..i {
            row[j] = (row[j] - dot(&row[..j], &done[j * n..j * n + j])) * inv_diag[j];
        }
        let d = row[i] - dot(&row[..i], &row[..i]);
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        row[i] = d.sqrt();
        inv_diag.push(1.0 / row[i]);
    }
    true
}

/// Solves L Lᵀ x = b in place with the factor of [`cholesky`], reading
/// L by rows only.
fn cholesky_solve(l: &[f64], inv_diag: &[f64], n: usize, x: &mut [f64]) {
    for i in 0..n {
        x[i] = (x[i] - dot(&l[i * n..i * n + i], &x[..i])) * inv_diag[i];
    }
    for i in (0..n).rev() {
        x[i] *= inv_diag[i];
        let xi = x[i];
        for (xk, lk) in x[..i].iter_mut().zip(&l[i * n..i * n + i]) {
            *xk -= lk * xi;
        }
    }
}

/// The floor on a warm start's slacks and multipliers (as the LTP's
/// Riccati method's): low enough to keep which rows were active, high
/// enough to stay away from the boundary.
const WARM_FLOOR: f64 = 1e-2;

/// A starting iterate: z, then the sides' and the cone's slacks and
/// multipliers, in the layout of [`ConeIpm::iterate`].
#[derive(Debug, Clone, Default)]
pub(crate) struct Iterate {
    pub(crate) z: Vec<f64>,
    pub(crate) s: Vec<f64>,
    pub(crate) lam: Vec<f64>,
}

/// The largest weight λ/s of a side in the reduced system: near the
/// solution an active side's reaches 1e12 and more, which would only
/// magnify the rounding of Δz in Δλ.
const MAX_WEIGHT: f64 = 1e8;

/// The method's iterate and work space, kept from one QP to the next.
/// The linear rows' sides come first (2i: the upper bound of row i,
/// 2i + 1: its lower bound), then the cone's k rows.
#[derive(Debug, Clone, Default)]
pub(crate) struct ConeIpm {
    pub(crate) settings: IpmSettings,
    /// The solution after a successful [`ConeIpm::solve`].
    pub(crate) z: Vec<f64>,
    /// The iterations of the last solve, whether it succeeded or not.
    pub(crate) iterations: u32,
    /// Whether a side has a bound; slacks and multipliers (1 and 0 on a
    /// side without one).
    on: Vec<bool>,
    s: Vec<f64>,
    lam: Vec<f64>,
    /// Residuals r_p = Gz + s − h, r_d = Hz + f + Gᵀλ.
    rp: Vec<f64>,
    rd: Vec<f64>,
    /// max(‖Hz‖∞, ‖Gᵀλ‖∞) and ½zᵀHz + fᵀz at the last residuals.
    dual_terms: f64,
    objective: f64,
    /// Sides' scaling √(s/λ) and their weight in the reduced system; the
    /// cone's scaling.
    w: Vec<f64>,
    wt: Vec<f64>,
    soc: SocScaling,
    /// v = Wλ = W⁻¹s.
    v: Vec<f64>,
    /// G_cᵀ J G_c (n×n, lower triangle), fixed for the QP, and
    /// p = G_cᵀ J w at the current scaling: G_cᵀ W⁻² G_c = β⁻²(2ppᵀ − G_cᵀJG_c).
    gjg: Vec<f64>,
    p: Vec<f64>,
    /// H + GᵀW⁻²G (lower triangle) and its factor.
    m_sym: Vec<f64>,
    m: Vec<f64>,
    inv_diag: Vec<f64>,
    rhs: Vec<f64>,
    /// Directions and scratch.
    dz: Vec<f64>,
    ds: Vec<f64>,
    dlam: Vec<f64>,
    rc: Vec<f64>,
    t: Vec<f64>,
}

impl ConeIpm {
    pub(crate) fn new(settings: IpmSettings) -> Self {
        Self {
            settings,
            ..Self::default()
        }
    }

    /// Solves `qp` from CVXOPT's starting point; the solution is in
    /// `self.z`. Returns the iterations.
    pub(crate) fn solve(&mut self, qp: &ConeQp) -> Result<u32, IpmFailure> {
        self.solve_from(qp, None)
    }

    /// The last iterate: z, then the sides' and the cone's slacks and
    /// multipliers.
    pub(crate) fn iterate(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.z, &self.s, &self.lam)
    }

    /// Solves `qp` from `warm` (an iterate of the same dimensions, its
    /// slacks and multipliers floored at [`WARM_FLOOR`]), or from CVXOPT's
    /// starting point without one.
    pub(crate) fn solve_from(
        &mut self,
        qp: &ConeQp,
        warm: Option<&Iterate>,
    ) -> Result<u32, IpmFailure> {
        let (n, k) = (qp.n, qp.cone_rows());
        let m = 2 * qp.rows();
        assert!(k == 0 || (2..=MAX_CONE).contains(&k), "a cone of {k} rows");
        self.prepare(qp);
        match warm {
            Some(w) if w.z.len() == n && w.s.len() == m + k && w.lam.len() == m + k => {
                self.warm_point(w, m)
            }
            _ => self.start_point(qp)?,
        }
        let degree = (self.on[..m].iter().filter(|o| **o).count() + usize::from(k > 0)) as f64;
        let finite = |x: &&f64| x.is_finite();
        let h_scale = 1.0
            + (qp.lo.iter().chain(&qp.hi).chain(&qp.cone_h))
                .filter(finite)
                .fold(0.0, |a: f64, x| a.max(x.abs()));
        let f_scale = 1.0 + inf_norm(&qp.f);
        let s = self.settings;
        let mut short_steps = 0;
        for iteration in 0..s.max_iter {
            self.iterations = iteration;
            self.residuals(qp);
            let gap = dot(&self.s, &self.lam);
            if !gap.is_finite() || self.z.iter().any(|x| !x.is_finite()) {
                return Err(IpmFailure::Numerical);
            }
            // The dual residual is measured against the terms it sums, as
            // Clarabel does: the cone's multiplier reaches thousands when
            // the terminal error is large.
            let d_scale = f_scale.max(self.dual_terms);
            if inf_norm(&self.rp) <= s.tol_feas * h_scale
                && inf_norm(&self.rd) <= s.tol_feas * d_scale
                && gap <= s.tol_gap_abs + s.tol_gap_rel * self.objective.abs()
            {
                return Ok(iteration);
            }
            let alpha = self.predictor_corrector(qp, m, gap / degree)?;
            // Steps this short no longer move the iterate: the QP is
            // infeasible, or its iterate has lost the central path.
            short_steps = if alpha < 1e-3 { short_steps + 1 } else { 0 };
            if short_steps == 2 {
                return Err(IpmFailure::Stalled);
            }
        }
        self.iterations = s.max_iter;
        Err(IpmFailure::MaxIterations)
    }

    /// Sizes the buffers for `qp`, marks the sides with a bound, and
    /// computes the cone's fixed G_cᵀJG_c.
    fn prepare(&mut self, qp: &ConeQp) {
        let (n, k) = (qp.n, qp.cone_rows());
        let m = 2 * qp.rows();
        for buf in [&mut self.z, &mut self.dz, &mut self.rd, &mut self.p] {
            buf.clear();
            buf.resize(n, 0.0);
        }
        for buf in [
            &mut self.s,
            &mut self.lam,
            &mut self.rp,
            &mut self.w,
            &mut self.wt,
            &mut self.v,
            &mut self.ds,
            &mut self.dlam,
            &mut self.rc,
            &mut self.t,
        ] {
            buf.clear();
            buf.resize(m + k, 0.0);
        }
        self.on.clear();
        self.on.extend((0..m).map(|j| qp.side_rhs(j).is_some()));
        self.on.resize(m + k, true);
        self.gjg.clear();
        self.gjg.resize(n * n, 0.0);
        for r in 0..k {
            let j_rr = if r == 0 { 1.0 } else { -1.0 };
            let g = &qp.cone_g[r * n..(r + 1) * n];
            for a in (0..n).filter(|a| g[*a] != 0.0) {
                for (dst, gb) in self.gjg[a * n..a * n + a + 1].iter_mut().zip(g) {
                    *dst += j_rr * g[a] * gb;
                }
            }
        }
    }

    /// One Mehrotra step at complementarity `mu`: the predictor, the
    /// corrector with the same factorisation, and the step along it.
    /// Returns the step length.
    fn predictor_corrector(&mut self, qp: &ConeQp, m: usize, mu: f64) -> Result<f64, IpmFailure> {
        self.scale(qp, m)?;
        self.factor(qp, m)?;
        // Predictor: r_c = −v∘v, so d_s = −v.
        for (d, v) in self.rc.iter_mut().zip(&self.v) {
            *d = -v;
        }
        self.direction(qp, m);
        let sigma = (1.0 - self.max_step(m).min(1.0)).powi(3);
        // Corrector: r_c = −v∘v − (W⁻¹Δs_a)∘(WΔλ_a) + σμe.
        self.combined_rhs(m, sigma * mu);
        self.direction(qp, m);
        let alpha = (self.settings.step_fraction * self.max_step(m)).min(1.0);
        for (x, d) in self.z.iter_mut().zip(&self.dz) {
            *x += alpha * d;
        }
        for (x, d) in self.s.iter_mut().zip(&self.ds) {
            *x += alpha * d;
        }
        for (x, d) in self.lam.iter_mut().zip(&self.dlam) {
            *x += alpha * d;
        }
        Ok(alpha)
    }

    /// `w` with its slacks and multipliers at least [`WARM_FLOOR`] inside
    /// their cones.
    fn warm_point(&mut self, w: &Iterate, m: usize) {
        self.z.copy_from_slice(&w.z);
        for j in 0..m {
            (self.s[j], self.lam[j]) = if self.on[j] {
                (w.s[j].max(WARM_FLOOR), w.lam[j].max(WARM_FLOOR))
            } else {
                (1.0, 0.0)
            };
        }
        for (dst, src) in [(&mut self.s, &w.s), (&mut self.lam, &w.lam)] {
            dst[m..].copy_from_slice(&src[m..]);
            if dst.len() > m {
                let r = norm(&dst[m + 1..]);
                dst[m] = dst[m].max(r + WARM_FLOOR);
            }
        }
    }

    /// CVXOPT's start: the least-squares point of W = I, its slacks and
    /// multipliers shifted into the cones.
    fn start_point(&mut self, qp: &ConeQp) -> Result<(), IpmFailure> {
        let (n, k) = (qp.n, qp.cone_rows());
        let m = 2 * qp.rows();
        for j in 0..m {
            self.w[j] = 1.0;
            self.wt[j] = if self.on[j] { 1.0 } else { 0.0 };
        }
        self.soc.beta = 1.0;
        self.soc.w.clear();
        self.soc.w.resize(k, 0.0);
        if k > 0 {
            self.soc.w[0] = 1.0;
        }
        self.factor(qp, m)?;
        // (H + GᵀG) z = −f + Gᵀh.
        for (d, f) in self.dz.iter_mut().zip(&qp.f) {
            *d = -f;
        }
        for i in 0..qp.rows() {
            let b = qp.side_rhs(2 * i).unwrap_or(0.0) - qp.side_rhs(2 * i + 1).unwrap_or(0.0);
            qp.row_axpy(i, b, &mut self.dz);
        }
        for r in 0..k {
            for j in 0..n {
                self.dz[j] += qp.cone_g[r * n + j] * qp.cone_h[r];
            }
        }
        cholesky_solve(&self.m, &self.inv_diag, n, &mut self.dz);
        self.z.copy_from_slice(&self.dz);
        // s = h − Gz, λ = −s: then Hz + f + Gᵀλ = 0.
        for i in 0..qp.rows() {
            let gz = qp.row_dot(i, &self.z);
            for (side, sign) in [(2 * i, 1.0), (2 * i + 1, -1.0)] {
                self.s[side] = qp.side_rhs(side).map_or(1.0, |b| b - sign * gz);
            }
        }
        for r in 0..k {
            self.s[m + r] = qp.cone_h[r] - dot(&qp.cone_g[r * n..(r + 1) * n], &self.z);
        }
        for j in 0..m + k {
            self.lam[j] = if self.on[j] { -self.s[j] } else { 0.0 };
        }
        shift_into_cones(&mut self.s, &self.on, m);
        shift_into_cones(&mut self.lam, &self.on, m);
        Ok(())
    }

    /// r_p, r_d, and the size of the terms r_d sums.
    fn residuals(&mut self, qp: &ConeQp) {
        let (n, k) = (qp.n, qp.cone_rows());
        let m = 2 * qp.rows();
        // Gᵀλ first, in r_d.
        self.rd.fill(0.0);
        for i in 0..qp.rows() {
            let gz = qp.row_dot(i, &self.z);
            for (side, sign) in [(2 * i, 1.0), (2 * i + 1, -1.0)] {
                self.rp[side] = qp
                    .side_rhs(side)
                    .map_or(0.0, |b| sign * gz + self.s[side] - b);
            }
            qp.row_axpy(i, self.lam[2 * i] - self.lam[2 * i + 1], &mut self.rd);
        }
        for r in 0..k {
            let g = &qp.cone_g[r * n..(r + 1) * n];
            self.rp[m + r] = dot(g, &self.z) + self.s[m + r] - qp.cone_h[r];
            for (d, gj) in self.rd.iter_mut().zip(g) {
                *d += gj * self.lam[m + r];
            }
        }
        let mut terms = inf_norm(&self.rd);
        let mut objective = 0.0;
        for i in 0..n {
            let hz = dot(&qp.h[i * n..(i + 1) * n], &self.z);
            terms = terms.max(hz.abs());
            objective += self.z[i] * (0.5 * hz + qp.f[i]);
            self.rd[i] += hz + qp.f[i];
        }
        self.dual_terms = terms;
        self.objective = objective;
    }

    /// The scalings at the current (s, λ) and v.
    fn scale(&mut self, qp: &ConeQp, m: usize) -> Result<(), IpmFailure> {
        for j in (0..m).filter(|j| self.on[*j]) {
            let (s, l) = (self.s[j], self.lam[j]);
            if !(s > 0.0 && l > 0.0) {
                return Err(IpmFailure::Numerical);
            }
            self.w[j] = (s / l).sqrt();
            self.wt[j] = (l / s).min(MAX_WEIGHT);
            self.v[j] = (s * l).sqrt();
        }
        if qp.cone_rows() > 0 {
            self.soc
                .compute(&self.s[m..], &self.lam[m..])
                .ok_or(IpmFailure::Numerical)?;
            let (lam, v) = (&self.lam[m..], &mut self.v[m..]);
            self.soc.apply(lam, v);
        }
        Ok(())
    }

    /// Factors H + Σ_i (wt_upper + wt_lower) g_i g_iᵀ + (W⁻¹G_c)ᵀ(W⁻¹G_c).
    fn factor(&mut self, qp: &ConeQp, m: usize) -> Result<(), IpmFailure> {
        let (n, k) = (qp.n, qp.cone_rows());
        self.m.clear();
        self.m.extend_from_slice(&qp.h);
        for i in 0..n {
            // Keeps the factor positive definite in directions H and the
            // rows leave free (none in the NMPC's QP).
            self.m[i * n + i] += 1e-12;
        }
        for i in 0..m / 2 {
            let (c, g) = qp.row(i);
            let wt = self.wt[2 * i] + self.wt[2 * i + 1];
            if let [g0] = g {
                self.m[c * n + c] += wt * g0 * g0;
                continue;
            }
            for (a, ga) in g.iter().enumerate() {
                let row = &mut self.m[(c + a) * n + c..(c + a) * n + c + a + 1];
                let wga = wt * ga;
                for (mb, gb) in row.iter_mut().zip(g) {
                    *mb += wga * gb;
                }
            }
        }
        if k > 0 {
            // W⁻² = β⁻²(2 Jw (Jw)ᵀ − J).
            let jw = self.soc.jw();
            for (j, pj) in self.p.iter_mut().enumerate() {
                *pj = (0..k).map(|r| qp.cone_g[r * n + j] * jw[r]).sum();
            }
            let b2 = 1.0 / (self.soc.beta * self.soc.beta);
            for a in 0..n {
                let pa = 2.0 * b2 * self.p[a];
                let row = &mut self.m[a * n..a * n + a + 1];
                for ((mb, pb), gjg) in row.iter_mut().zip(&self.p).zip(&self.gjg[a * n..]) {
                    *mb += pa * pb - b2 * gjg;
                }
            }
        }
        self.m_sym.clear();
        self.m_sym.extend_from_slice(&self.m);
        if cholesky(&mut self.m, &mut self.inv_diag, n) {
            Ok(())
        } else {
            Err(IpmFailure::Numerical)
        }
    }

    /// The corrector's d_s = v ⧵ r_c, from the predictor's direction.
    fn combined_rhs(&mut self, m: usize, sigma_mu: f64) {
        for j in (0..m).filter(|j| self.on[*j]) {
            // (Δs/w)(wΔλ) = ΔsΔλ.
            let rc = -self.v[j] * self.v[j] - self.ds[j] * self.dlam[j] + sigma_mu;
            self.rc[j] = rc / self.v[j];
        }
        let k = self.v.len() - m;
        if k > 0 {
            let mut a = [0.0; MAX_CONE];
            let mut b = [0.0; MAX_CONE];
            let mut vv = [0.0; MAX_CONE];
            let mut cross = [0.0; MAX_CONE];
            self.soc.apply_inv(&self.ds[m..], &mut a[..k]);
            self.soc.apply(&self.dlam[m..], &mut b[..k]);
            soc_product(&self.v[m..], &self.v[m..], &mut vv[..k]);
            soc_product(&a[..k], &b[..k], &mut cross[..k]);
            let mut r = [0.0; MAX_CONE];
            for i in 0..k {
                r[i] = -vv[i] - cross[i];
            }
            r[0] += sigma_mu;
            soc_divide(&self.v[m..], &r[..k], &mut self.rc[m..]);
        }
    }

    /// The Newton direction for d_s in `rc`:
    /// t = r_p + W d_s, (H + GᵀW⁻²G) Δz = −r_d − GᵀW⁻²t,
    /// Δλ = W⁻²(GΔz + t), Δs = −r_p − GΔz.
    fn direction(&mut self, qp: &ConeQp, m: usize) {
        let (n, k) = (qp.n, qp.cone_rows());
        for j in (0..m).filter(|j| self.on[*j]) {
            self.t[j] = self.rp[j] + self.w[j] * self.rc[j];
        }
        for (d, r) in self.dz.iter_mut().zip(&self.rd) {
            *d = -r;
        }
        for i in 0..m / 2 {
            let (u, l) = (2 * i, 2 * i + 1);
            let c = self.wt[u] * self.t[u] - self.wt[l] * self.t[l];
            qp.row_axpy(i, -c, &mut self.dz);
        }
        let mut tc = [0.0; MAX_CONE];
        if k > 0 {
            self.soc.apply(&self.rc[m..], &mut tc[..k]);
            for (t, rp) in tc.iter_mut().zip(&self.rp[m..]) {
                *t += rp;
            }
            let mut wt = [0.0; MAX_CONE];
            self.soc.apply_inv2(&tc[..k], &mut wt[..k]);
            for (g, wr) in qp.cone_g.chunks_exact(n).zip(&wt) {
                for (d, gj) in self.dz.iter_mut().zip(g) {
                    *d -= gj * wr;
                }
            }
        }
        self.solve_refined(n);
        for i in 0..m / 2 {
            let g_dz = qp.row_dot(i, &self.dz);
            for (side, gd) in [(2 * i, g_dz), (2 * i + 1, -g_dz)] {
                if self.on[side] {
                    self.dlam[side] = self.wt[side] * (gd + self.t[side]);
                    self.ds[side] = -self.rp[side] - gd;
                }
            }
        }
        if k > 0 {
            let mut y = [0.0; MAX_CONE];
            for r in 0..k {
                let g_dz = dot(&qp.cone_g[r * n..(r + 1) * n], &self.dz);
                y[r] = g_dz + tc[r];
                self.ds[m + r] = -self.rp[m + r] - g_dz;
            }
            self.soc.apply_inv2(&y[..k], &mut self.dlam[m..]);
        }
    }

    /// Solves M Δz = r (r in `dz`) with one step of iterative refinement:
    /// sides near their bounds weigh up to [`MAX_WEIGHT`] in M, and the
    /// rounding of a plain solve then grows the dual residual instead of
    /// shrinking it.
    fn solve_refined(&mut self, n: usize) {
        self.rhs.clear();
        self.rhs.extend_from_slice(&self.dz);
        cholesky_solve(&self.m, &self.inv_diag, n, &mut self.dz);
        // rhs ← r − M Δz, M symmetric from its lower triangle.
        for i in 0..n {
            let row = &self.m_sym[i * n..i * n + i + 1];
            let dzi = self.dz[i];
            let mut acc = 0.0;
            for (j, mij) in row[..i].iter().enumerate() {
                acc += mij * self.dz[j];
                self.rhs[j] -= mij * dzi;
            }
            self.rhs[i] -= acc + row[i] * dzi;
        }
        cholesky_solve(&self.m, &self.inv_diag, n, &mut self.rhs);
        for (d, r) in self.dz.iter_mut().zip(&self.rhs) {
            *d += r;
        }
    }

    /// The largest step along (Δs, Δλ) that stays in the cones.
    fn max_step(&self, m: usize) -> f64 {
        // A side without a bound has Δs = Δλ = 0: no filter needed.
        let ratio = |x: &[f64], d: &[f64]| {
            x.iter()
                .zip(d)
                .filter(|(_, d)| **d < 0.0)
                .fold(f64::INFINITY, |a, (x, d)| a.min(-x / d))
        };
        let mut alpha =
            ratio(&self.s[..m], &self.ds[..m]).min(ratio(&self.lam[..m], &self.dlam[..m]));
        if self.s.len() > m {
            alpha = alpha
                .min(soc_max_step(&self.s[m..], &self.ds[m..]))
                .min(soc_max_step(&self.lam[m..], &self.dlam[m..]));
        }
        alpha
    }
}

/// Moves x (the sides `..m` that are `on`, then one cone) inside the
/// cones by (1 + α)e, α the deepest violation (CVXOPT's start), when it
/// is not.
fn shift_into_cones(x: &mut [f64], on: &[bool], m: usize) {
    let mut worst = (0..m)
        .filter(|j| on[*j])
        .fold(f64::NEG_INFINITY, |a, j| a.max(-x[j]));
    if x.len() > m {
        worst = worst.max(norm(&x[m + 1..]) - x[m]);
    }
    if worst >= -1e-8 {
        let shift = 1.0 + worst.max(0.0);
        for j in (0..m).filter(|j| on[*j]) {
            x[j] += shift;
        }
        if x.len() > m {
            x[m] += shift;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solve(qp: &ConeQp) -> (Vec<f64>, u32) {
        let mut ipm = ConeIpm::new(IpmSettings::default());
        let its = ipm.solve(qp).expect("solved");
        (ipm.z.clone(), its)
    }

    #[test]
    fn the_scaling_maps_the_multiplier_onto_the_slack() {
        let s = [3.0, 1.0, -0.5, 2.0];
        let lam = [2.0, -0.3, 1.2, 0.4];
        let mut w = SocScaling::default();
        w.compute(&s, &lam).unwrap();
        let (mut wl, mut wis) = ([0.0; 4], [0.0; 4]);
        w.apply(&lam, &mut wl);
        w.apply_inv(&s, &mut wis);
        for i in 0..4 {
            assert!((wl[i] - wis[i]).abs() < 1e-12, "{wl:?} vs {wis:?}");
        }
        let (mut back, mut twice, mut squared) = ([0.0; 4], [0.0; 4], [0.0; 4]);
        w.apply(&wis, &mut back);
        w.apply_inv(&wis, &mut twice);
        w.apply_inv2(&s, &mut squared);
        for i in 0..4 {
            assert!((back[i] - s[i]).abs() < 1e-12);
            assert!(
                (twice[i] - squared[i]).abs() < 1e-12,
                "{twice:?} vs {squared:?}"
            );
        }
    }

    #[test]
    fn jordan_division_inverts_the_product_and_steps_end_on_the_boundary() {
        let x = [2.0, 0.5, -1.0];
        let y = [0.7, 0.2, 0.9];
        let (mut p, mut q) = ([0.0; 3], [0.0; 3]);
        soc_product(&x, &y, &mut p);
        soc_divide(&x, &p, &mut q);
        for i in 0..3 {
            assert!((q[i] - y[i]).abs() < 1e-12);
        }
        let d = [-1.0, 1.0, 0.3];
        let a = soc_max_step(&x, &d);
        let e: Vec<f64> = (0..3).map(|i| x[i] + a * d[i]).collect();
        assert!((e[0] - norm(&e[1..])).abs() < 1e-12, "{e:?}");
        assert_eq!(soc_max_step(&x, &[1.0, 0.0, 0.0]), f64::INFINITY);
    }

    #[test]
    fn a_box_qp_lands_on_its_active_bound() {
        // min ½(z₀ − 3)² + ½(z₁ + 1)², z ≤ 1 componentwise, z₀ + z₁ ≥ 0.5.
        let mut qp = ConeQp::default();
        qp.reset(2, 0);
        qp.h = vec![1.0, 0.0, 0.0, 1.0];
        qp.f = vec![-3.0, 1.0];
        qp.push_row(0, &[1.0], f64::NEG_INFINITY, 1.0);
        qp.push_row(1, &[1.0], f64::NEG_INFINITY, 1.0);
        qp.push_row(0, &[1.0, 1.0], 0.5, f64::INFINITY);
        let (z, _) = solve(&qp);
        assert!(
            (z[0] - 1.0).abs() < 1e-6 && (z[1] + 0.5).abs() < 1e-6,
            "{z:?}"
        );
    }

    #[test]
    fn a_point_outside_the_cone_is_projected_onto_it() {
        // min ½‖z − p‖² s.t. z ∈ Q (h_c = 0, G_c = −I): the projection
        // ((p₀ + ‖p₁‖)/2)(1, p₁/‖p₁‖) for |p₀| < ‖p₁‖.
        let p = [0.5, 2.0, -1.0];
        let mut qp = ConeQp::default();
        qp.reset(3, 3);
        for (i, pi) in p.iter().enumerate() {
            qp.h[i * 3 + i] = 1.0;
            qp.f[i] = -pi;
            qp.cone_g[i * 3 + i] = -1.0;
        }
        let (z, its) = solve(&qp);
        let r = norm(&p[1..]);
        let c = (p[0] + r) / 2.0;
        let want = [c, c * p[1] / r, c * p[2] / r];
        for i in 0..3 {
            assert!((z[i] - want[i]).abs() < 1e-6, "{z:?} vs {want:?}");
        }
        assert!(its < 20, "{its} iterations");
    }

    #[test]
    fn contradictory_rows_are_an_error_not_a_panic() {
        let mut qp = ConeQp::default();
        qp.reset(1, 0);
        qp.h = vec![1.0];
        qp.push_row(0, &[1.0], 1.0, -1.0);
        let mut ipm = ConeIpm::new(IpmSettings::default());
        assert!(ipm.solve(&qp).is_err());
        qp.f = vec![f64::NAN];
        assert!(ipm.solve(&qp).is_err());
    }
}
