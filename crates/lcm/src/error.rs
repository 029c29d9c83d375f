use std::io;
use std::path::PathBuf;

use lcm_codec::{DecodeError, EncodeError};
use thiserror::Error;

/// Why an LCM operation failed. Each message names the URL, channel, path or
/// limit involved, because liblcm itself only prints to stderr.
#[derive(Debug, Error)]
pub enum LcmError {
    #[error(
        "could not create an LCM instance for URL {url:?} (bad URL, unknown provider, \
         or socket setup failed; liblcm may have printed details on stderr)"
    )]
    Create { url: String },
    #[error("LCM URL {url:?} contains a NUL byte")]
    UrlHasNul { url: String },
    #[error("invalid channel {channel:?}: {reason}")]
    BadChannel { channel: String, reason: String },
    #[error(
        "message of {size} bytes for channel {channel:?} exceeds the maximum message size \
         of {max} bytes; not sent"
    )]
    MessageTooLarge {
        channel: String,
        size: usize,
        max: usize,
    },
    #[error("maximum message size {requested} exceeds {limit} bytes, the most liblcm accepts")]
    MaxMessageSize { requested: usize, limit: usize },
    #[error("could not encode {type_name} for channel {channel:?}: {source}")]
    Encode {
        channel: String,
        type_name: &'static str,
        #[source]
        source: EncodeError,
    },
    #[error("lcm_publish failed on channel {channel:?} of {url}")]
    Publish { channel: String, url: String },
    #[error(
        "could not subscribe to {pattern:?} on {url} (invalid GLib regular expression, \
         or the provider could not start receiving)"
    )]
    Subscribe { pattern: String, url: String },
    #[error("subscription queue capacity for {pattern:?} must be at least 1")]
    ZeroCapacity { pattern: String },
    #[error(
        "handle called from inside a subscription callback on {url}: a callback may publish, \
         but must not handle (liblcm does not allow recursive dispatch)"
    )]
    HandleInCallback { url: String },
    #[error("lcm_handle failed on {url}")]
    Handle { url: String },
    #[error("poll on the file descriptor of {url} failed: {source}")]
    Poll {
        url: String,
        #[source]
        source: io::Error,
    },
    #[error("subscription to {pattern:?} was made on a different Lcm instance than {url}")]
    ForeignLcm { pattern: String, url: String },
    #[error("could not open event log {path:?}: {source}")]
    LogOpen {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("could not write to event log {path:?}: {source}")]
    LogWrite {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("cannot log event on channel {channel:?} to {path:?}: {reason}")]
    LogEvent {
        path: PathBuf,
        channel: String,
        reason: String,
    },
}

/// A message that arrived but could not be turned into the subscribed type.
/// Queued in place of the message so that nothing is lost silently.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum RecvError {
    #[error("message on channel {channel:?} could not be decoded: {error}")]
    Decode { channel: String, error: DecodeError },
    #[error("decoding {type_name} from channel {channel:?} panicked")]
    DecodePanicked {
        channel: String,
        type_name: &'static str,
    },
}
