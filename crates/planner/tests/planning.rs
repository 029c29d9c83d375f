//! The planner's user-facing behaviour: collision-free picks for both arms,
//! trajectories within limits, reasons for failures, reproducible plans.

use std::f64::consts::FRAC_PI_2;
use std::sync::Arc;
use std::time::Instant;

use kinematics::Robot;
use nalgebra::{Isometry3, Point3, Vector3};
use planner::world::{CollisionWorld, Contact, Obstacle};
use planner::{scenes, ApproachKind, PlanError, Planner, PlannerOptions, Trajectory};

fn planner(robot: &str, scene: &str, options: PlannerOptions) -> Planner {
    let robot = Arc::new(Robot::load(robot).unwrap());
    let world = scenes::world(&robot, scene, options.margin).unwrap();
    Planner::new(robot, world, options).unwrap()
}

/// Every sample of a trajectory is within limits, collision-free, and the
/// velocities and accelerations respect the robot's limits.
fn assert_executable(p: &Planner, traj: &Trajectory, opening: f64, check_collisions: bool) {
    let robot = p.robot();
    let joints = &robot.config().joints;
    for w in traj.points.windows(2) {
        let dt = w[1].time - w[0].time;
        assert!(dt > 0.0, "times must increase");
        for (j, cfg) in joints.iter().enumerate() {
            assert!(
                w[1].velocities[j].abs() <= cfg.max_velocity + 1e-9,
                "{} velocity",
                cfg.name
            );
            let acc = (w[1].velocities[j] - w[0].velocities[j]) / dt;
            assert!(
                acc.abs() <= cfg.max_acceleration * (1.0 + 1e-6) + 1e-9,
                "{} acceleration {acc}",
                cfg.name
            );
        }
    }
    for pt in &traj.points {
        robot.check_limits(&pt.positions).unwrap();
        if check_collisions {
            assert_eq!(
                p.world().check(robot, &pt.positions, opening).unwrap(),
                None,
                "at t = {}",
                pt.time
            );
        }
    }
}

#[test]
fn home_poses_are_collision_free_and_the_table_is_an_obstacle() {
    for name in ["stair1", "stair2"] {
        let robot = Robot::load(name).unwrap();
        let world = CollisionWorld::with_table(&robot, 0.005);
        let home = robot.config().driver.home.clone();
        let max = robot.config().gripper.max_opening;
        assert_eq!(world.check(&robot, &home, max).unwrap(), None, "{name}");
        assert!(
            world.clearance(&robot, &home, max).unwrap() > 0.01,
            "{name}"
        );
    }
    // Katana reaching straight down through the table top.
    let robot = Robot::load("stair1").unwrap();
    let world = CollisionWorld::with_table(&robot, 0.005);
    let down = [0.0, 0.2, -1.5, -0.3, 0.0];
    match world.check(&robot, &down, 0.05).unwrap() {
        Some(Contact::Obstacle { obstacle, .. }) => assert_eq!(obstacle, "table"),
        other => panic!("expected a table contact, got {other:?}"),
    }
}

#[test]
fn fingers_may_touch_the_target_but_the_palm_may_not() {
    let robot = Robot::load("stair1").unwrap();
    let home = robot.config().driver.home.clone();
    let tool = robot.tool_pose(&home).unwrap();
    let mut world = CollisionWorld::new(0.0);
    // A thin box straddling one finger's pad.
    let g = &robot.config().gripper;
    let finger_x = tool * Point3::new(0.0, 0.02 + g.finger_thickness / 2.0, 0.0);
    world.set_target(Some(Obstacle::cuboid(
        "target",
        Isometry3::translation(finger_x.x, finger_x.y, finger_x.z),
        Vector3::new(0.002, 0.002, 0.002),
    )));
    assert_eq!(world.check(&robot, &home, 0.04).unwrap(), None);
    // The same box at the palm is a contact.
    let palm = robot
        .hand_boxes(0.04)
        .into_iter()
        .find(|b| !b.is_finger)
        .unwrap();
    let at_palm = tool * palm.pose * Point3::origin();
    world.set_target(Some(Obstacle::cuboid(
        "target",
        Isometry3::translation(at_palm.x, at_palm.y, at_palm.z),
        Vector3::new(0.002, 0.002, 0.002),
    )));
    match world.check(&robot, &home, 0.04).unwrap() {
        Some(Contact::Target { part }) => assert!(part == "palm" || part == "wrist", "{part}"),
        other => panic!("expected the palm to touch the target, got {other:?}"),
    }
}

#[test]
fn katana_picks_an_object_near_its_base_from_above() {
    let mut p = planner("stair1", "table", PlannerOptions::default());
    let home = p.robot().config().driver.home.clone();
    let point = Point3::new(0.28, 0.05, 0.02);
    let plan = p.plan_pick(&home, &point, 0.4).unwrap();
    assert_eq!(plan.grasp.kind, ApproachKind::Downward);
    let tool = p.robot().tool_pose(&plan.q_grasp).unwrap();
    // Straight above the point: 2 cm up, the fingertips (half a finger
    // below the grasp centre) would come within the collision margin of the
    // table, so the hand is raised until they clear it, and no further.
    let g = &p.robot().config().gripper;
    let tips = tool.translation.z - g.finger_length / 2.0;
    let table = p.robot().config().table.top_z;
    let clear = p.world().finger_margin() + planner::TABLE_CLEARANCE;
    assert!((tool.translation.vector.xy() - point.coords.xy()).norm() < 1e-3);
    assert!(
        point.z - g.finger_length / 2.0 < table + clear,
        "the point needs the raise"
    );
    assert!(
        (tips - (table + clear)).abs() < 1e-3,
        "fingertips at {tips}"
    );
    assert!((tool.rotation * Vector3::z()).dot(&-Vector3::z()) > 0.999);
    // The approach ends at the grasp; the transit starts at home and ends
    // where the approach begins.
    assert_eq!(plan.transit.points[0].positions, home);
    assert_eq!(
        plan.transit.final_positions(),
        plan.approach.points[0].positions.as_slice()
    );
    assert_eq!(plan.approach.final_positions(), plan.q_grasp.as_slice());
    assert_executable(&p, &plan.transit, plan.opening, true);
    assert_executable(&p, &plan.approach, plan.opening, true);
    assert_executable(&p, &plan.lift, 0.0, false);
    // The lift raises the hand by the configured height.
    let lifted = p.robot().tool_pose(plan.lift.final_positions()).unwrap();
    assert!((lifted.translation.z - tool.translation.z - 0.3).abs() < 1e-3);
}

#[test]
fn katana_grasps_far_objects_outwards() {
    let mut p = planner("stair1", "table", PlannerOptions::default());
    let home = p.robot().config().driver.home.clone();
    let plan = p
        .plan_pick(&home, &Point3::new(0.42, -0.1, 0.05), 0.0)
        .unwrap();
    assert_eq!(plan.grasp.kind, ApproachKind::Outward);
    assert_executable(&p, &plan.transit, plan.opening, true);
}

#[test]
fn wam_picks_from_the_dishwasher_rack_with_clearance() {
    let mut p = planner("stair2", "dishwasher", PlannerOptions::default());
    let home = p.robot().config().driver.home.clone();
    let (x0, y0) = scenes::work_centre(p.robot());
    let point = Point3::new(x0 + 0.02, y0 + 0.02, 0.15);
    let plan = p.plan_pick(&home, &point, 0.0).unwrap();
    assert!(plan.clearance > 0.0);
    assert_executable(&p, &plan.transit, plan.opening, true);
    assert_executable(&p, &plan.approach, plan.opening, true);
    // The roadmap is kept for the next query, which reuses it.
    let kept = p.roadmap_size();
    assert!(kept > 0);
    let again = p
        .plan_pick(&home, &Point3::new(x0 + 0.02, y0 - 0.02, 0.15), 0.5)
        .unwrap();
    // The roadmap is per hand opening (unless the opening is planned).
    assert_eq!(again.opening, plan.opening);
    assert!(p.roadmap_size() >= kept);
    assert_executable(&p, &again.transit, again.opening, true);
}

#[test]
fn the_same_seed_gives_the_same_plan() {
    let run = || {
        let mut p = planner(
            "stair2",
            "clutter",
            PlannerOptions {
                seed: 5,
                ..PlannerOptions::default()
            },
        );
        let home = p.robot().config().driver.home.clone();
        let plan = p
            .plan_pick(&home, &Point3::new(0.45, 0.0, 0.05), 0.3)
            .unwrap();
        plan.transit
            .points
            .iter()
            .flat_map(|pt| pt.positions.iter().map(|v| v.to_bits()))
            .collect::<Vec<u64>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn unreachable_grasps_fail_fast_with_a_reason() {
    let mut p = planner("stair1", "table", PlannerOptions::default());
    let home = p.robot().config().driver.home.clone();
    let started = Instant::now();
    match p.plan_pick(&home, &Point3::new(1.5, 0.0, 0.05), 0.0) {
        Err(PlanError::OutOfReach { distance, reach }) => assert!(distance > reach),
        other => panic!("expected OutOfReach, got {other:?}"),
    }
    // No roadmap was built: the time limit was not spent on it.
    assert_eq!(p.roadmap_size(), 0);
    assert!(started.elapsed() < p.options().time_limit);

    // Inside the table: in reach, but every hand pose collides.
    let err = p
        .plan_pick(&home, &Point3::new(0.3, 0.0, -0.03), 0.0)
        .unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, PlanError::NoGrasp { .. }), "{msg}");
    assert!(msg.contains("downward") && msg.contains("outward"), "{msg}");

    let err = p
        .plan_pick(&home, &Point3::new(f64::NAN, 0.0, 0.0), 0.0)
        .unwrap_err();
    assert!(err.to_string().contains("expected finite numbers"), "{err}");
}

#[test]
fn the_opening_is_as_small_as_the_object_allows() {
    let robot = Arc::new(Robot::load("stair1").unwrap());
    let mut world = scenes::world(&robot, "table", 0.005).unwrap();
    // A 3 cm wide, 6 cm tall block, grasped 1.5 cm below its top (the palm
    // sits half a finger above the grasp centre); the fingers close along
    // the gripper's axis.
    let point = Point3::new(0.28, 0.0, 0.045);
    world.set_target(Some(Obstacle::cuboid(
        "block",
        Isometry3::translation(point.x, point.y, 0.03),
        Vector3::new(0.015, 0.015, 0.03),
    )));
    let mut p = Planner::new(robot, world, PlannerOptions::default()).unwrap();
    let home = p.robot().config().driver.home.clone();
    let plan = p.plan_pick(&home, &point, 0.0).unwrap();
    let clearance = p.options().opening_clearance;
    assert!(plan.opening >= 0.03 + clearance - 1e-9, "{}", plan.opening);
    assert!(
        plan.opening <= 0.03 + clearance + 0.005 + 2.0 * p.options().margin,
        "{}",
        plan.opening
    );
}

#[test]
fn kdl_forward_kinematics_matches_ours_for_both_arms() {
    // The chain the bridge builds from the config's DH rows must be the same
    // arm as the pure-Rust model the simulator and collision checks use.
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for name in ["stair1", "stair2"] {
        let robot = Robot::load(name).unwrap();
        let chain = planner::plan::kdl_chain(&robot).unwrap();
        for _ in 0..200 {
            let q: Vec<f64> = robot
                .config()
                .joints
                .iter()
                .map(|j| rng.gen_range(j.lower..=j.upper))
                .collect();
            let ours = robot.tool_pose(&q).unwrap().to_homogeneous();
            let kdl = chain.fk(&q).unwrap().to_homogeneous();
            assert!((ours - kdl).abs().max() < 1e-12, "{name} at {q:?}");
        }
    }
}

#[test]
fn katana_in_clutter_can_plan_its_opening_as_a_sixth_dimension() {
    // Sec. 5: in clutter the Katana's gripper opening is planned along with
    // its five joints, so the hand can narrow to pass between obstacles.
    let options = PlannerOptions {
        plan_opening: true,
        ..PlannerOptions::default()
    };
    let mut p = planner("stair1", "clutter", options);
    let home = p.robot().config().driver.home.clone();
    let (x0, y0) = scenes::work_centre(p.robot());
    let plan = p
        .plan_pick(&home, &Point3::new(x0 - 0.12, y0, 0.03), 0.0)
        .unwrap();
    assert_executable(&p, &plan.approach, plan.opening, true);
    // Every transit waypoint is free at the opening planned for it, and the
    // plan ends at the opening chosen for the grasp.
    assert_eq!(plan.transit_openings.len(), plan.transit_waypoints.len());
    for (q, o) in plan.transit_waypoints.iter().zip(&plan.transit_openings) {
        assert!(p.world().is_free(p.robot(), q, *o), "opening {o}");
    }
    assert!((plan.transit_openings.last().unwrap() - plan.opening).abs() < 1e-9);
}

/// A changed scene (a rack put on the table): the old roadmap, whose edges
/// were checked against the old scene, is dropped, and the next plan is
/// built and checked against the new one.
#[test]
fn a_new_scene_rebuilds_the_roadmap_and_plans_around_it() {
    let mut p = planner("stair2", "table", PlannerOptions::default());
    let home = p.robot().config().driver.home.clone();
    let (x0, y0) = scenes::work_centre(p.robot());
    let point = Point3::new(x0 + 0.02, y0 + 0.02, 0.15);
    p.plan_pick(&home, &point, 0.0).unwrap();
    assert!(p.roadmap_size() > 0);
    let robot = p.robot().clone();
    let rack = scenes::world(&robot, "dishwasher", p.options().margin).unwrap();
    let obstacles = rack.obstacles().len();
    p.set_world(rack);
    assert_eq!(p.roadmap_size(), 0, "the old roadmap is gone");
    assert_eq!(p.world().obstacles().len(), obstacles);
    let plan = p.plan_pick(&home, &point, 0.0).unwrap();
    assert!(p.roadmap_size() > 0, "a new roadmap in the rack");
    assert_executable(&p, &plan.transit, plan.opening, true);
    assert_executable(&p, &plan.approach, plan.opening, true);
}

#[test]
fn a_low_point_in_the_rack_is_raised_until_the_fingertips_clear_its_floor() {
    // A bowl's rim 3.7 cm above the rack's floor, in the middle slot: the
    // WAM's fingertips reach 6 cm below the grasp centre.
    let options = PlannerOptions::default();
    let mut rack = planner("stair2", "dishwasher", options.clone());
    let robot = rack.robot().clone();
    let (x0, y0) = scenes::work_centre(&robot);
    let top = robot.config().table.top_z;
    let floor = objects::fixtures::rack_floor(top);
    let point = Point3::new(x0 + 0.066, y0 + 0.009, floor + 0.037);
    let g = &robot.config().gripper;
    assert!(
        point.z - g.finger_length / 2.0 < floor,
        "the point needs the raise"
    );
    let home = robot.config().driver.home.clone();
    let plan = rack.plan_pick(&home, &point, FRAC_PI_2).unwrap();
    assert_eq!(plan.grasp.kind, ApproachKind::Downward);
    let tool = robot.tool_pose(&plan.q_grasp).unwrap();
    let clear = rack.world().finger_margin() + planner::TABLE_CLEARANCE;
    let tips = tool.translation.z - g.finger_length / 2.0;
    assert!((tool.translation.vector.xy() - point.coords.xy()).norm() < 1e-3);
    assert!(
        (tips - (floor + clear)).abs() < 2e-3,
        "fingertips at {tips}, floor at {floor}"
    );

    // Over the bare table the same hand pose is high enough as it is.
    let pose = planner::GraspPose {
        kind: ApproachKind::Downward,
        target: kinematics::GraspTarget {
            position: point,
            approach: -Vector3::z_axis(),
            closing: Some(Vector3::x_axis()),
        },
        pre_grasp: point + Vector3::z() * options.approach_distance,
    };
    let table = CollisionWorld::with_table(&robot, options.margin);
    let kept = planner::clear_of_surfaces(&robot, &table, pose, clear);
    assert_eq!(kept, pose);
    let raised = planner::clear_of_surfaces(&robot, rack.world(), pose, clear);
    assert!((raised.target.position.z - (floor + clear + g.finger_length / 2.0)).abs() < 2e-3);
    assert!(
        (raised.pre_grasp.z - raised.target.position.z - options.approach_distance).abs() < 1e-9
    );
}

#[test]
fn the_surface_below_a_point_is_the_top_of_what_is_under_it() {
    let robot = Robot::load("stair1").unwrap();
    let top = robot.config().table.top_z;
    let mut world = CollisionWorld::with_table(&robot, 0.0);
    let above = |x: f64, y: f64, z: f64| Point3::new(x, y, top + z);
    let at = |w: &CollisionWorld, p: Point3<f64>| w.surface_below(&p, 1.0);
    assert!((at(&world, above(0.3, 0.0, 0.2)).unwrap() - top).abs() < 1e-6);
    world.add(Obstacle::cuboid(
        "crate",
        Isometry3::translation(0.3, 0.0, top + 0.05),
        Vector3::new(0.05, 0.05, 0.05),
    ));
    assert!((at(&world, above(0.3, 0.0, 0.2)).unwrap() - (top + 0.1)).abs() < 1e-6);
    assert!((at(&world, above(0.3, 0.2, 0.2)).unwrap() - top).abs() < 1e-6);
    // From inside the crate: nothing above the point's own height.
    assert!(at(&world, above(0.3, 0.0, 0.05)).unwrap() < top + 0.05);
    // Looking no deeper than the way down to the crate finds nothing.
    assert_eq!(world.surface_below(&above(0.3, 0.0, 0.2), 0.05), None);
}
