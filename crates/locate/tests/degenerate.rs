//! Degenerate input is a clear error, never NaN.

mod common;

use locate::{LocateError, Locator};
use nalgebra::{Point3, Vector3};

fn two_views() -> Vec<locate::View> {
    let truth = Point3::new(0.4, 0.0, 0.1);
    let mut rng = common::rng(1);
    let cams = common::ring(&mut rng, 2, truth);
    common::exact_views(&mut rng, &cams, &truth, 2)
}

fn locate(views: &[locate::View]) -> Result<locate::Located, LocateError> {
    Locator::new(common::small_config())
        .unwrap()
        .locate(views, None)
}

#[test]
fn a_single_monocular_view_is_an_error_naming_the_views() {
    let views = two_views();
    let e = locate(&views[..1]).unwrap_err();
    assert!(matches!(e, LocateError::NotEnoughViews { .. }), "{e}");
    assert!(e.to_string().contains("usable: [v0]"), "{e}");
}

#[test]
fn no_candidate_above_the_threshold_is_an_error() {
    let mut views = two_views();
    for c in &mut views[1].candidates {
        c.probability = 0.05;
    }
    let e = locate(&views).unwrap_err();
    assert!(e.to_string().contains("without candidates: [v1]"), "{e}");
}

#[test]
fn parallel_rays_are_an_error() {
    // Two cameras on the same line of sight to the point.
    let truth = Point3::new(0.4, 0.0, 0.1);
    let dir = Vector3::new(-0.5, 0.1, 0.6).normalize();
    let mut rng = common::rng(2);
    let views: Vec<_> = [0.5, 0.7]
        .iter()
        .enumerate()
        .map(|(i, &r)| {
            let cam = common::camera(truth + dir * r, truth);
            common::view(&mut rng, &format!("v{i}"), &cam, &truth, 0.0, 0, false)
        })
        .collect();
    let e = locate(&views).unwrap_err();
    assert!(matches!(e, LocateError::ParallelRays { .. }), "{e}");
}

#[test]
fn a_camera_inside_the_grid_is_an_error() {
    let mut views = two_views();
    views[0].camera = common::camera(Point3::new(0.3, 0.0, 0.2), Point3::new(0.5, 0.0, 0.0));
    let e = locate(&views).unwrap_err();
    assert!(matches!(e, LocateError::CameraInsideGrid { .. }), "{e}");
}

#[test]
fn nan_poses_and_candidates_are_errors() {
    let mut msg = lcmtypes::stair::grasp_candidates_t {
        camera: "wrist".into(),
        image_width: 320,
        image_height: 240,
        camera_model: two_views()[0].camera.to_lcm(),
        ..Default::default()
    };
    msg.camera_model.pose.orientation[2] = f64::NAN;
    let e = locate::View::from_lcm(&msg, 0.02).unwrap_err();
    assert!(e.to_string().contains("wrist"), "{e}");

    let mut views = two_views();
    views[1].candidates[0].u = f64::NAN;
    let e = locate(&views).unwrap_err();
    assert!(e.to_string().contains("candidate 0"), "{e}");
}

#[test]
fn bad_configs_are_named() {
    let mut cfg = common::small_config();
    cfg.grid.cell = 0.0;
    assert!(Locator::new(cfg)
        .err()
        .unwrap()
        .to_string()
        .contains("cell size"));
    let mut cfg = common::small_config();
    cfg.sigma_px = f64::NAN;
    assert!(Locator::new(cfg)
        .err()
        .unwrap()
        .to_string()
        .contains("sigma_px"));
    let mut cfg = common::small_config();
    cfg.grid.max[2] = -1.0;
    assert!(Locator::new(cfg)
        .err()
        .unwrap()
        .to_string()
        .contains("axis 2"));
}
