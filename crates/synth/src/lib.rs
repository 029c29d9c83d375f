//! The synthetic training set of Sec. 3.2: random labelled scenes of the
//! training classes rendered by our ray tracer, written as PNGs with one
//! JSON label file each and a manifest.
//!
//! Layout of a dataset directory:
//! - `NNNNNN.png`, `NNNNNN.depth.png` (16-bit, mm), `NNNNNN.ids.png`: the images;
//! - `NNNNNN.json`: that image's labels, written last, so an image counts as
//!   done exactly when its label file exists (an interrupted run leaves no
//!   complete-looking half);
//! - `manifest.json`: the parameters, every entry, and a hash of all label
//!   files (the model files record it).
//!
//! A rerun with the same parameters resumes; with different ones it refuses.

use lcmtypes::Message;
use objects::scene::{render_sample, SceneOptions, Visibility};
use objects::ObjectClass;
use rayon::prelude::*;
use render::RenderOptions;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("dataset parameters: {0}")]
    BadParameters(String),
    #[error(
        "{dir} already holds a dataset made with other parameters ({found}); \
         use a new directory or the same parameters to resume"
    )]
    Mismatch { dir: PathBuf, found: String },
    #[error("image {index}: {source}")]
    Scene {
        index: usize,
        source: objects::scene::SceneError,
    },
    /// An image rendered by another source than the table scenes (the
    /// simulator's racks, `sim::dataset`) failed.
    #[error("image {index}: {message}")]
    Source { index: usize, message: String },
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
}

/// What to generate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameters {
    pub count: usize,
    pub seed: u64,
    pub width: u32,
    pub height: u32,
    pub classes: Vec<String>,
    /// Where the images come from: `None` for the random table scenes of
    /// Sec. 3.2 ([`generate`]); `dishwasher` for racks rendered from a
    /// robot's cameras by the simulator (`sim::dataset`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
    /// The robot whose cameras see a `scene` (`stair1`, `stair2`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<String>,
}

impl Parameters {
    /// The classes, checked with the counts and the size.
    pub fn validate(&self) -> Result<Vec<ObjectClass>, SynthError> {
        let bad = |m: String| Err(SynthError::BadParameters(m));
        if self.count == 0 {
            return bad("count is 0, expected at least one image".into());
        }
        if self.width == 0 || self.height == 0 {
            return bad(format!(
                "size {}x{}, expected both > 0",
                self.width, self.height
            ));
        }
        if self.classes.is_empty() {
            return bad("no classes given".into());
        }
        self.classes
            .iter()
            .map(|c| {
                c.parse::<ObjectClass>()
                    .map_err(|e| SynthError::BadParameters(e.to_string()))
            })
            .collect()
    }
}

/// The training classes of Fig. 3, by name.
pub fn training_classes() -> Vec<String> {
    ObjectClass::ALL
        .iter()
        .filter(|c| c.is_training())
        .map(|c| c.name().to_string())
        .collect()
}

/// One grasp label as seen in its image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Label {
    /// Pixel coordinates of the grasp point (camera crate convention).
    pub u: f64,
    pub v: f64,
    /// The segment's ends in the image (equal for point labels).
    pub ends: [[f64; 2]; 2],
    /// Camera depth of the grasp point, metres.
    pub depth: f64,
    /// Visible labels are the positives; occluded ones are not (Sec. 3.2).
    pub visible: bool,
    /// Image-plane grasp angle, radians in [0, pi), and whether it is well defined.
    pub angle: f64,
    pub angle_reliable: bool,
    /// The grasp point in the robot base frame, metres.
    pub base: [f64; 3],
}

impl Label {
    /// `image` (how an image sees `grasp`, a label placed in the base frame).
    pub fn new(image: &objects::scene::ImageLabel, grasp: &objects::GraspLabel) -> Label {
        Label {
            u: image.centre.x,
            v: image.centre.y,
            ends: [
                [image.ends[0].x, image.ends[0].y],
                [image.ends[1].x, image.ends[1].y],
            ],
            depth: image.depth,
            visible: image.visibility == Visibility::Visible,
            angle: image.angle,
            angle_reliable: image.angle_reliable,
            base: nalgebra_mid(&grasp.a, &grasp.b),
        }
    }
}

/// The label file of one image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageRecord {
    pub index: usize,
    pub seed: u64,
    pub class: String,
    pub width: u32,
    pub height: u32,
    pub image: String,
    /// The renderer's exact depth (16-bit PNG, millimetres, 0 = none).
    pub depth: String,
    pub ids: String,
    /// What a stereo camera measured (same format; holes where stereo
    /// fails): the input of the depth features (Sec. 3.3), present in the
    /// images of a stereo camera only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stereo_depth: Option<String>,
    /// The camera as on the wire (`stair.camera_model_t` JSON).
    pub camera: serde_json::Value,
    pub labels: Vec<Label>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format_version: u32,
    pub parameters: Parameters,
    /// FNV-1a over every label file in order: the set's identity.
    pub hash: String,
    pub images: Vec<ImageRecord>,
}

pub const FORMAT_VERSION: u32 = 1;

/// Progress after each finished image.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    pub done: usize,
    pub total: usize,
    /// Images already present from an earlier run.
    pub resumed: usize,
    pub images_per_second: f64,
    pub seconds_left: f64,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SynthError + '_ {
    move |source| SynthError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Per-image seed: independent streams from one dataset seed (SplitMix64).
pub fn image_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SynthError> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

const PARAMS_FILE: &str = "parameters.json";

/// Renders the table-scene dataset (Sec. 3.2) into `dir`, resuming an
/// interrupted run.
pub fn generate(
    dir: &Path,
    params: &Parameters,
    progress: impl FnMut(Progress) + Send,
) -> Result<Manifest, SynthError> {
    let classes = params.validate()?;
    if let Some(scene) = &params.scene {
        return Err(SynthError::BadParameters(format!(
            "scene {scene:?} is rendered by the simulator (sim::dataset); \
             these are the table scenes, expected no scene"
        )));
    }
    let scene_opts = SceneOptions {
        width: params.width,
        height: params.height,
        ..SceneOptions::default()
    };
    generate_with(
        dir,
        params,
        |index| render_one(dir, index, params, &classes, &scene_opts),
        progress,
    )
}

/// Writes the dataset `params` describes into `dir` with `render_image`,
/// which renders image `index` into `dir` and returns its record (a
/// function of `params` and `index` alone); images already there from an
/// interrupted run with the same parameters are kept.
pub fn generate_with(
    dir: &Path,
    params: &Parameters,
    render_image: impl Fn(usize) -> Result<ImageRecord, SynthError> + Sync,
    mut progress: impl FnMut(Progress) + Send,
) -> Result<Manifest, SynthError> {
    params.validate()?;
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let params_path = dir.join(PARAMS_FILE);
    let wanted = serde_json::to_string_pretty(params).expect("parameters serialise");
    match std::fs::read_to_string(&params_path) {
        Ok(found) if found == wanted => {}
        Ok(found) => {
            return Err(SynthError::Mismatch {
                dir: dir.to_path_buf(),
                found: found.split_whitespace().collect::<Vec<_>>().join(" "),
            })
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            write_atomic(&params_path, wanted.as_bytes())?;
        }
        Err(e) => return Err(io(&params_path)(e)),
    }
    let label_path = |i: usize| dir.join(format!("{i:06}.json"));
    let todo: Vec<usize> = (0..params.count)
        .filter(|&i| !label_path(i).is_file())
        .collect();
    let resumed = params.count - todo.len();
    let start = Instant::now();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let progress = std::sync::Mutex::new(&mut progress);
    // Images in parallel (each render is itself row-parallel but builds its
    // scene serially); every image depends only on its own seed.
    todo.par_iter()
        .try_for_each(|&i| -> Result<(), SynthError> {
            let record = render_image(i)?;
            let json = serde_json::to_vec_pretty(&record).expect("records serialise");
            write_atomic(&label_path(i), &json)?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            let rate = n as f64 / start.elapsed().as_secs_f64().max(1e-9);
            if let Ok(mut p) = progress.lock() {
                (*p)(Progress {
                    done: resumed + n,
                    total: params.count,
                    resumed,
                    images_per_second: rate,
                    seconds_left: (todo.len() - n) as f64 / rate,
                });
            }
            Ok(())
        })?;
    write_manifest(dir, params)
}

fn render_one(
    dir: &Path,
    index: usize,
    params: &Parameters,
    classes: &[ObjectClass],
    scene_opts: &SceneOptions,
) -> Result<ImageRecord, SynthError> {
    let seed = image_seed(params.seed, index);
    let render_opts = RenderOptions {
        seed,
        ..RenderOptions::default()
    };
    let sample = render_sample(seed, classes, scene_opts, &render_opts)
        .map_err(|source| SynthError::Scene { index, source })?;
    let stem = format!("{index:06}");
    sample
        .rendered
        .save_pngs(dir, &stem)
        .map_err(|e| SynthError::Scene {
            index,
            source: e.into(),
        })?;
    let labels = sample
        .labels
        .iter()
        .map(|l| Label::new(l, &sample.scene.grasps[l.index]))
        .collect();
    let class = sample
        .scene
        .model
        .class
        .map_or_else(|| "user".to_string(), |c| c.name().to_string());
    Ok(ImageRecord {
        index,
        seed,
        class,
        width: params.width,
        height: params.height,
        image: format!("{stem}.png"),
        depth: format!("{stem}.depth.png"),
        ids: format!("{stem}.ids.png"),
        stereo_depth: None,
        camera: sample.scene.camera.to_lcm().to_json(),
        labels,
    })
}

fn nalgebra_mid(a: &nalgebra::Point3<f64>, b: &nalgebra::Point3<f64>) -> [f64; 3] {
    [(a.x + b.x) / 2.0, (a.y + b.y) / 2.0, (a.z + b.z) / 2.0]
}

/// Reads every label file in order and writes `manifest.json`.
pub fn write_manifest(dir: &Path, params: &Parameters) -> Result<Manifest, SynthError> {
    let mut images = Vec::with_capacity(params.count);
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for i in 0..params.count {
        let path = dir.join(format!("{i:06}.json"));
        let bytes = std::fs::read(&path).map_err(io(&path))?;
        for b in &bytes {
            hash = (hash ^ *b as u64).wrapping_mul(0x0100_0000_01b3);
        }
        let record: ImageRecord =
            serde_json::from_slice(&bytes).map_err(|source| SynthError::Json {
                path: path.clone(),
                source,
            })?;
        images.push(record);
    }
    let manifest = Manifest {
        format_version: FORMAT_VERSION,
        parameters: params.clone(),
        hash: format!("{hash:016x}"),
        images,
    };
    let path = dir.join("manifest.json");
    write_atomic(
        &path,
        &serde_json::to_vec_pretty(&manifest).expect("manifest serialises"),
    )?;
    Ok(manifest)
}
