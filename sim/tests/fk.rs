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
        fingers_match_the_planners_hand_model(&robot, &sim);
    }
}

/// The planner checks grasps for collisions with `Robot::hand_boxes`; the
/// simulated fingers must be those boxes, or a grasp the planner finds
/// clear pushes the fingertips into the table.
fn fingers_match_the_planners_hand_model(robot: &kinematics::Robot, sim: &Sim) {
    let tool = sim.tool_pose();
    let model: Vec<_> = robot
        .hand_boxes(sim.gripper_opening())
        .into_iter()
        .filter(|b| b.is_finger)
        .collect();
    let physics = &sim.world.physics;
    assert_eq!(model.len(), sim.world.arm.fingers.len());
    for f in &sim.world.arm.fingers {
        let body = physics.bodies.get(f.body).unwrap();
        for &c in body.colliders() {
            let collider = physics.colliders.get(c).unwrap();
            let cuboid = collider.shape().as_cuboid().expect("fingers are boxes");
            let p = collider.position();
            let centre = nalgebra::Point3::new(
                p.translation.x as f64,
                p.translation.y as f64,
                p.translation.z as f64,
            );
            let in_tool = tool.inverse_transform_point(&centre);
            let nearest = model
                .iter()
                .map(|b| (b, (b.pose.translation.vector - in_tool.coords).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert!(
                nearest.1 < 1e-3,
                "{}: a simulated finger is centred at {in_tool} in the tool frame, {:.1} mm from the model's",
                robot.name(),
                nearest.1 * 1e3
            );
            let he = cuboid.half_extents;
            let mut sim_he: Vec<f64> = [he.x, he.y, he.z].iter().map(|&x| x as f64).collect();
            let mut model_he: Vec<f64> = nearest.0.half_extents.iter().copied().collect();
            sim_he.sort_by(f64::total_cmp);
            model_he.sort_by(f64::total_cmp);
            for (a, b) in sim_he.iter().zip(&model_he) {
                assert!(
                    (a - b).abs() < 1e-6,
                    "{}: finger half extents {sim_he:?} vs {model_he:?}",
                    robot.name()
                );
            }
        }
    }
}
