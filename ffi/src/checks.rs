//! Argument checks and conversions from the C types. Every message names
//! the argument (as the header spells it) and says what was expected.

use crate::error::FfiError;
use crate::{StairCamera, StairImage, StairLocatorConfig, StairPixelFormat};
use std::ffi::{c_char, CStr};

/// The per-view background probability `stair eval-locate` uses.
pub(crate) const DEFAULT_BACKGROUND: f64 = 0.02;

fn check_ptr<T>(p: *const T, name: &str) -> Result<(), FfiError> {
    if p.is_null() {
        return Err(FfiError::NullPointer(format!("{name} is NULL")));
    }
    if !p.is_aligned() {
        return Err(FfiError::Invalid(format!(
            "{name} ({p:p}) is not aligned to {} bytes",
            std::mem::align_of::<T>()
        )));
    }
    Ok(())
}

/// A checked output location; written only through [`Out::set`] because it
/// may point at uninitialised memory.
pub struct Out<T>(*mut T);

impl<T> Out<T> {
    pub fn set(&self, value: T) {
        // SAFETY: non-null and aligned (checked in `out_ptr`), writable per
        // the caller's contract.
        unsafe { self.0.write(value) }
    }
}

/// # Safety
/// `p` must be NULL or valid for writes of one `T`.
pub unsafe fn out_ptr<T>(p: *mut T, name: &str) -> Result<Out<T>, FfiError> {
    check_ptr(p as *const T, name)?;
    Ok(Out(p))
}

/// An output handle (`T **out`), set to NULL at once so that the caller
/// never sees a stale pointer after a failure.
///
/// # Safety
/// `p` must be NULL or valid for writes of one pointer.
pub unsafe fn out_handle<T>(p: *mut *mut T, name: &str) -> Result<Out<*mut T>, FfiError> {
    // SAFETY: forwarded.
    let out = unsafe { out_ptr(p, name)? };
    out.set(std::ptr::null_mut());
    Ok(out)
}

/// # Safety
/// `p` must be NULL or valid for reads of one `T` for `'a`.
pub unsafe fn read_ref<'a, T>(p: *const T, name: &str) -> Result<&'a T, FfiError> {
    check_ptr(p, name)?;
    // SAFETY: non-null and aligned; readable per the caller's contract.
    Ok(unsafe { &*p })
}

/// `len` elements at `p`; NULL is fine only when `len` is 0.
///
/// # Safety
/// `p` must be NULL or valid for reads of `len` elements for `'a`.
pub unsafe fn slice_from_c<'a, T>(
    p: *const T,
    len: usize,
    name: &str,
    len_name: &str,
) -> Result<&'a [T], FfiError> {
    if len == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(FfiError::NullPointer(format!(
            "{name} is NULL but {len_name} is {len}"
        )));
    }
    check_ptr(p, name)?;
    if len
        .checked_mul(std::mem::size_of::<T>().max(1))
        .is_none_or(|b| b > isize::MAX as usize)
    {
        return Err(FfiError::Invalid(format!(
            "{len_name} is {len}, too large for an array of {name}"
        )));
    }
    // SAFETY: non-null, aligned, size in range; readable per the contract.
    Ok(unsafe { std::slice::from_raw_parts(p, len) })
}

/// The bytes of a NUL-terminated string (without the NUL).
///
/// # Safety
/// `p` must be NULL or point at a NUL-terminated string alive for `'a`.
pub unsafe fn c_str<'a>(
    p: *const c_char,
    name: &str,
    expected: &str,
) -> Result<&'a [u8], FfiError> {
    if p.is_null() {
        let hint = if expected.is_empty() {
            String::new()
        } else {
            format!(", expected {expected}")
        };
        return Err(FfiError::NullPointer(format!("{name} is NULL{hint}")));
    }
    // SAFETY: non-null and NUL-terminated per the contract.
    Ok(unsafe { CStr::from_ptr(p) }.to_bytes())
}

/// Checks a C camera field by field (so the message names the field) and
/// builds the stack's camera through the same path as the wire's
/// `camera_model_t`, so both give identical rays.
pub fn camera_from_c(c: &StairCamera, name: &str) -> Result<camera::PinholeCamera, FfiError> {
    let fields = [
        ("fx", c.fx),
        ("fy", c.fy),
        ("cx", c.cx),
        ("cy", c.cy),
        ("position[0]", c.position[0]),
        ("position[1]", c.position[1]),
        ("position[2]", c.position[2]),
        ("orientation[0]", c.orientation[0]),
        ("orientation[1]", c.orientation[1]),
        ("orientation[2]", c.orientation[2]),
        ("orientation[3]", c.orientation[3]),
    ];
    for (field, value) in fields {
        if !value.is_finite() {
            return Err(FfiError::Invalid(format!(
                "{name}.{field} is {value}, expected a finite number"
            )));
        }
    }
    let model = lcmtypes::stair::camera_model_t {
        fx: c.fx,
        fy: c.fy,
        cx: c.cx,
        cy: c.cy,
        pose: lcmtypes::stair::pose_t {
            position: c.position,
            orientation: c.orientation,
        },
    };
    let size = |x: u32| i32::try_from(x).unwrap_or(0);
    camera::PinholeCamera::from_lcm(&model, size(c.width), size(c.height))
        .map_err(|e| FfiError::Invalid(format!("{name}: {e}")))
}

pub fn pixel_format(value: u32, name: &str) -> Result<(StairPixelFormat, usize), FfiError> {
    use StairPixelFormat::*;
    Ok(match value {
        0 => (Gray8, 1),
        1 => (Rgb8, 3),
        2 => (Bgr8, 3),
        3 => (Rgba8, 4),
        4 => (Bgra8, 4),
        _ => {
            return Err(FfiError::Invalid(format!(
                "{name}.pixel_format is {value}, expected one of STAIR_PIXEL_FORMAT_GRAY8 (0), \
                 _RGB8 (1), _BGR8 (2), _RGBA8 (3), _BGRA8 (4)"
            )))
        }
    })
}

/// Copies a strided buffer of any supported format into an RGB image, after
/// checking its size, stride and length.
///
/// # Safety
/// `img.data` must be NULL or readable for `img.len` bytes.
pub unsafe fn image_to_rgb(img: &StairImage, name: &str) -> Result<image::RgbImage, FfiError> {
    let (format, bpp) = pixel_format(img.pixel_format, name)?;
    if img.width == 0 || img.height == 0 {
        return Err(FfiError::Invalid(format!(
            "{name} is {}x{}, expected a width and height of at least 1",
            img.width, img.height
        )));
    }
    let row = (img.width as usize)
        .checked_mul(bpp)
        .ok_or_else(|| FfiError::Invalid(format!("{name}.width {} is too large", img.width)))?;
    if img.stride < row {
        return Err(FfiError::Invalid(format!(
            "{name}.stride is {} bytes, expected at least width * bytes per pixel = {} * {bpp} = {row}",
            img.stride, img.width
        )));
    }
    let needed = img
        .stride
        .checked_mul(img.height as usize - 1)
        .and_then(|b| b.checked_add(row))
        .ok_or_else(|| FfiError::Invalid(format!("{name}: stride * height overflows")))?;
    // SAFETY: forwarded; length checked below before any read.
    let data = unsafe {
        slice_from_c(
            img.data,
            img.len,
            &format!("{name}.data"),
            &format!("{name}.len"),
        )?
    };
    if img.data.is_null() {
        return Err(FfiError::NullPointer(format!("{name}.data is NULL")));
    }
    if data.len() < needed {
        return Err(FfiError::BufferTooSmall(format!(
            "{name}.len is {} bytes, expected at least stride * (height - 1) + width * {bpp} = {needed}",
            data.len()
        )));
    }
    let (w, h) = (img.width as usize, img.height as usize);
    let mut rgb = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        let r = &data[y * img.stride..y * img.stride + row];
        match format {
            StairPixelFormat::Rgb8 => rgb.extend_from_slice(r),
            StairPixelFormat::Gray8 => r.iter().for_each(|&g| rgb.extend_from_slice(&[g, g, g])),
            StairPixelFormat::Bgr8 => r
                .chunks_exact(3)
                .for_each(|p| rgb.extend_from_slice(&[p[2], p[1], p[0]])),
            StairPixelFormat::Rgba8 => r
                .chunks_exact(4)
                .for_each(|p| rgb.extend_from_slice(&p[..3])),
            StairPixelFormat::Bgra8 => r
                .chunks_exact(4)
                .for_each(|p| rgb.extend_from_slice(&[p[2], p[1], p[0]])),
        }
    }
    image::RgbImage::from_raw(img.width, img.height, rgb)
        .ok_or_else(|| FfiError::Internal("RGB buffer size mismatch".into()))
}

/// The locator's config and the views' background probability, checked.
pub fn locator_config(c: &StairLocatorConfig) -> Result<(locate::LocatorConfig, f64), FfiError> {
    let bad = |s: String| Err(FfiError::Invalid(s));
    for (i, (lo, hi)) in c.grid_min.iter().zip(&c.grid_max).enumerate() {
        if !(lo.is_finite() && hi.is_finite()) {
            return bad(format!(
                "config.grid_min[{i}] / grid_max[{i}] are {lo} / {hi}, expected finite metres"
            ));
        }
    }
    if c.table_z.is_infinite() {
        return bad(format!(
            "config.table_z is {}, expected a height in metres or NaN for none",
            c.table_z
        ));
    }
    if !(c.background > 0.0 && c.background < 1.0) {
        return bad(format!(
            "config.background is {}, expected a probability in (0, 1)",
            c.background
        ));
    }
    let cfg = locate::LocatorConfig {
        grid: locate::GridSpec {
            min: c.grid_min,
            max: c.grid_max,
            cell: c.cell,
        },
        sigma_px: c.sigma_px,
        threshold: c.threshold,
        table_z: (!c.table_z.is_nan()).then_some(c.table_z),
        top_k: c.top_k as usize,
        nms_distance: c.nms_distance,
        min_triangulation_angle_deg: c.min_triangulation_angle_deg,
        ..Default::default()
    };
    // The locator's own validation words its messages by field name already.
    cfg.validate()
        .map_err(|e| FfiError::Invalid(format!("config: {e}")))?;
    Ok((cfg, c.background))
}
