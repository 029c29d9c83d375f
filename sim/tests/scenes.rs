//! The scenes (table, boxes, dishwasher), user meshes, bad input, pacing,
//! and the pictures (snapshots, GIF).

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use kinematics::Robot;
use objects::ObjectClass;
use sim::node::{NodeOptions, SimNode};
use sim::view::{self, View};
use sim::{ObjectSpec, SceneKind, Sim, SimError, SimOptions};

fn build(robot: &str, scene: SceneKind, object: ObjectSpec, seed: u64) -> Sim {
    Sim::new(
        Robot::load(robot).unwrap(),
        SimOptions::new(scene, object, seed),
    )
    .unwrap()
}

fn lowest_z(sim: &Sim, i: usize) -> f64 {
    let o = &sim.world.objects[i];
    let pose = sim.object_pose(i).unwrap();
    o.model
        .parts
        .iter()
        .flat_map(|p| p.mesh.positions().iter().map(|v| (pose * v).z))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn objects_rest_on_their_supports_in_every_scene() {
    for robot in ["stair1", "stair2"] {
        let top = Robot::load(robot).unwrap().config().table.top_z;
        for scene in SceneKind::ALL {
            let mut s = build(robot, scene, ObjectSpec::Class(ObjectClass::Mug), 4);
            s.run_for(1.0);
            let support = match scene {
                SceneKind::Table => top,
                SceneKind::Boxes => {
                    let b = &s.world.fixtures[0];
                    b.pose.translation.z + b.half_extents.z
                }
                // The rack floor's top.
                SceneKind::Dishwasher => {
                    let f = &s.world.fixtures[0];
                    f.pose.translation.z + f.half_extents.z
                }
            };
            let z = lowest_z(&s, 0);
            assert!(
                (z - support).abs() < 0.004,
                "{robot} {scene:?}: object at {z}, support at {support}"
            );
            let v = &s.ground_truth().objects[0].linear_velocity;
            assert!(
                v.iter().all(|c| c.abs() < 0.01),
                "{robot} {scene:?} still moving: {v:?}"
            );
            if scene == SceneKind::Dishwasher {
                assert!(s.world.objects.len() >= 3, "a rack with several items");
                assert!(s.world.fixtures.len() > 5, "floor, walls and tines");
            }
        }
    }
}

#[test]
fn a_user_mesh_becomes_an_object() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("block.obj");
    // A 4 x 3 x 6 cm block standing on z = 0.
    let (x, y, z) = (0.02, 0.015, 0.06);
    let mut obj = String::new();
    for (i, j, k) in [
        (-1., -1., 0.),
        (1., -1., 0.),
        (1., 1., 0.),
        (-1., 1., 0.),
        (-1., -1., 1.),
        (1., -1., 1.),
        (1., 1., 1.),
        (-1., 1., 1.),
    ] {
        obj += &format!("v {} {} {}\n", i * x, j * y, k * z);
    }
    for f in [
        "1 3 2", "1 4 3", "5 6 7", "5 7 8", "1 2 6", "1 6 5", "2 3 7", "2 7 6", "3 4 8", "3 8 7",
        "4 1 5", "4 5 8",
    ] {
        obj += &format!("f {f}\n");
    }
    std::fs::write(&path, obj).unwrap();
    let spec: ObjectSpec = path.to_str().unwrap().parse().unwrap();
    let mut s = build("stair1", SceneKind::Table, spec, 2);
    s.run_for(0.5);
    assert_eq!(s.world.objects[0].model.name, "block");
    let z = lowest_z(&s, 0);
    assert!(z.abs() < 0.003, "{z}");
    assert!(s.world.objects[0].mass > 0.0);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    assert!(matches!(
        "spork".parse::<ObjectSpec>(),
        Err(SimError::UnknownObject { .. })
    ));
    assert!(matches!(
        "kitchen".parse::<SceneKind>(),
        Err(SimError::UnknownScene(_))
    ));
    let robot = Robot::load("stair1").unwrap();
    let missing = ObjectSpec::File("/nonexistent/thing.obj".into());
    assert!(Sim::new(robot.clone(), SimOptions::new(SceneKind::Table, missing, 0)).is_err());
    let mut o = SimOptions::new(SceneKind::Table, ObjectSpec::Class(ObjectClass::Mug), 0);
    o.world.dt = f64::NAN;
    assert!(Sim::new(robot.clone(), o).is_err());
    let mut o = SimOptions::new(SceneKind::Table, ObjectSpec::Class(ObjectClass::Mug), 0);
    o.world.solver_iterations = 0;
    assert!(Sim::new(robot, o).is_err());
}

#[test]
fn runs_faster_than_real_time_unless_paced() {
    let lcm = lcm::Lcm::new("memq://").unwrap();
    let fast = build(
        "stair1",
        SceneKind::Table,
        ObjectSpec::Class(ObjectClass::Eraser),
        1,
    );
    let mut node = SimNode::new(
        fast,
        &lcm,
        NodeOptions {
            duration: Some(1.0),
            camera_rate_hz: 0.0,
            ..NodeOptions::default()
        },
    )
    .unwrap();
    let s = node.run(&AtomicBool::new(false)).unwrap();
    assert!((s.sim_time - 1.0).abs() < 0.01, "{}", s.sim_time);
    assert!(s.wall_time < 1.0, "1 s simulated took {} s", s.wall_time);

    let paced = build(
        "stair1",
        SceneKind::Table,
        ObjectSpec::Class(ObjectClass::Eraser),
        1,
    );
    let mut node = SimNode::new(
        paced,
        &lcm,
        NodeOptions {
            duration: Some(0.3),
            realtime: true,
            camera_rate_hz: 0.0,
            ..NodeOptions::default()
        },
    )
    .unwrap();
    let t = Instant::now();
    let s = node.run(&AtomicBool::new(false)).unwrap();
    let wall = t.elapsed().as_secs_f64();
    assert!(wall >= 0.29, "paced 0.3 s took {wall} s");
    assert!(s.sim_time >= 0.29);
}

#[test]
fn snapshots_and_a_gif_of_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let lcm = lcm::Lcm::new("memq://").unwrap();
    let s = build(
        "stair2",
        SceneKind::Dishwasher,
        ObjectSpec::Class(ObjectClass::Mug),
        1,
    );
    let view = View {
        width: 96,
        height: 72,
        ..View::default_for(&s)
    };
    let mut node = SimNode::new(
        s,
        &lcm,
        NodeOptions {
            duration: Some(0.5),
            camera_rate_hz: 0.0,
            snapshot_every: Some(0.25),
            snapshot_dir: Some(dir.path().to_path_buf()),
            snapshot_view: Some(view),
            ..NodeOptions::default()
        },
    )
    .unwrap();
    let summary = node.run(&AtomicBool::new(false)).unwrap();
    assert_eq!(summary.snapshots, 3, "t = 0, 0.25, 0.5");
    // Rendered on their own thread, but every one is on disk when run
    // returns; and a second run goes on writing them.
    let pngs = |dir: &std::path::Path| -> Vec<_> {
        let mut v: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        v.sort();
        v
    };
    assert_eq!(pngs(dir.path()).len(), 3);
    let again = node.run(&AtomicBool::new(false)).unwrap();
    assert_eq!(again.snapshots, 5, "and t = 0.75, 1.0");
    let pngs = pngs(dir.path());
    assert_eq!(pngs.len(), 5);
    let img = image::open(&pngs[0]).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (96, 72));
    // The rack and the objects are in view: the image is not one colour.
    let first = img.get_pixel(0, 0);
    assert!(img.pixels().filter(|p| *p != first).count() > 1000);

    let sim = node.into_sim();
    let frames: Vec<_> = (0..3)
        .map(|_| view::snapshot(&sim, &view, &view::camera_options(0)).unwrap())
        .collect();
    let gif = dir.path().join("pick.gif");
    view::save_gif(&frames, &gif, 100).unwrap();
    let bytes = std::fs::read(&gif).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
}

/// Thin objects of many convex pieces lie on the table, not in it: the
/// planner brings the fingertips to 1 mm above the table to close under a
/// fork's 2.5 mm handle, so an object sunk a millimetre is closed over.
#[test]
fn thin_many_piece_objects_rest_on_the_table_not_in_it() {
    let top = Robot::load("stair1").unwrap().config().table.top_z;
    for (class, seed) in [
        (ObjectClass::Fork, 221),
        (ObjectClass::Keys, 207),
        (ObjectClass::Spoon, 220),
        (ObjectClass::Plate, 219),
    ] {
        let mut s = build("stair1", SceneKind::Table, ObjectSpec::Class(class), seed);
        s.run_for(1.0);
        let depth = top - lowest_z(&s, 0);
        assert!(
            depth.abs() < 0.0003,
            "{class} seed {seed}: lowest point {:.2} mm below the table top, expected within 0.3 mm of it",
            depth * 1e3
        );
    }
}

/// Tall glasses stand on their round feet. parry takes only four
/// neighbouring corners of a 64-cornered foot for the contact, and without
/// the collision shape's contact pads a martini glass tipped over on its
/// own within 4 s.
#[test]
fn upright_stemware_stays_upright() {
    let tilt = |s: &Sim| {
        let up = s.object_pose(0).unwrap().rotation * ::nalgebra::Vector3::z();
        up.z.clamp(-1.0, 1.0).acos().to_degrees()
    };
    let mut upright = 0;
    for class in [ObjectClass::MartiniGlass, ObjectClass::WineGlass] {
        for seed in 0..4 {
            let mut s = build("stair1", SceneKind::Table, ObjectSpec::Class(class), seed);
            s.run_for(0.1);
            if tilt(&s) > 2.0 {
                continue; // this seed lays it on its side or upside down
            }
            upright += 1;
            s.run_for(5.0);
            // Fallen, it lies at 80 degrees or more; standing, it rocks by
            // about a degree.
            assert!(
                tilt(&s) < 3.0,
                "{class} seed {seed} tilted {:.1} degrees standing still",
                tilt(&s)
            );
        }
    }
    assert!(
        upright >= 2,
        "only {upright} upright glasses among the seeds"
    );
}

/// On a box, the object's first grasp label overhangs the box's edge so
/// fingers can close around it from above and below (footnote 2).
#[test]
fn a_box_is_set_back_from_the_grasp_label() {
    let mut lying = 0;
    for seed in 0..5 {
        let mut s = build(
            "stair1",
            SceneKind::Boxes,
            ObjectSpec::Class(ObjectClass::Book),
            seed,
        );
        s.run_for(1.0);
        let b = &s.world.fixtures[0];
        let top = b.pose.translation.z + b.half_extents.z;
        if (lowest_z(&s, 0) - top).abs() > 0.004 {
            // Some seeds stand the book on its tail, 15-28 cm tall on a
            // box: it falls off whether or not the box is set back.
            continue;
        }
        lying += 1;
        let pose = s.object_pose(0).unwrap();
        let label = s.world.objects[0].model.grasps[0].transformed(&pose);
        let c = label.centre();
        let beyond = |centre_x: f64, centre_y: f64| {
            (c.x - centre_x).abs().max((c.y - centre_y).abs()) - b.half_extents.x
        };
        let com = pose
            * s.world.objects[0]
                .model
                .mass_properties()
                .unwrap()
                .centre_of_mass;
        let set_back = beyond(b.pose.translation.x, b.pose.translation.y);
        let centred = beyond(com.x, com.y);
        assert!(
            set_back > 0.005 && set_back > centred + 0.005,
            "seed {seed}: the label's centre is {set_back:.3} m beyond the box's edge, \
             {centred:.3} m under a box centred on the book"
        );
    }
    assert!(lying >= 3, "only {lying} of 5 books stayed on their boxes");
}

#[test]
fn a_mug_whose_decomposition_made_parry_panic_is_built() {
    // parry's VHACD panicked on this mug's handle (`stair demo --seed 210`
    // took the demo and the simulator down). A fresh cache, so that the
    // decomposition really runs rather than being read back.
    let cache = tempfile::tempdir().unwrap();
    let mut o = SimOptions::new(SceneKind::Table, ObjectSpec::Class(ObjectClass::Mug), 210);
    o.world.cache_dir = cache.path().to_path_buf();
    let s = Sim::new(Robot::load("stair1").unwrap(), o).unwrap();
    assert!(s.world.objects[0].mass > 0.0);
    // It came to rest on the table, so it collides as a solid.
    let table = s.robot().config().table.top_z;
    assert!(
        (lowest_z(&s, 0) - table).abs() < 0.01,
        "{}",
        lowest_z(&s, 0)
    );
}

/// A plate in the rack stands on its edge, faces across its slot, leaning
/// on a row of tines or the rack's wall as a person loads one (Sec. 6.3),
/// not lying flat with the tines through it, and stays so: its top rim is
/// then above the wires, where a hand can close across it.
#[test]
fn plates_in_the_rack_stand_on_their_edges() {
    let mut plates = 0;
    for (robot, seed) in ["stair1", "stair2"]
        .into_iter()
        .flat_map(|r| (200..204).map(move |seed| (r, seed)))
    {
        let mut s = build(
            robot,
            SceneKind::Dishwasher,
            ObjectSpec::Class(ObjectClass::Plate),
            seed,
        );
        s.run_for(3.0);
        let floor = {
            let f = &s.world.fixtures[0];
            f.pose.translation.z + f.half_extents.z
        };
        for i in 0..s.world.objects.len() {
            if s.world.objects[i].model.class != Some(ObjectClass::Plate) {
                continue;
            }
            plates += 1;
            let axis = s.object_pose(i).unwrap().rotation * ::nalgebra::Vector3::z();
            // Lying flat, its axis would be vertical (90 degrees).
            let lean = axis.z.abs().asin().to_degrees();
            assert!(
                lean < 25.0,
                "{robot} seed {seed} plate {i}: leans {lean:.1} degrees off vertical"
            );
            let bottom = lowest_z(&s, i);
            assert!(
                (bottom - floor).abs() < 0.004,
                "{robot} seed {seed} plate {i}: lowest at {bottom:.4}, the rack's floor at {floor:.4}"
            );
            let v = &s.ground_truth().objects[i].linear_velocity;
            assert!(
                v.iter().all(|c| c.abs() < 0.01),
                "{robot} seed {seed} plate {i} still moving: {v:?}"
            );
        }
    }
    assert!(plates >= 10, "only {plates} plates in the racks");
}
