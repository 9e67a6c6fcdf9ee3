//! The world of a run: the Rapier plant with the road, the ego and every
//! actor as a physical vehicle; stepping it, reading every vehicle back in
//! Frenet coordinates ([`WorldView`]), the footprint clearances, and
//! actors leaving the road at its ends.
//!
//! Reference points: a [`VehicleView`] carries both the rear axle (the
//! NMPC's and the LTP's ego reference, Eq. 18) and the footprint centre
//! (the actors' reference in the TVAPF, Eq. 7) in Frenet coordinates.

use nalgebra::Isometry3;
use plant::driver::{LaneKeepingDriver, Travel};
use plant::{Command, Plant, PlantConfig, VehicleId, VehicleState};
use roads::{Direction, FrenetPoint, Road};
use vehicles::VehicleSpec;

use crate::error::{Error, Result};

/// One vehicle as the world reads it at an instant.
#[derive(Debug, Clone)]
pub struct VehicleView {
    pub id: String,
    pub state: VehicleState,
    /// The footprint box's centre and orientation in the world frame.
    pub footprint: Isometry3<f64>,
    /// Half extents of the box [m].
    pub half_extents_m: [f64; 3],
    /// Frenet coordinates of the rear axle and of the footprint centre
    /// (`None` off Π).
    pub rear: Option<FrenetPoint>,
    pub centre: Option<FrenetPoint>,
    /// Heading relative to Π's tangent at the rear axle [rad].
    pub psi_rad: f64,
    /// Its direction of travel along Π.
    pub direction: Direction,
}

impl VehicleView {
    /// Footprint length and width [m].
    pub fn length_m(&self) -> f64 {
        2.0 * self.half_extents_m[0]
    }

    pub fn width_m(&self) -> f64 {
        2.0 * self.half_extents_m[1]
    }

    /// Velocity along Π, positive towards +s [m/s].
    pub fn speed_along_s_mps(&self) -> f64 {
        self.state.speed_mps * self.psi_rad.cos()
    }
}

/// Every vehicle at an instant; `actors[i]` is the scenario's actor i,
/// `None` once it has left the world.
#[derive(Debug, Clone)]
pub struct WorldView {
    pub t_s: f64,
    pub ego: VehicleView,
    pub actors: Vec<Option<VehicleView>>,
}

impl WorldView {
    /// The actors still in the world, with their index.
    pub fn present(&self) -> impl Iterator<Item = (usize, &VehicleView)> {
        self.actors
            .iter()
            .enumerate()
            .filter_map(|(i, a)| a.as_ref().map(|a| (i, a)))
    }
}

/// What an actor's behaviour asks of its driver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActorCommand {
    /// Longitudinal acceleration, already shaped by the behaviour's own
    /// acceleration and jerk limits [m/s²].
    pub accel_mps2: f64,
    /// Lateral offset of the lane centre to keep [m].
    pub lane_d_m: f64,
}

struct WorldActor {
    id: String,
    vehicle: VehicleId,
    spec: VehicleSpec,
    driver: LaneKeepingDriver,
    direction: Direction,
    /// Last known arc length of the rear axle, the projection's guess [m].
    s_guess: f64,
    present: bool,
}

/// A vehicle to place: its spec, Frenet start (rear axle) and speed.
pub struct Placement<'a> {
    pub id: &'a str,
    pub spec: VehicleSpec,
    pub s_m: f64,
    pub d_m: f64,
    pub direction: Direction,
    pub speed_mps: f64,
}

/// The Rapier plant and the vehicles in it.
pub struct World<'r> {
    road: &'r Road,
    plant: Plant,
    ego: VehicleId,
    ego_spec: VehicleSpec,
    ego_s_guess: f64,
    actors: Vec<WorldActor>,
}

/// An actor whose footprint centre comes this close to an end of Π along
/// its direction of travel leaves the world [m].
const LEAVE_MARGIN_M: f64 = 1.0;

impl<'r> World<'r> {
    /// The plant with the road's surface, the ego and the actors on it.
    pub fn new(
        road: &'r Road,
        physics_dt_s: f64,
        ego: Placement<'_>,
        actors: Vec<Placement<'_>>,
    ) -> Result<Self> {
        let mut plant = Plant::new(
            road,
            PlantConfig {
                dt_s: physics_dt_s,
                ..PlantConfig::default()
            },
        )?;
        let ego_spec = ego.spec.clone();
        let ego_s_guess = ego.s_m;
        let ego_id = place(&mut plant, road, &ego)?;
        let mut placed = Vec::new();
        for a in actors {
            let vehicle = place(&mut plant, road, &a)?;
            let travel = if a.direction == Direction::Opposite {
                Travel::Backward
            } else {
                Travel::Forward
            };
            placed.push(WorldActor {
                id: a.id.to_string(),
                vehicle,
                driver: LaneKeepingDriver::new(a.d_m, travel),
                direction: a.direction,
                s_guess: a.s_m,
                present: true,
                spec: a.spec,
            });
        }
        Ok(Self {
            road,
            plant,
            ego: ego_id,
            ego_spec,
            ego_s_guess,
            actors: placed,
        })
    }

    pub fn road(&self) -> &'r Road {
        self.road
    }

    pub fn ego_spec(&self) -> &VehicleSpec {
        &self.ego_spec
    }

    /// Simulation time [s].
    pub fn time_s(&self) -> f64 {
        self.plant.time_s()
    }

    pub fn dt_s(&self) -> f64 {
        self.plant.config().dt_s
    }

    /// Reads every vehicle back; an error when the ego is off Π.
    pub fn view(&mut self) -> Result<WorldView> {
        let t_s = self.time_s();
        let ego = self.vehicle_view(self.ego, "ego", Direction::Same, self.ego_s_guess);
        let rear = ego.rear.ok_or_else(|| Error::Run {
            t_s,
            message: "ego off the road (no projection onto Π)".into(),
        })?;
        self.ego_s_guess = rear.s;
        let mut actors = Vec::with_capacity(self.actors.len());
        for k in 0..self.actors.len() {
            let a = &self.actors[k];
            if !a.present {
                actors.push(None);
                continue;
            }
            let v = self.vehicle_view(a.vehicle, &a.id, a.direction, a.s_guess);
            if let Some(r) = v.rear {
                self.actors[k].s_guess = r.s;
            }
            actors.push(Some(v));
        }
        Ok(WorldView { t_s, ego, actors })
    }

    fn vehicle_view(
        &self,
        id: VehicleId,
        name: &str,
        direction: Direction,
        s_guess: f64,
    ) -> VehicleView {
        let state = self.plant.state(id);
        let (footprint, half) = self.plant.footprint(id);
        let foot = (self.road.path)
            .to_frenet_near_foot(state.x, state.y, s_guess)
            .ok();
        let rear = foot.map(|(f, _)| f);
        let c = footprint.translation.vector;
        let centre = self
            .road
            .to_frenet_near(c.x, c.y, rear.map_or(s_guess, |r| r.s))
            .ok();
        let heading = match foot {
            Some((_, q)) => q.heading,
            None => self
                .road
                .path
                .heading(s_guess.clamp(0.0, self.road.length())),
        };
        VehicleView {
            id: name.to_string(),
            state,
            footprint,
            half_extents_m: half,
            rear,
            centre,
            psi_rad: roads::wrap_angle(state.yaw_rad - heading),
            direction,
        }
    }

    /// Sets the ego's actuator command.
    pub fn command_ego(&mut self, command: Command) {
        self.plant.set_command(self.ego, command);
    }

    /// Hands actor `i`'s behaviour command to its driver (lane keeping by
    /// pure pursuit of the commanded lane centre); `rear` is its rear
    /// axle's Frenet point in the view of this step, if it has one.
    pub fn command_actor(&mut self, i: usize, cmd: ActorCommand, rear: Option<FrenetPoint>) {
        let a = &mut self.actors[i];
        if !a.present {
            return;
        }
        let state = self.plant.state(a.vehicle);
        a.driver.lane_d_m = cmd.lane_d_m;
        let command = a
            .driver
            .command_exact(self.road, &a.spec, &state, rear, cmd.accel_mps2);
        self.plant.set_command(a.vehicle, command);
    }

    /// One physics step.
    pub fn step(&mut self) {
        self.plant.step();
    }

    /// The ego's footprint clearance to every present actor [m], by index;
    /// for an actor whose clearance a cheap bound puts above
    /// `exact_below_m`, that bound ([`plant::Plant::clearance_above_m`]).
    pub fn ego_clearances(&self, exact_below_m: f64) -> Vec<(usize, f64)> {
        self.present_actors()
            .map(|(i, a)| {
                let d = self
                    .plant
                    .clearance_above_m(self.ego, a.vehicle, exact_below_m);
                (i, d)
            })
            .collect()
    }

    /// Footprint clearances between pairs of present actors that are close
    /// enough to touch (centre distance within the sum of their half
    /// diagonals plus `margin_m`) [m].
    pub fn actor_clearances(&self, margin_m: f64) -> Vec<(usize, usize, f64)> {
        let present: Vec<(usize, &WorldActor)> = self.present_actors().collect();
        let mut out = Vec::new();
        for (k, &(i, a)) in present.iter().enumerate() {
            let (pa, ha) = self.plant.footprint(a.vehicle);
            for &(j, b) in &present[k + 1..] {
                let (pb, hb) = self.plant.footprint(b.vehicle);
                let reach = ha[0].hypot(ha[1]) + hb[0].hypot(hb[1]) + margin_m;
                let dist = (pa.translation.vector - pb.translation.vector).xy().norm();
                if dist <= reach {
                    out.push((i, j, self.plant.clearance_m(a.vehicle, b.vehicle)));
                }
            }
        }
        out
    }

    fn present_actors(&self) -> impl Iterator<Item = (usize, &WorldActor)> {
        self.actors.iter().enumerate().filter(|(_, a)| a.present)
    }

    /// Takes out of the world every actor that reached an end of the road
    /// along its direction of travel (or lost Π); returns their indices.
    pub fn remove_departed(&mut self, view: &WorldView) -> Vec<usize> {
        let length = self.road.length();
        let mut gone = Vec::new();
        for (i, v) in view.present() {
            let half = 0.5 * v.length_m();
            let leaving = match v.centre {
                None => true,
                Some(c) => match v.direction {
                    Direction::Opposite => c.s <= half + LEAVE_MARGIN_M,
                    _ => c.s >= length - half - LEAVE_MARGIN_M,
                },
            };
            if leaving {
                self.plant.remove_vehicle(self.actors[i].vehicle);
                self.actors[i].present = false;
                gone.push(i);
            }
        }
        gone
    }
}

/// Places a vehicle at rest on the road surface at its Frenet start.
fn place(plant: &mut Plant, road: &Road, p: &Placement<'_>) -> Result<VehicleId> {
    let c = road
        .path
        .to_cartesian(p.s_m, p.d_m)
        .map_err(|e| Error::Run {
            t_s: 0.0,
            message: format!("placing {}: {e}", p.id),
        })?;
    let backwards = p.direction == Direction::Opposite;
    let yaw = c.heading + if backwards { std::f64::consts::PI } else { 0.0 };
    let pose = plant.ground_pose(&p.spec, c.x, c.y, yaw)?;
    Ok(plant.add_vehicle(p.spec.clone(), pose, p.speed_mps)?)
}
