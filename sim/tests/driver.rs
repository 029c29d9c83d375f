//! The simulated arm driver: what it accepts, what it refuses and why, and
//! that the same inputs give the same physics bit for bit.

use kinematics::Robot;
use lcmtypes::stair::{arm_status_t, gripper_command_t, joint_trajectory_t};
use sim::pick::{run_pick_observed, PickOptions};
use sim::trajectory::straight_line;
use sim::{ObjectSpec, SceneKind, Sim, SimOptions};

fn sim(robot: &str) -> Sim {
    let robot = Robot::load(robot).unwrap();
    Sim::new(
        robot,
        SimOptions::new(
            SceneKind::Table,
            ObjectSpec::Class(objects::ObjectClass::Eraser),
            3,
        ),
    )
    .unwrap()
}

/// A valid two-second move of the first joint by 0.5 rad.
fn good(s: &Sim) -> joint_trajectory_t {
    let q = s.joint_positions();
    let mut to = q.clone();
    to[0] += 0.5;
    straight_line(s.robot(), 7, 0, &q, &to, 2.0, 6)
}

fn rejected(s: &mut Sim, msg: &joint_trajectory_t, expect: &[&str]) {
    let before = s.joint_positions();
    let err = s.command_trajectory(msg).unwrap_err();
    assert_eq!(s.state(), arm_status_t::STATE_FAULT, "{err}");
    let status = s.status();
    assert_eq!(status.state, arm_status_t::STATE_FAULT);
    for e in expect {
        assert!(
            status.fault_message.contains(e),
            "{:?} lacks {e:?}",
            status.fault_message
        );
    }
    // A refused trajectory does not move the arm.
    s.run_for(0.5);
    let after = s.joint_positions();
    for (a, b) in before.iter().zip(&after) {
        assert!((a - b).abs() < 0.01, "{before:?} -> {after:?}");
    }
}

#[test]
fn executes_a_valid_trajectory_and_reports_done() {
    let mut s = sim("stair1");
    let msg = good(&s);
    let target = msg.points.last().unwrap().positions.clone();
    s.command_trajectory(&msg).unwrap();
    assert_eq!(s.status().state, arm_status_t::STATE_MOVING);
    assert_eq!(s.status().plan_id, 7);
    s.run_for(1.0);
    assert_eq!(s.state(), arm_status_t::STATE_MOVING);
    s.run_for(1.5);
    let st = s.status();
    assert_eq!(st.state, arm_status_t::STATE_DONE);
    for (a, b) in st.positions.iter().zip(&target) {
        assert!((a - b).abs() < 0.01, "{:?} vs {target:?}", st.positions);
    }
    assert_eq!(st.joint_names, s.robot().joint_names());
    assert!(st.utime > 0);
}

#[test]
fn refuses_bad_trajectories_naming_joint_point_and_limit() {
    let mut s = sim("stair1");
    let names = s.robot().joint_names();

    let mut m = good(&s);
    m.points[2].positions[1] = f64::NAN;
    rejected(&mut s, &m, &["point 2", &names[1], "finite"]);

    let mut m = good(&s);
    m.points[3].time_from_start = m.points[2].time_from_start;
    rejected(&mut s, &m, &["point 3", "not after"]);

    let mut m = good(&s);
    let upper = s.robot().upper_limits()[2];
    m.points[5].positions[2] = upper + 0.1;
    m.points[5].time_from_start = 100.0;
    rejected(&mut s, &m, &["point 5", &names[2], "outside its limits"]);

    let mut m = good(&s);
    m.points[4].velocities[0] = 50.0;
    rejected(&mut s, &m, &["point 4", &names[0], "velocity", "limit"]);

    // Waypoints too close in time for the distance: the mean speed breaks the limit.
    let q = s.joint_positions();
    let mut to = q.clone();
    to[0] += 1.0;
    let m = straight_line(s.robot(), 8, 0, &q, &to, 0.1, 3);
    rejected(&mut s, &m, &[&names[0], "rad/s"]);

    let mut m = good(&s);
    m.joint_names[0] = "elbow_pitch".into();
    rejected(&mut s, &m, &["does not name joint", &names[0]]);

    let mut m = good(&s);
    m.num_joints -= 1;
    m.joint_names.pop();
    rejected(&mut s, &m, &["4 joints", "has 5"]);

    let mut m = good(&s);
    m.robot = "stair2".into();
    rejected(&mut s, &m, &["stair2"]);

    let mut m = good(&s);
    m.points.clear();
    m.num_points = 0;
    rejected(&mut s, &m, &["no points"]);

    // Starting away from where the arm is would make it jump.
    let q = s.joint_positions();
    let mut from = q.clone();
    from[3] += 0.5;
    let m = straight_line(s.robot(), 9, 0, &from, &from, 1.0, 3);
    rejected(&mut s, &m, &["point 0", &names[3], "arm is at"]);

    // A good trajectory after all that clears the fault.
    let m = good(&s);
    s.command_trajectory(&m).unwrap();
    assert_eq!(s.status().fault_message, "");
    s.run_for(2.5);
    assert_eq!(s.state(), arm_status_t::STATE_DONE);
}

#[test]
fn joint_names_may_come_in_any_order() {
    let mut s = sim("stair2");
    let mut m = good(&s);
    let target = m.points.last().unwrap().positions.clone();
    m.joint_names.reverse();
    for p in &mut m.points {
        p.positions.reverse();
        p.velocities.reverse();
    }
    s.command_trajectory(&m).unwrap();
    s.run_for(2.5);
    let q = s.joint_positions();
    for (a, b) in q.iter().zip(&target) {
        assert!((a - b).abs() < 0.01, "{q:?} vs {target:?}");
    }
}

#[test]
fn gripper_commands_are_checked_and_force_limited() {
    let mut s = sim("stair1");
    let cmd = |opening: f64, max_force: f64| gripper_command_t {
        utime: 0,
        robot: "stair1".into(),
        opening,
        max_force,
    };
    assert!(s.command_gripper(&cmd(f64::NAN, 10.0)).is_err());
    assert!(s.command_gripper(&cmd(-0.01, 10.0)).is_err());
    assert!(s.command_gripper(&cmd(0.02, 0.0)).is_err());
    let mut other = cmd(0.02, 10.0);
    other.robot = "stair2".into();
    assert!(s.command_gripper(&other).is_err());
    let open = s.gripper_opening();
    assert!((open - 0.075).abs() < 1e-3, "{open}");
    s.command_gripper(&cmd(0.03, 10.0)).unwrap();
    // The fingers move at the configured speed (0.05 m/s of opening).
    s.run_for(0.3);
    let mid = s.gripper_opening();
    assert!(mid > 0.055 && mid < 0.065, "{mid}");
    s.run_for(1.0);
    assert!((s.gripper_opening() - 0.03).abs() < 1e-3);
}

#[test]
fn a_frozen_joint_ends_in_a_following_error_fault() {
    let mut s = sim("stair1");
    s.freeze_joint(0).unwrap();
    assert!(s.freeze_joint(9).is_err());
    let m = good(&s);
    s.command_trajectory(&m).unwrap();
    s.run_for(2.5);
    let st = s.status();
    assert_eq!(st.state, arm_status_t::STATE_FAULT);
    assert!(
        st.fault_message.contains("following error"),
        "{}",
        st.fault_message
    );
    assert!(
        st.fault_message.contains("base_rotation"),
        "{}",
        st.fault_message
    );
}

/// Runs a scripted pick and returns every body pose's bits every 10 steps.
fn pick_trace(robot: &str) -> (Vec<Vec<u32>>, bool) {
    let robot = Robot::load(robot).unwrap();
    let options = PickOptions {
        hold: 0.5,
        ..PickOptions::default()
    };
    let (mut s, _) = sim::pick::placed_for_pick(
        &robot,
        &SimOptions::new(
            SceneKind::Table,
            ObjectSpec::Class(objects::ObjectClass::Mug),
            1,
        ),
        &options,
    )
    .unwrap();
    let mut trace = Vec::new();
    let mut k = 0u64;
    let r = run_pick_observed(&mut s, &options, &mut |s: &Sim| {
        k += 1;
        if k.is_multiple_of(10) {
            trace.push(s.state_bits());
        }
    });
    trace.push(s.state_bits());
    (trace, r.success)
}

#[test]
fn the_same_seed_and_inputs_give_bit_identical_trajectories() {
    let (a, ok) = pick_trace("stair1");
    let (b, _) = pick_trace("stair1");
    assert!(ok, "the mug pick should succeed");
    assert!(a.len() > 100);
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "diverged at sample {i}");
    }
}

/// A lifted item loads the arm through the fingers; the drivers' position
/// loops hold every joint near its command all the same, as a stiff servo
/// on a harmonic drive does. (Acceleration-based gains, scaled by each
/// link's own inertia, left the Katana's light wrist rotation at 0.25 N m
/// per radian: a held item off its axis turned it 0.3-0.5 rad, past the
/// driver's 0.25 rad fault limit.)
#[test]
fn a_held_item_barely_deflects_the_joints() {
    let options = PickOptions {
        hold: 1.0,
        ..PickOptions::default()
    };
    for (robot, class) in [
        ("stair1", objects::ObjectClass::Mug),
        ("stair1", objects::ObjectClass::Stapler),
        ("stair2", objects::ObjectClass::Mug),
    ] {
        let r = Robot::load(robot).unwrap();
        let (mut s, _) = sim::pick::placed_for_pick(
            &r,
            &SimOptions::new(SceneKind::Table, ObjectSpec::Class(class), 1),
            &options,
        )
        .unwrap();
        let report = run_pick_observed(&mut s, &options, &mut |_: &Sim| {});
        assert!(report.success, "{robot} {class}: {}", report.reason);
        // Still holding it, at the lifted pose the pick commanded.
        let commanded = report.plan.expect("a plan").lifted;
        let q = s.joint_positions();
        for (i, name) in r.joint_names().iter().enumerate() {
            let off = (q[i] - commanded[i]).abs();
            eprintln!("{robot} {class} {name}: {off:.4} rad");
            assert!(
                off < 0.05,
                "{robot} holding a {class}: {name} is {off:.3} rad off its command"
            );
        }
    }
}
