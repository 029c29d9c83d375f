//! `stair launch FILE`: starts the processes a launch file lists (each a
//! `stair` subcommand), prefixes their output with their names, restarts
//! those marked `restart = true` when they die, and stops them all cleanly
//! on Ctrl-C. `stair demo` uses the same supervisor.
//!
//! Launch file (TOML):
//! ```toml
//! lcm_url = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=2097152"  # optional
//! [[process]]
//! name = "detector"
//! args = ["node", "detector", "--image-channel", "STAIR1_WRIST_IMAGE", "--candidates-channel", "GRASP_CANDIDATES"]
//! restart = true
//! ```

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use serde::Deserialize;

use crate::netns;

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ProcessSpec {
    pub name: String,
    /// Arguments of the `stair` binary (a subcommand and its options).
    pub args: Vec<String>,
    /// Start it again when it exits.
    #[serde(default)]
    pub restart: bool,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    /// LCM URL for every process (LCM_DEFAULT_URL); default: the stack's.
    #[serde(default)]
    pub lcm_url: Option<String>,
    #[serde(rename = "process")]
    pub processes: Vec<ProcessSpec>,
}

impl LaunchFile {
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the launch file {}", path.display()))?;
        let file: LaunchFile = toml::from_str(&text)
            .with_context(|| format!("{}: not a valid launch file", path.display()))?;
        if file.processes.is_empty() {
            bail!("{}: no [[process]] to start", path.display());
        }
        let mut names = std::collections::HashSet::new();
        for p in &file.processes {
            if p.args.is_empty() {
                bail!(
                    "{}: process {:?} has no args (expected a stair subcommand)",
                    path.display(),
                    p.name
                );
            }
            if !names.insert(p.name.clone()) {
                bail!("{}: two processes are named {:?}", path.display(), p.name);
            }
        }
        Ok(file)
    }
}

/// Set by SIGINT/SIGTERM.
static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Routes Ctrl-C and SIGTERM to a flag instead of killing this process, so
/// that children are stopped first.
pub fn stop_flag() -> &'static AtomicBool {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    &STOP
}

struct Running {
    spec: ProcessSpec,
    child: Child,
    restarts: u32,
}

/// Children started from specs; stopped (SIGTERM, then SIGKILL) on drop.
pub struct Supervisor {
    exe: PathBuf,
    env: Vec<(String, String)>,
    running: Vec<Running>,
}

fn pipe_with_prefix(name: &str, stream: impl std::io::Read + Send + 'static) {
    let prefix = format!("[{name}] ");
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            eprintln!("{prefix}{line}");
        }
    });
}

impl Supervisor {
    pub fn new(env: Vec<(String, String)>) -> Result<Self> {
        Ok(Self {
            exe: std::env::current_exe().context("locating the stair executable")?,
            env,
            running: Vec::new(),
        })
    }

    fn spawn(&self, spec: &ProcessSpec) -> Result<Child> {
        let mut cmd = Command::new(&self.exe);
        cmd.args(&spec.args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        for (k, v) in &self.env {
            cmd.env(k, v);
        }
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting process {:?}", spec.name))?;
        pipe_with_prefix(&spec.name, child.stdout.take().expect("piped"));
        pipe_with_prefix(&spec.name, child.stderr.take().expect("piped"));
        tracing::info!(
            "launch: started {} (pid {}): stair {}",
            spec.name,
            child.id(),
            spec.args.join(" ")
        );
        Ok(child)
    }

    pub fn start(&mut self, spec: ProcessSpec) -> Result<()> {
        let child = self.spawn(&spec)?;
        self.running.push(Running {
            spec,
            child,
            restarts: 0,
        });
        Ok(())
    }

    /// Checks the children: restarts those configured to restart, and
    /// returns the ones that exited and stay down.
    pub fn poll(&mut self) -> Result<Vec<(String, ExitStatus)>> {
        let mut down = Vec::new();
        let mut i = 0;
        while i < self.running.len() {
            if let Some(status) = self.running[i].child.try_wait()? {
                let name = self.running[i].spec.name.clone();
                if self.running[i].spec.restart {
                    tracing::warn!("launch: {name} exited ({status}); restarting");
                    let child = self.spawn(&self.running[i].spec.clone())?;
                    self.running[i].child = child;
                    self.running[i].restarts += 1;
                } else {
                    self.running.remove(i);
                    down.push((name, status));
                    continue;
                }
            }
            i += 1;
        }
        Ok(down)
    }

    /// Stops one process by name (SIGTERM, then SIGKILL after a grace).
    pub fn stop(&mut self, name: &str) {
        if let Some(pos) = self.running.iter().position(|r| r.spec.name == name) {
            let mut r = self.running.remove(pos);
            terminate(&mut r.child, &r.spec.name);
        }
    }

    pub fn stop_all(&mut self) {
        // Everyone gets the signal first, then the grace period runs once.
        for r in &self.running {
            // SAFETY: kill(2) on our own child's pid.
            unsafe {
                libc::kill(r.child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
        let deadline = Instant::now() + Duration::from_secs(3);
        for mut r in std::mem::take(&mut self.running) {
            loop {
                match r.child.try_wait() {
                    Ok(Some(_)) => break,
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(20))
                    }
                    _ => {
                        let _ = r.child.kill();
                        let _ = r.child.wait();
                        break;
                    }
                }
            }
            tracing::info!("launch: stopped {}", r.spec.name);
        }
    }
}

fn terminate(child: &mut Child, name: &str) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let deadline = Instant::now() + Duration::from_secs(3);
    while Instant::now() < deadline {
        if let Ok(Some(_)) = child.try_wait() {
            tracing::info!("launch: stopped {name}");
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    tracing::warn!("launch: killed {name} (did not stop within 3 s)");
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        self.stop_all();
    }
}

pub use crate::netns::in_netns;

/// Re-runs this command in a private namespace when `url` is udpm and we
/// are not in one yet; returns Ok(true) when it did (and the child ran).
pub fn reexec_isolated_if_needed(url: &str, subcommand_args: &[String]) -> Result<bool> {
    if !url.starts_with("udpm://") || netns::in_netns() {
        return Ok(false);
    }
    let exe = std::env::current_exe().context("locating the stair executable")?;
    let mut argv = vec![exe.display().to_string()];
    argv.extend(subcommand_args.iter().cloned());
    let status = netns::isolated_command(&argv)
        .status()
        .context("starting `unshare --net` (needs root, util-linux and iproute2)")?;
    if !status.success() {
        bail!("the isolated run failed ({status})");
    }
    Ok(true)
}

#[derive(clap::Args)]
pub struct LaunchArgs {
    /// The launch file (e.g. config/stair1-sim.toml).
    file: PathBuf,
}

pub fn run(args: &LaunchArgs) -> Result<()> {
    let file = LaunchFile::load(&args.file)?;
    let url = file
        .lcm_url
        .clone()
        .unwrap_or_else(|| lcm::DEFAULT_URL.to_string());
    let own_args = vec!["launch".to_string(), args.file.display().to_string()];
    if reexec_isolated_if_needed(&url, &own_args)? {
        return Ok(());
    }
    let stop = stop_flag();
    let mut sup = Supervisor::new(vec![("LCM_DEFAULT_URL".into(), url)])?;
    for p in file.processes {
        sup.start(p)?;
    }
    while !stop.load(Ordering::Relaxed) {
        for (name, status) in sup.poll()? {
            tracing::warn!("launch: {name} exited ({status}) and is not restarted");
        }
        if sup.running.is_empty() {
            tracing::info!("launch: every process has exited");
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    tracing::info!("launch: stopping");
    sup.stop_all();
    Ok(())
}
