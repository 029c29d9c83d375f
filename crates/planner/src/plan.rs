//! Grasp to trajectory (Sec. 5): choose the hand pose, solve IK, plan a
//! collision-free path to a pre-grasp pose with PRM (OMPL, through
//! `ompl_bridge`), then move in a straight line to the grasp and lift.

use std::sync::Arc;
use std::time::Duration;

use kinematics::{GraspTarget, IkOptions, Robot};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use ompl_bridge::{JointLimits, KdlChain, Prm, PrmOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::grasp::{candidate_poses, oriented_pose, GraspPose};
use crate::trajectory::Trajectory;
use crate::world::{CollisionWorld, Contact};
use crate::PlanError;

#[derive(Debug, Clone, PartialEq)]
pub struct PlannerOptions {
    /// Kept around every link and hand part in collision checks, metres.
    pub margin: f64,
    /// Pre-grasp distance back along the approach, metres.
    pub approach_distance: f64,
    /// 5-dof arm: grasp downward within this horizontal distance of the base
    /// axis, outward beyond it (footnote 9), metres.
    pub downward_radius: f64,
    /// Cartesian step of the straight-line approach and lift, metres.
    pub line_step: f64,
    /// Largest joint change allowed between two line steps, radians (a
    /// bigger one means the IK jumped to another branch).
    pub max_line_joint_step: f64,
    /// Lift after grasping, metres (the paper lifts about 1 ft).
    pub lift_height: f64,
    /// Extra opening beyond the smallest collision-free one, metres.
    pub opening_clearance: f64,
    /// IK solutions sampled over the 7-dof arm's redundancy.
    pub redundancy_samples: usize,
    /// PRM time limit per query.
    pub time_limit: Duration,
    /// Motion-check resolution (fraction of the joint space's extent).
    pub resolution: f64,
    /// Milestones grown into the roadmap before the first query.
    pub roadmap_milestones: u32,
    /// Plan the gripper opening as one more dimension (the Katana in
    /// clutter: the hand may narrow to pass between obstacles).
    pub plan_opening: bool,
    /// Seeds IK restarts, redundancy sampling and PRM.
    pub seed: u64,
    /// Trajectory sampling period, seconds; speed fraction of the limits
    /// for transit and for the slow approach.
    pub sample_dt: f64,
    pub transit_speed: f64,
    pub approach_speed: f64,
}

impl Default for PlannerOptions {
    fn default() -> Self {
        Self {
            margin: 0.005,
            approach_distance: 0.1,
            downward_radius: 0.35,
            line_step: 0.01,
            max_line_joint_step: 0.25,
            lift_height: 0.3,
            opening_clearance: 0.01,
            redundancy_samples: 12,
            time_limit: Duration::from_secs(2),
            resolution: 0.005,
            roadmap_milestones: 300,
            plan_opening: false,
            seed: 0,
            sample_dt: 0.05,
            transit_speed: 0.8,
            approach_speed: 0.3,
        }
    }
}

/// Everything the executive needs to perform a pick.
#[derive(Debug, Clone)]
pub struct PickPlan {
    pub grasp: GraspPose,
    /// Finger opening for the transit and approach, metres.
    pub opening: f64,
    pub q_pre_grasp: Vec<f64>,
    pub q_grasp: Vec<f64>,
    /// Start -> pre-grasp (PRM), pre-grasp -> grasp (straight line), grasp
    /// -> lifted (straight up).
    pub transit: Trajectory,
    pub approach: Trajectory,
    pub lift: Trajectory,
    /// Transit waypoints before timing (the PRM path after shortcutting),
    /// and the hand opening to command at each: the executive narrows the
    /// hand on the way when the opening is planned (`plan_opening`).
    pub transit_waypoints: Vec<Vec<f64>>,
    pub transit_openings: Vec<f64>,
    /// Smallest distance from the arm to obstacles at the grasp, metres.
    pub clearance: f64,
    /// Hand poses tried before this one, with why each failed.
    pub rejected: Vec<(GraspPose, String)>,
}

/// The planner for one robot in one collision world; its PRM roadmap is
/// kept across queries until the world changes.
pub struct Planner {
    robot: Arc<Robot>,
    world: Arc<CollisionWorld>,
    options: PlannerOptions,
    kdl: Option<KdlChain>,
    prm: Option<Prm>,
    /// The opening the current roadmap's validity was built for.
    prm_opening: f64,
}

impl std::fmt::Debug for Planner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Planner")
            .field("robot", &self.robot.name())
            .field("options", &self.options)
            .finish_non_exhaustive()
    }
}

/// The lift after a grasp (the paper's 1 ft): the hand straight up by
/// `options.lift_height` from where it is at `from_q`, closed, checked
/// against the obstacles but not the target (it is in the hand). Each step
/// follows the hand's current orientation and may give it up before the
/// position, as a 5-dof arm cannot keep a downward hand all the way up.
/// Public so that the executive can lift from wherever a guarded approach
/// stopped, not only from the planned grasp.
pub fn lift_path(
    robot: &Robot,
    world: &CollisionWorld,
    from_q: &[f64],
    options: &PlannerOptions,
) -> Result<Vec<Vec<f64>>, String> {
    let start = robot.tool_pose(from_q).map_err(|e| e.to_string())?;
    let to = Point3::from(start.translation.vector) + Vector3::z() * options.lift_height;
    let mut without_target = world.clone();
    without_target.set_target(None);
    let closing = Vector3::from(robot.config().gripper.closing_axis);
    straight_line(
        robot,
        &without_target,
        from_q,
        &to,
        robot.config().gripper.min_opening,
        options,
        |p, prev, k| {
            // Follow the hand's current orientation, so that what the
            // solver gives up accumulates gradually along the line.
            let now = robot.tool_pose(prev).map_err(|e| e.to_string())?;
            let step = GraspTarget {
                position: *p,
                approach: nalgebra::Unit::new_normalize(now.rotation * Vector3::z()),
                closing: Some(nalgebra::Unit::new_normalize(now.rotation * closing)),
            };
            let opts = IkOptions {
                rng_seed: options.seed ^ (1000 + k as u64),
                orientation_weight: 0.01,
                angle_tolerance: 0.8,
                // Where exactly the lifted object ends up does not matter.
                position_tolerance: 5e-4,
                restarts: 0,
                ..IkOptions::default()
            };
            robot
                .ik(&step, prev, &opts)
                .map(|s| s.q)
                .map_err(|e| e.to_string())
        },
    )
}

/// [`lift_path`] timed as one slow motion (the approach's speed).
pub fn lift_trajectory(
    robot: &Robot,
    path: &[Vec<f64>],
    options: &PlannerOptions,
) -> Result<Trajectory, PlanError> {
    Trajectory::from_polyline(robot, path, options.sample_dt, options.approach_speed)
}

/// A straight Cartesian line of the tool from `from_q`'s pose to `to`, in
/// `options.line_step` steps, each solved by `solve(point, previous q, step)`
/// and refused on an IK branch jump or a contact in `world`.
fn straight_line(
    robot: &Robot,
    world: &CollisionWorld,
    from_q: &[f64],
    to: &Point3<f64>,
    opening: f64,
    options: &PlannerOptions,
    mut solve: impl FnMut(&Point3<f64>, &[f64], usize) -> Result<Vec<f64>, String>,
) -> Result<Vec<Vec<f64>>, String> {
    let start = robot.tool_pose(from_q).map_err(|e| e.to_string())?;
    let from = Point3::from(start.translation.vector);
    let steps = ((to - from).norm() / options.line_step).ceil().max(1.0) as usize;
    let mut path = vec![from_q.to_vec()];
    for k in 1..=steps {
        let p = from + (to - from) * (k as f64 / steps as f64);
        let prev = path.last().expect("path starts with from_q").clone();
        let q = solve(&p, &prev, k)?;
        let jump = q
            .iter()
            .zip(&prev)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if jump > options.max_line_joint_step {
            return Err(format!(
                "the straight line needs a joint jump of {jump:.2} rad at step {k} of {steps}"
            ));
        }
        if let Some(contact) = world.check(robot, &q, opening).map_err(|e| e.to_string())? {
            return Err(format!(
                "the straight line collides at step {k} of {steps}: {contact}"
            ));
        }
        path.push(q);
    }
    Ok(path)
}

/// The rows and limits of a robot as the bridge wants them.
pub fn kdl_chain(robot: &Robot) -> Result<KdlChain, PlanError> {
    let rows: Vec<ompl_bridge::DhRow> = robot
        .config()
        .joints
        .iter()
        .map(|j| ompl_bridge::DhRow {
            a: j.dh.a,
            alpha: j.dh.alpha,
            d: j.dh.d,
            theta_offset: j.dh.theta_offset,
        })
        .collect();
    let limits = joint_limits(robot);
    Ok(KdlChain::new(
        &rows,
        &limits,
        Some(*robot.chain_base()),
        Some(*robot.tool_offset()),
    )?)
}

fn joint_limits(robot: &Robot) -> Vec<JointLimits> {
    robot
        .config()
        .joints
        .iter()
        .map(|j| JointLimits {
            lower: j.lower,
            upper: j.upper,
        })
        .collect()
}

/// Wall time the first query's roadmap may take to grow its milestones.
const ROADMAP_GROWTH_LIMIT: Duration = Duration::from_secs(60);

/// Gap left between the lowest fingertip and the table top (beyond the
/// collision world's margin around the fingers) when a grasp is raised off
/// it, metres (the guarded approach stops if they touch it after all).
pub const TABLE_CLEARANCE: f64 = 0.0005;

/// `pose` moved straight up, if need be, until every fingertip is
/// `clearance` above what is under it: the table top, or the top of an
/// obstacle of `world` there (a rack's floor). The fingertips reach half a
/// finger beyond the grasp centre, so a grasp point on a low object (a
/// phone, a knife lying flat, a bowl's rim in a rack) would put them into
/// that surface; raised, the fingers close on the object's upper part
/// instead. A point that would need more than half a finger (and the
/// clearance), such as one below the surface, has nothing between the
/// fingers, and the pose is kept as it is for the collision check to refuse.
pub fn clear_of_surfaces(
    robot: &Robot,
    world: &CollisionWorld,
    mut pose: GraspPose,
    clearance: f64,
) -> GraspPose {
    let rotation = target_rotation(robot, &pose.target);
    let g = &robot.config().gripper;
    let table_top = robot.config().table.top_z;
    let centre = pose.target.position;
    let raise = robot
        .hand_boxes(g.max_opening)
        .iter()
        .filter(|b| b.is_finger)
        .flat_map(|b| {
            let he = b.half_extents;
            [-1.0, 1.0].into_iter().flat_map(move |x| {
                [-1.0, 1.0].into_iter().flat_map(move |y| {
                    [-1.0, 1.0]
                        .into_iter()
                        .map(move |z| b.pose * Point3::new(x * he.x, y * he.y, z * he.z))
                })
            })
        })
        .map(|corner| {
            let at = centre + rotation * corner.coords;
            // Looking down from the grasp centre's height (or the corner's,
            // where it is higher) at the corner's place.
            let from = Point3::new(at.x, at.y, at.z.max(centre.z));
            // The table's own top, found by the ray to within f32, is the
            // configured one exactly.
            let surface = world
                .surface_below(&from, from.z - table_top + 1.0)
                .filter(|s| *s > table_top + ABOVE_THE_TABLE_M)
                .unwrap_or(table_top);
            surface + clearance - at.z
        })
        .fold(f64::NEG_INFINITY, f64::max);
    if raise > 0.0 && raise <= g.finger_length / 2.0 + clearance {
        pose.target.position.z += raise;
        pose.pre_grasp.z += raise;
    }
    pose
}

/// A surface under a fingertip less than this above the table top is the
/// table's, metres.
const ABOVE_THE_TABLE_M: f64 = 1e-4;

/// The tool orientation for a grasp target: z along the approach, the
/// gripper's closing axis along the requested one.
pub fn target_rotation(robot: &Robot, target: &GraspTarget) -> UnitQuaternion<f64> {
    let z = target.approach.into_inner();
    let c = target
        .closing
        .map(|c| c.into_inner())
        .unwrap_or_else(|| z.cross(&Vector3::x()));
    let tool_c = Vector3::from(robot.config().gripper.closing_axis);
    kinematics::tool_rotation(&target.approach, &c, &tool_c)
}

impl Planner {
    pub fn new(
        robot: Arc<Robot>,
        world: CollisionWorld,
        options: PlannerOptions,
    ) -> Result<Self, PlanError> {
        // KDL serves the 6-D IK of redundant arms; a 5-dof arm cannot reach
        // arbitrary 6-D poses and uses the position-plus-direction solver.
        let kdl = if robot.dof() >= 6 {
            Some(kdl_chain(&robot)?)
        } else {
            None
        };
        Ok(Self {
            robot,
            world: Arc::new(world),
            options,
            kdl,
            prm: None,
            prm_opening: f64::NAN,
        })
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    pub fn world(&self) -> &CollisionWorld {
        &self.world
    }

    pub fn options(&self) -> &PlannerOptions {
        &self.options
    }

    /// Replaces the collision world; the roadmap is rebuilt on the next query.
    pub fn set_world(&mut self, world: CollisionWorld) {
        self.world = Arc::new(world);
        self.prm = None;
    }

    /// Milestones in the kept roadmap (0 before the first query).
    pub fn roadmap_size(&self) -> usize {
        self.prm.as_ref().map_or(0, |p| p.milestone_count())
    }

    /// A conservative bound on how far the grasp centre can be from the
    /// first joint's axis origin: the sum of all link lengths and the tool.
    pub fn reach(&self) -> (Point3<f64>, f64) {
        let cfg = self.robot.config();
        let shoulder = self.robot.chain_base() * Point3::new(0.0, 0.0, cfg.joints[0].dh.d);
        (
            shoulder,
            self.robot.shoulder_reach() + cfg.joints[0].dh.a.abs(),
        )
    }

    fn ik(&self, target: &GraspTarget, seed: &[f64], salt: u64) -> Result<Vec<f64>, String> {
        match &self.kdl {
            None => {
                let opts = IkOptions {
                    rng_seed: self.options.seed ^ salt,
                    ..IkOptions::default()
                };
                self.robot
                    .ik(target, seed, &opts)
                    .map(|s| s.q)
                    .map_err(|e| e.to_string())
            }
            Some(kdl) => {
                let pose = Isometry3::from_parts(
                    Translation3::from(target.position.coords),
                    target_rotation(&self.robot, target),
                );
                let opts = ompl_bridge::IkOptions {
                    rng_seed: self.options.seed ^ salt,
                    time_budget: Duration::from_millis(20),
                    ..ompl_bridge::IkOptions::default()
                };
                kdl.ik(&pose, seed, &opts)
                    .map(|s| s.q)
                    .map_err(|e| e.to_string())
            }
        }
    }

    /// The grasp configuration and its opening: for a redundant arm the
    /// sampled IK solution with the most clearance, for a 5-dof arm the
    /// solution from the seed.
    fn grasp_configuration(
        &self,
        target: &GraspTarget,
        seed: &[f64],
    ) -> Result<(Vec<f64>, f64, f64), String> {
        let samples = if self.kdl.is_some() {
            self.options.redundancy_samples.max(1)
        } else {
            1
        };
        let mut rng = ChaCha8Rng::seed_from_u64(self.options.seed ^ 0x5eed);
        let mut best: Option<(Vec<f64>, f64, f64)> = None;
        let mut last_reason = String::from("no IK solution");
        for k in 0..samples {
            let start: Vec<f64> = if k == 0 {
                seed.to_vec()
            } else {
                self.robot
                    .config()
                    .joints
                    .iter()
                    .map(|j| rng.gen_range(j.lower..=j.upper))
                    .collect()
            };
            let q = match self.ik(target, &start, k as u64) {
                Ok(q) => q,
                Err(e) => {
                    last_reason = format!("IK failed: {e}");
                    continue;
                }
            };
            let opening = match self.choose_opening(&q) {
                Ok(o) => o,
                Err(contact) => {
                    last_reason = format!("grasp configuration in collision: {contact}");
                    continue;
                }
            };
            let clearance = self
                .world
                .clearance(&self.robot, &q, opening)
                .unwrap_or(0.0);
            if best.as_ref().is_none_or(|(_, _, c)| clearance > *c) {
                best = Some((q, opening, clearance));
            }
        }
        best.ok_or(last_reason)
    }

    /// The hand opening at grasp configuration `q` (Sec. 5): with a known
    /// target shape, the smallest opening at which no finger touches it or
    /// an obstacle, plus the configured clearance; without one, the widest
    /// opening clear of obstacles. The contact when no opening is free.
    pub fn choose_opening(&self, q: &[f64]) -> Result<f64, Contact> {
        let g = &self.robot.config().gripper;
        let steps = 50;
        let openings = (0..=steps)
            .map(|k| g.min_opening + (g.max_opening - g.min_opening) * k as f64 / steps as f64);
        let mut last = None;
        if self.world.target().is_some() {
            // The target counts as an obstacle for the fingers here.
            let mut strict = (*self.world).clone();
            if let Some(t) = strict.target().cloned() {
                strict.add(t);
            }
            for o in openings {
                match strict.check(&self.robot, q, o) {
                    Ok(None) => {
                        let widened = (o + self.options.opening_clearance).min(g.max_opening);
                        // The widened hand must still clear the obstacles.
                        if self.world.is_free(&self.robot, q, widened) {
                            return Ok(widened);
                        }
                        return Ok(o);
                    }
                    Ok(Some(c)) => last = Some(c),
                    Err(e) => {
                        last = Some(Contact::Target {
                            part: e.to_string(),
                        })
                    }
                }
            }
        } else {
            // Unknown object: open as wide as the surroundings allow, but no
            // narrower than half the hand.
            for o in openings.rev().take(steps / 2 + 1) {
                match self.world.check(&self.robot, q, o) {
                    Ok(None) => return Ok(o),
                    Ok(Some(c)) => last = Some(c),
                    Err(e) => {
                        last = Some(Contact::Target {
                            part: e.to_string(),
                        })
                    }
                }
            }
        }
        Err(last.unwrap_or(Contact::Target {
            part: "hand".into(),
        }))
    }

    /// A straight Cartesian line from `from_q`'s tool pose to `to`, keeping
    /// the target's orientation (the approach); every step IK-solved from the
    /// previous and checked, the target object included.
    fn line(
        &self,
        from_q: &[f64],
        to: &Point3<f64>,
        target: &GraspTarget,
        opening: f64,
    ) -> Result<Vec<Vec<f64>>, String> {
        straight_line(
            &self.robot,
            &self.world,
            from_q,
            to,
            opening,
            &self.options,
            |p, prev, k| {
                let step = GraspTarget {
                    position: *p,
                    ..*target
                };
                self.ik(&step, prev, 1000 + k as u64)
            },
        )
    }

    /// PRM from `start` to `goal`: the waypoints and the hand opening at
    /// each (constant unless the opening is planned). The first call builds
    /// the roadmap, later ones reuse it (public for the PRM benchmark).
    pub fn transit(
        &mut self,
        start: &[f64],
        goal: &[f64],
        opening: f64,
    ) -> Result<(Vec<Vec<f64>>, Vec<f64>), PlanError> {
        let needs_new = match &self.prm {
            None => true,
            Some(_) => !self.options.plan_opening && self.prm_opening != opening,
        };
        if needs_new {
            let robot = self.robot.clone();
            let world = self.world.clone();
            let dof = robot.dof();
            let mut bounds = joint_limits(&robot);
            let plan_opening = self.options.plan_opening;
            if plan_opening {
                let g = &robot.config().gripper;
                bounds.push(JointLimits {
                    lower: g.min_opening,
                    upper: g.max_opening,
                });
            }
            let validity = move |s: &[f64]| {
                let o = if plan_opening { s[dof] } else { opening };
                world.is_free(&robot, &s[..dof], o)
            };
            let opts = PrmOptions {
                resolution: self.options.resolution,
                rng_seed: self.options.seed,
                ..PrmOptions::default()
            };
            let mut prm = Prm::new(&bounds, validity, &opts)?;
            // Growth is bounded by count, so the same seed gives the same
            // roadmap; the query's time limit cut it short on a loaded
            // machine (a different roadmap, a different plan), so growth
            // gets a limit of its own that only a stuck validity check hits.
            let wanted = self.options.roadmap_milestones;
            let added = prm.grow(wanted, self.options.time_limit.max(ROADMAP_GROWTH_LIMIT))?;
            if added < wanted as usize {
                tracing::warn!(
                    "planner: the roadmap got {added} of {wanted} milestones in {:.0} s; \
                     plans from it may differ from run to run",
                    self.options
                        .time_limit
                        .max(ROADMAP_GROWTH_LIMIT)
                        .as_secs_f64()
                );
            }
            self.prm = Some(prm);
            self.prm_opening = opening;
        }
        let prm = self.prm.as_mut().expect("built above");
        let (s, g) = if self.options.plan_opening {
            let current = self.robot.config().gripper.max_opening;
            let mut s = start.to_vec();
            s.push(current);
            let mut g = goal.to_vec();
            g.push(opening);
            (s, g)
        } else {
            (start.to_vec(), goal.to_vec())
        };
        let path = prm.solve(&s, &g, self.options.time_limit)?;
        let dof = self.robot.dof();
        let openings = path
            .waypoints
            .iter()
            .map(|w| {
                if self.options.plan_opening {
                    w[dof]
                } else {
                    opening
                }
            })
            .collect();
        let joints = path
            .waypoints
            .into_iter()
            .map(|w| w[..dof].to_vec())
            .collect();
        Ok((joints, openings))
    }

    /// Plans a pick of the grasp point from the arm's current configuration.
    pub fn plan_pick(
        &mut self,
        start: &[f64],
        point: &Point3<f64>,
        wrist_angle: f64,
    ) -> Result<PickPlan, PlanError> {
        self.check_pick(start, point, wrist_angle)?;
        let o = &self.options;
        let poses = candidate_poses(
            &self.robot,
            point,
            wrist_angle,
            o.approach_distance,
            o.downward_radius,
        );
        self.plan_poses(start, poses)
    }

    /// Plans a pick of the grasp point with the hand in one given
    /// orientation (a [`target_rotation`]): the way the executive asks for
    /// another approach after the arm met the object on the way to the
    /// first one's pre-grasp.
    pub fn plan_pick_oriented(
        &mut self,
        start: &[f64],
        point: &Point3<f64>,
        rotation: &UnitQuaternion<f64>,
    ) -> Result<PickPlan, PlanError> {
        self.check_pick(start, point, 0.0)?;
        let pose = oriented_pose(&self.robot, point, rotation, self.options.approach_distance);
        self.plan_poses(start, vec![pose])
    }

    /// What every pick needs: a start within the limits and clear of the
    /// world, a finite point within the arm's reach.
    fn check_pick(
        &self,
        start: &[f64],
        point: &Point3<f64>,
        wrist_angle: f64,
    ) -> Result<(), PlanError> {
        self.robot.check_limits(start)?;
        if !point.coords.iter().all(|c| c.is_finite()) || !wrist_angle.is_finite() {
            return Err(PlanError::BadInput(format!(
                "grasp point {point:?} with wrist angle {wrist_angle}: expected finite numbers"
            )));
        }
        let max_opening = self.robot.config().gripper.max_opening;
        if let Some(contact) = self.world.check(&self.robot, start, max_opening)? {
            return Err(PlanError::StartInCollision(contact.to_string()));
        }
        let (shoulder, reach) = self.reach();
        let distance = (point - shoulder).norm();
        if distance > reach {
            return Err(PlanError::OutOfReach { distance, reach });
        }
        Ok(())
    }

    /// The first of `poses` (most preferred first) that plans.
    fn plan_poses(&mut self, start: &[f64], poses: Vec<GraspPose>) -> Result<PickPlan, PlanError> {
        let mut rejected: Vec<(GraspPose, String)> = Vec::new();
        let mut last_error: Option<PlanError> = None;
        let clearance = self.world.finger_margin() + TABLE_CLEARANCE;
        for pose in poses {
            let pose = clear_of_surfaces(&self.robot, &self.world, pose, clearance);
            let (q_grasp, opening, clearance) = match self.grasp_configuration(&pose.target, start)
            {
                Ok(x) => x,
                Err(reason) => {
                    rejected.push((pose, reason));
                    continue;
                }
            };
            let pre_target = GraspTarget {
                position: pose.pre_grasp,
                ..pose.target
            };
            let q_pre = match self.ik(&pre_target, &q_grasp, 77) {
                Ok(q) => q,
                Err(e) => {
                    rejected.push((pose, format!("pre-grasp IK failed: {e}")));
                    continue;
                }
            };
            // The straight approach runs from the pre-grasp to the grasp;
            // plan it backwards from the grasp so that it ends exactly there.
            let approach = match self.line(&q_grasp, &pose.pre_grasp, &pose.target, opening) {
                Ok(mut p) => {
                    p.reverse();
                    p
                }
                Err(reason) => {
                    rejected.push((pose, reason));
                    continue;
                }
            };
            let q_pre = approach.first().cloned().unwrap_or(q_pre);
            let (transit, transit_openings) = match self.transit(start, &q_pre, opening) {
                Ok(t) => t,
                Err(e) => {
                    rejected.push((pose, e.to_string()));
                    last_error = Some(e);
                    continue;
                }
            };
            let lift = match lift_path(&self.robot, &self.world, &q_grasp, &self.options) {
                Ok(p) => p,
                Err(reason) => {
                    rejected.push((pose, format!("lift: {reason}")));
                    continue;
                }
            };
            let o = &self.options;
            let transit_traj =
                Trajectory::from_path(&self.robot, &transit, o.sample_dt, o.transit_speed)?;
            let approach_traj =
                Trajectory::from_polyline(&self.robot, &approach, o.sample_dt, o.approach_speed)?;
            let lift_traj = lift_trajectory(&self.robot, &lift, o)?;
            return Ok(PickPlan {
                grasp: pose,
                opening,
                q_pre_grasp: q_pre,
                q_grasp,
                transit: transit_traj,
                approach: approach_traj,
                lift: lift_traj,
                transit_waypoints: transit,
                transit_openings,
                clearance,
                rejected,
            });
        }
        if let Some(e @ PlanError::Prm(ompl_bridge::PlanError::NoPath { .. })) = last_error {
            return Err(e);
        }
        Err(PlanError::NoGrasp {
            tried: rejected
                .iter()
                .map(|(p, r)| format!("{}: {r}", p.kind.name()))
                .collect::<Vec<_>>()
                .join("; "),
        })
    }
}
