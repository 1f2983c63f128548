//! The one place where `f64` nalgebra values (kinematics) and `f32` glam values (Rapier,
//! Parry) are converted into each other.

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Rotation, Vector};

/// nalgebra `f64` vector → glam `f32` vector.
#[inline]
pub fn vec_to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// nalgebra `f64` point → glam `f32` vector.
#[inline]
pub fn point_to_glam(p: &Point3<f64>) -> Vector {
    Vector::new(p.x as f32, p.y as f32, p.z as f32)
}

/// glam `f32` vector → nalgebra `f64` vector.
#[inline]
pub fn vec_from_glam(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// glam `f32` vector → nalgebra `f64` point.
#[inline]
pub fn point_from_glam(v: Vector) -> Point3<f64> {
    Point3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// nalgebra `f64` rotation → glam `f32` rotation.
#[inline]
pub fn rot_to_glam(q: &UnitQuaternion<f64>) -> Rotation {
    let q = q.quaternion();
    Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
}

/// glam `f32` rotation → nalgebra `f64` rotation.
#[inline]
pub fn rot_from_glam(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ))
}

/// nalgebra `f64` isometry → glam `f32` pose.
#[inline]
pub fn iso_to_glam(iso: &Isometry3<f64>) -> Pose {
    Pose::from_parts(
        vec_to_glam(&iso.translation.vector),
        rot_to_glam(&iso.rotation),
    )
}

/// glam `f32` pose → nalgebra `f64` isometry.
#[inline]
pub fn iso_from_glam(pose: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(vec_from_glam(pose.translation)),
        rot_from_glam(pose.rotation),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_pose_to_f32_precision() {
        let iso = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.4, 0.5, -0.6));
        let back = iso_from_glam(&iso_to_glam(&iso));
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-7);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-6);
        // Check the convention against a point transform done on both sides.
        let p = Vector3::new(0.3, 0.2, 0.1);
        let a = iso.transform_vector(&p) + iso.translation.vector;
        let b = vec_from_glam(iso_to_glam(&iso).transform_point(vec_to_glam(&p)));
        assert!((a - b).norm() < 1e-6);
    }
}
