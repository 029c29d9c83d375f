//! Grasp-point models for *Robotic Grasping of Novel Objects using Vision*
//! (Saxena, Driemeyer, Ng).
//!
//! - [`logistic`]: Eq. 2, maximum-likelihood logistic regression with a small
//!   L2 term, Newton / IRLS with a faer Cholesky solve.
//! - [`smoothing`]: Eq. 1, the Gaussian camera position-error model on the
//!   patch grid.
//! - [`orientation`]: the Appendix's wrist-angle regression
//!   (`y = [cos 2θ, sin 2θ]`, MAP `y = Kq / ||Kq||`).
//! - [`context`]: the context stage, a second logistic regression on the
//!   neighbourhood of each patch in Eq. 2's map.
//! - [`model`]: grasp models, class-specific model sets (Sec. 6.4), training.
//! - [`mod@file`]: versioned JSON model files, validated and written atomically.
//! - [`metrics`]: balanced accuracy, precision/recall, ROC AUC, PR/ROC curves,
//!   orientation accuracy within 30°.
//!
//! Features come in as a dense row-major matrix ([`Features`]) tagged with a
//! [`FeatureLayout`]; this crate does not depend on the feature extractor.

pub mod context;
pub mod error;
pub mod features;
pub mod file;
mod linalg;
pub mod logistic;
pub mod metrics;
pub mod model;
pub mod orientation;
pub mod sampling;
pub mod smoothing;

pub use context::{
    context_dims, context_features, fit_context, ContextImage, ContextModel, ContextParams,
};
pub use error::{LearnError, ModelFileError, ModelFileErrorKind, Result};
pub use features::{FeatureLayout, Features, Standardizer};
pub use logistic::{fit_logistic, FitReport, LogisticConfig, LogisticModel};
pub use metrics::{
    balanced_accuracy, orientation_accuracy, pr_curve, precision_recall, roc_auc, roc_curve,
    Confusion, PrPoint, PrecisionRecall, RocPoint,
};
pub use model::{
    train, GraspModel, ModelChoice, ModelSet, Selection, TrainConfig, TrainingData, TrainingParams,
    FORMAT_VERSION, OLDEST_FORMAT_VERSION,
};
pub use orientation::{angle_difference_mod_pi, fit_orientation, OrientationModel};
pub use smoothing::{smooth_probability_map, GridSigma};
