//! Scripted grasps from the objects' own grasp labels (no perception) on
//! both robots, judged as Sec. 6 judges a pick: lifted by about 0.3 m and
//! still in the hand after the hold. The debug test holds for 2 s; the
//! full 30 s hold is `stair bench sim --sweep` (release).
//!
//! Every class must succeed except those listed in `KNOWN_FAILURES`, each
//! with the reason; a class that starts failing, or a listed one that
//! starts succeeding, fails this test so the list stays true.

use kinematics::Robot;
use objects::ObjectClass;
use sim::pick::{placed_for_pick, run_pick, scene_for, PickOptions};
use sim::{ObjectSpec, SimOptions};

/// (robot, class, why it does not succeed).
const KNOWN_FAILURES: &[(&str, &str, &str)] = &[
    // Physically out of reach of the hand.
    ("stair1", "plate", "lying flat, its only part narrower than the hand is the rim, which the palm cannot clear"),
    ("stair2", "plate", "lying flat, the rim grasp needs the hand below the table edge the WAM cannot reach"),
    ("stair2", "bowl", "rim grasp from above: the three-finger pair lands on the curved rim and squeezes it out (Sec. 6.3)"),
    ("stair1", "keys", "a flat bunch 2-3 mm thick: the closing fingers pass over it"),
    ("stair2", "keys", "a flat bunch 2-3 mm thick: the closing fingers pass over it"),
];

fn known(robot: &str, class: ObjectClass) -> Option<&'static str> {
    KNOWN_FAILURES
        .iter()
        .find(|(r, c, _)| *r == robot && *c == class.name())
        .map(|(_, _, why)| *why)
}

fn sweep(robot: &str) -> Vec<(ObjectClass, bool, String)> {
    let r = Robot::load(robot).unwrap();
    let options = PickOptions {
        hold: 2.0,
        ..PickOptions::default()
    };
    ObjectClass::ALL
        .iter()
        .map(|&class| {
            let o = SimOptions::new(scene_for(class), ObjectSpec::Class(class), 1);
            match placed_for_pick(&r, &o, &options) {
                Ok((mut s, _)) => {
                    let rep = run_pick(&mut s, &options);
                    (class, rep.success, rep.reason)
                }
                Err(e) => (class, false, e.to_string()),
            }
        })
        .collect()
}

#[test]
fn scripted_grasps_succeed_except_where_physics_says_no() {
    let results: Vec<(&str, Vec<_>)> = std::thread::scope(|s| {
        let a = s.spawn(|| sweep("stair1"));
        let b = s.spawn(|| sweep("stair2"));
        vec![("stair1", a.join().unwrap()), ("stair2", b.join().unwrap())]
    });
    let mut surprises = Vec::new();
    for (robot, rows) in &results {
        let mut training = 0;
        let mut novel = 0;
        for (class, ok, reason) in rows {
            eprintln!(
                "{robot} {:16} {} {reason}",
                class.name(),
                if *ok { "ok" } else { "FAIL" }
            );
            match (ok, known(robot, *class)) {
                (true, None) => {
                    if class.is_training() {
                        training += 1
                    } else {
                        novel += 1
                    }
                }
                (false, None) => surprises.push(format!("{robot} {class} failed: {reason}")),
                (true, Some(_)) => surprises.push(format!(
                    "{robot} {class} now succeeds: take it off KNOWN_FAILURES"
                )),
                (false, Some(_)) => {}
            }
        }
        eprintln!(
            "{robot}: {training}/5 training, {novel}/{} novel",
            ObjectClass::novel().count()
        );
        // Every training class, and of the novel ones 12 (the floor)
        // on STAIR 1 and 13 on STAIR 2; KNOWN_FAILURES says why the rest
        // fail. (The martini glass slipped out of STAIR 2's fingers in the
        // lift while the wrist servo was soft.)
        let (t_min, n_min) = if *robot == "stair1" { (5, 12) } else { (5, 13) };
        assert!(training >= t_min, "{robot}: {training} training classes");
        assert!(novel >= n_min, "{robot}: {novel} novel classes");
    }
    assert!(surprises.is_empty(), "{}", surprises.join("\n"));
}

/// A tape roll, a coil and a bowl are labelled all the way round their
/// ring (any azimuth is as good a grasp): that region is one the hand
/// really holds, so a scripted pick at the side opposite the first label
/// lifts each of them on STAIR 1.
#[test]
fn round_objects_are_held_at_the_far_side_of_their_ring() {
    let r = Robot::load("stair1").unwrap();
    let options = PickOptions {
        hold: 2.0,
        ..PickOptions::default()
    };
    for class in [
        ObjectClass::DuctTape,
        ObjectClass::CoiledWire,
        ObjectClass::Bowl,
    ] {
        let o = SimOptions::new(scene_for(class), ObjectSpec::Class(class), 1);
        let (mut s, _) = placed_for_pick(&r, &o, &options).unwrap();
        let labels = &mut s.world.objects[0].model.grasps;
        // The first label, then the ring's chords from the next azimuth on.
        let opposite = labels[labels.len() / 2].clone();
        let first = labels[0].centre();
        let (a, b) = (
            first.y.atan2(first.x),
            opposite.centre().y.atan2(opposite.centre().x),
        );
        let apart = (a - b).rem_euclid(std::f64::consts::TAU).to_degrees();
        assert!((150.0..=210.0).contains(&apart), "{class}: {apart} degrees");
        *labels = vec![opposite];
        let rep = run_pick(&mut s, &options);
        assert!(rep.success, "{class} at the far side: {}", rep.reason);
    }
}
