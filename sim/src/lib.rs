//! The simulator standing in for STAIR 1 (Katana, parallel-plate gripper,
//! wrist camera) and STAIR 2 (WAM, three-finger hand, stereo camera): a
//! rapier3d world built from the robot config and a scene, stepped at a
//! fixed time step, driven and observed only through the arm drivers' LCM
//! messages (see [`node`]).
//!
//! * [`Sim`]: the world plus the driver behaviour (trajectory checks and
//!   execution, force-limited gripper, status, ground truth), steppable
//!   in-process.
//! * [`view`]: the cameras and snapshots, rendered with `crates/render`.
//! * [`node`]: the LCM process loop (subscriptions, publication rates,
//!   pacing, fault injection).
//! * [`dataset`]: labelled training images of dishwasher racks from the
//!   robots' cameras (Sec. 6.3), written as a `stair synth` dataset.
//! * [`pick`]: scripted grasps from the objects' grasp labels and the
//!   paper's success test (lift ~0.3 m, hold 30 s, measure slip).
//!
//! Frames: the physics world frame is the robot base frame.

pub mod arm;
pub mod convert;
pub mod dataset;
pub mod node;
pub mod pick;
pub mod sim;
pub mod trajectory;
pub mod view;
pub mod world;

pub use crate::sim::{Sim, SimOptions};
pub use world::{ObjectSpec, SceneKind};

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Kinematics(#[from] kinematics::KinematicsError),
    #[error(transparent)]
    Config(#[from] kinematics::ConfigError),
    #[error("unknown object {name:?}: expected a class ({known}) or an .obj/.stl file")]
    UnknownObject { name: String, known: String },
    #[error("object {name}: {message}")]
    Object { name: String, message: String },
    #[error("unknown scene {0:?}, expected table, boxes or dishwasher")]
    UnknownScene(String),
    #[error("invalid option: {0}")]
    BadOption(String),
    #[error("building the simulation: {0}")]
    Build(String),
    #[error(transparent)]
    Render(#[from] render::RenderError),
    #[error(transparent)]
    Camera(#[from] camera::CameraError),
    #[error(transparent)]
    Lcm(#[from] lcm::LcmError),
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("inverse kinematics: {0}")]
    Ik(#[from] kinematics::IkError),
}
