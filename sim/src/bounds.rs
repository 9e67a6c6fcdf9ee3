//! Whether each actor keeps to its declared bounds: what the planner
//! assumes of it without V2X (Eqs. 8–10 with committed sets,
//! `planner::committed`): its class's acceleration limits, and a speed
//! within the class's speed range and within ±Δv of every speed an LTP
//! instance measured it at — its band, the intersection of those
//! envelopes, only shrinks.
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

/// One actor's bounds and whether it kept them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActorBounds {
    pub id: String,
    /// Its speed when the planner first knew of it, and when [m/s, s].
    pub first_seen: Option<(f64, f64)>,
    /// Its declared speed band now [m/s] (`None` while unseen).
    pub band_mps: Option<(f64, f64)>,
    /// When it first left its bounds [s], and how.
    pub out_of_bounds_s: Option<f64>,
    pub reason: Option<String>,
    #[serde(skip)]
    class: KinematicLimits,
    #[serde(skip)]
    accel_filtered: f64,
}

/// The declared bounds of every actor of a run.
#[derive(Debug, Clone, Default)]
pub struct BoundsMonitor {
    pub actors: Vec<ActorBounds>,
    /// Δv of the no-V2X envelope [m/s].
    band_mps: f64,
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
                })
                .collect(),
            band_mps,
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
        a.first_seen.get_or_insert((v_mps, t_s));
        let class = planner::reachable::ActorLimits {
            speed_min_mps: a.class.speed_min_mps,
            speed_max_mps: a.class.speed_max_mps,
            accel_min_mps2: a.class.accel_min_mps2,
            accel_max_mps2: a.class.accel_max_mps2,
        };
        let (lo, hi) = planner::reachable::envelope_band(v_mps, self.band_mps, &class);
        a.band_mps = Some(match a.band_mps {
            Some((blo, bhi)) if lo.max(blo) <= hi.min(bhi) => (lo.max(blo), hi.min(bhi)),
            _ => (lo, hi),
        });
    }

    /// Every actor's declared speed band now [m/s].
    pub fn bands_mps(&self) -> Vec<Option<(f64, f64)>> {
        self.actors.iter().map(|a| a.band_mps).collect()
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
            } else {
                a.band_mps.and_then(|(lo, hi)| {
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
