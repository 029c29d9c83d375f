//! `stair eval-locate`: the 3-D grasp point on rendered multi-view scenes,
//! per class. The table accounts for every scene, the same seed prints the
//! same table, the locator on exact candidates (--oracle) lands near the
//! labels, and degenerate settings are named.

mod common;

/// A table row: class, scenes, mean and median error of the best point,
/// its mean error from the labels' grasp regions (the paper's measure) and
/// mean error of the nearest of the best K (cm), scenes with no point, and
/// the percentage of best points whose closing direction is within 30
/// degrees of the label's.
#[derive(Debug, Clone, PartialEq)]
struct Row {
    class: String,
    scenes: usize,
    mean: Option<f64>,
    median: Option<f64>,
    region: Option<f64>,
    nearest: Option<f64>,
    no_point: usize,
    closing_within_30: Option<f64>,
}

fn rows(stdout: &str) -> Vec<Row> {
    stdout
        .lines()
        .skip_while(|l| !l.starts_with("class "))
        .skip(1)
        .take_while(|l| !l.starts_with("no point for"))
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            assert_eq!(f.len(), 8, "a table row: {l}");
            let num = |s: &str| (s != "-").then(|| s.parse::<f64>().unwrap());
            Row {
                class: f[0].to_string(),
                scenes: f[1].parse().unwrap(),
                mean: num(f[2]),
                median: num(f[3]),
                region: num(f[4]),
                nearest: num(f[5]),
                no_point: f[6].parse().unwrap(),
                closing_within_30: num(f[7].trim_end_matches('%')),
            }
        })
        .collect()
}

fn eval_locate(args: &[&str]) -> std::process::Output {
    let dir = common::tempdir();
    let model = common::stack::model_path();
    let mut all = vec!["eval-locate", "--model", model.to_str().unwrap()];
    all.extend_from_slice(args);
    common::stair(&all, dir.path())
}

#[test]
fn oracle_candidates_locate_near_the_labels_and_every_scene_is_counted() {
    let out = eval_locate(&["--scenes", "12", "--oracle", "--seed", "5"]);
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = rows(&stdout);
    let (all, classes) = table.split_last().unwrap();
    assert_eq!(all.class, "all", "{stdout}");
    assert_eq!(all.scenes, 12, "{stdout}");
    assert_eq!(
        classes.iter().map(|r| r.scenes).sum::<usize>(),
        12,
        "{stdout}"
    );
    assert_eq!(
        classes.iter().map(|r| r.no_point).sum::<usize>(),
        all.no_point
    );
    assert!(classes.len() >= 3, "scenes of several classes: {stdout}");
    // With the labels' true projections as candidates only the locator's
    // own error is left, and refining off the grid leaves almost none (the
    // cell centres alone were 1.1 cm off on average, 2.5 cm along narrow
    // ray crossings). The 1.0 cm is for the whole pipeline, with the
    // detector's candidates, and is not reached yet (issue 6).
    let mean = all.mean.expect("points were located");
    assert!(
        mean < 0.3,
        "locator error {mean} cm on exact candidates:\n{stdout}"
    );
    // Inside the part or within the gripper's compliance of it, a point
    // has no error by the paper's measure; it never has more than to the
    // labels' axes.
    for r in &table {
        let (Some(region), Some(axis)) = (r.region, r.mean) else {
            continue;
        };
        assert!((0.0..=axis).contains(&region), "{r:?}\n{stdout}");
    }
    assert!(all.region.expect("points were located") < 0.05, "{stdout}");
    // The labels' true image angles, carried back onto the table through
    // each view's camera, close the fingers as the labels do.
    let closing = all.closing_within_30.expect("closing directions judged");
    assert!(
        closing >= 90.0,
        "closing within 30 degrees in {closing}% of scenes:\n{stdout}"
    );
    // A perfect detector reports only the labels a view sees: a scene goes
    // without a point only when a view sees none (a mug's handle behind its
    // body), and says so.
    assert!(all.no_point < all.scenes, "some scenes located: {stdout}");
    let unlocated = stdout.lines().filter(|l| l.starts_with("no point for"));
    for l in unlocated {
        assert!(l.contains("without candidates: [scene"), "{l}");
    }

    // Determinism: the same seed prints the same table.
    let again = eval_locate(&["--scenes", "12", "--oracle", "--seed", "5"]);
    assert_eq!(String::from_utf8_lossy(&again.stdout), stdout);

    // The correspondence check can only take points away, never scenes.
    let checked = eval_locate(&[
        "--scenes",
        "12",
        "--oracle",
        "--seed",
        "5",
        "--correspondence",
    ]);
    let checked = String::from_utf8_lossy(&checked.stdout).to_string();
    let checked_all = rows(&checked).pop().unwrap();
    assert_eq!(checked_all.scenes, 12, "{checked}");
    assert!(checked_all.no_point >= all.no_point, "{checked}");
    let named = checked
        .lines()
        .filter(|l| l.starts_with("no point for") && l.contains("correspondence"))
        .count();
    assert!(
        checked_all.no_point - all.no_point <= named,
        "the check's rejections are named: {checked}"
    );
}

#[test]
fn the_nearest_of_the_best_k_is_never_further_than_the_best() {
    let table = |k: &str| {
        let out = eval_locate(&["--scenes", "6", "--seed", "9", "--top-k", k]);
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(out.status.success(), "{stdout}");
        rows(&stdout)
    };
    let one = table("1");
    let five = table("5");
    assert_eq!(one.len(), five.len());
    for (a, b) in one.iter().zip(&five) {
        // The best hypothesis is the same whatever K; with K = 1 the
        // nearest is the best itself.
        assert_eq!(
            (&a.class, a.scenes, a.mean, a.median),
            (&b.class, b.scenes, b.mean, b.median)
        );
        assert_eq!(a.nearest, a.mean, "{a:?}");
        if let (Some(best), Some(nearest)) = (b.mean, b.nearest) {
            assert!(nearest <= best, "{b:?}");
        }
    }
}

#[test]
fn one_view_is_no_point_with_the_reason_and_zero_scenes_is_refused() {
    let out = eval_locate(&["--scenes", "2", "--views", "1", "--oracle"]);
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{stdout}");
    let table = rows(&stdout);
    let all = table.last().unwrap();
    assert_eq!(
        (all.scenes, all.mean, all.no_point),
        (2, None, 2),
        "{stdout}"
    );
    assert!(
        stdout.contains("triangulation needs two monocular views"),
        "{stdout}"
    );

    let out = eval_locate(&["--scenes", "0"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--scenes 0: expected at least one scene"),
        "{stderr}"
    );
}
