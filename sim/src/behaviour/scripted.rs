//! Scripted speed changes: "accelerate at a to v when t ≥ T" or "... when
//! the ego comes within D" (the paper's L1 and O1). Between changes the
//! actor tracks its target speed with a proportional law saturated at the
//! change's acceleration, so a scripted actor accelerates at exactly the
//! acceleration its script states; the IDM's interaction term caps that
//! behind a leader (min of the two), so it never rears-ends either.
//!
//! A change may break the actor's class limits (an adversarial actor
//! accelerating at 2.5 m/s² with Table 1's 0.9): its limits are raised to
//! what the script asks, and the audit reports the reachable sets it
//! breaks.

use super::idm;
use super::{ActorBehaviour, Driving, Traffic};
use crate::scenario::{SpeedChange, Trigger};
use crate::world::{ActorCommand, VehicleView};

/// Gain of the speed-tracking law [1/s].
const SPEED_GAIN_PER_S: f64 = 0.8;

#[derive(Debug, Clone)]
pub struct Scripted {
    target_mps: f64,
    accel_mps2: f64,
    pending: Vec<SpeedChange>,
    drive: Driving,
}

impl Scripted {
    /// Scripted `changes` on top of `drive`, starting at `initial_speed_mps`.
    pub fn new(changes: Vec<SpeedChange>, drive: Driving, initial_speed_mps: f64) -> Self {
        Self {
            target_mps: initial_speed_mps,
            accel_mps2: drive.limits.accel_max_mps2,
            pending: changes,
            drive,
        }
    }

    /// Fires the changes whose trigger holds now.
    fn fire(&mut self, me: &VehicleView, traffic: &Traffic<'_>) {
        let ego_s = traffic.view.ego.rear.map(|r| r.s);
        let my_s = me.rear.map(|r| r.s);
        let t = traffic.t_s;
        let mut fired = Vec::new();
        self.pending.retain(|ch| {
            let fire = match ch.trigger {
                Trigger::AtTime(at) => t >= at,
                Trigger::EgoWithin(dist) => match (ego_s, my_s) {
                    (Some(e), Some(m)) => (m - e).abs() <= dist,
                    _ => false,
                },
            };
            if fire {
                fired.push(ch.clone());
            }
            !fire
        });
        for ch in fired {
            self.target_mps = ch.speed_mps;
            self.accel_mps2 = ch.accel_mps2.abs();
            let l = &mut self.drive.limits;
            l.accel_max_mps2 = l.accel_max_mps2.max(self.accel_mps2);
            l.accel_min_mps2 = l.accel_min_mps2.min(-self.accel_mps2);
            l.jerk_max_mps3 = l.jerk_max_mps3.max(10.0 * self.accel_mps2);
            l.jerk_min_mps3 = l.jerk_min_mps3.min(-10.0 * self.accel_mps2);
        }
    }
}

impl ActorBehaviour for Scripted {
    fn command(&mut self, me: &VehicleView, traffic: &Traffic<'_>, dt_s: f64) -> ActorCommand {
        self.fire(me, traffic);
        let v = me.state.speed_mps;
        let free =
            (SPEED_GAIN_PER_S * (self.target_mps - v)).clamp(-self.accel_mps2, self.accel_mps2);
        let desired = self.drive.capped(free, me, traffic);
        self.drive.command(desired, dt_s)
    }

    fn speed_plan(&self, me: &VehicleView) -> Option<Vec<[f64; 2]>> {
        Some(idm::ramp_plan(
            me.state.speed_mps.max(0.0),
            self.target_mps,
            self.accel_mps2,
        ))
    }
}
