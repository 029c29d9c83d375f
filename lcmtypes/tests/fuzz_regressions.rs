//! Regression tests for the `decode` fuzz target (tests/fuzz, see its
//! README.md): every input kept under tests/fuzz/regressions/decode/ and
//! tests/fuzz/seeds/decode/, and hand-made nasty inputs, go through exactly
//! the fuzz target's checks (its `decode_check` module, included below).

#[path = "../../tests/fuzz/src/decode_check.rs"]
mod decode_check;

use std::path::PathBuf;

use decode_check::{check_input, input_for_body, typed_check_for, Summary, TYPED};
use lcmtypes::{stair, DecodeError, Message, ALL_TYPES};
use serde_json::Value;

const REJECTED: Summary = Summary {
    decoded: 0,
    rejected: 1,
};
const DECODED: Summary = Summary {
    decoded: 1,
    rejected: 0,
};

/// The files in tests/fuzz/`sub`, sorted by name.
fn files(sub: &str) -> Vec<(String, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fuzz")
        .join(sub);
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()))
        .map(|entry| {
            let path = entry.expect("directory entry").path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&path).expect("readable file"))
        })
        .filter(|(name, _)| !name.starts_with('.') && !name.ends_with(".md"))
        .collect();
    out.sort();
    assert!(!out.is_empty(), "no files in {}", dir.display());
    out
}

// The hand-made inputs below are built from typed messages (other fields
// left at their defaults) and then damaged: a length field is found by a
// byte pattern that occurs once (the field's value followed by distinctive
// content) and overwritten. So they keep working when fields are added to
// the .lcm files; only the patched fields' order is assumed.

/// The offset of the only occurrence of `pattern` in `bytes`.
fn find_unique(bytes: &[u8], pattern: &[u8]) -> usize {
    let hits: Vec<usize> = bytes
        .windows(pattern.len())
        .enumerate()
        .filter(|(_, w)| *w == pattern)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(hits.len(), 1, "pattern {pattern:02x?} in {bytes:02x?}");
    hits[0]
}

/// Big-endian bytes of the values, concatenated (a search pattern).
macro_rules! be {
    ($($x:expr),* $(,)?) => {{
        let mut v: Vec<u8> = Vec::new();
        $( v.extend_from_slice(&$x.to_be_bytes()); )*
        v
    }};
}

/// `message` with the i32 at `at` set to `value`.
fn patched(message: &[u8], at: usize, value: i32) -> Vec<u8> {
    let mut m = message.to_vec();
    m[at..at + 4].copy_from_slice(&value.to_be_bytes());
    m
}

fn encode<T: Message>(m: &T) -> Vec<u8> {
    m.encode().expect("the sample encodes")
}

/// A whole message (fingerprint first) through the fuzz checks.
fn check_message(message: &[u8]) -> Summary {
    let t = lcmtypes::type_of(message).expect("a registered fingerprint");
    check_input(&input_for_body(t.name, &message[8..]))
}

/// `message` must pass the fuzz checks and be rejected with an error
/// matching `expected`.
fn expect_err(message: &[u8], expected: fn(&DecodeError) -> bool) {
    assert_eq!(check_message(message), REJECTED, "{message:02x?}");
    let t = lcmtypes::type_of(message).unwrap();
    let e = (t.decode_json)(message).unwrap_err();
    assert!(expected(&e), "{}: unexpected error {e:?}", t.name);
}

/// `message` must pass the fuzz checks and decode; returns its JSON.
fn expect_ok(message: &[u8]) -> Value {
    assert_eq!(check_message(message), DECODED, "{message:02x?}");
    (lcmtypes::type_of(message).unwrap().decode_json)(message).unwrap()
}

fn any_error(_: &DecodeError) -> bool {
    true
}

fn exceeds(e: &DecodeError) -> bool {
    matches!(e, DecodeError::LengthExceedsBuffer { .. })
}

fn negative(e: &DecodeError) -> bool {
    matches!(e, DecodeError::NegativeLength { length, .. } if *length < 0)
}

fn image() -> Vec<u8> {
    encode(&stair::image_t {
        camera: "wrist".into(),
        width: 2,
        height: 1,
        row_stride: 2,
        num_bytes: 2,
        data: vec![0xa5, 0x5a],
        ..Default::default()
    })
}

fn pick_request() -> Vec<u8> {
    encode(&stair::pick_request_t {
        robot: "s1".into(),
        object_class: "mug".into(),
        ..Default::default()
    })
}

fn arm_status() -> Vec<u8> {
    encode(&stair::arm_status_t {
        robot: "stair1".into(),
        num_joints: 2,
        joint_names: vec!["shoulder".into(), "elbow".into()],
        positions: vec![0.1, -1.2],
        velocities: vec![0.0, 0.5],
        efforts: vec![1.5, 2.5],
        ..Default::default()
    })
}

/// A 2x3 grid and one candidate.
fn candidates() -> Vec<u8> {
    encode(&stair::grasp_candidates_t {
        camera: "left".into(),
        grid_rows: 2,
        grid_cols: 3,
        probability: vec![vec![0.1, 0.2, 0.3], vec![0.4, 0.5, 0.6]],
        num_candidates: 1,
        candidates: vec![stair::grasp_candidate_t {
            u: 1234.5,
            ..Default::default()
        }],
        ..Default::default()
    })
}

/// A 0x0 grid and one candidate.
fn candidates_no_grid() -> Vec<u8> {
    encode(&stair::grasp_candidates_t {
        num_candidates: 1,
        candidates: vec![stair::grasp_candidate_t {
            u: 1234.5,
            ..Default::default()
        }],
        ..Default::default()
    })
}

fn trajectory() -> Vec<u8> {
    encode(&stair::joint_trajectory_t {
        robot: "stair1".into(),
        num_joints: 1,
        joint_names: vec!["j0".into()],
        num_points: 1,
        points: vec![stair::trajectory_point_t {
            time_from_start: 42.25,
            num_joints: 1,
            positions: vec![0.375],
            velocities: vec![0.625],
        }],
        ..Default::default()
    })
}

fn hypotheses() -> Vec<u8> {
    encode(&stair::grasp_hypotheses_t {
        num_hypotheses: 2,
        hypotheses: vec![
            stair::grasp_hypothesis_t {
                position: [0.375, 0.0, 1.0],
                ..Default::default()
            },
            Default::default(),
        ],
        ..Default::default()
    })
}

/// Valid encodings: every type's default, and the samples above.
fn samples() -> Vec<Vec<u8>> {
    macro_rules! defaults {
        ($($t:ident),*) => { vec![$( encode(&stair::$t::default()) ),*] };
    }
    let mut out = defaults!(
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
    out.extend([
        image(),
        pick_request(),
        arm_status(),
        candidates(),
        candidates_no_grid(),
        trajectory(),
        hypotheses(),
    ]);
    out
}

#[test]
fn every_type_has_a_typed_check() {
    assert_eq!(TYPED.len(), ALL_TYPES.len());
    for t in ALL_TYPES {
        assert!(
            typed_check_for(t.name).is_some(),
            "{} has no entry in decode_check::TYPED",
            t.name
        );
    }
}

#[test]
fn regression_files_pass_the_fuzz_checks() {
    for (name, input) in files("regressions/decode") {
        eprintln!("{name}: {:?}", check_input(&input));
    }
}

#[test]
fn seed_files_pass_the_fuzz_checks() {
    // Seeds are valid encodings when written (make_seeds checks that); after
    // a change to the .lcm files they may no longer decode, which is fine for
    // a seed, so only the checks are asserted here.
    for (name, input) in files("seeds/decode") {
        eprintln!("{name}: {:?}", check_input(&input));
    }
}

#[test]
fn valid_messages_decode_and_every_truncation_is_rejected() {
    for message in samples() {
        let name = lcmtypes::type_of(&message).unwrap().name;
        assert_eq!(check_message(&message), DECODED, "{name}");
        let input = input_for_body(name, &message[8..]);
        // Cut short at each byte: always an error, never a panic.
        for cut in 1..input.len() {
            assert_eq!(check_input(&input[..cut]), REJECTED, "{name} cut at {cut}");
        }
        // One byte too many.
        let mut longer = input.clone();
        longer.push(0);
        assert_eq!(check_input(&longer), REJECTED, "{name} plus a byte");
        // The raw layout, fingerprint included: decoded as the type the
        // selector picks (wrong unless it happens to match) and as the type
        // the fingerprint names.
        let mut raw = vec![0x80];
        raw.extend_from_slice(&message);
        for selector in 0x80..=0xff_u8 {
            raw[0] = selector;
            assert_eq!(
                check_input(&raw).decoded,
                1,
                "{name} raw, selector {selector}"
            );
        }
        for cut in 1..raw.len() {
            assert_eq!(
                check_input(&raw[..cut]).decoded,
                0,
                "{name} raw cut at {cut}"
            );
        }
    }
}

#[test]
fn empty_and_short_inputs() {
    assert_eq!(check_input(&[]), Summary::default());
    for selector in 0..=255u8 {
        assert_eq!(check_input(&[selector]).decoded, 0);
    }
    // Raw layout, fewer than 8 bytes: TooShort.
    let e = (ALL_TYPES[0].decode_json)(&[1, 2, 3]).unwrap_err();
    assert!(matches!(e, DecodeError::TooShort { len: 3, .. }), "{e:?}");
}

#[test]
fn byte_array_lengths_huge_negative_and_wrong() {
    let m = image();
    let at = find_unique(&m, &[0, 0, 0, 2, 0xa5, 0x5a]);
    expect_ok(&m);
    for n in [i32::MAX, i32::MAX - 1, 1 << 24] {
        expect_err(&patched(&m, at, n), exceeds);
    }
    for n in [-1, -2, i32::MIN] {
        expect_err(&patched(&m, at, n), negative);
    }
    for n in [0, 1, 3] {
        expect_err(&patched(&m, at, n), any_error);
    }
}

#[test]
fn a_large_image_round_trips() {
    let data: Vec<u8> = (0..(1 << 20)).map(|i: u32| (i * 31 % 256) as u8).collect();
    let m = encode(&stair::image_t {
        num_bytes: data.len() as i32,
        data,
        ..Default::default()
    });
    let json = expect_ok(&m);
    assert_eq!(json["num_bytes"], 1 << 20);
}

#[test]
fn string_lengths_and_contents() {
    let m = pick_request();
    let at = find_unique(&m, &[0, 0, 0, 3, b's', b'1', 0]);
    expect_ok(&m);
    for n in [0, -1, i32::MIN] {
        expect_err(&patched(&m, at, n), |e| {
            matches!(e, DecodeError::BadStringLength { .. })
        });
    }
    for n in [i32::MAX, 1 << 30, 1000] {
        expect_err(&patched(&m, at, n), |e| {
            matches!(e, DecodeError::Truncated { .. })
        });
    }
    let mut unterminated = m.clone();
    unterminated[at + 6] = b'x';
    expect_err(&unterminated, |e| {
        matches!(e, DecodeError::StringNotTerminated { .. })
    });
    let mut not_utf8 = m.clone();
    not_utf8[at + 4..at + 6].copy_from_slice(b"\xff\xfe");
    expect_err(&not_utf8, |e| {
        matches!(e, DecodeError::StringNotUtf8 { .. })
    });
    // F1 (see tests/fuzz/README.md): a NUL inside the string. Whether the
    // decoder rejects it or the encoder accepts it, the fuzz checks pass.
    let mut inner_nul = m.clone();
    inner_nul[at + 4] = 0;
    check_message(&inner_nul);
}

#[test]
fn arrays_sharing_one_length_field() {
    let m = arm_status();
    let at = find_unique(&m, &[be!(2i32, 9i32).as_slice(), b"shoulder"].concat());
    expect_ok(&m);
    expect_ok(&encode(&stair::arm_status_t::default()));
    for n in [i32::MAX, 1 << 20] {
        expect_err(&patched(&m, at, n), exceeds);
    }
    expect_err(&patched(&m, at, -1), negative);
    // One joint too many or too few: names and doubles misread.
    for n in [0, 1, 3] {
        expect_err(&patched(&m, at, n), any_error);
    }
}

#[test]
fn two_dimensional_array_dimensions() {
    let m = candidates();
    let rows = find_unique(&m, &be!(2i32, 3i32, 0.1f32));
    let cols = rows + 4;
    expect_ok(&m);
    let grid = |r: i32, c: i32| patched(&patched(&m, rows, r), cols, c);
    for (r, c) in [(i32::MAX, i32::MAX), (1 << 16, 1 << 16), (2, i32::MAX)] {
        expect_err(&grid(r, c), exceeds);
    }
    for (r, c) in [(-1, 3), (i32::MIN, 0), (1, -1), (2, i32::MIN)] {
        expect_err(&grid(r, c), negative);
    }
    // A 3x3 or 2x2 grid where 2x3 was written: the floats are misread.
    expect_err(&grid(3, 3), any_error);
    expect_err(&grid(2, 2), any_error);

    let num = find_unique(&m, &be!(1i32, 1234.5f64));
    expect_err(&patched(&m, num, i32::MAX), exceeds);
    expect_err(&patched(&m, num, -5), negative);
    expect_err(&patched(&m, num, 2), any_error);

    // With no grid bytes: the column count is never used, whatever it is;
    // rows of nothing take no bytes, and their count has its own bound.
    let m = candidates_no_grid();
    let rows = find_unique(&m, &be!(0i32, 0i32, 1i32, 1234.5f64));
    let cols = rows + 4;
    let grid = |r: i32, c: i32| patched(&patched(&m, rows, r), cols, c);
    expect_ok(&grid(0, -1));
    expect_ok(&grid(0, i32::MAX));
    let json = expect_ok(&grid(4, 0));
    assert_eq!(json["probability"], serde_json::json!([[], [], [], []]));
    let limit = lcm_codec::MAX_EMPTY_ELEMENTS as i32;
    let json = expect_ok(&grid(limit, 0));
    assert_eq!(
        json["probability"].as_array().unwrap().len(),
        limit as usize
    );
    for r in [limit + 1, i32::MAX] {
        expect_err(&grid(r, 0), |e| {
            matches!(e, DecodeError::TooManyEmptyElements { .. })
        });
    }
    expect_err(&grid(-1, 0), negative);
}

#[test]
fn nested_variable_length_structs() {
    let m = trajectory();
    expect_ok(&m);
    let points = find_unique(&m, &be!(1i32, 42.25f64));
    let joints = find_unique(&m, &be!(1i32, 0.375f64));
    for at in [points, joints] {
        expect_err(&patched(&m, at, i32::MAX), exceeds);
        expect_err(&patched(&m, at, -1), negative);
        expect_err(&patched(&m, at, i32::MIN), negative);
        expect_err(&patched(&m, at, 2), any_error);
    }
    // A point with no joints.
    expect_ok(&encode(&stair::joint_trajectory_t {
        num_points: 1,
        points: vec![Default::default()],
        ..Default::default()
    }));

    let m = hypotheses();
    expect_ok(&m);
    let at = find_unique(&m, &be!(2i32, 0.375f64));
    expect_err(&patched(&m, at, i32::MAX), exceeds);
    expect_err(&patched(&m, at, 3), any_error);
    for n in [-1, i32::MIN] {
        expect_err(&patched(&m, at, n), negative);
    }
}

#[test]
fn non_finite_floats_survive_the_json_round_trip() {
    for bits in [
        f64::NAN.to_bits(),
        0x7ff0_0000_0000_0001, // signalling NaN
        0xfff8_dead_beef_0000, // negative NaN with a payload
        f64::INFINITY.to_bits(),
        f64::NEG_INFINITY.to_bits(),
        (-0.0f64).to_bits(),
        1, // smallest subnormal
        f64::MAX.to_bits(),
    ] {
        let m = encode(&stair::camera_model_t {
            fx: f64::from_bits(bits),
            ..Default::default()
        });
        let json = expect_ok(&m);
        if f64::from_bits(bits).is_finite() {
            assert_eq!(json["fx"].as_f64().map(f64::to_bits), Some(bits));
        } else {
            assert!(json["fx"].is_null());
        }
    }
}

#[test]
fn every_byte_of_every_sample_overwritten() {
    // Cheap, deterministic mutation: each byte of each sample set to 0x00,
    // 0xff and 0x80, through the fuzz checks.
    for message in samples() {
        let name = lcmtypes::type_of(&message).unwrap().name;
        let input = input_for_body(name, &message[8..]);
        for i in 1..input.len() {
            for v in [0x00, 0xff, 0x80] {
                let mut m = input.clone();
                m[i] = v;
                check_input(&m);
            }
        }
    }
}
