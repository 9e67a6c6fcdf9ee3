//! What a run produced: the maneuver timeline of its LTP instances, the
//! audit and the final state ([`RunSummary`], written as `audit.json`),
//! and the one-screen summary `tvapf run` prints.

use planner::ltp::{Maneuver, PlanStatus};
use schemars::JsonSchema;
use serde::Serialize;

use crate::audit::Audit;
use crate::perception::VisibleLane;

/// One LTP instance as the loop saw it.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct LtpRecord {
    pub t_s: f64,
    /// What made it run: the period or an event.
    pub trigger: crate::ego::Trigger,
    pub maneuver: Maneuver,
    pub status: PlanStatus,
    pub winner: Option<planner::ltp::Hypothesis>,
    pub solve_time_s: f64,
    /// Actors the planner knew of.
    pub known: Vec<String>,
    /// Ego state at the instance.
    pub ego: FrenetState,
    /// When the plan first leaves the ego's own lane, from the instance
    /// [s]: a delayed overtake plans its lane change for later.
    pub lane_change_in_s: Option<f64>,
    /// What the ego saw of each lane (`sim::perception`).
    pub visible: Vec<VisibleLane>,
    /// The phantoms the planner added where that view ends.
    pub phantoms: Vec<PhantomRecord>,
}

/// The ego's state in Frenet coordinates: its rear axle, as the NMPC's
/// and the LTP's ego reference (Eq. 18).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
pub struct FrenetState {
    /// Arc length of the rear axle's foot point on Π [m].
    pub s_m: f64,
    /// Lateral offset of the rear axle, positive left of Π [m].
    pub d_m: f64,
    /// Heading relative to Π's tangent (ψ) [rad].
    pub psi_rad: f64,
    /// Speed (ν) [m/s].
    pub speed_mps: f64,
}

impl From<[f64; 4]> for FrenetState {
    /// From [s, d, ψ, ν].
    fn from([s_m, d_m, psi_rad, speed_mps]: [f64; 4]) -> Self {
        Self {
            s_m,
            d_m,
            psi_rad,
            speed_mps,
        }
    }
}

/// Something an actor did, and when.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct ActorTime {
    pub actor: String,
    /// [s]
    pub t_s: f64,
}

/// A phantom actor of an instance (`planner::phantoms`).
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct PhantomRecord {
    pub id: String,
    /// Its centre [m].
    pub s_m: f64,
    pub d_m: f64,
    /// The fastest it may come [m/s].
    pub speed_max_mps: f64,
}

/// What a run produced: the maneuver timeline, the audit, and the final
/// state.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct RunSummary {
    /// "tvapf".
    pub tool: String,
    /// tvapf's version.
    pub version: String,
    pub scenario: String,
    /// The scenario file the run was read from (`None` for one built in
    /// code).
    pub scenario_file: Option<String>,
    /// The `[planner]` configuration the run used, every field resolved
    /// (`planner::PlannerConfig`).
    #[schemars(with = "serde_json::Map<String, serde_json::Value>")]
    pub planner_config: serde_json::Value,
    /// One record per LTP instance.
    pub ltp: Vec<LtpRecord>,
    /// When each actor and the ego passed each other along s.
    pub met: Vec<ActorTime>,
    /// When the ego's reference point first left its own lane [s]
    /// (an overtake started).
    pub left_lane_s: Option<f64>,
    /// When it was back in its own lane after that [s].
    pub returned_s: Option<f64>,
    /// Same-direction actors the ego ended ahead of.
    pub passed: Vec<String>,
    /// Actors that left the world at an end of the road, and when.
    pub left_world: Vec<ActorTime>,
    /// The ego's state at the end.
    pub final_ego: FrenetState,
    pub audit: Audit,
    /// A CommonRoad run's solution, goal and costs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub commonroad: Option<crate::commonroad::Outcome>,
    /// The ego's rear axle at every recorded frame (not in the audit
    /// file: the recording has it).
    #[serde(skip)]
    #[schemars(skip)]
    pub ego_trace: Vec<crate::commonroad::solution::TraceSample>,
    /// A CommonRoad run's `solution.xml`, to be written beside the audit.
    #[serde(skip)]
    #[schemars(skip)]
    pub solution_xml: Option<String>,
}

impl RunSummary {
    /// The one-screen summary `tvapf run` prints.
    pub fn one_screen(&self) -> String {
        use std::fmt::Write;
        let a = &self.audit;
        let mut out = String::new();
        let _ = writeln!(out, "scenario      {}", self.scenario);
        let verdict = match (a.safe, a.comfortable) {
            (true, true) => "PASS (safe and comfortable)",
            (true, false) => "FAIL: safe, not comfortable",
            (false, _) => "FAIL: NOT SAFE",
        };
        let _ = writeln!(out, "verdict       {verdict}");
        for f in &a.safety_failures {
            let _ = writeln!(out, "  unsafe:     {f}");
        }
        for f in &a.comfort_failures {
            let _ = writeln!(out, "  discomfort: {f}");
        }
        for n in &a.notes {
            let _ = writeln!(out, "  note:       {n}");
        }
        let _ = writeln!(
            out,
            "collisions    {} (min clearance {:.2} m to {} at {:.1} s)",
            a.collisions.contacts,
            a.collisions.min_clearance_m,
            a.collisions.min_clearance_actor,
            a.collisions.min_clearance_t_s
        );
        let ac = &a.actor_contacts;
        if ac.contacts > 0 {
            let _ = writeln!(
                out,
                "actors        {} actor–actor contact steps (first: {} at {:.1} s)",
                ac.contacts,
                ac.first_pair.clone().unwrap_or_default(),
                ac.first_contact_s.unwrap_or(f64::NAN)
            );
        }
        let _ = writeln!(
            out,
            "soundness     {} checks, {} violations; zones: {} checks, {} entries",
            a.soundness.checks,
            a.soundness.violations.len(),
            a.plan_safety.zone_checks,
            a.plan_safety.zone_entries.len()
        );
        let ph = &a.plan_safety.phantoms;
        if let Some(view) = ph.min_oncoming_view_m {
            let _ = writeln!(
                out,
                "unseen        phantoms in {} instances ({} oncoming, {} stopped); shortest oncoming view {view:.0} m",
                ph.instances, ph.oncoming, ph.stopped
            );
        }
        let _ = writeln!(
            out,
            "road          min edge margin {:.2} m, {} departure steps",
            a.road.min_edge_margin_m, a.road.departure_steps
        );
        let _ = writeln!(
            out,
            "limits        |a_long| {:.2} m/s², |a_lat| {:.2} m/s² (0.2 s-filtered), |jerk| {:.2} m/s³, |yaw rate| {:.2}°/s, |δ| {:.1}°",
            a.comfort.max_abs_accel_long_filtered_mps2,
            a.comfort.max_abs_accel_lat_filtered_mps2,
            a.comfort.max_abs_jerk_mps3,
            a.comfort.max_abs_yaw_rate_rps.to_degrees(),
            a.comfort.max_abs_steer_rad.to_degrees()
        );
        let m = &a.metrics;
        let _ = writeln!(
            out,
            "metrics       min TTC {} (nuPlan: {:.1} s below {} s); RSS: {:.1} s longitudinal, {:.1} s lateral below the safe distance",
            m.ttc.min_s.map_or("beyond 3 s".into(), |v| format!(
                "{v:.2} s to {} at {:.1} s",
                m.ttc.min_actor.clone().unwrap_or_default(),
                m.ttc.min_t_s.unwrap_or(0.0)
            )),
            m.ttc.below_threshold_s,
            m.ttc.threshold_s,
            m.rss.longitudinal.time_s,
            m.rss.lateral.time_s
        );
        let _ = writeln!(
            out,
            "tracking      lateral error max {:.3} m, rms {:.3} m",
            a.tracking.max_lateral_error_m, a.tracking.rms_lateral_error_m
        );
        let _ = writeln!(
            out,
            "solvers       LTP {} instances ({} fallbacks, {} with the pass closed), median {:.1} ms, max {:.1} ms, {} QPs ({} IP iterations, {} to Clarabel); NMPC {} steps ({} fallbacks, {} to Clarabel), median {:.2} ms, max {:.2} ms",
            a.solvers.ltp_instances,
            a.solvers.ltp_fallbacks,
            a.solvers.ltp_passes_closed,
            a.solvers.ltp_median_s * 1e3,
            a.solvers.ltp_max_s * 1e3,
            a.solvers.ltp_qp_solves,
            a.solvers.ltp_qp_iterations,
            a.solvers.ltp_qp_fallbacks,
            a.solvers.nmpc_steps,
            a.solvers.nmpc_fallbacks,
            a.solvers.nmpc_to_clarabel,
            a.solvers.nmpc_median_s * 1e3,
            a.solvers.nmpc_max_s * 1e3
        );
        let tr = &a.solvers.ltp_triggers;
        let _ = writeln!(
            out,
            "replanning    {} periodic instances; on events: {} new actor, {} left its committed set, {} plan check, {} in a fallback",
            tr.period, tr.new_actor, tr.left_committed_set, tr.plan_check, tr.fallback
        );
        let timeline: Vec<String> = self
            .ltp
            .iter()
            .map(|r| match (r.maneuver, r.lane_change_in_s) {
                (Maneuver::Overtake, Some(dt)) if dt > 0.0 => {
                    format!("{:.0}s Overtake (lane change in {dt:.1} s)", r.t_s)
                }
                (m, _) => format!("{:.0}s {m:?}", r.t_s),
            })
            .collect();
        let _ = writeln!(out, "timeline      {}", timeline.join(", "));
        let _ = writeln!(
            out,
            "overtake      left the lane at {}, back at {}; passed {:?}",
            self.left_lane_s.map_or("-".into(), |t| format!("{t:.1} s")),
            self.returned_s.map_or("-".into(), |t| format!("{t:.1} s")),
            self.passed
        );
        let _ = writeln!(
            out,
            "time          {:.1} s simulated in {:.2} s wall: {:.0}x real time",
            a.sim_time_s, a.wall_time_s, a.real_time_factor
        );
        if let Some(c) = &self.commonroad {
            let goal = c.goal_reached.map_or("goal not reached".to_string(), |g| {
                format!("goal at {:.1} s", g.t_s)
            });
            let costs: Vec<String> = c
                .costs
                .iter()
                .map(|k| format!("{} {:.1}", k.name, k.total))
                .collect();
            let _ = writeln!(
                out,
                "commonroad    {}: {goal}, {}; {} (KS within {:.3} m of the driven path)",
                c.benchmark_id,
                costs.join(", "),
                c.solution_file,
                c.max_position_dev_m
            );
        }
        out
    }
}

/// The JSON Schema of `audit.json` (draft 2020-12), as published in
/// `sim/schemas/audit.schema.json`.
pub fn audit_schema() -> serde_json::Value {
    let mut schema =
        serde_json::to_value(schemars::schema_for!(RunSummary)).expect("a schema serialises");
    schema["title"] = "tvapf audit.json".into();
    schema
}
