//! Object models with grasp labels, for the synthetic training set (paper
//! Sec. 3.2, Fig. 3) and the simulator's pick tests (Table 1).
//!
//! * [`ObjectClass`]: procedural, parameterised models of the five training
//!   classes (mug, martini glass, whiteboard eraser, book, pencil) and the
//!   novel test objects; `class.sample(&mut rng)` draws an instance.
//! * [`load_model`]: user meshes from OBJ or STL with an optional JSON
//!   sidecar (scale, density or mass, grasp labels).
//! * [`physics`]: mass, centre of mass and inertia from closed meshes;
//!   VHACD convex decompositions cached on disk; stable resting poses.
//! * [`scene`]: a random labelled scene for a seed (object, table, clutter,
//!   lights, camera), the labels projected into the image with visibility.
//!
//! # Frames and label conventions
//!
//! An object's frame has z up in its first resting pose, with the object
//! standing on z = 0 and centred near the origin. A [`GraspLabel`] is a
//! short segment (or a point: both ends equal) on the centre line of the
//! part to grasp, with `radius` the distance from that line to the surface.
//! `approach` is the direction the gripper moves in to reach the label (it
//! points into the object), `closing` is the axis along which the two
//! fingers close (sign irrelevant, perpendicular to `approach`). Parts that
//! are round about an axis (a pencil, a stem) set `round_about`: the grasp
//! may turn freely about it. In the image (see
//! [`scene::ImageLabel::angle`]) the grasp angle θ is the direction the
//! fingers close along, measured from the image +u axis towards +v, modulo π
//! (the paper's Appendix represents it as (cos 2θ, sin 2θ)); for round parts
//! it is perpendicular to the projected axis.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Unit, UnitQuaternion, Vector3};
use render::{Material, Mesh, Part, SceneObject};

mod classes;
pub mod fixtures;
pub mod font;
mod io;
pub mod meshgen;
pub mod physics;
pub mod scene;
pub mod sheet;

pub use classes::{ObjectClass, Table1Half, UnknownClass, TABLE2_OVERALL_SUCCESS_RATE};
pub use io::{load_model, LoadError, Sidecar, SidecarGrasp};

/// A round part's axis within about 17 degrees of vertical stands upright.
const UPRIGHT_AXIS_SIN: f64 = 0.3;
/// A closing axis more than 60 degrees from horizontal closes vertically.
const VERTICAL_CLOSING_COS: f64 = 0.5;

/// How far past a part's surface a grasp centred there still holds it:
/// the paper's gripper "can tolerate about 0.5cm error in positioning"
/// (Sec. 3.2), and its successful grasp region extends that much past the
/// surface.
pub const GRASP_COMPLIANCE_M: f64 = 0.005;

/// A grasp label in the object frame. See the crate docs for conventions.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspLabel {
    /// One end of the labelled segment on the part's centre line.
    pub a: Point3<f64>,
    /// The other end (equal to `a` for a point label).
    pub b: Point3<f64>,
    /// Distance from the centre line to the part's surface, metres.
    pub radius: f64,
    /// Direction the gripper travels towards the label (into the object).
    pub approach: Unit<Vector3<f64>>,
    /// Axis along which the fingers close.
    pub closing: Unit<Vector3<f64>>,
    /// The part is round about this axis: any rotation of the gripper
    /// about it is as good.
    pub round_about: Option<Unit<Vector3<f64>>>,
}

impl GraspLabel {
    /// A label on a segment with explicit gripper directions.
    pub fn segment(
        a: Point3<f64>,
        b: Point3<f64>,
        radius: f64,
        approach: Vector3<f64>,
        closing: Vector3<f64>,
    ) -> Self {
        Self {
            a,
            b,
            radius,
            approach: Unit::new_normalize(approach),
            closing: Unit::new_normalize(closing),
            round_about: None,
        }
    }

    /// A label on a round part (a pencil body, a stem): the segment lies on
    /// the part's axis; the default gripper comes from `approach`.
    pub fn round(a: Point3<f64>, b: Point3<f64>, radius: f64, approach: Vector3<f64>) -> Self {
        let axis = Unit::new_normalize(b - a);
        let approach = Unit::new_normalize(approach - axis.into_inner() * approach.dot(&axis));
        Self {
            a,
            b,
            radius,
            approach,
            closing: Unit::new_normalize(axis.cross(&approach)),
            round_about: Some(axis),
        }
    }

    /// The label's middle: the grasp point.
    pub fn centre(&self) -> Point3<f64> {
        nalgebra::center(&self.a, &self.b)
    }

    /// From the nearest point of the label's segment to `p`.
    pub fn offset_from_axis(&self, p: &Point3<f64>) -> Vector3<f64> {
        let ab = self.b - self.a;
        let t = if ab.norm_squared() > 0.0 {
            ((p - self.a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        p - (self.a + ab * t)
    }

    /// Distance from `p` to the region where a pinch grasp centred there
    /// holds the part: the part's surface about the labelled segment, plus
    /// the gripper's [`GRASP_COMPLIANCE_M`]. This is the paper's error
    /// measure for Table 1 (Sec. 3.2: "the distance of the predicted point
    /// from the closest point lying in this region"); 0 inside it.
    pub fn distance_from_region(&self, p: &Point3<f64>) -> f64 {
        (self.offset_from_axis(p).norm() - self.radius - GRASP_COMPLIANCE_M).max(0.0)
    }

    /// How far fingers closing horizontally along `azimuth` (radians from
    /// the frame's +x towards +y) are from closing as this label says, in
    /// [0, pi/2]; directions count modulo pi, the fingers being symmetric.
    /// A round part is closed on across its axis, so any direction across
    /// the axis's horizontal projection is right, and every one is for an
    /// upright part. `None` when the label closes (nearly) vertically: no
    /// horizontal direction is then right or wrong.
    pub fn horizontal_closing_error(&self, azimuth: f64) -> Option<f64> {
        let wanted = match self.round_about {
            Some(axis) => {
                let flat = Vector3::new(axis.x, axis.y, 0.0);
                if flat.norm() < UPRIGHT_AXIS_SIN {
                    return Some(0.0);
                }
                Vector3::z().cross(&flat)
            }
            None => {
                let flat = Vector3::new(self.closing.x, self.closing.y, 0.0);
                if flat.norm() < VERTICAL_CLOSING_COS {
                    return None;
                }
                flat
            }
        };
        let off = (wanted.y.atan2(wanted.x) - azimuth).rem_euclid(std::f64::consts::PI);
        Some(off.min(std::f64::consts::PI - off))
    }

    /// The label carried all the way round the object frame's z axis, for
    /// a part that is round about it (a tape roll's wall, a bowl's rim, a
    /// coil): `segments` chords of the circle through the label's centre,
    /// each with the label's radius and its gripper directions turned with
    /// it. Every azimuth of such a part is as good a grasp as the one
    /// labelled, so the region a pinch grasp holds (the paper's measure of
    /// error, Sec. 3.2) is the whole ring. A round label's axis becomes
    /// its chord.
    pub fn around_z(&self, segments: usize) -> Vec<GraspLabel> {
        let segments = segments.max(3);
        let half = std::f64::consts::PI / segments as f64;
        let c = self.centre();
        (0..segments)
            .map(|k| {
                let turn =
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2.0 * half * k as f64);
                let a = turn * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -half) * c;
                let b = turn * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), half) * c;
                GraspLabel {
                    a,
                    b,
                    radius: self.radius,
                    approach: turn * self.approach,
                    closing: turn * self.closing,
                    round_about: self.round_about.and_then(|_| Unit::try_new(b - a, 1e-12)),
                }
            })
            .collect()
    }

    /// The same label in another frame (`iso` maps this frame to that one).
    pub fn transformed(&self, iso: &Isometry3<f64>) -> GraspLabel {
        GraspLabel {
            a: iso * self.a,
            b: iso * self.b,
            radius: self.radius,
            approach: iso.rotation * self.approach,
            closing: iso.rotation * self.closing,
            round_about: self.round_about.map(|r| iso.rotation * r),
        }
    }
}

/// One rigid piece of a model with its own look and density.
#[derive(Debug, Clone)]
pub struct ModelPart {
    pub name: String,
    /// In the object frame.
    pub mesh: Arc<Mesh>,
    pub material: Material,
    /// kg/m³.
    pub density: f64,
}

/// A way the object rests on a table: rotate the object frame by
/// `rotation`, then lower it onto the table. `weight` is the relative
/// probability of the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestingPose {
    pub rotation: UnitQuaternion<f64>,
    pub weight: f64,
}

impl RestingPose {
    pub fn upright() -> Self {
        Self {
            rotation: UnitQuaternion::identity(),
            weight: 1.0,
        }
    }

    /// A pose rotated about a horizontal or vertical axis, with a weight.
    pub fn about(axis: Vector3<f64>, angle: f64, weight: f64) -> Self {
        Self {
            rotation: UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), angle),
            weight,
        }
    }
}

/// An object instance: geometry, looks, grasp labels, resting poses.
#[derive(Debug, Clone)]
pub struct ObjectModel {
    /// E.g. "mug" or the file stem of a user mesh.
    pub name: String,
    /// The procedural class, `None` for user meshes.
    pub class: Option<ObjectClass>,
    pub parts: Vec<ModelPart>,
    pub grasps: Vec<GraspLabel>,
    /// At least one.
    pub resting: Vec<RestingPose>,
    /// If set, the total mass in kg (densities are scaled to match).
    pub mass: Option<f64>,
}

impl ObjectModel {
    /// All parts as one mesh in the object frame (for physics).
    pub fn combined_mesh(&self) -> Result<Mesh, render::MeshError> {
        let parts: Vec<(&Mesh, Isometry3<f64>)> = self
            .parts
            .iter()
            .map(|p| (p.mesh.as_ref(), Isometry3::identity()))
            .collect();
        Mesh::merged(&parts)
    }

    /// Axis-aligned bounds of all parts in the object frame.
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        let mut lo = Point3::from(Vector3::repeat(f64::INFINITY));
        let mut hi = Point3::from(Vector3::repeat(f64::NEG_INFINITY));
        for p in &self.parts {
            let (a, b) = p.mesh.bounds();
            lo = lo.inf(&a);
            hi = hi.sup(&b);
        }
        (lo, hi)
    }

    /// The renderer's view of this object at `pose` (object to base).
    pub fn scene_object(&self, id: u32, pose: Isometry3<f64>) -> SceneObject {
        SceneObject {
            id,
            pose,
            parts: self
                .parts
                .iter()
                .map(|p| Part::new(render::Geometry::Mesh(p.mesh.clone()), p.material.clone()))
                .collect(),
        }
    }

    /// The pose (object to base) that sets the object down in resting pose
    /// `resting` (index into [`ObjectModel::resting`], clamped), turned by
    /// `yaw` about the vertical, with its lowest point on the plane
    /// z = `table_height` and its bounding-box centre over `(x, y)`.
    pub fn pose_on_table(
        &self,
        resting: usize,
        yaw: f64,
        x: f64,
        y: f64,
        table_height: f64,
    ) -> Isometry3<f64> {
        let r = self
            .resting
            .get(resting.min(self.resting.len().saturating_sub(1)))
            .map_or(UnitQuaternion::identity(), |p| p.rotation);
        let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * r;
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in &self.parts {
            for v in p.mesh.positions() {
                let q = rot * v.coords;
                lo = lo.inf(&q);
                hi = hi.sup(&q);
            }
        }
        let centre = (lo + hi) / 2.0;
        Isometry3::from_parts(
            nalgebra::Translation3::new(x - centre.x, y - centre.y, table_height - lo.z),
            rot,
        )
    }

    /// A random resting pose (by weight) and yaw, placed over (x, y).
    pub fn random_pose_on_table(
        &self,
        rng: &mut impl rand::Rng,
        x: f64,
        y: f64,
        table_height: f64,
    ) -> Isometry3<f64> {
        let total: f64 = self.resting.iter().map(|p| p.weight.max(0.0)).sum();
        let mut pick = rng.gen_range(0.0..1.0) * total;
        let mut index = 0;
        for (i, p) in self.resting.iter().enumerate() {
            index = i;
            pick -= p.weight.max(0.0);
            if pick < 0.0 {
                break;
            }
        }
        let yaw = rng.gen_range(0.0..std::f64::consts::TAU);
        self.pose_on_table(index, yaw, x, y, table_height)
    }

    /// A convex decomposition of the whole object (all parts as one mesh)
    /// for physics, through the on-disk cache in `cache_dir` (see
    /// [`physics::convex_decomposition_cached`]; [`physics::default_cache_dir`]
    /// is a good default).
    pub fn convex_decomposition(
        &self,
        params: &physics::DecompositionParams,
        cache_dir: &std::path::Path,
    ) -> Result<(physics::ConvexDecomposition, physics::CacheStatus), physics::PhysicsError> {
        physics::convex_decomposition_cached(&self.combined_mesh()?, params, cache_dir)
    }

    /// Mass properties of the whole object in its frame (parts' densities,
    /// scaled to [`ObjectModel::mass`] if that is set).
    pub fn mass_properties(&self) -> Result<physics::MassProperties, physics::PhysicsError> {
        let mut total = physics::MassProperties::zero();
        for p in &self.parts {
            let mp = physics::mass_properties(&p.mesh, p.density).map_err(|e| {
                physics::PhysicsError::Part {
                    part: p.name.clone(),
                    source: Box::new(e),
                }
            })?;
            total = total.combined(&mp);
        }
        match self.mass {
            Some(m) if total.mass > 0.0 => Ok(total.scaled_to_mass(m)),
            _ => Ok(total),
        }
    }
}

/// Heights above the table of the grasp labels of `classes`, each sampled
/// `per_class` times in a random resting pose (as the training scenes
/// place them), metres. The data for the locator's height prior (Sec.
/// 3.4's P(y_j = 1)): where on a table grasp points are found.
pub fn grasp_heights(classes: &[ObjectClass], per_class: usize, seed: u64) -> Vec<f64> {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut heights = Vec::new();
    for class in classes {
        for _ in 0..per_class {
            let model = class.sample(&mut rng);
            let pose = model.random_pose_on_table(&mut rng, 0.0, 0.0, 0.0);
            heights.extend(model.grasps.iter().map(|g| (pose * g.centre()).z));
        }
    }
    heights
}
