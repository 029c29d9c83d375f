//! Simulated picks through the whole stack, one per training class and per
//! novel object (issue 9): `stair demo --trials 22 --seed 200`, the
//! detector, locator, planner, executive and simulator as processes over
//! udpm in a private namespace, trial k picking the k-th object of the
//! rotation (the five training classes, then the novel objects) from the
//! scene of seed 200 + k.
//!
//! Every object must be picked up by the simulator's judgement (lifted and
//! still in the hand after the hold) except those in `KNOWN_FAILURES`, each
//! with the reason; an object that starts failing, or a listed one that
//! starts succeeding, fails this test, so that the list stays true. The
//! run is in lockstep, so it repeats exactly on any machine. A second
//! test has STAIR 2 pick the training classes and a stapler.

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};

/// The first scene's seed: the first half of the README's
/// `stair demo --trials 44 --hold 5 --seed 200`.
const SEED: &str = "200";

/// (object, why the pick of seed 200's rotation fails).
const KNOWN_FAILURES: &[(&str, &str)] = &[
    (
        "book",
        "lying flat: wider than the 7.5 cm hand across the cover, and a finger cannot pass under it to close across the thickness (footnote 2)",
    ),
    (
        "duct-tape",
        "standing on its edge: a finger comes down on the roll's top 12 cm above the grasp point, and the grasps at that top after it close on nothing or slip out of the plates, as does the second look's",
    ),
    (
        "keys",
        "a flat bunch 2-3 mm thick: the first grasp slips out while held, the second look's closes on nothing",
    ),
    (
        "jug",
        "tall: the grasp point is 10 cm off the handle, and the arm meets the jug's body on the way to the pre-grasp, from above and tilted 30 degrees alike (the jug is not in the planner's world)",
    ),
    (
        "power-horn",
        "a finger comes down on the horn 2.3 cm above the grasp; the turned and moved grasps after it slip out or close on nothing, and so does the second look's",
    ),
    (
        "wine-glass",
        "the arm meets the glass 8 cm short of the pre-grasp (the glass is not in the planner's world)",
    ),
    ("plate", "lying flat, its only part narrower than the hand is the rim, which the palm cannot clear"),
    (
        "spoon",
        "flat on the table: the first grasp closes on nothing, the second look's slips out of the plates while held",
    ),
    (
        "fork",
        "flat on the table, 2.5 mm thick: the closing plates pass over the handle, on both looks",
    ),
];

fn known(list: &[(&str, &'static str)], object: &str) -> Option<&'static str> {
    list.iter().find(|(o, _)| *o == object).map(|(_, why)| *why)
}

fn picked_up(t: &Value) -> bool {
    t["outcome"] == "succeeded" && t["sim_lifted"] == true
}

/// Each trial must be picked up by the simulator's judgement unless
/// `known_failures` lists its object, and each listed object must fail (without hanging):
/// either surprise fails the test, so that the list stays true.
fn check_against_known_failures(
    trials: &[Value],
    known_failures: &[(&str, &'static str)],
    stdout: &str,
    out: &Path,
) {
    let objects: Vec<&str> = trials
        .iter()
        .map(|t| t["object"].as_str().expect("an object"))
        .collect();
    for (o, _) in known_failures {
        assert!(
            objects.contains(o),
            "the known failures name {o}, never tried"
        );
    }
    let mut surprises = Vec::new();
    for t in trials {
        let object = t["object"].as_str().unwrap();
        let message = t["message"].as_str().unwrap_or("");
        let ok = picked_up(t);
        eprintln!(
            "{object:16} {} {message}",
            if ok { "picked" } else { "FAILED" }
        );
        match (ok, known(known_failures, object)) {
            (true, Some(_)) => surprises.push(format!(
                "{object} is picked up now: take it off the known failures"
            )),
            (false, None) => surprises.push(format!(
                "{object} was not picked up ({}): {message}",
                t["outcome"]
            )),
            (true, None) => {
                // A pick the simulator saw held was judged where the hand
                // closed: the report says how far that was from the labels.
                let e = t["grasp_error_m"].as_f64();
                assert!(
                    e.is_some_and(|e| e.is_finite() && e >= 0.0),
                    "{object}: a pick without a grasp point error: {t}"
                );
            }
            (false, Some(_)) => assert_ne!(
                t["outcome"], "timed_out",
                "{object}: a known failure must fail, not hang: {t}"
            ),
        }
    }
    assert!(
        surprises.is_empty(),
        "{}\n{stdout}\n(logs in {})",
        surprises.join("\n"),
        out.join("demo.log").display()
    );
}

/// Runs `stair demo` with `args` and a 5 s hold into a fresh directory
/// named `name` (kept for reading a failure), and returns its standard
/// output, its report and the directory.
fn demo(name: &str, args: &[&str]) -> (String, Value, PathBuf) {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).expect("creating the output directory");
    let (stdout, report) = common::stack::demo(&out, "5", args);
    (stdout, report, out)
}

#[test]
fn every_object_is_picked_up_except_where_the_list_says_why_not() {
    let (stdout, report, out) = demo("picks", &["--trials", "22", "--seed", SEED]);
    let trials = report["trials"].as_array().expect("trials");

    // Each of the 22 objects once: the five training classes, then the novel ones.
    let objects: Vec<&str> = trials
        .iter()
        .map(|t| t["object"].as_str().expect("an object"))
        .collect();
    assert_eq!(objects.len(), 22, "{objects:?}");
    assert_eq!(
        &objects[..5],
        ["mug", "martini-glass", "eraser", "book", "pencil"]
    );
    let mut distinct = objects.clone();
    distinct.sort_unstable();
    distinct.dedup();
    assert_eq!(distinct.len(), 22, "an object twice: {objects:?}");
    check_against_known_failures(trials, KNOWN_FAILURES, &stdout, &out);
    // The table's groups count the same picks.
    let picked = trials.iter().filter(|t| picked_up(t)).count();
    let groups: u64 = report["groups"]
        .as_array()
        .expect("groups")
        .iter()
        .map(|g| g["succeeded"].as_u64().expect("succeeded"))
        .sum();
    assert_eq!(groups, picked as u64, "{}", report["groups"]);
    // Table 1's halves: its 6 classes similar to the training ones (the
    // martini glass is not among them) and its 11 novel ones (no dishware).
    let table1 = report["paper_table1"].as_array().expect("paper_table1");
    let halves: Vec<(&str, u64)> = table1
        .iter()
        .map(|h| (h["half"].as_str().unwrap(), h["trials"].as_u64().unwrap()))
        .collect();
    assert_eq!(
        halves,
        [
            ("objects similar to the training classes", 6),
            ("novel objects", 11)
        ]
    );
    let not_in_table1 = ["martini-glass", "bowl", "plate", "spoon", "fork"];
    let picked_in_table1 = trials
        .iter()
        .filter(|t| picked_up(t) && !not_in_table1.contains(&t["object"].as_str().unwrap()))
        .count();
    let table1_picked: u64 = table1
        .iter()
        .map(|h| h["succeeded"].as_u64().unwrap())
        .sum();
    assert_eq!(table1_picked, picked_in_table1 as u64, "{table1:?}");
}

/// (object, why STAIR 2's pick of seed 200's rotation fails).
const STAIR2_KNOWN_FAILURES: &[(&str, &str)] = &[(
    "book",
    "lying flat: no finger of the three-finger hand can pass under it (footnote 2)",
)];

/// STAIR 2: the WAM's three-finger hand and the fixed stereo camera (no
/// views to move to, depth where stereo has it: Eq. 8), picking the first
/// six objects of the rotation, the training classes and the stapler.
#[test]
fn stair2_picks_with_its_stereo_camera_and_three_finger_hand() {
    let (stdout, report, out) = demo(
        "picks-stair2",
        &["--robot", "stair2", "--trials", "6", "--seed", SEED],
    );
    assert_eq!(report["robot"], "stair2");
    let trials = report["trials"].as_array().expect("trials");
    let objects: Vec<&str> = trials
        .iter()
        .map(|t| t["object"].as_str().expect("an object"))
        .collect();
    assert_eq!(
        objects,
        [
            "mug",
            "martini-glass",
            "eraser",
            "book",
            "pencil",
            "stapler"
        ]
    );
    check_against_known_failures(trials, STAIR2_KNOWN_FAILURES, &stdout, &out);
    // Table 1 is STAIR 1's: the report compares no STAIR 2 run with it.
    assert_eq!(report["paper_table1"], serde_json::json!([]), "{report}");
}
