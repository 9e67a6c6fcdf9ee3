//! One case's result as a sweep keeps it (`DIR/cases/<id>.json`): its
//! parameters, its verdict and the counts a validation engineer compares
//! across cases. Timings carry `wall` in their names: they are the only
//! fields that differ between two runs of the same case.

use serde::{Deserialize, Serialize};

use super::spec::Case;
use crate::summary::RunSummary;

/// A case's verdict: pass (safe and comfortable), uncomfortable (safe,
/// not comfortable), unsafe, or error (it could not be run to its end).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Pass,
    Uncomfortable,
    Unsafe,
    Error,
}

/// What a case found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    pub id: String,
    pub index: usize,
    /// The values the case set, by key.
    pub params: serde_json::Map<String, serde_json::Value>,
    pub verdict: Verdict,
    /// One line: why it failed or could not run.
    pub cause: Option<String>,
    /// Ego contact episodes, by actor.
    pub ego_collisions: usize,
    pub first_collision_actor: Option<String>,
    pub actor_contacts: usize,
    pub soundness_violations_in_bounds: usize,
    pub soundness_violations_out_of_bounds: usize,
    pub zone_entries_in_bounds: usize,
    pub zone_entries_out_of_bounds: usize,
    pub road_departure_steps: usize,
    pub fallbacks_verified: usize,
    pub fallbacks_unverified: usize,
    pub faults_injected: usize,
    pub out_of_bounds_actors: Vec<String>,
    /// The comfort limits the run broke (beyond the verdict's margin).
    pub limit_breaches: Vec<String>,
    /// Time spent braking beyond Table 1 [s], and emergency fallbacks.
    pub emergency_s: f64,
    pub emergency_fallbacks: usize,
    pub min_clearance_m: Option<f64>,
    pub overtook: bool,
    pub ltp_max_wall_s: f64,
    pub wall_s: f64,
}

/// The JSON of a case's values.
pub fn params_json(case: &Case) -> serde_json::Map<String, serde_json::Value> {
    case.params
        .iter()
        .map(|(k, v)| (k.clone(), serde_json::to_value(v).unwrap_or_default()))
        .collect()
}

impl CaseResult {
    /// The result of a case that ran to its end.
    pub fn of_run(case: &Case, s: &RunSummary, wall_s: f64) -> Self {
        let a = &s.audit;
        let ps = &a.plan_safety;
        let in_bounds = |v: bool| usize::from(v);
        let contacts = count_episodes(&a.collisions);
        let limits: Vec<String> = a.comfort_failures.clone();
        let clearance = a.collisions.min_clearance_m;
        Self {
            id: case.id.clone(),
            index: case.index,
            params: params_json(case),
            verdict: match (a.safe, a.comfortable) {
                (true, true) => Verdict::Pass,
                (true, false) => Verdict::Uncomfortable,
                (false, _) => Verdict::Unsafe,
            },
            cause: a.failures.first().cloned(),
            ego_collisions: contacts,
            first_collision_actor: a.collisions.first_contact_actor.clone(),
            actor_contacts: a.actor_contacts.pairs.len(),
            soundness_violations_in_bounds: a.soundness.violations_in_bounds,
            soundness_violations_out_of_bounds: a.soundness.violations_out_of_bounds,
            zone_entries_in_bounds: ps.zone_entries.iter().map(|z| in_bounds(z.in_bounds)).sum(),
            zone_entries_out_of_bounds: ps
                .zone_entries
                .iter()
                .map(|z| in_bounds(!z.in_bounds))
                .sum(),
            road_departure_steps: a.road.departure_steps,
            fallbacks_verified: ps.fallbacks_verified,
            fallbacks_unverified: ps.fallbacks - ps.fallbacks_verified,
            faults_injected: a.faults.total(),
            out_of_bounds_actors: a
                .actor_bounds
                .iter()
                .filter(|b| b.out_of_bounds_s.is_some())
                .map(|b| b.id.clone())
                .collect(),
            limit_breaches: limits,
            emergency_s: a.comfort.emergency_s,
            emergency_fallbacks: a.comfort.emergency_fallbacks,
            min_clearance_m: clearance.is_finite().then_some(clearance),
            overtook: s.left_lane_s.is_some() && !s.passed.is_empty(),
            ltp_max_wall_s: a.solvers.ltp_max_s,
            wall_s,
        }
    }

    /// A case that could not be run (a bad value, a stop on an error, a
    /// crash, a timeout).
    pub fn error(case: &Case, cause: String, wall_s: f64) -> Self {
        Self {
            id: case.id.clone(),
            index: case.index,
            params: params_json(case),
            verdict: Verdict::Error,
            cause: Some(cause),
            ego_collisions: 0,
            first_collision_actor: None,
            actor_contacts: 0,
            soundness_violations_in_bounds: 0,
            soundness_violations_out_of_bounds: 0,
            zone_entries_in_bounds: 0,
            zone_entries_out_of_bounds: 0,
            road_departure_steps: 0,
            fallbacks_verified: 0,
            fallbacks_unverified: 0,
            faults_injected: 0,
            out_of_bounds_actors: Vec::new(),
            limit_breaches: Vec::new(),
            emergency_s: 0.0,
            emergency_fallbacks: 0,
            min_clearance_m: None,
            overtook: false,
            ltp_max_wall_s: 0.0,
            wall_s,
        }
    }
}

/// Contact episodes: the audit counts contact steps; one episode per
/// actor the ego touched is what a reader means by "a collision".
fn count_episodes(c: &crate::audit::Collisions) -> usize {
    if c.contacts == 0 {
        0
    } else {
        c.actors_touched.len().max(1)
    }
}
