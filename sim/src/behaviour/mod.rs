//! How actors drive: each actor's [`ActorBehaviour`] turns what it sees
//! (its own state and the traffic around it, [`Traffic`]) into a command
//! for its driver (an acceleration and a lane to keep), and says what it
//! would broadcast over V2X (its speed plan).
//!
//! Implementations: [`idm::Idm`], traffic that follows the vehicle ahead
//! in its lane with the Intelligent Driver Model (the default), and
//! [`scripted::Scripted`], speed changes on triggers layered on the IDM's
//! interaction term so a scripted actor never rear-ends either.

pub mod idm;
pub mod scripted;

use roads::{Direction, Road};
use vehicles::{KinematicLimits, VehicleSpec};

use crate::scenario::ActorSetup;
use crate::world::{ActorCommand, VehicleView, WorldView};

/// The behaviour a scenario gives an actor: IDM traffic, with its scripted
/// speed changes on top when it has any. Its class limits are its
/// vehicle's (Table 1 for the shipped ones).
pub fn for_actor(setup: &ActorSetup, spec: &VehicleSpec) -> Box<dyn ActorBehaviour> {
    let (limits, emergency) = (spec.limits, spec.emergency_decel_mps2);
    if setup.changes.is_empty() {
        Box::new(idm::Idm::new(
            &setup.idm,
            limits,
            emergency,
            setup.d,
            setup.speed_mps,
        ))
    } else {
        Box::new(scripted::Scripted::new(
            setup.changes.clone(),
            &setup.idm,
            limits,
            emergency,
            setup.d,
            setup.speed_mps,
        ))
    }
}

/// Everything an actor's behaviour may look at.
pub struct Traffic<'a> {
    pub road: &'a Road,
    pub view: &'a WorldView,
    /// Simulation time [s].
    pub t_s: f64,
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
    /// broadcast over V2X.
    fn speed_plan(&self, me: &VehicleView) -> Vec<[f64; 2]>;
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
