//! The simulated robot, steppable in-process: it takes the driver's
//! commands (trajectories, gripper commands), steps the physics at a fixed
//! time step and reports what an arm driver reports, plus ground truth.

use ::nalgebra::{Isometry3, Vector3};
use kinematics::Robot;
use lcmtypes::stair::{
    arm_status_t, gripper_command_t, joint_trajectory_t, object_state_t, sim_ground_truth_t,
};

use crate::convert;
use crate::trajectory::Trajectory;
use crate::world::{SceneKind, World, WorldOptions};
use crate::SimError;

/// How long the world settles (objects come to rest on their supports)
/// before the clock starts, seconds.
pub const SETTLE_TIME: f64 = 0.4;
/// A joint further than this from its commanded position for longer than
/// [`FOLLOWING_TIME`] stops the arm with a following-error fault, as the
/// real drivers do.
pub const FOLLOWING_ERROR: f64 = 0.25;
pub const FOLLOWING_TIME: f64 = 0.3;

#[derive(Debug, Clone)]
pub struct SimOptions {
    pub world: WorldOptions,
    /// Simulated time 0 as microseconds since the Unix epoch (the utime of
    /// everything published). Fixed in tests so runs compare equal.
    pub epoch_utime: i64,
}

impl SimOptions {
    pub fn new(scene: SceneKind, object: crate::ObjectSpec, seed: u64) -> Self {
        Self {
            world: WorldOptions::new(scene, object, seed),
            epoch_utime: 0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Gripper {
    /// Where each finger's face is headed (half the commanded opening).
    goal: f64,
    /// The ramped target, moving towards `goal` at the finger speed.
    target: f64,
    force: f64,
}

/// The simulator.
pub struct Sim {
    robot: Robot,
    pub world: World,
    options: SimOptions,
    time: f64,
    steps: u64,
    active: Option<Trajectory>,
    active_start: f64,
    state: i8,
    fault: String,
    plan_id: i64,
    /// Commanded joint positions and velocities this step.
    command: (Vec<f64>, Vec<f64>),
    gripper: Gripper,
    frozen: Vec<Option<f64>>,
    following_since: Option<f64>,
}

impl Sim {
    pub fn new(robot: Robot, options: SimOptions) -> Result<Sim, SimError> {
        let world = World::build(&robot, &options.world)?;
        let home = robot.config().driver.home.clone();
        let g = &robot.config().gripper;
        let gripper = Gripper {
            goal: g.max_opening / 2.0,
            target: g.max_opening / 2.0,
            force: g.max_force,
        };
        let dof = robot.dof();
        let mut sim = Sim {
            robot,
            world,
            options,
            time: 0.0,
            steps: 0,
            active: None,
            active_start: 0.0,
            state: arm_status_t::STATE_IDLE,
            fault: String::new(),
            plan_id: 0,
            command: (home, vec![0.0; dof]),
            gripper,
            frozen: vec![None; dof],
            following_since: None,
        };
        let settle = (SETTLE_TIME / sim.dt()).round() as usize;
        for _ in 0..settle {
            sim.step();
        }
        sim.time = 0.0;
        sim.steps = 0;
        Ok(sim)
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    pub fn options(&self) -> &SimOptions {
        &self.options
    }

    pub fn dt(&self) -> f64 {
        self.world.physics.params.dt as f64
    }

    /// Simulated seconds since start (after settling).
    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time as microseconds since the Unix epoch.
    pub fn utime(&self) -> i64 {
        self.options.epoch_utime + (self.time * 1e6).round() as i64
    }

    pub fn state(&self) -> i8 {
        self.state
    }

    pub fn fault_message(&self) -> &str {
        &self.fault
    }

    /// Stops the arm in STATE_FAULT with `message` (the arm holds where it is).
    pub fn fault(&mut self, message: String) {
        tracing::warn!(robot = self.robot.name(), %message, "arm fault");
        // Stop where the arm is.
        let q = self.joint_positions();
        let dof = q.len();
        self.command = (q, vec![0.0; dof]);
        self.active = None;
        self.state = arm_status_t::STATE_FAULT;
        self.fault = message;
    }

    /// Takes a trajectory: executes it from the next step, or refuses it
    /// (the arm stops in STATE_FAULT with the reason as fault message).
    pub fn command_trajectory(&mut self, msg: &joint_trajectory_t) -> Result<(), String> {
        let q = self.joint_positions();
        match Trajectory::from_message(msg, &self.robot, &q) {
            Ok(t) => {
                tracing::debug!(
                    plan_id = t.plan_id,
                    points = t.times.len(),
                    duration = t.duration(),
                    "trajectory accepted"
                );
                self.plan_id = t.plan_id;
                self.active = Some(t);
                self.active_start = self.time;
                self.state = arm_status_t::STATE_MOVING;
                self.fault.clear();
                self.following_since = None;
                Ok(())
            }
            Err(e) => {
                let e = format!("rejected trajectory {}: {e}", msg.plan_id);
                self.plan_id = msg.plan_id;
                self.fault(e.clone());
                Err(e)
            }
        }
    }

    /// Opens or closes the gripper (force-limited). A malformed command is
    /// refused and changes nothing.
    pub fn command_gripper(&mut self, msg: &gripper_command_t) -> Result<(), String> {
        let g = &self.robot.config().gripper;
        if msg.robot != self.robot.name() {
            return Err(format!(
                "gripper command is for robot {:?}, this is {:?}",
                msg.robot,
                self.robot.name()
            ));
        }
        if !(msg.opening.is_finite() && msg.opening >= 0.0) {
            return Err(format!(
                "gripper opening {} m, expected a finite value >= 0",
                msg.opening
            ));
        }
        if !(msg.max_force.is_finite() && msg.max_force > 0.0) {
            return Err(format!(
                "gripper max_force {} N, expected a finite value > 0",
                msg.max_force
            ));
        }
        self.gripper.goal = msg.opening.clamp(g.min_opening, g.max_opening) / 2.0;
        // The hand cannot push harder than its motors.
        self.gripper.force = msg.max_force.min(g.max_force);
        Ok(())
    }

    /// Fault injection: joint `i` stops moving (a seized joint or brake);
    /// the arm keeps trying and faults on the following error.
    pub fn freeze_joint(&mut self, i: usize) -> Result<(), SimError> {
        let q = self.joint_positions();
        match q.get(i) {
            Some(&v) => {
                self.frozen[i] = Some(v);
                Ok(())
            }
            None => Err(SimError::BadOption(format!(
                "cannot freeze joint {i}: {} has {} joints",
                self.robot.name(),
                q.len()
            ))),
        }
    }

    /// Advances the simulation by one time step.
    pub fn step(&mut self) {
        let dt = self.dt();
        let next = self.time + dt;
        if let Some(t) = &self.active {
            self.command = t.sample(next - self.active_start);
            if next - self.active_start >= t.duration() {
                self.active = None;
                self.state = arm_status_t::STATE_DONE;
            }
        }
        let cfg = self.robot.config();
        for (i, j) in cfg.joints.iter().enumerate() {
            let (p, v, effort) = match self.frozen[i] {
                // A seized joint: held where it stopped whatever the load.
                Some(at) => (at, 0.0, 1e6),
                None => (self.command.0[i], self.command.1[i], j.max_effort),
            };
            self.world
                .arm
                .set_joint_target(&mut self.world.physics.multibodies, i, p, v, effort);
        }
        let g = &cfg.gripper;
        let step = g.max_speed / 2.0 * dt;
        let d = self.gripper.goal - self.gripper.target;
        self.gripper.target += d.clamp(-step, step);
        let speed = if d.abs() > step {
            d.signum() * g.max_speed / 2.0
        } else {
            0.0
        };
        self.world.arm.set_finger_targets(
            &mut self.world.physics.multibodies,
            self.gripper.target,
            speed,
            self.gripper.force,
        );
        self.world.physics.step();
        self.time = next;
        self.steps += 1;
        self.check_following();
    }

    fn check_following(&mut self) {
        if self.state != arm_status_t::STATE_MOVING {
            self.following_since = None;
            return;
        }
        let q = self.joint_positions();
        let worst = q
            .iter()
            .zip(&self.command.0)
            .enumerate()
            .map(|(i, (a, b))| (i, (a - b).abs()))
            .fold((0, 0.0), |m, x| if x.1 > m.1 { x } else { m });
        if worst.1 > FOLLOWING_ERROR {
            let since = *self.following_since.get_or_insert(self.time);
            if self.time - since >= FOLLOWING_TIME {
                let name = self.robot.config().joints[worst.0].name.clone();
                self.fault(format!(
                    "following error: joint {name} is {:.3} rad from its commanded position (limit {FOLLOWING_ERROR} rad for {FOLLOWING_TIME} s)",
                    worst.1
                ));
            }
        } else {
            self.following_since = None;
        }
    }

    /// Steps for `seconds` of simulated time.
    pub fn run_for(&mut self, seconds: f64) {
        let n = (seconds / self.dt()).round().max(0.0) as u64;
        for _ in 0..n {
            self.step();
        }
    }

    /// Puts the arm at `q` at once, at rest, commanded to stay there: a
    /// view from a viewpoint without the drive there (the rack training
    /// images, `crate::dataset`). The gripper keeps its goal.
    pub fn place_arm(&mut self, q: &[f64]) -> Result<(), SimError> {
        if q.len() != self.robot.dof() || q.iter().any(|v| !v.is_finite()) {
            return Err(SimError::BadOption(format!(
                "arm configuration {q:?}, expected {} finite joint angles",
                self.robot.dof()
            )));
        }
        let opening = 2.0 * self.gripper.target;
        let p = &mut self.world.physics;
        self.world
            .arm
            .set_configuration(q, opening, &mut p.bodies, &mut p.multibodies);
        // Colliders follow their bodies only in a step (forward kinematics
        // does not mark the links as moved); the renderer draws the arm
        // from its colliders.
        let arm = &self.world.arm;
        let links = arm.links.iter().chain(arm.fingers.iter().map(|f| &f.body));
        for &h in links {
            let Some(b) = p.bodies.get(h) else { continue };
            for &c in b.colliders() {
                if let Some(col) = p.colliders.get_mut(c) {
                    if let Some(local) = col.position_wrt_parent().copied() {
                        col.set_position(b.position() * local);
                    }
                }
            }
        }
        self.command = (q.to_vec(), vec![0.0; q.len()]);
        Ok(())
    }

    pub fn joint_positions(&self) -> Vec<f64> {
        self.world.arm.positions(&self.world.physics.multibodies)
    }

    pub fn joint_velocities(&self) -> Vec<f64> {
        self.world.arm.velocities(&self.world.physics.multibodies)
    }

    pub fn gripper_opening(&self) -> f64 {
        self.world.arm.opening(&self.world.physics.multibodies)
    }

    /// The tool frame (grasp centre) from the simulated hand body.
    pub fn tool_pose(&self) -> Isometry3<f64> {
        let hand = *self.world.arm.links.last().expect("an arm has joints");
        self.world.physics.pose(hand) * self.robot.tool_offset()
    }

    /// Pose of object `i` (0 = the scene's target object) in the base frame.
    pub fn object_pose(&self, i: usize) -> Option<Isometry3<f64>> {
        self.world
            .objects
            .get(i)
            .map(|o| self.world.physics.pose(o.body))
    }

    /// Whether object `i` touches fingers on both sides of the hand.
    pub fn in_hand(&self, i: usize) -> bool {
        let Some(o) = self.world.objects.get(i) else {
            return false;
        };
        let p = &self.world.physics;
        let Some(ob) = p.bodies.get(o.body) else {
            return false;
        };
        let mut sides = [false, false];
        for f in &self.world.arm.fingers {
            let Some(fb) = p.bodies.get(f.body) else {
                continue;
            };
            let touching = ob.colliders().iter().any(|&c1| {
                fb.colliders().iter().any(|&c2| {
                    p.narrow_phase
                        .contact_pair(c1, c2)
                        .is_some_and(|pair| pair.has_any_active_contact())
                })
            });
            if touching {
                sides[usize::from(f.side > 0.0)] = true;
            }
        }
        sides[0] && sides[1]
    }

    /// The driver's status message.
    pub fn status(&self) -> arm_status_t {
        let q = self.joint_positions();
        let v = self.joint_velocities();
        let efforts = self.efforts(&q, &v);
        let names = self.robot.joint_names();
        arm_status_t {
            utime: self.utime(),
            robot: self.robot.name().to_string(),
            num_joints: names.len() as i32,
            joint_names: names,
            positions: q,
            velocities: v,
            efforts,
            gripper_opening: self.gripper_opening(),
            state: self.state,
            fault_message: self.fault.clone(),
            plan_id: self.plan_id,
        }
    }

    /// Joint torques, estimated as the servo's demand (its spring and
    /// damper on the tracking error) within the effort limits: rapier does
    /// not report the motor impulses of multibody joints.
    fn efforts(&self, q: &[f64], v: &[f64]) -> Vec<f64> {
        let arm = &self.world.arm;
        self.robot
            .config()
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let demand = arm.kp[i] as f64 * (self.command.0[i] - q[i])
                    + arm.kd[i] as f64 * (self.command.1[i] - v[i]);
                demand.clamp(-j.max_effort, j.max_effort)
            })
            .collect()
    }

    /// The simulator's ground truth message.
    pub fn ground_truth(&self) -> sim_ground_truth_t {
        let p = &self.world.physics;
        let objects: Vec<object_state_t> = self
            .world
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let b = &p.bodies[o.body];
                let lin: Vector3<f64> = convert::to_vector(b.linvel());
                let ang: Vector3<f64> = convert::to_vector(b.angvel());
                object_state_t {
                    name: o.model.name.clone(),
                    id: o.render_id as i32,
                    pose: camera::pose_to_lcm(&convert::to_pose(b.position())),
                    linear_velocity: [lin.x, lin.y, lin.z],
                    angular_velocity: [ang.x, ang.y, ang.z],
                    mass: o.mass,
                    in_hand: self.in_hand(i),
                }
            })
            .collect();
        sim_ground_truth_t {
            utime: self.utime(),
            robot: self.robot.name().to_string(),
            scene: self.options.world.scene.name().to_string(),
            seed: self.options.world.seed as i64,
            tool_pose: camera::pose_to_lcm(&self.tool_pose()),
            gripper_opening: self.gripper_opening(),
            num_objects: objects.len() as i32,
            objects,
        }
    }

    /// Every body's pose as raw bits, for determinism checks.
    pub fn state_bits(&self) -> Vec<u32> {
        let mut out = Vec::new();
        for (_, b) in self.world.physics.bodies.iter() {
            let p = b.position();
            out.extend(
                [
                    p.translation.x,
                    p.translation.y,
                    p.translation.z,
                    p.rotation.x,
                    p.rotation.y,
                    p.rotation.z,
                    p.rotation.w,
                ]
                .map(f32::to_bits),
            );
        }
        out
    }
}
