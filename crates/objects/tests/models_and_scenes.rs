//! Every class makes a sound model; labelled scenes put visible labels on
//! the object's pixels; the same seed gives byte-identical images whatever
//! the thread count.

use objects::scene::{
    labelled_scene, render_sample, SceneOptions, Visibility, GRASP_MARGIN, OBJECT_ID, TABLE_ID,
};
use objects::ObjectClass;
use render::RenderOptions;

fn small() -> SceneOptions {
    SceneOptions {
        width: 160,
        height: 120,
        ..Default::default()
    }
}

#[test]
fn cutlery_weighs_what_steel_cutlery_of_its_size_does() {
    // Spoons and forks with 10-13 cm handles weigh 20 to 45 g. The spoon's
    // bowl stands in as a solid 8 mm ellipsoid: at steel's density it
    // weighed 55 g alone, and its torque about a grasp on the handle
    // turned the spoon out of the fingers in the lift.
    for class in [ObjectClass::Spoon, ObjectClass::Fork] {
        for seed in 0..8 {
            let mass = class.sample_seeded(seed).mass_properties().unwrap().mass;
            assert!(
                (0.02..0.045).contains(&mass),
                "{class} seed {seed}: {:.1} g",
                mass * 1e3
            );
        }
    }
}

#[test]
fn cutlery_handles_have_flat_edges_where_they_are_grasped() {
    // Stamped from sheet, a handle's edge is a flat face; an elliptical
    // section thins to a knife edge half way up its 2.5 mm, which fingertips
    // 1 mm above the table ride over.
    for class in [ObjectClass::Spoon, ObjectClass::Fork] {
        for seed in 0..4 {
            let m = class.sample_seeded(seed);
            let name = format!("{class} seed {seed}");
            let handle = m.parts.iter().find(|p| p.name == "handle").expect(&name);
            let label = &m.grasps[0];
            let x = (label.a.x + label.b.x) / 2.0;
            // The ring of the handle's section nearest the label's middle.
            let positions = handle.mesh.positions();
            let nearest = positions
                .iter()
                .map(|p| (p.x - x).abs())
                .fold(f64::INFINITY, f64::min);
            let ring: Vec<_> = positions
                .iter()
                .filter(|p| (p.x - x).abs() < nearest + 1e-9)
                .collect();
            let y_mid = ring.iter().map(|p| p.y).sum::<f64>() / ring.len() as f64;
            let half_width = ring.iter().map(|p| (p.y - y_mid).abs()).fold(0.0, f64::max);
            let span = |ps: &[&&nalgebra::Point3<f64>]| {
                let z = ps.iter().map(|p| p.z);
                z.clone().fold(f64::NEG_INFINITY, f64::max) - z.fold(f64::INFINITY, f64::min)
            };
            let edge: Vec<_> = ring
                .iter()
                .filter(|p| (p.y - y_mid).abs() >= 0.95 * half_width)
                .collect();
            let all: Vec<_> = ring.iter().collect();
            assert!(
                span(&edge) >= 0.5 * span(&all),
                "{name}: the edge within 5 % of the widest spans {:.2} of the {:.2} mm section",
                span(&edge) * 1e3,
                span(&all) * 1e3
            );
        }
    }
}

#[test]
fn every_class_samples_a_closed_labelled_model_of_plausible_mass() {
    for &class in ObjectClass::ALL {
        for seed in 0..3 {
            let m = class.sample_seeded(seed);
            let name = format!("{class} seed {seed}");
            assert_eq!(m.class, Some(class));
            assert!(!m.parts.is_empty() && !m.grasps.is_empty(), "{name}");
            let mp = m
                .mass_properties()
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(
                (0.002..3.0).contains(&mp.mass),
                "{name}: mass {} kg",
                mp.mass
            );
            let (lo, hi) = m.bounds();
            let inside = |p: &nalgebra::Point3<f64>, pad: f64| {
                (0..3).all(|i| p[i] >= lo[i] - pad && p[i] <= hi[i] + pad)
            };
            assert!(
                inside(&mp.centre_of_mass, 0.0),
                "{name}: COM outside bounds"
            );
            let (moments, _) = mp.principal();
            assert!(moments[0] > 0.0, "{name}: inertia {:?}", mp.inertia);
            for g in &m.grasps {
                assert!(
                    inside(&g.a, g.radius) && inside(&g.b, g.radius),
                    "{name}: {g:?}"
                );
                assert!(g.approach.dot(&g.closing).abs() < 1e-9, "{name}: {g:?}");
            }
            assert!(m.resting.iter().all(|r| r.weight > 0.0), "{name}");
            // Every resting pose sets the object down on the table.
            for i in 0..m.resting.len() {
                let pose = m.pose_on_table(i, 0.7, 0.1, -0.2, 0.75);
                let min_z = m
                    .parts
                    .iter()
                    .flat_map(|p| p.mesh.positions().iter().map(|v| (pose * v).z))
                    .fold(f64::INFINITY, f64::min);
                assert!((min_z - 0.75).abs() < 1e-9, "{name} pose {i}: {min_z}");
            }
        }
    }
    // Same seed, same instance; another seed, another one.
    let a = ObjectClass::Mug.sample_seeded(9);
    let b = ObjectClass::Mug.sample_seeded(9);
    let c = ObjectClass::Mug.sample_seeded(10);
    assert_eq!(a.parts[0].mesh.positions(), b.parts[0].mesh.positions());
    assert_ne!(a.parts[0].mesh.positions(), c.parts[0].mesh.positions());
}

/// The brief's check: a label projected by the camera model lands on the
/// object's pixels in the id image, unless the depth image shows something
/// in front of it.
#[test]
fn visible_labels_land_on_the_object_in_the_id_and_depth_images() {
    let opts = small();
    let (mut visible, mut total) = (0, 0);
    for &class in &ObjectClass::TRAINING {
        let mut class_visible = 0;
        for seed in 0..6 {
            let s = render_sample(seed, &[class], &opts, &RenderOptions::default()).unwrap();
            let cam = &s.scene.camera;
            let k = *cam.intrinsics();
            for l in &s.labels {
                total += 1;
                let g = &s.scene.grasps[l.index];
                let name = format!("{class} seed {seed} label {}", l.index);
                // The projection goes through the one camera model.
                let px = cam.project(&g.centre()).unwrap();
                assert!((px - l.centre).norm() < 1e-9, "{name}");
                if l.visibility != Visibility::Visible {
                    continue;
                }
                visible += 1;
                class_visible += 1;
                let (x, y) = (px.x.round() as i64, px.y.round() as i64);
                // Nearest pixel and its neighbours (thin pencils are about
                // two pixels wide here, and a label's pixel is rounded).
                let around: Vec<(u32, f32)> = (-1..=1)
                    .flat_map(|dy| (-1..=1).map(move |dx| (x + dx, y + dy)))
                    .filter_map(|(u, v)| {
                        let (u, v) = (u32::try_from(u).ok()?, u32::try_from(v).ok()?);
                        Some((s.rendered.ids.get(u, v)?, s.rendered.depth.get(u, v)?))
                    })
                    .collect();
                assert!(
                    around.iter().any(|(id, _)| *id == OBJECT_ID),
                    "{name}: no object pixel around {px} ({around:?})"
                );
                // Depth check: the object's surface at the label is in front
                // of the label by at most its grasp region, and not behind it.
                if !s
                    .scene
                    .model
                    .parts
                    .iter()
                    .all(|p| p.material.is_transparent())
                {
                    let half_len = (g.b - g.a).norm() / 2.0;
                    let reach = g.radius + GRASP_MARGIN + half_len + 3.0 * l.depth / k.fx;
                    let ok = around.iter().any(|(id, d)| {
                        *id == OBJECT_ID
                            && (*d as f64) >= l.depth - reach
                            && (*d as f64) <= l.depth + g.radius + 3.0 * l.depth / k.fx
                    });
                    assert!(ok, "{name}: label depth {} vs {around:?}", l.depth);
                }
            }
        }
        assert!(
            class_visible >= 2,
            "{class}: only {class_visible} visible labels in 6 scenes"
        );
    }
    assert!(visible * 2 >= total, "{visible} of {total} labels visible");
}

#[test]
fn occluded_labels_have_something_nearer_in_the_depth_image() {
    // A mug's handle is often behind its body; the depth image at the
    // label's pixel then shows a surface nearer than the handle.
    let opts = small();
    let mut occluded = 0;
    for seed in 0..30 {
        let s = render_sample(seed, &[ObjectClass::Mug], &opts, &RenderOptions::default()).unwrap();
        for l in &s.labels {
            if l.visibility != Visibility::Occluded {
                continue;
            }
            occluded += 1;
            let g = &s.scene.grasps[l.index];
            let (x, y) = (l.centre.x.round() as u32, l.centre.y.round() as u32);
            let d = s.rendered.depth.get(x, y).unwrap() as f64;
            assert!(
                d < l.depth - g.radius,
                "seed {seed}: depth {d} vs label {}",
                l.depth
            );
        }
    }
    assert!(occluded > 0, "no mug handle was ever hidden in 30 scenes");
}

#[test]
fn same_seed_gives_identical_images_whatever_the_thread_count() {
    let opts = small();
    let classes = ObjectClass::TRAINING;
    for seed in [3, 11] {
        let scene = labelled_scene(seed, &classes, &opts).unwrap();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| scene.render(&RenderOptions::default()).unwrap())
        };
        let (a, b) = (run(1), run(4));
        assert_eq!(a.rgb.as_raw(), b.rgb.as_raw(), "seed {seed}");
        let bits = |r: &render::Rendered| {
            r.depth
                .as_slice()
                .iter()
                .map(|d| d.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b), "seed {seed}");
        assert_eq!(a.ids, b.ids, "seed {seed}");
        // Building the scene again from the seed gives the same render.
        let again = labelled_scene(seed, &classes, &opts).unwrap();
        let c = again.render(&RenderOptions::default()).unwrap();
        assert_eq!(a.rgb.as_raw(), c.rgb.as_raw());
        assert_eq!(scene.image_labels().unwrap(), again.image_labels().unwrap());
        assert!(a.ids.count(OBJECT_ID) > 0 && a.ids.count(TABLE_ID) > 0);
    }
}

#[test]
fn novel_objects_render_with_labels_in_view() {
    let opts = small();
    let novel: Vec<ObjectClass> = ObjectClass::novel().collect();
    for (seed, &class) in novel.iter().enumerate() {
        let s = render_sample(seed as u64, &[class], &opts, &RenderOptions::default()).unwrap();
        assert!(
            s.rendered.ids.count(OBJECT_ID) > 20,
            "{class}: object barely visible"
        );
        assert!(
            s.labels
                .iter()
                .all(|l| l.visibility != Visibility::OutOfImage
                    && l.visibility != Visibility::BehindCamera),
            "{class}: {:?}",
            s.labels
        );
    }
}

#[test]
fn a_user_mesh_makes_a_labelled_scene() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("block.stl");
    // A 4 x 6 x 2 cm block as ASCII STL, with a grasp label in its sidecar.
    let m = objects::meshgen::rounded_box(nalgebra::Vector3::new(0.02, 0.03, 0.01), 0.0, 0).build();
    let mut stl = String::from("solid block\n");
    for t in m.triangles() {
        stl.push_str("facet normal 0 0 0\nouter loop\n");
        for &i in t {
            let p = m.positions()[i as usize];
            stl.push_str(&format!(
                "vertex {} {} {}\n",
                p.x * 1000.0,
                p.y * 1000.0,
                p.z * 1000.0
            ));
        }
        stl.push_str("endloop\nendfacet\n");
    }
    std::fs::write(&path, stl).unwrap();
    std::fs::write(
        dir.path().join("block.json"),
        r#"{ "scale": 0.001, "density": 700, "grasps": [ { "point": [0, 0, 0], "radius": 20 } ] }"#,
    )
    .unwrap();
    let model = objects::load_model(&path).unwrap();
    assert!((model.mass_properties().unwrap().mass - 700.0 * 0.04 * 0.06 * 0.02).abs() < 1e-9);
    let scene = objects::scene::labelled_scene_with_model(5, model, &small()).unwrap();
    let rendered = scene.render(&RenderOptions::default()).unwrap();
    assert!(rendered.ids.count(OBJECT_ID) > 50);
    let labels = scene.image_labels().unwrap();
    assert_eq!(labels.len(), 1);
    assert_eq!(labels[0].visibility, Visibility::Visible);
    // Resting on a face: the block's lowest point is on the table.
    let (lo, _) = scene
        .model
        .parts
        .iter()
        .flat_map(|p| p.mesh.positions().iter().map(|v| scene.object_pose * v))
        .fold((f64::INFINITY, 0.0), |(lo, hi), p| (lo.min(p.z), hi));
    assert!(lo.abs() < 1e-9, "{lo}");
}

#[test]
fn bad_scene_options_are_named_errors() {
    let e = labelled_scene(0, &[], &SceneOptions::default()).unwrap_err();
    assert!(e.to_string().contains("no object classes"), "{e}");
    let e = labelled_scene(
        0,
        &ObjectClass::TRAINING,
        &SceneOptions {
            width: 0,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("image size 0x240"), "{e}");
    let e = labelled_scene(
        0,
        &ObjectClass::TRAINING,
        &SceneOptions {
            distance: (0.8, 0.3),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("distance range (0.8, 0.3)"), "{e}");
}

#[test]
fn image_angles_follow_the_projected_axes() {
    // A pencil lies along its x axis (round about it): the grasp angle is
    // perpendicular to the pencil's image direction.
    let opts = small();
    for seed in 0..5 {
        let s = labelled_scene(seed, &[ObjectClass::Pencil], &opts).unwrap();
        let labels = s.image_labels().unwrap();
        let l = &labels[0];
        let g = &s.grasps[0];
        let (pa, pb) = (
            s.camera.project(&g.a).unwrap(),
            s.camera.project(&g.b).unwrap(),
        );
        let axis = (pb - pa).normalize();
        let closing = nalgebra::Vector2::new(l.angle.cos(), l.angle.sin());
        assert!((0.0..std::f64::consts::PI).contains(&l.angle));
        if l.angle_reliable {
            assert!(
                axis.dot(&closing).abs() < 0.05,
                "seed {seed}: {axis} vs {closing}"
            );
        }
        let [c2, s2] = l.angle_vector();
        assert!((c2 * c2 + s2 * s2 - 1.0).abs() < 1e-12);
    }
}

#[test]
fn a_grasp_closing_vertically_has_no_reliable_image_angle() {
    // A book lying flat is held at an edge with the fingers closing across
    // its thickness, straight up and down: no wrist angle about the
    // vertical, so no orientation target, however the camera sees it.
    let opts = small();
    let mut vertical = 0;
    for seed in 0..8 {
        let s = labelled_scene(seed, &[ObjectClass::Book], &opts).unwrap();
        for (l, g) in s.image_labels().unwrap().iter().zip(&s.grasps) {
            if g.closing.z.abs() > 0.9 {
                vertical += 1;
                assert!(!l.angle_reliable, "seed {seed}: {g:?}");
            }
        }
    }
    assert!(vertical > 0, "no book lay flat in 8 seeds");
    // A pencil closes horizontally: its angles stay targets where the
    // camera sees the closing direction well.
    let reliable = (0..5)
        .filter(|&seed| {
            let s = labelled_scene(seed, &[ObjectClass::Pencil], &opts).unwrap();
            s.image_labels().unwrap()[0].angle_reliable
        })
        .count();
    assert!(reliable >= 3, "{reliable} of 5 pencils");
}

#[test]
fn a_closing_direction_is_judged_modulo_pi_and_across_a_round_axis() {
    use nalgebra::{Point3, Vector3};
    use objects::GraspLabel;
    use std::f64::consts::{FRAC_PI_2, PI};
    let near = |a: Option<f64>, b: f64| a.is_some_and(|a| (a - b).abs() < 1e-9);
    // A handle closed along y: y itself is right either way round, x is as
    // wrong as can be, and 45 degrees is half way.
    let handle = GraspLabel::segment(
        Point3::origin(),
        Point3::new(0.0, 0.0, 0.05),
        0.01,
        -Vector3::z(),
        Vector3::y(),
    );
    assert!(near(handle.horizontal_closing_error(FRAC_PI_2), 0.0));
    assert!(near(handle.horizontal_closing_error(-FRAC_PI_2), 0.0));
    assert!(near(handle.horizontal_closing_error(3.0 * FRAC_PI_2), 0.0));
    assert!(near(handle.horizontal_closing_error(0.0), FRAC_PI_2));
    assert!(near(handle.horizontal_closing_error(PI / 4.0), PI / 4.0));
    // A pencil lying along x is closed on across it, along y.
    let pencil = GraspLabel::round(
        Point3::new(-0.05, 0.0, 0.0),
        Point3::new(0.05, 0.0, 0.0),
        0.004,
        -Vector3::z(),
    );
    assert!(near(pencil.horizontal_closing_error(FRAC_PI_2), 0.0));
    assert!(near(pencil.horizontal_closing_error(0.0), FRAC_PI_2));
    // A standing stem is round about a vertical axis: any direction works.
    let stem = GraspLabel::round(
        Point3::origin(),
        Point3::new(0.0, 0.0, 0.08),
        0.004,
        Vector3::x(),
    );
    assert!(near(stem.horizontal_closing_error(1.3), 0.0));
    // Fingers closing vertically (a plate's rim from the side): no
    // horizontal direction is right or wrong.
    let rim = GraspLabel::segment(
        Point3::origin(),
        Point3::origin(),
        0.005,
        Vector3::x(),
        Vector3::z(),
    );
    assert_eq!(rim.horizontal_closing_error(0.3), None);
}

#[test]
fn grasp_heights_are_above_the_table_and_reproducible() {
    let classes = [ObjectClass::Mug, ObjectClass::Pencil];
    let h = objects::grasp_heights(&classes, 10, 3);
    assert!(h.len() >= 20, "{} heights", h.len());
    assert!(h.iter().all(|z| (0.0..0.4).contains(z)), "{h:?}");
    // A pencil lies on the table, a mug's handle stands higher.
    let pencils = objects::grasp_heights(&[ObjectClass::Pencil], 10, 3);
    let mugs = objects::grasp_heights(&[ObjectClass::Mug], 10, 3);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(mean(&pencils) < mean(&mugs), "{pencils:?} vs {mugs:?}");
    assert_eq!(h, objects::grasp_heights(&classes, 10, 3));
}

#[test]
fn objects_stand_on_tables_whose_edges_some_views_see() {
    let opts = SceneOptions::default();
    let scenes = 40;
    let mut past_the_edge = 0;
    for seed in 0..scenes {
        let s = labelled_scene(seed, &ObjectClass::TRAINING, &opts).unwrap();
        let t = s.scene.table.as_ref().unwrap();
        let on_table = |x: f64, y: f64| {
            (x - t.centre[0]).abs() <= t.half_size[0] && (y - t.centre[1]).abs() <= t.half_size[1]
        };
        for o in &s.scene.objects {
            let p = o.pose.translation.vector;
            assert!(
                on_table(p.x, p.y),
                "seed {seed}: object {} off the table",
                o.id
            );
        }
        // Where the image's border rays meet the table's plane.
        let (w, h) = (opts.width as f64, opts.height as f64);
        let border = (0..=8).flat_map(|i| {
            let f = i as f64 / 8.0;
            [(f * w, 0.0), (f * w, h), (0.0, f * h), (w, f * h)]
        });
        let sees_floor = border.into_iter().any(|(u, v)| {
            let r = s.camera.ray(u.min(w - 0.5), v.min(h - 0.5));
            let d = r.direction.into_inner();
            // A ray level or upwards never meets the table.
            d.z >= -1e-9 || {
                let l = (t.height - r.origin.z) / d.z;
                let p = r.origin + d * l;
                !on_table(p.x, p.y)
            }
        });
        past_the_edge += sees_floor as usize;
    }
    // A robot's camera sees the table's edge (STAIR 1's wrist camera does in
    // the simulator), so most training images must show it too.
    assert!(
        past_the_edge >= scenes as usize / 2,
        "{past_the_edge} of {scenes} views see past the table's edge"
    );
}

#[test]
fn the_paper_s_error_counts_from_the_grasp_region_not_the_label_s_axis() {
    use nalgebra::{Point3, Vector3};
    use objects::{GraspLabel, GRASP_COMPLIANCE_M};
    // A 1 cm thick bar along x from the origin to 10 cm.
    let radius = 0.005;
    let bar = GraspLabel::round(
        Point3::origin(),
        Point3::new(0.1, 0.0, 0.0),
        radius,
        -Vector3::z(),
    );
    let beside = Point3::new(0.05, 0.03, 0.0);
    assert!((bar.offset_from_axis(&beside) - Vector3::new(0.0, 0.03, 0.0)).norm() < 1e-12);
    assert!(
        (bar.distance_from_region(&beside) - (0.03 - radius - GRASP_COMPLIANCE_M)).abs() < 1e-12
    );
    // Past an end the axis's nearest point is that end.
    let past = Point3::new(0.13, 0.0, 0.04);
    assert!((bar.offset_from_axis(&past).norm() - 0.05).abs() < 1e-12);
    // On the surface, or within the gripper's compliance of it: no error.
    for d in [0.0, radius, radius + GRASP_COMPLIANCE_M] {
        assert_eq!(
            bar.distance_from_region(&Point3::new(0.02, 0.0, d)),
            0.0,
            "{d}"
        );
    }
    // A point label measures from the point.
    let point = GraspLabel::segment(
        Point3::origin(),
        Point3::origin(),
        0.0,
        -Vector3::z(),
        Vector3::x(),
    );
    let p = Point3::new(0.0, 0.0, 0.02);
    assert!((point.offset_from_axis(&p).norm() - 0.02).abs() < 1e-12);
}

/// A tape roll, a coil of wire and a bowl are round about their vertical
/// axis: a pinch grasp at any azimuth of the labelled ring is in the grasp
/// region and closes across it, while the ring's middle (where no part is)
/// stays outside.
#[test]
fn round_objects_are_labelled_all_the_way_round() {
    use nalgebra::Point3;
    for class in [
        ObjectClass::DuctTape,
        ObjectClass::CoiledWire,
        ObjectClass::Bowl,
    ] {
        for seed in 0..3 {
            let m = class.sample_seeded(seed);
            let name = format!("{class} seed {seed}");
            let first = m.grasps[0].centre();
            assert!(first.y.abs() < 1e-12 && first.x > 0.0, "{name}: {first:?}");
            let ring = first.x;
            for k in 0..72 {
                let azimuth = (k as f64 * 5.0).to_radians();
                let p = Point3::new(ring * azimuth.cos(), ring * azimuth.sin(), first.z);
                let nearest = m
                    .grasps
                    .iter()
                    .min_by(|a, b| {
                        a.offset_from_axis(&p)
                            .norm()
                            .total_cmp(&b.offset_from_axis(&p).norm())
                    })
                    .unwrap();
                assert_eq!(
                    nearest.distance_from_region(&p),
                    0.0,
                    "{name} at {k} x 5 deg"
                );
                let closing = nearest.horizontal_closing_error(azimuth).unwrap();
                assert!(
                    closing < 12f64.to_radians(),
                    "{name} at {k} x 5 deg: closing {} deg off the radius",
                    closing.to_degrees()
                );
            }
            let middle = Point3::new(0.0, 0.0, first.z);
            assert!(
                m.grasps
                    .iter()
                    .all(|g| g.distance_from_region(&middle) > 0.01),
                "{name}: the ring's empty middle counts as a grasp"
            );
        }
    }
}
