//! IK on 10,000 random reachable Barrett WAM poses (tolerance 1e-5, 5 ms
//! budget, seeded restarts): success rate and time per solve.
//! `cargo bench -p ompl-bridge --bench ik`; OMPL_BRIDGE_IK_POSES overrides the count,
//! OMPL_BRIDGE_IK_MAX_ITER the iterations per attempt.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Duration;

use ompl_bridge::IkOptions;

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let poses: usize = std::env::var("OMPL_BRIDGE_IK_POSES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let chain = common::wam();
    let mut opts = IkOptions::default();
    if let Some(n) = std::env::var("OMPL_BRIDGE_IK_MAX_ITER")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        opts.max_iterations = n;
    }
    // Warm caches and the allocator before timing.
    let _ = common::ik_run(&chain, 50, &opts, 12345);
    let run = common::ik_run(&chain, poses, &opts, 1);
    let mut times = run.times.clone();
    times.sort();
    let total: Duration = times.iter().sum();
    println!(
        "ik/wam: {} poses, tolerance {:e}, budget {:?}, {} LMA iterations per attempt, seed = zero configuration",
        poses, opts.tolerance, opts.time_budget, opts.max_iterations
    );
    println!(
        "ik/wam: success {:.2} % ({} of {}), mean restarts per success {:.2}, mean LMA iterations per success {:.1}",
        100.0 * run.success_rate(),
        run.solved,
        run.poses,
        run.restarts as f64 / run.solved.max(1) as f64,
        run.iterations as f64 / run.solved.max(1) as f64
    );
    println!(
        "ik/wam: time per solve mean {:.3} ms, median {:.3} ms, p90 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        total.as_secs_f64() * 1e3 / poses as f64,
        percentile(&times, 0.5).as_secs_f64() * 1e3,
        percentile(&times, 0.9).as_secs_f64() * 1e3,
        percentile(&times, 0.99).as_secs_f64() * 1e3,
        times.last().unwrap().as_secs_f64() * 1e3
    );
    // Baseline in the same run: one FK call, the unit an LMA iteration costs a few of.
    let q = [0.3, -0.4, 0.5, 1.0, -0.6, 0.7, -0.8];
    let n = 100_000;
    let t = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(chain.fk(std::hint::black_box(&q)).unwrap());
    }
    println!(
        "ik/wam: baseline FK through the bridge {:.3} us per call",
        t.elapsed().as_secs_f64() * 1e6 / n as f64
    );
}
