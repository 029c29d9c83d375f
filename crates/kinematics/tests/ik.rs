//! The grasp IK reaches poses the arms can reach, refuses ones they cannot,
//! and is reproducible for a seed.

use kinematics::{GraspTarget, IkError, IkOptions, Robot};
use nalgebra::{Point3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn target_at(robot: &Robot, q: &[f64], with_closing: bool) -> GraspTarget {
    let tool = robot.tool_pose(q).unwrap();
    let closing = Vector3::from(robot.config().gripper.closing_axis);
    GraspTarget {
        position: Point3::from(tool.translation.vector),
        approach: Unit::new_normalize(tool.rotation * Vector3::z()),
        closing: with_closing.then(|| Unit::new_normalize(tool.rotation * closing)),
    }
}

fn success_rate(name: &str, with_closing: bool, n: usize) -> f64 {
    let robot = Robot::load(name).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let home = robot.config().driver.home.clone();
    let mut ok = 0;
    for k in 0..n {
        let q: Vec<f64> = robot
            .config()
            .joints
            .iter()
            .map(|j| rng.gen_range(j.lower..=j.upper))
            .collect();
        let target = target_at(&robot, &q, with_closing);
        let opts = IkOptions {
            rng_seed: k as u64,
            ..IkOptions::default()
        };
        if let Ok(sol) = robot.ik(&target, &home, &opts) {
            robot.check_limits(&sol.q).unwrap();
            let reached = robot.tool_pose(&sol.q).unwrap();
            assert!((reached.translation.vector - target.position.coords).norm() <= 1e-4);
            let z = reached.rotation * Vector3::z();
            assert!(z.dot(&target.approach) > (1e-3f64).cos() - 1e-12);
            ok += 1;
        }
    }
    ok as f64 / n as f64
}

#[test]
fn reaches_random_reachable_grasps_on_both_arms() {
    // Targets are FK of random in-limit configurations, so every one is
    // reachable; the solver must find nearly all of them from the home pose.
    for (name, closing) in [("stair1", false), ("stair1", true), ("stair2", true)] {
        let rate = success_rate(name, closing, 60);
        assert!(rate >= 0.95, "{name} (closing axis {closing}): {rate}");
    }
}

#[test]
fn out_of_reach_is_an_error_with_the_residual() {
    let robot = Robot::load("stair1").unwrap();
    let target = GraspTarget {
        position: Point3::new(2.0, 0.0, 0.1),
        approach: -Vector3::z_axis(),
        closing: None,
    };
    let opts = IkOptions {
        restarts: 5,
        ..IkOptions::default()
    };
    match robot.ik(&target, &robot.config().driver.home, &opts) {
        Err(IkError::Unreachable {
            position_error,
            starts,
            ..
        }) => {
            assert_eq!(starts, 6);
            assert!(position_error > 1.0, "{position_error}");
        }
        other => panic!("expected Unreachable, got {other:?}"),
    }
}

#[test]
fn nan_targets_and_bad_seeds_are_refused() {
    let robot = Robot::load("stair2").unwrap();
    let home = robot.config().driver.home.clone();
    let bad = GraspTarget {
        position: Point3::new(f64::NAN, 0.0, 0.0),
        approach: -Vector3::z_axis(),
        closing: None,
    };
    let err = robot.ik(&bad, &home, &IkOptions::default()).unwrap_err();
    assert_eq!(err, IkError::NotFinite { what: "position" });
    let good = GraspTarget {
        position: Point3::new(0.5, 0.0, 0.2),
        ..bad
    };
    let err = robot
        .ik(&good, &home[..3], &IkOptions::default())
        .unwrap_err();
    assert!(err.to_string().contains("expected 7 joint values"), "{err}");
}

#[test]
fn same_seed_same_solution() {
    let robot = Robot::load("stair2").unwrap();
    let target = GraspTarget {
        position: Point3::new(0.5, 0.1, 0.1),
        approach: -Vector3::z_axis(),
        closing: Some(Vector3::y_axis()),
    };
    let opts = IkOptions {
        rng_seed: 3,
        ..IkOptions::default()
    };
    let a = robot.ik(&target, &[0.0; 7], &opts).unwrap();
    let b = robot.ik(&target, &[0.0; 7], &opts).unwrap();
    assert_eq!(
        a.q.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.q.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn katana_reaches_a_top_down_grasp_on_the_table() {
    // The paper's common case for STAIR 1: an object near the base grasped
    // from above, wrist turned to the predicted angle.
    let robot = Robot::load("stair1").unwrap();
    let angle: f64 = 0.6;
    let target = GraspTarget {
        position: Point3::new(0.3, 0.1, 0.04),
        approach: -Vector3::z_axis(),
        closing: Some(Unit::new_normalize(Vector3::new(
            angle.cos(),
            angle.sin(),
            0.0,
        ))),
    };
    let sol = robot
        .ik(&target, &robot.config().driver.home, &IkOptions::default())
        .unwrap();
    assert!(sol.closing_error < 1e-3, "{sol:?}");
}

#[test]
fn the_tool_rotation_points_the_hand_along_the_approach_for_every_closing() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let tool_closing = Vector3::y();
    let check = |approach: Unit<Vector3<f64>>, closing: Vector3<f64>| {
        let q = kinematics::tool_rotation(&approach, &closing, &tool_closing);
        let z = q * Vector3::z();
        assert!(
            (z - approach.into_inner()).norm() < 1e-12,
            "{approach:?} {closing:?}: {z:?}"
        );
        let c = q * tool_closing;
        let across = closing - approach.into_inner() * closing.dot(&approach);
        if across.norm() > 1e-6 {
            assert!(
                (c - across.normalize()).norm() < 1e-12,
                "{approach:?} {closing:?}: {c:?}"
            );
        }
        assert!(c.dot(&approach).abs() < 1e-12);
    };
    // Downward hands are half turns: with the fingers closing along the
    // tool's own axis (a wrist angle of 90 degrees), the iterative matrix
    // to quaternion conversion stayed at the identity (a hand pointing up).
    for azimuth in [
        0.0,
        0.3,
        std::f64::consts::FRAC_PI_2,
        2.0,
        std::f64::consts::PI,
    ] {
        let (s, c) = f64::sin_cos(azimuth);
        check(-Vector3::z_axis(), Vector3::new(c, s, 0.0));
        check(Vector3::z_axis(), Vector3::new(c, s, 0.0));
    }
    // Along its approach, a closing gives any direction across it.
    check(Vector3::x_axis(), Vector3::x());
    check(-Vector3::z_axis(), Vector3::z());
    for _ in 0..200 {
        let mut v = || {
            Vector3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            )
        };
        check(Unit::new_normalize(v()), v());
    }
}
