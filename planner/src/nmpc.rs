//! The NMPC motion controller (Section 5, Eqs. 18–22): the kinematic
//! single-track model (Eq. 19, RK4), N_P = 10 steps of 0.2 s, tracking cost
//! Σ‖e‖²_Q + ‖u‖²_R, input and input-rate bounds strictly inside the LTP's
//! and the vehicle's (Assumption 1), and the terminal error constraint
//! ‖e_N‖² ≤ σ softened by ρσ² — kept exact as a second-order cone.
//!
//! Speed is bounded by the vehicle's maximum, steering by its joints, and a
//! reference governor caps the along-track error the QP sees at 2 m and the
//! reference speed at the vehicle's maximum, so a reference that runs away
//! leaves the problem well conditioned.
//!
//! The error set e ∈ A_e of Eq. (22) is not imposed as a hard constraint:
//! it would make the controller infeasible exactly when tracking is worst.
//! The achieved error is reported instead (`NmpcOutput::error`), so the
//! closed loop's audit can check it against what the LTP's safety argument
//! assumes (Assumption 1).
//!
//! Solved by real-time iteration over Clarabel: one QP per control step,
//! linearised along the previous solution shifted by one step (at the first
//! step, along the reference's feedforward). On failure the shifted remainder
//! of the last feasible input sequence is applied, and the output says so.

use std::time::Instant;

use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Vector2, Vector5};
use serde::{Deserialize, Serialize};
use vehicles::models::{ContinuousModel, KinematicSingleTrack};
use vehicles::KinematicLimits;

use crate::resample::RefSample;
use crate::sparse::FixedPattern;

/// Largest along-track error the QP sees [m] (see the reference governor
/// in `solve_qp`): the terminal penalty ρσ² with σ ≥ ‖e_N‖² is quartic, so
/// an error the car cannot remove would otherwise multiply the weight of
/// every other terminal error.
const ALONG_TRACK_CAP_M: f64 = 2.0;

/// How far inside every bound the QP plans [the bound's unit]: well above
/// its tolerances (`fast_settings`), well below anything the plant feels.
const QP_MARGIN: f64 = 1e-4;

/// Jerk allowed when tracking an emergency (Safe-Stop) braking reference
/// [m/s³].
const EMERGENCY_JERK_MPS3: f64 = 10.0;

/// The NMPC's parameters (Table 2 and the weights the paper leaves open).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NmpcConfig {
    /// T_s,MPC [s].
    pub dt_s: f64,
    /// N_P.
    pub steps: usize,
    /// Q: weights on the errors of [x, y, θ, v, δ].
    pub q: [f64; 5],
    /// R: weights on [a, w_δ].
    pub r: [f64; 2],
    /// ρ: penalty on the terminal slack σ.
    pub rho: f64,
    /// Weight on the rate of a between steps (smoothness).
    pub r_rate: f64,
    /// The NMPC's bounds are this fraction of the vehicle's (Assumption 1:
    /// strictly inside the LTP's).
    pub bound_fraction: f64,
}

impl Default for NmpcConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.2,
            steps: 10,
            q: [4.0, 4.0, 40.0, 1.0, 1.0],
            r: [0.5, 20.0],
            rho: 1.0,
            r_rate: 1.0,
            bound_fraction: 0.95,
        }
    }
}

impl NmpcConfig {
    /// Checks ranges; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.dt_s.is_finite() && self.dt_s > 0.0) {
            return Err(format!("dt_s must be positive, got {}", self.dt_s));
        }
        if !(1..=200).contains(&self.steps) {
            return Err(format!("steps must be in 1..=200, got {}", self.steps));
        }
        let weights = self
            .q
            .iter()
            .chain(&self.r)
            .chain([&self.rho, &self.r_rate]);
        if let Some(w) = weights.into_iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
            return Err(format!("weights q, r, rho and r_rate must be ≥ 0, got {w}"));
        }
        if !(self.bound_fraction > 0.0 && self.bound_fraction <= 1.0) {
            return Err(format!(
                "bound_fraction must be in (0, 1], got {}",
                self.bound_fraction
            ));
        }
        Ok(())
    }
}

/// How a control step went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NmpcStatus {
    Solved,
    /// The QP failed: the shifted remainder of the last feasible inputs.
    Fallback,
}

/// One control step's result.
#[derive(Debug, Clone, Serialize)]
pub struct NmpcOutput {
    /// u = [a, w_δ] to apply now [m/s², rad/s].
    pub input: [f64; 2],
    /// The steering angle at the end of this step, δ₀ + w_δ·T_s [rad]: the
    /// command for a steering-angle actuator.
    pub steer_command_rad: f64,
    pub status: NmpcStatus,
    pub qp_iterations: u32,
    pub time_s: f64,
    /// The current tracking error e = χ − χ_ref (θ wrapped).
    pub error: [f64; 5],
    /// Lateral error in the reference's frame [m].
    pub lateral_error_m: f64,
    /// Predicted states χ_1..χ_N.
    #[serde(skip)]
    pub predicted: Vec<[f64; 5]>,
}

/// The controller, with its warm start.
pub struct Nmpc {
    pub config: NmpcConfig,
    model: KinematicSingleTrack,
    limits: KinematicLimits,
    /// The last solution's inputs (the linearisation of the next step).
    inputs: Vec<[f64; 2]>,
    last_feasible: Option<Vec<[f64; 2]>>,
    /// The hardest braking the current reference asks for, when harder than
    /// the comfort bound [m/s²].
    emergency_decel_mps2: f64,
    /// The solver with the fixed patterns of P and A (built at the first
    /// step; every later step only writes values).
    qp: Option<(DefaultSolver<f64>, FixedPattern, FixedPattern)>,
    /// The same QP with [`robust_settings`], built at the first step the
    /// fast settings fail.
    robust: Option<DefaultSolver<f64>>,
    settings: DefaultSettings<f64>,
}

/// The settings of every step: no equilibration and no iterative
/// refinement, gap 1e-5 and feasibility 1e-6. The QP is well scaled as
/// posed (Ruiz equilibration took 7.1 interior-point iterations a step
/// where it takes 4.6 without), and its refinement passes cost more than
/// the factorisations. On the bench's tracking run (`cargo bench -p
/// planner --bench nmpc`) a step takes 4.0 iterations instead of 7.1 and
/// the worst lateral error is the same as with the accurate settings
/// (0.0235 m, measured before the yaw-rate bound). A step these settings
/// fail is solved again with [`robust_settings`].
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
/// earlier tolerances: for a step the fast settings fail.
fn robust_settings() -> DefaultSettings<f64> {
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

impl Nmpc {
    pub fn new(config: NmpcConfig, wheelbase_m: f64, limits: KinematicLimits) -> Self {
        let n = config.steps;
        Self {
            model: KinematicSingleTrack { wheelbase_m },
            limits,
            inputs: vec![[0.0, 0.0]; n],
            last_feasible: None,
            emergency_decel_mps2: 0.0,
            qp: None,
            robust: None,
            settings: fast_settings(),
            config,
        }
    }

    /// One control step from the measured state `chi` with the reference
    /// `refs` (N + 1 samples from now) and the input applied before.
    pub fn step(&mut self, chi: [f64; 5], refs: &[RefSample], u_prev: [f64; 2]) -> NmpcOutput {
        let start = Instant::now();
        let c = self.config.clone();
        let n = c.steps;
        assert!(refs.len() > n, "the NMPC needs N + 1 reference samples");
        let mut qp_iterations = 0;
        let mut status = NmpcStatus::Solved;
        self.emergency_decel_mps2 = refs.iter().map(|r| r.accel_mps2).fold(0.0, f64::min);
        if self.qp.is_none() {
            // Cold start: linearise along the reference's own feedforward.
            self.inputs = (0..n)
                .map(|j| {
                    [
                        refs[j].accel_mps2,
                        (refs[j + 1].chi[4] - refs[j].chi[4]) / c.dt_s,
                    ]
                })
                .collect();
        }
        let lin = self.rollout(chi, &self.inputs);
        match self.solve_qp(chi, &lin, refs, u_prev) {
            Some((u, its)) => {
                qp_iterations = its;
                self.inputs = u;
            }
            None => status = NmpcStatus::Fallback,
        }
        let applied = if status == NmpcStatus::Solved {
            self.last_feasible = Some(self.inputs.clone());
            self.inputs.clone()
        } else {
            let fallback = self
                .last_feasible
                .clone()
                .unwrap_or_else(|| vec![[0.0, 0.0]; n]);
            self.inputs = fallback.clone();
            fallback
        };
        let u0 = self.clamp_input(applied[0], u_prev, &chi);
        let predicted = self.rollout(chi, &applied)[1..].to_vec();
        // Warm start: shift by one step.
        let mut shifted = applied[1..].to_vec();
        shifted.push(*applied.last().expect("N ≥ 1"));
        self.inputs = shifted;
        if let Some(f) = self.last_feasible.as_mut() {
            if status == NmpcStatus::Fallback && f.len() > 1 {
                f.remove(0);
                let last = *f.last().unwrap();
                f.push(last);
            }
        }
        let r0 = refs[0].chi;
        let mut e = [0, 1, 2, 3, 4].map(|k| chi[k] - r0[k]);
        e[2] = roads::wrap_angle(e[2]);
        let lateral = -(chi[0] - r0[0]) * r0[2].sin() + (chi[1] - r0[1]) * r0[2].cos();
        NmpcOutput {
            input: u0,
            steer_command_rad: chi[4] + u0[1] * c.dt_s,
            status,
            qp_iterations,
            time_s: start.elapsed().as_secs_f64(),
            error: e,
            lateral_error_m: lateral,
            predicted,
        }
    }

    /// Input bounds (95 % of the vehicle's), except that a reference that
    /// brakes harder than the comfort limit (the LTP's Safe-Stop
    /// fallback) is given the deceleration and jerk it asks for.
    fn bounds(&self) -> ([f64; 2], [f64; 2], f64, f64) {
        let f = self.config.bound_fraction;
        let l = &self.limits;
        let comfort = f * l.accel_min_mps2;
        // Emergency only below the vehicle's own comfort limit: LTP plans
        // reach that limit in normal braking.
        let (a_lo, da) = if self.emergency_decel_mps2 < l.accel_min_mps2 - 1e-6 {
            (
                self.emergency_decel_mps2,
                EMERGENCY_JERK_MPS3 * self.config.dt_s,
            )
        } else {
            (comfort, f * l.jerk_max_mps3 * self.config.dt_s)
        };
        (
            [a_lo, -f * l.steer_rate_max_rps],
            [f * l.accel_max_mps2, f * l.steer_rate_max_rps],
            da,
            f * l.steer_max_rad,
        )
    }

    /// The steering angle at which the kinematic yaw rate ν tan δ / L
    /// reaches Table 1's yaw rate at `speed_mps`, capped at `steer_max`
    /// [rad]. The LTP's plans keep to the yaw rate; without this bound the
    /// controller's corrections did not (0.082 rad/s against 0.077
    /// pulling out at 12 m/s, `sweeps/slow_lead.toml` case c0019). Unlike
    /// the other bounds it is not shrunk by `bound_fraction`: the LTP's
    /// plans use all of it, and at 95 % a plan's return to its lane could
    /// not be followed (the ego left the road in three cases of
    /// `oncoming_grid_ranges`).
    fn yaw_limited_steer(&self, speed_mps: f64, steer_max: f64) -> f64 {
        let yaw = self.limits.yaw_rate_max_rps;
        let speed = speed_mps.abs().max(1e-3);
        steer_max.min((yaw * self.model.wheelbase_m / speed).atan())
    }

    /// The applied input always respects the bounds, whatever the QP (or
    /// the fallback) produced: acceleration, jerk, steering rate, and the
    /// steering angle and speed it leads to at the end of the step (the
    /// speed bounds win over the jerk bound when they conflict).
    fn clamp_input(&self, u: [f64; 2], u_prev: [f64; 2], chi: &[f64; 5]) -> [f64; 2] {
        let (lo, hi, da, steer_max) = self.bounds();
        let steer_max = self.yaw_limited_steer(chi[3], steer_max);
        let dt = self.config.dt_s;
        let w_lo = lo[1].max((-steer_max - chi[4]) / dt).min(0.0);
        let w_hi = hi[1].min((steer_max - chi[4]) / dt).max(0.0);
        let a_hi = hi[0].min((self.limits.speed_max_mps - chi[3]) / dt);
        let a_lo = lo[0].max(-chi[3].max(0.0) / dt);
        [
            u[0].clamp(lo[0], hi[0])
                .clamp(u_prev[0] - da, u_prev[0] + da)
                .clamp(a_lo.min(a_hi), a_hi.max(a_lo)),
            u[1].clamp(w_lo, w_hi),
        ]
    }

    fn rollout(&self, chi: [f64; 5], u: &[[f64; 2]]) -> Vec<[f64; 5]> {
        let mut out = Vec::with_capacity(u.len() + 1);
        out.push(chi);
        for uk in u {
            let x = *out.last().unwrap();
            let nx = self
                .model
                .step(&Vector5::from(x), &Vector2::from(*uk), self.config.dt_s);
            out.push([nx[0], nx[1], nx[2], nx[3], nx[4]]);
        }
        out
    }

    /// The QP at linearisation `lin` (states from the shifted inputs);
    /// returns the new input sequence.
    fn solve_qp(
        &mut self,
        chi: [f64; 5],
        lin: &[[f64; 5]],
        refs: &[RefSample],
        u_prev: [f64; 2],
    ) -> Option<(Vec<[f64; 2]>, u32)> {
        let c = &self.config;
        let n = c.steps;
        let dt = c.dt_s;
        let nv = 7 * n + 1;
        let sigma = 7 * n;
        // The QP sees its bounds tightened by more than its tolerances,
        // so a solution at two active bounds (the jerk and the speed
        // limit) stays within both, and the applied input's clamp never
        // has to choose between them.
        let (lo, hi, da, steer_max) = self.bounds();
        let (lo, hi) = (lo.map(|x| x + QP_MARGIN), hi.map(|x| x - QP_MARGIN));
        let (da, steer_max) = (da - QP_MARGIN, steer_max - QP_MARGIN);
        let speed_max = self.limits.speed_max_mps - QP_MARGIN;
        // How far the steering angle can move per step: a steering angle
        // beyond the yaw-rate bound (after the speed rose) is brought back
        // at that rate, not demanded back at once.
        let w_reach = hi[1] * dt;
        // Reference headings unwrapped next to the linearisation, and the
        // along-track error capped (a reference governor): a reference that
        // runs away faster than the car can follow would otherwise make the
        // quartic terminal penalty swamp every other term.
        let reference = |j: usize| {
            let mut r = refs[j].chi;
            r[2] = lin[j][2] + roads::wrap_angle(r[2] - lin[j][2]);
            let (ct, st) = (refs[j].chi[2].cos(), refs[j].chi[2].sin());
            let along = (lin[j][0] - r[0]) * ct + (lin[j][1] - r[1]) * st;
            let excess = along - along.clamp(-ALONG_TRACK_CAP_M, ALONG_TRACK_CAP_M);
            r[0] += excess * ct;
            r[1] += excess * st;
            // A speed the car cannot reach is no reference either.
            r[3] = r[3].clamp(0.0, self.limits.speed_max_mps);
            r
        };
        // P (upper triangle) and q.
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        let mut q = vec![0.0; nv];
        for j in 0..n {
            for k in 0..2 {
                let diag = 2.0 * c.r[k]
                    + if k == 0 {
                        2.0 * c.r_rate * (1.0 + (j + 1 < n) as u8 as f64)
                    } else {
                        0.0
                    };
                pi.push(iu(j, k));
                pj.push(iu(j, k));
                pv.push(diag);
            }
            if j + 1 < n {
                pi.push(iu(j, 0));
                pj.push(iu(j + 1, 0));
                pv.push(-2.0 * c.r_rate);
            }
            if j == 0 {
                q[iu(0, 0)] -= 2.0 * c.r_rate * u_prev[0];
            }
            // e_j for j = 1..N−1 in the sum (e_0 is fixed by χ_0).
            if j >= 1 {
                let r = reference(j);
                for k in 0..5 {
                    pi.push(ix(j, k));
                    pj.push(ix(j, k));
                    pv.push(2.0 * c.q[k]);
                    q[ix(j, k)] = -2.0 * c.q[k] * r[k];
                }
            }
        }
        // χ_N only through the terminal cone; keep its diagonal in P.
        for k in 0..5 {
            pi.push(ix(n, k));
            pj.push(ix(n, k));
            pv.push(1e-9);
        }
        pi.push(sigma);
        pj.push(sigma);
        pv.push(2.0 * c.rho);

        let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::new();
        let mut row = 0;
        let mut push = |r: usize, col: usize, v: f64| {
            ai.push(r);
            aj.push(col);
            av.push(v);
        };
        // Dynamics: χ_{j+1} − A χ_j − B u_j = g(χ̄, ū) − A χ̄ − B ū.
        for (j, (xl, ul)) in lin.iter().zip(&self.inputs).enumerate().take(n) {
            let xb = Vector5::from(*xl);
            let ub = Vector2::from(*ul);
            let d = self.model.discretise(&xb, &ub, dt);
            let rhs = d.next - d.a * xb - d.b * ub;
            for r in 0..5 {
                push(row + r, ix(j + 1, r), 1.0);
                // Dense blocks: the pattern must not depend on values.
                if j >= 1 {
                    for k in 0..5 {
                        push(row + r, ix(j, k), -d.a[(r, k)]);
                    }
                }
                for k in 0..2 {
                    push(row + r, iu(j, k), -d.b[(r, k)]);
                }
                let known = if j == 0 {
                    (d.a * Vector5::from(chi))[r]
                } else {
                    0.0
                };
                b.push(rhs[r] + known);
            }
            row += 5;
        }
        let n_eq = row;
        for j in 0..n {
            for k in 0..2 {
                push(row, iu(j, k), 1.0);
                b.push(hi[k]);
                push(row + 1, iu(j, k), -1.0);
                b.push(-lo[k]);
                row += 2;
            }
            // Jerk bound on a.
            push(row, iu(j, 0), 1.0);
            push(row + 1, iu(j, 0), -1.0);
            if j >= 1 {
                push(row, iu(j - 1, 0), -1.0);
                push(row + 1, iu(j - 1, 0), 1.0);
                b.push(da);
                b.push(da);
            } else {
                b.push(da + u_prev[0]);
                b.push(da - u_prev[0]);
            }
            row += 2;
            // Steering angle (within the yaw-rate bound at the
            // linearisation's speed) and speed bounds on χ_{j+1}.
            let steer = self
                .yaw_limited_steer(lin[j + 1][3], steer_max)
                .max(chi[4].abs() - w_reach * (j + 1) as f64);
            push(row, ix(j + 1, 4), 1.0);
            b.push(steer);
            push(row + 1, ix(j + 1, 4), -1.0);
            b.push(steer);
            push(row + 2, ix(j + 1, 3), -1.0);
            b.push(0.0);
            push(row + 3, ix(j + 1, 3), 1.0);
            b.push(speed_max);
            row += 4;
        }
        // σ ≥ 0.
        push(row, sigma, -1.0);
        b.push(0.0);
        row += 1;
        let n_nonneg = row - n_eq;
        // Terminal cone: ‖(2 e_N, σ − 1)‖ ≤ σ + 1  ⇔  ‖e_N‖² ≤ σ.
        let rn = reference(n);
        push(row, sigma, -1.0);
        b.push(1.0);
        push(row + 1, sigma, -1.0);
        b.push(-1.0);
        for (k, r) in rn.iter().enumerate() {
            push(row + 2 + k, ix(n, k), -2.0);
            b.push(-2.0 * r);
        }
        row += 7;
        let cones = [
            SupportedConeT::ZeroConeT(n_eq),
            SupportedConeT::NonnegativeConeT(n_nonneg),
            SupportedConeT::SecondOrderConeT(7),
        ];
        // The same entries in the same order every step: write the values
        // into the fixed patterns and keep the symbolic factorisation.
        let updated = match self.qp.as_mut() {
            Some((solver, p, a)) => {
                p.values.copy_from_slice(&pv);
                a.values.copy_from_slice(&av);
                p.scatter();
                a.scatter();
                update(solver, p, a, &q, &b)
            }
            None => false,
        };
        if !updated {
            let entries = |i: &[usize], j: &[usize]| {
                i.iter().copied().zip(j.iter().copied()).collect::<Vec<_>>()
            };
            let mut p = FixedPattern::new(nv, nv, &entries(&pi, &pj));
            let mut a = FixedPattern::new(row, nv, &entries(&ai, &aj));
            p.values.copy_from_slice(&pv);
            a.values.copy_from_slice(&av);
            p.scatter();
            a.scatter();
            let solver =
                DefaultSolver::new(&p.csc, &q, &a.csc, &b, &cones, self.settings.clone()).ok()?;
            self.qp = Some((solver, p, a));
        }
        let (solver, p, a) = self.qp.as_mut().expect("solver");
        solver.solve();
        let inputs = |x: &[f64]| (0..n).map(|j| [x[iu(j, 0)], x[iu(j, 1)]]).collect();
        if solved(solver.solution.status) {
            return Some((inputs(&solver.solution.x), solver.info.iterations));
        }
        let fast_iterations = solver.info.iterations;
        let updated = self
            .robust
            .as_mut()
            .is_some_and(|r| update(r, p, a, &q, &b));
        if !updated {
            self.robust =
                Some(DefaultSolver::new(&p.csc, &q, &a.csc, &b, &cones, robust_settings()).ok()?);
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

/// Writes a step's values into `solver`, whose patterns they share.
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
