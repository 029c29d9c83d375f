//! The one boundary between nalgebra (f64, the stack's geometry types) and
//! parry's glam-based f32 math types. Everything parry sees goes through here.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Rotation, Vector};

/// nalgebra point (f64) to a parry vector (f32).
#[inline]
pub fn point(p: &Point3<f64>) -> Vector {
    Vector::new(p.x as f32, p.y as f32, p.z as f32)
}

/// nalgebra vector (f64) to a parry vector (f32).
#[inline]
pub fn vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// parry vector (f32) to a nalgebra point (f64).
#[inline]
pub fn to_point(v: Vector) -> Point3<f64> {
    Point3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// parry vector (f32) to a nalgebra vector (f64).
#[inline]
pub fn to_vector(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// nalgebra unit quaternion to parry's rotation (glam `Quat`).
pub fn rotation(q: &UnitQuaternion<f64>) -> Rotation {
    let q = q.quaternion();
    // glam's constructor takes (x, y, z, w); renormalise after the cast to f32.
    Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
}

/// parry's rotation to a nalgebra unit quaternion.
pub fn to_rotation(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ))
}

/// nalgebra isometry to a parry pose.
pub fn pose(iso: &Isometry3<f64>) -> Pose {
    Pose::from_parts(vector(&iso.translation.vector), rotation(&iso.rotation))
}

/// parry pose to a nalgebra isometry.
pub fn to_pose(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(to_vector(p.translation)),
        to_rotation(p.rotation),
    )
}

/// A camera ray (f64) as a parry ray (f32).
#[inline]
pub fn ray(r: &camera::Ray) -> parry3d::query::Ray {
    parry3d::query::Ray::new(point(&r.origin), vector(&r.direction))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trip_matches_nalgebra() {
        let iso = Isometry3::new(Vector3::new(0.3, -0.2, 0.7), Vector3::new(0.4, -1.1, 0.25));
        let p = Point3::new(0.05, 0.1, -0.02);
        let expected = iso.transform_point(&p);
        let got = to_point(pose(&iso).transform_point(point(&p)));
        assert!((got - expected).norm() < 1e-6, "{got} vs {expected}");
        let back = to_pose(&pose(&iso));
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-6);
    }
}
