//! Issue 4's planner figures: collision checks of the WAM against a
//! dishwasher-like rack, the PRM query alone (the planner's `transit`) in
//! the cluttered scenes, first with roadmap construction and then on the
//! reused roadmap, against the same queries on the plain table, and whole
//! pick plans. `cargo bench -p planner`; criterion prints its estimates, the
//! bench prints medians of the individual calls and their ratios.

use std::hint::black_box;
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use kinematics::Robot;
use nalgebra::Point3;
use planner::{scenes, Planner, PlannerOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn median(mut t: Vec<Duration>) -> Duration {
    assert!(!t.is_empty(), "no timings recorded");
    t.sort();
    t[t.len() / 2]
}

fn p90(mut t: Vec<Duration>) -> Duration {
    t.sort();
    t[(t.len() - 1) * 9 / 10]
}

/// Medians per collision check (criterion's samples, divided by their
/// iterations): of random in-limit configurations and of free ones only.
struct CheckCost {
    random: Duration,
    free: Duration,
}

fn collision_checks(c: &mut Criterion) -> CheckCost {
    let robot = Robot::load("stair2").unwrap();
    let world = scenes::rack_world(&robot, PlannerOptions::default().margin);
    let opening = robot.config().gripper.max_opening;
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
    let free: Vec<Vec<f64>> = qs
        .iter()
        .filter(|q| world.is_free(&robot, q, opening))
        .cloned()
        .collect();
    println!(
        "rack scene: {} obstacles, {} of {} random WAM configurations free",
        world.obstacles().len(),
        free.len(),
        qs.len()
    );
    let mut per_check = |name: &str, qs: &[Vec<f64>]| {
        let mut samples = Vec::new();
        let mut k = 0;
        c.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let t = Instant::now();
                for _ in 0..iters {
                    k = (k + 1) % qs.len();
                    black_box(world.is_free(&robot, &qs[k], opening));
                }
                let e = t.elapsed();
                samples.push(e.div_f64(iters.max(1) as f64));
                e
            })
        });
        median(samples)
    };
    let cost = CheckCost {
        random: per_check("collision check: WAM vs rack (one configuration)", &qs),
        free: per_check(
            "collision check: WAM vs rack (one free configuration)",
            &free,
        ),
    };
    println!(
        "collision checks, WAM vs rack: median {:.2} us random ({:.0}/s), {:.2} us free ({:.0}/s)",
        cost.random.as_secs_f64() * 1e6,
        1.0 / cost.random.as_secs_f64(),
        cost.free.as_secs_f64() * 1e6,
        1.0 / cost.free.as_secs_f64()
    );
    cost
}

/// A scene's PRM problem as the planner poses it: the home configuration and
/// the pre-grasp configurations of the planner's own picks, at the opening
/// those picks chose (one opening, so that one roadmap serves them all).
struct Problem {
    scene: &'static str,
    opening: f64,
    pairs: Vec<(Vec<f64>, Vec<f64>)>,
}

fn problem(robot: &Arc<Robot>, scene: &'static str, points: &[(Point3<f64>, f64)]) -> Problem {
    let options = PlannerOptions::default();
    let world = scenes::world(robot, scene, options.margin).unwrap();
    let mut p = Planner::new(robot.clone(), world, options).unwrap();
    let home = robot.config().driver.home.clone();
    let mut opening = None;
    let mut pre = Vec::new();
    for (point, wrist) in points {
        match p.plan_pick(&home, point, *wrist) {
            Ok(plan) => {
                let o = *opening.get_or_insert(plan.opening);
                if p.world().is_free(robot, &plan.q_pre_grasp, o) {
                    pre.push(plan.q_pre_grasp);
                } else {
                    println!("{scene}: pre-grasp of {point:?} not free at opening {o}, skipped");
                }
            }
            Err(e) => println!("{scene}: no pick at {point:?}: {e}"),
        }
    }
    assert!(pre.len() >= 2, "{scene}: too few pre-grasp configurations");
    // Home to every pre-grasp (the planner's transit), and pre-grasp to the
    // next (another pick without going home).
    let mut pairs: Vec<_> = pre.iter().map(|q| (home.clone(), q.clone())).collect();
    for k in 0..pre.len() {
        pairs.push((pre[k].clone(), pre[(k + 1) % pre.len()].clone()));
    }
    let opening = opening.unwrap();
    let world = p.world();
    let blocked = pairs
        .iter()
        .filter(|(a, b)| {
            (0..=200).any(|k| {
                let t = k as f64 / 200.0;
                let q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect();
                !world.is_free(robot, &q, opening)
            })
        })
        .count();
    println!(
        "{scene}: {} start/goal pairs from {} picks, opening {opening:.3} m, {blocked} straight segments blocked",
        pairs.len(),
        pre.len()
    );
    Problem {
        scene,
        opening,
        pairs,
    }
}

/// The first PRM query of a new planner in `scene` (roadmap construction
/// included: `Prm::new`, `grow(roadmap_milestones)`, the query), over seeds
/// and pairs; per-query times and the roadmap sizes.
fn first_queries(
    c: &mut Criterion,
    group: &str,
    robot: &Arc<Robot>,
    scene: &str,
    pb: &Problem,
) -> (Vec<Duration>, Vec<usize>, usize) {
    let (mut times, mut sizes, mut failed) = (Vec::new(), Vec::new(), 0);
    let mut first_error = None;
    let mut k = 0;
    let mut g = c.benchmark_group(group);
    g.sampling_mode(SamplingMode::Flat)
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    g.bench_function(format!("first query incl. roadmap ({scene})"), |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let options = PlannerOptions {
                    seed: k as u64,
                    ..PlannerOptions::default()
                };
                let world = scenes::world(robot, scene, options.margin).unwrap();
                let mut p = Planner::new(robot.clone(), world, options).unwrap();
                let (s, goal) = &pb.pairs[k % pb.pairs.len()];
                k += 1;
                let t = Instant::now();
                let r = p.transit(s, goal, pb.opening);
                let e = t.elapsed();
                if let Err(e) = &r {
                    failed += 1;
                    first_error.get_or_insert_with(|| e.to_string());
                }
                black_box(r.ok());
                total += e;
                times.push(e);
                sizes.push(p.roadmap_size());
            }
            total
        })
    });
    g.finish();
    if let Some(e) = first_error {
        println!("{scene}: {failed} first queries failed, first: {e}");
    }
    (times, sizes, failed)
}

/// Queries on one kept roadmap (the bridge clears the query, keeping the
/// roadmap, after each), cycling over the pairs.
fn reused_queries(
    c: &mut Criterion,
    group: &str,
    robot: &Arc<Robot>,
    scene: &str,
    pb: &Problem,
) -> (Vec<Duration>, (usize, usize), usize) {
    let options = PlannerOptions::default();
    let world = scenes::world(robot, scene, options.margin).unwrap();
    let mut p = Planner::new(robot.clone(), world, options).unwrap();
    let (s, goal) = &pb.pairs[0];
    p.transit(s, goal, pb.opening).unwrap();
    let before = p.roadmap_size();
    let (mut times, mut failed) = (Vec::new(), 0);
    let mut first_error = None;
    let mut k = 0;
    let mut g = c.benchmark_group(group);
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    g.bench_function(format!("query, reused roadmap ({scene})"), |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let (s, goal) = &pb.pairs[k % pb.pairs.len()];
                k += 1;
                let t = Instant::now();
                let r = p.transit(s, goal, pb.opening);
                let e = t.elapsed();
                if let Err(e) = &r {
                    failed += 1;
                    first_error.get_or_insert_with(|| e.to_string());
                }
                black_box(r.ok());
                total += e;
                times.push(e);
            }
            total
        })
    });
    g.finish();
    if let Some(e) = first_error {
        println!("{scene}: {failed} reused-roadmap queries failed, first: {e}");
    }
    (times, (before, p.roadmap_size()), failed)
}

fn prm_queries(c: &mut Criterion, check: &CheckCost) {
    let robot = Arc::new(Robot::load("stair2").unwrap());
    let (x0, y0) = scenes::work_centre(&robot);
    let rack = [
        (Point3::new(x0, y0 + 0.02, 0.15), 0.0),
        (Point3::new(x0 - 0.08, y0, 0.15), 0.5),
        (Point3::new(x0 + 0.05, y0 - 0.02, 0.16), 0.0),
        (Point3::new(x0 + 0.02, y0 + 0.02, 0.15), 0.3),
    ];
    let clutter = [
        (Point3::new(x0, y0, 0.05), 0.3),
        (Point3::new(x0 + 0.12, y0 - 0.12, 0.05), 0.0),
        (Point3::new(x0 - 0.05, y0 + 0.1, 0.05), 0.0),
        (Point3::new(x0 + 0.1, y0 + 0.02, 0.05), 0.5),
        (Point3::new(x0 - 0.1, y0 - 0.05, 0.05), 0.0),
        (Point3::new(x0 - 0.05, y0 - 0.1, 0.05), 0.3),
        (Point3::new(x0 + 0.05, y0 + 0.05, 0.05), 0.0),
    ];
    let o = PlannerOptions::default();
    println!(
        "PRM settings (PlannerOptions::default): resolution {}, {} milestones grown first, time limit {:?}, seed {}",
        o.resolution, o.roadmap_milestones, o.time_limit, o.seed
    );
    for (scene, points) in [("dishwasher", &rack[..]), ("clutter", &clutter[..])] {
        let pb = problem(&robot, scene, points);
        let group = format!("prm {}", pb.scene);
        let (first, sizes, first_failed) = first_queries(c, &group, &robot, scene, &pb);
        let (reused, roadmap, reused_failed) = reused_queries(c, &group, &robot, scene, &pb);
        // Baseline: the same pairs on the plain table (a subset of the scene).
        let (first_t, _, _) = first_queries(c, &group, &robot, "table", &pb);
        let (reused_t, _, _) = reused_queries(c, &group, &robot, "table", &pb);
        let (mf, mr) = (median(first.clone()), median(reused.clone()));
        let (mft, mrt) = (median(first_t), median(reused_t));
        println!(
            "{scene}: first PRM query incl. roadmap: median {:.1} ms, p90 {:.1} ms ({} queries, {first_failed} failed, {}-{} milestones); table baseline {:.1} ms, ratio {:.2}",
            ms(mf),
            ms(p90(first.clone())),
            first.len(),
            sizes.iter().min().unwrap(),
            sizes.iter().max().unwrap(),
            ms(mft),
            mf.as_secs_f64() / mft.as_secs_f64()
        );
        println!(
            "{scene}: PRM query, reused roadmap: median {:.2} ms, p90 {:.2} ms ({} queries, {reused_failed} failed, roadmap {}->{} milestones); table baseline {:.2} ms, ratio {:.2}; = {:.0} random / {:.0} free collision checks",
            ms(mr),
            ms(p90(reused.clone())),
            reused.len(),
            roadmap.0,
            roadmap.1,
            ms(mrt),
            mr.as_secs_f64() / mrt.as_secs_f64(),
            mr.as_secs_f64() / check.random.as_secs_f64(),
            mr.as_secs_f64() / check.free.as_secs_f64()
        );
    }
}

/// Whole pick plans (IK, redundancy sampling, PRM, approach and lift lines).
fn pick_plans(c: &mut Criterion) {
    let robot = Arc::new(Robot::load("stair2").unwrap());
    let home = robot.config().driver.home.clone();
    let (x0, y0) = scenes::work_centre(&robot);
    let goals = [
        Point3::new(x0, y0 + 0.02, 0.15),
        Point3::new(x0 - 0.08, y0, 0.15),
        Point3::new(x0 + 0.05, y0 - 0.02, 0.16),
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
    println!(
        "first pick plan incl. roadmap (rack): median {:.1} ms",
        ms(median(firsts))
    );
    let mut p = fresh();
    p.plan_pick(&home, &goals[0], 0.0).unwrap();
    let mut k = 0;
    let mut group = c.benchmark_group("planner");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(5));
    group.bench_function("pick plan, reused roadmap (rack)", |b| {
        b.iter(|| {
            k = (k + 1) % goals.len();
            black_box(p.plan_pick(&home, &goals[k], 0.0).unwrap())
        })
    });
    group.finish();
}

fn all(c: &mut Criterion) {
    let check = collision_checks(c);
    prm_queries(c, &check);
    pick_plans(c);
}

criterion_group!(benches, all);
criterion_main!(benches);
