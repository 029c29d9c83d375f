//! The one boundary between the stack's nalgebra f64 geometry and rapier's
//! glam-based f32 math types. Everything the physics sees goes through here.

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Rotation, Vector};

#[inline]
pub fn vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

#[inline]
pub fn point(p: &Point3<f64>) -> Vector {
    vector(&p.coords)
}

#[inline]
pub fn to_vector(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

#[inline]
pub fn to_point(v: Vector) -> Point3<f64> {
    Point3::from(to_vector(v))
}

pub fn rotation(q: &UnitQuaternion<f64>) -> Rotation {
    let q = q.quaternion();
    // glam takes (x, y, z, w); renormalise after the cast to f32.
    Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
}

pub fn to_rotation(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ))
}

pub fn pose(iso: &Isometry3<f64>) -> Pose {
    Pose::from_parts(vector(&iso.translation.vector), rotation(&iso.rotation))
}

pub fn to_pose(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(to_vector(p.translation)),
        to_rotation(p.rotation),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trip_agrees_with_nalgebra() {
        let iso = Isometry3::new(Vector3::new(0.3, -0.2, 0.7), Vector3::new(0.4, -1.1, 0.25));
        let p = Point3::new(0.05, 0.1, -0.02);
        let got = to_point(pose(&iso) * point(&p));
        assert!((got - iso * p).norm() < 1e-6, "{got} vs {}", iso * p);
        let back = to_pose(&pose(&iso));
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-6);
    }
}
