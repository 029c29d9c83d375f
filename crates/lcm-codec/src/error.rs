use thiserror::Error;

/// Why bytes could not be decoded as a message. `field` names the innermost
/// field being read as `package.type.field`.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DecodeError {
    #[error("{type_name}: message is {len} bytes, shorter than its 8-byte fingerprint")]
    TooShort { type_name: &'static str, len: usize },
    #[error(
        "{type_name}: wrong fingerprint 0x{found:016x}, expected 0x{expected:016x} \
         (the sender uses a different type or another version of its .lcm file)"
    )]
    Fingerprint {
        type_name: &'static str,
        expected: u64,
        found: u64,
    },
    #[error("{field}: message truncated: needs {needed} more bytes, {remaining} remain")]
    Truncated {
        field: &'static str,
        needed: usize,
        remaining: usize,
    },
    #[error("{field}: array length {length} is negative")]
    NegativeLength { field: &'static str, length: i64 },
    #[error(
        "{field}: array length {length} needs at least {needed} bytes but only {remaining} remain"
    )]
    LengthExceedsBuffer {
        field: &'static str,
        length: i64,
        needed: u128,
        remaining: usize,
    },
    #[error("{field}: array of {length} empty elements exceeds the limit of {limit}")]
    TooManyEmptyElements {
        field: &'static str,
        length: i64,
        limit: i64,
    },
    #[error("{field}: string length {length} is invalid (it counts the terminating NUL, so must be >= 1)")]
    BadStringLength { field: &'static str, length: i32 },
    #[error("{field}: string is not terminated by NUL")]
    StringNotTerminated { field: &'static str },
    #[error("{field}: string contains a NUL byte before its terminator")]
    StringHasNul { field: &'static str },
    #[error("{field}: string is not valid UTF-8")]
    StringNotUtf8 { field: &'static str },
    #[error("{type_name}: {extra} unexpected bytes after the end of the message")]
    TrailingBytes {
        type_name: &'static str,
        extra: usize,
    },
}

/// Why a message could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum EncodeError {
    #[error("{field}: has {actual} elements but its length field {length_field} says {declared}")]
    LengthMismatch {
        field: &'static str,
        length_field: &'static str,
        declared: i64,
        actual: usize,
    },
    #[error("{field}: string of {len} bytes is too long for LCM's 32-bit length")]
    StringTooLong { field: &'static str, len: usize },
    #[error("{field}: string contains a NUL byte, which LCM strings cannot carry")]
    StringHasNul { field: &'static str },
}

/// Why a JSON value could not be turned into a message.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{path}: expected {expected}, found {found}")]
pub struct JsonError {
    pub path: String,
    pub expected: String,
    pub found: String,
}

impl JsonError {
    /// Prefix the path with where the nested value sits in its parent.
    pub fn within(mut self, parent: &str) -> Self {
        self.path = format!("{parent}.{}", self.path);
        self
    }
}
