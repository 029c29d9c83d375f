//! The context stage: a second logistic regression on the Eq. 2 probability
//! map, reading each patch's neighbourhood in the map.
//!
//! Eq. 2 scores every patch from its own 459 features, and a linear model
//! cannot express "object on both sides": it scores the ends of a spoon or
//! a pencil like their middles, and a textured table like an object part.
//! This stage sees the first stage's map around a patch (a square window of
//! its logits) and, for each of four directions and each distance up to the
//! window's radius, how strongly the patches at that distance on opposite
//! sides both fire (their product and their minimum). It is fitted the way
//! Eq. 2 is (Newton on standardised inputs, balanced negatives, the
//! intercept corrected to a balanced prior), on the first stage's maps of
//! the training images. Eq. 1's smoothing is applied to its output as it
//! was to Eq. 2's.

use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::features::{Features, Standardizer};
use crate::logistic::{fit_logistic, LogisticConfig, LogisticModel};
use crate::sampling::rng_for;

/// Window radius in patches of the models `stair train` fits: a 13 x 13
/// window, 40 % of a 320 x 240 image's width with 10-pixel patches.
pub const DEFAULT_RADIUS: usize = 6;

/// Radii a model file may hold (a radius of 0 reads no neighbour).
pub const MAX_RADIUS: usize = 16;

/// First-stage probabilities are clamped to this distance from 0 and 1
/// before their logits are taken, so a saturated patch has a finite input.
const PROBABILITY_FLOOR: f64 = 1e-6;

/// The directions whose opposite neighbours are paired: along rows, along
/// columns and both diagonals, as (row step, column step).
const DIRECTIONS: [(isize, isize); 4] = [(0, 1), (1, 0), (1, 1), (1, -1)];

/// Inputs per patch for a window of `radius`: the (2r+1)^2 logits of the
/// window, then per distance d = 1..r and per direction the product and the
/// minimum of the two probabilities d patches away on opposite sides.
pub fn context_dims(radius: usize) -> usize {
    (2 * radius + 1).pow(2) + 2 * DIRECTIONS.len() * radius
}

fn logit(p: f64) -> f64 {
    let p = p.clamp(PROBABILITY_FLOOR, 1.0 - PROBABILITY_FLOOR);
    (p / (1.0 - p)).ln()
}

fn check_map(p: &[f64], rows: usize, cols: usize) -> Result<()> {
    if rows.checked_mul(cols) != Some(p.len()) {
        return Err(LearnError::Shape {
            rows,
            cols,
            len: p.len(),
        });
    }
    if let Some(i) = p.iter().position(|v| !(0.0..=1.0).contains(v)) {
        return Err(LearnError::NonFiniteValue {
            what: "first-stage probability (expected a value in [0, 1])",
            index: i,
            value: p[i],
        });
    }
    Ok(())
}

/// The context inputs of every patch of a `rows x cols` probability map
/// (row-major), [`context_dims`] per patch. Outside the map the window
/// repeats the nearest border patch's logit (an image edge says nothing
/// about what lies beyond it) and the paired probabilities count as 0 (no
/// object continues there as far as the image shows).
pub fn context_features(p: &[f64], rows: usize, cols: usize, radius: usize) -> Result<Vec<f64>> {
    check_map(p, rows, cols)?;
    let dims = context_dims(radius);
    let logits: Vec<f64> = p.iter().map(|&v| logit(v)).collect();
    let r = radius as isize;
    let at = |i: isize, j: isize| -> Option<usize> {
        (i >= 0 && j >= 0 && (i as usize) < rows && (j as usize) < cols)
            .then(|| i as usize * cols + j as usize)
    };
    let mut out = Vec::with_capacity(p.len() * dims);
    for i in 0..rows as isize {
        for j in 0..cols as isize {
            for di in -r..=r {
                for dj in -r..=r {
                    let ci = (i + di).clamp(0, rows as isize - 1) as usize;
                    let cj = (j + dj).clamp(0, cols as isize - 1) as usize;
                    out.push(logits[ci * cols + cj]);
                }
            }
            for d in 1..=r {
                for (si, sj) in DIRECTIONS {
                    let a = at(i + d * si, j + d * sj).map_or(0.0, |k| p[k]);
                    let b = at(i - d * si, j - d * sj).map_or(0.0, |k| p[k]);
                    out.push(a * b);
                    out.push(a.min(b));
                }
            }
        }
    }
    Ok(out)
}

/// The fitted context stage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContextModel {
    /// Window radius in patches.
    pub radius: usize,
    pub standardization: Standardizer,
    pub logistic: LogisticModel,
}

impl ContextModel {
    pub fn dims(&self) -> usize {
        context_dims(self.radius)
    }

    /// The context stage's P(z = 1) per patch from the first stage's map.
    pub fn predict(&self, p: &[f64], rows: usize, cols: usize) -> Result<Vec<f64>> {
        let x = context_features(p, rows, cols, self.radius)?;
        let x = Features::new(&x, p.len(), self.dims())?;
        self.logistic.predict_proba(&self.standardization, x)
    }
}

/// One training image for the context stage: the first stage's map and the
/// patch labels, row-major.
#[derive(Clone, Debug)]
pub struct ContextImage {
    pub probability: Vec<f64>,
    pub labels: Vec<bool>,
    pub rows: usize,
    pub cols: usize,
}

/// How [`fit_context`] samples and fits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContextParams {
    pub radius: usize,
    /// Negatives drawn per positive from each image (as many as for one
    /// positive when it has none), all fitted.
    pub negatives_per_image: usize,
    pub logistic: LogisticConfig,
    pub seed: u64,
}

impl Default for ContextParams {
    fn default() -> Self {
        Self {
            radius: DEFAULT_RADIUS,
            negatives_per_image: 3,
            logistic: LogisticConfig::default(),
            seed: 0,
        }
    }
}

/// Fits the context stage on `images` (deterministic for a seed; `stream`
/// separates the general model's draws from each class's).
pub fn fit_context(
    images: &[ContextImage],
    params: &ContextParams,
    stream: u64,
    threads: usize,
) -> Result<ContextModel> {
    if params.radius > MAX_RADIUS {
        return Err(LearnError::Parameter {
            name: "radius",
            reason: format!("{} is more than {MAX_RADIUS} patches", params.radius),
        });
    }
    let dims = context_dims(params.radius);
    let mut rng = rng_for(params.seed, stream);
    let (mut x, mut labels) = (Vec::new(), Vec::new());
    for (k, img) in images.iter().enumerate() {
        if img.labels.len() != img.probability.len() {
            return Err(LearnError::Length {
                what: "context image labels",
                expected: img.probability.len(),
                got: img.labels.len(),
            });
        }
        let f =
            context_features(&img.probability, img.rows, img.cols, params.radius).map_err(|e| {
                LearnError::Training {
                    model: format!("context stage, image {k}"),
                    source: Box::new(e),
                }
            })?;
        let positives: Vec<usize> = (0..img.labels.len()).filter(|&i| img.labels[i]).collect();
        let mut negatives: Vec<usize> = (0..img.labels.len()).filter(|&i| !img.labels[i]).collect();
        negatives.shuffle(&mut rng);
        negatives.truncate(params.negatives_per_image * positives.len().max(1));
        for i in positives.into_iter().chain(negatives) {
            x.extend_from_slice(&f[i * dims..(i + 1) * dims]);
            labels.push(img.labels[i]);
        }
    }
    if labels.is_empty() {
        return Err(LearnError::Empty {
            context: "context stage: no training image".into(),
        });
    }
    let n = labels.len();
    let features = Features::new(&x, n, dims)?;
    // Every sampled row is fitted; the intercept correction below undoes
    // the ratio of negatives to positives.
    let rows: Vec<usize> = (0..n).collect();
    let standardization = Standardizer::fit_with(features, Some(&rows), false)?;
    let mut logistic = fit_logistic(
        features,
        &labels,
        &rows,
        &standardization,
        &params.logistic,
        threads,
    )?;
    // A balanced-prior probability, as Eq. 2's (see `model::train_one`).
    logistic.bias += (logistic.fit.negatives as f64 / logistic.fit.positives as f64).ln();
    Ok(ContextModel {
        radius: params.radius,
        standardization,
        logistic,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// The inputs of patch (i, j) written out one by one.
    fn reference(
        p: &[f64],
        rows: usize,
        cols: usize,
        radius: usize,
        i: usize,
        j: usize,
    ) -> Vec<f64> {
        let get = |a: isize, b: isize| -> Option<f64> {
            if a < 0 || b < 0 || a >= rows as isize || b >= cols as isize {
                None
            } else {
                Some(p[a as usize * cols + b as usize])
            }
        };
        let mut v = Vec::new();
        let r = radius as isize;
        for di in -r..=r {
            for dj in -r..=r {
                let a = (i as isize + di).max(0).min(rows as isize - 1);
                let b = (j as isize + dj).max(0).min(cols as isize - 1);
                let q = get(a, b).unwrap().clamp(1e-6, 1.0 - 1e-6);
                v.push((q / (1.0 - q)).ln());
            }
        }
        for d in 1..=r {
            for (si, sj) in [(0, 1), (1, 0), (1, 1), (1, -1)] {
                let a = get(i as isize + d * si, j as isize + d * sj).unwrap_or(0.0);
                let b = get(i as isize - d * si, j as isize - d * sj).unwrap_or(0.0);
                v.push(a * b);
                v.push(a.min(b));
            }
        }
        v
    }

    #[test]
    fn context_inputs_match_a_patch_by_patch_reference() {
        let mut rng = rng_for(3, 0);
        let (rows, cols) = (5, 7);
        let mut p: Vec<f64> = (0..rows * cols).map(|_| rng.gen::<f64>()).collect();
        p[0] = 0.0;
        p[1] = 1.0;
        for radius in [0, 1, 3] {
            let dims = context_dims(radius);
            let f = context_features(&p, rows, cols, radius).unwrap();
            assert_eq!(f.len(), rows * cols * dims);
            for i in 0..rows {
                for j in 0..cols {
                    let k = i * cols + j;
                    assert_eq!(
                        &f[k * dims..(k + 1) * dims],
                        reference(&p, rows, cols, radius, i, j),
                        "patch ({i}, {j}), radius {radius}"
                    );
                }
            }
        }
    }

    #[test]
    fn bad_maps_are_refused_with_what_was_expected() {
        let e = context_features(&[0.5; 6], 2, 4, 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains('2') && e.contains('4') && e.contains('6'), "{e}");
        let e = context_features(&[0.5, f64::NAN, 0.5, 0.5], 2, 2, 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("first-stage probability"), "{e}");
    }

    /// Bars of equal first-stage probability, labelled only in their middle
    /// third, as a pencil is: no threshold on the map itself separates the
    /// middle from the ends, the context stage must.
    #[test]
    fn the_context_stage_tells_the_middle_of_a_bar_from_its_ends() {
        let (rows, cols) = (16, 20);
        let mut rng = rng_for(11, 0);
        let image = |rng: &mut rand_chacha::ChaCha8Rng| {
            let mut p: Vec<f64> = (0..rows * cols).map(|_| rng.gen_range(0.02..0.3)).collect();
            let mut labels = vec![false; rows * cols];
            let horizontal = rng.gen_bool(0.5);
            let len = 9;
            let (i0, j0) = (
                rng.gen_range(2..rows - 2 - if horizontal { 0 } else { len }),
                rng.gen_range(2..cols - 2 - if horizontal { len } else { 0 }),
            );
            for t in 0..len {
                let (i, j) = if horizontal {
                    (i0, j0 + t)
                } else {
                    (i0 + t, j0)
                };
                p[i * cols + j] = rng.gen_range(0.7..0.9);
                labels[i * cols + j] = (3..6).contains(&t);
            }
            ContextImage {
                probability: p,
                labels,
                rows,
                cols,
            }
        };
        let train: Vec<ContextImage> = (0..200).map(|_| image(&mut rng)).collect();
        let test: Vec<ContextImage> = (0..100).map(|_| image(&mut rng)).collect();
        // The bars' ends are 2 % of the patches: enough negatives per image
        // that the fit sees them.
        let params = ContextParams {
            radius: 4,
            negatives_per_image: 40,
            ..Default::default()
        };
        let model = fit_context(&train, &params, 0, 1).unwrap();
        // Balanced over the bars' patches (middles positive, ends negative),
        // and the background's patches kept below 0.5.
        let rates = |score: &dyn Fn(&ContextImage) -> Vec<f64>| {
            let (mut mid, mut mid_ok, mut end, mut end_ok, mut bg, mut bg_ok) = (0, 0, 0, 0, 0, 0);
            for img in &test {
                for ((s, &l), &p) in score(img).iter().zip(&img.labels).zip(&img.probability) {
                    let on_bar = p >= 0.7;
                    let fires = *s >= 0.5;
                    match (on_bar, l) {
                        (true, true) => (mid, mid_ok) = (mid + 1, mid_ok + usize::from(fires)),
                        (true, false) => (end, end_ok) = (end + 1, end_ok + usize::from(!fires)),
                        _ => (bg, bg_ok) = (bg + 1, bg_ok + usize::from(!fires)),
                    }
                }
            }
            (
                0.5 * (mid_ok as f64 / mid as f64 + end_ok as f64 / end as f64),
                bg_ok as f64 / bg as f64,
            )
        };
        let (first, _) = rates(&|img: &ContextImage| img.probability.clone());
        let (second, background) =
            rates(&|img: &ContextImage| model.predict(&img.probability, rows, cols).unwrap());
        assert!(
            first <= 0.5,
            "the bar's ends fire as its middle does: {first}"
        );
        assert!(
            second > 0.95,
            "context stage {second} on the bars, first stage {first}"
        );
        assert!(
            background > 0.99,
            "context stage on the background: {background}"
        );
        // The same seed, the same model.
        assert_eq!(fit_context(&train, &params, 0, 2).unwrap(), model);
    }
}
