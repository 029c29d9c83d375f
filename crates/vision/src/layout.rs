//! The versioned feature layout: which column of the feature matrix holds
//! which energy. The table itself is in the [`crate::features`] module doc;
//! this module is its code. Model files store a [`FeatureLayout`] and must
//! refuse one that differs from what the extractor computes.
//!
//! Bump [`LAYOUT_VERSION`] whenever anything that changes a feature's value
//! changes: a mask, the colour conversion, padding, the scale definition,
//! the depth rule, the order of columns.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::filters::{Kernel, Laws, NbAngle};

/// Version of the feature definition in this code.
pub const LAYOUT_VERSION: u32 = 1;

/// Filter outputs per channel (Sec. 3.3: "an initial feature vector of dimension 17").
pub const N_FILTERS: usize = 17;
/// Spatial scales (Sec. 3.3: "3 in our experiments").
pub const N_SCALES: usize = 3;
/// Image downsampling factor of each scale: full, 1/3, 1/9 (notes/filters.md).
pub const SCALE_FACTORS: [usize; N_SCALES] = [1, 3, 9];
/// Side of the patch window (Sec. 3.3: "a 5x5 window centered around the patch").
pub const WINDOW: usize = 5;
/// Neighbours of a patch in its window.
pub const N_NEIGHBOURS: usize = WINDOW * WINDOW - 1;
/// The patch's own energies at all scales: 17 x 3 = 51.
pub const OWN_DIM: usize = N_FILTERS * N_SCALES;
/// Features of one channel group (image or depth): 51 + 24 x 17 = 459.
pub const CHANNEL_DIM: usize = OWN_DIM + N_NEIGHBOURS * N_FILTERS;
/// Image features only.
pub const IMAGE_DIM: usize = CHANNEL_DIM;
/// Image and depth features (Sec. 3.3: x_s in R^918).
pub const DEPTH_DIM: usize = 2 * CHANNEL_DIM;

/// Neighbour offsets `(d_row, d_col)` in raster order, the centre skipped.
pub const NEIGHBOUR_OFFSETS: [(i32, i32); N_NEIGHBOURS] = [
    (-2, -2),
    (-2, -1),
    (-2, 0),
    (-2, 1),
    (-2, 2),
    (-1, -2),
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (-1, 2),
    (0, -2),
    (0, -1),
    (0, 1),
    (0, 2),
    (1, -2),
    (1, -1),
    (1, 0),
    (1, 1),
    (1, 2),
    (2, -2),
    (2, -1),
    (2, 0),
    (2, 1),
    (2, 2),
];

/// The plane an image-channel filter reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ImagePlane {
    Y,
    Cb,
    Cr,
}

/// The plane a depth-channel filter reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DepthPlane {
    /// Depth in metres; filtered only where the mask's support is all valid.
    Depth,
    /// Fraction of valid depth samples (1 at full resolution where valid).
    Validity,
    /// 1 / depth (stereo's native disparity-like quantity); masked like depth.
    InverseDepth,
}

/// One of the 17 filter slots: its mask and the plane it reads in the image
/// and in the depth group.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FilterSlot {
    pub kernel: Kernel,
    pub image_plane: ImagePlane,
    pub depth_plane: DepthPlane,
}

const fn laws(v: Laws, h: Laws) -> FilterSlot {
    FilterSlot {
        kernel: Kernel::Laws {
            vertical: v,
            horizontal: h,
        },
        image_plane: ImagePlane::Y,
        depth_plane: DepthPlane::Depth,
    }
}

const fn nb(a: NbAngle) -> FilterSlot {
    FilterSlot {
        kernel: Kernel::Nb(a),
        image_plane: ImagePlane::Y,
        depth_plane: DepthPlane::Depth,
    }
}

const L3L3: Kernel = Kernel::Laws {
    vertical: Laws::L3,
    horizontal: Laws::L3,
};

/// The 17 filters, in feature order (the notes' order: 9 Laws' masks on Y,
/// the two colour averages, the six NB edges on Y). In the depth group the
/// two colour slots, which have no counterpart in one depth plane, carry the
/// missing-depth information instead (see [`crate::features`]).
pub const FILTERS: [FilterSlot; N_FILTERS] = [
    laws(Laws::L3, Laws::L3),
    laws(Laws::L3, Laws::E3),
    laws(Laws::L3, Laws::S3),
    laws(Laws::E3, Laws::L3),
    laws(Laws::E3, Laws::E3),
    laws(Laws::E3, Laws::S3),
    laws(Laws::S3, Laws::L3),
    laws(Laws::S3, Laws::E3),
    laws(Laws::S3, Laws::S3),
    FilterSlot {
        kernel: L3L3,
        image_plane: ImagePlane::Cb,
        depth_plane: DepthPlane::Validity,
    },
    FilterSlot {
        kernel: L3L3,
        image_plane: ImagePlane::Cr,
        depth_plane: DepthPlane::InverseDepth,
    },
    nb(NbAngle::D0),
    nb(NbAngle::D30),
    nb(NbAngle::D60),
    nb(NbAngle::D90),
    nb(NbAngle::D120),
    nb(NbAngle::D150),
];

/// Name of a filter slot in a channel group, e.g. `"Y*L3E3"`, `"Cb*L3L3"`,
/// `"D*NB30"`, `"V*L3L3"`, `"1/D*L3L3"`.
pub fn filter_name(channel: Channel, filter: usize) -> Option<String> {
    let slot = FILTERS.get(filter)?;
    let plane = match channel {
        Channel::Image => match slot.image_plane {
            ImagePlane::Y => "Y",
            ImagePlane::Cb => "Cb",
            ImagePlane::Cr => "Cr",
        },
        Channel::Depth => match slot.depth_plane {
            DepthPlane::Depth => "D",
            DepthPlane::Validity => "V",
            DepthPlane::InverseDepth => "1/D",
        },
    };
    Some(format!("{plane}*{}", slot.kernel.name()))
}

/// The two channel groups.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Columns `0..459`.
    Image,
    /// Columns `459..918`, present with a depth image.
    Depth,
}

/// Where in the patch's description a column sits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Part {
    /// The patch's own energy at scale `0, 1, 2` (image 1, 1/3, 1/9).
    Scale(u8),
    /// A neighbour's base-scale energy, at this offset in patch rows/cols.
    Neighbour { dr: i8, dc: i8 },
}

/// What one column of the feature matrix is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FeatureDesc {
    pub channel: Channel,
    /// Filter slot `0..17` into [`FILTERS`].
    pub filter: usize,
    pub part: Part,
}

impl fmt::Display for FeatureDesc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ch = match self.channel {
            Channel::Image => "image",
            Channel::Depth => "depth",
        };
        let name = filter_name(self.channel, self.filter).unwrap_or_else(|| "?".into());
        match self.part {
            Part::Scale(s) => write!(f, "{ch}/{name}/scale 1/{}", 3u32.pow(s as u32)),
            Part::Neighbour { dr, dc } => write!(f, "{ch}/{name}/neighbour({dr:+},{dc:+})"),
        }
    }
}

/// Errors about layouts read from model files.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    #[error(
        "feature layout version {found} is not supported: this code computes layout version \
         {supported}; re-extract the features and retrain the model"
    )]
    Version { found: u32, supported: u32 },
    #[error(
        "feature layout record is inconsistent: its {field} is {found:?}, but the layout its \
         parameters describe has {expected:?} (edited or corrupted file?)"
    )]
    Inconsistent {
        field: &'static str,
        found: String,
        expected: String,
    },
    #[error(
        "feature layout mismatch: the model was trained on features `{found}` but this \
         extractor computes `{expected}`"
    )]
    Mismatch { expected: String, found: String },
}

/// The layout of one feature matrix: version, patch size, whether the depth
/// group is present. Serialised (for model files) as its parameters plus its
/// id and hash, and checked on load.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "LayoutRecord", into = "LayoutRecord")]
pub struct FeatureLayout {
    version: u32,
    patch_width: u32,
    patch_height: u32,
    depth: bool,
}

impl FeatureLayout {
    /// This code's layout for the given patch size, with or without depth.
    pub fn new(patch_width: u32, patch_height: u32, depth: bool) -> Self {
        Self {
            version: LAYOUT_VERSION,
            patch_width,
            patch_height,
            depth,
        }
    }

    pub fn version(&self) -> u32 {
        self.version
    }

    pub fn patch_size(&self) -> (u32, u32) {
        (self.patch_width, self.patch_height)
    }

    pub fn has_depth(&self) -> bool {
        self.depth
    }

    /// 459, or 918 with depth.
    pub fn dim(&self) -> usize {
        if self.depth {
            DEPTH_DIM
        } else {
            IMAGE_DIM
        }
    }

    /// A stable, human-readable id that spells out every definitional
    /// choice; two layouts are compatible iff their ids are equal.
    pub fn id(&self) -> String {
        let depth = if self.depth {
            "D:laws3x3*9,V:L3L3,1/D:L3L3,D:nb5x5*6(valid-support,min-frac=0.1)"
        } else {
            "none"
        };
        format!(
            "stair.vision.patch-features/v{v};ycbcr=bt601-studio;\
             filters=Y:laws3x3*9,Cb:L3L3,Cr:L3L3,Y:nb5x5*6(0..150);energy=sum-sq;pad=symmetric;\
             scales=1,1/3,1/9(box-mean,centred-superpatch);window=5x5(mirrored);\
             patch={pw}x{ph};depth={depth};dim={dim}",
            v = self.version,
            pw = self.patch_width,
            ph = self.patch_height,
            dim = self.dim(),
        )
    }

    /// 64-bit FNV-1a of [`id`](Self::id), as 16 hex digits: a short tag for
    /// logs and file names.
    pub fn hash(&self) -> String {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in self.id().bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        format!("{h:016x}")
    }

    /// What column `index` holds, or `None` past [`dim`](Self::dim).
    pub fn describe(&self, index: usize) -> Option<FeatureDesc> {
        if index >= self.dim() {
            return None;
        }
        let channel = if index < CHANNEL_DIM {
            Channel::Image
        } else {
            Channel::Depth
        };
        let i = index % CHANNEL_DIM;
        let (filter, part) = if i < OWN_DIM {
            (i % N_FILTERS, Part::Scale((i / N_FILTERS) as u8))
        } else {
            let j = i - OWN_DIM;
            let (dr, dc) = NEIGHBOUR_OFFSETS[j / N_FILTERS];
            (
                j % N_FILTERS,
                Part::Neighbour {
                    dr: dr as i8,
                    dc: dc as i8,
                },
            )
        };
        Some(FeatureDesc {
            channel,
            filter,
            part,
        })
    }

    /// The column of a feature, or `None` if this layout has no such column.
    pub fn index_of(&self, desc: FeatureDesc) -> Option<usize> {
        if desc.filter >= N_FILTERS {
            return None;
        }
        let base = match desc.channel {
            Channel::Image => 0,
            Channel::Depth if self.depth => CHANNEL_DIM,
            Channel::Depth => return None,
        };
        let within = match desc.part {
            Part::Scale(s) if (s as usize) < N_SCALES => s as usize * N_FILTERS,
            Part::Scale(_) => return None,
            Part::Neighbour { dr, dc } => {
                let n = NEIGHBOUR_OFFSETS
                    .iter()
                    .position(|&o| o == (dr as i32, dc as i32))?;
                OWN_DIM + n * N_FILTERS
            }
        };
        Some(base + within + desc.filter)
    }

    /// Ok iff `self` (e.g. from a model file) equals `expected` (what the
    /// extractor computes).
    pub fn check_matches(&self, expected: &FeatureLayout) -> Result<(), LayoutError> {
        if self == expected {
            Ok(())
        } else {
            Err(LayoutError::Mismatch {
                expected: expected.id(),
                found: self.id(),
            })
        }
    }
}

impl fmt::Display for FeatureLayout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ({})", self.id(), self.hash())
    }
}

/// The serialised form: parameters plus the derived id, hash and dim, which
/// must agree with the parameters on load.
#[derive(Serialize, Deserialize)]
struct LayoutRecord {
    id: String,
    hash: String,
    dim: usize,
    version: u32,
    patch_width: u32,
    patch_height: u32,
    depth: bool,
}

impl From<FeatureLayout> for LayoutRecord {
    fn from(l: FeatureLayout) -> Self {
        Self {
            id: l.id(),
            hash: l.hash(),
            dim: l.dim(),
            version: l.version,
            patch_width: l.patch_width,
            patch_height: l.patch_height,
            depth: l.depth,
        }
    }
}

impl TryFrom<LayoutRecord> for FeatureLayout {
    type Error = LayoutError;

    fn try_from(r: LayoutRecord) -> Result<Self, LayoutError> {
        if r.version != LAYOUT_VERSION {
            return Err(LayoutError::Version {
                found: r.version,
                supported: LAYOUT_VERSION,
            });
        }
        let l = FeatureLayout::new(r.patch_width, r.patch_height, r.depth);
        let checks = [
            ("id", r.id, l.id()),
            ("hash", r.hash, l.hash()),
            ("dim", r.dim.to_string(), l.dim().to_string()),
        ];
        for (field, found, expected) in checks {
            if found != expected {
                return Err(LayoutError::Inconsistent {
                    field,
                    found,
                    expected,
                });
            }
        }
        Ok(l)
    }
}
