//! What a render produces: the RGB image, the depth image, the object-id
//! image and ray counts; PNG writers for all three.

use std::path::Path;
use std::time::Duration;

use crate::{RenderError, BACKGROUND_ID};

/// Depth along the camera's optical axis (camera-frame z) of the first
/// surface seen through each pixel centre, metres; NaN where the ray hits
/// nothing (the `image_t` FORMAT_DEPTH_F32 convention). Transparent
/// surfaces count: a glass has the depth of its front surface.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    width: u32,
    height: u32,
    data: Vec<f32>,
}

/// The object id of the first surface seen through each pixel centre;
/// [`BACKGROUND_ID`] (0) where the ray hits nothing. The table has its own
/// id (the scene chooses it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IdImage {
    width: u32,
    height: u32,
    data: Vec<u32>,
}

macro_rules! image_common {
    ($t:ty, $px:ty) => {
        impl $t {
            pub(crate) fn from_raw(width: u32, height: u32, data: Vec<$px>) -> Self {
                debug_assert_eq!(data.len(), width as usize * height as usize);
                Self {
                    width,
                    height,
                    data,
                }
            }

            pub fn width(&self) -> u32 {
                self.width
            }

            pub fn height(&self) -> u32 {
                self.height
            }

            /// Row-major pixels, top row first.
            pub fn as_slice(&self) -> &[$px] {
                &self.data
            }

            /// The pixel at column `x`, row `y`, or `None` outside the image.
            pub fn get(&self, x: u32, y: u32) -> Option<$px> {
                (x < self.width && y < self.height)
                    .then(|| self.data[y as usize * self.width as usize + x as usize])
            }
        }
    };
}

image_common!(DepthImage, f32);
image_common!(IdImage, u32);

impl DepthImage {
    /// A depth image of `width` x `height` from row-major metres (NaN or
    /// <= 0 where there is none), e.g. a stereo camera's measurement, so it
    /// can be saved like a render's.
    pub fn from_metres(width: u32, height: u32, data: Vec<f32>) -> Result<Self, RenderError> {
        if data.len() as u64 != u64::from(width) * u64::from(height) {
            return Err(RenderError::InvalidOptions(format!(
                "depth image of {} values, expected {width} x {height}",
                data.len()
            )));
        }
        Ok(Self::from_raw(width, height, data))
    }

    /// Little-endian f32 bytes, row-major: the `image_t` FORMAT_DEPTH_F32 payload.
    pub fn to_le_bytes(&self) -> Vec<u8> {
        self.data.iter().flat_map(|d| d.to_le_bytes()).collect()
    }

    /// 16-bit PNG of depth in millimetres (0 = no depth, saturating at
    /// 65.535 m): lossless to 1 mm and readable by any image tool.
    pub fn save_png_mm(&self, path: &Path) -> Result<(), RenderError> {
        let img =
            image::ImageBuffer::<image::Luma<u16>, _>::from_fn(self.width, self.height, |x, y| {
                let d = self.data[y as usize * self.width as usize + x as usize];
                image::Luma([if d.is_finite() && d > 0.0 {
                    (d * 1000.0).round().clamp(1.0, 65535.0) as u16
                } else {
                    0
                }])
            });
        save(path, |p| img.save(p))
    }

    /// An 8-bit grey picture for people: near is dark, far is light, no
    /// depth is black.
    pub fn visualise(&self) -> image::GrayImage {
        let finite = self.data.iter().copied().filter(|d| d.is_finite());
        let (lo, hi) = finite.fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), d| {
            (lo.min(d), hi.max(d))
        });
        let span = (hi - lo).max(1e-6);
        image::GrayImage::from_fn(self.width, self.height, |x, y| {
            let d = self.data[y as usize * self.width as usize + x as usize];
            image::Luma([if d.is_finite() {
                (40.0 + 215.0 * (d - lo) / span) as u8
            } else {
                0
            }])
        })
    }
}

impl IdImage {
    /// 16-bit PNG of the ids; fails if an id does not fit in 16 bits.
    pub fn save_png16(&self, path: &Path) -> Result<(), RenderError> {
        if let Some(&id) = self.data.iter().find(|&&id| id > u16::MAX as u32) {
            return Err(RenderError::IdTooLarge { id });
        }
        let img =
            image::ImageBuffer::<image::Luma<u16>, _>::from_fn(self.width, self.height, |x, y| {
                image::Luma([self.data[y as usize * self.width as usize + x as usize] as u16])
            });
        save(path, |p| img.save(p))
    }

    /// Number of pixels showing `id`.
    pub fn count(&self, id: u32) -> usize {
        self.data.iter().filter(|&&i| i == id).count()
    }

    /// A false-colour picture: each id its own colour, background black.
    pub fn visualise(&self) -> image::RgbImage {
        image::RgbImage::from_fn(self.width, self.height, |x, y| {
            let id = self.data[y as usize * self.width as usize + x as usize];
            if id == BACKGROUND_ID {
                return image::Rgb([0, 0, 0]);
            }
            let h = id.wrapping_mul(0x9e37_79b9);
            image::Rgb([
                64 + (h >> 24) as u8 % 192,
                64 + (h >> 16) as u8 % 192,
                64 + (h >> 8) as u8 % 192,
            ])
        })
    }
}

fn save(
    path: &Path,
    write: impl FnOnce(&Path) -> image::ImageResult<()>,
) -> Result<(), RenderError> {
    write(path).map_err(|e| RenderError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// Rays cast for one image (for the rays-per-second figure).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RenderStats {
    pub pixels: u64,
    /// Camera rays (one per pixel, or n² with anti-aliasing).
    pub primary_rays: u64,
    /// Reflection and refraction rays.
    pub secondary_rays: u64,
    pub shadow_rays: u64,
    /// Wall-clock time of the render call (not part of equality in spirit:
    /// compare ray counts, not timings).
    pub elapsed: Duration,
}

impl RenderStats {
    pub fn total_rays(&self) -> u64 {
        self.primary_rays + self.secondary_rays + self.shadow_rays
    }
}

impl std::ops::Add for RenderStats {
    type Output = RenderStats;
    fn add(self, o: RenderStats) -> RenderStats {
        RenderStats {
            pixels: self.pixels + o.pixels,
            primary_rays: self.primary_rays + o.primary_rays,
            secondary_rays: self.secondary_rays + o.secondary_rays,
            shadow_rays: self.shadow_rays + o.shadow_rays,
            elapsed: self.elapsed + o.elapsed,
        }
    }
}

/// One rendered view.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub rgb: image::RgbImage,
    pub depth: DepthImage,
    pub ids: IdImage,
    pub stats: RenderStats,
}

impl Rendered {
    /// Writes `STEM.png` (RGB), `STEM.depth.png` (16-bit mm) and
    /// `STEM.ids.png` (16-bit ids) into `dir`.
    pub fn save_pngs(&self, dir: &Path, stem: &str) -> Result<(), RenderError> {
        save(&dir.join(format!("{stem}.png")), |p| self.rgb.save(p))?;
        self.depth
            .save_png_mm(&dir.join(format!("{stem}.depth.png")))?;
        self.ids.save_png16(&dir.join(format!("{stem}.ids.png")))
    }
}
