//! Grasp-point patch features: Sec. 3.3 of Saxena, Driemeyer and Ng,
//! *Robotic Grasping of Novel Objects using Vision*.
//!
//! An image is cut into a grid of rectangular patches; each patch is
//! described by the sum-squared energies of 17 filter outputs (9 Laws'
//! masks and 6 Nevatia-Babu edges on Y, a local average on Cb and on Cr) at
//! 3 scales, plus the 17 base-scale energies of its 24 neighbours in a 5x5
//! window: 459 numbers, 918 with a stereo depth image.
//!
//! - [`features`]: the extractor, and the module doc with **the layout
//!   table** and the exact definitions (scales, borders, depth).
//! - [`layout`]: the versioned [`FeatureLayout`] a model file stores.
//! - [`filters`]: the masks and the fast whole-plane filtering.
//! - [`colour`]: input buffers and BT.601 YCbCr.
//! - [`grid`]: patch geometry.
//!
//! ```
//! use vision::{FeatureConfig, FeatureExtractor, ImageRef};
//! let (w, h) = (64, 48);
//! let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 7 % 251) as u8).collect();
//! let mut ex = FeatureExtractor::new(FeatureConfig { patch_width: 8, patch_height: 8 })?;
//! let f = ex.extract(ImageRef::rgb8(w, h, &rgb))?;
//! assert_eq!((f.len(), f.dim()), (8 * 6, 459));
//! assert_eq!(f.grid().centre(0, 0), (3.5, 3.5));
//! # Ok::<(), vision::VisionError>(())
//! ```

pub mod colour;
pub mod error;
pub mod features;
pub mod filters;
pub mod grid;
pub mod layout;
mod sat;

pub use colour::{rgb_to_ycbcr, DepthRef, ImageRef, YCbCrPlanes};
pub use error::VisionError;
pub use features::{
    extract_features, FeatureConfig, FeatureExtractor, PatchFeatures, MIN_VALID_DEPTH_FRACTION,
};
pub use filters::{apply_kernel, Kernel, Laws, NbAngle};
pub use grid::{PatchGrid, PixelRect};
pub use layout::{
    Channel, FeatureDesc, FeatureLayout, LayoutError, Part, DEPTH_DIM, FILTERS, IMAGE_DIM,
    LAYOUT_VERSION,
};
