//! Grasp to trajectory (paper Sec. 5): the collision world, the choice of
//! hand pose for 5- and 7-dof arms, IK, PRM through OMPL, straight-line
//! approach and lift, and time parameterisation into `joint_trajectory_t`.
//!
//! * [`world`]: parry3d collision world (table, obstacles, arm capsules,
//!   hand boxes, the target the fingers may touch), clearance queries.
//! * [`accessibility`]: Sec. 6.3's choice of the most accessible grasp point.
//! * [`grasp`]: downward/outward/tilted approaches and the wrist angle.
//! * [`plan`]: [`Planner::plan_pick`], the whole pipeline, with a reason
//!   for every failure.
//! * [`trajectory`]: limits-respecting timing and the wire form.

pub mod accessibility;
pub mod grasp;
pub mod picture;
pub mod plan;
pub mod scenes;
pub mod trajectory;
pub mod world;

pub use accessibility::{
    accessibility, most_accessible_first, Accessibility, AccessibilityWeights,
};
pub use grasp::{ApproachKind, GraspPose};
pub use plan::{
    clear_of_surfaces, lift_path, lift_trajectory, PickPlan, Planner, PlannerOptions,
    TABLE_CLEARANCE,
};
pub use trajectory::{Trajectory, TrajectoryPoint};
pub use world::{CollisionWorld, Contact, Obstacle};

use thiserror::Error;

#[derive(Debug, Error)]
pub enum PlanError {
    #[error("{0}")]
    BadInput(String),
    #[error(transparent)]
    Kinematics(#[from] kinematics::KinematicsError),
    #[error("the start configuration is in collision: {0}")]
    StartInCollision(String),
    #[error("out of reach: the grasp point is {distance:.3} m from the shoulder, the arm reaches at most {reach:.3} m")]
    OutOfReach { distance: f64, reach: f64 },
    #[error("no hand pose works for this grasp point: {tried}")]
    NoGrasp { tried: String },
    #[error("path planning: {0}")]
    Prm(#[from] ompl_bridge::PlanError),
    #[error("kinematics bridge: {0}")]
    Bridge(#[from] ompl_bridge::BridgeError),
}
