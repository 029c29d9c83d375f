//! The crate's one error type. Every message names the offending input and
//! what was expected, so a caller can print it as is.

/// Errors of feature extraction. Nothing in this crate panics on bad input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    #[error("{what} has size {width}x{height}, expected both dimensions > 0")]
    ZeroSize {
        what: &'static str,
        width: u32,
        height: u32,
    },
    #[error("patch size is {width}x{height} pixels, expected both dimensions > 0")]
    ZeroPatch { width: u32, height: u32 },
    #[error(
        "{what} buffer has {len} elements, expected {expected} \
         ({width}x{height} pixels x {channels} channel(s))"
    )]
    BufferLength {
        what: &'static str,
        len: usize,
        expected: usize,
        width: u32,
        height: u32,
        channels: u32,
    },
    #[error(
        "image is {width}x{height} pixels, too small for {patch_width}x{patch_height} patches: \
         the 5x5 patch neighbourhood needs a grid of at least 5x5 patches, \
         i.e. an image of at least {min_width}x{min_height} pixels"
    )]
    ImageTooSmall {
        width: u32,
        height: u32,
        patch_width: u32,
        patch_height: u32,
        min_width: u64,
        min_height: u64,
    },
    #[error(
        "depth image is {depth_width}x{depth_height} pixels, expected the colour image's size \
         {width}x{height} (depth must be registered to the colour image)"
    )]
    DepthSize {
        depth_width: u32,
        depth_height: u32,
        width: u32,
        height: u32,
    },
    #[error(
        "depth image ({width}x{height}) has no valid sample: every value is NaN, infinite or \
         <= 0 m; expected at least one finite depth > 0 m (pass no depth image instead)"
    )]
    NoValidDepth { width: u32, height: u32 },
}
