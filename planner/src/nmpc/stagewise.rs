//! The NMPC's QP in its stage-wise form, solved by Clarabel: variables
//! [u₀, χ₁, u₁, χ₂, …, u_{N−1}, χ_N, σ], the dynamics as equalities and
//! the terminal error constraint as a second-order cone. It takes the QPs
//! the dense method (`cone_ipm.rs`) does not solve, and horizons too long
//! to condense; it can tell an infeasible QP from a hard one.

use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::Vector5;

use super::LinearisedQp;
use crate::sparse::FixedPattern;

/// The settings tried first: no equilibration and no iterative
/// refinement, gap 1e-5 and feasibility 1e-6. The QP is well scaled as
/// posed (Ruiz equilibration took 7.1 interior-point iterations a step
/// where it takes 4.6 without), and its refinement passes cost more than
/// the factorisations. A QP these settings fail is solved again with
/// [`robust_settings`].
fn fast_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .equilibrate_enable(false)
        .iterative_refinement_enable(false)
        .tol_gap_abs(1e-5)
        .tol_gap_rel(1e-5)
        .tol_feas(1e-6)
        .max_iter(50)
        .build()
        .expect("valid settings")
}

/// Clarabel's defaults (equilibration, iterative refinement), with the
/// earlier tolerances: for a QP the fast settings fail.
pub(crate) fn robust_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .tol_gap_abs(1e-6)
        .tol_gap_rel(1e-6)
        .tol_feas(1e-7)
        .max_iter(100)
        .build()
        .expect("valid settings")
}

/// Stage-wise variable order [u₀, χ₁, u₁, χ₂, …, u_{N−1}, χ_N, σ].
fn iu(j: usize, k: usize) -> usize {
    7 * j + k
}
fn ix(j: usize, k: usize) -> usize {
    7 * (j - 1) + 2 + k
}

/// The QP's data in Clarabel's form: ½zᵀPz + qᵀz, Az + s = b, s ∈ cones.
struct Form {
    p: Triplets,
    q: Vec<f64>,
    a: Triplets,
    b: Vec<f64>,
    rows: usize,
    cones: [SupportedConeT<f64>; 3],
}

/// Clarabel with the fixed patterns of P and A (built at the first QP;
/// every later QP only writes values), and the robust solver built at the
/// first QP the fast settings fail.
#[derive(Default)]
pub(crate) struct StagewiseSolver {
    fast: Option<(DefaultSolver<f64>, FixedPattern, FixedPattern)>,
    robust: Option<DefaultSolver<f64>>,
}

impl StagewiseSolver {
    /// The inputs of the solution and the interior-point iterations, or
    /// None if neither setting solves the QP.
    pub(crate) fn solve(&mut self, qp: &LinearisedQp) -> Option<(Vec<[f64; 2]>, u32)> {
        let form = form(qp);
        let nv = 7 * qp.steps + 1;
        let updated = match self.fast.as_mut() {
            Some((solver, p, a)) => {
                p.values.copy_from_slice(&form.p.2);
                a.values.copy_from_slice(&form.a.2);
                p.scatter();
                a.scatter();
                update(solver, p, a, &form.q, &form.b)
            }
            None => false,
        };
        if !updated {
            let entries = |i: &[usize], j: &[usize]| {
                i.iter().copied().zip(j.iter().copied()).collect::<Vec<_>>()
            };
            let mut p = FixedPattern::new(nv, nv, &entries(&form.p.0, &form.p.1));
            let mut a = FixedPattern::new(form.rows, nv, &entries(&form.a.0, &form.a.1));
            p.values.copy_from_slice(&form.p.2);
            a.values.copy_from_slice(&form.a.2);
            p.scatter();
            a.scatter();
            let solver = DefaultSolver::new(
                &p.csc,
                &form.q,
                &a.csc,
                &form.b,
                &form.cones,
                fast_settings(),
            )
            .ok()?;
            self.fast = Some((solver, p, a));
        }
        let (solver, p, a) = self.fast.as_mut().expect("solver");
        solver.solve();
        let n = qp.steps;
        let inputs = |x: &[f64]| (0..n).map(|j| [x[iu(j, 0)], x[iu(j, 1)]]).collect();
        if solved(solver.solution.status) {
            return Some((inputs(&solver.solution.x), solver.info.iterations));
        }
        let fast_iterations = solver.info.iterations;
        let updated = self
            .robust
            .as_mut()
            .is_some_and(|r| update(r, p, a, &form.q, &form.b));
        if !updated {
            self.robust = Some(
                DefaultSolver::new(
                    &p.csc,
                    &form.q,
                    &a.csc,
                    &form.b,
                    &form.cones,
                    robust_settings(),
                )
                .ok()?,
            );
        }
        let robust = self.robust.as_mut().expect("robust solver");
        robust.solve();
        solved(robust.solution.status).then(|| {
            (
                inputs(&robust.solution.x),
                fast_iterations + robust.info.iterations,
            )
        })
    }
}

/// Clarabel at tolerances far below the NMPC's: the reference the dense
/// method is tested against. Its gap is relative to the stage-wise
/// objective, which holds Σ q r² of positions hundreds of metres from the
/// origin, so only such tolerances make its inputs exact to 1e-5.
#[cfg(test)]
pub(crate) fn solve_accurately(qp: &LinearisedQp) -> Option<Vec<[f64; 2]>> {
    let f = form(qp);
    let nv = 7 * qp.steps + 1;
    let csc = |(i, j, v): &Triplets, m: usize| {
        clarabel::algebra::CscMatrix::new_from_triplets(m, nv, i.clone(), j.clone(), v.clone())
    };
    let (p, a) = (csc(&f.p, nv), csc(&f.a, f.rows));
    // The tightest tolerances first; where those stall on rounding (the
    // stage-wise objective reaches −6e5, in some of the proptest's random
    // starts), looser ones. A less exact reference can only let a
    // dense solution beat its objective; the inputs must still agree.
    [(1e-12, 1e-13), (1e-10, 1e-11), (1e-8, 1e-8)]
        .into_iter()
        .find_map(|(abs, rel)| {
            let settings = DefaultSettingsBuilder::default()
                .verbose(false)
                .tol_gap_abs(abs)
                .tol_gap_rel(rel)
                .tol_feas(1e-10)
                .max_iter(200)
                .build()
                .expect("valid settings");
            let mut solver = DefaultSolver::new(&p, &f.q, &a, &f.b, &f.cones, settings).ok()?;
            solver.solve();
            let x = &solver.solution.x;
            solved(solver.solution.status)
                .then(|| (0..qp.steps).map(|j| [x[iu(j, 0)], x[iu(j, 1)]]).collect())
        })
}

/// P, q, A, b and the cones; the same entries in the same order at every
/// QP, so that the patterns stay fixed.
fn form(qp: &LinearisedQp) -> Form {
    let (p, q) = objective(qp);
    let (a, b, rows, cones) = constraints(qp);
    Form {
        p,
        q,
        a,
        b,
        rows,
        cones,
    }
}

/// Triplets (row, column, value).
type Triplets = (Vec<usize>, Vec<usize>, Vec<f64>);

/// P (upper triangle) and q.
fn objective(qp: &LinearisedQp) -> (Triplets, Vec<f64>) {
    let n = qp.steps;
    let nv = 7 * n + 1;
    let sigma = 7 * n;
    let w = &qp.weights;
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let mut q = vec![0.0; nv];
    for j in 0..n {
        for k in 0..2 {
            let rate = if k == 0 {
                2.0 * w.r_rate * (1.0 + (j + 1 < n) as u8 as f64)
            } else {
                0.0
            };
            pi.push(iu(j, k));
            pj.push(iu(j, k));
            pv.push(2.0 * w.r[k] + rate);
        }
        if j + 1 < n {
            pi.push(iu(j, 0));
            pj.push(iu(j + 1, 0));
            pv.push(-2.0 * w.r_rate);
        }
        // e_j for j = 1..N−1 in the sum (e_0 is fixed by χ_0).
        if j >= 1 {
            for k in 0..5 {
                pi.push(ix(j, k));
                pj.push(ix(j, k));
                pv.push(2.0 * w.q[k]);
                q[ix(j, k)] = -2.0 * w.q[k] * qp.refs[j][k];
            }
        }
    }
    q[iu(0, 0)] -= 2.0 * w.r_rate * qp.a_prev_mps2;
    // χ_N only through the terminal cone; keep its diagonal in P.
    for k in 0..5 {
        pi.push(ix(n, k));
        pj.push(ix(n, k));
        pv.push(1e-9);
    }
    pi.push(sigma);
    pj.push(sigma);
    pv.push(2.0 * w.rho);
    ((pi, pj, pv), q)
}

/// A and b, built row by row.
#[derive(Default)]
struct Rows {
    a: Triplets,
    b: Vec<f64>,
    /// The next row.
    row: usize,
}

impl Rows {
    /// Entry `v` at (row + r, col).
    fn push(&mut self, r: usize, col: usize, v: f64) {
        self.a.0.push(self.row + r);
        self.a.1.push(col);
        self.a.2.push(v);
    }
}

/// A, b, the row count and the cones: the dynamics, the bounds and the
/// terminal cone.
fn constraints(qp: &LinearisedQp) -> (Triplets, Vec<f64>, usize, [SupportedConeT<f64>; 3]) {
    let n = qp.steps;
    let sigma = 7 * n;
    let mut rows = Rows::default();
    dynamics(qp, &mut rows);
    let n_eq = rows.row;
    for j in 0..n {
        bounds(qp, j, &mut rows);
    }
    // σ ≥ 0.
    rows.push(0, sigma, -1.0);
    rows.b.push(0.0);
    rows.row += 1;
    let n_nonneg = rows.row - n_eq;
    // Terminal cone: ‖(2 e_N, σ − 1)‖ ≤ σ + 1  ⇔  ‖e_N‖² ≤ σ.
    rows.push(0, sigma, -1.0);
    rows.b.push(1.0);
    rows.push(1, sigma, -1.0);
    rows.b.push(-1.0);
    for (k, r) in qp.refs[n].iter().enumerate() {
        rows.push(2 + k, ix(n, k), -2.0);
        rows.b.push(-2.0 * r);
    }
    rows.row += 7;
    let cones = [
        SupportedConeT::ZeroConeT(n_eq),
        SupportedConeT::NonnegativeConeT(n_nonneg),
        SupportedConeT::SecondOrderConeT(7),
    ];
    (rows.a, rows.b, rows.row, cones)
}

/// χ_{j+1} − A χ_j − B u_j = c_j (+ A χ₀ at j = 0).
fn dynamics(qp: &LinearisedQp, rows: &mut Rows) {
    for j in 0..qp.steps {
        let known = if j == 0 {
            qp.a[0] * qp.chi0
        } else {
            Vector5::zeros()
        };
        for r in 0..5 {
            rows.push(r, ix(j + 1, r), 1.0);
            // Dense blocks: the pattern must not depend on values.
            if j >= 1 {
                for k in 0..5 {
                    rows.push(r, ix(j, k), -qp.a[j][(r, k)]);
                }
            }
            for k in 0..2 {
                rows.push(r, iu(j, k), -qp.b[j][(r, k)]);
            }
            rows.b.push(qp.c[j][r] + known[r]);
        }
        rows.row += 5;
    }
}

/// Step j's input, jerk, steering-angle and speed bounds.
fn bounds(qp: &LinearisedQp, j: usize, rows: &mut Rows) {
    for k in 0..2 {
        rows.push(0, iu(j, k), 1.0);
        rows.b.push(qp.u_hi[k]);
        rows.push(1, iu(j, k), -1.0);
        rows.b.push(-qp.u_lo[k]);
        rows.row += 2;
    }
    let da = qp.jerk_step_mps2;
    rows.push(0, iu(j, 0), 1.0);
    rows.push(1, iu(j, 0), -1.0);
    if j >= 1 {
        rows.push(0, iu(j - 1, 0), -1.0);
        rows.push(1, iu(j - 1, 0), 1.0);
        rows.b.extend([da, da]);
    } else {
        rows.b.extend([da + qp.a_prev_mps2, da - qp.a_prev_mps2]);
    }
    rows.row += 2;
    // On χ_{j+1}.
    let steer = qp.steer_max_rad[j];
    rows.push(0, ix(j + 1, 4), 1.0);
    rows.push(1, ix(j + 1, 4), -1.0);
    rows.push(2, ix(j + 1, 3), -1.0);
    rows.push(3, ix(j + 1, 3), 1.0);
    rows.b.extend([steer, steer, 0.0, qp.speed_max_mps]);
    rows.row += 4;
}

/// Writes a QP's values into `solver`, whose patterns they share.
fn update(
    solver: &mut DefaultSolver<f64>,
    p: &FixedPattern,
    a: &FixedPattern,
    q: &Vec<f64>,
    b: &Vec<f64>,
) -> bool {
    solver.update_P(&p.csc).is_ok()
        && solver.update_A(&a.csc).is_ok()
        && solver.update_q(q).is_ok()
        && solver.update_b(b).is_ok()
}

fn solved(status: SolverStatus) -> bool {
    matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
}
