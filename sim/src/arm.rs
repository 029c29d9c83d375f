//! The arm and its gripper as one rapier multibody built from the robot
//! config: a fixed base, one dynamic body per DH frame with revolute joints
//! whose position motors have the config's effort limits, and fingers on
//! prismatic joints that close under a force limit.

use ::nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use kinematics::{GripperKind, Robot, PALM_THICKNESS};
use rapier3d::prelude::*;

use crate::convert;
use crate::SimError;

/// How far a joint's servo lets it deviate before it pushes with its full
/// effort, radians. The joints are force-based springs of stiffness
/// `max_effort / ARM_SERVO_SATURATION` (N m/rad), so a load sags a joint in
/// proportion to the load, as a stiff position loop on a harmonic drive
/// does. Acceleration-based motors scale the stiffness by the link's own
/// inertia instead: the Katana's wrist rotation (about 1e-4 kg m^2) then
/// held 0.25 N m/rad, and a lifted mug's weight off its axis turned it past
/// the 0.25 rad fault limit. At 0.1 rad a held mug turns no joint by more
/// than 0.01 rad; 0.05 rad picked as many in the demos (see sim/README.md).
const ARM_SERVO_SATURATION: f64 = 0.1;
/// Servo bandwidth of the arm joints, rad/s: the damping is the stiffness
/// times `2 / ARM_SERVO_OMEGA`, so the drivers' position loops settle within
/// a few hundredths of a second, well inside a trajectory segment.
const ARM_SERVO_OMEGA: f64 = 50.0;
/// The finger servo reaches its force limit this far from its target,
/// metres: a finger blocked by an object squeezes it with the limit force.
const FINGER_SATURATION: f64 = 0.002;
/// Friction of the finger pads (rubber) and of the arm's shell.
pub const FINGER_FRICTION: f32 = 1.2;
const LINK_FRICTION: f32 = 0.5;
/// A DH frame without a link capsule still needs mass and inertia for the
/// articulated-body solve: a small ball's worth (housing, motor).
const PHANTOM_MASS: f32 = 0.05;
const PHANTOM_RADIUS: f32 = 0.03;
/// Share of the gripper's mass in each finger; the rest sits in the palm.
const FINGER_MASS_SHARE: f64 = 0.2;

/// One finger: a body on a prismatic joint whose coordinate is the distance
/// of its inner face from the grasp centre along its side of the closing axis.
#[derive(Debug, Clone, Copy)]
pub struct Finger {
    pub body: RigidBodyHandle,
    pub joint: MultibodyJointHandle,
    /// +1: on the +closing side; -1: opposite.
    pub side: f64,
}

/// What of the arm lives in the physics sets.
#[derive(Debug, Clone)]
pub struct Arm {
    pub base: RigidBodyHandle,
    /// Body i-1 carries DH frame i (1..=dof).
    pub links: Vec<RigidBodyHandle>,
    pub joints: Vec<MultibodyJointHandle>,
    pub fingers: Vec<Finger>,
    pub gripper: kinematics::GripperConfig,
    /// Motor gains of the arm joints, per joint (force based: N m/rad and
    /// N m s/rad; [`servo_gains`]).
    pub kp: Vec<f32>,
    pub kd: Vec<f32>,
}

/// A joint servo's stiffness and damping for its effort limit
/// ([`ARM_SERVO_SATURATION`], [`ARM_SERVO_OMEGA`]).
pub fn servo_gains(max_effort: f64) -> (f32, f32) {
    let kp = max_effort / ARM_SERVO_SATURATION;
    (kp as f32, (2.0 * kp / ARM_SERVO_OMEGA) as f32)
}

fn link_groups() -> InteractionGroups {
    InteractionGroups::new(
        crate::world::GROUP_ARM,
        Group::ALL,
        InteractionTestMode::And,
    )
}

/// The rotation whose x axis is `x` and z axis is `z` (orthonormal).
fn frame_xz(x: &Vector3<f64>, z: &Vector3<f64>) -> UnitQuaternion<f64> {
    let y = z.cross(x);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(
        &[*x, y, *z],
    )))
}

/// Turns rapier's joint axis (x) onto the DH joint axis (z).
fn x_to_z() -> Isometry3<f64> {
    Isometry3::rotation(Vector3::y() * -std::f64::consts::FRAC_PI_2)
}

impl Arm {
    /// Builds the arm at configuration `q` (within limits).
    pub fn build(
        robot: &Robot,
        q: &[f64],
        bodies: &mut RigidBodySet,
        colliders: &mut ColliderSet,
        multibodies: &mut MultibodyJointSet,
    ) -> Result<Arm, SimError> {
        robot.check_limits(q)?;
        let cfg = robot.config();
        let frames = robot.frames(q)?;
        let dof = robot.dof();

        let base = bodies.insert(RigidBodyBuilder::fixed().build());
        let mut links = Vec::with_capacity(dof);
        for f in &frames[1..] {
            // The drivers compensate the arm's own weight; loads (a held
            // object) still act through contacts.
            let b = RigidBodyBuilder::dynamic()
                .pose(convert::pose(f))
                .gravity_scale(0.0)
                // Motor targets change without waking sleeping bodies.
                .can_sleep(false)
                .build();
            links.push(bodies.insert(b));
        }
        let body_of_frame = |i: usize| if i == 0 { base } else { links[i - 1] };

        let mut massless = vec![true; dof + 1];
        for l in &cfg.links {
            let c = ColliderBuilder::capsule_from_endpoints(
                convert::vector(&Vector3::from(l.from)),
                convert::vector(&Vector3::from(l.to)),
                l.radius as f32,
            )
            .mass(l.mass as f32)
            .friction(LINK_FRICTION)
            .collision_groups(link_groups())
            .build();
            colliders.insert_with_parent(c, body_of_frame(l.frame), bodies);
            massless[l.frame] = false;
        }
        for (i, &m) in massless.iter().enumerate().skip(1) {
            if m && i != dof {
                let c = ColliderBuilder::ball(PHANTOM_RADIUS)
                    .mass(PHANTOM_MASS)
                    .collision_groups(InteractionGroups::none())
                    .build();
                colliders.insert_with_parent(c, body_of_frame(i), bodies);
            }
        }

        // Revolute joint i: its frame on body i-1 is DH frame i-1 turned by
        // theta_offset; on body i it is the inverse of the row's fixed part
        // Tz(d) Tx(a) Rx(alpha). Rapier turns about the joint frame's x.
        let (kp, kd): (Vec<f32>, Vec<f32>) =
            cfg.joints.iter().map(|j| servo_gains(j.max_effort)).unzip();
        let mut joints = Vec::with_capacity(dof);
        for (i, j) in cfg.joints.iter().enumerate() {
            let before = if i == 0 {
                *robot.chain_base()
            } else {
                Isometry3::identity()
            };
            let frame1 = before * Isometry3::rotation(Vector3::z() * j.dh.theta_offset) * x_to_z();
            let fixed = Isometry3::translation(0.0, 0.0, j.dh.d)
                * Isometry3::translation(j.dh.a, 0.0, 0.0)
                * Isometry3::rotation(Vector3::x() * j.dh.alpha);
            let frame2 = fixed.inverse() * x_to_z();
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(convert::pose(&frame1))
                .local_frame2(convert::pose(&frame2))
                .limits(JointAxis::AngX, [j.lower as f32, j.upper as f32])
                .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                .set_motor(JointAxis::AngX, q[i] as f32, 0.0, kp[i], kd[i])
                .motor_max_force(JointAxis::AngX, j.max_effort as f32)
                .contacts_enabled(false)
                .build();
            let h = multibodies
                .insert(body_of_frame(i), links[i], joint, true)
                .ok_or_else(|| SimError::Build(format!("joint {} closes a loop", j.name)))?;
            joints.push(h);
        }

        let fingers = Self::build_hand(
            robot,
            &frames,
            links[dof - 1],
            bodies,
            colliders,
            multibodies,
        )?;

        let arm = Arm {
            base,
            links,
            joints,
            fingers,
            gripper: cfg.gripper.clone(),
            kp,
            kd,
        };
        arm.set_configuration(q, cfg.gripper.max_opening, bodies, multibodies);
        if let Some((mb, _)) = multibodies.get_mut(arm.joints[0]) {
            mb.set_self_contacts_enabled(false);
        }
        Ok(arm)
    }

    /// The palm and the fingers on the last link.
    fn build_hand(
        robot: &Robot,
        frames: &[Isometry3<f64>],
        hand: RigidBodyHandle,
        bodies: &mut RigidBodySet,
        colliders: &mut ColliderSet,
        multibodies: &mut MultibodyJointSet,
    ) -> Result<Vec<Finger>, SimError> {
        let g = &robot.config().gripper;
        let tool = *robot.tool_offset();
        let c = Vector3::from(g.closing_axis);
        let z = Vector3::z();
        let lateral = z.cross(&c);
        let half_len = g.finger_length / 2.0;

        // Palm: a plate across the closing axis behind the fingers.
        let span = g.max_opening + 2.0 * g.finger_thickness;
        let spacing = g.finger_spacing.unwrap_or(0.0);
        let palm_he = Vector3::new(
            (span / 2.0).max(g.finger_width),
            (g.finger_width + spacing).max(g.finger_width) / 2.0,
            PALM_THICKNESS / 2.0,
        );
        let palm_rot = frame_xz(&c, &z);
        let palm_pose = tool
            * Isometry3::from_parts(
                Translation3::new(0.0, 0.0, -half_len - PALM_THICKNESS / 2.0),
                palm_rot,
            );
        // Three fingers take 60 % of the hand's mass, two 40 %.
        let n_fingers = match g.kind {
            GripperKind::ParallelPlate => 2.0,
            GripperKind::ThreeFinger => 3.0,
        };
        let palm_mass = g.mass * (1.0 - FINGER_MASS_SHARE * n_fingers);
        colliders.insert_with_parent(
            ColliderBuilder::cuboid(palm_he.x as f32, palm_he.y as f32, palm_he.z as f32)
                .position(convert::pose(&palm_pose))
                .mass(palm_mass as f32)
                .friction(LINK_FRICTION)
                .collision_groups(link_groups())
                .build(),
            hand,
            bodies,
        );

        // (side, lateral offset) of each finger.
        let layout: Vec<(f64, f64)> = match g.kind {
            GripperKind::ParallelPlate => vec![(1.0, 0.0), (-1.0, 0.0)],
            GripperKind::ThreeFinger => {
                let s = g.finger_spacing.unwrap_or(g.finger_width * 2.0) / 2.0;
                vec![(1.0, 0.0), (-1.0, s), (-1.0, -s)]
            }
        };
        let tool_pose = frames[frames.len() - 1] * tool;
        let (kf, df) = finger_gains(g);
        let mut fingers = Vec::new();
        for (side, off) in layout {
            // Joint frame: x outwards along this finger's side of the
            // closing axis, z along the approach; the finger body's frame is
            // the joint frame moved by the coordinate.
            let rot = frame_xz(&(c * side), &z);
            let frame1 = tool * Isometry3::from_parts(Translation3::from(lateral * off), rot);
            let start = g.max_opening / 2.0;
            let world = tool_pose
                * Isometry3::from_parts(Translation3::from(lateral * off), rot)
                * Isometry3::translation(start, 0.0, 0.0);
            let body = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .pose(convert::pose(&world))
                    .gravity_scale(0.0)
                    .can_sleep(false)
                    .ccd_enabled(true)
                    .build(),
            );
            let he = Vector3::new(g.finger_thickness / 2.0, g.finger_width / 2.0, half_len);
            colliders.insert_with_parent(
                ColliderBuilder::cuboid(he.x as f32, he.y as f32, he.z as f32)
                    .translation(convert::vector(&Vector3::new(he.x, 0.0, 0.0)))
                    .mass((g.mass * FINGER_MASS_SHARE) as f32)
                    .friction(FINGER_FRICTION)
                    .collision_groups(link_groups())
                    .build(),
                body,
                bodies,
            );
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_PRISMATIC_AXES)
                .local_frame1(convert::pose(&frame1))
                .local_frame2(Pose::IDENTITY)
                .limits(
                    JointAxis::LinX,
                    [(g.min_opening / 2.0) as f32, (g.max_opening / 2.0) as f32],
                )
                .motor_model(JointAxis::LinX, MotorModel::ForceBased)
                .set_motor(JointAxis::LinX, start as f32, 0.0, kf, df)
                .motor_max_force(JointAxis::LinX, g.max_force as f32)
                .contacts_enabled(false)
                .build();
            let h = multibodies
                .insert(hand, body, joint, true)
                .ok_or_else(|| SimError::Build("finger joint closes a loop".into()))?;
            fingers.push(Finger {
                body,
                joint: h,
                side,
            });
        }
        Ok(fingers)
    }

    /// Places the arm at `q` with each finger at `opening / 2`, at rest,
    /// and points the motors there.
    pub fn set_configuration(
        &self,
        q: &[f64],
        opening: f64,
        bodies: &mut RigidBodySet,
        multibodies: &mut MultibodyJointSet,
    ) {
        let current = self.positions(multibodies);
        let fingers = self.finger_positions(multibodies);
        let mut moves: Vec<(Option<usize>, f64)> = Vec::new();
        for (i, &h) in self.joints.iter().enumerate() {
            moves.push((assembly_id(multibodies, h), q[i] - current[i]));
        }
        for (k, f) in self.fingers.iter().enumerate() {
            moves.push((
                assembly_id(multibodies, f.joint),
                opening / 2.0 - fingers[k],
            ));
        }
        let link_ids: Vec<Option<usize>> = self
            .joints
            .iter()
            .map(|&h| multibodies.get(h).map(|(_, id)| id))
            .collect();
        let Some((mb, _)) = multibodies.get_mut(self.joints[0]) else {
            return;
        };
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (a, d) in moves {
            if let Some(slot) = a.and_then(|a| disp.get_mut(a)) {
                *slot = d as f32;
            }
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        for (i, id) in link_ids.iter().enumerate() {
            if let Some(l) = id.and_then(|id| mb.link_mut(id)) {
                l.joint
                    .data
                    .set_motor(JointAxis::AngX, q[i] as f32, 0.0, self.kp[i], self.kd[i]);
            }
        }
        mb.forward_kinematics(bodies, false);
        mb.update_rigid_bodies(bodies, false);
    }

    fn coord(multibodies: &MultibodyJointSet, h: MultibodyJointHandle, axis: usize) -> f64 {
        multibodies
            .get(h)
            .and_then(|(mb, id)| mb.link(id))
            .map_or(f64::NAN, |l| l.joint().coords()[axis] as f64)
    }

    fn velocity(multibodies: &MultibodyJointSet, h: MultibodyJointHandle) -> f64 {
        multibodies
            .get(h)
            .and_then(|(mb, id)| mb.link(id).map(|l| mb.joint_velocity(l)[0] as f64))
            .unwrap_or(f64::NAN)
    }

    /// Joint angles, radians.
    pub fn positions(&self, multibodies: &MultibodyJointSet) -> Vec<f64> {
        self.joints
            .iter()
            .map(|&h| Self::coord(multibodies, h, 3))
            .collect()
    }

    /// Joint velocities, rad/s.
    pub fn velocities(&self, multibodies: &MultibodyJointSet) -> Vec<f64> {
        self.joints
            .iter()
            .map(|&h| Self::velocity(multibodies, h))
            .collect()
    }

    /// Each finger's inner-face distance from the grasp centre, metres.
    pub fn finger_positions(&self, multibodies: &MultibodyJointSet) -> Vec<f64> {
        self.fingers
            .iter()
            .map(|f| Self::coord(multibodies, f.joint, 0))
            .collect()
    }

    /// The measured opening between opposing finger faces: the lone
    /// finger's (or first finger's) coordinate plus the mean of the others'.
    pub fn opening(&self, multibodies: &MultibodyJointSet) -> f64 {
        let p = self.finger_positions(multibodies);
        match p.split_first() {
            Some((first, rest)) if !rest.is_empty() => {
                first + rest.iter().sum::<f64>() / rest.len() as f64
            }
            _ => f64::NAN,
        }
    }

    /// Points joint `i`'s motor at `(position, velocity)` with effort limit
    /// `max_effort` (0 holds nothing: a freed joint).
    pub fn set_joint_target(
        &self,
        multibodies: &mut MultibodyJointSet,
        i: usize,
        position: f64,
        velocity: f64,
        max_effort: f64,
    ) {
        if let Some((mb, id)) = multibodies.get_mut(self.joints[i]) {
            if let Some(l) = mb.link_mut(id) {
                l.joint.data.set_motor(
                    JointAxis::AngX,
                    position as f32,
                    velocity as f32,
                    self.kp[i],
                    self.kd[i],
                );
                l.joint
                    .data
                    .set_motor_max_force(JointAxis::AngX, max_effort as f32);
            }
        }
    }

    /// Points every finger at `half_opening` (moving at `speed`), pushing
    /// with at most `force` newtons.
    pub fn set_finger_targets(
        &self,
        multibodies: &mut MultibodyJointSet,
        half_opening: f64,
        speed: f64,
        force: f64,
    ) {
        let (kf, df) = finger_gains(&self.gripper);
        // Each side of the hand squeezes with `force` whatever its number
        // of fingers, so the object is not pushed towards the lone finger.
        let per_side = |side: f64| {
            self.fingers
                .iter()
                .filter(|f| f.side == side)
                .count()
                .max(1)
        };
        for f in &self.fingers {
            let force = force / per_side(f.side) as f64;
            if let Some((mb, id)) = multibodies.get_mut(f.joint) {
                if let Some(l) = mb.link_mut(id) {
                    l.joint.data.set_motor(
                        JointAxis::LinX,
                        half_opening as f32,
                        speed as f32,
                        kf,
                        df,
                    );
                    l.joint
                        .data
                        .set_motor_max_force(JointAxis::LinX, force as f32);
                }
            }
        }
    }
}

/// Force-based finger gains: stiff enough to reach the force limit within
/// [`FINGER_SATURATION`], critically damped for the finger's mass.
fn finger_gains(g: &kinematics::GripperConfig) -> (f32, f32) {
    let k = g.max_force / FINGER_SATURATION;
    let m = g.mass * FINGER_MASS_SHARE;
    (k as f32, (2.0 * (k * m).sqrt()) as f32)
}

/// The index of a joint's coordinate in its multibody's generalized vector.
fn assembly_id(multibodies: &MultibodyJointSet, h: MultibodyJointHandle) -> Option<usize> {
    multibodies
        .get(h)
        .and_then(|(mb, id)| mb.link(id))
        .map(|l| l.assembly_id())
}
