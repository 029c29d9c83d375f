//! The planner node (Sec. 5): every `plan_request_t` becomes one
//! `plan_result_t`. The request's grasp hypotheses are tried in order and
//! the first that plans wins; a request that plans nothing says per
//! hypothesis why, and a malformed request is answered BAD_REQUEST naming
//! the field, so the executive always gets an answer it can act on.

use kinematics::{Robot, RobotConfig};
use lcm::Lcm;
use lcmtypes::stair::{grasp_hypothesis_t, joint_trajectory_t, plan_request_t, plan_result_t};
use nalgebra::{Point3, Quaternion, UnitQuaternion};
use planner::{PlanError, Planner, PlannerOptions};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::detector::{now_utime, NodeError};

#[derive(Debug, Clone, PartialEq)]
pub struct PlannerNodeConfig {
    /// Channel (regex) of the executive's `plan_request_t`.
    pub request_channel: String,
    /// Channel the `plan_result_t` go out on.
    pub result_channel: String,
    /// Obstacle scene of `planner::scenes` the robot works in.
    pub scene: String,
    /// Planner settings; `time_limit` is replaced by each request's.
    pub options: PlannerOptions,
    /// Requests waiting at most (the oldest are dropped and counted).
    pub queue: usize,
    /// How often the stop flag is looked at while no request arrives.
    pub poll: Duration,
    /// Created once subscribed, so that scripts know when to publish.
    pub ready_file: Option<PathBuf>,
    /// Return after this many requests (tests, one-shot runs).
    pub max_requests: Option<u64>,
}

impl Default for PlannerNodeConfig {
    fn default() -> Self {
        Self {
            request_channel: "PLAN_REQUEST".into(),
            result_channel: "PLAN_RESULT".into(),
            scene: "table".into(),
            options: PlannerOptions::default(),
            queue: 8,
            poll: Duration::from_millis(50),
            ready_file: None,
            max_requests: None,
        }
    }
}

/// What the node did, returned when it stops.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PlannerStats {
    pub requests: u64,
    pub planned: u64,
    pub unreachable: u64,
    pub no_path: u64,
    pub bad_request: u64,
    /// Messages on the request channel that did not decode.
    pub undecodable: u64,
    /// Requests dropped unprocessed because the queue was full.
    pub dropped: u64,
}

/// One planner per robot, in the node's scene, so that each robot's PRM
/// roadmap is kept across requests.
pub struct Planners {
    scene: String,
    options: PlannerOptions,
    planners: HashMap<String, Planner>,
}

impl std::fmt::Debug for Planners {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Planners")
            .field("scene", &self.scene)
            .field("robots", &self.planners.keys().collect::<Vec<_>>())
            .finish_non_exhaustive()
    }
}

impl Planners {
    /// Fails on an unknown scene or bad options (checked on stair1 now,
    /// rather than on the first request).
    pub fn new(scene: &str, options: PlannerOptions) -> Result<Self, PlanError> {
        let probe = RobotConfig::builtin("stair1")
            .map(Robot::new)
            .map_err(|e| PlanError::BadInput(e.to_string()))?;
        planner::scenes::world(&probe, scene, options.margin)?;
        Ok(Self {
            scene: scene.to_string(),
            options,
            planners: HashMap::new(),
        })
    }

    /// Milestones in the kept roadmap of `robot` (0 if none yet).
    pub fn roadmap_size(&self, robot: &str) -> usize {
        self.planners.get(robot).map_or(0, |p| p.roadmap_size())
    }

    /// The planner for `robot` with the request's time limit. A different
    /// limit than the kept planner's needs a new one (the planner fixes its
    /// options at construction), so its roadmap is rebuilt then.
    fn get(&mut self, robot: Robot, time_limit: Duration) -> Result<&mut Planner, PlanError> {
        let name = robot.name().to_string();
        let fresh = self
            .planners
            .get(&name)
            .is_none_or(|p| p.options().time_limit != time_limit);
        if fresh {
            if self.planners.contains_key(&name) {
                tracing::debug!("planner node: {name}: new time limit {time_limit:?}, new roadmap");
            }
            let world = planner::scenes::world(&robot, &self.scene, self.options.margin)?;
            let options = PlannerOptions {
                time_limit,
                ..self.options.clone()
            };
            let p = Planner::new(Arc::new(robot), world, options)?;
            self.planners.insert(name.clone(), p);
        }
        Ok(self.planners.get_mut(&name).expect("inserted above"))
    }
}

fn answer(req: &plan_request_t, outcome: i8, message: String) -> plan_result_t {
    let empty = joint_trajectory_t {
        robot: req.robot.clone(),
        ..Default::default()
    };
    plan_result_t {
        utime: now_utime(),
        request_id: req.request_id,
        outcome,
        message,
        chosen: -1,
        grasp: grasp_hypothesis_t::default(),
        opening: 0.0,
        transit: empty.clone(),
        approach: empty.clone(),
        lift: empty,
    }
}

/// The request's checks: the robot and the start to plan from (put on a
/// limit it reads just past, [`kinematics::LIMIT_READING_SLACK`]), or
/// which field is wrong.
fn check_request(req: &plan_request_t) -> Result<(Robot, Duration, Vec<f64>), String> {
    let robot = RobotConfig::builtin(&req.robot)
        .map(Robot::new)
        .map_err(|e| format!("robot: {e}"))?;
    let names = robot.joint_names();
    if req.joint_names != names {
        return Err(format!(
            "joint_names: {:?} are not {}'s joints {:?} in that order",
            req.joint_names,
            robot.name(),
            names
        ));
    }
    if let Some(i) = req.start_positions.iter().position(|q| !q.is_finite()) {
        return Err(format!(
            "start_positions[{i}] is {}, expected a finite angle",
            req.start_positions[i]
        ));
    }
    let start = robot
        .clamp_to_limits(&req.start_positions, kinematics::LIMIT_READING_SLACK)
        .map_err(|e| format!("start_positions: {e}"))?;
    if req.hypotheses.is_empty() {
        return Err("hypotheses: none given, expected at least one grasp to plan".into());
    }
    for (i, h) in req.hypotheses.iter().enumerate() {
        if !h.position.iter().all(|c| c.is_finite()) {
            return Err(format!(
                "hypotheses[{i}].position is {:?}, expected finite metres",
                h.position
            ));
        }
        if given_orientation(h).is_err() {
            return Err(format!(
                "hypotheses[{i}].orientation is {:?}, expected a unit quaternion (w, x, y, z) or \
                 all zeros (only the wrist angle known)",
                h.orientation
            ));
        }
        if !h.wrist_angle.is_finite() {
            return Err(format!(
                "hypotheses[{i}].wrist_angle is {}, expected a finite angle",
                h.wrist_angle
            ));
        }
    }
    if !(req.time_limit.is_finite() && req.time_limit > 0.0) {
        return Err(format!(
            "time_limit is {}, expected a positive number of seconds",
            req.time_limit
        ));
    }
    Ok((robot, Duration::from_secs_f64(req.time_limit), start))
}

/// The hand orientation a hypothesis asks for: None when all zeros (only
/// the wrist angle is known, and the planner chooses the approach), Err
/// unless a unit quaternion (w, x, y, z).
fn given_orientation(h: &grasp_hypothesis_t) -> Result<Option<UnitQuaternion<f64>>, ()> {
    let [w, x, y, z] = h.orientation;
    if h.orientation == [0.0; 4] {
        return Ok(None);
    }
    let norm = (w * w + x * x + y * y + z * z).sqrt();
    if !norm.is_finite() || (norm - 1.0).abs() > UNIT_QUATERNION_TOLERANCE {
        return Err(());
    }
    Ok(Some(UnitQuaternion::from_quaternion(Quaternion::new(
        w, x, y, z,
    ))))
}

/// How far from 1 a given orientation's norm may be (rounding in the
/// sender's arithmetic, not a different rotation).
const UNIT_QUATERNION_TOLERANCE: f64 = 1e-6;

/// One request through the planner: the message the node publishes for it.
pub fn plan_request(planners: &mut Planners, req: &plan_request_t) -> plan_result_t {
    let (robot, time_limit, start) = match check_request(req) {
        Ok(x) => x,
        Err(reason) => return answer(req, plan_result_t::OUTCOME_BAD_REQUEST, reason),
    };
    let planner = match planners.get(robot, time_limit) {
        Ok(p) => p,
        Err(e) => {
            // Only the node's own setup can fail here (the scene, the
            // kinematics bridge): nothing about the request.
            return answer(
                req,
                plan_result_t::OUTCOME_NO_PATH,
                format!("planner setup for {}: {e}", req.robot),
            );
        }
    };
    let deadline = Instant::now() + time_limit;
    let mut reasons = Vec::new();
    let mut any_path_failure = false;
    for (i, h) in req.hypotheses.iter().enumerate() {
        if Instant::now() >= deadline {
            reasons.push(format!(
                "hypotheses[{i}..]: not tried, the time limit of {} s was used up",
                req.time_limit
            ));
            break;
        }
        let point = Point3::from(h.position);
        // Checked in `check_request`.
        let planned = match given_orientation(h).ok().flatten() {
            Some(rotation) => planner.plan_pick_oriented(&start, &point, &rotation),
            None => planner.plan_pick(&start, &point, h.wrist_angle),
        };
        match planned {
            Ok(plan) => {
                let robot = planner.robot();
                let q = planner::plan::target_rotation(robot, &plan.grasp.target);
                let utime = now_utime();
                let id = req.request_id.saturating_mul(10);
                let name = robot.name();
                let hand = &plan.grasp.target;
                let closing = hand
                    .closing
                    .map_or(f64::NAN, |c| c.y.atan2(c.x).to_degrees());
                tracing::debug!(
                    "planner node: request {}: hypothesis {i}: {} approach, grasp centre \
                     ({:.3}, {:.3}, {:.3}) for the point ({:.3}, {:.3}, {:.3}), closing along \
                     azimuth {closing:.0} degrees ({:.0} asked), opening {:.1} mm",
                    req.request_id,
                    plan.grasp.kind.name(),
                    hand.position.x,
                    hand.position.y,
                    hand.position.z,
                    point.x,
                    point.y,
                    point.z,
                    h.wrist_angle.to_degrees(),
                    plan.opening * 1e3
                );
                return plan_result_t {
                    utime,
                    request_id: req.request_id,
                    outcome: plan_result_t::OUTCOME_PLANNED,
                    message: String::new(),
                    chosen: i as i32,
                    grasp: grasp_hypothesis_t {
                        orientation: [q.w, q.i, q.j, q.k],
                        ..h.clone()
                    },
                    opening: plan.opening,
                    transit: plan.transit.to_lcm(name, id, utime),
                    approach: plan.approach.to_lcm(name, id + 1, utime),
                    lift: plan.lift.to_lcm(name, id + 2, utime),
                };
            }
            Err(e) => {
                let path = matches!(
                    e,
                    PlanError::Prm(_) | PlanError::StartInCollision(_) | PlanError::Bridge(_)
                );
                any_path_failure |= path;
                reasons.push(format!("hypotheses[{i}]: {e}"));
                // Nothing can leave a start in collision.
                if matches!(e, PlanError::StartInCollision(_)) {
                    break;
                }
            }
        }
    }
    let outcome = if any_path_failure {
        plan_result_t::OUTCOME_NO_PATH
    } else {
        plan_result_t::OUTCOME_UNREACHABLE
    };
    answer(req, outcome, reasons.join("; "))
}

/// Runs the planner node until `stop` is set (or `cfg.max_requests`
/// requests were answered).
pub fn run_planner(
    lcm: &Lcm,
    cfg: &PlannerNodeConfig,
    stop: &AtomicBool,
) -> Result<PlannerStats, NodeError> {
    let mut planners = Planners::new(&cfg.scene, cfg.options.clone())
        .map_err(|e| NodeError::Config(format!("planner node config: {e}")))?;
    let sub = lcm.subscribe::<plan_request_t>(&cfg.request_channel, cfg.queue.max(1))?;
    if let Some(path) = &cfg.ready_file {
        std::fs::write(path, b"").map_err(|source| NodeError::ReadyFile {
            path: path.clone(),
            source,
        })?;
    }
    tracing::info!(
        "planner node: {} -> {} on {} (scene {})",
        cfg.request_channel,
        cfg.result_channel,
        lcm.url(),
        cfg.scene
    );
    let mut stats = PlannerStats::default();
    while !stop.load(Ordering::Relaxed) && cfg.max_requests.is_none_or(|m| stats.requests < m) {
        let Some(item) = sub.recv_timeout(lcm, cfg.poll)? else {
            continue;
        };
        stats.requests += 1;
        let req = match item {
            Ok(m) => m.message,
            Err(e) => {
                stats.undecodable += 1;
                tracing::error!("planner node: skipping a message: {e}");
                continue;
            }
        };
        let started = Instant::now();
        let out = plan_request(&mut planners, &req);
        let took = started.elapsed();
        match out.outcome {
            plan_result_t::OUTCOME_PLANNED => {
                stats.planned += 1;
                tracing::info!(
                    "planner node: request {}: planned hypothesis {} in {took:?} ({} + {} + {} points)",
                    req.request_id,
                    out.chosen,
                    out.transit.num_points,
                    out.approach.num_points,
                    out.lift.num_points
                );
            }
            outcome => {
                let what = match outcome {
                    plan_result_t::OUTCOME_UNREACHABLE => {
                        stats.unreachable += 1;
                        "unreachable"
                    }
                    plan_result_t::OUTCOME_NO_PATH => {
                        stats.no_path += 1;
                        "no path"
                    }
                    _ => {
                        stats.bad_request += 1;
                        "bad request"
                    }
                };
                tracing::warn!(
                    "planner node: request {}: {what} after {took:?}: {}",
                    req.request_id,
                    out.message
                );
            }
        }
        lcm.publish(&cfg.result_channel, &out)?;
    }
    stats.dropped = sub.dropped();
    tracing::info!("planner node stopped: {stats:?}");
    Ok(stats)
}
