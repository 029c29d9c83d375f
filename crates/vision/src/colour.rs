//! Input buffers and the BT.601 colour conversion (Sec. 3.3: "We transform
//! the image into YCbCr color space").
//!
//! The conversion is MATLAB's `rgb2ycbcr` for 8-bit input (ITU-R BT.601,
//! studio swing: Y in 16..235, Cb and Cr in 16..240, both in 8-bit units),
//! which is what the authors' feature code called. We keep the result
//! unrounded in `f32`; rounding it to the nearest integer gives MATLAB's
//! `uint8` output exactly (tested), so the only difference is that we do not
//! quantise.

use crate::error::VisionError;

/// A borrowed 8-bit image, row-major, top row first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageRef<'a> {
    /// Interleaved R, G, B: `data.len() == width * height * 3`.
    Rgb8 {
        width: u32,
        height: u32,
        data: &'a [u8],
    },
    /// One grey level per pixel: `data.len() == width * height`. Converted as
    /// R = G = B = grey, so Cb = Cr = 128 everywhere (Sec. 6.3 ran on
    /// grayscale images).
    Gray8 {
        width: u32,
        height: u32,
        data: &'a [u8],
    },
}

impl<'a> ImageRef<'a> {
    pub fn rgb8(width: u32, height: u32, data: &'a [u8]) -> Self {
        ImageRef::Rgb8 {
            width,
            height,
            data,
        }
    }

    pub fn gray8(width: u32, height: u32, data: &'a [u8]) -> Self {
        ImageRef::Gray8 {
            width,
            height,
            data,
        }
    }

    pub fn width(&self) -> u32 {
        match *self {
            ImageRef::Rgb8 { width, .. } | ImageRef::Gray8 { width, .. } => width,
        }
    }

    pub fn height(&self) -> u32 {
        match *self {
            ImageRef::Rgb8 { height, .. } | ImageRef::Gray8 { height, .. } => height,
        }
    }

    /// Checks the size is non-zero and the buffer length matches it.
    pub fn validate(&self) -> Result<(), VisionError> {
        let (width, height, len, channels) = match *self {
            ImageRef::Rgb8 {
                width,
                height,
                data,
            } => (width, height, data.len(), 3),
            ImageRef::Gray8 {
                width,
                height,
                data,
            } => (width, height, data.len(), 1),
        };
        check_buffer("image", width, height, channels, len)
    }
}

impl<'a> From<&'a image::RgbImage> for ImageRef<'a> {
    fn from(img: &'a image::RgbImage) -> Self {
        ImageRef::rgb8(img.width(), img.height(), img.as_raw())
    }
}

impl<'a> From<&'a image::GrayImage> for ImageRef<'a> {
    fn from(img: &'a image::GrayImage) -> Self {
        ImageRef::gray8(img.width(), img.height(), img.as_raw())
    }
}

/// A borrowed depth image registered to the colour image: metres along the
/// optical axis, row-major. A sample is *missing* unless it is finite and
/// > 0 (stereo leaves NaN where it finds no match, Fig. 6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthRef<'a> {
    pub width: u32,
    pub height: u32,
    pub data: &'a [f32],
}

impl<'a> DepthRef<'a> {
    pub fn new(width: u32, height: u32, data: &'a [f32]) -> Self {
        Self {
            width,
            height,
            data,
        }
    }

    /// Whether a depth sample counts as a measurement.
    pub fn is_valid(z: f32) -> bool {
        z.is_finite() && z > 0.0
    }

    /// Checks the size against the colour image's, the buffer length, and
    /// that at least one sample is valid.
    pub fn validate(&self, width: u32, height: u32) -> Result<(), VisionError> {
        if (self.width, self.height) != (width, height) {
            return Err(VisionError::DepthSize {
                depth_width: self.width,
                depth_height: self.height,
                width,
                height,
            });
        }
        check_buffer("depth image", self.width, self.height, 1, self.data.len())?;
        if !self.data.iter().any(|&z| Self::is_valid(z)) {
            return Err(VisionError::NoValidDepth { width, height });
        }
        Ok(())
    }
}

fn check_buffer(
    what: &'static str,
    width: u32,
    height: u32,
    channels: u32,
    len: usize,
) -> Result<(), VisionError> {
    if width == 0 || height == 0 {
        return Err(VisionError::ZeroSize {
            what,
            width,
            height,
        });
    }
    let expected = (width as u64) * (height as u64) * (channels as u64);
    if expected != len as u64 {
        return Err(VisionError::BufferLength {
            what,
            len,
            expected: usize::try_from(expected).unwrap_or(usize::MAX),
            width,
            height,
            channels,
        });
    }
    Ok(())
}

/// BT.601 coefficients on R, G, B in [0, 1] (MATLAB `rgb2ycbcr`); Y adds
/// them, Cb is `-r -g +b`, Cr is `+r -g -b`.
const Y_COEF: [f32; 3] = [65.481, 128.553, 24.966];
const CB_COEF: [f32; 3] = [37.797, 74.203, 112.0];
const CR_COEF: [f32; 3] = [112.0, 93.786, 18.214];

/// BT.601 studio-swing YCbCr of one 8-bit RGB pixel, as MATLAB's
/// `rgb2ycbcr` computes it before rounding: `[Y, Cb, Cr]` in 8-bit units.
pub fn rgb_to_ycbcr(r: u8, g: u8, b: u8) -> [f32; 3] {
    let (r, g, b) = (r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0);
    [
        16.0 + Y_COEF[0] * r + Y_COEF[1] * g + Y_COEF[2] * b,
        128.0 - CB_COEF[0] * r - CB_COEF[1] * g + CB_COEF[2] * b,
        128.0 + CR_COEF[0] * r - CR_COEF[1] * g - CR_COEF[2] * b,
    ]
}

/// Every product `coef * v / 255` of [`rgb_to_ycbcr`] for the 256 levels,
/// so converting a pixel is nine lookups and six additions in the same
/// order: bitwise the same result, without three divisions per pixel.
struct Tables([[f32; 256]; 9]);

impl Tables {
    fn new() -> Self {
        let mut t = [[0.0; 256]; 9];
        for (k, coef) in Y_COEF.iter().chain(&CB_COEF).chain(&CR_COEF).enumerate() {
            for (v, e) in t[k].iter_mut().enumerate() {
                *e = coef * (v as f32 / 255.0);
            }
        }
        Self(t)
    }

    fn convert(&self, r: u8, g: u8, b: u8) -> [f32; 3] {
        let t = &self.0;
        let (r, g, b) = (r as usize, g as usize, b as usize);
        [
            16.0 + t[0][r] + t[1][g] + t[2][b],
            128.0 - t[3][r] - t[4][g] + t[5][b],
            128.0 + t[6][r] - t[7][g] - t[8][b],
        ]
    }
}

/// The three planes of a converted image, row-major `width * height` each.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct YCbCrPlanes {
    pub width: usize,
    pub height: usize,
    pub y: Vec<f32>,
    pub cb: Vec<f32>,
    pub cr: Vec<f32>,
}

impl YCbCrPlanes {
    /// Converts a validated image.
    pub fn from_image(image: ImageRef<'_>) -> Result<Self, VisionError> {
        image.validate()?;
        let mut planes = Self::default();
        planes.convert(image);
        Ok(planes)
    }

    fn convert(&mut self, image: ImageRef<'_>) {
        self.width = image.width() as usize;
        self.height = image.height() as usize;
        ycbcr_into(image, [&mut self.y, &mut self.cb, &mut self.cr]);
    }
}

/// Converts a validated image into three reusable planes (Y, Cb, Cr).
pub(crate) fn ycbcr_into(image: ImageRef<'_>, planes: [&mut Vec<f32>; 3]) {
    let n = image.width() as usize * image.height() as usize;
    let tables = Tables::new();
    let [yp, cbp, crp] = planes;
    for p in [&mut *yp, &mut *cbp, &mut *crp] {
        p.clear();
        p.resize(n, 0.0);
    }
    let out = yp.iter_mut().zip(cbp.iter_mut()).zip(crp.iter_mut());
    let store = |((y, cb), cr): ((&mut f32, &mut f32), &mut f32), [vy, vcb, vcr]: [f32; 3]| {
        *y = vy;
        *cb = vcb;
        *cr = vcr;
    };
    match image {
        ImageRef::Rgb8 { data, .. } => {
            for (o, px) in out.zip(data.chunks_exact(3)) {
                store(o, tables.convert(px[0], px[1], px[2]));
            }
        }
        // Same arithmetic as the RGB path with R = G = B, so a grey image
        // and its RGB expansion give identical features.
        ImageRef::Gray8 { data, .. } => {
            for (o, &g) in out.zip(data) {
                store(o, tables.convert(g, g, g));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_equal_the_formula_bitwise() {
        let t = Tables::new();
        let mut state = 12345u32;
        for i in 0..70_000u32 {
            // All grey levels, then pseudo-random colours.
            let (r, g, b) = if i < 256 {
                (i as u8, i as u8, i as u8)
            } else {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let [r, g, b, _] = state.to_le_bytes();
                (r, g, b)
            };
            let a = t.convert(r, g, b).map(f32::to_bits);
            assert_eq!(a, rgb_to_ycbcr(r, g, b).map(f32::to_bits), "{r} {g} {b}");
        }
    }
}
