//! The tracer: a parry BVH over the world bounds of all parts, closest-hit
//! and shadow queries, Whitted-style shading with Blinn-Phong, mirrors and
//! Fresnel refraction, and the row-parallel image loop.

use nalgebra::{Point3, Vector3};
use parry3d::bounding_volume::BoundingVolume;
use parry3d::math::{Pose, Rotation, Vector};
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::query::{Ray, RayCast, RayIntersection};
use parry3d::shape::{Ball, Cuboid, Cylinder, Shape};
use rayon::prelude::*;

use crate::output::{DepthImage, IdImage, RenderStats, Rendered};
use crate::{
    convert, Geometry, Light, Mapping, Material, Mesh, RenderError, RenderOptions, Rgb, Scene,
    BACKGROUND_ID,
};

/// Offset of secondary ray origins from the surface (0.1 mm): large enough
/// to clear f32 round-off at table-top scales, far below any wall thickness.
const EPS: f32 = 1e-4;
/// Secondary rays whose contribution to the pixel would be below this are
/// not traced (keeps glass from branching 2^depth).
const MIN_WEIGHT: f32 = 0.01;
/// The largest image the renderer accepts per side.
pub const MAX_IMAGE_SIDE: u32 = 16_384;

enum ShapeRef<'a> {
    Mesh(&'a Mesh),
    Cuboid(Cuboid),
    Cylinder(Cylinder),
    Ball(Ball),
}

impl ShapeRef<'_> {
    fn shape(&self) -> &dyn Shape {
        match self {
            ShapeRef::Mesh(m) => &m.trimesh,
            ShapeRef::Cuboid(s) => s,
            ShapeRef::Cylinder(s) => s,
            ShapeRef::Ball(s) => s,
        }
    }

    /// First hit (time of impact, triangle index for meshes) at or before `max`.
    fn cast(&self, ray: &Ray, max: f32) -> Option<(f32, u32)> {
        // solid = false: from inside a primitive we want the exit point,
        // which is what refraction through a glass needs.
        let toi = |i: RayIntersection| (i.time_of_impact, i.subshape);
        match self {
            ShapeRef::Mesh(m) => m
                .trimesh
                .cast_local_ray_and_get_normal(ray, max, false)
                .map(toi),
            ShapeRef::Cuboid(s) => s.cast_local_ray(ray, max, false).map(|t| (t, 0)),
            ShapeRef::Cylinder(s) => cylinder_toi(s, ray, max).map(|t| (t, 0)),
            ShapeRef::Ball(s) => s.cast_local_ray(ray, max, false).map(|t| (t, 0)),
        }
    }

    fn hits(&self, ray: &Ray, max: f32) -> bool {
        match self {
            ShapeRef::Mesh(m) => m.trimesh.cast_local_ray(ray, max, false).is_some(),
            ShapeRef::Cylinder(s) => cylinder_toi(s, ray, max).is_some(),
            _ => self.cast(ray, max).is_some(),
        }
    }
}

/// Exact ray-cylinder intersection (parry frame: axis y). Parry casts rays on
/// cylinders by GJK, whose tolerance shows as faceted silhouettes.
fn cylinder_toi(c: &Cylinder, ray: &Ray, max: f32) -> Option<f32> {
    let (o, d) = (ray.origin, ray.dir);
    let (r, hh) = (c.radius, c.half_height);
    let mut best = f32::INFINITY;
    let mut consider = |t: f32| {
        if t >= 0.0 && t <= max && t < best {
            best = t;
        }
    };
    // Side: (ox + t dx)^2 + (oz + t dz)^2 = r^2 with |y| <= hh.
    let a = d.x * d.x + d.z * d.z;
    if a > 0.0 {
        let b = o.x * d.x + o.z * d.z;
        let cc = o.x * o.x + o.z * o.z - r * r;
        let disc = b * b - a * cc;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            for t in [(-b - sq) / a, (-b + sq) / a] {
                if (o.y + t * d.y).abs() <= hh {
                    consider(t);
                }
            }
        }
    }
    // Caps.
    if d.y != 0.0 {
        for y in [-hh, hh] {
            let t = (y - o.y) / d.y;
            let (x, z) = (o.x + t * d.x, o.z + t * d.z);
            if x * x + z * z <= r * r {
                consider(t);
            }
        }
    }
    best.is_finite().then_some(best)
}

struct PreparedPart<'a> {
    id: u32,
    /// Frame parry casts in, to world.
    shape_pose: Pose,
    /// Parry frame to part frame (only cylinders differ: y-up vs z-up).
    shape_to_part: Option<Rotation>,
    shape: ShapeRef<'a>,
    material: &'a Material,
    /// Light kept by a shadow ray crossing this part (black = opaque).
    shadow: Rgb,
    needs_uv: bool,
}

struct PreparedTable<'a> {
    id: u32,
    height: f32,
    centre: [f32; 2],
    half: [f32; 2],
    material: &'a Material,
    needs_uv: bool,
}

enum PreparedLight {
    Point {
        position: Vector,
        radiance: Rgb,
    },
    Rect {
        centre: Vector,
        half_u: Vector,
        half_v: Vector,
        normal: Vector,
        radiance: Rgb,
    },
}

struct Hit<'a> {
    t: f32,
    id: u32,
    material: &'a Material,
    point: Vector,
    /// Outward geometric normal (from the winding for meshes).
    geo_n: Vector,
    /// Outward shading normal (interpolated for meshes).
    shade_n: Vector,
    uv: [f32; 2],
}

/// A surface found by [`PreparedScene::cast`], in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceHit {
    /// Distance along the (unit) ray, metres.
    pub distance: f64,
    pub point: Point3<f64>,
    /// Outward surface normal.
    pub normal: Vector3<f64>,
    /// Object id, or the table's id.
    pub object_id: u32,
    /// Whether the surface's material transmits light.
    pub transparent: bool,
}

/// A scene validated and prepared for ray casting (BVH built). Cheap to
/// build; reuse it for several cameras or queries of the same scene.
pub struct PreparedScene<'a> {
    scene: &'a Scene,
    parts: Vec<PreparedPart<'a>>,
    bvh: Bvh,
    table: Option<PreparedTable<'a>>,
    lights: Vec<PreparedLight>,
}

/// Per-thread counters and random numbers for one pixel's rays.
struct Ctx<'p> {
    rng: PixelRng,
    stats: RenderStats,
    /// [`light_jitter`] of each area-light sample (i, j) at `i * k + j`.
    light_pattern: &'p [(f32, f32)],
}

/// SplitMix64, seeded per pixel from (seed, x, y): the image does not depend
/// on which thread renders which row.
struct PixelRng(u64);

impl PixelRng {
    fn new(seed: u64, x: u32, y: u32) -> Self {
        let mut s = Self(seed ^ ((x as u64) << 32 | y as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
        s.next_u64();
        s
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// The jitter of an area light's sample (i, j) within its cell: the same at
/// every pixel of an image. A penumbra is then k x k faint even steps; a
/// jitter drawn per pixel left it speckled, and the texture filters of
/// Sec. 3.3 read speckle as texture, so the detector fired on the shadows
/// of the simulated arm's base and inside mugs.
fn light_jitter(seed: u64, i: u32, j: u32) -> (f32, f32) {
    let mut rng = PixelRng::new(seed ^ 0x005e_ed0f_1195, i, j);
    (rng.next_f32(), rng.next_f32())
}

fn uses_uv(m: &Material) -> bool {
    !matches!(m.texture, crate::Texture::Solid(_))
}

impl<'a> PreparedScene<'a> {
    pub fn new(scene: &'a Scene) -> Result<Self, RenderError> {
        scene.validate()?;
        let mut parts = Vec::new();
        let mut aabbs = Vec::new();
        for o in &scene.objects {
            for p in &o.parts {
                let part_to_world = o.pose * p.pose;
                let (shape, shape_to_part, shape_iso) = match &p.geometry {
                    Geometry::Mesh(m) => (ShapeRef::Mesh(m.as_ref()), None, part_to_world),
                    Geometry::Cuboid { half_extents } => (
                        ShapeRef::Cuboid(Cuboid::new(convert::vector(half_extents))),
                        None,
                        part_to_world,
                    ),
                    Geometry::Cylinder {
                        half_height,
                        radius,
                    } => {
                        // Parry's axis is y; a +90° turn about x takes y to z.
                        let turn = nalgebra::UnitQuaternion::from_axis_angle(
                            &Vector3::x_axis(),
                            std::f64::consts::FRAC_PI_2,
                        );
                        (
                            ShapeRef::Cylinder(Cylinder::new(*half_height as f32, *radius as f32)),
                            Some(convert::rotation(&turn)),
                            part_to_world
                                * nalgebra::Isometry3::from_parts(Default::default(), turn),
                        )
                    }
                    Geometry::Ball { radius } => (
                        ShapeRef::Ball(Ball::new(*radius as f32)),
                        None,
                        part_to_world,
                    ),
                };
                let shape_pose = convert::pose(&shape_iso);
                aabbs.push(shape.shape().compute_aabb(&shape_pose).loosened(EPS));
                parts.push(PreparedPart {
                    id: o.id,
                    shape_pose,
                    shape_to_part,
                    shape,
                    material: &p.material,
                    shadow: p.material.shadow_transmission(),
                    needs_uv: uses_uv(&p.material),
                });
            }
        }
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
        let table = scene.table.as_ref().map(|t| PreparedTable {
            id: t.id,
            height: t.height as f32,
            centre: t.centre.map(|c| c as f32),
            half: t.half_size.map(|h| h as f32),
            material: &t.material,
            needs_uv: uses_uv(&t.material),
        });
        let lights = scene
            .lights
            .iter()
            .map(|l| match l {
                Light::Point {
                    position,
                    colour,
                    intensity,
                } => PreparedLight::Point {
                    position: convert::point(position),
                    radiance: *colour * *intensity,
                },
                Light::Rect {
                    centre,
                    half_u,
                    half_v,
                    colour,
                    intensity,
                } => PreparedLight::Rect {
                    centre: convert::point(centre),
                    half_u: convert::vector(half_u),
                    half_v: convert::vector(half_v),
                    normal: convert::vector(&half_u.cross(half_v).normalize()),
                    radiance: *colour * *intensity,
                },
            })
            .collect();
        Ok(Self {
            scene,
            parts,
            bvh,
            table,
            lights,
        })
    }

    /// The first surface along a ray (base frame), e.g. to check what a
    /// pixel or a label sees.
    pub fn cast(&self, ray: &camera::Ray) -> Option<SurfaceHit> {
        let hit = self.intersect(&convert::ray(ray), f32::MAX)?;
        Some(SurfaceHit {
            distance: hit.t as f64,
            point: convert::to_point(hit.point),
            normal: convert::to_vector(hit.geo_n),
            object_id: hit.id,
            transparent: hit.material.is_transparent(),
        })
    }

    /// Every surface along a ray, nearest first, up to `max_hits` (e.g. to
    /// see whether what covers a point is only glass).
    pub fn cast_through(&self, ray: &camera::Ray, max_hits: usize) -> Vec<SurfaceHit> {
        let r = convert::ray(ray);
        let mut hits = Vec::new();
        let mut start = 0.0f32;
        while hits.len() < max_hits {
            let from = Ray::new(r.point_at(start), r.dir);
            let Some(hit) = self.intersect(&from, f32::MAX) else {
                break;
            };
            let t = start + hit.t;
            hits.push(SurfaceHit {
                distance: t as f64,
                point: convert::to_point(hit.point),
                normal: convert::to_vector(hit.geo_n),
                object_id: hit.id,
                transparent: hit.material.is_transparent(),
            });
            // Step past the surface; 2 EPS clears f32 round-off at it.
            start = t + 2.0 * EPS;
        }
        hits
    }

    fn table_t(&self, ray: &Ray, max: f32) -> Option<f32> {
        let table = self.table.as_ref()?;
        // One-sided: only seen from above, the only side cameras look at.
        if ray.dir.z >= 0.0 || ray.origin.z <= table.height {
            return None;
        }
        let t = (table.height - ray.origin.z) / ray.dir.z;
        if !(t > 0.0 && t < max) {
            return None;
        }
        let x = ray.origin.x + ray.dir.x * t - table.centre[0];
        let y = ray.origin.y + ray.dir.y * t - table.centre[1];
        (x.abs() <= table.half[0] && y.abs() <= table.half[1]).then_some(t)
    }

    fn intersect(&self, ray: &Ray, max: f32) -> Option<Hit<'a>> {
        let table_t = self.table_t(ray, max);
        let limit = table_t.unwrap_or(max);
        // Parry's f32 BVH ray cast uses SIMD box tests but reports only the
        // leaf and distance; the winning triangle comes out through a Cell
        // (the last improvement is the winner: leaves are only accepted
        // when strictly nearer than the best so far).
        let subshape = std::cell::Cell::new(0u32);
        let best = self.bvh.cast_ray(ray, limit, |leaf, best_so_far| {
            let part = &self.parts[leaf as usize];
            let local = ray.inverse_transform_by(&part.shape_pose);
            let (t, sub) = part.shape.cast(&local, best_so_far)?;
            (t < best_so_far).then(|| {
                subshape.set(sub);
                t
            })
        });
        if let Some((leaf, t)) = best {
            return Some(self.part_hit(leaf as usize, ray, t, subshape.get()));
        }
        let t = table_t?;
        let table = self.table.as_ref()?;
        let point = ray.point_at(t);
        Some(Hit {
            t,
            id: table.id,
            material: table.material,
            point,
            geo_n: Vector::Z,
            shade_n: Vector::Z,
            uv: if table.needs_uv {
                [point.x - table.centre[0], point.y - table.centre[1]]
            } else {
                [0.0; 2]
            },
        })
    }

    fn part_hit(&self, index: usize, ray: &Ray, t: f32, subshape: u32) -> Hit<'a> {
        let part = &self.parts[index];
        let local_ray = ray.inverse_transform_by(&part.shape_pose);
        let lp = local_ray.point_at(t);
        let mut uv_local = [0.0f32; 2];
        let (geo, shade) = match &part.shape {
            ShapeRef::Mesh(m) => {
                let f = subshape as usize;
                let bary = barycentric(m, f, lp);
                let cn = &m.corner_normals[f];
                let s = (cn[0] * bary[0] + cn[1] * bary[1] + cn[2] * bary[2]).normalize_or_zero();
                let g = m.face_normals[f];
                if part.needs_uv {
                    if let Some(uvs) = &m.corner_uvs {
                        let c = &uvs[f];
                        for (k, out) in uv_local.iter_mut().enumerate() {
                            *out = c[0][k] * bary[0] + c[1][k] * bary[1] + c[2][k] * bary[2];
                        }
                    }
                }
                let g = if g == Vector::ZERO { -local_ray.dir } else { g };
                (g, if s == Vector::ZERO { g } else { s })
            }
            ShapeRef::Cuboid(c) => {
                let h = c.half_extents;
                let r = lp / h;
                let a = r.abs();
                let axis = if a.x >= a.y && a.x >= a.z {
                    0
                } else if a.y >= a.z {
                    1
                } else {
                    2
                };
                let mut n = Vector::ZERO;
                n[axis] = r[axis].signum();
                let (i, j) = [(1, 2), (0, 2), (0, 1)][axis];
                uv_local = [(r[i] + 1.0) * 0.5, (r[j] + 1.0) * 0.5];
                (n, n)
            }
            ShapeRef::Cylinder(c) => {
                // Parry frame: axis y.
                let radial = Vector::new(lp.x, 0.0, lp.z);
                let side_gap = (radial.length() - c.radius).abs();
                let cap_gap = (lp.y.abs() - c.half_height).abs();
                let n = if cap_gap < side_gap {
                    Vector::new(0.0, lp.y.signum(), 0.0)
                } else {
                    radial.normalize_or(Vector::X)
                };
                // In the part frame (z axis): angle about z, height fraction.
                uv_local = [
                    lp.z.atan2(lp.x) / std::f32::consts::TAU + 0.5,
                    (lp.y / c.half_height + 1.0) * 0.5,
                ];
                (n, n)
            }
            ShapeRef::Ball(b) => {
                let n = (lp / b.radius).normalize_or(Vector::Z);
                uv_local = [
                    n.y.atan2(n.x) / std::f32::consts::TAU + 0.5,
                    n.z.clamp(-1.0, 1.0).acos() / std::f32::consts::PI,
                ];
                (n, n)
            }
        };
        let uv = if part.needs_uv {
            match &part.material.mapping {
                Mapping::Uv => uv_local,
                Mapping::Planar { u_axis, v_axis } => {
                    let pp = match part.shape_to_part {
                        Some(r) => r * lp,
                        None => lp,
                    };
                    [
                        pp.dot(convert::vector(u_axis)),
                        pp.dot(convert::vector(v_axis)),
                    ]
                }
            }
        } else {
            [0.0; 2]
        };
        let rot = part.shape_pose.rotation;
        Hit {
            t,
            id: part.id,
            material: part.material,
            point: ray.point_at(t),
            geo_n: rot * geo,
            shade_n: rot * shade,
            uv,
        }
    }

    /// Light kept along the segment from `origin` towards `dir` (unit) for
    /// `dist`: opaque parts and the table block it, each transparent part
    /// crossed scales it by its shadow transmission.
    fn transmission(&self, origin: Vector, dir: Vector, dist: f32) -> Rgb {
        let ray = Ray::new(origin, dir);
        if self.table_t(&ray, dist).is_some() {
            return Rgb::BLACK;
        }
        // A closest-hit cast in which transparent parts never count as hits
        // (they only scale `kept`), so the traversal goes on past them and
        // stops pruning only for opaque ones.
        let kept = std::cell::Cell::new(Rgb::WHITE);
        let blocked = self.bvh.cast_ray(&ray, dist, |leaf, best_so_far| {
            let part = &self.parts[leaf as usize];
            let local = ray.inverse_transform_by(&part.shape_pose);
            if part.shadow == Rgb::BLACK {
                part.shape.cast(&local, best_so_far).map(|(t, _)| t)
            } else {
                if part.shape.hits(&local, dist) {
                    kept.set(kept.get() * part.shadow);
                }
                None
            }
        });
        let kept = kept.get();
        if blocked.is_some() || kept.max_component() < 1e-3 {
            Rgb::BLACK
        } else {
            kept
        }
    }

    fn background(&self, dir: Vector) -> Rgb {
        let bg = &self.scene.background;
        if dir.z >= 0.0 {
            bg.horizon.lerp(bg.zenith, dir.z.min(1.0))
        } else {
            bg.ground
        }
    }

    /// Direct light at a surface point: ambient plus every light sample,
    /// diffuse (Lambert, weight `kd`) and specular (Blinn-Phong).
    #[allow(clippy::too_many_arguments)]
    fn direct(
        &self,
        hit: &Hit,
        n: Vector,
        n_geo: Vector,
        view: Vector,
        albedo: Rgb,
        kd: f32,
        m: &Material,
        depth: u32,
        opts: &RenderOptions,
        ctx: &mut Ctx,
    ) -> Rgb {
        let mut c = self.scene.ambient * albedo * kd;
        if kd <= 0.0 && m.specular <= 0.0 {
            return c;
        }
        let origin = hit.point + n_geo * EPS;
        let add = |ldir: Vector, dist: f32, radiance: Rgb, ctx: &mut Ctx| {
            let ndl = n.dot(ldir);
            // Light from behind the geometric surface cannot reach it.
            if ndl <= 0.0 || n_geo.dot(ldir) <= 0.0 {
                return Rgb::BLACK;
            }
            let vis = if opts.shadows {
                ctx.stats.shadow_rays += 1;
                self.transmission(origin, ldir, dist - 2.0 * EPS)
            } else {
                Rgb::WHITE
            };
            if vis == Rgb::BLACK {
                return Rgb::BLACK;
            }
            let mut s = albedo * (kd * ndl);
            if m.specular > 0.0 {
                let h = (ldir + view).normalize_or_zero();
                let x = n.dot(h);
                // x^s < e^-8 when s (1 - x) > 8 (as ln x <= x - 1): skip the
                // powf, the costliest call in the shading of most pixels.
                if x > 0.0 && m.shininess * (1.0 - x) < 8.0 {
                    s += Rgb::grey(m.specular * x.powf(m.shininess));
                }
            }
            radiance * vis * s
        };
        for light in &self.lights {
            match light {
                PreparedLight::Point { position, radiance } => {
                    let d = *position - hit.point;
                    let dist2 = d.length_squared();
                    if dist2 <= 0.0 {
                        continue;
                    }
                    let dist = dist2.sqrt();
                    c += add(d / dist, dist, *radiance * (1.0 / dist2), ctx);
                }
                PreparedLight::Rect {
                    centre,
                    half_u,
                    half_v,
                    normal,
                    radiance,
                } => {
                    // Soft shadows matter where the camera looks; hits of
                    // reflected and refracted rays take one sample.
                    let k = if depth == 0 {
                        opts.area_light_samples.max(1)
                    } else {
                        1
                    };
                    let per = *radiance * (1.0 / (k * k) as f32);
                    for i in 0..k {
                        for j in 0..k {
                            let (ju, jv) = ctx.light_pattern[(i * k + j) as usize];
                            let su = 2.0 * (i as f32 + ju) / k as f32 - 1.0;
                            let sv = 2.0 * (j as f32 + jv) / k as f32 - 1.0;
                            let p = *centre + *half_u * su + *half_v * sv;
                            let d = p - hit.point;
                            let dist2 = d.length_squared();
                            if dist2 <= 0.0 {
                                continue;
                            }
                            let dist = dist2.sqrt();
                            let ldir = d / dist;
                            let cos_l = -ldir.dot(*normal);
                            if cos_l <= 0.0 {
                                continue;
                            }
                            c += add(ldir, dist, per * (cos_l / dist2), ctx);
                        }
                    }
                }
            }
        }
        c
    }

    /// Radiance along a ray; `weight` is its share of the final pixel.
    fn shade(
        &self,
        ray: &Ray,
        depth: u32,
        weight: f32,
        opts: &RenderOptions,
        ctx: &mut Ctx,
    ) -> Rgb {
        let Some(hit) = self.intersect(ray, f32::MAX) else {
            return self.background(ray.dir);
        };
        self.shade_hit(ray, &hit, depth, weight, opts, ctx)
    }

    fn shade_hit(
        &self,
        ray: &Ray,
        hit: &Hit,
        depth: u32,
        weight: f32,
        opts: &RenderOptions,
        ctx: &mut Ctx,
    ) -> Rgb {
        let m = hit.material;
        let front = ray.dir.dot(hit.geo_n) < 0.0;
        let (n_geo, mut n) = if front {
            (hit.geo_n, hit.shade_n)
        } else {
            (-hit.geo_n, -hit.shade_n)
        };
        let view = -ray.dir;
        // Interpolated normals can tilt past the silhouette; fall back.
        if n.dot(view) <= 0.0 {
            n = n_geo;
        }
        let albedo = m.texture.sample(hit.uv[0], hit.uv[1]);
        let t = m.transparency;
        let r = m.reflectivity;
        let kd = (1.0 - t) * (1.0 - r);
        let mut c = self.direct(hit, n, n_geo, view, albedo, kd, m, depth, opts, ctx);

        if depth < opts.max_depth {
            let outside = hit.point + n_geo * EPS;
            let inside = hit.point - n_geo * EPS;
            let reflected = reflect(ray.dir, n);
            if t > 0.0 {
                let cos_i = view.dot(n).clamp(0.0, 1.0);
                let eta = if front { 1.0 / m.ior } else { m.ior };
                let refracted = refract(ray.dir, n, eta);
                let f = match refracted {
                    Some(_) => schlick(cos_i, m.ior),
                    None => 1.0,
                };
                let wr = t * f;
                if weight * wr > MIN_WEIGHT {
                    ctx.stats.secondary_rays += 1;
                    c += self.shade(
                        &Ray::new(outside, reflected),
                        depth + 1,
                        weight * wr,
                        opts,
                        ctx,
                    ) * wr;
                }
                if let Some(dir) = refracted {
                    let wt = t * (1.0 - f);
                    if weight * wt > MIN_WEIGHT {
                        ctx.stats.secondary_rays += 1;
                        c += self.shade(&Ray::new(inside, dir), depth + 1, weight * wt, opts, ctx)
                            * wt;
                    }
                }
            }
            let wm = (1.0 - t) * r;
            if wm > 0.0 && weight * wm > MIN_WEIGHT {
                ctx.stats.secondary_rays += 1;
                c += self.shade(
                    &Ray::new(outside, reflected),
                    depth + 1,
                    weight * wm,
                    opts,
                    ctx,
                ) * wm;
            }
        }
        // A ray arriving at the inside of a transparent part travelled `t`
        // metres through its medium.
        if !front && t > 0.0 && m.absorption != Rgb::BLACK {
            c = c * m.absorption.map(|a| (-a * hit.t).exp());
        }
        c
    }

    /// Renders the scene as seen by `camera`.
    pub fn render(
        &self,
        camera: &camera::PinholeCamera,
        opts: &RenderOptions,
    ) -> Result<Rendered, RenderError> {
        opts.validate()?;
        let k = *camera.intrinsics();
        let (w, h) = (k.width, k.height);
        if w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
            return Err(RenderError::ImageTooLarge {
                width: w,
                height: h,
                max: MAX_IMAGE_SIDE,
            });
        }
        let start = std::time::Instant::now();
        let (wu, hu) = (w as usize, h as usize);
        let mut rgb = vec![0u8; wu * hu * 3];
        let mut depth = vec![f32::NAN; wu * hu];
        let mut ids = vec![BACKGROUND_ID; wu * hu];
        let stats = rgb
            .par_chunks_mut(wu * 3)
            .zip(depth.par_chunks_mut(wu))
            .zip(ids.par_chunks_mut(wu))
            .enumerate()
            .map(|(y, ((rgb_row, depth_row), id_row))| {
                self.render_row(camera, opts, y as u32, rgb_row, depth_row, id_row)
            })
            .reduce(RenderStats::default, |a, b| a + b);
        let rgb = image::RgbImage::from_raw(w, h, rgb).ok_or(RenderError::ImageTooLarge {
            width: w,
            height: h,
            max: MAX_IMAGE_SIDE,
        })?;
        let stats = RenderStats {
            elapsed: start.elapsed(),
            ..stats
        };
        tracing::trace!(width = w, height = h, ?stats, "rendered");
        Ok(Rendered {
            rgb,
            depth: DepthImage::from_raw(w, h, depth),
            ids: IdImage::from_raw(w, h, ids),
            stats,
        })
    }

    fn render_row(
        &self,
        camera: &camera::PinholeCamera,
        opts: &RenderOptions,
        y: u32,
        rgb: &mut [u8],
        depth: &mut [f32],
        ids: &mut [u32],
    ) -> RenderStats {
        let k = *camera.intrinsics();
        let mut stats = RenderStats::default();
        let aa = opts.antialias.max(1);
        let n = opts.area_light_samples.max(1);
        let light_pattern: Vec<_> = (0..n)
            .flat_map(|i| (0..n).map(move |j| light_jitter(opts.seed, i, j)))
            .collect();
        for x in 0..k.width {
            let mut ctx = Ctx {
                rng: PixelRng::new(opts.seed, x, y),
                stats: RenderStats {
                    pixels: 1,
                    ..Default::default()
                },
                light_pattern: &light_pattern,
            };
            let (u, v) = (x as f64, y as f64);
            // Depth and id come from the exact pixel-centre ray.
            let centre_ray = convert::ray(&camera.ray(u, v));
            ctx.stats.primary_rays += 1;
            let hit = self.intersect(&centre_ray, f32::MAX);
            let xi = x as usize;
            if let Some(hit) = &hit {
                // Camera-frame z of the hit: t times the z component of the
                // unit camera-frame direction ((u-cx)/fx, (v-cy)/fy, 1)/norm.
                let dx = (u - k.cx) / k.fx;
                let dy = (v - k.cy) / k.fy;
                let z = hit.t as f64 / (dx * dx + dy * dy + 1.0).sqrt();
                depth[xi] = z as f32;
                ids[xi] = hit.id;
            }
            let colour = if aa == 1 {
                match &hit {
                    Some(hit) => self.shade_hit(&centre_ray, hit, 0, 1.0, opts, &mut ctx),
                    None => self.background(centre_ray.dir),
                }
            } else {
                let mut sum = Rgb::BLACK;
                let inv = 1.0 / aa as f64;
                for i in 0..aa {
                    for j in 0..aa {
                        let ju = (i as f64 + ctx.rng.next_f32() as f64) * inv - 0.5;
                        let jv = (j as f64 + ctx.rng.next_f32() as f64) * inv - 0.5;
                        let ray = convert::ray(&camera.ray(u + ju, v + jv));
                        ctx.stats.primary_rays += 1;
                        sum += self.shade(&ray, 0, 1.0 / (aa * aa) as f32, opts, &mut ctx);
                    }
                }
                sum * (1.0 / (aa * aa) as f32)
            };
            let px = (colour * opts.exposure).to_srgb8();
            rgb[xi * 3..xi * 3 + 3].copy_from_slice(&px);
            stats = stats + ctx.stats;
        }
        stats
    }
}

fn barycentric(m: &Mesh, f: usize, p: Vector) -> [f32; 3] {
    let tri = m.trimesh.triangle(f as u32);
    let (v0, v1, v2) = (tri.b - tri.a, tri.c - tri.a, p - tri.a);
    let d00 = v0.dot(v0);
    let d01 = v0.dot(v1);
    let d11 = v1.dot(v1);
    let d20 = v2.dot(v0);
    let d21 = v2.dot(v1);
    let denom = d00 * d11 - d01 * d01;
    if denom.abs() < f32::MIN_POSITIVE {
        return [1.0 / 3.0; 3];
    }
    let b1 = (d11 * d20 - d01 * d21) / denom;
    let b2 = (d00 * d21 - d01 * d20) / denom;
    [1.0 - b1 - b2, b1, b2]
}

fn reflect(d: Vector, n: Vector) -> Vector {
    d - n * (2.0 * d.dot(n))
}

/// Refracted direction for unit `d` through a surface with unit normal `n`
/// facing against `d`, relative index `eta` = n_from / n_to; `None` on total
/// internal reflection.
fn refract(d: Vector, n: Vector, eta: f32) -> Option<Vector> {
    let cos_i = -d.dot(n);
    let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
    if k < 0.0 {
        return None;
    }
    Some((d * eta + n * (eta * cos_i - k.sqrt())).normalize())
}

/// Schlick's approximation of Fresnel reflectance (symmetric in the side).
fn schlick(cos_i: f32, ior: f32) -> f32 {
    let r0 = ((ior - 1.0) / (ior + 1.0)).powi(2);
    r0 + (1.0 - r0) * (1.0 - cos_i).powi(5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refraction_obeys_snell_and_total_internal_reflection() {
        let n = Vector::Z;
        let d = Vector::new(0.5f32.sin(), 0.0, -0.5f32.cos());
        let r = refract(d, n, 1.0 / 1.5).unwrap();
        let sin_t = (r.x * r.x + r.y * r.y).sqrt();
        assert!((sin_t * 1.5 - 0.5f32.sin()).abs() < 1e-5);
        // From glass at 60°: sin 60° * 1.5 > 1.
        let d = Vector::new(1.0f32.sin(), 0.0, -1.0f32.cos());
        assert!(refract(d, n, 1.5).is_none());
        assert!((schlick(1.0, 1.5) - 0.04).abs() < 1e-6);
    }

    #[test]
    fn cylinder_rays_hit_side_caps_and_exit_from_inside() {
        let c = Cylinder::new(0.5, 0.2);
        let side = Ray::new(Vector::new(-1.0, 0.1, 0.0), Vector::X);
        assert!((cylinder_toi(&c, &side, 10.0).unwrap() - 0.8).abs() < 1e-6);
        let cap = Ray::new(Vector::new(0.1, 2.0, 0.0), -Vector::Y);
        assert!((cylinder_toi(&c, &cap, 10.0).unwrap() - 1.5).abs() < 1e-6);
        let inside = Ray::new(Vector::ZERO, Vector::Z);
        assert!((cylinder_toi(&c, &inside, 10.0).unwrap() - 0.2).abs() < 1e-6);
        let miss = Ray::new(Vector::new(-1.0, 0.6, 0.0), Vector::X);
        assert!(cylinder_toi(&c, &miss, 10.0).is_none());
        assert!(cylinder_toi(&c, &side, 0.5).is_none());
    }

    #[test]
    fn pixel_rng_is_uniformish_and_pixel_keyed() {
        let mut a = PixelRng::new(1, 3, 4);
        let mut b = PixelRng::new(1, 3, 4);
        let mut c = PixelRng::new(1, 4, 3);
        let xs: Vec<f32> = (0..1000).map(|_| a.next_f32()).collect();
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        let mean = xs.iter().sum::<f32>() / 1000.0;
        assert!((mean - 0.5).abs() < 0.05);
        assert_eq!(b.next_u64(), PixelRng::new(1, 3, 4).next_u64());
        assert_ne!(b.next_u64(), c.next_u64());
    }
}
