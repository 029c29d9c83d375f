//! Private network namespaces for anything that opens LCM's `udpm://`.
//!
//! Multicast must never go out on the machine's own network, and two test
//! runs must not hear each other, so each run gets a namespace of its own with
//! only `lo`, multicast enabled on it and 224.0.0.0/4 routed to it. This uses
//! util-linux's `unshare` and iproute2's `ip`, and needs root.

use anyhow::{bail, Context, Result};
use std::os::unix::process::CommandExt;
use std::process::Command;

/// Set in the environment of processes already inside such a namespace.
pub const IN_NETNS_ENV: &str = "STAIR_IN_NETNS";

/// Whether this process runs inside a namespace made by [`isolated_command`].
pub fn in_netns() -> bool {
    std::env::var(IN_NETNS_ENV).is_ok_and(|v| v == "1")
}

const SETUP: &str = "set -e
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo
exec \"$@\"";

/// A command that runs `argv` inside a fresh private network namespace.
pub fn isolated_command(argv: &[String]) -> Command {
    let mut cmd = Command::new("unshare");
    cmd.arg("--net")
        .arg("--")
        .arg("bash")
        .arg("-c")
        .arg(SETUP)
        .arg("stair-netns")
        .args(argv)
        .env(IN_NETNS_ENV, "1");
    cmd
}

/// Replace this process with `argv` running in a private network namespace.
pub fn exec_isolated(argv: &[String]) -> Result<()> {
    if argv.is_empty() {
        bail!("stair netns: no command given");
    }
    check_tools()?;
    let err = isolated_command(argv).exec();
    Err(err).context("starting `unshare --net` (util-linux)")
}

fn check_tools() -> Result<()> {
    for tool in ["unshare", "ip"] {
        let found = std::env::var_os("PATH")
            .map(|p| std::env::split_paths(&p).any(|d| d.join(tool).is_file()))
            .unwrap_or(false);
        if !found {
            bail!("`{tool}` is not on PATH: install util-linux and iproute2 (apt-get install util-linux iproute2)");
        }
    }
    Ok(())
}
