//! Every process of the stack survives malformed traffic: while a pick is
//! served, another program publishes bytes that are not the channel's
//! message on every channel of the stack (garbage, nothing at all, another
//! type's valid message, the right fingerprint with a truncated or nonsense
//! body). Each node logs what it skipped and goes on, and the pick is
//! served to a result that is not a timeout.

mod common;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use common::stack::{
    pick_request, rerun_in_netns, start_stair1_stack, wait_until, Procs, SimClock,
};
use kinematics::Robot;
use lcm::Lcm;
use lcm::Message;
use lcmtypes::stair::{
    arm_status_t, grasp_candidates_t, grasp_hypotheses_t, gripper_command_t, image_t,
    joint_trajectory_t, locate_request_t, pick_request_t, pick_result_t, plan_request_t,
    plan_result_t, sim_clock_t, sim_ground_truth_t,
};
use nodes::executive::StackChannels;

const CASE: &str = "a_pick_completes_while_every_channel_carries_malformed_messages";
const CASE_ENV: &str = "STAIR_TEST_MALFORMED_BUS_CASE";
const CANDIDATES: &str = "GRASP_CANDIDATES";

#[test]
fn a_pick_completes_while_every_channel_carries_malformed_messages() {
    if std::env::var(CASE_ENV).is_ok() {
        assert_eq!(std::env::var("STAIR_IN_NETNS").as_deref(), Ok("1"));
        malformed_bus();
        return;
    }
    rerun_in_netns(CASE, CASE_ENV, Duration::from_secs(400));
}

/// The payloads that are not a `T`, in turn.
fn bad_payloads<T: Message>() -> Vec<Vec<u8>> {
    let fingerprint = T::FINGERPRINT.to_be_bytes();
    let other = if T::TYPE_NAME == gripper_command_t::TYPE_NAME {
        pick_request(1, "stair1").encode()
    } else {
        gripper_command_t {
            utime: 0,
            robot: "stair1".into(),
            opening: 0.0,
            max_force: 1.0,
        }
        .encode()
    };
    vec![
        b"garbage".to_vec(),
        Vec::new(),
        other.expect("encodes"),
        // The right fingerprint, then a body cut short ...
        [&fingerprint[..], &[0u8; 3]].concat(),
        // ... or one whose lengths and counts are -1.
        [&fingerprint[..], &[0xffu8; 64]].concat(),
    ]
}

fn malformed_bus() {
    let robot = Robot::load("stair1").unwrap();
    let cam = robot.config().cameras[0].clone();
    let ch = robot.config().channels.clone();
    let stack = StackChannels::default();
    let channels: Vec<(String, Vec<Vec<u8>>)> = vec![
        (cam.channel.clone(), bad_payloads::<image_t>()),
        (CANDIDATES.into(), bad_payloads::<grasp_candidates_t>()),
        (ch.arm_status.clone(), bad_payloads::<arm_status_t>()),
        (
            ch.joint_trajectory.clone(),
            bad_payloads::<joint_trajectory_t>(),
        ),
        (
            ch.gripper_command.clone(),
            bad_payloads::<gripper_command_t>(),
        ),
        (
            ch.ground_truth.clone(),
            bad_payloads::<sim_ground_truth_t>(),
        ),
        (ch.sim_clock.clone(), bad_payloads::<sim_clock_t>()),
        (stack.pick_request.clone(), bad_payloads::<pick_request_t>()),
        (stack.pick_result.clone(), bad_payloads::<pick_result_t>()),
        (
            stack.locate_request.clone(),
            bad_payloads::<locate_request_t>(),
        ),
        (
            stack.hypotheses.clone(),
            bad_payloads::<grasp_hypotheses_t>(),
        ),
        (stack.plan_request.clone(), bad_payloads::<plan_request_t>()),
        (stack.plan_result.clone(), bad_payloads::<plan_result_t>()),
    ];
    let url = common::URL;
    let mut procs = Procs::new(url);
    // In lockstep, as the demo runs, so that the simulator's clock channel
    // carries malformed releases too.
    start_stair1_stack(&mut procs, None, CANDIDATES, SimClock::Lockstep);

    let lcm = Lcm::new(url).unwrap();
    let results = lcm
        .subscribe::<pick_result_t>(&stack.pick_result, 64)
        .unwrap();
    let stop = AtomicBool::new(false);
    let sent = AtomicUsize::new(0);
    std::thread::scope(|s| {
        // The other program: every 50 ms one bad payload on every channel.
        s.spawn(|| {
            let bus = Lcm::new(url).unwrap();
            let mut k = 0;
            while !stop.load(Ordering::Relaxed) {
                for (channel, payloads) in &channels {
                    bus.publish_raw(channel, &payloads[k % payloads.len()])
                        .unwrap();
                    sent.fetch_add(1, Ordering::Relaxed);
                }
                k += 1;
                std::thread::sleep(Duration::from_millis(50));
            }
        });
        // Some of it before the request, some during.
        std::thread::sleep(Duration::from_secs(2));
        let request_id = 31;
        lcm.publish(&stack.pick_request, &pick_request(request_id, "stair1"))
            .unwrap();
        let mut result = None;
        let mut undecodable_results = 0;
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            wait_until(
                &mut procs,
                "the pick result",
                Duration::from_secs(240),
                |_| {
                    lcm.handle_timeout(Duration::from_millis(20)).unwrap();
                    for r in std::iter::from_fn(|| results.try_recv()) {
                        match r {
                            Ok(r) if r.message.request_id == request_id => result = Some(r.message),
                            Ok(_) => {}
                            Err(_) => undecodable_results += 1,
                        }
                    }
                    result.is_some()
                },
            );
        }));
        stop.store(true, Ordering::Relaxed);
        if let Err(p) = outcome {
            std::panic::resume_unwind(p);
        }
        let result = result.unwrap();
        let sent = sent.load(Ordering::Relaxed);
        eprintln!(
            "pick result: outcome {} ({}); {sent} malformed messages sent",
            result.outcome, result.message
        );
        assert!(
            undecodable_results > 0,
            "the bad pick results reached the test too"
        );
        // Every node answered (no timeout), and nothing the bus carried
        // stopped the pick: a fault may only be the arm's own (whether a
        // grasp holds is issue 5's business).
        assert_ne!(
            result.outcome,
            pick_result_t::OUTCOME_TIMED_OUT,
            "the pick went on through the malformed traffic: {}",
            result.message
        );
        if result.outcome == pick_result_t::OUTCOME_FAULT {
            assert!(
                result.message.contains("the arm faulted")
                    && !result.message.contains("malformed")
                    && !result.message.contains("decode"),
                "{}",
                result.message
            );
        }
        assert!(result.grasp.num_views >= 2, "{:?}", result.grasp);
    });
    // Nobody died, and each node says what it skipped.
    procs.check_alive();
    for (name, marker) in [
        ("sim", "ignoring a malformed joint_trajectory_t"),
        ("sim", "ignoring a malformed gripper_command_t"),
        ("sim", "ignoring a malformed sim_clock_t"),
        ("detector", "skipping a message"),
        ("locator", "skipping a candidates message"),
        ("locator", "skipping a request message"),
        ("planner", "skipping a message"),
        ("executive", "ignoring a malformed pick_request_t"),
        ("executive", "ignoring a malformed arm_status_t"),
        ("executive", "ignoring a malformed image_t"),
    ] {
        let log = procs.log(name);
        assert!(log.contains(marker), "{name} logs {marker:?}:\n{log}");
    }
}
