//! Committed reachable sets: the first link of Section 4's safety
//! argument ("every actor stays in its reachable set") made to hold from
//! one instance to the next.
//!
//! Re-centring each instance's no-V2X envelope on the speed measured then
//! (Eqs. 8–10 taken literally) makes successive sets disagree: a lead that
//! speeds up from 6 to 10 m/s stays inside the set it was given at 6 m/s
//! (band [2, 10]), yet the next instance gives it [4.5, 12.5] and every
//! plan made against the first set, the one being executed included,
//! becomes infeasible. So the planner commits: for each actor it keeps the
//! speed band its sets were planned against, and a new instance takes the
//! fresh envelope within that band. The band only shrinks, and since the
//! new set starts from the actor's measured state inside the old set, the
//! new set lies inside the old one propagated: the sets are nested.
//!
//! The assumption that makes this sound, and the one the audit checks
//! (`sim::bounds`): an actor's speed stays within its class limits and
//! within ±Δv of every speed it was measured at by an instance, and its
//! acceleration within its class limits. An actor observed outside its
//! committed set (its speed outside the band, its position outside the
//! set it was given) has broken that assumption: it is reported
//! ([`CommitEvent::Outside`]), and only then are its sets rebuilt from its
//! state. A committed set expires with its horizon; V2X actors are not
//! committed (their intent is their bound).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::reachable::ReachableSet;
use crate::tvapf::{Actor, Tvapf};

/// Tolerances of the check: measured position [m] and speed [m/s].
const S_TOL_M: f64 = 0.1;
const V_TOL_MPS: f64 = 0.05;

/// What an instance learnt of an actor's commitment.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CommitEvent {
    /// Not committed before (first seen, or its commitment expired).
    New { actor: String },
    /// Observed outside its committed set: an assumption violation; its
    /// sets are rebuilt from its state.
    Outside { actor: String, reason: String },
}

impl CommitEvent {
    pub fn actor(&self) -> &str {
        match self {
            CommitEvent::New { actor } | CommitEvent::Outside { actor, .. } => actor,
        }
    }
}

/// One actor's commitment: its band and the set of the instance that
/// committed it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Commitment {
    /// [m/s]
    pub band_mps: [f64; 2],
    /// The committing instance's time [s] and step [s].
    pub t0_s: f64,
    pub dt_s: f64,
    pub reach: ReachableSet,
}

impl Commitment {
    /// The set at absolute time `t_s`: the hull of the two steps around it
    /// (`None` past its horizon).
    pub fn set_at(&self, t_s: f64) -> Option<(f64, f64)> {
        let x = (t_s - self.t0_s) / self.dt_s;
        let n = self.reach.s_min.len() - 1;
        if !(x >= -1e-9 && x <= n as f64 + 1e-9) {
            return None;
        }
        let (j0, j1) = (x.floor().max(0.0) as usize, (x.ceil() as usize).min(n));
        Some((
            self.reach.s_min[j0].min(self.reach.s_min[j1]),
            self.reach.s_max[j0].max(self.reach.s_max[j1]),
        ))
    }

    /// Why `a`, observed at `t_s`, is outside this commitment (`None`:
    /// inside).
    fn violated_by(&self, a: &Actor, t_s: f64) -> Option<String> {
        let [lo, hi] = self.band_mps;
        if a.speed_mps < lo - V_TOL_MPS || a.speed_mps > hi + V_TOL_MPS {
            return Some(format!(
                "speed {:.2} m/s outside its committed band [{lo:.2}, {hi:.2}] m/s",
                a.speed_mps
            ));
        }
        let (s_lo, s_hi) = self.set_at(t_s)?;
        (a.s < s_lo - S_TOL_M || a.s > s_hi + S_TOL_M).then(|| {
            format!(
                "at s = {:.2} m, outside its committed set [{s_lo:.2}, {s_hi:.2}] m (committed at {:.1} s)",
                a.s, self.t0_s
            )
        })
    }
}

/// The commitments of every actor the planner has planned against.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Commitments {
    pub actors: BTreeMap<String, Commitment>,
}

impl Commitments {
    /// Checks each actor observed at `t_s` against its commitment and
    /// gives it its committed band (`band_mps`); returns what changed.
    /// Read-only: the commitments move on with [`Commitments::commit`].
    pub fn apply(&self, t_s: f64, actors: &mut [Actor]) -> Vec<CommitEvent> {
        let mut events = Vec::new();
        for a in actors.iter_mut() {
            a.band_mps = None;
            if a.intent.is_some() || a.phantom {
                continue;
            }
            let live = self.actors.get(&a.id).filter(|c| c.set_at(t_s).is_some());
            match live {
                None => events.push(CommitEvent::New {
                    actor: a.id.clone(),
                }),
                Some(c) => match c.violated_by(a, t_s) {
                    None => a.band_mps = Some(c.band_mps),
                    Some(reason) => events.push(CommitEvent::Outside {
                        actor: a.id.clone(),
                        reason,
                    }),
                },
            }
        }
        events
    }

    /// Commits the no-V2X sets of an instance at `t_s`; V2X actors lose
    /// their commitment, actors not in it keep theirs until it expires.
    pub fn commit(&mut self, t_s: f64, dt_s: f64, tvapf: &Tvapf) {
        for f in tvapf.actors.iter().filter(|f| !f.phantom) {
            if f.v2x {
                self.actors.remove(&f.id);
                continue;
            }
            self.actors.insert(
                f.id.clone(),
                Commitment {
                    band_mps: f.band_mps,
                    t0_s: t_s,
                    dt_s,
                    reach: f.reach.clone(),
                },
            );
        }
        self.actors.retain(|_, c| c.set_at(t_s).is_some());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PlannerConfig;
    use crate::reachable::Direction;
    use crate::tvapf::{EgoShape, StraightLanes};

    fn tvapf(actors: &[Actor], config: &PlannerConfig) -> Tvapf {
        Tvapf::new(actors, &EgoShape::default(), config, &StraightLanes(4.0))
    }

    /// The lead: seen at 6 m/s, speeding up at 0.9 m/s² to 10 m/s.
    /// Each instance's set lies inside the last one's (nested), where the
    /// re-centred envelope would have raised its upper bound to 12.5 m/s.
    #[test]
    fn a_lead_speeding_up_within_its_band_keeps_nested_sets() {
        let config = PlannerConfig {
            envelope_speed_dev_mps: 4.0,
            ..PlannerConfig::default()
        };
        let mut c = Commitments::default();
        let mut lead = Actor::new("L1", 100.0, -2.0, 6.0, Direction::Same);
        let mut prev: Option<Tvapf> = None;
        let (mut s, mut v) = (100.0, 6.0);
        for k in 0..6 {
            let t = 5.0 * k as f64;
            lead.s = s;
            lead.speed_mps = v;
            let mut actors = vec![lead.clone()];
            let events = c.apply(t, &mut actors);
            assert_eq!(events.len(), usize::from(k == 0), "{events:?}");
            let field = tvapf(&actors, &config);
            let band = field.actors[0].band_mps;
            assert!(band[1] <= 10.0 + 1e-9, "upper bound raised to {}", band[1]);
            if let Some(p) = &prev {
                // Step j now is step j + 10 of the previous instance.
                let (now, old) = (&field.actors[0].reach, &p.actors[0].reach);
                for j in 0..=60 {
                    assert!(
                        now.s_min[j] >= old.s_min[j + 10] - 1e-3,
                        "k {k} j {j}: s_min {} < {}",
                        now.s_min[j],
                        old.s_min[j + 10]
                    );
                    assert!(
                        now.s_max[j] <= old.s_max[j + 10] + 1e-3,
                        "k {k} j {j}: s_max {} > {}",
                        now.s_max[j],
                        old.s_max[j + 10]
                    );
                }
            }
            c.commit(t, config.dt_s, &field);
            prev = Some(field);
            // 5 s at 0.9 m/s² towards 10 m/s.
            for _ in 0..500 {
                let a = if v < 10.0 { 0.9 } else { 0.0 };
                s += v * 0.01 + 0.5 * a * 1e-4;
                v = (v + a * 0.01).min(10.0);
            }
        }
    }

    #[test]
    fn an_actor_outside_its_committed_set_is_reported_and_rebuilt() {
        let config = PlannerConfig::default();
        let mut c = Commitments::default();
        let mut actors = vec![Actor::new("O1", 500.0, 2.0, 8.0, Direction::Opposite)];
        c.apply(0.0, &mut actors);
        c.commit(0.0, config.dt_s, &tvapf(&actors, &config));
        // 5 s later it has come 80 m at 16 m/s: beyond its set and band.
        let mut later = vec![Actor::new("O1", 420.0, 2.0, 16.0, Direction::Opposite)];
        let events = c.apply(5.0, &mut later);
        assert!(
            matches!(&events[..], [CommitEvent::Outside { actor, .. }] if actor == "O1"),
            "{events:?}"
        );
        assert_eq!(later[0].band_mps, None, "rebuilt from its state");
        // Where it should be: inside, and given its band.
        let mut fine = vec![Actor::new("O1", 460.0, 2.0, 8.0, Direction::Opposite)];
        assert!(c.apply(5.0, &mut fine).is_empty());
        assert!(fine[0].band_mps.is_some());
        // Past the horizon the commitment has expired: new again.
        let mut much_later = vec![Actor::new("O1", 100.0, 2.0, 8.0, Direction::Opposite)];
        let events = c.apply(60.0, &mut much_later);
        assert!(matches!(&events[..], [CommitEvent::New { .. }]));
    }
}
