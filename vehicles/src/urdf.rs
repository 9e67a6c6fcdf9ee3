//! [`VehicleSpec`] from a URDF file.
//!
//! Standard URDF carries the mass properties (the chassis link's
//! `<inertial>`), the footprint (its `<collision>` box), the wheels
//! (`continuous` joints whose child link has a cylinder; the joint's effort
//! limit is the wheel's peak drive torque, 0 for an undriven wheel) and the
//! steering (`revolute` joints about Z between the chassis and a wheel;
//! their limits bound the steering angle and rate). What URDF has no place
//! for lives in a `<tvapf>` element under `<robot>`, documented in
//! `vehicles/urdf/README.md`; a missing `<tvapf>` element or child falls
//! back to the paper's values and the defaults listed there.

use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

use crate::spec::{Footprint, KinematicLimits, Resistance, SuspensionSpec, VehicleSpec, WheelSpec};

/// Why a URDF could not describe a vehicle.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecError {
    #[error("{source_name}: {message}")]
    Unreadable {
        source_name: String,
        message: String,
    },
    #[error("{source_name}: {element}: {message}")]
    Invalid {
        source_name: String,
        element: String,
        message: String,
    },
}

/// Reads a vehicle from a URDF file.
pub fn load_urdf(path: &Path) -> Result<VehicleSpec, SpecError> {
    let source = path.display().to_string();
    let xml = std::fs::read_to_string(path).map_err(|e| SpecError::Unreadable {
        source_name: source.clone(),
        message: e.to_string(),
    })?;
    parse_urdf(&xml, &source)
}

/// Reads a vehicle from URDF text; `source` names it in errors.
pub fn parse_urdf(xml: &str, source: &str) -> Result<VehicleSpec, SpecError> {
    let invalid = |element: &str, message: String| SpecError::Invalid {
        source_name: source.to_string(),
        element: element.to_string(),
        message,
    };
    let robot = urdf_rs::read_from_string(xml).map_err(|e| SpecError::Unreadable {
        source_name: source.to_string(),
        message: format!("not a readable URDF: {e}"),
    })?;
    let chassis = robot
        .links
        .iter()
        .find(|l| l.name == "chassis" || l.name == "base_link")
        .ok_or_else(|| {
            invalid(
                "<robot>",
                "no chassis link (a <link> named \"chassis\" or \"base_link\")".into(),
            )
        })?;
    let at = format!("<link name=\"{}\">", chassis.name);

    let inertial = &chassis.inertial;
    let mass_kg = inertial.mass.value;
    if !(mass_kg.is_finite() && mass_kg > 0.0) {
        return Err(invalid(
            &format!("{at}<inertial><mass value>"),
            format!("mass must be positive, got {mass_kg}"),
        ));
    }
    let i = &inertial.inertia;
    let tensor = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    let rot = rotation(&inertial.origin.rpy);
    let tensor =
        rot.to_rotation_matrix().matrix() * tensor * rot.to_rotation_matrix().matrix().transpose();
    let eig = tensor.symmetric_eigenvalues();
    if !eig.iter().all(|e| e.is_finite() && *e > 0.0) {
        return Err(invalid(
            &format!("{at}<inertial><inertia>"),
            format!("inertia must be positive definite, got principal moments {eig:?}"),
        ));
    }
    let com_m = *inertial.origin.xyz;

    let footprint = chassis
        .collision
        .iter()
        .map(|c| (&c.origin, &c.geometry))
        .chain(chassis.visual.iter().map(|v| (&v.origin, &v.geometry)))
        .find_map(|(o, g)| match g {
            urdf_rs::Geometry::Box { size } => Some(Footprint {
                centre_m: *o.xyz,
                size_m: **size,
            }),
            _ => None,
        })
        .ok_or_else(|| {
            invalid(
                &format!("{at}<collision>"),
                "no <box> geometry for the footprint".into(),
            )
        })?;
    if footprint
        .size_m
        .iter()
        .any(|x| !(x.is_finite() && *x > 0.0))
    {
        return Err(invalid(
            &format!("{at}<collision><box size>"),
            format!("box size must be positive, got {:?}", footprint.size_m),
        ));
    }

    // Walk the tree from the chassis, composing joint origins.
    let mut wheels = Vec::new();
    let mut steer_max_rad = f64::INFINITY;
    let mut steer_rate_max_rps = f64::INFINITY;
    let mut stack: Vec<(String, Isometry3<f64>, bool)> =
        vec![(chassis.name.clone(), Isometry3::identity(), false)];
    while let Some((link, pose, steered)) = stack.pop() {
        for j in robot.joints.iter().filter(|j| j.parent.link == link) {
            let jat = format!("<joint name=\"{}\">", j.name);
            let child_pose = pose
                * Isometry3::from_parts(
                    Translation3::from(Vector3::from(*j.origin.xyz)),
                    rotation(&j.origin.rpy),
                );
            let axis = Vector3::from(*j.axis.xyz);
            let mut child_steered = steered;
            match j.joint_type {
                urdf_rs::JointType::Revolute if axis.z.abs() > 0.9 * axis.norm() => {
                    let lim = &j.limit;
                    let max = lim.upper.min(-lim.lower);
                    if !(max.is_finite() && max > 0.0) {
                        return Err(invalid(
                            &format!("{jat}<limit>"),
                            format!(
                                "steering limits must bracket 0, got [{}, {}]",
                                lim.lower, lim.upper
                            ),
                        ));
                    }
                    if !(lim.velocity.is_finite() && lim.velocity > 0.0) {
                        return Err(invalid(
                            &format!("{jat}<limit velocity>"),
                            format!("steering rate must be positive, got {}", lim.velocity),
                        ));
                    }
                    steer_max_rad = steer_max_rad.min(max);
                    steer_rate_max_rps = steer_rate_max_rps.min(lim.velocity);
                    child_steered = true;
                }
                urdf_rs::JointType::Continuous => {
                    let child = robot
                        .links
                        .iter()
                        .find(|l| l.name == j.child.link)
                        .ok_or_else(|| {
                            invalid(
                                &format!("{jat}<child>"),
                                format!("no link named \"{}\"", j.child.link),
                            )
                        })?;
                    let cylinder = child
                        .collision
                        .iter()
                        .map(|c| &c.geometry)
                        .chain(child.visual.iter().map(|v| &v.geometry))
                        .find_map(|g| match g {
                            urdf_rs::Geometry::Cylinder { radius, length } => {
                                Some((*radius, *length))
                            }
                            _ => None,
                        });
                    let lat = format!("<link name=\"{}\">", child.name);
                    let (radius_m, width_m) = cylinder.ok_or_else(|| {
                        invalid(&lat, "a wheel link needs a <cylinder> geometry".into())
                    })?;
                    if !(radius_m.is_finite() && radius_m > 0.0) {
                        return Err(invalid(
                            &format!("{lat}<cylinder radius>"),
                            format!("wheel radius must be positive, got {radius_m}"),
                        ));
                    }
                    let effort = j.limit.effort;
                    if !(effort.is_finite() && effort >= 0.0) {
                        return Err(invalid(
                            &format!("{jat}<limit effort>"),
                            format!("drive torque must be ≥ 0, got {effort}"),
                        ));
                    }
                    let c = child_pose.translation.vector;
                    wheels.push(WheelSpec {
                        name: child.name.clone(),
                        centre_m: [c.x, c.y, c.z],
                        radius_m,
                        width_m,
                        steered,
                        max_drive_torque_nm: effort,
                    });
                    continue;
                }
                _ => {}
            }
            stack.push((j.child.link.clone(), child_pose, child_steered));
        }
    }
    if wheels.is_empty() {
        return Err(invalid(
            "<robot>",
            "no wheels (continuous joints whose child link has a cylinder)".into(),
        ));
    }
    wheels.sort_by(|a, b| {
        b.centre_m[0]
            .total_cmp(&a.centre_m[0])
            .then(b.centre_m[1].total_cmp(&a.centre_m[1]))
    });
    let (front, rear): (Vec<&WheelSpec>, Vec<&WheelSpec>) = wheels.iter().partition(|w| w.steered);
    if front.is_empty() || rear.is_empty() {
        return Err(invalid(
            "<robot>",
            format!(
                "needs steered and unsteered wheels (found {} steered, {} unsteered)",
                front.len(),
                rear.len()
            ),
        ));
    }
    if wheels.iter().all(|w| w.max_drive_torque_nm == 0.0) {
        return Err(invalid(
            "<joint type=\"continuous\"><limit effort>",
            "no driven wheel (every wheel joint has effort 0)".into(),
        ));
    }
    let mean_x =
        |ws: &[&WheelSpec]| ws.iter().map(|w| w.centre_m[0]).sum::<f64>() / ws.len() as f64;
    let track = |ws: &[&WheelSpec]| {
        let ys = ws.iter().map(|w| w.centre_m[1]);
        ys.clone().fold(f64::NEG_INFINITY, f64::max) - ys.fold(f64::INFINITY, f64::min)
    };
    let wheelbase_m = mean_x(&front) - mean_x(&rear);
    if wheelbase_m <= 0.0 {
        return Err(invalid(
            "<robot>",
            format!("steered wheels must be ahead of the others (wheelbase {wheelbase_m} m)"),
        ));
    }

    let ext = Extension::parse(xml, source)?;
    let reachable = (ext.max_brake_force_n / mass_kg).min(ext.tyre_friction * crate::GRAVITY_MPS2);
    if ext.emergency_decel_mps2 > reachable + 1e-9 {
        return Err(invalid(
            "<tvapf><brakes emergency_decel>",
            format!(
                "{} m/s² is more than the brakes and tyres can give ({reachable:.2} m/s²: min(max_force / mass, μ·g))",
                ext.emergency_decel_mps2
            ),
        ));
    }
    let mut limits = ext.limits;
    limits.steer_max_rad = steer_max_rad;
    limits.steer_rate_max_rps = steer_rate_max_rps;
    Ok(VehicleSpec {
        name: robot.name.clone(),
        source: source.to_string(),
        mass_kg,
        inertia_kgm2: [
            tensor[(0, 0)],
            tensor[(1, 1)],
            tensor[(2, 2)],
            tensor[(0, 1)],
            tensor[(0, 2)],
            tensor[(1, 2)],
        ],
        com_m,
        wheelbase_m,
        track_front_m: track(&front),
        track_rear_m: track(&rear),
        wheel_radius_m: wheels[0].radius_m,
        footprint,
        limits,
        resistance: ext.resistance,
        max_brake_force_n: ext.max_brake_force_n,
        emergency_decel_mps2: ext.emergency_decel_mps2,
        tyre_friction: ext.tyre_friction,
        suspension: ext.suspension,
        wheels,
    })
}

fn rotation(rpy: &urdf_rs::Vec3) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

/// The `<tvapf>` element.
struct Extension {
    limits: KinematicLimits,
    resistance: Resistance,
    max_brake_force_n: f64,
    emergency_decel_mps2: f64,
    tyre_friction: f64,
    suspension: SuspensionSpec,
}

impl Extension {
    fn parse(xml: &str, source: &str) -> Result<Self, SpecError> {
        let doc = roxmltree::Document::parse(xml).map_err(|e| SpecError::Unreadable {
            source_name: source.to_string(),
            message: e.to_string(),
        })?;
        let ext = doc
            .root_element()
            .children()
            .find(|n| n.has_tag_name("tvapf"));
        let child = |name: &str| ext.and_then(|e| e.children().find(|n| n.has_tag_name(name)));
        // attribute `key` of `<tvapf><elem>`, or `default` when absent
        let attr = |elem: &str,
                    key: &str,
                    default: f64,
                    check: fn(f64) -> bool|
         -> Result<f64, SpecError> {
            let Some(node) = child(elem) else {
                return Ok(default);
            };
            let Some(text) = node.attribute(key) else {
                return Ok(default);
            };
            let element = format!(
                "<tvapf><{elem} {key}> (line {})",
                doc.text_pos_at(node.range().start).row
            );
            let v: f64 = text.trim().parse().map_err(|_| SpecError::Invalid {
                source_name: source.to_string(),
                element: element.clone(),
                message: format!("not a number: {text:?}"),
            })?;
            if !(v.is_finite() && check(v)) {
                return Err(SpecError::Invalid {
                    source_name: source.to_string(),
                    element,
                    message: format!("value {v} out of range"),
                });
            }
            Ok(v)
        };
        let p = KinematicLimits::paper();
        let pos = |v: f64| v > 0.0;
        let nonneg = |v: f64| v >= 0.0;
        let kl = "kinematic_limits";
        let limits = KinematicLimits {
            speed_min_mps: attr(kl, "speed_min", p.speed_min_mps, nonneg)?,
            speed_max_mps: attr(kl, "speed_max", p.speed_max_mps, pos)?,
            accel_min_mps2: attr(kl, "accel_min", p.accel_min_mps2, |v| v < 0.0)?,
            accel_max_mps2: attr(kl, "accel_max", p.accel_max_mps2, pos)?,
            jerk_min_mps3: attr(kl, "jerk_min", p.jerk_min_mps3, |v| v < 0.0)?,
            jerk_max_mps3: attr(kl, "jerk_max", p.jerk_max_mps3, pos)?,
            yaw_rate_max_rps: attr(kl, "yaw_rate_max", p.yaw_rate_max_rps, pos)?,
            steer_max_rad: p.steer_max_rad,
            steer_rate_max_rps: p.steer_rate_max_rps,
        };
        if limits.speed_min_mps >= limits.speed_max_mps {
            return Err(SpecError::Invalid {
                source_name: source.to_string(),
                element: "<tvapf><kinematic_limits>".into(),
                message: "speed_min must be below speed_max".into(),
            });
        }
        Ok(Self {
            limits,
            resistance: Resistance {
                rolling_coefficient: attr("resistance", "rolling_coefficient", 0.012, nonneg)?,
                drag_coefficient: attr("resistance", "drag_coefficient", 0.3, nonneg)?,
                frontal_area_m2: attr("resistance", "frontal_area", 2.2, nonneg)?,
                air_density_kgpm3: attr("resistance", "air_density", 1.225, nonneg)?,
            },
            max_brake_force_n: attr("brakes", "max_force", 15000.0, pos)?,
            emergency_decel_mps2: attr("brakes", "emergency_decel", 6.0, pos)?,
            tyre_friction: attr("tyres", "friction", 0.9, pos)?,
            suspension: SuspensionSpec {
                rest_length_m: attr("suspension", "rest_length", 0.35, pos)?,
                travel_m: attr("suspension", "travel", 0.2, pos)?,
                frequency_hz: attr("suspension", "frequency", 1.4, pos)?,
                damping_ratio: attr("suspension", "damping_ratio", 0.5, pos)?,
            },
        })
    }
}
