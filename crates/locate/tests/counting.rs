//! The counting algorithm against the plain reference sum of Eq. 9.

mod common;

use locate::{reference, Locator, LocatorConfig};
use nalgebra::Point3;
use rand::Rng;

fn assert_same(cfg: &LocatorConfig, views: &[locate::View], what: &str) {
    let mut locator = Locator::new(cfg.clone()).unwrap();
    let fast = locator.locate(views, None).unwrap();
    let slow = reference::locate(cfg, views, None).unwrap();
    assert_eq!(
        fast.cells_scored, slow.cells_scored,
        "{what}: cells reached"
    );
    assert_eq!(fast.hypotheses.len(), slow.hypotheses.len(), "{what}");
    for (f, s) in fast.hypotheses.iter().zip(&slow.hypotheses) {
        assert_eq!(f.cell, s.cell, "{what}: same cells in the same order");
        let rel = (f.log_likelihood - s.log_likelihood).abs() / s.log_likelihood.abs().max(1e-300);
        assert!(
            rel <= 1e-9,
            "{what}: scores {} vs {}",
            f.log_likelihood,
            s.log_likelihood
        );
        assert_eq!(f.num_views, s.num_views, "{what}");
    }
}

#[test]
fn counting_equals_reference_on_random_problems() {
    for seed in 0..24u64 {
        let mut rng = common::rng(seed);
        let mut cfg = common::small_config();
        cfg.sigma_px = rng.gen_range(1.5..5.0);
        cfg.top_k = rng.gen_range(1..8);
        if seed % 3 == 0 {
            cfg.table_z = Some(0.05);
        }
        let truth = Point3::new(
            rng.gen_range(0.3..0.5),
            rng.gen_range(-0.1..0.1),
            rng.gen_range(0.06..0.2),
        );
        let n = rng.gen_range(2..5);
        let cams = common::ring(&mut rng, n, truth);
        let views: Vec<_> = cams
            .iter()
            .enumerate()
            .map(|(i, c)| {
                common::view(
                    &mut rng,
                    &format!("v{i}"),
                    c,
                    &truth,
                    2.0,
                    6,
                    seed % 4 == 1 && i == 0,
                )
            })
            .collect();
        assert_same(&cfg, &views, &format!("seed {seed}"));
    }
}

#[test]
fn counting_equals_reference_when_cameras_look_along_grid_axes() {
    // Rays parallel to an axis and at 45 degrees are the walk's edge cases.
    let cfg = common::small_config();
    let truth = Point3::new(0.4, 0.0, 0.1);
    let cams = [
        common::camera(
            Point3::new(0.4, 0.0, 0.8),
            truth + nalgebra::Vector3::new(1e-9, 0.0, 0.0),
        ),
        common::camera(Point3::new(-0.2, 0.0, 0.1), truth),
        common::camera(Point3::new(0.9, 0.5, 0.6), truth),
    ];
    let mut rng = common::rng(7);
    let views: Vec<_> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| common::view(&mut rng, &format!("axis{i}"), c, &truth, 0.0, 3, false))
        .collect();
    assert_same(&cfg, &views, "axis-aligned");
}
