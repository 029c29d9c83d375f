//! The executive: serves `pick_request_t` by driving the other processes
//! and the arm over LCM (paper Sec. 6: look, locate, plan, grasp, lift,
//! verify). It knows nothing of the simulator: it talks to whatever arm
//! driver publishes the robot's status and images.
//!
//! One pick: move the wrist camera to each viewpoint (STAIR 1) or use the
//! fixed camera (STAIR 2) and collect an image after the arm has arrived;
//! ask the locator for hypotheses of those images; ask the planner for
//! trajectories; open the hand, run the transit and the approach, close the
//! hand force-limited, lift, hold, and judge the hold from the finger
//! opening. Every wait has a timeout whose message names the process that
//! did not answer; on a failed grasp the next hypothesis may be tried,
//! after a finger came down on the object the same one moved
//! ([`recentred_grasps`]), and after the arm met the object on its way the
//! same one by another approach ([`rerouted_grasps`]).
//!
//! With [`ExecutiveConfig::lockstep`] it also drives a lockstep simulator's
//! clock (`sim_clock_t`): it releases the newest status it has received
//! whenever it waits for the arm (a move, the gripper, an image, the hold),
//! and never while it waits for another process, so the simulated world
//! stands still while the stack thinks. Each decision is then taken at a
//! status, never between two, and the same seed gives the same pick.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use kinematics::{GraspTarget, IkOptions, Robot};
use lcm::{Lcm, Subscription};
use lcmtypes::stair::{
    arm_status_t, grasp_hypotheses_t, grasp_hypothesis_t, gripper_command_t, image_t,
    joint_trajectory_t, locate_request_t, pick_request_t, pick_result_t, plan_request_t,
    plan_result_t, sim_clock_t,
};
use nalgebra::{Point3, Quaternion, Unit, UnitQuaternion, Vector3};

#[derive(Debug, thiserror::Error)]
pub enum ExecutiveError {
    #[error("executive config: {0}")]
    Config(String),
    #[error(transparent)]
    Lcm(#[from] lcm::LcmError),
    #[error(transparent)]
    Robot(#[from] kinematics::ConfigError),
}

/// Channels of the stack's own processes (the robot's come from its file).
#[derive(Debug, Clone, PartialEq)]
pub struct StackChannels {
    pub pick_request: String,
    pub pick_result: String,
    pub locate_request: String,
    pub hypotheses: String,
    pub plan_request: String,
    pub plan_result: String,
}

impl Default for StackChannels {
    fn default() -> Self {
        Self {
            pick_request: "PICK_REQUEST".into(),
            pick_result: "PICK_RESULT".into(),
            locate_request: "LOCATE_REQUEST".into(),
            hypotheses: "GRASP_HYPOTHESES".into(),
            plan_request: "PLAN_REQUEST".into(),
            plan_result: "PLAN_RESULT".into(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct ExecutiveConfig {
    /// Built-in robot name or robot file.
    pub robot: String,
    pub channels: StackChannels,
    /// Camera to collect views from (default: the robot's first camera).
    pub camera: Option<String>,
    /// Point the wrist camera looks at from each viewpoint, base frame.
    pub look_at: Point3<f64>,
    /// How many wrist-camera views to take (at least two: the locator
    /// triangulates, Sec. 3.4; "two or more locations", Sec. 6.2); see
    /// [`wrist_viewpoints`] and [`DEFAULT_WRIST_VIEWS`].
    pub views: usize,
    /// Distance from the tool to `look_at` at a viewpoint, metres.
    pub view_distance: f64,
    /// Waits, in wall-clock seconds.
    pub status_timeout: Duration,
    pub image_timeout: Duration,
    pub locate_timeout: Duration,
    pub plan_timeout: Duration,
    /// Extra wall time allowed beyond a trajectory's own duration.
    pub motion_slack: Duration,
    /// Planner time limit passed in the request, seconds.
    pub plan_time_limit: f64,
    /// Hold the lifted object this many seconds of robot time (the paper
    /// checks 30 s).
    pub hold_seconds: f64,
    /// Grip force limit, newtons; `None` squeezes as hard as the robot's
    /// gripper can (its `max_force`), since the object's weight is unknown.
    pub grip_force: Option<f64>,
    /// Hypotheses tried after a failed grasp.
    pub retries: usize,
    /// After a grasp that came down on the object with a finger (its
    /// approach stopped [`LANDED_SHORT_M`] short and the hand closed on
    /// nothing), grasps tried again with the fingers turned and with the
    /// centre moved towards each finger ([`recentred_grasps`]), before and
    /// besides the `retries`: 0 to [`MAX_RECENTRE_TRIES`].
    pub recentre_tries: usize,
    /// Hypotheses asked of the locator per look, best first; the planner
    /// takes the first it can reach (1 to `locate::MAX_TOP_K`).
    pub max_hypotheses: i32,
    /// Which of the locator's hypotheses the planner gets first.
    pub choice: GraspChoice,
    /// After a successful hold, set the object down with the grasp centre
    /// here (base frame) and let go, before going home: Sec. 6.3's
    /// "pre-written script" placing each unloaded item on a surface to the
    /// right. The way there, straight or by way of home, is checked against
    /// the scene's obstacles ([`put_away_route`]); when both touch one the
    /// object is kept in the hand and the result says why. `None` keeps
    /// holding it.
    pub put_away_at: Option<Point3<f64>>,
    /// Release a lockstep simulator's clock (see the module documentation).
    /// Off for a real arm, whose driver ignores the releases anyway.
    pub lockstep: bool,
}

/// How the executive orders the locator's hypotheses before planning (the
/// planner takes the first it can reach).
#[derive(Debug, Clone, PartialEq)]
pub enum GraspChoice {
    /// The locator's order: best Eq. 9 score first.
    BestScore,
    /// Sec. 6.3 with several objects: the most accessible first by height,
    /// distance to the arm and clearance from the obstacles of this
    /// planning scene (`planner::scenes`), see `planner::accessibility`.
    MostAccessible { scene: String },
}

/// Wrist-camera views per look. Why three: the Katana's two views furthest
/// apart are only 26.8 degrees apart, so two rays cross at a narrow angle
/// and a detection a patch off moves the point centimetres along them; a
/// third view pins it. Over the 88 picks of `stair demo --trials 44 --hold
/// 5 --seed 200` and `--seed 300`, three views picked 31 + 27 objects
/// against two's 26 + 24, with the mean grasp point error 2.9 against
/// 3.6 cm (Table 1's measure), for 0.6 to 1.7 s more per look.
pub const DEFAULT_WRIST_VIEWS: usize = 3;

impl Default for ExecutiveConfig {
    fn default() -> Self {
        Self {
            robot: "stair1".into(),
            channels: StackChannels::default(),
            camera: None,
            look_at: Point3::new(0.39, 0.0, 0.03),
            views: DEFAULT_WRIST_VIEWS,
            // With the wrist camera converging 0.35 m ahead of the tool,
            // the camera is about 0.46 m from the work point: far enough
            // for a 0.3 m object to fit the frame, as in the training
            // images (`objects::SceneOptions::distance`).
            view_distance: 0.35,
            status_timeout: Duration::from_secs(5),
            image_timeout: Duration::from_secs(10),
            locate_timeout: Duration::from_secs(20),
            plan_timeout: Duration::from_secs(30),
            motion_slack: Duration::from_secs(20),
            plan_time_limit: 5.0,
            hold_seconds: 30.0,
            grip_force: None,
            retries: 1,
            recentre_tries: MAX_RECENTRE_TRIES,
            max_hypotheses: 5,
            choice: GraspChoice::BestScore,
            put_away_at: None,
            lockstep: false,
        }
    }
}

/// Counts for the run summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExecutiveStats {
    pub requests: u64,
    pub succeeded: u64,
    pub failed: u64,
}

/// Why a step of a pick did not work, as the outcome and message of the
/// `pick_result_t`.
#[derive(Debug, Clone, PartialEq)]
pub struct StepFailure {
    pub outcome: i8,
    pub message: String,
    /// Whether the next hypothesis may still work: an empty hand, or a
    /// transit stopped by something in the way, not a fault or a timeout.
    pub retryable: bool,
    /// The hand closed on nothing after its approach stopped short on
    /// contact: a finger came down on the object.
    pub landing: Option<Landing>,
    /// The arm met something on its way to the pre-grasp: the same point
    /// may still be reached by another approach ([`rerouted_grasps`]).
    pub met_on_the_way: bool,
}

fn fail(outcome: i8, message: impl Into<String>) -> StepFailure {
    StepFailure {
        outcome,
        message: message.into(),
        retryable: outcome == pick_result_t::OUTCOME_SLIPPED,
        landing: None,
        met_on_the_way: false,
    }
}

/// Where a grasp whose approach stopped short closed on nothing: the hand
/// came down on the object with a finger rather than around it, so the
/// object lies under one of the fingers (which one, the arm cannot feel).
#[derive(Debug, Clone, PartialEq)]
pub struct Landing {
    /// The hand's closing axis there, base frame (unit).
    pub closing: Unit<Vector3<f64>>,
    /// The finger opening the hand came down with, metres.
    pub opening: f64,
    /// How far above the planned grasp the approach stopped, metres.
    pub short_by: f64,
    /// How far the grasps after it move back along the approach, base
    /// frame, metres: zero unless the hand stopped nearly a whole approach
    /// short ([`Landing::rise_for`]).
    pub rise: Vector3<f64>,
}

impl Landing {
    /// The rise after a landing `short_by` metres back along `approach`
    /// (the hand's, unit, base frame) of an approach `approach_length`
    /// long, by fingers `finger_length` long. The fingertips rest on a top
    /// there. Within [`PRE_GRASP_ABOVE_LANDING_M`] of the whole approach
    /// short, that top stands as high as the pre-grasp's fingertips: the
    /// located point lies low in a tall object (a jug's foot, a glass's
    /// stem under its bowl), the grasps moved sideways at that height would
    /// put their pre-grasps into it, and the arm would meet it on the way
    /// there (the object is not in the planner's world). Those grasps are
    /// raised until the fingers' middle is at that top: its rim or wall,
    /// which lay under a finger, comes between them once the centre moves
    /// towards that finger. After a shorter landing (a stapler's top) the
    /// grasps keep their height, and the fingers reach down its sides.
    pub fn rise_for(
        approach: &Unit<Vector3<f64>>,
        short_by: f64,
        approach_length: f64,
        finger_length: f64,
    ) -> Vector3<f64> {
        if short_by + PRE_GRASP_ABOVE_LANDING_M <= approach_length {
            return Vector3::zeros();
        }
        -approach.into_inner() * (short_by - finger_length / 2.0).max(0.0)
    }
}

/// The pre-grasp's fingertips must be this far above a top a finger landed
/// on, or the grasps after the landing are raised ([`Landing::rise_for`]),
/// metres.
pub const PRE_GRASP_ABOVE_LANDING_M: f64 = 0.02;

/// An approach stopped this much short of the planned grasp or more came
/// down on something (a finger on the object's top), not merely against
/// its side: the arm's position control lags a few millimetres anyway.
pub const LANDED_SHORT_M: f64 = 0.015;

/// The grasps to try after `landing`, at most `tries` of them: first the
/// same centre with the fingers turned a quarter turn (a long object lay
/// along the closing axis with its end under a finger), then the centre
/// moved a quarter of the opening towards each finger in turn (the object
/// lay beside the grasp, under that finger). A quarter, not the half that
/// would put the centre where the finger was: a wide object (a board
/// eraser, 4.5 to 6 cm in the Katana's 7.5 cm hand) is caught only within
/// about a centimetre of its middle, and half the opening steps over it.
/// Of the two sides, the one towards the locator's other hypotheses near
/// the grasp goes first, as the object the detector saw more of lies that
/// way; without any, the side along the closing axis. All of them are
/// moved by the landing's [`Landing::rise`] first: up to the top the
/// fingers met, when that stands nearly as high as the pre-grasp.
pub fn recentred_grasps(
    attempted: &grasp_hypothesis_t,
    landing: &Landing,
    others: &[grasp_hypothesis_t],
    tries: usize,
) -> Vec<grasp_hypothesis_t> {
    let shift = landing.closing.into_inner() * (landing.opening / 4.0);
    let at = Point3::from(attempted.position) + landing.rise;
    let pull: f64 = others
        .iter()
        .map(|h| Point3::from(h.position) - at)
        .filter(|d| d.norm() <= landing.opening)
        .map(|d| d.dot(&landing.closing))
        .sum();
    let first = if pull < 0.0 { -1.0 } else { 1.0 };
    let moved = |side: f64| {
        let p = at + shift * side;
        grasp_hypothesis_t {
            position: [p.x, p.y, p.z],
            ..attempted.clone()
        }
    };
    // A grasp that named its hand orientation keeps its approach, the
    // fingers turned about it.
    let turned_orientation = match attempted.orientation {
        o if o == [0.0; 4] => o,
        [w, x, y, z] => {
            let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
            [q.w, q.i, q.j, q.k]
        }
    };
    let turned = grasp_hypothesis_t {
        position: [at.x, at.y, at.z],
        wrist_angle: (attempted.wrist_angle + std::f64::consts::FRAC_PI_2)
            .rem_euclid(std::f64::consts::PI),
        orientation: turned_orientation,
        ..attempted.clone()
    };
    [turned, moved(first), moved(-first)]
        .into_iter()
        .take(tries)
        .collect()
}

/// At most this many grasps follow a landing ([`recentred_grasps`]).
pub const MAX_RECENTRE_TRIES: usize = 3;

/// The grasps to try after the arm met something on its way to the
/// pre-grasp of `attempted` (a planned grasp, whose orientation the planner
/// filled in): the same point and wrist angle by each other approach, the
/// most different from the blocked one first
/// ([`planner::grasp::approach_alternatives`]), each naming its hand
/// orientation so that the planner plans that one or none. The object is
/// not in the planner's world, and a downward hand to a glass's stem
/// passes through its bowl; from the side it may not. None if `attempted`
/// names no orientation (then nothing says which way was blocked).
pub fn rerouted_grasps(robot: &Robot, attempted: &grasp_hypothesis_t) -> Vec<grasp_hypothesis_t> {
    let [w, x, y, z] = attempted.orientation;
    let Some(q) = UnitQuaternion::try_new(Quaternion::new(w, x, y, z), 1e-9) else {
        return Vec::new();
    };
    let blocked = Unit::new_normalize(q * Vector3::z());
    let point = Point3::from(attempted.position);
    planner::grasp::approach_alternatives(robot, &point, attempted.wrist_angle, &blocked)
        .iter()
        .map(|target| {
            let q = planner::plan::target_rotation(robot, target);
            grasp_hypothesis_t {
                orientation: [q.w, q.i, q.j, q.k],
                ..attempted.clone()
            }
        })
        .collect()
}

/// What the grasps still to try of the same object before looking again
/// follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Followup {
    /// A finger came down on the object: the grasp moved ([`recentred_grasps`]).
    Landing,
    /// The arm met the object on its way: other approaches ([`rerouted_grasps`]).
    MetOnTheWay,
}

impl Followup {
    /// The grasps that follow, for the logs.
    fn grasps(self) -> &'static str {
        match self {
            Followup::Landing => "moved grasps",
            Followup::MetOnTheWay => "other approaches",
        }
    }
}

fn timed_out(message: impl Into<String>) -> StepFailure {
    fail(pick_result_t::OUTCOME_TIMED_OUT, message)
}

/// Smallest angle between the two widest-apart wrist-camera views as seen
/// from the work point: they set the depth of the triangulation.
pub const MIN_VIEW_SEPARATION_DEG: f64 = 20.0;

/// Smallest angle between a further view and every other: it adds a look
/// whose detector errors are not the others', so it need not widen the
/// baseline, only not repeat a view.
pub const MIN_EXTRA_VIEW_SEPARATION_DEG: f64 = 8.0;

/// Joint configurations from which the wrist camera sees `look_at`, as far
/// apart as the arm allows. A 5-dof arm can only look along its vertical
/// plane through the work point, and the Katana reaches a narrow band of
/// elevations there; but its camera sits off the tool axis, so turning the
/// wrist about the approach swings the camera to either side. The
/// candidates are every reachable (elevation, distance, wrist turn); the
/// first two views are the pair seen furthest apart from `look_at`, each
/// further view the candidate furthest from those chosen. Fewer than
/// `MIN_VIEW_SEPARATION_DEG` between the first two is an error (the
/// locator's depth error grows quickly as the views' rays become parallel,
/// Sec. 3.4), as is a further view fewer than
/// `MIN_EXTRA_VIEW_SEPARATION_DEG` from another.
pub fn wrist_viewpoints(
    robot: &Robot,
    cfg: &ExecutiveConfig,
    camera: &str,
) -> Result<Vec<Vec<f64>>, ExecutiveError> {
    if robot.config().cameras.iter().all(|c| c.name != camera) {
        return Err(ExecutiveError::Config(format!(
            "robot {} has no camera {camera}",
            robot.name()
        )));
    }
    if cfg.views < 2 {
        return Err(ExecutiveError::Config(format!(
            "views is {}, expected at least 2 wrist-camera views to triangulate from",
            cfg.views
        )));
    }
    let radial = Unit::try_new(Vector3::new(cfg.look_at.x, cfg.look_at.y, 0.0), 1e-9)
        .unwrap_or(Vector3::x_axis());
    let home = robot.config().driver.home.clone();
    struct View {
        q: Vec<f64>,
        seen_from: Unit<Vector3<f64>>,
        // How far the camera's distance is from the configured one.
        distance_off: f64,
    }
    let mut candidates: Vec<View> = Vec::new();
    for (k, elevation) in (10..=85).step_by(5).enumerate() {
        let e = (elevation as f64).to_radians();
        // Looking outwards and down at the elevation angle.
        let approach = Unit::new_normalize(radial.into_inner() * e.cos() - Vector3::z() * e.sin());
        // Fingers closing across the arm's plane keep the camera in it;
        // closing within it puts the camera to one side or the other.
        let across = Unit::new_normalize(radial.cross(&Vector3::z()));
        let within = Unit::new_normalize(approach.cross(&across));
        for d in [
            cfg.view_distance,
            cfg.view_distance * 0.85,
            cfg.view_distance * 1.15,
        ] {
            for closing in [across, within, -within] {
                let target = GraspTarget {
                    position: cfg.look_at - approach.into_inner() * d,
                    approach,
                    closing: Some(closing),
                };
                let opts = IkOptions {
                    rng_seed: k as u64,
                    restarts: 10,
                    ..IkOptions::default()
                };
                let Ok(solution) = robot.ik(&target, &home, &opts) else {
                    continue;
                };
                let Ok(cam) = robot.camera(camera, &solution.q) else {
                    continue;
                };
                let sees = cam.project(&cfg.look_at).is_some_and(|p| cam.contains(&p));
                if sees && sees_own_arm(robot, &cam, &solution.q) {
                    continue;
                }
                if let (true, Some(seen_from)) =
                    (sees, Unit::try_new(cam.centre() - cfg.look_at, 1e-9))
                {
                    candidates.push(View {
                        q: solution.q,
                        seen_from,
                        distance_off: (d - cfg.view_distance).abs(),
                    });
                }
            }
        }
    }
    let no_views = || {
        ExecutiveError::Config(format!(
            "no {} wrist-camera viewpoints look at {:?} with the first two at least \
             {MIN_VIEW_SEPARATION_DEG} degrees apart and the others \
             {MIN_EXTRA_VIEW_SEPARATION_DEG} from every view \
             ({} reachable candidates at 10..85 degrees elevation, {:.2}..{:.2} m)",
            cfg.views,
            cfg.look_at,
            candidates.len(),
            cfg.view_distance * 0.85,
            cfg.view_distance * 1.15
        ))
    };
    // Degrees apart, less a little for being off the configured distance
    // so that of equally spread views the nearer-to-configured win.
    let score = |a: &View, b: &View| {
        a.seen_from.angle(&b.seen_from).to_degrees() - 10.0 * (a.distance_off + b.distance_off)
    };
    let mut best: Option<(f64, usize, usize)> = None;
    for i in 0..candidates.len() {
        for j in i + 1..candidates.len() {
            let sc = score(&candidates[i], &candidates[j]);
            if best.is_none_or(|(b, _, _)| sc > b) {
                best = Some((sc, i, j));
            }
        }
    }
    let (_, i, j) = best.ok_or_else(no_views)?;
    let mut chosen = vec![i, j];
    while chosen.len() < cfg.views {
        let next = (0..candidates.len())
            .filter(|c| !chosen.contains(c))
            .max_by(|&a, &b| {
                let min_to = |c: usize| {
                    chosen
                        .iter()
                        .map(|&o| score(&candidates[c], &candidates[o]))
                        .fold(f64::INFINITY, f64::min)
                };
                min_to(a).total_cmp(&min_to(b))
            })
            .ok_or_else(no_views)?;
        chosen.push(next);
    }
    for (n, &a) in chosen.iter().enumerate() {
        for (m, &b) in chosen.iter().enumerate().skip(n + 1) {
            let apart = candidates[a]
                .seen_from
                .angle(&candidates[b].seen_from)
                .to_degrees();
            let needed = if m == 1 {
                MIN_VIEW_SEPARATION_DEG
            } else {
                MIN_EXTRA_VIEW_SEPARATION_DEG
            };
            if apart < needed {
                return Err(no_views());
            }
        }
    }
    let separation = candidates[i]
        .seen_from
        .angle(&candidates[j].seen_from)
        .to_degrees();
    tracing::info!(
        "executive: {} wrist-camera views of {:?}, the first two {separation:.1} degrees apart",
        chosen.len(),
        cfg.look_at
    );
    Ok(chosen
        .into_iter()
        .map(|c| candidates[c].q.clone())
        .collect())
}

/// Whether any link of the arm that does not carry the camera shows in its
/// image at `q`. The detector has never seen a robot and fires on its
/// rounded grey links as readily as on an object; a view over the arm's own
/// base then puts the best 3-D point in the air between the two.
/// Conservative, as [`Robot::parts_in_view`] is.
fn sees_own_arm(robot: &Robot, cam: &camera::PinholeCamera, q: &[f64]) -> bool {
    // Links on the hand's frame move with the camera, behind or beside it.
    let hand_frame = robot.dof();
    robot
        .parts_in_view(cam, q, |l| l.frame < hand_frame, None)
        .map_or(true, |parts| !parts.is_empty())
}

/// A fixed camera's images are taken with the arm at its view pose (home
/// if the camera names none): say so if the arm shows in them there, since
/// the detector will fire on it. From the forearm on: the base and the
/// shoulder stand beside the work area in any view from above (the
/// locator's grid leaves them out).
fn warn_if_arm_in_view(robot: &Robot, camera: &str, pose: &[f64]) {
    let max = robot.config().gripper.max_opening;
    let shown = robot
        .camera(camera, pose)
        .and_then(|cam| robot.parts_in_view(&cam, pose, |l| l.frame >= 3, Some(max)));
    match shown {
        Ok(parts) if parts.is_empty() => {}
        Ok(parts) => tracing::warn!(
            "executive: at its view pose {pose:?} the arm shows in camera {camera}'s images ({}); \
             the detector may take it for a grasp: move the camera or give it a view_pose",
            parts.join(", ")
        ),
        Err(e) => tracing::warn!("executive: cannot tell what camera {camera} sees: {e}"),
    }
}

/// The live connection to the bus for one robot.
pub struct Executive<'a> {
    lcm: &'a Lcm,
    cfg: ExecutiveConfig,
    robot: Robot,
    camera: String,
    viewpoints: Vec<Vec<f64>>,
    /// The camera is fixed and the arm moves to its view pose to look.
    looks_from_view_pose: bool,
    status: Subscription<arm_status_t>,
    images: Subscription<image_t>,
    hypotheses: Subscription<grasp_hypotheses_t>,
    plans: Subscription<plan_result_t>,
    last_status: Option<arm_status_t>,
    /// Lockstep: the clock channel, the utime of the status received last
    /// (kept or dropped), and the last release sent with when it was sent.
    clock_channel: Option<String>,
    received_utime: Option<i64>,
    released: Option<(i64, Instant)>,
    next_plan_id: i64,
    /// The obstacles accessibility is measured against, for
    /// [`GraspChoice::MostAccessible`].
    obstacles: Option<planner::CollisionWorld>,
    /// Joint configuration for [`ExecutiveConfig::put_away_at`].
    put_away: Option<Vec<f64>>,
    /// What the way to the put-away pose is checked against: the scene's
    /// obstacles when known, else the table.
    put_away_world: planner::CollisionWorld,
    /// Grasp points tried by the picks since the last success, which all
    /// failed (at most [`MAX_REMEMBERED_FAILURES`], the newest kept).
    failed_before: Vec<[f64; 3]>,
}

/// How many failed grasp points the executive keeps across picks.
pub const MAX_REMEMBERED_FAILURES: usize = 32;

impl<'a> Executive<'a> {
    pub fn new(lcm: &'a Lcm, cfg: ExecutiveConfig) -> Result<Self, ExecutiveError> {
        let robot = Robot::load(&cfg.robot)?;
        if let Some(f) = cfg.grip_force {
            if !(f.is_finite() && f > 0.0) {
                return Err(ExecutiveError::Config(format!(
                    "grip force {f} N, expected a finite force > 0"
                )));
            }
        }
        if !(1..=locate::MAX_TOP_K as i32).contains(&cfg.max_hypotheses) {
            return Err(ExecutiveError::Config(format!(
                "max_hypotheses {}, expected 1 to {}",
                cfg.max_hypotheses,
                locate::MAX_TOP_K
            )));
        }
        let camera = match &cfg.camera {
            Some(c) => c.clone(),
            None => robot
                .config()
                .cameras
                .first()
                .map(|c| c.name.clone())
                .ok_or_else(|| {
                    ExecutiveError::Config(format!("robot {} has no camera", robot.name()))
                })?,
        };
        let cam_cfg = robot
            .config()
            .cameras
            .iter()
            .find(|c| c.name == camera)
            .ok_or_else(|| {
                ExecutiveError::Config(format!("robot {} has no camera {camera}", robot.name()))
            })?
            .clone();
        let viewpoints = match cam_cfg.parent {
            kinematics::CameraParent::Tool => wrist_viewpoints(&robot, &cfg, &camera)?,
            kinematics::CameraParent::Base => {
                // The arm looks from its view pose, or from home, where
                // every pick starts.
                let pose = cam_cfg.view_pose.clone();
                let home = &robot.config().driver.home;
                warn_if_arm_in_view(&robot, &camera, pose.as_deref().unwrap_or(home));
                pose.into_iter().collect()
            }
        };
        let looks_from_view_pose =
            cam_cfg.parent == kinematics::CameraParent::Base && !viewpoints.is_empty();
        let obstacles = match &cfg.choice {
            GraspChoice::BestScore => None,
            GraspChoice::MostAccessible { scene } => Some(
                planner::scenes::world(&robot, scene, 0.0)
                    .map_err(|e| ExecutiveError::Config(format!("grasp choice: {e}")))?,
            ),
        };
        let obstacles_or_table = obstacles
            .clone()
            .unwrap_or_else(|| planner::CollisionWorld::with_table(&robot, 0.0));
        let put_away = cfg
            .put_away_at
            .map(|p| put_away_configuration(&robot, &p))
            .transpose()?;
        let ch = robot.config().channels.clone();
        let clock_channel = cfg.lockstep.then(|| ch.sim_clock.clone());
        Ok(Self {
            status: lcm.subscribe(&ch.arm_status, 8)?,
            images: lcm.subscribe(&regex_quote(&cam_cfg.channel), 2)?,
            hypotheses: lcm.subscribe(&regex_quote(&cfg.channels.hypotheses), 8)?,
            plans: lcm.subscribe(&regex_quote(&cfg.channels.plan_result), 8)?,
            lcm,
            cfg,
            robot,
            camera,
            viewpoints,
            looks_from_view_pose,
            last_status: None,
            clock_channel,
            received_utime: None,
            released: None,
            next_plan_id: 1,
            obstacles,
            put_away,
            put_away_world: obstacles_or_table,
            failed_before: Vec::new(),
        })
    }

    pub fn viewpoints(&self) -> &[Vec<f64>] {
        &self.viewpoints
    }

    /// Keeps `s` as the newest status; says whether it is news. A lockstep
    /// simulator sends the status it waits on again now and then (for a
    /// commander that started late): a repeat is not news, or how many
    /// arrived, which depends on the wall clock, would change the pick.
    fn received(&mut self, s: arm_status_t) -> bool {
        if self.clock_channel.is_some() && self.received_utime == Some(s.utime) {
            return false;
        }
        self.received_utime = Some(s.utime);
        self.last_status = Some(s);
        true
    }

    /// Takes every queued status, keeping the newest.
    fn take_statuses(&mut self) {
        while let Some(item) = self.status.try_recv() {
            match item {
                Ok(s) => {
                    self.received(s.message);
                }
                Err(e) => malformed("arm_status_t", &e),
            }
        }
    }

    /// Lockstep: lets the simulator step past the newest status received,
    /// before a wait for the arm. Sent again after a while in case the
    /// release was lost; a simulator that already stepped past ignores it.
    fn release_clock(&mut self) {
        let (Some(channel), Some(utime)) = (&self.clock_channel, self.received_utime) else {
            return;
        };
        if self
            .released
            .is_some_and(|(u, at)| u == utime && at.elapsed() < CLOCK_RELEASE_REPEAT)
        {
            return;
        }
        let release = sim_clock_t {
            utime,
            sender: "executive".into(),
        };
        if let Err(e) = self.lcm.publish(channel, &release) {
            tracing::warn!("executive: releasing the simulated clock on {channel}: {e}");
        }
        self.released = Some((utime, Instant::now()));
    }

    /// Takes every queued status, keeping the newest; waits up to `timeout`
    /// for one when none has been seen yet.
    fn refresh_status(&mut self, timeout: Duration) -> Result<&arm_status_t, StepFailure> {
        self.take_statuses();
        if self.last_status.is_none() {
            let deadline = Instant::now() + timeout;
            while Instant::now() < deadline {
                self.release_clock();
                let wait = (deadline - Instant::now()).min(Duration::from_millis(50));
                match self.status.recv_timeout(self.lcm, wait) {
                    Ok(Some(Ok(s))) => {
                        if self.received(s.message) {
                            break;
                        }
                    }
                    Ok(Some(Err(e))) => malformed("arm_status_t", &e),
                    Ok(None) => {}
                    Err(e) => return Err(fail(pick_result_t::OUTCOME_FAULT, e.to_string())),
                }
            }
        }
        self.last_status.as_ref().ok_or_else(|| {
            timed_out(format!(
                "no arm_status_t on {} within {:.0} s: is the arm driver (or the simulator) running?",
                self.robot.config().channels.arm_status,
                timeout.as_secs_f64()
            ))
        })
    }

    /// Waits until `done` holds for a status, or the timeout.
    fn wait_status(
        &mut self,
        timeout: Duration,
        what: &str,
        mut done: impl FnMut(&arm_status_t) -> Result<bool, StepFailure>,
    ) -> Result<arm_status_t, StepFailure> {
        let deadline = Instant::now() + timeout;
        loop {
            while let Some(item) = self.status.try_recv() {
                match item {
                    Ok(s) => {
                        if !self.received(s.message) {
                            continue;
                        }
                        let s = self.last_status.as_ref().expect("just set");
                        if done(s)? {
                            return Ok(s.clone());
                        }
                    }
                    Err(e) => malformed("arm_status_t", &e),
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(timed_out(format!(
                    "{what}: no arm_status_t confirming it on {} within {:.0} s: is the arm driver (or the simulator) running?",
                    self.robot.config().channels.arm_status,
                    timeout.as_secs_f64()
                )));
            }
            self.release_clock();
            if let Err(e) = self
                .lcm
                .handle_timeout((deadline - now).min(Duration::from_millis(50)))
            {
                return Err(fail(pick_result_t::OUTCOME_FAULT, e.to_string()));
            }
        }
    }

    fn publish_trajectory(
        &mut self,
        mut t: joint_trajectory_t,
        what: &str,
        start: PlanStart,
        guard: Guard,
    ) -> Result<arm_status_t, StepFailure> {
        // A plan starts where the arm was when it was made; grasping moves
        // the arm a little (the fingers push on the object). Rather than
        // jump, the trajectory gets a short first segment from where the arm
        // is to the plan's start, at half the joints' speed limits. A large
        // difference means the plan is stale, which is an error.
        let now = self
            .refresh_status(self.cfg.status_timeout)?
            .positions
            .clone();
        // An arm stopped at a limit reads a hair past it; a lead-in point
        // there would be refused by the driver as outside the limits.
        let now = self
            .robot
            .clamp_to_limits(&now, kinematics::LIMIT_READING_SLACK)
            .unwrap_or(now);
        if let Some(first) = t.points.first().cloned() {
            if first.positions.len() != now.len() {
                return Err(fail(
                    pick_result_t::OUTCOME_FAULT,
                    format!(
                        "{what}: the plan has {} joints, the arm {}",
                        first.positions.len(),
                        now.len()
                    ),
                ));
            }
            let mut lead: f64 = 0.0;
            let mut off_max: f64 = 0.0;
            for ((a, b), j) in first
                .positions
                .iter()
                .zip(&now)
                .zip(&self.robot.config().joints)
            {
                off_max = off_max.max((a - b).abs());
                lead = lead.max((a - b).abs() / (0.5 * j.max_velocity));
            }
            let shifted = match start {
                PlanStart::LeadIn => None,
                PlanStart::Shifted if off_max > 1e-4 => shifted_to(&t, &now, &self.robot),
                PlanStart::Shifted => None,
            };
            if let Some(points) = shifted {
                tracing::info!(
                    "executive: {what}: the arm is {off_max:.2} rad from the plan's start; \
                     moving relative to where it is"
                );
                t.points = points;
            } else if off_max > 0.3 {
                return Err(fail(
                    pick_result_t::OUTCOME_FAULT,
                    format!("{what}: the plan starts {off_max:.2} rad from where the arm is"),
                ));
            }
            if off_max > 1e-4 {
                let lead = lead + 0.1;
                for p in &mut t.points {
                    p.time_from_start += lead;
                }
                let mut start = first;
                start.time_from_start = 0.0;
                start.positions = now;
                start.velocities = vec![0.0; start.positions.len()];
                t.points.insert(0, start);
                t.num_points = t.points.len() as i32;
            }
        }
        let (plan_id, timeout) = self.send_trajectory(&mut t)?;
        let mut contact = ContactWatch::new(&t);
        let ended = self.wait_status(timeout, what, |s| {
            fault_in(s, plan_id, what)?;
            if s.plan_id != plan_id {
                return Ok(false);
            }
            Ok(s.state == arm_status_t::STATE_DONE || (guard != Guard::Off && contact.blocked(s)))
        })?;
        if ended.state != arm_status_t::STATE_DONE {
            let (stopped, short_by) = self.stop_on_contact(t, &ended, contact.worst, what)?;
            if guard == Guard::FailOnContact {
                return Err(StepFailure {
                    retryable: true,
                    met_on_the_way: true,
                    ..fail(
                        pick_result_t::OUTCOME_PLANNING_FAILED,
                        format!(
                            "{what}: the arm met something its plan did not know of (the \
                             object itself, most likely) {short_by} short of the end; it \
                             stopped there"
                        ),
                    )
                });
            }
            return Ok(stopped);
        }
        if guard != Guard::Off {
            tracing::debug!(
                "executive: {what}: free, at most {:.3} rad behind the command",
                contact.worst
            );
        }
        let goal = t
            .points
            .last()
            .map(|p| p.positions.clone())
            .unwrap_or_default();
        self.settle(plan_id, &goal, what)
    }

    /// Publishes `t` under the next plan id; returns the id and how long to
    /// wait for the arm to finish it.
    fn send_trajectory(
        &mut self,
        t: &mut joint_trajectory_t,
    ) -> Result<(i64, Duration), StepFailure> {
        let plan_id = self.next_plan_id;
        self.next_plan_id += 1;
        t.plan_id = plan_id;
        t.utime = now_utime();
        self.lcm
            .publish(&self.robot.config().channels.joint_trajectory, t)
            .map_err(|e| fail(pick_result_t::OUTCOME_FAULT, e.to_string()))?;
        let duration = t.points.last().map_or(0.0, |p| p.time_from_start);
        let timeout =
            self.cfg.status_timeout + self.cfg.motion_slack + Duration::from_secs_f64(duration);
        Ok((plan_id, timeout))
    }

    /// A guarded move met something: the arm is held where it is, before
    /// the driver's following-error limit faults it. Returns the status
    /// once it is held and how far short of the move's end the hand is.
    fn stop_on_contact(
        &mut self,
        mut t: joint_trajectory_t,
        at: &arm_status_t,
        lag: f64,
        what: &str,
    ) -> Result<(arm_status_t, String), StepFailure> {
        // How far short of the move's end the hand stopped: fingers on top
        // of the object stop it centimetres above the planned grasp.
        let short_by = t.points.last().and_then(|end| {
            let goal = self.robot.tool_pose(&end.positions).ok()?;
            let here = self.robot.tool_pose(&at.positions).ok()?;
            Some((goal.translation.vector - here.translation.vector).norm())
        });
        let short_by = short_by.map_or_else(
            || "an unknown distance".to_string(),
            |d| format!("{:.1} cm", d * 100.0),
        );
        tracing::info!(
            "executive: {what}: contact, a joint is {lag:.3} rad behind its command; stopping \
             there, {short_by} short of the end"
        );
        // Pressed against a limit, a joint may read a hair beyond it, and a
        // driver refuses a point outside the limits.
        let positions: Vec<f64> = at
            .positions
            .iter()
            .zip(&self.robot.config().joints)
            .map(|(q, j)| q.clamp(j.lower, j.upper))
            .collect();
        let hold = |time_from_start: f64| lcmtypes::stair::trajectory_point_t {
            time_from_start,
            num_joints: positions.len() as i32,
            positions: positions.clone(),
            velocities: vec![0.0; positions.len()],
        };
        t.points = vec![hold(0.0), hold(HOLD_DURATION_S)];
        t.num_points = 2;
        let (plan_id, timeout) = self.send_trajectory(&mut t)?;
        let held = self.wait_status(timeout, what, |s| {
            fault_in(s, plan_id, what)?;
            Ok(s.plan_id == plan_id && s.state == arm_status_t::STATE_DONE)
        })?;
        Ok((held, short_by))
    }

    /// Waits after a trajectory's time is up until the arm has caught up
    /// with its last point: under position control the joints lag behind a
    /// moving command, and the next plan (or image) should start from where
    /// the arm stops, not from where it was on the way. Gives up after
    /// [`SETTLE_TIME_S`] of robot time: a blocked arm (fingers on the
    /// object) never gets there, and the next step copes with that.
    fn settle(
        &mut self,
        plan_id: i64,
        goal: &[f64],
        what: &str,
    ) -> Result<arm_status_t, StepFailure> {
        let mut since: Option<i64> = None;
        let timeout = self.cfg.status_timeout + Duration::from_secs_f64(SETTLE_TIME_S);
        self.wait_status(timeout, what, |s| {
            fault_in(s, plan_id, what)?;
            let t0 = *since.get_or_insert(s.utime);
            let off = s
                .positions
                .iter()
                .zip(goal)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            Ok(off < SETTLE_TOLERANCE_RAD || (s.utime - t0) as f64 * 1e-6 >= SETTLE_TIME_S)
        })
    }

    /// A joint-space move from where the arm is to `goal`.
    fn move_to(&mut self, goal: &[f64], what: &str) -> Result<arm_status_t, StepFailure> {
        let start = self
            .refresh_status(self.cfg.status_timeout)?
            .positions
            .clone();
        // From a limit the arm reads a hair past (see `publish_trajectory`).
        let start = self
            .robot
            .clamp_to_limits(&start, kinematics::LIMIT_READING_SLACK)
            .unwrap_or(start);
        let traj = planner::Trajectory::from_path(&self.robot, &[start, goal.to_vec()], 0.05, 0.5)
            .map_err(|e| {
                fail(
                    pick_result_t::OUTCOME_PLANNING_FAILED,
                    format!("{what}: {e}"),
                )
            })?;
        let msg = traj.to_lcm(self.robot.name(), 0, 0);
        self.publish_trajectory(msg, what, PlanStart::LeadIn, Guard::Off)
    }

    /// Home by the straight joint-space way, if that keeps the arm and hand
    /// clear of the scene's known obstacles (the table, and the scene given
    /// for the grasp choice); else the arm stays where it is and the error
    /// says what is in the way. A held object is not modelled.
    fn go_home(&mut self, what: &str) -> Result<arm_status_t, StepFailure> {
        let status = self.refresh_status(self.cfg.status_timeout)?.clone();
        let home = self.robot.config().driver.home.clone();
        if let Some((t, contact)) = blocked_way(
            &self.robot,
            &self.put_away_world,
            &status.positions,
            &home,
            status.gripper_opening,
        ) {
            return Err(fail(
                pick_result_t::OUTCOME_PLANNING_FAILED,
                format!(
                    "{what}: not moving, the straight way home touches {contact} {:.0} % of the way",
                    100.0 * t
                ),
            ));
        }
        self.move_to(&home, what)
    }

    /// The force every gripper command carries, newtons.
    fn grip_force(&self) -> f64 {
        self.cfg
            .grip_force
            .unwrap_or(self.robot.config().gripper.max_force)
    }

    fn gripper(&mut self, opening: f64, what: &str) -> Result<arm_status_t, StepFailure> {
        let cmd = gripper_command_t {
            utime: now_utime(),
            robot: self.robot.name().to_string(),
            opening,
            max_force: self.grip_force(),
        };
        self.lcm
            .publish(&self.robot.config().channels.gripper_command, &cmd)
            .map_err(|e| fail(pick_result_t::OUTCOME_FAULT, e.to_string()))?;
        // The fingers have settled when the opening stops changing for a
        // while of robot time (at the target, or stopped on the object).
        let mut last: Option<(i64, f64)> = None;
        let settle_us = 300_000;
        let timeout = self.cfg.status_timeout + self.cfg.motion_slack;
        self.wait_status(timeout, what, |s| match last {
            Some((t0, o0)) if (s.gripper_opening - o0).abs() < 5e-4 => {
                Ok(s.utime - t0 >= settle_us)
            }
            _ => {
                last = Some((s.utime, s.gripper_opening));
                Ok(false)
            }
        })
    }

    /// Waits `seconds` of robot time (status clock).
    fn wait_robot_time(&mut self, seconds: f64, what: &str) -> Result<arm_status_t, StepFailure> {
        let t0 = self.refresh_status(self.cfg.status_timeout)?.utime;
        let until = t0 + (seconds * 1e6) as i64;
        let timeout =
            self.cfg.status_timeout + self.cfg.motion_slack + Duration::from_secs_f64(seconds);
        self.wait_status(timeout, what, |s| Ok(s.utime >= until))
    }

    /// The first image from the camera taken at or after robot time `after`.
    fn image_after(&mut self, after: i64) -> Result<image_t, StepFailure> {
        let deadline = Instant::now() + self.cfg.image_timeout;
        let mut found: Option<image_t> = None;
        loop {
            while let Some(item) = self.images.try_recv() {
                match item {
                    Ok(img)
                        if found.is_none()
                            && img.message.utime >= after
                            && img.message.camera == self.camera =>
                    {
                        found = Some(img.message)
                    }
                    Ok(_) => {}
                    Err(e) => malformed("image_t", &e),
                }
            }
            self.take_statuses();
            if let Some(img) = found.take() {
                // In lockstep, go on only at the first status stamped after
                // the frame (the simulator publishes it after the frame), so
                // that the next step starts from the same status whatever
                // the order the two arrived in.
                let closed = self.clock_channel.is_none()
                    || self
                        .last_status
                        .as_ref()
                        .is_some_and(|s| s.utime > img.utime);
                if closed {
                    return Ok(img);
                }
                found = Some(img);
            }
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            self.release_clock();
            if let Err(e) = self
                .lcm
                .handle_timeout((deadline - now).min(Duration::from_millis(50)))
            {
                return Err(fail(pick_result_t::OUTCOME_FAULT, e.to_string()));
            }
        }
        Err(timed_out(format!(
            "no image from camera {} after the arm arrived within {:.0} s: is the camera driver (or the simulator) publishing?",
            self.camera,
            self.cfg.image_timeout.as_secs_f64()
        )))
    }

    fn collect_views(&mut self) -> Result<Vec<(String, i64)>, StepFailure> {
        let mut views = Vec::new();
        if self.viewpoints.is_empty() {
            let now = self.refresh_status(self.cfg.status_timeout)?.utime;
            let img = self.image_after(now)?;
            views.push((img.camera, img.utime));
            return Ok(views);
        }
        for (k, q) in self.viewpoints.clone().iter().enumerate() {
            let arrived = self.move_to(q, &format!("moving to viewpoint {k}"))?;
            let img = self.image_after(arrived.utime)?;
            views.push((img.camera, img.utime));
        }
        Ok(views)
    }

    fn locate(
        &mut self,
        request_id: i64,
        views: &[(String, i64)],
    ) -> Result<Vec<grasp_hypothesis_t>, StepFailure> {
        let req = locate_request_t {
            utime: now_utime(),
            request_id,
            robot: self.robot.name().to_string(),
            num_images: views.len() as i32,
            cameras: views.iter().map(|v| v.0.clone()).collect(),
            image_utimes: views.iter().map(|v| v.1).collect(),
            max_hypotheses: self.cfg.max_hypotheses,
        };
        self.lcm
            .publish(&self.cfg.channels.locate_request, &req)
            .map_err(|e| fail(pick_result_t::OUTCOME_FAULT, e.to_string()))?;
        let deadline = Instant::now() + self.cfg.locate_timeout;
        while Instant::now() < deadline {
            match self
                .hypotheses
                .recv_timeout(self.lcm, deadline - Instant::now())
            {
                Ok(Some(Ok(h))) if h.message.request_id == request_id => {
                    return Ok(h.message.hypotheses)
                }
                Ok(Some(Err(e))) => malformed("grasp_hypotheses_t", &e),
                Ok(_) => {}
                Err(e) => return Err(fail(pick_result_t::OUTCOME_FAULT, e.to_string())),
            }
        }
        Err(timed_out(format!(
            "no grasp_hypotheses_t for request {request_id} on {} within {:.0} s: are the detector and the locator running?",
            self.cfg.channels.hypotheses,
            self.cfg.locate_timeout.as_secs_f64()
        )))
    }

    fn plan(
        &mut self,
        request_id: i64,
        start: &arm_status_t,
        hypotheses: &[grasp_hypothesis_t],
    ) -> Result<plan_result_t, StepFailure> {
        let req = plan_request_t {
            utime: now_utime(),
            request_id,
            robot: self.robot.name().to_string(),
            num_joints: start.num_joints,
            joint_names: start.joint_names.clone(),
            start_positions: start.positions.clone(),
            num_hypotheses: hypotheses.len() as i32,
            hypotheses: hypotheses.to_vec(),
            time_limit: self.cfg.plan_time_limit,
        };
        self.lcm
            .publish(&self.cfg.channels.plan_request, &req)
            .map_err(|e| fail(pick_result_t::OUTCOME_FAULT, e.to_string()))?;
        let deadline = Instant::now() + self.cfg.plan_timeout;
        while Instant::now() < deadline {
            match self.plans.recv_timeout(self.lcm, deadline - Instant::now()) {
                Ok(Some(Ok(p))) if p.message.request_id == request_id => return Ok(p.message),
                Ok(Some(Err(e))) => malformed("plan_result_t", &e),
                Ok(_) => {}
                Err(e) => return Err(fail(pick_result_t::OUTCOME_FAULT, e.to_string())),
            }
        }
        Err(timed_out(format!(
            "no plan_result_t for request {request_id} on {} within {:.0} s: is the planner running?",
            self.cfg.channels.plan_result,
            self.cfg.plan_timeout.as_secs_f64()
        )))
    }

    /// Grasp, lift and hold with a planned result; Ok(opening held) or why not.
    /// With `short_lift_after_landing`, a hand that came down on the object
    /// and closed on nothing rises only [`LANDED_RISE_M`] before the next
    /// grasp of the same object.
    fn execute(
        &mut self,
        plan: &plan_result_t,
        short_lift_after_landing: bool,
    ) -> Result<f64, StepFailure> {
        self.gripper(plan.opening, "opening the hand")?;
        // Guarded too: the object is not in the planner's world, and a hand
        // swept into it faults the arm; stopped, the next hypothesis can try.
        self.publish_trajectory(
            plan.transit.clone(),
            "moving to the pre-grasp pose",
            PlanStart::LeadIn,
            Guard::FailOnContact,
        )?;
        let reached = self.publish_trajectory(
            plan.approach.clone(),
            "approaching the grasp",
            PlanStart::LeadIn,
            Guard::StopOnContact,
        )?;
        let landing = self.landing(plan, &reached);
        let closed = self.gripper(0.0, "closing the hand")?;
        // Something between the fingers keeps them apart; an empty hand
        // closes fully (the paper's check from the gripper opening).
        let min = self.robot.config().gripper.min_opening;
        // The failure if the hand in status `s` holds nothing, else None.
        let empty = |s: &arm_status_t, what: &str| {
            (s.gripper_opening <= min + HOLDING_MARGIN).then(|| {
                fail(
                    pick_result_t::OUTCOME_SLIPPED,
                    format!(
                        "the object {what}: the hand closed to {:.1} mm",
                        s.gripper_opening * 1e3
                    ),
                )
            })
        };
        // The hand is where the approach stopped, on or against the object:
        // lift from there rather than first returning to the planned grasp.
        // An empty hand lifts too, to get clear before the next attempt.
        let now = self
            .refresh_status(self.cfg.status_timeout)?
            .positions
            .clone();
        let not_caught = empty(&closed, "was not caught");
        let mut lift = lift_from(&self.robot, &self.put_away_world, &now, &plan.lift)?;
        if short_lift_after_landing && landing.is_some() && not_caught.is_some() {
            lift = rising_at_most(&self.robot, &lift, LANDED_RISE_M);
        }
        self.publish_trajectory(lift, "lifting", PlanStart::Shifted, Guard::Off)?;
        if let Some(f) = not_caught {
            return Err(StepFailure { landing, ..f });
        }
        let held = self.wait_robot_time(self.cfg.hold_seconds, "holding")?;
        if let Some(f) = empty(&held, "slipped out while held") {
            return Err(f);
        }
        Ok(held.gripper_opening)
    }

    /// Where the hand came down, if the approach of `plan` stopped at
    /// `reached` at least [`LANDED_SHORT_M`] above its planned end.
    fn landing(&self, plan: &plan_result_t, reached: &arm_status_t) -> Option<Landing> {
        let end = plan.approach.points.last()?;
        let planned = self.robot.tool_pose(&end.positions).ok()?;
        let here = self.robot.tool_pose(&reached.positions).ok()?;
        let short_by = (planned.translation.vector - here.translation.vector).norm();
        if short_by < LANDED_SHORT_M {
            return None;
        }
        let closing = Vector3::from(self.robot.config().gripper.closing_axis);
        let approach = Unit::try_new(planned.rotation * Vector3::z(), 1e-9)?;
        let back = (here.translation.vector - planned.translation.vector).dot(&-approach);
        let pre_grasp = self
            .robot
            .tool_pose(&plan.approach.points.first()?.positions)
            .ok()?;
        let approach_length = (planned.translation.vector - pre_grasp.translation.vector).norm();
        Some(Landing {
            closing: Unit::try_new(planned.rotation * closing, 1e-9)?,
            opening: plan.opening,
            short_by,
            rise: Landing::rise_for(
                &approach,
                back,
                approach_length,
                self.robot.config().gripper.finger_length,
            ),
        })
    }

    /// Drops every message that arrived before this pick: images, status,
    /// hypotheses and plans from before the request describe another moment.
    /// A simulator restarted between picks (the demo's trials) even runs
    /// another clock, ahead of the wall clock, so its last images would
    /// pass for ones taken after the arm reached the next pick's viewpoint.
    fn forget_queued(&mut self) {
        let mut handled = 0;
        while handled < FORGET_MAX_MESSAGES
            && matches!(self.lcm.handle_timeout(Duration::ZERO), Ok(true))
        {
            handled += 1;
        }
        while self.images.try_recv().is_some() {}
        while self.status.try_recv().is_some() {}
        while self.hypotheses.try_recv().is_some() {}
        while self.plans.try_recv().is_some() {}
        self.last_status = None;
        // Lockstep: nothing is released until a status has been taken as
        // the last one. A lockstep simulator sends the status it waits on
        // again (every 0.5 s), so the pick starts from the status the
        // simulator stands at, and its first command takes effect there
        // whether that status came before the request or after it. Keeping
        // the utime of a dropped status would release it unseen, and a
        // trial's first move would start a status later or not, by timing.
        self.received_utime = None;
    }

    /// Serves one pick request; never fails, the result says what happened.
    pub fn serve(&mut self, request: &pick_request_t) -> pick_result_t {
        let started = Instant::now();
        let mut result = pick_result_t {
            utime: 0,
            request_id: request.request_id,
            outcome: pick_result_t::OUTCOME_SUCCEEDED,
            message: String::new(),
            grasp: empty_hypothesis(),
            duration: 0.0,
        };
        self.forget_queued();
        let outcome = self.pick(request, &mut result.grasp);
        match outcome {
            Ok(opening) => {
                result.message =
                    format!("holding the object, fingers {:.1} mm apart", opening * 1e3);
                if let Some(q) = self.put_away.clone() {
                    match self.put_away(&q) {
                        Ok(()) => result.message.push_str("; then put it away"),
                        Err(f) => {
                            tracing::warn!("executive: {}", f.message);
                            result.message.push_str(&format!("; {}", f.message));
                        }
                    }
                }
            }
            Err(f) => {
                result.outcome = f.outcome;
                result.message = f.message;
            }
        }
        // Back to rest, so that the next pick starts clean; but never after
        // a fault: a driver takes a valid trajectory as clearing its fault,
        // and on a real arm that is the operator's decision.
        let faulted = result.outcome == pick_result_t::OUTCOME_FAULT
            || self
                .refresh_status(self.cfg.status_timeout)
                .is_ok_and(|s| s.state == arm_status_t::STATE_FAULT);
        if faulted {
            tracing::warn!("executive: the arm is faulted; leaving it where it is");
        } else {
            if let Err(f) = self.go_home("returning home") {
                tracing::warn!("executive: {}", f.message);
            }
        }
        result.duration = started.elapsed().as_secs_f64();
        result.utime = now_utime();
        result
    }

    /// Sets the held object down at `q` and lets go, straight there or by
    /// way of home, whichever is clear of the obstacles; keeps holding it
    /// when neither is.
    fn put_away(&mut self, q: &[f64]) -> Result<(), StepFailure> {
        let status = self.refresh_status(self.cfg.status_timeout)?.clone();
        let home = self.robot.config().driver.home.clone();
        let route = put_away_route(
            &self.robot,
            &self.put_away_world,
            &status.positions,
            q,
            &home,
            status.gripper_opening,
        )
        .map_err(|why| {
            fail(
                pick_result_t::OUTCOME_FAULT,
                format!("not putting the object away, still holding it: {why}"),
            )
        })?;
        for waypoint in &route {
            self.move_to(waypoint, "putting the object away")?;
        }
        self.gripper(self.robot.config().gripper.max_opening, "letting go")?;
        Ok(())
    }

    /// The hypotheses in the order [`ExecutiveConfig::choice`] asks for.
    fn ordered(
        &self,
        hypotheses: Vec<grasp_hypothesis_t>,
    ) -> Result<Vec<grasp_hypothesis_t>, StepFailure> {
        let Some(world) = &self.obstacles else {
            return Ok(hypotheses);
        };
        let n = hypotheses.len();
        let ordered = most_accessible_first(&self.robot, world, hypotheses)
            .map_err(|e| fail(pick_result_t::OUTCOME_FAULT, format!("grasp choice: {e}")))?;
        if let Some((h, a)) = ordered.first() {
            tracing::info!(
                "executive: most accessible of {n} hypotheses (log-likelihood {:.2}): {:.3} m up, {:.3} m out, {:.3} m clear",
                h.log_likelihood,
                a.height,
                a.distance,
                a.clearance
            );
        }
        Ok(ordered.into_iter().map(|(h, _)| h).collect())
    }

    /// Before a retry: new views and hypotheses, since a failed attempt
    /// often pushes the object, so that the old ones point where it was.
    /// Of those, the ones not where an attempt already failed
    /// ([`not_tried`]); the old `remaining` ones if the second look finds
    /// none.
    fn look_again(
        &mut self,
        request_id: i64,
        remaining: Vec<grasp_hypothesis_t>,
        tried: &[[f64; 3]],
    ) -> Result<Vec<grasp_hypothesis_t>, StepFailure> {
        // Out of the fixed camera's view, and the way the first look began.
        self.go_home("returning home to look again")?;
        let views = self.collect_views()?;
        let fresh = not_tried(self.locate(request_id, &views)?, tried);
        if fresh.is_empty() {
            tracing::info!(
                "executive: looking again found no new grasp point; trying the next of the first \
                 look's"
            );
            return Ok(remaining);
        }
        tracing::info!(
            "executive: looking again: {} hypotheses away from the failed grasps, best at \
             ({:.3}, {:.3}, {:.3})",
            fresh.len(),
            fresh[0].position[0],
            fresh[0].position[1],
            fresh[0].position[2]
        );
        self.ordered(fresh)
    }

    /// Keeps `point` among the failed grasps until a pick succeeds (it is
    /// recorded when tried; a success forgets them all).
    fn remember_failure(&mut self, point: [f64; 3]) {
        self.failed_before.push(point);
        let over = self
            .failed_before
            .len()
            .saturating_sub(MAX_REMEMBERED_FAILURES);
        self.failed_before.drain(..over);
    }

    fn pick(
        &mut self,
        request: &pick_request_t,
        grasp: &mut grasp_hypothesis_t,
    ) -> Result<f64, StepFailure> {
        if request.robot != self.robot.name() {
            return Err(fail(
                pick_result_t::OUTCOME_FAULT,
                format!(
                    "request for robot {:?}, this executive drives {}",
                    request.robot,
                    self.robot.name()
                ),
            ));
        }
        let status = self.refresh_status(self.cfg.status_timeout)?.clone();
        if status.plan_id == 0 {
            // The driver has run no plan since it started: a new simulator
            // (the demo's next trial) or a restarted arm, so not the scene
            // those grasps failed in.
            self.failed_before.clear();
        }
        if status.state == arm_status_t::STATE_FAULT {
            return Err(fail(
                pick_result_t::OUTCOME_FAULT,
                format!("the arm is faulted: {}", status.fault_message),
            ));
        }
        let views = self.collect_views()?;
        let hypotheses = self.locate(request.request_id, &views)?;
        if hypotheses.is_empty() {
            return Err(fail(
                pick_result_t::OUTCOME_NO_GRASP_FOUND,
                format!("the locator found no grasp point in {} views", views.len()),
            ));
        }
        // A failed pick leaves the scene as it was, mostly, and the next
        // request would try the same grasps again (a rack's picks after a
        // miss, Sec. 6.3): those go last, unless nothing else is left.
        let mut remaining = prefer_untried(self.ordered(hypotheses)?, &self.failed_before);
        let mut last_failure: Option<StepFailure> = None;
        let mut tried: Vec<[f64; 3]> = self.failed_before.clone();
        // Grasps of the same object still to try before looking again, and
        // what they follow (meaningless while there are none).
        let mut followups: Vec<grasp_hypothesis_t> = Vec::new();
        let mut following = Followup::Landing;
        let mut retries_left = self.cfg.retries;
        for attempt in 0.. {
            let followup = (!followups.is_empty()).then_some(following);
            if attempt > 0 && followup.is_none() {
                if retries_left == 0 {
                    break;
                }
                retries_left -= 1;
                remaining = self.look_again(request.request_id, remaining, &tried)?;
            }
            let candidates = if followup.is_some() {
                followups.clone()
            } else {
                remaining.clone()
            };
            if candidates.is_empty() {
                break;
            }
            let start = if followup == Some(Followup::Landing) {
                // Lifted clear above the object: straight over from here.
                self.refresh_status(self.cfg.status_timeout)?.clone()
            } else if attempt == 0 && self.viewpoints.is_empty() {
                status.clone()
            } else if followup.is_none() && self.looks_from_view_pose {
                // Just looked (the first time, or again): from the view pose,
                // which is clear of the scene as home is.
                self.refresh_status(self.cfg.status_timeout)?.clone()
            } else {
                // Also from where the arm met the object: back the way it came.
                self.go_home("returning home before planning")?
            };
            // The grasp tried, reported even if it cannot be planned.
            let attempted = std::mem::replace(grasp, candidates[0].clone());
            let plan = self.plan(request.request_id, &start, &candidates)?;
            if plan.outcome != plan_result_t::OUTCOME_PLANNED {
                if let Some(f) = followup {
                    tracing::info!(
                        "executive: the {} cannot be planned ({}); going on",
                        f.grasps(),
                        plan.message
                    );
                    *grasp = attempted;
                    followups.clear();
                    continue;
                }
                if last_failure.is_some() {
                    tracing::info!("executive: no retry: {}", plan.message);
                    *grasp = attempted;
                }
                return Err(unplanned_outcome(&plan, last_failure));
            }
            *grasp = plan.grasp.clone();
            tried.push(plan.grasp.position);
            self.remember_failure(plan.grasp.position);
            // Rise only a little if a grasp of this object follows a landing.
            let short_lift = if followup == Some(Followup::Landing) {
                followups.len() > 1
            } else {
                self.cfg.recentre_tries > 0
            };
            match self.execute(&plan, short_lift) {
                Ok(o) => {
                    self.failed_before.clear();
                    return Ok(o);
                }
                Err(f) if f.retryable => {
                    let chosen = (plan.chosen.max(0) as usize).min(candidates.len() - 1);
                    let next = match followup {
                        Some(Followup::Landing) => {
                            followups.drain(..=chosen);
                            "; the next moved grasp".to_string()
                        }
                        Some(Followup::MetOnTheWay) if f.met_on_the_way => {
                            followups.drain(..=chosen);
                            "; the next approach".to_string()
                        }
                        Some(Followup::MetOnTheWay) | None => {
                            if followup.is_none() {
                                remaining.drain(..=chosen.min(remaining.len() - 1));
                            }
                            // The grasp as the planner chose it, or as asked.
                            let mut chosen_grasp = plan.grasp.clone();
                            if followup.is_none() {
                                chosen_grasp.orientation = [0.0; 4];
                            }
                            followups.clear();
                            let mut next = String::new();
                            if let Some(landing) = &f.landing {
                                followups = recentred_grasps(
                                    &chosen_grasp,
                                    landing,
                                    &remaining,
                                    self.cfg.recentre_tries,
                                );
                                following = Followup::Landing;
                                let higher = match landing.rise.norm() {
                                    r if r > 0.0 => format!(" {:.1} cm higher,", r * 100.0),
                                    _ => String::new(),
                                };
                                next = format!(
                                    "; it came down on the object {:.1} cm above the grasp: \
                                     grasping again{higher} with the fingers turned, then with \
                                     the centre {:.1} cm towards either finger",
                                    landing.short_by * 100.0,
                                    landing.opening * 25.0
                                );
                            } else if f.met_on_the_way && followup.is_none() {
                                followups = rerouted_grasps(&self.robot, &plan.grasp);
                                following = Followup::MetOnTheWay;
                                next = format!(
                                    "; trying the same point by {} other approaches",
                                    followups.len()
                                );
                            }
                            next
                        }
                    };
                    let next = if followups.is_empty() {
                        if retries_left > 0 {
                            "; looking again for the next hypothesis".to_string()
                        } else {
                            String::new()
                        }
                    } else {
                        next
                    };
                    tracing::info!("executive: attempt {attempt} failed ({}){next}", f.message);
                    last_failure = Some(f);
                    // Let go of whatever is half held before retrying.
                    self.gripper(self.robot.config().gripper.max_opening, "opening the hand")?;
                }
                Err(f) => return Err(f),
            }
        }
        Err(last_failure.unwrap_or_else(|| {
            fail(
                pick_result_t::OUTCOME_NO_GRASP_FOUND,
                "no hypothesis left to try",
            )
        }))
    }
}

/// How a pick ends when the planner finds no way to any hypothesis left:
/// as the last attempt failed if there was one (its retry found nothing
/// more to try, which the message adds), else unreachable or
/// planning_failed as the planner said.
fn unplanned_outcome(plan: &plan_result_t, last_failure: Option<StepFailure>) -> StepFailure {
    match last_failure {
        Some(last) => StepFailure {
            message: format!(
                "{}; then no other grasp point could be planned: {}",
                last.message, plan.message
            ),
            ..last
        },
        None if plan.outcome == plan_result_t::OUTCOME_UNREACHABLE => {
            fail(pick_result_t::OUTCOME_UNREACHABLE, plan.message.clone())
        }
        None => fail(pick_result_t::OUTCOME_PLANNING_FAILED, plan.message.clone()),
    }
}

/// How near a failed grasp point a new hypothesis must lie to count as the
/// same grasp, metres: within the locator's cell (1 cm) and its
/// non-maximum suppression, a second look at an unmoved object gives the
/// failed point back.
const SAME_GRASP_M: f64 = 0.015;

/// `hypotheses` with those within [`SAME_GRASP_M`] of a `failed` point
/// moved to the end, each part in its order.
fn prefer_untried(
    hypotheses: Vec<grasp_hypothesis_t>,
    failed: &[[f64; 3]],
) -> Vec<grasp_hypothesis_t> {
    let fresh = not_tried(hypotheses.clone(), failed);
    if fresh.len() == hypotheses.len() {
        return hypotheses;
    }
    tracing::info!(
        "executive: {} of {} hypotheses are grasps that failed in earlier picks; they go last",
        hypotheses.len() - fresh.len(),
        hypotheses.len()
    );
    let fresh_points: Vec<[f64; 3]> = fresh.iter().map(|h| h.position).collect();
    let again = hypotheses
        .into_iter()
        .filter(|h| !fresh_points.contains(&h.position));
    fresh.into_iter().chain(again).collect()
}

/// `hypotheses` without those within [`SAME_GRASP_M`] of a `tried` point,
/// in their order.
fn not_tried(hypotheses: Vec<grasp_hypothesis_t>, tried: &[[f64; 3]]) -> Vec<grasp_hypothesis_t> {
    hypotheses
        .into_iter()
        .filter(|h| {
            let at = Point3::from(h.position);
            tried
                .iter()
                .all(|t| nalgebra::distance(&at, &Point3::from(*t)) > SAME_GRASP_M)
        })
        .collect()
}

/// The joint configuration that holds the grasp centre at `p` with the
/// hand pointing down, or tilted out towards level where a 5-dof arm
/// cannot point straight down there.
fn put_away_configuration(robot: &Robot, p: &Point3<f64>) -> Result<Vec<f64>, ExecutiveError> {
    if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
        return Err(ExecutiveError::Config(format!(
            "put-away point {:?}: expected finite metres",
            [p.x, p.y, p.z]
        )));
    }
    let home = robot.config().driver.home.clone();
    let out = Vector3::new(p.x, p.y, 0.0)
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
    let mut last = None;
    for tilt_deg in [0.0f64, 20.0, 40.0, 60.0] {
        let t = tilt_deg.to_radians();
        let target = GraspTarget {
            position: *p,
            approach: Unit::new_normalize(-Vector3::z() * t.cos() + out * t.sin()),
            closing: None,
        };
        match robot.ik(&target, &home, &IkOptions::default()) {
            Ok(sol) => return Ok(sol.q),
            Err(e) => last = Some(e),
        }
    }
    Err(ExecutiveError::Config(format!(
        "put-away point {:?} is out of the arm's reach: {}",
        [p.x, p.y, p.z],
        last.map_or_else(String::new, |e| e.to_string())
    )))
}

/// The arm's fault while it executes `plan_id`, as the failure of `what`.
fn fault_in(s: &arm_status_t, plan_id: i64, what: &str) -> Result<(), StepFailure> {
    if s.plan_id == plan_id && s.state == arm_status_t::STATE_FAULT {
        return Err(fail(
            pick_result_t::OUTCOME_FAULT,
            format!("{what}: the arm faulted: {}", s.fault_message),
        ));
    }
    Ok(())
}

/// How a trajectory begins when the arm is not where its plan starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum PlanStart {
    /// A short first segment from where the arm is to the plan's start.
    LeadIn,
    /// The whole plan moved by the difference, so the motion happens
    /// relative to where the arm is (a lift from wherever the hand closed),
    /// when that keeps it within the joint limits; else as `LeadIn`.
    Shifted,
}

/// Whether a motion stops when the arm meets something.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Guard {
    /// Run to the end (a fault if blocked for long: the driver's limit).
    Off,
    /// Stop where a joint falls behind its command by more than
    /// [`contact_lag_limit`] for [`CONTACT_TIME_S`]: the approach, where the
    /// hand meeting the object early is expected, not an error.
    StopOnContact,
    /// Stop in the same way, and fail the move: the transit, which should
    /// meet nothing.
    FailOnContact,
}

/// Lag behind the command that means the arm is blocked, radians, for a
/// joint commanded to stand still: above what a free approach lags (in 20
/// simulated demo picks mostly under 0.02 rad, at most 0.067), well below
/// the drivers' following-error fault (0.25 rad).
const CONTACT_LAG_RAD: f64 = 0.08;
/// Extra lag allowed per rad/s of commanded joint speed, seconds. Under
/// position control a joint trails a moving command by about its speed
/// times 0.08 s (STAIR 1's wrist rotation, the laggiest joint, in the
/// simulator: 0.019 rad at 0.22 rad/s, 0.073 at 0.9), so a fast free
/// transit lags more than a slow approach: 0.084-0.099 rad in 20 demo
/// picks, which a fixed 0.08 rad took for contact in 17 of them.
const CONTACT_LAG_PER_SPEED_S: f64 = 0.12;
/// The limit never goes above this, radians: below the following-error
/// fault, so that a blocked fast move is stopped before the driver faults.
const CONTACT_LAG_MAX_RAD: f64 = 0.2;
/// How long a joint's commanded speed still counts after it drops,
/// seconds: the lag built up while moving fast takes this long to go.
const CONTACT_SPEED_MEMORY_S: f64 = 0.2;

/// The lag that means a joint commanded at `speed` rad/s (the larger of
/// now and [`CONTACT_SPEED_MEMORY_S`] ago) is blocked, radians.
fn contact_lag_limit(speed: f64) -> f64 {
    (CONTACT_LAG_RAD + CONTACT_LAG_PER_SPEED_S * speed.abs()).min(CONTACT_LAG_MAX_RAD)
}
/// Robot time the lag must last, seconds (two or three status messages).
const CONTACT_TIME_S: f64 = 0.04;
/// Length of the trajectory that holds the arm where contact stopped it.
const HOLD_DURATION_S: f64 = 0.2;

/// Where a trajectory commands the arm to be at each status message, and
/// whether the arm has fallen behind it for [`CONTACT_TIME_S`].
struct ContactWatch {
    times: Vec<f64>,
    positions: Vec<Vec<f64>>,
    velocities: Vec<Vec<f64>>,
    started: Option<i64>,
    lagging_since: Option<i64>,
    /// The largest lag seen, radians.
    worst: f64,
}

impl ContactWatch {
    fn new(t: &joint_trajectory_t) -> Self {
        Self {
            times: t.points.iter().map(|p| p.time_from_start).collect(),
            positions: t.points.iter().map(|p| p.positions.clone()).collect(),
            velocities: t.points.iter().map(|p| p.velocities.clone()).collect(),
            started: None,
            lagging_since: None,
            worst: 0.0,
        }
    }

    /// Takes a status of this trajectory; true once the arm is blocked.
    fn blocked(&mut self, s: &arm_status_t) -> bool {
        if s.state != arm_status_t::STATE_MOVING {
            return false;
        }
        // The first status of the motion marks its start (within one status
        // period, which at approach speeds is far below the threshold).
        let t0 = *self.started.get_or_insert(s.utime);
        let at = (s.utime - t0) as f64 * 1e-6;
        let sample = |t: f64| {
            kinematics::motion::hermite_sample(&self.times, &self.positions, &self.velocities, t)
        };
        let (commanded, speed_now) = sample(at);
        let (_, speed_before) = sample((at - CONTACT_SPEED_MEMORY_S).max(0.0));
        let mut over = false;
        for (j, (q, c)) in s.positions.iter().zip(&commanded).enumerate() {
            let lag = (q - c).abs();
            self.worst = self.worst.max(lag);
            let speed = speed_now
                .get(j)
                .map_or(0.0, |v| v.abs())
                .max(speed_before.get(j).map_or(0.0, |v| v.abs()));
            over |= lag > contact_lag_limit(speed);
        }
        if !over {
            self.lagging_since = None;
            return false;
        }
        let since = *self.lagging_since.get_or_insert(s.utime);
        (s.utime - since) as f64 * 1e-6 >= CONTACT_TIME_S
    }
}

/// Messages handled at most when forgetting what is queued (at 50 Hz
/// status and a few cameras, far more than pile up between picks).
const FORGET_MAX_MESSAGES: usize = 10_000;

/// Gripper opening beyond the fully closed one that means something is
/// between the fingers, metres.
const HOLDING_MARGIN: f64 = 2e-3;

/// Joint tolerance within which the arm counts as arrived.
const SETTLE_TOLERANCE_RAD: f64 = 0.01;
/// Robot time the arm gets to arrive after a trajectory's end.
const SETTLE_TIME_S: f64 = 1.0;

/// `t`'s points moved by `now - t.points[0]`, or `None` if one of them
/// would leave the joint limits.
fn shifted_to(
    t: &joint_trajectory_t,
    now: &[f64],
    robot: &Robot,
) -> Option<Vec<lcmtypes::stair::trajectory_point_t>> {
    let first = t.points.first()?.positions.clone();
    t.points
        .iter()
        .map(|p| {
            let mut p = p.clone();
            for ((x, a), b) in p.positions.iter_mut().zip(&first).zip(now) {
                *x += b - a;
            }
            robot.check_limits(&p.positions).ok().map(|()| p)
        })
        .collect()
}

/// The lift for an arm at `now`: the planned one moved to start there, as
/// long as that keeps it within the joint limits; else (a guarded approach
/// stopped far from the planned grasp, near a limit) one solved afresh
/// straight up from where the hand is, by as much as the planned one rises,
/// checked against `world`'s obstacles.
fn lift_from(
    robot: &Robot,
    world: &planner::CollisionWorld,
    now: &[f64],
    planned: &joint_trajectory_t,
) -> Result<joint_trajectory_t, StepFailure> {
    let (Some(first), Some(last)) = (planned.points.first(), planned.points.last()) else {
        return Err(fail(
            pick_result_t::OUTCOME_FAULT,
            "lifting: the plan's lift has no points",
        ));
    };
    if first.positions.len() != now.len() || shifted_to(planned, now, robot).is_some() {
        // publish_trajectory shifts it (or names the mismatch).
        return Ok(planned.clone());
    }
    let height = |q: &[f64]| robot.tool_pose(q).map(|p| p.translation.z);
    let rise = match (height(&first.positions), height(&last.positions)) {
        (Ok(a), Ok(b)) => b - a,
        (Err(e), _) | (_, Err(e)) => {
            return Err(fail(pick_result_t::OUTCOME_FAULT, format!("lifting: {e}")));
        }
    };
    let options = planner::PlannerOptions {
        lift_height: rise,
        ..Default::default()
    };
    let replanned = planner::lift_path(robot, world, now, &options)
        .map_err(|reason| format!("lifting from where the approach stopped: {reason}"))
        .and_then(|path| {
            planner::lift_trajectory(robot, &path, &options).map_err(|e| e.to_string())
        })
        .map_err(|why| fail(pick_result_t::OUTCOME_PLANNING_FAILED, why))?;
    tracing::info!(
        "executive: lifting: the planned lift moved to the arm leaves the joint limits; \
         lifting {rise:.2} m straight up from where the hand is"
    );
    Ok(replanned.to_lcm(&planned.robot, planned.plan_id, planned.utime))
}

/// How far an empty hand that came down on the object rises before the
/// next grasp of it, metres: clear of the object it stood on, without the
/// whole lift and its way back down.
pub const LANDED_RISE_M: f64 = 0.1;

/// The first points of lift `t` up to the first whose hand is `rise`
/// above the first's (all of them if none is).
fn rising_at_most(robot: &Robot, t: &joint_trajectory_t, rise: f64) -> joint_trajectory_t {
    let z = |p: &lcmtypes::stair::trajectory_point_t| {
        robot.tool_pose(&p.positions).map(|x| x.translation.z).ok()
    };
    let Some(z0) = t.points.first().and_then(z) else {
        return t.clone();
    };
    let keep = t
        .points
        .iter()
        .position(|p| z(p).is_some_and(|h| h - z0 >= rise))
        .map_or(t.points.len(), |i| i + 1);
    let mut short = t.clone();
    short.points.truncate(keep);
    short.num_points = short.points.len() as i32;
    short
}

/// Largest joint step between the configurations checked along a move.
const ROUTE_CHECK_STEP_RAD: f64 = 0.02;

/// The first contact along the joint-space line from `a` to `b` (as
/// `move_to` drives it), checked every [`ROUTE_CHECK_STEP_RAD`], with the
/// fraction of the way it is at.
fn first_contact(
    robot: &Robot,
    world: &planner::CollisionWorld,
    a: &[f64],
    b: &[f64],
    opening: f64,
) -> Option<(f64, String)> {
    way_steps(a, b).find_map(|(t, q)| match world.check(robot, &q, opening) {
        Ok(None) => None,
        Ok(Some(contact)) => Some((t, contact.to_string())),
        Err(e) => Some((t, e.to_string())),
    })
}

/// The straight joint-space way from `a` to `b` in steps of at most
/// [`ROUTE_CHECK_STEP_RAD`] on any joint: (fraction of the way, joints).
fn way_steps<'a>(a: &'a [f64], b: &'a [f64]) -> impl Iterator<Item = (f64, Vec<f64>)> + 'a {
    let widest = a
        .iter()
        .zip(b)
        .map(|(x, y)| (y - x).abs())
        .fold(0.0, f64::max);
    let steps = (widest / ROUTE_CHECK_STEP_RAD).ceil().max(1.0) as usize;
    (0..=steps).map(move |k| {
        let t = k as f64 / steps as f64;
        (t, a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect())
    })
}

/// Where the straight joint-space way from `a` to `b` first runs into
/// something, as [`first_contact`], except that a contact the arm starts in
/// (fingers resting on the table after a guarded stop) is not one: moving
/// off it is the point. Only contacts after the first free step count.
fn blocked_way(
    robot: &Robot,
    world: &planner::CollisionWorld,
    a: &[f64],
    b: &[f64],
    opening: f64,
) -> Option<(f64, String)> {
    let free = way_steps(a, b).find(|(_, q)| world.is_free(robot, q, opening));
    let Some((t_free, mid)) = free else {
        // Never free: the whole way touches what the arm starts against.
        return first_contact(robot, world, a, b, opening);
    };
    first_contact(robot, world, &mid, b, opening)
        .map(|(t, what)| (t_free + t * (1.0 - t_free), what))
}

/// Waypoints from `from` to the put-away configuration `to` that keep the
/// arm and hand (open by `opening`) clear of `world`: straight there, or by
/// way of `via` (home). The held object itself is not modelled. The error
/// says what each way touches.
pub fn put_away_route(
    robot: &Robot,
    world: &planner::CollisionWorld,
    from: &[f64],
    to: &[f64],
    via: &[f64],
    opening: f64,
) -> Result<Vec<Vec<f64>>, String> {
    let direct = match first_contact(robot, world, from, to, opening) {
        None => return Ok(vec![to.to_vec()]),
        Some((t, what)) => format!("straight there, {what} {:.0} % of the way", 100.0 * t),
    };
    let legs = [(from, via, "home"), (via, to, "from home")];
    match legs
        .iter()
        .find_map(|(a, b, name)| first_contact(robot, world, a, b, opening).map(|c| (name, c)))
    {
        None => Ok(vec![via.to_vec(), to.to_vec()]),
        Some((name, (t, what))) => Err(format!(
            "{direct}; by way of home, {what} {:.0} % of the way {name}",
            100.0 * t
        )),
    }
}

/// `hypotheses` most accessible first (Sec. 6.3, `planner::accessibility`
/// with its default weights) against `world`'s obstacles, each with its
/// terms; ties keep the locator's order.
pub fn most_accessible_first(
    robot: &Robot,
    world: &planner::CollisionWorld,
    hypotheses: Vec<grasp_hypothesis_t>,
) -> Result<Vec<(grasp_hypothesis_t, planner::Accessibility)>, planner::PlanError> {
    let weights = planner::AccessibilityWeights::default();
    let mut scored = hypotheses
        .into_iter()
        .map(|h| {
            let p = Point3::new(h.position[0], h.position[1], h.position[2]);
            planner::accessibility(robot, world, &p, &weights).map(|a| (h, a))
        })
        .collect::<Result<Vec<_>, _>>()?;
    scored.sort_by(|a, b| b.1.score.total_cmp(&a.1.score));
    Ok(scored)
}

/// Serves pick requests until `stop` is set.
pub fn run_executive(
    lcm: &Lcm,
    cfg: ExecutiveConfig,
    stop: &AtomicBool,
) -> Result<ExecutiveStats, ExecutiveError> {
    let requests: Subscription<pick_request_t> =
        lcm.subscribe(&regex_quote(&cfg.channels.pick_request), 16)?;
    let result_channel = cfg.channels.pick_result.clone();
    let mut exec = Executive::new(lcm, cfg)?;
    let mut stats = ExecutiveStats::default();
    tracing::info!("executive: serving pick requests for {}", exec.robot.name());
    while !stop.load(Ordering::Relaxed) {
        let Some(item) = requests.recv_timeout(lcm, Duration::from_millis(100))? else {
            continue;
        };
        let request = match item {
            Ok(r) => r.message,
            Err(e) => {
                malformed("pick_request_t", &e);
                continue;
            }
        };
        stats.requests += 1;
        tracing::info!(
            "executive: pick request {} for {}",
            request.request_id,
            request.robot
        );
        let result = exec.serve(&request);
        if result.outcome == pick_result_t::OUTCOME_SUCCEEDED {
            stats.succeeded += 1;
        } else {
            stats.failed += 1;
        }
        tracing::info!(
            "executive: request {} outcome {}: {}",
            result.request_id,
            result.outcome,
            result.message
        );
        lcm.publish(&result_channel, &result)?;
    }
    Ok(stats)
}

/// A message that does not decode may come from any program on the bus:
/// it is logged and the wait goes on.
fn malformed(what: &str, e: &dyn std::fmt::Display) {
    tracing::warn!("executive: ignoring a malformed {what}: {e}");
}

fn empty_hypothesis() -> grasp_hypothesis_t {
    grasp_hypothesis_t {
        position: [f64::NAN; 3],
        log_likelihood: f64::NAN,
        orientation: [0.0; 4],
        wrist_angle: 0.0,
        num_views: 0,
    }
}

/// `channel` as an LCM subscription regex that matches only itself (LCM
/// subscriptions take GLib regexes; channel names are literal).
pub fn regex_quote(channel: &str) -> String {
    let mut out = String::with_capacity(channel.len());
    for c in channel.chars() {
        if !(c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

/// How often a lockstep release is repeated while the simulator has not
/// answered it (a lost datagram must not stall the pick).
const CLOCK_RELEASE_REPEAT: Duration = Duration::from_millis(250);

fn now_utime() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as i64)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs a move of `deltas[j]` rad on joint j in `duration` s (0.3 in 2 s
    /// is approach-like) on a simulated STAIR 1 with `seized` joint frozen,
    /// feeding each 20 ms status to a [`ContactWatch`]; returns the robot
    /// time at which the watch saw the arm blocked (if it did), the arm's
    /// state then, and the largest lag seen.
    fn watch_a_move(
        seized: Option<usize>,
        deltas: &[f64],
        duration: f64,
    ) -> (Option<f64>, i8, f64) {
        let robot = Robot::load("stair1").unwrap();
        let mut arm = sim::Sim::new(
            robot.clone(),
            sim::SimOptions::new(
                sim::SceneKind::Table,
                sim::ObjectSpec::Class(objects::ObjectClass::Eraser),
                3,
            ),
        )
        .unwrap();
        let from = arm.joint_positions();
        let to: Vec<f64> = from.iter().zip(deltas).map(|(q, d)| q - d).collect();
        let t = sim::trajectory::straight_line(&robot, 7, 0, &from, &to, duration, 41);
        if let Some(j) = seized {
            arm.freeze_joint(j).unwrap();
        }
        arm.command_trajectory(&t).unwrap();
        let mut watch = ContactWatch::new(&t);
        let start = arm.time();
        while arm.time() - start < duration + 0.5 {
            arm.run_for(0.02);
            let s = arm.status();
            if watch.blocked(&s) {
                return (Some(arm.time() - start), s.state, watch.worst);
            }
        }
        (None, arm.state(), watch.worst)
    }

    #[test]
    fn a_free_approach_runs_to_its_end_and_a_blocked_one_stops_before_the_fault() {
        let (stopped, state, worst) = watch_a_move(None, &[0.3; 5], 2.0);
        eprintln!("free: largest lag {worst:.4} rad");
        assert_eq!(stopped, None, "a free move is never taken for contact");
        assert_eq!(state, arm_status_t::STATE_DONE);
        assert!(
            worst < CONTACT_LAG_RAD / 2.0,
            "a free move lags {worst:.3} rad, too close to the contact threshold"
        );
        // The shoulder seized, as if the hand had met the object: the watch
        // says so while the arm is still moving, before the simulated
        // driver's following-error fault would stop it.
        let (stopped, state, worst) = watch_a_move(Some(1), &[0.3; 5], 2.0);
        let at = stopped.expect("a blocked arm is noticed");
        eprintln!("seized shoulder: stopped at {at:.2} s, lag {worst:.3} rad");
        assert_eq!(state, arm_status_t::STATE_MOVING, "noticed at {at:.2} s");
        assert!(
            worst > CONTACT_LAG_RAD && worst < sim::sim::FOLLOWING_ERROR,
            "{worst}"
        );
    }

    #[test]
    fn a_fast_free_transit_is_not_taken_for_contact_and_a_blocked_one_stops_before_the_fault() {
        // Transit speeds: up to 1.1 rad/s on the arm's joints and 1.9 on the
        // wrist rotation (their limits: 1.2 and 2.0).
        let fast = [0.6, 0.6, 0.6, 0.6, 1.0];
        let (_, _, slow_worst) = watch_a_move(None, &[0.3; 5], 2.0);
        let (stopped, state, worst) = watch_a_move(None, &fast, 0.8);
        eprintln!("fast free move: largest lag {worst:.4} rad (slow: {slow_worst:.4})");
        // A joint trails a fast command further than a slow one. (The
        // simulator's stiff servos keep even this lag under the fixed
        // limit; the allowance for speed is for drivers whose loops trail
        // further, as the simulator's softer servos once did.)
        assert!(
            worst > 2.0 * slow_worst,
            "{worst} vs {slow_worst}: not a fast enough move to test with"
        );
        assert_eq!(stopped, None, "a fast free move is never taken for contact");
        assert_eq!(state, arm_status_t::STATE_DONE);
        let (stopped, state, worst) = watch_a_move(Some(4), &fast, 0.8);
        let at = stopped.expect("a blocked fast move is noticed");
        eprintln!("seized wrist rotation, fast: stopped at {at:.2} s, lag {worst:.3} rad");
        // Still moving: noticed within the time the driver allows a
        // following error before it faults.
        assert_eq!(state, arm_status_t::STATE_MOVING, "noticed at {at:.2} s");
        // The limit grows with the commanded speed, capped below the fault.
        assert_eq!(contact_lag_limit(0.0), CONTACT_LAG_RAD);
        assert!(contact_lag_limit(-1.0) > contact_lag_limit(0.5));
        assert!(contact_lag_limit(10.0) < sim::sim::FOLLOWING_ERROR);
    }

    #[test]
    fn a_second_look_skips_the_grasps_already_tried_and_keeps_the_order() {
        let at = |x: f64, y: f64, z: f64| grasp_hypothesis_t {
            position: [x, y, z],
            ..empty_hypothesis()
        };
        let fresh = vec![
            at(0.30, 0.00, 0.02),  // the failed grasp, found again
            at(0.30, 0.012, 0.02), // within 1.5 cm of it
            at(0.25, 0.05, 0.02),
            at(0.30, 0.00, 0.04), // 2 cm above it: another grasp
            at(0.20, -0.05, 0.03),
        ];
        let tried = [[0.30, 0.0, 0.02], [0.20, -0.05, 0.03]];
        let positions = |hs: Vec<grasp_hypothesis_t>| -> Vec<[f64; 3]> {
            hs.iter().map(|h| h.position).collect()
        };
        assert_eq!(
            positions(not_tried(fresh.clone(), &tried)),
            [[0.25, 0.05, 0.02], [0.30, 0.00, 0.04]]
        );
        assert_eq!(positions(not_tried(fresh.clone(), &[])), positions(fresh));
        assert!(not_tried(Vec::new(), &tried).is_empty());
    }

    /// The next pick after a failed one puts the grasps that failed last,
    /// and keeps them: with nothing else, they are all there is to try.
    #[test]
    fn grasps_that_failed_in_earlier_picks_go_last() {
        let at = |x: f64, y: f64| grasp_hypothesis_t {
            position: [x, y, 0.05],
            ..empty_hypothesis()
        };
        let positions = |hs: Vec<grasp_hypothesis_t>| -> Vec<[f64; 2]> {
            hs.iter().map(|h| [h.position[0], h.position[1]]).collect()
        };
        let found = vec![at(0.3, 0.0), at(0.3, 0.005), at(0.25, 0.05), at(0.2, -0.05)];
        let failed = [[0.3, 0.0, 0.05], [0.2, -0.05, 0.05]];
        assert_eq!(
            positions(prefer_untried(found.clone(), &failed)),
            [[0.25, 0.05], [0.3, 0.0], [0.3, 0.005], [0.2, -0.05]]
        );
        assert_eq!(
            positions(prefer_untried(found.clone(), &[])),
            positions(found.clone())
        );
        let all_failed: Vec<[f64; 3]> = found.iter().map(|h| h.position).collect();
        assert_eq!(
            positions(prefer_untried(found.clone(), &all_failed)),
            positions(found)
        );
    }

    #[test]
    fn after_the_arm_meets_the_object_on_its_way_the_same_point_is_tried_by_the_other_approaches() {
        for name in ["stair1", "stair2"] {
            let robot = Robot::load(name).unwrap();
            let down = GraspTarget {
                position: Point3::new(0.3, 0.05, 0.04),
                approach: -Vector3::z_axis(),
                closing: Some(Vector3::y_axis()),
            };
            let q = planner::plan::target_rotation(&robot, &down);
            let attempted = grasp_hypothesis_t {
                position: [0.3, 0.05, 0.04],
                orientation: [q.w, q.i, q.j, q.k],
                wrist_angle: std::f64::consts::FRAC_PI_2,
                log_likelihood: -2.0,
                num_views: 3,
            };
            let others = rerouted_grasps(&robot, &attempted);
            // Outward, then 60 and 30 degrees from vertical: never down again.
            let from_vertical: Vec<f64> = others
                .iter()
                .map(|h| {
                    let [w, x, y, z] = h.orientation;
                    let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
                    (q * Vector3::z()).angle(&-Vector3::z()).to_degrees()
                })
                .collect();
            assert_eq!(from_vertical.len(), 3, "{name}: {from_vertical:?}");
            for (got, want) in from_vertical.iter().zip([90.0, 60.0, 30.0]) {
                assert!((got - want).abs() < 1e-6, "{name}: {from_vertical:?}");
            }
            for h in &others {
                assert_eq!(h.position, attempted.position);
                assert_eq!(h.wrist_angle, attempted.wrist_angle);
                assert_eq!(h.log_likelihood, attempted.log_likelihood);
            }
            // A grasp naming no orientation says nothing of which way was
            // blocked.
            let unnamed = grasp_hypothesis_t {
                orientation: [0.0; 4],
                ..attempted.clone()
            };
            assert!(rerouted_grasps(&robot, &unnamed).is_empty());
        }
    }

    #[test]
    fn after_a_finger_lands_the_fingers_turn_then_the_centre_moves_to_each_finger() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let attempted = grasp_hypothesis_t {
            position: [0.30, 0.0, 0.02],
            wrist_angle: 2.0,
            log_likelihood: -3.0,
            ..empty_hypothesis()
        };
        let landing = Landing {
            closing: Vector3::y_axis(),
            opening: 0.07,
            short_by: 0.03,
            rise: Vector3::zeros(),
        };
        let positions = |hs: &[grasp_hypothesis_t]| -> Vec<[f64; 3]> {
            hs.iter().map(|h| h.position).collect()
        };
        let near = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-12);
        let all = recentred_grasps(&attempted, &landing, &[], MAX_RECENTRE_TRIES);
        assert_eq!(all.len(), 3);
        // Turned a quarter, at the same centre (angles modulo pi).
        assert!(near(all[0].position, attempted.position));
        assert!((all[0].wrist_angle - (2.0 + FRAC_PI_2 - PI)).abs() < 1e-12);
        // Then a quarter of the opening along the closing axis, +y first without
        // other hypotheses; everything else as the attempted grasp.
        assert!(near(all[1].position, [0.30, 0.0175, 0.02]), "{all:?}");
        assert!(near(all[2].position, [0.30, -0.0175, 0.02]), "{all:?}");
        for h in &all[1..] {
            assert_eq!(h.wrist_angle, attempted.wrist_angle);
            assert_eq!(h.log_likelihood, attempted.log_likelihood);
        }
        // Another hypothesis 3 cm towards -y pulls that side first; one
        // further than the opening does not count.
        let at = |y: f64| grasp_hypothesis_t {
            position: [0.30, y, 0.02],
            ..empty_hypothesis()
        };
        let pulled = recentred_grasps(&attempted, &landing, &[at(-0.03), at(0.2)], 3);
        assert_eq!(
            positions(&pulled[1..]),
            positions(&[all[2].clone(), all[1].clone()])
        );
        // The count is a limit.
        assert_eq!(recentred_grasps(&attempted, &landing, &[], 1).len(), 1);
        assert!(recentred_grasps(&attempted, &landing, &[], 0).is_empty());
        // Without a named orientation none is named; with one (a grasp
        // by another approach), the turned grasp keeps that approach with
        // the fingers turned a quarter about it, the moved ones keep it all.
        assert!(all.iter().all(|h| h.orientation == [0.0; 4]));
        let tilted = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 2.5);
        let named = grasp_hypothesis_t {
            orientation: [tilted.w, tilted.i, tilted.j, tilted.k],
            ..attempted.clone()
        };
        let all = recentred_grasps(&named, &landing, &[], MAX_RECENTRE_TRIES);
        let rotation = |h: &grasp_hypothesis_t| {
            let [w, x, y, z] = h.orientation;
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
        };
        let turned = rotation(&all[0]);
        assert!((turned * Vector3::z()).angle(&(tilted * Vector3::z())) < 1e-12);
        assert!(
            ((turned * Vector3::x()).angle(&(tilted * Vector3::x())) - FRAC_PI_2).abs() < 1e-12
        );
        assert!(all[1..].iter().all(|h| h.orientation == named.orientation));
    }

    #[test]
    fn fingers_that_land_nearly_an_approach_short_try_again_at_the_top_they_met() {
        let down = -Vector3::z_axis();
        // Katana: 5 cm fingers, 10 cm approach. Landed on a stapler's top
        // (3.5 cm) or 8 cm short, the pre-grasp's fingertips stayed 2 cm or
        // more above that top: the grasps after it keep their height.
        assert_eq!(
            Landing::rise_for(&down, 0.035, 0.10, 0.05),
            Vector3::zeros()
        );
        assert_eq!(Landing::rise_for(&down, 0.08, 0.10, 0.05), Vector3::zeros());
        // 15 cm short (a jug's rim over a point at its foot): the fingers'
        // middle goes to the rim, 12.5 cm up, and the pre-grasp with it.
        let rise = Landing::rise_for(&down, 0.15, 0.10, 0.05);
        assert!(
            (rise - Vector3::new(0.0, 0.0, 0.125)).norm() < 1e-12,
            "{rise}"
        );
        // From the side, back towards the arm.
        let outward = Vector3::x_axis();
        let back = Landing::rise_for(&outward, 0.09, 0.10, 0.05);
        assert!(
            (back - Vector3::new(-0.065, 0.0, 0.0)).norm() < 1e-12,
            "{back}"
        );
        let attempted = grasp_hypothesis_t {
            position: [0.30, 0.0, 0.02],
            ..empty_hypothesis()
        };
        let landing = Landing {
            closing: Vector3::y_axis(),
            opening: 0.07,
            short_by: 0.15,
            rise,
        };
        let all = recentred_grasps(&attempted, &landing, &[], MAX_RECENTRE_TRIES);
        let expected = [
            [0.30, 0.0, 0.145],
            [0.30, 0.0175, 0.145],
            [0.30, -0.0175, 0.145],
        ];
        for (h, e) in all.iter().zip(expected) {
            assert!(
                (Point3::from(h.position) - Point3::from(e)).norm() < 1e-12,
                "{all:?}"
            );
        }
    }

    #[test]
    fn the_put_away_pose_holds_the_grasp_centre_there_or_is_refused() {
        for name in ["stair1", "stair2"] {
            let robot = Robot::load(name).unwrap();
            let [x0, y0] = robot.work_xy();
            let p = Point3::new(x0 - 0.1, y0 - 0.36, robot.config().table.top_z + 0.15);
            let q = put_away_configuration(&robot, &p).unwrap();
            robot.check_limits(&q).unwrap();
            let at = robot.tool_pose(&q).unwrap().translation.vector;
            assert!((at - p.coords).norm() < 2e-3, "{name}: {at:?} vs {p:?}");
        }
        let robot = Robot::load("stair1").unwrap();
        let far = put_away_configuration(&robot, &Point3::new(2.0, 0.0, 0.1))
            .unwrap_err()
            .to_string();
        assert!(far.contains("out of the arm's reach"), "{far}");
        let nan = put_away_configuration(&robot, &Point3::new(f64::NAN, 0.0, 0.1))
            .unwrap_err()
            .to_string();
        assert!(nan.contains("expected finite"), "{nan}");
    }

    #[test]
    fn the_way_home_is_blocked_by_an_obstacle_on_it_but_not_by_a_contact_it_leaves() {
        for name in ["stair1", "stair2"] {
            let robot = Robot::load(name).unwrap();
            let [x0, y0] = robot.work_xy();
            let top = robot.config().table.top_z;
            // Low and to the side of the work point, well away from home.
            let from =
                put_away_configuration(&robot, &Point3::new(x0, y0 + 0.15, top + 0.1)).unwrap();
            let home = robot.config().driver.home.clone();
            let opening = 0.02;
            let table = planner::CollisionWorld::with_table(&robot, 0.0);
            assert_eq!(blocked_way(&robot, &table, &from, &home, opening), None);
            // A block where the hand passes half way home.
            let mid: Vec<f64> = from.iter().zip(&home).map(|(a, b)| (a + b) / 2.0).collect();
            let mut walled = table.clone();
            let at = robot.tool_pose(&mid).unwrap().translation.vector;
            walled.add(planner::Obstacle::cuboid(
                "block",
                nalgebra::Isometry3::translation(at.x, at.y, at.z),
                Vector3::repeat(0.03),
            ));
            let (t, what) = blocked_way(&robot, &walled, &from, &home, opening)
                .unwrap_or_else(|| panic!("{name}: the block is on the way home"));
            assert!(
                what.contains("block") && t > 0.0 && t < 1.0,
                "{name}: {what} at {t}"
            );
            // Starting against the block (a guarded stop on it) and moving
            // off: only what comes after the first free step counts.
            assert_eq!(
                blocked_way(&robot, &walled, &mid, &home, opening),
                None,
                "{name}"
            );
            assert!(first_contact(&robot, &walled, &mid, &home, opening).is_some());
        }
    }

    #[test]
    fn the_way_to_the_put_away_pose_avoids_obstacles_or_keeps_the_object() {
        for name in ["stair1", "stair2"] {
            let robot = Robot::load(name).unwrap();
            let [x0, y0] = robot.work_xy();
            let top = robot.config().table.top_z;
            let lifted = put_away_configuration(&robot, &Point3::new(x0, y0, top + 0.3)).unwrap();
            let to = put_away_configuration(&robot, &Point3::new(x0 - 0.1, y0 - 0.36, top + 0.15))
                .unwrap();
            let home = robot.config().driver.home.clone();
            let opening = 0.02;
            let cube = |name: &str, at: Vector3<f64>, half: f64| {
                planner::Obstacle::cuboid(
                    name,
                    nalgebra::Isometry3::translation(at.x, at.y, at.z),
                    Vector3::repeat(half),
                )
            };
            let clear = planner::CollisionWorld::with_table(&robot, 0.0);
            let route = put_away_route(&robot, &clear, &lifted, &to, &home, opening).unwrap();
            assert_eq!(route, vec![to.clone()], "{name}: straight there");

            // A block where the hand passes half way there.
            let mid: Vec<f64> = lifted.iter().zip(&to).map(|(a, b)| (a + b) / 2.0).collect();
            let mut walled = clear.clone();
            walled.add(cube(
                "block",
                robot.tool_pose(&mid).unwrap().translation.vector,
                0.03,
            ));
            assert!(first_contact(&robot, &walled, &lifted, &to, opening).is_some());
            // (STAIR 2 goes by way of home; STAIR 1's way from home passes
            // the block too.)
            match put_away_route(&robot, &walled, &lifted, &to, &home, opening) {
                Ok(route) => {
                    assert_eq!(route, vec![home.clone(), to.clone()], "{name}");
                    assert!(first_contact(&robot, &walled, &lifted, &home, opening).is_none());
                    assert!(first_contact(&robot, &walled, &home, &to, opening).is_none());
                }
                Err(e) => assert!(e.contains("block"), "{name}: {e}"),
            }

            // A crate over the put-away point: no way there at all.
            let mut boxed = clear.clone();
            boxed.add(cube(
                "crate",
                robot.tool_pose(&to).unwrap().translation.vector,
                0.06,
            ));
            let e = put_away_route(&robot, &boxed, &lifted, &to, &home, opening).unwrap_err();
            assert!(
                e.contains("straight there") && e.contains("by way of home") && e.contains("crate"),
                "{name}: {e}"
            );
        }
    }

    #[test]
    fn an_unknown_scene_for_the_grasp_choice_is_refused_at_start() {
        let lcm = Lcm::new("memq://").unwrap();
        let cfg = ExecutiveConfig {
            choice: GraspChoice::MostAccessible {
                scene: "kitchen".into(),
            },
            ..ExecutiveConfig::default()
        };
        let e = Executive::new(&lcm, cfg)
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("grasp choice") && e.contains("kitchen"), "{e}");
    }

    #[test]
    fn a_pick_forgets_the_images_and_status_queued_before_it() {
        let lcm = Lcm::new("memq://").unwrap();
        let mut exec = Executive::new(&lcm, ExecutiveConfig::default()).unwrap();
        let ch = exec.robot.config().channels.clone();
        let cam = exec
            .robot
            .config()
            .cameras
            .iter()
            .find(|c| c.name == exec.camera)
            .unwrap()
            .channel
            .clone();
        // What an earlier simulator left behind, its clock far ahead.
        let late = i64::MAX / 2;
        let image = image_t {
            utime: late,
            camera: exec.camera.clone(),
            ..Default::default()
        };
        let status = arm_status_t {
            utime: late,
            robot: exec.robot.name().to_string(),
            ..Default::default()
        };
        for _ in 0..3 {
            lcm.publish(&cam, &image).unwrap();
            lcm.publish(&ch.arm_status, &status).unwrap();
        }
        // Some of it already taken off the bus (an image and a status, one
        // message per call), some still pending.
        lcm.handle_timeout(Duration::ZERO).unwrap();
        lcm.handle_timeout(Duration::ZERO).unwrap();
        exec.refresh_status(Duration::ZERO).unwrap();
        exec.forget_queued();
        assert!(exec.images.try_recv().is_none(), "a stale image is left");
        assert!(exec.status.try_recv().is_none(), "a stale status is left");
        assert!(exec.last_status.is_none(), "the last status is kept");
        // What comes after the pick began is kept.
        lcm.publish(&cam, &image_t { utime: 5, ..image }).unwrap();
        lcm.handle_timeout(Duration::ZERO).unwrap();
        let fresh = exec
            .images
            .try_recv()
            .expect("a new image")
            .expect("decodes");
        assert_eq!(fresh.message.utime, 5);
    }

    /// Lockstep: a pick's first move takes effect at the status the
    /// simulator stands at, whether that status arrived before the request
    /// (and was forgotten with the rest) or after it; a trial of a long
    /// demo then repeats on its own.
    #[test]
    fn lockstep_releases_no_status_the_pick_has_not_taken() {
        let lcm = Lcm::new("memq://").unwrap();
        let cfg = ExecutiveConfig {
            lockstep: true,
            ..ExecutiveConfig::default()
        };
        let mut exec = Executive::new(&lcm, cfg).unwrap();
        let ch = exec.robot.config().channels.clone();
        let clock = lcm.subscribe::<sim_clock_t>(&ch.sim_clock, 10).unwrap();
        // The simulator's first status, on the bus before the request.
        let first = arm_status_t {
            utime: 1_000,
            robot: exec.robot.name().to_string(),
            ..Default::default()
        };
        lcm.publish(&ch.arm_status, &first).unwrap();
        lcm.handle_timeout(Duration::ZERO).unwrap();
        exec.forget_queued();
        exec.release_clock();
        while matches!(lcm.handle_timeout(Duration::ZERO), Ok(true)) {}
        assert!(
            clock.try_recv().is_none(),
            "released a status the pick never took"
        );
        // The simulator, waiting, sends it again: the pick starts there.
        lcm.publish(&ch.arm_status, &first).unwrap();
        let taken = exec.refresh_status(Duration::from_secs(1)).unwrap().utime;
        assert_eq!(taken, 1_000);
        exec.release_clock();
        while matches!(lcm.handle_timeout(Duration::ZERO), Ok(true)) {}
        let released = clock.try_recv().expect("a release").unwrap();
        assert_eq!(released.message.utime, 1_000);
    }

    /// The object's weight is unknown: the hand squeezes with all its
    /// gripper has unless the config names a force, and a force that is no
    /// force is refused.
    #[test]
    fn the_hand_squeezes_with_the_grippers_force_unless_told_otherwise() {
        let lcm = Lcm::new("memq://").unwrap();
        let commanded = |cfg: ExecutiveConfig| {
            let mut exec = Executive::new(&lcm, cfg).unwrap();
            let channel = exec.robot.config().channels.gripper_command.clone();
            let rated = exec.robot.config().gripper.max_force;
            let commands = lcm.subscribe::<gripper_command_t>(&channel, 4).unwrap();
            // No simulator answers: the wait times out, the command is out.
            assert!(exec.gripper(0.0, "closing the hand").is_err());
            while matches!(lcm.handle_timeout(Duration::ZERO), Ok(true)) {}
            let cmd = commands.try_recv().expect("a gripper command").unwrap();
            (cmd.message.max_force, rated)
        };
        let quick = ExecutiveConfig {
            status_timeout: Duration::from_millis(20),
            motion_slack: Duration::from_millis(20),
            ..ExecutiveConfig::default()
        };
        for robot in ["stair1", "stair2"] {
            let (force, rated) = commanded(ExecutiveConfig {
                robot: robot.into(),
                ..quick.clone()
            });
            assert_eq!(force, rated, "{robot}");
        }
        let (force, _) = commanded(ExecutiveConfig {
            grip_force: Some(7.5),
            ..quick.clone()
        });
        assert_eq!(force, 7.5);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let err = Executive::new(
                &lcm,
                ExecutiveConfig {
                    grip_force: Some(bad),
                    ..quick.clone()
                },
            )
            .err()
            .expect("refused");
            assert!(err.to_string().contains("grip force"), "{err}");
        }
    }

    /// The locator refuses more than `locate::MAX_TOP_K` hypotheses, and
    /// none would leave nothing to plan: the executive says so at start.
    #[test]
    fn a_hypothesis_count_the_locator_would_refuse_is_refused_at_start() {
        let lcm = Lcm::new("memq://").unwrap();
        for bad in [0, -3, locate::MAX_TOP_K as i32 + 1] {
            let err = Executive::new(
                &lcm,
                ExecutiveConfig {
                    max_hypotheses: bad,
                    ..ExecutiveConfig::default()
                },
            )
            .err()
            .expect("refused");
            let e = err.to_string();
            assert!(
                e.contains("max_hypotheses") && e.contains(&bad.to_string()),
                "{e}"
            );
        }
        let most = ExecutiveConfig {
            max_hypotheses: locate::MAX_TOP_K as i32,
            ..ExecutiveConfig::default()
        };
        assert!(Executive::new(&lcm, most).is_ok());
    }

    #[test]
    fn a_retry_with_nothing_to_plan_ends_as_the_attempt_did() {
        let unreachable = plan_result_t {
            outcome: plan_result_t::OUTCOME_UNREACHABLE,
            message: "hypotheses[0]: no hand pose works for this grasp point".into(),
            ..Default::default()
        };
        let failed = plan_result_t {
            outcome: plan_result_t::OUTCOME_NO_PATH,
            message: "no path to the pre-grasp".into(),
            ..Default::default()
        };
        // A first plan that fails is the pick's outcome, as the planner said.
        let f = unplanned_outcome(&unreachable, None);
        assert_eq!(f.outcome, pick_result_t::OUTCOME_UNREACHABLE);
        assert_eq!(f.message, unreachable.message);
        let f = unplanned_outcome(&failed, None);
        assert_eq!(f.outcome, pick_result_t::OUTCOME_PLANNING_FAILED);
        // After an attempt slipped, the pick slipped: the retry only adds
        // that nothing else could be planned.
        let slipped = fail(
            pick_result_t::OUTCOME_SLIPPED,
            "the object was not caught: the hand closed to 0.0 mm",
        );
        let f = unplanned_outcome(&unreachable, Some(slipped));
        assert_eq!(f.outcome, pick_result_t::OUTCOME_SLIPPED);
        assert!(
            f.message.starts_with("the object was not caught")
                && f.message
                    .ends_with("no hand pose works for this grasp point"),
            "{}",
            f.message
        );
    }

    #[test]
    fn most_accessible_hypotheses_go_first_and_a_nan_one_is_an_error() {
        let robot = Robot::load("stair1").unwrap();
        let world = planner::scenes::world(&robot, "dishwasher", 0.0).unwrap();
        let (x0, y0) = planner::scenes::work_centre(&robot);
        let top = robot.config().table.top_z;
        let at = |x: f64, z: f64, ll: f64| grasp_hypothesis_t {
            position: [x, y0, top + z],
            log_likelihood: ll,
            ..empty_hypothesis()
        };
        // The locator's best is low in the rack; a slightly worse one is
        // 6 cm higher on an item standing in it.
        let hyps = vec![
            at(x0, 0.05, -1.0),
            at(x0, 0.11, -1.5),
            at(x0 + 0.05, 0.05, -2.0),
        ];
        let order = most_accessible_first(&robot, &world, hyps.clone()).unwrap();
        let lls: Vec<f64> = order.iter().map(|(h, _)| h.log_likelihood).collect();
        assert_eq!(lls, vec![-1.5, -1.0, -2.0]);
        assert!(order[0].1.height > order[1].1.height);
        let mut bad = hyps;
        bad[2].position[0] = f64::NAN;
        let e = most_accessible_first(&robot, &world, bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected finite"), "{e}");
    }

    #[test]
    fn katana_viewpoints_see_the_work_point_from_different_elevations() {
        let robot = Robot::load("stair1").unwrap();
        let cfg = ExecutiveConfig::default();
        let views = wrist_viewpoints(&robot, &cfg, "wrist").unwrap();
        assert_eq!(views.len(), DEFAULT_WRIST_VIEWS);
        let mut centres = Vec::new();
        for q in &views {
            robot.check_limits(q).unwrap();
            let cam = robot.camera("wrist", q).unwrap();
            assert!(!sees_own_arm(&robot, &cam, q), "view {q:?} shows the arm");
            let px = cam.project(&cfg.look_at).expect("in front of the camera");
            let i = cam.intrinsics();
            // The work point is well inside the image.
            assert!((px.x - i.cx).abs() < i.width as f64 / 4.0, "{px}");
            assert!((px.y - i.cy).abs() < i.height as f64 / 4.0, "{px}");
            centres.push(cam.centre());
        }
        // A baseline to triangulate over, as seen from the work point.
        let angle = (centres[0] - cfg.look_at).angle(&(centres[1] - cfg.look_at));
        println!("views {:.1} degrees apart", angle.to_degrees());
        assert!(
            angle.to_degrees() >= MIN_VIEW_SEPARATION_DEG,
            "{}",
            angle.to_degrees()
        );
        // Far enough for a 0.3 m object to fit the frame.
        for c in &centres {
            assert!((c - cfg.look_at).norm() > 0.4, "camera {c} too close");
        }
        // Closer to the base the configured elevations are out of reach;
        // the nearest reachable ones are used.
        let near = ExecutiveConfig {
            look_at: Point3::new(0.28, 0.0, 0.03),
            ..ExecutiveConfig::default()
        };
        let views = wrist_viewpoints(&robot, &near, "wrist").unwrap();
        assert_eq!(views.len(), DEFAULT_WRIST_VIEWS);
        for q in &views {
            let cam = robot.camera("wrist", q).unwrap();
            assert!(cam.project(&near.look_at).is_some_and(|p| cam.contains(&p)));
        }
    }

    #[test]
    fn further_katana_views_keep_the_widest_pair_and_do_not_repeat_a_view() {
        let robot = Robot::load("stair1").unwrap();
        let seen_from = |cfg: &ExecutiveConfig, q: &[f64]| {
            robot.camera("wrist", q).unwrap().centre() - cfg.look_at
        };
        let two = ExecutiveConfig {
            views: 2,
            ..ExecutiveConfig::default()
        };
        let pair = wrist_viewpoints(&robot, &two, "wrist").unwrap();
        for n in [3, 4] {
            let cfg = ExecutiveConfig {
                views: n,
                ..ExecutiveConfig::default()
            };
            let views = wrist_viewpoints(&robot, &cfg, "wrist").unwrap();
            assert_eq!(views.len(), n);
            // The first two are the pair a two-view look takes.
            assert_eq!(&views[..2], &pair[..]);
            for (i, a) in views.iter().enumerate() {
                let cam = robot.camera("wrist", a).unwrap();
                assert!(cam.project(&cfg.look_at).is_some_and(|p| cam.contains(&p)));
                assert!(!sees_own_arm(&robot, &cam, a), "view {i} shows the arm");
                for b in &views[i + 1..] {
                    let apart = seen_from(&cfg, a).angle(&seen_from(&cfg, b)).to_degrees();
                    assert!(apart >= MIN_EXTRA_VIEW_SEPARATION_DEG, "{n} views: {apart}");
                }
            }
        }
        // More views than the reach has distinct ones: an error saying so.
        let many = ExecutiveConfig {
            views: 40,
            ..ExecutiveConfig::default()
        };
        let e = wrist_viewpoints(&robot, &many, "wrist")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no 40 wrist-camera viewpoints"), "{e}");
    }

    #[test]
    fn a_lift_shifted_to_the_arm_keeps_its_motion_or_is_refused_at_a_limit() {
        let robot = Robot::load("stair1").unwrap();
        let home = robot.config().driver.home.clone();
        let point = |t: f64, dq: f64| lcmtypes::stair::trajectory_point_t {
            time_from_start: t,
            num_joints: home.len() as i32,
            positions: home.iter().map(|q| q + dq).collect(),
            velocities: vec![0.0; home.len()],
        };
        let t = joint_trajectory_t {
            points: vec![point(0.0, 0.0), point(1.0, 0.1)],
            num_points: 2,
            ..Default::default()
        };
        let now: Vec<f64> = home.iter().map(|q| q - 0.05).collect();
        let shifted = shifted_to(&t, &now, &robot).unwrap();
        for (k, p) in shifted.iter().enumerate() {
            for (j, x) in p.positions.iter().enumerate() {
                let planned = t.points[k].positions[j];
                assert!((x - (planned - 0.05)).abs() < 1e-12, "point {k} joint {j}");
            }
            assert_eq!(p.time_from_start, t.points[k].time_from_start);
        }
        // Moved past a joint limit: not shifted (the caller leads in instead).
        let mut beyond = now.clone();
        beyond[0] = robot.upper_limits()[0] - 0.01;
        let mut t_up = t.clone();
        t_up.points[1].positions[0] = t.points[0].positions[0] + 0.5;
        assert!(shifted_to(&t_up, &beyond, &robot).is_none());
    }

    #[test]
    fn a_lift_that_cannot_be_shifted_is_solved_from_where_the_arm_is() {
        let robot = Robot::load("stair1").unwrap();
        let world = planner::CollisionWorld::with_table(&robot, 0.0);
        let options = planner::PlannerOptions::default();
        // A planned lift from a grasp near the base, straight down.
        let mut planner = planner::Planner::new(
            std::sync::Arc::new(robot.clone()),
            world.clone(),
            options.clone(),
        )
        .unwrap();
        let home = robot.config().driver.home.clone();
        let plan = planner
            .plan_pick(&home, &nalgebra::Point3::new(0.28, 0.05, 0.03), 0.0)
            .unwrap();
        let planned = plan.lift.to_lcm(robot.name(), 7, 0);
        // Where the arm is matters: close to the plan, the plan itself.
        let near: Vec<f64> = plan.q_grasp.iter().map(|q| q + 0.01).collect();
        assert_eq!(lift_from(&robot, &world, &near, &planned).unwrap(), planned);
        // Stopped somewhere else, at a grasp of another point, with a lift
        // that moved there would leave the joint limits (made so here by
        // turning one of its points far past the base joint's limit): the
        // lift is solved from where the arm is instead.
        let stopped = planner
            .plan_pick(&home, &nalgebra::Point3::new(0.3, -0.08, 0.03), 0.0)
            .unwrap()
            .q_grasp;
        let mut planned = planned;
        let middle = planned.points.len() / 2;
        planned.points[middle].positions[0] = robot.upper_limits()[0] + 20.0;
        assert!(
            shifted_to(&planned, &stopped, &robot).is_none(),
            "the case under test"
        );
        let lift = lift_from(&robot, &world, &stopped, &planned).unwrap();
        let first = &lift.points[0].positions;
        let last = &lift.points.last().unwrap().positions;
        assert!(first
            .iter()
            .zip(&stopped)
            .all(|(a, b)| (a - b).abs() < 1e-9));
        robot.check_limits(last).unwrap();
        let z = |q: &[f64]| robot.tool_pose(q).unwrap().translation.z;
        let planned_rise =
            z(&planned.points.last().unwrap().positions) - z(&planned.points[0].positions);
        assert!(
            (z(last) - z(first) - planned_rise).abs() < 0.01,
            "{}",
            z(last) - z(first)
        );
        // Nothing to lift with is an error, not a panic.
        let empty = joint_trajectory_t::default();
        let e = lift_from(&robot, &world, &stopped, &empty).unwrap_err();
        assert!(e.message.contains("no points"), "{}", e.message);
    }

    #[test]
    fn an_empty_hand_after_a_landing_rises_a_little_not_the_whole_lift() {
        let robot = Robot::load("stair1").unwrap();
        let world = planner::CollisionWorld::with_table(&robot, 0.0);
        let mut planner = planner::Planner::new(
            std::sync::Arc::new(robot.clone()),
            world,
            planner::PlannerOptions::default(),
        )
        .unwrap();
        let home = robot.config().driver.home.clone();
        let plan = planner
            .plan_pick(&home, &nalgebra::Point3::new(0.28, 0.05, 0.03), 0.0)
            .unwrap();
        let lift = plan.lift.to_lcm(robot.name(), 7, 0);
        let z = |p: &lcmtypes::stair::trajectory_point_t| {
            robot.tool_pose(&p.positions).unwrap().translation.z
        };
        let z0 = z(&lift.points[0]);
        assert!(z(lift.points.last().unwrap()) - z0 > 0.25, "the whole lift");
        let short = rising_at_most(&robot, &lift, LANDED_RISE_M);
        let n = short.points.len();
        assert_eq!(short.num_points as usize, n);
        assert!(n < lift.points.len());
        // A prefix of the lift, times and all, ending on the first point
        // that is high enough.
        assert_eq!(short.points[..], lift.points[..n]);
        assert!(z(&short.points[n - 1]) - z0 >= LANDED_RISE_M);
        assert!(z(&short.points[n - 2]) - z0 < LANDED_RISE_M);
        // A rise beyond the lift's keeps all of it.
        assert_eq!(rising_at_most(&robot, &lift, 1.0), lift);
    }

    #[test]
    fn a_view_back_over_the_base_shows_the_arm() {
        let robot = Robot::load("stair1").unwrap();
        // The view the executive chose before it checked: the camera behind
        // the base, looking out over the shoulder at the work point.
        let over_the_base = [0.0, 2.166, -1.228, -1.898, 0.0];
        let cam = robot.camera("wrist", &over_the_base).unwrap();
        assert!(sees_own_arm(&robot, &cam, &over_the_base));
        // Folded at home, the camera looks away from the arm.
        let home = robot.config().driver.home.clone();
        let cam = robot.camera("wrist", &home).unwrap();
        assert!(!sees_own_arm(&robot, &cam, &home));
    }

    #[test]
    fn channel_names_are_matched_literally() {
        assert_eq!(regex_quote("STAIR1_ARM_STATUS"), "STAIR1_ARM_STATUS");
        assert_eq!(regex_quote("a.b"), "a\\.b");
    }
}
