//! Helpers for tests that run the `stair` binary and Debian's LCM tools as
//! separate processes. Anything using udpm runs inside a private network
//! namespace created for that one test (`stair netns`).

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const STAIR: &str = env!("CARGO_BIN_EXE_stair");

/// A udpm URL private to the test's namespace (nothing else can be in it).
pub const URL: &str = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=2097152";

/// Run a bash script inside a fresh private network namespace; `$STAIR` is
/// the stair binary and `$URL` the bus URL.
pub fn in_netns(script: &str, dir: &Path) -> Output {
    let out = Command::new(STAIR)
        .args(["netns", "--", "bash", "-euo", "pipefail", "-c", script])
        .env("STAIR", STAIR)
        .env("URL", URL)
        .env("LCM_DEFAULT_URL", URL)
        .env("STAIR_CACHE_DIR", dir.join("cache"))
        .current_dir(dir)
        .output()
        .expect("running stair netns");
    if !out.status.success() {
        panic!(
            "script failed ({}):\n{script}\n--- stdout\n{}\n--- stderr\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    out
}

/// Run `stair ARGS` (no network) in `dir`.
pub fn stair(args: &[&str], dir: &Path) -> Output {
    Command::new(STAIR)
        .args(args)
        .env("STAIR_CACHE_DIR", dir.join("cache"))
        .current_dir(dir)
        .output()
        .expect("running stair")
}

pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("creating a temporary directory")
}

pub fn json_lines(bytes: &[u8]) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(bytes)
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

pub fn path_str(p: &Path) -> String {
    p.to_str().expect("UTF-8 temp path").to_string()
}

pub fn file(dir: &Path, name: &str) -> PathBuf {
    dir.join(name)
}
pub mod stack;
