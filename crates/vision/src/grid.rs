//! The patch grid of Sec. 3.3 ("we begin by dividing the image into small
//! rectangular patches").
//!
//! Patches tile the image from the top-left corner: patch `(row, col)`
//! covers pixels `x in [col * pw, (col + 1) * pw)`, `y in [row * ph,
//! (row + 1) * ph)`. When the image size is not a multiple of the patch
//! size, the right and bottom strips that do not fill a whole patch belong
//! to no patch (they still feed the filters and the coarse-scale windows).
//! Pixel coordinates follow `crates/camera`: the centre of pixel (u, v) is
//! at (u, v).

use serde::{Deserialize, Serialize};

use crate::error::VisionError;
use crate::layout::WINDOW;

/// Geometry of the patch grid of one image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct PatchGrid {
    pub image_width: u32,
    pub image_height: u32,
    pub patch_width: u32,
    pub patch_height: u32,
    /// Number of patch rows: `image_height / patch_height`.
    pub rows: u32,
    /// Number of patch columns: `image_width / patch_width`.
    pub cols: u32,
}

/// A patch's pixel rectangle: `[x, x + width) x [y, y + height)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PixelRect {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

impl PatchGrid {
    /// The grid for an image; errors when the image cannot hold the 5x5
    /// patch window (a grid of at least 5x5 patches, so that at least one
    /// patch has a real neighbourhood and border mirroring stays inside the
    /// grid).
    pub fn new(
        image_width: u32,
        image_height: u32,
        patch_width: u32,
        patch_height: u32,
    ) -> Result<Self, VisionError> {
        if patch_width == 0 || patch_height == 0 {
            return Err(VisionError::ZeroPatch {
                width: patch_width,
                height: patch_height,
            });
        }
        if image_width == 0 || image_height == 0 {
            return Err(VisionError::ZeroSize {
                what: "image",
                width: image_width,
                height: image_height,
            });
        }
        let (rows, cols) = (image_height / patch_height, image_width / patch_width);
        if (rows as usize) < WINDOW || (cols as usize) < WINDOW {
            return Err(VisionError::ImageTooSmall {
                width: image_width,
                height: image_height,
                patch_width,
                patch_height,
                min_width: WINDOW as u64 * patch_width as u64,
                min_height: WINDOW as u64 * patch_height as u64,
            });
        }
        Ok(Self {
            image_width,
            image_height,
            patch_width,
            patch_height,
            rows,
            cols,
        })
    }

    /// Number of patches.
    pub fn len(&self) -> usize {
        self.rows as usize * self.cols as usize
    }

    /// Never true for a constructed grid (at least 5x5); here for clippy's
    /// `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Row-major patch index: the row of the feature matrix.
    pub fn index(&self, row: u32, col: u32) -> usize {
        row as usize * self.cols as usize + col as usize
    }

    /// Inverse of [`index`](Self::index).
    pub fn row_col(&self, index: usize) -> (u32, u32) {
        let cols = self.cols as usize;
        ((index / cols) as u32, (index % cols) as u32)
    }

    pub fn rect(&self, row: u32, col: u32) -> PixelRect {
        PixelRect {
            x: col * self.patch_width,
            y: row * self.patch_height,
            width: self.patch_width,
            height: self.patch_height,
        }
    }

    /// Pixel centre `(u, v)` of a patch.
    pub fn centre(&self, row: u32, col: u32) -> (f64, f64) {
        let (pw, ph) = (self.patch_width as f64, self.patch_height as f64);
        (
            col as f64 * pw + (pw - 1.0) / 2.0,
            row as f64 * ph + (ph - 1.0) / 2.0,
        )
    }

    /// Pixel centres of all patches in feature-matrix row order.
    pub fn centres(&self) -> Vec<(f64, f64)> {
        (0..self.len())
            .map(|i| {
                let (r, c) = self.row_col(i);
                self.centre(r, c)
            })
            .collect()
    }

    /// The patch containing pixel position `(u, v)`, if any.
    pub fn patch_at(&self, u: f64, v: f64) -> Option<(u32, u32)> {
        // Pixel u covers [u - 0.5, u + 0.5).
        let (x, y) = (u + 0.5, v + 0.5);
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let col = (x / self.patch_width as f64).floor();
        let row = (y / self.patch_height as f64).floor();
        (row < self.rows as f64 && col < self.cols as f64).then_some((row as u32, col as u32))
    }

    /// The neighbour at offset `(dr, dc)`, `|dr|, |dc| <= 2`. Off the grid
    /// the grid is mirrored like the pixels (half-sample: row -1 is row 0,
    /// row -2 is row 1), so a border patch's missing neighbours are copies
    /// of real ones next to it rather than zeros the model would read as
    /// "no texture".
    pub fn neighbour(&self, row: u32, col: u32, dr: i32, dc: i32) -> (u32, u32) {
        let fold = |i: i64, n: u32| -> u32 {
            let n = n as i64;
            let m = i.rem_euclid(2 * n);
            (if m < n { m } else { 2 * n - 1 - m }) as u32
        };
        (
            fold(row as i64 + dr as i64, self.rows),
            fold(col as i64 + dc as i64, self.cols),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry() {
        let g = PatchGrid::new(320, 240, 10, 10).unwrap();
        assert_eq!((g.rows, g.cols, g.len()), (24, 32, 768));
        assert_eq!(g.centre(0, 0), (4.5, 4.5));
        assert_eq!(g.centre(23, 31), (314.5, 234.5));
        assert_eq!(g.patch_at(4.5, 4.5), Some((0, 0)));
        assert_eq!(g.patch_at(9.4, 0.0), Some((0, 0)));
        assert_eq!(g.patch_at(9.5, 0.0), Some((0, 1)));
        assert_eq!(g.patch_at(-0.6, 0.0), None);
        assert_eq!(g.patch_at(319.4, 239.4), Some((23, 31)));
        assert_eq!(g.patch_at(319.5, 0.0), None);
        assert_eq!(g.row_col(g.index(7, 9)), (7, 9));
        assert_eq!(
            g.rect(1, 2),
            PixelRect {
                x: 20,
                y: 10,
                width: 10,
                height: 10
            }
        );
    }

    #[test]
    fn leftover_strips_are_outside_the_grid() {
        let g = PatchGrid::new(63, 47, 10, 9).unwrap();
        assert_eq!((g.rows, g.cols), (5, 6));
        assert_eq!(g.patch_at(60.0, 0.0), None);
        assert_eq!(g.patch_at(0.0, 45.0), None);
    }

    #[test]
    fn neighbours_mirror_at_the_border() {
        let g = PatchGrid::new(50, 60, 10, 10).unwrap();
        assert_eq!(g.neighbour(0, 0, -1, -2), (0, 1));
        assert_eq!(g.neighbour(0, 0, -2, -1), (1, 0));
        assert_eq!(g.neighbour(5, 4, 1, 2), (5, 3));
        assert_eq!(g.neighbour(5, 4, 2, 1), (4, 4));
        assert_eq!(g.neighbour(2, 2, 2, -2), (4, 0));
    }

    #[test]
    fn too_small() {
        let e = PatchGrid::new(49, 50, 10, 10).unwrap_err();
        assert!(matches!(
            e,
            VisionError::ImageTooSmall { min_width: 50, .. }
        ));
        assert!(e.to_string().contains("at least 50x50 pixels"), "{e}");
        assert!(matches!(
            PatchGrid::new(50, 50, 0, 10),
            Err(VisionError::ZeroPatch { .. })
        ));
        assert!(matches!(
            PatchGrid::new(0, 50, 10, 10),
            Err(VisionError::ZeroSize { .. })
        ));
    }
}
