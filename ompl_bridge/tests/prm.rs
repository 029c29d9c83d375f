//! OMPL half: PRM / LazyPRM through the Rust validity callback.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use ompl_bridge::{BridgeError, JointLimits, Path, PlanError, Prm, PrmOptions};

const LIMIT: Duration = Duration::from_secs(5);

fn square(n: usize) -> Vec<JointLimits> {
    vec![
        JointLimits {
            lower: 0.0,
            upper: 10.0
        };
        n
    ]
}

/// A wall at x in [4.5, 5.5] with a gap at y in [gap, gap + 1].
fn wall_with_gap(gap: f64) -> impl Fn(&[f64]) -> bool + Send + Sync + 'static {
    move |s: &[f64]| !(4.5..=5.5).contains(&s[0]) || (gap..=gap + 1.0).contains(&s[1])
}

fn assert_valid(path: &Path, valid: impl Fn(&[f64]) -> bool, start: &[f64], goal: &[f64]) {
    assert!(path.states.len() >= path.waypoints.len());
    assert_eq!(path.states.first().unwrap().as_slice(), start);
    assert_eq!(path.states.last().unwrap().as_slice(), goal);
    assert_eq!(path.waypoints.first().unwrap().as_slice(), start);
    assert_eq!(path.waypoints.last().unwrap().as_slice(), goal);
    for s in &path.states {
        assert!(valid(s), "invalid state {s:?}");
    }
}

#[test]
fn finds_a_path_through_the_gap_and_every_state_is_valid() {
    for lazy in [false, true] {
        let opts = PrmOptions {
            lazy,
            ..PrmOptions::default()
        };
        let mut prm = Prm::new(&square(2), wall_with_gap(6.0), &opts).unwrap();
        let (start, goal) = ([1.0, 1.0], [9.0, 1.0]);
        let path = prm.solve(&start, &goal, LIMIT).unwrap();
        assert_valid(&path, wall_with_gap(6.0), &start, &goal);
        // It must cross the wall, hence pass through the gap.
        assert!(path
            .states
            .iter()
            .any(|s| (4.5..=5.5).contains(&s[0]) && (6.0..=7.0).contains(&s[1])));
        // Dense states are no farther apart than the motion-check resolution
        // (1% of the diagonal, 10 * sqrt(2)).
        let step = 0.01 * 200f64.sqrt();
        for w in path.states.windows(2) {
            let d = ((w[0][0] - w[1][0]).powi(2) + (w[0][1] - w[1][1]).powi(2)).sqrt();
            assert!(
                d <= step * 1.0001,
                "gap of {d} between interpolated states (lazy={lazy})"
            );
        }
    }
}

#[test]
fn roadmap_is_reused_across_queries_and_cleared_on_request() {
    let mut prm = Prm::new(&square(2), wall_with_gap(6.0), &PrmOptions::default()).unwrap();
    prm.solve(&[1.0, 1.0], &[9.0, 1.0], LIMIT).unwrap();
    let after_first = prm.milestone_count();
    assert!(after_first > 2);
    let calls = prm.validity_calls();
    // A second query in the same free space: its start and goal join the
    // existing roadmap, which already connects both sides.
    let path = prm.solve(&[1.5, 8.0], &[8.5, 8.5], LIMIT).unwrap();
    assert_valid(&path, wall_with_gap(6.0), &[1.5, 8.0], &[8.5, 8.5]);
    assert_eq!(
        prm.milestone_count(),
        after_first + 2,
        "second query needed no new samples"
    );
    assert!(prm.validity_calls() > calls);
    prm.clear();
    assert_eq!(prm.milestone_count(), 0);
    prm.solve(&[1.0, 1.0], &[9.0, 1.0], LIMIT).unwrap();
    assert_eq!(
        prm.milestone_count(),
        after_first,
        "after clear() the first query is replayed"
    );
}

fn run_queries(opts: &PrmOptions) -> (Vec<Path>, usize) {
    let mut prm = Prm::new(&square(3), wall_with_gap(6.0), opts).unwrap();
    let a = prm
        .solve(&[1.0, 1.0, 1.0], &[9.0, 1.0, 9.0], LIMIT)
        .unwrap();
    let b = prm
        .solve(&[2.0, 8.0, 5.0], &[8.0, 2.0, 5.0], LIMIT)
        .unwrap();
    (vec![a, b], prm.milestone_count())
}

#[test]
fn same_seed_same_paths() {
    for lazy in [false, true] {
        let opts = PrmOptions {
            lazy,
            rng_seed: 7,
            ..PrmOptions::default()
        };
        // Another planner in between must not disturb the sequence (OMPL's
        // global seed generator is not what seeds our samplers).
        let first = run_queries(&opts);
        let _other = run_queries(&PrmOptions {
            rng_seed: 8,
            ..opts.clone()
        });
        let second = run_queries(&opts);
        assert_eq!(first, second, "lazy = {lazy}");
    }
}

#[test]
fn same_seed_same_path_from_concurrent_threads() {
    let opts = PrmOptions {
        rng_seed: 11,
        ..PrmOptions::default()
    };
    let results: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..2).map(|_| s.spawn(|| run_queries(&opts))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(results[0], results[1]);
}

#[test]
fn different_seeds_sample_different_roadmaps() {
    let a = run_queries(&PrmOptions {
        rng_seed: 1,
        ..PrmOptions::default()
    });
    let b = run_queries(&PrmOptions {
        rng_seed: 2,
        ..PrmOptions::default()
    });
    assert_ne!(a, b);
}

#[test]
fn invalid_inputs_are_named() {
    let mut prm = Prm::new(&square(2), wall_with_gap(6.0), &PrmOptions::default()).unwrap();
    assert_eq!(
        prm.solve(&[5.0, 1.0], &[9.0, 1.0], LIMIT).unwrap_err(),
        PlanError::StartInvalid
    );
    assert_eq!(
        prm.solve(&[1.0, 1.0], &[5.0, 2.0], LIMIT).unwrap_err(),
        PlanError::GoalInvalid
    );
    assert!(matches!(
        prm.solve(&[1.0, 11.0], &[9.0, 1.0], LIMIT),
        Err(PlanError::OutOfBounds {
            what: "start",
            index: 1,
            ..
        })
    ));
    assert!(matches!(
        prm.solve(&[1.0, 1.0], &[9.0, 1.0, 0.0], LIMIT),
        Err(PlanError::Input(BridgeError::WrongJointCount {
            what: "goal",
            expected: 2,
            got: 3
        }))
    ));
    let err = prm.solve(&[f64::NAN, 1.0], &[9.0, 1.0], LIMIT).unwrap_err();
    assert!(matches!(
        err,
        PlanError::Input(BridgeError::NotFinite {
            what: "start",
            index: 0,
            ..
        })
    ));
    assert!(err.to_string().contains("start"));
    // The planner still works after rejected queries.
    prm.solve(&[1.0, 1.0], &[9.0, 1.0], LIMIT).unwrap();

    let bad = [JointLimits {
        lower: 1.0,
        upper: 0.0,
    }];
    assert!(matches!(
        Prm::new(&bad, |_| true, &PrmOptions::default()),
        Err(PlanError::Input(BridgeError::LowerAboveUpper {
            joint: 0,
            ..
        }))
    ));
    let zero_res = PrmOptions {
        resolution: 0.0,
        ..PrmOptions::default()
    };
    assert!(Prm::new(&square(2), |_| true, &zero_res).is_err());
}

#[test]
fn panicking_validity_check_is_an_error_not_an_abort() {
    let armed = Arc::new(AtomicBool::new(false));
    let flag = armed.clone();
    let valid = move |s: &[f64]| {
        if flag.load(Ordering::Relaxed) && (4.0..6.0).contains(&s[0]) {
            panic!("collision checker exploded at {s:?}");
        }
        true
    };
    let mut prm = Prm::new(&square(2), valid, &PrmOptions::default()).unwrap();
    armed.store(true, Ordering::Relaxed);
    // Every path crosses the band; planning stops at the first panic
    // instead of running into the time limit.
    let started = Instant::now();
    match prm.solve(&[1.0, 1.0], &[9.0, 1.0], LIMIT) {
        Err(PlanError::ValidityPanicked { count, message }) => {
            assert!(count >= 1);
            assert!(message.contains("collision checker exploded"), "{message}");
            assert!(
                started.elapsed() < Duration::from_secs(2),
                "{:?}",
                started.elapsed()
            );
        }
        other => panic!("expected ValidityPanicked, got {other:?}"),
    }
    // Start itself in the panicking band.
    assert!(matches!(
        prm.solve(&[5.0, 1.0], &[1.0, 1.0], LIMIT),
        Err(PlanError::ValidityPanicked { .. })
    ));
    // Once the closure behaves, planning (from an empty roadmap) works again.
    armed.store(false, Ordering::Relaxed);
    prm.clear();
    prm.solve(&[1.0, 1.0], &[9.0, 1.0], LIMIT).unwrap();
}

#[test]
fn impossible_problem_fails_within_the_time_limit() {
    for lazy in [false, true] {
        let wall = |s: &[f64]| !(4.5..=5.5).contains(&s[0]);
        let opts = PrmOptions {
            lazy,
            ..PrmOptions::default()
        };
        let mut prm = Prm::new(&square(2), wall, &opts).unwrap();
        let limit = Duration::from_millis(300);
        let started = Instant::now();
        let err = prm.solve(&[1.0, 1.0], &[9.0, 1.0], limit).unwrap_err();
        let elapsed = started.elapsed();
        assert!(matches!(err, PlanError::NoPath { .. }), "{err:?}");
        assert!(err.to_string().contains("no path"));
        assert!(elapsed >= limit, "{elapsed:?}");
        assert!(
            elapsed < limit + Duration::from_millis(700),
            "{elapsed:?} (lazy={lazy})"
        );
    }
}

#[test]
fn changing_the_scene_replans_through_the_new_gap() {
    let mut prm = Prm::new(&square(2), wall_with_gap(6.0), &PrmOptions::default()).unwrap();
    prm.solve(&[1.0, 1.0], &[9.0, 1.0], LIMIT).unwrap();
    prm.set_validity(wall_with_gap(1.0));
    assert_eq!(prm.milestone_count(), 0);
    let path = prm.solve(&[1.0, 5.0], &[9.0, 5.0], LIMIT).unwrap();
    assert_valid(&path, wall_with_gap(1.0), &[1.0, 5.0], &[9.0, 5.0]);
    assert!(path
        .states
        .iter()
        .any(|s| (4.5..=5.5).contains(&s[0]) && (1.0..=2.0).contains(&s[1])));
}

#[test]
fn grow_prebuilds_the_roadmap() {
    for lazy in [false, true] {
        let opts = PrmOptions {
            lazy,
            ..PrmOptions::default()
        };
        let mut prm = Prm::new(&square(2), wall_with_gap(6.0), &opts).unwrap();
        // PRM's random-bounce expansion adds a few milestones at a time.
        let added = prm.grow(300, LIMIT).unwrap();
        assert!((300..310).contains(&added), "{added}");
        assert_eq!(prm.milestone_count(), added);
        assert!(prm.edge_count() > 300);
        let path = prm.solve(&[1.0, 1.0], &[9.0, 1.0], LIMIT).unwrap();
        assert_valid(&path, wall_with_gap(6.0), &[1.0, 1.0], &[9.0, 1.0]);
    }
}

#[test]
fn planner_is_send() {
    fn check<T: Send>(_: T) {}
    let prm = Prm::new(&square(2), |_| true, &PrmOptions::default()).unwrap();
    let mut prm = std::thread::spawn(move || prm).join().unwrap();
    prm.solve(&[1.0, 1.0], &[9.0, 9.0], LIMIT).unwrap();
    check(prm);
}

/// A closure that changes its mind after planning (as a scene update racing
/// the planner would) is caught by the re-check of the interpolated path.
#[test]
fn recheck_rejects_a_path_the_closure_no_longer_accepts() {
    use std::sync::atomic::AtomicU64;
    let opts = PrmOptions {
        rng_seed: 3,
        ..PrmOptions::default()
    };
    let (start, goal) = ([1.0, 1.0], [9.0, 1.0]);
    // Planning is deterministic, so a first run tells how many calls come
    // before the re-check of the returned states.
    let mut probe = Prm::new(&square(2), wall_with_gap(6.0), &opts).unwrap();
    let path = probe.solve(&start, &goal, LIMIT).unwrap();
    let before_recheck = probe.validity_calls() - path.states.len() as u64;

    let calls = Arc::new(AtomicU64::new(0));
    let counter = calls.clone();
    let base = wall_with_gap(6.0);
    let fickle = move |s: &[f64]| {
        let n = counter.fetch_add(1, Ordering::Relaxed);
        base(s) && (n < before_recheck || s == start.as_slice())
    };
    let mut prm = Prm::new(&square(2), fickle, &opts).unwrap();
    assert_eq!(
        prm.solve(&start, &goal, LIMIT).unwrap_err(),
        PlanError::InvalidPathState { index: 1 }
    );
    assert_eq!(calls.load(Ordering::Relaxed), before_recheck + 2);
}
