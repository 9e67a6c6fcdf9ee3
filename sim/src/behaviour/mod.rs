//! How actors drive: each actor's [`ActorBehaviour`] turns what it sees
//! (its own state and the traffic around it, [`Traffic`]) into a command
//! for its driver (an acceleration and a lane to keep), and says what it
//! would broadcast over V2X (its speed plan).
//!
//! Implementations, selected per actor in a scenario (`behaviour = {
//! kind = ... }`, [`BehaviourSetup`]):
//! - [`idm::Idm`]: traffic that follows the vehicle ahead in its lane with
//!   the Intelligent Driver Model (the default);
//! - [`scripted::Scripted`]: speed changes on triggers, layered on the
//!   IDM's interaction term so a scripted actor never rear-ends either;
//! - [`bounded::Bounded`]: random admissible speed profiles and
//!   adversaries that steer towards the ego's worst case, inside the
//!   actor's declared bounds; with wider limits, the out-of-bounds class;
//! - [`replay::Replay`]: a recorded trajectory (a CommonRoad dynamic
//!   obstacle).

pub mod bounded;
pub mod idm;
pub mod replay;
pub mod scripted;

use planner::PlannerConfig;
use roads::{Direction, Road};
use serde::{Deserialize, Serialize};
use vehicles::{KinematicLimits, VehicleSpec};

use crate::rng::Rng;
use crate::scenario::ActorSetup;
use crate::world::{ActorCommand, VehicleView, WorldView};

/// How an adversary picks its acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    /// `lead` for an actor driving the ego's way, `oncoming` otherwise.
    #[default]
    Auto,
    /// Ahead of the ego: accelerates at its limit when the ego pulls out,
    /// brakes at its limit when the ego is close behind it in its lane.
    Lead,
    /// Accelerates at its limit towards the ego while the ego is out of
    /// its own lane.
    Oncoming,
    /// Switches between its acceleration extremes at every LTP instant.
    Switching,
}

/// An actor's behaviour as a scenario states it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum BehaviourSetup {
    /// IDM traffic, with the actor's scripted `changes` on top.
    #[default]
    Traffic,
    /// A random admissible speed profile: piecewise-constant accelerations
    /// drawn uniformly within the class bounds, each held for a time drawn
    /// from `hold_s` [s], the speed kept within the declared band.
    Random {
        #[serde(default = "default_hold_s")]
        hold_s: [f64; 2],
    },
    /// Inside the declared bounds, steering towards the ego's worst case.
    Adversarial {
        #[serde(default)]
        strategy: Strategy,
    },
    /// An adversary with limits beyond its class (faster than the class's
    /// maximum speed, harder acceleration or braking) and no speed band:
    /// the reachable sets are not meant to hold for it.
    OutOfBounds {
        #[serde(default)]
        strategy: Strategy,
        speed_max_mps: Option<f64>,
        accel_max_mps2: Option<f64>,
        accel_min_mps2: Option<f64>,
    },
    /// A recorded trajectory: [t s, s m, d m, v m/s] knots of the rear
    /// axle along Π, replayed whatever the traffic does.
    Replay { states: Vec<[f64; 4]> },
}

fn default_hold_s() -> [f64; 2] {
    [1.0, 5.0]
}

impl BehaviourSetup {
    /// Whether the actor claims to keep within its declared bounds.
    pub fn in_bounds(&self) -> bool {
        !matches!(self, BehaviourSetup::OutOfBounds { .. })
    }

    /// Checks ranges; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            BehaviourSetup::Replay { states }
                if states.is_empty()
                    || states.iter().any(|k| k.iter().any(|v| !v.is_finite()))
                    || states.windows(2).any(|w| w[1][0] <= w[0][0]) =>
            {
                return Err("states: need finite knots in increasing time".into());
            }
            BehaviourSetup::Random { hold_s }
                if !(hold_s[0].is_finite() && hold_s[0] > 0.0 && hold_s[1] >= hold_s[0]) =>
            {
                return Err(format!("hold_s: need 0 < lo ≤ hi, got {hold_s:?}"));
            }
            BehaviourSetup::OutOfBounds {
                speed_max_mps,
                accel_max_mps2,
                accel_min_mps2,
                ..
            } => {
                for (name, v, ok) in [
                    (
                        "speed_max_mps",
                        speed_max_mps,
                        (|v: f64| v > 0.0) as fn(f64) -> bool,
                    ),
                    ("accel_max_mps2", accel_max_mps2, |v| v > 0.0),
                    ("accel_min_mps2", accel_min_mps2, |v| v < 0.0),
                ] {
                    if let Some(v) = v {
                        if !(v.is_finite() && ok(*v)) {
                            return Err(format!("{name}: out of range, got {v}"));
                        }
                    }
                }
            }
            _ => {}
        }
        Ok(())
    }
}

/// The behaviour of scenario actor `index`: its class limits are its
/// vehicle's (Table 1 for the shipped ones); its declared speed band is
/// the one the audit holds it to (`crate::bounds`); `seed` is the run's.
pub fn for_actor(
    index: usize,
    setup: &ActorSetup,
    spec: &VehicleSpec,
    planner: &PlannerConfig,
    seed: u64,
) -> Box<dyn ActorBehaviour> {
    let (limits, emergency) = (spec.limits, spec.emergency_decel_mps2);
    let bounded = |kind, limits| {
        Box::new(bounded::Bounded::new(
            bounded::Setup {
                index,
                kind,
                limits,
                band_mps: Some(planner.envelope_speed_dev_mps),
                emergency_decel_mps2: emergency,
                lane_d_m: setup.d,
                initial_speed_mps: setup.speed_mps,
                idm: &setup.idm,
            },
            Rng::stream(seed, &format!("actor {index}")),
        )) as Box<dyn ActorBehaviour>
    };
    let driving = || Driving::new(&setup.idm, limits, emergency, setup.d, setup.speed_mps);
    match &setup.behaviour {
        BehaviourSetup::Traffic if setup.changes.is_empty() => Box::new(idm::Idm::new(driving())),
        BehaviourSetup::Traffic => Box::new(scripted::Scripted::new(
            setup.changes.clone(),
            driving(),
            setup.speed_mps,
        )),
        BehaviourSetup::Random { hold_s } => bounded(bounded::Kind::Random(*hold_s), limits),
        BehaviourSetup::Replay { states } => Box::new(replay::Replay::new(
            states.clone(),
            travel_sign(setup.direction),
            limits,
        )),
        BehaviourSetup::Adversarial { strategy } => {
            bounded(bounded::Kind::Adversary(*strategy), limits)
        }
        BehaviourSetup::OutOfBounds {
            strategy,
            speed_max_mps,
            accel_max_mps2,
            accel_min_mps2,
        } => {
            let wide = KinematicLimits {
                speed_max_mps: speed_max_mps.unwrap_or(limits.speed_max_mps),
                accel_max_mps2: accel_max_mps2.unwrap_or(limits.accel_max_mps2),
                accel_min_mps2: accel_min_mps2.unwrap_or(limits.accel_min_mps2),
                jerk_max_mps3: limits
                    .jerk_max_mps3
                    .max(10.0 * accel_max_mps2.unwrap_or(0.0)),
                jerk_min_mps3: limits
                    .jerk_min_mps3
                    .min(10.0 * accel_min_mps2.unwrap_or(0.0)),
                ..limits
            };
            Box::new(bounded::Bounded::new(
                bounded::Setup {
                    index,
                    kind: bounded::Kind::Adversary(*strategy),
                    limits: wide,
                    band_mps: None,
                    emergency_decel_mps2: emergency.max(-wide.accel_min_mps2),
                    lane_d_m: setup.d,
                    initial_speed_mps: setup.speed_mps,
                    idm: &setup.idm,
                },
                Rng::stream(seed, &format!("actor {index}")),
            ))
        }
    }
}

/// Everything an actor's behaviour may look at.
pub struct Traffic<'a> {
    pub road: &'a Road,
    pub view: &'a WorldView,
    /// Simulation time [s].
    pub t_s: f64,
    /// Whether an LTP instance runs at this step.
    pub ltp_instant: bool,
    /// For each scenario actor, its declared speed band [m/s] (`None`
    /// while unseen; see `crate::bounds`).
    pub bands_mps: &'a [Option<(f64, f64)>],
}

/// The vehicle an actor follows: the nearest one ahead along its direction
/// of travel whose footprint overlaps its lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leader {
    /// Bumper-to-bumper gap along Π [m].
    pub gap_m: f64,
    /// The leader's speed along the follower's direction of travel [m/s]
    /// (negative for a vehicle coming head-on).
    pub speed_mps: f64,
}

/// An actor's behaviour, stepped every physics step.
pub trait ActorBehaviour: Send {
    /// The command for the next step: `me` is this actor (present in the
    /// world), `lane_d_m` the centre of the lane it drives in.
    fn command(&mut self, me: &VehicleView, traffic: &Traffic<'_>, dt_s: f64) -> ActorCommand;

    /// Its current speed plan, [t s from now, v m/s] knots, as it would
    /// broadcast over V2X (`None`: it broadcasts nothing).
    fn speed_plan(&self, me: &VehicleView) -> Option<Vec<[f64; 2]>>;
}

impl Traffic<'_> {
    /// The leader of `me` driving in the lane centred at `lane_d_m`
    /// (`lane_width_m` wide), among the other present vehicles, ego
    /// included.
    pub fn leader(&self, me: &VehicleView, lane_d_m: f64, lane_width_m: f64) -> Option<Leader> {
        let c = me.centre?;
        let sign = travel_sign(me.direction);
        std::iter::once(&self.view.ego)
            .chain(self.view.present().map(|(_, v)| v))
            .filter(|o| o.id != me.id)
            .filter_map(|o| {
                let oc = o.centre?;
                let in_lane = (oc.d - lane_d_m).abs() < 0.5 * (lane_width_m + o.width_m());
                let ahead = sign * (oc.s - c.s);
                (in_lane && ahead > 0.0).then(|| Leader {
                    gap_m: ahead - 0.5 * (me.length_m() + o.length_m()),
                    speed_mps: sign * o.speed_along_s_mps(),
                })
            })
            .min_by(|a, b| a.gap_m.total_cmp(&b.gap_m))
    }

    /// Width of the lane that holds `d` at the actor's position [m].
    pub fn lane_width_m(&self, me: &VehicleView, d: f64) -> f64 {
        let s = me
            .centre
            .map_or(0.0, |c| c.s)
            .clamp(0.0, self.road.length());
        self.road
            .cross_section(s)
            .lane_at(d)
            .map_or(4.0, |l| l.width())
    }
}

/// +1 for travel towards +s, −1 towards −s.
pub fn travel_sign(direction: Direction) -> f64 {
    if direction == Direction::Opposite {
        -1.0
    } else {
        1.0
    }
}

/// What every behaviour drives with: the lane it keeps, its limits, its
/// IDM (for the vehicle ahead) and its jerk-limited acceleration.
#[derive(Debug, Clone)]
pub struct Driving {
    pub model: idm::Model,
    pub limits: KinematicLimits,
    pub emergency_decel_mps2: f64,
    /// Lane centre it keeps [m].
    pub lane_d_m: f64,
    jerk: JerkLimited,
}

impl Driving {
    pub fn new(
        params: &idm::IdmParams,
        limits: KinematicLimits,
        emergency_decel_mps2: f64,
        lane_d_m: f64,
        initial_speed_mps: f64,
    ) -> Self {
        Self {
            model: idm::Model::new(params, &limits, initial_speed_mps),
            limits,
            emergency_decel_mps2,
            lane_d_m,
            jerk: JerkLimited::default(),
        }
    }

    /// The vehicle it follows.
    pub fn leader(&self, me: &VehicleView, traffic: &Traffic<'_>) -> Option<Leader> {
        let width = traffic.lane_width_m(me, self.lane_d_m);
        traffic.leader(me, self.lane_d_m, width)
    }

    /// `desired` capped behind a leader by the IDM's interaction term, so
    /// no behaviour rear-ends.
    pub fn capped(&self, desired: f64, me: &VehicleView, traffic: &Traffic<'_>) -> f64 {
        match self.leader(me, traffic) {
            Some(l) => {
                let v = me.state.speed_mps;
                desired.min(self.model.a_mps2 * (1.0 - self.model.interaction(v, &l)))
            }
            None => desired,
        }
    }

    /// The driver's command: `desired` shaped by the limits (an emergency
    /// beyond them, `idm::shape`).
    pub fn command(&mut self, desired: f64, dt_s: f64) -> ActorCommand {
        ActorCommand {
            accel_mps2: idm::shape(
                &mut self.jerk,
                desired,
                &self.limits,
                self.emergency_decel_mps2,
                dt_s,
            ),
            lane_d_m: self.lane_d_m,
        }
    }
}

/// Shapes a desired acceleration into what a driver does: within the
/// acceleration bounds, changing no faster than the jerk bound.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JerkLimited {
    /// The last acceleration applied [m/s²].
    pub accel_mps2: f64,
}

impl JerkLimited {
    /// The next acceleration towards `desired` over `dt` [s].
    pub fn next(&mut self, desired: f64, limits: &KinematicLimits, dt: f64) -> f64 {
        let jerk =
            (desired - self.accel_mps2).clamp(limits.jerk_min_mps3 * dt, limits.jerk_max_mps3 * dt);
        self.accel_mps2 =
            (self.accel_mps2 + jerk).clamp(limits.accel_min_mps2, limits.accel_max_mps2);
        self.accel_mps2
    }
}
