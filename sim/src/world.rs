//! The physical world: the table from the robot config, scene fixtures
//! (boxes to raise objects, a dishwasher rack), the objects as dynamic
//! bodies from their convex decompositions, and the arm.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use ::nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use kinematics::Robot;
use objects::physics::DecompositionParams;
use objects::{ObjectClass, ObjectModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use crate::arm::Arm;
use crate::convert;
use crate::SimError;

/// Collision groups: the arm, the static world, objects.
pub const GROUP_ARM: Group = Group::GROUP_1;
pub const GROUP_STATIC: Group = Group::GROUP_2;
pub const GROUP_OBJECT: Group = Group::GROUP_3;

/// Object friction (ceramic, plastic, wood on rubber pads average out to
/// about this with the finger pads' 1.2).
pub const OBJECT_FRICTION: f32 = 0.6;
const STATIC_FRICTION: f32 = 0.6;
/// Natural frequency of the contact springs, Hz.
const CONTACT_HZ: f32 = 240.0;

/// Render ids: the objects get 2.. in order, fixtures 50.., the arm 100..
pub const TABLE_ID: u32 = 1;
pub const FIRST_OBJECT_ID: u32 = 2;
pub const FIRST_FIXTURE_ID: u32 = 50;
pub const ARM_ID: u32 = 100;

/// Which object to put in the scene.
#[derive(Debug, Clone, PartialEq)]
pub enum ObjectSpec {
    /// A procedural class, instance drawn from the scene seed.
    Class(ObjectClass),
    /// A user mesh (OBJ or STL, with an optional JSON sidecar).
    File(PathBuf),
}

impl FromStr for ObjectSpec {
    type Err = SimError;

    /// A class name, or a path ending in .obj or .stl.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if let Ok(c) = s.parse::<ObjectClass>() {
            return Ok(ObjectSpec::Class(c));
        }
        let lower = s.to_ascii_lowercase();
        if lower.ends_with(".obj") || lower.ends_with(".stl") {
            return Ok(ObjectSpec::File(PathBuf::from(s)));
        }
        Err(SimError::UnknownObject {
            name: s.to_string(),
            known: ObjectClass::ALL
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join(", "),
        })
    }
}

/// How many instances of a class are drawn looking for one the arm can lift.
const PAYLOAD_DRAWS: u64 = 64;

impl ObjectSpec {
    /// The model: a class instance for `seed`, or the file.
    pub fn model(&self, seed: u64) -> Result<ObjectModel, SimError> {
        match self {
            ObjectSpec::Class(c) => Ok(c.sample_seeded(seed)),
            ObjectSpec::File(p) => objects::load_model(p).map_err(|e| SimError::Object {
                name: p.display().to_string(),
                message: e.to_string(),
            }),
        }
    }

    /// [`ObjectSpec::model`] for an arm that carries at most `payload` kg.
    /// A class instance heavier than that (a large book for the Katana's
    /// 500 g) is no test of grasping, so another is drawn, from seeds derived
    /// from `seed`: the same seed still gives the same object. A file is the
    /// user's choice and is kept, with a warning.
    pub fn model_within(&self, seed: u64, payload: f64) -> Result<ObjectModel, SimError> {
        // A model whose mass cannot be computed fails later, where the
        // world builds its bodies, with the part named.
        let mass = |m: &ObjectModel| m.mass_properties().map_or(0.0, |p| p.mass);
        match self {
            ObjectSpec::Class(c) => (0..PAYLOAD_DRAWS)
                .map(|k| c.sample_seeded(seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15)))
                .find(|m| mass(m) <= payload)
                .ok_or_else(|| SimError::Object {
                    name: c.name().to_string(),
                    message: format!(
                        "none of {PAYLOAD_DRAWS} instances drawn from seed {seed} is within the arm's payload of {payload} kg"
                    ),
                }),
            ObjectSpec::File(p) => {
                let m = self.model(seed)?;
                let kg = mass(&m);
                if kg > payload {
                    tracing::warn!(
                        "{}: {kg:.3} kg is more than the arm's payload of {payload} kg; the lift will likely fault",
                        p.display()
                    );
                }
                Ok(m)
            }
        }
    }

    pub fn name(&self) -> String {
        match self {
            ObjectSpec::Class(c) => c.name().to_string(),
            ObjectSpec::File(p) => p.display().to_string(),
        }
    }
}

/// The scenes of the paper's experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SceneKind {
    /// One object on the table (Sec. 6.1, 6.5).
    Table,
    /// The object raised on a box (Sec. 6.2).
    Boxes,
    /// A dishwasher rack with the object among other items (Sec. 6.3).
    Dishwasher,
}

impl SceneKind {
    pub const ALL: [SceneKind; 3] = [SceneKind::Table, SceneKind::Boxes, SceneKind::Dishwasher];

    pub fn name(self) -> &'static str {
        match self {
            SceneKind::Table => "table",
            SceneKind::Boxes => "boxes",
            SceneKind::Dishwasher => "dishwasher",
        }
    }
}

impl FromStr for SceneKind {
    type Err = SimError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SceneKind::ALL
            .into_iter()
            .find(|k| k.name() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| SimError::UnknownScene(s.to_string()))
    }
}

/// A static box in the world (a box under the object, a rack bar).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixture {
    pub id: u32,
    /// Box centre and orientation in the base frame.
    pub pose: Isometry3<f64>,
    pub half_extents: Vector3<f64>,
    /// Wire (thin metal bar) rather than cardboard, for rendering.
    pub wire: bool,
}

/// An object in the world.
#[derive(Debug, Clone)]
pub struct SimObject {
    pub model: ObjectModel,
    pub body: RigidBodyHandle,
    pub render_id: u32,
    pub mass: f64,
}

/// Everything rapier steps.
pub struct Physics {
    pub bodies: RigidBodySet,
    pub colliders: ColliderSet,
    pub impulse_joints: ImpulseJointSet,
    pub multibodies: MultibodyJointSet,
    pub islands: IslandManager,
    pub broad_phase: BroadPhaseBvh,
    pub narrow_phase: NarrowPhase,
    pub ccd: CCDSolver,
    pub soft_bodies: SoftBodySet,
    pub pipeline: PhysicsPipeline,
    pub params: IntegrationParameters,
    pub gravity: Vector,
}

impl Physics {
    pub fn new(dt: f64, solver_iterations: usize) -> Self {
        let params = IntegrationParameters {
            dt: dt as f32,
            num_solver_iterations: solver_iterations,
            // Table-top objects are centimetres across: rapier's tolerances
            // (allowed penetration, prediction distance) scale with this,
            // and at the default metre scale small objects rock forever.
            length_unit: 0.1,
            // Recycling keeps contact points while a pair moves less than
            // a few length units: stale contacts on a moving grasp.
            contact_recycling: false,
            // Clustering merges a compound's per-piece manifolds into at
            // most four points per plane; a fork's 18 pieces then rested
            // 1.2 mm deep in the table (keys' 26, 0.5 mm), below fingertips
            // set 1 mm above it. Unclustered, both rest within 0.01 mm.
            contact_clustering: false,
            // One Gauss-Seidel sweep per iteration leaves the friction of a
            // squeezed object under-converged: scripted picks of every
            // class on seeds 1-3 slid 11 mm in the hand over a 10 s hold
            // (an eraser 7.6 mm); two sweeps, 2.6 mm (the eraser 0.0), and
            // 50 of 60 held instead of 46. Sixteen iterations of one sweep
            // slid 4.5 mm.
            num_internal_pgs_iterations: 2,
            // Contacts are springs scaled by the bodies' masses; at the
            // default 30 Hz a 20 N squeeze sinks light fingers centimetres
            // into an object. Stiffer, still stable at the solver's substeps.
            contact_softness: SpringCoefficients::new(CONTACT_HZ, 10.0),
            static_contact_softness: SpringCoefficients::new(CONTACT_HZ, 10.0),
            ..IntegrationParameters::default()
        };
        Self {
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibodies: MultibodyJointSet::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            ccd: CCDSolver::new(),
            soft_bodies: SoftBodySet::new(),
            pipeline: PhysicsPipeline::new(),
            params,
            gravity: Vector::new(0.0, 0.0, -9.81),
        }
    }

    pub fn step(&mut self) {
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibodies,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    pub fn pose(&self, h: RigidBodyHandle) -> Isometry3<f64> {
        self.bodies
            .get(h)
            .map_or(Isometry3::identity(), |b| convert::to_pose(b.position()))
    }
}

/// How to build a world.
#[derive(Debug, Clone)]
pub struct WorldOptions {
    pub scene: SceneKind,
    pub object: ObjectSpec,
    /// Seeds the object instance, its pose and the scene's layout.
    pub seed: u64,
    pub dt: f64,
    pub solver_iterations: usize,
    pub decomposition: DecompositionParams,
    pub cache_dir: PathBuf,
    /// Where the target object goes (base frame x, y); `None` derives it
    /// from the arm's reach.
    pub object_xy: Option<[f64; 2]>,
}

impl WorldOptions {
    pub fn new(scene: SceneKind, object: ObjectSpec, seed: u64) -> Self {
        Self {
            scene,
            object,
            seed,
            dt: 1.0 / 240.0,
            solver_iterations: 8,
            // Coarser than the default: physics needs the outline, not the
            // detail, and a coarse decomposition is quicker to make and step.
            decomposition: DecompositionParams {
                resolution: 48,
                concavity: 0.01,
                max_convex_hulls: 16,
            },
            cache_dir: objects::physics::default_cache_dir(),
            object_xy: None,
        }
    }
}

/// The built world.
pub struct World {
    pub physics: Physics,
    pub arm: Arm,
    pub objects: Vec<SimObject>,
    pub fixtures: Vec<Fixture>,
}

/// The arm's reach from the shoulder ([`Robot::shoulder_reach`]).
pub fn reach(robot: &Robot) -> f64 {
    robot.shoulder_reach()
}

/// Where the target object goes by default ([`Robot::work_xy`]; the planner's
/// dishwasher scene puts its rack there too).
pub fn default_object_xy(robot: &Robot) -> [f64; 2] {
    robot.work_xy()
}

fn static_box(physics: &mut Physics, f: &Fixture) {
    let he = f.half_extents;
    let c = ColliderBuilder::cuboid(he.x as f32, he.y as f32, he.z as f32)
        .position(convert::pose(&f.pose))
        .friction(STATIC_FRICTION)
        .collision_groups(InteractionGroups::new(
            GROUP_STATIC,
            Group::ALL,
            InteractionTestMode::And,
        ))
        .build();
    physics.colliders.insert(c);
}

/// Where a box of half-side `side` goes under an object at `pose`: set back
/// from the object's first grasp label, so that part overhangs the box's
/// edge and fingers can close around it from above and below. Footnote 2:
/// a book lying flat must first be slid past the edge of its support. The
/// centre of mass stays over the box, half-way from its centre to its edge.
fn box_centre_behind_grasp(model: &ObjectModel, pose: &Isometry3<f64>, side: f64) -> [f64; 2] {
    let com = model
        .mass_properties()
        .map(|m| pose * m.centre_of_mass)
        .unwrap_or_else(|_| Point3::from(pose.translation.vector));
    let Some(label) = model.grasps.first() else {
        return [com.x, com.y];
    };
    let towards = label.transformed(pose).centre() - com;
    let flat = Vector3::new(towards.x, towards.y, 0.0);
    if flat.norm() < 1e-3 {
        return [com.x, com.y];
    }
    let back = flat.normalize() * (side / 2.0);
    [com.x - back.x, com.y - back.y]
}

/// A plate as a person loads a rack (Sec. 6.3: "inserted over or between
/// the prongs"): on its edge with its faces across the slot, leaning 8 to
/// 14 degrees onto a row of tines (the middle slot, either row) or onto
/// the rack's wall (an outer slot, leaning outwards, clear of the middle
/// item). Lying flat it would not fit a slot: the tines would go through
/// it, and the rim would lie 2 cm above the rack's floor, out of any hand's
/// reach between the wires. `rack_xy` is the rack's centre, `dy` the
/// slot's offset from it, `floor` the top of the rack's floor.
fn plate_loaded_in_rack(
    model: &ObjectModel,
    rng: &mut ChaCha8Rng,
    rack_xy: [f64; 2],
    dy: f64,
    floor: f64,
) -> Isometry3<f64> {
    use objects::fixtures::{
        RACK_HALF_SIZE, RACK_TINE_HEIGHT, RACK_TINE_ROWS_Y, RACK_WALL_HEIGHT, RACK_WIRE_HALF,
    };
    let lean = rng.gen_range(8f64..14.0).to_radians();
    // Which way the top leans (+1: towards +y), and what it leans on: the
    // face of a tine row or of the wall, and how high that is.
    let (towards, support_dy, support_h) = if dy == 0.0 {
        let row = if rng.gen_bool(0.5) { 1 } else { 0 };
        let s = RACK_TINE_ROWS_Y[row].signum();
        (s, RACK_TINE_ROWS_Y[row], RACK_TINE_HEIGHT)
    } else {
        let s = dy.signum();
        (s, s * RACK_HALF_SIZE[1], RACK_WALL_HEIGHT)
    };
    let support_y = rack_xy[1] + support_dy - towards * RACK_WIRE_HALF;
    // The plate's axis (its local z) along +y, tipped by `lean` so that its
    // top goes towards +y; turned a half turn about the vertical to lean
    // towards -y.
    let half_turns = if towards > 0.0 { 0.0 } else { 1.0 };
    let rot =
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), half_turns * std::f64::consts::PI)
            * UnitQuaternion::from_axis_angle(
                &Vector3::x_axis(),
                -(std::f64::consts::FRAC_PI_2 + lean),
            );
    let points: Vec<Vector3<f64>> = model
        .parts
        .iter()
        .flat_map(|p| p.mesh.positions().iter().map(|v| rot * v.coords))
        .collect();
    let lo = points
        .iter()
        .fold(Vector3::repeat(f64::INFINITY), |a, q| a.inf(q));
    let hi = points
        .iter()
        .fold(Vector3::repeat(f64::NEG_INFINITY), |a, q| a.sup(q));
    // Below the support's top the plate stays on its side of it, a few
    // millimetres off, and tips onto it as the world starts.
    let reach = points
        .iter()
        .filter(|q| q.z - lo.z <= support_h)
        .map(|q| towards * q.y)
        .fold(f64::NEG_INFINITY, f64::max);
    let gap = 0.003;
    let ty = support_y - towards * (gap + reach);
    Isometry3::from_parts(
        Translation3::new(rack_xy[0] - (lo.x + hi.x) / 2.0, ty, floor + 0.002 - lo.z),
        rot,
    )
}

fn axis_box(id: u32, centre: Vector3<f64>, he: Vector3<f64>, wire: bool) -> Fixture {
    Fixture {
        id,
        pose: Isometry3::from_parts(Translation3::from(centre), UnitQuaternion::identity()),
        half_extents: he,
        wire,
    }
}

impl World {
    pub fn build(robot: &Robot, opts: &WorldOptions) -> Result<World, SimError> {
        if !(opts.dt.is_finite() && opts.dt > 0.0 && opts.dt <= 0.02) {
            return Err(SimError::BadOption(format!(
                "time step {} s, expected 0 < dt <= 0.02",
                opts.dt
            )));
        }
        if opts.solver_iterations == 0 || opts.solver_iterations > 64 {
            return Err(SimError::BadOption(format!(
                "{} solver iterations, expected 1..=64",
                opts.solver_iterations
            )));
        }
        let mut physics = Physics::new(opts.dt, opts.solver_iterations);
        let t = &robot.config().table;
        let table = Fixture {
            id: TABLE_ID,
            pose: Isometry3::translation(
                t.centre_xy[0],
                t.centre_xy[1],
                t.top_z - t.thickness / 2.0,
            ),
            half_extents: Vector3::new(t.size_xy[0] / 2.0, t.size_xy[1] / 2.0, t.thickness / 2.0),
            wire: false,
        };
        static_box(&mut physics, &table);

        let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
        let [x0, y0] = opts.object_xy.unwrap_or_else(|| default_object_xy(robot));
        let (x, y) = (
            x0 + rng.gen_range(-0.02..0.02),
            y0 + rng.gen_range(-0.02..0.02),
        );
        let target = opts
            .object
            .model_within(opts.seed, robot.config().driver.payload)?;

        let mut fixtures = Vec::new();
        // (model, x, y, support height, pose if already chosen)
        type Placement = (ObjectModel, f64, f64, f64, Option<Isometry3<f64>>);
        let mut placements: Vec<Placement> = Vec::new();
        match opts.scene {
            SceneKind::Table => placements.push((target, x, y, t.top_z, None)),
            SceneKind::Boxes => {
                let h = rng.gen_range(0.06..0.12);
                let top = t.top_z + h;
                let pose = target.random_pose_on_table(&mut rng, x, y, top + 0.002);
                let (lo, hi) = target.bounds();
                // Narrower than the object, so its edges overhang (Sec. 6.2).
                let side = ((hi.x - lo.x).min(hi.y - lo.y) * 0.3).clamp(0.02, 0.07);
                let centre = box_centre_behind_grasp(&target, &pose, side);
                fixtures.push(axis_box(
                    FIRST_FIXTURE_ID,
                    Vector3::new(centre[0], centre[1], t.top_z + h / 2.0),
                    Vector3::new(side, side, h / 2.0),
                    false,
                ));
                placements.push((target, x, y, top, Some(pose)));
            }
            SceneKind::Dishwasher => {
                let floor = objects::fixtures::rack_floor(t.top_z);
                for (k, b) in objects::fixtures::dishwasher_rack([x0, y0], t.top_z)
                    .into_iter()
                    .enumerate()
                {
                    let id = FIRST_FIXTURE_ID + k as u32;
                    fixtures.push(axis_box(id, b.centre, b.half_extents, true));
                }
                // Other items in the outer slots.
                let others = [ObjectClass::Mug, ObjectClass::Plate, ObjectClass::Bowl];
                let mut items = vec![(target, 0.0)];
                for (k, dy) in objects::fixtures::RACK_SLOTS_Y[1..].iter().enumerate() {
                    let c = others[rng.gen_range(0..others.len())];
                    let m = ObjectSpec::Class(c).model_within(
                        opts.seed.wrapping_add(1000 + k as u64),
                        robot.config().driver.payload,
                    )?;
                    items.push((m, *dy));
                }
                for (model, dy) in items {
                    let pose = (model.class == Some(ObjectClass::Plate))
                        .then(|| plate_loaded_in_rack(&model, &mut rng, [x0, y0], dy, floor));
                    placements.push((model, x0, y0 + dy, floor, pose));
                }
            }
        }
        for f in &fixtures {
            static_box(&mut physics, f);
        }

        let mut objects_out = Vec::new();
        for (k, (model, px, py, h, pose)) in placements.into_iter().enumerate() {
            // A small lift so the object drops onto its support instead of
            // starting in contact with it.
            let pose =
                pose.unwrap_or_else(|| model.random_pose_on_table(&mut rng, px, py, h + 0.002));
            let o = add_object(
                &mut physics,
                model,
                pose,
                FIRST_OBJECT_ID + k as u32,
                &opts.decomposition,
                &opts.cache_dir,
            )?;
            objects_out.push(o);
        }

        let home = robot.config().driver.home.clone();
        let arm = Arm::build(
            robot,
            &home,
            &mut physics.bodies,
            &mut physics.colliders,
            &mut physics.multibodies,
        )?;
        Ok(World {
            physics,
            arm,
            objects: objects_out,
            fixtures,
        })
    }
}

/// Inserts `model` at `pose` as a dynamic body with the model's mass
/// properties and a convex decomposition for contact.
pub fn add_object(
    physics: &mut Physics,
    model: ObjectModel,
    pose: Isometry3<f64>,
    render_id: u32,
    params: &DecompositionParams,
    cache_dir: &Path,
) -> Result<SimObject, SimError> {
    let err = |message: String| SimError::Object {
        name: model.name.clone(),
        message,
    };
    let mp = model.mass_properties().map_err(|e| err(e.to_string()))?;
    if !(mp.mass.is_finite() && mp.mass > 0.0) {
        return Err(err(format!(
            "mass {} kg, expected a positive mass",
            mp.mass
        )));
    }
    let shape = collision_shape(&model, params, cache_dir).map_err(err)?;
    let (moments, axes) = mp.principal();
    let mut axes = axes;
    if axes.determinant() < 0.0 {
        axes.set_column(2, &(-axes.column(2)));
    }
    let frame = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
    let mprops = MassProperties::with_principal_inertia_frame(
        convert::point(&mp.centre_of_mass),
        mp.mass as f32,
        convert::vector(&moments.map(|m| m.max(1e-9))),
        convert::rotation(&frame),
    );
    let body = physics.bodies.insert(
        RigidBodyBuilder::dynamic()
            .pose(convert::pose(&pose))
            .ccd_enabled(true)
            .build(),
    );
    let c = ColliderBuilder::new(shape)
        .mass_properties(mprops)
        .friction(OBJECT_FRICTION)
        .collision_groups(InteractionGroups::new(
            GROUP_OBJECT,
            Group::ALL,
            InteractionTestMode::And,
        ))
        .build();
    physics
        .colliders
        .insert_with_parent(c, body, &mut physics.bodies);
    Ok(SimObject {
        mass: mp.mass,
        model,
        body,
        render_id,
    })
}

/// A part whose solid fills at least this share of its convex hull is
/// simulated as that hull (a pencil's body, a phone); others are split by
/// VHACD. Hulls are exact where they apply, and VHACD's voxels are too
/// coarse for thin parts (a 7 mm pencil across 48 voxels of its length).
const CONVEX_ENOUGH: f64 = 0.85;

/// VHACD resolution for parts less than a twentieth as thick as they are long.
const THIN_PART_RESOLUTION: u32 = 160;

/// The object's contact shape: a compound of per-part convex pieces.
fn collision_shape(
    model: &ObjectModel,
    params: &DecompositionParams,
    cache_dir: &Path,
) -> Result<SharedShape, String> {
    let mut pieces: Vec<(Pose, SharedShape)> = Vec::new();
    for part in &model.parts {
        let pts: Vec<Vector> = part.mesh.positions().iter().map(convert::point).collect();
        let hull = SharedShape::convex_hull(&pts);
        let solid = objects::physics::mass_properties(&part.mesh, 1.0)
            .ok()
            .map(|m| m.volume);
        if let (Some(h), Some(v)) = (&hull, solid) {
            let hv = h.mass_properties(1.0).mass() as f64;
            if hv > 0.0 && v / hv >= CONVEX_ENOUGH {
                pieces.push((Pose::IDENTITY, h.clone()));
                continue;
            }
        }
        // VHACD voxelises the longest side: a thin part (a fork, a key) needs
        // finer voxels or it comes out several millimetres too fat.
        // Thickness of a plate-like part: twice its volume over its area.
        let (lo, hi) = part.mesh.bounds();
        let longest = (hi - lo).max().max(1e-9);
        let pos = part.mesh.positions();
        let area: f64 = part
            .mesh
            .triangles()
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| pos[i as usize]);
                (b - a).cross(&(c - a)).norm() / 2.0
            })
            .sum();
        let thickness = solid.map_or(longest, |v| 2.0 * v / area.max(1e-12));
        let params = if thickness < longest * 0.05 {
            DecompositionParams {
                resolution: params.resolution.max(THIN_PART_RESOLUTION),
                ..*params
            }
        } else {
            *params
        };
        let decomposed =
            objects::physics::convex_decomposition_cached(&part.mesh, &params, cache_dir)
                .ok()
                .and_then(|(d, _)| d.shape());
        match (decomposed, hull) {
            (Some(d), _) => pieces.push((Pose::IDENTITY, d)),
            (None, Some(h)) => pieces.push((Pose::IDENTITY, h)),
            (None, None) => {
                return Err(format!(
                    "part {:?} has no convex shape (degenerate mesh)",
                    part.name
                ))
            }
        }
    }
    if pieces.is_empty() {
        return Err("the model has no parts".into());
    }
    // Flatten nested compounds: parry compounds hold convex shapes.
    let mut flat = Vec::new();
    for (pose, shape) in pieces {
        match shape.as_compound() {
            Some(c) => flat.extend(c.shapes().iter().map(|(p, s)| (pose * *p, s.clone()))),
            None => flat.push((pose, shape)),
        }
    }
    let pads: Vec<_> = flat.iter().flat_map(|(p, s)| contact_pads(p, s)).collect();
    flat.extend(pads);
    Ok(SharedShape::compound(flat))
}

/// Faces narrower than this (centroid to farthest corner) get no pad.
const PAD_MIN_EXTENT: f64 = 0.008;

/// Half the thickness of a [`contact_pads`] pad, metres.
const PAD_HALF_THICKNESS: f64 = 0.0005;

/// parry builds a contact from at most the first four corners of a
/// polyhedron's face, and those are neighbours: a glass's 64-cornered foot
/// touches the table along one short arc of its rim and the glass tips
/// over by itself. Each large face of more than four corners therefore
/// gets a thin square pad inscribed in it, flush with the face and inside
/// the piece: a cuboid's faces have four corners, so its contact spans the
/// face. (Faces between neighbouring pieces get pads too: keeping only the
/// outer ones made no measurable difference to the physics' speed and lost
/// a scripted grasp to a glass rocking differently.) The object's mass
/// properties are set separately, so only the contacts change.
fn contact_pads(pose: &Pose, shape: &SharedShape) -> Vec<(Pose, SharedShape)> {
    let Some(poly) = shape.as_convex_polyhedron() else {
        return Vec::new();
    };
    let points = poly.points();
    let around = poly.vertices_adj_to_face();
    let mut pads = Vec::new();
    for face in poly.faces() {
        let n = face.num_vertices_or_edges as usize;
        if n <= 4 {
            continue;
        }
        let first = face.first_vertex_or_edge as usize;
        let corners: Vec<Vector3<f64>> = around[first..first + n]
            .iter()
            .map(|&v| {
                let p = points[v as usize];
                Vector3::new(p.x as f64, p.y as f64, p.z as f64)
            })
            .collect();
        let normal = Vector3::new(
            face.normal.x as f64,
            face.normal.y as f64,
            face.normal.z as f64,
        );
        let Some(Square {
            centre,
            e1,
            e2,
            half,
        }) = inscribed_square(&corners, &normal)
        else {
            continue;
        };
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            ::nalgebra::Matrix3::from_columns(&[e1, e2, normal]),
        ));
        let at = Isometry3::from_parts(
            Translation3::from(centre - normal * PAD_HALF_THICKNESS),
            rot,
        );
        pads.push((
            *pose * convert::pose(&at),
            SharedShape::cuboid(half as f32, half as f32, PAD_HALF_THICKNESS as f32),
        ));
    }
    pads
}

/// A square in a face: its centre, its two edge directions, half its side.
struct Square {
    centre: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    half: f64,
}

/// The largest square centred on the centroid of the convex polygon
/// `corners` (in the plane of `normal`) over a few orientations. `None`
/// for a small polygon.
fn inscribed_square(corners: &[Vector3<f64>], normal: &Vector3<f64>) -> Option<Square> {
    let centre = corners.iter().sum::<Vector3<f64>>() / corners.len() as f64;
    let extent = corners
        .iter()
        .map(|c| (c - centre).norm())
        .fold(0.0, f64::max);
    if extent < PAD_MIN_EXTENT {
        return None;
    }
    let u = (corners[0] - centre).normalize();
    let v = normal.cross(&u);
    let flat: Vec<[f64; 2]> = corners
        .iter()
        .map(|c| [(c - centre).dot(&u), (c - centre).dot(&v)])
        .collect();
    // Counter-clockwise about `normal` (the hull's outward normal), so a
    // point is inside when it is left of every edge.
    let inside = |x: f64, y: f64| {
        (0..flat.len()).all(|i| {
            let [ax, ay] = flat[i];
            let [bx, by] = flat[(i + 1) % flat.len()];
            (bx - ax) * (y - ay) - (by - ay) * (x - ax) >= -1e-12
        }) || (0..flat.len()).all(|i| {
            let [ax, ay] = flat[i];
            let [bx, by] = flat[(i + 1) % flat.len()];
            (bx - ax) * (y - ay) - (by - ay) * (x - ax) <= 1e-12
        })
    };
    let mut best: Option<(f64, f64)> = None;
    for k in 0..6 {
        let t = k as f64 * std::f64::consts::FRAC_PI_2 / 6.0;
        let (c, s) = (t.cos(), t.sin());
        let fits = |h: f64| {
            [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
                .iter()
                .all(|(a, b)| inside(h * (a * c - b * s), h * (a * s + b * c)))
        };
        let (mut lo, mut hi) = (0.0, extent);
        for _ in 0..30 {
            let mid = (lo + hi) / 2.0;
            if fits(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        if best.is_none_or(|(h, _)| lo > h) {
            best = Some((lo, t));
        }
    }
    let (half, t) = best?;
    if half < PAD_MIN_EXTENT / 3.0 {
        return None;
    }
    let e1 = u * t.cos() + v * t.sin();
    let e2 = normal.cross(&e1);
    Some(Square {
        centre,
        e1,
        e2,
        half,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_class_instance_is_drawn_within_the_payload_the_same_for_a_seed() {
        let mass = |m: &ObjectModel| m.mass_properties().unwrap().mass;
        let book = ObjectSpec::Class(ObjectClass::Book);
        // Seed 1's first book (about 0.68 kg) is too heavy for the Katana.
        assert!(mass(&book.model(1).unwrap()) > 0.5);
        let light = book.model_within(1, 0.5).unwrap();
        assert!(mass(&light) <= 0.5);
        assert_eq!(
            mass(&light),
            mass(&book.model_within(1, 0.5).unwrap()),
            "the same seed draws the same book"
        );
        // An instance already light enough is the seed's own.
        assert_eq!(
            mass(&book.model_within(1, 10.0).unwrap()),
            mass(&book.model(1).unwrap())
        );
        let err = book.model_within(1, 1e-3).unwrap_err().to_string();
        assert!(
            err.contains("book") && err.contains("payload of 0.001 kg"),
            "{err}"
        );
    }

    #[test]
    fn the_square_in_a_round_foot_reaches_its_rim() {
        let r = 0.035;
        let circle: Vec<Vector3<f64>> = (0..64)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 64.0;
                Vector3::new(0.1 + r * t.cos(), r * t.sin(), 0.0)
            })
            .collect();
        let down = -Vector3::z();
        let sq = inscribed_square(&circle, &down).unwrap();
        assert!((sq.centre - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-9);
        // Corners at the rim: half a side of at most r / sqrt 2.
        let ideal = r / 2f64.sqrt();
        assert!(
            sq.half <= ideal + 1e-9 && sq.half > ideal * 0.98,
            "{}",
            sq.half
        );
        assert!(sq.e1.dot(&down).abs() < 1e-12 && sq.e2.dot(&sq.e1).abs() < 1e-12);
        assert!(
            (sq.e1.cross(&sq.e2) - down).norm() < 1e-12,
            "right-handed about the normal"
        );
        // A face too small for a pad gets none.
        let tiny: Vec<_> = circle.iter().map(|c| c * 0.05).collect();
        assert!(inscribed_square(&tiny, &down).is_none());
    }

    #[test]
    fn pads_stay_inside_the_piece_and_flush_with_its_faces() {
        let pts: Vec<Vector> = (0..32)
            .flat_map(|k| {
                let t = k as f32 * std::f32::consts::TAU / 32.0;
                [0.0f32, 0.01].map(|z| Vector::new(0.04 * t.cos(), 0.04 * t.sin(), z))
            })
            .collect();
        let disk = SharedShape::convex_hull(&pts).unwrap();
        let pads = contact_pads(&Pose::IDENTITY, &disk);
        assert_eq!(pads.len(), 2, "one pad on each of the disk's two faces");
        for (pose, pad) in &pads {
            let aabb = pad.compute_aabb(pose);
            assert!(
                aabb.mins.z >= -1e-6 && aabb.maxs.z <= 0.01 + 1e-6,
                "{aabb:?}"
            );
            assert!(
                aabb.maxs.x - aabb.mins.x > 0.04,
                "the pad spans the face: {aabb:?}"
            );
            let cuboid = pad.as_cuboid().unwrap();
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    let corner = *pose
                        * Vector::new(sx * cuboid.half_extents.x, sy * cuboid.half_extents.y, 0.0);
                    assert!(corner.x.hypot(corner.y) <= 0.04 + 1e-5, "{corner:?}");
                }
            }
        }
    }
}
