//! Issue 4's planner figures: collision checks of the WAM against a
//! dishwasher-like rack, and PRM queries with a reused roadmap in clutter.
//! `cargo bench -p planner`; criterion prints the medians.

use std::hint::black_box;
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use kinematics::Robot;
use nalgebra::Point3;
use planner::{scenes, Planner, PlannerOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn collision_checks(c: &mut Criterion) {
    let robot = Robot::load("stair2").unwrap();
    let world = scenes::rack_world(&robot, 0.005);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let qs: Vec<Vec<f64>> = (0..1024)
        .map(|_| {
            robot
                .config()
                .joints
                .iter()
                .map(|j| rng.gen_range(j.lower..=j.upper))
                .collect()
        })
        .collect();
    let free = qs.iter().filter(|q| world.is_free(&robot, q, 0.1)).count();
    println!(
        "rack scene: {} obstacles, {free} of {} random WAM configurations free",
        world.obstacles().len(),
        qs.len()
    );
    let mut k = 0;
    c.bench_function("collision check: WAM vs rack (one configuration)", |b| {
        b.iter(|| {
            k = (k + 1) % qs.len();
            black_box(world.is_free(&robot, &qs[k], 0.1))
        })
    });
}

fn prm_queries(c: &mut Criterion) {
    let robot = Arc::new(Robot::load("stair2").unwrap());
    let home = robot.config().driver.home.clone();
    let (x0, y0) = scenes::work_centre(&robot);
    let goals = [
        Point3::new(x0, y0 + 0.05, 0.12),
        Point3::new(x0 - 0.08, y0, 0.12),
        Point3::new(x0 + 0.05, y0 - 0.04, 0.14),
    ];
    let fresh = || {
        let world = scenes::rack_world(&robot, 0.005);
        Planner::new(robot.clone(), world, PlannerOptions::default()).unwrap()
    };
    // First query on a new planner: roadmap construction included.
    let mut firsts = Vec::new();
    for _ in 0..5 {
        let mut p = fresh();
        let t = Instant::now();
        p.plan_pick(&home, &goals[0], 0.0).unwrap();
        firsts.push(t.elapsed());
    }
    firsts.sort();
    println!(
        "first pick plan incl. roadmap: median {:.1} ms",
        firsts[2].as_secs_f64() * 1e3
    );
    let mut p = fresh();
    p.plan_pick(&home, &goals[0], 0.0).unwrap();
    let mut k = 0;
    let mut group = c.benchmark_group("planner");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(10));
    group.bench_function("pick plan, reused roadmap (rack)", |b| {
        b.iter(|| {
            k = (k + 1) % goals.len();
            black_box(p.plan_pick(&home, &goals[k], 0.0).unwrap())
        })
    });
    group.finish();
}

criterion_group!(benches, collision_checks, prm_queries);
criterion_main!(benches);
