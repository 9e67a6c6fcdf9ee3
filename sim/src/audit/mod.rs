//! The safety audit of a run (what users run tvapf for): collisions,
//! reachable-set soundness, plan safety, road departure, comfort and
//! limits, tracking, solvers, and the maneuver timeline, with a verdict.

mod checks;
pub mod metrics;

use planner::tvapf::Tvapf;
use schemars::JsonSchema;
use serde::Serialize;
use vehicles::KinematicLimits;

pub use checks::{Check, CheckGroup, Relation};
pub use metrics::Metrics;

use crate::bounds::{ActorBounds, BoundsMonitor};
use crate::faults::FaultCounts;

/// What an audit event is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum EventKind {
    /// The ego's footprint touched an actor's.
    Collision,
    /// Two actors' footprints touched.
    ActorContact,
    /// An actor outside the reachable set the planner used.
    Soundness,
    /// The executed ego inside a predicted TVAPF zone.
    ZoneEntry,
    /// An LTP instance that fell back to the Safe-Stop maneuver.
    Fallback,
    /// A Table 1 limit exceeded (beyond the 10 % margin of the verdict).
    Limit,
    /// The ego's footprint beyond a carriageway edge.
    RoadDeparture,
    /// An injected fault (a failed or late LTP instance, a lost V2X
    /// message, a sensor dropout, saturated actuators).
    Fault,
    /// An actor left its declared bounds.
    OutOfBounds,
    /// The run stopped early (bad state, interrupted).
    RunError,
}

impl EventKind {
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Collision => "collision",
            EventKind::ActorContact => "actor_contact",
            EventKind::Soundness => "soundness",
            EventKind::ZoneEntry => "zone_entry",
            EventKind::Fallback => "fallback",
            EventKind::Limit => "limit",
            EventKind::RoadDeparture => "road_departure",
            EventKind::Fault => "fault",
            EventKind::OutOfBounds => "out_of_bounds",
            EventKind::RunError => "run_error",
        }
    }
}

/// One finding of the audit at the moment it was made, for the recording.
#[derive(Debug, Clone, Serialize)]
pub struct AuditEvent {
    pub t_s: f64,
    pub kind: EventKind,
    /// The actor involved, if any.
    pub actor: Option<String>,
    pub message: String,
}

/// A reachable-set prediction that reality broke.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct SoundnessViolation {
    pub actor: String,
    /// Time of the LTP instance that made the prediction [s].
    pub instance_t_s: f64,
    /// Time of the check [s].
    pub t_s: f64,
    /// The actor's true arc length and the predicted set [m].
    pub s: f64,
    pub s_min: f64,
    pub s_max: f64,
    /// Whether the actor was still within its declared bounds (else an
    /// assumption violation, not a planner failure).
    pub in_bounds: bool,
}

/// The executed ego inside a zone its LTP instance predicted.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct ZoneEntry {
    pub actor: String,
    pub instance_t_s: f64,
    pub t_s: f64,
    /// Whether the actor was still within its declared bounds.
    pub in_bounds: bool,
    /// How far inside the zone's rectangle the ego was [m].
    pub depth_m: f64,
}

#[derive(Debug, Clone, Default, Serialize, JsonSchema)]
pub struct Collisions {
    /// Physics steps with the ego in contact.
    pub contacts: usize,
    /// Every actor the ego touched, in order.
    pub actors_touched: Vec<String>,
    pub first_contact_s: Option<f64>,
    pub first_contact_actor: Option<String>,
    pub min_clearance_m: f64,
    pub min_clearance_t_s: f64,
    pub min_clearance_actor: String,
}

/// Contacts between two actors (not the ego): a scenario's traffic should
/// have none; reported apart from the ego's collisions and not a verdict
/// input.
#[derive(Debug, Clone, Default, Serialize, JsonSchema)]
pub struct ActorContacts {
    /// Physics steps with a pair of actors in contact.
    pub contacts: usize,
    pub first_contact_s: Option<f64>,
    /// "A–B".
    pub first_pair: Option<String>,
    /// Every pair that touched.
    pub pairs: Vec<String>,
}

#[derive(Debug, Clone, Default, Serialize, JsonSchema)]
pub struct Soundness {
    pub checks: usize,
    pub violations: Vec<SoundnessViolation>,
    /// Violations by actors within / outside their declared bounds.
    pub violations_in_bounds: usize,
    pub violations_out_of_bounds: usize,
}

#[derive(Debug, Clone, Default, Serialize, JsonSchema)]
pub struct PlanSafety {
    /// Largest constraint violation of any executed plan.
    pub max_plan_violation: f64,
    pub zone_checks: usize,
    pub zone_entries: Vec<ZoneEntry>,
    /// Fallbacks used, and how many of them passed their check.
    pub fallbacks: usize,
    pub fallbacks_verified: usize,
    /// Actors the planner observed outside the sets it had committed to
    /// (their sets rebuilt).
    pub left_committed_sets: Vec<CommitExit>,
    /// What the planner took to be hidden beyond the ego's view.
    pub phantoms: PhantomCounts,
}

/// An actor the planner saw outside the set it had committed to.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct CommitExit {
    /// The instance that saw it [s].
    pub instance_t_s: f64,
    pub actor: String,
    pub reason: String,
}

/// The lane the ego's reference point was in.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct LaneSample {
    /// [s]
    pub t_s: f64,
    /// OpenDRIVE lane id (0: between lanes or off the road).
    pub lane_id: i32,
}

/// One point of the g-g diagram: the 0.2 s-filtered accelerations.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct GgSample {
    /// [s]
    pub t_s: f64,
    /// [m/s²]
    pub a_long_mps2: f64,
    /// Positive left [m/s²].
    pub a_lat_mps2: f64,
}

/// The ego's speed at an instant.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct SpeedSample {
    /// [s]
    pub t_s: f64,
    /// [m/s]
    pub speed_mps: f64,
}

/// The phantom actors of a run (`planner::phantoms`): the ego's plans keep
/// clear of their zones as of real actors' (entries are counted in
/// `zone_entries`, under the phantom's id).
#[derive(Debug, Clone, Default, Serialize, JsonSchema)]
pub struct PhantomCounts {
    /// Instances with at least one phantom.
    pub instances: usize,
    /// Oncoming phantoms (the edge of an oncoming lane's view), and
    /// stopped ones (the own lane hidden by a curve or a crest).
    pub oncoming: usize,
    pub stopped: usize,
    /// The shortest view ahead of an oncoming lane at any instance [m]
    /// (from the ego's rear axle, phantoms on or off; `None` on a road
    /// without oncoming lanes).
    pub min_oncoming_view_m: Option<f64>,
}

#[derive(Debug, Clone, Default, Serialize, JsonSchema)]
pub struct RoadAudit {
    /// Physics steps with the footprint beyond a carriageway edge.
    pub departure_steps: usize,
    pub first_departure_s: Option<f64>,
    /// Smallest distance from a footprint corner to the carriageway edge
    /// under it, negative beyond it [m].
    pub min_edge_margin_m: f64,
    /// Once a second.
    pub lane_occupancy: Vec<LaneSample>,
}

#[derive(Debug, Clone, Default, Serialize, JsonSchema)]
pub struct Comfort {
    pub limits: Option<KinematicLimits>,
    /// Time constant of the first-order filter on the measured
    /// accelerations that the verdict and the g-g diagram use [s]: the
    /// plant's accelerations carry contact transients of a few ms.
    pub accel_filter_tau_s: f64,
    /// Peaks of the filtered accelerations [m/s²] (the verdict's inputs).
    pub max_abs_accel_long_filtered_mps2: f64,
    pub max_abs_accel_lat_filtered_mps2: f64,
    /// Peaks of the raw, per-physics-step accelerations [m/s²].
    pub max_abs_accel_long_raw_mps2: f64,
    pub max_abs_accel_lat_raw_mps2: f64,
    /// Jerk of the commanded acceleration [m/s³].
    pub max_abs_jerk_mps3: f64,
    pub max_abs_yaw_rate_rps: f64,
    pub max_abs_steer_rad: f64,
    /// Of the measured steering angle, per physics step [rad/s].
    pub max_abs_steer_rate_rps: f64,
    pub max_speed_mps: f64,
    /// Time spent braking beyond Table 1's deceleration (with the verdict's
    /// margin) [s], and the fallbacks that brake at the emergency
    /// deceleration.
    pub emergency_s: f64,
    pub emergency_fallbacks: usize,
    /// The g-g diagram at 10 Hz.
    pub gg: Vec<GgSample>,
    /// At 1 Hz.
    pub speed_profile: Vec<SpeedSample>,
}

#[derive(Debug, Clone, Default, Serialize, JsonSchema)]
pub struct Tracking {
    pub max_lateral_error_m: f64,
    pub rms_lateral_error_m: f64,
    pub max_heading_error_rad: f64,
    #[serde(skip)]
    sum_sq: f64,
    #[serde(skip)]
    n: usize,
}

#[derive(Debug, Clone, Default, Serialize, JsonSchema)]
pub struct Solvers {
    pub ltp_instances: usize,
    pub ltp_not_converged: usize,
    pub ltp_fallbacks: usize,
    pub ltp_median_s: f64,
    pub ltp_max_s: f64,
    /// QP subproblems of every hypothesis's SQP, their interior-point
    /// iterations, and the QPs the Riccati method handed to Clarabel.
    pub ltp_qp_solves: usize,
    pub ltp_qp_iterations: usize,
    pub ltp_qp_fallbacks: usize,
    /// Instances where no plan could get past the lead, so its overtake
    /// hypotheses were not solved (planner/src/ltp/pass_gate.rs).
    pub ltp_passes_closed: usize,
    /// Instances by what made them run (the period or an event).
    pub ltp_triggers: crate::ego::TriggerCounts,
    pub nmpc_steps: usize,
    pub nmpc_fallbacks: usize,
    /// NMPC steps whose QP the dense method handed to Clarabel.
    pub nmpc_to_clarabel: usize,
    pub nmpc_median_s: f64,
    pub nmpc_max_s: f64,
    #[serde(skip)]
    ltp_times: Vec<f64>,
    #[serde(skip)]
    nmpc_times: Vec<f64>,
}

/// The whole audit, written to `audit.json`.
#[derive(Debug, Clone, Default, Serialize, JsonSchema)]
pub struct Audit {
    pub scenario: String,
    /// Safe and comfortable.
    pub pass: bool,
    /// No ego contact, no zone entry or soundness violation by an actor
    /// within its declared bounds, on the road.
    pub safe: bool,
    /// Table 1, the lateral comfort bound and the steering rate held, and
    /// no emergency braking.
    pub comfortable: bool,
    /// Why the run is not safe, then why it is not comfortable.
    pub failures: Vec<String>,
    pub safety_failures: Vec<String>,
    pub comfort_failures: Vec<String>,
    /// Not verdict inputs: assumption violations, unverified fallbacks.
    pub notes: Vec<String>,
    /// Every check of the verdict: what was measured, against which
    /// threshold, and whether it passed (`safe` is every safety check
    /// passing, `comfortable` every comfort check).
    pub checks: Vec<Check>,
    /// Metrics compared across tools: time to collision and RSS safe
    /// distances; verdict inputs only as the scenario's `[audit]` says.
    pub metrics: Metrics,
    /// The scenario's `[audit]`.
    pub config: AuditConfig,
    pub collisions: Collisions,
    pub actor_contacts: ActorContacts,
    pub soundness: Soundness,
    pub plan_safety: PlanSafety,
    pub road: RoadAudit,
    pub comfort: Comfort,
    pub tracking: Tracking,
    pub solvers: Solvers,
    /// Every actor's declared bounds and whether it kept them.
    pub actor_bounds: Vec<ActorBounds>,
    /// Faults injected into the run.
    pub faults: FaultCounts,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub real_time_factor: f64,
}

/// A scenario's `[audit]`: which of the reported metrics also count in
/// the verdict (none by default: they are for comparing tools).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct AuditConfig {
    /// A safety check: no time with nuPlan's TTC below its threshold.
    pub ttc_in_verdict: bool,
    /// Safety checks: no time closer than an RSS safe distance,
    /// longitudinal and lateral.
    pub rss_in_verdict: bool,
}

/// A Table 1 limit fails the verdict when exceeded by more than this
/// factor: measured accelerations carry the plant's transients.
const LIMIT_MARGIN: f64 = 1.1;

/// The measured accelerations' filter [s].
const ACCEL_FILTER_TAU_S: f64 = 0.2;

/// Footprints closer than this are in contact [m]: Rapier's contact
/// solver keeps touching bodies a hair apart (a crash reads as a clearance
/// of a few µm, never as an overlap).
pub const CONTACT_TOLERANCE_M: f64 = 0.01;

/// A footprint corner this far beyond a carriageway edge departs the road
/// [m]: the planner bounds the ego's side, not its corners, so a return
/// to the lane at the edge grazes it by a fraction of a millimetre
/// (oncoming_grid_ranges c0108: 0.6 mm), well inside the precision of the
/// lane profiles of an imported road.
pub const DEPARTURE_TOLERANCE_M: f64 = 0.005;

/// A prediction to check once its time comes.
struct Pending {
    t_s: f64,
    /// Registration order, so checks due at the same time run in it.
    seq: usize,
    instance_t_s: f64,
    actor: String,
    /// A phantom: no truth to check its set against, only its zone.
    phantom: bool,
    s_min: f64,
    s_max: f64,
    /// The zone at that step, for the ego-entry check (while the plan of
    /// the instance is executed).
    zone: Option<planner::tvapf::Zone>,
}

/// Accumulates the audit during a run.
#[derive(Default)]
pub struct Auditor {
    pub audit: Audit,
    /// Whether each actor keeps to its declared bounds.
    pub bounds: BoundsMonitor,
    /// Time to collision and RSS distances, per physics step.
    pub metrics: metrics::MetricsMonitor,
    /// Predictions not yet due, latest first.
    pending: Vec<Pending>,
    seq: usize,
    accel_filtered: [f64; 2],
    last_accel_cmd: Option<f64>,
    /// Findings since the last `drain_events`.
    events: Vec<AuditEvent>,
    /// Actors (and actor pairs) in contact at the last step (an event per
    /// new contact).
    in_contact: Vec<String>,
    departed: bool,
    /// Limits already reported as breached.
    breached: Vec<&'static str>,
    /// The planner's lateral comfort bound a_l,max [m/s²].
    pub lateral_limit_mps2: f64,
    /// Which metrics count in the verdict.
    pub config: AuditConfig,
    last_steer_rad: Option<f64>,
}

impl Auditor {
    pub fn new(scenario: &str, limits: KinematicLimits) -> Self {
        let mut a = Self::default();
        a.audit.scenario = scenario.to_string();
        a.audit.collisions.min_clearance_m = f64::INFINITY;
        a.audit.road.min_edge_margin_m = f64::INFINITY;
        a.audit.comfort.limits = Some(limits);
        a.audit.comfort.accel_filter_tau_s = ACCEL_FILTER_TAU_S;
        a.lateral_limit_mps2 = f64::INFINITY;
        a
    }

    /// The findings since the last call, oldest first.
    pub fn drain_events(&mut self) -> Vec<AuditEvent> {
        std::mem::take(&mut self.events)
    }

    pub fn event(&mut self, t_s: f64, kind: EventKind, actor: Option<&str>, message: String) {
        self.events.push(AuditEvent {
            t_s,
            kind,
            actor: actor.map(str::to_string),
            message,
        });
    }

    /// Reports the first breach of each Table 1 limit (with the verdict's
    /// 10 % margin).
    fn check_limit(&mut self, t_s: f64, name: &'static str, value: f64, limit: f64, unit: &str) {
        if value.abs() > LIMIT_MARGIN * limit && !self.breached.contains(&name) {
            self.breached.push(name);
            self.event(
                t_s,
                EventKind::Limit,
                None,
                format!("{name} {value:.3} {unit} beyond Table 1's {limit:.3} {unit}"),
            );
        }
    }

    /// Registers an LTP instance's predictions (`tvapf` as the planner
    /// built it) for the checks at each later step of its horizon: the
    /// reachable sets over the whole horizon, the ego against the zones
    /// while this instance's plan is the one executed (`period` [s]).
    pub fn on_instance(
        &mut self,
        t0: f64,
        dt: f64,
        period: f64,
        tvapf: &Tvapf,
        plan: &planner::ltp::Plan,
    ) {
        for e in &plan.commit_events {
            if let planner::committed::CommitEvent::Outside { actor, reason } = e {
                self.audit.plan_safety.left_committed_sets.push(CommitExit {
                    instance_t_s: t0,
                    actor: actor.clone(),
                    reason: reason.clone(),
                });
            }
        }
        let s = &mut self.audit.solvers;
        s.ltp_instances += 1;
        s.ltp_times.push(plan.time_s);
        s.ltp_passes_closed += usize::from(plan.pass_closed);
        for h in &plan.hypotheses {
            s.ltp_qp_solves += h.stats.qp_solves as usize;
            s.ltp_qp_iterations += h.stats.qp_iterations as usize;
            s.ltp_qp_fallbacks += h.stats.qp_fallbacks as usize;
        }
        match plan.status {
            planner::ltp::PlanStatus::Converged => {}
            planner::ltp::PlanStatus::FeasibleNotConverged => s.ltp_not_converged += 1,
            _ => {
                s.ltp_fallbacks += 1;
                self.audit.plan_safety.fallbacks += 1;
                let verified = plan.fallback_verified == Some(true);
                if verified {
                    self.audit.plan_safety.fallbacks_verified += 1;
                }
                if plan.fallback.as_ref().is_some_and(|r| r.emergency) {
                    self.audit.comfort.emergency_fallbacks += 1;
                }
                self.event(
                    t0,
                    EventKind::Fallback,
                    None,
                    format!(
                        "no feasible hypothesis: Safe-Stop fallback ({})",
                        if verified { "verified" } else { "NOT verified" }
                    ),
                );
            }
        }
        if plan.status != planner::ltp::PlanStatus::Fallback {
            let ps = &mut self.audit.plan_safety;
            ps.max_plan_violation = ps.max_plan_violation.max(plan.max_violation);
        }
        // A new plan takes over: the zones of older instances no longer
        // bind the executed ego (their sets are still checked).
        for p in &mut self.pending {
            if p.instance_t_s < t0 - 1e-9 && p.t_s > t0 - 1e-9 {
                p.zone = None;
            }
        }
        self.count_phantoms(tvapf);
        for a in &tvapf.actors {
            for j in 1..a.zones.len() {
                let binds = j as f64 * dt <= period + 1e-9;
                if a.phantom && !binds {
                    break;
                }
                self.seq += 1;
                self.pending.push(Pending {
                    seq: self.seq,
                    t_s: t0 + j as f64 * dt,
                    instance_t_s: t0,
                    actor: a.id.clone(),
                    phantom: a.phantom,
                    s_min: a.reach.s_min[j],
                    s_max: a.reach.s_max[j],
                    zone: binds.then_some(a.zones[j]),
                });
            }
        }
        // Latest first, so the due checks pop off the end.
        self.pending
            .sort_by(|a, b| b.t_s.total_cmp(&a.t_s).then(b.seq.cmp(&a.seq)));
    }

    /// Checks the predictions due at `t`, given every actor's true centre
    /// arc length and the ego's reference point.
    pub fn check_predictions(
        &mut self,
        t: f64,
        half_dt: f64,
        actor_s: &[(&str, f64)],
        ego_sd: (f64, f64),
    ) {
        while self.pending.last().is_some_and(|p| p.t_s <= t + half_dt) {
            let p = self.pending.pop().expect("checked above");
            if p.phantom {
                self.check_zone(t, &p, true, ego_sd);
                continue;
            }
            let Some(&(_, s)) = actor_s.iter().find(|(id, _)| *id == p.actor) else {
                continue;
            };
            let in_bounds = !self.bounds.out_by(&p.actor, t);
            let snd = &mut self.audit.soundness;
            snd.checks += 1;
            // The centre may lag the check time by up to half a physics step.
            let tol = 0.05;
            if s < p.s_min - tol || s > p.s_max + tol {
                let message = format!(
                    "{} at s = {s:.2} m, outside [{:.2}, {:.2}] m predicted at {:.1} s{}",
                    p.actor,
                    p.s_min,
                    p.s_max,
                    p.instance_t_s,
                    if in_bounds {
                        ""
                    } else {
                        " (the actor had left its declared bounds)"
                    }
                );
                self.events.push(AuditEvent {
                    t_s: t,
                    kind: EventKind::Soundness,
                    actor: Some(p.actor.clone()),
                    message,
                });
                let snd = &mut self.audit.soundness;
                if in_bounds {
                    snd.violations_in_bounds += 1;
                } else {
                    snd.violations_out_of_bounds += 1;
                }
                snd.violations.push(SoundnessViolation {
                    actor: p.actor.clone(),
                    instance_t_s: p.instance_t_s,
                    t_s: t,
                    s,
                    s_min: p.s_min,
                    s_max: p.s_max,
                    in_bounds,
                });
            }
            self.check_zone(t, &p, in_bounds, ego_sd);
        }
    }

    /// The ego against the zone of a due prediction, while its instance's
    /// plan is executed.
    fn check_zone(&mut self, t: f64, p: &Pending, in_bounds: bool, ego_sd: (f64, f64)) {
        let Some(zone) = p.zone else { return };
        self.audit.plan_safety.zone_checks += 1;
        if !zone.contains(ego_sd.0, ego_sd.1) {
            return;
        }
        self.event(
            t,
            EventKind::ZoneEntry,
            Some(&p.actor),
            format!(
                "ego inside the zone of {} predicted at {:.1} s",
                p.actor, p.instance_t_s
            ),
        );
        let depth_m = (zone.half_s - (ego_sd.0 - zone.s_c).abs())
            .min(zone.half_d - (ego_sd.1 - zone.d_o).abs());
        self.audit.plan_safety.zone_entries.push(ZoneEntry {
            actor: p.actor.clone(),
            instance_t_s: p.instance_t_s,
            t_s: t,
            in_bounds,
            depth_m,
        });
    }

    /// Counts an instance's phantoms.
    fn count_phantoms(&mut self, tvapf: &Tvapf) {
        let c = &mut self.audit.plan_safety.phantoms;
        let mut any = false;
        for a in tvapf.actors.iter().filter(|a| a.phantom) {
            any = true;
            if a.direction == planner::reachable::Direction::Same {
                c.stopped += 1;
            } else {
                c.oncoming += 1;
            }
        }
        c.instances += usize::from(any);
    }

    /// Notes how far the ego saw along the oncoming lanes at an instance
    /// with the ego at `ego_s` [m].
    pub fn on_view(&mut self, ego_s: f64, visible: &[crate::perception::VisibleLane]) {
        let c = &mut self.audit.plan_safety.phantoms;
        for l in visible
            .iter()
            .filter(|l| l.direction != planner::reachable::Direction::Same)
        {
            let view = l.s_to_m - ego_s;
            c.min_oncoming_view_m = Some(c.min_oncoming_view_m.map_or(view, |m: f64| m.min(view)));
        }
    }

    /// Below this clearance [m] `on_clearance` needs it exactly; a value
    /// above it (a lower bound will do) changes nothing but ends a contact.
    pub fn clearance_resolved_below_m(&self) -> f64 {
        self.audit
            .collisions
            .min_clearance_m
            .max(CONTACT_TOLERANCE_M)
    }

    pub fn on_clearance(&mut self, t: f64, actor: &str, dist: f64) {
        let c = &mut self.audit.collisions;
        if dist < c.min_clearance_m {
            c.min_clearance_m = dist;
            c.min_clearance_t_s = t;
            c.min_clearance_actor = actor.to_string();
        }
        if dist <= CONTACT_TOLERANCE_M {
            c.contacts += 1;
            if c.first_contact_s.is_none() {
                c.first_contact_s = Some(t);
                c.first_contact_actor = Some(actor.to_string());
            }
            if !c.actors_touched.iter().any(|a| a == actor) {
                c.actors_touched.push(actor.to_string());
            }
            if !self.in_contact.iter().any(|a| a == actor) {
                self.in_contact.push(actor.to_string());
                self.event(
                    t,
                    EventKind::Collision,
                    Some(actor),
                    format!("footprint contact with {actor}"),
                );
            }
        } else {
            self.in_contact.retain(|a| a != actor);
        }
    }

    /// The clearance between two actors' footprints [m].
    pub fn on_actor_clearance(&mut self, t: f64, a: &str, b: &str, dist: f64) {
        let pair = format!("{a}–{b}");
        if dist > CONTACT_TOLERANCE_M {
            self.in_contact.retain(|p| *p != pair);
            return;
        }
        let c = &mut self.audit.actor_contacts;
        c.contacts += 1;
        c.first_contact_s.get_or_insert(t);
        c.first_pair.get_or_insert_with(|| pair.clone());
        if !c.pairs.contains(&pair) {
            c.pairs.push(pair.clone());
        }
        if !self.in_contact.contains(&pair) {
            self.in_contact.push(pair.clone());
            self.event(
                t,
                EventKind::ActorContact,
                Some(a),
                format!("footprint contact between actors {pair}"),
            );
        }
    }

    /// Per physics step: the ego's plant state, its edge margin and lane.
    pub fn on_step(
        &mut self,
        t: f64,
        dt: f64,
        state: &plant::VehicleState,
        edge_margin_m: f64,
        lane: Option<i32>,
        settled: bool,
    ) {
        let tau = ACCEL_FILTER_TAU_S;
        let f = &mut self.accel_filtered;
        f[0] += (state.accel_long_mps2 - f[0]) * dt / tau;
        f[1] += (state.accel_lat_mps2 - f[1]) * dt / tau;
        let f = *f;
        let k = (t / dt).round() as u64;
        let r = &mut self.audit.road;
        if edge_margin_m < r.min_edge_margin_m {
            r.min_edge_margin_m = edge_margin_m;
        }
        let per = |p: f64| (p / dt).round().max(1.0) as u64;
        if k.is_multiple_of(per(1.0)) {
            r.lane_occupancy.push(LaneSample {
                t_s: t,
                lane_id: lane.unwrap_or(0),
            });
            self.audit.comfort.speed_profile.push(SpeedSample {
                t_s: t,
                speed_mps: state.speed_mps,
            });
        }
        if edge_margin_m < -DEPARTURE_TOLERANCE_M {
            let r = &mut self.audit.road;
            r.departure_steps += 1;
            r.first_departure_s.get_or_insert(t);
            if !self.departed {
                self.departed = true;
                self.event(
                    t,
                    EventKind::RoadDeparture,
                    None,
                    format!("footprint {:.2} m beyond the road edge", -edge_margin_m),
                );
            }
        } else {
            self.departed = false;
        }
        if !settled {
            return;
        }
        let c = &mut self.audit.comfort;
        c.max_abs_accel_long_filtered_mps2 = c.max_abs_accel_long_filtered_mps2.max(f[0].abs());
        c.max_abs_accel_lat_filtered_mps2 = c.max_abs_accel_lat_filtered_mps2.max(f[1].abs());
        c.max_abs_accel_long_raw_mps2 = c
            .max_abs_accel_long_raw_mps2
            .max(state.accel_long_mps2.abs());
        c.max_abs_accel_lat_raw_mps2 = c.max_abs_accel_lat_raw_mps2.max(state.accel_lat_mps2.abs());
        c.max_abs_yaw_rate_rps = c.max_abs_yaw_rate_rps.max(state.yaw_rate_rps.abs());
        c.max_abs_steer_rad = c.max_abs_steer_rad.max(state.steer_rad.abs());
        if let Some(prev) = self.last_steer_rad {
            c.max_abs_steer_rate_rps = c
                .max_abs_steer_rate_rps
                .max((state.steer_rad - prev).abs() / dt);
        }
        if let Some(l) = c.limits {
            if f[0] < LIMIT_MARGIN * l.accel_min_mps2 {
                c.emergency_s += dt;
            }
        }
        self.last_steer_rad = Some(state.steer_rad);
        c.max_speed_mps = c.max_speed_mps.max(state.speed_mps);
        if k.is_multiple_of(per(0.1)) {
            c.gg.push(GgSample {
                t_s: t,
                a_long_mps2: f[0],
                a_lat_mps2: f[1],
            });
        }
        if let Some(l) = c.limits {
            let a_lim = l.accel_max_mps2.max(-l.accel_min_mps2);
            self.check_limit(t, "longitudinal acceleration", f[0], a_lim, "m/s²");
            self.check_limit(
                t,
                "yaw rate",
                state.yaw_rate_rps,
                l.yaw_rate_max_rps,
                "rad/s",
            );
            self.check_limit(t, "steering angle", state.steer_rad, l.steer_max_rad, "rad");
            self.check_limit(t, "speed", state.speed_mps, l.speed_max_mps, "m/s");
        }
    }

    /// Per NMPC step.
    pub fn on_nmpc(&mut self, out: &planner::nmpc::NmpcOutput, period_s: f64) {
        let s = &mut self.audit.solvers;
        s.nmpc_steps += 1;
        s.nmpc_times.push(out.time_s);
        if out.status == planner::nmpc::NmpcStatus::Fallback {
            s.nmpc_fallbacks += 1;
        }
        s.nmpc_to_clarabel += usize::from(out.handed_to_clarabel);
        let tr = &mut self.audit.tracking;
        let e = out.lateral_error_m.abs();
        tr.max_lateral_error_m = tr.max_lateral_error_m.max(e);
        tr.max_heading_error_rad = tr.max_heading_error_rad.max(out.error[2].abs());
        tr.sum_sq += e * e;
        tr.n += 1;
        if let Some(prev) = self.last_accel_cmd {
            let jerk = (out.input[0] - prev) / period_s;
            let c = &mut self.audit.comfort;
            c.max_abs_jerk_mps3 = c.max_abs_jerk_mps3.max(jerk.abs());
            if let Some(l) = c.limits {
                let lim = l.jerk_max_mps3.max(-l.jerk_min_mps3);
                let t = self.audit.solvers.nmpc_steps as f64 * period_s;
                self.check_limit(t, "jerk", jerk, lim, "m/s³");
            }
        }
        self.last_accel_cmd = Some(out.input[0]);
    }

    /// Closes the audit: statistics and the verdict.
    pub fn finish(mut self, sim_time_s: f64, wall_time_s: f64) -> Audit {
        let a = &mut self.audit;
        let median_max = |v: &mut Vec<f64>| {
            if v.is_empty() {
                return (0.0, 0.0);
            }
            v.sort_by(f64::total_cmp);
            (v[v.len() / 2], v[v.len() - 1])
        };
        (a.solvers.ltp_median_s, a.solvers.ltp_max_s) = median_max(&mut a.solvers.ltp_times);
        (a.solvers.nmpc_median_s, a.solvers.nmpc_max_s) = median_max(&mut a.solvers.nmpc_times);
        a.tracking.rms_lateral_error_m = (a.tracking.sum_sq / a.tracking.n.max(1) as f64).sqrt();
        a.actor_bounds = self.bounds.actors.clone();
        a.config = self.config;
        a.sim_time_s = sim_time_s;
        a.wall_time_s = wall_time_s;
        a.real_time_factor = sim_time_s / wall_time_s.max(1e-9);
        a.metrics = self.metrics.finish();
        a.checks = checks::all(a, self.lateral_limit_mps2, LIMIT_MARGIN);
        a.checks.extend(checks::metrics(&a.metrics, self.config));
        let failed = |group| {
            a.checks
                .iter()
                .filter(|c| c.group == group && !c.pass)
                .map(|c| c.failure.clone())
                .collect()
        };
        a.safety_failures = failed(CheckGroup::Safety);
        a.comfort_failures = failed(CheckGroup::Comfort);
        a.notes = notes(a);
        a.safe = a.safety_failures.is_empty();
        a.comfortable = a.comfort_failures.is_empty();
        a.pass = a.safe && a.comfortable;
        a.failures = a
            .safety_failures
            .iter()
            .chain(&a.comfort_failures)
            .cloned()
            .collect();
        self.audit
    }
}

/// What the verdict does not count but a reader must see: assumption
/// violations (actors outside their declared bounds) and fallbacks that
/// could not be verified.
fn notes(a: &Audit) -> Vec<String> {
    let mut notes = Vec::new();
    let out: Vec<&str> = a
        .actor_bounds
        .iter()
        .filter(|b| b.out_of_bounds_s.is_some())
        .map(|b| b.id.as_str())
        .collect();
    if !out.is_empty() {
        notes.push(format!(
            "actors outside their declared bounds: {} ({} reachable-set violations, {} zone entries by them)",
            out.join(", "),
            a.soundness.violations_out_of_bounds,
            a.plan_safety.zone_entries.iter().filter(|z| !z.in_bounds).count()
        ));
    }
    let ps = &a.plan_safety;
    if ps.fallbacks > ps.fallbacks_verified {
        notes.push(format!(
            "{} of {} fallbacks not verified (the least unsafe candidate was taken)",
            ps.fallbacks - ps.fallbacks_verified,
            ps.fallbacks
        ));
    }
    notes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn touching_bodies_count_as_a_contact() {
        let mut a = Auditor::new("t", vehicles::KinematicLimits::paper());
        a.on_clearance(1.0, "A", 0.5);
        a.on_clearance(2.0, "A", 3e-5);
        a.on_clearance(2.01, "A", 2e-5);
        a.on_clearance(3.0, "A", 0.2);
        a.on_clearance(4.0, "A", 0.0);
        let c = &a.audit.collisions;
        assert_eq!(c.contacts, 3);
        assert_eq!(c.first_contact_s, Some(2.0));
        // One event per contact episode.
        let events = a.drain_events();
        assert_eq!(events.len(), 2);
        assert!(events.iter().all(|e| e.kind == EventKind::Collision));
    }

    #[test]
    fn actor_contacts_are_counted_apart_from_the_ego() {
        let mut a = Auditor::new("t", vehicles::KinematicLimits::paper());
        a.on_actor_clearance(1.0, "A", "B", 0.5);
        a.on_actor_clearance(2.0, "A", "B", 0.0);
        a.on_actor_clearance(2.01, "A", "B", 0.0);
        a.on_actor_clearance(3.0, "B", "C", 0.005);
        let c = &a.audit.actor_contacts;
        assert_eq!(c.contacts, 3);
        assert_eq!(c.first_contact_s, Some(2.0));
        assert_eq!(c.pairs, vec!["A–B".to_string(), "B–C".to_string()]);
        assert_eq!(a.audit.collisions.contacts, 0);
        let events = a.drain_events();
        assert_eq!(events.len(), 2);
        assert!(events.iter().all(|e| e.kind == EventKind::ActorContact));
        // Not a verdict input: the ego's run passes.
        assert!(a.finish(10.0, 1.0).pass);
    }
}
