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

fn type_info(name: &str) -> &'static lcmtypes::TypeInfo {
    ALL_TYPES
        .iter()
        .find(|t| t.name == name)
        .unwrap_or_else(|| panic!("{name} is not registered"))
}

/// Big-endian field builder for hand-made message bodies.
#[derive(Default)]
struct Body(Vec<u8>);

impl Body {
    fn i8(mut self, x: i8) -> Self {
        self.0.extend_from_slice(&x.to_be_bytes());
        self
    }
    fn i32(mut self, x: i32) -> Self {
        self.0.extend_from_slice(&x.to_be_bytes());
        self
    }
    fn i64(mut self, x: i64) -> Self {
        self.0.extend_from_slice(&x.to_be_bytes());
        self
    }
    fn f64s(mut self, n: usize) -> Self {
        for i in 0..n {
            self.0.extend_from_slice(&(i as f64 * 0.5).to_be_bytes());
        }
        self
    }
    fn f32s(mut self, n: usize) -> Self {
        for i in 0..n {
            self.0.extend_from_slice(&(i as f32 * 0.25).to_be_bytes());
        }
        self
    }
    /// A well-formed LCM string.
    fn str(self, s: &str) -> Self {
        let mut b = self.i32(s.len() as i32 + 1);
        b.0.extend_from_slice(s.as_bytes());
        b.0.push(0);
        b
    }
    fn raw(mut self, bytes: &[u8]) -> Self {
        self.0.extend_from_slice(bytes);
        self
    }
}

/// The whole message (fingerprint + body) of `type_name`.
fn message(type_name: &str, body: &Body) -> Vec<u8> {
    let mut m = type_info(type_name).fingerprint.to_be_bytes().to_vec();
    m.extend_from_slice(&body.0);
    m
}

/// `body` must go through the fuzz checks and be rejected with an error
/// matching `expected`.
fn expect_err(type_name: &str, body: Body, expected: fn(&DecodeError) -> bool) {
    let summary = check_input(&input_for_body(type_name, &body.0));
    assert_eq!(summary, REJECTED, "{type_name}: {:02x?}", body.0);
    let e = (type_info(type_name).decode_json)(&message(type_name, &body)).unwrap_err();
    assert!(expected(&e), "{type_name}: unexpected error {e:?}");
}

/// `body` must go through the fuzz checks and decode; returns its JSON.
fn expect_ok(type_name: &str, body: Body) -> Value {
    let summary = check_input(&input_for_body(type_name, &body.0));
    assert_eq!(summary, DECODED, "{type_name}: {:02x?}", body.0);
    (type_info(type_name).decode_json)(&message(type_name, &body)).unwrap()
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
fn seeds_decode_and_every_truncation_is_rejected() {
    let seeds = files("seeds/decode");
    assert!(seeds.len() >= ALL_TYPES.len());
    for (name, input) in seeds {
        assert_eq!(check_input(&input), DECODED, "seed {name}");
        // Cut short at each byte of the body (and of the fingerprint, in the
        // raw layout): always an error, never a panic.
        for cut in 1..input.len() {
            assert_eq!(check_input(&input[..cut]), REJECTED, "seed {name} cut at {cut}");
        }
        // One byte too many.
        let mut longer = input.clone();
        longer.push(0);
        assert_eq!(check_input(&longer), REJECTED, "seed {name} plus a byte");
        // The raw layout, with the fingerprint: decoded as the type named by
        // the selector (wrong unless it happens to match) and as the type
        // its fingerprint names.
        let t = &ALL_TYPES[input[0] as usize];
        let mut raw = vec![0x80];
        raw.extend_from_slice(&t.fingerprint.to_be_bytes());
        raw.extend_from_slice(&input[1..]);
        for selector in 0x80..=0xff_u8 {
            raw[0] = selector;
            let summary = check_input(&raw);
            assert_eq!(summary.decoded, 1, "seed {name} raw with selector {selector}");
        }
        for cut in 1..raw.len() {
            assert_eq!(check_input(&raw[..cut]).decoded, 0, "seed {name} raw cut at {cut}");
        }
    }
}

#[test]
fn empty_and_short_inputs() {
    assert_eq!(check_input(&[]), Summary::default());
    for selector in 0..=255u8 {
        let s = check_input(&[selector]);
        assert_eq!(s.decoded, 0);
    }
    // Raw layout, fewer than 8 bytes: TooShort.
    let e = (ALL_TYPES[0].decode_json)(&[1, 2, 3]).unwrap_err();
    assert!(matches!(e, DecodeError::TooShort { len: 3, .. }), "{e:?}");
}

fn image_body(num_bytes: i32, data: &[u8]) -> Body {
    Body::default()
        .i64(1)
        .str("wrist")
        .i32(2)
        .i32(1)
        .i32(2)
        .i8(stair::image_t::FORMAT_GRAY8)
        .f64s(11)
        .i32(num_bytes)
        .raw(data)
}

const IMAGE: &str = stair::image_t::TYPE_NAME;
const ARM: &str = stair::arm_status_t::TYPE_NAME;
const CANDIDATES: &str = stair::grasp_candidates_t::TYPE_NAME;
const TRAJECTORY: &str = stair::joint_trajectory_t::TYPE_NAME;
const HYPOTHESES: &str = stair::grasp_hypotheses_t::TYPE_NAME;

#[test]
fn byte_array_lengths_huge_negative_and_one_too_many() {
    expect_ok(IMAGE, image_body(2, &[7, 8]));
    for n in [i32::MAX, i32::MAX - 1, 1 << 24, 3] {
        expect_err(IMAGE, image_body(n, &[7, 8]), |e| {
            matches!(e, DecodeError::LengthExceedsBuffer { remaining: 2, .. })
        });
    }
    for n in [-1, -2, i32::MIN] {
        expect_err(IMAGE, image_body(n, &[7, 8]), |e| {
            matches!(e, DecodeError::NegativeLength { length, .. } if *length < 0)
        });
    }
    expect_err(IMAGE, image_body(1, &[7, 8]), |e| {
        matches!(e, DecodeError::TrailingBytes { extra: 1, .. })
    });
}

#[test]
fn a_large_image_round_trips() {
    let data: Vec<u8> = (0..(1 << 20)).map(|i: u32| (i * 31 % 256) as u8).collect();
    let json = expect_ok(IMAGE, image_body(data.len() as i32, &data));
    assert_eq!(json["num_bytes"], 1 << 20);
}

fn pick_request_body(robot_len: i32, robot: &[u8]) -> Body {
    Body::default()
        .i64(1)
        .i64(2)
        .i32(robot_len)
        .raw(robot)
        .str("mug")
}

#[test]
fn string_lengths_and_contents() {
    const PICK: &str = stair::pick_request_t::TYPE_NAME;
    expect_ok(PICK, pick_request_body(3, b"s1\0"));
    expect_ok(PICK, pick_request_body(1, b"\0"));
    for n in [0, -1, i32::MIN] {
        expect_err(PICK, pick_request_body(n, b"s1\0"), |e| {
            matches!(e, DecodeError::BadStringLength { .. })
        });
    }
    for n in [i32::MAX, 1 << 30, 100] {
        expect_err(PICK, pick_request_body(n, b"s1\0"), |e| {
            matches!(e, DecodeError::Truncated { .. })
        });
    }
    expect_err(PICK, pick_request_body(3, b"s1x"), |e| {
        matches!(e, DecodeError::StringNotTerminated { .. })
    });
    expect_err(PICK, pick_request_body(3, b"\xff\xfe\0"), |e| {
        matches!(e, DecodeError::StringNotUtf8 { .. })
    });
    // F1 (see tests/fuzz/README.md): a NUL inside the string. Whether the
    // decoder rejects it or the encoder accepts it, the fuzz checks pass.
    let input = input_for_body(PICK, &pick_request_body(4, b"a\0b\0").0);
    check_input(&input);
}

fn arm_body(n: i32, names: usize, doubles: usize) -> Body {
    let mut b = Body::default().i64(1).str("stair1").i32(n);
    for i in 0..names {
        b = b.str(&format!("j{i}"));
    }
    b.f64s(doubles)
        .f64s(1)
        .i8(0)
        .str("")
        .i64(5)
}

#[test]
fn arrays_sharing_one_length_field() {
    expect_ok(ARM, arm_body(2, 2, 6));
    expect_ok(ARM, arm_body(0, 0, 0));
    for n in [i32::MAX, 1 << 20] {
        expect_err(ARM, arm_body(n, 2, 6), |e| {
            matches!(e, DecodeError::LengthExceedsBuffer { .. })
        });
    }
    // One joint more than there are names: the doubles are read as a name.
    expect_err(ARM, arm_body(3, 2, 6), |_| true);
    expect_err(ARM, arm_body(-1, 2, 6), |e| {
        matches!(e, DecodeError::NegativeLength { length: -1, .. })
    });
    // Names for 2 joints but only 3 of the 6 doubles.
    expect_err(ARM, arm_body(2, 2, 3), |_| true);
}

fn candidates_body(rows: i32, cols: i32, floats: usize, num: i32, cands: usize) -> Body {
    Body::default()
        .i64(5)
        .i64(4)
        .str("left")
        .f64s(11)
        .i32(640)
        .i32(480)
        .i64(7)
        .str("default")
        .i32(10)
        .i32(10)
        .i32(rows)
        .i32(cols)
        .f32s(floats)
        .i32(num)
        .f64s(4 * cands)
}

#[test]
fn two_dimensional_array_dimensions() {
    expect_ok(CANDIDATES, candidates_body(2, 3, 6, 1, 1));
    // Rows of nothing are still bounded by the bytes that remain (4 here,
    // num_candidates), so at most 4 of them.
    let json = expect_ok(CANDIDATES, candidates_body(4, 0, 0, 0, 0));
    assert_eq!(json["probability"], serde_json::json!([[], [], [], []]));
    expect_err(CANDIDATES, candidates_body(5, 0, 0, 0, 0), |e| {
        matches!(e, DecodeError::LengthExceedsBuffer { .. })
    });
    // No rows: the column count is never used, whatever it is.
    expect_ok(CANDIDATES, candidates_body(0, -1, 0, 0, 0));
    expect_ok(CANDIDATES, candidates_body(0, i32::MAX, 0, 0, 0));
    for (rows, cols) in [
        (i32::MAX, i32::MAX),
        (i32::MAX, 0),
        (1 << 16, 1 << 16),
        (2, i32::MAX),
    ] {
        expect_err(CANDIDATES, candidates_body(rows, cols, 6, 1, 1), |e| {
            matches!(
                e,
                DecodeError::LengthExceedsBuffer { .. } | DecodeError::Truncated { .. }
            )
        });
    }
    // A 3x3 grid where 2x3 was written: the floats run into what follows.
    expect_err(CANDIDATES, candidates_body(3, 3, 6, 1, 1), |_| true);
    for (rows, cols) in [(-1, 3), (i32::MIN, 0), (1, -1), (2, i32::MIN)] {
        expect_err(CANDIDATES, candidates_body(rows, cols, 6, 1, 1), |e| {
            matches!(e, DecodeError::NegativeLength { .. })
        });
    }
    expect_err(CANDIDATES, candidates_body(2, 3, 6, i32::MAX, 1), |e| {
        matches!(e, DecodeError::LengthExceedsBuffer { .. })
    });
    expect_err(CANDIDATES, candidates_body(2, 3, 6, -5, 1), |e| {
        matches!(e, DecodeError::NegativeLength { length: -5, .. })
    });
}

fn trajectory_body(num_points: i32, point_joints: i32, doubles: usize) -> Body {
    Body::default()
        .i64(1)
        .i64(2)
        .str("stair1")
        .i32(1)
        .str("j0")
        .i32(num_points)
        .f64s(1)
        .i32(point_joints)
        .f64s(doubles)
}

#[test]
fn nested_variable_length_structs() {
    expect_ok(TRAJECTORY, trajectory_body(1, 1, 2));
    expect_ok(TRAJECTORY, trajectory_body(1, 0, 0));
    for n in [i32::MAX, 2] {
        expect_err(TRAJECTORY, trajectory_body(n, 1, 2), |e| {
            matches!(
                e,
                DecodeError::LengthExceedsBuffer { .. } | DecodeError::Truncated { .. }
            )
        });
    }
    for n in [i32::MAX, 2, -1] {
        expect_err(TRAJECTORY, trajectory_body(1, n, 2), |e| {
            matches!(
                e,
                DecodeError::LengthExceedsBuffer { .. } | DecodeError::NegativeLength { .. }
            )
        });
    }
    expect_err(TRAJECTORY, trajectory_body(-1, 1, 2), |e| {
        matches!(e, DecodeError::NegativeLength { .. })
    });
    let hyp = |n: i32, count: usize| {
        let mut b = Body::default().i64(1).i64(2).i32(3).i32(n);
        for _ in 0..count {
            b = b.f64s(9).i32(2);
        }
        b
    };
    expect_ok(HYPOTHESES, hyp(2, 2));
    for n in [i32::MAX, 3, -1, i32::MIN] {
        expect_err(HYPOTHESES, hyp(n, 2), |e| {
            matches!(
                e,
                DecodeError::LengthExceedsBuffer { .. } | DecodeError::NegativeLength { .. }
            )
        });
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
        1,                     // smallest subnormal
        f64::MAX.to_bits(),
    ] {
        let body = Body::default().raw(&bits.to_be_bytes()).f64s(10);
        let json = expect_ok(stair::camera_model_t::TYPE_NAME, body);
        let x = f64::from_bits(bits);
        if x.is_finite() {
            assert_eq!(json["fx"].as_f64().map(f64::to_bits), Some(bits));
        } else {
            assert!(json["fx"].is_null());
        }
    }
}

#[test]
fn every_byte_of_every_seed_flipped() {
    // Cheap, deterministic mutation: each byte of each seed set to 0x00,
    // 0xff and 0x80, through the fuzz checks.
    for (_, input) in files("seeds/decode") {
        for i in 1..input.len() {
            for v in [0x00, 0xff, 0x80] {
                let mut m = input.clone();
                m[i] = v;
                check_input(&m);
            }
        }
    }
}
