//! The LCM wire format (big-endian, 8-byte fingerprint first) as used by
//! every generated message type.
//!
//! Generated code (see the `lcm-gen` crate) implements [`Message`] using the
//! bounded [`Reader`] and the [`Writer`] defined here, so all length and bounds
//! checks live in one place: a length field is checked against what remains of
//! the buffer *before* anything is allocated.

mod error;
pub mod json;
mod reader;
mod writer;

pub use error::{DecodeError, EncodeError, JsonError};
pub use reader::{Reader, MAX_EMPTY_ELEMENTS};
pub use writer::{check_len, Writer};

mod registry;
pub use registry::{AnyTypeError, TypeInfo};

/// A type that has an LCM encoding. Implemented by the generated types.
pub trait Message: Sized {
    /// Fully qualified LCM type name, e.g. `stair.image_t`.
    const TYPE_NAME: &'static str;
    /// The fingerprint written before every top-level message, computed as
    /// `lcm-gen` computes it (including nested types).
    const FINGERPRINT: u64;

    /// Number of bytes [`Message::encode_body`] writes.
    fn body_size(&self) -> usize;
    /// Encode the fields, without the fingerprint (as when nested).
    fn encode_body(&self, w: &mut Writer<'_>) -> Result<(), EncodeError>;
    /// Decode the fields, without the fingerprint (as when nested).
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError>;

    /// The message as JSON, fields by their `.lcm` names; byte arrays as base64.
    fn to_json(&self) -> serde_json::Value;
    /// The inverse of [`Message::to_json`].
    fn from_json(value: &serde_json::Value) -> Result<Self, JsonError>;

    /// Encoded size including the fingerprint.
    fn encoded_size(&self) -> usize {
        8 + self.body_size()
    }

    /// Encode with the fingerprint, replacing the contents of `buf` (reusing its allocation).
    fn encode_into(&self, buf: &mut Vec<u8>) -> Result<(), EncodeError> {
        buf.clear();
        buf.reserve(self.encoded_size());
        let mut w = Writer::new(buf);
        w.put_u64(Self::FINGERPRINT);
        self.encode_body(&mut w)
    }

    /// Encode with the fingerprint into a new buffer.
    fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        let mut buf = Vec::new();
        self.encode_into(&mut buf)?;
        Ok(buf)
    }

    /// Decode a whole top-level message: fingerprint, fields, and nothing after them.
    fn decode(buf: &[u8]) -> Result<Self, DecodeError> {
        let found = peek_fingerprint(buf).ok_or(DecodeError::TooShort {
            type_name: Self::TYPE_NAME,
            len: buf.len(),
        })?;
        if found != Self::FINGERPRINT {
            return Err(DecodeError::Fingerprint {
                type_name: Self::TYPE_NAME,
                expected: Self::FINGERPRINT,
                found,
            });
        }
        let mut r = Reader::new(&buf[8..]);
        let msg = Self::decode_body(&mut r)?;
        if r.remaining() != 0 {
            return Err(DecodeError::TrailingBytes {
                type_name: Self::TYPE_NAME,
                extra: r.remaining(),
            });
        }
        Ok(msg)
    }
}

/// The fingerprint at the start of an encoded message, if there are 8 bytes.
pub fn peek_fingerprint(buf: &[u8]) -> Option<u64> {
    let head: [u8; 8] = buf.get(..8)?.try_into().ok()?;
    Some(u64::from_be_bytes(head))
}
