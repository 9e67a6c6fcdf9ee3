//! Whether each actor keeps to its declared bounds: what the planner
//! assumes of it without V2X (Eqs. 8–10 with committed sets,
//! `planner::committed`): its class's acceleration limits, and a speed
//! within the class's speed range and within ±Δv of every speed an LTP
//! instance measured it at — its band, the intersection of those
//! envelopes, only shrinks.
//!
//! An actor that broadcasts its intent over V2X declares more: its speed
//! within the planner's V2X uncertainty, σ₀ + growth·(age + t), of every
//! intent an instance received from it, over the horizon (the bounds of
//! each of its V2X sets: an intent is a promise a later one may refine
//! within that uncertainty, not break).
//!
//! Judged from what the actor does, not from what its behaviour claims:
//! an IDM actor that brakes in an emergency leaves its bounds as much as
//! an out-of-bounds adversary does. A reachable-set violation by an actor
//! that had left its bounds is an assumption violation, reported apart
//! from a planner failure.

use serde::Serialize;
use vehicles::KinematicLimits;

use crate::world::WorldView;

/// Time constant of the acceleration filter [s] (the audit's comfort
/// filter: the plant's per-step accelerations carry contact transients).
const ACCEL_FILTER_S: f64 = 0.2;
/// How far beyond a bound an actor must go before it is flagged: the
/// plant's speeds and filtered accelerations carry noise, and a flag
/// replans and is reported. The excursion is then dated from when the
/// actor crossed the bound itself ([`Slack::EXACT`]), so a reachable-set
/// violation of an actor on its way past the slack is not counted against
/// the planner.
#[derive(Debug, Clone, Copy)]
struct Slack {
    /// Factor and offset on the acceleration limits [-, m/s²].
    accel_factor: f64,
    accel_offset_mps2: f64,
    /// On every speed bound [m/s].
    speed_mps: f64,
}

impl Slack {
    const EXACT: Slack = Slack {
        accel_factor: 1.0,
        accel_offset_mps2: 0.0,
        speed_mps: 0.0,
    };
    const FLAG: Slack = Slack {
        accel_factor: 1.1,
        accel_offset_mps2: 0.05,
        speed_mps: 0.15,
    };
}

/// An actor's speed when it was measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Sighting {
    /// [m/s]
    pub speed_mps: f64,
    /// [s]
    pub t_s: f64,
}

/// A declared speed band [m/s].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct SpeedBand {
    pub min_mps: f64,
    pub max_mps: f64,
}

/// One actor's bounds and whether it kept them.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct ActorBounds {
    pub id: String,
    /// Its speed when the planner first knew of it, and when.
    pub first_seen: Option<Sighting>,
    /// Its declared speed band now (`None` while unseen).
    pub band_mps: Option<SpeedBand>,
    /// When it first left its bounds [s]: when it crossed the bound that it
    /// then went past by more than the monitor's slack. And how.
    pub out_of_bounds_s: Option<f64>,
    pub reason: Option<String>,
    #[serde(skip)]
    class: KinematicLimits,
    /// Since when it is beyond one of its bounds, not yet by the slack [s].
    #[serde(skip)]
    beyond_since_s: Option<f64>,
    #[serde(skip)]
    accel_filtered: f64,
    /// The V2X intents instances used over the last horizon, and when [s].
    #[serde(skip)]
    intents: Vec<(f64, planner::reachable::V2xIntent)>,
}

/// The declared bounds of every actor of a run.
#[derive(Debug, Clone, Default)]
pub struct BoundsMonitor {
    pub actors: Vec<ActorBounds>,
    /// Δv of the no-V2X envelope [m/s].
    band_mps: f64,
    /// σ₀ and growth of the V2X uncertainty.
    v2x_sigma: (f64, f64),
    /// How long a V2X intent binds [s] (the LTP's horizon).
    horizon_s: f64,
}

impl BoundsMonitor {
    pub fn new(actors: Vec<(String, KinematicLimits)>, band_mps: f64) -> Self {
        Self {
            actors: actors
                .into_iter()
                .map(|(id, class)| ActorBounds {
                    id,
                    first_seen: None,
                    band_mps: None,
                    out_of_bounds_s: None,
                    reason: None,
                    class,
                    beyond_since_s: None,
                    accel_filtered: 0.0,
                    intents: Vec::new(),
                })
                .collect(),
            band_mps,
            v2x_sigma: (0.0, 0.0),
            horizon_s: 35.0,
        }
    }

    /// The planner's V2X uncertainty: σ₀ [m/s] and its growth [m/s per
    /// s], and its horizon [s].
    pub fn with_v2x_sigma(
        mut self,
        sigma0_mps: f64,
        growth_mps_per_s: f64,
        horizon_s: f64,
    ) -> Self {
        self.v2x_sigma = (sigma0_mps, growth_mps_per_s);
        self.horizon_s = horizon_s;
        self
    }

    /// An instance at `t_s` planned actor `i` with this V2X intent (`None`:
    /// with its no-V2X set).
    pub fn on_intent(
        &mut self,
        i: usize,
        t_s: f64,
        intent: Option<&planner::reachable::V2xIntent>,
    ) {
        let horizon = self.horizon_s;
        if let Some(a) = self.actors.get_mut(i) {
            a.intents.retain(|(t_k, _)| t_s - t_k <= horizon);
            if let Some(x) = intent {
                a.intents.push((t_s, x.clone()));
            }
        }
    }

    /// An LTP instance at `t_s` measured actor `i` at `v_mps`: its band
    /// becomes the intersection with the envelope about that speed (the
    /// envelope alone when they do not meet: it had left its band, which
    /// `after_step` reports).
    pub fn on_measured(&mut self, i: usize, t_s: f64, v_mps: f64) {
        let Some(a) = self.actors.get_mut(i) else {
            return;
        };
        a.first_seen.get_or_insert(Sighting {
            speed_mps: v_mps,
            t_s,
        });
        let class = planner::reachable::ActorLimits::from(&a.class);
        let (lo, hi) = planner::reachable::envelope_band(v_mps, self.band_mps, &class);
        let (min_mps, max_mps) = match a.band_mps {
            Some(b) if lo.max(b.min_mps) <= hi.min(b.max_mps) => {
                (lo.max(b.min_mps), hi.min(b.max_mps))
            }
            _ => (lo, hi),
        };
        a.band_mps = Some(SpeedBand { min_mps, max_mps });
    }

    /// Every actor's declared speed band now [m/s].
    pub fn bands_mps(&self) -> Vec<Option<(f64, f64)>> {
        self.actors
            .iter()
            .map(|a| a.band_mps.map(|b| (b.min_mps, b.max_mps)))
            .collect()
    }

    /// Checks every present actor after a physics step of `dt_s`; returns
    /// the actors that left their bounds at this step, with how.
    pub fn after_step(&mut self, view: &WorldView, dt_s: f64) -> Vec<(String, String)> {
        let mut left = Vec::new();
        for (i, v) in view.present() {
            let a = &mut self.actors[i];
            a.accel_filtered +=
                (v.state.accel_long_mps2 - a.accel_filtered) * dt_s / ACCEL_FILTER_S;
            if a.out_of_bounds_s.is_some() || view.t_s < 1.0 {
                continue;
            }
            let m = Measured {
                t_s: view.t_s,
                speed_mps: v.state.speed_mps,
                accel_mps2: a.accel_filtered,
            };
            if let Some(r) = a.observe(m, self.band_mps, self.v2x_sigma, self.horizon_s) {
                left.push((a.id.clone(), r));
            }
        }
        left
    }

    /// Whether actor `id` had left its bounds by `t_s`.
    /// Whether actor `id` is outside its bounds at `t_s`: flagged by then,
    /// or beyond a bound now on its way past the slack.
    pub fn out_by(&self, id: &str, t_s: f64) -> bool {
        self.actors.iter().any(|a| {
            a.id == id
                && a.out_of_bounds_s
                    .or(a.beyond_since_s)
                    .is_some_and(|t| t <= t_s + 1e-9)
        })
    }
}

/// An actor's motion at one physics step.
#[derive(Debug, Clone, Copy)]
struct Measured {
    /// [s]
    t_s: f64,
    /// [m/s]
    speed_mps: f64,
    /// 0.2 s-filtered [m/s²]
    accel_mps2: f64,
}

impl ActorBounds {
    /// Notes one step of the actor's motion; returns how it left its bounds
    /// when it goes past the monitor's slack at this step. `band_mps` is
    /// the no-V2X envelope's Δv [m/s].
    fn observe(
        &mut self,
        m: Measured,
        band_mps: f64,
        v2x_sigma: (f64, f64),
        horizon_s: f64,
    ) -> Option<String> {
        let beyond = |slack| self.breach(m, slack, band_mps, v2x_sigma, horizon_s);
        if beyond(Slack::EXACT).is_none() {
            self.beyond_since_s = None;
            return None;
        }
        let since = *self.beyond_since_s.get_or_insert(m.t_s);
        let reason = self.breach(m, Slack::FLAG, band_mps, v2x_sigma, horizon_s)?;
        self.out_of_bounds_s = Some(since);
        self.reason = Some(reason.clone());
        Some(reason)
    }

    /// How `m` breaks one of the actor's bounds by more than `slack`.
    fn breach(
        &self,
        m: Measured,
        slack: Slack,
        band_mps: f64,
        v2x_sigma: (f64, f64),
        horizon_s: f64,
    ) -> Option<String> {
        let c = &self.class;
        let (acc, speed) = (m.accel_mps2, m.speed_mps);
        if acc > slack.accel_factor * c.accel_max_mps2 + slack.accel_offset_mps2 {
            return Some(format!(
                "accelerated at {acc:.2} m/s² (class limit {:.2})",
                c.accel_max_mps2
            ));
        }
        if acc < slack.accel_factor * c.accel_min_mps2 - slack.accel_offset_mps2 {
            return Some(format!(
                "braked at {acc:.2} m/s² (class limit {:.2})",
                c.accel_min_mps2
            ));
        }
        if speed > c.speed_max_mps + slack.speed_mps {
            return Some(format!(
                "{speed:.2} m/s above its class's {:.2} m/s",
                c.speed_max_mps
            ));
        }
        if let Some(r) = v2x_breach(self, m.t_s, speed, v2x_sigma, horizon_s, slack.speed_mps) {
            return Some(r);
        }
        let SpeedBand {
            min_mps: lo,
            max_mps: hi,
        } = self.band_mps?;
        (speed < lo - slack.speed_mps || speed > hi + slack.speed_mps).then(|| {
            format!(
                "{speed:.2} m/s outside its band [{lo:.2}, {hi:.2}] m/s (±{band_mps} about every speed it was measured at)"
            )
        })
    }
}

/// Why `speed` at `t_s` breaks one of the actor's V2X intents of the last
/// horizon (`None`: it keeps them, or it has none).
fn v2x_breach(
    a: &ActorBounds,
    t_s: f64,
    speed: f64,
    (sigma0, growth): (f64, f64),
    horizon_s: f64,
    slack_mps: f64,
) -> Option<String> {
    a.intents.iter().find_map(|(t_k, intent)| {
        if t_s - t_k > horizon_s {
            return None;
        }
        let tau = intent.age_s + (t_s - t_k);
        let planned = intent.speed_at(tau)?;
        let sigma = sigma0 + growth * tau;
        ((speed - planned).abs() > sigma + slack_mps).then(|| {
            format!(
                "{speed:.2} m/s off the {planned:.2} m/s of its V2X intent of {t_k:.1} s by more than its uncertainty ±{sigma:.2}"
            )
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A monitor of one actor measured at 5 m/s at 0 s (band ±1 m/s).
    fn one_actor() -> BoundsMonitor {
        let mut m = BoundsMonitor::new(vec![("A".into(), KinematicLimits::paper())], 1.0);
        m.on_measured(0, 0.0, 5.0);
        m
    }

    fn step(m: &mut BoundsMonitor, t_s: f64, speed_mps: f64) -> Option<String> {
        let measured = Measured {
            t_s,
            speed_mps,
            accel_mps2: 0.0,
        };
        let (band, sigma, horizon) = (m.band_mps, m.v2x_sigma, m.horizon_s);
        m.actors[0].observe(measured, band, sigma, horizon)
    }

    #[test]
    fn an_excursion_past_the_slack_dates_from_the_crossing_of_the_bound() {
        let mut m = one_actor();
        assert!(step(&mut m, 1.0, 5.9).is_none());
        assert!(!m.out_by("A", 1.0));
        // Beyond the band (6 m/s), not yet by the slack: out already.
        assert!(step(&mut m, 2.0, 6.1).is_none());
        assert!(m.out_by("A", 2.0));
        assert!(!m.out_by("A", 1.9));
        let reason = step(&mut m, 2.5, 6.2).expect("past the slack");
        assert!(reason.contains("outside its band"), "{reason}");
        assert_eq!(m.actors[0].out_of_bounds_s, Some(2.0));
    }

    #[test]
    fn an_excursion_within_the_slack_that_returns_is_no_breach() {
        let mut m = one_actor();
        assert!(step(&mut m, 1.0, 6.1).is_none());
        assert!(m.out_by("A", 1.0));
        assert!(step(&mut m, 1.5, 5.8).is_none());
        assert!(!m.out_by("A", 1.5));
        assert!(step(&mut m, 3.0, 6.1).is_none());
        assert_eq!(step(&mut m, 3.5, 6.3).map(|_| ()), Some(()));
        assert_eq!(m.actors[0].out_of_bounds_s, Some(3.0));
    }
}
