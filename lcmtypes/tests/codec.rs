//! The generated codec on the real stair types: round trips, and every kind
//! of bad input giving a typed error instead of a panic or a huge allocation.

use lcmtypes::stair::{
    grasp_candidate_t, grasp_candidates_t, image_t, joint_trajectory_t, trajectory_point_t,
};
use lcmtypes::{DecodeError, EncodeError, Message};

fn image(width: i32, height: i32) -> image_t {
    let data: Vec<u8> = (0..(width * height * 3))
        .map(|i| (i * 7 % 251) as u8)
        .collect();
    let mut m = image_t {
        utime: 1_700_000_000_000_000,
        camera: "wrist".into(),
        width,
        height,
        row_stride: width * 3,
        pixel_format: image_t::FORMAT_RGB8,
        num_bytes: data.len() as i32,
        data,
        ..Default::default()
    };
    m.camera_model.fx = 500.0;
    m.camera_model.pose.orientation = [1.0, 0.0, 0.0, 0.0];
    m
}

fn candidates() -> grasp_candidates_t {
    grasp_candidates_t {
        utime: 5,
        image_utime: 4,
        camera: "left".into(),
        grid_rows: 2,
        grid_cols: 3,
        probability: vec![vec![0.1, 0.2, 0.3], vec![0.4, 0.5, f32::NAN]],
        num_candidates: 1,
        candidates: vec![grasp_candidate_t {
            u: 1.5,
            v: 2.5,
            probability: 0.9,
            wrist_angle: -0.3,
            depth: 0.42,
        }],
        ..Default::default()
    }
}

#[test]
fn image_round_trips_and_size_is_exact() {
    let m = image(64, 48);
    let bytes = m.encode().unwrap();
    assert_eq!(bytes.len(), m.encoded_size());
    assert_eq!(&bytes[..8], &image_t::FINGERPRINT.to_be_bytes());
    assert_eq!(image_t::decode(&bytes).unwrap(), m);
}

#[test]
fn nested_variable_and_two_dimensional_arrays_round_trip() {
    let m = candidates();
    let back = grasp_candidates_t::decode(&m.encode().unwrap()).unwrap();
    assert_eq!(back.probability[0], m.probability[0]);
    assert!(back.probability[1][2].is_nan());
    assert_eq!(back.candidates, m.candidates);

    let traj = joint_trajectory_t {
        num_joints: 2,
        joint_names: vec!["shoulder".into(), "elbow".into()],
        num_points: 2,
        points: (0..2)
            .map(|i| trajectory_point_t {
                time_from_start: i as f64,
                num_joints: 2,
                positions: vec![0.1 * i as f64, 0.2],
                velocities: vec![0.0, 0.0],
            })
            .collect(),
        ..Default::default()
    };
    assert_eq!(
        joint_trajectory_t::decode(&traj.encode().unwrap()).unwrap(),
        traj
    );
}

#[test]
fn every_truncation_is_an_error_not_a_panic() {
    for bytes in [
        image(4, 3).encode().unwrap(),
        candidates().encode().unwrap(),
    ] {
        for cut in 0..bytes.len() {
            let r = if cut < 8 || bytes[..8] == image_t::FINGERPRINT.to_be_bytes() {
                image_t::decode(&bytes[..cut]).map(|_| ())
            } else {
                grasp_candidates_t::decode(&bytes[..cut]).map(|_| ())
            };
            assert!(r.is_err(), "a message cut at {cut} bytes decoded");
        }
    }
}

#[test]
fn wrong_fingerprint_is_named() {
    let bytes = candidates().encode().unwrap();
    let e = image_t::decode(&bytes).unwrap_err();
    assert_eq!(
        e,
        DecodeError::Fingerprint {
            type_name: "stair.image_t",
            expected: image_t::FINGERPRINT,
            found: grasp_candidates_t::FINGERPRINT,
        }
    );
    assert!(e.to_string().contains("stair.image_t: wrong fingerprint"));
}

/// Offset of `num_bytes` in an encoded image whose camera name and model are known.
fn num_bytes_offset(m: &image_t) -> usize {
    8 + 8 + (4 + m.camera.len() + 1) + 4 * 3 + 1 + 8 * 4 + 8 * 7
}

#[test]
fn huge_length_field_is_rejected_before_allocating() {
    let m = image(2, 2);
    let mut bytes = m.encode().unwrap();
    let at = num_bytes_offset(&m);
    assert_eq!(&bytes[at..at + 4], &m.num_bytes.to_be_bytes());
    bytes[at..at + 4].copy_from_slice(&i32::MAX.to_be_bytes());
    match image_t::decode(&bytes).unwrap_err() {
        DecodeError::LengthExceedsBuffer {
            field,
            length,
            remaining,
            ..
        } => {
            assert_eq!(field, "stair.image_t.data");
            assert_eq!(length, i32::MAX as i64);
            assert_eq!(remaining, 12);
        }
        e => panic!("unexpected {e}"),
    }
    bytes[at..at + 4].copy_from_slice(&(-1i32).to_be_bytes());
    assert!(matches!(
        image_t::decode(&bytes).unwrap_err(),
        DecodeError::NegativeLength { length: -1, .. }
    ));
}

#[test]
fn trailing_bytes_and_bad_strings_are_errors() {
    let mut bytes = image(2, 2).encode().unwrap();
    bytes.push(0);
    assert!(matches!(
        image_t::decode(&bytes).unwrap_err(),
        DecodeError::TrailingBytes { extra: 1, .. }
    ));
    // The camera name's terminating NUL sits right after "wrist".
    let mut bytes = image(2, 2).encode().unwrap();
    bytes[8 + 8 + 4 + 5] = b'!';
    assert!(matches!(
        image_t::decode(&bytes).unwrap_err(),
        DecodeError::StringNotTerminated {
            field: "stair.image_t.camera"
        }
    ));
}

#[test]
fn length_field_mismatch_is_an_encode_error() {
    let mut m = image(2, 2);
    m.num_bytes += 1;
    assert_eq!(
        m.encode().unwrap_err(),
        EncodeError::LengthMismatch {
            field: "stair.image_t.data",
            length_field: "num_bytes",
            declared: 13,
            actual: 12,
        }
    );
    let mut m = candidates();
    m.probability[1].pop();
    assert!(m.encode().is_err());
    let mut m = image(1, 1);
    m.camera = "a\0b".into();
    assert!(matches!(
        m.encode().unwrap_err(),
        EncodeError::StringHasNul { .. }
    ));
}

#[test]
fn json_view_round_trips_and_names_bad_fields() {
    let m = candidates();
    let json = m.to_json();
    assert_eq!(json["camera"], "left");
    assert!(json["probability"][1][2].is_null(), "NaN shows as null");
    let back = grasp_candidates_t::from_json(&json).unwrap();
    assert_eq!(back.candidates, m.candidates);

    let img = image(2, 1);
    let json = img.to_json();
    assert!(json["data"].is_string(), "bytes are base64");
    assert_eq!(image_t::from_json(&json).unwrap(), img);

    let mut bad = json.clone();
    bad["camera_model"]["pose"]["position"] = serde_json::json!([1.0, 2.0]);
    let e = image_t::from_json(&bad).unwrap_err();
    assert_eq!(e.path, "camera_model.pose.position");
    assert_eq!(e.expected, "an array of 3");
}

#[test]
fn registry_finds_types_by_fingerprint() {
    let bytes = candidates().encode().unwrap();
    let t = lcmtypes::type_of(&bytes).unwrap();
    assert_eq!(t.name, "stair.grasp_candidates_t");
    assert_eq!((t.decode_json)(&bytes).unwrap()["image_utime"], 4);
    assert!(lcmtypes::type_of(&[0u8; 8]).is_none());
    // One per .lcm file.
    let files = std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/stair"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "lcm")
        })
        .count();
    assert_eq!(lcmtypes::ALL_TYPES.len(), files);
    assert_eq!(files, 19);
}

#[test]
fn rows_of_length_zero_decode_but_their_count_is_bounded() {
    // Found by the lcm-gen interop tests: rows that take no bytes are legal.
    let mut m = grasp_candidates_t {
        grid_rows: 5,
        grid_cols: 0,
        probability: vec![Vec::new(); 5],
        ..Default::default()
    };
    assert_eq!(grasp_candidates_t::decode(&m.encode().unwrap()).unwrap(), m);

    let rows = lcm_codec::MAX_EMPTY_ELEMENTS as usize + 1;
    m.grid_rows = rows as i32;
    m.probability = vec![Vec::new(); rows];
    assert!(matches!(
        grasp_candidates_t::decode(&m.encode().unwrap()).unwrap_err(),
        DecodeError::TooManyEmptyElements {
            field: "stair.grasp_candidates_t.probability",
            ..
        }
    ));
}

#[test]
fn a_string_with_an_inner_nul_is_a_decode_error() {
    // Found by the decode fuzzer (tests/fuzz/regressions/decode/f1-*): such a
    // string decoded, but could not be encoded again.
    let mut bytes = image(1, 1).encode().unwrap();
    bytes[8 + 8 + 4 + 2] = 0; // "wrist" -> "wr\0st"
    assert_eq!(
        image_t::decode(&bytes).unwrap_err(),
        DecodeError::StringHasNul {
            field: "stair.image_t.camera"
        }
    );
}
