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
/// Slack on the acceleration limits: factor and offset [-, m/s²].
const ACCEL_FACTOR: f64 = 1.1;
const ACCEL_OFFSET_MPS2: f64 = 0.05;
/// Slack on the speed band [m/s].
const SPEED_TOL_MPS: f64 = 0.15;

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
    /// When it first left its bounds [s], and how.
    pub out_of_bounds_s: Option<f64>,
    pub reason: Option<String>,
    #[serde(skip)]
    class: KinematicLimits,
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
        let dv = self.band_mps;
        let mut left = Vec::new();
        for (i, v) in view.present() {
            let a = &mut self.actors[i];
            a.accel_filtered +=
                (v.state.accel_long_mps2 - a.accel_filtered) * dt_s / ACCEL_FILTER_S;
            if a.out_of_bounds_s.is_some() || view.t_s < 1.0 {
                continue;
            }
            let c = &a.class;
            let acc = a.accel_filtered;
            let speed = v.state.speed_mps;
            let reason = if acc > ACCEL_FACTOR * c.accel_max_mps2 + ACCEL_OFFSET_MPS2 {
                Some(format!(
                    "accelerated at {acc:.2} m/s² (class limit {:.2})",
                    c.accel_max_mps2
                ))
            } else if acc < ACCEL_FACTOR * c.accel_min_mps2 - ACCEL_OFFSET_MPS2 {
                Some(format!(
                    "braked at {acc:.2} m/s² (class limit {:.2})",
                    c.accel_min_mps2
                ))
            } else if speed > c.speed_max_mps + SPEED_TOL_MPS {
                Some(format!(
                    "{speed:.2} m/s above its class's {:.2} m/s",
                    c.speed_max_mps
                ))
            } else if let Some(r) = v2x_breach(a, view.t_s, speed, self.v2x_sigma, self.horizon_s) {
                Some(r)
            } else {
                a.band_mps.and_then(|SpeedBand { min_mps: lo, max_mps: hi }| {
                    (speed < lo - SPEED_TOL_MPS || speed > hi + SPEED_TOL_MPS).then(|| {
                        format!(
                            "{speed:.2} m/s outside its band [{lo:.2}, {hi:.2}] m/s (±{dv} about every speed it was measured at)"
                        )
                    })
                })
            };
            if let Some(r) = reason {
                a.out_of_bounds_s = Some(view.t_s);
                a.reason = Some(r.clone());
                left.push((a.id.clone(), r));
            }
        }
        left
    }

    /// Whether actor `id` had left its bounds by `t_s`.
    pub fn out_by(&self, id: &str, t_s: f64) -> bool {
        self.actors
            .iter()
            .any(|a| a.id == id && a.out_of_bounds_s.is_some_and(|t| t <= t_s + 1e-9))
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
) -> Option<String> {
    a.intents.iter().find_map(|(t_k, intent)| {
        if t_s - t_k > horizon_s {
            return None;
        }
        let tau = intent.age_s + (t_s - t_k);
        let planned = intent.speed_at(tau)?;
        let sigma = sigma0 + growth * tau;
        ((speed - planned).abs() > sigma + SPEED_TOL_MPS).then(|| {
            format!(
                "{speed:.2} m/s off the {planned:.2} m/s of its V2X intent of {t_k:.1} s by more than its uncertainty ±{sigma:.2}"
            )
        })
    })
}
