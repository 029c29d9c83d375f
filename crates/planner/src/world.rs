//! The planner's collision world on parry3d: the table and other obstacles,
//! the arm's link capsules and the hand's boxes at a configuration, and the
//! target object, which the fingers may touch but nothing else may.
//!
//! Checks are broad phase (axis-aligned boxes) first, then parry's exact
//! intersection test; the planner calls this hundreds of thousands of times
//! per plan, from OMPL's threads, so it is immutable and `Sync`.

use kinematics::{KinematicsError, Robot};
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::Pose;
use parry3d::query;
use parry3d::shape::{Capsule, Cuboid, Shape, SharedShape};
use render::convert;

/// A fixed obstacle or the target object.
#[derive(Clone)]
pub struct Obstacle {
    pub name: String,
    pub shape: SharedShape,
    pub pose: Isometry3<f64>,
    parry_pose: Pose,
    aabb: Aabb,
}

impl std::fmt::Debug for Obstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Obstacle")
            .field("name", &self.name)
            .field("pose", &self.pose)
            .finish_non_exhaustive()
    }
}

impl Obstacle {
    pub fn new(name: impl Into<String>, shape: SharedShape, pose: Isometry3<f64>) -> Self {
        let parry_pose = convert::pose(&pose);
        let aabb = shape.compute_aabb(&parry_pose);
        Self {
            name: name.into(),
            shape,
            pose,
            parry_pose,
            aabb,
        }
    }

    /// An axis-aligned or rotated box.
    pub fn cuboid(
        name: impl Into<String>,
        pose: Isometry3<f64>,
        half_extents: Vector3<f64>,
    ) -> Self {
        Self::new(
            name,
            SharedShape::new(Cuboid::new(convert::vector(&half_extents))),
            pose,
        )
    }
}

/// What touches what, for error messages and tests.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Contact {
    /// A link or a hand part against an obstacle.
    Obstacle { part: String, obstacle: String },
    /// The palm or an arm link against the target object (fingers may touch).
    Target { part: String },
    /// Two parts of the robot.
    SelfCollision { a: String, b: String },
}

impl std::fmt::Display for Contact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Contact::Obstacle { part, obstacle } => write!(f, "{part} touches {obstacle}"),
            Contact::Target { part } => write!(f, "{part} touches the target object"),
            Contact::SelfCollision { a, b } => write!(f, "{a} touches {b}"),
        }
    }
}

/// A robot part placed in the base frame.
struct PlacedPart<'a> {
    name: &'a str,
    /// Position in the chain of moving bodies (links in config order, then
    /// the hand); neighbours within two share a joint or a wrist.
    body: usize,
    shape: PartShape,
    pose: Pose,
    aabb: Aabb,
    is_finger: bool,
}

enum PartShape {
    Capsule(Capsule),
    Cuboid(Cuboid),
}

impl PartShape {
    fn as_shape(&self) -> &dyn parry3d::shape::Shape {
        match self {
            PartShape::Capsule(c) => c,
            PartShape::Cuboid(c) => c,
        }
    }
}

/// Largest margin kept around the fingers, metres. With [`crate::TABLE_CLEARANCE`]
/// the fingertips come to 1 mm of the table: within the Katana's +-1 mm and
/// the give of its foam pads (Sec. 3.1), and low enough to close on a flat
/// bunch of keys' 2 mm edges, which fingertips 3 mm up passed over.
pub const FINGER_MARGIN: f64 = 0.0005;

/// Obstacles, the target, and the safety margin kept around the robot.
#[derive(Debug, Clone, Default)]
pub struct CollisionWorld {
    obstacles: Vec<Obstacle>,
    target: Option<Obstacle>,
    /// Parts are inflated by this much (metres) before testing.
    margin: f64,
}

/// Hand part names in the order `Robot::hand_boxes` returns them.
fn hand_part_name(i: usize, is_finger: bool) -> &'static str {
    match (is_finger, i) {
        (false, _) => "palm",
        (true, 0) => "finger 1",
        (true, 1) => "finger 2",
        _ => "finger 3",
    }
}

impl CollisionWorld {
    /// An empty world keeping `margin` metres around the robot.
    pub fn new(margin: f64) -> Self {
        Self {
            margin: margin.max(0.0),
            ..Self::default()
        }
    }

    /// The robot's table as an obstacle, plus nothing else.
    pub fn with_table(robot: &Robot, margin: f64) -> Self {
        let t = &robot.config().table;
        let mut w = Self::new(margin);
        w.add(Obstacle::cuboid(
            "table",
            Isometry3::translation(t.centre_xy[0], t.centre_xy[1], t.top_z - t.thickness / 2.0),
            Vector3::new(t.size_xy[0] / 2.0, t.size_xy[1] / 2.0, t.thickness / 2.0),
        ));
        w
    }

    pub fn add(&mut self, obstacle: Obstacle) {
        self.obstacles.push(obstacle);
    }

    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The object to be grasped: fingers may touch it, nothing else may.
    pub fn set_target(&mut self, target: Option<Obstacle>) {
        self.target = target;
    }

    pub fn target(&self) -> Option<&Obstacle> {
        self.target.as_ref()
    }

    pub fn margin(&self) -> f64 {
        self.margin
    }

    /// The margin kept around the fingers: at most [`FINGER_MARGIN`]. The
    /// fingertips must get close to the table to close on a flat object (a
    /// phone, a pencil lying down), the approach stops if they touch it
    /// (the executive's guarded move), and the links and palm keep the full
    /// margin.
    pub fn finger_margin(&self) -> f64 {
        self.margin.min(FINGER_MARGIN)
    }

    /// Distance from `p` to the nearest obstacle that `counts`, metres (0
    /// inside one; infinite when none counts). The target is not an
    /// obstacle here.
    pub fn distance_to_obstacles(
        &self,
        p: &Point3<f64>,
        counts: impl Fn(&Obstacle) -> bool,
    ) -> f64 {
        let q = convert::point(p);
        self.obstacles
            .iter()
            .filter(|o| counts(o))
            .map(|o| o.shape.distance_to_point(&o.parry_pose, q, true) as f64)
            .fold(f64::INFINITY, f64::min)
    }

    /// Height (base frame z) of the first obstacle surface straight below
    /// `p`, looking down at most `depth` metres; `None` when there is none.
    /// Hollow: from inside an obstacle the ray finds where it leaves it,
    /// so a point inside one has no surface above its own height.
    pub fn surface_below(&self, p: &Point3<f64>, depth: f64) -> Option<f64> {
        let ray = query::Ray::new(convert::point(p), convert::vector(&-Vector3::z()));
        self.obstacles
            .iter()
            .filter_map(|o| o.shape.cast_ray(&o.parry_pose, &ray, depth as f32, false))
            .map(|toi| p.z - toi as f64)
            .reduce(f64::max)
    }

    fn place<'r>(
        &self,
        robot: &'r Robot,
        q: &[f64],
        opening: f64,
    ) -> Result<Vec<PlacedPart<'r>>, KinematicsError> {
        let frames = robot.frames(q)?;
        let margin = self.margin as f32;
        let mut parts = Vec::new();
        let mut body = 0;
        for (link, cfg) in robot.config().links.iter().enumerate() {
            // The base stands on the table by construction; it never moves.
            if cfg.frame == 0 {
                continue;
            }
            body += 1;
            let f = &frames[cfg.frame];
            let a = f * Point3::from(cfg.from);
            let b = f * Point3::from(cfg.to);
            let capsule = Capsule::new(
                convert::point(&a),
                convert::point(&b),
                cfg.radius as f32 + margin,
            );
            let pose = Pose::IDENTITY;
            let aabb = capsule.compute_aabb(&pose);
            parts.push(PlacedPart {
                name: robot.config().links[link].name.as_str(),
                body,
                shape: PartShape::Capsule(capsule),
                pose,
                aabb,
                is_finger: false,
            });
        }
        let tool = frames[robot.dof()] * robot.tool_offset();
        for (i, b) in robot.hand_boxes(opening).into_iter().enumerate() {
            let margin = if b.is_finger {
                self.finger_margin()
            } else {
                self.margin
            };
            let cuboid = Cuboid::new(convert::vector(&(b.half_extents + Vector3::repeat(margin))));
            let pose = convert::pose(&(tool * b.pose));
            let aabb = cuboid.compute_aabb(&pose);
            parts.push(PlacedPart {
                name: hand_part_name(i, b.is_finger),
                body: body + 1,
                shape: PartShape::Cuboid(cuboid),
                pose,
                aabb,
                is_finger: b.is_finger,
            });
        }
        Ok(parts)
    }

    /// The first contact of the robot at `q` with the hand open by `opening`,
    /// or `None` when it is free.
    pub fn check(
        &self,
        robot: &Robot,
        q: &[f64],
        opening: f64,
    ) -> Result<Option<Contact>, KinematicsError> {
        let parts = self.place(robot, q, opening)?;
        for p in &parts {
            for o in &self.obstacles {
                if overlaps(p, o) {
                    return Ok(Some(Contact::Obstacle {
                        part: p.name.to_string(),
                        obstacle: o.name.clone(),
                    }));
                }
            }
            if let Some(t) = &self.target {
                if !p.is_finger && overlaps(p, t) {
                    return Ok(Some(Contact::Target {
                        part: p.name.to_string(),
                    }));
                }
            }
        }
        // Self collision between bodies three or more apart in the chain:
        // closer pairs share a joint and overlap by design at these sizes.
        for (i, a) in parts.iter().enumerate() {
            for b in &parts[i + 1..] {
                if b.body.abs_diff(a.body) >= 3
                    && a.aabb.intersects(&b.aabb)
                    && exact(a, &b.pose, b.shape.as_shape())
                {
                    return Ok(Some(Contact::SelfCollision {
                        a: a.name.to_string(),
                        b: b.name.to_string(),
                    }));
                }
            }
        }
        Ok(None)
    }

    /// Whether the robot at `q` is free of contacts.
    pub fn is_free(&self, robot: &Robot, q: &[f64], opening: f64) -> bool {
        matches!(self.check(robot, q, opening), Ok(None))
    }

    /// Smallest distance from any arm link or hand part to any obstacle
    /// (the target included for the palm and links), metres, without the
    /// margin; 0 when touching. Used to choose among redundant solutions.
    pub fn clearance(
        &self,
        robot: &Robot,
        q: &[f64],
        opening: f64,
    ) -> Result<f64, KinematicsError> {
        let unpadded = CollisionWorld {
            margin: 0.0,
            obstacles: Vec::new(),
            target: None,
        };
        let parts = unpadded.place(robot, q, opening)?;
        let mut best = f64::INFINITY;
        for p in &parts {
            let others = self
                .obstacles
                .iter()
                .chain(self.target.iter().filter(|_| !p.is_finger));
            for o in others {
                let d =
                    query::distance(&p.pose, p.shape.as_shape(), &o.parry_pose, o.shape.as_ref())
                        .map(|d| d.distance as f64)
                        .unwrap_or(0.0);
                best = best.min(d);
            }
        }
        Ok(best)
    }
}

fn overlaps(p: &PlacedPart, o: &Obstacle) -> bool {
    p.aabb.intersects(&o.aabb) && exact(p, &o.parry_pose, o.shape.as_ref())
}

fn exact(p: &PlacedPart, pose: &Pose, shape: &dyn parry3d::shape::Shape) -> bool {
    // An unsupported shape pair counts as a collision: never plan through
    // what cannot be checked.
    query::intersection_test(&p.pose, p.shape.as_shape(), pose, shape)
        .map(|r| r.intersecting)
        .unwrap_or(true)
}
