//! The planner node: a reachable grasp is planned into three trajectories
//! that start where the arm is, an unreachable one is refused with its
//! reason, a malformed request is BAD_REQUEST naming the field, the first
//! hypothesis that plans wins, and the node answers over memq://.

use kinematics::Robot;
use lcm::Lcm;
use lcmtypes::stair::{grasp_hypothesis_t, plan_request_t, plan_result_t};
use nalgebra::{Point3, Quaternion, Unit, UnitQuaternion, Vector3};
use nodes::{plan_request, run_planner, PlannerNodeConfig, Planners};
use planner::PlannerOptions;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// The point `stair plan --robot stair1 --scene table` is shown with.
const REACHABLE: [f64; 3] = [0.3, 0.0, 0.03];
const FAR: [f64; 3] = [2.0, 0.0, 0.05];

fn robot() -> Robot {
    Robot::load("stair1").unwrap()
}

fn hypothesis(p: [f64; 3]) -> grasp_hypothesis_t {
    grasp_hypothesis_t {
        position: p,
        log_likelihood: -1.0,
        orientation: [0.0; 4],
        wrist_angle: 0.2,
        num_views: 2,
    }
}

fn request(id: i64, points: &[[f64; 3]]) -> plan_request_t {
    let r = robot();
    let names = r.joint_names();
    plan_request_t {
        utime: 0,
        request_id: id,
        robot: "stair1".into(),
        num_joints: names.len() as i32,
        joint_names: names,
        start_positions: r.config().driver.home.clone(),
        num_hypotheses: points.len() as i32,
        hypotheses: points.iter().map(|&p| hypothesis(p)).collect(),
        time_limit: 5.0,
    }
}

fn planners() -> Planners {
    Planners::new("table", PlannerOptions::default()).unwrap()
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6)
}

fn check_planned(out: &plan_result_t, req: &plan_request_t, chosen: i32) {
    assert_eq!(
        out.outcome,
        plan_result_t::OUTCOME_PLANNED,
        "{}",
        out.message
    );
    assert_eq!((out.request_id, out.chosen), (req.request_id, chosen));
    let want = &req.hypotheses[chosen as usize];
    assert_eq!(out.grasp.position, want.position);
    assert_eq!(out.grasp.wrist_angle, want.wrist_angle);
    let q = out.grasp.orientation;
    let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    assert!((norm - 1.0).abs() < 1e-9, "a unit quaternion: {q:?}");
    let r = robot();
    let g = &r.config().gripper;
    assert!(out.opening > g.min_opening && out.opening <= g.max_opening);
    let names = robot().joint_names();
    let mut prev_end: Option<Vec<f64>> = None;
    let mut ids = Vec::new();
    for t in [&out.transit, &out.approach, &out.lift] {
        assert_eq!(t.robot, "stair1");
        assert_eq!(t.joint_names, names);
        assert_eq!(t.num_points as usize, t.points.len());
        assert!(t.points.len() >= 2);
        assert_eq!(t.points[0].time_from_start, 0.0);
        let first = &t.points[0].positions;
        match &prev_end {
            None => assert!(
                close(first, &req.start_positions),
                "transit starts at the start"
            ),
            Some(end) => assert!(
                close(first, end),
                "each segment starts where the last ended"
            ),
        }
        prev_end = Some(t.points.last().unwrap().positions.clone());
        ids.push(t.plan_id);
    }
    let id = req.request_id * 10;
    assert_eq!(ids, [id, id + 1, id + 2]);
}

#[test]
fn a_reachable_point_plans_and_the_first_plannable_hypothesis_wins() {
    let mut p = planners();
    let req = request(3, &[REACHABLE]);
    let out = plan_request(&mut p, &req);
    check_planned(&out, &req, 0);
    assert!(p.roadmap_size("stair1") > 0);
    let kept = p.roadmap_size("stair1");
    // The first is out of reach: the second is planned, on the same roadmap.
    let req = request(4, &[FAR, REACHABLE]);
    let out = plan_request(&mut p, &req);
    check_planned(&out, &req, 1);
    assert!(p.roadmap_size("stair1") >= kept, "the roadmap is kept");
}

/// The approach of a tool orientation (tool z along it).
fn approach_of(q: [f64; 4]) -> Vector3<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])) * Vector3::z()
}

#[test]
fn a_hypothesis_with_an_orientation_is_planned_with_the_hand_so_and_no_other_way() {
    let mut p = planners();
    let req = request(7, &[REACHABLE]);
    let first = plan_request(&mut p, &req);
    check_planned(&first, &req, 0);
    let chosen = approach_of(first.grasp.orientation);
    // Asked for each other way in, the planner plans that one.
    let r = robot();
    let others = planner::grasp::approach_alternatives(
        &r,
        &Point3::from(REACHABLE),
        0.2,
        &Unit::new_normalize(chosen),
    );
    assert_eq!(others.len(), 3);
    let mut planned = 0;
    for (k, target) in others.iter().enumerate() {
        let q = planner::plan::target_rotation(&r, target);
        let mut req = request(8 + k as i64, &[REACHABLE]);
        req.hypotheses[0].orientation = [q.w, q.i, q.j, q.k];
        let out = plan_request(&mut p, &req);
        if out.outcome != plan_result_t::OUTCOME_PLANNED {
            // A 5-dof arm cannot turn its hand every way at every point.
            eprintln!("approach {:?}: {}", target.approach, out.message);
            continue;
        }
        check_planned(&out, &req, 0);
        let got = approach_of(out.grasp.orientation);
        assert!(
            got.angle(&target.approach) < 1e-6,
            "asked for {:?}, planned {got:?}",
            target.approach
        );
        planned += 1;
    }
    assert!(planned >= 1, "no other approach to {REACHABLE:?} planned");
    // A way in the arm cannot take is refused, not replaced by another.
    let up = planner::plan::target_rotation(
        &r,
        &kinematics::GraspTarget {
            position: Point3::from(REACHABLE),
            approach: Vector3::z_axis(),
            closing: Some(Vector3::x_axis()),
        },
    );
    let mut req = request(20, &[REACHABLE]);
    req.hypotheses[0].orientation = [up.w, up.i, up.j, up.k];
    let out = plan_request(&mut p, &req);
    assert_ne!(
        out.outcome,
        plan_result_t::OUTCOME_PLANNED,
        "from below the table"
    );
    assert!(out.message.contains("hypotheses[0]"), "{}", out.message);
}

#[test]
fn out_of_reach_points_are_unreachable_with_the_reason_per_hypothesis() {
    let mut p = planners();
    let out = plan_request(&mut p, &request(5, &[FAR, [0.0, -1.5, 0.1]]));
    assert_eq!(out.outcome, plan_result_t::OUTCOME_UNREACHABLE);
    assert_eq!(out.chosen, -1);
    assert!(
        out.message.contains("hypotheses[0]: out of reach"),
        "{}",
        out.message
    );
    assert!(
        out.message.contains("hypotheses[1]: out of reach"),
        "{}",
        out.message
    );
    assert_eq!(out.transit.num_points, 0);
}

/// An arm stopped at a joint limit reads a hair past it: the planner plans
/// from the limit (the WAM's start at -2.80003 rad refused every later
/// plan of a rack), and still refuses a start that is really outside.
#[test]
fn a_start_just_past_a_joint_limit_is_planned_from_the_limit() {
    let mut p = planners();
    let lower = robot().config().joints[0].lower;
    let mut req = request(5, &[REACHABLE]);
    req.start_positions[0] = lower - 0.5 * kinematics::LIMIT_READING_SLACK;
    let out = plan_request(&mut p, &req);
    assert_eq!(
        out.outcome,
        plan_result_t::OUTCOME_PLANNED,
        "{}",
        out.message
    );
    let first = &out.transit.points[0].positions;
    assert_eq!(first[0], lower, "the path starts on the limit");
    assert!(close(&first[1..], &req.start_positions[1..]));
    req.start_positions[0] = lower - 2.0 * kinematics::LIMIT_READING_SLACK;
    let out = plan_request(&mut p, &req);
    assert_eq!(out.outcome, plan_result_t::OUTCOME_BAD_REQUEST);
    assert!(out.message.contains("start_positions"), "{}", out.message);
}

#[test]
fn malformed_requests_are_bad_requests_naming_the_field() {
    let mut p = planners();
    let mut bad = |f: &dyn Fn(&mut plan_request_t), field: &str| {
        let mut req = request(6, &[REACHABLE]);
        f(&mut req);
        let out = plan_request(&mut p, &req);
        assert_eq!(out.outcome, plan_result_t::OUTCOME_BAD_REQUEST, "{field}");
        assert_eq!(out.request_id, 6);
        assert!(out.message.starts_with(field), "{field}: {}", out.message);
    };
    bad(&|r| r.joint_names.swap(0, 1), "joint_names");
    bad(
        &|r| {
            r.joint_names.pop();
            r.start_positions.pop();
            r.num_joints -= 1;
        },
        "joint_names",
    );
    bad(&|r| r.robot = "stair9".into(), "robot");
    bad(&|r| r.start_positions[2] = f64::NAN, "start_positions[2]");
    bad(&|r| r.start_positions[0] = 100.0, "start_positions");
    bad(
        &|r| {
            r.hypotheses.clear();
            r.num_hypotheses = 0;
        },
        "hypotheses",
    );
    bad(
        &|r| r.hypotheses[0].position[1] = f64::NAN,
        "hypotheses[0].position",
    );
    bad(
        &|r| r.hypotheses[0].orientation = [0.5, 0.5, 0.5, 0.0],
        "hypotheses[0].orientation",
    );
    bad(
        &|r| r.hypotheses[0].orientation = [f64::NAN, 0.0, 0.0, 0.0],
        "hypotheses[0].orientation",
    );
    bad(&|r| r.time_limit = 0.0, "time_limit");
    assert_eq!(p.roadmap_size("stair1"), 0, "nothing was planned");
    assert!(Planners::new("kitchen", PlannerOptions::default()).is_err());
}

#[test]
fn the_node_answers_each_request_on_the_result_channel() {
    let lcm = Lcm::new("memq://").unwrap();
    let ready = tempfile::NamedTempFile::new().unwrap().into_temp_path();
    std::fs::remove_file(&ready).unwrap();
    let cfg = PlannerNodeConfig {
        ready_file: Some(ready.to_path_buf()),
        max_requests: Some(3),
        ..Default::default()
    };
    let results = lcm
        .subscribe::<plan_result_t>(&cfg.result_channel, 8)
        .unwrap();
    let stop = AtomicBool::new(false);
    let mut bad = request(2, &[REACHABLE]);
    bad.joint_names[0] = "hip".into();
    let stats = std::thread::scope(|s| {
        let node = s.spawn(|| run_planner(&lcm, &cfg, &stop));
        while !ready.exists() {
            std::thread::sleep(Duration::from_millis(5));
        }
        lcm.publish_raw(&cfg.request_channel, b"garbage").unwrap();
        lcm.publish(&cfg.request_channel, &bad).unwrap();
        lcm.publish(&cfg.request_channel, &request(1, &[FAR]))
            .unwrap();
        node.join().unwrap().expect("node")
    });
    let mut got = Vec::new();
    while let Some(m) = results
        .recv_timeout(&lcm, Duration::from_millis(100))
        .unwrap()
    {
        got.push(m.unwrap().message);
    }
    assert_eq!(got.len(), 2);
    assert_eq!(
        (got[0].request_id, got[0].outcome),
        (2, plan_result_t::OUTCOME_BAD_REQUEST)
    );
    assert!(got[0].message.contains("hip"), "{}", got[0].message);
    assert_eq!(
        (got[1].request_id, got[1].outcome),
        (1, plan_result_t::OUTCOME_UNREACHABLE)
    );
    assert_eq!(
        (
            stats.requests,
            stats.undecodable,
            stats.bad_request,
            stats.unreachable
        ),
        (3, 1, 1, 1)
    );
}
