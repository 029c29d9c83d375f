//! PRM in a cluttered 7-D joint space (WAM limits, forbidden balls): the first
//! query including roadmap construction, then queries on the reused roadmap.
//! `cargo bench -p ompl-bridge --bench prm`.

#[path = "../tests/common/mod.rs"]
mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use ompl_bridge::{JointLimits, Prm, PrmOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// Sized so that about half of the joint box is forbidden.
const BALLS: usize = 80;
const R_MIN: f64 = 1.8;
const R_MAX: f64 = 2.6;

struct Balls {
    centres: Vec<[f64; 7]>,
    radii: Vec<f64>,
}

impl Balls {
    fn free(&self, q: &[f64]) -> bool {
        self.centres.iter().zip(&self.radii).all(|(c, r)| {
            let d2: f64 = c.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum();
            d2 > r * r
        })
    }
}

fn sample(rng: &mut ChaCha8Rng, limits: &[JointLimits]) -> [f64; 7] {
    let mut q = [0.0; 7];
    for (v, l) in q.iter_mut().zip(limits) {
        *v = rng.gen_range(l.lower..=l.upper);
    }
    q
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn stats(label: &str, mut t: Vec<Duration>) {
    t.sort();
    let at = |p: f64| ms(t[((t.len() - 1) as f64 * p).round() as usize]);
    println!(
        "{label}: {} queries, median {:.2} ms, p90 {:.2} ms, max {:.2} ms",
        t.len(),
        at(0.5),
        at(0.9),
        at(1.0)
    );
}

fn main() {
    let limits = common::wam_limits();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let balls = Balls {
        centres: (0..BALLS).map(|_| sample(&mut rng, &limits)).collect(),
        radii: (0..BALLS).map(|_| rng.gen_range(R_MIN..R_MAX)).collect(),
    };
    let balls = Arc::new(balls);
    let free_fraction = {
        let n = 20_000;
        (0..n)
            .filter(|_| balls.free(&sample(&mut rng, &limits)))
            .count() as f64
            / n as f64
    };
    let queries: Vec<([f64; 7], [f64; 7])> = (0..51)
        .map(|_| loop {
            let (a, b) = (sample(&mut rng, &limits), sample(&mut rng, &limits));
            if balls.free(&a) && balls.free(&b) {
                break (a, b);
            }
        })
        .collect();
    // How often the straight segment is not free (the planner has work to do).
    let blocked = queries
        .iter()
        .filter(|(a, b)| {
            (0..=200).any(|k| {
                let t = k as f64 / 200.0;
                let q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect();
                !balls.free(&q)
            })
        })
        .count() as f64
        / queries.len() as f64;
    println!(
        "prm/7d: {BALLS} forbidden balls (radius {R_MIN}-{R_MAX} rad) in the WAM's joint box, free fraction {:.1} %, {:.0} % of start-goal segments blocked",
        100.0 * free_fraction,
        100.0 * blocked
    );

    for lazy in [false, true] {
        let name = if lazy { "lazyprm" } else { "prm" };
        let opts = PrmOptions {
            lazy,
            rng_seed: 5,
            ..PrmOptions::default()
        };
        let b = balls.clone();
        let limit = Duration::from_secs(10);
        let t = Instant::now();
        let mut prm = Prm::new(&limits, move |q| b.free(q), &opts).unwrap();
        let (s, g) = queries[0];
        let first = prm.solve(&s, &g, limit);
        let first_time = t.elapsed();
        println!(
            "{name}/7d: first query incl. planner construction and roadmap {:.2} ms ({}; {} milestones)",
            ms(first_time),
            if first.is_ok() { "solved" } else { "FAILED" },
            prm.milestone_count()
        );
        let mut times = Vec::new();
        let mut failures = 0;
        let mut waypoints = 0;
        for (s, g) in &queries[1..] {
            let t = Instant::now();
            let r = prm.solve(s, g, limit);
            times.push(t.elapsed());
            match r {
                Ok(p) => waypoints += p.waypoints.len(),
                Err(_) => failures += 1,
            }
        }
        stats(&format!("{name}/7d reused roadmap"), times);
        println!(
            "{name}/7d: {failures} failed, {:.1} waypoints per path after simplification, roadmap {} milestones / {} edges, {} validity calls",
            waypoints as f64 / (queries.len() - 1 - failures) as f64,
            prm.milestone_count(),
            prm.edge_count(),
            prm.validity_calls()
        );
    }

    // A roadmap grown ahead of time (e.g. while the robot looks at the scene).
    let b = balls.clone();
    let mut prm = Prm::new(&limits, move |q| b.free(q), &PrmOptions::default()).unwrap();
    let t = Instant::now();
    let added = prm.grow(1000, Duration::from_secs(30)).unwrap();
    println!("prm/7d: grow({added}) {:.1} ms", ms(t.elapsed()));
    let times: Vec<Duration> = queries
        .iter()
        .map(|(s, g)| {
            let t = Instant::now();
            let _ = prm.solve(s, g, Duration::from_secs(10));
            t.elapsed()
        })
        .collect();
    stats("prm/7d after grow(1000)", times);
}
