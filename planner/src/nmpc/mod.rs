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
//! Solved by real-time iteration: one QP per control step, linearised along
//! the previous solution shifted by one step (at the first step, along the
//! reference's feedforward). The QP is condensed into its inputs
//! (`condensed.rs`) and solved by a dense interior point method with the
//! cone (`cone_ipm.rs`); a QP that method does not solve goes to Clarabel
//! in its stage-wise form (`stagewise.rs`). On failure of both the shifted
//! remainder of the last feasible input sequence is applied, and the
//! output says so.

use std::time::Instant;

mod condensed;
mod cone_ipm;
mod stagewise;

use nalgebra::{Matrix5, SMatrix, Vector2, Vector5};
use serde::{Deserialize, Serialize};
use vehicles::models::{ContinuousModel, KinematicSingleTrack};
use vehicles::KinematicLimits;

use crate::resample::RefSample;
use condensed::{condense, Sensitivities, MAX_CONDENSED_STEPS};
use cone_ipm::{ConeIpm, ConeQp, IpmSettings, Iterate};
use stagewise::StagewiseSolver;

/// Largest along-track error the QP sees [m] (see the reference governor
/// in `solve_qp`): the terminal penalty ρσ² with σ ≥ ‖e_N‖² is quartic, so
/// an error the car cannot remove would otherwise multiply the weight of
/// every other terminal error.
const ALONG_TRACK_CAP_M: f64 = 2.0;

/// How far inside every bound the QP plans [the bound's unit]: well above
/// its tolerances (`dense_settings`, Clarabel's), well below anything the plant feels.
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
    /// The dense method did not solve this step's QP, and Clarabel took it.
    pub handed_to_clarabel: bool,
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
    /// Whether a step ran before (else the linearisation is the
    /// reference's feedforward).
    warm: bool,
    /// The condensed QP, its sensitivities and the dense method, with
    /// their buffers.
    dense: ConeQp,
    sensitivities: Sensitivities,
    ipm: ConeIpm,
    /// The last solution shifted by one step: the next QP's start, and
    /// how often that start failed.
    warm_iterate: Option<Iterate>,
    warm_failures: u64,
    /// Clarabel, for the QPs the dense method does not solve.
    stagewise: StagewiseSolver,
    /// How many QPs went to Clarabel.
    handed_over: u64,
    /// Every QP to Clarabel (the bench's comparison).
    clarabel_only: bool,
}

/// The dense method's tolerances: tighter than Clarabel's fast settings
/// (gap 1e-5, feasibility 1e-6), which its Mehrotra steps reach in one or
/// two more iterations.
fn dense_settings() -> IpmSettings {
    IpmSettings {
        max_iter: 30,
        tol_feas: 1e-7,
        tol_gap_abs: 1e-4,
        tol_gap_rel: 1e-5,
        step_fraction: 0.99,
    }
}

/// The NMPC's QP at one linearisation, shared by its two forms
/// (`condensed.rs`, `stagewise.rs`): the dynamics χ_{j+1} = A_j χ_j +
/// B_j u_j + c_j from χ₀, the governed references, the weights and the
/// bounds, already tightened by [`QP_MARGIN`].
#[derive(Debug, Clone)]
pub(crate) struct LinearisedQp {
    pub(crate) steps: usize,
    pub(crate) chi0: Vector5<f64>,
    pub(crate) a: Vec<Matrix5<f64>>,
    pub(crate) b: Vec<SMatrix<f64, 5, 2>>,
    pub(crate) c: Vec<Vector5<f64>>,
    /// r_0..r_N.
    pub(crate) refs: Vec<[f64; 5]>,
    pub(crate) weights: NmpcConfig,
    /// Bounds on [a, w_δ] [m/s², rad/s].
    pub(crate) u_lo: [f64; 2],
    pub(crate) u_hi: [f64; 2],
    /// Largest change of a from one step to the next [m/s²].
    pub(crate) jerk_step_mps2: f64,
    /// |δ| bound on χ_{j+1}, j = 0..N−1 [rad].
    pub(crate) steer_max_rad: Vec<f64>,
    pub(crate) speed_max_mps: f64,
    /// The acceleration applied before this step [m/s²].
    pub(crate) a_prev_mps2: f64,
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
            warm: false,
            dense: ConeQp::default(),
            sensitivities: Sensitivities::default(),
            ipm: ConeIpm::new(dense_settings()),
            warm_iterate: None,
            warm_failures: 0,
            stagewise: StagewiseSolver::default(),
            handed_over: 0,
            clarabel_only: false,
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
        if !self.warm {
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
        self.warm = true;
        let handed_before = self.handed_over;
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
            handed_to_clarabel: self.handed_over > handed_before,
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

    /// The QP at linearisation `lin` (states from the shifted inputs):
    /// the dense method on its condensed form, and Clarabel on its
    /// stage-wise form if that fails. Returns the new input sequence.
    fn solve_qp(
        &mut self,
        chi: [f64; 5],
        lin: &[[f64; 5]],
        refs: &[RefSample],
        u_prev: [f64; 2],
    ) -> Option<(Vec<[f64; 2]>, u32)> {
        let qp = self.linearise(chi, lin, refs, u_prev);
        if qp.steps <= MAX_CONDENSED_STEPS && !self.clarabel_only {
            condense(&qp, &mut self.sensitivities, &mut self.dense);
            // From the last solution shifted; from the cold start if
            // that fails (a new plan, a jump in the state).
            let warm = self.warm_iterate.take();
            let mut solved = self.ipm.solve_from(&self.dense, warm.as_ref());
            if solved.is_err() && warm.is_some() {
                let spent = self.ipm.iterations;
                self.warm_failures += 1;
                solved = self.ipm.solve(&self.dense).map(|its| its + spent);
            }
            let mut next = warm.unwrap_or_default();
            if let Ok(its) = solved {
                let (z, s, lam) = self.ipm.iterate();
                condensed::shifted(z, s, lam, qp.steps, &mut next);
                self.warm_iterate = Some(next);
                return Some((condensed::inputs(&self.ipm.z, qp.steps), its));
            }
        }
        self.handed_over += u64::from(!self.clarabel_only);
        self.stagewise.solve(&qp)
    }

    /// The same controller with every QP solved by Clarabel in its
    /// stage-wise form, as before the dense method: for comparisons.
    pub fn clarabel_only(mut self) -> Self {
        self.clarabel_only = true;
        self
    }

    /// How many QPs the dense method handed to Clarabel since `new`.
    pub fn qps_handed_to_clarabel(&self) -> u64 {
        self.handed_over
    }

    /// The QP's data at linearisation `lin`: the model's blocks there, the
    /// governed references, and the bounds tightened by [`QP_MARGIN`].
    pub(crate) fn linearise(
        &self,
        chi: [f64; 5],
        lin: &[[f64; 5]],
        refs: &[RefSample],
        u_prev: [f64; 2],
    ) -> LinearisedQp {
        let c = &self.config;
        let n = c.steps;
        let dt = c.dt_s;
        // The QP sees its bounds tightened by more than its tolerances,
        // so a solution at two active bounds (the jerk and the speed
        // limit) stays within both, and the applied input's clamp never
        // has to choose between them.
        let (lo, hi, da, steer_max) = self.bounds();
        let (lo, hi) = (lo.map(|x| x + QP_MARGIN), hi.map(|x| x - QP_MARGIN));
        let (da, steer_max) = (da - QP_MARGIN, steer_max - QP_MARGIN);
        // How far the steering angle can move per step: a steering angle
        // beyond the yaw-rate bound (after the speed rose) is brought back
        // at that rate, not demanded back at once.
        let w_reach = hi[1] * dt;
        let (mut a, mut b, mut cs) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for (xl, ul) in lin.iter().zip(&self.inputs).take(n) {
            let xb = Vector5::from(*xl);
            let ub = Vector2::from(*ul);
            let d = self.model.discretise(&xb, &ub, dt);
            cs.push(d.next - d.a * xb - d.b * ub);
            a.push(d.a);
            b.push(d.b);
        }
        let steer = (0..n)
            .map(|j| {
                // Within the yaw-rate bound at the linearisation's speed.
                self.yaw_limited_steer(lin[j + 1][3], steer_max)
                    .max(chi[4].abs() - w_reach * (j + 1) as f64)
            })
            .collect();
        LinearisedQp {
            steps: n,
            chi0: Vector5::from(chi),
            a,
            b,
            c: cs,
            refs: (0..=n)
                .map(|j| governed_reference(&refs[j], &lin[j], &self.limits))
                .collect(),
            weights: c.clone(),
            u_lo: lo,
            u_hi: hi,
            jerk_step_mps2: da,
            steer_max_rad: steer,
            speed_max_mps: self.limits.speed_max_mps - QP_MARGIN,
            a_prev_mps2: u_prev[0],
        }
    }
}

/// The reference the QP sees at a sample: its heading unwrapped next to
/// the linearisation's, and the along-track error capped (a reference
/// governor): a reference that runs away faster than the car can follow
/// would otherwise make the quartic terminal penalty swamp every other
/// term. A speed the car cannot reach is no reference either.
fn governed_reference(sample: &RefSample, lin: &[f64; 5], limits: &KinematicLimits) -> [f64; 5] {
    let mut r = sample.chi;
    r[2] = lin[2] + roads::wrap_angle(r[2] - lin[2]);
    let (ct, st) = (sample.chi[2].cos(), sample.chi[2].sin());
    let along = (lin[0] - r[0]) * ct + (lin[1] - r[1]) * st;
    let excess = along - along.clamp(-ALONG_TRACK_CAP_M, ALONG_TRACK_CAP_M);
    r[0] += excess * ct;
    r[1] += excess * st;
    r[3] = r[3].clamp(0.0, limits.speed_max_mps);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltp::{EgoInput, Ltp};
    use crate::reachable::Direction;
    use crate::resample::ReferenceTrack;
    use crate::tvapf::Actor;
    use crate::PlannerConfig;
    use roads::Road;

    const L: f64 = 2.7;

    fn overtaking_track(road: &Road) -> ReferenceTrack {
        let lead = Actor::new("L1", 160.0, -2.0, 3.0, Direction::Same);
        let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
        let ego = EgoInput::new([100.0, -2.0, 0.0, 12.0]);
        let plan = ltp.plan(road, &ego, &[lead], 0.0).unwrap();
        let mut track = ReferenceTrack::new(-4.0);
        track.push(plan);
        track
    }

    /// What the comparisons found.
    #[derive(Default, Debug)]
    struct Tally {
        /// QPs the dense method solved cold and from the controller's
        /// warm start (the previous solution shifted).
        cold: usize,
        warm: usize,
        both_failed: usize,
        handed_over: usize,
        worst_input_diff: f64,
        most_cold_iterations: u32,
        most_warm_iterations: u32,
        warm_failures: u64,
        /// Steps whose output says Clarabel took the QP, and that count
        /// before the current run.
        controller_handovers: u64,
        handovers_before: u64,
        /// QPs checked against Clarabel on the condensed form.
        condensed_references: usize,
    }

    /// The condensed objective of inputs `u`, with σ = ‖e_N‖².
    fn objective(dense: &ConeQp, u: &[[f64; 2]]) -> f64 {
        let n = dense.n;
        let mut z: Vec<f64> = u.iter().flatten().copied().collect();
        z.push(0.0);
        let e2: f64 = (2..7)
            .map(|r| {
                let g = &dense.cone_g[r * n..(r + 1) * n];
                let e = (dense.cone_h[r] - g.iter().zip(&z).map(|(a, b)| a * b).sum::<f64>()) / 2.0;
                e * e
            })
            .sum();
        z[n - 1] = e2;
        dense.objective(&z)
    }

    /// A dense solution `z` against Clarabel's inputs `u_ref`: feasible,
    /// and within twice the dense method's gap of Clarabel's objective.
    /// The objective is strongly convex (H ⪰ 2R ⪰ I in the inputs), so
    /// two solutions within `tol` of the optimum are within 2√(2·tol) of
    /// each other: the inputs must be that close (and 1e-2 at least).
    /// Returns the input difference.
    fn check(dense: &ConeQp, z: &[f64], u_ref: &[[f64; 2]], what: &str) -> f64 {
        let u = condensed::inputs(z, u_ref.len());
        let diff = u
            .iter()
            .zip(u_ref)
            .flat_map(|(a, b)| [(a[0] - b[0]).abs(), (a[1] - b[1]).abs()])
            .fold(0.0, f64::max);
        let (jd, jc) = (objective(dense, &u), objective(dense, u_ref));
        let s = dense_settings();
        let tol = 2.0 * (s.tol_gap_abs + s.tol_gap_rel * jc.abs());
        let near = (2.0 * (2.0 * tol).sqrt()).max(1e-2);
        assert!(
            jd <= jc + tol && diff < near,
            "{what}: objective {jd} against Clarabel's {jc}, inputs {diff} apart"
        );
        assert!(dense.violation(z) < 1e-6, "{what}: infeasible");
        diff
    }

    /// Every QP of a closed-loop run from `chi0` (perturbed off the plan),
    /// solved by Clarabel at tight tolerances, by the dense method cold,
    /// and by the controller itself (warm): both fail, or the dense
    /// method hands the QP over, or [`check`] holds.
    fn compare_along(
        road: &Road,
        track: &ReferenceTrack,
        (t0, chi0): (f64, [f64; 5]),
        steps: usize,
        tally: &mut Tally,
    ) {
        let config = NmpcConfig::default();
        let mut nmpc = Nmpc::new(config.clone(), L, KinematicLimits::paper());
        let mut chi = chi0;
        let mut u_prev = [0.0, 0.0];
        for k in 0..steps {
            let t = t0 + k as f64 * config.dt_s;
            let refs = track
                .horizon(road, L, t, config.dt_s, config.steps + 1)
                .unwrap();
            let what = format!("step {k} from {chi0:?}");
            let reference = nmpc.warm.then(|| {
                let lin = nmpc.rollout(chi, &nmpc.inputs);
                let qp = nmpc.linearise(chi, &lin, &refs, u_prev);
                let mut dense = ConeQp::default();
                condense(&qp, &mut Sensitivities::default(), &mut dense);
                let mut ipm = ConeIpm::new(dense_settings());
                // Clarabel on the stage-wise form checks the condensing
                // too; where it stalls, Clarabel on the condensed form.
                let u_ref = stagewise::solve_accurately(&qp).or_else(|| {
                    tally.condensed_references += 1;
                    cone_ipm::clarabel_reference(&dense).map(|z| condensed::inputs(&z, qp.steps))
                });
                match (ipm.solve(&dense), &u_ref) {
                    (Ok(its), Some(u)) => {
                        let diff = check(&dense, &ipm.z, u, &format!("{what}, cold"));
                        tally.cold += 1;
                        tally.worst_input_diff = tally.worst_input_diff.max(diff);
                        tally.most_cold_iterations = tally.most_cold_iterations.max(its);
                    }
                    (Err(_), None) => tally.both_failed += 1,
                    (Err(_), Some(_)) => tally.handed_over += 1,
                    (Ok(_), None) => panic!(
                        "{what}: Clarabel fails a QP the dense method solved (violation {})",
                        dense.violation(&ipm.z)
                    ),
                }
                u_ref
            });
            let out = nmpc.step(chi, &refs, u_prev);
            tally.controller_handovers += u64::from(out.handed_to_clarabel);
            if let Some(reference) = reference {
                if !out.handed_to_clarabel && out.status == NmpcStatus::Solved {
                    let u_ref = reference.unwrap_or_else(|| {
                        panic!("{what}: Clarabel fails a QP the controller solved")
                    });
                    let diff = check(&nmpc.dense, &nmpc.ipm.z, &u_ref, &format!("{what}, warm"));
                    tally.warm += 1;
                    tally.worst_input_diff = tally.worst_input_diff.max(diff);
                    tally.most_warm_iterations = tally.most_warm_iterations.max(out.qp_iterations);
                }
            }
            let nx = nmpc
                .model
                .step(&Vector5::from(chi), &Vector2::from(out.input), config.dt_s);
            chi = [nx[0], nx[1], nx[2], nx[3], nx[4]];
            u_prev = out.input;
        }
        tally.warm_failures += nmpc.warm_failures;
        assert_eq!(
            tally.controller_handovers,
            tally.handovers_before + nmpc.qps_handed_to_clarabel()
        );
        tally.handovers_before = tally.controller_handovers;
    }

    #[test]
    fn the_condensed_qp_has_clarabel_s_solution() {
        let road = Road::paper();
        let track = overtaking_track(&road);
        let on_plan = track.sample(&road, L, 0.0).unwrap().chi;
        let mut tally = Tally::default();
        // On the plan, 1.5 m to either side, turned, slower and faster:
        // steering, speed and jerk bounds become active on the way back.
        // At 14 m/s the car starts above its 12.5 m/s limit, and the
        // first QPs have no feasible point.
        for (dy, dtheta, dv) in [
            (0.0, 0.0, 0.0),
            (1.5, 0.1, 0.0),
            (-1.5, -0.15, 2.0),
            (0.5, 0.0, -4.0),
        ] {
            let mut chi = on_plan;
            chi[1] += dy;
            chi[2] += dtheta;
            chi[3] += dv;
            compare_along(&road, &track, (0.0, chi), 150, &mut tally);
        }
        eprintln!("{tally:?}");
        // Above the speed limit the controller's own solves also go to
        // Clarabel, and its outputs say so.
        assert!(
            tally.cold > 500
                && tally.warm > 500
                && tally.both_failed > 0
                && tally.controller_handovers > 0,
            "{tally:?}"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// From any state near the overtaking plan (off to either side,
        /// turned, slower, steering), at any time of it, every QP of the
        /// next 3 s is solved as Clarabel solves it, or handed over.
        #[test]
        fn from_any_state_near_the_plan_the_dense_solution_is_clarabel_s(
            t0 in 0.0f64..25.0,
            dy in -2.0f64..2.0,
            dtheta in -0.2f64..0.2,
            dv in -6.0f64..0.4,
            steer in -0.2f64..0.2,
        ) {
            let road = Road::paper();
            let track = overtaking_track(&road);
            let mut chi = track.sample(&road, L, t0).unwrap().chi;
            chi[1] += dy;
            chi[2] += dtheta;
            chi[3] = (chi[3] + dv).max(0.0);
            chi[4] = steer;
            let mut tally = Tally::default();
            compare_along(&road, &track, (t0, chi), 15, &mut tally);
            proptest::prop_assert!(tally.cold + tally.both_failed + tally.handed_over == 14);
        }
    }
}
