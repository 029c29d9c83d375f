//! The detector node in-process over memq://: what it publishes for good
//! images equals the detector library's result, bad images are skipped and
//! counted without stopping it, and the stop flag ends it.

use lcm::Lcm;
use lcmtypes::stair::{grasp_candidates_t, image_t};
use nodes::{run_detector, DetectorNodeConfig, DetectorStats};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

const W: i32 = 80;
const H: i32 = 60;

fn models() -> learn::ModelSet {
    let ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/models/default.json");
    learn::ModelSet::load(path, &detector::model_layout(&ex)).expect("default model")
}

/// A test picture: gradients with a dark bar, so patches differ.
fn picture() -> image::RgbImage {
    image::RgbImage::from_fn(W as u32, H as u32, |x, y| {
        let bar = (30..45).contains(&x) && (10..50).contains(&y);
        if bar {
            image::Rgb([20, 25, 30])
        } else {
            image::Rgb([(x * 3) as u8, (y * 4) as u8, ((x + y) * 2) as u8])
        }
    })
}

fn image_msg(rgb: &image::RgbImage, utime: i64, pad: usize) -> image_t {
    let stride = W as usize * 3 + pad;
    let mut data = vec![0u8; stride * H as usize];
    for (y, row) in rgb.as_raw().chunks(W as usize * 3).enumerate() {
        data[y * stride..y * stride + row.len()].copy_from_slice(row);
    }
    let cam = camera::PinholeCamera::look_at(
        camera::Intrinsics::from_fov(W as u32, H as u32, 1.0),
        nalgebra::Point3::new(0.4, -0.3, 0.6),
        nalgebra::Point3::new(0.5, 0.0, 0.0),
        nalgebra::Vector3::z(),
    )
    .unwrap();
    image_t {
        utime,
        camera: "wrist".into(),
        width: W,
        height: H,
        row_stride: stride as i32,
        pixel_format: image_t::FORMAT_RGB8,
        camera_model: cam.to_lcm(),
        num_bytes: data.len() as i32,
        data,
    }
}

fn config(max_images: u64) -> DetectorNodeConfig {
    DetectorNodeConfig {
        image_channel: "CAM".into(),
        candidates_channel: "CANDIDATES".into(),
        // Every patch is a candidate, so the comparison covers them all.
        threshold: 0.0,
        queue: 16,
        max_images: Some(max_images),
        ..Default::default()
    }
}

/// Runs the node on `images`, returning its stats and what it published.
fn run(images: &[image_t], cfg: &DetectorNodeConfig) -> (DetectorStats, Vec<grasp_candidates_t>) {
    run_with(images, cfg, &models())
}

/// [`run`] with the node holding `models`.
fn run_with(
    images: &[image_t],
    cfg: &DetectorNodeConfig,
    models: &learn::ModelSet,
) -> (DetectorStats, Vec<grasp_candidates_t>) {
    let lcm = Lcm::new("memq://").unwrap();
    let out = lcm
        .subscribe::<grasp_candidates_t>("CANDIDATES", 64)
        .unwrap();
    let stop = AtomicBool::new(false);
    let ready = tempfile::NamedTempFile::new().unwrap().into_temp_path();
    std::fs::remove_file(&ready).unwrap();
    let cfg = DetectorNodeConfig {
        ready_file: Some(ready.to_path_buf()),
        ..cfg.clone()
    };
    let stats = std::thread::scope(|s| {
        let node = s.spawn(|| run_detector(&lcm, &cfg, models, &stop));
        while !ready.exists() {
            std::thread::sleep(Duration::from_millis(5));
        }
        for img in images {
            lcm.publish("CAM", img).unwrap();
        }
        node.join().unwrap().expect("node")
    });
    let mut published = Vec::new();
    while let Some(m) = out.recv_timeout(&lcm, Duration::from_millis(200)).unwrap() {
        published.push(m.expect("decodes").message);
    }
    (stats, published)
}

#[test]
fn published_candidates_are_the_detector_libraries_with_the_camera_copied() {
    let rgb = picture();
    let img = image_msg(&rgb, 1234, 5);
    let (stats, out) = run(std::slice::from_ref(&img), &config(1));
    assert_eq!((stats.images, stats.published, stats.rejected), (1, 1, 0));
    assert_eq!(out.len(), 1);
    let got = &out[0];
    let mut ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).unwrap();
    let want = detector::detect(&mut ex, &models(), None, &rgb, 0.0).unwrap();
    assert_eq!(got.image_utime, 1234);
    assert_eq!(got.camera, "wrist");
    assert_eq!(got.camera_model, img.camera_model);
    assert_eq!((got.image_width, got.image_height), (W, H));
    assert_eq!(got.model, "default");
    assert_eq!(
        (got.grid_rows as u32, got.grid_cols as u32),
        (want.grid.rows, want.grid.cols)
    );
    assert_eq!(got.patch_width as u32, detector::DEFAULT_PATCH.patch_width);
    let map: Vec<f32> = got.probability.iter().flatten().copied().collect();
    let want_map: Vec<f32> = want.map.iter().map(|&p| p as f32).collect();
    assert_eq!(map, want_map);
    assert!(!want.candidates.is_empty());
    assert_eq!(got.candidates.len(), want.candidates.len());
    for (g, w) in got.candidates.iter().zip(&want.candidates) {
        assert_eq!(
            (g.u, g.v, g.probability, g.wrist_angle),
            (w.u, w.v, w.probability, w.wrist_angle)
        );
        assert!(g.depth.is_nan(), "monocular: no depth");
    }
}

#[test]
fn malformed_images_are_skipped_and_counted_and_the_node_goes_on() {
    let rgb = picture();
    let good = image_msg(&rgb, 7, 0);
    let mut short = image_msg(&rgb, 1, 0);
    short.data.truncate(short.data.len() - 10);
    short.num_bytes = short.data.len() as i32;
    let mut narrow = image_msg(&rgb, 2, 0);
    narrow.row_stride = W * 3 - 1;
    let mut format = image_msg(&rgb, 3, 0);
    format.pixel_format = 9;
    let mut nan = image_msg(&rgb, 5, 0);
    nan.camera_model.pose.position[2] = f64::NAN;
    let mut tiny = image_msg(&rgb, 6, 0);
    (tiny.width, tiny.height) = (4, 4);
    let images = [short, narrow, format, nan, tiny, good];
    let (stats, out) = run(&images, &config(images.len() as u64));
    assert_eq!(stats.images, 6);
    assert_eq!(stats.rejected, 5, "{stats:?}");
    assert_eq!(stats.published, 1);
    assert_eq!(out.len(), 1);
    assert_eq!(
        out[0].image_utime, 7,
        "only the good image gives candidates"
    );
}

#[test]
fn a_gray_image_is_detected_as_its_grey_rgb() {
    let rgb = picture();
    let grey = image::RgbImage::from_fn(W as u32, H as u32, |x, y| {
        let g = rgb.get_pixel(x, y).0[1];
        image::Rgb([g, g, g])
    });
    let mut gray_msg = image_msg(&rgb, 1, 0);
    gray_msg.pixel_format = image_t::FORMAT_GRAY8;
    gray_msg.row_stride = W + 3;
    gray_msg.data = (0..H as usize)
        .flat_map(|y| (0..(W as usize + 3)).map(move |x| (x, y)))
        .map(|(x, y)| {
            if x < W as usize {
                rgb.get_pixel(x as u32, y as u32).0[1]
            } else {
                0
            }
        })
        .collect();
    gray_msg.num_bytes = gray_msg.data.len() as i32;
    let (_, a) = run(&[gray_msg], &config(1));
    let (_, b) = run(&[image_msg(&grey, 1, 0)], &config(1));
    // (depth is NaN in both, and NaN != NaN.)
    let key = |m: &grasp_candidates_t| -> Vec<[f64; 4]> {
        m.candidates
            .iter()
            .map(|c| [c.u, c.v, c.probability, c.wrist_angle])
            .collect()
    };
    assert_eq!(key(&a[0]), key(&b[0]));
    assert!(!a[0].candidates.is_empty());
    assert_eq!(a[0].probability, b[0].probability);
}

#[test]
fn the_stop_flag_ends_an_idle_node_and_bad_config_is_refused() {
    let lcm = Lcm::new("memq://").unwrap();
    let models = models();
    let stop = AtomicBool::new(false);
    let cfg = DetectorNodeConfig {
        max_images: None,
        ..config(0)
    };
    let stats = std::thread::scope(|s| {
        let node = s.spawn(|| run_detector(&lcm, &cfg, &models, &stop));
        std::thread::sleep(Duration::from_millis(100));
        stop.store(true, Ordering::Relaxed);
        node.join().unwrap().expect("node")
    });
    assert_eq!(stats, DetectorStats::default());
    let bad = DetectorNodeConfig {
        threshold: f64::NAN,
        ..cfg
    };
    let e = run_detector(&lcm, &bad, &models, &stop).unwrap_err();
    assert!(e.to_string().contains("threshold is NaN"), "{e}");
}

/// A FORMAT_DEPTH_F32 image: 0.8 m on the left half, holes (NaN) on the
/// right, as stereo leaves on a textureless surface.
fn depth_msg(utime: i64, width: i32) -> image_t {
    let mut m = image_msg(&picture(), utime, 0);
    m.pixel_format = image_t::FORMAT_DEPTH_F32;
    m.width = width;
    m.row_stride = width * 4;
    m.data = (0..H)
        .flat_map(|_| (0..width).map(|x| if x < width / 2 { 0.8f32 } else { f32::NAN }))
        .flat_map(|d| d.to_le_bytes())
        .collect();
    m.num_bytes = m.data.len() as i32;
    m
}

#[test]
fn a_stereo_depth_image_gives_the_candidates_of_its_colour_image_their_depth() {
    let rgb = picture();
    // Depth first, then colour, as the simulator and a stereo driver send
    // them; a depth image of another utime is not used.
    let images = [
        depth_msg(10, W),
        image_msg(&rgb, 10, 0),
        image_msg(&rgb, 11, 0),
    ];
    let (stats, out) = run(&images, &config(2));
    assert_eq!(
        (stats.images, stats.published, stats.rejected),
        (2, 2, 0),
        "{stats:?}"
    );
    let with_depth = &out[0];
    assert_eq!(with_depth.image_utime, 10);
    let (mut left, mut right) = (0, 0);
    for c in &with_depth.candidates {
        // Patches wholly on one side (10 px patches, the split at 40 px).
        if c.u + 5.0 <= (W / 2) as f64 {
            assert_eq!(c.depth, 0.8f32 as f64, "candidate at ({}, {})", c.u, c.v);
            left += 1;
        } else if c.u - 5.0 >= (W / 2) as f64 {
            assert!(
                c.depth.is_nan(),
                "a hole has no depth: ({}, {}) {}",
                c.u,
                c.v,
                c.depth
            );
            right += 1;
        }
    }
    assert!(
        left > 0 && right > 0,
        "candidates on both sides: {left} {right}"
    );
    assert!(
        out[1].candidates.iter().all(|c| c.depth.is_nan()),
        "utime 11 has no depth"
    );
}

/// A model with the depth group (918 features) that reads one depth
/// feature alone (the patch's local average of inverse depth; every other
/// column is constant in its made-up training rows, so unused).
fn depth_model() -> learn::ModelSet {
    let ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).unwrap();
    let dims = vision::DEPTH_DIM;
    let column = vision::IMAGE_DIM + 10;
    let (rows, mut state) = (400, 12345u64);
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut features = vec![0.0; rows * dims];
    for r in 0..rows {
        features[r * dims + column] = next();
    }
    let labels: Vec<bool> = (0..rows)
        .map(|r| features[r * dims + column] > 0.0)
        .collect();
    let data = learn::TrainingData {
        features: learn::Features::new(&features, rows, dims).unwrap(),
        labels: &labels,
        angles: None,
        classes: None,
    };
    learn::train(
        &data,
        detector::model_layout_with_depth(&ex),
        "test",
        &Default::default(),
    )
    .unwrap()
}

#[test]
fn a_model_with_the_depth_group_reads_the_depth_image_of_its_colour_image() {
    let rgb = picture();
    let images = [
        depth_msg(10, W),
        image_msg(&rgb, 10, 0),
        image_msg(&rgb, 11, 0),
    ];
    let models = depth_model();
    let (stats, out) = run_with(&images, &config(2), &models);
    assert_eq!((stats.published, stats.rejected), (2, 0), "{stats:?}");
    let map = |g: &grasp_candidates_t| -> Vec<f32> { g.probability.concat() };
    let mut ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).unwrap();
    let depth: Vec<f32> = (0..H)
        .flat_map(|_| (0..W).map(|x| if x < W / 2 { 0.8f32 } else { f32::NAN }))
        .collect();
    let seen =
        detector::detect_with_depth(&mut ex, &models, None, &rgb, Some(&depth), 0.0).unwrap();
    let blind = detector::detect(&mut ex, &models, None, &rgb, 0.0).unwrap();
    let as_f32 = |m: &[f64]| m.iter().map(|&p| p as f32).collect::<Vec<_>>();
    assert_eq!(map(&out[0]), as_f32(&seen.map), "utime 10 with its depth");
    assert_eq!(map(&out[1]), as_f32(&blind.map), "utime 11 has none");
    assert_ne!(seen.map, blind.map);
}

#[test]
fn a_depth_image_of_the_wrong_size_costs_the_depths_not_the_detections() {
    let rgb = picture();
    let images = [depth_msg(10, W / 2), image_msg(&rgb, 10, 0)];
    let (stats, out) = run(&images, &config(1));
    assert_eq!((stats.published, stats.rejected), (1, 0), "{stats:?}");
    assert!(!out[0].candidates.is_empty());
    assert!(out[0].candidates.iter().all(|c| c.depth.is_nan()));
}

#[test]
fn a_pick_request_naming_a_class_selects_that_class_model_until_the_next() {
    use lcmtypes::stair::pick_request_t;
    let lcm = Lcm::new("memq://").unwrap();
    let out = lcm
        .subscribe::<grasp_candidates_t>("CANDIDATES", 64)
        .unwrap();
    let models = models();
    assert!(
        models.per_class.contains_key("mug"),
        "the shipped model has per-class models"
    );
    let stop = AtomicBool::new(false);
    let ready = tempfile::NamedTempFile::new().unwrap().into_temp_path();
    std::fs::remove_file(&ready).unwrap();
    let cfg = DetectorNodeConfig {
        ready_file: Some(ready.to_path_buf()),
        ..config(4)
    };
    let request = |id: i64, class: &str| pick_request_t {
        utime: 0,
        request_id: id,
        robot: "stair1".into(),
        object_class: class.into(),
    };
    let rgb = picture();
    std::thread::scope(|s| {
        let node = s.spawn(|| run_detector(&lcm, &cfg, &models, &stop));
        while !ready.exists() {
            std::thread::sleep(Duration::from_millis(5));
        }
        lcm.publish("CAM", &image_msg(&rgb, 1, 0)).unwrap();
        lcm.publish("PICK_REQUEST", &request(5, "mug")).unwrap();
        lcm.publish("CAM", &image_msg(&rgb, 2, 0)).unwrap();
        lcm.publish("PICK_REQUEST", &request(6, "teapot")).unwrap();
        lcm.publish("CAM", &image_msg(&rgb, 3, 0)).unwrap();
        lcm.publish("PICK_REQUEST", &request(7, "")).unwrap();
        lcm.publish("CAM", &image_msg(&rgb, 4, 0)).unwrap();
        node.join().unwrap().expect("node")
    });
    let mut got = Vec::new();
    while let Some(m) = out.recv_timeout(&lcm, Duration::from_millis(200)).unwrap() {
        let m = m.expect("decodes").message;
        got.push((m.image_utime, m.request_id, m.model.clone(), m.probability));
    }
    let summary: Vec<_> = got.iter().map(|g| (g.0, g.1, g.2.as_str())).collect();
    // An unknown class falls back to the general model.
    assert_eq!(
        summary,
        [
            (1, 0, "default"),
            (2, 5, "mug"),
            (3, 6, "default"),
            (4, 7, "default")
        ]
    );
    // ... and the mug's model really is another model.
    let mut ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).unwrap();
    let mug = detector::detect(&mut ex, &models, Some("mug"), &rgb, 0.0).unwrap();
    let map: Vec<f32> = mug.map.iter().map(|&p| p as f32).collect();
    assert_eq!(got[1].3.iter().flatten().copied().collect::<Vec<_>>(), map);
    assert_ne!(got[1].3, got[0].3);
}
