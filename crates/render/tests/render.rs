//! Geometry checks of the renderer against analytic answers, determinism
//! across thread counts, shadows, and named errors.

use camera::{Intrinsics, PinholeCamera};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use render::{
    render, Geometry, Light, Mapping, Material, Mesh, Part, PreparedScene, RenderError,
    RenderOptions, Rgb, Scene, SceneObject, Table, Texture, BACKGROUND_ID,
};
use std::sync::Arc;

const TABLE_ID: u32 = 1;
const BALL_ID: u32 = 7;

fn table() -> Table {
    Table {
        id: TABLE_ID,
        height: 0.0,
        centre: [0.0, 0.0],
        half_size: [0.4, 0.3],
        material: Material::matte(Rgb::grey(0.5)).with_texture(
            Texture::Checker {
                a: Rgb::grey(0.3),
                b: Rgb::grey(0.6),
                scale: 20.0,
            },
            Mapping::Uv,
        ),
    }
}

fn ball_scene(material: Material) -> Scene {
    Scene {
        objects: vec![SceneObject {
            id: BALL_ID,
            pose: Isometry3::translation(0.05, 0.02, 0.08),
            parts: vec![Part::new(Geometry::Ball { radius: 0.08 }, material)],
        }],
        table: Some(table()),
        lights: vec![Light::Point {
            position: Point3::new(0.05, 0.02, 1.0),
            colour: Rgb::WHITE,
            intensity: 1.0,
        }],
        ambient: Rgb::grey(0.05),
        background: Default::default(),
    }
}

fn camera(w: u32, h: u32) -> PinholeCamera {
    PinholeCamera::look_at(
        Intrinsics::from_fov(w, h, 70f64.to_radians()),
        Point3::new(0.35, -0.3, 0.45),
        Point3::new(0.0, 0.0, 0.03),
        Vector3::z(),
    )
    .unwrap()
}

/// First hit of a ray with the sphere or the table rectangle, in f64.
fn analytic(ray: &camera::Ray) -> Option<(f64, u32)> {
    let c = Point3::new(0.05, 0.02, 0.08);
    let r = 0.08;
    let oc = ray.origin - c;
    let b = oc.dot(&ray.direction);
    let disc = b * b - (oc.norm_squared() - r * r);
    let sphere = (disc >= 0.0).then(|| -b - disc.sqrt()).filter(|t| *t > 0.0);
    let plane = (ray.direction.z < 0.0)
        .then(|| -ray.origin.z / ray.direction.z)
        .filter(|&t| {
            let p = ray.at(t);
            p.x.abs() <= 0.4 && p.y.abs() <= 0.3
        });
    match (sphere, plane) {
        (Some(s), Some(p)) if s < p => Some((s, BALL_ID)),
        (Some(s), None) => Some((s, BALL_ID)),
        (_, Some(p)) => Some((p, TABLE_ID)),
        (None, None) => None,
    }
}

#[test]
fn depth_is_camera_z_of_the_analytic_hit_and_ids_match() {
    let cam = camera(64, 48);
    let out = render(
        &ball_scene(Material::glossy(Rgb::new(0.8, 0.1, 0.1), 0.5, 40.0, 0.1)),
        &cam,
        &RenderOptions::default(),
    )
    .unwrap();
    let (mut ball_px, mut table_px, mut bg_px) = (0, 0, 0);
    for y in 0..48 {
        for x in 0..64 {
            let ray = cam.ray(x as f64, y as f64);
            let depth = out.depth.get(x, y).unwrap();
            let id = out.ids.get(x, y).unwrap();
            match analytic(&ray) {
                Some((t, expected_id)) => {
                    let z = cam.to_camera(&ray.at(t)).z;
                    // Pixels whose ray grazes the silhouette may flip between
                    // sphere and table within f32 round-off; skip those.
                    let oc = ray.origin - Point3::new(0.05, 0.02, 0.08);
                    let b = oc.dot(&ray.direction);
                    let miss_distance = ((oc.norm_squared() - b * b).max(0.0).sqrt() - 0.08).abs();
                    if miss_distance < 1e-4 {
                        continue;
                    }
                    assert_eq!(id, expected_id, "pixel ({x}, {y})");
                    assert!(
                        (depth as f64 - z).abs() < 2e-6 * z.max(1.0),
                        "pixel ({x}, {y}): depth {depth} vs analytic {z}"
                    );
                    if id == BALL_ID {
                        ball_px += 1;
                    } else {
                        table_px += 1;
                    }
                }
                None => {
                    assert!(depth.is_nan(), "pixel ({x}, {y}) has depth {depth}");
                    assert_eq!(id, BACKGROUND_ID);
                    bg_px += 1;
                }
            }
        }
    }
    assert!(
        ball_px > 100 && table_px > 100,
        "{ball_px} {table_px} {bg_px}"
    );
    // The prepared scene answers single-ray queries the same way.
    let scene = ball_scene(Material::matte(Rgb::WHITE));
    let prepared = PreparedScene::new(&scene).unwrap();
    let ray = cam.ray(31.5, 23.5);
    let hit = prepared.cast(&ray).unwrap();
    let (t, id) = analytic(&ray).unwrap();
    assert_eq!(hit.object_id, id);
    assert!((hit.distance - t).abs() < 1e-5);
}

fn showcase_scene() -> Scene {
    // Glass ball, mirror box, a mesh, a cylinder, area and point lights.
    let s = 0.03;
    let cube = Mesh::with_uvs(
        vec![
            Point3::new(-s, -s, -s),
            Point3::new(s, -s, -s),
            Point3::new(s, s, -s),
            Point3::new(-s, s, -s),
            Point3::new(-s, -s, s),
            Point3::new(s, -s, s),
            Point3::new(s, s, s),
            Point3::new(-s, s, s),
        ],
        vec![
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ],
        vec![
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
        ],
    )
    .unwrap();
    let mut scene = ball_scene(Material::glass(0.92, 1.5, Rgb::new(2.0, 0.5, 2.0)));
    scene.objects.push(SceneObject {
        id: 8,
        pose: Isometry3::from_parts(
            Translation3::new(-0.12, 0.06, 0.04),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
        ),
        parts: vec![Part::new(
            Geometry::Cuboid {
                half_extents: Vector3::new(0.04, 0.03, 0.04),
            },
            Material::metal(Rgb::grey(0.8), 0.7),
        )],
    });
    scene.objects.push(SceneObject {
        id: 9,
        pose: Isometry3::translation(0.1, 0.12, 0.03),
        parts: vec![
            Part::new(
                Geometry::Mesh(Arc::new(cube)),
                Material::glossy(Rgb::WHITE, 0.3, 30.0, 0.0).with_texture(
                    Texture::Checker {
                        a: Rgb::new(0.1, 0.2, 0.7),
                        b: Rgb::WHITE,
                        scale: 4.0,
                    },
                    Mapping::Uv,
                ),
            ),
            Part::new(
                Geometry::Cylinder {
                    half_height: 0.02,
                    radius: 0.015,
                },
                Material::matte(Rgb::new(0.1, 0.6, 0.1)),
            )
            .at(Isometry3::translation(0.0, 0.0, 0.05)),
        ],
    });
    scene.lights.push(Light::Rect {
        centre: Point3::new(-0.2, -0.1, 0.9),
        half_u: Vector3::new(0.15, 0.0, 0.0),
        half_v: Vector3::new(0.0, -0.1, 0.0),
        colour: Rgb::new(1.0, 0.95, 0.9),
        intensity: 0.6,
    });
    scene
}

#[test]
fn same_seed_gives_identical_images_whatever_the_thread_count() {
    let scene = showcase_scene();
    let cam = camera(64, 48);
    let opts = RenderOptions {
        seed: 42,
        antialias: 2,
        ..Default::default()
    };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render(&scene, &cam, &opts).unwrap())
    };
    let a = run(1);
    let b = run(3);
    assert_eq!(a.rgb.as_raw(), b.rgb.as_raw());
    let bits =
        |d: &render::DepthImage| d.as_slice().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.depth), bits(&b.depth));
    assert_eq!(a.ids, b.ids);
    assert_eq!(a.stats.total_rays(), b.stats.total_rays());
    assert!(a.stats.secondary_rays > 0 && a.stats.shadow_rays > a.stats.primary_rays);
    for id in [TABLE_ID, BALL_ID, 8, 9] {
        assert!(a.ids.count(id) > 20, "id {id}: {} pixels", a.ids.count(id));
    }
    // Another seed moves only the jittered samples: same geometry.
    let c = render(&scene, &cam, &RenderOptions { seed: 43, ..opts }).unwrap();
    assert_ne!(a.rgb.as_raw(), c.rgb.as_raw());
    assert_eq!(a.ids, c.ids);
}

#[test]
fn shadows_are_dark_under_opaque_and_lighter_under_glass() {
    let cam = PinholeCamera::look_at(
        Intrinsics::from_fov(48, 48, 60f64.to_radians()),
        Point3::new(-0.3, 0.02, 0.4),
        Point3::new(0.0, 0.02, 0.0),
        Vector3::z(),
    )
    .unwrap();
    let luminance = |scene: &Scene, p: Point3<f64>| {
        let out = render(scene, &cam, &RenderOptions::default()).unwrap();
        let px = cam.project(&p).unwrap();
        let (x, y) = (px.x.round() as u32, px.y.round() as u32);
        assert_eq!(out.ids.get(x, y), Some(TABLE_ID));
        let c = out.rgb.get_pixel(x, y);
        c.0.iter().map(|&v| v as u32).sum::<u32>()
    };
    // The light is straight above the ball: its shadow is right under it.
    // Look at a table point under the ball's rim, visible past the ball.
    let under = Point3::new(0.05 - 0.06, 0.02, 0.0);
    let free = Point3::new(-0.2, 0.02, 0.0);
    let opaque = ball_scene(Material::matte(Rgb::grey(0.8)));
    let glass = ball_scene(Material::glass(0.9, 1.5, Rgb::BLACK));
    let (dark, lit) = (luminance(&opaque, under), luminance(&opaque, free));
    let through_glass = luminance(&glass, under);
    assert!(dark * 3 < lit, "shadow {dark} vs lit {lit}");
    assert!(
        through_glass > dark + 20,
        "glass shadow {through_glass} vs opaque {dark}"
    );
}

#[test]
fn bad_scenes_and_options_are_named_errors() {
    let cam = camera(16, 12);
    let mut scene = ball_scene(Material::matte(Rgb::WHITE));
    scene.objects[0].id = BACKGROUND_ID;
    let e = render(&scene, &cam, &RenderOptions::default()).unwrap_err();
    assert!(e.to_string().contains("reserved for the background"), "{e}");

    let mut scene = ball_scene(Material::matte(Rgb::WHITE));
    scene.objects[0].parts[0].material.transparency = 1.5;
    let e = render(&scene, &cam, &RenderOptions::default()).unwrap_err();
    assert!(e.to_string().contains("transparency is 1.5"), "{e}");

    let mut scene = ball_scene(Material::matte(Rgb::WHITE));
    scene.objects[0].parts[0].geometry = Geometry::Cylinder {
        half_height: -1.0,
        radius: 0.1,
    };
    assert!(matches!(
        render(&scene, &cam, &RenderOptions::default()),
        Err(RenderError::InvalidScene(_))
    ));

    let opts = RenderOptions {
        antialias: 0,
        ..Default::default()
    };
    let e = render(&ball_scene(Material::matte(Rgb::WHITE)), &cam, &opts).unwrap_err();
    assert!(e.to_string().contains("antialias is 0"), "{e}");
}

#[test]
fn pngs_are_written_and_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = render(
        &ball_scene(Material::matte(Rgb::WHITE)),
        &camera(32, 24),
        &RenderOptions::default(),
    )
    .unwrap();
    out.save_pngs(dir.path(), "view").unwrap();
    let depth = image::open(dir.path().join("view.depth.png"))
        .unwrap()
        .into_luma16();
    let (x, y) = (16, 12);
    let mm = depth.get_pixel(x, y)[0] as f32;
    assert!((mm - out.depth.get(x, y).unwrap() * 1000.0).abs() <= 0.5);
    let ids = image::open(dir.path().join("view.ids.png"))
        .unwrap()
        .into_luma16();
    assert_eq!(ids.get_pixel(x, y)[0] as u32, out.ids.get(x, y).unwrap());
    let e = out
        .save_pngs(&dir.path().join("missing/dir"), "view")
        .unwrap_err();
    assert!(e.to_string().contains("missing/dir"), "{e}");
}

#[test]
fn a_soft_shadow_is_smooth_not_speckled() {
    // A plain table, a ball and a large panel light above: a wide penumbra.
    let mut scene = ball_scene(Material::matte(Rgb::grey(0.8)));
    scene.table.as_mut().unwrap().material = Material::matte(Rgb::grey(0.6));
    scene.lights = vec![Light::Rect {
        centre: Point3::new(0.05, 0.02, 0.6),
        half_u: Vector3::new(0.2, 0.0, 0.0),
        half_v: Vector3::new(0.0, -0.2, 0.0),
        colour: Rgb::WHITE,
        intensity: 0.5,
    }];
    let cam = PinholeCamera::look_at(
        Intrinsics::from_fov(96, 96, 60f64.to_radians()),
        Point3::new(0.05, 0.02, 0.5),
        Point3::new(0.05, 0.02, 0.0),
        Vector3::y(),
    )
    .unwrap();
    let out = render(&scene, &cam, &RenderOptions::default()).unwrap();
    let grey = |x: u32, y: u32| {
        let p = out.rgb.get_pixel(x, y).0;
        (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0
    };
    let table: Vec<f64> = (0..96)
        .flat_map(|y| (0..96).map(move |x| (x, y)))
        .filter(|&(x, y)| out.ids.get(x, y) == Some(TABLE_ID))
        .map(|(x, y)| grey(x, y))
        .collect();
    let lit = table.iter().cloned().fold(f64::MIN, f64::max);
    let umbra = table.iter().cloned().fold(f64::MAX, f64::min);
    // Table pixels in the penumbra (between the umbra's and the lit table's
    // brightness) with table on both sides: their second difference is
    // near zero on a smooth ramp and large on speckle.
    let (mut bumps, mut n) = (0.0, 0);
    for y in 0..96 {
        for x in 1..95 {
            let table = |x| out.ids.get(x, y) == Some(TABLE_ID);
            let g = grey(x, y);
            if table(x - 1) && table(x) && table(x + 1) && g > umbra + 5.0 && g < lit - 5.0 {
                bumps += (grey(x + 1, y) - 2.0 * g + grey(x - 1, y)).abs();
                n += 1;
            }
        }
    }
    assert!(n > 200, "{n} penumbra pixels (lit {lit}, umbra {umbra})");
    // The texture filters of Sec. 3.3 read pixel-to-pixel noise as texture,
    // and the detector fired on it. Here a smooth penumbra measures 0.7 grey
    // levels; light samples jittered per pixel measured 3.3.
    let mean_bump = bumps / n as f64;
    assert!(
        mean_bump < 1.5,
        "penumbra speckle: second differences of {mean_bump:.2} grey levels"
    );
}
