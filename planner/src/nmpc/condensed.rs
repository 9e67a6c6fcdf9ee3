//! The NMPC's QP condensed into its inputs: the states are eliminated by
//! the linearised dynamics (χ_j = χ̂_j + Γ_j u), leaving 2N inputs and the
//! terminal slack σ, for the dense method of `cone_ipm.rs`.
//!
//! Condensing pays at this size: with N = 10, 5 states and 2 inputs, the
//! dense Hessian is 21×21 and costs O(N²) once per QP to build, while
//! each interior-point iteration factors only that (HPIPM's guidance for
//! short horizons with more states than inputs). Longer horizons than
//! [`MAX_CONDENSED_STEPS`] go to Clarabel's sparse form.

use nalgebra::Vector5;

use super::cone_ipm::ConeQp;
use super::LinearisedQp;

/// The longest horizon that is condensed: the dense factorisation grows
/// as N³, Clarabel's sparse one as N.
pub(crate) const MAX_CONDENSED_STEPS: usize = 30;

/// Column of input k of step j, and of σ, in the condensed variables.
pub(crate) fn col_u(j: usize, k: usize) -> usize {
    2 * j + k
}
pub(crate) fn col_sigma(steps: usize) -> usize {
    2 * steps
}

/// χ_j = χ̂_j + Γ_j u for j = 0..=N: the free response and the
/// sensitivities (5 × 2N each, zero beyond the inputs before j).
#[derive(Debug, Clone, Default)]
pub(crate) struct Sensitivities {
    free: Vec<Vector5<f64>>,
    /// Γ_j row-major, 5 × n_u, j = 0..=N.
    gamma: Vec<f64>,
    n_u: usize,
}

impl Sensitivities {
    fn compute(&mut self, qp: &LinearisedQp) {
        let n = qp.steps;
        self.n_u = 2 * n;
        let nu = self.n_u;
        self.free.clear();
        self.free.push(qp.chi0);
        self.gamma.clear();
        self.gamma.resize((n + 1) * 5 * nu, 0.0);
        for j in 0..n {
            let next = qp.a[j] * self.free[j] + qp.c[j];
            self.free.push(next);
            let (done, rest) = self.gamma.split_at_mut((j + 1) * 5 * nu);
            let prev = &done[j * 5 * nu..];
            let cur = &mut rest[..5 * nu];
            // Γ_{j+1} = A_j Γ_j (columns of the inputs before j), + B_j.
            for r in 0..5 {
                for col in 0..2 * j {
                    cur[r * nu + col] = (0..5).map(|k| qp.a[j][(r, k)] * prev[k * nu + col]).sum();
                }
                for k in 0..2 {
                    cur[r * nu + col_u(j, k)] = qp.b[j][(r, k)];
                }
            }
        }
    }

    /// Row `r` of Γ_j over the inputs that move it (columns 0..2j).
    fn row(&self, j: usize, r: usize) -> &[f64] {
        let start = (j * 5 + r) * self.n_u;
        &self.gamma[start..start + 2 * j]
    }
}

/// Writes the condensed form of `qp` into `out`.
pub(crate) fn condense(qp: &LinearisedQp, sens: &mut Sensitivities, out: &mut ConeQp) {
    sens.compute(qp);
    let n = qp.steps;
    let nv = 2 * n + 1;
    let sigma = col_sigma(n);
    out.reset(nv, 7);
    costs(qp, sens, out);
    rows(qp, sens, out);
    // Terminal cone: ‖(2 e_N, σ − 1)‖ ≤ σ + 1 ⇔ ‖e_N‖² ≤ σ, as
    // h_c − G_c z = (1 + σ, σ − 1, 2(χ̂_N + Γ_N u − r_N)).
    out.cone_g[sigma] = -1.0;
    out.cone_h[0] = 1.0;
    out.cone_g[nv + sigma] = -1.0;
    out.cone_h[1] = -1.0;
    for k in 0..5 {
        let row = &mut out.cone_g[(2 + k) * nv..(3 + k) * nv];
        for (dst, g) in row.iter_mut().zip(sens.row(n, k)) {
            *dst = -2.0 * g;
        }
        out.cone_h[2 + k] = 2.0 * (sens.free[n][k] - qp.refs[n][k]);
    }
}

/// Σ‖u_j‖²_R + r_rate Σ(a_j − a_{j−1})² + Σ_{j=1}^{N−1} ‖χ_j − r_j‖²_Q + ρσ²,
/// as ½zᵀHz + fᵀz.
fn costs(qp: &LinearisedQp, sens: &Sensitivities, out: &mut ConeQp) {
    let n = qp.steps;
    let nv = out.n;
    let w = &qp.weights;
    let mut add = |a: usize, b: usize, v: f64| out.h[a * nv + b] += v;
    for j in 0..n {
        for k in 0..2 {
            add(col_u(j, k), col_u(j, k), 2.0 * w.r[k]);
        }
        add(col_u(j, 0), col_u(j, 0), 2.0 * w.r_rate);
        if j + 1 < n {
            let (a, b) = (col_u(j, 0), col_u(j + 1, 0));
            add(a, a, 2.0 * w.r_rate);
            add(a, b, -2.0 * w.r_rate);
            add(b, a, -2.0 * w.r_rate);
        }
    }
    out.f[col_u(0, 0)] -= 2.0 * w.r_rate * qp.a_prev_mps2;
    let sigma = col_sigma(n);
    out.h[sigma * nv + sigma] = 2.0 * w.rho;
    // The tracking terms: H += 2 Γ_jᵀ Q Γ_j, f += 2 Γ_jᵀ Q (χ̂_j − r_j).
    for j in 1..n {
        for r in 0..5 {
            let q2 = 2.0 * w.q[r];
            if q2 == 0.0 {
                continue;
            }
            let g = sens.row(j, r);
            let e = sens.free[j][r] - qp.refs[j][r];
            for (a, ga) in g.iter().enumerate() {
                out.f[a] += q2 * ga * e;
                let row = &mut out.h[a * nv..a * nv + g.len()];
                for (h, gb) in row.iter_mut().zip(g) {
                    *h += q2 * ga * gb;
                }
            }
        }
    }
}

/// The input, jerk, steering-angle and speed rows, and σ ≥ 0.
fn rows(qp: &LinearisedQp, sens: &Sensitivities, out: &mut ConeQp) {
    let n = qp.steps;
    for j in 0..n {
        for k in 0..2 {
            out.push_row(col_u(j, k), &[1.0], qp.u_lo[k], qp.u_hi[k]);
        }
        let da = qp.jerk_step_mps2;
        if j == 0 {
            let a = qp.a_prev_mps2;
            out.push_row(col_u(0, 0), &[1.0], a - da, a + da);
        } else {
            out.push_row(col_u(j - 1, 0), &[-1.0, 0.0, 1.0], -da, da);
        }
        // Bounds on χ_{j+1} = χ̂ + Γ u: steering angle and speed.
        let free = sens.free[j + 1];
        let steer = qp.steer_max_rad[j];
        out.push_row(0, sens.row(j + 1, 4), -steer - free[4], steer - free[4]);
        out.push_row(0, sens.row(j + 1, 3), -free[3], qp.speed_max_mps - free[3]);
    }
    out.push_row(col_sigma(n), &[1.0], 0.0, f64::INFINITY);
}

/// Rows each step adds in [`rows`]: the two inputs, the jerk, the
/// steering angle and the speed.
const ROWS_PER_STEP: usize = 5;

/// The previous solution's iterate shifted by one step, as the next QP's
/// warm start: every step's variables, slacks and multipliers move one
/// step earlier, the last step keeps its own; σ's row and the cone stay.
pub(crate) fn shifted(
    z: &[f64],
    s: &[f64],
    lam: &[f64],
    steps: usize,
    out: &mut super::cone_ipm::Iterate,
) {
    let shift = |src: &[f64], dst: &mut Vec<f64>, block: usize| {
        dst.clear();
        dst.extend_from_slice(src);
        let staged = block * steps;
        dst.copy_within(block..staged, 0);
    };
    shift(z, &mut out.z, 2);
    shift(s, &mut out.s, 2 * ROWS_PER_STEP);
    shift(lam, &mut out.lam, 2 * ROWS_PER_STEP);
}

/// The inputs of the condensed solution `z`.
pub(crate) fn inputs(z: &[f64], steps: usize) -> Vec<[f64; 2]> {
    (0..steps)
        .map(|j| [z[col_u(j, 0)], z[col_u(j, 1)]])
        .collect()
}
