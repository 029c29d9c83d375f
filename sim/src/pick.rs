//! Scripted grasps without perception: a grasp pose from the object's own
//! grasp labels, executed through the driver interface (trajectories and
//! gripper commands, exactly what the planner and executive send), and
//! judged as the paper judges a pick (Sec. 6): the object is lifted by
//! about 0.3 m and held for 30 s without leaving the hand (still that high
//! and touching fingers on both sides at the end). Slip, the largest drift
//! of the object's pose relative to the hand during the hold, is measured
//! and reported, not judged: an object may turn about the fingers and still
//! be held.

use ::nalgebra::{Isometry3, Point3, Unit, Vector3};
use kinematics::ik::{GraspTarget, IkOptions};
use lcmtypes::stair::{arm_status_t, gripper_command_t};

use crate::trajectory;
use crate::{Sim, SimError};

/// How much finger must reach past a part for a grasp to hold it, metres.
pub const MIN_COVER: f64 = 0.006;

/// How far above the object's top the hand passes on its way to the
/// pre-grasp, metres (the fingertips hang about half a finger below it).
const ABOVE_TOP: f64 = 0.1;

/// Arm configurations checked against the world between pre-grasp and grasp.
const APPROACH_SAMPLES: usize = 6;

/// Fingertips stop this far above the surface the object rests on, metres.
pub const TIP_CLEARANCE: f64 = 0.0002;

/// How a pick goes.
#[derive(Debug, Clone, PartialEq)]
pub struct PickOptions {
    /// Lift height, metres (the paper: about 0.3 m, more than 1 foot).
    pub lift: f64,
    /// How long the lifted object must stay in the hand, seconds (30 s in
    /// the paper; shorter in debug tests).
    pub hold: f64,
    /// Pre-grasp stand-off along the approach, metres.
    pub standoff: f64,
    /// Lowest lift that counts, metres.
    pub min_lift: f64,
}

impl Default for PickOptions {
    fn default() -> Self {
        Self {
            // A little over the paper's 0.3 m, so that an object hanging from
            // its handle still rises by the required height.
            lift: 0.35,
            hold: 30.0,
            standoff: 0.1,
            min_lift: 0.25,
        }
    }
}

/// A grasp pose for the hand.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspPlan {
    /// Index of the grasp label used.
    pub label: usize,
    pub target: GraspTarget,
    /// Joint configurations: high above the pre-grasp (if reachable), at
    /// the pre-grasp stand-off, at the grasp, lifted.
    pub above: Option<Vec<f64>>,
    pub pregrasp: Vec<f64>,
    pub grasp: Vec<f64>,
    pub lifted: Vec<f64>,
    /// Gripper opening to approach with, metres.
    pub opening: f64,
}

/// What happened.
#[derive(Debug, Clone, PartialEq)]
pub struct PickReport {
    pub robot: String,
    pub object: String,
    pub plan: Option<GraspPlan>,
    /// Height the object gained by the end of the lift, metres.
    pub lifted_by: f64,
    /// Height it had gained at the end of the hold.
    pub held_at: f64,
    /// Drift of the object's pose in the hand frame over the hold.
    pub slip_m: f64,
    pub slip_deg: f64,
    pub in_hand_at_end: bool,
    pub success: bool,
    /// Why it failed (empty on success).
    pub reason: String,
    /// Simulated seconds the pick took.
    pub sim_time: f64,
}

/// Candidate grasps from the labels of the target object in its current
/// pose: (label index, target), most promising first. Parts are taken from
/// above where the fingers can straddle them, upright round parts (stems)
/// also from the side, each with the hand tilted back towards the robot
/// as an alternative (a 5-dof arm cannot point straight down everywhere).
/// Variants whose fingers or palm would pass through the object on the way
/// in are dropped.
pub fn candidates(sim: &Sim, standoff: f64) -> Vec<(usize, GraspTarget)> {
    let Some(pose) = sim.object_pose(0) else {
        return Vec::new();
    };
    let o = &sim.world.objects[0];
    let robot = sim.robot();
    let g = &robot.config().gripper;
    let support = z_range(&o.model, &pose).0;
    let half_len = g.finger_length / 2.0;
    let down = -Vector3::z();
    let mut out: Vec<(usize, usize, GraspTarget)> = Vec::new();
    for (k, label) in o.model.grasps.iter().enumerate() {
        let l = label.transformed(&pose);
        let width = 2.0 * l.radius;
        if width + 0.01 > g.max_opening {
            continue;
        }
        let c = l.centre();
        let radial = Vector3::new(c.x, c.y, 0.0);
        let radial = if radial.norm() > 1e-6 {
            radial.normalize()
        } else {
            Vector3::x()
        };
        let level = |v: Vector3<f64>| {
            let w = Vector3::new(v.x, v.y, 0.0);
            (w.norm() > 0.2).then(|| w.normalize())
        };
        // (approach, closing) in order of preference
        let mut variants: Vec<(Vector3<f64>, Vector3<f64>)> = Vec::new();
        let top_down = |closing: Vector3<f64>, variants: &mut Vec<_>| {
            for deg in [0.0f64, 20.0, 40.0] {
                let t = deg.to_radians();
                variants.push((down * t.cos() + radial * t.sin(), closing));
            }
        };
        let side = |from: Vector3<f64>, variants: &mut Vec<(Vector3<f64>, Vector3<f64>)>| {
            for deg in [0.0f64, 25.0, 45.0] {
                let t = deg.to_radians();
                variants.push((from * t.cos() + down * t.sin(), Vector3::z().cross(&from)));
            }
        };
        match l.round_about {
            Some(axis) if axis.z.abs() > 0.8 => {
                if let Some(cl) = level(l.closing.into_inner()) {
                    top_down(cl, &mut variants);
                }
                if let Some(a) = level(l.approach.into_inner()) {
                    side(a, &mut variants);
                }
                side(radial, &mut variants);
            }
            Some(axis) => {
                if let Some(cl) = level(axis.cross(&Vector3::z())) {
                    top_down(cl, &mut variants);
                }
            }
            None => {
                if let (true, Some(cl)) =
                    (l.approach.dot(&down) > 0.7, level(l.closing.into_inner()))
                {
                    top_down(cl, &mut variants);
                } else {
                    variants.push((l.approach.into_inner(), l.closing.into_inner()));
                }
            }
        }
        // A three-finger hand is not symmetric: try the lone finger on
        // either side of the part.
        let signs: &[f64] = match g.kind {
            kinematics::GripperKind::ParallelPlate => &[1.0],
            kinematics::GripperKind::ThreeFinger => &[1.0, -1.0],
        };
        let variants: Vec<_> = variants
            .into_iter()
            .flat_map(|(a, cl)| signs.iter().map(move |&s| (a, cl * s)))
            .collect();
        for (pref, (a, cl)) in variants.into_iter().enumerate() {
            let a = a.normalize();
            let cl = cl - a * cl.dot(&a);
            if cl.norm() < 1e-3 {
                continue;
            }
            let cl = cl.normalize();
            // Keep the fingertips (and, from the side, the finger edges) off the support.
            let tip_drop = half_len * a.dot(&down).max(0.0)
                + g.finger_width / 2.0 * (1.0 - a.dot(&down).max(0.0));
            // Grasp shallower if the hand would hit something at full
            // depth, as long as the part stays between the fingers and
            // covered by at least MIN_COVER of finger.
            let shallowest = (half_len - l.radius - MIN_COVER).max(0.0);
            let back = standoff_along(&a, g, standoff);
            // The middle of the label first, then a quarter of the way from
            // either end (lower on a stem, the palm is further from the bowl).
            let along = if (l.b - l.a).norm() > 0.01 {
                &[0.5, 0.25, 0.75][..]
            } else {
                &[0.5][..]
            };
            let found = along.iter().find_map(|&f| {
                let c = l.a + (l.b - l.a) * f;
                let lowest = Point3::new(c.x, c.y, c.z.max(support + tip_drop + TIP_CLEARANCE));
                (0..=12)
                    .map(|i| i as f64 * 0.005)
                    .filter(|&d| d <= shallowest)
                    .find(|&d| {
                        let p = lowest - a * d;
                        !hand_collides(sim, &p, &a, &cl, width, g, back)
                    })
                    .map(|d| (lowest, d))
            });
            let Some((lowest, d)) = found else {
                continue;
            };
            out.push((
                pref,
                k,
                GraspTarget {
                    position: lowest - a * d,
                    approach: Unit::new_normalize(a),
                    closing: Some(Unit::new_normalize(cl)),
                },
            ));
        }
    }
    out.sort_by_key(|x| x.0);
    out.into_iter().map(|(_, k, t)| (k, t)).collect()
}

/// How far back from the grasp the pre-grasp is along approach `a`. From
/// the side the hand then comes down to the pre-grasp, so the fingertips,
/// half a finger beyond the grasp point, must be `standoff` back too: else
/// they come down onto whatever is above the part (a glass's bowl above
/// its stem).
fn standoff_along(a: &Vector3<f64>, g: &kinematics::GripperConfig, standoff: f64) -> f64 {
    let level = (1.0 - a.z.abs()).clamp(0.0, 1.0);
    standoff + g.finger_length / 2.0 * level
}

/// (side along the closing axis, lateral offset) of each finger, as in
/// [`crate::arm::Arm`]: the parallel plates face each other, a three-finger
/// hand's lone finger faces the pair.
pub fn finger_layout(g: &kinematics::GripperConfig) -> Vec<(f64, f64)> {
    match g.kind {
        kinematics::GripperKind::ParallelPlate => vec![(1.0, 0.0), (-1.0, 0.0)],
        kinematics::GripperKind::ThreeFinger => {
            let s = g.finger_spacing.unwrap_or(g.finger_width * 2.0) / 2.0;
            vec![(1.0, 0.0), (-1.0, s), (-1.0, -s)]
        }
    }
}

/// The opening the hand approaches a part of `width` with.
fn approach_opening(width: f64, g: &kinematics::GripperConfig) -> f64 {
    (width + 0.02).min(g.max_opening)
}

/// Whether the open fingers or the palm, moving in along `a` from the
/// stand-off to the grasp at `p`, would pass through anything in the world
/// (the object's convex pieces as the physics has them, fixtures, other
/// objects).
#[allow(clippy::too_many_arguments)]
fn hand_collides(
    sim: &Sim,
    p: &Point3<f64>,
    a: &Vector3<f64>,
    c: &Vector3<f64>,
    width: f64,
    g: &kinematics::GripperConfig,
    standoff: f64,
) -> bool {
    use rapier3d::parry::query::intersection_test;
    use rapier3d::parry::shape::Cuboid;
    let lat = a.cross(c);
    let rot = ::nalgebra::UnitQuaternion::from_rotation_matrix(
        &::nalgebra::Rotation3::from_matrix_unchecked(::nalgebra::Matrix3::from_columns(&[
            *c, lat, *a,
        ])),
    );
    let frame = Isometry3::from_parts(::nalgebra::Translation3::from(p.coords), rot);
    let o = approach_opening(width, g) / 2.0;
    let half_len = g.finger_length / 2.0;
    let t = g.finger_thickness;
    let spread = g.finger_spacing.unwrap_or(0.0) / 2.0 + g.finger_width / 2.0;
    // (centre in the grasp frame, half extents): each finger swept from
    // the stand-off to the grasp, and the palm behind them.
    let mut boxes = vec![];
    for (side, lateral) in finger_layout(g) {
        boxes.push((
            Vector3::new(side * (o + t / 2.0), lateral, -standoff / 2.0),
            Vector3::new(t / 2.0, g.finger_width / 2.0, half_len + standoff / 2.0),
        ));
    }
    boxes.push((
        Vector3::new(0.0, 0.0, -half_len - 0.006 - standoff / 2.0),
        Vector3::new(o + t, spread, 0.006 + standoff / 2.0),
    ));
    let world = &sim.world.physics;
    world.colliders.iter().any(|(_, col)| {
        let m = col.collision_groups().memberships;
        if m.is_empty() || m.contains(crate::world::GROUP_ARM) {
            return false;
        }
        boxes.iter().any(|(centre, he)| {
            let pose = frame * Isometry3::translation(centre.x, centre.y, centre.z);
            let cub = Cuboid::new(crate::convert::vector(he));
            intersection_test(
                &crate::convert::pose(&pose),
                &cub,
                col.position(),
                col.shape(),
            )
            .is_ok_and(|r| r.intersecting)
        })
    })
}

/// Lowest and highest z of the object's vertices at `pose`.
fn z_range(model: &objects::ObjectModel, pose: &Isometry3<f64>) -> (f64, f64) {
    model
        .parts
        .iter()
        .flat_map(|p| p.mesh.positions().iter().map(|v| (pose * v).z))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), z| {
            (lo.min(z), hi.max(z))
        })
}

fn ik_options() -> IkOptions {
    IkOptions {
        position_tolerance: 2e-3,
        angle_tolerance: 0.03,
        ..IkOptions::default()
    }
}

/// Whether the arm's link capsules at `q` would pass through the table or
/// a fixture (the IK knows nothing of the world; the hand's way in past
/// the object is [`hand_collides`]'s business).
fn arm_collides(sim: &Sim, q: &[f64]) -> bool {
    use rapier3d::parry::query::intersection_test;
    use rapier3d::parry::shape::Capsule;
    let Ok(caps) = sim.robot().link_capsules(q) else {
        return true;
    };
    // The base stands on the table by design.
    let caps: Vec<_> = caps
        .into_iter()
        .filter(|c| sim.robot().config().links[c.link].frame > 0)
        .collect();
    sim.world.physics.colliders.iter().any(|(_, col)| {
        if !col
            .collision_groups()
            .memberships
            .contains(crate::world::GROUP_STATIC)
        {
            return false;
        }
        caps.iter().any(|c| {
            let shape = Capsule::new(
                crate::convert::point(&c.a),
                crate::convert::point(&c.b),
                c.radius as f32,
            );
            intersection_test(
                &rapier3d::math::Pose::IDENTITY,
                &shape,
                col.position(),
                col.shape(),
            )
            .is_ok_and(|r| r.intersecting)
        })
    })
}

/// IK for `target` with the fingers' closing axis pointing the requested way
/// (the IK treats its sign as free; a three-finger hand's is not). `None`
/// when only the wrong sign is reachable.
fn solve_signed(
    robot: &kinematics::Robot,
    target: &GraspTarget,
    seed: &[f64],
) -> Result<Option<Vec<f64>>, kinematics::IkError> {
    let sol = robot.ik(target, seed, &ik_options())?;
    let Some(want) = target.closing else {
        return Ok(Some(sol.q));
    };
    let axis = Vector3::from(robot.config().gripper.closing_axis);
    let signed = |q: &[f64]| {
        robot
            .tool_pose(q)
            .is_ok_and(|t| (t.rotation * axis).dot(&want) > 0.0)
    };
    if robot.config().gripper.kind == kinematics::GripperKind::ParallelPlate || signed(&sol.q) {
        return Ok(Some(sol.q));
    }
    // Turn the last joint half a turn (within its limits) and solve again.
    let j = robot.config().joints.last().map(|j| (j.lower, j.upper));
    let mut flipped = sol.q.clone();
    if let (Some(last), Some((lo, hi))) = (flipped.last_mut(), j) {
        let pi = std::f64::consts::PI;
        *last = if *last + pi <= hi {
            *last + pi
        } else {
            (*last - pi).max(lo)
        };
    }
    match robot.ik(target, &flipped, &ik_options()) {
        Ok(s) if signed(&s.q) => Ok(Some(s.q)),
        _ => Ok(None),
    }
}

/// The first candidate whose pre-grasp, grasp and lift poses the arm can
/// reach within its limits.
pub fn plan(sim: &Sim, options: &PickOptions) -> Result<GraspPlan, SimError> {
    let robot = sim.robot();
    let q0 = sim.joint_positions();
    let mut last_err = None;
    let g = &robot.config().gripper;
    let top = sim.object_pose(0).map_or(f64::NEG_INFINITY, |p| {
        z_range(&sim.world.objects[0].model, &p).1
    });
    for (label, target) in candidates(sim, options.standoff) {
        let width = 2.0 * sim.world.objects[0].model.grasps[label].radius;
        let pre = GraspTarget {
            position: target.position
                - target.approach.into_inner()
                    * standoff_along(&target.approach, g, options.standoff),
            ..target
        };
        // First above the pre-grasp and clear of the object's top, so that
        // the joint-space move from wherever the arm is does not sweep
        // through the object (a glass's bowl is above the stem it is held by).
        let rise = 0.15f64.max(top + ABOVE_TOP - pre.position.z);
        let high = GraspTarget {
            position: pre.position + Vector3::z() * rise,
            ..pre
        };
        let above = solve_signed(robot, &high, &q0).ok().flatten();
        let pregrasp = match solve_signed(robot, &pre, above.as_deref().unwrap_or(&q0)) {
            Ok(Some(q)) => q,
            Ok(None) => continue,
            Err(e) => {
                last_err = Some(e);
                continue;
            }
        };
        let grasp = match solve_signed(robot, &target, &pregrasp) {
            Ok(Some(q)) => q,
            Ok(None) => continue,
            Err(e) => {
                last_err = Some(e);
                continue;
            }
        };
        // The straight approach, sampled in joint space.
        let approach_hits = (0..=APPROACH_SAMPLES).any(|k| {
            let s = k as f64 / APPROACH_SAMPLES as f64;
            let q: Vec<f64> = pregrasp
                .iter()
                .zip(&grasp)
                .map(|(a, b)| a + (b - a) * s)
                .collect();
            arm_collides(sim, &q)
        });
        if approach_hits {
            continue;
        }
        // Lifted: straight up; if the hand cannot keep its approach that
        // high (a 5-dof arm's workspace is small), tilt it towards level.
        let up = target.position + Vector3::z() * options.lift;
        let level = Vector3::new(target.approach.x, target.approach.y, 0.0);
        let level = if level.norm() > 1e-6 {
            level.normalize()
        } else {
            Vector3::new(up.x, up.y, 0.0).normalize()
        };
        let towards_level = (0..=6).map(|tilt| {
            let s = tilt as f64 / 6.0;
            (up, target.approach.into_inner() * (1.0 - s) + level * s)
        });
        // A hand already level that cannot stay level that high (a book's
        // edge): pitch it, pulled in towards the base, which a 5-dof arm
        // reaches higher. Up first, so that a held book's far side rises
        // instead of swinging down towards its support.
        let pitched = [0.0, 0.1, 0.2].into_iter().flat_map(|pull: f64| {
            [
                15.0, 30.0, 45.0, 60.0, -15.0, -30.0, -45.0, -60.0, -75.0, -90.0,
            ]
            .into_iter()
            .map(move |deg: f64| {
                let t = deg.to_radians();
                (up - level * pull, level * t.cos() + Vector3::z() * t.sin())
            })
        });
        let mut lifted = None;
        for (position, a) in towards_level.chain(pitched) {
            let t = GraspTarget {
                position,
                approach: Unit::new_normalize(a),
                closing: None,
            };
            if let Ok(sol) = robot.ik(&t, &grasp, &ik_options()) {
                lifted = Some(sol.q);
                break;
            }
        }
        let Some(lifted) = lifted else {
            continue;
        };
        return Ok(GraspPlan {
            label,
            target,
            above,
            pregrasp,
            grasp,
            lifted,
            opening: approach_opening(width, g),
        });
    }
    Err(match last_err {
        Some(e) => SimError::Ik(e),
        None => SimError::BadOption(format!(
            "{}: no grasp label of {} both fits between the fingers (at most {} m) and leaves the hand a way in that does not pass through the object or its surroundings",
            robot.name(),
            sim.world.objects[0].model.name,
            g.max_opening
        )),
    })
}

/// Sends a joint move to `to` (cubic segments through `via`) and steps
/// until the arm reports it done or faults.
pub fn move_through(
    sim: &mut Sim,
    plan_id: i64,
    path: &[Vec<f64>],
    obs: &mut dyn FnMut(&Sim),
) -> Result<(), String> {
    let robot = sim.robot().clone();
    let (lo, hi) = (robot.lower_limits(), robot.upper_limits());
    for (k, to) in path.iter().enumerate() {
        // From where the arm is, as a planner reading the arm's status would
        // (clamped: a servo may overshoot a limit by a hair).
        let clamp = |q: &[f64]| -> Vec<f64> {
            q.iter()
                .enumerate()
                .map(|(i, v)| v.clamp(lo[i], hi[i]))
                .collect()
        };
        let from = clamp(&sim.joint_positions());
        let to = &clamp(to);
        let d = trajectory::min_duration(&robot, &from, to) * 1.2;
        let msg = trajectory::straight_line(
            &robot,
            plan_id * 100 + k as i64,
            sim.utime(),
            &from,
            to,
            d,
            8,
        );
        sim.command_trajectory(&msg)?;
        let deadline = sim.time() + d + 2.0;
        while sim.state() == arm_status_t::STATE_MOVING && sim.time() < deadline {
            sim.step();
            obs(sim);
        }
        if sim.state() == arm_status_t::STATE_FAULT {
            return Err(sim.fault_message().to_string());
        }
    }
    // Let the servos settle on the last point.
    run_for(sim, 0.2, obs);
    Ok(())
}

/// Sends a gripper command and waits `seconds`.
pub fn gripper(
    sim: &mut Sim,
    opening: f64,
    force: f64,
    seconds: f64,
    obs: &mut dyn FnMut(&Sim),
) -> Result<(), String> {
    let msg = gripper_command_t {
        utime: sim.utime(),
        robot: sim.robot().name().to_string(),
        opening,
        max_force: force,
    };
    sim.command_gripper(&msg)?;
    run_for(sim, seconds, obs);
    Ok(())
}

fn run_for(sim: &mut Sim, seconds: f64, obs: &mut dyn FnMut(&Sim)) {
    let n = (seconds / sim.dt()).round().max(0.0) as u64;
    for _ in 0..n {
        sim.step();
        obs(sim);
    }
}

/// Joint-space waypoints from `a` to `b` through the IK of points on the
/// straight Cartesian line between the tool poses, so the hand moves
/// (nearly) straight, e.g. down onto the object.
fn cartesian_path(
    sim: &Sim,
    target: &GraspTarget,
    from: &[f64],
    to: &[f64],
    n: usize,
) -> Vec<Vec<f64>> {
    let robot = sim.robot();
    let (Ok(pa), Ok(pb)) = (robot.tool_pose(from), robot.tool_pose(to)) else {
        return vec![to.to_vec()];
    };
    let mut out = Vec::new();
    let mut seed = from.to_vec();
    for k in 1..n {
        let s = k as f64 / n as f64;
        let p = pa.translation.vector.lerp(&pb.translation.vector, s);
        let t = GraspTarget {
            position: Point3::from(p),
            ..*target
        };
        match robot.ik(&t, &seed, &ik_options()) {
            Ok(sol) if max_step(&sol.q, &seed) < 0.5 => {
                seed = sol.q.clone();
                out.push(sol.q);
            }
            _ => {}
        }
    }
    out.push(to.to_vec());
    out
}

fn max_step(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The squeeze a scripted grasp uses: GRIP_WEIGHTS times the object's
/// weight (friction about 0.9 on two sides; the margin covers the object
/// turning about the fingers over a 30 s hold), within MIN_GRIP and the
/// hand's limit. Squeezing a 15 g toothbrush with 20 N only makes a
/// tapered handle squirt out.
pub fn grip_force(sim: &Sim, g: &kinematics::GripperConfig) -> f64 {
    let m = sim.world.objects.first().map_or(0.0, |o| o.mass);
    (m * 9.81 * GRIP_WEIGHTS).clamp(MIN_GRIP.min(g.max_force), g.max_force)
}

pub const GRIP_WEIGHTS: f64 = 25.0;
pub const MIN_GRIP: f64 = 5.0;

/// Plans and runs a whole pick in-process and judges it.
pub fn run_pick(sim: &mut Sim, options: &PickOptions) -> PickReport {
    run_pick_observed(sim, options, &mut |_| {})
}

/// [`run_pick`], calling `obs` after every step (to record frames).
pub fn run_pick_observed(
    sim: &mut Sim,
    options: &PickOptions,
    obs: &mut dyn FnMut(&Sim),
) -> PickReport {
    let start = sim.time();
    let robot = sim.robot().clone();
    let g = robot.config().gripper.clone();
    let mut report = PickReport {
        robot: robot.name().to_string(),
        object: sim.world.objects[0].model.name.clone(),
        plan: None,
        lifted_by: 0.0,
        held_at: 0.0,
        slip_m: 0.0,
        slip_deg: 0.0,
        in_hand_at_end: false,
        success: false,
        reason: String::new(),
        sim_time: 0.0,
    };
    let z0 = sim.object_pose(0).map_or(0.0, |p| p.translation.z);
    let plan = match plan(sim, options) {
        Ok(p) => p,
        Err(e) => {
            report.reason = format!("no grasp: {e}");
            return report;
        }
    };
    report.plan = Some(plan.clone());
    let steps: Result<(), String> = (|| {
        let stage = |name: &'static str| move |e: String| format!("{name}: {e}");
        gripper(sim, plan.opening, g.max_force, 0.1, obs).map_err(stage("opening"))?;
        let mut to_pre = Vec::new();
        to_pre.extend(plan.above.clone());
        if let Some(a) = &plan.above {
            to_pre.extend(cartesian_path(sim, &plan.target, a, &plan.pregrasp, 4));
        } else {
            to_pre.push(plan.pregrasp.clone());
        }
        move_through(sim, 1, &to_pre, obs).map_err(stage("to the pre-grasp"))?;
        let down = cartesian_path(sim, &plan.target, &plan.pregrasp, &plan.grasp, 4);
        move_through(sim, 2, &down, obs).map_err(stage("approach"))?;
        // Close all the way: the fingers stop on the object, squeezing
        // with the force limit.
        gripper(sim, 0.0, grip_force(sim, &g), 1.0, obs).map_err(stage("closing"))?;
        let up_target = GraspTarget {
            closing: None,
            ..plan.target
        };
        let up = cartesian_path(sim, &up_target, &plan.grasp, &plan.lifted, 6);
        move_through(sim, 3, &up, obs).map_err(stage("lift"))
    })();
    if let Err(e) = steps {
        report.reason = e;
        report.sim_time = sim.time() - start;
        return report;
    }
    let Some(p_lift) = sim.object_pose(0) else {
        report.reason = "object vanished".into();
        return report;
    };
    report.lifted_by = p_lift.translation.z - z0;
    let rel0 = sim.tool_pose().inverse() * p_lift;
    // The hold, watching the worst drift.
    let n = (options.hold / sim.dt()).round() as u64;
    let mut worst = (0.0f64, 0.0f64);
    for k in 0..n {
        sim.step();
        obs(sim);
        // Sampled at 20 Hz: drift grows slowly, and this keeps the check cheap.
        if k % 12 == 0 || k + 1 == n {
            if let Some(p) = sim.object_pose(0) {
                let rel = sim.tool_pose().inverse() * p;
                let d = (rel.translation.vector - rel0.translation.vector).norm();
                let a = rel.rotation.angle_to(&rel0.rotation).to_degrees();
                worst = (worst.0.max(d), worst.1.max(a));
            }
        }
    }
    let end = sim.object_pose(0).unwrap_or(p_lift);
    report.held_at = end.translation.z - z0;
    report.slip_m = worst.0;
    report.slip_deg = worst.1;
    report.in_hand_at_end = sim.in_hand(0);
    report.sim_time = sim.time() - start;
    report.success = if report.lifted_by < options.min_lift {
        report.reason = format!(
            "lifted by only {:.3} m (needs {:.2} m)",
            report.lifted_by, options.min_lift
        );
        false
    } else if report.held_at < options.min_lift {
        report.reason = format!(
            "not held: {:.3} m above the start after the hold, slipped {:.1} mm",
            report.held_at,
            report.slip_m * 1e3
        );
        false
    } else if !report.in_hand_at_end {
        report.reason = "object left the fingers".into();
        false
    } else {
        true
    };
    report
}

/// Where a scripted pick may put the object, as fractions of the arm's
/// reach straight ahead: the experimenter places it where the arm can get
/// at it (a 5-dof arm reaches low side grasps only further out).
pub const PLACEMENTS: [f64; 4] = [0.55, 0.7, 0.45, 0.8];

/// Then the same distances this far to either side, degrees: a 5-dof arm
/// points its hand level only away from its base, so a part that faces
/// sideways straight ahead faces outwards off to the side.
pub const PLACEMENT_AZIMUTHS_DEG: [f64; 4] = [45.0, -45.0, 75.0, -75.0];

/// A simulation of `options` with the object placed at the first of
/// [`PLACEMENTS`] (straight ahead, then at each of
/// [`PLACEMENT_AZIMUTHS_DEG`], on the table) where a grasp can be planned,
/// and that plan.
pub fn placed_for_pick(
    robot: &kinematics::Robot,
    options: &crate::SimOptions,
    pick: &PickOptions,
) -> Result<(Sim, GraspPlan), SimError> {
    let reach = crate::world::reach(robot);
    let t = &robot.config().table;
    // Kept this far inside the table's edge, metres.
    let margin = 0.1;
    let on_table = |[x, y]: [f64; 2]| {
        (x - t.centre_xy[0]).abs() <= t.size_xy[0] / 2.0 - margin
            && (y - t.centre_xy[1]).abs() <= t.size_xy[1] / 2.0 - margin
    };
    let spots = std::iter::once(0.0f64)
        .chain(PLACEMENT_AZIMUTHS_DEG)
        .flat_map(|deg| {
            let (s, c) = deg.to_radians().sin_cos();
            PLACEMENTS.map(|f| [f * reach * c, f * reach * s])
        })
        // Built only when the usual spots fail: it costs a scene.
        .chain(std::iter::once_with(|| aligned_spots(robot, options, reach)).flatten())
        .filter(|&xy| on_table(xy));
    let mut last = None;
    for xy in spots {
        let mut o = options.clone();
        o.world.object_xy = Some(xy);
        let sim = Sim::new(robot.clone(), o)?;
        match plan(&sim, pick) {
            Ok(p) => return Ok((sim, p)),
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or_else(|| SimError::BadOption("no placement tried".into())))
}

/// Placements tried along each ray of [`aligned_spots`].
const ALIGNED_STEPS: usize = 24;

/// Spots where one of the object's grasp labels that is approached level
/// (a book's edges) has its approach pointing straight away from the base,
/// from 0.4 to 1.0 of the reach; the label whose approach is nearest the
/// straight-ahead direction first. A 5-dof arm holds its hand level only
/// pointing outwards, so a level grasp whose direction the object's
/// (seeded) yaw fixes is reachable only on that ray. Empty when no label is
/// approached level or the scene cannot be built.
fn aligned_spots(
    robot: &kinematics::Robot,
    options: &crate::SimOptions,
    reach: f64,
) -> Vec<[f64; 2]> {
    let nominal = options
        .world
        .object_xy
        .unwrap_or_else(|| crate::world::default_object_xy(robot));
    let mut o = options.clone();
    o.world.object_xy = Some(nominal);
    let Ok(sim) = Sim::new(robot.clone(), o) else {
        return Vec::new();
    };
    let Some(pose) = sim.object_pose(0) else {
        return Vec::new();
    };
    // (|azimuth of the approach|, its direction, label centre - placement)
    let mut rays: Vec<(f64, Vector3<f64>, [f64; 2])> = Vec::new();
    for label in &sim.world.objects[0].model.grasps {
        let l = label.transformed(&pose);
        let flat = Vector3::new(l.approach.x, l.approach.y, 0.0);
        if flat.norm() < 0.7 {
            continue;
        }
        let dir = flat.normalize();
        let c = l.centre();
        // The yaw and the jitter do not depend on where the object is put,
        // so the label keeps this offset from the placement.
        rays.push((
            dir.y.atan2(dir.x).abs(),
            dir,
            [c.x - nominal[0], c.y - nominal[1]],
        ));
    }
    rays.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Finer than PLACEMENTS: a level hand and its pre-grasp, a standoff
    // closer to the base, must both lie in the narrow band of distances
    // where the arm can hold its hand level.
    rays.iter()
        .flat_map(|&(_, dir, offset)| {
            (0..=ALIGNED_STEPS).map(move |k| {
                let f = 0.4 + 0.6 * k as f64 / ALIGNED_STEPS as f64;
                [f * reach * dir.x - offset[0], f * reach * dir.y - offset[1]]
            })
        })
        .collect()
}

/// The scene a scripted pick of `class` uses: the table, except for a book,
/// whose only graspable part is an edge the fingers pinch from above and
/// below, so it must overhang its support: a box (Sec. 6.2).
pub fn scene_for(class: objects::ObjectClass) -> crate::SceneKind {
    match class {
        objects::ObjectClass::Book => crate::SceneKind::Boxes,
        _ => crate::SceneKind::Table,
    }
}

/// One row of [`sweep`].
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    pub class: objects::ObjectClass,
    pub report: Option<PickReport>,
    /// Why no pick was attempted (no placement with a plan) or why it failed.
    pub reason: String,
    pub wall_s: f64,
}

/// Scripted picks of every class on `robot` (instances from `seed`),
/// each in [`scene_for`] its class, placed by [`placed_for_pick`].
pub fn sweep(robot: &kinematics::Robot, seed: u64, options: &PickOptions) -> Vec<SweepRow> {
    objects::ObjectClass::ALL
        .iter()
        .map(|&class| {
            let t = std::time::Instant::now();
            let o = crate::SimOptions::new(scene_for(class), crate::ObjectSpec::Class(class), seed);
            match placed_for_pick(robot, &o, options) {
                Ok((mut s, _)) => {
                    let r = run_pick(&mut s, options);
                    SweepRow {
                        class,
                        reason: r.reason.clone(),
                        report: Some(r),
                        wall_s: t.elapsed().as_secs_f64(),
                    }
                }
                Err(e) => SweepRow {
                    class,
                    report: None,
                    reason: e.to_string(),
                    wall_s: t.elapsed().as_secs_f64(),
                },
            }
        })
        .collect()
}
