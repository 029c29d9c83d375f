//! What the simulated cameras see, rendered with `crates/render`: the
//! robot's configured cameras as `image_t` (the wrist camera posed from the
//! arm, the stereo camera with a depth image that fails where real stereo
//! fails), and snapshots of the scene from any viewpoint, as PNGs or a GIF.

use std::path::Path;

use ::nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use camera::{Intrinsics, PinholeCamera};
use kinematics::CameraConfig;
use lcmtypes::stair::image_t;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use render::{
    Geometry, Light, Mapping, Material, Part, RenderOptions, Rgb, Scene, SceneObject, Table,
    Texture,
};

use crate::convert;
use crate::world::{ARM_ID, TABLE_ID};
use crate::{Sim, SimError};

/// A stereo camera's baseline when its config gives none, metres.
pub const DEFAULT_STEREO_BASELINE: f64 = 0.1;

/// Stereo matching error, pixels of disparity (1 sigma): depth noise grows
/// with the square of the distance, z² σ / (f b).
pub const DISPARITY_SIGMA: f64 = 0.15;
/// Below this luminance standard deviation (0..1 scale) over a
/// [`TEXTURE_WINDOW`] window, block matching has nothing to lock on to.
pub const TEXTURE_THRESHOLD: f64 = 0.012;
pub const TEXTURE_WINDOW: usize = 7;

/// Fast settings for the cameras (sim frame rates), with the training set's
/// 4x4 light samples: the soft shadows then look as in the training images.
pub fn camera_options(seed: u64) -> RenderOptions {
    RenderOptions {
        seed,
        antialias: 1,
        area_light_samples: RenderOptions::default().area_light_samples,
        max_depth: 2,
        exposure: 1.0,
        shadows: true,
    }
}

/// Settings for snapshots: the camera's but with deeper reflections and
/// softer shadows. One sample per pixel: with 2 x 2 a 480 x 360 snapshot
/// cost about 0.35 s, as much as 6 s of stepping, and a demo pick spent
/// most of its wall time on them.
pub fn snapshot_options(seed: u64) -> RenderOptions {
    RenderOptions {
        seed,
        antialias: 1,
        area_light_samples: 2,
        max_depth: 4,
        exposure: 1.0,
        shadows: true,
    }
}

fn arm_material() -> Material {
    Material::glossy(Rgb::new(0.55, 0.57, 0.6), 0.4, 40.0, 0.05)
}

fn finger_material() -> Material {
    Material::matte(Rgb::new(0.08, 0.08, 0.09))
}

fn table_material() -> Material {
    let light = Rgb::new(0.62, 0.45, 0.3);
    let dark = Rgb::new(0.4, 0.27, 0.16);
    Material::glossy(light, 0.1, 25.0, 0.0).with_texture(
        Texture::Wood {
            light,
            dark,
            scale: 18.0,
            seed: 7,
        },
        Mapping::Planar {
            u_axis: Vector3::x(),
            v_axis: Vector3::y(),
        },
    )
}

fn box_material() -> Material {
    let a = Rgb::new(0.6, 0.47, 0.3);
    Material::matte(a).with_texture(
        Texture::Noise {
            a,
            b: a * 0.8,
            scale: 40.0,
            seed: 3,
        },
        Mapping::Uv,
    )
}

fn wire_material() -> Material {
    Material::glossy(Rgb::new(0.85, 0.86, 0.88), 0.5, 60.0, 0.1)
}

/// The scene as the renderer sees it now.
pub fn scene(sim: &Sim) -> Scene {
    let p = &sim.world.physics;
    let t = &sim.robot().config().table;
    let mut objects = Vec::new();
    for o in &sim.world.objects {
        objects.push(o.model.scene_object(o.render_id, p.pose(o.body)));
    }
    for f in &sim.world.fixtures {
        objects.push(SceneObject {
            id: f.id,
            pose: f.pose,
            parts: vec![Part::new(
                Geometry::Cuboid {
                    half_extents: f.half_extents,
                },
                if f.wire {
                    wire_material()
                } else {
                    box_material()
                },
            )],
        });
    }
    // The arm from its colliders, as they are.
    let mut parts = Vec::new();
    let arm = &sim.world.arm;
    let finger_bodies: Vec<_> = arm.fingers.iter().map(|f| f.body).collect();
    for &b in std::iter::once(&arm.base)
        .chain(&arm.links)
        .chain(&finger_bodies)
    {
        let Some(body) = p.bodies.get(b) else {
            continue;
        };
        let material = if finger_bodies.contains(&b) {
            finger_material()
        } else {
            arm_material()
        };
        for &c in body.colliders() {
            let Some(col) = p.colliders.get(c) else {
                continue;
            };
            if col.collision_groups().memberships.is_empty() {
                continue;
            }
            let pose = convert::to_pose(col.position());
            let shape = col.shape();
            if let Some(cap) = shape.as_capsule() {
                let a = pose * convert::to_point(cap.segment.a);
                let bb = pose * convert::to_point(cap.segment.b);
                let r = cap.radius as f64;
                parts.push(
                    Part::new(Geometry::Ball { radius: r }, material.clone())
                        .at(Isometry3::translation(a.x, a.y, a.z)),
                );
                parts.push(
                    Part::new(Geometry::Ball { radius: r }, material.clone())
                        .at(Isometry3::translation(bb.x, bb.y, bb.z)),
                );
                let axis = bb - a;
                if axis.norm() > 1e-6 {
                    let rot = UnitQuaternion::rotation_between(&Vector3::z(), &axis)
                        .unwrap_or_else(|| {
                            UnitQuaternion::from_axis_angle(
                                &Vector3::x_axis(),
                                std::f64::consts::PI,
                            )
                        });
                    let mid = nalgebra_center(&a, &bb);
                    parts.push(
                        Part::new(
                            Geometry::Cylinder {
                                half_height: axis.norm() / 2.0,
                                radius: r,
                            },
                            material.clone(),
                        )
                        .at(Isometry3::from_parts(Translation3::from(mid.coords), rot)),
                    );
                }
            } else if let Some(cub) = shape.as_cuboid() {
                parts.push(
                    Part::new(
                        Geometry::Cuboid {
                            half_extents: convert::to_vector(cub.half_extents),
                        },
                        material.clone(),
                    )
                    .at(pose),
                );
            }
        }
    }
    objects.push(SceneObject {
        id: ARM_ID,
        pose: Isometry3::identity(),
        parts,
    });
    let centre = Point3::new(t.centre_xy[0], t.centre_xy[1], t.top_z);
    Scene {
        objects,
        table: Some(Table {
            id: TABLE_ID,
            height: t.top_z,
            centre: t.centre_xy,
            half_size: [t.size_xy[0] / 2.0, t.size_xy[1] / 2.0],
            material: table_material(),
        }),
        lights: vec![
            Light::Rect {
                centre: centre + Vector3::new(0.1, 0.2, 1.4),
                half_u: Vector3::new(0.25, 0.0, 0.0),
                half_v: Vector3::new(0.0, -0.25, 0.0),
                colour: Rgb::new(1.0, 0.98, 0.95),
                intensity: 1.6,
            },
            Light::Point {
                position: centre + Vector3::new(0.6, -0.8, 0.9),
                colour: Rgb::new(0.95, 0.97, 1.0),
                intensity: 0.5,
            },
        ],
        ambient: Rgb::grey(0.12),
        background: render::Background::default(),
    }
}

fn nalgebra_center(a: &Point3<f64>, b: &Point3<f64>) -> Point3<f64> {
    Point3::from((a.coords + b.coords) / 2.0)
}

/// A viewpoint for snapshots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub eye: Point3<f64>,
    pub target: Point3<f64>,
    pub width: u32,
    pub height: u32,
    pub horizontal_fov_deg: f64,
}

impl View {
    /// From the front right, above the table, looking at the target object.
    pub fn default_for(sim: &Sim) -> View {
        let target = sim
            .object_pose(0)
            .map_or(Point3::origin(), |p| Point3::from(p.translation.vector));
        let r = crate::world::reach(sim.robot());
        View {
            eye: target + Vector3::new(0.9, -1.1, 0.8) * r,
            target: target + Vector3::new(-0.2 * r, 0.0, 0.25 * r),
            width: 480,
            height: 360,
            horizontal_fov_deg: 50.0,
        }
    }

    pub fn camera(&self) -> Result<PinholeCamera, SimError> {
        Ok(PinholeCamera::look_at(
            Intrinsics::from_fov(
                self.width,
                self.height,
                self.horizontal_fov_deg.to_radians(),
            ),
            self.eye,
            self.target,
            Vector3::z(),
        )?)
    }
}

/// Renders the scene from `view`.
pub fn snapshot(
    sim: &Sim,
    view: &View,
    options: &RenderOptions,
) -> Result<image::RgbImage, SimError> {
    let s = scene(sim);
    Ok(render::render(&s, &view.camera()?, options)?.rgb)
}

/// Writes a PNG.
pub fn save_png(img: &image::RgbImage, path: &Path) -> Result<(), SimError> {
    img.save(path).map_err(|e| SimError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Writes frames as an animated GIF, `delay_ms` per frame, looping.
pub fn save_gif(frames: &[image::RgbImage], path: &Path, delay_ms: u32) -> Result<(), SimError> {
    let io = |e: &dyn std::fmt::Display| SimError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let file = std::fs::File::create(path).map_err(|e| io(&e))?;
    let mut enc = image::codecs::gif::GifEncoder::new_with_speed(std::io::BufWriter::new(file), 10);
    enc.set_repeat(image::codecs::gif::Repeat::Infinite)
        .map_err(|e| io(&e))?;
    for f in frames {
        let rgba = image::DynamicImage::ImageRgb8(f.clone()).to_rgba8();
        let frame =
            image::Frame::from_parts(rgba, 0, 0, image::Delay::from_numer_denom_ms(delay_ms, 1));
        enc.encode_frame(frame).map_err(|e| io(&e))?;
    }
    Ok(())
}

/// What one configured camera sees at one instant, captured from the
/// simulation and rendered later (possibly on another thread, while the
/// physics goes on): the scene as it was, the camera posed from the arm as
/// it was, and the frame's time and noise seed.
#[derive(Debug, Clone)]
pub struct CameraCapture {
    scene: Scene,
    camera: PinholeCamera,
    name: String,
    stereo_baseline: Option<f64>,
    utime: i64,
    seed: u64,
}

impl CameraCapture {
    /// The camera `cam` at the simulation's current state; `frame` numbers
    /// the frame (it seeds the frame's noise).
    pub fn new(sim: &Sim, cam: &CameraConfig, frame: u64) -> Result<CameraCapture, SimError> {
        let q = sim.joint_positions();
        Ok(CameraCapture {
            scene: scene(sim),
            camera: sim.robot().camera(&cam.name, &q)?,
            name: cam.name.clone(),
            stereo_baseline: cam
                .stereo
                .then(|| cam.baseline.unwrap_or(DEFAULT_STEREO_BASELINE)),
            utime: sim.utime(),
            seed: sim.options().world.seed ^ frame.wrapping_mul(0x9e37_79b9_7f4a_7c15),
        })
    }

    /// Simulated time of the capture, microseconds.
    pub fn utime(&self) -> i64 {
        self.utime
    }

    /// The RGB image, and for a stereo camera also its depth image
    /// (FORMAT_DEPTH_F32, same camera model, same utime) before it.
    pub fn render(&self) -> Result<Vec<image_t>, SimError> {
        let rendered = render::render(&self.scene, &self.camera, &camera_options(self.seed))?;
        let model = self.camera.to_lcm();
        let (w, h) = (rendered.rgb.width(), rendered.rgb.height());
        let rgb = rendered.rgb.as_raw().clone();
        // A stereo camera's depth goes out before its colour image (same
        // camera and utime), so that a detector has it when the colour image
        // it belongs to arrives (`nodes::detector`).
        let mut out = Vec::new();
        if let Some(baseline) = self.stereo_baseline {
            let fx = self.camera.intrinsics().fx;
            let depth = stereo_depth(&self.scene, &rendered, fx, baseline, self.seed);
            let bytes: Vec<u8> = depth.iter().flat_map(|d| d.to_le_bytes()).collect();
            out.push(image_t {
                utime: self.utime,
                camera: self.name.clone(),
                width: w as i32,
                height: h as i32,
                row_stride: (w * 4) as i32,
                pixel_format: image_t::FORMAT_DEPTH_F32,
                camera_model: model.clone(),
                num_bytes: bytes.len() as i32,
                data: bytes,
            });
        }
        out.push(image_t {
            utime: self.utime,
            camera: self.name.clone(),
            width: w as i32,
            height: h as i32,
            row_stride: (w * 3) as i32,
            pixel_format: image_t::FORMAT_RGB8,
            camera_model: model,
            num_bytes: rgb.len() as i32,
            data: rgb,
        });
        Ok(out)
    }
}

/// Images of one configured camera at the current state (see
/// [`CameraCapture::render`]).
pub fn camera_images(sim: &Sim, cam: &CameraConfig, frame: u64) -> Result<Vec<image_t>, SimError> {
    CameraCapture::new(sim, cam, frame)?.render()
}

/// Stereo depth as a Bumblebee-class camera measures it: no depth on
/// transparent and mirror-like surfaces (no stable correspondence) nor on
/// textureless patches (nothing to match), and elsewhere the exact depth
/// plus noise that grows with the square of the distance.
pub fn stereo_depth(
    scene: &Scene,
    rendered: &render::Rendered,
    fx: f64,
    baseline: f64,
    seed: u64,
) -> Vec<f32> {
    let (w, h) = (
        rendered.rgb.width() as usize,
        rendered.rgb.height() as usize,
    );
    // Objects whose surfaces defeat matching.
    let mut bad_ids = Vec::new();
    for o in &scene.objects {
        if o.parts
            .iter()
            .any(|p| p.material.transparency > 0.05 || p.material.reflectivity > 0.5)
        {
            bad_ids.push(o.id);
        }
    }
    // Luminance and its windowed standard deviation via integral images.
    let lum: Vec<f64> = rendered
        .rgb
        .pixels()
        .map(|p| (0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64) / 255.0)
        .collect();
    let mut s1 = vec![0.0f64; (w + 1) * (h + 1)];
    let mut s2 = vec![0.0f64; (w + 1) * (h + 1)];
    for y in 0..h {
        for x in 0..w {
            let v = lum[y * w + x];
            let i = (y + 1) * (w + 1) + x + 1;
            s1[i] = v + s1[i - 1] + s1[i - (w + 1)] - s1[i - (w + 1) - 1];
            s2[i] = v * v + s2[i - 1] + s2[i - (w + 1)] - s2[i - (w + 1) - 1];
        }
    }
    let r = TEXTURE_WINDOW / 2;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let depth = rendered.depth.as_slice();
    let ids = rendered.ids.as_slice();
    let mut out = vec![f32::NAN; w * h];
    for y in 0..h {
        for x in 0..w {
            // Draw the noise for every pixel so the sequence does not
            // depend on where the holes are.
            let (u1, u2): (f64, f64) = (rng.gen_range(f64::EPSILON..1.0), rng.gen());
            let n = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            let i = y * w + x;
            let z = depth[i] as f64;
            if !z.is_finite() || bad_ids.contains(&ids[i]) {
                continue;
            }
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
            let at = |xx: usize, yy: usize| yy * (w + 1) + xx;
            let area = ((x1 - x0) * (y1 - y0)) as f64;
            let sum = s1[at(x1, y1)] - s1[at(x0, y1)] - s1[at(x1, y0)] + s1[at(x0, y0)];
            let sq = s2[at(x1, y1)] - s2[at(x0, y1)] - s2[at(x1, y0)] + s2[at(x0, y0)];
            let var = (sq / area - (sum / area).powi(2)).max(0.0);
            if var.sqrt() < TEXTURE_THRESHOLD {
                continue;
            }
            let sigma = z * z * DISPARITY_SIGMA / (fx * baseline);
            out[i] = (z + sigma * n) as f32;
        }
    }
    out
}
