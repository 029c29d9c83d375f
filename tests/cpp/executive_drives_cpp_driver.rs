//! The executive drives the template C++ arm driver (tests/cpp/arm_driver.cpp,
//! Debian's LCM C++ API on `lcm-gen -x` types) over udpm, inside a private
//! network namespace, with the Katana's joints and limits from
//! config/stair1.toml:
//! - a whole pick: the real `stair node executive` and `stair node planner`,
//!   the C++ driver, and in the test a wrist camera (synthetic images with the
//!   camera model of the arm's reported pose) and a locator that answers with
//!   one grasp point on the table. The arm must reach every viewpoint, run the
//!   planner's transit, approach and lift without a fault, close the hand, and,
//!   since there is no object, the pick must fail as "not caught" naming the
//!   finger opening; one camera image in ten is lost on the way, and the
//!   pick still completes;
//! - a trajectory outside the joint limits, published straight to the driver,
//!   faults it with the reason; the executive answers the next pick request
//!   with that fault instead of moving the arm;
//! - the planner process killed in the middle of a pick request (after the
//!   views, before the plan): the pick result names the planner within the
//!   executive's plan timeout, and the arm goes home without a fault.
//!
//! Each test re-runs itself (this test executable, filtered to the one test)
//! under `stair netns`, so nothing here opens udpm in the machine's own
//! network namespace; every process it starts is stopped on the way out,
//! also when an assertion fails.

use kinematics::Robot;
use lcm::{Lcm, Message, RawSubscription};
use lcmtypes::stair::{
    arm_status_t, grasp_hypotheses_t, grasp_hypothesis_t, gripper_command_t, image_t,
    joint_trajectory_t, locate_request_t, pick_request_t, pick_result_t, plan_result_t,
    trajectory_point_t,
};
use nodes::executive::{wrist_viewpoints, ExecutiveConfig, StackChannels};
use std::fs::File;
use std::hash::{Hash, Hasher};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const STAIR: &str = env!("CARGO_BIN_EXE_stair");
/// Private to each test's namespace.
const URL: &str = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=2097152";
const ROBOT: &str = "stair1";
/// Set, to the test's name, in the re-run of a test inside its namespace.
const CASE_ENV: &str = "STAIR_TEST_EXECUTIVE_CPP_CASE";
/// The compiled arm driver, passed to the re-run.
const DRIVER_ENV: &str = "STAIR_TEST_ARM_DRIVER";
/// Wall-clock limit of a whole re-run, whatever happens inside it.
const RUN_LIMIT: Duration = Duration::from_secs(240);
/// Where the test's locator puts the grasp point: on the table, in reach.
const TARGET: [f64; 3] = [0.30, 0.0, 0.03];
/// How far a reported position may be from a commanded one (the driver
/// interpolates, so it reports waypoints exactly up to rounding).
const TOL: f64 = 1e-9;

fn run(cmd: &mut Command) -> Output {
    let line = format!("{cmd:?}");
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("starting {line}: {e} (tests/setup.sh installs the tools)"));
    assert!(
        out.status.success(),
        "{line} failed ({}):\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .expect("workspace root")
        .to_path_buf()
}

/// lcm-gen -x on the contract, then arm_driver.cpp against Debian's liblcm
/// (as tests/cpp/lcm_interop.rs builds it). Kept in the target directory
/// under a hash of its sources and flags, so only a change rebuilds it.
fn arm_driver() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let source = root().join("tests/cpp/arm_driver.cpp");
        let mut lcm_files: Vec<PathBuf> = std::fs::read_dir(root().join("lcmtypes/stair"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "lcm"))
            .collect();
        lcm_files.sort();
        let flags = run(Command::new("pkg-config").args(["--cflags", "--libs", "lcm"]));
        let flags: Vec<String> = String::from_utf8_lossy(&flags.stdout)
            .split_whitespace()
            .map(str::to_string)
            .collect();
        let mut h = std::hash::DefaultHasher::new();
        for f in std::iter::once(&source).chain(&lcm_files) {
            f.file_name().hash(&mut h);
            std::fs::read(f).unwrap().hash(&mut h);
        }
        flags.hash(&mut h);
        let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
        let cached = tmp.join(format!("arm_driver-{:016x}", h.finish()));
        if cached.is_file() {
            return cached;
        }
        let dir = tempfile::tempdir_in(tmp).expect("tempdir");
        let gen = dir.path().join("gen");
        std::fs::create_dir_all(&gen).unwrap();
        run(Command::new("lcm-gen")
            .arg("-x")
            .arg("--cpp-hpath")
            .arg(&gen)
            .args(&lcm_files));
        let exe = dir.path().join("arm_driver");
        run(Command::new("c++")
            .args(["-std=c++17", "-Wall", "-Wextra", "-Werror", "-O1", "-g"])
            .arg("-isystem")
            .arg(&gen)
            .arg(&source)
            .arg("-o")
            .arg(&exe)
            .args(&flags));
        // Atomic: a concurrent run sees no file or a whole one.
        std::fs::rename(&exe, &cached).unwrap();
        cached
    })
}

/// Kills the re-run's whole process group (it and everything it started)
/// unless it has been reaped.
struct GroupGuard(Option<Child>);

impl Drop for GroupGuard {
    fn drop(&mut self) {
        if let Some(mut child) = self.0.take() {
            // SAFETY: kill(2) with a negative pid signals that process
            // group; the group is the child's own (process_group(0)).
            unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) };
            let _ = child.wait();
        }
    }
}

/// Runs `body` inside a fresh private network namespace: in the re-run of
/// this test there (recognised by CASE_ENV), else by starting that re-run
/// and reporting its outcome.
fn isolated(case: &str, body: fn(&Path)) {
    if std::env::var(CASE_ENV).as_deref() == Ok(case) {
        assert_eq!(
            std::env::var("STAIR_IN_NETNS").as_deref(),
            Ok("1"),
            "refusing to open udpm outside a private network namespace"
        );
        let driver = PathBuf::from(std::env::var(DRIVER_ENV).expect("the driver's path"));
        body(&driver);
        return;
    }
    let driver = arm_driver();
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("stdout");
    let err_path = dir.path().join("stderr");
    let started = Instant::now();
    let child = Command::new(STAIR)
        .args(["netns", "--"])
        .arg(std::env::current_exe().expect("this test executable"))
        .args([case, "--exact", "--nocapture", "--test-threads=1"])
        .env(CASE_ENV, case)
        .env(DRIVER_ENV, driver)
        .env("LCM_DEFAULT_URL", URL)
        .stdin(Stdio::null())
        .stdout(File::create(&out_path).unwrap())
        .stderr(File::create(&err_path).unwrap())
        .process_group(0)
        .spawn()
        .expect("starting stair netns");
    let mut guard = GroupGuard(Some(child));
    let status = loop {
        let child = guard.0.as_mut().expect("not reaped yet");
        if let Some(status) = child.try_wait().expect("waiting for the re-run") {
            guard.0 = None;
            break Some(status);
        }
        if started.elapsed() > RUN_LIMIT {
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    drop(guard); // after a timeout: kills the group
    let stdout = std::fs::read_to_string(&out_path).unwrap_or_default();
    let stderr = std::fs::read_to_string(&err_path).unwrap_or_default();
    eprintln!("--- {case} in its namespace, stdout\n{stdout}\n--- stderr\n{stderr}");
    let status = status.unwrap_or_else(|| {
        panic!(
            "{case} did not finish within {} s in its namespace (killed; its output is above)",
            RUN_LIMIT.as_secs()
        )
    });
    assert!(
        status.success(),
        "{case} failed in its namespace ({status}); its output is above"
    );
    // A filter that matched nothing would pass as well: it must have run.
    assert!(
        stdout.contains("test result: ok. 1 passed"),
        "{case} did not run in its namespace:\n{stdout}"
    );
    eprintln!(
        "{case}: {:.1} s in its namespace",
        started.elapsed().as_secs_f64()
    );
}

/// The processes of one test, each logging to a file; stopped (SIGTERM,
/// then SIGKILL) on drop, with their logs printed if the test is failing.
struct Stack {
    dir: tempfile::TempDir,
    procs: Vec<Proc>,
}

struct Proc {
    name: &'static str,
    child: Child,
    log: PathBuf,
    exited: Option<ExitStatus>,
}

impl Stack {
    fn new() -> Self {
        Self {
            dir: tempfile::tempdir().unwrap(),
            procs: Vec::new(),
        }
    }

    fn start(&mut self, name: &'static str, program: &Path, args: &[String]) {
        let log = self.dir.path().join(format!("{name}.log"));
        let file = File::create(&log).unwrap();
        let child = Command::new(program)
            .args(args)
            .env("LCM_DEFAULT_URL", URL)
            .env("STAIR_LOG", "info")
            .env("RUST_LIB_BACKTRACE", "0")
            .current_dir(self.dir.path())
            .stdin(Stdio::null())
            .stdout(file.try_clone().unwrap())
            .stderr(file)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name} ({}): {e}", program.display()));
        self.procs.push(Proc {
            name,
            child,
            log,
            exited: None,
        });
    }

    fn log(&self, name: &str) -> String {
        let p = self.procs.iter().find(|p| p.name == name).expect("started");
        std::fs::read_to_string(&p.log).unwrap_or_default()
    }

    /// Fails the test, naming the process, if one has exited.
    fn check_alive(&mut self) {
        for p in &mut self.procs {
            if p.exited.is_none() {
                if let Some(status) = p.child.try_wait().unwrap() {
                    p.exited = Some(status);
                    panic!("the {} process exited early ({status})", p.name);
                }
            }
        }
    }

    /// SIGKILL at once, as a crash would end it; the exit status.
    fn kill(&mut self, name: &str) -> ExitStatus {
        let p = self
            .procs
            .iter_mut()
            .find(|p| p.name == name)
            .expect("started");
        let _ = p.child.kill();
        let status = p.child.wait().unwrap();
        p.exited = Some(status);
        status
    }

    /// SIGTERM, up to 5 s to exit, then SIGKILL; the exit status.
    fn stop(&mut self, name: &str) -> ExitStatus {
        let p = self
            .procs
            .iter_mut()
            .find(|p| p.name == name)
            .expect("started");
        stop_child(p)
    }
}

fn stop_child(p: &mut Proc) -> ExitStatus {
    if let Some(s) = p.exited {
        return s;
    }
    // SAFETY: kill(2) on our own child, which has not been reaped.
    unsafe { libc::kill(p.child.id() as i32, libc::SIGTERM) };
    let deadline = Instant::now() + Duration::from_secs(5);
    let status = loop {
        if let Some(s) = p.child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > deadline {
            let _ = p.child.kill();
            break p.child.wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    p.exited = Some(status);
    status
}

impl Drop for Stack {
    fn drop(&mut self) {
        for p in &mut self.procs {
            stop_child(p);
        }
        if std::thread::panicking() {
            for p in &self.procs {
                let log = std::fs::read_to_string(&p.log).unwrap_or_default();
                eprintln!("--- {} ({:?})\n{log}", p.name, p.exited.expect("stopped"));
            }
        }
    }
}

/// What the test saw on the bus, in arrival order.
#[derive(Debug, Clone)]
enum Event {
    Status(arm_status_t),
    Trajectory(joint_trajectory_t),
    Gripper(gripper_command_t),
    Plan(Box<plan_result_t>),
    Locate(locate_request_t),
    Result(pick_result_t),
}

/// The test's end of the bus: records the robot's and the stack's traffic,
/// keeps the newest status for the camera, and (if asked) answers locate
/// requests with one hypothesis at TARGET.
struct Bus {
    lcm: Arc<Lcm>,
    robot: Robot,
    stack_channels: StackChannels,
    traffic: RawSubscription,
    events: Vec<Event>,
    latest: Arc<Mutex<Option<arm_status_t>>>,
    locator: bool,
}

impl Bus {
    fn new(robot: &Robot, locator: bool) -> Self {
        let lcm = Arc::new(Lcm::new(URL).expect("opening LCM"));
        let ch = &robot.config().channels;
        let sc = StackChannels::default();
        // Channel names are plain identifiers: no regex quoting needed.
        let names = [
            &ch.arm_status,
            &ch.joint_trajectory,
            &ch.gripper_command,
            &sc.plan_result,
            &sc.locate_request,
            &sc.pick_result,
        ];
        for n in names {
            assert!(n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
        }
        let pattern = format!(
            "({})",
            names
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join("|")
        );
        let traffic = lcm.subscribe_raw(&pattern, 1 << 16).unwrap();
        Self {
            lcm,
            robot: robot.clone(),
            stack_channels: sc,
            traffic,
            events: Vec::new(),
            latest: Arc::new(Mutex::new(None)),
            locator,
        }
    }

    /// Dispatches for up to `timeout` and records what arrived.
    fn pump(&mut self, timeout: Duration) {
        self.lcm.handle_timeout(timeout).expect("LCM handle");
        while let Some(m) = self.traffic.try_recv() {
            let ch = &self.robot.config().channels;
            let sc = &self.stack_channels;
            let c = m.channel.as_str();
            let bytes = &m.message;
            let event = if c == ch.arm_status {
                let s = decode::<arm_status_t>(c, bytes);
                *self.latest.lock().unwrap() = Some(s.clone());
                Event::Status(s)
            } else if c == ch.joint_trajectory {
                Event::Trajectory(decode::<joint_trajectory_t>(c, bytes))
            } else if c == ch.gripper_command {
                Event::Gripper(decode::<gripper_command_t>(c, bytes))
            } else if c == sc.plan_result {
                Event::Plan(Box::new(decode::<plan_result_t>(c, bytes)))
            } else if c == sc.locate_request {
                let r = decode::<locate_request_t>(c, bytes);
                if self.locator {
                    self.answer(&r);
                }
                Event::Locate(r)
            } else if c == sc.pick_result {
                Event::Result(decode::<pick_result_t>(c, bytes))
            } else {
                panic!("subscribed to {c} by mistake");
            };
            self.events.push(event);
        }
    }

    /// The stand-in locator: one reachable grasp point on the table.
    fn answer(&self, r: &locate_request_t) {
        let h = grasp_hypotheses_t {
            utime: now_utime(),
            request_id: r.request_id,
            num_images: r.num_images,
            num_hypotheses: 1,
            hypotheses: vec![grasp_hypothesis_t {
                position: TARGET,
                log_likelihood: -1.0,
                orientation: [0.0; 4],
                wrist_angle: 0.0,
                num_views: r.num_images,
            }],
        };
        self.lcm
            .publish(&self.stack_channels.hypotheses, &h)
            .expect("publishing the hypotheses");
    }

    /// Pumps until `found` returns something for an event that arrives
    /// from now on; fails naming `what` after `timeout`.
    fn wait_for<T>(
        &mut self,
        stack: &mut Stack,
        timeout: Duration,
        what: &str,
        mut found: impl FnMut(&Event) -> Option<T>,
    ) -> T {
        let deadline = Instant::now() + timeout;
        let mut seen = self.events.len();
        loop {
            for e in &self.events[seen..] {
                if let Some(t) = found(e) {
                    return t;
                }
            }
            seen = self.events.len();
            stack.check_alive();
            assert!(
                Instant::now() < deadline,
                "no {what} within {} s",
                timeout.as_secs_f64()
            );
            self.pump(Duration::from_millis(20));
        }
    }

    /// Pumps until the process's log has `needle` (it logs it once ready).
    fn wait_log(&mut self, stack: &mut Stack, name: &str, needle: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while !stack.log(name).contains(needle) {
            stack.check_alive();
            assert!(
                Instant::now() < deadline,
                "{name} did not log {needle:?} within {} s",
                timeout.as_secs_f64()
            );
            self.pump(Duration::from_millis(50));
        }
    }

    fn statuses(&self) -> impl Iterator<Item = (usize, &arm_status_t)> {
        self.events.iter().enumerate().filter_map(|(i, e)| match e {
            Event::Status(s) => Some((i, s)),
            _ => None,
        })
    }

    fn trajectories(&self) -> impl Iterator<Item = (usize, &joint_trajectory_t)> {
        self.events.iter().enumerate().filter_map(|(i, e)| match e {
            Event::Trajectory(t) => Some((i, t)),
            _ => None,
        })
    }
}

/// (image utime, arm positions it was taken at) of every image sent.
type Shots = Arc<Mutex<Vec<(i64, Vec<f64>)>>>;

/// The wrist camera: every ~66 ms an RGB image stamped with the newest
/// status's time and carrying the camera model at that status's positions.
/// With `drop_every` n, every n-th image is taken but never sent (a lossy
/// link); `dropped` counts them.
struct Camera {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<(), String>>>,
    shots: Shots,
    dropped: Arc<Mutex<usize>>,
}

impl Camera {
    fn start(bus: &Bus, drop_every: Option<usize>) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let shots = Arc::new(Mutex::new(Vec::new()));
        let dropped = Arc::new(Mutex::new(0));
        let (lcm, latest, robot) = (bus.lcm.clone(), bus.latest.clone(), bus.robot.clone());
        let (stop2, shots2, dropped2) = (stop.clone(), shots.clone(), dropped.clone());
        let thread = std::thread::spawn(move || -> Result<(), String> {
            let cam_cfg = robot
                .config()
                .cameras
                .iter()
                .find(|c| c.name == "wrist")
                .ok_or("stair1 has no wrist camera")?
                .clone();
            let (w, h) = (cam_cfg.width as usize, cam_cfg.height as usize);
            // A grey table with a darker square in the middle: any picture
            // will do, nothing here runs the detector.
            let mut data = vec![0u8; w * h * 3];
            for y in 0..h {
                for x in 0..w {
                    let inside = x.abs_diff(w / 2) < w / 8 && y.abs_diff(h / 2) < h / 8;
                    let v = if inside { 60 } else { 170 + (y * 40 / h) as u8 };
                    data[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&[v, v, v - 10]);
                }
            }
            let mut last_utime = i64::MIN;
            let mut taken = 0usize;
            while !stop2.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(66));
                let Some(s) = latest.lock().unwrap().clone() else {
                    continue;
                };
                if s.utime <= last_utime {
                    continue;
                }
                last_utime = s.utime;
                let model = robot
                    .camera("wrist", &s.positions)
                    .map_err(|e| format!("wrist camera at {:?}: {e}", s.positions))?;
                let img = image_t {
                    utime: s.utime,
                    camera: "wrist".into(),
                    width: w as i32,
                    height: h as i32,
                    row_stride: (w * 3) as i32,
                    pixel_format: image_t::FORMAT_RGB8,
                    camera_model: model.to_lcm(),
                    num_bytes: data.len() as i32,
                    data: data.clone(),
                };
                taken += 1;
                if drop_every.is_some_and(|n| taken.is_multiple_of(n)) {
                    *dropped2.lock().unwrap() += 1;
                    continue;
                }
                lcm.publish(&cam_cfg.channel, &img)
                    .map_err(|e| format!("publishing an image: {e}"))?;
                shots2.lock().unwrap().push((s.utime, s.positions));
            }
            Ok(())
        });
        Self {
            stop,
            thread: Some(thread),
            shots,
            dropped,
        }
    }

    /// Stops the camera; fails if it had failed.
    fn finish(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let r = t.join().expect("the camera thread panicked");
            r.unwrap_or_else(|e| panic!("the test's camera failed: {e}"));
        }
    }
}

impl Drop for Camera {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn decode<T: Message>(channel: &str, bytes: &[u8]) -> T {
    T::decode(bytes).unwrap_or_else(|e| panic!("undecodable {} on {channel}: {e}", T::TYPE_NAME))
}

fn now_utime() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as i64)
        .unwrap_or(0)
}

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The C++ driver for the robot: its joints, limits, channels, rate,
/// gripper range and speed all from the robot file; it starts at home.
fn start_driver(stack: &mut Stack, driver: &Path, robot: &Robot) {
    let c = robot.config();
    let args: Vec<String> = [
        ("--robot", robot.name().to_string()),
        ("--joints", robot.joint_names().join(",")),
        ("--lower", list(&robot.lower_limits())),
        ("--upper", list(&robot.upper_limits())),
        ("--initial", list(&c.driver.home)),
        ("--rate", c.driver.status_rate_hz.to_string()),
        ("--lcm-url", URL.to_string()),
        ("--trajectory-channel", c.channels.joint_trajectory.clone()),
        ("--gripper-channel", c.channels.gripper_command.clone()),
        ("--status-channel", c.channels.arm_status.clone()),
        ("--gripper-max", c.gripper.max_opening.to_string()),
        ("--gripper-speed", c.gripper.max_speed.to_string()),
    ]
    .into_iter()
    .flat_map(|(k, v)| [k.to_string(), v])
    .collect();
    stack.start("arm_driver", driver, &args);
}

fn start_executive(stack: &mut Stack, extra: &[&str]) {
    let mut args: Vec<String> = [
        "node",
        "executive",
        "--robot",
        ROBOT,
        "--lcm-url",
        URL,
        // One second of hold instead of the paper's 30, one attempt.
        "--hold",
        "1",
        "--retries",
        "0",
    ]
    .map(String::from)
    .to_vec();
    args.extend(extra.iter().map(|a| a.to_string()));
    stack.start("executive", Path::new(STAIR), &args);
}

const EXECUTIVE_READY: &str = "executive: serving pick requests for stair1";

fn pick_request(request_id: i64) -> pick_request_t {
    pick_request_t {
        utime: now_utime(),
        request_id,
        robot: ROBOT.into(),
        object_class: String::new(),
    }
}

#[test]
fn the_executive_picks_with_the_cpp_arm_driver_and_reports_the_empty_hand() {
    isolated(
        "the_executive_picks_with_the_cpp_arm_driver_and_reports_the_empty_hand",
        pick_with_the_cpp_driver,
    );
}

fn pick_with_the_cpp_driver(driver: &Path) {
    let t0 = Instant::now();
    let robot = Robot::load(ROBOT).unwrap();
    let home = robot.config().driver.home.clone();
    let mut stack = Stack::new();
    let mut bus = Bus::new(&robot, true);
    start_driver(&mut stack, driver, &robot);
    let ready = stack.dir.path().join("planner.ready");
    stack.start(
        "planner",
        Path::new(STAIR),
        &[
            "node".into(),
            "planner".into(),
            "--lcm-url".into(),
            URL.into(),
            "--ready-file".into(),
            ready.display().to_string(),
        ],
    );
    start_executive(&mut stack, &[]);
    let first = bus.wait_for(
        &mut stack,
        Duration::from_secs(10),
        "arm_status_t from the C++ driver",
        |e| match e {
            Event::Status(s) => Some(s.clone()),
            _ => None,
        },
    );
    assert_eq!(first.joint_names, robot.joint_names());
    assert!(max_diff(&first.positions, &home) < TOL, "{first:?}");
    // One image in ten lost on the way: the executive waits for the next.
    let mut camera = Camera::start(&bus, Some(10));
    // The viewpoints the executive computes for itself (same code, same
    // configuration, deterministic IK).
    let cfg = ExecutiveConfig::default();
    let viewpoints = wrist_viewpoints(&robot, &cfg, "wrist").unwrap();
    assert_eq!(viewpoints.len(), cfg.views);
    bus.wait_log(
        &mut stack,
        "executive",
        EXECUTIVE_READY,
        Duration::from_secs(60),
    );
    let deadline = Instant::now() + Duration::from_secs(30);
    while !ready.exists() {
        stack.check_alive();
        assert!(Instant::now() < deadline, "the planner did not get ready");
        bus.pump(Duration::from_millis(50));
    }
    let ready_at = t0.elapsed();

    let request_id = 41;
    bus.lcm
        .publish(
            &StackChannels::default().pick_request,
            &pick_request(request_id),
        )
        .unwrap();
    let result = bus.wait_for(
        &mut stack,
        Duration::from_secs(120),
        "pick_result_t",
        |e| match e {
            Event::Result(r) if r.request_id == request_id => Some(r.clone()),
            _ => None,
        },
    );
    let picked_in = t0.elapsed() - ready_at;
    camera.finish();
    eprintln!(
        "stack ready after {:.1} s; pick result after {:.1} s: outcome {} ({}), {} events",
        ready_at.as_secs_f64(),
        picked_in.as_secs_f64(),
        result.outcome,
        result.message,
        bus.events.len()
    );

    // The empty hand: not caught, said with the finger opening. Not a
    // timeout (a node not answering) and not a fault (the driver refusing).
    assert_eq!(
        result.outcome,
        pick_result_t::OUTCOME_SLIPPED,
        "expected the not-caught failure, got: {}",
        result.message
    );
    assert!(
        result.message.contains("was not caught")
            && result.message.contains("the hand closed to 0.0 mm"),
        "the message names the empty hand and its opening: {}",
        result.message
    );
    assert!(
        max_diff(&result.grasp.position, &TARGET) < 1e-9,
        "the attempted grasp is the locator's point: {:?}",
        result.grasp.position
    );

    // The driver never refused anything the executive sent.
    if let Some((_, s)) = bus
        .statuses()
        .find(|(_, s)| s.state == arm_status_t::STATE_FAULT)
    {
        panic!("the C++ driver faulted: {}", s.fault_message);
    }

    // Every viewpoint reached, in order: a DONE status at each.
    let done_at = |q: &[f64], after: usize| -> Option<usize> {
        bus.statuses()
            .find(|(i, s)| {
                *i > after
                    && s.state == arm_status_t::STATE_DONE
                    && max_diff(&s.positions, q) < 1e-6
            })
            .map(|(i, _)| i)
    };
    let mut at = 0;
    for (k, q) in viewpoints.iter().enumerate() {
        at = done_at(q, at)
            .unwrap_or_else(|| panic!("the arm never reported viewpoint {k} after the one before"));
    }

    // The locator was asked about one image per viewpoint, taken by the wrist camera at
    // those viewpoints after the arm had arrived there.
    let locates: Vec<&locate_request_t> = bus
        .events
        .iter()
        .filter_map(|e| match e {
            Event::Locate(r) => Some(r),
            _ => None,
        })
        .collect();
    assert_eq!(locates.len(), 1, "one locate request: {locates:?}");
    let loc = locates[0];
    assert_eq!(loc.request_id, request_id);
    assert_eq!(loc.cameras, vec!["wrist"; viewpoints.len()]);
    let shots = camera.shots.lock().unwrap().clone();
    let dropped = *camera.dropped.lock().unwrap();
    assert!(
        dropped >= 1 && dropped * 9 <= shots.len() + 9,
        "one image in ten dropped: {dropped} dropped, {} sent",
        shots.len()
    );
    for (k, utime) in loc.image_utimes.iter().enumerate() {
        let (_, q) = shots
            .iter()
            .find(|(u, _)| u == utime)
            .unwrap_or_else(|| panic!("view {k}: no image of ours has utime {utime}"));
        assert!(
            max_diff(q, &viewpoints[k]) < 1e-6,
            "view {k} was taken at {q:?}, not at viewpoint {:?}",
            viewpoints[k]
        );
    }

    // The planner's plan, and each of its trajectories accepted by the C++
    // driver, executed (MOVING) and finished (DONE) at its last point.
    let plans: Vec<&plan_result_t> = bus
        .events
        .iter()
        .filter_map(|e| match e {
            Event::Plan(p) if p.request_id == request_id => Some(&**p),
            _ => None,
        })
        .collect();
    assert_eq!(plans.len(), 1, "one plan for the request");
    let plan = plans[0];
    assert_eq!(
        plan.outcome,
        plan_result_t::OUTCOME_PLANNED,
        "planner: {}",
        plan.message
    );
    let mut after = at;
    let mut ends = Vec::new();
    for (what, part) in [
        ("transit", &plan.transit),
        ("approach", &plan.approach),
        ("lift", &plan.lift),
    ] {
        let last = &part
            .points
            .last()
            .expect("a planned trajectory has points")
            .positions;
        // The executive's trajectory: the planner's points (possibly after a
        // short lead-in from where the arm is), under its own plan_id.
        let (sent_at, sent) = bus
            .trajectories()
            .find(|(i, t)| {
                *i > after
                    && t.points.len() >= part.points.len()
                    && t.points[t.points.len() - part.points.len()..]
                        .iter()
                        .zip(&part.points)
                        .all(|(a, b)| a.positions == b.positions)
            })
            .unwrap_or_else(|| panic!("the executive did not send the planned {what}"));
        let moving = bus
            .statuses()
            .filter(|(_, s)| s.plan_id == sent.plan_id && s.state == arm_status_t::STATE_MOVING)
            .count();
        let duration = sent.points.last().unwrap().time_from_start;
        assert!(
            moving as f64 >= 0.5 * duration * robot.config().driver.status_rate_hz,
            "{what}: only {moving} MOVING statuses over {duration:.2} s"
        );
        let (done, s) = bus
            .statuses()
            .find(|(_, s)| s.plan_id == sent.plan_id && s.state == arm_status_t::STATE_DONE)
            .unwrap_or_else(|| panic!("{what}: the C++ driver never reported it DONE"));
        assert!(
            max_diff(&s.positions, last) < TOL,
            "{what}: the arm ended at {:?}, the plan at {last:?}",
            s.positions
        );
        eprintln!(
            "{what}: plan_id {}, {} points, {duration:.2} s, {moving} MOVING statuses",
            sent.plan_id,
            sent.points.len()
        );
        ends.push((sent_at, done));
        after = done;
    }
    let [(transit_sent, _), (_, approach_done), (lift_sent, lift_done)] = ends[..] else {
        unreachable!("three parts")
    };

    // The hand: opened to the plan's opening before the transit, commanded
    // closed between the approach and the lift, and closed before lifting.
    let grippers: Vec<(usize, &gripper_command_t)> = bus
        .events
        .iter()
        .enumerate()
        .filter_map(|(i, e)| match e {
            Event::Gripper(g) => Some((i, g)),
            _ => None,
        })
        .collect();
    assert!(
        grippers
            .iter()
            .any(|(i, g)| *i < transit_sent && (g.opening - plan.opening).abs() < 1e-12),
        "the hand was not opened to {} before the transit: {grippers:?}",
        plan.opening
    );
    let (close_at, close) = grippers
        .iter()
        .find(|(i, _)| *i > approach_done && *i < lift_sent)
        .copied()
        .unwrap_or_else(|| {
            panic!("no gripper command between the approach and the lift: {grippers:?}")
        });
    assert_eq!(close.opening, 0.0, "the hand is commanded closed");
    assert!(close.max_force > 0.0, "with a force limit: {close:?}");
    assert!(
        bus.statuses()
            .any(|(i, s)| i > close_at && i < lift_sent && s.gripper_opening < 1e-9),
        "the fingers closed fully before the lift"
    );
    // The fingers closed on nothing, which the executive knows at once: it
    // lifts clear and lets go right after the lift, without waiting out
    // the 1 s hold (both clocks are this host's wall clock).
    let lift_done_utime = bus
        .statuses()
        .find(|(i, _)| *i == lift_done)
        .map(|(_, s)| s.utime)
        .unwrap();
    let (_, release) = grippers
        .iter()
        .find(|(i, _)| *i > lift_done)
        .unwrap_or_else(|| panic!("the hand was not opened again after the lift: {grippers:?}"));
    let held_us = release.utime - lift_done_utime;
    assert!(
        (0..1_000_000).contains(&held_us),
        "the empty hand was opened {held_us} us after the lift, expected at once (no 1 s hold)"
    );
    // Then back home for the next pick, before the result.
    let result_at = bus
        .events
        .iter()
        .position(|e| matches!(e, Event::Result(_)))
        .unwrap();
    let (_, last_done) = bus
        .statuses()
        .filter(|(i, s)| *i < result_at && s.state == arm_status_t::STATE_DONE)
        .last()
        .expect("statuses before the result");
    assert!(
        max_diff(&last_done.positions, &home) < TOL,
        "the arm is home after the pick: {:?}",
        last_done.positions
    );

    let status = stack.stop("arm_driver");
    let log = stack.log("arm_driver");
    assert!(
        status.success() && log.contains("arm_driver: stopped"),
        "the C++ driver stops cleanly on SIGTERM ({status}):\n{log}"
    );
    assert!(!log.contains("rejected"), "{log}");
}

#[test]
fn a_trajectory_outside_the_limits_faults_the_cpp_driver_and_the_executive_reports_it() {
    isolated(
        "a_trajectory_outside_the_limits_faults_the_cpp_driver_and_the_executive_reports_it",
        fault_reported,
    );
}

fn fault_reported(driver: &Path) {
    let robot = Robot::load(ROBOT).unwrap();
    let home = robot.config().driver.home.clone();
    let mut stack = Stack::new();
    let mut bus = Bus::new(&robot, false);
    start_driver(&mut stack, driver, &robot);
    start_executive(&mut stack, &[]);
    bus.wait_log(
        &mut stack,
        "executive",
        EXECUTIVE_READY,
        Duration::from_secs(60),
    );

    // From home, the elbow past its upper limit at the second waypoint.
    let names = robot.joint_names();
    let elbow = names.iter().position(|n| n == "elbow").expect("an elbow");
    let (lower, upper) = (robot.lower_limits()[elbow], robot.upper_limits()[elbow]);
    let mut beyond = home.clone();
    beyond[elbow] = 2.3;
    assert!(beyond[elbow] > upper);
    let point = |t: f64, q: &[f64]| trajectory_point_t {
        time_from_start: t,
        num_joints: q.len() as i32,
        positions: q.to_vec(),
        velocities: vec![0.0; q.len()],
    };
    let bad = joint_trajectory_t {
        utime: now_utime(),
        plan_id: 9001,
        robot: ROBOT.into(),
        num_joints: names.len() as i32,
        joint_names: names.clone(),
        num_points: 2,
        points: vec![point(0.0, &home), point(2.0, &beyond)],
    };
    bus.lcm
        .publish(&robot.config().channels.joint_trajectory, &bad)
        .unwrap();
    let fault = bus.wait_for(
        &mut stack,
        Duration::from_secs(5),
        "FAULT status for the out-of-limits trajectory",
        |e| match e {
            Event::Status(s) if s.state == arm_status_t::STATE_FAULT => Some(s.clone()),
            _ => None,
        },
    );
    assert_eq!(fault.plan_id, 9001);
    assert!(
        max_diff(&fault.positions, &home) < TOL,
        "a rejected trajectory does not move the arm: {:?}",
        fault.positions
    );
    // "point 1: joint elbow position 2.3 outside its limits [L, U]", the
    // limits as the driver was given them (printed to 6 digits).
    let msg = &fault.fault_message;
    let limits = msg
        .strip_prefix("point 1: joint elbow position 2.3 outside its limits [")
        .and_then(|r| r.strip_suffix(']'))
        .unwrap_or_else(|| panic!("the fault names the point, joint, value and limits: {msg:?}"));
    let printed: Vec<f64> = limits
        .split(", ")
        .map(|x| x.parse().unwrap_or_else(|_| panic!("limits in {msg:?}")))
        .collect();
    assert_eq!(printed.len(), 2, "{msg:?}");
    assert!(
        (printed[0] - lower).abs() < 1e-4 && (printed[1] - upper).abs() < 1e-4,
        "the fault's limits {printed:?} are the robot file's [{lower}, {upper}]"
    );

    // A pick on the faulted arm: answered with the driver's reason at once.
    let request_id = 42;
    let sent = Instant::now();
    bus.lcm
        .publish(
            &StackChannels::default().pick_request,
            &pick_request(request_id),
        )
        .unwrap();
    let result = bus.wait_for(
        &mut stack,
        Duration::from_secs(30),
        "pick_result_t",
        |e| match e {
            Event::Result(r) if r.request_id == request_id => Some(r.clone()),
            _ => None,
        },
    );
    eprintln!(
        "pick result after {:.2} s: outcome {} ({})",
        sent.elapsed().as_secs_f64(),
        result.outcome,
        result.message
    );
    assert_eq!(
        result.outcome,
        pick_result_t::OUTCOME_FAULT,
        "expected the fault outcome, got: {}",
        result.message
    );
    assert_eq!(result.message, format!("the arm is faulted: {msg}"));
    // The executive tried no viewpoint on the faulted arm: it never moved.
    for (_, s) in bus.statuses() {
        assert!(
            max_diff(&s.positions, &home) < TOL,
            "the arm moved: {:?}",
            s.positions
        );
    }
    assert!(
        !bus.events.iter().any(|e| matches!(e, Event::Locate(_))),
        "no views were collected from a faulted arm"
    );
    // Nor did it send the arm home, which would have cleared the fault
    // without an operator: statuses after the result still say FAULT.
    let later = bus.wait_for(
        &mut stack,
        Duration::from_secs(5),
        "an arm_status_t after the result",
        |e| match e {
            Event::Status(s) => Some(s.clone()),
            _ => None,
        },
    );
    assert_eq!(
        later.state,
        arm_status_t::STATE_FAULT,
        "the executive cleared the driver's fault: {later:?}"
    );
    let trajectories = bus
        .events
        .iter()
        .filter(|e| matches!(e, Event::Trajectory(_)))
        .count();
    assert_eq!(
        trajectories, 1,
        "only the test's own bad trajectory went to the arm"
    );
}

#[test]
fn the_planner_killed_mid_request_is_named_in_the_pick_result_within_the_timeout() {
    isolated(
        "the_planner_killed_mid_request_is_named_in_the_pick_result_within_the_timeout",
        planner_killed,
    );
}

/// The executive's plan timeout in this test, seconds.
const PLAN_TIMEOUT_S: f64 = 4.0;

fn planner_killed(driver: &Path) {
    let robot = Robot::load(ROBOT).unwrap();
    let home = robot.config().driver.home.clone();
    let mut stack = Stack::new();
    // The test answers the locate request itself, once the planner is dead.
    let mut bus = Bus::new(&robot, false);
    start_driver(&mut stack, driver, &robot);
    let ready = stack.dir.path().join("planner.ready");
    stack.start(
        "planner",
        Path::new(STAIR),
        &[
            "node".into(),
            "planner".into(),
            "--lcm-url".into(),
            URL.into(),
            "--ready-file".into(),
            ready.display().to_string(),
        ],
    );
    let timeout = PLAN_TIMEOUT_S.to_string();
    start_executive(&mut stack, &["--plan-timeout", &timeout]);
    let mut camera = Camera::start(&bus, None);
    bus.wait_log(
        &mut stack,
        "executive",
        EXECUTIVE_READY,
        Duration::from_secs(60),
    );
    let deadline = Instant::now() + Duration::from_secs(30);
    while !ready.exists() {
        stack.check_alive();
        assert!(Instant::now() < deadline, "the planner did not get ready");
        bus.pump(Duration::from_millis(50));
    }

    let request_id = 43;
    bus.lcm
        .publish(
            &StackChannels::default().pick_request,
            &pick_request(request_id),
        )
        .unwrap();
    let locate = bus.wait_for(
        &mut stack,
        Duration::from_secs(120),
        "locate_request_t (the views taken)",
        |e| match e {
            Event::Locate(r) if r.request_id == request_id => Some(r.clone()),
            _ => None,
        },
    );
    let status = stack.kill("planner");
    assert!(!status.success(), "the planner was killed: {status}");
    let killed_at = Instant::now();
    bus.answer(&locate);
    let result = bus.wait_for(
        &mut stack,
        Duration::from_secs_f64(PLAN_TIMEOUT_S + 60.0),
        "pick_result_t",
        |e| match e {
            Event::Result(r) if r.request_id == request_id => Some(r.clone()),
            _ => None,
        },
    );
    let after = killed_at.elapsed().as_secs_f64();
    camera.finish();
    eprintln!(
        "pick result {after:.1} s after the planner was killed: outcome {} ({})",
        result.outcome, result.message
    );
    assert_eq!(
        result.outcome,
        pick_result_t::OUTCOME_TIMED_OUT,
        "expected the timeout outcome, got: {}",
        result.message
    );
    assert!(
        result.message.contains("planner") && result.message.contains("plan_result_t"),
        "the result names the planner and what it did not send: {}",
        result.message
    );
    // The grasp it was trying to plan is reported (the table's error column).
    assert!(
        max_diff(&result.grasp.position, &TARGET) < 1e-9,
        "the grasp being planned is the locator's point: {:?}",
        result.grasp.position
    );
    // The plan timeout, then the way home (a few seconds of arm motion),
    // not the 60 s the test would wait.
    assert!(
        after >= PLAN_TIMEOUT_S - 0.5,
        "answered {after:.1} s after the kill, before the plan timeout"
    );
    assert!(
        after < PLAN_TIMEOUT_S + 20.0,
        "answered {after:.1} s after the kill"
    );
    // The executive was not taken down with the planner, and left the arm
    // at rest, at home, unfaulted.
    stack.check_alive();
    let rest = bus.wait_for(
        &mut stack,
        Duration::from_secs(5),
        "an arm_status_t after the result",
        |e| match e {
            Event::Status(s) => Some(s.clone()),
            _ => None,
        },
    );
    assert_ne!(rest.state, arm_status_t::STATE_FAULT, "{rest:?}");
    assert!(
        max_diff(&rest.positions, &home) < 1e-6,
        "the arm went home: {:?}",
        rest.positions
    );
    assert!(
        !bus.events.iter().any(|e| matches!(e, Event::Plan(_))),
        "no plan came from the killed planner"
    );
}
