//! Feature matrices as this crate sees them, the layout tag a model file
//! records, and per-dimension standardisation.
//!
//! The feature extractor (`crates/vision`) is deliberately not a dependency:
//! features arrive as a dense row-major matrix (one row per patch, one column
//! per feature dimension) and a [`FeatureLayout`] naming how the columns were
//! produced, so a model trained on one layout is never applied to another.

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// Names the feature layout a model was trained on: an id chosen by the
/// feature extractor (for example `"saxena-459-v1"`) and the number of
/// dimensions (459 for image features, 918 with depth; Sec. 3.3).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureLayout {
    pub id: String,
    pub dims: usize,
}

impl FeatureLayout {
    pub fn new(id: impl Into<String>, dims: usize) -> Self {
        Self {
            id: id.into(),
            dims,
        }
    }
}

/// A borrowed dense feature matrix, row-major: `data[row * cols + col]`.
#[derive(Clone, Copy, Debug)]
pub struct Features<'a> {
    data: &'a [f64],
    rows: usize,
    cols: usize,
}

impl<'a> Features<'a> {
    /// Wraps `data` as `rows x cols`. Values are checked for finiteness where
    /// they are used (fit, predict), so that the error can name the row.
    pub fn new(data: &'a [f64], rows: usize, cols: usize) -> Result<Self> {
        if rows.checked_mul(cols) != Some(data.len()) {
            return Err(LearnError::Shape {
                rows,
                cols,
                len: data.len(),
            });
        }
        Ok(Self { data, rows, cols })
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn data(&self) -> &'a [f64] {
        self.data
    }

    /// Row `i`; panics if out of range, like slice indexing (internal callers
    /// only pass valid rows).
    pub fn row(&self, i: usize) -> &'a [f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// Errors with the first non-finite value's row and column.
    pub fn check_finite(&self) -> Result<()> {
        for row in 0..self.rows {
            check_row_finite(self.row(row), row)?;
        }
        Ok(())
    }
}

/// Errors if any index in `rows` is not a row of a `n`-row matrix.
pub(crate) fn check_rows(rows: &[usize], n: usize) -> Result<()> {
    match rows.iter().find(|&&r| r >= n) {
        None => Ok(()),
        Some(&row) => Err(LearnError::RowOutOfRange { row, rows: n }),
    }
}

pub(crate) fn check_row_finite(values: &[f64], row: usize) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(col) => Err(LearnError::NonFiniteFeature {
            row,
            col,
            value: values[col],
        }),
    }
}

/// Per-dimension standardisation `z = (c(x) - mean) / std`, fitted on the
/// training rows and stored with the model so prediction applies exactly the
/// same map. A dimension that is constant on the training set has `std = 0`
/// and standardises to 0: it carries no information for the fit, and its
/// weight stays exactly 0.
///
/// `c` is the identity, or with `log_scale` the log compression
/// `c(x) = sign(x) ln(1 + |x| / s)`: the filter energies of Sec. 3.3 span
/// several orders of magnitude between flat and textured patches, and a
/// linear model on the raw energies is dominated by the few largest ones.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Standardizer {
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    /// Per-dimension scale `s` of the log compression (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_scale: Option<Vec<f64>>,
}

/// Where the log compression bends, as a fraction of a dimension's mean
/// magnitude on the training rows: values well below it are near-linear,
/// values above it logarithmic.
pub const LOG_SCALE_FRACTION: f64 = 0.01;

#[inline]
fn compress(x: f64, scale: f64) -> f64 {
    (x.abs() / scale).ln_1p().copysign(x)
}

impl Standardizer {
    /// Fits on the given rows of `x` (all rows if `rows` is `None`).
    /// Two passes (mean, then squared deviations) for accuracy; population
    /// standard deviation. Errors on a non-finite value, naming its row in
    /// `x`, and on an empty row set.
    pub fn fit(x: Features<'_>, rows: Option<&[usize]>) -> Result<Self> {
        Self::fit_with(x, rows, false)
    }

    /// As [`Standardizer::fit`], with the log compression when `log` is set
    /// (its scale from the same rows, [`LOG_SCALE_FRACTION`]).
    pub fn fit_with(x: Features<'_>, rows: Option<&[usize]>, log: bool) -> Result<Self> {
        let d = x.cols();
        let all: Vec<usize>;
        let rows = match rows {
            Some(r) => r,
            None => {
                all = (0..x.rows()).collect();
                &all
            }
        };
        if rows.is_empty() {
            return Err(LearnError::Empty {
                context: " (standardisation)".into(),
            });
        }
        check_rows(rows, x.rows())?;
        let log_scale = if log {
            let mut magnitude = vec![0.0; d];
            for &r in rows {
                let v = x.row(r);
                check_row_finite(v, r)?;
                for j in 0..d {
                    magnitude[j] += v[j].abs();
                }
            }
            Some(
                magnitude
                    .iter()
                    .map(|m| {
                        let s = LOG_SCALE_FRACTION * m / rows.len() as f64;
                        // An all-zero dimension: any scale, it standardises to 0.
                        if s.is_normal() {
                            s
                        } else {
                            1.0
                        }
                    })
                    .collect::<Vec<f64>>(),
            )
        } else {
            None
        };
        let c = |j: usize, v: f64| match &log_scale {
            Some(s) => compress(v, s[j]),
            None => v,
        };
        let mut sum = vec![0.0; d];
        let mut min = vec![f64::INFINITY; d];
        let mut max = vec![f64::NEG_INFINITY; d];
        for &r in rows {
            let v = x.row(r);
            check_row_finite(v, r)?;
            for j in 0..d {
                let v = c(j, v[j]);
                sum[j] += v;
                min[j] = min[j].min(v);
                max[j] = max[j].max(v);
            }
        }
        let n = rows.len() as f64;
        let mean: Vec<f64> = sum.iter().map(|s| s / n).collect();
        let mut ss = vec![0.0; d];
        for &r in rows {
            let v = x.row(r);
            for j in 0..d {
                let e = c(j, v[j]) - mean[j];
                ss[j] += e * e;
            }
        }
        let std = (0..d)
            .map(|j| {
                // Constancy is decided exactly (min == max) rather than by a
                // tiny std, which rounding in the mean would produce.
                let s = (ss[j] / n).sqrt();
                if min[j] == max[j] || s.is_nan() || s <= 0.0 || s.is_infinite() {
                    0.0
                } else {
                    s
                }
            })
            .collect();
        Ok(Self {
            mean,
            std,
            log_scale,
        })
    }

    pub fn dims(&self) -> usize {
        self.mean.len()
    }

    /// Indices of the dimensions that vary on the training set.
    pub fn active(&self) -> Vec<usize> {
        (0..self.dims()).filter(|&j| self.std[j] > 0.0).collect()
    }

    /// Standardised value of dimension `j`.
    #[inline]
    pub fn z(&self, j: usize, x: f64) -> f64 {
        if self.std[j] > 0.0 {
            let x = match &self.log_scale {
                Some(s) => compress(x, s[j]),
                None => x,
            };
            (x - self.mean[j]) / self.std[j]
        } else {
            0.0
        }
    }

    /// Standardises a whole matrix into a new row-major buffer (checks
    /// dimensions and finiteness).
    pub fn transform(&self, x: Features<'_>) -> Result<Vec<f64>> {
        if x.cols() != self.dims() {
            return Err(LearnError::Dims {
                expected: self.dims(),
                got: x.cols(),
            });
        }
        let mut out = Vec::with_capacity(x.data().len());
        for r in 0..x.rows() {
            let v = x.row(r);
            check_row_finite(v, r)?;
            out.extend(v.iter().enumerate().map(|(j, &xj)| self.z(j, xj)));
        }
        Ok(out)
    }
}
