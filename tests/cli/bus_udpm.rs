//! Two processes over udpm in a private network namespace.

mod common;

#[test]
fn two_processes_exchange_200_vga_rgb_images_with_nothing_lost() {
    let dir = common::tempdir();
    // `bus check` isolates itself in a namespace of its own.
    let out = common::stair(
        &["bus", "check", "--count", "200", "--rate", "100"],
        dir.path(),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("sent 200 images of 640x480 RGB"),
        "{stdout}"
    );
    assert!(
        stdout.contains("received 200, lost 0, corrupt 0, undecodable 0"),
        "{stdout}"
    );
}

#[test]
fn the_receiver_refuses_udpm_outside_a_private_namespace() {
    let dir = common::tempdir();
    let out = std::process::Command::new(common::STAIR)
        .args(["bus", "receive", "--url", common::URL, "--count", "1"])
        .env_remove("STAIR_IN_NETNS")
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("outside a private network namespace"),
        "{stderr}"
    );
}
