//! The 2-D detector of Sec. 3.3-3.4 and the glue that trains and evaluates
//! it on `stair synth` datasets.
//!
//! A patch is a positive example when a visible grasp label (its segment,
//! sampled every pixel) passes through it (Sec. 3.2: the synthetic labels are
//! exact); its angle target is the label's image-plane angle when that is
//! well defined. Occluded labels give no positives.

use learn::{FeatureLayout, Features, ModelSet};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use synth::{ImageRecord, Manifest};
use vision::{FeatureConfig, FeatureExtractor, PatchGrid};

#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    #[error("{path}: {reason}")]
    Dataset { path: PathBuf, reason: String },
    #[error("{path}: {source}")]
    Image {
        path: PathBuf,
        source: image::ImageError,
    },
    #[error("features of {path}: {source}")]
    Features {
        path: PathBuf,
        source: vision::VisionError,
    },
    #[error(transparent)]
    Learn(#[from] learn::LearnError),
}

/// The patch size the default model uses (a 32 x 24 grid at 320 x 240).
pub const DEFAULT_PATCH: FeatureConfig = FeatureConfig {
    patch_width: 10,
    patch_height: 10,
};

/// The layout record a model file stores for features of `extractor`
/// (the image features alone, 459 per patch).
pub fn model_layout(extractor: &FeatureExtractor) -> FeatureLayout {
    layout_record(extractor, false)
}

/// The layout record of image and stereo depth features (918 per patch,
/// Sec. 3.3).
pub fn model_layout_with_depth(extractor: &FeatureExtractor) -> FeatureLayout {
    layout_record(extractor, true)
}

fn layout_record(extractor: &FeatureExtractor, depth: bool) -> FeatureLayout {
    let l = extractor.layout(depth);
    FeatureLayout::new(l.id(), l.dim())
}

/// Reads a model file trained on either of `extractor`'s layouts (with or
/// without the depth group); [`Inputs::of`] says what it needs.
pub fn load_models(
    path: impl AsRef<Path>,
    extractor: &FeatureExtractor,
) -> Result<ModelSet, learn::ModelFileError> {
    ModelSet::load_any(
        path,
        &[model_layout(extractor), model_layout_with_depth(extractor)],
    )
}

/// What a model's features are computed from: the image in colour or grey
/// (Sec. 6.3: the dishwasher model "did not use color information"), and
/// whether the stereo depth group is appended (918 features, Sec. 3.3).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Inputs {
    pub depth: bool,
    pub grayscale: bool,
}

impl Inputs {
    /// What `models` were trained on.
    pub fn of(models: &ModelSet) -> Inputs {
        Inputs {
            depth: models.layout.dims == vision::DEPTH_DIM,
            grayscale: models.training.grayscale,
        }
    }

    /// The layout record of a model fitted on these inputs.
    pub fn model_layout(&self, extractor: &FeatureExtractor) -> FeatureLayout {
        layout_record(extractor, self.depth)
    }

    /// Features per patch.
    pub fn dims(&self) -> usize {
        if self.depth {
            vision::DEPTH_DIM
        } else {
            vision::IMAGE_DIM
        }
    }
}

/// The image as a grey RGB image: every channel the BT.601 luma, so Y is
/// the colour image's and Cb, Cr are flat.
pub fn to_gray(image: &image::RgbImage) -> image::RgbImage {
    let mut out = image.clone();
    for px in out.pixels_mut() {
        let [r, g, b] = px.0.map(f64::from);
        let y = (0.299 * r + 0.587 * g + 0.114 * b)
            .round()
            .clamp(0.0, 255.0) as u8;
        px.0 = [y, y, y];
    }
    out
}

/// The features of every patch of `image` as `inputs` asks (row-major,
/// `inputs.dims()` per patch), with its grid. `depth` is the stereo camera's
/// measurement in metres (NaN or <= 0 where it has none), or `None` for a
/// camera without stereo. A depth group without any valid sample is all
/// zeros: the patch then has no depth evidence, as where stereo fails
/// (footnote 6: such pixels "are treated as regular (2-d) image pixels").
pub fn patch_features(
    extractor: &mut FeatureExtractor,
    image: &image::RgbImage,
    depth: Option<&[f32]>,
    inputs: Inputs,
) -> Result<(PatchGrid, Vec<f64>), vision::VisionError> {
    let gray;
    let image = if inputs.grayscale {
        gray = to_gray(image);
        &gray
    } else {
        image
    };
    let measured = depth.filter(|d| d.iter().any(|&z| vision::DepthRef::is_valid(z)));
    let f = match measured {
        Some(d) if inputs.depth => extractor.extract_with_depth(
            image,
            vision::DepthRef::new(image.width(), image.height(), d),
        )?,
        _ => extractor.extract(image)?,
    };
    let grid = *f.grid();
    if !inputs.depth || f.dim() == vision::DEPTH_DIM {
        return Ok((grid, f.into_data()));
    }
    let mut data = Vec::with_capacity(grid.len() * vision::DEPTH_DIM);
    for row in f.data().chunks(vision::IMAGE_DIM) {
        data.extend_from_slice(row);
        data.extend(std::iter::repeat_n(
            0.0,
            vision::DEPTH_DIM - vision::IMAGE_DIM,
        ));
    }
    Ok((grid, data))
}

/// Reads a 16-bit depth PNG in millimetres (0 = none), as `stair synth`
/// writes them, into metres (NaN = none).
pub fn read_depth_png(path: &Path) -> Result<(u32, u32, Vec<f32>), DetectError> {
    let img = image::open(path)
        .map_err(|source| DetectError::Image {
            path: path.to_path_buf(),
            source,
        })?
        .into_luma16();
    let data = img
        .as_raw()
        .iter()
        .map(|&mm| {
            if mm == 0 {
                f32::NAN
            } else {
                f32::from(mm) / 1000.0
            }
        })
        .collect();
    Ok((img.width(), img.height(), data))
}

/// Reads `DIR/manifest.json`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, DetectError> {
    let path = dir.join("manifest.json");
    let bytes = std::fs::read(&path).map_err(|e| DetectError::Dataset {
        path: path.clone(),
        reason: format!("{e} (is this a `stair synth` output directory?)"),
    })?;
    serde_json::from_slice(&bytes).map_err(|e| DetectError::Dataset {
        path,
        reason: e.to_string(),
    })
}

/// Several datasets read as one (a table set and rack images, Sec. 6.3):
/// each record's image path is joined to its directory, so the images are
/// found from the working directory (read them with the root `""`), and
/// the indices of each set follow the previous set's, so that every image
/// keeps its own split and sampling streams. The hash is the sets' hashes
/// joined by `+` (one set: its own hash, so a model trained on it alone
/// is as before).
pub fn read_datasets(dirs: &[PathBuf]) -> Result<Manifest, DetectError> {
    let Some((first, rest)) = dirs.split_first() else {
        return Err(DetectError::Dataset {
            path: PathBuf::new(),
            reason: "no dataset directory given, expected at least one".into(),
        });
    };
    let relocate = |dir: &Path, m: &mut Manifest, offset: usize| {
        for r in &mut m.images {
            r.index += offset;
            for name in [&mut r.image, &mut r.depth, &mut r.ids]
                .into_iter()
                .chain(r.stereo_depth.as_mut())
            {
                *name = dir.join(&*name).display().to_string();
            }
        }
    };
    let mut merged = read_manifest(first)?;
    relocate(first, &mut merged, 0);
    for dir in rest {
        let mut m = read_manifest(dir)?;
        let offset = merged.images.iter().map(|r| r.index + 1).max().unwrap_or(0);
        relocate(dir, &mut m, offset);
        merged.hash = format!("{}+{}", merged.hash, m.hash);
        merged.images.extend(m.images);
    }
    Ok(merged)
}

/// Per patch of `grid`: positive?, and the angle target (NaN if none).
pub fn patch_labels(record: &ImageRecord, grid: &PatchGrid) -> (Vec<bool>, Vec<f64>) {
    let n = grid.len();
    let (mut pos, mut angle) = (vec![false; n], vec![f64::NAN; n]);
    for l in record.labels.iter().filter(|l| l.visible) {
        let [a, b] = l.ends;
        let steps = ((b[0] - a[0]).hypot(b[1] - a[1]).ceil() as usize).max(1);
        let points = (0..=steps)
            .map(|k| {
                let t = k as f64 / steps as f64;
                (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
            })
            .chain(std::iter::once((l.u, l.v)));
        for (u, v) in points {
            if let Some((r, c)) = grid.patch_at(u, v) {
                let i = grid.index(r, c);
                pos[i] = true;
                if l.angle_reliable {
                    angle[i] = l.angle;
                }
            }
        }
    }
    (pos, angle)
}

/// One image's features and patch labels.
pub struct ImageRows {
    pub record: ImageRecord,
    pub grid: PatchGrid,
    pub features: Vec<f64>,
    pub labels: Vec<bool>,
    pub angles: Vec<f64>,
}

fn load_image(
    dir: &Path,
    record: &ImageRecord,
    extractor: &mut FeatureExtractor,
    inputs: Inputs,
) -> Result<ImageRows, DetectError> {
    let path = dir.join(&record.image);
    let img = image::open(&path)
        .map_err(|source| DetectError::Image {
            path: path.clone(),
            source,
        })?
        .to_rgb8();
    // Images of a camera without stereo have no depth: their depth group
    // is that of a patch where stereo failed.
    let depth = match &record.stereo_depth {
        Some(name) if inputs.depth => {
            let depth_path = dir.join(name);
            let (w, h, d) = read_depth_png(&depth_path)?;
            if (w, h) != img.dimensions() {
                return Err(DetectError::Dataset {
                    path: depth_path,
                    reason: format!(
                        "stereo depth image is {w}x{h}, expected its colour image's {}x{}",
                        img.width(),
                        img.height()
                    ),
                });
            }
            Some(d)
        }
        _ => None,
    };
    let (grid, features) = patch_features(extractor, &img, depth.as_deref(), inputs)
        .map_err(|source| DetectError::Features { path, source })?;
    let (labels, angles) = patch_labels(record, &grid);
    Ok(ImageRows {
        record: record.clone(),
        grid,
        features,
        labels,
        angles,
    })
}

/// Computes every image's rows (features as `inputs` asks) in parallel and
/// hands them to `each` in index order of completion (memory holds only
/// the images in flight).
pub fn for_each_image(
    dir: &Path,
    records: &[ImageRecord],
    config: FeatureConfig,
    inputs: Inputs,
    each: impl Fn(ImageRows) + Sync,
) -> Result<(), DetectError> {
    records.par_iter().try_for_each_init(
        || FeatureExtractor::new(config).expect("patch size checked by the caller"),
        |ex, r| {
            each(load_image(dir, r, ex, inputs)?);
            Ok(())
        },
    )
}

/// Training rows: all positives and up to `negatives_per_positive` x (at
/// least 1) negatives per image, sampled with `seed` (the paper trains on a
/// balanced set; keeping every negative of 2500 images would be 7 GB).
pub struct TrainingRows {
    pub features: Vec<f64>,
    pub dims: usize,
    pub labels: Vec<bool>,
    pub angles: Vec<f64>,
    pub classes: Vec<String>,
}

pub fn training_rows(
    dir: &Path,
    records: &[ImageRecord],
    config: FeatureConfig,
    inputs: Inputs,
    negatives_per_positive: usize,
    seed: u64,
    progress: impl Fn(usize) + Sync,
) -> Result<TrainingRows, DetectError> {
    let dims = inputs.dims();
    let parts = std::sync::Mutex::new(Vec::with_capacity(records.len()));
    let done = std::sync::atomic::AtomicUsize::new(0);
    for_each_image(dir, records, config, inputs, |rows| {
        let mut rng =
            rand_chacha::ChaCha8Rng::seed_from_u64(synth::image_seed(seed, rows.record.index));
        let positives: Vec<usize> = (0..rows.labels.len()).filter(|&i| rows.labels[i]).collect();
        let mut negatives: Vec<usize> = (0..rows.labels.len())
            .filter(|&i| !rows.labels[i])
            .collect();
        negatives.shuffle(&mut rng);
        negatives.truncate(negatives_per_positive * positives.len().max(1));
        let keep: Vec<usize> = positives.into_iter().chain(negatives).collect();
        let mut f = Vec::with_capacity(keep.len() * dims);
        for &i in &keep {
            f.extend_from_slice(&rows.features[i * dims..(i + 1) * dims]);
        }
        let part = (
            rows.record.index,
            f,
            keep.iter().map(|&i| rows.labels[i]).collect::<Vec<_>>(),
            keep.iter().map(|&i| rows.angles[i]).collect::<Vec<_>>(),
            rows.record.class.clone(),
        );
        parts.lock().expect("no panic while held").push(part);
        progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
    })?;
    // In image order, whatever order the threads finished in.
    let mut parts = parts.into_inner().expect("no panic while held");
    parts.sort_by_key(|p| p.0);
    let mut out = TrainingRows {
        features: Vec::new(),
        dims,
        labels: Vec::new(),
        angles: Vec::new(),
        classes: Vec::new(),
    };
    for (_, f, l, a, c) in parts {
        out.classes.extend(std::iter::repeat_n(c, l.len()));
        out.features.extend(f);
        out.labels.extend(l);
        out.angles.extend(a);
    }
    Ok(out)
}

/// One training image for the context stages: its class, and its Eq. 2 map
/// under each model whose context stage will read it.
pub struct ContextMaps {
    pub class: String,
    /// The general model's map.
    pub general: learn::ContextImage,
    /// The image's class model's map (with `per_class`, when the class has
    /// a model).
    pub class_model: Option<learn::ContextImage>,
}

/// The context stages' training images, in image order: each image's Eq. 2
/// maps and patch labels, from one pass of feature extraction for the
/// general model and (with `per_class`) the image's class model.
pub fn context_images(
    dir: &Path,
    records: &[ImageRecord],
    config: FeatureConfig,
    models: &ModelSet,
    per_class: bool,
    progress: impl Fn(usize) + Sync,
) -> Result<Vec<ContextMaps>, DetectError> {
    let dims = models.layout.dims;
    let parts = std::sync::Mutex::new(Vec::with_capacity(records.len()));
    let failure = std::sync::Mutex::new(None);
    let done = std::sync::atomic::AtomicUsize::new(0);
    for_each_image(dir, records, config, Inputs::of(models), |rows| {
        let run = || -> Result<_, DetectError> {
            let x = Features::new(&rows.features, rows.labels.len(), dims)?;
            let image = |probability| learn::ContextImage {
                probability,
                labels: rows.labels.clone(),
                rows: rows.grid.rows as usize,
                cols: rows.grid.cols as usize,
            };
            let class_model = match models.per_class.get(&rows.record.class) {
                Some(m) if per_class => Some(image(m.predict_proba(x)?)),
                _ => None,
            };
            let general = image(models.general.predict_proba(x)?);
            Ok((
                rows.record.index,
                ContextMaps {
                    class: rows.record.class.clone(),
                    general,
                    class_model,
                },
            ))
        };
        match run() {
            Ok(part) => parts.lock().expect("no panic while held").push(part),
            Err(e) => *failure.lock().expect("no panic while held") = Some(e),
        }
        progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
    })?;
    if let Some(e) = failure.into_inner().expect("no panic while held") {
        return Err(e);
    }
    let mut parts = parts.into_inner().expect("no panic while held");
    parts.sort_by_key(|p| p.0);
    Ok(parts.into_iter().map(|(_, maps)| maps).collect())
}

/// Patch-level scores of a model on a dataset, for the paper's metrics.
#[derive(Debug, Default, Clone)]
pub struct Scores {
    /// Eq. 2 probability per patch (after the context stage when the model
    /// has one), with its label and image class.
    pub probability: Vec<f64>,
    pub labels: Vec<bool>,
    pub classes: Vec<String>,
    /// Per patch: Chebyshev distance in patches to the nearest positive of
    /// its image (0 for a positive; `u32::MAX` in an image without one), so
    /// errors next to a label can be told from errors elsewhere.
    pub distance_to_positive: Vec<u32>,
    /// Predicted and true angle of positives with a reliable angle.
    pub predicted_angles: Vec<f64>,
    pub true_angles: Vec<f64>,
}

/// Scores every patch of every image (no subsampling): balanced accuracy
/// over all patches is how the paper's 94.2% is measured (Sec. 6.1).
pub fn score(
    dir: &Path,
    records: &[ImageRecord],
    config: FeatureConfig,
    models: &ModelSet,
    class_specific: bool,
) -> Result<Scores, DetectError> {
    let dims = models.layout.dims;
    let parts = std::sync::Mutex::new(Vec::new());
    let failure = std::sync::Mutex::new(None);
    for_each_image(dir, records, config, Inputs::of(models), |rows| {
        let run = || -> Result<_, DetectError> {
            let x = Features::new(&rows.features, rows.labels.len(), dims)?;
            let class = class_specific.then_some(rows.record.class.as_str());
            let model = models.select(class).model;
            let p = model.predict_map(x, rows.grid.rows as usize, rows.grid.cols as usize)?;
            let angles = model.predict_angles(x).ok();
            let distance = distance_to_positive(&rows.grid, &rows.labels);
            Ok((
                rows.record.index,
                p,
                distance,
                rows.labels,
                rows.angles,
                rows.record.class,
                angles,
            ))
        };
        match run() {
            Ok(part) => parts.lock().expect("no panic while held").push(part),
            Err(e) => *failure.lock().expect("no panic while held") = Some(e),
        }
    })?;
    if let Some(e) = failure.into_inner().expect("no panic while held") {
        return Err(e);
    }
    let mut parts = parts.into_inner().expect("no panic while held");
    parts.sort_by_key(|p| p.0);
    let mut s = Scores::default();
    for (_, p, d, l, a, c, pred) in parts {
        if let Some(pred) = pred {
            for i in 0..l.len() {
                if l[i] && a[i].is_finite() {
                    s.predicted_angles.push(pred[i]);
                    s.true_angles.push(a[i]);
                }
            }
        }
        s.classes.extend(std::iter::repeat_n(c, l.len()));
        s.probability.extend(p);
        s.distance_to_positive.extend(d);
        s.labels.extend(l);
    }
    Ok(s)
}

/// Per patch of `grid`, the Chebyshev distance (in patches) to the nearest
/// patch labelled positive; `u32::MAX` everywhere if there is none.
pub fn distance_to_positive(grid: &PatchGrid, labels: &[bool]) -> Vec<u32> {
    let positives: Vec<(i64, i64)> = (0..labels.len())
        .filter(|&i| labels[i])
        .map(|i| {
            let (r, c) = grid.row_col(i);
            (i64::from(r), i64::from(c))
        })
        .collect();
    (0..labels.len())
        .map(|i| {
            let (r, c) = grid.row_col(i);
            positives
                .iter()
                .map(|&(pr, pc)| (pr - i64::from(r)).abs().max((pc - i64::from(c)).abs()))
                .min()
                .map_or(u32::MAX, |d| d as u32)
        })
        .collect()
}

/// The metrics `stair eval` prints, for one subset of patches.
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    pub patches: usize,
    pub positives: usize,
    pub balanced_accuracy: f64,
    /// `None` when no patch scores at or above 0.5.
    pub precision: Option<f64>,
    pub recall: f64,
    pub roc_auc: f64,
    /// Fraction of predicted angles within 30 degrees (Appendix), if any.
    pub orientation_within_30: Option<f64>,
}

pub fn metrics(
    probability: &[f64],
    labels: &[bool],
    angles: Option<(&[f64], &[f64])>,
) -> Result<Metrics, DetectError> {
    let pr = learn::precision_recall(probability, labels, 0.5)?;
    Ok(Metrics {
        patches: labels.len(),
        positives: labels.iter().filter(|&&l| l).count(),
        balanced_accuracy: learn::balanced_accuracy(probability, labels, 0.5)?,
        precision: pr.precision,
        recall: pr.recall,
        roc_auc: learn::roc_auc(probability, labels)?,
        orientation_within_30: match angles {
            Some((p, t)) if !p.is_empty() => Some(learn::orientation_accuracy(p, t, 30.0)?),
            _ => None,
        },
    })
}

/// A 2-D grasp candidate: the locator's input type (patch centre, Eq. 1
/// probability, wrist angle; no stereo depth from a monocular image).
pub use locate::Candidate;

/// The detector's result for one image.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub grid: PatchGrid,
    /// P(z = 1) per patch after Eq. 2, the context stage (if the model has
    /// one) and the Eq. 1 smoothing, row-major.
    pub map: Vec<f64>,
    /// Patches above the threshold, best first.
    pub candidates: Vec<Candidate>,
    /// Which model was used (general, or the requested class's).
    pub model: learn::ModelChoice,
}

/// Runs the detector on one RGB image: features, Eq. 2, the context stage,
/// Eq. 1, candidates above `threshold` (footnote 7's 0.1 for the locator).
/// A model with the depth group sees no depth (see [`detect_with_depth`]).
pub fn detect(
    extractor: &mut FeatureExtractor,
    models: &ModelSet,
    class: Option<&str>,
    image: &image::RgbImage,
    threshold: f64,
) -> Result<Detection, DetectError> {
    detect_with_depth(extractor, models, class, image, None, threshold)
}

/// [`detect`] with the stereo camera's depth of the image (metres, row-major,
/// NaN or <= 0 where stereo failed), which a model trained with the depth
/// group reads (Sec. 3.3) and any other ignores.
pub fn detect_with_depth(
    extractor: &mut FeatureExtractor,
    models: &ModelSet,
    class: Option<&str>,
    image: &image::RgbImage,
    depth: Option<&[f32]>,
    threshold: f64,
) -> Result<Detection, DetectError> {
    let inputs = Inputs::of(models);
    let (grid, features) = patch_features(extractor, image, depth, inputs).map_err(|source| {
        DetectError::Features {
            path: PathBuf::from("<image>"),
            source,
        }
    })?;
    let x = Features::new(&features, grid.len(), inputs.dims())?;
    let (map, model) = models.probability_map(class, x, grid.rows as usize, grid.cols as usize)?;
    let angles = models.select(class).model.predict_angles(x).ok();
    let mut candidates: Vec<Candidate> = (0..grid.len())
        .filter(|&i| map[i] > threshold)
        .map(|i| {
            let (r, c) = (i as u32 / grid.cols, i as u32 % grid.cols);
            let (u, v) = grid.centre(r, c);
            Candidate {
                u,
                v,
                probability: map[i],
                wrist_angle: angles.as_ref().map_or(0.0, |a| a[i]),
                depth: None,
            }
        })
        .collect();
    candidates.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    Ok(Detection {
        grid,
        map,
        candidates,
        model,
    })
}

/// The image with the probability map laid over it in red and the best
/// candidates marked with their wrist angle, for people to look at.
pub fn heat_map(image: &image::RgbImage, d: &Detection, marked: usize) -> image::RgbImage {
    let mut out = image.clone();
    for (x, y, px) in out.enumerate_pixels_mut() {
        if let Some((r, c)) = d.grid.patch_at(x as f64, y as f64) {
            let p = d.map[d.grid.index(r, c)] as f32;
            let [red, green, blue] = px.0;
            px.0 = [
                (red as f32 * (1.0 - p) + 255.0 * p) as u8,
                (green as f32 * (1.0 - 0.7 * p)) as u8,
                (blue as f32 * (1.0 - 0.7 * p)) as u8,
            ];
        }
    }
    for c in d.candidates.iter().take(marked) {
        let (dx, dy) = (c.wrist_angle.cos(), c.wrist_angle.sin());
        for t in -8..=8 {
            let (x, y) = (c.u + dx * t as f64, c.v + dy * t as f64);
            if x >= 0.0 && y >= 0.0 && (x as u32) < out.width() && (y as u32) < out.height() {
                out.put_pixel(x as u32, y as u32, image::Rgb([0, 255, 0]));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_to_positive_is_the_chebyshev_distance_in_patches() {
        let grid = PatchGrid::new(60, 50, 10, 10).unwrap(); // 5 rows x 6 cols
        let mut labels = vec![false; grid.len()];
        assert!(distance_to_positive(&grid, &labels)
            .iter()
            .all(|&d| d == u32::MAX));
        labels[grid.index(1, 1)] = true;
        labels[grid.index(3, 4)] = true;
        let d = distance_to_positive(&grid, &labels);
        assert_eq!(d[grid.index(1, 1)], 0);
        assert_eq!(d[grid.index(0, 0)], 1);
        assert_eq!(d[grid.index(2, 2)], 1);
        assert_eq!(d[grid.index(1, 4)], 2); // 3 from (1,1), 2 from (3,4)
        assert_eq!(d[grid.index(4, 0)], 3);
        assert_eq!(d[grid.index(3, 4)], 0);
        assert_eq!(d[grid.index(0, 3)], 2);
    }
}
