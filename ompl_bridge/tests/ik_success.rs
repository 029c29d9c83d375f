//! The IK benchmark's smaller sibling: success rate on 200 random reachable
//! WAM poses (not timing; the benchmark reports times).

mod common;

use std::time::Duration;

use ompl_bridge::IkOptions;

#[test]
fn ik_success_rate_on_200_random_wam_poses() {
    let chain = common::wam();
    // A generous budget so that a loaded test machine does not decide the
    // outcome; the benchmark uses the default 5 ms.
    let opts = IkOptions {
        time_budget: Duration::from_millis(50),
        ..IkOptions::default()
    };
    let run = common::ik_run(&chain, 200, &opts, 99);
    assert!(
        run.success_rate() >= 0.99,
        "success {:.1} % ({} of {})",
        100.0 * run.success_rate(),
        run.solved,
        run.poses
    );
}
