//! The patch features of Sec. 3.3, for every patch of an image at once.
//!
//! # Pipeline
//!
//! 1. RGB to YCbCr, BT.601 studio swing ([`crate::colour`]).
//! 2. For each scale `s = 0, 1, 2` the planes are reduced by `3^s`: each
//!    pixel of the scale-`s` image is the mean of a `3^s x 3^s` block of
//!    full-resolution pixels (right/bottom blocks cut by the border average
//!    what they contain), giving `ceil(W / 3^s) x ceil(H / 3^s)` images.
//! 3. The 17 filters run on each scale's planes: Laws' masks as a row pass
//!    then a column pass, Nevatia-Babu masks as a direct 5x5 correlation,
//!    borders by half-sample symmetric padding ([`crate::filters`]).
//! 4. Each filter output is squared into one summed-area table per
//!    (filter, scale); every patch's energy is then a four-corner lookup
//!    (`sat.rs`, which also explains the exact fractional lookups). Nothing
//!    is recomputed per patch.
//!
//! # The energy of a patch at scale `s` (the one definition)
//!
//! Patch `(r, c)` of a grid of `pw x ph`-pixel patches. Let `k = (3^s - 1) / 2`
//! (0, 1, 4). Its scale-`s` region is the super-patch of `3^s x 3^s` patches
//! centred on it, in full-resolution pixels
//! `X = [(c - k) pw, (c + k + 1) pw) ∩ [0, W)`, `Y = [(r - k) ph, (r + k + 1) ph) ∩ [0, H)`,
//! which on the scale-`s` image is `X / 3^s x Y / 3^s`: `pw x ph` of its
//! pixels when not clipped. With `R` the filter's response on the scale-`s`
//! image,
//!
//! ```text
//! E_s = (pw ph / |region|) * sum_q |q ∩ region| * R(q)^2
//! ```
//!
//! summing over scale-`s` pixels `q` (unit squares), `|.|` being area in
//! scale-`s` pixels. So `E_0` is the plain sum of squared responses over the
//! patch's own `pw x ph` pixels (the paper's "sum-squared energy"), and the
//! coarse energies are the same sum over the centred super-patch on the
//! reduced image, pixels cut by the region's edge counted by area, rescaled
//! to the nominal area where the image border clips the region.
//!
//! Why reduce and re-filter rather than sum full-resolution outputs over a
//! larger window: the authors' feature code (Make3D, which the notes' masks
//! come from) filters the image again after each 3x reduction, so the coarse
//! scales respond to lower spatial frequencies ("objects exhibit different
//! behaviors across different scales", Sec. 3.3); summing the fine outputs
//! over more pixels would only measure the same frequencies over more area.
//! That code reduced by nearest-neighbour sampling; we average blocks, which
//! does not alias.
//!
//! # The 459 layout (version [`LAYOUT_VERSION`])
//!
//! Row `i` of the matrix is patch [`PatchGrid::row_col`]`(i)` (row-major over
//! the grid). Columns, `f` being the filter slot below:
//!
//! | columns            | count   | content                                                        |
//! |--------------------|---------|----------------------------------------------------------------|
//! | `0 + f`            | 17      | the patch's own energy at scale 0 (full resolution)            |
//! | `17 + f`           | 17      | the patch's own energy at scale 1 (1/3)                        |
//! | `34 + f`           | 17      | the patch's own energy at scale 2 (1/9)                        |
//! | `51 + 17 n + f`    | 24 x 17 | neighbour `n`'s energy at scale 0                              |
//! | `459 + (0..459)`   | 459     | with depth: the same layout for the depth group (918 in all)   |
//!
//! Neighbour `n` is at [`NEIGHBOUR_OFFSETS`]`[n] = (dr, dc)` (patch rows down,
//! patch columns right), the 5x5 window in raster order without the centre:
//! `n = 0` is `(-2, -2)`, `n = 11` is `(0, -1)`, `n = 12` is `(0, +1)`,
//! `n = 23` is `(+2, +2)`. Off the grid the grid is mirrored
//! ([`PatchGrid::neighbour`]: row -1 is row 0, row -2 is row 1).
//!
//! | `f` | image group | depth group | mask |
//! |-----|-------------|-------------|------|
//! | 0   | `Y*L3L3`    | `D*L3L3`    | Laws `L3^T L3` |
//! | 1   | `Y*L3E3`    | `D*L3E3`    | Laws `L3^T E3` (x derivative) |
//! | 2   | `Y*L3S3`    | `D*L3S3`    | Laws `L3^T S3` |
//! | 3   | `Y*E3L3`    | `D*E3L3`    | Laws `E3^T L3` (y derivative) |
//! | 4   | `Y*E3E3`    | `D*E3E3`    | Laws `E3^T E3` |
//! | 5   | `Y*E3S3`    | `D*E3S3`    | Laws `E3^T S3` |
//! | 6   | `Y*S3L3`    | `D*S3L3`    | Laws `S3^T L3` |
//! | 7   | `Y*S3E3`    | `D*S3E3`    | Laws `S3^T E3` |
//! | 8   | `Y*S3S3`    | `D*S3S3`    | Laws `S3^T S3` |
//! | 9   | `Cb*L3L3`   | `V*L3L3`    | local average |
//! | 10  | `Cr*L3L3`   | `1/D*L3L3`  | local average |
//! | 11  | `Y*NB0`     | `D*NB0`     | Nevatia-Babu 0 deg |
//! | 12  | `Y*NB30`    | `D*NB30`    | Nevatia-Babu 30 deg |
//! | 13  | `Y*NB60`    | `D*NB60`    | Nevatia-Babu 60 deg |
//! | 14  | `Y*NB90`    | `D*NB90`    | Nevatia-Babu 90 deg |
//! | 15  | `Y*NB120`   | `D*NB120`   | Nevatia-Babu 120 deg |
//! | 16  | `Y*NB150`   | `D*NB150`   | Nevatia-Babu 150 deg |
//!
//! [`FeatureLayout::describe`] gives the same answer in code, and
//! [`FeatureLayout::id`] is the string a model file stores.
//!
//! Values are `f64` (the learner's type; the largest energies, NB at
//! scale 0, reach about 1e14 with the notes' integer masks).
//!
//! # Depth (918)
//!
//! "We apply our texture based filters to the depth image ... Even after
//! normalizing for the missing depth readings" (Sec. 3.3); "the pixels where
//! the stereo camera was unable to obtain a depth are treated as regular
//! (2-d) image pixels" (footnote 6). So:
//!
//! - A depth sample is missing unless finite and > 0 m. At scale `s` a pixel's
//!   depth `D` is the mean of the valid samples in its block (missing if
//!   none) and its validity `V` the fraction of valid samples.
//! - The 15 texture filters (slots 0-8, 11-16) run on `D`. A response counts
//!   only where the mask's whole support (3x3 or 5x5, after padding) is
//!   valid, since across a hole it would measure the hole, not the surface.
//! - The energy is normalised by the valid area instead of the region's
//!   area: `E = pw ph * sum |q ∩ region| M(q) R(q)^2 / sum |q ∩ region| M(q)`.
//!   If less than [`MIN_VALID_DEPTH_FRACTION`] of the region has valid
//!   responses, `E = 0`: the patch has no depth evidence and is described by
//!   its image features alone.
//! - The two colour slots have no counterpart in one depth plane. Slot 9
//!   (`V*L3L3`, unmasked) carries how much of the neighbourhood has depth,
//!   so the model can tell "flat" from "unknown"; slot 10 (`1/D*L3L3`,
//!   masked) is the local average of inverse depth (what stereo measures,
//!   up to the baseline), a low-frequency absolute cue like the colour
//!   averages.
//! - Constant depth gives zero energies for all zero-sum masks, as constant
//!   intensity does.
//!
//! [`LAYOUT_VERSION`]: crate::layout::LAYOUT_VERSION
//! [`NEIGHBOUR_OFFSETS`]: crate::layout::NEIGHBOUR_OFFSETS

use serde::{Deserialize, Serialize};

use crate::colour::{ycbcr_into, DepthRef, ImageRef};
use crate::error::VisionError;
use crate::filters::{reflect, Kernel, PreparedPlane, PAD};
use crate::grid::PatchGrid;
use crate::layout::{
    DepthPlane, FeatureLayout, ImagePlane, FILTERS, NEIGHBOUR_OFFSETS, N_FILTERS, N_SCALES,
    SCALE_FACTORS,
};
use crate::sat::{Edge, Sat};

/// A depth energy needs valid responses over at least this fraction of its
/// region (inside the image), else it is 0.
pub const MIN_VALID_DEPTH_FRACTION: f64 = 0.1;

/// Patch size of the grid, the one free parameter of the features.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct FeatureConfig {
    pub patch_width: u32,
    pub patch_height: u32,
}

impl Default for FeatureConfig {
    /// 10x10 pixels: a 32x24 grid at 320x240, so the 5x5 window spans
    /// 50x50 pixels and the coarsest super-patch 90x90, i.e. most of a
    /// tabletop object at that resolution. (The paper gives no patch size.)
    fn default() -> Self {
        Self {
            patch_width: 10,
            patch_height: 10,
        }
    }
}

/// The features of all patches of one image.
#[derive(Clone, Debug, PartialEq)]
pub struct PatchFeatures {
    layout: FeatureLayout,
    grid: PatchGrid,
    data: Vec<f64>,
}

impl PatchFeatures {
    pub fn layout(&self) -> &FeatureLayout {
        &self.layout
    }

    pub fn grid(&self) -> &PatchGrid {
        &self.grid
    }

    /// Number of rows: one per patch.
    pub fn len(&self) -> usize {
        self.grid.len()
    }

    pub fn is_empty(&self) -> bool {
        self.grid.is_empty()
    }

    /// Number of columns: 459 or 918.
    pub fn dim(&self) -> usize {
        self.layout.dim()
    }

    /// Row-major `len() x dim()` matrix.
    pub fn data(&self) -> &[f64] {
        &self.data
    }

    pub fn into_data(self) -> Vec<f64> {
        self.data
    }

    /// The feature vector of patch `index` (see [`PatchGrid::index`]), or
    /// `None` past the last patch.
    pub fn row(&self, index: usize) -> Option<&[f64]> {
        let d = self.dim();
        self.data.get(index * d..(index + 1) * d)
    }

    /// The feature vector of patch `(row, col)`.
    pub fn patch(&self, row: u32, col: u32) -> Option<&[f64]> {
        if row >= self.grid.rows || col >= self.grid.cols {
            return None;
        }
        self.row(self.grid.index(row, col))
    }
}

/// Computes [`PatchFeatures`]; keeps its buffers between calls, so reuse one
/// extractor per image stream.
#[derive(Default)]
pub struct FeatureExtractor {
    config: FeatureConfig,
    ws: Workspace,
}

impl FeatureExtractor {
    pub fn new(config: FeatureConfig) -> Result<Self, VisionError> {
        if config.patch_width == 0 || config.patch_height == 0 {
            return Err(VisionError::ZeroPatch {
                width: config.patch_width,
                height: config.patch_height,
            });
        }
        Ok(Self {
            config,
            ws: Workspace::default(),
        })
    }

    pub fn config(&self) -> &FeatureConfig {
        &self.config
    }

    /// The layout this extractor produces.
    pub fn layout(&self, with_depth: bool) -> FeatureLayout {
        FeatureLayout::new(
            self.config.patch_width,
            self.config.patch_height,
            with_depth,
        )
    }

    /// The grid this extractor uses for an image of this size.
    pub fn grid(&self, width: u32, height: u32) -> Result<PatchGrid, VisionError> {
        PatchGrid::new(
            width,
            height,
            self.config.patch_width,
            self.config.patch_height,
        )
    }

    /// Image features: 459 per patch.
    pub fn extract<'a>(
        &mut self,
        image: impl Into<ImageRef<'a>>,
    ) -> Result<PatchFeatures, VisionError> {
        self.run(image.into(), None)
    }

    /// Image and depth features: 918 per patch. `depth` must have the image's
    /// size and at least one valid sample.
    pub fn extract_with_depth<'a>(
        &mut self,
        image: impl Into<ImageRef<'a>>,
        depth: DepthRef<'_>,
    ) -> Result<PatchFeatures, VisionError> {
        self.run(image.into(), Some(depth))
    }

    fn run(
        &mut self,
        image: ImageRef<'_>,
        depth: Option<DepthRef<'_>>,
    ) -> Result<PatchFeatures, VisionError> {
        image.validate()?;
        let grid = self.grid(image.width(), image.height())?;
        if let Some(d) = &depth {
            d.validate(image.width(), image.height())?;
        }
        let layout = self.layout(depth.is_some());
        let groups = if depth.is_some() { 2 } else { 1 };
        let n = grid.len();
        let ws = &mut self.ws;
        ws.energies.clear();
        ws.energies.resize(groups * N_SCALES * n * N_FILTERS, 0.0);

        {
            let [y, cb, cr] = &mut ws.input;
            ycbcr_into(image, [y, cb, cr]);
        }
        ws.group(Group::Image, &grid, 0);
        if let Some(d) = depth {
            depth_planes(d.data, &mut ws.input);
            ws.group(Group::Depth, &grid, 1);
        }

        let dim = layout.dim();
        let energy = |g: usize, s: usize, q: usize| {
            let at = ((g * N_SCALES + s) * n + q) * N_FILTERS;
            &ws.energies[at..at + N_FILTERS]
        };
        // Built by appending in column order: the matrix is written once.
        let mut data = Vec::with_capacity(n * dim);
        for p in 0..n {
            let (r, c) = grid.row_col(p);
            for g in 0..groups {
                for s in 0..N_SCALES {
                    data.extend_from_slice(energy(g, s, p));
                }
                for &(dr, dc) in &NEIGHBOUR_OFFSETS {
                    let (nr, nc) = grid.neighbour(r, c, dr, dc);
                    data.extend_from_slice(energy(g, 0, grid.index(nr, nc)));
                }
            }
        }
        debug_assert_eq!(data.len(), n * dim);
        Ok(PatchFeatures { layout, grid, data })
    }
}

/// One-shot extraction with a fresh extractor.
pub fn extract_features<'a>(
    config: FeatureConfig,
    image: impl Into<ImageRef<'a>>,
    depth: Option<DepthRef<'_>>,
) -> Result<PatchFeatures, VisionError> {
    let mut ex = FeatureExtractor::new(config)?;
    ex.run(image.into(), depth)
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Group {
    Image,
    Depth,
}

impl Group {
    /// Which of the group's three planes filter slot `f` reads.
    fn plane(self, f: usize) -> usize {
        match self {
            Group::Image => match FILTERS[f].image_plane {
                ImagePlane::Y => 0,
                ImagePlane::Cb => 1,
                ImagePlane::Cr => 2,
            },
            Group::Depth => match FILTERS[f].depth_plane {
                DepthPlane::Depth => 0,
                DepthPlane::Validity => 1,
                DepthPlane::InverseDepth => 2,
            },
        }
    }

    /// Whether slot `f`'s responses are restricted to valid depth support.
    fn masked(self, f: usize) -> bool {
        self == Group::Depth && FILTERS[f].depth_plane != DepthPlane::Validity
    }
}

/// Scale-0 depth planes: depth (0 where missing), validity (0/1), inverse
/// depth (0 where missing). Zeros rather than NaN, since masked-out
/// responses are multiplied by 0 and NaN * 0 is NaN.
fn depth_planes(z: &[f32], planes: &mut [Vec<f32>; 3]) {
    let [d, v, inv] = planes;
    for p in [&mut *d, &mut *v, &mut *inv] {
        p.clear();
        p.reserve(z.len());
    }
    for &z in z {
        if DepthRef::is_valid(z) {
            d.push(z);
            v.push(1.0);
            inv.push(1.0 / z);
        } else {
            d.push(0.0);
            v.push(0.0);
            inv.push(0.0);
        }
    }
}

/// Sums of 3x3 blocks of a `w`-wide plane into `dst`
/// (`ceil(w / 3) x ceil(h / 3)`; blocks cut by the border sum what they
/// hold). Applied twice it gives the exact 9x9 block sums, since the 9x9
/// blocks are unions of 3x3 blocks, cut ones included.
fn block_sums3(src: &[f32], w: usize, dst: &mut Vec<f32>) {
    let ws = w.div_ceil(3);
    let full = w / 3;
    dst.clear();
    for band in src.chunks(w * 3) {
        let start = dst.len();
        dst.resize(start + ws, 0.0);
        let out = &mut dst[start..];
        for row in band.chunks_exact(w) {
            let (body, rest) = row.split_at(full * 3);
            for (o, b) in out.iter_mut().zip(body.chunks_exact(3)) {
                *o += b[0] + b[1] + b[2];
            }
            if !rest.is_empty() {
                out[ws - 1] += rest.iter().sum::<f32>();
            }
        }
    }
}

/// Number of full-resolution pixels in block `(i, j)` of factor `f`.
fn block_count(i: usize, j: usize, w: usize, h: usize, f: usize) -> f32 {
    (f.min(w - j * f) * f.min(h - i * f)) as f32
}

/// Reuses every buffer between images.
#[derive(Default)]
struct Workspace {
    /// The group's scale-0 planes: (Y, Cb, Cr) or (D, V, 1/D).
    input: [Vec<f32>; 3],
    /// The group's planes at the current coarse scale.
    scaled: [Vec<f32>; 3],
    /// Block sums at the current coarse scale (image: the three planes;
    /// depth: valid depth and valid count), and the next scale's.
    sums: [Vec<f32>; 3],
    next: [Vec<f32>; 3],
    engine: Engine,
    /// `[group][scale][patch][filter]`.
    energies: Vec<f64>,
}

impl Workspace {
    /// All scales of one group; energies into group slot `g`.
    fn group(&mut self, group: Group, grid: &PatchGrid, g: usize) {
        let (w, h) = (grid.image_width as usize, grid.image_height as usize);
        let n = grid.len();
        for (s, &f) in SCALE_FACTORS.iter().enumerate() {
            let (sw, sh) = (w.div_ceil(f), h.div_ceil(f));
            if s > 0 {
                self.reduce(group, w, h, f);
            }
            let planes = if s == 0 { &self.input } else { &self.scaled };
            let planes = [&planes[0][..], &planes[1][..], &planes[2][..]];
            let at = (g * N_SCALES + s) * n * N_FILTERS;
            let out = &mut self.energies[at..at + n * N_FILTERS];
            let windows = Windows::new(grid, f, sw, sh);
            self.engine.run(group, planes, sw, sh, grid, &windows, out);
        }
    }

    /// The group's planes reduced by `f` (3, then 9, in that order) into
    /// `scaled`: block means; depth averages valid samples only.
    fn reduce(&mut self, group: Group, w: usize, h: usize, f: usize) {
        let sw = w.div_ceil(f);
        // Scale 1 sums the input's 3x3 blocks, scale 2 those sums' 3x3 blocks.
        let used = match group {
            Group::Image => 3,
            Group::Depth => 2,
        };
        for k in 0..used {
            if f == 3 {
                block_sums3(&self.input[k], w, &mut self.next[k]);
            } else {
                block_sums3(&self.sums[k], w.div_ceil(f / 3), &mut self.next[k]);
            }
        }
        std::mem::swap(&mut self.sums, &mut self.next);
        let count = |k: usize| block_count(k / sw, k % sw, w, h, f);
        match group {
            Group::Image => {
                for (src, dst) in self.sums.iter().zip(&mut self.scaled) {
                    dst.clear();
                    dst.extend(src.iter().enumerate().map(|(k, &v)| v / count(k)));
                }
            }
            Group::Depth => {
                let [dsum, vcount, _] = &self.sums;
                let [d, v, inv] = &mut self.scaled;
                d.clear();
                v.clear();
                inv.clear();
                for (k, (&sum, &cnt)) in dsum.iter().zip(vcount).enumerate() {
                    let mean = if cnt > 0.0 { sum / cnt } else { 0.0 };
                    d.push(mean);
                    inv.push(if cnt > 0.0 { 1.0 / mean } else { 0.0 });
                    v.push(cnt / count(k));
                }
            }
        }
    }
}

/// One axis of a patch's scale region, in scale pixels: `[lo, hi)`.
#[derive(Clone, Copy)]
struct Span {
    lo: Edge,
    hi: Edge,
    len: f64,
}

/// Each patch's scale region: `x[col]`, `y[row]` (the region is separable).
struct Windows {
    x: Vec<Span>,
    y: Vec<Span>,
}

impl Windows {
    /// Regions for reduction `factor` on a `sw x sh` scale plane.
    fn new(grid: &PatchGrid, factor: usize, sw: usize, sh: usize) -> Self {
        let k = (factor as i64 - 1) / 2;
        let axis = |count: u32, patch: u32, extent: u32, n: usize| -> Vec<Span> {
            (0..count as i64)
                .map(|i| {
                    let lo = ((i - k) * patch as i64).max(0) as f64 / factor as f64;
                    let hi = ((i + k + 1) * patch as i64).min(extent as i64) as f64 / factor as f64;
                    Span {
                        lo: Edge::new(lo, n),
                        hi: Edge::new(hi, n),
                        len: hi - lo,
                    }
                })
                .collect()
        };
        Self {
            x: axis(grid.cols, grid.patch_width, grid.image_width, sw),
            y: axis(grid.rows, grid.patch_height, grid.image_height, sh),
        }
    }
}

/// Filtering and energy buffers for one scale of one group.
#[derive(Default)]
struct Engine {
    prep: PreparedPlane,
    row: Vec<f32>,
    sat: Sat,
    /// Valid-support masks for radius 1 and 2 (depth only), their tables,
    /// and each patch's valid area per radius.
    mask: [Vec<f32>; 2],
    mask_sat: [Sat; 2],
    valid_area: [Vec<f64>; 2],
    tmp: [Vec<f32>; 2],
}

impl Engine {
    /// The 17 energies of every patch at one scale: `out[p * 17 + f]`.
    #[allow(clippy::too_many_arguments)]
    fn run(
        &mut self,
        group: Group,
        planes: [&[f32]; 3],
        w: usize,
        h: usize,
        grid: &PatchGrid,
        win: &Windows,
        out: &mut [f64],
    ) {
        let Engine {
            prep,
            row,
            sat,
            mask,
            mask_sat,
            valid_area,
            tmp,
        } = self;
        let nominal = grid.patch_width as f64 * grid.patch_height as f64;
        let cells = || {
            (0..grid.len()).map(|p| {
                let (r, c) = grid.row_col(p);
                (p, win.x[c as usize], win.y[r as usize])
            })
        };
        let area = |x: Span, y: Span| x.len * y.len;
        let corners = |x: Span, y: Span| ((x.lo, x.hi), (y.lo, y.hi));

        if group == Group::Depth {
            support_masks(planes[1], w, h, mask, tmp);
            for ((m, table), va) in mask
                .iter()
                .zip(mask_sat.iter_mut())
                .zip(valid_area.iter_mut())
            {
                table.reset(w, h);
                for (y, mrow) in m.chunks_exact(w).enumerate() {
                    table.push_values(y, mrow);
                }
                va.clear();
                va.extend(cells().map(|(_, x, y)| {
                    let (cx, cy) = corners(x, y);
                    table.box_sum(cx, cy)
                }));
            }
        }

        for (plane, &src) in planes.iter().enumerate() {
            let slots: Vec<usize> = (0..N_FILTERS)
                .filter(|&f| group.plane(f) == plane)
                .collect();
            // The row passes this plane's Laws' masks need.
            let mut horizontals = [false; 3];
            for &f in &slots {
                if let Kernel::Laws { horizontal, .. } = FILTERS[f].kernel {
                    horizontals[horizontal.index()] = true;
                }
            }
            prep.prepare(src, w, h, horizontals);
            for &f in &slots {
                let kernel = FILTERS[f].kernel;
                sat.reset(w, h);
                let masked = group.masked(f);
                if masked {
                    let m = &mask[kernel.radius() - 1];
                    prep.rows(kernel, row, |y, r| {
                        sat.push_masked_squares(y, r, &m[y * w..][..w])
                    });
                } else {
                    prep.rows(kernel, row, |y, r| sat.push_squares(y, r));
                }
                for (p, x, y) in cells() {
                    // Table differences can dip a hair below zero on
                    // flat regions; an energy cannot.
                    let (cx, cy) = corners(x, y);
                    let sum = sat.box_sum(cx, cy).max(0.0);
                    let e = if masked {
                        let valid = valid_area[kernel.radius() - 1][p];
                        if valid > 0.0 && valid >= MIN_VALID_DEPTH_FRACTION * area(x, y) {
                            sum * nominal / valid
                        } else {
                            0.0
                        }
                    } else {
                        sum * nominal / area(x, y)
                    };
                    out[p * N_FILTERS + f] = e;
                }
            }
        }
    }
}

/// `mask[r - 1][y * w + x]` is 1 where every pixel of the `(2r+1)^2` support
/// around `(x, y)` (symmetric padding) has valid depth (`validity > 0`):
/// separable box counts of the padded 0/1 plane, compared with the full count.
fn support_masks(
    validity: &[f32],
    w: usize,
    h: usize,
    mask: &mut [Vec<f32>; 2],
    tmp: &mut [Vec<f32>; 2],
) {
    let pw = w + 2 * PAD;
    let [padded, counts] = tmp;
    padded.clear();
    for py in 0..h + 2 * PAD {
        let row = &validity[reflect(py as isize - PAD as isize, h) * w..][..w];
        padded.extend(
            (0..pw).map(|px| (row[reflect(px as isize - PAD as isize, w)] > 0.0) as u8 as f32),
        );
    }
    for (r, m) in (1..=2usize).zip(mask.iter_mut()) {
        let taps = PAD - r..=PAD + r;
        counts.clear();
        counts.resize((h + 2 * PAD) * w, 0.0);
        for (py, out) in counts.chunks_exact_mut(w).enumerate() {
            let prow = &padded[py * pw..][..pw];
            for d in taps.clone() {
                for (o, &v) in out.iter_mut().zip(&prow[d..d + w]) {
                    *o += v;
                }
            }
        }
        m.clear();
        m.resize(h * w, 0.0);
        let full = ((2 * r + 1) * (2 * r + 1)) as f32;
        for (y, out) in m.chunks_exact_mut(w).enumerate() {
            for d in taps.clone() {
                for (o, &v) in out.iter_mut().zip(&counts[(y + d) * w..][..w]) {
                    *o += v;
                }
            }
            for o in out.iter_mut() {
                *o = (*o == full) as u8 as f32;
            }
        }
    }
}
