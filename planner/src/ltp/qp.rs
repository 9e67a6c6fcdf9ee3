//! The QP subproblem of one SQP iteration: the stage-wise model of
//! `ocp_qp.rs`, solved by the Riccati interior point method (`ipm.rs`) or
//! by Clarabel (`qp_clarabel.rs`), as [`QpSolver`] says. When the
//! Riccati method fails (iteration limit, a pivot not positive definite),
//! the same QP goes to Clarabel, and the fallback is counted.

use super::ipm::{Ipm, IpmSettings};
use super::ocp_qp::{OcpQp, QpStep};
use super::problem::{Problem, RoadData, Trajectory};
use super::qp_clarabel::ClarabelQp;
use super::stage::{S, V};
pub use crate::config::QpSolver;
use clarabel::solver::SolverStatus;

/// The (actor, step) pairs whose TVAPF constraint can become active: those
/// where the actor's zone (with the superellipse's reach beyond its
/// rectangle) overlaps the interval of arc lengths the ego can reach at
/// that step under its speed and acceleration limits. The others hold for
/// every admissible ego trajectory, so the QP leaves them out (the
/// nonlinear check still covers every pair).
pub(crate) fn relevant_pairs(pb: &Problem) -> Vec<(usize, usize)> {
    let c = pb.config;
    let l = &pb.limits;
    let n = c.steps;
    let (mut lo, mut hi) = (pb.x0[S], pb.x0[S]);
    let (mut v_lo, mut v_hi) = (pb.x0[V], pb.x0[V]);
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

/// The QP of one instance, reused across SQP iterations and hypotheses
/// with the same structure.
pub struct QpModel {
    ocp: OcpQp,
    solver: QpSolver,
    ipm: Ipm,
    clarabel: Option<ClarabelQp>,
    /// Clarabel with its conditioning on, when the fast settings fail.
    robust: Option<ClarabelQp>,
    /// Interior-point iterations of the last solve.
    pub(crate) last_iterations: u32,
    /// QP solves so far.
    pub(crate) solves: u32,
    /// Solves the Riccati method gave to Clarabel.
    pub(crate) fallbacks: u32,
}

/// What the QP gives back: the step, that its hard rows have no common
/// point (Clarabel's certificate), or that no solver found either.
pub(crate) enum QpOutcome {
    Step(QpStep),
    Infeasible,
    Failed,
}

impl QpModel {
    /// The model of `pb`, with its relevant TVAPF pairs and its config's
    /// solver.
    pub fn for_problem(pb: &Problem) -> Self {
        Self::new(pb.steps(), relevant_pairs(pb), pb.config.qp_solver)
    }

    pub(crate) fn new(n: usize, pairs: Vec<(usize, usize)>, solver: QpSolver) -> Self {
        Self {
            ocp: OcpQp::new(n, &pairs),
            solver,
            ipm: Ipm::new(IpmSettings::default()),
            clarabel: None,
            robust: None,
            last_iterations: 0,
            solves: 0,
            fallbacks: 0,
        }
    }

    /// Fills the model at iterate `t` with proximal weight `mu` and solves,
    /// if `warm`, from the multipliers of the last QP (the previous SQP
    /// iteration's, when its step needed no slack).
    pub(crate) fn solve(
        &mut self,
        pb: &Problem,
        t: &Trajectory,
        rd: &RoadData,
        mu: f64,
        warm: bool,
    ) -> QpOutcome {
        self.ocp.fill(pb, t, rd, mu);
        self.solve_filled(warm)
    }

    /// A failed warm solve is tried again cold, then by Clarabel (fast,
    /// then robust settings).
    fn solve_filled(&mut self, warm: bool) -> QpOutcome {
        self.last_iterations = 0;
        self.solves += 1;
        if self.solver == QpSolver::Riccati {
            let mut r = if warm {
                self.ipm.solve_warm(&self.ocp)
            } else {
                self.ipm.solve(&self.ocp)
            };
            self.last_iterations = self.ipm.iterations;
            if warm && r.is_err() {
                r = self.ipm.solve(&self.ocp);
                self.last_iterations += self.ipm.iterations;
            }
            if let Ok(step) = r {
                return QpOutcome::Step(step);
            }
            self.fallbacks += 1;
        }
        let clarabel = fitted(&mut self.clarabel, &self.ocp, ClarabelQp::new);
        let mut r = clarabel.solve(&self.ocp);
        self.last_iterations += clarabel.last_iterations;
        if matches!(r, Err(SolverStatus::PrimalInfeasible)) {
            // A certificate, not a numerical failure: the robust settings
            // certify it again (out_of_bounds c0085 at 26.2 s: all twelve
            // such QPs, 13–14 more iterations each).
            return QpOutcome::Infeasible;
        }
        if r.is_err() {
            // Rare, and only after both fast solvers failed: Clarabel
            // with its own conditioning.
            let robust = fitted(&mut self.robust, &self.ocp, ClarabelQp::robust);
            r = robust.solve(&self.ocp);
            self.last_iterations += robust.last_iterations;
        }
        match r {
            Ok(step) => QpOutcome::Step(step),
            Err(SolverStatus::PrimalInfeasible) => QpOutcome::Infeasible,
            Err(_) => QpOutcome::Failed,
        }
    }
}

/// The Clarabel model in `slot`, built anew for `qp` unless it fits.
fn fitted<'a>(
    slot: &'a mut Option<ClarabelQp>,
    qp: &OcpQp,
    build: fn(&OcpQp) -> ClarabelQp,
) -> &'a mut ClarabelQp {
    if !slot.as_ref().is_some_and(|m| m.fits(qp)) {
        *slot = Some(build(qp));
    }
    slot.as_mut().expect("just built")
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::ltp::ocp_qp::fixtures::{assert_same_optimum, first_qps, load};
    use crate::ltp::qp_clarabel::ClarabelQp;

    fn model_of(qp: OcpQp, solver: QpSolver) -> QpModel {
        let mut m = QpModel::new(qp.steps(), Vec::new(), solver);
        m.ocp = qp;
        m
    }

    /// With too few iterations allowed the Riccati method gives up, and
    /// the model hands the same QP to Clarabel.
    #[test]
    fn a_failed_riccati_solve_falls_back_to_clarabel() {
        for qp in first_qps(&load("paper_lead_and_oncoming.json"), [0.0, 0.0]) {
            let QpOutcome::Step(reference) =
                model_of(qp.clone(), QpSolver::Clarabel).solve_filled(false)
            else {
                panic!("Clarabel failed");
            };
            let mut m = model_of(qp, QpSolver::Riccati);
            m.ipm.settings.max_iter = 2;
            let QpOutcome::Step(step) = m.solve_filled(false) else {
                panic!("Clarabel solved it, the model did not");
            };
            assert_eq!(m.fallbacks, 1);
            assert_same_optimum(&m.ocp, &step, &reference, 1e-9, 1e-3);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        /// Whatever the iterate, the model (the Riccati method, Clarabel
        /// where it fails) returns the optimum of every QP an accurate
        /// Clarabel solve finds feasible. The tolerances are those of the
        /// fast Clarabel fallback on QPs whose slacks carry most of the
        /// cost; 1000 random iterates over this range came within 1.9e-3.
        /// Its hard rows hold to 1e-3 from the Riccati method and to 2e-3
        /// from the fallback, whose feasibility tolerance (1e-5) is
        /// relative to the unequilibrated data (bounds clipped at 1e4): a
        /// seed of 2026-12-22 (kept) left 1.35e-3 after the Riccati method
        /// ran out of iterations.
        #[test]
        fn the_model_solves_every_feasible_qp(da in -1.0f64..1.0, dw in -0.03f64..0.03) {
            for qp in first_qps(&load("paper_lead_and_oncoming.json"), [da, dw]) {
                let Ok(reference) = ClarabelQp::accurate(&qp).solve(&qp) else {
                    continue;
                };
                let mut m = model_of(qp, QpSolver::Riccati);
                let QpOutcome::Step(step) = m.solve_filled(false) else {
                    panic!("the model failed on a feasible QP");
                };
                let hard_tol = if m.fallbacks == 0 { 1e-3 } else { 2e-3 };
                assert_same_optimum(&m.ocp, &step, &reference, 1e-2, hard_tol);
            }
        }
    }
}
