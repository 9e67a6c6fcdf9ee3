//! The physics plant: a Rapier world with the road surface as a fixed
//! triangle mesh and every vehicle (ego and actors alike) as a rigid
//! chassis on four ray-cast wheels (`DynamicRayCastVehicleController`),
//! driven through the actuator loops of [`actuators`].
//!
//! The paper closed its loop on MATLAB's Vehicle Dynamics Blockset; this is
//! tvapf's stand-in. Its fidelity against the kinematic single-track model
//! is checked in `tests/plant_validation.rs`.
//!
//! The plant also answers the one geometric question the rest of the loop
//! asks of Parry, [`Plant::clearance_m`]: how far apart two vehicles'
//! footprints are. Nothing outside this crate touches Rapier or Parry.

pub mod actuators;
pub mod convert;
pub mod driver;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d::control::{DynamicRayCastVehicleController, WheelTuning};
use rapier3d::glamx::{Mat3, Vec3};
use rapier3d::parry::partitioning::{Bvh, BvhBuildStrategy};
use rapier3d::parry::query;
use rapier3d::parry::shape::Cuboid;
use rapier3d::prelude::{
    ColliderBuilder, ColliderHandle, MassProperties, PhysicsWorld, QueryFilter, QueryPipelineMut,
    Ray, RigidBodyBuilder, RigidBodyHandle, RigidBodySet,
};

pub use actuators::{Command, LongitudinalActuator, SpeedLoopGains, SteeringActuator};
use vehicles::VehicleSpec;
use vehicles::GRAVITY_MPS2;

/// Settings of the physics world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantConfig {
    /// Physics step [s] (100 Hz by default).
    pub dt_s: f64,
    /// Tessellation of the road collider.
    pub mesh: roads::MeshOptions,
    pub speed_loop: SpeedLoopGains,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.01,
            mesh: roads::MeshOptions::default(),
            speed_loop: SpeedLoopGains::default(),
        }
    }
}

/// Why the plant could not be built or a vehicle placed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error("road surface: {0}")]
    Road(#[from] roads::RoadError),
    #[error("road surface mesh rejected by the physics engine: {0}")]
    Mesh(String),
    #[error("vehicle {name}: no road surface under ({x:.2}, {y:.2})")]
    NoGround { name: String, x: f64, y: f64 },
    #[error("vehicle {name}: non-finite start state")]
    NonFinite { name: String },
}

/// Index of a vehicle in its [`Plant`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub struct VehicleId(pub usize);

/// What the plant's sensors report of one vehicle.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct VehicleState {
    /// Rear-axle centre on the ground, world frame [m].
    pub x: f64,
    /// [m]
    pub y: f64,
    /// [m]
    pub z: f64,
    /// Heading ψ of the body X axis in the ground plane [rad].
    pub yaw_rad: f64,
    /// Nose-up pitch [rad].
    pub pitch_rad: f64,
    /// Right-side-down roll [rad].
    pub roll_rad: f64,
    /// Forward speed along the heading [m/s] (in planar motion the same at
    /// every point of the body's axis, the rear axle included).
    pub speed_mps: f64,
    /// Single-track steering angle δ of the actuator [rad].
    pub steer_rad: f64,
    /// [rad/s]
    pub yaw_rate_rps: f64,
    /// Longitudinal acceleration of the centre of mass [m/s²].
    pub accel_long_mps2: f64,
    /// Lateral acceleration of the centre of mass, positive left [m/s²].
    pub accel_lat_mps2: f64,
    /// How many wheels touch the ground.
    pub wheels_in_contact: usize,
}

impl VehicleState {
    /// χ = [x, y, ψ, v, δ] of Eq. (18).
    pub fn chi(&self) -> [f64; 5] {
        [self.x, self.y, self.yaw_rad, self.speed_mps, self.steer_rad]
    }
}

struct PlantVehicle {
    spec: VehicleSpec,
    body: RigidBodyHandle,
    controller: DynamicRayCastVehicleController,
    command: Command,
    longitudinal: LongitudinalActuator,
    steering: SteeringActuator,
    /// Per wheel of the controller: +1 left steered, −1 right steered, 0
    /// not steered.
    steer_side: Vec<i8>,
    driven: Vec<bool>,
    /// Velocity of the centre of mass one step ago [m/s].
    last_velocity: Vector3<f64>,
    accel: Vector3<f64>,
    /// What the sensors read at the end of the last step (or on arrival):
    /// the actuator loops, the world's view and the actors' drivers all
    /// read it once a step, and measuring it is six transcendental
    /// functions.
    state: VehicleState,
    /// Taken out of the world ([`Plant::remove_vehicle`]): its body is gone.
    removed: bool,
}

/// [`Plant::state`] of `v` from its body, actuators and wheels.
fn measure(v: &PlantVehicle, bodies: &RigidBodySet) -> VehicleState {
    let body = &bodies[v.body];
    let iso = convert::isometry(body.position());
    let (roll, pitch, _) = iso.rotation.euler_angles();
    let forward = iso.rotation * Vector3::x();
    let yaw = forward.y.atan2(forward.x);
    let heading = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let left = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    let rear_axle = iso * Point3::origin();
    // Forward speed of the body at the height of its centre of mass:
    // the rear-axle ground point would add the pitch motion of the
    // suspension to it.
    let vel = Vector3::from(convert::from_vec3(body.linvel()));
    let omega = Vector3::from(convert::from_vec3(body.angvel()));
    VehicleState {
        x: rear_axle.x,
        y: rear_axle.y,
        z: rear_axle.z,
        yaw_rad: yaw,
        pitch_rad: -pitch,
        roll_rad: roll,
        speed_mps: vel.dot(&heading),
        steer_rad: v.steering.angle_rad,
        yaw_rate_rps: omega.z,
        accel_long_mps2: v.accel.dot(&heading),
        accel_lat_mps2: v.accel.dot(&left),
        wheels_in_contact: v
            .controller
            .wheels()
            .iter()
            .filter(|w| w.raycast_info().is_in_contact)
            .count(),
    }
}

/// Slope of the road under a car [rad, uphill positive], from the contact
/// points of its front and rear wheels: the grade the speed loop feeds
/// forward (the body's own pitch would add the suspension's squat).
fn road_grade(controller: &DynamicRayCastVehicleController, steer_side: &[i8]) -> Option<f64> {
    let (mut front, mut rear) = ((Vector3::zeros(), 0.0), (Vector3::zeros(), 0.0));
    for (w, side) in controller.wheels().iter().zip(steer_side) {
        let info = w.raycast_info();
        if !info.is_in_contact {
            return None;
        }
        let p = Vector3::from(convert::from_vec3(info.contact_point_ws));
        let acc = if *side != 0 { &mut front } else { &mut rear };
        acc.0 += p;
        acc.1 += 1.0;
    }
    if front.1 == 0.0 || rear.1 == 0.0 {
        return None;
    }
    let d = front.0 / front.1 - rear.0 / rear.1;
    Some(d.z.atan2(d.x.hypot(d.y)))
}

/// The Rapier world with the road and the vehicles.
pub struct Plant {
    physics: PhysicsWorld,
    road: ColliderHandle,
    /// A tree over the road collider alone, for the wheels' rays: they look
    /// for the ground only, and the broad phase's tree of every vehicle
    /// cost them a third of their time.
    road_tree: Bvh,
    vehicles: Vec<PlantVehicle>,
    config: PlantConfig,
    /// Physics steps taken (time is counted in steps, so it does not
    /// drift by rounding).
    steps: u64,
}

impl Plant {
    /// A world holding `road`'s surface.
    pub fn new(road: &roads::Road, config: PlantConfig) -> Result<Self, PlantError> {
        let mesh = road.surface_mesh(&config.mesh)?;
        let vertices = mesh.vertices.iter().map(|v| convert::vec3(*v)).collect();
        let collider = ColliderBuilder::trimesh(vertices, mesh.triangles.clone())
            .map_err(|e| PlantError::Mesh(e.to_string()))?
            .friction(0.9)
            .build();
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vec3::new(0.0, 0.0, -GRAVITY_MPS2 as f32);
        physics.integration_parameters.dt = config.dt_s as f32;
        let road = physics.colliders.insert(collider);
        // One empty step builds the broad phase, for every other query.
        physics.step();
        let road_aabb = physics.colliders[road].compute_aabb();
        let road_tree = Bvh::from_iter(
            BvhBuildStrategy::default(),
            [(road.into_raw_parts().0 as usize, road_aabb)],
        );
        Ok(Self {
            physics,
            road,
            road_tree,
            vehicles: Vec::new(),
            config,
            steps: 0,
        })
    }

    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// Simulation time [s].
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.config.dt_s
    }

    /// The pose of a car's chassis frame (rear-axle centre on the ground)
    /// resting on the road with its rear axle at (x, y), heading `yaw`:
    /// ground height and slope from rays at both axles and both sides.
    pub fn ground_pose(
        &self,
        spec: &VehicleSpec,
        x: f64,
        y: f64,
        yaw: f64,
    ) -> Result<Isometry3<f64>, PlantError> {
        if !(x.is_finite() && y.is_finite() && yaw.is_finite()) {
            return Err(PlantError::NonFinite {
                name: spec.name.clone(),
            });
        }
        let (c, s) = (yaw.cos(), yaw.sin());
        let l = spec.wheelbase_m;
        let half_track = 0.5 * spec.track_rear_m;
        let ground = |dx: f64, dy: f64| {
            let (px, py) = (x + c * dx - s * dy, y + s * dx + c * dy);
            self.ground_height(px, py).ok_or(PlantError::NoGround {
                name: spec.name.clone(),
                x: px,
                y: py,
            })
        };
        let (rl, rr) = (ground(0.0, half_track)?, ground(0.0, -half_track)?);
        let front = ground(l, 0.0)?;
        let rear = 0.5 * (rl + rr);
        let pitch = -((front - rear) / l).atan();
        let roll = ((rl - rr) / (2.0 * half_track)).atan();
        Ok(Isometry3::from_parts(
            Translation3::new(x, y, rear),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        ))
    }

    /// Height of the road surface under (x, y) [m], if there is road there.
    /// A ray down exactly onto an edge of the surface mesh can slip
    /// between its triangles: a miss is tried again 1 mm to each side.
    pub fn ground_height(&self, x: f64, y: f64) -> Option<f64> {
        const NUDGE_M: f64 = 1e-3;
        [
            (0.0, 0.0),
            (NUDGE_M, NUDGE_M),
            (-NUDGE_M, NUDGE_M),
            (NUDGE_M, -NUDGE_M),
            (-NUDGE_M, -NUDGE_M),
        ]
        .iter()
        .find_map(|(dx, dy)| self.ray_down(x + dx, y + dy))
    }

    fn ray_down(&self, x: f64, y: f64) -> Option<f64> {
        let road = &self.physics.colliders[self.road];
        let ray = Ray::new(
            Vec3::new(x as f32, y as f32, 1.0e4),
            Vec3::new(0.0, 0.0, -1.0),
        );
        road.shape()
            .cast_ray(road.position(), &ray, 2.0e4, true)
            .map(|toi| 1.0e4 - f64::from(toi))
    }

    /// Places a vehicle with its chassis frame at `pose` (see
    /// [`Plant::ground_pose`]) moving forward at `speed` [m/s].
    pub fn add_vehicle(
        &mut self,
        spec: VehicleSpec,
        pose: Isometry3<f64>,
        speed_mps: f64,
    ) -> Result<VehicleId, PlantError> {
        if !(pose.translation.vector.iter().all(|v| v.is_finite()) && speed_mps.is_finite()) {
            return Err(PlantError::NonFinite { name: spec.name });
        }
        let m = spec.mass_kg;
        let i = spec.inertia_kgm2;
        #[rustfmt::skip]
        let inertia = Mat3::from_cols_array(&[
            i[0] as f32, i[3] as f32, i[4] as f32,
            i[3] as f32, i[1] as f32, i[5] as f32,
            i[4] as f32, i[5] as f32, i[2] as f32,
        ]);
        let forward = pose.rotation * Vector3::x();
        let body = RigidBodyBuilder::dynamic()
            .pose(convert::pose(&pose))
            .additional_mass_properties(MassProperties::with_inertia_matrix(
                convert::vec3(spec.com_m),
                m as f32,
                inertia,
            ))
            .linvel(convert::vec3((forward * speed_mps).into()))
            .can_sleep(false)
            .build();
        let body = self.physics.bodies.insert(body);
        let fp = spec.footprint;
        let chassis = ColliderBuilder::cuboid(
            0.5 * fp.size_m[0] as f32,
            0.5 * fp.size_m[1] as f32,
            0.5 * fp.size_m[2] as f32,
        )
        .translation(convert::vec3(fp.centre_m))
        .density(0.0)
        .friction(0.7)
        .build();
        let (colliders, bodies) = (&mut self.physics.colliders, &mut self.physics.bodies);
        colliders.insert_with_parent(chassis, body, bodies);
        // Rapier folds the mass properties in at the next step; the wheel
        // forces of that step need them now (a zero mass makes the rolling
        // friction of a car at rest NaN).
        bodies[body].recompute_mass_properties_from_colliders(colliders);

        // Bullet's suspension force is stiffness·compression·chassis mass
        // per wheel, so k = ω²/4 gives the whole car heave frequency f.
        let sus = spec.suspension;
        let omega = 2.0 * std::f64::consts::PI * sus.frequency_hz;
        let k = omega * omega / 4.0;
        let c = sus.damping_ratio * omega / 2.0;
        let tuning = WheelTuning {
            suspension_stiffness: k as f32,
            suspension_compression: c as f32,
            suspension_damping: c as f32,
            max_suspension_travel: sus.travel_m as f32,
            // Bullet resolves each wheel's side impulse on its own, which
            // acts like a compliant tyre: the yaw-rate deficit against the
            // kinematic model is 1.3 % at 1.0 and 0.8 % at 2.0; 4.0 rings.
            side_friction_stiffness: 2.0,
            friction_slip: spec.tyre_friction as f32,
            max_suspension_force: (2.0 * m * GRAVITY_MPS2) as f32,
        };
        let mut controller = DynamicRayCastVehicleController::new(body);
        controller.index_up_axis = 2;
        controller.index_forward_axis = 0;
        let front_share = spec.com_m[0] / spec.wheelbase_m;
        let n_front = spec.wheels.iter().filter(|w| w.steered).count() as f64;
        let n_rear = spec.wheels.len() as f64 - n_front;
        let mut steer_side = Vec::new();
        let mut driven = Vec::new();
        for w in &spec.wheels {
            let share = if w.steered {
                front_share / n_front
            } else {
                (1.0 - front_share) / n_rear
            };
            // Mount the spring so that it sits at its static length when the
            // wheel centre is at its URDF height.
            let static_compression = share * GRAVITY_MPS2 / k;
            let mount = [
                w.centre_m[0],
                w.centre_m[1],
                w.centre_m[2] + sus.rest_length_m - static_compression,
            ];
            controller.add_wheel(
                convert::vec3(mount),
                Vec3::new(0.0, 0.0, -1.0),
                Vec3::new(0.0, -1.0, 0.0),
                sus.rest_length_m as f32,
                w.radius_m as f32,
                &tuning,
            );
            steer_side.push(match (w.steered, w.centre_m[1] >= 0.0) {
                (false, _) => 0,
                (true, true) => 1,
                (true, false) => -1,
            });
            driven.push(w.max_drive_torque_nm > 0.0);
        }
        let velocity = forward * speed_mps;
        self.vehicles.push(PlantVehicle {
            longitudinal: LongitudinalActuator::new(self.config.speed_loop),
            spec,
            body,
            controller,
            command: Command::default(),
            steering: SteeringActuator::default(),
            steer_side,
            driven,
            last_velocity: velocity,
            accel: Vector3::zeros(),
            state: VehicleState::default(),
            removed: false,
        });
        let id = VehicleId(self.vehicles.len() - 1);
        self.vehicles[id.0].state = measure(&self.vehicles[id.0], &self.physics.bodies);
        Ok(id)
    }

    pub fn vehicle_count(&self) -> usize {
        self.vehicles.len()
    }

    /// Takes a vehicle out of the world (an actor that reached the end of
    /// the road): its body and collider are removed, so it neither collides
    /// nor is stepped again. Its id stays valid for [`Plant::is_present`];
    /// every other query on it is a programming error and panics.
    pub fn remove_vehicle(&mut self, id: VehicleId) {
        let v = &mut self.vehicles[id.0];
        if v.removed {
            return;
        }
        v.removed = true;
        self.physics.remove_body(v.body);
    }

    /// Whether the vehicle is still in the world.
    pub fn is_present(&self, id: VehicleId) -> bool {
        !self.vehicles[id.0].removed
    }

    fn present(&self, id: VehicleId) -> &PlantVehicle {
        let v = &self.vehicles[id.0];
        assert!(!v.removed, "vehicle {} was removed from the plant", id.0);
        v
    }

    pub fn spec(&self, id: VehicleId) -> &VehicleSpec {
        &self.vehicles[id.0].spec
    }

    /// Sets what the vehicle's actuators aim for from the next step on.
    pub fn set_command(&mut self, id: VehicleId, command: Command) {
        self.vehicles[id.0].command = command;
    }

    pub fn command(&self, id: VehicleId) -> Command {
        self.vehicles[id.0].command
    }

    /// Advances the world by one physics step: actuator loops, wheel rays
    /// and forces, road loads, then Rapier's step.
    pub fn step(&mut self) {
        let dt = self.config.dt_s;
        for k in 0..self.vehicles.len() {
            if self.vehicles[k].removed {
                continue;
            }
            let state = self.vehicles[k].state;
            let v = &mut self.vehicles[k];
            let grade = road_grade(&v.controller, &v.steer_side).unwrap_or(0.0);
            let forces =
                v.longitudinal
                    .update(&v.spec, v.command.accel_mps2, state.speed_mps, grade, dt);
            let delta = v.steering.update(&v.spec, v.command.steer_rad, dt);
            let (left, right) =
                actuators::ackermann(delta, v.spec.wheelbase_m, v.spec.track_front_m);
            let n_driven = v.driven.iter().filter(|d| **d).count().max(1) as f64;
            let n_wheels = v.driven.len() as f64;
            for (i, wheel) in v.controller.wheels_mut().iter_mut().enumerate() {
                wheel.steering = match v.steer_side[i] {
                    1 => left as f32,
                    -1 => right as f32,
                    _ => 0.0,
                };
                let (engine, brake) = if forces.hold {
                    (0.0, v.spec.max_brake_force_n / n_wheels * dt)
                } else if forces.total_n >= 0.0 {
                    (
                        if v.driven[i] {
                            forces.total_n / n_driven
                        } else {
                            0.0
                        },
                        0.0,
                    )
                } else if state.speed_mps > actuators::HOLD_SPEED_MPS {
                    // Braking while rolling forward: a force against the motion.
                    (forces.total_n / n_wheels, 0.0)
                } else {
                    (0.0, -forces.total_n / n_wheels * dt)
                };
                wheel.engine_force = engine as f32;
                wheel.brake = brake as f32;
            }
            let body = &mut self.physics.bodies[v.body];
            body.reset_forces(false);
            let forward = convert::from_vec3(body.position().rotation * Vec3::X);
            let resist = v.spec.resistance.force_n(v.spec.mass_kg, state.speed_mps);
            body.add_force(convert::vec3(forward.map(|f| -f * resist)), false);
            let queries = QueryPipelineMut {
                dispatcher: self.physics.narrow_phase.query_dispatcher(),
                bvh: &self.road_tree,
                bodies: &mut self.physics.bodies,
                colliders: &mut self.physics.colliders,
                filter: QueryFilter::only_fixed(),
            };
            v.controller.update_vehicle(dt as f32, queries);
        }
        self.physics.step();
        self.steps += 1;
        for v in self.vehicles.iter_mut().filter(|v| !v.removed) {
            let vel = Vector3::from(convert::from_vec3(self.physics.bodies[v.body].linvel()));
            v.accel = (vel - v.last_velocity) / dt;
            v.last_velocity = vel;
            v.state = measure(v, &self.physics.bodies);
        }
    }

    /// What the vehicle's sensors read now.
    pub fn state(&self, id: VehicleId) -> VehicleState {
        self.present(id).state
    }

    /// Pose of the vehicle's footprint box centre, and its half extents
    /// [m], for collision checks.
    pub fn footprint(&self, id: VehicleId) -> (Isometry3<f64>, [f64; 3]) {
        let v = self.present(id);
        let iso = convert::isometry(self.physics.bodies[v.body].position());
        let fp = v.spec.footprint;
        (
            iso * Isometry3::translation(fp.centre_m[0], fp.centre_m[1], fp.centre_m[2]),
            fp.size_m.map(|s| 0.5 * s),
        )
    }

    /// Chassis frame pose (rear-axle centre on the ground).
    pub fn pose(&self, id: VehicleId) -> Isometry3<f64> {
        convert::isometry(self.physics.bodies[self.present(id).body].position())
    }

    /// Distance between the footprint boxes of two vehicles [m], 0 when
    /// they overlap (Parry's box–box distance, ~0.4 µs).
    pub fn clearance_m(&self, a: VehicleId, b: VehicleId) -> f64 {
        self.clearance_above_m(a, b, f64::INFINITY)
    }

    /// [`Plant::clearance_m`], or a lower bound of it where that bound
    /// is above `exact_below_m`: the distance between the boxes'
    /// circumscribed spheres, which takes a few nanoseconds and spares the
    /// box–box query for every pair of vehicles far apart.
    pub fn clearance_above_m(&self, a: VehicleId, b: VehicleId, exact_below_m: f64) -> f64 {
        let (pa, ha) = self.footprint(a);
        let (pb, hb) = self.footprint(b);
        let radius = |h: [f64; 3]| Vector3::from(h).norm();
        let bound =
            (pa.translation.vector - pb.translation.vector).norm() - radius(ha) - radius(hb);
        if bound > exact_below_m {
            return bound;
        }
        query::distance(
            &convert::pose(&pa),
            &Cuboid::new(convert::vec3(ha)),
            &convert::pose(&pb),
            &Cuboid::new(convert::vec3(hb)),
        )
        .map_or(f64::INFINITY, |d| f64::from(d.distance))
    }
}
