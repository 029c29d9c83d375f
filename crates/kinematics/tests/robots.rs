//! The shipped robot files load, their geometry is what the vendors publish,
//! and bad files are rejected with the file, the key and what was expected.

use kinematics::{ConfigError, KinematicsError, Robot, RobotConfig};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const STAIR1: &str = include_str!("../../../config/stair1.toml");

fn random_q(robot: &Robot, rng: &mut ChaCha8Rng) -> Vec<f64> {
    robot
        .config()
        .joints
        .iter()
        .map(|j| rng.gen_range(j.lower..=j.upper))
        .collect()
}

#[test]
fn shipped_robots_load_with_their_joint_counts() {
    let s1 = Robot::load("stair1").unwrap();
    let s2 = Robot::load("stair2").unwrap();
    assert_eq!(s1.dof(), 5);
    assert_eq!(s2.dof(), 7);
    // The file on disk and the built-in copy are the same robot.
    let on_disk = RobotConfig::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/stair2.toml"
    ))
    .unwrap();
    assert_eq!(&on_disk, s2.config());
}

#[test]
fn katana_stretched_out_reaches_the_sum_of_its_segments() {
    // q = 0: upper arm, forearm and gripper in one horizontal line at the
    // shoulder's height (segment lengths from the Katana manual).
    let robot = Robot::load("stair1").unwrap();
    let tool = robot.tool_pose(&[0.0; 5]).unwrap();
    let p = tool.translation.vector;
    let reach = 0.19 + 0.139 + 0.1473 + 0.041;
    assert!((p - Vector3::new(reach, 0.0, 0.2015)).norm() < 1e-12, "{p}");
    // Approach along +x.
    let z = tool.rotation * Vector3::z();
    assert!((z - Vector3::x()).norm() < 1e-12, "{z}");
}

#[test]
fn wam_at_zero_points_straight_up() {
    // Barrett's zero pose: the arm vertical, the elbow offsets cancelling.
    let robot = Robot::load("stair2").unwrap();
    let flange = robot.flange_pose(&[0.0; 7]).unwrap();
    let p = flange.translation.vector;
    assert!(
        (p - Vector3::new(0.0, 0.0, 0.346 + 0.55 + 0.3 + 0.06)).norm() < 1e-12,
        "{p}"
    );
    // Elbow at 90 degrees folds the forearm forwards: the flange moves by the
    // forearm length minus the offsets, and drops below the elbow.
    let bent = robot
        .flange_pose(&[0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0])
        .unwrap();
    let b = bent.translation.vector;
    assert!((b.z - (0.346 + 0.55 + 0.045)).abs() < 1e-12, "{b}");
    assert!((b.x.abs() - (0.3 + 0.06 + 0.045)).abs() < 1e-12, "{b}");
}

#[test]
fn vendor_ranges_are_the_limits() {
    let robot = Robot::load("stair1").unwrap();
    for j in &robot.config().joints {
        let v = j.vendor.expect("every Katana joint cites the vendor");
        let (lo, hi) = v.limits();
        assert!(
            (lo - j.lower).abs() < 1e-5 && (hi - j.upper).abs() < 1e-5,
            "{}",
            j.name
        );
    }
    // A file whose radians drift from the vendor's figure is refused.
    let text = STAIR1.replace("upper = 2.168572", "upper = 2.5");
    let err = RobotConfig::parse(&text, "edited.toml").unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("edited.toml") && msg.contains("joints[1].lower") && msg.contains("vendor"),
        "{msg}"
    );
}

#[test]
fn jacobian_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for name in ["stair1", "stair2"] {
        let robot = Robot::load(name).unwrap();
        for _ in 0..20 {
            let q = random_q(&robot, &mut rng);
            let j = robot.jacobian(&q).unwrap();
            let h = 1e-6;
            for i in 0..robot.dof() {
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[i] += h;
                qm[i] -= h;
                let tp = robot.tool_pose(&qp).unwrap();
                let tm = robot.tool_pose(&qm).unwrap();
                let lin = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
                let ang = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
                let col = j.column(i);
                assert!(
                    (lin - col.fixed_rows::<3>(0)).norm() < 1e-6,
                    "{name} joint {i} linear"
                );
                assert!(
                    (ang - col.fixed_rows::<3>(3)).norm() < 1e-6,
                    "{name} joint {i} angular"
                );
            }
        }
    }
}

#[test]
fn capsules_move_with_their_links() {
    let robot = Robot::load("stair2").unwrap();
    let q0 = [0.0; 7];
    let mut q1 = q0;
    q1[1] = 1.0;
    let c0 = robot.link_capsules(&q0).unwrap();
    let c1 = robot.link_capsules(&q1).unwrap();
    let upper = robot
        .config()
        .links
        .iter()
        .position(|l| l.name == "upper_arm")
        .unwrap();
    let base = robot
        .config()
        .links
        .iter()
        .position(|l| l.name == "base")
        .unwrap();
    assert_eq!(c0[base], c1[base], "the base does not move");
    // The upper arm's far end swings by its length times the angle's chord.
    let moved = (c0[upper].b - c1[upper].b).norm();
    let chord = 2.0 * 0.55 * (0.5f64).sin();
    assert!((moved - chord).abs() < 1e-9, "{moved} vs {chord}");
}

#[test]
fn cameras_look_at_their_targets() {
    let s2 = Robot::load("stair2").unwrap();
    let cam = s2.camera("stereo", &[0.0; 7]).unwrap();
    let target = Point3::new(0.55, 0.0, 0.0);
    let px = cam.project(&target).unwrap();
    let i = cam.intrinsics();
    assert!(
        (px.x - i.cx).abs() < 1e-9 && (px.y - i.cy).abs() < 1e-9,
        "{px}"
    );

    // The wrist camera rides on the hand: its pose follows the arm, and it
    // looks at the point on the tool axis its mount names.
    let s1 = Robot::load("stair1").unwrap();
    let q = [0.3, 0.8, -1.2, -0.9, 0.4];
    let cam = s1.camera("wrist", &q).unwrap();
    let tool = s1.tool_pose(&q).unwrap();
    let mount = s1
        .config()
        .cameras
        .iter()
        .find(|c| c.name == "wrist")
        .unwrap();
    assert!(mount.look_at[0] == 0.0 && mount.look_at[1] == 0.0 && mount.look_at[2] > 0.1);
    let ahead = tool * Point3::from(mount.look_at);
    let px = cam.project(&ahead).unwrap();
    let i = cam.intrinsics();
    assert!(
        (px.x - i.cx).abs() < 1e-6 && (px.y - i.cy).abs() < 1e-6,
        "{px}"
    );
    let moved = s1.camera("wrist", &[0.0; 5]).unwrap();
    assert!((moved.centre() - cam.centre()).norm() > 0.05);

    let err = s1.camera("mast", &q).unwrap_err();
    assert!(
        matches!(err, KinematicsError::UnknownCamera { .. }),
        "{err}"
    );
    assert!(
        err.to_string().contains("wrist") && err.to_string().contains("stereo"),
        "{err}"
    );
}

#[test]
fn bad_joint_vectors_name_the_joint() {
    let robot = Robot::load("stair1").unwrap();
    let err = robot.tool_pose(&[0.0; 4]).unwrap_err();
    assert_eq!(err.to_string(), "stair1: expected 5 joint values, got 4");
    let err = robot
        .tool_pose(&[0.0, f64::NAN, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert!(err.to_string().contains("joint 1 (shoulder)"), "{err}");
    let err = robot.check_limits(&[0.0, 3.0, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(
        matches!(err, KinematicsError::OutsideLimits { joint: 1, .. }),
        "{err}"
    );
    assert!(robot.check_limits(&[0.0, 0.5, 0.0, 0.0, 0.0]).is_ok());
    let shoulder = &robot.config().joints[1];
    let (lo, hi) = (shoulder.lower, shoulder.upper);
    let q = robot
        .clamp_to_limits(&[0.0, hi + 0.004, 0.3, 0.0, 0.0], 0.01)
        .unwrap();
    assert_eq!(q, [0.0, hi, 0.3, 0.0, 0.0]);
    let q = robot
        .clamp_to_limits(&[0.0, lo - 0.004, 0.3, 0.0, 0.0], 0.01)
        .unwrap();
    assert_eq!(q[1], lo);
    let err = robot
        .clamp_to_limits(&[0.0, hi + 0.02, 0.3, 0.0, 0.0], 0.01)
        .unwrap_err();
    assert!(
        matches!(err, KinematicsError::OutsideLimits { joint: 1, .. }),
        "{err}"
    );
    assert!(robot.clamp_to_limits(&[0.0; 4], 0.01).is_err());
}

fn parse_err(text: &str) -> String {
    match RobotConfig::parse(text, "robot.toml") {
        Ok(_) => panic!("accepted a bad file"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_missing_key_is_named_with_its_file() {
    let text = STAIR1.replacen("max_effort = 3.0\n", "", 1);
    let msg = parse_err(&text);
    assert!(msg.starts_with("robot.toml: key `joints[3]`"), "{msg}");
    assert!(msg.contains("missing field `max_effort`"), "{msg}");
}

#[test]
fn the_payload_is_required_and_positive() {
    let msg = parse_err(&STAIR1.replacen("payload = 0.5\n", "", 1));
    assert!(
        msg.contains("key `driver`") && msg.contains("missing field `payload`"),
        "{msg}"
    );
    let msg = parse_err(&STAIR1.replacen("payload = 0.5", "payload = -1.0", 1));
    assert!(
        msg.contains("driver.payload") && msg.contains("a positive number"),
        "{msg}"
    );
}

#[test]
fn lower_above_upper_is_refused() {
    // Drop the vendor line so that the order check itself is exercised.
    let text = STAIR1
        .replace(
            "vendor = { angle_offset_deg = 52.7, angle_range_deg = 241.0, zero_deg = 180.0, direction = 1 }\n",
            "",
        )
        .replace("lower = -2.221804", "lower = 2.5");
    let msg = parse_err(&text);
    assert!(
        msg.contains("key `joints[2].lower`") && msg.contains("lower <= upper"),
        "{msg}"
    );
}

#[test]
fn a_non_unit_axis_is_refused() {
    let text = STAIR1.replace(
        "closing_axis = [0.0, 1.0, 0.0]",
        "closing_axis = [0.0, 2.0, 0.0]",
    );
    let msg = parse_err(&text);
    assert!(
        msg.contains("key `gripper.closing_axis`") && msg.contains("a unit vector"),
        "{msg}"
    );
}

#[test]
fn typos_and_syntax_errors_are_refused() {
    let msg = parse_err(&STAIR1.replace("max_speed = 0.05", "max_sped = 0.05"));
    assert!(msg.contains("gripper") && msg.contains("max_sped"), "{msg}");
    let msg = parse_err("name = \"x\"\n[base\n");
    assert!(msg.starts_with("robot.toml: not valid TOML"), "{msg}");
    let err = Robot::load("stair3").unwrap_err();
    assert!(matches!(err, ConfigError::Io { .. }), "{err}");
    assert!(err.to_string().contains("stair3"), "{err}");
}

#[test]
fn home_poses_are_above_the_table_and_checked() {
    for name in ["stair1", "stair2"] {
        let robot = Robot::load(name).unwrap();
        let home = &robot.config().driver.home;
        robot.check_limits(home).unwrap();
        let top = robot.config().table.top_z;
        for c in robot.link_capsules(home).unwrap() {
            if robot.config().links[c.link].frame > 0 {
                assert!(
                    c.a.z.min(c.b.z) - c.radius > top,
                    "{name}: {} touches the table",
                    robot.config().links[c.link].name
                );
            }
        }
    }
    let text = STAIR1.replace(
        "home = [0.0, 1.5, -1.2, -1.0, 0.0]",
        "home = [0.0, 3.0, -1.2, -1.0, 0.0]",
    );
    let msg = parse_err(&text);
    assert!(
        msg.contains("key `driver.home[1]`") && msg.contains("shoulder"),
        "{msg}"
    );
}

#[test]
fn the_katanas_stereo_camera_sees_the_rack_and_only_the_shoulder_at_its_view_pose() {
    let robot = Robot::load("stair1").unwrap();
    let mount = robot
        .config()
        .cameras
        .iter()
        .find(|c| c.name == "stereo")
        .unwrap();
    assert!(mount.stereo && mount.parent == kinematics::CameraParent::Base);
    let pose = mount.view_pose.clone().expect("a view pose");
    let cam = robot.camera("stereo", &pose).unwrap();
    let max = robot.config().gripper.max_opening;
    // The forearm, the wrist and the hand stay out of the image; of the
    // upper arm only its shoulder end, on top of the base, shows.
    let moving = robot
        .parts_in_view(&cam, &pose, |l| l.frame >= 3, Some(max))
        .unwrap();
    assert!(moving.is_empty(), "at the view pose it shows {moving:?}");
    let elbow = robot.link_capsules(&pose).unwrap()[1].b;
    assert!(
        !cam.project(&elbow).is_some_and(|px| cam.contains(&px)),
        "the elbow at {elbow} shows"
    );
    // At home the hand is over the work centre, in view: why the view pose.
    let home = robot.config().driver.home.clone();
    let at_home = robot
        .parts_in_view(&cam, &home, |l| l.frame >= 3, Some(max))
        .unwrap();
    assert!(at_home.iter().any(|p| p == "palm"), "{at_home:?}");
    // The whole rack (Sec. 6.3's scene, at the work centre) is in view.
    let [x0, y0] = robot.work_xy();
    for dx in [-0.17, 0.17] {
        for dy in [-0.24, 0.24] {
            for z in [0.0, 0.08] {
                let p = nalgebra::Point3::new(x0 + dx, y0 + dy, z);
                assert!(
                    cam.project(&p).is_some_and(|px| cam.contains(&px)),
                    "rack corner {p} out of view"
                );
            }
        }
    }
}

#[test]
fn a_view_pose_is_a_configuration_of_a_fixed_camera() {
    let view_pose = "view_pose = [0.0, 2.0, 0.0, 0.0, 0.0]";
    for (from, to, key, expected) in [
        (
            view_pose,
            "view_pose = [0.0, 2.0, 0.0]",
            "cameras[1].view_pose",
            "5 joint angles",
        ),
        (
            view_pose,
            "view_pose = [0.0, 2.5, 0.0, 0.0, 0.0]",
            "cameras[1].view_pose[1]",
            "shoulder",
        ),
        (
            "stereo = false\n",
            "stereo = false\nview_pose = [0.0, 1.5, -1.2, -1.0, 0.0]\n",
            "cameras[0].view_pose",
            "moves with the hand",
        ),
    ] {
        let msg = parse_err(&STAIR1.replace(from, to));
        assert!(
            msg.contains(&format!("key `{key}`")) && msg.contains(expected),
            "{msg}"
        );
    }
}

#[test]
fn hand_boxes_straddle_the_grasp_centre_at_the_opening() {
    for (name, fingers) in [("stair1", 2), ("stair2", 3)] {
        let robot = Robot::load(name).unwrap();
        let g = robot.config().gripper.clone();
        let boxes = robot.hand_boxes(0.04);
        assert_eq!(
            boxes.iter().filter(|b| b.is_finger).count(),
            fingers,
            "{name}"
        );
        let closing = Vector3::from(g.closing_axis);
        for b in boxes.iter().filter(|b| b.is_finger) {
            // Inner face of each finger is opening/2 from the centre line.
            let centre = b.pose.translation.vector.dot(&closing).abs();
            assert!(
                (centre - b.half_extents.x - 0.02).abs() < 1e-12,
                "{name}: {centre}"
            );
        }
        // The palm is behind every finger (towards negative approach).
        let palm = boxes.iter().find(|b| !b.is_finger).unwrap();
        for b in boxes.iter().filter(|b| b.is_finger) {
            assert!(
                palm.pose.translation.z + palm.half_extents.z
                    <= b.pose.translation.z - b.half_extents.z + 1e-12
            );
        }
        // Openings beyond the range are clamped.
        let wide = robot.hand_boxes(10.0);
        let c = wide[0].pose.translation.vector.dot(&closing).abs() - wide[0].half_extents.x;
        assert!((c - g.max_opening / 2.0).abs() < 1e-12, "{name}: {c}");
    }
}

#[test]
fn the_wrist_camera_does_not_see_the_hand() {
    let robot = Robot::load("stair1").unwrap();
    let home = robot.config().driver.home.clone();
    let cam = robot.camera("wrist", &home).unwrap();
    let tool = robot.tool_pose(&home).unwrap();
    let g = robot.config().gripper.clone();
    for opening in [g.min_opening, g.max_opening] {
        for b in robot.hand_boxes(opening) {
            let he = b.half_extents;
            for corner in [-1.0, 1.0].iter().flat_map(|&x| {
                [-1.0, 1.0]
                    .iter()
                    .flat_map(move |&y| [-1.0, 1.0].map(move |z| [x, y, z]))
            }) {
                let p = tool
                    * (b.pose
                        * nalgebra::Point3::new(
                            corner[0] * he.x,
                            corner[1] * he.y,
                            corner[2] * he.z,
                        ));
                if let Some(px) = cam.project(&p) {
                    assert!(
                        !cam.contains(&px),
                        "opening {opening}: the hand shows at pixel {px}"
                    );
                }
            }
        }
    }
}

#[test]
fn the_stereo_camera_sees_none_of_the_arm_at_home_but_its_base() {
    let robot = Robot::load("stair2").unwrap();
    let home = robot.config().driver.home.clone();
    let cam = robot.camera("stereo", &home).unwrap();
    let max = robot.config().gripper.max_opening;
    // The base (frame 0) stands in view; the locator's grid leaves it out.
    let moving = robot
        .parts_in_view(&cam, &home, |l| l.frame >= 1, Some(max))
        .unwrap();
    assert!(
        moving.is_empty(),
        "at home the stereo image shows {moving:?}"
    );
    // From the mast's earlier place behind and beside the arm, the upper arm
    // and the hand filled the image's corner (and the best grasp point of
    // every other pick was on them).
    let behind = camera::PinholeCamera::look_at(
        *cam.intrinsics(),
        nalgebra::Point3::new(-0.1, 0.3, 1.0),
        nalgebra::Point3::new(0.55, 0.0, 0.0),
        nalgebra::Vector3::z(),
    )
    .unwrap();
    let seen = robot
        .parts_in_view(&behind, &home, |l| l.frame >= 1, Some(max))
        .unwrap();
    assert!(
        seen.iter().any(|p| p == "palm") && seen.iter().any(|p| p == "upper_arm"),
        "{seen:?}"
    );
    // A camera looking at the hand from in front of it sees the hand.
    let tool = robot.tool_pose(&home).unwrap();
    let at = nalgebra::Point3::from(tool.translation.vector);
    let facing = camera::PinholeCamera::look_at(
        *cam.intrinsics(),
        at + nalgebra::Vector3::new(0.3, 0.0, 0.05),
        at,
        nalgebra::Vector3::z(),
    )
    .unwrap();
    let seen = robot
        .parts_in_view(&facing, &home, |_| false, Some(max))
        .unwrap();
    assert!(seen.iter().any(|p| p.starts_with("finger")), "{seen:?}");
}
