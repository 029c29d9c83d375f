//! `stair launch`: children's output is prefixed with their names, a
//! process marked `restart` comes back when it exits, bad files are refused,
//! and SIGINT stops everything cleanly.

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
