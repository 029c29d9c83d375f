//! The dataset command's contract: labels that match the images, the same
//! seed giving the same bytes, resumption, and clear errors.

use lcmtypes::Message;
use synth::{generate, training_classes, ImageRecord, Parameters};

fn params(count: usize, seed: u64) -> Parameters {
    Parameters {
        count,
        seed,
        width: 96,
        height: 72,
        classes: training_classes(),
        scene: None,
        robot: None,
    }
}

#[test]
fn a_dataset_has_images_labels_and_a_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let mut calls = 0;
    let m = generate(dir.path(), &params(4, 7), |p| {
        calls += 1;
        assert!(p.done <= p.total);
    })
    .unwrap();
    assert_eq!(calls, 4);
    assert_eq!(m.images.len(), 4);
    assert_eq!(training_classes().len(), 5);
    for r in &m.images {
        for f in [&r.image, &r.depth, &r.ids] {
            assert!(dir.path().join(f).is_file(), "{f}");
        }
        let img = image::open(dir.path().join(&r.image)).unwrap();
        assert_eq!((img.width(), img.height()), (96, 72));
        assert!(
            !r.labels.is_empty(),
            "every training object has a grasp label"
        );
        assert!(training_classes().contains(&r.class));
        // The label's base-frame point projects to its pixel through the recorded camera.
        let cam = lcmtypes::stair::camera_model_t::from_json(&r.camera).unwrap();
        let cam = camera::PinholeCamera::from_lcm(&cam, 96, 72).unwrap();
        for l in r.labels.iter().filter(|l| l.visible) {
            let px = cam.project(&nalgebra::Point3::from(l.base)).unwrap();
            assert!(
                (px.x - l.u).abs() < 1e-6 && (px.y - l.v).abs() < 1e-6,
                "{l:?} vs {px:?}"
            );
        }
    }
    let on_disk: synth::Manifest =
        serde_json::from_slice(&std::fs::read(dir.path().join("manifest.json")).unwrap()).unwrap();
    assert_eq!(on_disk, m);
}

#[test]
fn the_same_seed_gives_the_same_bytes_and_a_rerun_resumes() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let ma = generate(a.path(), &params(3, 11), |_| {}).unwrap();
    generate(b.path(), &params(3, 11), |_| {}).unwrap();
    // As if interrupted while writing image 1: its PNG half written, its
    // label file (always written last) and image 2's missing.
    std::fs::write(b.path().join("000001.png"), b"\x89PNG half").unwrap();
    std::fs::remove_file(b.path().join("000001.json")).unwrap();
    std::fs::remove_file(b.path().join("000002.json")).unwrap();
    let mut resumed = 0;
    let mb = generate(b.path(), &params(3, 11), |p| resumed = p.resumed).unwrap();
    assert_eq!(resumed, 1, "the finished image was not rendered again");
    assert_eq!(ma.hash, mb.hash);
    for r in &ma.images {
        let rec: &ImageRecord = r;
        for f in [&rec.image, &rec.depth, &rec.ids] {
            assert_eq!(
                std::fs::read(a.path().join(f)).unwrap(),
                std::fs::read(b.path().join(f)).unwrap(),
                "{f}"
            );
        }
    }
    let other = generate(b.path(), &params(3, 12), |_| {}).unwrap_err();
    assert!(other.to_string().contains("other parameters"), "{other}");
}

#[test]
fn bad_input_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut p = params(1, 1);
    p.classes = vec!["teapot".into()];
    let e = generate(dir.path(), &p, |_| {}).unwrap_err();
    assert!(e.to_string().contains("teapot"), "{e}");
    let e = generate(dir.path(), &params(0, 1), |_| {}).unwrap_err();
    assert!(e.to_string().contains("count is 0"), "{e}");
    let mut p = params(1, 1);
    p.width = 0;
    assert!(generate(dir.path(), &p, |_| {})
        .unwrap_err()
        .to_string()
        .contains("size 0x72"));
    let file = dir.path().join("not-a-dir");
    std::fs::write(&file, b"x").unwrap();
    let e = generate(&file.join("sub"), &params(1, 1), |_| {}).unwrap_err();
    assert!(e.to_string().contains("not-a-dir"), "{e}");
}
