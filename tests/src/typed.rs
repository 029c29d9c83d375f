//! A registry of every message type with typed (not type-erased) checks, so
//! that a foreign encoding can be compared with `PartialEq` on the Rust type.

use lcm_codec::Message;
use serde_json::Value;
use std::fmt::Debug;

/// One message type, with checks that need its Rust type.
#[derive(Clone, Copy)]
pub struct Typed {
    pub name: &'static str,
    pub fingerprint: u64,
    /// `check_decode(sample, foreign)`: decode `foreign` (a whole message) with
    /// `Message::decode` and require it to equal the message built from the
    /// JSON `sample` with `Message::from_json`.
    pub check_decode: fn(&Value, &[u8]) -> Result<(), String>,
}

fn check_decode<T: Message + PartialEq + Debug>(
    sample: &Value,
    foreign: &[u8],
) -> Result<(), String> {
    let original = T::from_json(sample).map_err(|e| format!("from_json of the sample: {e}"))?;
    let decoded =
        T::decode(foreign).map_err(|e| format!("Message::decode of the foreign encoding: {e}"))?;
    if decoded != original {
        return Err(format!(
            "Message::decode of the foreign encoding differs from the original:\n  decoded:  {decoded:?}\n  original: {original:?}"
        ));
    }
    Ok(())
}

impl Typed {
    pub const fn of<T: Message + PartialEq + Debug>() -> Self {
        Self {
            name: T::TYPE_NAME,
            fingerprint: T::FINGERPRINT,
            check_decode: check_decode::<T>,
        }
    }
}

include!(concat!(env!("OUT_DIR"), "/typed.rs"));

/// The typed entry for `name` (e.g. `stair.image_t`).
pub fn typed(name: &str) -> Option<&'static Typed> {
    TYPED.iter().find(|t| t.name == name)
}
