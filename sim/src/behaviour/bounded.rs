//! Actors that test the planner inside their declared bounds: a random
//! admissible speed profile, or an adversary that steers towards the ego's
//! worst case (DESIGN.md §7).
//!
//! The declared bounds are what the planner assumes of an actor without
//! V2X (`crate::bounds`): its class's acceleration limits, and a speed
//! within its band, the intersection of the no-V2X envelopes (±Δv) about
//! every speed an LTP instance measured it at. Until it is seen an actor
//! holds its initial speed. Within the band a behaviour picks a target
//! acceleration; approaching the band's edge it eases off (a proportional
//! law towards the edge), and behind a leader the IDM's interaction term
//! caps it, so even an adversary never rear-ends. Adversaries do not
//! broadcast over V2X: an intent they would not keep is outside any bound.
//!
//! With limits wider than its class and no band, the same adversary is the
//! out-of-bounds class (faster than the class maximum, harder braking).

use roads::Direction;
use vehicles::KinematicLimits;

use super::idm::IdmParams;
use super::{ActorBehaviour, Driving, Strategy, Traffic};
use crate::rng::Rng;
use crate::world::{ActorCommand, VehicleView};

/// Gain of the law that keeps the speed within the band [1/s].
const BAND_GAIN_PER_S: f64 = 0.8;

/// A lead brakes when the ego, in its lane behind it, is within its
/// comfortable stopping distance plus this margin [m].
const CLOSE_MARGIN_M: f64 = 10.0;

/// A lead accelerates while the ego, out of its own lane, is within this
/// distance along s (behind, alongside or just ahead) [m].
const OVERTAKE_WINDOW_M: f64 = 60.0;

/// What picks the target acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// Uniform accelerations held for a time uniform in [lo, hi] [s].
    Random([f64; 2]),
    Adversary(Strategy),
}

/// How to build a [`Bounded`] behaviour.
pub struct Setup<'a> {
    /// The actor's index in the scenario.
    pub index: usize,
    pub kind: Kind,
    /// Its acceleration and speed limits.
    pub limits: KinematicLimits,
    /// Whether it keeps to its declared band (`None` for the out-of-bounds
    /// class: the whole speed range of `limits`).
    pub band_mps: Option<f64>,
    pub emergency_decel_mps2: f64,
    pub lane_d_m: f64,
    pub initial_speed_mps: f64,
    pub idm: &'a IdmParams,
}

#[derive(Debug, Clone)]
pub struct Bounded {
    index: usize,
    kind: Kind,
    band_mps: Option<f64>,
    initial_speed_mps: f64,
    drive: Driving,
    rng: Rng,
    /// The random profile's current acceleration and when it changes.
    random_accel_mps2: f64,
    hold_until_s: f64,
    /// The switching adversary's current extreme.
    high: bool,
}

impl Bounded {
    pub fn new(s: Setup<'_>, rng: Rng) -> Self {
        Self {
            index: s.index,
            kind: s.kind,
            drive: Driving::new(
                s.idm,
                s.limits,
                s.emergency_decel_mps2,
                s.lane_d_m,
                s.initial_speed_mps,
            ),
            band_mps: s.band_mps,
            initial_speed_mps: s.initial_speed_mps,
            rng,
            random_accel_mps2: 0.0,
            hold_until_s: f64::NEG_INFINITY,
            high: false,
        }
    }

    /// The speed band [lo, hi] the actor keeps now [m/s].
    fn band(&self, traffic: &Traffic<'_>) -> (f64, f64) {
        let l = &self.drive.limits;
        let (min, max) = (l.speed_min_mps, l.speed_max_mps);
        match (
            self.band_mps,
            traffic.bands_mps.get(self.index).copied().flatten(),
        ) {
            (None, _) => (min, max),
            (Some(_), Some((lo, hi))) => (lo.max(min), hi.min(max).max(lo.max(min))),
            (Some(_), None) => {
                let v0 = self.initial_speed_mps.clamp(min, max);
                (v0, v0)
            }
        }
    }

    /// The acceleration the behaviour aims for, before the band and the
    /// leader.
    fn target(&mut self, me: &VehicleView, traffic: &Traffic<'_>) -> f64 {
        let (a_min, a_max) = (
            self.drive.limits.accel_min_mps2,
            self.drive.limits.accel_max_mps2,
        );
        let strategy = match self.kind {
            Kind::Random(hold) => {
                if traffic.t_s >= self.hold_until_s {
                    self.random_accel_mps2 = self.rng.uniform(a_min, a_max);
                    self.hold_until_s = traffic.t_s + self.rng.uniform(hold[0], hold[1]);
                }
                return self.random_accel_mps2;
            }
            Kind::Adversary(Strategy::Auto) if me.direction == Direction::Opposite => {
                Strategy::Oncoming
            }
            Kind::Adversary(Strategy::Auto) => Strategy::Lead,
            Kind::Adversary(s) => s,
        };
        let ego = EgoSituation::of(me, traffic);
        match strategy {
            Strategy::Switching => {
                if traffic.ltp_instant {
                    self.high = !self.high;
                }
                if self.high {
                    a_max
                } else {
                    a_min
                }
            }
            Strategy::Oncoming if ego.out_of_lane => a_max,
            Strategy::Lead if ego.out_of_lane && ego.along_m.abs() < OVERTAKE_WINDOW_M => a_max,
            Strategy::Lead if ego.close_behind => a_min,
            _ => 0.0,
        }
    }
}

/// Where the ego is, as an adversary sees it.
struct EgoSituation {
    /// The ego's rear axle is outside its own lane (pulled out to overtake).
    out_of_lane: bool,
    /// Ego minus actor along the actor's travel [m].
    along_m: f64,
    /// The ego is in the actor's lane behind it, within its comfortable
    /// stopping distance plus a margin.
    close_behind: bool,
}

impl EgoSituation {
    fn of(me: &VehicleView, traffic: &Traffic<'_>) -> Self {
        let ego = &traffic.view.ego;
        let (Some(e), Some(c)) = (ego.rear, me.centre) else {
            return Self {
                out_of_lane: false,
                along_m: f64::INFINITY,
                close_behind: false,
            };
        };
        let home = traffic
            .road
            .cross_section(e.s.clamp(0.0, traffic.road.length()))
            .rightmost_lane(Direction::Same, |_| true)
            .copied();
        let out_of_lane = home.is_some_and(|l| !l.contains(e.d));
        let sign = super::travel_sign(me.direction);
        let along_m = sign * (e.s - c.s);
        let width = traffic.lane_width_m(me, c.d);
        let in_my_lane = (e.d - c.d).abs() < 0.5 * width;
        let v = ego.state.speed_mps.max(0.0);
        let gap = -along_m - 0.5 * me.length_m() - ego.half_extents_m[0] * 2.0;
        let stopping = v * v / (2.0 * 0.9) + CLOSE_MARGIN_M;
        Self {
            out_of_lane,
            along_m,
            close_behind: in_my_lane && along_m < 0.0 && gap < stopping,
        }
    }
}

impl ActorBehaviour for Bounded {
    fn command(&mut self, me: &VehicleView, traffic: &Traffic<'_>, dt_s: f64) -> ActorCommand {
        let v = me.state.speed_mps;
        let (lo, hi) = self.band(traffic);
        let target = self.target(me, traffic);
        let within = target.clamp(BAND_GAIN_PER_S * (lo - v), BAND_GAIN_PER_S * (hi - v));
        let desired = self.drive.capped(within, me, traffic);
        self.drive.command(desired, dt_s)
    }

    fn speed_plan(&self, _me: &VehicleView) -> Option<Vec<[f64; 2]>> {
        None
    }
}
