//! Record and replay: the detector and locator nodes run as processes over
//! udpm (in a private network namespace) with Debian's lcm-logger recording
//! the bus; `stair replay` on that log reproduces every candidates and
//! hypotheses message bit for bit, and reports a log whose hypothesis was
//! changed by one bit, or that was cut short.

mod common;

use common::{in_netns, path_str, stair};
use lcm::log::{LogItem, LogReader};
use lcm::Message;
use lcmtypes::stair::{
    grasp_candidates_t, grasp_hypotheses_t, image_t, locate_request_t, pick_request_t,
};
use nalgebra::{Point3, Rotation3, Vector3};
use objects::scene::{labelled_scene, SceneOptions};

const MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../config/models/default.json"
);
const IMAGE_CHANNEL: &str = "STAIR1_WRIST_IMAGE";

/// Two views of one rendered scene, 60 degrees apart around the object, as
/// `stair eval-locate` builds them, as the wrist camera's `image_t`s; the
/// second also as a stereo camera's depth image (the renderer's exact
/// depth), which goes out first, as the simulator sends it.
fn two_views() -> (Vec<image_t>, image_t) {
    let mut depth = None;
    let opts = SceneOptions {
        clutter: (0, 0),
        ..Default::default()
    };
    let mut ls = labelled_scene(3, &[objects::ObjectClass::Mug], &opts).expect("a scene");
    // Scenes are built around the origin, which is STAIR 1's base; the
    // object goes to the middle of its table, inside the locator's grid.
    let shift = Vector3::new(0.35, 0.0, 0.0);
    for o in &mut ls.scene.objects {
        o.pose.append_translation_mut(&shift.into());
    }
    if let Some(t) = &mut ls.scene.table {
        t.centre = [t.centre[0] + shift.x, t.centre[1] + shift.y];
    }
    for l in &mut ls.scene.lights {
        match l {
            render::Light::Point { position, .. } => *position += shift,
            render::Light::Rect { centre, .. } => *centre += shift,
        }
    }
    let target = Point3::from(ls.object_pose.translation.vector) + shift;
    let eye0 = ls.camera.centre() + shift;
    let views = (0..2)
        .map(|v| {
            let az = (v as f64 - 0.5) * 60f64.to_radians();
            let eye = target + Rotation3::from_axis_angle(&Vector3::z_axis(), az) * (eye0 - target);
            let cam =
                camera::PinholeCamera::look_at(*ls.camera.intrinsics(), eye, target, Vector3::z())
                    .expect("a camera");
            let rendered = render::render(
                &ls.scene,
                &cam,
                &render::RenderOptions {
                    seed: v,
                    ..Default::default()
                },
            )
            .expect("rendering");
            let (w, h) = rendered.rgb.dimensions();
            let utime = 1_000_000 * (v as i64 + 1);
            if v == 1 {
                let data = rendered.depth.to_le_bytes();
                depth = Some(image_t {
                    utime,
                    camera: "wrist".into(),
                    width: w as i32,
                    height: h as i32,
                    row_stride: 4 * w as i32,
                    pixel_format: image_t::FORMAT_DEPTH_F32,
                    camera_model: cam.to_lcm(),
                    num_bytes: data.len() as i32,
                    data,
                });
            }
            let data = rendered.rgb.into_raw();
            image_t {
                utime,
                camera: "wrist".into(),
                width: w as i32,
                height: h as i32,
                row_stride: 3 * w as i32,
                pixel_format: image_t::FORMAT_RGB8,
                camera_model: cam.to_lcm(),
                num_bytes: data.len() as i32,
                data,
            }
        })
        .collect();
    (views, depth.expect("view 1 has depth"))
}

/// One `stair bus publish` line.
fn json_line<T: Message>(channel: &str, msg: &T) -> String {
    let bytes = msg.encode().expect("encoding");
    let t = lcmtypes::type_of(&bytes).expect("a stair type");
    let message = (t.decode_json)(&bytes).expect("its JSON view");
    serde_json::json!({"channel": channel, "type": t.name, "message": message}).to_string() + "\n"
}

/// The log's intact events as (offset, channel, data).
fn events(bytes: &[u8]) -> Vec<(u64, String, Vec<u8>)> {
    LogReader::from_bytes(bytes)
        .map(|item| item.expect("reading the log"))
        .filter_map(|item| match item {
            LogItem::Event(e) => Some((e.offset, e.channel, e.data)),
            LogItem::Damage { .. } => None,
        })
        .collect()
}

fn decoded<T: Message>(events: &[(u64, String, Vec<u8>)]) -> Vec<(u64, String, T)> {
    events
        .iter()
        .filter(|(_, _, d)| lcm::codec::peek_fingerprint(d) == Some(T::FINGERPRINT))
        .map(|(o, c, d)| (*o, c.clone(), T::decode(d).expect("decodes")))
        .collect()
}

fn replay(log: &std::path::Path, dir: &std::path::Path) -> (bool, String, String) {
    let out = stair(&["replay", &path_str(log), "--model", MODEL], dir);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_recorded_detector_and_locator_run_replays_bit_for_bit_and_changes_are_reported() {
    let dir = common::tempdir();
    let (views, depth) = two_views();
    let request = locate_request_t {
        utime: 1,
        request_id: 42,
        robot: "stair1".into(),
        num_images: 2,
        cameras: views.iter().map(|v| v.camera.clone()).collect(),
        image_utimes: views.iter().map(|v| v.utime).collect(),
        max_hypotheses: 5,
    };
    // The executive's pick request goes out before the views, as in a
    // demo: the detector stamps its id on what it publishes, and the replay
    // must stamp the same (it used to leave 0, and a demo's log never
    // replayed identically).
    let pick = pick_request_t {
        utime: 1,
        request_id: 42,
        robot: "stair1".into(),
        object_class: String::new(),
    };
    let mut input = json_line("PICK_REQUEST", &pick);
    input += &json_line(IMAGE_CHANNEL, &views[0]);
    input += &json_line(IMAGE_CHANNEL, &depth);
    input += &json_line(IMAGE_CHANNEL, &views[1]);
    input += &json_line("LOCATE_REQUEST", &request);
    std::fs::write(dir.path().join("in.jsonl"), input).unwrap();

    // `timeout` bounds every process, so that a lost message fails the test
    // instead of hanging it.
    in_netns(
        &format!(
            r#"
            lcm-logger -q -f --flush-interval=10 --lcm-url="$URL" rec.lcm &
            logger=$!
            timeout 50 "$STAIR" node detector --model '{MODEL}' --image-channel {IMAGE_CHANNEL} \
                --candidates-channel GRASP_CANDIDATES --ready-file det.ready --max-images 2 &
            det=$!
            timeout 50 "$STAIR" node locator --ready-file loc.ready --max-requests 1 &
            loc=$!
            for _ in $(seq 200); do
                [ -e det.ready ] && [ -e loc.ready ] && [ -e rec.lcm ] && break
                sleep 0.05
            done
            sleep 0.5
            "$STAIR" bus publish in.jsonl
            wait $det
            wait $loc
            # The locator's answer reaches the logger before it stops.
            sleep 0.5
            kill -INT $logger
            wait $logger
            "#
        ),
        dir.path(),
    );

    let log = dir.path().join("rec.lcm");
    let bytes = std::fs::read(&log).unwrap();
    let evs = events(&bytes);
    // The run did real work, so that "identical" means something.
    let candidates = decoded::<grasp_candidates_t>(&evs);
    assert_eq!(candidates.len(), 2, "two candidates messages in the log");
    assert!(
        candidates.iter().all(|(_, _, c)| c.request_id == 42),
        "the detector stamps the pick request's id"
    );
    assert!(
        candidates.iter().all(|(_, _, c)| c.num_candidates > 0),
        "both views have candidates"
    );
    assert_eq!(decoded::<image_t>(&evs).len(), 3);
    // The stereo view's candidates carry depths (the node's depth path),
    // the monocular view's none.
    let has_depth = |c: &grasp_candidates_t| c.candidates.iter().any(|k| k.depth.is_finite());
    assert!(
        !has_depth(&candidates[0].2),
        "{:?}",
        candidates[0].2.candidates
    );
    assert!(
        has_depth(&candidates[1].2),
        "{:?}",
        candidates[1].2.candidates
    );
    let hyps = decoded::<grasp_hypotheses_t>(&evs);
    assert_eq!(hyps.len(), 1);
    assert_eq!(hyps[0].2.request_id, 42);
    assert!(hyps[0].2.num_hypotheses > 0, "{:?}", hyps[0].2);

    let (ok, stdout, stderr) = replay(&log, dir.path());
    eprintln!("stair replay of the recorded log:\n{stdout}");
    assert!(ok, "{stdout}\n{stderr}");
    assert!(
        stdout.contains("detector: 2 images re-detected: 2 identical\n"),
        "{stdout}"
    );
    assert!(
        stdout.contains("locator: 1 requests re-located: 1 identical\n"),
        "{stdout}"
    );
    assert!(
        stdout.contains("identical: every replayed message"),
        "{stdout}"
    );

    // One bit of the best hypothesis's x (the last bit of the big-endian
    // double): 1 ulp. Data: fingerprint, utime, request_id, num_images,
    // num_hypotheses, then position[0].
    let (offset, channel, _) = &hyps[0];
    assert_eq!(evs.last().map(|e| e.0), Some(*offset), "the answer is last");
    let x_at = *offset as usize + 28 + channel.len() + 8 + 8 + 8 + 4 + 4;
    let mut changed = bytes.clone();
    changed[x_at + 7] ^= 1;
    let bad = dir.path().join("changed.lcm");
    std::fs::write(&bad, &changed).unwrap();
    let x = hyps[0].2.hypotheses[0].position[0];
    let (ok, stdout, stderr) = replay(&bad, dir.path());
    eprintln!("stair replay of the changed log:\n{stdout}{stderr}");
    assert!(!ok, "a changed hypothesis must fail the replay: {stdout}");
    assert!(
        stdout.contains("locator: 1 requests re-located: 0 identical, 1 different"),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!(
            "differs first at hypotheses[0].position[0]: logged {:?} (bits 0x{:016x}), replayed {:?} (bits 0x{:016x})",
            f64::from_bits(x.to_bits() ^ 1),
            x.to_bits() ^ 1,
            x,
            x.to_bits()
        )),
        "{stdout}"
    );
    assert!(stderr.contains("not identical: 1 differences"), "{stderr}");

    // Cut inside the last event (the locator's answer): the damage is
    // reported, the rest is still replayed, and the replay fails.
    let cut = dir.path().join("cut.lcm");
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    let (ok, stdout, stderr) = replay(&cut, dir.path());
    eprintln!("stair replay of the cut log:\n{stdout}{stderr}");
    assert!(!ok, "a cut log must fail the replay: {stdout}");
    assert!(stderr.contains("damaged at byte"), "{stderr}");
    assert!(
        stdout.contains("detector: 2 images re-detected: 2 identical\n"),
        "{stdout}"
    );
    assert!(stdout.contains("1 damaged regions"), "{stdout}");
}

#[test]
fn a_log_with_nothing_to_replay_is_refused() {
    let dir = common::tempdir();
    let log = dir.path().join("empty.lcm");
    let mut w = lcm::log::LogWriter::create(&log).unwrap();
    w.write(1, "OTHER", b"not a stair message").unwrap();
    w.close().unwrap();
    let (ok, stdout, stderr) = replay(&log, dir.path());
    assert!(!ok, "{stdout}");
    assert!(stderr.contains("nothing to replay"), "{stderr}");
    let (ok, _, stderr) = replay(&dir.path().join("missing.lcm"), dir.path());
    assert!(!ok);
    assert!(stderr.contains("opening log"), "{stderr}");
}
