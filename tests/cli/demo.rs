//! `stair demo`, the README's main command, on short holds: every trial
//! gets a row and a report entry with the stage times, the success column
//! is the simulator's judgement, the snapshots are written, and the
//! dishwasher scene makes one pick per rack slot, each for a rack item,
//! and the boxes scene plans in the table's world; an object the simulator
//! cannot build is refused at once, and a recorded run replays bit for
//! bit. Whether a grasp holds is
//! the perception's business (issues 5, 6); these tests assert the job
//! itself.

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};

const OUTCOMES: &[&str] = &[
    "succeeded",
    "no_grasp_found",
    "unreachable",
    "planning_failed",
    "slipped",
    "timed_out",
    "fault",
];

/// A fresh output directory that outlives the test (under Cargo's
/// CARGO_TARGET_TMPDIR), so that a failure's report and logs can be read.
fn out_dir(name: &str) -> PathBuf {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).expect("creating the output directory");
    out
}

/// `stair demo ARGS` with a 2 s hold into `out`.
fn demo(args: &[&str], out: &Path) -> (String, Value) {
    common::stack::demo(out, "2", args)
}

/// Checks what every pick's report entry must say, whatever its outcome.
fn check_pick(t: &Value) {
    let outcome = t["outcome"].as_str().expect("an outcome");
    assert!(
        OUTCOMES.contains(&outcome),
        "unknown outcome {outcome}: {t}"
    );
    assert!(!t["message"].as_str().unwrap_or("").is_empty(), "{t}");
    let duration = t["duration_s"].as_f64().expect("a duration");
    assert!(duration > 0.0 && duration < 300.0, "{t}");
    // A stage the pick never reached has no time (null).
    let stages: Vec<f64> = ["views", "detect_locate", "plan", "execute_hold"]
        .iter()
        .filter_map(|s| t["stages_s"][s].as_f64())
        .collect();
    assert!(stages.iter().all(|&s| s >= 0.0), "{t}");
    assert!(
        stages.iter().sum::<f64>() <= duration + 1e-6,
        "stages add up to more than the pick: {t}"
    );
    if outcome != "fault" {
        assert_eq!(stages.len(), 4, "every stage timed: {t}");
    }
    if let Some(e) = t["axis_error_m"].as_f64() {
        assert!(e.is_finite() && e >= 0.0, "{t}");
        // The paper's measure, to the grasp region about the labelled
        // axis, is never more than the distance to the axis.
        let region = t["grasp_error_m"]
            .as_f64()
            .unwrap_or_else(|| panic!("an axis error without a region error: {t}"));
        assert!((0.0..=e).contains(&region), "{t}");
        // Which way the error lies: the offset whose length it is.
        let offset: Vec<f64> = t["grasp_offset_m"]
            .as_array()
            .unwrap_or_else(|| panic!("an error without an offset: {t}"))
            .iter()
            .map(|c| c.as_f64().expect("metres"))
            .collect();
        assert_eq!(offset.len(), 3, "{t}");
        let norm = offset.iter().map(|c| c * c).sum::<f64>().sqrt();
        assert!(
            (norm - e).abs() < 1e-9,
            "offset {offset:?} is not {e} m long: {t}"
        );
    }
    // Success is the simulator's judgement over the hold, so the report's
    // "lifted" is never true of a pick the executive saw fail to hold.
    let lifted = t["sim_lifted"].as_bool().expect("sim_lifted");
    if lifted {
        assert!(t["picked"].is_string(), "lifted, but what: {t}");
    }
}

#[test]
fn the_table_demo_reports_each_trial_with_stage_times_and_snapshots() {
    let out = out_dir("demo-table");
    let (stdout, report) = demo(&["--trials", "2", "--seed", "4"], &out);
    assert_eq!(report["robot"], "stair1");
    assert_eq!(report["scene"], "table");
    // On the table STAIR 1 looks with its wrist webcam (Sec. 4).
    assert_eq!(report["camera"], "wrist");
    let model = report["model"].as_str().unwrap();
    assert!(model.ends_with("config/models/default.json"), "{model}");
    let trials = report["trials"].as_array().expect("trials");
    // The five training classes in turn: the first two.
    let objects: Vec<&str> = trials
        .iter()
        .map(|t| t["object"].as_str().unwrap())
        .collect();
    assert_eq!(objects, ["mug", "martini-glass"], "{report}");
    assert_eq!(trials[0]["seed"], 4);
    assert_eq!(trials[1]["seed"], 5);
    trials.iter().for_each(check_pick);
    // One table row per object, counting its trials and the simulator's
    // successes as the report does.
    let rows = report["per_object"].as_array().expect("per_object");
    assert_eq!(rows.len(), 2);
    for (row, t) in rows.iter().zip(trials) {
        assert_eq!(row["object"], t["object"]);
        assert_eq!(row["trials"], 1);
        let ok = (t["outcome"] == "succeeded" && t["sim_lifted"] == true) as u64;
        assert_eq!(row["succeeded"].as_u64(), Some(ok), "{row} / {t}");
        let line = stdout
            .lines()
            .find(|l| l.split_whitespace().next() == row["object"].as_str())
            .unwrap_or_else(|| panic!("no table row for {row}:\n{stdout}"));
        // object, trials, error (the paper's), error to the axes, success %.
        let cols: Vec<&str> = line.split_whitespace().collect();
        let success: f64 = cols[4].parse().unwrap();
        assert_eq!(success, 100.0 * ok as f64, "{line}");
        // The table's errors are the report's, to the two decimals shown.
        for (col, key) in [(2, "mean_error_cm"), (3, "mean_axis_error_cm")] {
            match (cols[col], row[key].as_f64()) {
                ("-", None) => {}
                (shown, Some(e)) => {
                    let shown: f64 = shown.parse().unwrap();
                    assert!((shown - e).abs() <= 0.005 + 1e-9, "{key}: {line} / {row}");
                }
                (shown, None) => panic!("{key}: {shown} shown, none reported: {row}"),
            }
        }
    }
    // The paper's two summary figures, over the training classes here.
    let groups = report["groups"].as_array().expect("groups");
    assert_eq!(groups.len(), 1, "{report}");
    assert_eq!(groups[0]["group"], "training classes");
    assert_eq!(groups[0]["trials"], 2);
    let picked = rows
        .iter()
        .filter_map(|r| r["succeeded"].as_u64())
        .sum::<u64>();
    assert_eq!(groups[0]["succeeded"].as_u64(), Some(picked));
    assert!(
        stdout.contains(&format!("training classes: {picked}/2 picked")),
        "{stdout}"
    );
    // Of the two, Table 1 has a row for the mug only (the martini glass
    // was a training class the real robot never picked).
    let table1 = report["paper_table1"].as_array().expect("paper_table1");
    assert_eq!(table1.len(), 1, "{report}");
    assert_eq!(table1[0]["half"], "objects similar to the training classes");
    assert_eq!(table1[0]["trials"], 1);
    assert_eq!(table1[0]["paper_success_rate"], 0.9);
    let mug_picked = rows[0]["succeeded"].as_u64().unwrap();
    assert_eq!(table1[0]["succeeded"].as_u64(), Some(mug_picked));
    assert!(
        stdout.contains(&format!(
            "Table 1's objects similar to the training classes: {mug_picked}/1 picked"
        )),
        "{stdout}"
    );
    for (k, t) in trials.iter().enumerate() {
        let snaps = out.join(format!("trial-{k:02}-{}", t["object"].as_str().unwrap()));
        let pngs = std::fs::read_dir(&snaps)
            .unwrap_or_else(|e| panic!("{}: {e}", snaps.display()))
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .path()
                    .extension()
                    .is_some_and(|x| x == "png")
            })
            .count();
        // One every 2 simulated seconds, over views, motions and the hold.
        assert!(pngs >= 3, "{pngs} snapshots in {}", snaps.display());
    }
}

/// Sec. 6.2 raised objects on cardboard boxes; the box stands where the
/// robot does not know, so the planner's world is the table alone (a
/// planner asked for a `boxes` world used to exit and end the demo).
#[test]
fn the_boxes_demo_plans_in_the_table_world() {
    let out = out_dir("demo-boxes");
    let (_, report) = demo(
        &[
            "--scene", "boxes", "--object", "book", "--seed", "202", "--trials", "1",
        ],
        &out,
    );
    assert_eq!(report["scene"], "boxes");
    let t = &report["trials"][0];
    check_pick(t);
    assert_ne!(t["outcome"], "timed_out", "{t}");
    // The planner planned: the pick got as far as moving the arm.
    assert!(t["stages_s"]["plan"].is_f64(), "{t}");
    // Off boxes on a table is still Table 1's setting.
    assert_eq!(report["paper_table1"][0]["trials"], 1, "{report}");
}

/// An object or scene the simulator cannot build is refused before any
/// process starts, naming what was asked for and what exists; the
/// simulator used to exit with it while the demo waited two minutes for
/// its first word.
#[test]
fn an_object_the_simulator_cannot_build_is_refused_before_anything_starts() {
    let out = out_dir("demo-bad-object");
    let missing = out.join("no-such-mesh.obj");
    let missing = missing.to_str().unwrap();
    for (args, names) in [
        (
            vec!["--object", "teapot"],
            vec![
                "--object teapot",
                "unknown object \"teapot\"",
                "martini-glass",
            ],
        ),
        (
            vec!["--object", missing],
            vec![missing, "No such file or directory"],
        ),
        (
            vec!["--scene", "kitchen"],
            vec!["--scene kitchen", "table, boxes or dishwasher"],
        ),
        (
            vec!["--max-hypotheses", "101"],
            vec!["--max-hypotheses 101", "expected 1 to 100"],
        ),
    ] {
        let model = common::stack::model_path();
        let mut all = vec![
            "demo",
            "--trials",
            "1",
            "--model",
            model.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        all.extend(&args);
        let run = common::stair(&all, &out);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{args:?}: {stderr}");
        for n in names {
            assert!(stderr.contains(n), "{args:?}: {n:?} not in\n{stderr}");
        }
        assert!(
            !stderr.contains("launch: started"),
            "{args:?}: processes were started:\n{stderr}"
        );
    }
}

#[test]
fn the_dishwasher_demo_makes_one_pick_per_rack_slot() {
    let out = out_dir("demo-dishwasher");
    let (stdout, report) = demo(&["--scene", "dishwasher", "--trials", "1"], &out);
    assert_eq!(report["scene"], "dishwasher");
    // Into the rack STAIR 1 looks with its Bumblebee (Sec. 4).
    assert_eq!(report["camera"], "stereo");
    let picks = report["trials"].as_array().expect("trials");
    // One pick per item, unless the arm faults: then it is left where it
    // is for the operator and the rack's unloading ends with that result.
    let last = picks.last().expect("at least one pick");
    assert!(
        picks.len() == 3 || (picks.len() < 3 && last["outcome"] == "fault"),
        "three items in the rack: {report}"
    );
    // Items set down beside the rack say so; one not lifted is not put away.
    for p in picks {
        let put_away = p["message"].as_str().unwrap().contains("put it away");
        assert!(!put_away || p["outcome"] == "succeeded", "{p}");
    }
    picks.iter().for_each(check_pick);
    // Table 2's first item in the middle slot, with two others beside it;
    // each row names the item it was for.
    let items = ["plate", "bowl", "mug", "wine-glass"];
    for p in picks {
        let o = p["object"].as_str().unwrap();
        assert!(items.contains(&o), "{o} is not a rack item: {p}");
        assert_eq!(p["seed"], 0);
    }
    // Table 2's line counts every pick (all are of its classes) beside the
    // paper's 80 %.
    let table2 = report["paper_table2"].as_array().expect("paper_table2");
    let overall = table2.last().expect("an overall row");
    assert_eq!(overall["class"], "overall", "{report}");
    assert_eq!(overall["picks"], picks.len());
    let picked = picks
        .iter()
        .filter(|p| p["outcome"] == "succeeded" && p["sim_lifted"] == true)
        .count();
    assert_eq!(overall["succeeded"], picked, "{report}");
    assert_eq!(overall["paper_success_rate"], 0.8);
    assert!(stdout.contains("Table 2 overall: "), "{stdout}");
}

/// The README's record-and-replay: a demo's bus, recorded by Debian's
/// lcm-logger, re-runs through the detector and locator bit for bit (the
/// detector's request ids included, which the replay once left at 0).
#[test]
fn a_recorded_demo_replays_bit_for_bit() {
    let out = out_dir("demo-record");
    let log = out.join("bus.lcm");
    let (stdout, report) = demo(
        &[
            "--trials",
            "1",
            "--seed",
            "200",
            "--record",
            log.to_str().unwrap(),
        ],
        &out,
    );
    assert!(stdout.contains("bus log:"), "{stdout}");
    check_pick(&report["trials"][0]);
    let model = common::stack::model_path();
    let replay = common::stair(
        &[
            "replay",
            log.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
        ],
        &out,
    );
    let said = String::from_utf8_lossy(&replay.stdout);
    assert!(
        replay.status.success(),
        "{said}\n{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    // The pick's views and its locate request were all replayed.
    assert!(
        said.contains("locator: 1 requests re-located: 1 identical"),
        "{said}"
    );
    assert!(
        said.contains("identical: every replayed message matches the log bit for bit"),
        "{said}"
    );
}

#[test]
fn the_same_seed_gives_the_same_pick() {
    // The simulator runs in lockstep with the executive: the world waits
    // while the stack thinks, so the pick cannot depend on how fast the
    // processes (or this machine) run, nor on the trials run before it by
    // the same processes: the second trial of a run is the same pick as
    // its seed run alone.
    let runs: [(&str, &[&str]); 3] = [
        ("demo-same-seed-a", &["--trials", "1", "--seed", "200"]),
        ("demo-same-seed-b", &["--trials", "1", "--seed", "200"]),
        (
            "demo-same-seed-second",
            &["--object", "mug", "--trials", "2", "--seed", "199"],
        ),
    ];
    let picks: Vec<Vec<Value>> = runs
        .iter()
        .map(|(name, args)| {
            let out = out_dir(name);
            let (_, report) = demo(args, &out);
            report["trials"]
                .as_array()
                .expect("trials")
                .iter()
                .map(|t| {
                    let mut t = t.clone();
                    let fields = t.as_object_mut().expect("a trial is an object");
                    // Wall-clock times are the only things allowed to differ.
                    fields.remove("duration_s");
                    fields.remove("stages_s");
                    t
                })
                .collect()
        })
        .collect();
    assert_eq!(picks[0].len(), 1);
    // A grasp was attempted, so its point and the object's rise are compared
    // too, to the last bit.
    assert!(picks[0][0]["grasp_error_m"].is_f64(), "{:?}", picks[0]);
    assert_eq!(picks[0], picks[1]);
    assert_eq!(picks[2].len(), 2);
    assert_eq!(
        picks[2][1], picks[0][0],
        "trial 1 of a run against seed 200 alone"
    );
}

#[test]
fn a_grasp_that_came_down_on_the_object_is_tried_again_beside_it() {
    // Seed 327's stapler: the best grasp point lies beside the stapler, so
    // one finger comes down on its top and the hand closes on nothing; the
    // next hypothesis of a second look does the same.
    let pick = |name: &str, extra: &[&str]| -> (Value, String) {
        let out = out_dir(name);
        let mut args = vec!["--object", "stapler", "--trials", "1", "--seed", "327"];
        args.extend_from_slice(extra);
        let (_, report) = demo(&args, &out);
        let log = std::fs::read_to_string(out.join("demo.log")).expect("demo.log");
        (report["trials"][0].clone(), log)
    };
    let (without, _) = pick("demo-landing-off", &["--recentre-tries", "0"]);
    check_pick(&without);
    assert_eq!(
        without["outcome"], "slipped",
        "the case under test: {without}"
    );
    // The executive tells the landing from the approach stopping short and
    // grasps again, turned, then moved towards a finger: held.
    let (with, log) = pick("demo-landing-on", &[]);
    check_pick(&with);
    assert!(
        log.contains("came down on the object") && log.contains("the next moved grasp"),
        "{log}"
    );
    assert_eq!(with["outcome"], "succeeded", "{with}");
    assert_eq!(with["sim_lifted"], true, "{with}");
    assert_eq!(with["picked"], "stapler", "{with}");
}
