//! Footnote 5's check: a point whose image windows disagree is rejected.

mod common;

use locate::{CorrespondenceConfig, GrayView, Locator, LocatorConfig};
use nalgebra::Point3;

/// A 320x240 image with a random texture, and the same texture stamped
/// (optionally inverted) around pixel `at`.
fn image(seed: u8, at: (f64, f64), stamp: &[u8], invert: bool) -> Vec<u8> {
    let mut img: Vec<u8> = (0..320 * 240)
        .map(|i: u32| (i.wrapping_mul(2_654_435_761) >> 24) as u8 ^ seed)
        .collect();
    let (cu, cv) = (at.0.round() as i64, at.1.round() as i64);
    for dy in -8..=8i64 {
        for dx in -8..=8i64 {
            let s = stamp[((dy + 8) * 17 + dx + 8) as usize];
            img[((cv + dy) * 320 + cu + dx) as usize] = if invert { 255 - s } else { s };
        }
    }
    img
}

fn run(invert_second: bool) -> Result<locate::Located, locate::LocateError> {
    let truth = Point3::new(0.4, 0.02, 0.1);
    let mut rng = common::rng(9);
    let cams = common::ring(&mut rng, 2, truth);
    let views: Vec<_> = common::exact_views(&mut rng, &cams, &truth, 0);
    // A smooth pattern: windows a few pixels apart (cell centres are not the
    // exact point) still correlate, as on real surfaces.
    let stamp: Vec<u8> = (0..17 * 17)
        .map(|i: i32| {
            let (dx, dy) = ((i % 17 - 8) as f64, (i / 17 - 8) as f64);
            (128.0 + 100.0 * (dx / 5.0).sin() * (dy / 6.0 + 0.5).cos()) as u8
        })
        .collect();
    let images: Vec<Vec<u8>> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let px = c.project(&truth).unwrap();
            image(i as u8 * 91, (px.x, px.y), &stamp, invert_second && i == 1)
        })
        .collect();
    let grays: Vec<GrayView<'_>> = images
        .iter()
        .map(|p| GrayView {
            width: 320,
            height: 240,
            pixels: p,
        })
        .collect();
    let cfg = LocatorConfig {
        top_k: 1,
        correspondence: Some(CorrespondenceConfig::default()),
        ..common::small_config()
    };
    Locator::new(cfg).unwrap().locate(&views, Some(&grays))
}

#[test]
fn matching_windows_keep_the_point_and_dissimilar_ones_reject_it() {
    let same = run(false).unwrap();
    assert_eq!(same.rejected_by_correspondence, 0);
    let truth = Point3::new(0.4, 0.02, 0.1);
    assert!((same.hypotheses[0].position - truth).norm() < 0.02);

    // Every cell near the crossing refines to it and is rejected there; what
    // is left is either nothing (an error that says why) or points elsewhere.
    match run(true) {
        Err(locate::LocateError::AfterCorrespondence { rejected, .. }) => assert!(rejected >= 1),
        Err(e) => panic!("expected the correspondence check to be named: {e}"),
        Ok(different) => {
            assert!(different.rejected_by_correspondence >= 1, "{different:?}");
            assert!(
                different
                    .hypotheses
                    .iter()
                    .all(|h| (h.position - truth).norm() > 0.005),
                "the point with inverted windows was kept: {different:?}"
            );
        }
    }
}
