//! Safety metrics that validation engineers compare across tools,
//! reported per run and not verdict inputs: the time to collision with the
//! actor ahead in the ego's path (nuPlan's TTC metric), and the RSS
//! longitudinal and lateral safe distances (Shalev-Shwartz, Shammah and
//! Shashua, "On a Formal Model of Safe and Scalable Self-driving Cars",
//! 2017, Defs. 1, 4 and 6).
//!
//! Every vehicle is taken at its footprint's centre in Frenet
//! coordinates, with its footprint's length and width, and its velocity
//! split along and across Π.

use schemars::JsonSchema;
use serde::Serialize;

/// nuPlan's TTC look-ahead: a TTC beyond it is not a conflict [s].
pub const TTC_LOOK_AHEAD_S: f64 = 3.0;
/// nuPlan flags a TTC below this [s].
pub const TTC_THRESHOLD_S: f64 = 0.95;
/// Episodes kept per metric (the count and total time cover them all).
const MAX_EPISODES: usize = 50;

/// One vehicle as the metrics see it (built every physics step, so it
/// borrows its id).
#[derive(Debug, Clone)]
pub struct Body<'a> {
    pub id: &'a str,
    /// Footprint centre [m].
    pub s_m: f64,
    pub d_m: f64,
    /// Velocity along Π (positive towards +s) and across it (positive
    /// left) [m/s].
    pub v_s_mps: f64,
    pub v_d_mps: f64,
    /// Footprint [m].
    pub length_m: f64,
    pub width_m: f64,
}

/// The RSS parameters (the same for the ego and every actor).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
pub struct RssParams {
    /// Response time ρ [s].
    pub response_time_s: f64,
    /// Longitudinal acceleration during the response, a_max,accel [m/s²].
    pub accel_max_mps2: f64,
    /// Braking the rear vehicle is sure to manage, a_min,brake [m/s²].
    pub brake_min_mps2: f64,
    /// Braking the front vehicle may apply, a_max,brake [m/s²].
    pub brake_max_mps2: f64,
    /// Braking of a vehicle in its own lane facing an oncoming one,
    /// a_min,brake,correct [m/s²].
    pub brake_min_correct_mps2: f64,
    /// Lateral acceleration during the response, a_lat,max,accel [m/s²].
    pub lat_accel_max_mps2: f64,
    /// Lateral braking, a_lat,min,brake [m/s²].
    pub lat_brake_min_mps2: f64,
    /// Lateral fluctuation margin μ [m].
    pub lat_margin_m: f64,
}

impl Default for RssParams {
    /// Values of the size used in the RSS literature for passenger cars.
    fn default() -> Self {
        Self {
            response_time_s: 0.5,
            accel_max_mps2: 3.5,
            brake_min_mps2: 4.0,
            brake_max_mps2: 8.0,
            brake_min_correct_mps2: 3.0,
            lat_accel_max_mps2: 0.2,
            lat_brake_min_mps2: 0.8,
            lat_margin_m: 0.1,
        }
    }
}

/// One stretch of time a metric was violated with one actor.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct Episode {
    pub actor: String,
    /// [s]
    pub start_t_s: f64,
    pub end_t_s: f64,
    /// The worst value within it (TTC [s]; RSS: the actual distance [m]).
    pub worst: f64,
    /// RSS: the safe distance at the worst moment [m] (TTC: the threshold).
    pub required: f64,
    /// When the worst value was reached [s].
    pub worst_t_s: f64,
}

/// The time to collision with the actor ahead in the ego's path.
#[derive(Debug, Clone, Default, PartialEq, Serialize, JsonSchema)]
pub struct Ttc {
    /// [s]
    pub look_ahead_s: f64,
    /// [s]
    pub threshold_s: f64,
    /// The smallest TTC within the look-ahead, when and with whom
    /// (`None`: no actor ahead in the path was ever that close in time).
    pub min_s: Option<f64>,
    pub min_t_s: Option<f64>,
    pub min_actor: Option<String>,
    /// Total time below the threshold [s], and its episodes.
    pub below_threshold_s: f64,
    pub episodes: Vec<Episode>,
}

/// Time spent closer than an RSS safe distance.
#[derive(Debug, Clone, Default, PartialEq, Serialize, JsonSchema)]
pub struct RssViolations {
    /// Total time in violation [s].
    pub time_s: f64,
    /// Episodes (at most 50 kept; `time_s` covers all).
    pub episode_count: usize,
    pub episodes: Vec<Episode>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, JsonSchema)]
pub struct Rss {
    pub params: Option<RssParams>,
    /// Against an actor ahead whose footprint overlaps the ego's across Π
    /// (in its path): same direction (the ego behind, Def. 1) or oncoming
    /// (the ego out of its lane, Def. 4).
    pub longitudinal: RssViolations,
    /// Against an actor beside the ego (footprints overlapping along Π),
    /// Def. 6.
    pub lateral: RssViolations,
}

/// The run's metrics, in `audit.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, JsonSchema)]
pub struct Metrics {
    pub ttc: Ttc,
    pub rss: Rss,
}

/// Open episodes by actor, and the closed ones.
#[derive(Default)]
struct Episodes {
    open: Vec<Episode>,
    closed: Vec<Episode>,
    count: usize,
    time_s: f64,
}

impl Episodes {
    /// At `t`, the metric with `actor` is `value` against `required`
    /// (`None`: not violated); lower values are worse.
    fn step(&mut self, t: f64, dt: f64, actor: &str, violated: Option<(f64, f64)>) {
        let open = self.open.iter().position(|e| e.actor == actor);
        match (violated, open) {
            (Some((value, required)), Some(i)) => {
                let e = &mut self.open[i];
                e.end_t_s = t;
                if value < e.worst {
                    (e.worst, e.required, e.worst_t_s) = (value, required, t);
                }
                self.time_s += dt;
            }
            (Some((value, required)), None) => {
                self.count += 1;
                self.time_s += dt;
                self.open.push(Episode {
                    actor: actor.into(),
                    start_t_s: t,
                    end_t_s: t,
                    worst: value,
                    required,
                    worst_t_s: t,
                });
            }
            (None, Some(i)) => {
                let e = self.open.swap_remove(i);
                if self.closed.len() < MAX_EPISODES {
                    self.closed.push(e);
                }
            }
            (None, None) => {}
        }
    }

    fn finish(mut self) -> (Vec<Episode>, usize, f64) {
        for e in self.open.drain(..) {
            if self.closed.len() < MAX_EPISODES {
                self.closed.push(e);
            }
        }
        self.closed
            .sort_by(|a, b| a.start_t_s.total_cmp(&b.start_t_s));
        (self.closed, self.count, self.time_s)
    }
}

/// Accumulates the metrics over a run's physics steps.
#[derive(Default)]
pub struct MetricsMonitor {
    pub params: RssParams,
    ttc_min: Option<(f64, f64, String)>,
    ttc: Episodes,
    long: Episodes,
    lat: Episodes,
}

/// Gap between two footprints along Π and across it [m] (negative:
/// overlapping in that direction).
fn gaps(a: &Body<'_>, b: &Body<'_>) -> (f64, f64) {
    (
        (a.s_m - b.s_m).abs() - 0.5 * (a.length_m + b.length_m),
        (a.d_m - b.d_m).abs() - 0.5 * (a.width_m + b.width_m),
    )
}

/// Distance covered while accelerating at `a` for ρ from `v`, then braking
/// at `b` to a stop (all along one axis, v ≥ 0).
fn respond_then_brake(v: f64, a: f64, b: f64, rho: f64) -> f64 {
    let v_rho = v + rho * a;
    v * rho + 0.5 * a * rho * rho + v_rho * v_rho / (2.0 * b)
}

/// Def. 1: the safe distance of a rear vehicle at `v_rear` behind a front
/// one at `v_front`, both driving the same way [m].
pub fn rss_same_direction(p: &RssParams, v_rear: f64, v_front: f64) -> f64 {
    let v_rear = v_rear.max(0.0);
    let v_front = v_front.max(0.0);
    let d = respond_then_brake(
        v_rear,
        p.accel_max_mps2,
        p.brake_min_mps2,
        p.response_time_s,
    ) - v_front * v_front / (2.0 * p.brake_max_mps2);
    d.max(0.0)
}

/// Def. 4: two vehicles driving towards each other, the first in its own
/// lane (braking at a_min,brake,correct), the second not [m].
pub fn rss_opposite(p: &RssParams, v_correct: f64, v_other: f64) -> f64 {
    let rho = p.response_time_s;
    respond_then_brake(
        v_correct.abs(),
        p.accel_max_mps2,
        p.brake_min_correct_mps2,
        rho,
    ) + respond_then_brake(v_other.abs(), p.accel_max_mps2, p.brake_min_mps2, rho)
}

/// Def. 6: the lateral safe distance between a vehicle on the left with
/// lateral velocity `v_left` and one on the right with `v_right` (both
/// positive towards the left) [m].
pub fn rss_lateral(p: &RssParams, v_left: f64, v_right: f64) -> f64 {
    let (rho, a, b) = (
        p.response_time_s,
        p.lat_accel_max_mps2,
        p.lat_brake_min_mps2,
    );
    // Displacements towards the right (towards the other vehicle for the
    // left one), each vehicle first moving its worst way for ρ, then
    // braking its lateral velocity to zero.
    let worst = |v: f64, a: f64| {
        let v_rho = v + rho * a;
        0.5 * (v + v_rho) * rho + v_rho * v_rho.abs() / (2.0 * b)
    };
    let left_moves_right = worst(-v_left, a);
    let right_moves_right = worst(-v_right, -a);
    p.lat_margin_m + (left_moves_right - right_moves_right).max(0.0)
}

impl MetricsMonitor {
    /// One physics step of `dt` ending at `t`, the ego driving towards +s.
    pub fn on_step(
        &mut self,
        t: f64,
        dt: f64,
        ego: &Body<'_>,
        actors: &[Body<'_>],
        ego_in_own_lane: bool,
    ) {
        for a in actors {
            let (gap_s, gap_d) = gaps(ego, a);
            let ahead = a.s_m > ego.s_m;
            let in_path = gap_d < 0.0 && ahead;
            self.ttc_step(t, dt, ego, a, in_path.then_some(gap_s));
            let long = (in_path && gap_s > 0.0)
                .then(|| {
                    let required = if a.v_s_mps >= 0.0 {
                        rss_same_direction(&self.params, ego.v_s_mps, a.v_s_mps)
                    } else if ego_in_own_lane {
                        rss_opposite(&self.params, ego.v_s_mps, a.v_s_mps)
                    } else {
                        rss_opposite(&self.params, a.v_s_mps, ego.v_s_mps)
                    };
                    (gap_s < required).then_some((gap_s, required))
                })
                .flatten();
            self.long.step(t, dt, a.id, long);
            let lat = (gap_s < 0.0 && gap_d > 0.0)
                .then(|| {
                    let (left, right) = if ego.d_m > a.d_m { (ego, a) } else { (a, ego) };
                    let required = rss_lateral(&self.params, left.v_d_mps, right.v_d_mps);
                    (gap_d < required).then_some((gap_d, required))
                })
                .flatten();
            self.lat.step(t, dt, a.id, lat);
        }
    }

    /// The TTC with an actor ahead in the path `gap_s` away [m].
    fn ttc_step(&mut self, t: f64, dt: f64, ego: &Body<'_>, a: &Body<'_>, gap_s: Option<f64>) {
        let closing = ego.v_s_mps - a.v_s_mps;
        let ttc = gap_s
            .filter(|_| closing > 1e-6)
            .map(|g| g.max(0.0) / closing)
            .filter(|&ttc| ttc <= TTC_LOOK_AHEAD_S);
        if let Some(ttc) = ttc {
            if self.ttc_min.as_ref().is_none_or(|m| ttc < m.0) {
                self.ttc_min = Some((ttc, t, a.id.to_string()));
            }
        }
        let below = ttc
            .filter(|&x| x < TTC_THRESHOLD_S)
            .map(|x| (x, TTC_THRESHOLD_S));
        self.ttc.step(t, dt, a.id, below);
    }

    pub fn finish(self) -> Metrics {
        let (episodes, _, below) = self.ttc.finish();
        let (min_s, min_t_s, min_actor) = match self.ttc_min {
            Some((v, t, a)) => (Some(v), Some(t), Some(a)),
            None => (None, None, None),
        };
        let violations = |e: Episodes| {
            let (episodes, episode_count, time_s) = e.finish();
            RssViolations {
                time_s,
                episode_count,
                episodes,
            }
        };
        Metrics {
            ttc: Ttc {
                look_ahead_s: TTC_LOOK_AHEAD_S,
                threshold_s: TTC_THRESHOLD_S,
                min_s,
                min_t_s,
                min_actor,
                below_threshold_s: below,
                episodes,
            },
            rss: Rss {
                params: Some(self.params),
                longitudinal: violations(self.long),
                lateral: violations(self.lat),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(id: &str, s_m: f64, d_m: f64, v_s_mps: f64) -> Body<'_> {
        Body {
            id,
            s_m,
            d_m,
            v_s_mps,
            v_d_mps: 0.0,
            length_m: 4.5,
            width_m: 1.8,
        }
    }

    #[test]
    fn the_safe_distances_follow_the_definitions() {
        let p = RssParams::default();
        // Def. 1 by hand: 10 m/s behind a car at 10 m/s.
        let v_rho = 10.0 + 0.5 * 3.5;
        let by_hand = 10.0 * 0.5 + 0.5 * 3.5 * 0.25 + v_rho * v_rho / 8.0 - 100.0 / 16.0;
        assert!((rss_same_direction(&p, 10.0, 10.0) - by_hand).abs() < 1e-12);
        // A much faster front car needs no distance.
        assert_eq!(rss_same_direction(&p, 2.0, 30.0), 0.0);
        // Def. 4 is symmetric in speed magnitude but not in roles.
        assert!(rss_opposite(&p, 10.0, -5.0) > rss_opposite(&p, 5.0, -10.0) - 10.0);
        // Def. 6: at rest, the margin plus the response's drift.
        let at_rest = rss_lateral(&p, 0.0, 0.0);
        assert!(at_rest > p.lat_margin_m && at_rest < 0.3, "{at_rest}");
        // Moving apart needs less than moving together.
        assert!(rss_lateral(&p, 0.5, -0.5) < rss_lateral(&p, -0.5, 0.5));
    }

    #[test]
    fn closing_on_a_slow_lead_gives_a_ttc_and_an_rss_episode() {
        let mut m = MetricsMonitor::default();
        let dt = 0.1;
        // Ego at 12 m/s closing on a lead at 2 m/s from 30 m (centres).
        for k in 0..25 {
            let t = k as f64 * dt;
            let ego = body("ego", 12.0 * t, 0.0, 12.0);
            let lead = body("L1", 30.0 + 2.0 * t, 0.2, 2.0);
            m.on_step(t, dt, &ego, &[lead], true);
        }
        let out = m.finish();
        // Gap at t: 30 − 4.5 − 10 t; TTC = gap / 10.
        let last_gap: f64 = 30.0 - 4.5 - 10.0 * 2.4;
        assert!((out.ttc.min_s.unwrap() - last_gap / 10.0).abs() < 1e-9);
        assert_eq!(out.ttc.min_actor.as_deref(), Some("L1"));
        assert_eq!(out.ttc.episodes.len(), 1);
        assert!(out.ttc.below_threshold_s > 0.5);
        let long = &out.rss.longitudinal;
        assert_eq!(long.episode_count, 1);
        assert_eq!(long.episodes[0].start_t_s, 0.0);
        assert!(out.rss.lateral.episodes.is_empty());
    }

    #[test]
    fn a_car_beside_is_lateral_and_one_in_the_other_lane_is_not_in_the_path() {
        let mut m = MetricsMonitor::default();
        let ego = body("ego", 0.0, 0.0, 10.0);
        // Beside, 0.1 m apart: laterally unsafe; ahead in the next lane: neither.
        let beside = body("B", 1.0, 1.9, 10.0);
        let next_lane = body("N", 20.0, 3.5, 0.0);
        m.on_step(0.0, 0.1, &ego, &[beside, next_lane], true);
        let out = m.finish();
        assert_eq!(out.rss.lateral.episode_count, 1);
        assert_eq!(out.rss.lateral.episodes[0].actor, "B");
        assert_eq!(out.rss.longitudinal.episode_count, 0);
        assert_eq!(out.ttc.min_s, None);
    }
}
