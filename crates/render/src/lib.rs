//! Ray tracer for the synthetic training images (paper Sec. 3.2) and the
//! simulator's cameras, built on parry3d ray casting.
//!
//! * Scenes ([`Scene`]) hold objects made of parts (parry `TriMesh`,
//!   `Cuboid`, `Cylinder`, `Ball`) with [`Material`]s (textured diffuse,
//!   Blinn-Phong highlight, mirror reflection, Fresnel refraction), a table
//!   top, point and rectangle lights, ambient light and a background.
//! * Cameras are the stack's one model, [`camera::PinholeCamera`]: pixel
//!   (u, v) is rendered along `camera.ray(u, v)`.
//! * Output ([`Rendered`]): sRGB [`image::RgbImage`], exact [`DepthImage`]
//!   (camera-frame z in metres, NaN for no hit) and [`IdImage`] (object ids,
//!   0 = nothing hit).
//! * Rows render in parallel with rayon; each pixel's anti-aliasing jitter
//!   is seeded from (seed, x, y) and the area lights' sample pattern from
//!   the seed alone, so images are byte-identical for a seed whatever the
//!   thread count.
//!
//! Shadow rays through transparent parts are not refracted: each
//! transparent part crossed multiplies the light by its transparency and by
//! the absorption of a nominal 5 mm of its medium (lighter, tinted shadows;
//! no caustics).

mod colour;
pub mod convert;
mod material;
mod mesh;
mod output;
mod scene;
mod texture;
mod trace;

pub use colour::Rgb;
pub use material::{Mapping, Material};
pub use mesh::{Mesh, MeshError};
pub use output::{DepthImage, IdImage, RenderStats, Rendered};
pub use scene::{Background, Geometry, Light, Part, Scene, SceneObject, Table};
pub use texture::{Texture, TextureImage};
pub use trace::{PreparedScene, SurfaceHit, MAX_IMAGE_SIDE};

/// The id of pixels where the camera ray hits nothing.
pub const BACKGROUND_ID: u32 = 0;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    #[error("invalid scene: {0}")]
    InvalidScene(String),
    #[error("invalid render options: {0}")]
    InvalidOptions(String),
    #[error("image {width}x{height} is too large, expected at most {max} pixels per side")]
    ImageTooLarge { width: u32, height: u32, max: u32 },
    #[error("object id {id} does not fit a 16-bit id image, expected ids <= 65535")]
    IdTooLarge { id: u32 },
    #[error("could not write {path}: {message}")]
    Write {
        path: std::path::PathBuf,
        message: String,
    },
}

/// How to render. The defaults are the training-set settings: one ray per
/// pixel, 4x4 samples per area light, five bounces. Every pixel samples an
/// area light at the same points, so a soft shadow is smooth steps, not
/// speckle: the texture filters of Sec. 3.3 read speckle as texture, and a
/// model trained on it fires on any penumbra (such as the arm's own shadow
/// in the simulator's views). More samples make the steps finer.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Seeds the random numbers: the antialiasing jitter of each pixel and
    /// the area lights' sample pattern.
    pub seed: u64,
    /// n: each pixel averages n x n jittered camera rays (1 = the pixel
    /// centre only).
    pub antialias: u32,
    /// n: each rectangle light is sampled on an n x n jittered grid (the
    /// same grid at every pixel).
    pub area_light_samples: u32,
    /// Bound on reflection/refraction recursion (0 = direct light only).
    pub max_depth: u32,
    /// Linear scale applied before sRGB encoding.
    pub exposure: f32,
    /// Whether to cast shadow rays.
    pub shadows: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            antialias: 1,
            area_light_samples: 4,
            max_depth: 5,
            exposure: 1.0,
            shadows: true,
        }
    }
}

impl RenderOptions {
    fn validate(&self) -> Result<(), RenderError> {
        let bad = |s: String| Err(RenderError::InvalidOptions(s));
        if !(1..=16).contains(&self.antialias) {
            return bad(format!(
                "antialias is {}, expected 1..=16 (rays per pixel side)",
                self.antialias
            ));
        }
        if !(1..=16).contains(&self.area_light_samples) {
            return bad(format!(
                "area_light_samples is {}, expected 1..=16 (samples per light side)",
                self.area_light_samples
            ));
        }
        if self.max_depth > 32 {
            return bad(format!(
                "max_depth is {}, expected at most 32",
                self.max_depth
            ));
        }
        if !(self.exposure.is_finite() && self.exposure >= 0.0) {
            return bad(format!(
                "exposure is {}, expected a finite value >= 0",
                self.exposure
            ));
        }
        Ok(())
    }
}

/// Renders `scene` as seen by `camera`.
pub fn render(
    scene: &Scene,
    camera: &camera::PinholeCamera,
    options: &RenderOptions,
) -> Result<Rendered, RenderError> {
    PreparedScene::new(scene)?.render(camera, options)
}
