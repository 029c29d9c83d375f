//! Grasp models and class-specific model sets (Sec. 6.4), and training.
//!
//! A [`GraspModel`] is what the detector applies to one image: the
//! standardisation, the logistic regression of Eq. 2 and (when the training
//! data had angle labels) the orientation regressor of the Appendix. A
//! [`ModelSet`] holds a general model, trained on every class that passes the
//! class filter, and optionally one model per class: "if the robot was asked
//! to fetch a stapler ... it would know that it needs to identify grasping
//! points for staplers only" (Sec. 6.4). At prediction time the model is
//! selected by object class, falling back to the general one.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use crate::context::ContextModel;
use crate::error::{LearnError, Result};
use crate::features::{FeatureLayout, Features, Standardizer};
use crate::logistic::{fit_logistic, LogisticConfig, LogisticModel};
use crate::orientation::{fit_orientation, OrientationModel};
use crate::sampling::{balance_negatives, rng_for, stream_id};
use crate::smoothing::{smooth_probability_map, GridSigma};

/// The model file format this code writes. Version 2 added the optional
/// context stage ([`crate::context`]); version 1 files, which have none,
/// still load.
pub const FORMAT_VERSION: u32 = 2;

/// The oldest model file format this code reads.
pub const OLDEST_FORMAT_VERSION: u32 = 1;

/// One trained model: standardisation + Eq. 2 + orientation, and the context
/// stage on Eq. 2's map when it was fitted with one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspModel {
    /// Classes whose samples trained this model, sorted (empty when the
    /// training data had no class labels).
    pub classes: Vec<String>,
    pub standardization: Standardizer,
    pub logistic: LogisticModel,
    pub orientation: Option<OrientationModel>,
    /// The context stage on Eq. 2's map (absent: Eq. 2 alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub context: Option<ContextModel>,
}

impl GraspModel {
    pub fn dims(&self) -> usize {
        self.standardization.dims()
    }

    fn check_dims(&self, x: Features<'_>) -> Result<()> {
        if x.cols() != self.dims() {
            return Err(LearnError::Dims {
                expected: self.dims(),
                got: x.cols(),
            });
        }
        Ok(())
    }

    /// `P(z = 1 | x)` per row (Eq. 2). Errors name the row and column of a
    /// non-finite feature.
    pub fn predict_proba(&self, x: Features<'_>) -> Result<Vec<f64>> {
        self.check_dims(x)?;
        self.logistic.predict_proba(&self.standardization, x)
    }

    /// P(z = 1) per patch of one image's `rows x cols` grid (row-major):
    /// Eq. 2, then the context stage when the model has one. Not smoothed
    /// (Eq. 1 is [`ModelSet::probability_map`]'s).
    pub fn predict_map(&self, x: Features<'_>, rows: usize, cols: usize) -> Result<Vec<f64>> {
        if rows.checked_mul(cols) != Some(x.rows()) {
            return Err(LearnError::Shape {
                rows,
                cols,
                len: x.rows(),
            });
        }
        let p = self.predict_proba(x)?;
        match &self.context {
            None => Ok(p),
            Some(c) => c.predict(&p, rows, cols),
        }
    }

    /// Predicted wrist angle per row, radians in `[-π/2, π/2)` (Appendix).
    pub fn predict_angles(&self, x: Features<'_>) -> Result<Vec<f64>> {
        self.check_dims(x)?;
        self.orientation
            .as_ref()
            .ok_or(LearnError::NoOrientation)?
            .predict(&self.standardization, x)
    }
}

/// Training hyper-parameters, recorded in the model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingParams {
    pub logistic: LogisticConfig,
    /// L2 penalty of the orientation least squares (bias unpenalised).
    pub orientation_l2: f64,
    /// Negatives kept per positive (seeded sampling); `None` keeps all.
    pub negatives_per_positive: Option<f64>,
    pub seed: u64,
    /// Classes to train on; `None` means every sample.
    pub class_filter: Option<Vec<String>>,
    /// Also train one model per class.
    pub per_class: bool,
    /// Log-compress the features before standardising them
    /// ([`Standardizer`]); absent in files written before it existed.
    #[serde(default)]
    pub log_features: bool,
    /// How the context stages were fitted (absent: none was).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub context: Option<crate::context::ContextParams>,
    /// The images were made grey before their features (Sec. 6.3's
    /// dishwasher model "did not use color information"), so the caller
    /// must make its images grey too (absent: false).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub grayscale: bool,
}

impl Default for TrainingParams {
    fn default() -> Self {
        Self {
            logistic: LogisticConfig::default(),
            orientation_l2: 1.0,
            negatives_per_positive: Some(1.0),
            seed: 0,
            class_filter: None,
            per_class: false,
            log_features: false,
            context: None,
            grayscale: false,
        }
    }
}

/// Everything [`train`] needs besides the data.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainConfig {
    pub params: TrainingParams,
    /// σ of the Eq. 1 position-error model, in patches (stored in the file).
    pub sigma_patches: f64,
    /// Worker threads for the Hessian (0: all cores). Never changes results.
    pub threads: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            params: TrainingParams::default(),
            sigma_patches: 1.0,
            threads: 0,
        }
    }
}

/// Training samples: one row of `features` per patch.
#[derive(Clone, Copy, Debug)]
pub struct TrainingData<'a> {
    pub features: Features<'a>,
    /// `z`: is the patch the projection of a grasping point.
    pub labels: &'a [bool],
    /// Gripper angle (radians) per sample; NaN where a sample has none. The
    /// orientation regressor is trained on the positive samples that have an
    /// angle: the Appendix predicts the wrist angle at the grasping point.
    pub angles: Option<&'a [f64]>,
    /// Object class per sample (needed for a class filter or per-class
    /// models).
    pub classes: Option<&'a [&'a str]>,
}

/// Which model [`ModelSet::select`] picked.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ModelChoice {
    /// No class was asked for.
    General,
    /// The class-specific model of this class.
    Class(String),
    /// A class was asked for but has no model of its own.
    Fallback { requested: String },
}

/// A selected model and why it was selected.
#[derive(Clone, Debug)]
pub struct Selection<'a> {
    pub model: &'a GraspModel,
    pub choice: ModelChoice,
}

/// The contents of a model file: general and per-class models plus what they
/// were trained on and with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSet {
    pub format_version: u32,
    pub layout: FeatureLayout,
    /// Identifies the training set (computed by the caller from its
    /// manifest), so a model can be traced to its data.
    pub manifest_hash: String,
    /// σ of Eq. 1 in patches (see [`crate::smoothing`]).
    pub sigma_patches: f64,
    pub training: TrainingParams,
    pub general: GraspModel,
    pub per_class: BTreeMap<String, GraspModel>,
}

impl ModelSet {
    /// The class-specific model for `class` if there is one, else the
    /// general model (logged).
    pub fn select(&self, class: Option<&str>) -> Selection<'_> {
        match class {
            None => Selection {
                model: &self.general,
                choice: ModelChoice::General,
            },
            Some(c) => match self.per_class.get(c) {
                Some(m) => {
                    tracing::debug!(class = c, "using the class-specific model");
                    Selection {
                        model: m,
                        choice: ModelChoice::Class(c.to_owned()),
                    }
                }
                None => {
                    tracing::info!(
                        class = c,
                        available = ?self.per_class.keys().collect::<Vec<_>>(),
                        "no class-specific model; falling back to the general model"
                    );
                    Selection {
                        model: &self.general,
                        choice: ModelChoice::Fallback {
                            requested: c.to_owned(),
                        },
                    }
                }
            },
        }
    }

    /// The Eq. 1 smoothed grasp probability map of one image: `features` has
    /// one row per patch of a `grid_rows x grid_cols` grid (row-major), the
    /// model is chosen by `class`.
    pub fn probability_map(
        &self,
        class: Option<&str>,
        features: Features<'_>,
        grid_rows: usize,
        grid_cols: usize,
    ) -> Result<(Vec<f64>, ModelChoice)> {
        if grid_rows.checked_mul(grid_cols) != Some(features.rows()) {
            return Err(LearnError::Shape {
                rows: grid_rows,
                cols: grid_cols,
                len: features.rows(),
            });
        }
        let sel = self.select(class);
        let p = sel.model.predict_map(features, grid_rows, grid_cols)?;
        let smoothed = smooth_probability_map(
            &p,
            grid_rows,
            grid_cols,
            GridSigma::isotropic(self.sigma_patches),
        )?;
        Ok((smoothed, sel.choice))
    }
}

fn wrap(model: &str, e: LearnError) -> LearnError {
    LearnError::Training {
        model: model.to_owned(),
        source: Box::new(e),
    }
}

/// Trains a [`ModelSet`]: the general model on every sample whose class
/// passes `params.class_filter`, and with `params.per_class` one model per
/// class in the filter (or per class present). Deterministic: the same data,
/// seed and parameters give bit-identical models, whatever `threads` is.
pub fn train(
    data: &TrainingData<'_>,
    layout: FeatureLayout,
    manifest_hash: impl Into<String>,
    cfg: &TrainConfig,
) -> Result<ModelSet> {
    let x = data.features;
    let n = x.rows();
    if x.cols() != layout.dims {
        return Err(LearnError::Dims {
            expected: layout.dims,
            got: x.cols(),
        });
    }
    if data.labels.len() != n {
        return Err(LearnError::Length {
            what: "labels",
            expected: n,
            got: data.labels.len(),
        });
    }
    if let Some(a) = data.angles {
        if a.len() != n {
            return Err(LearnError::Length {
                what: "angles",
                expected: n,
                got: a.len(),
            });
        }
        if let Some(i) = a.iter().position(|v| v.is_infinite()) {
            return Err(LearnError::NonFiniteValue {
                what: "angles",
                index: i,
                value: a[i],
            });
        }
    }
    if let Some(c) = data.classes {
        if c.len() != n {
            return Err(LearnError::Length {
                what: "classes",
                expected: n,
                got: c.len(),
            });
        }
    }
    if !(cfg.sigma_patches.is_finite() && (0.0..=1e6).contains(&cfg.sigma_patches)) {
        return Err(LearnError::Parameter {
            name: "sigma_patches",
            reason: format!("{} is not a finite value in [0, 1e6]", cfg.sigma_patches),
        });
    }
    let params = &cfg.params;
    params.logistic.validate()?;
    // Every row, not only those negative sampling keeps: a NaN anywhere in
    // the training set is a data bug worth stopping for.
    x.check_finite()?;

    let present: BTreeSet<&str> = data
        .classes
        .map(|c| c.iter().copied().collect())
        .unwrap_or_default();
    let wanted: Option<BTreeSet<&str>> = match &params.class_filter {
        None => None,
        Some(filter) => {
            if data.classes.is_none() {
                return Err(LearnError::NoClassLabels);
            }
            for c in filter {
                if !present.contains(c.as_str()) {
                    return Err(LearnError::UnknownClass {
                        class: c.clone(),
                        present: present.iter().map(|s| s.to_string()).collect(),
                    });
                }
            }
            Some(filter.iter().map(String::as_str).collect())
        }
    };
    let in_filter = |i: usize| match (&wanted, data.classes) {
        (Some(w), Some(c)) => w.contains(c[i]),
        _ => true,
    };
    let general_rows: Vec<usize> = (0..n).filter(|&i| in_filter(i)).collect();
    tracing::info!(
        rows = general_rows.len(),
        classes = ?wanted,
        "training the general model"
    );
    let general = train_one(data, &general_rows, 0, cfg).map_err(|e| wrap("general", e))?;

    let mut per_class = BTreeMap::new();
    if params.per_class {
        let classes = data.classes.ok_or(LearnError::NoClassLabels)?;
        let names: Vec<&str> = match &wanted {
            Some(w) => w.iter().copied().collect(),
            None => present.iter().copied().collect(),
        };
        for name in names {
            let rows: Vec<usize> = (0..n).filter(|&i| classes[i] == name).collect();
            tracing::info!(
                class = name,
                rows = rows.len(),
                "training a class-specific model"
            );
            let m = train_one(data, &rows, stream_id(name), cfg)
                .map_err(|e| wrap(&format!("class {name:?}"), e))?;
            per_class.insert(name.to_owned(), m);
        }
    }

    Ok(ModelSet {
        format_version: FORMAT_VERSION,
        layout,
        manifest_hash: manifest_hash.into(),
        sigma_patches: cfg.sigma_patches,
        training: params.clone(),
        general,
        per_class,
    })
}

/// Trains one [`GraspModel`] on `candidates` (before negative sampling).
fn train_one(
    data: &TrainingData<'_>,
    candidates: &[usize],
    stream: u64,
    cfg: &TrainConfig,
) -> Result<GraspModel> {
    let params = &cfg.params;
    let x = data.features;
    if candidates.is_empty() {
        return Err(LearnError::Empty {
            context: String::new(),
        });
    }
    let positives = candidates.iter().filter(|&&r| data.labels[r]).count();
    if positives == 0 || positives == candidates.len() {
        return Err(LearnError::OneClass {
            context: String::new(),
            n: candidates.len(),
            positive: positives > 0,
        });
    }
    let mut rng = rng_for(params.seed, stream);
    let rows = balance_negatives(
        data.labels,
        candidates,
        params.negatives_per_positive,
        &mut rng,
    )?;
    tracing::info!(
        candidates = candidates.len(),
        positives,
        kept = rows.len(),
        "negatives sampled"
    );
    let started = std::time::Instant::now();
    let standardization = Standardizer::fit_with(x, Some(&rows), params.log_features)?;
    tracing::debug!(
        secs = started.elapsed().as_secs_f64(),
        "standardisation fitted"
    );
    let mut logistic = fit_logistic(
        x,
        data.labels,
        &rows,
        &standardization,
        &params.logistic,
        cfg.threads,
    )?;
    // Eq. 2's P is kept a balanced-prior probability (0.5 the balanced
    // decision) whatever the ratio of negatives fitted: sampling the
    // classes at different rates moves only a logistic model's intercept,
    // by the log of the ratio (exactly zero at 1:1).
    let (fit_pos, fit_neg) = (logistic.fit.positives, logistic.fit.negatives);
    logistic.bias += (fit_neg as f64 / fit_pos as f64).ln();
    let orientation = match data.angles {
        None => None,
        Some(angles) => {
            let rows: Vec<usize> = candidates
                .iter()
                .copied()
                .filter(|&r| data.labels[r] && !angles[r].is_nan())
                .collect();
            if rows.is_empty() {
                None
            } else {
                Some(fit_orientation(
                    x,
                    angles,
                    &rows,
                    &standardization,
                    params.orientation_l2,
                    cfg.threads,
                )?)
            }
        }
    };
    let classes = match data.classes {
        None => Vec::new(),
        Some(c) => candidates
            .iter()
            .map(|&r| c[r])
            .collect::<BTreeSet<_>>()
            .into_iter()
            .map(str::to_owned)
            .collect(),
    };
    Ok(GraspModel {
        classes,
        standardization,
        logistic,
        orientation,
        context: None,
    })
}
