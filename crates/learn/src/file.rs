//! Model files: versioned JSON, validated on load and on save, written
//! atomically.
//!
//! Loading checks, in this order, so that the first error is the most useful:
//! the JSON parses; `format_version` is one this code reads
//! ([`OLDEST_FORMAT_VERSION`] to [`FORMAT_VERSION`]); `layout` equals
//! the layout the caller's feature extractor produces; the document has the
//! expected shape (a `null` where a number belongs, a missing key, ... are
//! reported with their key path); every vector has `layout.dims` entries and
//! every number is finite. Every error names the file and the key.

use std::io::Write;
use std::path::Path;

use serde_json::Value;

use crate::context::{context_dims, MAX_RADIUS};
use crate::error::{ModelFileError, ModelFileErrorKind as Kind};
use crate::features::{FeatureLayout, Standardizer};
use crate::model::{GraspModel, ModelSet, FORMAT_VERSION, OLDEST_FORMAT_VERSION};

fn mismatch(key: impl Into<String>, found: impl ToString, expected: impl ToString) -> Kind {
    Kind::Mismatch {
        key: key.into(),
        found: found.to_string(),
        expected: expected.to_string(),
    }
}

fn check_finite(key: &str, v: f64) -> Result<(), Kind> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(mismatch(key, v, "a finite number"))
    }
}

fn check_vec(key: &str, v: &[f64], dims: usize) -> Result<(), Kind> {
    if v.len() != dims {
        return Err(mismatch(
            key,
            format!("{} entries", v.len()),
            format!("{dims} entries (layout.dims)"),
        ));
    }
    for (i, &x) in v.iter().enumerate() {
        check_finite(&format!("{key}[{i}]"), x)?;
    }
    Ok(())
}

/// A standardisation's mean and (non-negative) std, `dims` of each.
fn check_mean_and_std(prefix: &str, s: &Standardizer, dims: usize) -> Result<(), Kind> {
    check_vec(&format!("{prefix}.standardization.mean"), &s.mean, dims)?;
    check_vec(&format!("{prefix}.standardization.std"), &s.std, dims)?;
    if let Some(i) = s.std.iter().position(|&v| v < 0.0) {
        return Err(mismatch(
            format!("{prefix}.standardization.std[{i}]"),
            s.std[i],
            "a value >= 0",
        ));
    }
    Ok(())
}

/// The context stage's vectors have its own length, set by its radius.
fn check_context(prefix: &str, m: &GraspModel, version: u32) -> Result<(), Kind> {
    let Some(c) = &m.context else {
        return Ok(());
    };
    let key = format!("{prefix}.context");
    if version < 2 {
        return Err(mismatch(
            format!("{key} (in a format_version {version} file)"),
            "a context stage",
            "none: format_version 2 introduced it",
        ));
    }
    if c.radius > MAX_RADIUS {
        return Err(mismatch(
            format!("{key}.radius"),
            c.radius,
            format!("at most {MAX_RADIUS} patches"),
        ));
    }
    let dims = context_dims(c.radius);
    let s = &c.standardization;
    check_mean_and_std(&key, s, dims)?;
    if s.log_scale.is_some() {
        return Err(mismatch(
            format!("{key}.standardization.log_scale"),
            "a log compression",
            "none (the context stage reads logits and probabilities)",
        ));
    }
    check_vec(
        &format!("{key}.logistic.weights"),
        &c.logistic.weights,
        dims,
    )?;
    check_finite(&format!("{key}.logistic.bias"), c.logistic.bias)
}

fn check_model(prefix: &str, m: &GraspModel, dims: usize, version: u32) -> Result<(), Kind> {
    check_context(prefix, m, version)?;
    let s = &m.standardization;
    check_mean_and_std(prefix, s, dims)?;
    if let Some(scale) = &s.log_scale {
        let key = format!("{prefix}.standardization.log_scale");
        check_vec(&key, scale, dims)?;
        if let Some(i) = scale.iter().position(|&v| v <= 0.0) {
            return Err(mismatch(format!("{key}[{i}]"), scale[i], "a value > 0"));
        }
    }
    check_vec(
        &format!("{prefix}.logistic.weights"),
        &m.logistic.weights,
        dims,
    )?;
    check_finite(&format!("{prefix}.logistic.bias"), m.logistic.bias)?;
    if let Some(o) = &m.orientation {
        check_vec(
            &format!("{prefix}.orientation.weights_cos"),
            &o.weights_cos,
            dims,
        )?;
        check_vec(
            &format!("{prefix}.orientation.weights_sin"),
            &o.weights_sin,
            dims,
        )?;
        for (i, &b) in o.bias.iter().enumerate() {
            check_finite(&format!("{prefix}.orientation.bias[{i}]"), b)?;
        }
        for (i, row) in o.precision.iter().enumerate() {
            for (j, &k) in row.iter().enumerate() {
                check_finite(&format!("{prefix}.orientation.precision[{i}][{j}]"), k)?;
            }
        }
    }
    Ok(())
}

/// Checks an in-memory model set for what a file must satisfy.
fn validate(set: &ModelSet, accepted: &[FeatureLayout]) -> Result<(), Kind> {
    if !(OLDEST_FORMAT_VERSION..=FORMAT_VERSION).contains(&set.format_version) {
        return Err(mismatch(
            "format_version",
            set.format_version,
            format!("{OLDEST_FORMAT_VERSION} to {FORMAT_VERSION}"),
        ));
    }
    let expected = check_layout(&set.layout.id, set.layout.dims, accepted)?;
    if !(set.sigma_patches.is_finite() && set.sigma_patches >= 0.0) {
        return Err(mismatch(
            "sigma_patches",
            set.sigma_patches,
            "a finite value >= 0",
        ));
    }
    let dims = expected.dims;
    check_model("general", &set.general, dims, set.format_version)?;
    for (name, m) in &set.per_class {
        check_model(&format!("per_class.{name}"), m, dims, set.format_version)?;
    }
    Ok(())
}

/// The accepted layout whose id is `id`, if its dims are `dims`.
fn check_layout<'a>(
    id: &str,
    dims: usize,
    accepted: &'a [FeatureLayout],
) -> Result<&'a FeatureLayout, Kind> {
    let Some(expected) = accepted.iter().find(|l| l.id == id) else {
        let ids: Vec<String> = accepted.iter().map(|l| format!("{:?}", l.id)).collect();
        return Err(mismatch(
            "layout.id",
            format!("{id:?}"),
            format!(
                "{} (the feature layout{} the caller computes)",
                ids.join(" or "),
                if ids.len() > 1 { "s" } else { "" }
            ),
        ));
    };
    if dims != expected.dims {
        return Err(mismatch(
            "layout.dims",
            dims,
            format!("{} (the feature layout the caller computes)", expected.dims),
        ));
    }
    Ok(expected)
}

/// Version and layout from the raw document, before the full schema, so that
/// a file of another version or layout says so rather than failing on some
/// field that version happens to spell differently.
fn check_header(doc: &Value, accepted: &[FeatureLayout]) -> Result<(), Kind> {
    let missing = |key: &str| Kind::Schema {
        key: key.into(),
        message: "missing".into(),
    };
    let version = doc
        .get("format_version")
        .ok_or_else(|| missing("format_version"))?;
    let readable = u64::from(OLDEST_FORMAT_VERSION)..=u64::from(FORMAT_VERSION);
    if !version.as_u64().is_some_and(|v| readable.contains(&v)) {
        return Err(mismatch(
            "format_version",
            version,
            format!("{OLDEST_FORMAT_VERSION} to {FORMAT_VERSION} (the versions this code reads)"),
        ));
    }
    let layout = doc.get("layout").ok_or_else(|| missing("layout"))?;
    let id = layout.get("id").ok_or_else(|| missing("layout.id"))?;
    let dims = layout.get("dims").ok_or_else(|| missing("layout.dims"))?;
    match (id.as_str(), dims.as_u64()) {
        (Some(id), Some(d)) => {
            check_layout(id, usize::try_from(d).unwrap_or(usize::MAX), accepted).map(|_| ())
        }
        (None, _) => Err(mismatch("layout.id", id, "a string")),
        (_, None) => Err(mismatch("layout.dims", dims, "a non-negative integer")),
    }
}

impl ModelSet {
    /// Parses and validates a model document; `path` only names the source
    /// in errors.
    pub fn from_json_str(
        text: &str,
        path: &Path,
        expected: &FeatureLayout,
    ) -> Result<Self, ModelFileError> {
        Self::from_json_str_any(text, path, std::slice::from_ref(expected))
    }

    /// [`from_json_str`](Self::from_json_str) for a caller that computes
    /// any of the `accepted` layouts (image features alone, or with the
    /// stereo depth group): the model says which one it was trained on.
    pub fn from_json_str_any(
        text: &str,
        path: &Path,
        accepted: &[FeatureLayout],
    ) -> Result<Self, ModelFileError> {
        let err = |kind| ModelFileError::new(path, kind);
        let doc: Value = serde_json::from_str(text).map_err(|e| err(Kind::Json(e)))?;
        check_header(&doc, accepted).map_err(err)?;
        let set: ModelSet = serde_path_to_error::deserialize(&doc).map_err(|e| {
            let key = e.path().to_string();
            let mut message = e.into_inner().to_string();
            if message.contains("null") {
                // JSON has no NaN or infinity; serializers write them as null.
                message.push_str(" (a NaN or infinite value written as null?)");
            }
            err(Kind::Schema { key, message })
        })?;
        validate(&set, accepted).map_err(err)?;
        Ok(set)
    }

    /// Reads a model file written by [`ModelSet::save`], checking that it was
    /// trained on the `expected` feature layout.
    pub fn load(path: impl AsRef<Path>, expected: &FeatureLayout) -> Result<Self, ModelFileError> {
        Self::load_any(path, std::slice::from_ref(expected))
    }

    /// [`load`](Self::load) for a caller that computes any of the
    /// `accepted` layouts; `self.layout` says which one the model needs.
    pub fn load_any(
        path: impl AsRef<Path>,
        accepted: &[FeatureLayout],
    ) -> Result<Self, ModelFileError> {
        let path = path.as_ref();
        let text =
            std::fs::read_to_string(path).map_err(|e| ModelFileError::new(path, Kind::Read(e)))?;
        Self::from_json_str_any(&text, path, accepted)
    }

    /// The model document (pretty JSON, keys in a fixed order, floats that
    /// parse back to the same bits). Errors if the set would not load back.
    pub fn to_json_string(&self, path: &Path) -> Result<String, ModelFileError> {
        validate(self, std::slice::from_ref(&self.layout))
            .map_err(|k| ModelFileError::new(path, k))?;
        let mut s = serde_json::to_string_pretty(self)
            .map_err(|e| ModelFileError::new(path, Kind::Json(e)))?;
        s.push('\n');
        Ok(s)
    }

    /// Writes the model atomically: to a temporary file in the same
    /// directory, flushed to disk, then renamed over `path`. A reader sees
    /// the old file or the new one, never a partial one; on error the old
    /// file is untouched and the temporary file removed.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), ModelFileError> {
        let path = path.as_ref();
        let text = self.to_json_string(path)?;
        let werr = |e: std::io::Error| ModelFileError::new(path, Kind::Write(e));
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(".tmp")
            .tempfile_in(dir)
            .map_err(werr)?;
        tmp.write_all(text.as_bytes()).map_err(werr)?;
        tmp.as_file().sync_all().map_err(werr)?;
        tmp.persist(path).map_err(|e| werr(e.error))?;
        // Make the rename itself durable; failure here (e.g. a filesystem
        // without directory fsync) does not un-write the model.
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        tracing::info!(path = %path.display(), bytes = text.len(), "model saved");
        Ok(())
    }
}
