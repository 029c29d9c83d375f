//! Interop with Debian's lcm-logger and lcm-logplayer, and `stair log dump`.

mod common;

use common::{in_netns, json_lines, path_str, stair};
use lcm::log::LogWriter;
use lcm::Message;
use lcmtypes::stair::{arm_status_t, grasp_candidate_t, grasp_candidates_t, image_t};
use serde_json::{json, Value};

fn small_image(n: u8) -> image_t {
    let data: Vec<u8> = (0..32 * 24 * 3)
        .map(|i| (i as u8).wrapping_mul(n))
        .collect();
    image_t {
        utime: 1_000 + n as i64,
        camera: "wrist".into(),
        width: 32,
        height: 24,
        row_stride: 96,
        pixel_format: image_t::FORMAT_RGB8,
        num_bytes: data.len() as i32,
        data,
        ..Default::default()
    }
}

fn candidates() -> grasp_candidates_t {
    grasp_candidates_t {
        utime: 7,
        camera: "wrist".into(),
        grid_rows: 1,
        grid_cols: 2,
        probability: vec![vec![0.25, 0.75]],
        num_candidates: 1,
        candidates: vec![grasp_candidate_t {
            u: 10.0,
            v: 20.0,
            probability: 0.75,
            wrist_angle: 0.5,
            depth: f64::NAN,
        }],
        ..Default::default()
    }
}

fn status() -> arm_status_t {
    arm_status_t {
        robot: "stair1".into(),
        num_joints: 2,
        joint_names: vec!["j1".into(), "j2".into()],
        positions: vec![0.1, -0.2],
        velocities: vec![0.0, 0.0],
        efforts: vec![1.0, 2.0],
        state: arm_status_t::STATE_FAULT,
        fault_message: "joint 2 past its limit".into(),
        ..Default::default()
    }
}

/// (channel, type, message JSON) for a mix of message types.
fn sample_events() -> Vec<(String, &'static str, Value)> {
    vec![
        (
            "CAMERA".into(),
            image_t::TYPE_NAME,
            small_image(1).to_json(),
        ),
        (
            "GRASP_CANDIDATES".into(),
            grasp_candidates_t::TYPE_NAME,
            candidates().to_json(),
        ),
        (
            "STAIR1_STATUS".into(),
            arm_status_t::TYPE_NAME,
            status().to_json(),
        ),
        (
            "CAMERA".into(),
            image_t::TYPE_NAME,
            small_image(2).to_json(),
        ),
    ]
}

#[test]
fn a_log_written_by_lcm_logger_is_read_by_stair_log_dump() {
    let dir = common::tempdir();
    let input: String = sample_events()
        .iter()
        .map(|(c, t, m)| json!({"channel": c, "type": t, "message": m}).to_string() + "\n")
        .collect();
    std::fs::write(dir.path().join("in.jsonl"), input).unwrap();
    in_netns(
        r#"
        # Debian 1.3.1 lcm-logger documents -l but only accepts --lcm-url.
        lcm-logger -q -f --flush-interval=10 --lcm-url="$URL" logger.lcmlog &
        logger=$!
        sleep 1
        "$STAIR" bus publish in.jsonl
        sleep 1
        kill -INT $logger
        wait $logger
        "#,
        dir.path(),
    );
    let log = dir.path().join("logger.lcmlog");
    let out = stair(&["log", "dump", &path_str(&log)], dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let events = json_lines(&out.stdout);
    let expected = sample_events();
    assert_eq!(events.len(), expected.len(), "{events:#?}");
    for (got, (channel, ty, message)) in events.iter().zip(&expected) {
        assert_eq!(got["channel"], *channel);
        assert_eq!(got["type"], *ty);
        assert_eq!(&got["message"], message);
        assert!(
            got["utime"].as_i64().unwrap() > 1_600_000_000_000_000,
            "logger's receive time"
        );
    }

    let only_camera = stair(
        &["log", "dump", &path_str(&log), "--channel", "CAM.*"],
        dir.path(),
    );
    let events = json_lines(&only_camera.stdout);
    assert_eq!(events.len(), 2);
    assert!(events.iter().all(|e| e["channel"] == "CAMERA"));
}

#[test]
fn a_log_written_by_us_is_replayed_by_lcm_logplayer() {
    let dir = common::tempdir();
    let log = dir.path().join("ours.lcmlog");
    let mut big = small_image(3);
    // A 1 MB image: fragmented by udpm on replay.
    big.width = 640;
    big.height = 546;
    big.row_stride = 640 * 3;
    big.data = (0..640 * 546 * 3).map(|i| (i % 253) as u8).collect();
    big.num_bytes = big.data.len() as i32;
    let messages: Vec<(&str, Vec<u8>)> = vec![
        ("CAMERA", small_image(4).encode().unwrap()),
        ("STAIR1_STATUS", status().encode().unwrap()),
        ("CAMERA", big.encode().unwrap()),
        ("GRASP_CANDIDATES", candidates().encode().unwrap()),
    ];
    let mut w = LogWriter::create(&log).unwrap();
    for (i, (channel, bytes)) in messages.iter().enumerate() {
        w.write(1_000_000 + 10_000 * i as i64, channel, bytes)
            .unwrap();
    }
    w.close().unwrap();

    let out = in_netns(
        r#"
        "$STAIR" bus listen --count 4 --timeout 10 --ready-file ready > heard.jsonl &
        listener=$!
        for _ in $(seq 100); do [ -e ready ] && break; sleep 0.05; done
        lcm-logplayer -l "$URL" ours.lcmlog > /dev/null
        wait $listener
        cat heard.jsonl
        "#,
        dir.path(),
    );
    let heard = json_lines(&out.stdout);
    assert_eq!(heard.len(), messages.len(), "{heard:#?}");
    for (got, (channel, bytes)) in heard.iter().zip(&messages) {
        let t = lcmtypes::type_of(bytes).unwrap();
        assert_eq!(got["channel"], *channel);
        assert_eq!(got["type"], t.name);
        assert_eq!(got["message"], (t.decode_json)(bytes).unwrap());
    }
}

/// Byte offsets of each event in a log written by `LogWriter`.
fn event_offsets(log: &[u8]) -> Vec<usize> {
    log.windows(4)
        .enumerate()
        .filter(|(_, w)| *w == [0xED, 0xA1, 0xDA, 0x01])
        .map(|(i, _)| i)
        .collect()
}

#[test]
fn a_damaged_log_is_dumped_around_the_damage_and_unknown_types_are_kept() {
    let dir = common::tempdir();
    let log = dir.path().join("damaged.lcmlog");
    let mut w = LogWriter::create(&log).unwrap();
    for i in 0..6u8 {
        w.write(i as i64, "CAMERA", &small_image(i).encode().unwrap())
            .unwrap();
    }
    // A message of a type we do not know: listed, not dropped.
    w.write(6, "OTHER", &[1, 2, 3, 4, 5, 6, 7, 8, 42]).unwrap();
    w.write(7, "CAMERA", &small_image(7).encode().unwrap())
        .unwrap();
    w.close().unwrap();

    let mut bytes = std::fs::read(&log).unwrap();
    let offsets = event_offsets(&bytes);
    assert_eq!(offsets.len(), 8);
    // Smash the header of event 2 (its sync word and lengths) ...
    for b in &mut bytes[offsets[2]..offsets[2] + 30] {
        *b = 0x55;
    }
    // ... and cut the last event short, as a crash of the writer would.
    bytes.truncate(bytes.len() - 100);
    std::fs::write(&log, &bytes).unwrap();

    let out = stair(&["log", "dump", &path_str(&log)], dir.path());
    assert_eq!(
        out.status.code(),
        Some(1),
        "damage is signalled in the exit status"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("damaged at byte"), "{stderr}");
    let events = json_lines(&out.stdout);
    let utimes: Vec<i64> = events
        .iter()
        .map(|e| e["utime"].as_i64().unwrap())
        .collect();
    assert_eq!(utimes, [0, 1, 3, 4, 5, 6], "every intact event, in order");
    let unknown = &events[5];
    assert_eq!(unknown["type"], "unknown");
    assert_eq!(unknown["fingerprint"], "0x0102030405060708");
    assert_eq!(unknown["data"], "AQIDBAUGBwgq");
    assert_eq!(events[3]["message"], small_image(4).to_json());
}

#[test]
fn dump_of_a_missing_file_or_bad_regex_is_a_clear_error() {
    let dir = common::tempdir();
    let out = stair(&["log", "dump", "no-such.lcmlog"], dir.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("opening log no-such.lcmlog"));
    std::fs::write(dir.path().join("empty.lcmlog"), b"").unwrap();
    let out = stair(
        &["log", "dump", "empty.lcmlog", "--channel", "("],
        dir.path(),
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a valid regular expression"));
}

#[test]
fn dump_into_a_reader_that_stops_early_ends_quietly() {
    use std::io::Read;
    let dir = common::tempdir();
    let log = dir.path().join("long.lcmlog");
    let mut w = LogWriter::create(&log).unwrap();
    // Far more than a pipe buffer holds, so the dump is still writing when
    // the reader goes away (as with `stair log dump FILE | head`).
    for i in 0..2000 {
        w.write(i, "CAMERA", &small_image((i % 200) as u8).encode().unwrap())
            .unwrap();
    }
    w.close().unwrap();
    let mut child = std::process::Command::new(common::STAIR)
        .args(["log", "dump", &path_str(&log)])
        .current_dir(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 100];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    // The read end is closed here.
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
    assert!(!stderr.contains("Error"), "{stderr}");
    assert!(first.starts_with(b"{\"channel\":\"CAMERA\""));
}
