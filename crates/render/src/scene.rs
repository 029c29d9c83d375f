//! What a scene is made of: objects (one id, several parts with geometry
//! and material), a table, lights, ambient light and a background.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};

use crate::{Material, Mesh, RenderError, Rgb, BACKGROUND_ID};

/// The shape of one part, in the part's own frame.
#[derive(Debug, Clone)]
pub enum Geometry {
    Mesh(Arc<Mesh>),
    /// A box centred on the origin with these half extents along x, y, z.
    Cuboid {
        half_extents: Vector3<f64>,
    },
    /// A cylinder centred on the origin with its axis along z (parry's
    /// cylinders stand along y; the renderer turns them).
    Cylinder {
        half_height: f64,
        radius: f64,
    },
    /// A sphere centred on the origin.
    Ball {
        radius: f64,
    },
}

/// One rigid piece of an object with its own material.
#[derive(Debug, Clone)]
pub struct Part {
    pub geometry: Geometry,
    /// Part frame to object frame.
    pub pose: Isometry3<f64>,
    pub material: Material,
}

impl Part {
    pub fn new(geometry: Geometry, material: Material) -> Self {
        Self {
            geometry,
            pose: Isometry3::identity(),
            material,
        }
    }

    pub fn at(mut self, pose: Isometry3<f64>) -> Self {
        self.pose = pose;
        self
    }
}

/// An object: every pixel showing any of its parts gets its `id` in the
/// object-id image. Id 0 ([`BACKGROUND_ID`]) is reserved for "nothing".
#[derive(Debug, Clone)]
pub struct SceneObject {
    pub id: u32,
    /// Object frame to base frame.
    pub pose: Isometry3<f64>,
    pub parts: Vec<Part>,
}

/// Light sources. Intensities are in arbitrary linear units: a surface
/// facing a point light of intensity I at distance d receives I / d².
#[derive(Debug, Clone, PartialEq)]
pub enum Light {
    Point {
        position: Point3<f64>,
        colour: Rgb,
        intensity: f32,
    },
    /// A rectangle emitting from the side `half_u × half_v` points to, with
    /// total intensity `intensity` (a distant rectangle acts like a point
    /// light of the same intensity). Sampled on a stratified jittered grid,
    /// the same at every pixel: soft shadows without speckle.
    Rect {
        centre: Point3<f64>,
        half_u: Vector3<f64>,
        half_v: Vector3<f64>,
        colour: Rgb,
        intensity: f32,
    },
}

/// A horizontal table top: the rectangle `centre ± half_size` (base frame
/// x, y) at height `height`, seen from above. Texture coordinates on it are
/// base-frame (x, y) in metres relative to `centre` (both for
/// [`crate::Mapping::Uv`] and as the frame of a planar mapping).
#[derive(Debug, Clone)]
pub struct Table {
    pub id: u32,
    pub height: f64,
    pub centre: [f64; 2],
    pub half_size: [f64; 2],
    pub material: Material,
}

/// What rays that leave the scene see: a vertical gradient from `horizon`
/// (looking level) to `zenith` (looking up), and `ground` below the horizon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Background {
    pub zenith: Rgb,
    pub horizon: Rgb,
    pub ground: Rgb,
}

impl Default for Background {
    fn default() -> Self {
        Self {
            zenith: Rgb::new(0.55, 0.6, 0.7),
            horizon: Rgb::new(0.75, 0.75, 0.72),
            ground: Rgb::new(0.25, 0.23, 0.2),
        }
    }
}

/// A complete scene in the robot base frame (z up).
#[derive(Debug, Clone, Default)]
pub struct Scene {
    pub objects: Vec<SceneObject>,
    pub table: Option<Table>,
    pub lights: Vec<Light>,
    pub ambient: Rgb,
    pub background: Background,
}

fn finite_iso(iso: &Isometry3<f64>) -> bool {
    iso.translation.vector.iter().all(|c| c.is_finite())
        && iso.rotation.coords.iter().all(|c| c.is_finite())
}

fn finite_vec(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| c.is_finite())
}

impl Scene {
    /// Checks everything the tracer relies on, naming the offending item.
    pub fn validate(&self) -> Result<(), RenderError> {
        let bad = |what: String| Err(RenderError::InvalidScene(what));
        for (oi, o) in self.objects.iter().enumerate() {
            if o.id == BACKGROUND_ID {
                return bad(format!(
                    "object {oi} has id {BACKGROUND_ID}, which is reserved for the background"
                ));
            }
            if !finite_iso(&o.pose) {
                return bad(format!("object {oi} (id {}) has a non-finite pose", o.id));
            }
            for (pi, p) in o.parts.iter().enumerate() {
                let name = format!("object {oi} (id {}) part {pi}", o.id);
                if !finite_iso(&p.pose) {
                    return bad(format!("{name} has a non-finite pose"));
                }
                p.material
                    .validate()
                    .or_else(|e| bad(format!("{name}: {e}")))?;
                let positive = |x: f64| x.is_finite() && x > 0.0;
                match &p.geometry {
                    Geometry::Mesh(_) => {}
                    Geometry::Cuboid { half_extents } => {
                        if !half_extents.iter().all(|&h| positive(h)) {
                            return bad(format!(
                                "{name}: cuboid half extents {half_extents:?}, expected finite values > 0"
                            ));
                        }
                    }
                    Geometry::Cylinder {
                        half_height,
                        radius,
                    } => {
                        if !(positive(*half_height) && positive(*radius)) {
                            return bad(format!(
                                "{name}: cylinder half height {half_height} radius {radius}, expected finite values > 0"
                            ));
                        }
                    }
                    Geometry::Ball { radius } => {
                        if !positive(*radius) {
                            return bad(format!(
                                "{name}: ball radius {radius}, expected a finite value > 0"
                            ));
                        }
                    }
                }
            }
        }
        if let Some(t) = &self.table {
            if t.id == BACKGROUND_ID {
                return bad(format!(
                    "the table has id {BACKGROUND_ID}, which is reserved for the background"
                ));
            }
            let ok = t.height.is_finite()
                && t.centre.iter().all(|c| c.is_finite())
                && t.half_size.iter().all(|h| h.is_finite() && *h > 0.0);
            if !ok {
                return bad(format!(
                    "table height {} centre {:?} half size {:?}, expected finite values and half sizes > 0",
                    t.height, t.centre, t.half_size
                ));
            }
            t.material
                .validate()
                .or_else(|e| bad(format!("table: {e}")))?;
        }
        for (li, l) in self.lights.iter().enumerate() {
            let (colour, intensity) = match l {
                Light::Point {
                    position,
                    colour,
                    intensity,
                } => {
                    if !finite_vec(&position.coords) {
                        return bad(format!("light {li}: position is not finite"));
                    }
                    (colour, intensity)
                }
                Light::Rect {
                    centre,
                    half_u,
                    half_v,
                    colour,
                    intensity,
                } => {
                    if !(finite_vec(&centre.coords) && finite_vec(half_u) && finite_vec(half_v)) {
                        return bad(format!("light {li}: rectangle is not finite"));
                    }
                    if half_u.cross(half_v).norm() < 1e-12 {
                        return bad(format!(
                            "light {li}: rectangle edges {half_u:?} and {half_v:?} are parallel or zero"
                        ));
                    }
                    (colour, intensity)
                }
            };
            if !(colour.is_finite() && colour.is_nonnegative()) {
                return bad(format!(
                    "light {li}: colour {colour:?}, expected finite values >= 0"
                ));
            }
            if !(intensity.is_finite() && *intensity >= 0.0) {
                return bad(format!(
                    "light {li}: intensity {intensity}, expected a finite value >= 0"
                ));
            }
        }
        for (what, c) in [
            ("ambient", self.ambient),
            ("background zenith", self.background.zenith),
            ("background horizon", self.background.horizon),
            ("background ground", self.background.ground),
        ] {
            if !(c.is_finite() && c.is_nonnegative()) {
                return bad(format!("{what} colour {c:?}, expected finite values >= 0"));
            }
        }
        Ok(())
    }
}
