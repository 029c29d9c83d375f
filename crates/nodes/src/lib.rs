//! The stack's processes as library loops (DESIGN.md: "library first").
//! Each node is a function over an [`lcm::Lcm`] that tests drive in-process
//! over `memq://` and the `stair node ...` commands run over udpm.
//!
//! - [`detector`]: `image_t` in, `grasp_candidates_t` out (Sec. 3.3,
//!   Eq. 1-2), with the image's camera model copied through so that the
//!   locator needs no other message.

pub mod detector;

pub use detector::{
    detect_image, run_detector, DetectorNodeConfig, DetectorStats, ImageError, NodeError,
};
