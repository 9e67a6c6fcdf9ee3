//! When the LTP runs: every instance period (Table 2: 5 s), counted in
//! physics steps from the start of the run, and — between periods, at the
//! next NMPC tick — when something the running plan was not made for
//! happens ([`Trigger`]): an actor is seen for the first time, an actor
//! leaves its committed set, the executed plan fails a check against the
//! current sets, or a fallback is active (then every NMPC period until a
//! feasible plan is found). The NMPC runs every 0.2 s.

use serde::Serialize;

use crate::scenario::Rates;

/// Why an LTP instance runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Trigger {
    Period,
    NewActor,
    LeftCommittedSet,
    PlanCheck,
    Fallback,
}

/// Instances by trigger (in the audit).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct TriggerCounts {
    pub period: usize,
    pub new_actor: usize,
    pub left_committed_set: usize,
    pub plan_check: usize,
    pub fallback: usize,
}

impl TriggerCounts {
    pub fn count(&mut self, t: Trigger) {
        match t {
            Trigger::Period => self.period += 1,
            Trigger::NewActor => self.new_actor += 1,
            Trigger::LeftCommittedSet => self.left_committed_set += 1,
            Trigger::PlanCheck => self.plan_check += 1,
            Trigger::Fallback => self.fallback += 1,
        }
    }
}

/// The multi-rate schedule of the ego stack, in physics steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    pub ltp_every: usize,
    pub nmpc_every: usize,
    /// Replan on events between periods.
    pub on_events: bool,
}

impl Schedule {
    pub fn new(rates: &Rates) -> Self {
        let every = |period: f64| (period / rates.physics_dt_s).round().max(1.0) as usize;
        Self {
            ltp_every: every(rates.ltp_period_s),
            nmpc_every: every(rates.nmpc_period_s),
            on_events: rates.event_replanning,
        }
    }

    /// Whether an LTP instance is due at physics step `k`.
    pub fn ltp_due(&self, k: usize) -> bool {
        k.is_multiple_of(self.ltp_every)
    }

    /// Whether an NMPC step is due at physics step `k`.
    pub fn nmpc_due(&self, k: usize) -> bool {
        k.is_multiple_of(self.nmpc_every)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_2_periods_in_physics_steps() {
        let s = Schedule::new(&Rates::default());
        assert_eq!((s.ltp_every, s.nmpc_every), (500, 20));
        assert!(s.ltp_due(0) && s.ltp_due(500) && !s.ltp_due(499));
        assert!(s.nmpc_due(40) && !s.nmpc_due(41));
    }
}
