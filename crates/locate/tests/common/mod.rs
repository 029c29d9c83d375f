//! Random but reproducible locator problems: cameras around a workspace,
//! a true grasp point, and candidates at its projections plus clutter.

#![allow(dead_code)]

use camera::{Intrinsics, PinholeCamera};
use locate::{Candidate, GridSpec, LocatorConfig, View};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn small_config() -> LocatorConfig {
    LocatorConfig {
        grid: GridSpec {
            min: [0.2, -0.2, 0.0],
            max: [0.6, 0.2, 0.3],
            cell: 0.01,
        },
        ..Default::default()
    }
}

/// One noise-free monocular [`view`] of `truth` per camera, named v0, v1, ...
pub fn exact_views(
    rng: &mut ChaCha8Rng,
    cams: &[PinholeCamera],
    truth: &Point3<f64>,
    clutter: usize,
) -> Vec<View> {
    cams.iter()
        .enumerate()
        .map(|(i, c)| view(rng, &format!("v{i}"), c, truth, 0.0, clutter, false))
        .collect()
}

/// A random true grasp point in the middle of [`small_config`]'s grid,
/// `z` metres up.
pub fn random_point(rng: &mut ChaCha8Rng, z: std::ops::Range<f64>) -> Point3<f64> {
    Point3::new(
        rng.gen_range(0.3..0.5),
        rng.gen_range(-0.1..0.1),
        rng.gen_range(z),
    )
}

/// A camera at `eye` looking at `target`.
pub fn camera(eye: Point3<f64>, target: Point3<f64>) -> PinholeCamera {
    PinholeCamera::look_at(
        Intrinsics::from_fov(320, 240, 60f64.to_radians()),
        eye,
        target,
        Vector3::z(),
    )
    .unwrap()
}

/// `n` cameras on a ring above the workspace, 0.5-0.7 m from `target`.
pub fn ring(rng: &mut ChaCha8Rng, n: usize, target: Point3<f64>) -> Vec<PinholeCamera> {
    let start = rng.gen_range(0.0..std::f64::consts::TAU);
    (0..n)
        .map(|i| {
            let az = start + i as f64 * 1.1 + rng.gen_range(-0.2..0.2);
            let r = rng.gen_range(0.45..0.6);
            let eye = Point3::new(
                target.x + r * az.cos() - 0.3,
                target.y + r * az.sin(),
                0.55 + rng.gen_range(0.0..0.15),
            );
            camera(
                eye,
                target + Vector3::new(rng.gen_range(-0.02..0.02), rng.gen_range(-0.02..0.02), 0.0),
            )
        })
        .collect()
}

/// A view of `truth` from `cam`: one candidate at its projection (pixel
/// noise `px_noise`), plus `clutter` random candidates; stereo depth when asked.
/// The base-frame azimuth of the fingers' closing direction at the true
/// point; [`view`]'s true candidate predicts it in the image.
pub const TRUE_AZIMUTH: f64 = 0.3;

pub fn view(
    rng: &mut ChaCha8Rng,
    name: &str,
    cam: &PinholeCamera,
    truth: &Point3<f64>,
    px_noise: f64,
    clutter: usize,
    stereo: bool,
) -> View {
    let px = cam.project(truth).expect("truth in front of the camera");
    let wrist_angle = cam.horizontal_image_angle(truth, TRUE_AZIMUTH).unwrap();
    let depth = stereo.then(|| cam.to_camera(truth).z);
    let mut candidates = vec![Candidate {
        u: px.x + rng.gen_range(-px_noise..=px_noise),
        v: px.y + rng.gen_range(-px_noise..=px_noise),
        probability: rng.gen_range(0.6..0.95),
        wrist_angle,
        depth,
    }];
    for _ in 0..clutter {
        candidates.push(Candidate {
            u: rng.gen_range(0.0..320.0),
            v: rng.gen_range(0.0..240.0),
            probability: rng.gen_range(0.05..0.7),
            wrist_angle: -1.0,
            depth: None,
        });
    }
    View {
        name: name.into(),
        camera: *cam,
        candidates,
        background: 0.02,
    }
}

/// A camera pose perturbed by position noise (metres) and rotation noise (radians).
pub fn perturb(rng: &mut ChaCha8Rng, cam: &PinholeCamera, pos: f64, rot: f64) -> PinholeCamera {
    let mut gauss = || {
        // Box-Muller: a normal deviate from two uniforms.
        let (a, b): (f64, f64) = (rng.gen_range(1e-12..1.0), rng.gen_range(0.0..1.0));
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    let dt = Vector3::new(gauss(), gauss(), gauss()) * pos;
    let dr = UnitQuaternion::from_scaled_axis(Vector3::new(gauss(), gauss(), gauss()) * rot);
    let pose = cam.pose();
    let moved = Isometry3::from_parts(
        Translation3::from(pose.translation.vector + dt),
        dr * pose.rotation,
    );
    PinholeCamera::new(*cam.intrinsics(), moved).unwrap()
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}
