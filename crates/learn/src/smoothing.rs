//! Eq. 1, the camera position-error model: the probability that (u, v) is a
//! grasping point in the image the camera *would* have taken is the
//! per-patch probability map of the image it did take, averaged under the
//! Gaussian density of the offset (ε_u, ε_v) ~ N(0, σ²) (Sec. 3.4).
//!
//! On the patch grid the integral becomes a discrete convolution with a
//! sampled Gaussian, truncated at 4σ. It is separable (rows, then columns).
//! At the border the weights are renormalised over the cells that exist:
//! this is Eq. 1 conditioned on the offset landing inside the image, and it
//! keeps a uniform map uniform (no darkening at the edges). Because the valid
//! window is a rectangle, per-axis renormalisation equals the 2-D one exactly.
//!
//! Units: σ is in *patches* (grid cells). A σ measured in pixels is divided by
//! the patch pitch; [`GridSigma::from_pixels`] does that per axis for
//! rectangular patches.

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// Truncation radius of the kernel, in standard deviations.
pub const TRUNCATE_SIGMAS: f64 = 4.0;

/// Standard deviation of the Eq. 1 offset along each grid axis, in patches.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridSigma {
    /// Along rows (the v / vertical image axis), in patch heights.
    pub rows: f64,
    /// Along columns (the u / horizontal image axis), in patch widths.
    pub cols: f64,
}

impl GridSigma {
    /// The same σ (in patches) on both axes.
    pub fn isotropic(sigma_patches: f64) -> Self {
        Self {
            rows: sigma_patches,
            cols: sigma_patches,
        }
    }

    /// Converts σ in pixels (the paper's ε_u, ε_v) into patch units for
    /// patches `patch_height` x `patch_width` pixels apart.
    pub fn from_pixels(sigma_pixels: f64, patch_height: f64, patch_width: f64) -> Self {
        Self {
            rows: sigma_pixels / patch_height,
            cols: sigma_pixels / patch_width,
        }
    }
}

/// Sampled, unnormalised Gaussian `exp(-k²/2σ²)` for `k = -r..=r`.
fn kernel(sigma: f64) -> Vec<f64> {
    let r = (TRUNCATE_SIGMAS * sigma).ceil() as usize;
    (0..=2 * r)
        .map(|i| {
            let k = i as f64 - r as f64;
            (-0.5 * k * k / (sigma * sigma)).exp()
        })
        .collect()
}

fn check_sigma(name: &'static str, s: f64) -> Result<()> {
    // The upper bound only keeps the kernel length sane; a σ of a million
    // patches is certainly a units mistake.
    if s.is_finite() && (0.0..=1e6).contains(&s) {
        Ok(())
    } else {
        Err(LearnError::Parameter {
            name,
            reason: format!("{s} is not a finite value in [0, 1e6] patches"),
        })
    }
}

/// One border-normalised 1-D pass over `n` values `src[off + i * stride]`.
fn pass(src: &[f64], dst: &mut [f64], n: usize, off: usize, stride: usize, k: &[f64]) {
    let r = (k.len() / 2) as isize;
    for i in 0..n as isize {
        let lo = (i - r).max(0);
        let hi = (i + r).min(n as isize - 1);
        let (mut acc, mut wsum) = (0.0, 0.0);
        for j in lo..=hi {
            let w = k[(j - i + r) as usize];
            acc += w * src[off + j as usize * stride];
            wsum += w;
        }
        dst[off + i as usize * stride] = acc / wsum;
    }
}

/// Smooths a `rows x cols` row-major probability map with the Eq. 1 Gaussian.
/// σ = 0 on an axis leaves that axis unchanged. Errors on a wrong buffer
/// size, a non-finite value (naming its cell) or a bad σ.
pub fn smooth_probability_map(
    map: &[f64],
    rows: usize,
    cols: usize,
    sigma: GridSigma,
) -> Result<Vec<f64>> {
    if rows.checked_mul(cols) != Some(map.len()) {
        return Err(LearnError::Shape {
            rows,
            cols,
            len: map.len(),
        });
    }
    check_sigma("sigma.rows", sigma.rows)?;
    check_sigma("sigma.cols", sigma.cols)?;
    if let Some(i) = map.iter().position(|v| !v.is_finite()) {
        return Err(LearnError::NonFiniteCell {
            row: i / cols,
            col: i % cols,
            value: map[i],
        });
    }
    let mut cur = map.to_vec();
    let mut tmp = vec![0.0; map.len()];
    if sigma.cols > 0.0 {
        let k = kernel(sigma.cols);
        for r in 0..rows {
            pass(&cur, &mut tmp, cols, r * cols, 1, &k);
        }
        std::mem::swap(&mut cur, &mut tmp);
    }
    if sigma.rows > 0.0 {
        let k = kernel(sigma.rows);
        for c in 0..cols {
            pass(&cur, &mut tmp, rows, c, cols, &k);
        }
        std::mem::swap(&mut cur, &mut tmp);
    }
    Ok(cur)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct 2-D reference: the full product kernel over the valid window,
    /// normalised by its own weight sum.
    fn direct(map: &[f64], rows: usize, cols: usize, s: GridSigma) -> Vec<f64> {
        let rr = (TRUNCATE_SIGMAS * s.rows).ceil() as isize;
        let rc = (TRUNCATE_SIGMAS * s.cols).ceil() as isize;
        let mut out = vec![0.0; map.len()];
        for i in 0..rows as isize {
            for j in 0..cols as isize {
                let (mut acc, mut ws) = (0.0, 0.0);
                for a in -rr..=rr {
                    for b in -rc..=rc {
                        let (y, x) = (i + a, j + b);
                        if y < 0 || x < 0 || y >= rows as isize || x >= cols as isize {
                            continue;
                        }
                        let (af, bf) = (a as f64, b as f64);
                        let w = (-0.5 * af * af / (s.rows * s.rows)).exp()
                            * (-0.5 * bf * bf / (s.cols * s.cols)).exp();
                        acc += w * map[y as usize * cols + x as usize];
                        ws += w;
                    }
                }
                out[i as usize * cols + j as usize] = acc / ws;
            }
        }
        out
    }

    #[test]
    fn uniform_map_stays_uniform() {
        let (rows, cols) = (13, 17);
        let map = vec![0.37; rows * cols];
        let out = smooth_probability_map(&map, rows, cols, GridSigma::isotropic(2.5)).unwrap();
        for v in out {
            assert!((v - 0.37).abs() < 1e-14, "{v}");
        }
    }

    #[test]
    fn delta_becomes_normalised_gaussian_with_given_sigma() {
        // Far enough from the border (2 kernel radii) that no cell the delta
        // reaches has a truncated window: there border renormalisation would
        // (rightly) not conserve mass.
        let (rows, cols) = (61, 81);
        let sigma = GridSigma {
            rows: 2.0,
            cols: 3.0,
        };
        let (ci, cj) = (30usize, 40usize);
        let mut map = vec![0.0; rows * cols];
        map[ci * cols + cj] = 1.0;
        let out = smooth_probability_map(&map, rows, cols, sigma).unwrap();
        let total: f64 = out.iter().sum();
        assert!((total - 1.0).abs() < 1e-12, "mass {total}");
        let (mut vr, mut vc, mut cov) = (0.0, 0.0, 0.0);
        for i in 0..rows {
            for j in 0..cols {
                let (di, dj) = (i as f64 - ci as f64, j as f64 - cj as f64);
                let v = out[i * cols + j];
                vr += v * di * di;
                vc += v * dj * dj;
                cov += v * di * dj;
            }
        }
        // Truncation at 4σ loses ~1e-3 of the variance.
        assert!((vr.sqrt() - 2.0).abs() < 5e-3, "row sigma {}", vr.sqrt());
        assert!((vc.sqrt() - 3.0).abs() < 5e-3, "col sigma {}", vc.sqrt());
        assert!(cov.abs() < 1e-12);
        // Shape: the ratio of neighbouring values is the Gaussian's.
        let c = out[ci * cols + cj];
        let right = out[ci * cols + cj + 1];
        assert!((right / c - (-0.5f64 / 9.0).exp()).abs() < 1e-12);
    }

    #[test]
    fn matches_direct_2d_reference_including_borders() {
        let (rows, cols) = (11, 9);
        let map: Vec<f64> = (0..rows * cols)
            .map(|i| ((i * 7919) % 101) as f64 / 100.0)
            .collect();
        for s in [
            GridSigma::isotropic(0.7),
            GridSigma {
                rows: 1.3,
                cols: 2.2,
            },
            GridSigma::isotropic(5.0), // kernel wider than the grid
        ] {
            let fast = smooth_probability_map(&map, rows, cols, s).unwrap();
            let slow = direct(&map, rows, cols, s);
            for (a, b) in fast.iter().zip(&slow) {
                assert!((a - b).abs() < 1e-12, "{a} vs {b} for {s:?}");
            }
        }
    }

    #[test]
    fn zero_sigma_is_identity_and_bad_input_errors() {
        let map = vec![0.1, 0.9, 0.4, 0.2, 0.3, 0.8];
        let out = smooth_probability_map(&map, 2, 3, GridSigma::isotropic(0.0)).unwrap();
        assert_eq!(out, map);
        assert!(smooth_probability_map(&map, 4, 3, GridSigma::isotropic(1.0)).is_err());
        assert!(smooth_probability_map(&map, 2, 3, GridSigma::isotropic(-1.0)).is_err());
        assert!(smooth_probability_map(&map, 2, 3, GridSigma::isotropic(f64::NAN)).is_err());
        let mut bad = map.clone();
        bad[4] = f64::NAN;
        let err = smooth_probability_map(&bad, 2, 3, GridSigma::isotropic(1.0)).unwrap_err();
        assert!(matches!(
            err,
            LearnError::NonFiniteCell { row: 1, col: 1, .. }
        ));
    }

    #[test]
    fn pixel_units_convert_per_axis() {
        let s = GridSigma::from_pixels(12.0, 6.0, 4.0);
        assert_eq!(
            s,
            GridSigma {
                rows: 2.0,
                cols: 3.0
            }
        );
    }
}
