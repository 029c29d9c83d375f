//! Random labelled scenes for the synthetic training set (paper Sec. 3.2):
//! one object of a random class with random parameters in a random resting
//! pose on a textured table, background clutter, random lights and a
//! wrist-camera-like view; the grasp labels in the base frame and, after
//! rendering, in the image with their visibility and grasp angle.
//!
//! Object ids in the id image: [`render::BACKGROUND_ID`] (0) for nothing,
//! [`TABLE_ID`] for the table, [`OBJECT_ID`] for the labelled object, and
//! [`FIRST_CLUTTER_ID`] onwards for clutter.

use std::f64::consts::{PI, TAU};

use camera::{Intrinsics, PinholeCamera};
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use render::{
    Background, Geometry, Light, Mapping, Material, Part, RenderOptions, Rendered, Rgb, Scene,
    SceneObject, Table, Texture,
};

use crate::{font, GraspLabel, ObjectClass, ObjectModel};

pub const TABLE_ID: u32 = 1;
pub const OBJECT_ID: u32 = 2;
pub const FIRST_CLUTTER_ID: u32 = 3;

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("no object classes given, expected at least one")]
    NoClasses,
    #[error("invalid scene options: {0}")]
    BadOptions(String),
    #[error("camera: {0}")]
    Camera(#[from] camera::CameraError),
    #[error("render: {0}")]
    Render(#[from] render::RenderError),
}

/// Ranges the random scenes are drawn from. Angles in degrees, lengths in
/// metres; each range is (low, high), inclusive of low.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneOptions {
    pub width: u32,
    pub height: u32,
    /// Horizontal field of view.
    pub fov_degrees: (f64, f64),
    /// Camera centre to the object's centre (a wrist camera: 0.3-0.8 m).
    /// Raised for large objects so that they fit in the view.
    pub distance: (f64, f64),
    /// Viewing direction's elevation above the table plane.
    pub elevation_degrees: (f64, f64),
    /// Camera roll about its optical axis (wrist rotation).
    pub roll_degrees: (f64, f64),
    /// Number of clutter objects (inclusive range).
    pub clutter: (u32, u32),
    /// Height of the table top in the base frame.
    pub table_height: f64,
}

impl Default for SceneOptions {
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            fov_degrees: (45.0, 65.0),
            distance: (0.3, 0.8),
            elevation_degrees: (35.0, 85.0),
            roll_degrees: (-45.0, 45.0),
            clutter: (0, 4),
            table_height: 0.0,
        }
    }
}

impl SceneOptions {
    fn validate(&self) -> Result<(), SceneError> {
        let bad = |s: String| Err(SceneError::BadOptions(s));
        if self.width == 0
            || self.height == 0
            || self.width > render::MAX_IMAGE_SIDE
            || self.height > render::MAX_IMAGE_SIDE
        {
            return bad(format!(
                "image size {}x{}, expected 1..={} pixels per side",
                self.width,
                self.height,
                render::MAX_IMAGE_SIDE
            ));
        }
        let range = |name: &str, (lo, hi): (f64, f64), min: f64, max: f64| {
            if lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi && hi <= max {
                Ok(())
            } else {
                Err(SceneError::BadOptions(format!(
                    "{name} range ({lo}, {hi}), expected {min} <= low <= high <= {max}"
                )))
            }
        };
        range("fov_degrees", self.fov_degrees, 1.0, 170.0)?;
        range("distance", self.distance, 0.01, 100.0)?;
        range("elevation_degrees", self.elevation_degrees, 1.0, 89.0)?;
        range("roll_degrees", self.roll_degrees, -180.0, 180.0)?;
        if self.clutter.0 > self.clutter.1 || self.clutter.1 > 32 {
            return bad(format!(
                "clutter range {:?}, expected low <= high <= 32",
                self.clutter
            ));
        }
        if !self.table_height.is_finite() {
            return bad(format!(
                "table height {}, expected a finite number",
                self.table_height
            ));
        }
        Ok(())
    }
}

/// A scene with one labelled object.
#[derive(Debug, Clone)]
pub struct LabelledScene {
    pub seed: u64,
    pub scene: Scene,
    pub camera: PinholeCamera,
    /// The labelled object (its class, if procedural, is `model.class`).
    pub model: ObjectModel,
    /// Object frame to base frame.
    pub object_pose: Isometry3<f64>,
    /// The model's grasp labels in the base frame.
    pub grasps: Vec<GraspLabel>,
}

/// Whether a label can be seen in the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Visibility {
    /// The camera ray to the label's centre first meets an opaque surface
    /// (or the object's own surface) within the label's grasp region:
    /// `radius` plus [`GRASP_MARGIN`] of the labelled segment. Transparent
    /// surfaces on the way (a martini glass's bowl in front of its stem) do
    /// not hide it.
    Visible,
    /// Something opaque and outside the grasp region comes first: another
    /// object, or another part of the same one (a mug's body in front of
    /// its handle). Such labels are not positives.
    Occluded,
    OutOfImage,
    BehindCamera,
}

/// How far past the part's surface the grasp region reaches, metres (the
/// paper's gripper tolerates about 0.5 cm, Sec. 3.1).
pub const GRASP_MARGIN: f64 = 0.005;

/// A grasp label as seen in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageLabel {
    /// Index into [`LabelledScene::grasps`].
    pub index: usize,
    /// Pixel coordinates of the label's centre (grasp point).
    pub centre: Point2<f64>,
    /// Pixel coordinates of the segment's ends (equal for point labels).
    pub ends: [Point2<f64>; 2],
    /// Camera-frame z of the label centre, metres.
    pub depth: f64,
    pub visibility: Visibility,
    /// Grasp angle θ in [0, π): the image direction along which the fingers
    /// close, from +u towards +v. For round parts, perpendicular to the
    /// projected axis.
    pub angle: f64,
    /// False when the direction that defines θ points nearly along the
    /// viewing ray (θ is then ill-defined), or when the fingers close
    /// vertically (across a flat book's thickness): the Appendix's θ is the
    /// wrist's turn about the vertical, which no such grasp has, and as a
    /// training target it would pull every edge's angle towards the image's
    /// vertical.
    pub angle_reliable: bool,
}

impl ImageLabel {
    /// The paper's orientation target (cos 2θ, sin 2θ) (Appendix).
    pub fn angle_vector(&self) -> [f64; 2] {
        [(2.0 * self.angle).cos(), (2.0 * self.angle).sin()]
    }
}

/// A rendered labelled scene.
#[derive(Debug, Clone)]
pub struct Sample {
    pub scene: LabelledScene,
    pub rendered: Rendered,
    pub labels: Vec<ImageLabel>,
}

/// The random labelled scene for `seed`: a class drawn from `classes`, a
/// random instance, pose, camera, lights, table and clutter.
pub fn labelled_scene(
    seed: u64,
    classes: &[ObjectClass],
    opts: &SceneOptions,
) -> Result<LabelledScene, SceneError> {
    if classes.is_empty() {
        return Err(SceneError::NoClasses);
    }
    opts.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let class = classes[rng.gen_range(0..classes.len())];
    let model = class.sample(&mut rng);
    build(seed, &mut rng, model, opts)
}

/// Like [`labelled_scene`] for a given model (e.g. a user mesh).
pub fn labelled_scene_with_model(
    seed: u64,
    model: ObjectModel,
    opts: &SceneOptions,
) -> Result<LabelledScene, SceneError> {
    opts.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    build(seed, &mut rng, model, opts)
}

/// [`labelled_scene`], rendered, with its image labels.
pub fn render_sample(
    seed: u64,
    classes: &[ObjectClass],
    scene_opts: &SceneOptions,
    render_opts: &RenderOptions,
) -> Result<Sample, SceneError> {
    let scene = labelled_scene(seed, classes, scene_opts)?;
    let rendered = scene.render(render_opts)?;
    let labels = scene.image_labels()?;
    Ok(Sample {
        scene,
        rendered,
        labels,
    })
}

fn build(
    seed: u64,
    rng: &mut ChaCha8Rng,
    model: ObjectModel,
    opts: &SceneOptions,
) -> Result<LabelledScene, SceneError> {
    let h = opts.table_height;
    let (x, y) = (rng.gen_range(-0.03..0.03), rng.gen_range(-0.03..0.03));
    let object_pose = model.random_pose_on_table(rng, x, y, h);
    let (lo, hi) = world_bounds(&model, &object_pose);
    let centre = nalgebra::center(&lo, &hi);
    let size = (hi - lo).norm();

    // Camera: look at the object from a random direction above the table.
    let fov = rng
        .gen_range(opts.fov_degrees.0..=opts.fov_degrees.1)
        .to_radians();
    let intrinsics = Intrinsics::from_fov(opts.width, opts.height, fov);
    let vfov = 2.0 * ((fov / 2.0).tan() * opts.height as f64 / opts.width as f64).atan();
    // Far enough that the bounding sphere fits the shorter image side.
    let fit = size / 2.0 / (vfov / 2.0).sin() * 1.05;
    let d_lo = opts.distance.0.max(fit).min(opts.distance.1.max(fit));
    let d_hi = opts.distance.1.max(d_lo);
    let dist = rng.gen_range(d_lo..=d_hi);
    let elev = rng
        .gen_range(opts.elevation_degrees.0..=opts.elevation_degrees.1)
        .to_radians();
    let azim = rng.gen_range(0.0..TAU);
    let target = centre
        + Vector3::new(
            rng.gen_range(-0.15..0.15) * size,
            rng.gen_range(-0.15..0.15) * size,
            0.0,
        );
    let view_dir = Vector3::new(elev.cos() * azim.cos(), elev.cos() * azim.sin(), elev.sin());
    let eye = target + view_dir * dist;
    let cam = PinholeCamera::look_at(intrinsics, eye, target, Vector3::z())?;
    let roll = rng
        .gen_range(opts.roll_degrees.0..=opts.roll_degrees.1)
        .to_radians();
    let pose = cam.pose() * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
    let camera = PinholeCamera::new(intrinsics, pose)?;

    let footprint = ((hi.x - lo.x).hypot(hi.y - lo.y)) / 2.0;
    let top = TableTop::random(rng, footprint);
    let mut objects = vec![model.scene_object(OBJECT_ID, object_pose)];
    let away = -Vector3::new(azim.cos(), azim.sin(), 0.0);
    let n_clutter = rng.gen_range(opts.clutter.0..=opts.clutter.1);
    for k in 0..n_clutter {
        let id = FIRST_CLUTTER_ID + k;
        if let Some(o) = clutter(rng, id, &centre, footprint, &away, h, &top) {
            objects.push(o);
        }
    }

    let scene = Scene {
        objects,
        table: Some(table(rng, h, &top)),
        lights: lights(rng, &centre),
        ambient: {
            let a = rng.gen_range(0.06..0.2);
            Rgb::new(a, a * rng.gen_range(0.9..1.05), a * rng.gen_range(0.9..1.1))
        },
        background: {
            let wall = hsv(rng.gen(), rng.gen_range(0.0..0.3), rng.gen_range(0.4..0.85));
            // The floor beyond the table's edge, from dark to as light as
            // the simulator's.
            let floor = hsv(rng.gen(), rng.gen_range(0.0..0.3), rng.gen_range(0.2..0.8));
            Background {
                zenith: wall * 0.8,
                horizon: wall,
                ground: floor,
            }
        },
    };
    let grasps = model
        .grasps
        .iter()
        .map(|g| g.transformed(&object_pose))
        .collect();
    Ok(LabelledScene {
        seed,
        scene,
        camera,
        model,
        object_pose,
        grasps,
    })
}

fn hsv(h: f64, s: f64, v: f64) -> Rgb {
    let c = font::hsv(h, s, v);
    Rgb::from_srgb8(c[0], c[1], c[2])
}

fn world_bounds(model: &ObjectModel, pose: &Isometry3<f64>) -> (Point3<f64>, Point3<f64>) {
    let mut lo = Point3::from(Vector3::repeat(f64::INFINITY));
    let mut hi = Point3::from(Vector3::repeat(f64::NEG_INFINITY));
    for p in &model.parts {
        for v in p.mesh.positions() {
            let w = pose * v;
            lo = lo.inf(&w);
            hi = hi.sup(&w);
        }
    }
    (lo, hi)
}

/// Nearest a table's edge comes to the object's centre, metres.
const TABLE_EDGE_MARGIN: f64 = 0.12;

/// Where the table top lies around the object (at the origin).
struct TableTop {
    centre: [f64; 2],
    half_size: [f64; 2],
}

impl TableTop {
    /// Tables of many sizes with the object anywhere on them: a robot's
    /// camera near the table's edge sees the edge and the floor beyond
    /// (as STAIR 1's wrist camera does over the simulator's table), and a
    /// detector that never saw them took them for grasps.
    /// `footprint`: the object's half-diagonal, which stays on the table.
    fn random(rng: &mut ChaCha8Rng, footprint: f64) -> Self {
        let margin = TABLE_EDGE_MARGIN.max(footprint + 0.03);
        let half_size =
            [rng.gen_range(0.3..1.0), rng.gen_range(0.25..0.8)].map(|h: f64| h.max(margin));
        let mut offset = |free: f64| {
            if free > 0.0 {
                rng.gen_range(-free..free)
            } else {
                0.0
            }
        };
        Self {
            centre: [offset(half_size[0] - margin), offset(half_size[1] - margin)],
            half_size,
        }
    }

    /// Whether a footprint of `radius` at `(x, y)` lies on the table.
    fn holds(&self, x: f64, y: f64, radius: f64) -> bool {
        (x - self.centre[0]).abs() + radius <= self.half_size[0]
            && (y - self.centre[1]).abs() + radius <= self.half_size[1]
    }
}

fn table(rng: &mut ChaCha8Rng, height: f64, top: &TableTop) -> Table {
    let seed = rng.gen();
    let material = match rng.gen_range(0..10) {
        // Wood of several tones.
        0..=5 => {
            let hue = rng.gen_range(0.05..0.1);
            let light = hsv(hue, rng.gen_range(0.35..0.6), rng.gen_range(0.55..0.85));
            let dark = hsv(hue, rng.gen_range(0.5..0.75), rng.gen_range(0.25..0.5));
            Material::glossy(light, rng.gen_range(0.05..0.25), 25.0, 0.0).with_texture(
                Texture::Wood {
                    light,
                    dark,
                    scale: rng.gen_range(10.0..30.0),
                    seed,
                },
                rotated_mapping(rng, 1.0),
            )
        }
        // Laminate or stone: smooth noise.
        6..=8 => {
            let base = hsv(
                rng.gen(),
                rng.gen_range(0.0..0.25),
                rng.gen_range(0.35..0.85),
            );
            Material::glossy(base, rng.gen_range(0.05..0.3), 30.0, 0.0).with_texture(
                Texture::Noise {
                    a: base,
                    b: base * rng.gen_range(0.6..0.9),
                    scale: rng.gen_range(15.0..80.0),
                    seed,
                },
                Mapping::Uv,
            )
        }
        // A checked tablecloth.
        _ => {
            let a = hsv(rng.gen(), rng.gen_range(0.3..0.8), rng.gen_range(0.4..0.8));
            Material::matte(a).with_texture(
                Texture::Checker {
                    a,
                    b: hsv(0.0, 0.0, rng.gen_range(0.8..0.95)),
                    scale: rng.gen_range(8.0..25.0),
                },
                rotated_mapping(rng, 1.0),
            )
        }
    };
    Table {
        id: TABLE_ID,
        height,
        centre: top.centre,
        half_size: top.half_size,
        material,
    }
}

/// A planar (x, y) mapping turned by a random angle, so grain and checks
/// do not always line up with the base frame.
fn rotated_mapping(rng: &mut ChaCha8Rng, k: f64) -> Mapping {
    let a = rng.gen_range(0.0..PI);
    Mapping::Planar {
        u_axis: Vector3::new(a.cos(), a.sin(), 0.0) * k,
        v_axis: Vector3::new(-a.sin(), a.cos(), 0.0) * k,
    }
}

fn lights(rng: &mut ChaCha8Rng, centre: &Point3<f64>) -> Vec<Light> {
    let mut lights = Vec::new();
    let tint = |rng: &mut ChaCha8Rng| {
        let warm = rng.gen_range(-0.12..0.12);
        Rgb::new(1.0 + warm, 1.0, 1.0 - warm)
    };
    // A ceiling panel somewhere above: soft shadows.
    let above = rng.gen_range(0.8..1.8);
    let off = Vector3::new(rng.gen_range(-0.7..0.7), rng.gen_range(-0.7..0.7), above);
    let c = centre + off;
    let e = rng.gen_range(0.8..1.5);
    let (a, b) = (rng.gen_range(0.1..0.35), rng.gen_range(0.1..0.35));
    lights.push(Light::Rect {
        centre: c,
        half_u: Vector3::new(a, 0.0, 0.0),
        half_v: Vector3::new(0.0, -b, 0.0),
        colour: tint(rng),
        intensity: (e * off.norm_squared()) as f32,
    });
    // Zero to two lamps: hard shadows and extra highlights.
    for _ in 0..rng.gen_range(0..=2) {
        let az = rng.gen_range(0.0..TAU);
        let el = rng.gen_range(0.3..1.3f64);
        let r = rng.gen_range(0.5..1.5);
        let p = centre + Vector3::new(az.cos() * el.cos(), az.sin() * el.cos(), el.sin()) * r;
        lights.push(Light::Point {
            position: p,
            colour: tint(rng),
            intensity: (rng.gen_range(0.1..0.5) * r * r) as f32,
        });
    }
    lights
}

/// A random box or upright cylinder on the table behind the object (on the
/// far side from the camera), clear of the object's footprint.
fn clutter(
    rng: &mut ChaCha8Rng,
    id: u32,
    centre: &Point3<f64>,
    footprint: f64,
    away: &Vector3<f64>,
    table_height: f64,
    top: &TableTop,
) -> Option<SceneObject> {
    let lateral = Vector3::new(-away.y, away.x, 0.0);
    let colour = hsv(rng.gen(), rng.gen_range(0.2..0.9), rng.gen_range(0.25..0.9));
    let material = if rng.gen_bool(0.5) {
        Material::matte(colour)
    } else {
        Material::glossy(
            colour,
            rng.gen_range(0.2..0.6),
            rng.gen_range(15.0..80.0),
            rng.gen_range(0.0..0.1),
        )
    };
    let is_box = rng.gen_bool(0.6);
    let (geometry, half_h, radius) = if is_box {
        let he = Vector3::new(
            rng.gen_range(0.015..0.07),
            rng.gen_range(0.015..0.07),
            rng.gen_range(0.015..0.09),
        );
        (
            Geometry::Cuboid { half_extents: he },
            he.z,
            he.x.hypot(he.y),
        )
    } else {
        let (r, hh) = (rng.gen_range(0.015..0.05), rng.gen_range(0.02..0.1));
        (
            Geometry::Cylinder {
                half_height: hh,
                radius: r,
            },
            hh,
            r,
        )
    };
    let yaw = rng.gen_range(0.0..TAU);
    for _ in 0..12 {
        let along = rng.gen_range(0.1..0.4);
        let side = rng.gen_range(-0.3..0.3);
        let p = centre.coords + away * (footprint + radius + along) + lateral * side;
        let gap = Vector3::new(p.x - centre.x, p.y - centre.y, 0.0).norm();
        if gap > footprint + radius + 0.02 && top.holds(p.x, p.y, radius) {
            return Some(SceneObject {
                id,
                pose: Isometry3::from_parts(
                    Translation3::new(p.x, p.y, table_height + half_h),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                ),
                parts: vec![Part::new(geometry, material)],
            });
        }
    }
    None
}

impl LabelledScene {
    /// Renders the scene. The options' seed is replaced by the scene's, so
    /// a sample is a function of its seed alone.
    pub fn render(&self, opts: &RenderOptions) -> Result<Rendered, render::RenderError> {
        let opts = RenderOptions {
            seed: self.seed,
            ..opts.clone()
        };
        render::render(&self.scene, &self.camera, &opts)
    }

    /// The grasp labels projected into the image, with visibility from ray
    /// casts against the scene (see [`Visibility`]).
    pub fn image_labels(&self) -> Result<Vec<ImageLabel>, render::RenderError> {
        self.image_labels_from(&self.camera)
    }

    /// [`Self::image_labels`] as another camera would see them (another
    /// view of the same scene).
    pub fn image_labels_from(
        &self,
        cam: &PinholeCamera,
    ) -> Result<Vec<ImageLabel>, render::RenderError> {
        let grasps: Vec<(u32, GraspLabel)> =
            self.grasps.iter().map(|g| (OBJECT_ID, g.clone())).collect();
        labels_in_view(&self.scene, cam, &grasps)
    }
}

/// Grasp labels of any objects of `scene` (each with the id its object has
/// there, placed in the base frame) as `cam` sees them: a label is visible
/// when the ray to it first meets something opaque within its own object's
/// grasp region (see [`Visibility`]). [`ImageLabel::index`] indexes `grasps`.
pub fn labels_in_view(
    scene: &Scene,
    cam: &PinholeCamera,
    grasps: &[(u32, GraspLabel)],
) -> Result<Vec<ImageLabel>, render::RenderError> {
    let prepared = render::PreparedScene::new(scene)?;
    Ok(grasps
        .iter()
        .enumerate()
        .map(|(index, (object_id, g))| {
            let c = g.centre();
            let depth = cam.to_camera(&c).z;
            let proj = |p: &Point3<f64>| cam.project(p).unwrap_or(Point2::new(f64::NAN, f64::NAN));
            let (angle, angle_reliable) = image_angle(cam, g);
            let visibility = match cam.project(&c) {
                None => Visibility::BehindCamera,
                Some(px) if !cam.contains(&px) => Visibility::OutOfImage,
                Some(_) => label_visibility(&prepared, cam, *object_id, g),
            };
            ImageLabel {
                index,
                centre: proj(&c),
                ends: [proj(&g.a), proj(&g.b)],
                depth,
                visibility,
                angle,
                angle_reliable,
            }
        })
        .collect())
}

/// Distance from `p` to the segment a-b.
fn segment_distance(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let d = b - a;
    let t = if d.norm_squared() > 0.0 {
        ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - p).norm()
}

fn label_visibility(
    prepared: &render::PreparedScene<'_>,
    cam: &PinholeCamera,
    object_id: u32,
    g: &GraspLabel,
) -> Visibility {
    let c = g.centre();
    let to = c - cam.centre();
    let Some(dir) = nalgebra::Unit::try_new(to, 1e-12) else {
        return Visibility::BehindCamera;
    };
    let ray = camera::Ray {
        origin: cam.centre(),
        direction: dir,
    };
    let reach = g.radius + GRASP_MARGIN;
    for hit in prepared.cast_through(&ray, 16) {
        if hit.object_id == object_id && segment_distance(&hit.point, &g.a, &g.b) <= reach {
            return Visibility::Visible;
        }
        if hit.distance > to.norm() {
            // Past the label without meeting anything opaque.
            return Visibility::Visible;
        }
        if !hit.transparent {
            return Visibility::Occluded;
        }
    }
    Visibility::Visible
}

/// θ and whether it is well defined (see [`ImageLabel::angle`]).
fn image_angle(cam: &PinholeCamera, g: &GraspLabel) -> (f64, bool) {
    let c = g.centre();
    let (dir, perpendicular) = match g.round_about {
        Some(axis) => (axis.into_inner(), true),
        None => (g.closing.into_inner(), false),
    };
    let step = 0.01;
    let (Some(p0), Some(p1)) = (
        cam.project(&(c - dir * step)),
        cam.project(&(c + dir * step)),
    ) else {
        return (0.0, false);
    };
    let v = p1 - p0;
    let mut a = v.y.atan2(v.x);
    if perpendicular {
        a += PI / 2.0;
    }
    let angle = match a.rem_euclid(PI) {
        // rem_euclid can round up to PI itself for tiny negative inputs.
        x if x >= PI => 0.0,
        x => x,
    };
    let k = cam.intrinsics();
    let z = cam.to_camera(&c).z.max(1e-6);
    // Fronto-parallel, the 2 cm step would span this many pixels.
    let full = 2.0 * step * k.fx.min(k.fy) / z;
    let has_wrist_angle = g.horizontal_closing_error(0.0).is_some();
    (angle, v.norm() >= 0.3 * full && has_wrist_angle)
}
