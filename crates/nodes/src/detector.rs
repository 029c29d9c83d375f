//! The detector node: for every `image_t` on the camera channel, the
//! detector's candidates as one `grasp_candidates_t`. A malformed image
//! (sizes that disagree with the data, an unsupported pixel format, a camera
//! model with NaN) is logged as an error naming the image and what was
//! wrong, counted, and skipped; the node keeps running.

use lcm::Lcm;
use lcmtypes::stair::{grasp_candidate_t, grasp_candidates_t, image_t, pick_request_t};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

#[derive(Debug, Clone, PartialEq)]
pub struct DetectorNodeConfig {
    /// Channel (regex, as LCM subscribes) of the camera's `image_t`.
    pub image_channel: String,
    /// Channel the `grasp_candidates_t` go out on.
    pub candidates_channel: String,
    /// Candidates are the patches above this probability (footnote 7: 0.1).
    pub threshold: f64,
    /// A class-specific model of the model file (Sec. 6.4), if any.
    pub object_class: Option<String>,
    /// Channel (regex) of the executive's `pick_request_t`: a request that
    /// names an object class switches the detector to that class's model
    /// (Sec. 6.4) and stamps its id on the candidates, until the next
    /// request; one with no class goes back to `object_class`. `None`:
    /// requests are not followed.
    pub pick_request_channel: Option<String>,
    /// Images waiting at most; a detector slower than the camera works on
    /// the newest ones (the oldest are dropped and counted).
    pub queue: usize,
    /// How often the stop flag is looked at while no image arrives.
    pub poll: Duration,
    /// Created once subscribed, so that scripts know when to publish.
    pub ready_file: Option<PathBuf>,
    /// Return after this many images (for tests and one-shot runs).
    pub max_images: Option<u64>,
}

impl Default for DetectorNodeConfig {
    fn default() -> Self {
        Self {
            image_channel: "STAIR1_WRIST_CAMERA".into(),
            candidates_channel: "GRASP_CANDIDATES".into(),
            threshold: 0.1,
            object_class: None,
            pick_request_channel: Some("PICK_REQUEST".into()),
            queue: 4,
            poll: Duration::from_millis(50),
            ready_file: None,
            max_images: None,
        }
    }
}

/// Why a node stopped working (shared by every node; per-message problems
/// such as [`ImageError`]s do not stop it).
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The message names the node and the setting.
    #[error("{0}")]
    Config(String),
    #[error(transparent)]
    Lcm(#[from] lcm::LcmError),
    #[error("creating the ready file {path}: {source}")]
    ReadyFile {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Why one image produced no candidates message.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("image {camera:?} at utime {utime}: {reason}")]
    Malformed {
        camera: String,
        utime: i64,
        reason: String,
    },
    #[error("image {camera:?} at utime {utime}: camera model: {source}")]
    Camera {
        camera: String,
        utime: i64,
        source: camera::CameraError,
    },
    #[error("image {camera:?} at utime {utime}: {source}")]
    Detect {
        camera: String,
        utime: i64,
        // Boxed: the detector's error is large and per-image errors are rare.
        source: Box<detector::DetectError>,
    },
}

/// What the node did, returned when it stops.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DetectorStats {
    pub images: u64,
    pub published: u64,
    /// Images skipped as malformed (each logged).
    pub rejected: u64,
    /// Messages on the image channel that did not decode as `image_t`.
    pub undecodable: u64,
    /// Images dropped unprocessed because the queue was full.
    pub dropped: u64,
}

pub(crate) fn now_utime() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as i64)
}

/// The image's pixels as RGB, after checking that its fields agree with
/// each other and with the data.
fn to_rgb(img: &image_t) -> Result<image::RgbImage, String> {
    let bpp = match img.pixel_format {
        image_t::FORMAT_GRAY8 => 1usize,
        image_t::FORMAT_RGB8 => 3,
        image_t::FORMAT_DEPTH_F32 => {
            return Err(
                "pixel_format is FORMAT_DEPTH_F32; the detector needs a GRAY8 or RGB8 image".into(),
            )
        }
        other => {
            return Err(format!(
                "pixel_format is {other}, expected FORMAT_GRAY8 (0) or FORMAT_RGB8 (1)"
            ))
        }
    };
    let (Ok(w), Ok(h), Ok(stride)) = (
        usize::try_from(img.width),
        usize::try_from(img.height),
        usize::try_from(img.row_stride),
    ) else {
        return Err(format!(
            "width {}, height {}, row_stride {}: expected non-negative sizes",
            img.width, img.height, img.row_stride
        ));
    };
    if w == 0 || h == 0 {
        return Err(format!("image is {w}x{h}, expected at least 1x1"));
    }
    if stride < w * bpp {
        return Err(format!(
            "row_stride is {stride} bytes, expected at least width * {bpp} = {}",
            w * bpp
        ));
    }
    let needed = stride * (h - 1) + w * bpp;
    if img.data.len() < needed {
        return Err(format!(
            "data has {} bytes, expected at least row_stride * (height - 1) + width * {bpp} = {needed} \
             for {w}x{h}",
            img.data.len()
        ));
    }
    let mut rgb = Vec::with_capacity(w * h * 3);
    for row in img.data.chunks(stride).take(h) {
        let row = &row[..w * bpp];
        if bpp == 3 {
            rgb.extend_from_slice(row);
        } else {
            row.iter().for_each(|&g| rgb.extend_from_slice(&[g, g, g]));
        }
    }
    image::RgbImage::from_raw(w as u32, h as u32, rgb)
        .ok_or_else(|| "pixel buffer does not match the size".to_string())
}

/// One image through the detector: the message the node publishes for it.
/// `depth` is the stereo camera's measurement of the image (metres,
/// row-major), which a model with the depth group reads.
pub fn detect_image(
    extractor: &mut vision::FeatureExtractor,
    models: &learn::ModelSet,
    cfg: &DetectorNodeConfig,
    img: &image_t,
    depth: Option<&[f32]>,
) -> Result<grasp_candidates_t, ImageError> {
    let (camera, utime) = (img.camera.clone(), img.utime);
    let rgb = to_rgb(img).map_err(|reason| ImageError::Malformed {
        camera: camera.clone(),
        utime,
        reason,
    })?;
    // A result the locator cannot turn into rays is no use downstream.
    camera::PinholeCamera::from_lcm(&img.camera_model, img.width, img.height).map_err(
        |source| ImageError::Camera {
            camera: camera.clone(),
            utime,
            source,
        },
    )?;
    let d = detector::detect_with_depth(
        extractor,
        models,
        cfg.object_class.as_deref(),
        &rgb,
        depth,
        cfg.threshold,
    )
    .map_err(|source| ImageError::Detect {
        camera: camera.clone(),
        utime,
        source: Box::new(source),
    })?;
    let cols = d.grid.cols as usize;
    let model = match &d.model {
        learn::ModelChoice::Class(c) => c.clone(),
        learn::ModelChoice::General | learn::ModelChoice::Fallback { .. } => "default".into(),
    };
    let candidates: Vec<grasp_candidate_t> = d
        .candidates
        .iter()
        .map(|c| grasp_candidate_t {
            u: c.u,
            v: c.v,
            probability: c.probability,
            wrist_angle: c.wrist_angle,
            depth: f64::NAN,
        })
        .collect();
    Ok(grasp_candidates_t {
        utime: now_utime(),
        image_utime: utime,
        camera,
        camera_model: img.camera_model.clone(),
        image_width: img.width,
        image_height: img.height,
        request_id: 0,
        model,
        patch_width: d.grid.patch_width as i32,
        patch_height: d.grid.patch_height as i32,
        grid_rows: d.grid.rows as i32,
        grid_cols: d.grid.cols as i32,
        probability: d
            .map
            .chunks(cols.max(1))
            .map(|r| r.iter().map(|&p| p as f32).collect())
            .collect(),
        num_candidates: candidates.len() as i32,
        candidates,
    })
}

/// A FORMAT_DEPTH_F32 image as row-major metres (holes NaN or
/// non-positive), checked against the colour image's `width` x `height`.
pub fn decode_depth(depth: &image_t, width: i32, height: i32) -> Result<Vec<f32>, ImageError> {
    let bad = |reason: String| ImageError::Malformed {
        camera: depth.camera.clone(),
        utime: depth.utime,
        reason,
    };
    if depth.pixel_format != image_t::FORMAT_DEPTH_F32 {
        return Err(bad(format!(
            "depth image of pixel format {}, expected FORMAT_DEPTH_F32 ({})",
            depth.pixel_format,
            image_t::FORMAT_DEPTH_F32
        )));
    }
    if (depth.width, depth.height) != (width, height) {
        return Err(bad(format!(
            "depth image is {}x{}, expected the colour image's {width}x{height}",
            depth.width, depth.height
        )));
    }
    let (w, h) = (depth.width.max(0) as usize, depth.height.max(0) as usize);
    let stride = depth.row_stride.max(0) as usize;
    if stride < w * 4 || depth.data.len() < stride * h.saturating_sub(1) + w * 4 {
        return Err(bad(format!(
            "depth image of {} bytes with row stride {} is too small for {w}x{h} floats",
            depth.data.len(),
            depth.row_stride
        )));
    }
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        let row = &depth.data[y * stride..y * stride + w * 4];
        out.extend(
            row.chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        );
    }
    Ok(out)
}

/// Fills the candidates' stereo depths (Eq. 8) from the depth of their
/// image (row-major metres, as [`decode_depth`] gives it): the median of
/// the valid depths in the candidate's patch, or none (NaN) where fewer
/// than a quarter of its pixels have depth, as on the textureless,
/// transparent and shiny surfaces stereo cannot match (Fig. 6). Depths are
/// along the optical axis.
pub fn attach_depth(out: &mut grasp_candidates_t, depth: &[f32]) {
    let (w, h) = (
        out.image_width.max(0) as usize,
        out.image_height.max(0) as usize,
    );
    if depth.len() != w * h {
        return;
    }
    let (pw, ph) = (
        out.patch_width.max(1) as f64,
        out.patch_height.max(1) as f64,
    );
    for c in &mut out.candidates {
        let x0 = (c.u - pw / 2.0).round().max(0.0) as usize;
        let y0 = (c.v - ph / 2.0).round().max(0.0) as usize;
        let x1 = ((c.u + pw / 2.0).round().max(0.0) as usize).min(w);
        let y1 = ((c.v + ph / 2.0).round().max(0.0) as usize).min(h);
        let mut valid: Vec<f32> = Vec::new();
        for y in y0..y1 {
            for x in x0..x1 {
                let d = depth[y * w + x];
                if d.is_finite() && d > 0.0 {
                    valid.push(d);
                }
            }
        }
        let pixels = (x1.saturating_sub(x0) * y1.saturating_sub(y0)).max(1);
        c.depth = if valid.len() * 4 >= pixels && !valid.is_empty() {
            valid.sort_unstable_by(f32::total_cmp);
            valid[valid.len() / 2] as f64
        } else {
            f64::NAN
        };
    }
}

/// One colour image as the node handles it: the depth from `depth` (the
/// camera's latest stereo depth image) when it has the image's utime, then
/// [`detect_image`] (whose model may read that depth) and the candidates'
/// depths. A bad depth image costs the depths, not the detections
/// (logged). `stair replay` calls this too, so a replayed log goes down
/// the node's own path.
pub fn detect_frame(
    extractor: &mut vision::FeatureExtractor,
    models: &learn::ModelSet,
    cfg: &DetectorNodeConfig,
    img: &image_t,
    depth: Option<&image_t>,
) -> Result<grasp_candidates_t, ImageError> {
    let depth = depth.filter(|d| d.camera == img.camera && d.utime == img.utime);
    let measured = match depth.map(|d| decode_depth(d, img.width, img.height)) {
        Some(Ok(d)) => Some(d),
        Some(Err(e)) => {
            tracing::warn!("detector node: candidates without depth: {e}");
            None
        }
        None => None,
    };
    if measured.is_none() && detector::Inputs::of(models).depth {
        tracing::debug!(
            "detector node: no stereo depth for {:?}@{}: its depth features see none",
            img.camera,
            img.utime
        );
    }
    let mut out = detect_image(extractor, models, cfg, img, measured.as_deref())?;
    if let Some(d) = &measured {
        attach_depth(&mut out, d);
    }
    Ok(out)
}

/// Runs the detector node until `stop` is set (or `cfg.max_images` images
/// were handled): subscribes to `cfg.image_channel` on `lcm` and publishes
/// one `grasp_candidates_t` per good image on `cfg.candidates_channel`.
pub fn run_detector(
    lcm: &Lcm,
    cfg: &DetectorNodeConfig,
    models: &learn::ModelSet,
    stop: &AtomicBool,
) -> Result<DetectorStats, NodeError> {
    if !(cfg.threshold.is_finite() && (0.0..1.0).contains(&cfg.threshold)) {
        return Err(NodeError::Config(format!(
            "detector node config: threshold is {}, expected a probability in [0, 1)",
            cfg.threshold
        )));
    }
    let mut extractor = vision::FeatureExtractor::new(detector::DEFAULT_PATCH)
        .map_err(|e| NodeError::Config(format!("detector node config: {e}")))?;
    let accepted = [
        detector::model_layout(&extractor),
        detector::model_layout_with_depth(&extractor),
    ];
    if !accepted.contains(&models.layout) {
        return Err(NodeError::Config(format!(
            "detector node config: the model's feature layout {:?} is neither of the detector's {:?}",
            models.layout, accepted
        )));
    }
    let sub = lcm.subscribe::<image_t>(&cfg.image_channel, cfg.queue.max(1))?;
    let requests = match &cfg.pick_request_channel {
        Some(c) => Some(lcm.subscribe::<pick_request_t>(c, 16)?),
        None => None,
    };
    // The settings in force: `cfg` with the latest request's class.
    let mut active = cfg.clone();
    let mut request_id = 0;
    if let Some(path) = &cfg.ready_file {
        std::fs::write(path, b"").map_err(|source| NodeError::ReadyFile {
            path: path.clone(),
            source,
        })?;
    }
    tracing::info!(
        "detector node: {} -> {} on {} (threshold {})",
        cfg.image_channel,
        cfg.candidates_channel,
        lcm.url(),
        cfg.threshold
    );
    let mut stats = DetectorStats::default();
    // The latest stereo depth image per camera.
    let mut depths: std::collections::HashMap<String, image_t> = Default::default();
    while !stop.load(Ordering::Relaxed) && cfg.max_images.is_none_or(|m| stats.images < m) {
        let item = sub.recv_timeout(lcm, cfg.poll)?;
        // Requests dispatched with (or before) this image apply to it.
        for r in requests
            .iter()
            .flat_map(|r| std::iter::from_fn(|| r.try_recv()))
        {
            match r {
                Ok(r) => {
                    let class = r.message.object_class.trim();
                    active.object_class = if class.is_empty() {
                        cfg.object_class.clone()
                    } else {
                        Some(class.to_string())
                    };
                    request_id = r.message.request_id;
                    tracing::info!(
                        "detector node: pick request {request_id}: {} model",
                        active.object_class.as_deref().unwrap_or("the general")
                    );
                }
                Err(e) => tracing::error!("detector node: skipping a pick request: {e}"),
            }
        }
        let Some(item) = item else {
            continue;
        };
        stats.images += 1;
        let msg = match item {
            Ok(m) => m,
            Err(e) => {
                stats.undecodable += 1;
                tracing::error!("detector node: skipping a message: {e}");
                continue;
            }
        };
        let img = msg.message;
        if img.pixel_format == image_t::FORMAT_DEPTH_F32 {
            // Kept for the colour image of the same camera and utime.
            depths.insert(img.camera.clone(), img);
            stats.images -= 1;
            continue;
        }
        match detect_frame(
            &mut extractor,
            models,
            &active,
            &img,
            depths.get(&img.camera),
        ) {
            Ok(mut out) => {
                out.request_id = request_id;
                lcm.publish(&cfg.candidates_channel, &out)?;
                stats.published += 1;
                tracing::debug!(
                    "image {:?}@{}: {} candidates",
                    out.camera,
                    out.image_utime,
                    out.num_candidates
                );
            }
            Err(e) => {
                stats.rejected += 1;
                tracing::error!("detector node: skipping {e}");
            }
        }
    }
    stats.dropped = sub.dropped();
    tracing::info!("detector node stopped: {stats:?}");
    Ok(stats)
}
