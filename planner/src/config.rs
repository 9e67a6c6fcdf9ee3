//! Every parameter the paper leaves open (DESIGN.md §3), with its default
//! and the reason for it. One serde struct: a planning instance or a
//! scenario overrides any subset of it by name.

use serde::{Deserialize, Serialize};

use crate::phantoms::PhantomConfig;

/// Which solver solves the LTP's QP subproblems (`ltp::qp`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpSolver {
    /// The Riccati interior point method, with Clarabel as its fallback.
    #[default]
    Riccati,
    /// Clarabel on the whole sparse QP.
    Clarabel,
}

/// The LTP's configuration. Units are SI; angles in radians.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// LTP sample time T_s,L [s] (Table 2: 0.5 s).
    pub dt_s: f64,
    /// Horizon N_L in steps (Table 2: 35 s / 0.5 s = 70).
    pub steps: usize,

    /// Desired speed v_des [m/s] (Section 6: 12 m/s).
    pub desired_speed_mps: f64,
    /// Weight K_v of the speed cost W_v, Eq. (2) [1/(m/s)²].
    pub k_v: f64,
    /// Weight K_b of the road-boundary field W_b, Eq. (4).
    pub k_b: f64,
    /// Weight K_l of the keep-right field W_l, Eq. (5); `None` derives it
    /// from K_b and η so that the static field's minimum lies at the
    /// right lane's centre (see [`crate::apf::lane_centring_k_l`]).
    pub k_l: Option<f64>,
    /// Weight K_c of the comfort term W_c.
    pub k_c: f64,
    /// Weight K_o of the TVAPF term O, Eq. (14).
    pub k_o: f64,
    /// η of Eq. (3), applied to distances normalised by half a lane
    /// width (DESIGN.md §6: in metres it makes lane centring impossible).
    pub eta: f64,
    /// Steepness of the keep-right sigmoid, Eq. (5), per metre of h_c (the
    /// paper's is 1).
    pub keep_right_steepness_per_m: f64,
    /// Comfort lateral acceleration a_l,max [m/s²]: bounds v·|ω| in W_v and
    /// v²|κ| of the road in the reference speed.
    pub lateral_accel_max_mps2: f64,
    /// A hard bound on the plan's lateral acceleration |ν·ω| [m/s²]
    /// (`None`: none, the paper's, where Table 1's yaw rate keeps it below
    /// a_l,max at its speeds). With a vehicle whose yaw-rate bound allows
    /// sharp swerves at speed, the soft W_v alone lets the plan ask more
    /// than the tyres give (10 m/s² at 23 m/s, CommonRoad's ZAM_Over-1_1
    /// moved), and the motion controller falls behind.
    pub lateral_accel_bound_mps2: Option<f64>,
    /// Weights inside W_c: on (lateral acceleration / a_l,max)², on
    /// (ω / ω_max)², on (α / a_max)² and on the rates (Δα / (j_max T_s))², (Δω / (ω̇_max
    /// T_s))².
    pub comfort_lateral: f64,
    pub comfort_yaw_rate: f64,
    pub comfort_accel: f64,
    pub comfort_jerk: f64,
    pub comfort_yaw_accel: f64,

    /// Exponent c of Eq. (7) (even); 8 makes the zone nearly rectangular.
    pub c: u32,
    /// Longitudinal clearance σ_s kept beyond both vehicles' lengths [m].
    pub sigma_s_m: f64,
    /// Lateral clearance σ_d kept beyond the ego's half width and the
    /// actor's lane (l_W) [m]; it also covers the ego's yaw.
    pub sigma_d_m: f64,
    /// ε_o of the hard constraint O(j) ≤ ε_o, Eq. (15).
    pub epsilon_o: f64,
    /// The motion controller's tracking error set A_e (Assumption 1),
    /// longitudinal and lateral [m]: the constraint's superellipse passes
    /// through the corners of the zone's rectangle widened by these, so an
    /// ego that tracks its plan within A_e stays out of the rectangle (the
    /// audit's zone) even where the plan grazes a corner.
    pub tracking_margin_s_m: f64,
    pub tracking_margin_d_m: f64,

    /// Scale of ω's rate in the comfort term, and the rate the hypotheses'
    /// guide policy keeps to (the paper gives no bound; DESIGN.md §6; it is
    /// a cost, not a constraint, since the NMPC's steering-rate limit
    /// allows far more) [rad/s²].
    pub yaw_accel_max_rps2: f64,
    /// Margin between the ego's side and the road edge kept as a hard
    /// bound on d [m].
    pub road_edge_margin_m: f64,

    /// Safe-Stop, Eq. (16): reaction time τ [s], jerk build-up j_max
    /// [m/s³] and deceleration α_min [m/s², negative] of the braking
    /// manoeuvre, and the terminal speed bound ν_ter [m/s].
    pub stop_reaction_s: f64,
    pub stop_jerk_mps3: f64,
    pub stop_decel_mps2: f64,
    pub terminal_speed_max_mps: f64,
    /// Tolerances ε_d [m] and ε_ψ [rad] of the terminal set, Eq. (17).
    pub terminal_d_tol_m: f64,
    pub terminal_psi_tol_rad: f64,

    /// No-V2X envelope: the actor's speed stays within this much of the
    /// measured speed [m/s] (DESIGN.md §6: the most critical parameter).
    pub envelope_speed_dev_mps: f64,
    /// Slack on every speed band, no-V2X and V2X, both sides [m/s]: what a
    /// measured speed and a real vehicle's speed control wander by (the
    /// audit holds actors to their band within 0.15 m/s).
    pub band_margin_mps: f64,
    /// Commit each actor's sets (committed.rs): its band only shrinks, so
    /// successive sets nest; false re-centres every instance's envelope on
    /// the measured speed (the paper's literal reading).
    pub commit_sets: bool,
    /// How much of the horizon the plan is held to every actor's worst
    /// case [s]: at least the time to the next instance (the LTP period).
    /// Beyond it a same-direction actor's rear is where it could be had it
    /// kept its speed until this long before and then braked at its worst,
    /// and the plan must be stoppable behind the worst case where the
    /// window ends (`safe_stop.rs`, README "What is guaranteed"). The
    /// horizon or more: the paper's reading, the worst case throughout.
    pub worst_case_window_s: f64,
    /// V2X: speed uncertainty of a received intent at age 0 [m/s], and its
    /// growth with the message's age and the prediction time [m/s per s].
    pub v2x_speed_sigma_mps: f64,
    pub v2x_sigma_growth_mps_per_s: f64,

    /// SQP: iteration limit, step tolerance (scaled ∞-norm), relative
    /// merit gain below which an accepted step ends the solve, constraint
    /// tolerance for "feasible" [m-equivalent], and the L1 penalty on the
    /// slacks of the elastic constraints.
    pub sqp_max_iter: usize,
    /// SQP: a solve whose QPs needed their slacks this many iterations in
    /// a row without cutting them by a quarter is given up as infeasible
    /// (0: never given up early).
    pub sqp_relaxed_streak: usize,
    /// Leave out the overtake hypotheses when no plan can get past the
    /// lead: a gate across the road that the zones close at every step
    /// (`ltp/pass_gate.rs`, a proof, not a heuristic). False solves them
    /// anyway (the exhaustive mode always does).
    pub skip_closed_passes: bool,
    /// Inside an oncoming actor's zone, give the QP the zone's tangent
    /// plane straight across (back to the ego's own side) where that way
    /// out is shorter than the radial one (`ltp/constraints.rs`,
    /// `zone_row`). False keeps the radial plane, the plain linearisation.
    pub oncoming_side_planes: bool,
    /// Before an instance falls back, solve the rescue hypotheses
    /// (`ltp/rescue.rs`: the in-lane stop with more patience, a slower
    /// pass). False falls back as soon as every hypothesis is infeasible.
    pub rescue: bool,
    pub sqp_step_tol: f64,
    pub sqp_gain_tol: f64,
    pub feasibility_tol: f64,
    pub slack_penalty: f64,
    /// The QP solver inside the SQP: `riccati` (the structure-exploiting
    /// interior point method, falling back to Clarabel when it fails) or
    /// `clarabel` (Clarabel alone, the reference).
    pub qp_solver: QpSolver,
    /// Solve the hypotheses on this many threads.
    pub threads: usize,
    /// Phantom actors where the ego's view ends (`phantoms.rs`); on by
    /// default, `enabled = false` reproduces the paper literally.
    pub phantoms: PhantomConfig,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.5,
            steps: 70,
            desired_speed_mps: 12.0,
            k_v: 1.0,
            k_b: 2.0,
            k_l: None,
            k_c: 1.0,
            k_o: 20.0,
            eta: 1.2,
            keep_right_steepness_per_m: 1.0,
            lateral_accel_max_mps2: 1.0,
            lateral_accel_bound_mps2: None,
            comfort_lateral: 1.0,
            comfort_yaw_rate: 0.05,
            comfort_accel: 0.2,
            comfort_jerk: 0.5,
            comfort_yaw_accel: 0.5,
            c: 8,
            sigma_s_m: 3.0,
            sigma_d_m: 0.4,
            epsilon_o: 0.01,
            tracking_margin_s_m: 0.5,
            tracking_margin_d_m: 0.15,
            yaw_accel_max_rps2: 0.08,
            road_edge_margin_m: 0.1,
            stop_reaction_s: 0.5,
            stop_jerk_mps3: 10.0,
            stop_decel_mps2: -4.0,
            terminal_speed_max_mps: 12.5,
            terminal_d_tol_m: 0.3,
            terminal_psi_tol_rad: 0.05,
            envelope_speed_dev_mps: 3.0,
            commit_sets: true,
            worst_case_window_s: 5.0,
            band_margin_mps: 0.2,
            v2x_speed_sigma_mps: 0.3,
            v2x_sigma_growth_mps_per_s: 0.05,
            sqp_max_iter: 25,
            sqp_relaxed_streak: 4,
            skip_closed_passes: true,
            rescue: true,
            oncoming_side_planes: true,
            sqp_step_tol: 5e-3,
            sqp_gain_tol: 1e-3,
            feasibility_tol: 1e-3,
            slack_penalty: 1e4,
            qp_solver: Default::default(),
            threads: 2,
            phantoms: PhantomConfig::default(),
        }
    }
}

/// The longest LTP step [s] (the paper's is 0.5 s).
pub const MAX_DT_S: f64 = 2.0;

impl PlannerConfig {
    /// Checks ranges; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(a) = self.lateral_accel_bound_mps2 {
            if !(a.is_finite() && a > 0.0) {
                return Err(format!(
                    "lateral_accel_bound_mps2: must be positive, got {a}"
                ));
            }
        }
        let positive = [
            ("dt_s", self.dt_s),
            ("desired_speed_mps", self.desired_speed_mps),
            ("eta", self.eta),
            (
                "keep_right_steepness_per_m",
                self.keep_right_steepness_per_m,
            ),
            ("lateral_accel_max_mps2", self.lateral_accel_max_mps2),
            ("epsilon_o", self.epsilon_o),
            ("yaw_accel_max_rps2", self.yaw_accel_max_rps2),
            ("stop_jerk_mps3", self.stop_jerk_mps3),
            ("terminal_speed_max_mps", self.terminal_speed_max_mps),
            ("terminal_d_tol_m", self.terminal_d_tol_m),
            ("terminal_psi_tol_rad", self.terminal_psi_tol_rad),
            ("sqp_step_tol", self.sqp_step_tol),
            ("sqp_gain_tol", self.sqp_gain_tol),
            ("feasibility_tol", self.feasibility_tol),
            ("slack_penalty", self.slack_penalty),
            ("worst_case_window_s", self.worst_case_window_s),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive, got {v}"));
            }
        }
        // The point-mass model is discretised per step (Eq. 12); a step of
        // seconds is no model of a car, and a huge one overflows to NaN.
        if self.dt_s > MAX_DT_S {
            return Err(format!(
                "dt_s must be at most {MAX_DT_S} s, got {}",
                self.dt_s
            ));
        }
        let nonneg = [
            ("k_v", self.k_v),
            ("k_b", self.k_b),
            ("k_c", self.k_c),
            ("k_o", self.k_o),
            ("sigma_s_m", self.sigma_s_m),
            ("sigma_d_m", self.sigma_d_m),
            ("tracking_margin_s_m", self.tracking_margin_s_m),
            ("tracking_margin_d_m", self.tracking_margin_d_m),
            ("road_edge_margin_m", self.road_edge_margin_m),
            ("stop_reaction_s", self.stop_reaction_s),
            ("envelope_speed_dev_mps", self.envelope_speed_dev_mps),
            ("band_margin_mps", self.band_margin_mps),
            ("v2x_speed_sigma_mps", self.v2x_speed_sigma_mps),
            (
                "v2x_sigma_growth_mps_per_s",
                self.v2x_sigma_growth_mps_per_s,
            ),
            ("comfort_lateral", self.comfort_lateral),
            ("comfort_yaw_rate", self.comfort_yaw_rate),
            ("comfort_accel", self.comfort_accel),
            ("comfort_jerk", self.comfort_jerk),
            ("comfort_yaw_accel", self.comfort_yaw_accel),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name} must be ≥ 0, got {v}"));
            }
        }
        if let Some(k) = self.k_l {
            if !(k.is_finite() && k >= 0.0) {
                return Err(format!("k_l must be ≥ 0, got {k}"));
            }
        }
        if !(self.stop_decel_mps2.is_finite() && self.stop_decel_mps2 < 0.0) {
            return Err(format!(
                "stop_decel_mps2 must be negative, got {}",
                self.stop_decel_mps2
            ));
        }
        if self.c < 2 || !self.c.is_multiple_of(2) {
            return Err(format!("c must be an even integer ≥ 2, got {}", self.c));
        }
        if self.epsilon_o >= 1.0 {
            return Err(format!("epsilon_o must be below 1, got {}", self.epsilon_o));
        }
        if self.steps < 2 || self.steps > 400 {
            return Err(format!("steps must be in 2..=400, got {}", self.steps));
        }
        self.phantoms.validate()?;
        if self.threads == 0 {
            return Err("threads must be at least 1".into());
        }
        if self.sqp_max_iter == 0 {
            return Err("sqp_max_iter must be at least 1".into());
        }
        Ok(())
    }

    /// Horizon length [s].
    pub fn horizon_s(&self) -> f64 {
        self.dt_s * self.steps as f64
    }

    /// The steps of the worst-case window, m = ⌈window / T_s⌉ ≤ N.
    pub fn window_steps(&self) -> usize {
        ((self.worst_case_window_s / self.dt_s - 1e-9)
            .ceil()
            .max(1.0) as usize)
            .min(self.steps)
    }
}
