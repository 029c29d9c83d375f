//! Error types. Library code never panics on bad input; everything that can
//! go wrong with caller data comes back as one of these.

use std::path::PathBuf;

/// Errors from fitting, predicting, smoothing and metrics.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error("feature matrix: {len} values cannot be {rows} rows x {cols} columns")]
    Shape {
        rows: usize,
        cols: usize,
        len: usize,
    },

    #[error("feature matrix has {got} columns, the model's layout has {expected}")]
    Dims { expected: usize, got: usize },

    #[error("non-finite feature value {value} at row {row}, column {col}")]
    NonFiniteFeature { row: usize, col: usize, value: f64 },

    #[error("probability map: non-finite value {value} at row {row}, column {col}")]
    NonFiniteCell { row: usize, col: usize, value: f64 },

    #[error("{what}: {got} entries for {expected} rows")]
    Length {
        what: &'static str,
        expected: usize,
        got: usize,
    },

    #[error("{what}: non-finite value {value} at index {index}")]
    NonFiniteValue {
        what: &'static str,
        index: usize,
        value: f64,
    },

    #[error("row index {row} is out of range for a matrix of {rows} rows")]
    RowOutOfRange { row: usize, rows: usize },

    #[error("empty training set{context}")]
    Empty { context: String },

    #[error("training set{context} has a single class: all {n} samples are {}", if *.positive { "positive" } else { "negative" })]
    OneClass {
        context: String,
        n: usize,
        positive: bool,
    },

    #[error("Newton fit did not converge in {iterations} iterations: gradient norm (per sample) {grad_norm:e} > tolerance {tol:e}")]
    NotConverged {
        iterations: usize,
        grad_norm: f64,
        tol: f64,
    },

    #[error("Newton fit: no step along the Newton direction improved the penalised log-likelihood after {halvings} halvings (iteration {iteration}, gradient norm {grad_norm:e})")]
    LineSearch {
        iteration: usize,
        halvings: usize,
        grad_norm: f64,
    },

    #[error("{what}: matrix is not positive definite (pivot {pivot}); use a larger L2 penalty")]
    NotPositiveDefinite { what: &'static str, pivot: usize },

    #[error("invalid parameter `{name}`: {reason}")]
    Parameter { name: &'static str, reason: String },

    #[error(
        "class filter names {class:?}, which no training sample has (classes present: {present:?})"
    )]
    UnknownClass { class: String, present: Vec<String> },

    #[error(
        "a class filter or per-class models need per-sample class labels, and none were given"
    )]
    NoClassLabels,

    #[error("this model has no orientation regressor (it was trained without angle labels)")]
    NoOrientation,

    #[error("metric `{metric}`: {reason}")]
    Metric {
        metric: &'static str,
        reason: String,
    },

    #[error("training the {model} model: {source}")]
    Training {
        model: String,
        #[source]
        source: Box<LearnError>,
    },

    #[error(transparent)]
    ModelFile(#[from] ModelFileError),
}

/// A model file that cannot be read, parsed, validated or written. The
/// message names the file and, where there is one, the JSON key.
#[derive(Debug, thiserror::Error)]
#[error("model file {}: {kind}", path.display())]
pub struct ModelFileError {
    pub path: PathBuf,
    pub kind: ModelFileErrorKind,
}

#[derive(Debug, thiserror::Error)]
pub enum ModelFileErrorKind {
    #[error("cannot read: {0}")]
    Read(#[source] std::io::Error),

    #[error("cannot write: {0}")]
    Write(#[source] std::io::Error),

    #[error("not valid JSON: {0}")]
    Json(#[source] serde_json::Error),

    /// The document does not have the expected shape (missing key, wrong
    /// type, `null` where a number belongs, ...).
    #[error("key `{key}`: {message}")]
    Schema { key: String, message: String },

    /// A value is present and well-typed but not what this code or the
    /// caller expects (format version, feature layout, vector length, ...).
    #[error("key `{key}`: found {found}, expected {expected}")]
    Mismatch {
        key: String,
        found: String,
        expected: String,
    },
}

impl ModelFileError {
    pub(crate) fn new(path: impl Into<PathBuf>, kind: ModelFileErrorKind) -> Self {
        Self {
            path: path.into(),
            kind,
        }
    }
}

pub type Result<T, E = LearnError> = std::result::Result<T, E>;
