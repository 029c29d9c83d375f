//! Writes the seed corpora: `seeds/decode/` (a default and a filled message
//! of every type, in the `decode` target's input layout) and
//! `seeds/log_reader/` (small logs written by liblcm through `LogWriter`).
//!
//!     cargo run --manifest-path tests/fuzz/Cargo.toml --example make_seeds
//!
//! Seeds are kept small (well under 4 KiB) so that libFuzzer's default
//! `-max_len` stays small; larger inputs are covered by the regression tests.

use std::fs;
use std::path::{Path, PathBuf};

use lcm::log::LogWriter;
use lcmtypes::{stair, Message};
use stair_fuzz::decode_check;

fn pose() -> stair::pose_t {
    stair::pose_t {
        position: [0.5, -0.25, 1.0],
        orientation: [0.9238795325112867, 0.0, 0.3826834323650898, 0.0],
    }
}

fn camera_model() -> stair::camera_model_t {
    stair::camera_model_t {
        fx: 525.0,
        fy: 525.5,
        cx: 319.5,
        cy: 239.5,
        pose: pose(),
    }
}

fn hypothesis() -> stair::grasp_hypothesis_t {
    stair::grasp_hypothesis_t {
        position: [0.4, 0.1, 0.05],
        log_likelihood: -3.25,
        orientation: [1.0, 0.0, 0.0, 0.0],
        wrist_angle: 0.7,
        num_views: 3,
    }
}

fn point(t: f64) -> stair::trajectory_point_t {
    stair::trajectory_point_t {
        time_from_start: t,
        num_joints: 3,
        positions: vec![t, -t, 0.5],
        velocities: vec![0.1, f64::NAN, -0.0],
    }
}

/// (file stem, encoded message) for every type, default and filled.
fn messages() -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut add = |stem: &str, bytes: Vec<u8>| out.push((stem.to_owned(), bytes));
    macro_rules! defaults {
        ($($t:ident),*) => {
            $( add(concat!(stringify!($t), "-default"),
                   stair::$t::default().encode().expect("default encodes")); )*
        };
    }
    defaults!(
        arm_status_t,
        camera_model_t,
        grasp_candidate_t,
        grasp_candidates_t,
        grasp_hypotheses_t,
        grasp_hypothesis_t,
        gripper_command_t,
        image_t,
        joint_trajectory_t,
        pick_request_t,
        pick_result_t,
        pose_t,
        trajectory_point_t
    );
    let enc = |m: &dyn Fn() -> Result<Vec<u8>, lcmtypes::EncodeError>| m().expect("encodes");

    add(
        "arm_status_t-filled",
        enc(&|| {
            stair::arm_status_t {
                utime: 1_700_000_000_000_000,
                robot: "stair1".into(),
                num_joints: 2,
                joint_names: vec!["shoulder".into(), "elbow".into()],
                positions: vec![0.1, -1.2],
                velocities: vec![0.0, 0.5],
                efforts: vec![1.5, f64::INFINITY],
                gripper_opening: 0.04,
                state: stair::arm_status_t::STATE_FAULT,
                fault_message: "joint limit: élbow".into(),
                plan_id: 42,
            }
            .encode()
        }),
    );
    add("camera_model_t-filled", enc(&|| camera_model().encode()));
    add(
        "grasp_candidate_t-filled",
        enc(&|| {
            stair::grasp_candidate_t {
                u: 100.5,
                v: 80.25,
                probability: 0.875,
                wrist_angle: -1.5,
                ..Default::default()
            }
            .encode()
        }),
    );
    add(
        "grasp_candidates_t-filled",
        enc(&|| {
            stair::grasp_candidates_t {
                utime: 5,
                image_utime: 4,
                camera: "wrist".into(),
                camera_model: camera_model(),
                image_width: 640,
                image_height: 480,
                request_id: 7,
                model: "mug".into(),
                patch_width: 10,
                patch_height: 10,
                grid_rows: 2,
                grid_cols: 3,
                probability: vec![vec![0.1, 0.2, 0.3], vec![0.4, f32::NAN, 1.0]],
                num_candidates: 2,
                candidates: vec![
                    stair::grasp_candidate_t {
                        u: 1.5,
                        v: 2.5,
                        probability: 0.9,
                        wrist_angle: 0.3,
                        ..Default::default()
                    },
                    stair::grasp_candidate_t::default(),
                ],
            }
            .encode()
        }),
    );
    add(
        "grasp_hypotheses_t-filled",
        enc(&|| {
            stair::grasp_hypotheses_t {
                utime: 9,
                request_id: 7,
                num_images: 4,
                num_hypotheses: 2,
                hypotheses: vec![hypothesis(), stair::grasp_hypothesis_t::default()],
            }
            .encode()
        }),
    );
    add("grasp_hypothesis_t-filled", enc(&|| hypothesis().encode()));
    add(
        "gripper_command_t-filled",
        enc(&|| {
            stair::gripper_command_t {
                utime: 3,
                robot: "stair2".into(),
                opening: 0.0,
                max_force: 20.0,
            }
            .encode()
        }),
    );
    add(
        "image_t-filled",
        enc(&|| {
            let data: Vec<u8> = (0..4 * 3 * 3).map(|i| (i * 37 % 251) as u8).collect();
            stair::image_t {
                utime: 11,
                camera: "stereo_left".into(),
                width: 4,
                height: 3,
                row_stride: 12,
                pixel_format: stair::image_t::FORMAT_RGB8,
                camera_model: camera_model(),
                num_bytes: data.len() as i32,
                data,
            }
            .encode()
        }),
    );
    add(
        "joint_trajectory_t-filled",
        enc(&|| {
            stair::joint_trajectory_t {
                utime: 12,
                plan_id: 99,
                robot: "stair1".into(),
                num_joints: 3,
                joint_names: vec!["a".into(), "b".into(), "".into()],
                num_points: 2,
                points: vec![point(0.0), point(1.5)],
            }
            .encode()
        }),
    );
    add(
        "pick_request_t-filled",
        enc(&|| {
            stair::pick_request_t {
                utime: 13,
                request_id: -1,
                robot: "stair1".into(),
                object_class: "mug".into(),
            }
            .encode()
        }),
    );
    add(
        "pick_result_t-filled",
        enc(&|| {
            stair::pick_result_t {
                utime: 14,
                request_id: 7,
                outcome: stair::pick_result_t::OUTCOME_SLIPPED,
                message: "slipped after lift".into(),
                grasp: hypothesis(),
                duration: 12.5,
            }
            .encode()
        }),
    );
    add("pose_t-filled", enc(&|| pose().encode()));
    add("trajectory_point_t-filled", enc(&|| point(2.0).encode()));
    out
}

fn type_name_of(message: &[u8]) -> &'static str {
    lcmtypes::type_of(message).expect("a registered type").name
}

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    let path = dir.join(name);
    fs::write(&path, bytes).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("seeds");
    let decode_dir = root.join("decode");
    let log_dir = root.join("log_reader");
    fs::create_dir_all(&decode_dir).unwrap();
    fs::create_dir_all(&log_dir).unwrap();

    let messages = messages();
    for (stem, bytes) in &messages {
        let input = decode_check::input_for_body(type_name_of(bytes), &bytes[8..]);
        let summary = decode_check::check_input(&input);
        assert_eq!(summary.decoded, 1, "seed {stem} does not decode");
        write(&decode_dir, stem, &input);
    }

    // Logs through liblcm's own writer. Each stays under 4 KiB.
    let tmp = std::env::temp_dir().join(format!("stair-fuzz-seeds-{}", std::process::id()));
    let write_log = |name: &str, events: &[(i64, &str, &[u8])]| {
        let mut w = LogWriter::create(&tmp).expect("create log");
        for &(utime, channel, data) in events {
            w.write(utime, channel, data).expect("write event");
        }
        w.close().expect("close log");
        let bytes = fs::read(&tmp).unwrap();
        stair_fuzz::log_check::check_input(&bytes);
        write(&log_dir, name, &bytes);
    };
    let by_stem = |stem: &str| -> &[u8] {
        &messages
            .iter()
            .find(|(s, _)| s == stem)
            .expect("known seed")
            .1
    };
    write_log("empty.lcmlog", &[]);
    write_log("one-empty-event.lcmlog", &[(0, "X", b"")]);
    write_log(
        "status-and-commands.lcmlog",
        &[
            (
                1_700_000_000_000_000,
                "STAIR1_STATUS",
                by_stem("arm_status_t-filled"),
            ),
            (
                1_700_000_000_010_000,
                "STAIR1_GRIPPER",
                by_stem("gripper_command_t-filled"),
            ),
            (
                1_700_000_000_020_000,
                "PICK_REQUEST",
                by_stem("pick_request_t-filled"),
            ),
            (
                1_700_000_000_030_000,
                "STAIR1_STATUS",
                by_stem("arm_status_t-default"),
            ),
        ],
    );
    write_log(
        "images-and-grasps.lcmlog",
        &[
            (10, "STAIR1_WRIST_CAMERA", by_stem("image_t-filled")),
            (20, "GRASP_CANDIDATES", by_stem("grasp_candidates_t-filled")),
            (30, "GRASP_HYPOTHESES", by_stem("grasp_hypotheses_t-filled")),
            (40, "PICK_RESULT", by_stem("pick_result_t-filled")),
        ],
    );
    let long_channel = "C".repeat(999);
    write_log(
        "longest-channel.lcmlog",
        &[
            (-1, &long_channel, b"\xed\xa1\xda\x01"),
            (i64::MAX, "Y", b""),
        ],
    );
    let _ = fs::remove_file(&tmp);
    println!(
        "wrote {} decode seeds to {} and 5 logs to {}",
        messages.len(),
        decode_dir.display(),
        log_dir.display()
    );
}
