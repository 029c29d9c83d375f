//! The rack training images (`sim::dataset`): every item's labels where the
//! camera sees them, determinism, and the arm placed at a viewpoint.

use kinematics::Robot;
use objects::ObjectClass;
use sim::dataset::{RackImages, RACK_RECORD_CLASS};
use sim::world::{FIRST_FIXTURE_ID, FIRST_OBJECT_ID};
use sim::{ObjectSpec, SceneKind, Sim, SimOptions};

fn ids(
    dir: &std::path::Path,
    record: &synth::ImageRecord,
) -> image::ImageBuffer<image::Luma<u16>, Vec<u16>> {
    image::open(dir.join(&record.ids)).unwrap().to_luma16()
}

/// STAIR 2's fixed camera over racks of several items: the visible labels
/// lie on the items in the rendered id image, labels of more than one item
/// are seen in one image, and some labels are hidden (behind another item,
/// or a rim's far side).
#[test]
fn rack_images_label_the_items_the_camera_sees() {
    let racks = RackImages::new(Robot::load("stair2").unwrap(), "stereo", Vec::new()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let manifest = racks.generate(dir.path(), 3, 7, |_| {}).unwrap();
    assert_eq!(manifest.images.len(), 3);
    let (mut visible, mut on_item, mut hidden, mut most_items) = (0, 0, 0, 0);
    for r in &manifest.images {
        assert_eq!(r.class, RACK_RECORD_CLASS);
        assert_eq!((r.width, r.height), racks.size());
        let ids = ids(dir.path(), r);
        let mut items = std::collections::BTreeSet::new();
        for l in &r.labels {
            if !l.visible {
                hidden += 1;
                continue;
            }
            visible += 1;
            assert!(
                l.u >= 0.0 && l.v >= 0.0 && l.u < r.width as f64 && l.v < r.height as f64,
                "image {}: a visible label at ({}, {}) outside the image",
                r.index,
                l.u,
                l.v
            );
            let id = ids.get_pixel(l.u as u32, l.v as u32)[0] as u32;
            if (FIRST_OBJECT_ID..FIRST_FIXTURE_ID).contains(&id) {
                on_item += 1;
                items.insert(id);
            }
        }
        most_items = most_items.max(items.len());
    }
    assert!(visible >= 20, "{visible} visible labels in 3 racks");
    // A rim's label is its outermost ring, half of whose pixels are beyond it.
    assert!(
        on_item * 10 >= visible * 6,
        "{on_item} of {visible} visible labels lie on an item in the id image"
    );
    assert!(hidden > 0, "no label hidden in 3 racks");
    assert!(most_items >= 2, "no image shows labels of two items");

    // The stereo camera's measurement comes with each image: the exact
    // depth where it matches, within its noise, and holes where it fails
    // (the glass, textureless patches); never depth where nothing is.
    let robot = Robot::load("stair2").unwrap();
    let cam = robot.config().cameras.iter().find(|c| c.name == "stereo");
    let baseline = cam.and_then(|c| c.baseline).unwrap();
    let (mut matched, mut holes) = (0usize, 0usize);
    for r in &manifest.images {
        let fx = r.camera["fx"].as_f64().unwrap();
        let name = r.stereo_depth.as_ref().expect("a stereo camera's image");
        let stereo = image::open(dir.path().join(name)).unwrap().to_luma16();
        let exact = image::open(dir.path().join(&r.depth)).unwrap().to_luma16();
        for (s, e) in stereo.pixels().zip(exact.pixels()) {
            let (s, e) = (f64::from(s[0]) / 1000.0, f64::from(e[0]) / 1000.0);
            match (s > 0.0, e > 0.0) {
                (true, true) => {
                    // 5 sigma of z^2 sigma_d / (f b), and the 1 mm steps.
                    let sigma = e * e * sim::view::DISPARITY_SIGMA / (fx * baseline);
                    assert!(
                        (s - e).abs() <= 5.0 * sigma + 1e-3,
                        "stereo {s} m, exact {e} m"
                    );
                    matched += 1;
                }
                (false, true) => holes += 1,
                (true, false) => panic!("stereo depth {s} m where nothing is"),
                (false, false) => {}
            }
        }
    }
    assert!(matched > 0 && holes > 0, "{matched} matched, {holes} holes");
}

#[test]
fn a_rack_image_is_a_function_of_the_seed_and_index() {
    let racks = RackImages::new(Robot::load("stair2").unwrap(), "stereo", Vec::new()).unwrap();
    let params = racks.parameters(4, 11);
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let ra = racks.render(a.path(), 2, &params).unwrap();
    let rb = racks.render(b.path(), 2, &params).unwrap();
    assert_eq!(ra, rb);
    let png = |d: &tempfile::TempDir| std::fs::read(d.path().join(&ra.image)).unwrap();
    assert_eq!(png(&a), png(&b));
    let other = racks.render(a.path(), 3, &params).unwrap();
    assert_ne!(other.seed, ra.seed);
}

#[test]
fn bad_rack_parameters_are_errors() {
    let robot = Robot::load("stair1").unwrap();
    let err = RackImages::new(robot.clone(), "nope", Vec::new()).unwrap_err();
    assert!(err.to_string().contains("no camera \"nope\""), "{err}");
    let err = RackImages::new(robot.clone(), "wrist", vec![vec![0.0; 3]]).unwrap_err();
    assert!(
        err.to_string().contains("expected 5 finite joint angles"),
        "{err}"
    );
    let racks = RackImages::new(robot, "wrist", Vec::new()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let record = racks
        .render(dir.path(), 0, &racks.parameters(1, 0))
        .unwrap();
    assert_eq!(record.stereo_depth, None, "a webcam measures no depth");
    let mut params = racks.parameters(1, 0);
    params.width = 100;
    let err = racks.render(dir.path(), 0, &params).unwrap_err();
    assert!(err.to_string().contains("expected camera wrist's"), "{err}");
    params = racks.parameters(1, 0);
    params.classes = vec!["teapot".into()];
    assert!(racks.render(dir.path(), 0, &params).is_err());
}

/// The renderer draws the arm from its colliders: placing the arm must
/// move them with the links, or a wrist view shows the arm where it was.
#[test]
fn placing_the_arm_moves_what_is_drawn_of_it() {
    let mut sim = Sim::new(
        Robot::load("stair1").unwrap(),
        SimOptions::new(
            SceneKind::Dishwasher,
            ObjectSpec::Class(ObjectClass::Mug),
            5,
        ),
    )
    .unwrap();
    let mut q = sim.joint_positions();
    q[0] += 0.5;
    q[1] += 0.3;
    sim.place_arm(&q).unwrap();
    for (a, b) in sim.joint_positions().iter().zip(&q) {
        assert!(
            (a - b).abs() < 1e-5,
            "joints {:?}, placed at {q:?}",
            sim.joint_positions()
        );
    }
    let p = &sim.world.physics;
    for &h in &sim.world.arm.links {
        let body = &p.bodies[h];
        for &c in body.colliders() {
            let col = &p.colliders[c];
            let expected = body.position() * col.position_wrt_parent().unwrap();
            let moved = (col.position().translation - expected.translation).length();
            assert!(
                moved < 1e-6,
                "a link's collider is {moved} m from its body's pose"
            );
        }
    }
    // Still put, a step later.
    sim.step();
    for (a, b) in sim.joint_positions().iter().zip(&q) {
        assert!((a - b).abs() < 0.01);
    }
    assert!(sim.place_arm(&[0.0; 2]).is_err());
    assert!(sim.place_arm(&[f64::NAN; 5]).is_err());
}
