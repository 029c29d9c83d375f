//! `stair plan`: a reachable grasp in the dishwasher rack prints the
//! trajectory summary and writes a picture of the path; an unreachable one
//! and a malformed one are refused with the reason. Also the scripted pick's
//! planning (`stair sim --pick`): when no placement of the object gives the
//! arm a grasp, the error says which object, scene and robot.

use std::process::{Command, Output};

use kinematics::Robot;
use planner::scenes;

fn plan(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stair"))
        .arg("plan")
        .args(args)
        .env("RUST_LIB_BACKTRACE", "0")
        .output()
        .expect("running stair plan")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn a_rack_pick_prints_its_trajectory_and_writes_the_picture() {
    let dir = tempfile::tempdir().unwrap();
    let picture = dir.path().join("rack.png");
    // A grasp point in the rack, where the planner bench plans its picks.
    let robot = Robot::load("stair2").unwrap();
    let (x0, y0) = scenes::work_centre(&robot);
    let grasp = format!("{x0},{},0.15,0.0", y0 + 0.02);
    let out = plan(&[
        "--robot",
        "stair2",
        "--scene",
        "dishwasher",
        "--grasp",
        &grasp,
        "--picture",
        picture.to_str().unwrap(),
    ]);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "{stdout}\n{stderr}");
    for needle in [
        "robot stair2 scene dishwasher",
        "hand opening",
        "transit",
        "approach",
        "lift",
        "transit waypoints (rad):",
    ] {
        assert!(
            stdout.contains(needle),
            "{needle:?} missing from:\n{stdout}"
        );
    }
    // Seven joints per waypoint, at least start and goal.
    let waypoints: Vec<&str> = stdout
        .lines()
        .filter(|l| l.trim_start().starts_with('['))
        .collect();
    assert!(waypoints.len() >= 2, "{stdout}");
    for w in &waypoints {
        assert_eq!(w.matches(',').count(), 6, "a WAM waypoint: {w}");
    }
    assert!(stdout.contains(&format!("picture: {}", picture.display())));
    let img = image::open(&picture).expect("a readable PNG").to_rgb8();
    assert_eq!(img.dimensions(), (480, 360));
    let first = img.get_pixel(0, 0);
    let differing = img.pixels().filter(|p| *p != first).count();
    assert!(
        differing > 480 * 360 / 10,
        "a picture of the scene, not a blank image ({differing} pixels differ)"
    );
}

#[test]
fn unreachable_and_malformed_grasps_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let picture = dir.path().join("none.png");
    let far = plan(&[
        "--robot",
        "stair2",
        "--grasp",
        "3.0,0,0.1",
        "--picture",
        picture.to_str().unwrap(),
    ]);
    let stderr = text(&far.stderr);
    assert!(!far.status.success());
    assert!(
        stderr.contains("planning a pick at") && stderr.contains("stair2"),
        "{stderr}"
    );
    assert!(stderr.contains("reach"), "the reason: {stderr}");
    assert!(
        !picture.exists(),
        "no picture of a plan that does not exist"
    );

    let bad = plan(&["--robot", "stair2", "--grasp", "0.5,0.1"]);
    let stderr = text(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        stderr.contains("--grasp \"0.5,0.1\"") && stderr.contains("expected 3 or 4"),
        "{stderr}"
    );
}

#[test]
fn a_scripted_pick_no_placement_can_reach_names_the_object_scene_and_robot() {
    // The Katana holds its hand level only in a narrow band of distances,
    // and none of the edges of seed 0's book on its box lies in it wherever
    // the book is put (seed 1's does: sim/tests/grasps.rs).
    let out = Command::new(env!("CARGO_BIN_EXE_stair"))
        .args([
            "sim", "--robot", "stair1", "--object", "book", "--scene", "boxes",
        ])
        .args(["--seed", "0", "--pick", "--hold", "1"])
        .env("RUST_LIB_BACKTRACE", "0")
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("running stair sim --pick");
    let err = text(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains(
            "no placement of the book in the boxes scene gives stair1 a grasp it can reach"
        ),
        "{err}"
    );
    // The reason of the last placement tried, not only the summary.
    assert!(err.contains("inverse kinematics"), "{err}");
    assert!(out.stdout.is_empty(), "no report for a pick never made");
}
