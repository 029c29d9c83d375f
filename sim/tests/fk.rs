use sim::{ObjectSpec, SceneKind, Sim, SimOptions};

#[test]
fn sim_links_sit_where_kinematics_puts_them() {
    for name in ["stair1", "stair2"] {
        let robot = kinematics::Robot::load(name).unwrap();
        let t0 = std::time::Instant::now();
        let sim = Sim::new(
            robot.clone(),
            SimOptions::new(
                SceneKind::Table,
                ObjectSpec::Class(objects::ObjectClass::Mug),
                1,
            ),
        )
        .unwrap();
        eprintln!("{name}: built in {:?}", t0.elapsed());
        let q = sim.joint_positions();
        let home = &robot.config().driver.home;
        eprintln!("q {q:?} home {home:?}");
        let frames = robot.frames(&q).unwrap();
        for (i, &b) in sim.world.arm.links.iter().enumerate() {
            let p = sim.world.physics.pose(b);
            let f = frames[i + 1];
            let d = (p.translation.vector - f.translation.vector).norm();
            let a = p.rotation.angle_to(&f.rotation);
            eprintln!("link {i}: pos err {d:.2e} rot err {a:.2e}");
            assert!(d < 1e-3 && a < 1e-3);
        }
        eprintln!("opening {}", sim.gripper_opening());
        eprintln!("object {:?}", sim.object_pose(0).unwrap().translation);
    }
}
