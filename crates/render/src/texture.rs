//! Surface textures: solid colours, procedural patterns (checker, wood,
//! noise, stripes) and images, all evaluated at 2-D texture coordinates.

use std::sync::Arc;

use crate::Rgb;

/// An RGB image used as a texture, stored as linear colour. Coordinates
/// wrap (repeat) and are sampled bilinearly; (0, 0) is the image's
/// bottom-left corner, u grows to the right and v upwards, so text drawn
/// upright in the image reads upright on a surface whose v axis points "up".
#[derive(Debug, Clone, PartialEq)]
pub struct TextureImage {
    width: u32,
    height: u32,
    texels: Vec<Rgb>,
}

impl TextureImage {
    /// From an 8-bit sRGB image; `None` if it is empty.
    pub fn from_rgb_image(img: &image::RgbImage) -> Option<Self> {
        if img.width() == 0 || img.height() == 0 {
            return None;
        }
        let texels = img
            .pixels()
            .map(|p| Rgb::from_srgb8(p[0], p[1], p[2]))
            .collect();
        Some(Self {
            width: img.width(),
            height: img.height(),
            texels,
        })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    fn texel(&self, x: i64, y: i64) -> Rgb {
        let w = self.width as i64;
        let h = self.height as i64;
        let x = x.rem_euclid(w) as usize;
        // Image rows go top-down; texture v goes bottom-up.
        let y = (h - 1 - y.rem_euclid(h)) as usize;
        self.texels[y * self.width as usize + x]
    }

    /// Bilinear sample at texture coordinates, wrapping at the borders.
    pub fn sample(&self, u: f32, v: f32) -> Rgb {
        if !(u.is_finite() && v.is_finite()) {
            return self.texels[0];
        }
        let x = u * self.width as f32 - 0.5;
        let y = v * self.height as f32 - 0.5;
        let x0 = x.floor();
        let y0 = y.floor();
        let fx = x - x0;
        let fy = y - y0;
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = self.texel(x0, y0).lerp(self.texel(x0 + 1, y0), fx);
        let bottom = self.texel(x0, y0 + 1).lerp(self.texel(x0 + 1, y0 + 1), fx);
        top.lerp(bottom, fy)
    }
}

/// What colour a surface has at texture coordinates (u, v). Procedural
/// patterns take `scale` as features per texture unit (for planar mappings a
/// texture unit is a metre).
#[derive(Debug, Clone, PartialEq)]
pub enum Texture {
    Solid(Rgb),
    /// Alternating squares of side 1/scale.
    Checker {
        a: Rgb,
        b: Rgb,
        scale: f32,
    },
    /// Wood grain: bands along u, distorted by noise, between `light` and
    /// `dark`; `scale` is bands per unit.
    Wood {
        light: Rgb,
        dark: Rgb,
        scale: f32,
        seed: u32,
    },
    /// Smooth fractal value noise between `a` and `b` (felt, cardboard,
    /// laminate); `scale` is blobs per unit.
    Noise {
        a: Rgb,
        b: Rgb,
        scale: f32,
        seed: u32,
    },
    /// Stripes along u with period 1/scale, `b` covering fraction `duty`
    /// (the page edges of a book).
    Stripes {
        a: Rgb,
        b: Rgb,
        scale: f32,
        duty: f32,
    },
    Image(Arc<TextureImage>),
}

impl Texture {
    pub fn sample(&self, u: f32, v: f32) -> Rgb {
        if !(u.is_finite() && v.is_finite()) {
            return self.mean_colour();
        }
        match self {
            Texture::Solid(c) => *c,
            Texture::Checker { a, b, scale } => {
                let i = (u * scale).floor() as i64 + (v * scale).floor() as i64;
                if i.rem_euclid(2) == 0 {
                    *a
                } else {
                    *b
                }
            }
            Texture::Wood {
                light,
                dark,
                scale,
                seed,
            } => {
                let (x, y) = (u * scale, v * scale);
                // Long streaks: noise stretched along u bends the bands.
                let warp = fbm(x * 0.15, y * 1.5, *seed, 3) * 2.5;
                let band = (y + warp).fract();
                let t = smooth(0.2, 0.8, (band * std::f32::consts::TAU).sin() * 0.5 + 0.5);
                let fine = fbm(x * 0.8, y * 12.0, seed.wrapping_add(7), 2);
                light.lerp(*dark, (0.65 * t + 0.35 * fine).clamp(0.0, 1.0))
            }
            Texture::Noise { a, b, scale, seed } => a.lerp(*b, fbm(u * scale, v * scale, *seed, 4)),
            Texture::Stripes { a, b, scale, duty } => {
                if (u * scale).rem_euclid(1.0) < *duty {
                    *b
                } else {
                    *a
                }
            }
            Texture::Image(img) => img.sample(u, v),
        }
    }

    /// A representative colour (used for tinting transmitted shadow light).
    pub fn mean_colour(&self) -> Rgb {
        match self {
            Texture::Solid(c) => *c,
            Texture::Checker { a, b, .. }
            | Texture::Wood {
                light: a, dark: b, ..
            }
            | Texture::Noise { a, b, .. } => a.lerp(*b, 0.5),
            Texture::Stripes { a, b, duty, .. } => a.lerp(*b, *duty),
            Texture::Image(img) => img.sample(0.5, 0.5),
        }
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        let colours_ok = |cs: &[Rgb]| cs.iter().all(|c| c.is_finite() && c.is_nonnegative());
        let ok = match self {
            Texture::Solid(c) => colours_ok(&[*c]),
            Texture::Checker { a, b, scale }
            | Texture::Wood {
                light: a,
                dark: b,
                scale,
                ..
            }
            | Texture::Noise { a, b, scale, .. } => {
                colours_ok(&[*a, *b]) && scale.is_finite() && *scale > 0.0
            }
            Texture::Stripes { a, b, scale, duty } => {
                colours_ok(&[*a, *b])
                    && scale.is_finite()
                    && *scale > 0.0
                    && (0.0..=1.0).contains(duty)
            }
            Texture::Image(_) => true,
        };
        if ok {
            Ok(())
        } else {
            Err(format!(
                "texture {self:?} needs finite non-negative colours and a finite scale > 0 (stripe duty in [0, 1])"
            ))
        }
    }
}

fn smooth(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Integer lattice hash to [0, 1): deterministic and platform independent.
fn lattice(x: i32, y: i32, seed: u32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    h = h.wrapping_mul(0x297a_2d39);
    h ^= h >> 15;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

fn value_noise(x: f32, y: f32, seed: u32) -> f32 {
    let (xf, yf) = (x.floor(), y.floor());
    // Through i64 so neighbouring cells stay neighbours (no seam at 0);
    // the lattice hash wraps the integers itself.
    let (xi, yi) = (xf as i64 as i32, yf as i64 as i32);
    let (tx, ty) = (x - xf, y - yf);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let a = lattice(xi, yi, seed);
    let b = lattice(xi.wrapping_add(1), yi, seed);
    let c = lattice(xi, yi.wrapping_add(1), seed);
    let d = lattice(xi.wrapping_add(1), yi.wrapping_add(1), seed);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

/// Fractal value noise in [0, 1].
pub(crate) fn fbm(x: f32, y: f32, seed: u32, octaves: u32) -> f32 {
    if !(x.is_finite() && y.is_finite()) {
        return 0.5;
    }
    let (mut sum, mut amp, mut freq, mut norm) = (0.0, 1.0, 1.0, 0.0);
    for o in 0..octaves {
        sum += amp * value_noise(x * freq, y * freq, seed.wrapping_add(o * 1013));
        norm += amp;
        amp *= 0.5;
        freq *= 2.0;
    }
    sum / norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_texture_wraps_and_is_bottom_up() {
        let mut img = image::RgbImage::new(2, 2);
        img.put_pixel(0, 0, image::Rgb([255, 0, 0])); // top-left
        img.put_pixel(0, 1, image::Rgb([0, 0, 255])); // bottom-left
        let t = TextureImage::from_rgb_image(&img).unwrap();
        // Texel centres: bottom-left at (0.25, 0.25), top-left at (0.25, 0.75).
        assert_eq!(t.sample(0.25, 0.25), Rgb::new(0.0, 0.0, 1.0));
        assert_eq!(t.sample(0.25, 0.75), Rgb::new(1.0, 0.0, 0.0));
        assert_eq!(t.sample(1.25, -0.25), t.sample(0.25, 0.75));
        assert!(TextureImage::from_rgb_image(&image::RgbImage::new(0, 3)).is_none());
    }

    #[test]
    fn noise_is_continuous_across_zero() {
        // A regression test: wrapping coordinates once put a seam at 0.
        for seed in 0..8 {
            let a = value_noise(-1e-4, 0.3, seed);
            let b = value_noise(1e-4, 0.3, seed);
            assert!((a - b).abs() < 1e-2, "seed {seed}: {a} vs {b}");
        }
    }

    #[test]
    fn procedural_textures_stay_in_range() {
        let wood = Texture::Wood {
            light: Rgb::new(0.6, 0.4, 0.2),
            dark: Rgb::new(0.2, 0.1, 0.05),
            scale: 12.0,
            seed: 3,
        };
        for i in 0..200 {
            let c = wood.sample(i as f32 * 0.37 - 40.0, i as f32 * 0.011);
            assert!(c.r >= 0.2 - 1e-6 && c.r <= 0.6 + 1e-6, "{c:?}");
        }
        assert_eq!(wood.sample(f32::NAN, 1.0), wood.sample(f32::NAN, 1.0));
        assert!(Texture::Checker {
            a: Rgb::WHITE,
            b: Rgb::BLACK,
            scale: 0.0
        }
        .validate()
        .is_err());
    }
}
