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

use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use kinematics::Robot;
use lcm::Lcm;
use lcmtypes::stair::{arm_status_t, grasp_candidates_t, image_t, pick_request_t, pick_result_t};
use nodes::executive::StackChannels;

const STAIR: &str = env!("CARGO_BIN_EXE_stair");
/// Multicast must cross one router hop: the veth link.
const URL: &str = "udpm://239.255.76.67:7667?ttl=1&recv_buf_size=2097152";
const CASE: &str = "a_pick_is_served_across_two_namespaces_joined_by_a_veth_pair";
const CASE_ENV: &str = "STAIR_TEST_TWO_HOSTS_CASE";
const RUN_LIMIT: Duration = Duration::from_secs(400);
const CANDIDATES: &str = "GRASP_CANDIDATES";

#[test]
fn a_pick_is_served_across_two_namespaces_joined_by_a_veth_pair() {
    if std::env::var(CASE_ENV).is_ok() {
        assert_eq!(std::env::var("STAIR_IN_NETNS").as_deref(), Ok("1"));
        two_hosts();
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (out, err) = (dir.path().join("stdout"), dir.path().join("stderr"));
    let mut child = Killed(Some(
        Command::new(STAIR)
            .args(["netns", "--"])
            .arg(std::env::current_exe().unwrap())
            .args([CASE, "--exact", "--nocapture", "--test-threads=1"])
            .env(CASE_ENV, "1")
            .stdin(Stdio::null())
            .stdout(File::create(&out).unwrap())
            .stderr(File::create(&err).unwrap())
            .process_group(0)
            .spawn()
            .expect("starting stair netns"),
    ));
    let started = Instant::now();
    let status = loop {
        if let Some(s) = child.0.as_mut().unwrap().try_wait().unwrap() {
            child.0 = None;
            break Some(s);
        }
        if started.elapsed() > RUN_LIMIT {
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    drop(child);
    let stdout = std::fs::read_to_string(&out).unwrap_or_default();
    let stderr = std::fs::read_to_string(&err).unwrap_or_default();
    eprintln!("--- in the first namespace, stdout\n{stdout}\n--- stderr\n{stderr}");
    let status =
        status.unwrap_or_else(|| panic!("not finished within {} s (killed)", RUN_LIMIT.as_secs()));
    assert!(status.success(), "failed in its namespace ({status})");
    assert!(stdout.contains("test result: ok. 1 passed"), "{stdout}");
}

/// A child killed with its process group when dropped.
struct Killed(Option<Child>);

impl Drop for Killed {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            // SAFETY: kill(2) on our own child's process group.
            unsafe { libc::kill(-(c.id() as i32), libc::SIGKILL) };
            let _ = c.wait();
        }
    }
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

/// The processes, each logging to a file, printed when the test fails.
struct Procs {
    dir: tempfile::TempDir,
    running: Vec<(&'static str, Killed)>,
}

impl Procs {
    fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.path().join(format!("{name}.log"))).unwrap_or_default()
    }

    /// `stair ARGS` in this namespace, or in the one of process `netns_of`.
    fn start(&mut self, name: &'static str, netns_of: Option<u32>, args: &[&str]) {
        let log = File::create(self.dir.path().join(format!("{name}.log"))).unwrap();
        let mut cmd = match netns_of {
            Some(pid) => {
                let mut c = Command::new("nsenter");
                c.arg(format!("--net=/proc/{pid}/ns/net")).arg(STAIR);
                c
            }
            None => Command::new(STAIR),
        };
        let child = cmd
            .args(args)
            .env("LCM_DEFAULT_URL", URL)
            .env("STAIR_IN_NETNS", "1")
            .env("STAIR_LOG", "info")
            .env("RUST_LIB_BACKTRACE", "0")
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .process_group(0)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name}: {e}"));
        self.running.push((name, Killed(Some(child))));
    }

    fn check_alive(&mut self) {
        let mut exited = None;
        for (name, k) in &mut self.running {
            if let Some(s) = k.0.as_mut().and_then(|c| c.try_wait().unwrap()) {
                k.0 = None;
                exited = Some((*name, s));
                break;
            }
        }
        if let Some((name, s)) = exited {
            panic!("{name} exited early ({s}):\n{}", self.log(name));
        }
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        if std::thread::panicking() {
            for (name, _) in &self.running {
                eprintln!("--- {name}\n{}", self.log(name));
            }
        }
    }
}

fn wait_until(
    procs: &mut Procs,
    what: &str,
    limit: Duration,
    mut done: impl FnMut(&Procs) -> bool,
) {
    let deadline = Instant::now() + limit;
    while !done(procs) {
        procs.check_alive();
        assert!(Instant::now() < deadline, "{what} within {limit:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn model_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/models/default.json")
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

    let mut procs = Procs {
        dir: tempfile::tempdir().unwrap(),
        running: Vec::new(),
    };
    let ready = |n: &str| procs.dir.path().join(format!("{n}.ready"));
    let (detector_ready, locator_ready, planner_ready) =
        (ready("detector"), ready("locator"), ready("planner"));
    let model = model_path();
    let xy = sim::world::default_object_xy(&robot);
    let look_at = format!("{},{},{}", xy[0], xy[1], robot.config().table.top_z + 0.03);
    // Robot side.
    procs.start(
        "sim",
        Some(b),
        &[
            "sim",
            "--robot",
            "stair1",
            "--object",
            "mug",
            "--seed",
            "0",
            "--lcm-url",
            URL,
        ],
    );
    procs.start(
        "detector",
        Some(b),
        &[
            "node",
            "detector",
            "--model",
            model.to_str().unwrap(),
            "--image-channel",
            &cam.channel,
            "--candidates-channel",
            CANDIDATES,
            "--lcm-url",
            URL,
            "--ready-file",
            detector_ready.to_str().unwrap(),
        ],
    );
    // Planning side, with the test.
    procs.start(
        "locator",
        None,
        &[
            "node",
            "locator",
            "--lcm-url",
            URL,
            "--ready-file",
            locator_ready.to_str().unwrap(),
        ],
    );
    procs.start(
        "planner",
        None,
        &[
            "node",
            "planner",
            "--lcm-url",
            URL,
            "--ready-file",
            planner_ready.to_str().unwrap(),
        ],
    );
    procs.start(
        "executive",
        None,
        &[
            "node",
            "executive",
            "--robot",
            "stair1",
            "--lcm-url",
            URL,
            "--look-at",
            &look_at,
            "--hold",
            "1",
            "--retries",
            "0",
        ],
    );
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
    for f in [&detector_ready, &locator_ready, &planner_ready] {
        wait_until(
            &mut procs,
            &format!("{}", f.display()),
            Duration::from_secs(60),
            |_| f.exists(),
        );
    }
    wait_until(
        &mut procs,
        "the executive serving",
        Duration::from_secs(60),
        |p| p.log("executive").contains("serving pick requests"),
    );

    let request_id = 77;
    lcm.publish(
        &stack.pick_request,
        &pick_request_t {
            utime: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_micros() as i64,
            request_id,
            robot: "stair1".into(),
            object_class: String::new(),
        },
    )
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
