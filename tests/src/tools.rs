//! External tools the interop tests need. A missing tool is an error that
//! says what to install: these tests never pass by skipping.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The Debian packages with `lcm-gen`, liblcm's headers and the JDK.
pub const INSTALL_HINT: &str = "apt-get install liblcm-bin liblcm-dev openjdk-17-jdk-headless";

/// Where Debian's liblcm-java puts the LCM jar.
pub const LCM_JAR: &str = "/usr/share/java/lcm.jar";

fn missing(tool: &str, why: &str) -> String {
    let extra = if tool == "gcc" { " gcc" } else { "" };
    format!("the interop tests need `{tool}`, which {why}; install it with: {INSTALL_HINT}{extra}")
}

/// `parent/name`, emptied and created: the build directory of a test binary
/// that builds its helper programs once and keeps them in a `static`. A
/// `TempDir` there is never dropped (statics are not), so every run used to
/// leave its build in /tmp; under the target directory there is one copy per
/// test binary, replaced by its next run.
pub fn fresh_dir(parent: &Path, name: &str) -> Result<PathBuf, String> {
    let dir = parent.join(name);
    match std::fs::remove_dir_all(&dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(format!("emptying {}: {e}", dir.display())),
    }
    std::fs::create_dir_all(&dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    Ok(dir)
}

/// Check that `tool` runs (`tool args...` exits successfully).
pub fn require(tool: &str, args: &[&str]) -> Result<(), String> {
    match Command::new(tool).args(args).output() {
        Ok(out) if out.status.success() => Ok(()),
        Ok(out) => Err(missing(
            tool,
            &format!(
                "failed to run (`{tool} {}`: {}; {})",
                args.join(" "),
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(missing(tool, "is not on PATH")),
        Err(e) => Err(missing(tool, &format!("could not be started ({e})"))),
    }
}

/// The compiler and linker flags for liblcm from `pkg-config --cflags --libs lcm`.
pub fn lcm_c_flags() -> Result<Vec<String>, String> {
    require("pkg-config", &["--version"])?;
    let out = Command::new("pkg-config")
        .args(["--cflags", "--libs", "lcm"])
        .output()
        .map_err(|e| missing("pkg-config", &format!("could not be started ({e})")))?;
    if !out.status.success() {
        return Err(missing(
            "liblcm (pkg-config lcm)",
            &format!(
                "pkg-config does not know: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .map(str::to_string)
        .collect())
}

/// The LCM jar, checked to exist.
pub fn lcm_jar() -> Result<PathBuf, String> {
    let jar = PathBuf::from(LCM_JAR);
    if jar.is_file() {
        Ok(jar)
    } else {
        Err(missing(LCM_JAR, "does not exist"))
    }
}

/// Run `cmd`; an error (with the command line, status and output) unless it succeeds.
pub fn run(cmd: &mut Command) -> Result<Output, String> {
    let line = format!("{cmd:?}");
    let out = cmd.output().map_err(|e| format!("running {line}: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{line} failed ({}):\n--- stderr\n{}\n--- stdout\n{}",
            out.status,
            truncate(&String::from_utf8_lossy(&out.stderr), 8000),
            truncate(&String::from_utf8_lossy(&out.stdout), 2000)
        ));
    }
    Ok(out)
}

fn truncate(s: &str, n: usize) -> &str {
    match s.char_indices().nth(n) {
        Some((i, _)) => &s[..i],
        None => s,
    }
}

/// Run Debian's `lcm-gen` with `args` on `files`.
pub fn lcm_gen(args: &[&str], files: &[PathBuf]) -> Result<(), String> {
    require("lcm-gen", &["--version"])?;
    run(Command::new("lcm-gen").args(args).args(files)).map(|_| ())
}

/// Files in `dir` whose name ends with `suffix`, sorted.
pub fn files_with_suffix(dir: &Path, suffix: &str) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).map_err(|e| format!("reading {}: {e}", d.display()))? {
            let path = entry
                .map_err(|e| format!("reading {}: {e}", d.display()))?
                .path();
            if path.is_dir() {
                stack.push(path);
            } else if path.to_string_lossy().ends_with(suffix) {
                out.push(path);
            }
        }
    }
    out.sort();
    Ok(out)
}
