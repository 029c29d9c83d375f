//! Robot models for STAIR 1 (Katana 5-dof) and STAIR 2 (Barrett WAM 7-dof),
//! read from `config/*.toml`: forward kinematics from the DH rows, the
//! geometric Jacobian, link capsules and camera poses at a configuration,
//! and joint-limit checks. Pure Rust, so the simulator and the planner share
//! one model; the KDL chain of `ompl_bridge` is cross-checked against it.

pub mod config;
pub mod ik;
pub mod motion;

use nalgebra::{Isometry3, Matrix6xX, Point3, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

pub use config::{
    CameraConfig, CameraParent, DhRow, GripperConfig, GripperKind, JointConfig, LinkConfig,
    RobotConfig,
};
pub use ik::{tool_rotation, GraspTarget, IkError, IkOptions, IkSolution};

#[derive(Debug, Error)]
pub enum ConfigError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    #[error("{file}: not valid TOML: {message}")]
    Syntax { file: String, message: String },
    #[error("{file}: key `{key}`: {message}")]
    Key {
        file: String,
        key: String,
        message: String,
    },
    #[error("{file}: key `{key}`: expected {expected}, found {found}")]
    Invalid {
        file: String,
        key: String,
        expected: String,
        found: String,
    },
    #[error(
        "no built-in robot `{name}` (built in: {known}); pass a path to a robot .toml instead"
    )]
    UnknownRobot { name: String, known: String },
}

#[derive(Debug, Error, PartialEq)]
pub enum KinematicsError {
    #[error("{robot}: expected {expected} joint values, got {got}")]
    WrongJointCount {
        robot: String,
        expected: usize,
        got: usize,
    },
    #[error("{robot}: joint {joint} ({name}) is {value}, expected a finite angle")]
    NotFinite {
        robot: String,
        joint: usize,
        name: String,
        value: f64,
    },
    #[error("{robot}: joint {joint} ({name}) at {value:.4} rad is outside its limits {lower:.4} .. {upper:.4}")]
    OutsideLimits {
        robot: String,
        joint: usize,
        name: String,
        value: f64,
        lower: f64,
        upper: f64,
    },
    #[error("{robot}: no camera named `{name}` (configured: {known})")]
    UnknownCamera {
        robot: String,
        name: String,
        known: String,
    },
    #[error("{robot}: camera `{name}`: {message}")]
    Camera {
        robot: String,
        name: String,
        message: String,
    },
}

/// The DH transform of one row at joint angle `q`.
pub fn dh_transform(row: &DhRow, q: f64) -> Isometry3<f64> {
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q + row.theta_offset);
    let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), row.alpha);
    // Rz(θ) Tz(d) Tx(a) Rx(α): the translation is (a cos θ, a sin θ, d) in
    // the previous frame, the rotation Rz(θ) Rx(α).
    let t = rz * Vector3::new(row.a, 0.0, 0.0) + Vector3::new(0.0, 0.0, row.d);
    Isometry3::from_parts(Translation3::from(t), rz * rx)
}

/// Roll-pitch-yaw (rotations about fixed x, then y, then z) to a rotation.
pub fn rpy(r: &[f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(r[0], r[1], r[2])
}

/// A robot model: the configuration plus the fixed transforms derived from it.
#[derive(Debug, Clone)]
pub struct Robot {
    config: RobotConfig,
    chain_base: Isometry3<f64>,
    tool: Isometry3<f64>,
}

/// A link capsule placed in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedCapsule {
    pub link: usize,
    pub a: Point3<f64>,
    pub b: Point3<f64>,
    pub radius: f64,
}

impl Robot {
    pub fn new(config: RobotConfig) -> Self {
        let b = config.chain.base_xyz;
        let chain_base = Isometry3::translation(b[0], b[1], b[2]);
        let t = config.tool.xyz;
        let tool =
            Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), rpy(&config.tool.rpy));
        Self {
            config,
            chain_base,
            tool,
        }
    }

    /// A built-in robot ("stair1", "stair2") or a robot file.
    pub fn load(name_or_path: &str) -> Result<Self, ConfigError> {
        RobotConfig::load_named_or_path(name_or_path).map(Self::new)
    }

    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    pub fn name(&self) -> &str {
        &self.config.name
    }

    /// Number of arm joints (the gripper is separate).
    pub fn dof(&self) -> usize {
        self.config.joints.len()
    }

    pub fn joint_names(&self) -> Vec<String> {
        self.config.joints.iter().map(|j| j.name.clone()).collect()
    }

    pub fn lower_limits(&self) -> Vec<f64> {
        self.config.joints.iter().map(|j| j.lower).collect()
    }

    pub fn upper_limits(&self) -> Vec<f64> {
        self.config.joints.iter().map(|j| j.upper).collect()
    }

    /// The transform from the base frame to the first DH frame.
    pub fn chain_base(&self) -> &Isometry3<f64> {
        &self.chain_base
    }

    /// The transform from the last DH frame to the grasp centre.
    pub fn tool_offset(&self) -> &Isometry3<f64> {
        &self.tool
    }

    /// The arm's reach from the shoulder: the lengths of the DH rows after
    /// the first plus the tool offset, metres.
    pub fn shoulder_reach(&self) -> f64 {
        let c = &self.config;
        let rows: f64 = c
            .joints
            .iter()
            .skip(1)
            .map(|j| j.dh.a.abs() + j.dh.d.abs())
            .sum();
        rows + Vector3::from(c.tool.xyz).norm()
    }

    /// Where the work goes by default (the simulator's object, the
    /// dishwasher rack): straight ahead at a bit over half the reach, where
    /// a top-down grasp leaves the arm room to bend. Base frame x, y.
    pub fn work_xy(&self) -> [f64; 2] {
        [0.55 * self.shoulder_reach(), 0.0]
    }

    /// Checks the length and finiteness of `q` (not the limits).
    pub fn check_shape(&self, q: &[f64]) -> Result<(), KinematicsError> {
        if q.len() != self.dof() {
            return Err(KinematicsError::WrongJointCount {
                robot: self.config.name.clone(),
                expected: self.dof(),
                got: q.len(),
            });
        }
        for (i, (&v, j)) in q.iter().zip(&self.config.joints).enumerate() {
            if !v.is_finite() {
                return Err(KinematicsError::NotFinite {
                    robot: self.config.name.clone(),
                    joint: i,
                    name: j.name.clone(),
                    value: v,
                });
            }
        }
        Ok(())
    }

    /// Checks `q` against shape and position limits; the first offending
    /// joint is named.
    pub fn check_limits(&self, q: &[f64]) -> Result<(), KinematicsError> {
        self.check_shape(q)?;
        for (i, (&v, j)) in q.iter().zip(&self.config.joints).enumerate() {
            if v < j.lower || v > j.upper {
                return Err(KinematicsError::OutsideLimits {
                    robot: self.config.name.clone(),
                    joint: i,
                    name: j.name.clone(),
                    value: v,
                    lower: j.lower,
                    upper: j.upper,
                });
            }
        }
        Ok(())
    }

    /// `q` with each joint that reads at most `slack` past a limit put on
    /// that limit (a position-controlled arm stopped at a limit settles a
    /// hair beyond it, and an encoder reads it so; see
    /// [`LIMIT_READING_SLACK`]); a joint farther out is
    /// [`KinematicsError::OutsideLimits`], as in [`Self::check_limits`].
    pub fn clamp_to_limits(&self, q: &[f64], slack: f64) -> Result<Vec<f64>, KinematicsError> {
        self.check_shape(q)?;
        let clamped: Vec<f64> = q
            .iter()
            .zip(&self.config.joints)
            .map(|(&v, j)| {
                if (j.lower - slack..j.lower).contains(&v) {
                    j.lower
                } else if v > j.upper && v <= j.upper + slack {
                    j.upper
                } else {
                    v
                }
            })
            .collect();
        self.check_limits(&clamped)?;
        Ok(clamped)
    }

    /// All frames in the base frame: index 0 is the base frame itself,
    /// index i (1..=dof) the frame after DH row i.
    pub fn frames(&self, q: &[f64]) -> Result<Vec<Isometry3<f64>>, KinematicsError> {
        self.check_shape(q)?;
        let mut frames = Vec::with_capacity(self.dof() + 1);
        frames.push(Isometry3::identity());
        let mut t = self.chain_base;
        for (row, &qi) in self.config.joints.iter().map(|j| &j.dh).zip(q) {
            t *= dh_transform(row, qi);
            frames.push(t);
        }
        Ok(frames)
    }

    /// The last DH frame (flange) in the base frame.
    pub fn flange_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, KinematicsError> {
        Ok(*self.frames(q)?.last().expect("frames has dof + 1 entries"))
    }

    /// The grasp centre's frame (z = approach, fingers close along the
    /// gripper's closing axis) in the base frame.
    pub fn tool_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, KinematicsError> {
        Ok(self.flange_pose(q)? * self.tool)
    }

    /// The geometric Jacobian of the tool point: rows 0..3 linear velocity,
    /// 3..6 angular velocity, both in the base frame.
    pub fn jacobian(&self, q: &[f64]) -> Result<Matrix6xX<f64>, KinematicsError> {
        let frames = self.frames(q)?;
        let tip = (frames[self.dof()] * self.tool).translation.vector;
        let mut j = Matrix6xX::zeros(self.dof());
        // Joint i turns about the z axis of the frame before row i, which is
        // frames[i] for i >= 1 and the chain base for i = 0.
        let before_each_joint = std::iter::once(&self.chain_base).chain(&frames[1..self.dof()]);
        for (i, before) in before_each_joint.enumerate() {
            let z = before.rotation * Vector3::z();
            let p = before.translation.vector;
            let lin = z.cross(&(tip - p));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        Ok(j)
    }

    /// The link capsules at `q`, in the base frame.
    pub fn link_capsules(&self, q: &[f64]) -> Result<Vec<PlacedCapsule>, KinematicsError> {
        let frames = self.frames(q)?;
        Ok(self
            .config
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let f = &frames[l.frame];
                PlacedCapsule {
                    link: i,
                    a: f * Point3::from(l.from),
                    b: f * Point3::from(l.to),
                    radius: l.radius,
                }
            })
            .collect())
    }

    /// The robot's own parts at `q` that show in `cam`'s image, by name:
    /// each link capsule for which `include_link` holds, and the hand's
    /// boxes at `hand_opening` when it is given. A part shows when any of
    /// its sample points (along a capsule's axis, offset by its radius in
    /// 14 directions; a box's centre, face centres and corners) projects
    /// into the image; the table hiding part of the arm is not modelled, so
    /// this errs towards "shows". A detector fires on the arm as readily as
    /// on an object, so views for grasping should show none of it.
    pub fn parts_in_view(
        &self,
        cam: &camera::PinholeCamera,
        q: &[f64],
        include_link: impl Fn(&LinkConfig) -> bool,
        hand_opening: Option<f64>,
    ) -> Result<Vec<String>, KinematicsError> {
        let shows = |p: &Point3<f64>| cam.project(p).is_some_and(|px| cam.contains(&px));
        let signs = [-1.0f64, 0.0, 1.0];
        let cube: Vec<Vector3<f64>> = signs
            .iter()
            .flat_map(|&x| {
                signs
                    .iter()
                    .flat_map(move |&y| signs.map(|z| Vector3::new(x, y, z)))
            })
            .collect();
        // Centre, the 6 axis directions and the 8 diagonals.
        let directions: Vec<Vector3<f64>> = cube
            .iter()
            .filter(|d| matches!(d.abs().sum() as i32, 0 | 1 | 3))
            .map(|d| d.try_normalize(1e-12).unwrap_or(*d))
            .collect();
        let mut seen = Vec::new();
        for c in self.link_capsules(q)? {
            let link = &self.config.links[c.link];
            if !include_link(link) {
                continue;
            }
            let axis = c.b - c.a;
            let n = (axis.norm() / (0.5 * c.radius.max(1e-3))).ceil().max(1.0) as usize;
            let visible = (0..=n).any(|k| {
                let centre = c.a + axis * (k as f64 / n as f64);
                directions.iter().any(|d| shows(&(centre + d * c.radius)))
            });
            if visible {
                seen.push(link.name.clone());
            }
        }
        if let Some(opening) = hand_opening {
            let tool = self.tool_pose(q)?;
            for (i, b) in self.hand_boxes(opening).into_iter().enumerate() {
                let he = b.half_extents;
                let visible = cube.iter().any(|d| {
                    let local = Point3::new(d.x * he.x, d.y * he.y, d.z * he.z);
                    shows(&(tool * (b.pose * local)))
                });
                if visible {
                    seen.push(if b.is_finger {
                        format!("finger {}", i + 1)
                    } else {
                        "palm".to_string()
                    });
                }
            }
        }
        Ok(seen)
    }

    /// The named camera at configuration `q` (q only matters for cameras on
    /// the hand).
    pub fn camera(&self, name: &str, q: &[f64]) -> Result<camera::PinholeCamera, KinematicsError> {
        let c = self
            .config
            .cameras
            .iter()
            .find(|c| c.name == name)
            .ok_or_else(|| KinematicsError::UnknownCamera {
                robot: self.config.name.clone(),
                name: name.to_string(),
                known: self
                    .config
                    .cameras
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        let parent = match c.parent {
            CameraParent::Base => Isometry3::identity(),
            CameraParent::Tool => self.tool_pose(q)?,
        };
        let mount = camera_mount(c).map_err(|message| KinematicsError::Camera {
            robot: self.config.name.clone(),
            name: name.to_string(),
            message,
        })?;
        let intrinsics =
            camera::Intrinsics::from_fov(c.width, c.height, c.horizontal_fov_deg.to_radians());
        camera::PinholeCamera::new(intrinsics, parent * mount).map_err(|e| {
            KinematicsError::Camera {
                robot: self.config.name.clone(),
                name: name.to_string(),
                message: e.to_string(),
            }
        })
    }
}

/// The camera's pose in its parent frame, from the config's look-at mount.
pub fn camera_mount(c: &CameraConfig) -> Result<Isometry3<f64>, String> {
    let intrinsics =
        camera::Intrinsics::from_fov(c.width, c.height, c.horizontal_fov_deg.to_radians());
    camera::PinholeCamera::look_at(
        intrinsics,
        Point3::from(c.position),
        Point3::from(c.look_at),
        Vector3::from(c.up),
    )
    .map(|cam| *cam.pose())
    .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dh_transform_matches_the_product_of_elementary_transforms() {
        let row = DhRow {
            a: 0.3,
            alpha: 0.7,
            d: -0.2,
            theta_offset: 0.1,
        };
        let q = 0.9;
        let expected = Isometry3::rotation(Vector3::z() * (q + row.theta_offset))
            * Isometry3::translation(0.0, 0.0, row.d)
            * Isometry3::translation(row.a, 0.0, 0.0)
            * Isometry3::rotation(Vector3::x() * row.alpha);
        let got = dh_transform(&row, q);
        assert!((got.to_homogeneous() - expected.to_homogeneous()).norm() < 1e-14);
    }
}

/// A box of the hand in the tool frame: a finger or the palm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandBox {
    /// Centre and orientation in the tool frame.
    pub pose: Isometry3<f64>,
    pub half_extents: Vector3<f64>,
    /// Fingers may touch the object being grasped; the palm may not.
    pub is_finger: bool,
}

/// Thickness of the palm plate behind the fingers, metres (the planner's
/// hand model and the simulator's hand share it).
pub const PALM_THICKNESS: f64 = 0.012;

/// How far past a joint limit a measured position may read and still be
/// taken as at the limit, radians ([`Robot::clamp_to_limits`]): the
/// simulated WAM, having put a mug away at its shoulder's -2.8 rad limit,
/// read just past it, and every later plan and lead-in from there was
/// refused. Well inside the drivers' 0.1 rad start tolerance, so a motion
/// that starts on the limit is accepted from where the arm reads.
pub const LIMIT_READING_SLACK: f64 = 0.01;

impl Robot {
    /// The hand's boxes at a finger opening (inner faces `opening` apart,
    /// clamped to the gripper's range), in the tool frame. Each finger is
    /// centred on the grasp centre, its tip half a finger length beyond it,
    /// and the palm lies behind the fingers.
    pub fn hand_boxes(&self, opening: f64) -> Vec<HandBox> {
        let g = &self.config.gripper;
        let opening = opening.clamp(g.min_opening, g.max_opening);
        let c = Vector3::from(g.closing_axis).normalize();
        let lateral = Vector3::z().cross(&c);
        // Rotation taking box axes (x = closing, y = lateral, z = approach).
        let rot = UnitQuaternion::from_matrix(&nalgebra::Matrix3::from_columns(&[
            c,
            lateral,
            Vector3::z(),
        ]));
        let half = Vector3::new(
            g.finger_thickness / 2.0,
            g.finger_width / 2.0,
            g.finger_length / 2.0,
        );
        // Each finger is centred on the grasp centre along the approach:
        // half of it past the centre (the tips), half behind it towards the
        // palm, as the simulator builds the hand.
        let side = opening / 2.0 + g.finger_thickness / 2.0;
        let finger = |offset: Vector3<f64>| HandBox {
            pose: Isometry3::from_parts(Translation3::from(offset), rot),
            half_extents: half,
            is_finger: true,
        };
        let mut boxes = Vec::new();
        match g.kind {
            GripperKind::ParallelPlate => {
                boxes.push(finger(c * side));
                boxes.push(finger(-c * side));
            }
            GripperKind::ThreeFinger => {
                let spacing = g.finger_spacing.unwrap_or(g.finger_width * 2.0);
                boxes.push(finger(c * side));
                for s in [-0.5, 0.5] {
                    boxes.push(finger(-c * side + lateral * (s * spacing)));
                }
            }
        }
        // The palm spans the fully open hand behind the fingers.
        let palm_half = Vector3::new(
            g.max_opening / 2.0 + g.finger_thickness,
            g.finger_width
                .max(g.finger_spacing.unwrap_or(0.0) / 2.0 + g.finger_width / 2.0),
            PALM_THICKNESS / 2.0,
        );
        boxes.push(HandBox {
            pose: Isometry3::from_parts(
                Translation3::from(Vector3::z() * (-half.z - palm_half.z)),
                rot,
            ),
            half_extents: palm_half,
            is_finger: false,
        });
        boxes
    }
}
