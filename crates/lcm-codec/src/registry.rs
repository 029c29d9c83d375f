//! Type-erased access to generated types by fingerprint, for tools that
//! handle whatever arrives (log dump, spy-like listings).

use crate::{DecodeError, EncodeError, JsonError, Message};

/// Why JSON could not be encoded as a message of a registered type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AnyTypeError {
    #[error(transparent)]
    Json(#[from] JsonError),
    #[error(transparent)]
    Encode(#[from] EncodeError),
}

/// One generated message type, usable without naming it in Rust.
#[derive(Clone, Copy)]
pub struct TypeInfo {
    pub name: &'static str,
    pub fingerprint: u64,
    /// Decode a whole message (fingerprint included) to its JSON view.
    pub decode_json: fn(&[u8]) -> Result<serde_json::Value, DecodeError>,
    /// Encode a JSON view (as produced by `decode_json`) to a whole message.
    pub encode_json: fn(&serde_json::Value) -> Result<Vec<u8>, AnyTypeError>,
}

impl std::fmt::Debug for TypeInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "TypeInfo({}, 0x{:016x})", self.name, self.fingerprint)
    }
}

fn decode_json<T: Message>(buf: &[u8]) -> Result<serde_json::Value, DecodeError> {
    T::decode(buf).map(|m| m.to_json())
}

fn encode_json<T: Message>(v: &serde_json::Value) -> Result<Vec<u8>, AnyTypeError> {
    Ok(T::from_json(v)?.encode()?)
}

impl TypeInfo {
    pub const fn of<T: Message>() -> Self {
        Self {
            name: T::TYPE_NAME,
            fingerprint: T::FINGERPRINT,
            decode_json: decode_json::<T>,
            encode_json: encode_json::<T>,
        }
    }

    /// The type among `types` whose fingerprint starts `message`.
    pub fn find<'a>(types: &'a [TypeInfo], message: &[u8]) -> Option<&'a TypeInfo> {
        let fp = crate::peek_fingerprint(message)?;
        types.iter().find(|t| t.fingerprint == fp)
    }
}
