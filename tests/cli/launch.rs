//! `stair launch`: children's output is prefixed with their names, a
//! process marked `restart` comes back when it exits, bad files are refused,
//! and SIGINT stops everything cleanly; the simulator, which the launcher
//! stops with SIGTERM, ends its run cleanly on it.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn stair() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stair"))
}

fn write(dir: &std::path::Path, text: &str) -> std::path::PathBuf {
    let p = dir.join("launch.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn output_is_prefixed_and_the_launcher_ends_when_everything_has_exited() {
    let dir = tempfile::tempdir().unwrap();
    // memq: no network at all, so no namespace is needed.
    let file = write(
        dir.path(),
        "lcm_url = \"memq://\"\n[[process]]\nname = \"first\"\nargs = [\"--version\"]\n[[process]]\nname = \"second\"\nargs = [\"--version\"]\n",
    );
    let out = stair().arg("launch").arg(&file).output().unwrap();
    assert!(out.status.success(), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("[first] stair "), "{err}");
    assert!(err.contains("[second] stair "), "{err}");
}

#[test]
fn a_restarting_process_comes_back_and_sigint_stops_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(
        dir.path(),
        "lcm_url = \"memq://\"\n[[process]]\nname = \"flaky\"\nargs = [\"--version\"]\nrestart = true\n",
    );
    let mut child = stair()
        .arg("launch")
        .arg(&file)
        .env("RUST_LOG", "info")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: signalling our own child.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "stair launch did not stop on SIGINT"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "{status}");
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(
        err.matches("[flaky] stair ").count() >= 2,
        "restarted at least once: {err}"
    );
}

#[test]
fn bad_launch_files_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "[[process]]\nname = \"x\"\nargs = []\n");
    let out = stair().arg("launch").arg(&file).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("has no args"), "{err}");
    let file = write(dir.path(), "[[process]]\nnam = \"x\"\n");
    let out = stair().arg("launch").arg(&file).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a valid launch file"));
    let out = stair()
        .arg("launch")
        .arg(dir.path().join("missing.toml"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("reading the launch file"));
}

#[test]
fn the_shipped_launch_file_parses() {
    // Only parsing: its processes need udpm and a namespace.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/stair1-sim.toml"
    ))
    .unwrap();
    let value: toml::Value = toml::from_str(&text).unwrap();
    let names: Vec<&str> = value["process"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["sim", "detector", "locator", "planner", "executive"]
    );
}

#[test]
fn sigterm_ends_the_simulator_with_its_run_summary() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("sim.log");
    // memq: no network at all, so no namespace is needed.
    let mut child = stair()
        .args([
            "sim",
            "--robot",
            "stair1",
            "--object",
            "eraser",
            "--lcm-url",
            "memq://",
        ])
        .env("STAIR_LOG", "info")
        .env("STAIR_CACHE_DIR", dir.path().join("cache"))
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let read = || std::fs::read_to_string(&log).unwrap_or_default();
    let deadline = Instant::now() + Duration::from_secs(120);
    while !read().contains("simulator ready") {
        assert!(
            child.try_wait().unwrap().is_none(),
            "sim exited:\n{}",
            read()
        );
        assert!(Instant::now() < deadline, "sim not ready:\n{}", read());
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(2));
    // SAFETY: signalling our own child.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "stair sim did not stop on SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let err = read();
    assert!(status.success(), "{status}:\n{err}");
    // The summary of a run that had been stepping.
    let summary = err
        .lines()
        .find(|l| l.starts_with("simulated "))
        .unwrap_or_else(|| panic!("no run summary:\n{err}"));
    let sim_time: f64 = summary["simulated ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(sim_time > 0.0, "{summary}");
}
