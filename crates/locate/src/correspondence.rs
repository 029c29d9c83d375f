//! Footnote 5: reject a 3-D point whose projections in the views show
//! different things, by comparing small image windows around them.

use crate::model::PreparedView;
use crate::LocateError;
use nalgebra::Point3;
use serde::Deserialize;

/// A grey-level image, row-major, one byte per pixel.
#[derive(Debug, Clone, Copy)]
pub struct GrayView<'a> {
    pub width: usize,
    pub height: usize,
    pub pixels: &'a [u8],
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CorrespondenceConfig {
    /// Windows are (2 h + 1) pixels square.
    pub half_window: usize,
    /// Lowest acceptable mean normalised cross-correlation between views' windows.
    pub min_ncc: f64,
}

impl Default for CorrespondenceConfig {
    fn default() -> Self {
        Self {
            half_window: 5,
            min_ncc: 0.3,
        }
    }
}

impl CorrespondenceConfig {
    pub(crate) fn validate(&self) -> Result<(), LocateError> {
        if self.half_window == 0 || !(-1.0..=1.0).contains(&self.min_ncc) {
            return Err(LocateError::BadConfig {
                reason: format!(
                    "correspondence: half_window = {}, min_ncc = {}; expected >= 1 and in [-1, 1]",
                    self.half_window, self.min_ncc
                ),
            });
        }
        Ok(())
    }

    fn window(&self, img: &GrayView<'_>, u: f64, v: f64) -> Option<Vec<f64>> {
        let h = self.half_window as i64;
        let (cu, cv) = (u.round() as i64, v.round() as i64);
        if cu - h < 0 || cv - h < 0 || cu + h >= img.width as i64 || cv + h >= img.height as i64 {
            return None;
        }
        if img.pixels.len() < img.width * img.height {
            return None;
        }
        let mut out = Vec::with_capacity(((2 * h + 1) * (2 * h + 1)) as usize);
        for y in cv - h..=cv + h {
            let row = &img.pixels[y as usize * img.width..][..img.width];
            out.extend(
                row[(cu - h) as usize..=(cu + h) as usize]
                    .iter()
                    .map(|&b| b as f64),
            );
        }
        Some(out)
    }

    /// True when the windows around `p`'s projections in the supporting views
    /// (bit i of `views_mask`) agree, or when fewer than two can be compared.
    pub(crate) fn consistent(
        &self,
        views: &[PreparedView],
        images: &[GrayView<'_>],
        p: &Point3<f64>,
        views_mask: u32,
    ) -> bool {
        let windows: Vec<Vec<f64>> = views
            .iter()
            .zip(images)
            .enumerate()
            .filter(|(i, _)| views_mask & (1 << i) != 0)
            .filter_map(|(_, (v, img))| {
                let (u, pv, _) = v.project(p)?;
                self.window(img, u, pv)
            })
            .collect();
        if windows.len() < 2 {
            return true;
        }
        let mut total = 0.0;
        let mut pairs = 0;
        for (i, a) in windows.iter().enumerate() {
            for b in &windows[i + 1..] {
                total += ncc(a, b);
                pairs += 1;
            }
        }
        total / pairs as f64 >= self.min_ncc
    }
}

/// Normalised cross-correlation; two flat windows match if equally bright.
pub fn ncc(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (dx, dy) = (x - ma, y - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    const FLAT: f64 = 1e-6;
    match (saa < FLAT, sbb < FLAT) {
        (true, true) => {
            if (ma - mb).abs() < 8.0 {
                1.0
            } else {
                0.0
            }
        }
        (true, false) | (false, true) => 0.0,
        (false, false) => sab / (saa * sbb).sqrt(),
    }
}
