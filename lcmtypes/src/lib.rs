//! The stair message types. Defined only in `lcmtypes/stair/*.lcm`; this
//! crate's build script generates the Rust (see the `lcm-gen` crate), so these
//! types are byte-for-byte compatible with `lcm-gen`'s C, C++ and Java types,
//! lcm-spy and lcm-logger.
//!
//! Use as `lcmtypes::stair::image_t`; every type implements [`Message`].

pub use lcm_codec::{DecodeError, EncodeError, JsonError, Message, TypeInfo};

#[allow(clippy::all, unused_parens, unused_mut, unused_variables)]
mod generated {
    include!(concat!(env!("OUT_DIR"), "/lcmtypes.rs"));
}

pub use generated::*;

/// The `.lcm` files these types were generated from, as (path relative to
/// `lcmtypes/`, text), e.g. for running Debian's `lcm-gen` on the same contract.
pub mod sources {
    include!(concat!(env!("OUT_DIR"), "/lcm_sources.rs"));
}

/// The registered type whose fingerprint starts `message`, if any.
pub fn type_of(message: &[u8]) -> Option<&'static TypeInfo> {
    TypeInfo::find(ALL_TYPES, message)
}
