//! Running the stack's processes from a test: each `stair` process logs to
//! a file of its own (printed when the test fails) and is killed with its
//! process group when the test ends, whichever way it ends.

use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use super::STAIR;

/// A child killed with its process group when dropped.
pub struct Killed(pub Option<Child>);

impl Drop for Killed {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            // SAFETY: kill(2) on our own child's process group.
            unsafe { libc::kill(-(c.id() as i32), libc::SIGKILL) };
            let _ = c.wait();
        }
    }
}

/// Re-runs the test `case` of this test binary under `stair netns` (a
/// private network namespace) with `case_env` set, and asserts it passed
/// within `limit`. The caller runs the real test when `case_env` is set.
pub fn rerun_in_netns(case: &str, case_env: &str, limit: Duration) {
    let dir = tempfile::tempdir().unwrap();
    let (out, err) = (dir.path().join("stdout"), dir.path().join("stderr"));
    let mut child = Killed(Some(
        Command::new(STAIR)
            .args(["netns", "--"])
            .arg(std::env::current_exe().unwrap())
            .args([case, "--exact", "--nocapture", "--test-threads=1"])
            .env(case_env, "1")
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
        if started.elapsed() > limit {
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    drop(child);
    let stdout = std::fs::read_to_string(&out).unwrap_or_default();
    let stderr = std::fs::read_to_string(&err).unwrap_or_default();
    eprintln!("--- in the namespace, stdout\n{stdout}\n--- stderr\n{stderr}");
    let status =
        status.unwrap_or_else(|| panic!("not finished within {} s (killed)", limit.as_secs()));
    assert!(status.success(), "failed in its namespace ({status})");
    assert!(stdout.contains("test result: ok. 1 passed"), "{stdout}");
}

/// The processes, each logging to a file.
pub struct Procs {
    pub dir: tempfile::TempDir,
    pub url: String,
    pub running: Vec<(&'static str, Killed)>,
}

impl Procs {
    pub fn new(url: &str) -> Procs {
        Procs {
            dir: tempfile::tempdir().unwrap(),
            url: url.to_string(),
            running: Vec::new(),
        }
    }

    pub fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.path().join(format!("{name}.log"))).unwrap_or_default()
    }

    /// Where a node started with `--ready-file` announces it is serving.
    pub fn ready_file(&self, name: &str) -> PathBuf {
        self.dir.path().join(format!("{name}.ready"))
    }

    /// `stair ARGS` in this namespace, or in the one of process `netns_of`.
    pub fn start(&mut self, name: &'static str, netns_of: Option<u32>, args: &[&str]) {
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
            .env("LCM_DEFAULT_URL", &self.url)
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

    /// Fails the test, with the process's log, if one has exited.
    pub fn check_alive(&mut self) {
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

/// Polls `done` until it holds, failing the test if `limit` passes first or
/// a process exits.
pub fn wait_until(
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

/// The shipped default model.
pub fn model_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/models/default.json")
}

/// Runs `stair demo --hold HOLD --model <shipped> --out OUT ARGS...` with
/// `out` as its working directory, keeps its logs in `out/demo.log` for
/// whoever reads a failure, asserts it succeeded, and returns its standard
/// output and its `report.json`.
pub fn demo(out: &Path, hold: &str, args: &[&str]) -> (String, serde_json::Value) {
    let model = model_path();
    let mut all = vec![
        "demo",
        "--hold",
        hold,
        "--model",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let run = super::stair(&all, out);
    let stdout = String::from_utf8_lossy(&run.stdout).to_string();
    std::fs::write(out.join("demo.log"), &run.stderr).expect("writing demo.log");
    assert!(
        run.status.success(),
        "stair {all:?} failed ({}):\n{stdout}\n(logs in {})",
        run.status,
        out.join("demo.log").display()
    );
    let report = std::fs::read(out.join("report.json")).expect("report.json written");
    (
        stdout,
        serde_json::from_slice(&report).expect("report.json is JSON"),
    )
}

/// Whether the simulator's clock runs on its own or waits for the executive.
#[derive(Clone, Copy, Debug)]
pub enum SimClock {
    FreeRunning,
    Lockstep,
}

/// Starts the STAIR 1 pick stack on `procs.url`: the simulator (a mug,
/// seed 0) and the detector in the namespace of process `robot_side` (this
/// one if `None`), the locator, the planner and the executive here, and
/// waits until the nodes are serving. The detector publishes candidates on
/// `candidates`. With [`SimClock::Lockstep`] the executive drives the
/// simulator's clock, as in `stair demo`.
pub fn start_stair1_stack(
    procs: &mut Procs,
    robot_side: Option<u32>,
    candidates: &str,
    clock: SimClock,
) {
    let lockstep: &[&str] = match clock {
        SimClock::FreeRunning => &[],
        SimClock::Lockstep => &["--lockstep"],
    };
    let robot = kinematics::Robot::load("stair1").unwrap();
    let cam = robot.config().cameras[0].clone();
    let url = procs.url.clone();
    let (detector_ready, locator_ready, planner_ready) = (
        procs.ready_file("detector"),
        procs.ready_file("locator"),
        procs.ready_file("planner"),
    );
    let model = model_path();
    let xy = sim::world::default_object_xy(&robot);
    let look_at = format!("{},{},{}", xy[0], xy[1], robot.config().table.top_z + 0.03);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    procs.start(
        "sim",
        robot_side,
        &[
            "sim",
            "--robot",
            "stair1",
            "--object",
            "mug",
            "--seed",
            "0",
            "--camera",
            &cam.name,
            "--lcm-url",
            &url,
        ]
        .iter()
        .chain(lockstep)
        .copied()
        .collect::<Vec<_>>(),
    );
    procs.start(
        "detector",
        robot_side,
        &[
            "node",
            "detector",
            "--model",
            &s(&model),
            "--image-channel",
            &cam.channel,
            "--candidates-channel",
            candidates,
            "--lcm-url",
            &url,
            "--ready-file",
            &s(&detector_ready),
        ],
    );
    procs.start(
        "locator",
        None,
        &[
            "node",
            "locator",
            "--candidates-channel",
            candidates,
            "--lcm-url",
            &url,
            "--ready-file",
            &s(&locator_ready),
        ],
    );
    procs.start(
        "planner",
        None,
        &[
            "node",
            "planner",
            "--lcm-url",
            &url,
            "--ready-file",
            &s(&planner_ready),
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
            &url,
            "--look-at",
            &look_at,
            "--hold",
            "1",
            "--retries",
            "0",
        ]
        .iter()
        .chain(lockstep)
        .copied()
        .collect::<Vec<_>>(),
    );
    for f in [&detector_ready, &locator_ready, &planner_ready] {
        wait_until(
            procs,
            &format!("{}", f.display()),
            Duration::from_secs(60),
            |_| f.exists(),
        );
    }
    wait_until(
        procs,
        "the executive serving",
        Duration::from_secs(60),
        |p| p.log("executive").contains("serving pick requests"),
    );
}

/// A pick request for `robot`, stamped now.
pub fn pick_request(request_id: i64, robot: &str) -> lcmtypes::stair::pick_request_t {
    lcmtypes::stair::pick_request_t {
        utime: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_micros() as i64,
        request_id,
        robot: robot.into(),
        object_class: String::new(),
    }
}
