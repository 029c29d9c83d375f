//! The C ABI of the grasping stack: load a grasp-point model, find 2-D grasp
//! candidates in images (Sec. 3.3, Eq. 1-2), and triangulate the 3-D grasp
//! point from several views with the counting algorithm (Sec. 3.4-3.5).
//!
//! `include/stair.h` is generated from this file by cbindgen (see
//! `cbindgen.toml`); `tests/ffi/header.rs` fails when it is stale.
//!
//! Conventions, for every `stair_*` function:
//! - the return value is a `StairStatus`; on anything but `STAIR_STATUS_OK`,
//!   `stair_last_error()` says which argument was wrong and what was expected;
//! - every pointer and length is checked, and a panic never crosses the
//!   boundary (it becomes `STAIR_STATUS_INTERNAL`);
//! - objects the library creates (`StairModel`, `StairDetection`,
//!   `StairLocator`) are opaque and freed only by their `*_free` function.
//!
//! The C API and its types are all in this one file because cbindgen reads
//! only it; the checks and conversions live in the private modules.

mod checks;
mod error;

use checks::{c_str, camera_from_c, image_to_rgb, out_handle, out_ptr, read_ref, slice_from_c};
use error::{guard, FfiError};
use std::ffi::{c_char, CStr};
use std::sync::{Mutex, PoisonError};

pub use error::stair_last_error;

/// Result of every fallible call.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StairStatus {
    Ok = 0,
    /// A required pointer argument was NULL.
    NullPointer = 1,
    /// An argument had a value outside what the function accepts (an unknown
    /// pixel format, a stride below width * bytes per pixel, a NaN in a
    /// camera pose, ...).
    InvalidArgument = 2,
    /// A buffer given by the caller is too small; for output buffers the
    /// required count has been stored.
    BufferTooSmall = 3,
    /// The model file could not be read or is not a valid model.
    Model = 4,
    /// The detector failed on the image (e.g. smaller than one patch).
    Detect = 5,
    /// The locator could not produce a 3-D point (too few usable views, rays
    /// that do not meet, ...).
    Locate = 6,
    /// A bug in the library (a caught panic); please report the message.
    Internal = 7,
}

/// Pixel layouts `StairImage.pixel_format` accepts (8 bits per channel).
/// GRAY8 and RGB8 have the values of `image_t`'s FORMAT_ constants.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StairPixelFormat {
    Gray8 = 0,
    Rgb8 = 1,
    Bgr8 = 2,
    Rgba8 = 3,
    Bgra8 = 4,
}

/// A borrowed image buffer. Rows start `stride` bytes apart, top row first;
/// `len` is the number of readable bytes at `data` (at least
/// `stride * (height - 1) + width * bytes_per_pixel`).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct StairImage {
    pub data: *const u8,
    pub len: usize,
    pub width: u32,
    pub height: u32,
    pub stride: usize,
    /// One of `StairPixelFormat`.
    pub pixel_format: u32,
}

/// A calibrated camera at the time of capture: pinhole intrinsics (pixels,
/// the centre of the top-left pixel is (0, 0)), the image size they apply
/// to, and the pose of the camera frame (x right, y down, z forward) in the
/// robot base frame: position in metres, orientation a unit quaternion
/// w, x, y, z. The same model as `camera_model_t` on the bus.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StairCamera {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
    pub position: [f64; 3],
    pub orientation: [f64; 4],
}

/// One 2-D grasp candidate: the centre of a patch, in pixels, its grasp
/// probability after Eq. 1, and the predicted image-plane wrist angle
/// (radians, modulo pi).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StairCandidate {
    pub u: f64,
    pub v: f64,
    pub probability: f64,
    pub wrist_angle: f64,
}

/// One view for the locator: a camera and the candidates found in its image
/// (borrowed; `stair_detection_view` fills one from a detection).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct StairView {
    pub camera: StairCamera,
    pub candidates: *const StairCandidate,
    pub num_candidates: usize,
}

/// Locator parameters. Start from `stair_locator_config_default`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StairLocatorConfig {
    /// The workspace grid, base frame, metres: lower and upper corner and the
    /// edge of a cubic cell.
    pub grid_min: [f64; 3],
    pub grid_max: [f64; 3],
    pub cell: f64,
    /// Eq. 1's camera-position error, standard deviation in pixels.
    pub sigma_px: f64,
    /// Only candidates with a probability above this cast rays (footnote 7: 0.1).
    pub threshold: f64,
    /// Known table height, metres: no point below it. NaN for none.
    pub table_z: f64,
    /// How many hypotheses to return at most (>= 1).
    pub top_k: u32,
    /// Hypotheses are at least this far apart, metres.
    pub nms_distance: f64,
    /// The rays supporting the best point must span at least this angle.
    pub min_triangulation_angle_deg: f64,
    /// Probability of a grasp at a pixel no candidate explains, in (0, 1).
    pub background: f64,
}

/// One 3-D grasp point: the centre of the winning grid cell in the base
/// frame (metres), its Eq. 9 log-likelihood (larger is better), the wrist
/// angle of the candidate supporting it most, and how many views' rays
/// reach it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StairHypothesis {
    pub position: [f64; 3],
    pub log_likelihood: f64,
    pub wrist_angle: f64,
    pub num_views: u32,
}

/// A loaded grasp-point model. Safe to share between threads; detections
/// with the same model are serialised (it keeps one feature workspace).
pub struct StairModel {
    models: learn::ModelSet,
    extractor: Mutex<vision::FeatureExtractor>,
}

/// The result of `stair_detect`: the candidates best first, the camera,
/// and the per-patch probability map. Immutable once created.
pub struct StairDetection {
    camera: StairCamera,
    candidates: Vec<StairCandidate>,
    grid_rows: u32,
    grid_cols: u32,
    map: Vec<f64>,
}

/// A counting-algorithm locator with its grid and scratch memory. Safe to
/// share between threads; calls are serialised.
pub struct StairLocator {
    inner: Mutex<locate::Locator>,
    background: f64,
}

static VERSION: &CStr =
    match CStr::from_bytes_with_nul(concat!(env!("CARGO_PKG_VERSION"), "\0").as_bytes()) {
        Ok(v) => v,
        Err(_) => panic!("the package version contains a NUL byte"),
    };

/// The library version, "MAJOR.MINOR.PATCH" (a static string).
#[no_mangle]
pub extern "C" fn stair_version() -> *const c_char {
    VERSION.as_ptr()
}

/// A static, human-readable name of a status code ("unknown status" for
/// values that are not one).
#[no_mangle]
pub extern "C" fn stair_status_string(status: i32) -> *const c_char {
    let s: &'static CStr = match status {
        0 => c"ok",
        1 => c"null pointer",
        2 => c"invalid argument",
        3 => c"buffer too small",
        4 => c"model error",
        5 => c"detection error",
        6 => c"location error",
        7 => c"internal error",
        _ => c"unknown status",
    };
    s.as_ptr()
}

/// Loads a model file (JSON, as written by `stair train`, e.g.
/// `config/models/default.json`) into `*out`; free it with
/// `stair_model_free`.
///
/// # Safety
/// `path` must be NULL or a NUL-terminated string; `out` must be NULL or
/// point to writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn stair_model_load(
    path: *const c_char,
    out: *mut *mut StairModel,
) -> StairStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let out = unsafe { out_handle(out, "out")? };
        // SAFETY: as above.
        let path = unsafe { c_str(path, "path", "a NUL-terminated path to a model JSON file")? };
        let path = std::path::Path::new(
            <std::ffi::OsStr as std::os::unix::ffi::OsStrExt>::from_bytes(path),
        );
        let extractor = vision::FeatureExtractor::new(detector::DEFAULT_PATCH)
            .map_err(|e| FfiError::Internal(e.to_string()))?;
        let models = learn::ModelSet::load(path, &detector::model_layout(&extractor))?;
        let model = Box::new(StairModel {
            models,
            extractor: Mutex::new(extractor),
        });
        out.set(Box::into_raw(model));
        Ok(())
    })
}

/// Frees a model. NULL is ignored.
///
/// # Safety
/// `model` must be NULL or a pointer from `stair_model_load` not yet freed.
#[no_mangle]
pub unsafe extern "C" fn stair_model_free(model: *mut StairModel) {
    if !model.is_null() {
        // SAFETY: per the contract, `model` came from Box::into_raw.
        let model = unsafe { Box::from_raw(model) };
        // Dropping cannot panic (plain data), but keep the rule "no unwind
        // across the boundary" even if that ever changes.
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| drop(model)));
    }
}

/// Finds grasp candidates in `image` seen by `camera` (whose width and
/// height must equal the image's): patch features, Eq. 2, the model's
/// context stage if it has one, Eq. 1, the patches with probability above `threshold` (0.1 in the paper) best first.
/// `object_class` selects a class-specific model if the file has one (NULL:
/// the general model). On success `*out` owns the result; free it with
/// `stair_detection_free`.
///
/// # Safety
/// Pointers must be NULL or valid for reads of their type; `image->data`
/// must be readable for `image->len` bytes; `object_class` NULL or
/// NUL-terminated; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn stair_detect(
    model: *const StairModel,
    image: *const StairImage,
    camera: *const StairCamera,
    threshold: f64,
    object_class: *const c_char,
    out: *mut *mut StairDetection,
) -> StairStatus {
    guard(|| {
        // SAFETY (all four): forwarded from this function's contract.
        let out = unsafe { out_handle(out, "out")? };
        let model = unsafe { read_ref(model, "model")? };
        let image = unsafe { read_ref(image, "image")? };
        let camera = unsafe { read_ref(camera, "camera")? };
        camera_from_c(camera, "camera")?;
        if camera.width != image.width || camera.height != image.height {
            return Err(FfiError::Invalid(format!(
                "camera is for {}x{} images but image is {}x{}, expected the same size",
                camera.width, camera.height, image.width, image.height
            )));
        }
        if !(threshold.is_finite() && (0.0..1.0).contains(&threshold)) {
            return Err(FfiError::Invalid(format!(
                "threshold is {threshold}, expected a probability in [0, 1)"
            )));
        }
        let class = if object_class.is_null() {
            None
        } else {
            // SAFETY: non-null, NUL-terminated per the contract.
            let bytes = unsafe { c_str(object_class, "object_class", "")? };
            Some(std::str::from_utf8(bytes).map_err(|_| {
                FfiError::Invalid(
                    "object_class is not UTF-8, expected a class name such as \"mug\"".into(),
                )
            })?)
        };
        // SAFETY: `image` was checked non-null; its buffer per the contract.
        let rgb = unsafe { image_to_rgb(image, "image")? };
        let mut extractor = model
            .extractor
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        let d = detector::detect(&mut extractor, &model.models, class, &rgb, threshold)?;
        drop(extractor);
        let result = Box::new(StairDetection {
            camera: *camera,
            candidates: d
                .candidates
                .iter()
                .map(|c| StairCandidate {
                    u: c.u,
                    v: c.v,
                    probability: c.probability,
                    wrist_angle: c.wrist_angle,
                })
                .collect(),
            grid_rows: d.grid.rows,
            grid_cols: d.grid.cols,
            map: d.map,
        });
        out.set(Box::into_raw(result));
        Ok(())
    })
}

/// Borrows the candidates of a detection, best first: `*candidates` points
/// at `*count` of them (NULL if none), valid until the detection is freed.
///
/// # Safety
/// `detection` must be NULL or a live detection; `candidates` and `count`
/// NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn stair_detection_candidates(
    detection: *const StairDetection,
    candidates: *mut *const StairCandidate,
    count: *mut usize,
) -> StairStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let d = unsafe { read_ref(detection, "detection")? };
        let candidates = unsafe { out_ptr(candidates, "candidates")? };
        let count = unsafe { out_ptr(count, "count")? };
        candidates.set(if d.candidates.is_empty() {
            std::ptr::null()
        } else {
            d.candidates.as_ptr()
        });
        count.set(d.candidates.len());
        Ok(())
    })
}

/// Borrows the patch-grid probability map (Eq. 1), row-major, top row
/// first: `*rows` x `*cols` values at `*map`, valid until the detection is
/// freed.
///
/// # Safety
/// `detection` must be NULL or a live detection; the others NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn stair_detection_map(
    detection: *const StairDetection,
    rows: *mut u32,
    cols: *mut u32,
    map: *mut *const f64,
) -> StairStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let d = unsafe { read_ref(detection, "detection")? };
        let rows = unsafe { out_ptr(rows, "rows")? };
        let cols = unsafe { out_ptr(cols, "cols")? };
        let map = unsafe { out_ptr(map, "map")? };
        rows.set(d.grid_rows);
        cols.set(d.grid_cols);
        map.set(d.map.as_ptr());
        Ok(())
    })
}

/// Fills `*view` with the detection's camera and (borrowed) candidates, for
/// `stair_locate`; valid until the detection is freed.
///
/// # Safety
/// `detection` must be NULL or a live detection; `view` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn stair_detection_view(
    detection: *const StairDetection,
    view: *mut StairView,
) -> StairStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let d = unsafe { read_ref(detection, "detection")? };
        let view = unsafe { out_ptr(view, "view")? };
        view.set(StairView {
            camera: d.camera,
            candidates: if d.candidates.is_empty() {
                std::ptr::null()
            } else {
                d.candidates.as_ptr()
            },
            num_candidates: d.candidates.len(),
        });
        Ok(())
    })
}

/// Frees a detection. NULL is ignored.
///
/// # Safety
/// `detection` must be NULL or a pointer from `stair_detect` not yet freed.
#[no_mangle]
pub unsafe extern "C" fn stair_detection_free(detection: *mut StairDetection) {
    if !detection.is_null() {
        // SAFETY: per the contract, it came from Box::into_raw.
        let d = unsafe { Box::from_raw(detection) };
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| drop(d)));
    }
}

/// The stack's default locator parameters (1 cm cells over 1 m x 1 m x
/// 0.6 m in front of the base, sigma 3 px, threshold 0.1, 5 hypotheses).
///
/// # Safety
/// `config` must be NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn stair_locator_config_default(
    config: *mut StairLocatorConfig,
) -> StairStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let config = unsafe { out_ptr(config, "config")? };
        let d = locate::LocatorConfig::default();
        config.set(StairLocatorConfig {
            grid_min: d.grid.min,
            grid_max: d.grid.max,
            cell: d.grid.cell,
            sigma_px: d.sigma_px,
            threshold: d.threshold,
            table_z: d.table_z.unwrap_or(f64::NAN),
            top_k: d.top_k as u32,
            nms_distance: d.nms_distance,
            min_triangulation_angle_deg: d.min_triangulation_angle_deg,
            background: checks::DEFAULT_BACKGROUND,
        });
        Ok(())
    })
}

/// Creates a locator for `config` (checked: grid bounds and cell, positive
/// sigma, threshold in [0, 1), ...) in `*out`; free with `stair_locator_free`.
///
/// # Safety
/// `config` must be NULL or readable; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn stair_locator_new(
    config: *const StairLocatorConfig,
    out: *mut *mut StairLocator,
) -> StairStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let out = unsafe { out_handle(out, "out")? };
        let c = unsafe { read_ref(config, "config")? };
        let (cfg, background) = checks::locator_config(c)?;
        // Grid errors are about the caller's config, not a failed location.
        let locator =
            locate::Locator::new(cfg).map_err(|e| FfiError::Invalid(format!("config: {e}")))?;
        out.set(Box::into_raw(Box::new(StairLocator {
            inner: Mutex::new(locator),
            background,
        })));
        Ok(())
    })
}

/// Frees a locator. NULL is ignored.
///
/// # Safety
/// `locator` must be NULL or a pointer from `stair_locator_new` not yet freed.
#[no_mangle]
pub unsafe extern "C" fn stair_locator_free(locator: *mut StairLocator) {
    if !locator.is_null() {
        // SAFETY: per the contract, it came from Box::into_raw.
        let l = unsafe { Box::from_raw(locator) };
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| drop(l)));
    }
}

/// The 3-D grasp points of Eq. 9 from `num_views` views by the counting
/// algorithm, best first, into the caller's `hypotheses` buffer of
/// `capacity` entries; `*count` receives how many there are. With
/// `hypotheses` NULL and `capacity` 0 this only stores the count (a size
/// query); a buffer that is too small gets `STAIR_STATUS_BUFFER_TOO_SMALL`
/// with `*count` set. A buffer of the config's `top_k` always suffices.
///
/// # Safety
/// `locator` must be NULL or live; `views` NULL or readable for `num_views`
/// views whose candidate pointers are readable for their counts;
/// `hypotheses` NULL or writable for `capacity` entries; `count` NULL or
/// writable.
#[no_mangle]
pub unsafe extern "C" fn stair_locate(
    locator: *const StairLocator,
    views: *const StairView,
    num_views: usize,
    hypotheses: *mut StairHypothesis,
    capacity: usize,
    count: *mut usize,
) -> StairStatus {
    guard(|| {
        // SAFETY: forwarded from this function's contract.
        let count = unsafe { out_ptr(count, "count")? };
        let locator = unsafe { read_ref(locator, "locator")? };
        let views = unsafe { slice_from_c(views, num_views, "views", "num_views")? };
        if hypotheses.is_null() && capacity > 0 {
            return Err(FfiError::NullPointer(format!(
                "hypotheses is NULL but capacity is {capacity}; pass NULL with capacity 0 for a size query"
            )));
        }
        let mut rust_views = Vec::with_capacity(views.len());
        for (i, v) in views.iter().enumerate() {
            let name = format!("views[{i}]");
            let camera = camera_from_c(&v.camera, &format!("{name}.camera"))?;
            // SAFETY: per the contract, `candidates` is readable for `num_candidates`.
            let candidates = unsafe {
                slice_from_c(
                    v.candidates,
                    v.num_candidates,
                    &format!("{name}.candidates"),
                    &format!("{name}.num_candidates"),
                )?
            };
            rust_views.push(locate::View {
                name,
                camera,
                candidates: candidates
                    .iter()
                    .map(|c| locate::Candidate {
                        u: c.u,
                        v: c.v,
                        probability: c.probability,
                        wrist_angle: c.wrist_angle,
                        depth: None,
                    })
                    .collect(),
                background: locator.background,
            });
        }
        let found = locator
            .inner
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .locate(&rust_views, None)?;
        let n = found.hypotheses.len();
        count.set(n);
        if hypotheses.is_null() {
            return Ok(());
        }
        if capacity < n {
            return Err(FfiError::BufferTooSmall(format!(
                "hypotheses has room for {capacity}, {n} needed (stored in *count)"
            )));
        }
        // SAFETY: non-null and writable for `capacity` >= n entries per the contract.
        let out = unsafe { std::slice::from_raw_parts_mut(hypotheses, n) };
        for (o, h) in out.iter_mut().zip(&found.hypotheses) {
            *o = StairHypothesis {
                position: [h.position.x, h.position.y, h.position.z],
                log_likelihood: h.log_likelihood,
                wrist_angle: h.wrist_angle,
                num_views: h.num_views as u32,
            };
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CString;

    fn model() -> *mut StairModel {
        let path = CString::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/models/default.json"
        ))
        .unwrap();
        let mut m = std::ptr::null_mut();
        // SAFETY: valid string and out pointer.
        assert_eq!(
            unsafe { stair_model_load(path.as_ptr(), &mut m) },
            StairStatus::Ok
        );
        m
    }

    /// An 80x60 test picture in `format` (bytes per pixel `bpp`) with `pad`
    /// bytes after every row.
    fn picture(format: StairPixelFormat, bpp: usize, pad: usize) -> (Vec<u8>, usize) {
        let (w, h) = (80usize, 60usize);
        let stride = w * bpp + pad;
        let mut out = vec![0xEEu8; stride * h];
        for y in 0..h {
            for x in 0..w {
                let (r, g, b) = ((x * 3) as u8, (y * 4) as u8, ((x * y) % 251) as u8);
                let px: Vec<u8> = match format {
                    StairPixelFormat::Rgb8 => vec![r, g, b],
                    StairPixelFormat::Bgr8 => vec![b, g, r],
                    StairPixelFormat::Rgba8 => vec![r, g, b, 7],
                    StairPixelFormat::Bgra8 => vec![b, g, r, 7],
                    StairPixelFormat::Gray8 => vec![g],
                };
                out[y * stride + x * bpp..][..bpp].copy_from_slice(&px);
            }
        }
        (out, stride)
    }

    fn camera() -> StairCamera {
        StairCamera {
            fx: 100.0,
            fy: 100.0,
            cx: 39.5,
            cy: 29.5,
            width: 80,
            height: 60,
            position: [0.0, 0.0, 1.0],
            orientation: [0.0, 1.0, 0.0, 0.0],
        }
    }

    fn detect(
        model: *const StairModel,
        data: &[u8],
        stride: usize,
        format: u32,
    ) -> Vec<StairCandidate> {
        let img = StairImage {
            data: data.as_ptr(),
            len: data.len(),
            width: 80,
            height: 60,
            stride,
            pixel_format: format,
        };
        let mut d = std::ptr::null_mut();
        let cam = camera();
        // SAFETY: all pointers are valid for the call.
        let s = unsafe { stair_detect(model, &img, &cam, 0.0, std::ptr::null(), &mut d) };
        assert_eq!(s, StairStatus::Ok);
        let (mut c, mut n) = (std::ptr::null(), 0);
        // SAFETY: `d` is a live detection.
        assert_eq!(
            unsafe { stair_detection_candidates(d, &mut c, &mut n) },
            StairStatus::Ok
        );
        // SAFETY: the library lends `n` candidates at `c` until the free below.
        let out = unsafe { std::slice::from_raw_parts(c, n) }.to_vec();
        // SAFETY: freed once.
        unsafe { stair_detection_free(d) };
        out
    }

    #[test]
    fn every_colour_layout_and_padding_gives_the_same_candidates() {
        let m = model();
        let (rgb, stride) = picture(StairPixelFormat::Rgb8, 3, 0);
        let want = detect(m, &rgb, stride, StairPixelFormat::Rgb8 as u32);
        assert!(!want.is_empty());
        for (f, bpp) in [
            (StairPixelFormat::Bgr8, 3),
            (StairPixelFormat::Rgba8, 4),
            (StairPixelFormat::Bgra8, 4),
        ] {
            let (data, stride) = picture(f, bpp, 5);
            assert_eq!(detect(m, &data, stride, f as u32), want, "{f:?}");
        }
        // SAFETY: loaded above, freed once.
        unsafe { stair_model_free(m) };
    }

    #[test]
    fn one_model_is_shared_by_threads() {
        let m = model() as usize;
        let (rgb, stride) = picture(StairPixelFormat::Gray8, 1, 3);
        let want = detect(m as *const _, &rgb, stride, 0);
        let results: Vec<Vec<StairCandidate>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..3)
                .map(|_| s.spawn(|| detect(m as *const _, &rgb, stride, 0)))
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert!(results.iter().all(|r| *r == want));
        // SAFETY: loaded above, freed once, after the threads ended.
        unsafe { stair_model_free(m as *mut _) };
    }

    #[test]
    fn misaligned_and_oversized_arguments_are_refused() {
        let m = model();
        let cam = camera();
        let bytes = vec![0u8; std::mem::size_of::<StairImage>() + 8];
        let misaligned = bytes[1..].as_ptr() as *const StairImage;
        let mut d = std::ptr::null_mut();
        // SAFETY: the misaligned pointer is refused before it is read.
        let s = unsafe { stair_detect(m, misaligned, &cam, 0.1, std::ptr::null(), &mut d) };
        assert_eq!(s, StairStatus::InvalidArgument);
        // SAFETY: the library's thread-local message.
        let msg = unsafe { CStr::from_ptr(stair_last_error()) }
            .to_string_lossy()
            .into_owned();
        assert!(
            msg.contains("image") && msg.contains("not aligned"),
            "{msg}"
        );

        let mut cfg = std::mem::MaybeUninit::<StairLocatorConfig>::uninit();
        // SAFETY: writable config.
        unsafe { stair_locator_config_default(cfg.as_mut_ptr()) };
        // SAFETY: initialised by the call above.
        let cfg = unsafe { cfg.assume_init() };
        let mut l = std::ptr::null_mut();
        // SAFETY: valid pointers.
        assert_eq!(unsafe { stair_locator_new(&cfg, &mut l) }, StairStatus::Ok);
        let view = StairView {
            camera: cam,
            candidates: std::ptr::NonNull::<StairCandidate>::dangling().as_ptr(),
            num_candidates: usize::MAX / 2,
        };
        let mut n = 0;
        // SAFETY: the oversized count is refused before the array is read.
        let s = unsafe { stair_locate(l, &view, 1, std::ptr::null_mut(), 0, &mut n) };
        assert_eq!(s, StairStatus::InvalidArgument);
        // SAFETY: as above.
        let msg = unsafe { CStr::from_ptr(stair_last_error()) }
            .to_string_lossy()
            .into_owned();
        assert!(msg.contains("views[0].num_candidates"), "{msg}");
        // SAFETY: freed once each.
        unsafe {
            stair_locator_free(l);
            stair_model_free(m);
        }
    }
}
