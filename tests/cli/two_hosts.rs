//! The stack spread over two computers, as over STAIR's several machines:
//! two network namespaces joined by a veth pair with multicast routed over
//! it, `ttl=1`. The simulator and the detector run in one ("the robot's
//! computer"), the locator, the planner and the executive in the other, and
//! a pick request is served to its result across the link: the images and
//! candidates cross one way, the trajectories the other.
//!
//! The test re-runs itself under `stair netns` (the first namespace) and
//! makes the second with `unshare --net`; nothing here touches the
//! machine's own network. Whether the grasp holds is the perception's
//! business (issue 5); this test asserts that every process took part and
//! the pick ended in a result that is not a timeout.

mod common;

use std::os::unix::process::CommandExt;
use std::process::Command;
use std::time::{Duration, Instant};

use common::stack::{
    pick_request, rerun_in_netns, start_stair1_stack, wait_until, Killed, Procs, SimClock,
};
use kinematics::Robot;
use lcm::Lcm;
use lcmtypes::stair::{arm_status_t, grasp_candidates_t, image_t, pick_result_t};
use nodes::executive::StackChannels;

/// Multicast must cross one router hop: the veth link.
const URL: &str = "udpm://239.255.76.67:7667?ttl=1&recv_buf_size=2097152";
const CASE: &str = "a_pick_is_served_across_two_namespaces_joined_by_a_veth_pair";
const CASE_ENV: &str = "STAIR_TEST_TWO_HOSTS_CASE";
const CANDIDATES: &str = "GRASP_CANDIDATES";

#[test]
fn a_pick_is_served_across_two_namespaces_joined_by_a_veth_pair() {
    if std::env::var(CASE_ENV).is_ok() {
        assert_eq!(std::env::var("STAIR_IN_NETNS").as_deref(), Ok("1"));
        two_hosts();
        return;
    }
    rerun_in_netns(CASE, CASE_ENV, Duration::from_secs(400));
}

/// Runs a setup command, failing with its output.
fn sh(cmd: &str) {
    let out = Command::new("sh").args(["-c", cmd]).output().unwrap();
    assert!(
        out.status.success(),
        "{cmd}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn two_hosts() {
    // The robot's computer: a second namespace, held open by a sleeper.
    let holder = Killed(Some(
        Command::new("unshare")
            .args(["--net", "sleep", "600"])
            .process_group(0)
            .spawn()
            .expect("unshare --net"),
    ));
    let b = holder.0.as_ref().unwrap().id();
    let enter = format!("nsenter --net=/proc/{b}/ns/net");
    // Until unshare has made it (the sleeper then has another namespace).
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let here = std::fs::read_link("/proc/self/ns/net").ok();
        let there = std::fs::read_link(format!("/proc/{b}/ns/net")).ok();
        if there.is_some() && there != here {
            break;
        }
        assert!(Instant::now() < deadline, "unshare made no namespace");
        std::thread::sleep(Duration::from_millis(20));
    }
    // The link, and multicast routed over it on both sides instead of lo.
    sh(&format!(
        "ip link add stair-a type veth peer name stair-b netns {b}"
    ));
    sh(
        "ip addr add 10.77.0.1/24 dev stair-a && ip link set stair-a up multicast on \
        && ip route replace 224.0.0.0/4 dev stair-a",
    );
    sh(&format!(
        "{enter} sh -c 'ip link set lo up && ip addr add 10.77.0.2/24 dev stair-b \
         && ip link set stair-b up multicast on && ip route add 224.0.0.0/4 dev stair-b'"
    ));

    let robot = Robot::load("stair1").unwrap();
    let cam = robot.config().cameras[0].clone();
    let ch = robot.config().channels.clone();
    let stack = StackChannels::default();
    let lcm = Lcm::new(URL).unwrap();
    let images = lcm.subscribe::<image_t>(&cam.channel, 64).unwrap();
    let candidates = lcm.subscribe::<grasp_candidates_t>(CANDIDATES, 64).unwrap();
    let status = lcm.subscribe::<arm_status_t>(&ch.arm_status, 1024).unwrap();
    let results = lcm
        .subscribe::<pick_result_t>(&stack.pick_result, 8)
        .unwrap();

    // The robot's side in B, the planning side here, with the test.
    let mut procs = Procs::new(URL);
    start_stair1_stack(&mut procs, Some(b), CANDIDATES, SimClock::FreeRunning);
    let mut statuses = Vec::new();
    wait_until(
        &mut procs,
        "arm status from the other side",
        Duration::from_secs(60),
        |_| {
            lcm.handle_timeout(Duration::from_millis(20)).unwrap();
            statuses.extend(std::iter::from_fn(|| status.try_recv()));
            !statuses.is_empty()
        },
    );

    let request_id = 77;
    lcm.publish(&stack.pick_request, &pick_request(request_id, "stair1"))
        .unwrap();
    let (mut n_images, mut n_candidates, mut result) = (0, 0, None);
    wait_until(
        &mut procs,
        "the pick result",
        Duration::from_secs(240),
        |_| {
            lcm.handle_timeout(Duration::from_millis(20)).unwrap();
            n_images += std::iter::from_fn(|| images.try_recv()).count();
            n_candidates += std::iter::from_fn(|| candidates.try_recv()).count();
            statuses.extend(std::iter::from_fn(|| status.try_recv()));
            if let Some(r) = std::iter::from_fn(|| results.try_recv())
                .filter_map(|r| r.ok())
                .find(|r| r.message.request_id == request_id)
            {
                result = Some(r.message);
            }
            result.is_some()
        },
    );
    let result = result.unwrap();
    eprintln!(
        "pick result: outcome {} ({}); {n_images} images and {n_candidates} candidate sets crossed, {} statuses",
        result.outcome,
        result.message,
        statuses.len()
    );
    assert_ne!(
        result.outcome,
        pick_result_t::OUTCOME_TIMED_OUT,
        "every process answered across the link: {}",
        result.message
    );
    // The views: images from the simulator and candidates from the
    // detector came over, and the locator combined two of them.
    assert!(
        n_images >= 2 && n_candidates >= 2,
        "{n_images} images, {n_candidates} candidates"
    );
    assert!(
        result.grasp.num_views >= 2,
        "the grasp came from two views: {:?}",
        result.grasp
    );
    // The executive's trajectories went the other way: the arm moved.
    let home = robot.config().driver.home.clone();
    let moved = statuses
        .iter()
        .filter_map(|s| s.as_ref().ok())
        .map(|s| {
            s.message
                .positions
                .iter()
                .zip(&home)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    assert!(moved > 0.1, "the arm moved at most {moved} rad from home");
    // The processes go before the namespace they run in.
    drop(procs);
    drop(holder);
}
