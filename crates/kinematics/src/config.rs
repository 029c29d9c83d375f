//! Robot configuration files (`config/stair1.toml`, `config/stair2.toml`):
//! the kinematic chain as DH rows, joint limits, gripper, link collision
//! capsules, camera mounts and the LCM channels of the arm driver.
//!
//! Every check here reports the file, the key and what was expected, because
//! the people who edit these files are not the people who wrote this code.

use std::path::Path;

use serde::Deserialize;

use crate::ConfigError;

/// One standard Denavit-Hartenberg row:
/// `T = Rz(q + theta_offset) * Tz(d) * Tx(a) * Rx(alpha)`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhRow {
    pub a: f64,
    pub alpha: f64,
    pub d: f64,
    pub theta_offset: f64,
}

/// The vendor's description of a joint's range (Katana's KNI files), kept so
/// that the radians in `lower`/`upper` can be checked against the source.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VendorRange {
    pub angle_offset_deg: f64,
    pub angle_range_deg: f64,
    /// Our angle = vendor angle - zero_deg.
    pub zero_deg: f64,
    /// 1: the range runs up from the offset; -1: down from it.
    pub direction: i32,
}

impl VendorRange {
    /// The range in our convention, radians.
    pub fn limits(&self) -> (f64, f64) {
        let (lo, hi) = if self.direction >= 0 {
            (
                self.angle_offset_deg,
                self.angle_offset_deg + self.angle_range_deg,
            )
        } else {
            (
                self.angle_offset_deg - self.angle_range_deg,
                self.angle_offset_deg,
            )
        };
        (
            (lo - self.zero_deg).to_radians(),
            (hi - self.zero_deg).to_radians(),
        )
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    pub name: String,
    pub dh: DhRow,
    /// Position limits, radians.
    pub lower: f64,
    pub upper: f64,
    #[serde(default)]
    pub vendor: Option<VendorRange>,
    /// rad/s, rad/s², N m.
    pub max_velocity: f64,
    pub max_acceleration: f64,
    pub max_effort: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseConfig {
    /// Pose of the base frame in the table frame (table-top centre, z up).
    pub xyz_in_table: [f64; 3],
    pub rpy_in_table: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableConfig {
    /// Height of the table top in the base frame.
    pub top_z: f64,
    pub centre_xy: [f64; 2],
    pub size_xy: [f64; 2],
    pub thickness: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ChainConfig {
    /// Offset of the first DH frame from the base frame.
    #[serde(default)]
    pub base_xyz: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolConfig {
    /// Grasp centre relative to the last DH frame.
    pub xyz: [f64; 3],
    pub rpy: [f64; 3],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperKind {
    /// Two flat fingers moving towards each other (Katana).
    ParallelPlate,
    /// Barrett hand: one finger opposing a pair (Sec. 6.5).
    ThreeFinger,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperConfig {
    pub kind: GripperKind,
    /// Distance between the opposing finger faces, metres.
    pub max_opening: f64,
    pub min_opening: f64,
    /// Unit vector in the tool frame along which the fingers close.
    pub closing_axis: [f64; 3],
    pub finger_length: f64,
    pub finger_width: f64,
    pub finger_thickness: f64,
    /// Lateral distance between the two fingers of a three-finger hand's pair.
    #[serde(default)]
    pub finger_spacing: Option<f64>,
    /// Grip force limit, N; closing speed, m/s; hand mass, kg.
    pub max_force: f64,
    pub max_speed: f64,
    pub mass: f64,
}

/// A capsule (segment plus radius) rigidly attached to a DH frame.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    pub name: String,
    /// 0 = base frame, i = the frame after DH row i.
    pub frame: usize,
    pub from: [f64; 3],
    pub to: [f64; 3],
    pub radius: f64,
    pub mass: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraParent {
    /// Fixed to the robot base (a stereo head on a frame).
    Base,
    /// Moves with the hand (a wrist webcam).
    Tool,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    pub name: String,
    /// LCM channel of its `image_t`.
    pub channel: String,
    pub parent: CameraParent,
    /// Mount, in the parent's frame: the optical centre, a point it looks at,
    /// and the direction that is "up" in the image.
    pub position: [f64; 3],
    pub look_at: [f64; 3],
    pub up: [f64; 3],
    pub width: u32,
    pub height: u32,
    pub horizontal_fov_deg: f64,
    pub stereo: bool,
    /// Stereo baseline, metres (required when `stereo`).
    #[serde(default)]
    pub baseline: Option<f64>,
    /// A camera on the base only: the joint configuration the arm holds
    /// while this camera takes its images, clear of its view (a detector
    /// fires on the arm as readily as on an object). Absent: the arm looks
    /// from wherever it is, at home before a pick.
    #[serde(default)]
    pub view_pose: Option<Vec<f64>>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelsConfig {
    pub joint_trajectory: String,
    pub gripper_command: String,
    pub arm_status: String,
    /// Simulator only: object poses for tests and evaluation.
    pub ground_truth: String,
    /// Simulator only: the lockstep release of its clock (`sim_clock_t`).
    pub sim_clock: String,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverConfig {
    pub status_rate_hz: f64,
    /// Where the arm rests at start-up and between picks, radians.
    pub home: Vec<f64>,
    /// The most the arm carries in its hand, kg (the vendor's payload).
    pub payload: f64,
}

/// A whole robot file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    pub name: String,
    pub description: String,
    pub base: BaseConfig,
    pub table: TableConfig,
    #[serde(default)]
    pub chain: ChainConfig,
    pub joints: Vec<JointConfig>,
    pub tool: ToolConfig,
    pub gripper: GripperConfig,
    pub links: Vec<LinkConfig>,
    #[serde(default)]
    pub cameras: Vec<CameraConfig>,
    pub channels: ChannelsConfig,
    pub driver: DriverConfig,
}

/// The robot files shipped in `config/`, compiled in so that the demo runs on
/// built-in defaults from any directory.
pub const BUILTIN: [(&str, &str); 2] = [
    ("stair1", include_str!("../../../config/stair1.toml")),
    ("stair2", include_str!("../../../config/stair2.toml")),
];

const UNIT_TOLERANCE: f64 = 1e-6;
/// How far `lower`/`upper` may differ from the vendor's figures (these are
/// written with six decimals).
const VENDOR_TOLERANCE: f64 = 1e-5;

impl RobotConfig {
    /// Reads and checks a robot file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// A built-in robot by name ("stair1", "stair2").
    pub fn builtin(name: &str) -> Result<Self, ConfigError> {
        let (_, text) =
            BUILTIN
                .iter()
                .find(|(n, _)| *n == name)
                .ok_or_else(|| ConfigError::UnknownRobot {
                    name: name.to_string(),
                    known: BUILTIN
                        .iter()
                        .map(|(n, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", "),
                })?;
        Self::parse(text, &format!("config/{name}.toml (built in)"))
    }

    /// A robot by name if it is built in, else a path to a file.
    pub fn load_named_or_path(name_or_path: &str) -> Result<Self, ConfigError> {
        if BUILTIN.iter().any(|(n, _)| *n == name_or_path) {
            Self::builtin(name_or_path)
        } else {
            Self::load(name_or_path)
        }
    }

    /// Parses and checks TOML text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, ConfigError> {
        let value: toml::Value = text
            .parse::<toml::Table>()
            .map(toml::Value::Table)
            .map_err(|e| ConfigError::Syntax {
                file: file.to_string(),
                message: e.to_string(),
            })?;
        let config: RobotConfig = serde_path_to_error::deserialize(value).map_err(|e| {
            let key = e.path().to_string();
            ConfigError::Key {
                file: file.to_string(),
                key: if key == "." {
                    "(top level)".into()
                } else {
                    key
                },
                message: e.into_inner().to_string(),
            }
        })?;
        config.validate(file)?;
        Ok(config)
    }

    fn validate(&self, file: &str) -> Result<(), ConfigError> {
        let bad = |key: String, expected: String, found: String| ConfigError::Invalid {
            file: file.to_string(),
            key,
            expected,
            found,
        };
        let finite = |key: &str, v: f64| -> Result<(), ConfigError> {
            if v.is_finite() {
                Ok(())
            } else {
                Err(bad(key.into(), "a finite number".into(), v.to_string()))
            }
        };
        let positive = |key: &str, v: f64| -> Result<(), ConfigError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(key.into(), "a positive number".into(), v.to_string()))
            }
        };
        // One angle per joint, each within its joint's limits.
        let configuration = |key: &str, q: &[f64]| -> Result<(), ConfigError> {
            if q.len() != self.joints.len() {
                return Err(bad(
                    key.into(),
                    format!("{} joint angles", self.joints.len()),
                    format!("{} values", q.len()),
                ));
            }
            for (i, (&v, j)) in q.iter().zip(&self.joints).enumerate() {
                if !(v >= j.lower && v <= j.upper) {
                    return Err(bad(
                        format!("{key}[{i}]"),
                        format!("an angle within {} .. {} ({})", j.lower, j.upper, j.name),
                        v.to_string(),
                    ));
                }
            }
            Ok(())
        };
        let finite3 = |key: &str, v: &[f64; 3]| -> Result<(), ConfigError> {
            for (i, c) in v.iter().enumerate() {
                finite(&format!("{key}[{i}]"), *c)?;
            }
            Ok(())
        };

        if self.joints.is_empty() {
            return Err(bad(
                "joints".into(),
                "at least one [[joints]] table".into(),
                "none".into(),
            ));
        }
        for (i, j) in self.joints.iter().enumerate() {
            let k = |field: &str| format!("joints[{i}].{field}");
            for (field, v) in [
                ("dh.a", j.dh.a),
                ("dh.alpha", j.dh.alpha),
                ("dh.d", j.dh.d),
                ("dh.theta_offset", j.dh.theta_offset),
                ("lower", j.lower),
                ("upper", j.upper),
            ] {
                finite(&k(field), v)?;
            }
            if j.lower > j.upper {
                return Err(bad(
                    k("lower"),
                    format!("lower <= upper ({})", j.upper),
                    j.lower.to_string(),
                ));
            }
            positive(&k("max_velocity"), j.max_velocity)?;
            positive(&k("max_acceleration"), j.max_acceleration)?;
            positive(&k("max_effort"), j.max_effort)?;
            if let Some(v) = &j.vendor {
                let (lo, hi) = v.limits();
                if (lo - j.lower).abs() > VENDOR_TOLERANCE
                    || (hi - j.upper).abs() > VENDOR_TOLERANCE
                {
                    return Err(bad(
                        k("lower"),
                        format!("the vendor's range, {lo:.6} .. {hi:.6} rad"),
                        format!("{} .. {}", j.lower, j.upper),
                    ));
                }
            }
        }
        let mut names = std::collections::HashSet::new();
        for (i, j) in self.joints.iter().enumerate() {
            if !names.insert(j.name.as_str()) {
                return Err(bad(
                    format!("joints[{i}].name"),
                    "a name no other joint has".into(),
                    j.name.clone(),
                ));
            }
        }
        finite3("chain.base_xyz", &self.chain.base_xyz)?;
        finite3("tool.xyz", &self.tool.xyz)?;
        finite3("tool.rpy", &self.tool.rpy)?;
        finite3("base.xyz_in_table", &self.base.xyz_in_table)?;
        finite3("base.rpy_in_table", &self.base.rpy_in_table)?;
        finite("table.top_z", self.table.top_z)?;
        positive("table.size_xy[0]", self.table.size_xy[0])?;
        positive("table.size_xy[1]", self.table.size_xy[1])?;
        positive("table.thickness", self.table.thickness)?;

        let g = &self.gripper;
        positive("gripper.max_opening", g.max_opening)?;
        if !(g.min_opening >= 0.0 && g.min_opening < g.max_opening) {
            return Err(bad(
                "gripper.min_opening".into(),
                format!("0 <= min_opening < max_opening ({})", g.max_opening),
                g.min_opening.to_string(),
            ));
        }
        unit("gripper.closing_axis", &g.closing_axis)
            .map_err(|(e, f)| bad("gripper.closing_axis".into(), e, f))?;
        positive("gripper.finger_length", g.finger_length)?;
        positive("gripper.finger_width", g.finger_width)?;
        positive("gripper.finger_thickness", g.finger_thickness)?;
        positive("gripper.max_force", g.max_force)?;
        positive("gripper.max_speed", g.max_speed)?;
        positive("gripper.mass", g.mass)?;
        if g.kind == GripperKind::ThreeFinger {
            match g.finger_spacing {
                Some(s) if s.is_finite() && s > 0.0 => {}
                other => {
                    return Err(bad(
                        "gripper.finger_spacing".into(),
                        "a positive number for a three_finger hand".into(),
                        format!("{other:?}"),
                    ))
                }
            }
        }

        for (i, l) in self.links.iter().enumerate() {
            if l.frame > self.joints.len() {
                return Err(bad(
                    format!("links[{i}].frame"),
                    format!("a frame index 0..={}", self.joints.len()),
                    l.frame.to_string(),
                ));
            }
            finite3(&format!("links[{i}].from"), &l.from)?;
            finite3(&format!("links[{i}].to"), &l.to)?;
            positive(&format!("links[{i}].radius"), l.radius)?;
            positive(&format!("links[{i}].mass"), l.mass)?;
        }

        for (i, c) in self.cameras.iter().enumerate() {
            let k = |field: &str| format!("cameras[{i}].{field}");
            finite3(&k("position"), &c.position)?;
            finite3(&k("look_at"), &c.look_at)?;
            finite3(&k("up"), &c.up)?;
            let view = sub(&c.look_at, &c.position);
            if norm(&view) < 1e-9 {
                return Err(bad(
                    k("look_at"),
                    "a point different from position".into(),
                    format!("{:?}", c.look_at),
                ));
            }
            if norm(&cross(&view, &c.up)) < 1e-9 * norm(&view) * norm(&c.up).max(1e-300) {
                return Err(bad(
                    k("up"),
                    "a direction not parallel to the viewing direction".into(),
                    format!("{:?}", c.up),
                ));
            }
            if c.width == 0 || c.height == 0 {
                return Err(bad(
                    k("width"),
                    "a non-zero image size".into(),
                    format!("{}x{}", c.width, c.height),
                ));
            }
            if !(c.horizontal_fov_deg > 0.0 && c.horizontal_fov_deg < 180.0) {
                return Err(bad(
                    k("horizontal_fov_deg"),
                    "an angle between 0 and 180 degrees".into(),
                    c.horizontal_fov_deg.to_string(),
                ));
            }
            if c.stereo {
                match c.baseline {
                    Some(b) if b.is_finite() && b > 0.0 => {}
                    other => {
                        return Err(bad(
                            k("baseline"),
                            "a positive baseline for a stereo camera".into(),
                            format!("{other:?}"),
                        ))
                    }
                }
            }
            if let Some(q) = &c.view_pose {
                if c.parent != CameraParent::Base {
                    return Err(bad(
                        k("view_pose"),
                        "no view pose on a camera that moves with the hand (its views are the \
                         executive's viewpoints)"
                            .into(),
                        format!("{q:?}"),
                    ));
                }
                configuration(&k("view_pose"), q)?;
            }
        }
        positive("driver.status_rate_hz", self.driver.status_rate_hz)?;
        positive("driver.payload", self.driver.payload)?;
        configuration("driver.home", &self.driver.home)?;
        Ok(())
    }
}

fn unit(_key: &str, v: &[f64; 3]) -> Result<(), (String, String)> {
    let n = norm(v);
    if n.is_finite() && (n - 1.0).abs() <= UNIT_TOLERANCE {
        Ok(())
    } else {
        Err(("a unit vector".into(), format!("{v:?} (length {n})")))
    }
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}
