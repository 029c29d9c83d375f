//! What the `decode` fuzz target checks, for one input. Shared with
//! `lcmtypes/tests/fuzz_regressions.rs` (included there with `#[path]`), so it
//! uses only `lcmtypes`, `lcm_codec` and `serde_json`.
//!
//! Input layout: byte 0 picks the type, `ALL_TYPES[byte0 % ALL_TYPES.len()]`.
//! If `byte0 < 0x80` the rest of the input is a message *body*: the type's
//! fingerprint is put in front so that the body decoder is reached. Otherwise
//! the rest is decoded as it is (fingerprint included), as the picked type and
//! as the type its first 8 bytes name, if any (`lcmtypes::type_of`).
//!
//! For every decode: `decode_json` and the typed `T::decode` must agree (same
//! error, or the same JSON); an error must be self-consistent; a message that
//! decodes must re-encode (typed: to exactly the input bytes; JSON: through
//! `encode_json`, to bytes that decode to the same JSON and re-encode to the
//! same bytes, since NaN becomes `null` and comes back as a canonical NaN), and
//! its JSON text must parse back to the same JSON value.

use lcm_codec::{DecodeError, Message, TypeInfo};
use lcmtypes::{stair, ALL_TYPES};
use serde_json::Value;

/// What one input led to, for the regression tests' own assertions.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Summary {
    /// Decodes that succeeded (and passed the round-trip checks).
    pub decoded: usize,
    /// Decodes that returned an error.
    pub rejected: usize,
}

/// Runs every check on one fuzz input; panics on a finding.
pub fn check_input(input: &[u8]) -> Summary {
    let mut summary = Summary::default();
    let Some((&selector, rest)) = input.split_first() else {
        return summary;
    };
    let t = &ALL_TYPES[selector as usize % ALL_TYPES.len()];
    if selector < 0x80 {
        let mut message = Vec::with_capacity(8 + rest.len());
        message.extend_from_slice(&t.fingerprint.to_be_bytes());
        message.extend_from_slice(rest);
        check_message(t, &message, &mut summary);
    } else {
        check_message(t, rest, &mut summary);
        if let Some(found) = lcmtypes::type_of(rest) {
            assert_eq!(found.fingerprint.to_be_bytes(), rest[..8]);
            if found.name != t.name {
                check_message(found, rest, &mut summary);
            }
        }
    }
    summary
}

/// The body of an input that `check_input` decodes as `T` (fingerprint
/// prefixed): the inverse of the input layout, for building inputs.
pub fn input_for_body(type_name: &str, body: &[u8]) -> Vec<u8> {
    let index = ALL_TYPES
        .iter()
        .position(|t| t.name == type_name)
        .unwrap_or_else(|| panic!("{type_name} is not in lcmtypes::ALL_TYPES"));
    let mut input = vec![u8::try_from(index).expect("fewer than 128 types")];
    input.extend_from_slice(body);
    input
}

/// Decodes `message` as `t` every way there is and checks the results.
pub fn check_message(t: &TypeInfo, message: &[u8], summary: &mut Summary) {
    let result = (t.decode_json)(message);
    // A type missing from TYPED (added to the .lcm files since) gets only
    // the JSON checks; the regression test `every_type_has_a_typed_check`
    // points at it.
    if let Some(typed) = typed_check_for(t.name) {
        typed(message, &result);
    }
    match &result {
        Err(e) => {
            check_error(t, message, e);
            summary.rejected += 1;
        }
        Ok(json) => {
            check_json_round_trip(t, message, json);
            summary.decoded += 1;
        }
    }
}

/// A check through the typed API, for each generated type.
type TypedCheck = fn(&[u8], &Result<Value, DecodeError>);

/// The typed check of every generated type, by LCM type name.
pub const TYPED: &[(&str, TypedCheck)] = &[
    (stair::arm_status_t::TYPE_NAME, typed::<stair::arm_status_t>),
    (
        stair::camera_model_t::TYPE_NAME,
        typed::<stair::camera_model_t>,
    ),
    (
        stair::grasp_candidate_t::TYPE_NAME,
        typed::<stair::grasp_candidate_t>,
    ),
    (
        stair::grasp_candidates_t::TYPE_NAME,
        typed::<stair::grasp_candidates_t>,
    ),
    (
        stair::grasp_hypotheses_t::TYPE_NAME,
        typed::<stair::grasp_hypotheses_t>,
    ),
    (
        stair::grasp_hypothesis_t::TYPE_NAME,
        typed::<stair::grasp_hypothesis_t>,
    ),
    (
        stair::gripper_command_t::TYPE_NAME,
        typed::<stair::gripper_command_t>,
    ),
    (stair::image_t::TYPE_NAME, typed::<stair::image_t>),
    (
        stair::locate_request_t::TYPE_NAME,
        typed::<stair::locate_request_t>,
    ),
    (
        stair::object_state_t::TYPE_NAME,
        typed::<stair::object_state_t>,
    ),
    (
        stair::joint_trajectory_t::TYPE_NAME,
        typed::<stair::joint_trajectory_t>,
    ),
    (
        stair::pick_request_t::TYPE_NAME,
        typed::<stair::pick_request_t>,
    ),
    (
        stair::pick_result_t::TYPE_NAME,
        typed::<stair::pick_result_t>,
    ),
    (
        stair::plan_request_t::TYPE_NAME,
        typed::<stair::plan_request_t>,
    ),
    (
        stair::plan_result_t::TYPE_NAME,
        typed::<stair::plan_result_t>,
    ),
    (stair::pose_t::TYPE_NAME, typed::<stair::pose_t>),
    (
        stair::sim_ground_truth_t::TYPE_NAME,
        typed::<stair::sim_ground_truth_t>,
    ),
    (stair::sim_clock_t::TYPE_NAME, typed::<stair::sim_clock_t>),
    (
        stair::trajectory_point_t::TYPE_NAME,
        typed::<stair::trajectory_point_t>,
    ),
];

/// The typed check for the type named `name`, if there is one.
pub fn typed_check_for(name: &str) -> Option<TypedCheck> {
    TYPED.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}

fn typed<T: Message>(message: &[u8], via_json: &Result<Value, DecodeError>) {
    let name = T::TYPE_NAME;
    match (T::decode(message), via_json) {
        (Err(a), Err(b)) => assert_eq!(&a, b, "{name}: typed and JSON decoders disagree"),
        (Ok(m), Ok(json)) => {
            assert_eq!(
                &m.to_json(),
                json,
                "{name}: to_json differs from decode_json"
            );
            assert_eq!(
                m.encoded_size(),
                message.len(),
                "{name}: encoded_size() disagrees with the bytes it decoded from"
            );
            match m.encode() {
                // No stair type has a boolean field (the only LCM type with
                // more than one encoding of a value), so re-encoding must give
                // back the input exactly, NaN payloads and all.
                Ok(bytes) => assert!(
                    bytes == message,
                    "{name}: decode then encode changed the bytes\n  in:  {message:02x?}\n  out: {bytes:02x?}"
                ),
                Err(e) => panic!("{name}: decoded but does not re-encode: {e}\n  {json}"),
            }
        }
        (Ok(m), Err(e)) => panic!(
            "{name}: typed decode gave {}, decode_json gave {e}",
            m.to_json()
        ),
        (Err(e), Ok(json)) => panic!("{name}: typed decode gave {e}, decode_json gave {json}"),
    }
}

/// An error must describe the input it was returned for.
fn check_error(t: &TypeInfo, message: &[u8], e: &DecodeError) {
    let text = e.to_string();
    assert!(!text.is_empty());
    match *e {
        DecodeError::TooShort { type_name, len } => {
            assert_eq!(type_name, t.name);
            assert_eq!(len, message.len());
            assert!(len < 8, "TooShort for {len} bytes");
        }
        DecodeError::Fingerprint {
            type_name,
            expected,
            found,
        } => {
            assert_eq!(type_name, t.name);
            assert_eq!(expected, t.fingerprint);
            assert_ne!(found, expected, "{text}");
        }
        DecodeError::Truncated {
            needed, remaining, ..
        } => assert!(needed > remaining, "{text}"),
        DecodeError::NegativeLength { length, .. } => assert!(length < 0, "{text}"),
        DecodeError::LengthExceedsBuffer {
            length,
            needed,
            remaining,
            ..
        } => {
            assert!(length >= 0, "{text}");
            assert!(needed > remaining as u128, "{text}");
        }
        DecodeError::TooManyEmptyElements { length, limit, .. } => {
            assert_eq!(limit, lcm_codec::MAX_EMPTY_ELEMENTS, "{text}");
            assert!(length > limit, "{text}");
        }
        DecodeError::BadStringLength { length, .. } => assert!(length < 1, "{text}"),
        DecodeError::TrailingBytes { type_name, extra } => {
            assert_eq!(type_name, t.name);
            assert!(extra > 0 && extra <= message.len() - 8, "{text}");
        }
        DecodeError::StringNotTerminated { .. } | DecodeError::StringNotUtf8 { .. } => {}
        // A variant added to lcm-codec since: only its Display is checked,
        // rather than breaking this shared file's build.
        #[allow(unreachable_patterns)]
        _ => {}
    }
}

fn check_json_round_trip(t: &TypeInfo, message: &[u8], json: &Value) {
    let name = t.name;
    let bytes = match (t.encode_json)(json) {
        Ok(bytes) => bytes,
        Err(e) => panic!("{name}: decode_json output does not encode: {e}\n  {json}"),
    };
    assert_eq!(
        bytes.len(),
        message.len(),
        "{name}: JSON round trip changed the size"
    );
    let again = (t.decode_json)(&bytes)
        .unwrap_or_else(|e| panic!("{name}: encode_json output does not decode: {e}\n  {json}"));
    assert_eq!(&again, json, "{name}: JSON changed over a round trip");
    let bytes_again = (t.encode_json)(&again)
        .unwrap_or_else(|e| panic!("{name}: second encode_json failed: {e}\n  {again}"));
    assert!(
        bytes_again == bytes,
        "{name}: encode_json is not stable over a second round trip"
    );

    // As text (what `stair log dump` prints and the interop tests read).
    let text = serde_json::to_string(json).expect("a JSON value always serialises");
    let parsed: Value = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{name}: printed JSON does not parse: {e}\n  {text}"));
    // Exact, floats included: needs serde_json's `float_roundtrip` feature,
    // which the workspace enables (finding F2 in README.md).
    assert!(
        parsed == *json,
        "{name}: JSON changed when printed and parsed\n  printed: {text}\n  parsed:  {parsed}"
    );
}
