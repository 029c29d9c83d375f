//! Recovering a known point, and how camera-pose error behaves with more views.

mod common;

use locate::{Locator, LocatorConfig};
use nalgebra::Point3;

#[test]
fn noise_free_rays_recover_the_point_within_one_cell() {
    let cfg = common::small_config();
    let mut locator = Locator::new(cfg.clone()).unwrap();
    for seed in 0..10u64 {
        let mut rng = common::rng(100 + seed);
        let truth = common::random_point(&mut rng, 0.05..0.2);
        let cams = common::ring(&mut rng, 2, truth);
        let views = common::exact_views(&mut rng, &cams, &truth, 4);
        let best = locator.locate(&views, None).unwrap().hypotheses[0];
        let err = (best.position - truth).norm();
        assert!(
            err <= cfg.grid.cell * 3f64.sqrt(),
            "seed {seed}: error {err:.4} m"
        );
        assert_eq!(best.num_views, 2);
        // The views' image angles, carried back onto the table's plane,
        // give the closing direction they were made from.
        let off = (best.wrist_angle - common::TRUE_AZIMUTH).rem_euclid(std::f64::consts::PI);
        assert!(
            off.min(std::f64::consts::PI - off) < 1f64.to_radians(),
            "seed {seed}: closing azimuth {:.4}, expected {}",
            best.wrist_angle,
            common::TRUE_AZIMUTH
        );
    }
}

#[test]
fn narrow_angle_views_give_the_crossing_not_the_nearest_cell_centre() {
    // Two views 20 degrees apart in azimuth looking steeply down (rays
    // meeting at under 7 degrees), as a wrist camera moved a little: the
    // rays' intersection is several cells long, and a cell centre there can
    // be nearer both rays than the one at the crossing.
    let cfg = LocatorConfig {
        top_k: 1,
        ..common::small_config()
    };
    let mut locator = Locator::new(cfg.clone()).unwrap();
    let mut worst: f64 = 0.0;
    for seed in 0..20u64 {
        let mut rng = common::rng(300 + seed);
        let truth = common::random_point(&mut rng, 0.02..0.1);
        let cams: Vec<_> = [-10f64, 10.0]
            .iter()
            .map(|az| {
                let (az, elevation, range) = (az.to_radians(), 70f64.to_radians(), 0.45);
                let eye = truth
                    + range
                        * nalgebra::Vector3::new(
                            -elevation.cos() * az.cos(),
                            elevation.cos() * az.sin(),
                            elevation.sin(),
                        );
                common::camera(eye, truth)
            })
            .collect();
        let views = common::exact_views(&mut rng, &cams, &truth, 0);
        let best = locator.locate(&views, None).unwrap().hypotheses[0];
        worst = worst.max((best.position - truth).norm());
    }
    assert!(
        worst < 0.2 * cfg.grid.cell,
        "worst error {worst:.4} m with {} m cells",
        cfg.grid.cell
    );
}

/// Mean error of the best hypothesis over trials with perturbed camera poses.
fn mean_error(views_per_trial: usize, trials: u64) -> f64 {
    let cfg = LocatorConfig {
        top_k: 1,
        ..common::small_config()
    };
    let mut locator = Locator::new(cfg).unwrap();
    let mut total = 0.0;
    for t in 0..trials {
        let mut rng = common::rng(1000 + t);
        let truth = common::random_point(&mut rng, 0.05..0.2);
        let cams = common::ring(&mut rng, views_per_trial, truth);
        // The images are taken from the true poses, but the locator is told
        // the measured ones: ~1 mm position error (Sec. 3.4, footnote 4) and
        // a few milliradians of orientation error.
        let views: Vec<_> = cams
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let mut v = common::view(&mut rng, &format!("v{i}"), c, &truth, 0.0, 0, false);
                v.camera = common::perturb(&mut rng, c, 0.001, 0.004);
                v
            })
            .collect();
        let best = locator.locate(&views, None).unwrap().hypotheses[0];
        total += (best.position - truth).norm();
    }
    total / trials as f64
}

#[test]
fn with_pose_noise_the_error_shrinks_with_more_views() {
    let two = mean_error(2, 40);
    let five = mean_error(5, 40);
    eprintln!("mean error of the best point: 2 views {two:.4} m, 5 views {five:.4} m");
    assert!(five < two, "2 views: {two:.4} m, 5 views: {five:.4} m");
    assert!(two < 0.03, "2 views: mean error {two:.4} m");
}

#[test]
fn stereo_depth_alone_locates_the_point() {
    let cfg = common::small_config();
    let mut locator = Locator::new(cfg.clone()).unwrap();
    let mut rng = common::rng(5);
    let truth = Point3::new(0.42, 0.03, 0.12);
    let cam = common::ring(&mut rng, 1, truth)[0];
    let view = common::view(&mut rng, "stereo", &cam, &truth, 0.0, 3, true);
    let best = locator.locate(&[view], None).unwrap().hypotheses[0];
    assert!((best.position - truth).norm() <= cfg.grid.cell * 3f64.sqrt());
}

#[test]
fn the_height_prior_decides_between_equally_supported_points() {
    use locate::{Candidate, HeightPrior, View};
    // Two points every view sees equally well, 2 cm and 15 cm above the
    // table: the views alone cannot tell them apart; the prior can.
    let low = Point3::new(0.35, -0.05, 0.02);
    let high = Point3::new(0.45, 0.08, 0.15);
    let mut rng = common::rng(77);
    let cams = common::ring(&mut rng, 3, Point3::new(0.4, 0.0, 0.08));
    let views: Vec<View> = cams
        .iter()
        .enumerate()
        .map(|(i, cam)| {
            let at = |p: &Point3<f64>| {
                let px = cam.project(p).unwrap();
                Candidate {
                    u: px.x,
                    v: px.y,
                    probability: 0.8,
                    wrist_angle: 0.0,
                    depth: None,
                }
            };
            View {
                name: format!("v{i}"),
                camera: *cam,
                candidates: vec![at(&low), at(&high)],
                background: 0.02,
            }
        })
        .collect();
    let best_with = |heights: Vec<f64>| {
        let cfg = LocatorConfig {
            table_z: Some(0.0),
            height_prior: Some(HeightPrior::from_heights(heights)),
            ..common::small_config()
        };
        let found = Locator::new(cfg).unwrap().locate(&views, None).unwrap();
        found.hypotheses[0].position
    };
    let near = |p: Point3<f64>, q: &Point3<f64>| (p - q).norm() < 0.02;
    // Training grasp points low on the table favour the low point, and
    // ones high up the high point.
    assert!(near(best_with(vec![0.01, 0.02, 0.025, 0.03]), &low));
    assert!(near(best_with(vec![0.14, 0.15, 0.16]), &high));
    // The floor keeps a height no training point came near possible.
    let p = HeightPrior::from_heights(vec![0.02; 10]);
    assert!(p.log_prior(0.5).is_finite() && p.log_prior(0.5) < p.log_prior(0.02));
    // A prior needs the table it is relative to, and sound parameters.
    let bad = |prior: HeightPrior, table_z: Option<f64>| {
        let cfg = LocatorConfig {
            table_z,
            height_prior: Some(prior),
            ..common::small_config()
        };
        Locator::new(cfg).err().expect("refused").to_string()
    };
    let e = bad(HeightPrior::from_heights(vec![0.02]), None);
    assert!(e.contains("set table_z"), "{e}");
    let e = bad(HeightPrior::from_heights(Vec::new()), Some(0.0));
    assert!(e.contains("height_prior.heights"), "{e}");
    let e = bad(HeightPrior::from_heights(vec![f64::NAN]), Some(0.0));
    assert!(e.contains("non-finite"), "{e}");
}
