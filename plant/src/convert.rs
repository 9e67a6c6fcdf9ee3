//! The one place where Rapier's f32 glam types meet tvapf's f64 values.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use rapier3d::glamx::{Quat, Vec3};
use rapier3d::math::Pose;

pub fn vec3(v: [f64; 3]) -> Vec3 {
    Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

pub fn from_vec3(v: Vec3) -> [f64; 3] {
    [f64::from(v.x), f64::from(v.y), f64::from(v.z)]
}

/// Rapier pose → nalgebra isometry in f64.
pub fn isometry(p: &Pose) -> Isometry3<f64> {
    let q = p.rotation;
    Isometry3::from_parts(
        Translation3::new(
            f64::from(p.translation.x),
            f64::from(p.translation.y),
            f64::from(p.translation.z),
        ),
        UnitQuaternion::from_quaternion(Quaternion::new(
            f64::from(q.w),
            f64::from(q.x),
            f64::from(q.y),
            f64::from(q.z),
        )),
    )
}

/// nalgebra isometry in f64 → Rapier pose.
pub fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vec3::new(t.x as f32, t.y as f32, t.z as f32),
        Quat::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn round_trip() {
        let iso = Isometry3::new(
            Vector3::new(100.0, -2.0, 0.5),
            Vector3::new(0.01, -0.02, 1.2),
        );
        let back = isometry(&pose(&iso));
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-5);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-6);
        assert_eq!(from_vec3(vec3([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0]);
    }
}
