//! The simulator as an LCM process, in-process over memq://: the robot's
//! channels from config, status at the configured rate, images with their
//! camera models, ground truth, and the injected faults.

use std::time::Duration;

use kinematics::Robot;
use lcm::Lcm;
use lcmtypes::stair::{
    arm_status_t, gripper_command_t, image_t, joint_trajectory_t, sim_clock_t, sim_ground_truth_t,
};
use sim::node::{Faults, NodeOptions, SimNode};
use sim::trajectory::straight_line;
use sim::{ObjectSpec, SceneKind, Sim, SimOptions};

fn new_sim(robot: &str, object: objects::ObjectClass) -> Sim {
    let robot = Robot::load(robot).unwrap();
    let mut o = SimOptions::new(SceneKind::Table, ObjectSpec::Class(object), 5);
    o.epoch_utime = 1_700_000_000_000_000;
    Sim::new(robot, o).unwrap()
}

fn options(camera_hz: f64) -> NodeOptions {
    NodeOptions {
        camera_rate_hz: camera_hz,
        ..NodeOptions::default()
    }
}

/// Dispatches everything published so far into the subscriptions.
fn drain(lcm: &Lcm) {
    while lcm.handle_timeout(Duration::ZERO).unwrap() {}
}

fn step_for(node: &mut SimNode, seconds: f64) {
    let n = (seconds / node.sim().dt()).round() as usize;
    for _ in 0..n {
        node.step().unwrap();
    }
}

#[test]
fn serves_status_ground_truth_and_executes_commands_over_lcm() {
    let lcm = Lcm::new("memq://").unwrap();
    let sim = new_sim("stair1", objects::ObjectClass::Eraser);
    let ch = sim.robot().config().channels.clone();
    let status = lcm.subscribe::<arm_status_t>(&ch.arm_status, 1000).unwrap();
    let truth = lcm
        .subscribe::<sim_ground_truth_t>(&ch.ground_truth, 1000)
        .unwrap();
    let robot = sim.robot().clone();
    let mut node = SimNode::new(sim, &lcm, options(0.0)).unwrap();
    step_for(&mut node, 1.0);
    drain(&lcm);
    // 50 Hz for one second (the first at t = 0 is published by run(), not step()).
    let got: Vec<_> = std::iter::from_fn(|| status.try_recv()).collect();
    assert!(
        (49..=51).contains(&got.len()),
        "{} status messages",
        got.len()
    );
    let last = got.last().unwrap().as_ref().unwrap();
    assert_eq!(last.channel, ch.arm_status);
    assert_eq!(last.message.state, arm_status_t::STATE_IDLE);
    assert_eq!(last.message.joint_names, robot.joint_names());
    let t: Vec<_> = std::iter::from_fn(|| truth.try_recv()).collect();
    assert!(t.len() >= 49);
    let g = &t.last().unwrap().as_ref().unwrap().message;
    assert_eq!(g.objects[0].name, "eraser");
    assert_eq!(g.scene, "table");
    assert!(!g.objects[0].in_hand);

    // Commands arrive on the configured channels.
    let q = last.message.positions.clone();
    let mut to = q.clone();
    to[0] -= 0.4;
    let traj = straight_line(&robot, 42, 0, &q, &to, 1.5, 5);
    lcm.publish(&ch.joint_trajectory, &traj).unwrap();
    lcm.publish(
        &ch.gripper_command,
        &gripper_command_t {
            utime: 0,
            robot: "stair1".into(),
            opening: 0.02,
            max_force: 10.0,
        },
    )
    .unwrap();
    step_for(&mut node, 0.5);
    drain(&lcm);
    let moving = std::iter::from_fn(|| status.try_recv())
        .last()
        .unwrap()
        .unwrap();
    assert_eq!(moving.message.state, arm_status_t::STATE_MOVING);
    assert_eq!(moving.message.plan_id, 42);
    step_for(&mut node, 2.0);
    drain(&lcm);
    let done = std::iter::from_fn(|| status.try_recv())
        .last()
        .unwrap()
        .unwrap();
    assert_eq!(done.message.state, arm_status_t::STATE_DONE);
    assert!((done.message.positions[0] - to[0]).abs() < 0.01);
    assert!((done.message.gripper_opening - 0.02).abs() < 2e-3);
    // Status times are the simulated clock.
    assert_eq!(done.message.utime, 1_700_000_000_000_000 + 3_500_000);
    assert_eq!(node.summary().trajectories, 1);
    assert_eq!(node.summary().gripper_commands, 1);
}

#[test]
fn malformed_commands_are_ignored_and_invalid_trajectories_fault_the_arm() {
    let lcm = Lcm::new("memq://").unwrap();
    let sim = new_sim("stair1", objects::ObjectClass::Eraser);
    let ch = sim.robot().config().channels.clone();
    let robot = sim.robot().clone();
    let status = lcm.subscribe::<arm_status_t>(&ch.arm_status, 1000).unwrap();
    let mut node = SimNode::new(sim, &lcm, options(0.0)).unwrap();
    step_for(&mut node, 0.1);
    drain(&lcm);
    let start = std::iter::from_fn(|| status.try_recv())
        .last()
        .unwrap()
        .unwrap()
        .message;
    // A motion under way, then bytes that are no command on both command
    // channels, and a valid message of another type (wrong fingerprint).
    let mut to = start.positions.clone();
    to[0] -= 0.3;
    let traj = straight_line(&robot, 8, 0, &start.positions, &to, 1.0, 5);
    lcm.publish(&ch.joint_trajectory, &traj).unwrap();
    step_for(&mut node, 0.2);
    lcm.publish_raw(&ch.joint_trajectory, b"not a trajectory")
        .unwrap();
    lcm.publish_raw(&ch.gripper_command, &[0xff; 3]).unwrap();
    lcm.publish(&ch.joint_trajectory, &start).unwrap();
    step_for(&mut node, 0.1);
    drain(&lcm);
    let s = std::iter::from_fn(|| status.try_recv())
        .last()
        .unwrap()
        .unwrap();
    assert_eq!(
        s.message.state,
        arm_status_t::STATE_MOVING,
        "{}",
        s.message.fault_message
    );
    assert_eq!(s.message.plan_id, 8);
    assert_eq!(node.summary().malformed, 3);
    assert_eq!(node.summary().rejected, 0);
    // ... and the motion finishes where it was going.
    step_for(&mut node, 1.5);
    drain(&lcm);
    let s = std::iter::from_fn(|| status.try_recv())
        .last()
        .unwrap()
        .unwrap();
    assert_eq!(s.message.state, arm_status_t::STATE_DONE);
    assert!((s.message.positions[0] - to[0]).abs() < 0.01);

    // A trajectory that decodes but cannot be executed faults the arm.
    let mut bad = joint_trajectory_t {
        robot: "stair1".into(),
        plan_id: 3,
        ..Default::default()
    };
    bad.num_joints = 1;
    bad.joint_names = vec!["base_rotation".into()];
    lcm.publish(&ch.joint_trajectory, &bad).unwrap();
    step_for(&mut node, 0.1);
    drain(&lcm);
    let s = std::iter::from_fn(|| status.try_recv())
        .last()
        .unwrap()
        .unwrap();
    assert_eq!(s.message.state, arm_status_t::STATE_FAULT);
    assert_eq!(s.message.plan_id, 3);
    assert!(
        s.message.fault_message.contains("1 joints"),
        "{}",
        s.message.fault_message
    );
    assert_eq!(node.summary().rejected, 1);
    assert_eq!(node.summary().trajectories, 2);
}

#[test]
fn publishes_the_wrist_camera_posed_from_the_arm() {
    let lcm = Lcm::new("memq://").unwrap();
    let sim = new_sim("stair1", objects::ObjectClass::Mug);
    let cam = sim.robot().config().cameras[0].clone();
    let images = lcm.subscribe::<image_t>(&cam.channel, 100).unwrap();
    let robot = sim.robot().clone();
    let mut node = SimNode::new(sim, &lcm, options(10.0)).unwrap();
    step_for(&mut node, 0.25);
    drain(&lcm);
    let got: Vec<_> = std::iter::from_fn(|| images.try_recv())
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(got.len(), 3, "10 Hz for a quarter second: t = 0, 0.1, 0.2");
    let img = &got[1].message;
    assert_eq!(
        (img.width, img.height),
        (cam.width as i32, cam.height as i32)
    );
    assert_eq!(img.pixel_format, image_t::FORMAT_RGB8);
    assert_eq!(img.data.len(), (cam.width * cam.height * 3) as usize);
    let q = node.sim().joint_positions();
    let expected = robot.camera("wrist", &q).unwrap();
    let got_cam =
        camera::PinholeCamera::from_lcm(&img.camera_model, img.width, img.height).unwrap();
    let d = (got_cam.pose().translation.vector - expected.pose().translation.vector).norm();
    assert!(d < 2e-3, "camera pose off by {d} m");
    // Not a blank frame.
    let mean = img.data.iter().map(|&b| b as f64).sum::<f64>() / img.data.len() as f64;
    assert!(mean > 20.0 && mean < 235.0, "{mean}");
}

/// STAIR 1 has two cameras (Sec. 4); the node renders each, or only the
/// ones it is told to, and a camera the robot lacks is named.
#[test]
fn renders_every_camera_or_the_named_ones() {
    let lcm = Lcm::new("memq://").unwrap();
    let channels: Vec<String> = new_sim("stair1", objects::ObjectClass::Mug)
        .robot()
        .config()
        .cameras
        .iter()
        .map(|c| c.channel.clone())
        .collect();
    assert_eq!(channels, ["STAIR1_WRIST_IMAGE", "STAIR1_STEREO_IMAGE"]);
    let subs: Vec<_> = channels
        .iter()
        .map(|c| lcm.subscribe::<image_t>(c, 100).unwrap())
        .collect();
    let frames = |cameras: Option<Vec<String>>| {
        let opts = NodeOptions {
            cameras,
            ..options(10.0)
        };
        let mut node =
            SimNode::new(new_sim("stair1", objects::ObjectClass::Mug), &lcm, opts).unwrap();
        node.step().unwrap();
        drain(&lcm);
        subs.iter()
            .map(|s| std::iter::from_fn(|| s.try_recv()).count())
            .collect::<Vec<_>>()
    };
    // The stereo camera sends its depth image with the colour one.
    assert_eq!(frames(None), [1, 2]);
    assert_eq!(frames(Some(vec!["wrist".into()])), [1, 0]);
    assert_eq!(frames(Some(vec!["stereo".into()])), [0, 2]);
    let err = SimNode::new(
        new_sim("stair1", objects::ObjectClass::Mug),
        &lcm,
        NodeOptions {
            cameras: Some(vec!["mast".into()]),
            ..options(10.0)
        },
    )
    .err()
    .expect("no camera mast")
    .to_string();
    assert!(
        err.contains("\"mast\"") && err.contains("wrist, stereo"),
        "{err}"
    );
}

#[test]
fn stereo_depth_has_holes_on_glass_and_noisy_depth_elsewhere() {
    let lcm = Lcm::new("memq://").unwrap();
    let sim = new_sim("stair2", objects::ObjectClass::TranslucentBox);
    let cam = sim.robot().config().cameras[0].clone();
    assert!(cam.stereo);
    let images = lcm.subscribe::<image_t>(&cam.channel, 100).unwrap();
    let scene = sim::view::scene(&sim);
    let camera = sim
        .robot()
        .camera(&cam.name, &sim.joint_positions())
        .unwrap();
    let exact = render::render(&scene, &camera, &sim::view::camera_options(1)).unwrap();
    let mut node = SimNode::new(sim, &lcm, options(10.0)).unwrap();
    node.step().unwrap();
    drain(&lcm);
    let got: Vec<_> = std::iter::from_fn(|| images.try_recv())
        .map(|r| r.unwrap().message)
        .collect();
    assert_eq!(got.len(), 2, "RGB and depth");
    assert_eq!(
        got[0].pixel_format,
        image_t::FORMAT_DEPTH_F32,
        "depth goes out before its colour image"
    );
    let depth = got
        .iter()
        .find(|i| i.pixel_format == image_t::FORMAT_DEPTH_F32)
        .unwrap();
    let rgb = got
        .iter()
        .find(|i| i.pixel_format == image_t::FORMAT_RGB8)
        .unwrap();
    assert_eq!(depth.camera_model, rgb.camera_model);
    assert_eq!(depth.utime, rgb.utime);
    let d: Vec<f32> = depth
        .data
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let ids = exact.ids.as_slice();
    let truth = exact.depth.as_slice();
    let (mut glass, mut glass_holes, mut table, mut table_ok, mut err2) = (0, 0, 0, 0, 0.0f64);
    for i in 0..d.len() {
        match ids[i] {
            sim::world::FIRST_OBJECT_ID => {
                glass += 1;
                glass_holes += d[i].is_nan() as usize;
            }
            sim::world::TABLE_ID => {
                table += 1;
                if d[i].is_finite() {
                    table_ok += 1;
                    err2 += ((d[i] - truth[i]) as f64).powi(2);
                }
            }
            _ => {}
        }
    }
    assert!(glass > 200, "the box is in view ({glass} px)");
    assert_eq!(glass_holes, glass, "no depth through the translucent box");
    assert!(
        table_ok as f64 > 0.5 * table as f64,
        "{table_ok} of {table} table pixels have depth"
    );
    let rms = (err2 / table_ok as f64).sqrt();
    assert!(rms > 1e-4 && rms < 0.02, "depth noise {rms} m rms");
}

#[test]
fn injected_faults_drop_and_delay_messages() {
    let lcm = Lcm::new("memq://").unwrap();
    let sim = new_sim("stair1", objects::ObjectClass::Eraser);
    let ch = sim.robot().config().channels.clone();
    let status = lcm.subscribe::<arm_status_t>(&ch.arm_status, 1000).unwrap();
    let faults = Faults {
        drop_fraction: 0.5,
        drop_seed: 9,
        status_delay: 0.2,
        freeze_joint: None,
    };
    let mut node = SimNode::new(
        sim,
        &lcm,
        NodeOptions {
            faults,
            ground_truth_rate_hz: 0.0,
            ..options(0.0)
        },
    )
    .unwrap();
    step_for(&mut node, 2.0);
    drain(&lcm);
    let got: Vec<_> = std::iter::from_fn(|| status.try_recv())
        .map(|r| r.unwrap())
        .collect();
    // Status of t = 0 .. 1.8 s at 50 Hz gets out after the 0.2 s delay,
    // about half of it dropped.
    assert!(got.len() > 25 && got.len() < 65, "{} arrived", got.len());
    assert_eq!(node.summary().dropped + node.summary().published, 91);
    assert_eq!(node.summary().published as usize, got.len());
    let now = node.sim().utime();
    let newest = got.iter().map(|m| m.message.utime).max().unwrap();
    assert!(now - newest >= 200_000, "status {} us old", now - newest);
}

#[test]
fn bad_node_options_are_errors() {
    let lcm = Lcm::new("memq://").unwrap();
    for faults in [
        Faults {
            drop_fraction: 1.5,
            ..Faults::default()
        },
        Faults {
            status_delay: f64::NAN,
            ..Faults::default()
        },
        Faults {
            freeze_joint: Some(17),
            ..Faults::default()
        },
    ] {
        let sim = new_sim("stair1", objects::ObjectClass::Eraser);
        let r = SimNode::new(
            sim,
            &lcm,
            NodeOptions {
                faults,
                ..options(0.0)
            },
        );
        assert!(r.is_err());
    }
    let sim = new_sim("stair1", objects::ObjectClass::Eraser);
    let r = SimNode::new(
        sim,
        &lcm,
        NodeOptions {
            snapshot_every: Some(1.0),
            snapshot_dir: None,
            ..options(0.0)
        },
    );
    assert!(r.is_err());
    // Lockstep renders in step: background frames would come out at times
    // that depend on the machine.
    let sim = new_sim("stair1", objects::ObjectClass::Eraser);
    let r = SimNode::new(
        sim,
        &lcm,
        NodeOptions {
            lockstep: true,
            camera_timing: sim::node::CameraTiming::Background,
            ..options(5.0)
        },
    );
    let e = r.err().expect("lockstep with background frames refused");
    assert!(e.to_string().contains("lockstep"), "{e}");
}

/// Cameras on their own thread: the physics does not wait for them, so at
/// a frame rate the renderer cannot keep up with, due frames are skipped;
/// every frame that is rendered is published (also the one in progress at
/// the end), posed and timed as at its capture, depth before colour; and
/// the arm's motion is the same as with every frame rendered in the loop.
#[test]
fn background_cameras_skip_frames_while_busy_and_lose_none() {
    use sim::node::CameraTiming;
    let run = |timing: CameraTiming| {
        let lcm = Lcm::new("memq://").unwrap();
        let sim = new_sim("stair2", objects::ObjectClass::Mug);
        let ch = sim.robot().config().channels.clone();
        let cam = sim.robot().config().cameras[0].clone();
        assert!(cam.stereo);
        let images = lcm.subscribe::<image_t>(&cam.channel, 1000).unwrap();
        let status = lcm.subscribe::<arm_status_t>(&ch.arm_status, 1000).unwrap();
        let expected = sim
            .robot()
            .camera(&cam.name, &sim.joint_positions())
            .unwrap()
            .to_lcm();
        let opts = NodeOptions {
            duration: Some(1.0),
            camera_timing: timing,
            ..options(10.0)
        };
        let mut node = SimNode::new(sim, &lcm, opts).unwrap();
        let summary = node
            .run(&std::sync::atomic::AtomicBool::new(false))
            .unwrap();
        drain(&lcm);
        let imgs: Vec<image_t> = std::iter::from_fn(|| images.try_recv())
            .map(|r| r.unwrap().message)
            .collect();
        let statuses: Vec<arm_status_t> = std::iter::from_fn(|| status.try_recv())
            .map(|r| r.unwrap().message)
            .collect();
        for img in &imgs {
            assert_eq!(img.camera_model, expected, "the fixed stereo camera");
        }
        (summary, imgs, statuses)
    };
    let (every, every_imgs, every_status) = run(CameraTiming::EveryFrame);
    let (bg, bg_imgs, bg_status) = run(CameraTiming::Background);
    assert_eq!(every.frames, 11, "10 Hz over one second, t = 0 to 1");
    assert_eq!(every.frames_skipped, 0);
    assert_eq!(every_imgs.len(), 22);
    assert_eq!(
        bg.frames + bg.frames_skipped,
        every.frames,
        "a due frame is rendered or skipped: {bg:?}"
    );
    assert!(bg.frames >= 1, "{bg:?}");
    assert_eq!(
        bg_imgs.len() as u64,
        2 * bg.frames,
        "every rendered frame's depth and colour image published"
    );
    for (k, pair) in bg_imgs.chunks(2).enumerate() {
        assert_eq!(pair[0].pixel_format, image_t::FORMAT_DEPTH_F32);
        assert_eq!(pair[1].pixel_format, image_t::FORMAT_RGB8);
        assert_eq!(pair[0].utime, pair[1].utime);
        if k > 0 {
            assert!(pair[0].utime > bg_imgs[2 * k - 2].utime, "frames in order");
        }
        // Captured at one of the due times (10 Hz from the epoch), within
        // a physics step.
        let t = (pair[0].utime - 1_700_000_000_000_000) as f64 * 1e-6;
        assert!(
            (t * 10.0 - (t * 10.0).round()).abs() < 0.05,
            "captured at t = {t} s"
        );
    }
    assert_eq!(
        bg_status, every_status,
        "the physics and the status stream do not depend on the cameras"
    );
}

#[test]
fn in_lockstep_the_clock_steps_past_a_status_only_when_it_is_released() {
    let lcm = Lcm::new("memq://").unwrap();
    let sim = new_sim("stair1", objects::ObjectClass::Eraser);
    let ch = sim.robot().config().channels.clone();
    // A status goes out at the first physics step at or after it is due.
    let period_us = 1e6 / sim.robot().config().driver.status_rate_hz;
    let step_us = 1e6 * sim.dt();
    let status = lcm.subscribe::<arm_status_t>(&ch.arm_status, 1000).unwrap();
    let stop = std::sync::atomic::AtomicBool::new(false);
    let release = |utime: i64| {
        let m = sim_clock_t {
            utime,
            sender: "test".into(),
        };
        lcm.publish(&ch.sim_clock, &m).unwrap();
    };
    // The simulator's thread dispatches every message of the instance.
    let next = || {
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while std::time::Instant::now() < deadline {
            if let Some(s) = status.try_recv() {
                return s.unwrap().message;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        panic!("no status within 10 s");
    };
    // After 300 ms: the utime of a status other than `awaited` (a step),
    // if any. Repeats of the awaited one are allowed (see below).
    let quiet = |awaited: i64| {
        std::thread::sleep(Duration::from_millis(300));
        std::iter::from_fn(|| status.try_recv())
            .map(|s| s.unwrap().message.utime)
            .find(|&u| u != awaited)
    };
    // A failed assertion below must still stop the simulator's thread, or
    // the scope would wait for it for ever.
    struct StopOnDrop<'a>(&'a std::sync::atomic::AtomicBool);
    impl Drop for StopOnDrop<'_> {
        fn drop(&mut self) {
            self.0.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }
    let summary = std::thread::scope(|s| {
        let _stop_on_drop = StopOnDrop(&stop);
        let runner = s.spawn(|| {
            let opts = NodeOptions {
                lockstep: true,
                ..options(0.0)
            };
            SimNode::new(sim, &lcm, opts).unwrap().run(&stop).unwrap()
        });
        let first = next();
        let first_utime = first.utime;
        assert_eq!(quiet(first_utime), None, "it stepped on without a release");
        // A release of a status it did not just publish (a previous
        // simulator's on the same channel) lets nothing through.
        release(first.utime + 1_000_000);
        assert_eq!(quiet(first_utime), None, "a stale release let it step");
        // Kept waiting, it says the status again, so that a commander that
        // starts late still hears what to release.
        let repeat = next();
        assert_eq!(repeat.utime, first_utime, "a repeat, not a step");
        // Each release of the last status: one status period on, then still.
        let mut last = first;
        for _ in 0..4 {
            release(last.utime);
            let s = next();
            let gap = (s.utime - last.utime) as f64;
            assert!(
                gap >= period_us - 1.0 && gap <= period_us + step_us + 1.0,
                "{gap} us between statuses, expected one status period ({period_us} us) \
                 rounded up to a physics step ({step_us} us)"
            );
            assert_eq!(quiet(s.utime), None, "more than one status per release");
            last = s;
        }
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        (first_utime, last.utime, runner.join().unwrap())
    });
    let (first_utime, last_utime, summary) = summary;
    assert_eq!(summary.releases, 4);
    assert!(summary.status_repeats >= 1);
    // Stopped while waiting: the clock stands at the last status.
    let stood_at = (last_utime - first_utime) as f64 * 1e-6;
    assert!(
        (summary.sim_time - stood_at).abs() < 2e-6,
        "simulated {} s, the last status was at {stood_at} s",
        summary.sim_time
    );
}
