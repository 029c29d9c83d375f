//! The one pinhole camera model of the stack.
//!
//! Camera frame: x right, y down, z forward along the optical axis (the
//! OpenCV convention, as `lcmtypes/stair/camera_model_t.lcm` states). Pixel
//! coordinates put the centre of the top-left pixel at (0, 0), so pixel
//! (u, v) covers [u - 0.5, u + 0.5) x [v - 0.5, v + 0.5). The pose maps
//! camera coordinates into the robot base frame.

use lcmtypes::stair::{camera_model_t, pose_t};
use nalgebra::{
    Isometry3, Point2, Point3, Quaternion, Translation3, Unit, UnitQuaternion, Vector2, Vector3,
};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    #[error("camera {what} is {value}, expected a finite number")]
    NotFinite { what: &'static str, value: f64 },
    #[error("camera focal length {what} is {value}, expected > 0 pixels")]
    BadFocal { what: &'static str, value: f64 },
    #[error("camera image size {width}x{height}, expected both > 0")]
    BadSize { width: u32, height: u32 },
    #[error("camera pose orientation has norm {norm}, expected a unit quaternion (w, x, y, z)")]
    NotUnitQuaternion { norm: f64 },
    #[error(
        "look_at: the camera sits on its target, or `up` is parallel to the viewing direction"
    )]
    DegenerateLookAt,
}

/// Pinhole intrinsics and the image size they apply to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

impl Intrinsics {
    /// Square pixels, principal point at the image centre, horizontal field of view in radians.
    pub fn from_fov(width: u32, height: u32, horizontal_fov: f64) -> Self {
        let f = width as f64 / 2.0 / (horizontal_fov / 2.0).tan();
        Self {
            fx: f,
            fy: f,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            width,
            height,
        }
    }

    fn validate(&self) -> Result<(), CameraError> {
        for (what, value) in [
            ("fx", self.fx),
            ("fy", self.fy),
            ("cx", self.cx),
            ("cy", self.cy),
        ] {
            if !value.is_finite() {
                return Err(CameraError::NotFinite { what, value });
            }
        }
        for (what, value) in [("fx", self.fx), ("fy", self.fy)] {
            if value <= 0.0 {
                return Err(CameraError::BadFocal { what, value });
            }
        }
        if self.width == 0 || self.height == 0 {
            return Err(CameraError::BadSize {
                width: self.width,
                height: self.height,
            });
        }
        Ok(())
    }
}

/// Half the pixel span [`PinholeCamera::horizontal_azimuth`] measures over.
const AZIMUTH_STEP_PX: f64 = 5.0;
/// Rays flatter than this (the z of their unit direction) meet a horizontal
/// plane too far off to measure a direction on it.
const GRAZING_DIRECTION_Z: f64 = 0.05;

/// A ray in the base frame with a unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: Point3<f64>,
    pub direction: Unit<Vector3<f64>>,
}

impl Ray {
    pub fn at(&self, t: f64) -> Point3<f64> {
        self.origin + self.direction.into_inner() * t
    }

    /// Distance from `p` to the ray's line, and the ray parameter of the closest point.
    pub fn distance_to(&self, p: &Point3<f64>) -> (f64, f64) {
        let d = p - self.origin;
        let t = d.dot(&self.direction);
        ((d - self.direction.into_inner() * t).norm(), t)
    }
}

/// A calibrated camera at a pose: intrinsics plus camera-to-base transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    intrinsics: Intrinsics,
    pose: Isometry3<f64>,
}

const UNIT_TOLERANCE: f64 = 1e-6;

impl PinholeCamera {
    pub fn new(intrinsics: Intrinsics, pose: Isometry3<f64>) -> Result<Self, CameraError> {
        intrinsics.validate()?;
        let t = pose.translation.vector;
        for (what, value) in [
            ("position x", t.x),
            ("position y", t.y),
            ("position z", t.z),
        ] {
            if !value.is_finite() {
                return Err(CameraError::NotFinite { what, value });
            }
        }
        let q = pose.rotation.quaternion();
        if !q.coords.iter().all(|c| c.is_finite()) {
            return Err(CameraError::NotFinite {
                what: "orientation",
                value: f64::NAN,
            });
        }
        Ok(Self { intrinsics, pose })
    }

    /// A camera at `eye` looking at `target`, with image "up" towards `up`.
    pub fn look_at(
        intrinsics: Intrinsics,
        eye: Point3<f64>,
        target: Point3<f64>,
        up: Vector3<f64>,
    ) -> Result<Self, CameraError> {
        let z = target - eye;
        if z.norm() < 1e-12 {
            return Err(CameraError::DegenerateLookAt);
        }
        let z = z.normalize();
        // x = y × z with y ≈ -up, because image rows grow downwards.
        let x = (-up).cross(&z);
        if x.norm() < 1e-9 {
            return Err(CameraError::DegenerateLookAt);
        }
        let x = x.normalize();
        let y = z.cross(&x);
        let m = nalgebra::Matrix3::from_columns(&[x, y, z]);
        let rot =
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m));
        Self::new(
            intrinsics,
            Isometry3::from_parts(Translation3::from(eye.coords), rot),
        )
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Camera-to-base transform.
    pub fn pose(&self) -> &Isometry3<f64> {
        &self.pose
    }

    /// The camera centre in the base frame.
    pub fn centre(&self) -> Point3<f64> {
        Point3::from(self.pose.translation.vector)
    }

    /// The viewing ray through pixel coordinates (u, v), in the base frame.
    pub fn ray(&self, u: f64, v: f64) -> Ray {
        let k = &self.intrinsics;
        let d_cam = Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
        Ray {
            origin: self.centre(),
            direction: Unit::new_normalize(self.pose.rotation * d_cam),
        }
    }

    /// The ray from the camera centre through a base-frame point.
    pub fn ray_through(&self, p: &Point3<f64>) -> Ray {
        Ray {
            origin: self.centre(),
            direction: Unit::new_normalize(p - self.centre()),
        }
    }

    /// A base-frame point in camera coordinates.
    pub fn to_camera(&self, p: &Point3<f64>) -> Point3<f64> {
        self.pose.inverse_transform_point(p)
    }

    /// Pixel coordinates of a base-frame point, or `None` behind the camera.
    /// The result may lie outside the image; see [`PinholeCamera::contains`].
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        let c = self.to_camera(p);
        if c.z <= 1e-12 {
            return None;
        }
        let k = &self.intrinsics;
        Some(Point2::new(
            k.fx * c.x / c.z + k.cx,
            k.fy * c.y / c.z + k.cy,
        ))
    }

    /// Whether pixel coordinates fall on the image.
    pub fn contains(&self, px: &Point2<f64>) -> bool {
        let k = &self.intrinsics;
        px.x >= -0.5 && px.y >= -0.5 && px.x < k.width as f64 - 0.5 && px.y < k.height as f64 - 0.5
    }

    /// The horizontal direction through base-frame point `at` that shows in
    /// this image along `image_angle` (radians from the pixel +u axis
    /// towards +v, modulo pi): its azimuth, radians from the base +x axis
    /// towards +y, in [0, pi). Carries a grasp angle predicted in an image
    /// (the Appendix's theta) onto the table's plane. `None` when `at` is
    /// behind the camera or the camera looks along that plane, where image
    /// directions say nothing about horizontal ones.
    pub fn horizontal_azimuth(&self, at: &Point3<f64>, image_angle: f64) -> Option<f64> {
        let centre = self.project(at)?;
        // A few pixels either side of the point, met on the plane z = at.z.
        let step = Vector2::new(image_angle.cos(), image_angle.sin()) * AZIMUTH_STEP_PX;
        let on_plane = |px: Point2<f64>| {
            let ray = self.ray(px.x, px.y);
            let dz = ray.direction.z;
            if dz.abs() < GRAZING_DIRECTION_Z {
                return None;
            }
            let t = (at.z - ray.origin.z) / dz;
            (t > 0.0).then(|| ray.at(t))
        };
        let d = on_plane(centre + step)? - on_plane(centre - step)?;
        let azimuth = d.y.atan2(d.x).rem_euclid(std::f64::consts::PI);
        // rem_euclid can round up to pi itself for tiny negative inputs.
        Some(if azimuth >= std::f64::consts::PI {
            0.0
        } else {
            azimuth
        })
    }

    /// The inverse of [`Self::horizontal_azimuth`]: the image angle (radians
    /// from +u towards +v) at which the horizontal direction at `azimuth`
    /// through `at` shows, or `None` when `at` is behind the camera.
    pub fn horizontal_image_angle(&self, at: &Point3<f64>, azimuth: f64) -> Option<f64> {
        let d = Vector3::new(azimuth.cos(), azimuth.sin(), 0.0) * 0.01;
        let (a, b) = (self.project(&(at - d))?, self.project(&(at + d))?);
        Some((b.y - a.y).atan2(b.x - a.x))
    }

    /// From the wire: a `camera_model_t` (as carried by `image_t` and
    /// `grasp_candidates_t`) and the image size it belongs to.
    pub fn from_lcm(model: &camera_model_t, width: i32, height: i32) -> Result<Self, CameraError> {
        let size = |x: i32| u32::try_from(x).unwrap_or(0);
        let intrinsics = Intrinsics {
            fx: model.fx,
            fy: model.fy,
            cx: model.cx,
            cy: model.cy,
            width: size(width),
            height: size(height),
        };
        Self::new(intrinsics, pose_from_lcm(&model.pose)?)
    }

    pub fn to_lcm(&self) -> camera_model_t {
        let k = &self.intrinsics;
        camera_model_t {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            pose: pose_to_lcm(&self.pose),
        }
    }
}

/// A wire pose (position, unit quaternion w x y z) as an isometry; the
/// quaternion must be unit to within 1e-6 (it is then renormalised).
pub fn pose_from_lcm(pose: &pose_t) -> Result<Isometry3<f64>, CameraError> {
    for (what, value) in [
        ("position x", pose.position[0]),
        ("position y", pose.position[1]),
        ("position z", pose.position[2]),
    ] {
        if !value.is_finite() {
            return Err(CameraError::NotFinite { what, value });
        }
    }
    let [w, x, y, z] = pose.orientation;
    let q = Quaternion::new(w, x, y, z);
    let norm = q.norm();
    if !norm.is_finite() || (norm - 1.0).abs() > UNIT_TOLERANCE {
        return Err(CameraError::NotUnitQuaternion { norm });
    }
    Ok(Isometry3::from_parts(
        Translation3::new(pose.position[0], pose.position[1], pose.position[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

pub fn pose_to_lcm(pose: &Isometry3<f64>) -> pose_t {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    pose_t {
        position: [t.x, t.y, t.z],
        orientation: [q.w, q.i, q.j, q.k],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> PinholeCamera {
        PinholeCamera::look_at(
            Intrinsics::from_fov(320, 240, 60f64.to_radians()),
            Point3::new(0.5, -0.4, 0.8),
            Point3::new(0.4, 0.1, 0.0),
            Vector3::z(),
        )
        .unwrap()
    }

    #[test]
    fn project_inverts_ray() {
        let cam = camera();
        for &(u, v) in &[(0.0, 0.0), (160.0, 120.0), (319.0, 239.0), (17.25, 200.5)] {
            let ray = cam.ray(u, v);
            let p = ray.at(0.73);
            let px = cam.project(&p).unwrap();
            assert!(
                (px.x - u).abs() < 1e-9 && (px.y - v).abs() < 1e-9,
                "{px:?} vs ({u}, {v})"
            );
            assert!(cam.contains(&px));
        }
    }

    #[test]
    fn an_image_angle_goes_back_to_the_horizontal_direction_it_shows() {
        use std::f64::consts::PI;
        let at = Point3::new(0.4, 0.1, 0.02);
        let k = Intrinsics::from_fov(320, 240, 1.0);
        // Steeply down, obliquely, and from the side and above: perspective
        // makes image angles differ from the table's, and it must be undone.
        for eye in [
            Point3::new(0.35, 0.05, 0.6),
            Point3::new(0.0, -0.3, 0.4),
            Point3::new(0.9, 0.4, 0.25),
        ] {
            let cam = PinholeCamera::look_at(k, eye, at, Vector3::z()).unwrap();
            for azimuth in [0.0, 0.4, 1.2, 2.0, 3.0] {
                let image_angle = cam.horizontal_image_angle(&at, azimuth).unwrap();
                let got = cam.horizontal_azimuth(&at, image_angle).unwrap();
                assert!((0.0..PI).contains(&got), "{got}");
                let off = (got - azimuth).rem_euclid(PI);
                assert!(off.min(PI - off) < 1e-3, "eye {eye:?}: {got} for {azimuth}");
            }
        }
        // Level with the point, every image direction is along the table.
        let level = PinholeCamera::look_at(k, Point3::new(0.0, 0.1, 0.02), at, Vector3::z());
        assert_eq!(level.unwrap().horizontal_azimuth(&at, 0.3), None);
        let ahead = (Point3::new(0.7, 0.1, 0.3), Point3::new(1.2, 0.1, 0.0));
        let behind = PinholeCamera::look_at(k, ahead.0, ahead.1, Vector3::z());
        assert_eq!(behind.unwrap().horizontal_azimuth(&at, 0.3), None);
    }

    #[test]
    fn look_at_puts_the_target_at_the_principal_point_with_up_up() {
        let cam = camera();
        let k = *cam.intrinsics();
        let px = cam.project(&Point3::new(0.4, 0.1, 0.0)).unwrap();
        assert!((px.x - k.cx).abs() < 1e-9 && (px.y - k.cy).abs() < 1e-9);
        // A point above the target appears higher in the image (smaller v).
        let above = cam.project(&Point3::new(0.4, 0.1, 0.1)).unwrap();
        assert!(above.y < px.y);
        assert!(
            cam.project(&Point3::new(0.6, -0.9, 1.6)).is_none(),
            "behind the camera"
        );
    }

    #[test]
    fn lcm_round_trip_and_bad_models_are_named_errors() {
        let cam = camera();
        let back = PinholeCamera::from_lcm(&cam.to_lcm(), 320, 240).unwrap();
        let p = Point3::new(0.3, 0.2, 0.05);
        assert!((back.project(&p).unwrap() - cam.project(&p).unwrap()).norm() < 1e-9);

        let mut m = cam.to_lcm();
        m.pose.orientation = [0.0; 4];
        assert!(matches!(
            PinholeCamera::from_lcm(&m, 320, 240),
            Err(CameraError::NotUnitQuaternion { .. })
        ));
        let mut m = cam.to_lcm();
        m.pose.position[1] = f64::NAN;
        let e = PinholeCamera::from_lcm(&m, 320, 240).unwrap_err();
        assert!(e.to_string().contains("position y is NaN"), "{e}");
        let mut m = cam.to_lcm();
        m.fx = 0.0;
        assert!(matches!(
            PinholeCamera::from_lcm(&m, 320, 240),
            Err(CameraError::BadFocal { .. })
        ));
        assert!(matches!(
            PinholeCamera::from_lcm(&cam.to_lcm(), 0, 240),
            Err(CameraError::BadSize { .. })
        ));
    }

    #[test]
    fn ray_distance() {
        let r = Ray {
            origin: Point3::origin(),
            direction: Vector3::x_axis(),
        };
        let (d, t) = r.distance_to(&Point3::new(2.0, 3.0, 4.0));
        assert!((d - 5.0).abs() < 1e-12 && (t - 2.0).abs() < 1e-12);
    }
}
