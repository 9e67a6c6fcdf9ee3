//! The stage-wise QP (`ocp_qp.rs`) as one sparse problem for Clarabel: the
//! reference solver, and the fallback when the Riccati interior point
//! method fails.
//!
//! The carried inputs α₋, ω₋ of stage k are the previous stage's inputs,
//! so they are substituted rather than kept as variables, and the fixed
//! x̃_0 drops out: the variables are [α₀, ω₀, ξ₁, α₁, ω₁, ξ₂, …, ξ_N]
//! in scaled units, then one slack per side of every soft row. The
//! pattern depends only on the model's structure: it is built on the
//! first solve, and each later solve writes values in the same order, so
//! Clarabel keeps its symbolic factorisation (`update_P/A/q/b`, presolve
//! off).

use std::collections::HashMap;

use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::ocp_qp::{OcpQp, QpStep, A_ENTRIES, B_ENTRIES, H_ENTRIES};
use super::stage::{ACC, ACC_PREV, D, NU, PSI, S, SCALE, V, YAW, YAW_PREV};
use crate::sparse::FixedPattern;

/// Columns per stage k ≥ 1: λ_{k−1}, then ξ_k.
const STAGE_COLS: usize = NU + 4;

/// Column of stage k's local variable `i`, or `None` if it is fixed.
fn column(n: usize, k: usize, i: usize) -> Option<usize> {
    match i {
        S..=V if k >= 1 => Some(STAGE_COLS * (k - 1) + NU + i - S),
        ACC_PREV | YAW_PREV if k >= 1 => Some(STAGE_COLS * (k - 1) + i - ACC_PREV),
        ACC | YAW if k < n => Some(STAGE_COLS * k + i - ACC),
        _ => None,
    }
}

/// Calls `emit(row, col, value)` for every entry of the constraint matrix
/// and `rhs(row, b)` for every row, in an order fixed by the structure.
/// Returns the number of rows of the zero cone and in all.
fn constraints(
    qp: &OcpQp,
    mut emit: impl FnMut(usize, usize, f64),
    mut rhs: impl FnMut(usize, f64),
) -> (usize, usize) {
    let n = qp.steps();
    let mut row = 0;
    for k in 0..n {
        let st = &qp.stages[k];
        for (r, &scale) in SCALE.iter().enumerate().take(4) {
            emit(row + r, column(n, k + 1, r).expect("state"), scale);
            for (rr, cc) in A_ENTRIES.iter().filter(|e| e.0 == r) {
                if let Some(col) = column(n, k, *cc) {
                    emit(row + rr, col, -st.a[(*rr, *cc)] * SCALE[*cc]);
                }
            }
            for (rr, cc) in B_ENTRIES.iter().filter(|e| e.0 == r) {
                let col = column(n, k, ACC + cc).expect("input");
                emit(row + rr, col, -st.b[(*rr, *cc)] * SCALE[ACC + cc]);
            }
            rhs(row + r, st.c[r]);
        }
        row += 4;
    }
    let n_eq = row;
    let mut slack = STAGE_COLS * n;
    for (k, st) in qp.stages.iter().enumerate() {
        for r in &st.rows {
            // lo side: e·z − lo (+ σ) ≥ 0; hi side: hi − e·z (+ σ) ≥ 0.
            for (sign, bound) in [(1.0, r.lo), (-1.0, -r.hi)] {
                if !bound.is_finite() {
                    continue;
                }
                for (i, c) in r.entries() {
                    if let Some(col) = column(n, k, i) {
                        emit(row, col, -sign * c * SCALE[i]);
                    }
                }
                if r.soft {
                    emit(row, slack, -1.0);
                    slack += 1;
                }
                rhs(row, -bound);
                row += 1;
            }
        }
    }
    for s in STAGE_COLS * n..slack {
        emit(row, s, -1.0);
        rhs(row, 0.0);
        row += 1;
    }
    (n_eq, row)
}

/// Calls `emit(row, col, value)` for every upper-triangle entry of the
/// cost Hessian (entries sharing a position are summed by the caller) and
/// `lin(col, g)` for the linear term.
fn cost(qp: &OcpQp, mut emit: impl FnMut(usize, usize, f64), mut lin: impl FnMut(usize, f64)) {
    let n = qp.steps();
    for (k, st) in qp.stages.iter().enumerate() {
        for (r, c) in H_ENTRIES {
            if let (Some(cr), Some(cc)) = (column(n, k, r), column(n, k, c)) {
                emit(cr.min(cc), cr.max(cc), st.h[(r, c)] * SCALE[r] * SCALE[c]);
            }
        }
        for (i, &scale) in SCALE.iter().enumerate() {
            if let Some(col) = column(n, k, i) {
                lin(col, st.g[i] * scale);
            }
        }
    }
}

/// Which sides of each row are finite, and whether it is soft: what the
/// patterns depend on besides the horizon (the SQP's second phase turns
/// rows with infinite bounds finite: `sqp.rs`).
fn row_kinds(qp: &OcpQp) -> impl Iterator<Item = u8> + '_ {
    qp.stages
        .iter()
        .flat_map(|s| &s.rows)
        .map(|r| r.lo.is_finite() as u8 | (r.hi.is_finite() as u8) << 1 | (r.soft as u8) << 2)
}

fn soft_sides(qp: &OcpQp) -> usize {
    qp.stages
        .iter()
        .flat_map(|s| &s.rows)
        .filter(|r| r.soft)
        .map(|r| r.lo.is_finite() as usize + r.hi.is_finite() as usize)
        .sum()
}

/// Clarabel and the fixed patterns of one model's structure.
pub(crate) struct ClarabelQp {
    n: usize,
    vars: usize,
    p: FixedPattern,
    /// Emission index → declared entry of `p` (several stage entries can
    /// share a position).
    p_slot: Vec<usize>,
    a: FixedPattern,
    q: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    solver: Option<DefaultSolver<f64>>,
    /// [`row_kinds`] of the structure the patterns were built for.
    kinds: Vec<u8>,
    settings: DefaultSettings<f64>,
    /// Whether "almost solved" (Clarabel's reduced tolerances) counts as
    /// a failure.
    strict: bool,
    pub(crate) last_iterations: u32,
}

impl ClarabelQp {
    /// The patterns of `qp`'s structure, with the SQP's settings.
    pub(crate) fn new(qp: &OcpQp) -> Self {
        // Presolve off keeps the structure; the variables are scaled in
        // `ocp_qp.rs`, and equilibration and iterative refinement cost more
        // time than they save on these QPs (measured: 0.8 vs 1.6 ms on a
        // 420-variable model).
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
        Self::with_settings(qp, settings, false)
    }

    /// The SQP's tolerances with Clarabel's own conditioning back on
    /// (equilibration, iterative refinement) and more iterations: for the
    /// badly scaled QPs on which the fast settings run out of iterations
    /// (a property test found them: iterates far from the plan, whose
    /// slacks carry most of the cost).
    pub(crate) fn robust(qp: &OcpQp) -> Self {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .tol_gap_abs(1e-4)
            .tol_gap_rel(1e-4)
            .tol_feas(1e-5)
            .max_iter(200)
            .build()
            .expect("valid QP settings");
        Self::with_settings(qp, settings, false)
    }

    /// A reference for the tests: tolerances of 1e-10, with equilibration
    /// and iterative refinement, and only a full solve counts.
    #[cfg(test)]
    pub(crate) fn accurate(qp: &OcpQp) -> Self {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .max_iter(200)
            .build()
            .expect("valid QP settings");
        Self::with_settings(qp, settings, true)
    }

    fn with_settings(qp: &OcpQp, settings: DefaultSettings<f64>, strict: bool) -> Self {
        let n = qp.steps();
        let vars = STAGE_COLS * n + soft_sides(qp);
        let mut pos: HashMap<(usize, usize), usize> = HashMap::new();
        let mut pe = Vec::new();
        let mut p_slot = Vec::new();
        cost(
            qp,
            |r, c, _| {
                let next = pe.len();
                let slot = *pos.entry((r, c)).or_insert(next);
                if slot == next {
                    pe.push((r, c));
                }
                p_slot.push(slot);
            },
            |_, _| {},
        );
        let mut ae = Vec::new();
        let (n_eq, rows) = constraints(qp, |r, c, _| ae.push((r, c)), |_, _| {});
        Self {
            n,
            vars,
            p: FixedPattern::new(vars, vars, &pe),
            p_slot,
            a: FixedPattern::new(rows, vars, &ae),
            q: vec![0.0; vars],
            b: vec![0.0; rows],
            cones: vec![
                SupportedConeT::ZeroConeT(n_eq),
                SupportedConeT::NonnegativeConeT(rows - n_eq),
            ],
            solver: None,
            kinds: row_kinds(qp).collect(),
            settings,
            strict,
            last_iterations: 0,
        }
    }

    /// Whether `qp` has the structure this model was built for.
    pub(crate) fn fits(&self, qp: &OcpQp) -> bool {
        qp.steps() == self.n && row_kinds(qp).eq(self.kinds.iter().copied())
    }

    /// Solves `qp`, which must have the structure this model was built for
    /// ([`ClarabelQp::fits`]).
    pub(crate) fn solve(&mut self, qp: &OcpQp) -> Result<QpStep, SolverStatus> {
        self.p.values.iter_mut().for_each(|v| *v = 0.0);
        self.q.iter_mut().for_each(|v| *v = 0.0);
        let (pv, slots, q) = (&mut self.p.values, &self.p_slot, &mut self.q);
        let mut e = 0;
        cost(
            qp,
            |_, _, v| {
                pv[slots[e]] += v;
                e += 1;
            },
            |c, g| q[c] += g,
        );
        q[STAGE_COLS * self.n..]
            .iter_mut()
            .for_each(|v| *v = qp.slack_penalty);
        let (av, b) = (&mut self.a.values, &mut self.b);
        let mut e = 0;
        constraints(
            qp,
            |_, _, v| {
                av[e] = v;
                e += 1;
            },
            |r, v| b[r] = v,
        );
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
            self.solver = Some(
                DefaultSolver::new(
                    &self.p.csc,
                    &self.q,
                    &self.a.csc,
                    &self.b,
                    &self.cones,
                    self.settings.clone(),
                )
                .map_err(|_| SolverStatus::NumericalError)?,
            );
        }
        let solver = self.solver.as_mut().expect("solver exists");
        solver.solve();
        self.last_iterations = solver.info.iterations;
        match solver.solution.status {
            SolverStatus::Solved => self.solution(),
            SolverStatus::AlmostSolved if !self.strict => self.solution(),
            status => Err(status),
        }
    }

    /// The solver's solution as a step, in the model's units.
    fn solution(&self) -> Result<QpStep, SolverStatus> {
        let x = &self.solver.as_ref().expect("solver exists").solution.x;
        let n = self.n;
        let at = |k: usize, i: usize| column(n, k, i).map_or(0.0, |c| x[c] * SCALE[i]);
        Ok(QpStep {
            dx: (0..=n)
                .map(|k| [at(k, S), at(k, D), at(k, PSI), at(k, V)])
                .collect(),
            du: (0..n).map(|k| [at(k, ACC), at(k, YAW)]).collect(),
            slack_sum: x[STAGE_COLS * n..self.vars]
                .iter()
                .map(|v| v.max(0.0))
                .sum(),
        })
    }
}
