//! A small rendered multi-view scene and the Rust API's results on it, shared
//! by the C/C++ interop tests (tests/ffi) and the LCM C++ test (tests/cpp):
//! views of one training-class object around it (as `stair eval-locate`
//! renders them), each view's detector candidates, and the counting
//! algorithm's hypotheses.

#![allow(dead_code)]

use nalgebra::{Point3, Rotation3, Vector3};
use objects::scene::{labelled_scene, SceneOptions};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub const WIDTH: u32 = 160;
pub const HEIGHT: u32 = 120;
pub const THRESHOLD: f64 = 0.1;
pub const TOP_K: usize = 3;

pub fn model_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .find(|d| d.join("config/models/default.json").is_file())
        .expect("the workspace's config/models/default.json")
        .join("config/models/default.json")
}

pub struct View {
    pub rgb: image::RgbImage,
    /// The camera as it arrives through `camera_model_t` / `StairCamera`
    /// (position + unit quaternion), which is what every consumer sees.
    pub camera: camera::PinholeCamera,
    pub candidates: Vec<locate::Candidate>,
}

pub struct Scene {
    pub seed: u64,
    pub views: Vec<View>,
    pub config: locate::LocatorConfig,
    pub hypotheses: Vec<locate::Hypothesis>,
}

fn detect(
    ex: &mut vision::FeatureExtractor,
    models: &learn::ModelSet,
    rgb: &image::RgbImage,
) -> Vec<locate::Candidate> {
    detector::detect(ex, models, None, rgb, THRESHOLD)
        .expect("detector")
        .candidates
}

/// The first scene (from a fixed seed on) where the Rust API finds a 3-D
/// point from two views: the interop checks need non-empty results.
pub fn build() -> Scene {
    let mut ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).expect("patch");
    let models =
        learn::ModelSet::load(model_path(), &detector::model_layout(&ex)).expect("default model");
    let classes: Vec<objects::ObjectClass> = objects::ObjectClass::ALL
        .iter()
        .copied()
        .filter(|c| c.is_training())
        .collect();
    let opts = SceneOptions {
        width: WIDTH,
        height: HEIGHT,
        clutter: (0, 0),
        ..Default::default()
    };
    for seed in 100..120u64 {
        let ls = labelled_scene(seed, &classes, &opts).expect("scene");
        let target = Point3::from(ls.object_pose.translation.vector);
        let eye0 = ls.camera.centre();
        let mut views = Vec::new();
        for v in 0..2 {
            let az = (v as f64 - 0.5) * 60f64.to_radians();
            let eye = target + Rotation3::from_axis_angle(&Vector3::z_axis(), az) * (eye0 - target);
            let cam =
                camera::PinholeCamera::look_at(*ls.camera.intrinsics(), eye, target, Vector3::z())
                    .expect("camera");
            let rendered = render::render(
                &ls.scene,
                &cam,
                &render::RenderOptions {
                    seed: seed ^ v,
                    area_light_samples: 1,
                    max_depth: 2,
                    ..Default::default()
                },
            )
            .expect("render");
            let camera =
                camera::PinholeCamera::from_lcm(&cam.to_lcm(), WIDTH as i32, HEIGHT as i32)
                    .expect("wire camera");
            let candidates = detect(&mut ex, &models, &rendered.rgb);
            views.push(View {
                rgb: rendered.rgb,
                camera,
                candidates,
            });
        }
        if views.iter().any(|v| v.candidates.is_empty()) {
            continue;
        }
        let config = locate::LocatorConfig {
            grid: locate::GridSpec {
                min: [target.x - 0.15, target.y - 0.15, opts.table_height],
                max: [target.x + 0.15, target.y + 0.15, opts.table_height + 0.25],
                cell: 0.01,
            },
            table_z: Some(opts.table_height),
            top_k: TOP_K,
            ..Default::default()
        };
        let lviews: Vec<locate::View> = views
            .iter()
            .enumerate()
            .map(|(i, v)| locate::View {
                name: format!("views[{i}]"),
                camera: v.camera,
                candidates: v.candidates.clone(),
                background: 0.02,
            })
            .collect();
        let found = locate::Locator::new(config.clone()).and_then(|mut l| l.locate(&lviews, None));
        if let Ok(found) = found {
            return Scene {
                seed,
                views,
                config,
                hypotheses: found.hypotheses,
            };
        }
    }
    panic!("no scene among seeds 100..120 gave a 3-D point from the Rust API");
}

/// Pixel layouts (the `StairPixelFormat` values) and row padding the scene
/// file uses, per view: tight RGB8, then padded BGRA8.
pub const LAYOUTS: [(u32, usize, usize); 2] = [(1, 3, 0), (4, 4, 7)];

/// The pixels of `rgb` in layout (format, bytes per pixel, padding); returns
/// the bytes and the stride.
pub fn encode(rgb: &image::RgbImage, (format, bpp, pad): (u32, usize, usize)) -> (Vec<u8>, usize) {
    let stride = rgb.width() as usize * bpp + pad;
    let mut out = vec![0x5Au8; stride * rgb.height() as usize];
    for (x, y, p) in rgb.enumerate_pixels() {
        let o = y as usize * stride + x as usize * bpp;
        let [r, g, b] = p.0;
        let px: &[u8] = match format {
            1 => &[r, g, b],
            2 => &[b, g, r],
            3 => &[r, g, b, 255],
            4 => &[b, g, r, 255],
            _ => panic!("format {format}"),
        };
        out[o..o + bpp].copy_from_slice(px);
    }
    (out, stride)
}

/// Camera line fields: width height fx fy cx cy px py pz qw qx qy qz, with
/// Rust's shortest round-trip formatting (strtod reads them back exactly).
pub fn camera_fields(c: &camera::PinholeCamera) -> String {
    let k = c.intrinsics();
    let m = c.to_lcm();
    let mut s = format!(
        "{} {} {:?} {:?} {:?} {:?}",
        k.width, k.height, m.fx, m.fy, m.cx, m.cy
    );
    for x in m.pose.position.iter().chain(&m.pose.orientation) {
        write!(s, " {x:?}").unwrap();
    }
    s
}

/// Writes the views' pixel files and the scene file detect_locate.c reads.
pub fn write(scene: &Scene, dir: &Path) -> PathBuf {
    let g = &scene.config.grid;
    let mut text = format!(
        "model {}\nthreshold {THRESHOLD:?}\ngrid {:?} {:?} {:?} {:?} {:?} {:?} {:?}\ntable_z {:?}\ntop_k {}\nviews {}\n",
        model_path().display(),
        g.min[0], g.min[1], g.min[2], g.max[0], g.max[1], g.max[2], g.cell,
        scene.config.table_z.expect("table"),
        scene.config.top_k,
        scene.views.len()
    );
    for (i, v) in scene.views.iter().enumerate() {
        let layout = LAYOUTS[i % LAYOUTS.len()];
        let (bytes, stride) = encode(&v.rgb, layout);
        let path = dir.join(format!("view{i}.raw"));
        std::fs::write(&path, bytes).expect("writing a view");
        writeln!(
            text,
            "{} {} {stride} {}",
            path.display(),
            layout.0,
            camera_fields(&v.camera)
        )
        .unwrap();
    }
    let path = dir.join("scene.txt");
    std::fs::write(&path, text).expect("writing the scene file");
    path
}

/// What a program printed: candidates per view, hypotheses, checks.
#[derive(Debug, Default)]
pub struct Printed {
    pub candidates: Vec<Vec<[f64; 4]>>,
    pub hypotheses: Vec<([f64; 5], u32)>,
    pub checks: Vec<(String, String)>,
}

pub fn parse(stdout: &str) -> Printed {
    let mut p = Printed::default();
    for line in stdout.lines() {
        let mut w = line.split_whitespace();
        let f = |s: Option<&str>| -> f64 {
            s.and_then(|s| s.parse().ok())
                .unwrap_or_else(|| panic!("bad number in {line:?}"))
        };
        match w.next() {
            Some("candidate") => {
                let view: usize = w.next().and_then(|s| s.parse().ok()).expect("view index");
                if p.candidates.len() <= view {
                    p.candidates.resize(view + 1, Vec::new());
                }
                let c = [f(w.next()), f(w.next()), f(w.next()), f(w.next())];
                p.candidates[view].push(c);
            }
            Some("hypothesis") => {
                let h = [
                    f(w.next()),
                    f(w.next()),
                    f(w.next()),
                    f(w.next()),
                    f(w.next()),
                ];
                let n = w.next().and_then(|s| s.parse().ok()).expect("num_views");
                p.hypotheses.push((h, n));
            }
            Some("check") => {
                let name = w.next().expect("check name").to_string();
                p.checks.push((name, w.collect::<Vec<_>>().join(" ")));
            }
            _ => {}
        }
    }
    p
}

/// |a - b| <= 1e-12 (relative above 1); counts how many were bit-identical.
pub fn close(a: f64, b: f64, what: &str, exact: &mut usize) {
    if a.to_bits() == b.to_bits() {
        *exact += 1;
        return;
    }
    assert!(
        (a - b).abs() <= 1e-12 * a.abs().max(1.0),
        "{what}: {a:?} vs the Rust API's {b:?}"
    );
}

/// Asserts that `p` holds exactly the Rust API's candidates and hypotheses;
/// returns how many numbers were bit-identical (of how many).
pub fn assert_matches_rust(p: &Printed, scene: &Scene, program: &str) -> (usize, usize) {
    let (mut exact, mut total) = (0, 0);
    assert_eq!(
        p.candidates.len(),
        scene.views.len(),
        "{program}: candidates for every view"
    );
    for (i, (got, want)) in p.candidates.iter().zip(&scene.views).enumerate() {
        assert_eq!(
            got.len(),
            want.candidates.len(),
            "{program}: view {i} candidate count"
        );
        for (j, (g, w)) in got.iter().zip(&want.candidates).enumerate() {
            let want = [w.u, w.v, w.probability, w.wrist_angle];
            for k in 0..4 {
                close(
                    g[k],
                    want[k],
                    &format!("{program}: view {i} candidate {j} field {k}"),
                    &mut exact,
                );
                total += 1;
            }
        }
    }
    assert_eq!(
        p.hypotheses.len(),
        scene.hypotheses.len(),
        "{program}: hypothesis count"
    );
    for (j, ((g, n), w)) in p.hypotheses.iter().zip(&scene.hypotheses).enumerate() {
        let want = [
            w.position.x,
            w.position.y,
            w.position.z,
            w.log_likelihood,
            w.wrist_angle,
        ];
        for k in 0..5 {
            close(
                g[k],
                want[k],
                &format!("{program}: hypothesis {j} field {k}"),
                &mut exact,
            );
            total += 1;
        }
        assert_eq!(*n as usize, w.num_views, "{program}: hypothesis {j} views");
    }
    (exact, total)
}
