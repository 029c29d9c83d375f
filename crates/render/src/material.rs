//! Surface materials: textured diffuse colour, Blinn-Phong highlight,
//! mirror reflection and refractive transparency.

use nalgebra::Vector3;

use crate::{Rgb, Texture};

/// How a hit point gets its texture coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Mapping {
    /// The mesh's own per-vertex UVs. Primitives use their natural
    /// parameterisation: cuboid faces map to [0, 1]^2, cylinders use
    /// (angle / 2π, height fraction), balls (longitude / 2π, latitude fraction).
    Uv,
    /// Planar projection in the part's frame: (u, v) = (p · u_axis, p · v_axis)
    /// for the hit point p in metres; the axes' lengths set the scale.
    Planar {
        u_axis: Vector3<f64>,
        v_axis: Vector3<f64>,
    },
}

/// A surface material. The shading of a hit is
/// `(1 - t) (1 - r) · diffuse + specular + (1 - t) r · mirror + t · transmitted`
/// with `t = transparency` and `r = reflectivity`; transparent surfaces
/// split their reflected and transmitted share by Fresnel (Schlick).
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// Diffuse albedo.
    pub texture: Texture,
    pub mapping: Mapping,
    /// Blinn-Phong highlight strength (0 = matte).
    pub specular: f32,
    /// Blinn-Phong exponent (larger = smaller, sharper highlight).
    pub shininess: f32,
    /// Fraction of light mirrored, in [0, 1].
    pub reflectivity: f32,
    /// Fraction of light transmitted (refracted), in [0, 1].
    pub transparency: f32,
    /// Index of refraction (glass ≈ 1.5, acrylic ≈ 1.49, water 1.33).
    pub ior: f32,
    /// Beer-Lambert absorption of the medium inside a transparent part, per
    /// metre of path, per channel: light travelling d metres inside keeps
    /// `exp(-absorption · d)`. Zero means clear.
    pub absorption: Rgb,
}

impl Material {
    /// A matte surface of one colour.
    pub fn matte(colour: Rgb) -> Self {
        Self {
            texture: Texture::Solid(colour),
            mapping: Mapping::Uv,
            specular: 0.0,
            shininess: 1.0,
            reflectivity: 0.0,
            transparency: 0.0,
            ior: 1.5,
            absorption: Rgb::BLACK,
        }
    }

    /// A glossy (plastic, ceramic, paint) surface.
    pub fn glossy(colour: Rgb, specular: f32, shininess: f32, reflectivity: f32) -> Self {
        Self {
            specular,
            shininess,
            reflectivity,
            ..Self::matte(colour)
        }
    }

    /// Polished metal: mostly mirror, tinted by `colour`.
    pub fn metal(colour: Rgb, reflectivity: f32) -> Self {
        Self {
            specular: 0.8,
            shininess: 120.0,
            reflectivity,
            ..Self::matte(colour)
        }
    }

    /// Clear or tinted glass-like material.
    pub fn glass(transparency: f32, ior: f32, absorption: Rgb) -> Self {
        Self {
            texture: Texture::Solid(Rgb::grey(0.9)),
            mapping: Mapping::Uv,
            specular: 1.0,
            shininess: 250.0,
            reflectivity: 0.0,
            transparency,
            ior,
            absorption,
        }
    }

    pub fn with_texture(mut self, texture: Texture, mapping: Mapping) -> Self {
        self.texture = texture;
        self.mapping = mapping;
        self
    }

    pub fn is_transparent(&self) -> bool {
        self.transparency > 0.0
    }

    /// Light kept by a shadow ray crossing this part: shadows through glass
    /// are lighter, not black (no caustics: the ray goes straight on).
    pub(crate) fn shadow_transmission(&self) -> Rgb {
        if self.transparency <= 0.0 {
            return Rgb::BLACK;
        }
        // A nominal 5 mm of medium per crossing keeps tinted glass tinted.
        let absorb = self.absorption.map(|a| (-a * 0.005).exp());
        absorb * self.transparency
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        self.texture.validate()?;
        let unit = |name: &str, x: f32| {
            if x.is_finite() && (0.0..=1.0).contains(&x) {
                Ok(())
            } else {
                Err(format!(
                    "material {name} is {x}, expected a number in [0, 1]"
                ))
            }
        };
        unit("reflectivity", self.reflectivity)?;
        unit("transparency", self.transparency)?;
        if !(self.specular.is_finite() && self.specular >= 0.0) {
            return Err(format!(
                "material specular is {}, expected a finite number >= 0",
                self.specular
            ));
        }
        if !(self.shininess.is_finite() && self.shininess >= 1.0) {
            return Err(format!(
                "material shininess is {}, expected a finite number >= 1",
                self.shininess
            ));
        }
        if !(self.ior.is_finite() && self.ior >= 1.0) {
            return Err(format!(
                "material index of refraction is {}, expected a finite number >= 1",
                self.ior
            ));
        }
        if !(self.absorption.is_finite() && self.absorption.is_nonnegative()) {
            return Err(format!(
                "material absorption is {:?}, expected finite values >= 0",
                self.absorption
            ));
        }
        if let Mapping::Planar { u_axis, v_axis } = &self.mapping {
            if !(u_axis.iter().chain(v_axis.iter()).all(|c| c.is_finite())) {
                return Err("material planar mapping axes must be finite".into());
            }
        }
        Ok(())
    }
}
