//! `stair demo`: the whole stack as separate processes over LCM picking up
//! objects in the simulator, with a table like the paper's Table 1 (per
//! object: grasp-point error against the simulator's labels, success rate),
//! snapshots of each pick and a JSON report. And `stair node executive`,
//! the executive process on its own.

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use kinematics::Robot;
use lcm::Lcm;
use lcmtypes::stair::{
    arm_status_t, grasp_hypotheses_t, locate_request_t, pick_request_t, pick_result_t,
    plan_request_t, plan_result_t, sim_ground_truth_t,
};
use nalgebra::{Isometry3, Point3, Vector3};
use nodes::executive::{ExecutiveConfig, GraspChoice, StackChannels};
use objects::GraspLabel;
use serde_json::json;

use crate::launch::{self, ProcessSpec, Supervisor};

#[derive(clap::Args, Clone)]
pub struct ExecutiveArgs {
    /// Robot: stair1, stair2 or a robot .toml file.
    #[arg(long, default_value = "stair1")]
    pub robot: String,
    /// LCM URL (default: $LCM_DEFAULT_URL, else the stack's default).
    #[arg(long)]
    pub lcm_url: Option<String>,
    /// The camera to look with (default: the robot's first).
    #[arg(long)]
    pub camera: Option<String>,
    /// Where the wrist camera looks from its viewpoints, base frame: x,y,z.
    #[arg(long, allow_hyphen_values = true)]
    pub look_at: Option<String>,
    /// Seconds of robot time to hold the lifted object (the paper: 30).
    #[arg(long, default_value_t = 30.0)]
    pub hold: f64,
    /// Hypotheses tried after a failed grasp.
    #[arg(long, default_value_t = 1)]
    pub retries: usize,
    /// After a grasp that came down on the object with a finger, grasps
    /// with the fingers turned, then with the centre moved towards each
    /// finger (0 to 3), besides the retries.
    #[arg(long, default_value_t = nodes::executive::MAX_RECENTRE_TRIES)]
    pub recentre_tries: usize,
    /// Hypotheses to ask the locator for, best first, which the planner
    /// tries in turn until one can be reached (1 to 100; default 5).
    #[arg(long)]
    pub max_hypotheses: Option<usize>,
    /// Wrist-camera views to triangulate from (at least 2; STAIR 1).
    #[arg(long)]
    pub views: Option<usize>,
    /// Distance from the tool to the work point at a wrist-camera
    /// viewpoint, metres (STAIR 1; default 0.35).
    #[arg(long)]
    pub view_distance: Option<f64>,
    /// Seconds to wait for a camera image at a viewpoint (default 10).
    #[arg(long)]
    pub image_timeout: Option<f64>,
    /// Seconds to wait for the locator's hypotheses (default 20).
    #[arg(long)]
    pub locate_timeout: Option<f64>,
    /// Seconds to wait for the planner's answer (default 30).
    #[arg(long)]
    pub plan_timeout: Option<f64>,
    /// With several objects: hand the planner the most accessible
    /// hypothesis first (Sec. 6.3: height, distance to the arm, clearance
    /// from this planning scene's obstacles) instead of the best scored.
    #[arg(long, value_name = "SCENE")]
    pub most_accessible_in: Option<String>,
    /// After each successful pick, set the object down with the grasp
    /// centre here (base frame x,y,z) and let go (Sec. 6.3's unloading).
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    pub put_away_at: Option<String>,
    /// Drive a lockstep simulator's clock (`stair sim --lockstep`): release
    /// each status on the robot's `channels.sim_clock` when waiting for the
    /// arm, never while waiting for another process.
    #[arg(long)]
    pub lockstep: bool,
}

/// A timeout flag's value: finite seconds > 0.
fn seconds(value: Option<f64>, flag: &str, default: Duration) -> Result<Duration> {
    match value {
        None => Ok(default),
        Some(s) if s.is_finite() && s > 0.0 => Ok(Duration::from_secs_f64(s)),
        Some(s) => bail!("{flag} {s}: expected a finite number of seconds > 0"),
    }
}

/// `--max-hypotheses`: 1 to what the locator serves.
fn check_max_hypotheses(n: usize) -> Result<()> {
    if !(1..=locate::MAX_TOP_K).contains(&n) {
        bail!(
            "--max-hypotheses {n}: expected 1 to {} (the locator returns at most that many)",
            locate::MAX_TOP_K
        );
    }
    Ok(())
}

fn parse_point(s: &str, what: &str) -> Result<Point3<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{what} {s:?}: expected x,y,z in metres"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Point3::new(*x, *y, *z)),
        _ => bail!("{what} {s:?}: expected three finite numbers x,y,z"),
    }
}

pub fn run_executive(args: &ExecutiveArgs) -> Result<()> {
    let url = args
        .lcm_url
        .clone()
        .or_else(|| std::env::var("LCM_DEFAULT_URL").ok())
        .unwrap_or_else(|| lcm::DEFAULT_URL.to_string());
    if url.starts_with("udpm://") && !launch::in_netns() {
        bail!("refusing to open {url} outside a private network namespace: run it under `stair netns -- ...` or `stair launch`");
    }
    let mut cfg = ExecutiveConfig {
        robot: args.robot.clone(),
        hold_seconds: args.hold,
        retries: args.retries,
        recentre_tries: args.recentre_tries,
        choice: match &args.most_accessible_in {
            Some(scene) => GraspChoice::MostAccessible {
                scene: scene.clone(),
            },
            None => GraspChoice::BestScore,
        },
        lockstep: args.lockstep,
        camera: args.camera.clone(),
        ..ExecutiveConfig::default()
    };
    if args.recentre_tries > nodes::executive::MAX_RECENTRE_TRIES {
        bail!(
            "--recentre-tries {}: expected 0 to {} (the fingers turned, then the centre towards each finger)",
            args.recentre_tries,
            nodes::executive::MAX_RECENTRE_TRIES
        );
    }
    if let Some(n) = args.max_hypotheses {
        check_max_hypotheses(n)?;
        cfg.max_hypotheses = n as i32;
    }
    if let Some(v) = args.views {
        cfg.views = v;
    }
    if let Some(d) = args.view_distance {
        if !(d.is_finite() && d > 0.0) {
            bail!("--view-distance {d}: expected a distance > 0 m");
        }
        cfg.view_distance = d;
    }
    if let Some(p) = &args.look_at {
        cfg.look_at = parse_point(p, "--look-at")?;
    }
    if let Some(p) = &args.put_away_at {
        cfg.put_away_at = Some(parse_point(p, "--put-away-at")?);
    }
    cfg.image_timeout = seconds(args.image_timeout, "--image-timeout", cfg.image_timeout)?;
    cfg.locate_timeout = seconds(args.locate_timeout, "--locate-timeout", cfg.locate_timeout)?;
    cfg.plan_timeout = seconds(args.plan_timeout, "--plan-timeout", cfg.plan_timeout)?;
    let lcm = Lcm::new(&url)?;
    let stop = launch::stop_flag();
    let stats = nodes::executive::run_executive(&lcm, cfg, stop)?;
    tracing::info!(
        "executive: {} requests, {} succeeded, {} failed",
        stats.requests,
        stats.succeeded,
        stats.failed
    );
    Ok(())
}

#[derive(clap::Args, Clone, Debug, PartialEq)]
pub struct DemoArgs {
    /// Robot: stair1 or stair2.
    #[arg(long, default_value = "stair1")]
    robot: String,
    /// Object to pick: a class name or an .obj/.stl file (default: the five
    /// training classes in turn, then the novel objects; in the dishwasher,
    /// Table 2's plate, bowl, mug and wine glass in the rack's middle slot,
    /// two other items beside it, unloaded one by one).
    #[arg(long)]
    object: Option<String>,
    /// Picks to perform.
    #[arg(long, default_value_t = 5)]
    trials: usize,
    /// The camera the stack looks with (default: in the dishwasher the
    /// robot's stereo camera, as Sec. 4's STAIR 1 used its Bumblebee there;
    /// else the robot's first camera, STAIR 1's wrist webcam).
    #[arg(long)]
    camera: Option<String>,
    /// Wrist-camera views the executive triangulates from (STAIR 1; at
    /// least 2, default the executive's).
    #[arg(long)]
    views: Option<usize>,
    /// Distance from the tool to the work point at a wrist-camera viewpoint,
    /// metres (STAIR 1; default the executive's).
    #[arg(long)]
    view_distance: Option<f64>,
    /// Hypotheses the executive tries after a failed grasp (default the
    /// executive's).
    #[arg(long)]
    retries: Option<usize>,
    /// Grasps the executive tries after one came down on the object with a
    /// finger: turned, then moved towards each finger (0 to 3; default
    /// the executive's).
    #[arg(long)]
    recentre_tries: Option<usize>,
    /// Hypotheses the executive asks the locator for (1 to 100; default
    /// 5, and 15 in the dishwasher, where the best few often lie on the
    /// rack's wires, out of any hand's reach).
    #[arg(long)]
    max_hypotheses: Option<usize>,
    /// Seed of the first trial's scene (trial k uses seed + k).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Scene: table, boxes, dishwasher.
    #[arg(long, default_value = "table")]
    scene: String,
    /// Where snapshots and report.json go.
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
    /// Seconds of simulated time the lifted object must stay in the hand.
    #[arg(long, default_value_t = 30.0)]
    hold: f64,
    /// Grasp model for the detector (default: `config/models/default.json`;
    /// in the dishwasher, `config/models/dishwasher-stereo.json`, trained
    /// also on rack images with the stereo depth features as Sec. 6.3's
    /// was, and for a camera without stereo `config/models/dishwasher.json`).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Wall-clock seconds a pick may take before it counts as timed out.
    #[arg(long, default_value_t = 300.0)]
    pick_timeout: f64,
    /// Record every message on the bus to this LCM log with Debian's
    /// lcm-logger (overwritten if it exists); `stair replay FILE` checks it.
    #[arg(long, value_name = "FILE.lcm")]
    record: Option<PathBuf>,
    /// Name the object's class in each pick request, so that the detector
    /// uses that class's model (Sec. 6.4); a novel object or a mesh file has
    /// none and gets the general model.
    #[arg(long)]
    class_specific: bool,
    /// Let the simulator run ahead of the stack instead of in lockstep with
    /// the executive (the default: the world waits while the stack thinks,
    /// so the same seed gives the same picks on any machine). Free-running,
    /// frames render on their own thread and are skipped while it is busy,
    /// as a real camera's rate limits it, and the picks vary run to run.
    #[arg(long)]
    free_running: bool,
}

impl DemoArgs {
    /// The detector's model: `--model`, or the default for the scene and
    /// the `camera` the stack looks with.
    fn model(&self, camera: &kinematics::CameraConfig) -> PathBuf {
        self.model.clone().unwrap_or_else(|| {
            PathBuf::from(match (self.scene.as_str(), camera.stereo) {
                ("dishwasher", true) => DISHWASHER_STEREO_MODEL,
                ("dishwasher", false) => DISHWASHER_MODEL,
                _ => DEFAULT_MODEL,
            })
        })
    }

    fn to_argv(&self) -> Vec<String> {
        let mut v = vec![
            "demo".to_string(),
            "--robot".into(),
            self.robot.clone(),
            "--trials".into(),
            self.trials.to_string(),
            "--seed".into(),
            self.seed.to_string(),
            "--scene".into(),
            self.scene.clone(),
            "--out".into(),
            self.out.display().to_string(),
            "--hold".into(),
            self.hold.to_string(),
            "--pick-timeout".into(),
            self.pick_timeout.to_string(),
        ];
        if let Some(m) = &self.model {
            v.extend(["--model".into(), m.display().to_string()]);
        }
        if let Some(o) = &self.object {
            v.push("--object".into());
            v.push(o.clone());
        }
        if let Some(c) = &self.camera {
            v.extend(["--camera".into(), c.clone()]);
        }
        if let Some(r) = &self.record {
            v.push("--record".into());
            v.push(r.display().to_string());
        }
        if self.class_specific {
            v.push("--class-specific".into());
        }
        if let Some(n) = self.views {
            v.push("--views".into());
            v.push(n.to_string());
        }
        if let Some(d) = self.view_distance {
            v.push("--view-distance".into());
            v.push(d.to_string());
        }
        if let Some(n) = self.retries {
            v.push("--retries".into());
            v.push(n.to_string());
        }
        if let Some(n) = self.recentre_tries {
            v.push("--recentre-tries".into());
            v.push(n.to_string());
        }
        if let Some(n) = self.max_hypotheses {
            v.push("--max-hypotheses".into());
            v.push(n.to_string());
        }
        if self.free_running {
            v.push("--free-running".into());
        }
        v
    }
}

/// Hypotheses the executive asks for in a rack. With STAIR 2's fixed
/// camera every pick of a rack sees the same image while nothing moves,
/// and the best five often lie on the wires, where no hand fits: over
/// `stair demo [--robot stair2] --scene dishwasher --trials 4 --hold 5`,
/// seeds 200 and 300, 15 picked 4 of 24 on STAIR 2 (1 with five) and 5
/// of 24 on STAIR 1 (4).
const DISHWASHER_HYPOTHESES: usize = 15;

/// The camera the stack looks with in `scene`: `requested`, else in the
/// dishwasher the robot's stereo camera if it has one (Sec. 4: STAIR 1
/// "used the webcam in the experiments on grasping novel objects, and the
/// Bumblebee stereo camera in the experiments on unloading items from
/// dishwashers"), else the robot's first camera.
pub(crate) fn scene_camera(
    robot: &Robot,
    scene: &str,
    requested: Option<&str>,
) -> Result<kinematics::CameraConfig> {
    let cameras = &robot.config().cameras;
    let found = match requested {
        Some(name) => cameras.iter().find(|c| c.name == name),
        None if scene == "dishwasher" => cameras
            .iter()
            .find(|c| c.stereo)
            .or_else(|| cameras.first()),
        None => cameras.first(),
    };
    found.cloned().with_context(|| {
        let names: Vec<&str> = cameras.iter().map(|c| c.name.as_str()).collect();
        match requested {
            Some(name) => format!(
                "--camera {name}: robot {} has no such camera (it has {})",
                robot.name(),
                names.join(", ")
            ),
            None => format!("robot {} has no camera", robot.name()),
        }
    })
}

/// Where the demo's executive points the wrist camera: the object's place
/// on the table, 3 cm up (the rack images look there too).
pub(crate) fn demo_look_at(robot: &Robot) -> Point3<f64> {
    let [x, y] = sim::world::default_object_xy(robot);
    Point3::new(x, y, robot.config().table.top_z + 0.03)
}

/// The general and class-specific models of the table scenes.
const DEFAULT_MODEL: &str = "config/models/default.json";
/// The model for racks: the table scenes plus rack images (Sec. 6.3),
/// `config/models/README.md` says how it is made.
const DISHWASHER_MODEL: &str = "config/models/dishwasher.json";
/// The model for racks seen by a stereo camera (STAIR 2): the same images
/// with the depth features of Sec. 3.3, as Sec. 6.3's had.
const DISHWASHER_STEREO_MODEL: &str = "config/models/dishwasher-stereo.json";

/// Ground truth messages the demo keeps queued between polls.
const TRUTH_QUEUE: usize = 4096;

/// The simulated camera's frame rate in lockstep. Every frame is rendered
/// (and detected) then, none skipped, and frames are what a simulated
/// second costs: at the simulator's default 5 Hz a pick took 20-28 s wall
/// against 4-8 s free-running. The executive waits for the first frame
/// after the arm arrives, so 1 Hz costs it under a simulated second a view.
const LOCKSTEP_CAMERA_HZ: f64 = 1.0;

/// One trial's outcome.
struct Trial {
    object: String,
    seed: u64,
    outcome: i8,
    message: String,
    /// Distance from the attempted grasp point to the nearest labelled
    /// grasp segment, metres (None when no grasp was attempted).
    error: Option<f64>,
    /// Distance from the attempted grasp point to the nearest label's grasp
    /// region (its part's surface plus the gripper's compliance), metres:
    /// the paper's Table 1 measure.
    region_error: Option<f64>,
    /// The attempted grasp point less the nearest labelled point, base
    /// frame, metres: which way the error lies (z: too high or too low).
    offset: Option<Vector3<f64>>,
    /// How far the attempted closing direction is from that label's,
    /// radians (None without a grasp, or where the label closes vertically).
    closing_error: Option<f64>,
    /// The simulator's judgement: lifted and in the hand at the end.
    lifted: bool,
    /// How far the object rose from its resting pose, metres (the lifted
    /// one's, else the target's).
    rise: Option<f64>,
    /// The ground truth's name of the object lifted, if any (in a rack it
    /// may be another item than the target).
    picked: Option<String>,
    duration: f64,
    stages: Stages,
}

impl Trial {
    /// The pick succeeded: the executive says so and the simulator saw the
    /// object lifted and held (Sec. 6.2's criterion).
    fn picked_up(&self) -> bool {
        self.outcome == pick_result_t::OUTCOME_SUCCEEDED && self.lifted
    }
}

/// Wall time of each stage of a pick, seconds, as seen on the bus: from the
/// pick request to the locate request (moving to the viewpoints and taking
/// the images), to the hypotheses (detection of the last views and the
/// counting algorithm), the planner's replies (summed over attempts), and
/// the rest (executing, closing, lifting, the hold, retries).
#[derive(Debug, Clone, Default, PartialEq)]
/// Per object of the scene, the longest time it was held lifted: in the
/// hand and more than [`HoldWatch::LIFTED`] above where it started, in
/// simulated time (the ground truth's utime), as Sec. 6 judges a pick.
struct HoldWatch {
    names: Vec<String>,
    start_z: Vec<Option<f64>>,
    since: Vec<Option<i64>>,
    longest: Vec<f64>,
    last_rise: Vec<Option<f64>>,
    best_rise: Vec<Option<f64>>,
}

impl HoldWatch {
    /// Rise that counts as lifted, metres (the paper lifts about 0.3 m).
    const LIFTED: f64 = 0.2;

    fn new(first: &sim_ground_truth_t) -> Self {
        let n = first.objects.len();
        Self {
            names: first.objects.iter().map(|o| o.name.clone()).collect(),
            start_z: first
                .objects
                .iter()
                .map(|o| camera::pose_from_lcm(&o.pose).ok().map(|p| p.translation.z))
                .collect(),
            since: vec![None; n],
            longest: vec![0.0; n],
            last_rise: vec![None; n],
            best_rise: vec![None; n],
        }
    }

    fn observe(&mut self, t: &sim_ground_truth_t) {
        for (i, o) in t.objects.iter().enumerate().take(self.names.len()) {
            let rise = match (self.start_z[i], camera::pose_from_lcm(&o.pose)) {
                (Some(z0), Ok(p)) => Some(p.translation.z - z0),
                _ => None,
            };
            self.last_rise[i] = rise;
            if o.in_hand && rise.is_some_and(|r| r > Self::LIFTED) {
                let since = *self.since[i].get_or_insert(t.utime);
                let held = (t.utime - since) as f64 * 1e-6;
                self.longest[i] = self.longest[i].max(held);
                let r = rise.unwrap_or(0.0);
                self.best_rise[i] = Some(self.best_rise[i].map_or(r, |b| b.max(r)));
            } else {
                self.since[i] = None;
            }
        }
    }

    /// The object held lifted longest and for how long, seconds, if any was.
    fn longest(&self) -> Option<(usize, f64)> {
        self.longest
            .iter()
            .copied()
            .enumerate()
            .filter(|&(_, s)| s > 0.0)
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// How far object `i` rose: the most while held, else where it is now.
    fn rise(&self, i: usize) -> Option<f64> {
        self.best_rise
            .get(i)
            .copied()
            .flatten()
            .or(self.last_rise.get(i).copied().flatten())
    }

    fn name(&self, i: usize) -> Option<String> {
        self.names.get(i).cloned()
    }
}

struct Stages {
    views: Option<f64>,
    locate: Option<f64>,
    plan: Option<f64>,
    execute: Option<f64>,
}

impl Stages {
    fn describe(&self) -> String {
        let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.1} s"));
        format!(
            "views {}, detect+locate {}, plan {}, execute+hold {}",
            f(self.views),
            f(self.locate),
            f(self.plan),
            f(self.execute)
        )
    }
}

/// Watches the stack's request and reply channels to time a pick's stages.
/// Each message is timed by when liblcm received it (`recv_utime`), not by
/// when the demo's loop next looks: that loop waits up to 200 ms for the
/// pick result, and a locate or a plan shorter than that used to read as
/// 0.0 s with its time counted in the stage before.
struct StageWatch {
    locate: lcm::Subscription<locate_request_t>,
    hypotheses: lcm::Subscription<grasp_hypotheses_t>,
    plan_request: lcm::Subscription<plan_request_t>,
    plan_result: lcm::Subscription<plan_result_t>,
    start: Instant,
    /// `start` on liblcm's clock (microseconds since the Unix epoch).
    start_utime: i64,
    request_id: i64,
    located_at: Option<i64>,
    hypotheses_at: Option<i64>,
    plan_sent: Option<i64>,
    planning: f64,
}

fn wall_utime() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as i64)
}

impl StageWatch {
    fn new(lcm: &Lcm, channels: &StackChannels) -> Result<Self> {
        let quote = nodes::executive::regex_quote;
        Ok(Self {
            locate: lcm.subscribe(&quote(&channels.locate_request), 8)?,
            hypotheses: lcm.subscribe(&quote(&channels.hypotheses), 8)?,
            plan_request: lcm.subscribe(&quote(&channels.plan_request), 8)?,
            plan_result: lcm.subscribe(&quote(&channels.plan_result), 8)?,
            start: Instant::now(),
            start_utime: wall_utime(),
            request_id: -1,
            located_at: None,
            hypotheses_at: None,
            plan_sent: None,
            planning: 0.0,
        })
    }

    fn begin(&mut self, request_id: i64) {
        while self.locate.try_recv().is_some() {}
        while self.hypotheses.try_recv().is_some() {}
        while self.plan_request.try_recv().is_some() {}
        while self.plan_result.try_recv().is_some() {}
        self.start = Instant::now();
        self.start_utime = wall_utime();
        self.request_id = request_id;
        self.located_at = None;
        self.hypotheses_at = None;
        self.plan_sent = None;
        self.planning = 0.0;
    }

    /// Takes note of what arrived (messages are handled by the caller's
    /// `recv_timeout` on the same LCM instance).
    fn poll(&mut self) {
        let id = self.request_id;
        while let Some(m) = self.locate.try_recv() {
            if let Ok(m) = m {
                if m.message.request_id == id && self.located_at.is_none() {
                    self.located_at = Some(m.recv_utime);
                }
            }
        }
        while let Some(m) = self.hypotheses.try_recv() {
            if let Ok(m) = m {
                if m.message.request_id == id && self.hypotheses_at.is_none() {
                    self.hypotheses_at = Some(m.recv_utime);
                }
            }
        }
        // Requests and results in arrival order: a retry's request may
        // arrive in the same poll as the previous result.
        let mut events: Vec<(i64, bool)> = Vec::new();
        while let Some(m) = self.plan_request.try_recv() {
            if let Ok(m) = m {
                if m.message.request_id == id {
                    events.push((m.recv_utime, true));
                }
            }
        }
        while let Some(m) = self.plan_result.try_recv() {
            if let Ok(m) = m {
                if m.message.request_id == id {
                    events.push((m.recv_utime, false));
                }
            }
        }
        events.sort_by_key(|&(t, is_request)| (t, !is_request));
        for (t, is_request) in events {
            if is_request {
                self.plan_sent = Some(t);
            } else if let Some(sent) = self.plan_sent.take() {
                self.planning += seconds_between(sent, t);
            }
        }
    }

    fn stages(&self, total: f64) -> Stages {
        let views = self
            .located_at
            .map(|t| seconds_between(self.start_utime, t));
        let locate = match (self.located_at, self.hypotheses_at) {
            (Some(a), Some(b)) => Some(seconds_between(a, b)),
            _ => None,
        };
        let plan = (self.planning > 0.0).then_some(self.planning);
        let execute =
            plan.map(|p| (total - views.unwrap_or(0.0) - locate.unwrap_or(0.0) - p).max(0.0));
        Stages {
            views,
            locate,
            plan,
            execute,
        }
    }
}

/// Seconds from `a` to `b` (microsecond stamps), never negative.
fn seconds_between(a: i64, b: i64) -> f64 {
    (b.saturating_sub(a)).max(0) as f64 * 1e-6
}

/// The outcome as report.json names it: one identifier per
/// `pick_result_t` outcome (the log line shows it with spaces).
fn outcome_name(o: i8) -> &'static str {
    match o {
        pick_result_t::OUTCOME_SUCCEEDED => "succeeded",
        pick_result_t::OUTCOME_NO_GRASP_FOUND => "no_grasp_found",
        pick_result_t::OUTCOME_UNREACHABLE => "unreachable",
        pick_result_t::OUTCOME_PLANNING_FAILED => "planning_failed",
        pick_result_t::OUTCOME_SLIPPED => "slipped",
        pick_result_t::OUTCOME_TIMED_OUT => "timed_out",
        _ => "fault",
    }
}

fn object_for_trial(args: &DemoArgs, k: usize) -> String {
    if let Some(o) = &args.object {
        return o.clone();
    }
    if args.scene == "dishwasher" {
        // Table 2's classes, one in the rack's middle slot per trial.
        let rack = ["plate", "bowl", "mug", "wine-glass"];
        return rack[k % rack.len()].to_string();
    }
    let mut names: Vec<&str> = objects::ObjectClass::TRAINING
        .iter()
        .map(|c| c.name())
        .collect();
    names.extend(objects::ObjectClass::novel().map(|c| c.name()));
    names[k % names.len()].to_string()
}

/// Debian's `lcm-logger` recording the bus while the demo runs, stopped
/// with SIGINT (it then writes out what it holds and closes the file).
struct Recorder {
    child: Option<std::process::Child>,
    path: PathBuf,
}

/// `lcm-logger`'s path, or an error naming the package that has it.
fn find_lcm_logger() -> Result<PathBuf> {
    std::env::var_os("PATH")
        .and_then(|p| {
            std::env::split_paths(&p)
                .map(|d| d.join("lcm-logger"))
                .find(|f| f.is_file())
        })
        .context(
            "--record needs Debian's lcm-logger, which is not on PATH: install the liblcm-bin \
             package (apt-get install liblcm-bin, or bash tests/setup.sh)",
        )
}

impl Recorder {
    fn start(path: &std::path::Path, url: &str) -> Result<Self> {
        use std::io::BufRead;
        let exe = find_lcm_logger()?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("creating {} for the log", dir.display()))?;
        }
        // A stale file would look like a log from this run.
        match std::fs::remove_file(path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e).with_context(|| format!("replacing {}", path.display())),
        }
        // Debian 1.3.1's lcm-logger takes the URL only as --lcm-url=URL.
        let mut child = std::process::Command::new(&exe)
            .arg("-q")
            .arg("-f")
            .arg(format!("--lcm-url={url}"))
            .arg(path)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        for stream in [
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
            child
                .stderr
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        ]
        .into_iter()
        .flatten()
        {
            std::thread::spawn(move || {
                for line in std::io::BufReader::new(stream)
                    .lines()
                    .map_while(Result::ok)
                {
                    eprintln!("[lcm-logger] {line}");
                }
            });
        }
        let mut rec = Self {
            child: Some(child),
            path: path.to_path_buf(),
        };
        // It creates the file just before it subscribes; the nodes start
        // after both (nothing of interest is sent before the first trial).
        let deadline = Instant::now() + Duration::from_secs(10);
        while !path.exists() {
            rec.check()?;
            if Instant::now() > deadline {
                bail!("lcm-logger did not create {} within 10 s", path.display());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(300));
        rec.check()?;
        tracing::info!("demo: recording the bus to {}", path.display());
        Ok(rec)
    }

    /// Fails when the logger has exited.
    fn check(&mut self) -> Result<()> {
        if let Some(child) = &mut self.child {
            if let Some(status) = child.try_wait()? {
                self.child = None;
                bail!(
                    "the lcm-logger process exited ({status}); the log {} is incomplete; its \
                     output is above, prefixed [lcm-logger]",
                    self.path.display()
                );
            }
        }
        Ok(())
    }

    /// SIGINT, then up to 10 s for it to write out and close the log.
    fn stop(&mut self) -> Result<()> {
        let Some(mut child) = self.child.take() else {
            return Ok(());
        };
        // SAFETY: kill(2) on our own child's pid.
        unsafe {
            libc::kill(child.id() as libc::pid_t, libc::SIGINT);
        }
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(status) = child.try_wait()? {
                if !status.success() {
                    bail!(
                        "lcm-logger exited with {status} when stopped; the log {} may be incomplete",
                        self.path.display()
                    );
                }
                return Ok(());
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                bail!(
                    "lcm-logger did not stop within 10 s of SIGINT and was killed; the log {} may \
                     end in a cut event",
                    self.path.display()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // A demo that failed still leaves a complete log of what happened.
        if self.child.is_some() {
            match self.stop() {
                Ok(()) => eprintln!("demo: bus log (up to the failure): {}", self.path.display()),
                Err(e) => tracing::warn!("demo: {e:#}"),
            }
        }
    }
}

pub fn run_demo(args: &DemoArgs) -> Result<()> {
    let url = lcm::DEFAULT_URL.to_string();
    if args.record.is_some() {
        // Before anything starts, so that a missing tool fails at once.
        find_lcm_logger()?;
    }
    if launch::reexec_isolated_if_needed(&url, &args.to_argv())? {
        return Ok(());
    }
    if args.trials == 0 {
        bail!("--trials 0: nothing to do");
    }
    if let Some(n) = args.max_hypotheses {
        check_max_hypotheses(n)?;
    }
    let robot = Robot::load(&args.robot)?;
    let camera = scene_camera(&robot, &args.scene, args.camera.as_deref())?;
    let model = args.model(&camera);
    if !model.exists() {
        bail!(
            "the grasp model {} does not exist (run from the repository root, or pass --model)",
            model.display()
        );
    }
    check_the_world(&robot, args)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let look_at = {
        let p = demo_look_at(&robot);
        format!("{},{},{}", p.x, p.y, p.z)
    };
    let channels = StackChannels::default();
    let stop = launch::stop_flag();
    // Errors in the children's logs without anyhow's backtraces (panics
    // still get theirs when RUST_BACKTRACE asks for them).
    let env = vec![
        ("LCM_DEFAULT_URL".into(), url.clone()),
        ("RUST_LIB_BACKTRACE".into(), "0".into()),
    ];
    // Started first, so that the log has the nodes' first messages too.
    let mut recorder = args
        .record
        .as_deref()
        .map(|p| Recorder::start(p, &url))
        .transpose()?;
    let mut sup = Supervisor::new(env)?;
    // A node that dies here has a reason that a restart will not fix (a
    // bad model path, an unreachable view): the demo stops and says so.
    // Each node says when it has subscribed (a file), and no request goes
    // out before: a message sent before a node subscribes is lost, and a
    // node that starts slowly (the locator builds its height prior) would
    // miss the first pick's requests.
    let ready_dir = args.out.join("ready");
    std::fs::create_dir_all(&ready_dir)
        .with_context(|| format!("creating {}", ready_dir.display()))?;
    let mut ready = Vec::new();
    let mut node = |name: &str, mut args: Vec<String>| {
        let file = ready_dir.join(format!("{name}.ready"));
        let _ = std::fs::remove_file(&file);
        args.extend(["--ready-file".into(), file.display().to_string()]);
        ready.push((name.to_string(), file));
        ProcessSpec {
            name: name.into(),
            args,
            restart: false,
        }
    };
    sup.start(node(
        "detector",
        vec![
            "node".into(),
            "detector".into(),
            "--model".into(),
            model.display().to_string(),
            "--image-channel".into(),
            camera.channel.clone(),
            "--candidates-channel".into(),
            "GRASP_CANDIDATES".into(),
        ],
    ))?;
    let mut locator = vec!["node".into(), "locator".into()];
    if args.scene != "table" {
        // Rack items, and objects set on boxes, are not at the heights
        // where grasp points lie on a table.
        locator.push("--no-height-prior".into());
    }
    sup.start(node("locator", locator))?;
    sup.start(node(
        "planner",
        vec![
            "node".into(),
            "planner".into(),
            "--scene".into(),
            planner_scene(&args.scene).into(),
        ],
    ))?;
    let mut executive = vec![
        "node".into(),
        "executive".into(),
        "--robot".into(),
        args.robot.clone(),
        "--camera".into(),
        camera.name.clone(),
        "--look-at".into(),
        look_at,
        "--hold".into(),
        args.hold.to_string(),
    ];
    if let Some(v) = args.views {
        executive.extend(["--views".into(), v.to_string()]);
    }
    if let Some(d) = args.view_distance {
        executive.extend(["--view-distance".into(), d.to_string()]);
    }
    if let Some(r) = args.retries {
        executive.extend(["--retries".into(), r.to_string()]);
    }
    if let Some(r) = args.recentre_tries {
        executive.extend(["--recentre-tries".into(), r.to_string()]);
    }
    let max_hypotheses = args
        .max_hypotheses
        .or((args.scene == "dishwasher").then_some(DISHWASHER_HYPOTHESES));
    if let Some(n) = max_hypotheses {
        executive.extend(["--max-hypotheses".into(), n.to_string()]);
    }
    if !args.free_running {
        executive.push("--lockstep".into());
    }
    // A rack holds several items: Sec. 6.3 takes the most accessible, sets
    // it down on the table to the rack's right, and unloads the next.
    let unloading = args.scene == "dishwasher";
    if unloading {
        let (x0, y0) = planner::scenes::work_centre(&robot);
        let right = y0 - objects::fixtures::RACK_HALF_SIZE[1] - 0.12;
        let put_away = [x0 - 0.1, right, robot.config().table.top_z + 0.15];
        executive.extend([
            "--most-accessible-in".into(),
            "dishwasher".into(),
            "--put-away-at".into(),
            format!("{},{},{}", put_away[0], put_away[1], put_away[2]),
        ]);
    }
    sup.start(ProcessSpec {
        name: "executive".into(),
        args: executive,
        restart: false,
    })?;
    wait_ready(&mut sup, &ready)?;
    let _ = std::fs::remove_dir_all(&ready_dir);

    let lcm = Lcm::new(&url)?;
    let ch = robot.config().channels.clone();
    let results = lcm.subscribe::<pick_result_t>(&channels.pick_result, 8)?;
    // Room for every ground truth between two polls (50 per simulated
    // second, up to a few hundred a wall second free-running): the
    // simulator's judgement and the object's rise must see them all, or
    // they depend on which ones the queue kept.
    let truth = lcm.subscribe::<sim_ground_truth_t>(&ch.ground_truth, TRUTH_QUEUE)?;
    let status = lcm.subscribe::<arm_status_t>(&ch.arm_status, 4)?;
    let mut watch = StageWatch::new(&lcm, &channels)?;
    let mut trials = Vec::new();
    for k in 0..args.trials {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let object = object_for_trial(args, k);
        let seed = args.seed + k as u64;
        let dir = args.out.join(format!("trial-{k:02}-{object}"));
        std::fs::create_dir_all(&dir)?;
        eprintln!("demo: trial {k}: {object} (seed {seed})");
        let sim_name = format!("sim-{k}");
        let mut sim_args: Vec<String> = vec![
            "sim".into(),
            "--robot".into(),
            args.robot.clone(),
            "--scene".into(),
            args.scene.clone(),
            "--object".into(),
            object.clone(),
            "--seed".into(),
            seed.to_string(),
            "--snapshot-every".into(),
            "2".into(),
            "--snapshot-dir".into(),
            dir.display().to_string(),
            // The stack watches one camera; the others' frames would cost
            // rendering time and go unread.
            "--camera".into(),
            camera.name.clone(),
        ];
        if !args.free_running {
            sim_args.extend([
                "--lockstep".into(),
                "--camera-hz".into(),
                LOCKSTEP_CAMERA_HZ.to_string(),
            ]);
        }
        sup.start(ProcessSpec {
            name: sim_name.clone(),
            args: sim_args,
            restart: false,
        })?;
        // One pick per trial; in a rack, one per item, the scene changing
        // as items come out (Sec. 6.3).
        let labels = scene_labels(&robot, args, &object, seed);
        let picks = if unloading {
            objects::fixtures::RACK_SLOTS_Y.len()
        } else {
            1
        };
        // What this trial's simulator last said of its world.
        let mut latest_truth = None;
        for j in 0..picks {
            let label = if unloading {
                format!("trial {k} pick {j}")
            } else {
                format!("trial {k}")
            };
            let request_id = (k * picks + j) as i64 + 1;
            let trial = run_trial(
                &lcm,
                &mut sup,
                &status,
                &truth,
                &mut latest_truth,
                &results,
                &mut watch,
                args,
                &robot,
                &object,
                seed,
                &labels,
                request_id,
                &label,
            )?;
            eprintln!(
                "demo: {label}: {} ({}){}",
                outcome_name(trial.outcome).replace('_', " "),
                trial.message,
                trial.error.map_or(String::new(), |e| format!(
                    ", grasp point {:.1} cm from the label",
                    e * 100.0
                )) + &trial
                    .picked
                    .as_ref()
                    .map_or(String::new(), |p| format!(", the simulator saw {p} lifted"))
            );
            eprintln!(
                "demo: {label}: {:.1} s wall: {}",
                trial.duration,
                trial.stages.describe()
            );
            let faulted = trial.outcome == pick_result_t::OUTCOME_FAULT;
            trials.push(trial);
            // A faulted arm waits for its operator: no more picks here.
            if faulted || stop.load(Ordering::Relaxed) {
                break;
            }
        }
        sup.stop(&sim_name);
        // Ctrl-C reaches the logger too, which then ends cleanly.
        if let Some(r) = recorder.as_mut().filter(|_| !stop.load(Ordering::Relaxed)) {
            r.check()?;
        }
    }
    sup.stop_all();
    // After the nodes, so that their last messages are in the log.
    if let Some(r) = &mut recorder {
        r.stop()?;
    }
    report(args, &camera.name, &model, &trials)?;
    if let Some(r) = &recorder {
        let bytes = std::fs::metadata(&r.path).map_or(0, |m| m.len());
        println!(
            "bus log: {} ({:.1} MB); check it with `stair replay {}`",
            r.path.display(),
            bytes as f64 / 1e6,
            r.path.display()
        );
    }
    Ok(())
}

/// Keeps `t` as the latest ground truth if it is of the world built from
/// `seed` (not a previous trial's simulator's).
fn keep_if_this_world(latest: &mut Option<sim_ground_truth_t>, seed: u64, t: sim_ground_truth_t) {
    if t.seed == seed as i64 {
        *latest = Some(t);
    }
}

#[allow(clippy::too_many_arguments)]
fn run_trial(
    lcm: &Lcm,
    sup: &mut Supervisor,
    status: &lcm::Subscription<arm_status_t>,
    truth: &lcm::Subscription<sim_ground_truth_t>,
    latest_truth: &mut Option<sim_ground_truth_t>,
    results: &lcm::Subscription<pick_result_t>,
    watch: &mut StageWatch,
    args: &DemoArgs,
    robot: &Robot,
    object: &str,
    seed: u64,
    labels: &[Vec<GraspLabel>],
    request_id: i64,
    label: &str,
) -> Result<Trial> {
    // Forget what the previous trial's simulator said; keep the latest word
    // of this one's. In lockstep a simulator says nothing more until the
    // executive moves the arm, so between two picks from a rack that word
    // is the world the next pick starts from.
    while status.try_recv().is_some() {}
    while let Some(t) = truth.try_recv() {
        if let Ok(t) = t {
            keep_if_this_world(latest_truth, seed, t.message);
        }
    }
    let started = Instant::now();
    // The simulator is up when it reports the arm and the object.
    let deadline = Instant::now() + Duration::from_secs(120);
    while latest_truth.is_none() {
        if Instant::now() > deadline {
            bail!(
                "{label}: the simulator sent no ground truth on {} within 120 s",
                robot.config().channels.ground_truth
            );
        }
        // A simulator that exited (a world it could not build) says so in
        // its log; no need to wait the full time for it.
        check_processes(sup)?;
        if let Some(Ok(t)) = truth.recv_timeout(lcm, Duration::from_millis(200))? {
            keep_if_this_world(latest_truth, seed, t.message);
        }
    }
    // Free-running, let the object settle before taking its starting pose
    // (in lockstep nothing moves before the request).
    let settle = Instant::now() + Duration::from_millis(500);
    while Instant::now() < settle {
        if let Some(Ok(t)) = truth.recv_timeout(lcm, Duration::from_millis(50))? {
            keep_if_this_world(latest_truth, seed, t.message);
        }
    }
    let first_truth = latest_truth.clone().expect("the loop above ends with one");
    watch.begin(request_id);
    lcm.publish(
        "PICK_REQUEST",
        &pick_request_t {
            utime: 0,
            request_id,
            robot: robot.name().to_string(),
            object_class: match object.parse::<sim::ObjectSpec>() {
                Ok(sim::ObjectSpec::Class(c)) if args.class_specific => c.name().to_string(),
                _ => String::new(),
            },
        },
    )?;
    let mut held = HoldWatch::new(&first_truth);
    let deadline = Instant::now() + Duration::from_secs_f64(args.pick_timeout);
    let result = loop {
        while let Some(Ok(t)) = truth.try_recv() {
            held.observe(&t.message);
            keep_if_this_world(latest_truth, seed, t.message);
        }
        if Instant::now() > deadline {
            break None;
        }
        check_processes(sup)?;
        let got = results.recv_timeout(lcm, Duration::from_millis(200))?;
        watch.poll();
        match got {
            Some(Ok(r)) if r.message.request_id == request_id => break Some(r.message),
            _ => {}
        }
    };
    while let Some(Ok(t)) = truth.try_recv() {
        held.observe(&t.message);
        keep_if_this_world(latest_truth, seed, t.message);
    }
    // The simulator's judgement (Sec. 6): lifted by about 1 ft and held for
    // the hold time. With several objects (a rack) the executive may take
    // any of them, and may set it down afterwards (unloading).
    let picked = held.longest().filter(|&(_, s)| s >= 0.9 * args.hold);
    let lifted = result.is_some() && picked.is_some();
    let rise = held.rise(picked.map_or(0, |(i, _)| i));
    let mut region_error = None;
    let nearest = match &result {
        Some(r) if r.grasp.position.iter().all(|c| c.is_finite()) => {
            let poses: Vec<Option<Isometry3<f64>>> = first_truth
                .objects
                .iter()
                .map(|o| camera::pose_from_lcm(&o.pose).ok())
                .collect();
            let point = Point3::from(r.grasp.position);
            region_error = placed_labels(labels, &poses)
                .map(|(_, l)| l.distance_from_region(&point))
                .min_by(f64::total_cmp);
            label_error(labels, &poses, &point)
                .map(|(d, i, label)| (d, i, label.horizontal_closing_error(r.grasp.wrist_angle)))
        }
        _ => None,
    };
    let offset = nearest.map(|(d, _, _)| d);
    let error = offset.map(|d| d.norm());
    let closing_error = nearest.and_then(|(_, _, c)| c);
    let nearest = nearest.map(|(d, i, _)| (d, i));
    // In a rack the row goes to the item the pick was for: the one lifted,
    // else the one whose labels the grasp point was nearest.
    let attempted = match (args.scene.as_str(), picked, nearest) {
        ("dishwasher", Some((i, _)), _) | ("dishwasher", None, Some((_, i))) => held.name(i),
        _ => None,
    }
    .unwrap_or_else(|| object.to_string());
    let (outcome, message) = match result {
        Some(r) => (r.outcome, r.message),
        None => (
            pick_result_t::OUTCOME_TIMED_OUT,
            format!(
                "no pick_result_t within {:.0} s: is the executive running?",
                args.pick_timeout
            ),
        ),
    };
    let duration = started.elapsed().as_secs_f64();
    // Timed from the request, not from the simulator's start.
    let stages = watch.stages(watch.start.elapsed().as_secs_f64());
    Ok(Trial {
        object: attempted,
        seed,
        outcome,
        message,
        error,
        region_error,
        offset,
        closing_error,
        lifted,
        rise,
        picked: picked.and_then(|(i, _)| held.name(i)),
        duration,
        stages,
    })
}

/// Waits for every node's ready file, failing on a node that exits first or
/// is not ready within [`NODE_READY_TIMEOUT_S`], naming it.
fn wait_ready(sup: &mut Supervisor, ready: &[(String, std::path::PathBuf)]) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs_f64(NODE_READY_TIMEOUT_S);
    for (name, file) in ready {
        while !file.exists() {
            check_processes(sup)?;
            if Instant::now() > deadline {
                bail!(
                    "the {name} node did not subscribe within {NODE_READY_TIMEOUT_S:.0} s \
                     (no {}); its log is above, prefixed [{name}]",
                    file.display()
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    Ok(())
}

/// The planner's world for a demo scene. The boxes that raise an object
/// (Sec. 6.2) stand where the robot does not know, like the object, so the
/// planner sees only the table; a rack is known furniture.
fn planner_scene(scene: &str) -> &str {
    match scene {
        "boxes" => "table",
        other => other,
    }
}

/// How long the nodes get to load their models and subscribe.
const NODE_READY_TIMEOUT_S: f64 = 120.0;

/// Builds the first trial's world as its simulator will, so that an
/// unknown scene or object, or a mesh file that is missing or unreadable,
/// is an error before any process starts (the simulator would exit with it
/// and leave the demo waiting for its first word).
fn check_the_world(robot: &Robot, args: &DemoArgs) -> Result<()> {
    let scene = args
        .scene
        .parse::<sim::SceneKind>()
        .with_context(|| format!("--scene {}", args.scene))?;
    let object = object_for_trial(args, 0);
    let spec = object
        .parse::<sim::ObjectSpec>()
        .with_context(|| format!("--object {object}"))?;
    sim::world::World::build(
        robot,
        &sim::world::WorldOptions::new(scene, spec, args.seed),
    )
    .with_context(|| format!("building the {} scene with {object}", args.scene))?;
    Ok(())
}

/// Fails when a process of the stack has exited, naming it.
fn check_processes(sup: &mut Supervisor) -> Result<()> {
    if let Some((name, status)) = sup.poll()?.into_iter().next() {
        bail!("the {name} process exited ({status}); its log is above, prefixed [{name}]");
    }
    Ok(())
}

/// The grasp labels of every object of a trial's scene (the target, and in
/// a rack the other items), in their model frames, in the world's order,
/// which is the ground truth's; built once per trial from the same options
/// as the trial's simulator, so the same models.
fn scene_labels(robot: &Robot, args: &DemoArgs, object: &str, seed: u64) -> Vec<Vec<GraspLabel>> {
    let (Ok(spec), Ok(scene)) = (
        object.parse::<sim::ObjectSpec>(),
        args.scene.parse::<sim::SceneKind>(),
    ) else {
        return Vec::new();
    };
    match sim::world::World::build(robot, &sim::world::WorldOptions::new(scene, spec, seed)) {
        Ok(world) => world.objects.into_iter().map(|o| o.model.grasps).collect(),
        Err(e) => {
            tracing::warn!("demo: cannot rebuild the scene's objects for the error: {e}");
            Vec::new()
        }
    }
}

/// Every object's labels (`labels`, per object) placed at its pose in
/// `poses`, with the object's index.
fn placed_labels<'a>(
    labels: &'a [Vec<GraspLabel>],
    poses: &'a [Option<Isometry3<f64>>],
) -> impl Iterator<Item = (usize, GraspLabel)> + 'a {
    labels
        .iter()
        .zip(poses)
        .enumerate()
        .filter_map(|(i, (l, pose))| Some((i, l, (*pose)?)))
        .flat_map(|(i, l, pose)| l.iter().map(move |g| (i, g.transformed(&pose))))
}

/// The offset of `point` from the nearest labelled segment (of `labels`
/// placed at `poses`), that object's index, and the label placed there.
fn label_error(
    labels: &[Vec<GraspLabel>],
    poses: &[Option<Isometry3<f64>>],
    point: &Point3<f64>,
) -> Option<(Vector3<f64>, usize, GraspLabel)> {
    placed_labels(labels, poses)
        .map(|(i, placed)| (placed.offset_from_axis(point), i, placed))
        .min_by(|a, b| a.0.norm().total_cmp(&b.0.norm()))
}

/// The picks and mean errors over a set of trials: one row of a summary.
struct Tally {
    trials: usize,
    picked: usize,
    /// Mean distance to the grasp region (the paper's measure), cm.
    region_mean_cm: Option<f64>,
    /// Mean distance to the labels' axes, cm.
    axis_mean_cm: Option<f64>,
}

impl Tally {
    /// `None` for no trials, so that an empty group prints no row.
    fn of<'a>(trials: impl Iterator<Item = &'a Trial>) -> Option<Tally> {
        let ts: Vec<&Trial> = trials.collect();
        if ts.is_empty() {
            return None;
        }
        let region: Vec<f64> = ts.iter().filter_map(|t| t.region_error).collect();
        let axis: Vec<f64> = ts.iter().filter_map(|t| t.error).collect();
        Some(Tally {
            trials: ts.len(),
            picked: ts.iter().filter(|t| t.picked_up()).count(),
            region_mean_cm: mean_cm(&region),
            axis_mean_cm: mean_cm(&axis),
        })
    }

    fn success_percent(&self) -> f64 {
        100.0 * self.picked as f64 / self.trials as f64
    }
}

/// The mean of distances in metres, in cm; `None` for none.
fn mean_cm(metres: &[f64]) -> Option<f64> {
    (!metres.is_empty()).then(|| metres.iter().sum::<f64>() / metres.len() as f64 * 100.0)
}

/// Prints the tables and writes `report.json`; `camera` and `model` are
/// what the stack looked with.
fn report(args: &DemoArgs, camera: &str, model: &Path, trials: &[Trial]) -> Result<()> {
    let mut objects: Vec<&str> = Vec::new();
    for t in trials {
        if !objects.contains(&t.object.as_str()) {
            objects.push(&t.object);
        }
    }
    println!();
    println!(
        "{:<16} {:>6} {:>14} {:>16} {:>12} {:>10} {:>13}",
        "object",
        "trials",
        "mean error cm",
        "to label's axis",
        "success %",
        "sim lifted",
        "closing <30°"
    );
    let text = |m: Option<f64>| m.map_or("-".to_string(), |m| format!("{m:.2}"));
    let mut rows = Vec::new();
    for o in &objects {
        let ts: Vec<&Trial> = trials.iter().filter(|t| t.object == *o).collect();
        let Some(tally) = Tally::of(ts.iter().copied()) else {
            continue;
        };
        let lifted = ts.iter().filter(|t| t.lifted).count();
        // The Appendix's requirement on orientation: within 30 degrees.
        let judged: Vec<f64> = ts.iter().filter_map(|t| t.closing_error).collect();
        let within = judged.iter().filter(|e| **e <= 30f64.to_radians()).count();
        println!(
            "{:<16} {:>6} {:>14} {:>16} {:>12.0} {:>10} {:>13}",
            o,
            tally.trials,
            text(tally.region_mean_cm),
            text(tally.axis_mean_cm),
            tally.success_percent(),
            lifted,
            if judged.is_empty() {
                "-".to_string()
            } else {
                format!("{within}/{}", judged.len())
            }
        );
        rows.push(json!({"object": o, "trials": tally.trials, "mean_error_cm": tally.region_mean_cm, "mean_axis_error_cm": tally.axis_mean_cm, "succeeded": tally.picked, "sim_lifted": lifted, "closing_within_30_deg": within, "closing_judged": judged.len()}));
    }
    // The paper's two summary figures (Sec. 6.2): similar-to-training and
    // novel objects.
    let is_training = |name: &str| {
        name.parse::<objects::ObjectClass>()
            .is_ok_and(|c| c.is_training())
    };
    let mut groups = Vec::new();
    for (group, wanted) in [("training classes", true), ("novel objects", false)] {
        let Some(t) = Tally::of(trials.iter().filter(|t| is_training(&t.object) == wanted)) else {
            continue;
        };
        println!(
            "{group}: {}/{} picked ({:.0} %), mean error {} cm ({} cm to the labels' axes)",
            t.picked,
            t.trials,
            t.success_percent(),
            text(t.region_mean_cm),
            text(t.axis_mean_cm),
        );
        groups.push(
            json!({"group": group, "trials": t.trials, "succeeded": t.picked,
            "mean_error_cm": t.region_mean_cm, "mean_axis_error_cm": t.axis_mean_cm}),
        );
    }
    // Like for like with the paper: Table 1's halves hold only the classes
    // it has rows for (no martini glass, no dishware), with its figures.
    // Table 1 is STAIR 1 picking objects off a table (or off boxes on it).
    let mut table1 = Vec::new();
    let like_table1 = args.robot == "stair1" && args.scene != "dishwasher";
    for half in objects::Table1Half::BOTH
        .into_iter()
        .filter(|_| like_table1)
    {
        let in_half = |t: &&Trial| {
            t.object
                .parse::<objects::ObjectClass>()
                .is_ok_and(|c| c.table1_half() == Some(half))
        };
        let Some(t) = Tally::of(trials.iter().filter(in_half)) else {
            continue;
        };
        println!(
            "Table 1's {}: {}/{} picked ({:.0} %; paper {:.1} %), mean error {} cm (paper {:.2} cm)",
            half.name(),
            t.picked,
            t.trials,
            t.success_percent(),
            100.0 * half.paper_success_rate(),
            text(t.region_mean_cm),
            half.paper_mean_error_cm(),
        );
        table1.push(
            json!({"half": half.name(), "trials": t.trials, "succeeded": t.picked,
            "mean_error_cm": t.region_mean_cm,
            "paper_success_rate": half.paper_success_rate(),
            "paper_mean_error_cm": half.paper_mean_error_cm()}),
        );
    }
    // Table 2: the paper's STAIR 1 unloading a rack, per class of the item
    // lifted or aimed at (as the rows above), its rates beside ours.
    let mut table2 = Vec::new();
    if args.scene == "dishwasher" {
        let of_class = |t: &&Trial| {
            t.object
                .parse::<objects::ObjectClass>()
                .ok()
                .and_then(|c| c.table2_success_rate())
                .is_some()
        };
        for c in objects::ObjectClass::ALL {
            let Some(paper) = c.table2_success_rate() else {
                continue;
            };
            let Some(t) = Tally::of(trials.iter().filter(|t| t.object == c.name())) else {
                continue;
            };
            println!(
                "Table 2, {}: {}/{} picks succeeded ({:.0} %; paper {:.0} %)",
                c.name(),
                t.picked,
                t.trials,
                t.success_percent(),
                100.0 * paper
            );
            table2.push(
                json!({"class": c.name(), "picks": t.trials, "succeeded": t.picked,
                "paper_success_rate": paper}),
            );
        }
        if let Some(t) = Tally::of(trials.iter().filter(of_class)) {
            println!(
                "Table 2 overall: {}/{} picks succeeded ({:.0} %; paper {:.0} %)",
                t.picked,
                t.trials,
                t.success_percent(),
                100.0 * objects::TABLE2_OVERALL_SUCCESS_RATE
            );
            table2.push(
                json!({"class": "overall", "picks": t.trials, "succeeded": t.picked,
                "paper_success_rate": objects::TABLE2_OVERALL_SUCCESS_RATE}),
            );
        }
    }
    let detail: Vec<_> = trials
        .iter()
        .map(|t| {
            json!({
                "object": t.object, "seed": t.seed, "outcome": outcome_name(t.outcome),
                "message": t.message, "grasp_error_m": t.region_error, "axis_error_m": t.error,
                "grasp_offset_m": t.offset.map(|d| [d.x, d.y, d.z]),
                "closing_error_deg": t.closing_error.map(f64::to_degrees),
                "sim_lifted": t.lifted,
                "object_rise_m": t.rise, "picked": t.picked,
                "duration_s": t.duration,
                "stages_s": {
                    "views": t.stages.views, "detect_locate": t.stages.locate,
                    "plan": t.stages.plan, "execute_hold": t.stages.execute,
                },
            })
        })
        .collect();
    let report = json!({"robot": args.robot, "scene": args.scene, "camera": camera,
        "model": model.display().to_string(), "per_object": rows, "groups": groups, "paper_table1": table1, "paper_table2": table2, "trials": detail});
    let path = args.out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", path.display()))?;
    println!(
        "report: {}; snapshots under {}",
        path.display(),
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcmtypes::stair::{object_state_t, pose_t};

    /// Each scene and robot gets its camera and its shipped model: in the
    /// rack the stereo camera (both robots have one, Sec. 4) and the model
    /// with the stereo depth features (Sec. 6.3), which loads as one; on
    /// the table STAIR 1's wrist webcam.
    #[test]
    fn the_demo_picks_the_camera_and_the_shipped_model_for_the_scene() {
        use clap::Parser;
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            demo: DemoArgs,
        }
        let choice = |argv: &[&str]| {
            let cli = Cli::try_parse_from(std::iter::once("demo").chain(argv.iter().copied()));
            let demo = cli.unwrap().demo;
            let robot = Robot::load(&demo.robot).unwrap();
            let camera = scene_camera(&robot, &demo.scene, demo.camera.as_deref())?;
            Ok::<_, anyhow::Error>((camera.name.clone(), demo.model(&camera)))
        };
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).unwrap();
        for (argv, camera, file, depth) in [
            (&[][..], "wrist", DEFAULT_MODEL, false),
            (&["--robot", "stair2"][..], "stereo", DEFAULT_MODEL, false),
            (
                &["--scene", "dishwasher"][..],
                "stereo",
                DISHWASHER_STEREO_MODEL,
                true,
            ),
            (
                &["--scene", "dishwasher", "--camera", "wrist"][..],
                "wrist",
                DISHWASHER_MODEL,
                false,
            ),
            (
                &["--scene", "dishwasher", "--robot", "stair2"][..],
                "stereo",
                DISHWASHER_STEREO_MODEL,
                true,
            ),
        ] {
            let (name, model) = choice(argv).unwrap();
            assert_eq!(
                (name.as_str(), model),
                (camera, PathBuf::from(file)),
                "{argv:?}"
            );
            let models = detector::load_models(root.join(file), &ex).unwrap();
            assert_eq!(detector::Inputs::of(&models).depth, depth, "{file}");
        }
        assert_eq!(
            choice(&["--scene", "dishwasher", "--model", "m.json"])
                .unwrap()
                .1,
            PathBuf::from("m.json")
        );
        let err = choice(&["--camera", "mast"]).unwrap_err().to_string();
        assert!(
            err.contains("--camera mast") && err.contains("wrist, stereo"),
            "{err}"
        );
    }

    /// Stages shorter than the demo loop's 200 ms wait are timed by when
    /// their messages arrived, not by when the loop next looked (a locate
    /// and a plan handled in one look used to read 0.0 s), and another
    /// request's messages do not count.
    #[test]
    fn stages_are_timed_by_arrival_not_by_the_next_look() {
        let lcm = Lcm::new("memq://").unwrap();
        let channels = StackChannels::default();
        let mut watch = StageWatch::new(&lcm, &channels).unwrap();
        watch.begin(7);
        let pause = |ms| std::thread::sleep(Duration::from_millis(ms));
        let locate = |id| locate_request_t {
            request_id: id,
            ..Default::default()
        };
        let plan_request = |id| plan_request_t {
            request_id: id,
            ..Default::default()
        };
        let plan_result = |id| plan_result_t {
            request_id: id,
            ..Default::default()
        };
        pause(30);
        lcm.publish(&channels.locate_request, &locate(7)).unwrap();
        pause(60);
        lcm.publish(
            &channels.hypotheses,
            &grasp_hypotheses_t {
                request_id: 7,
                ..Default::default()
            },
        )
        .unwrap();
        lcm.publish(&channels.plan_request, &plan_request(6))
            .unwrap();
        lcm.publish(&channels.plan_request, &plan_request(7))
            .unwrap();
        pause(40);
        lcm.publish(&channels.plan_result, &plan_result(7)).unwrap();
        lcm.publish(&channels.plan_request, &plan_request(7))
            .unwrap();
        pause(20);
        lcm.publish(&channels.plan_result, &plan_result(6)).unwrap();
        lcm.publish(&channels.plan_result, &plan_result(7)).unwrap();
        // Everything is dispatched and looked at at once, as in one pass of
        // the demo's loop.
        while lcm.handle_timeout(Duration::from_millis(1)).unwrap() {}
        watch.poll();
        let st = watch.stages(1.0);
        let views = st.views.unwrap();
        let locate = st.locate.unwrap();
        let plan = st.plan.unwrap();
        assert!((0.03..0.5).contains(&views), "views {views}");
        assert!((0.06..0.5).contains(&locate), "locate {locate}");
        // Two plans of this request, 40 ms and 20 ms.
        assert!((0.06..0.5).contains(&plan), "plan {plan}");
        let execute = st.execute.unwrap();
        assert!((execute - (1.0 - views - locate - plan)).abs() < 1e-9);
    }

    #[test]
    fn every_outcome_has_its_own_identifier_in_the_report() {
        let outcomes = [
            pick_result_t::OUTCOME_SUCCEEDED,
            pick_result_t::OUTCOME_NO_GRASP_FOUND,
            pick_result_t::OUTCOME_UNREACHABLE,
            pick_result_t::OUTCOME_PLANNING_FAILED,
            pick_result_t::OUTCOME_SLIPPED,
            pick_result_t::OUTCOME_TIMED_OUT,
            pick_result_t::OUTCOME_FAULT,
        ];
        let names: Vec<&str> = outcomes.iter().map(|&o| outcome_name(o)).collect();
        for n in &names {
            assert!(
                !n.is_empty() && n.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
                "{n:?} is not an identifier"
            );
        }
        let mut distinct = names.clone();
        distinct.sort_unstable();
        distinct.dedup();
        assert_eq!(distinct.len(), names.len(), "{names:?}");
        assert_eq!(
            outcome_name(pick_result_t::OUTCOME_PLANNING_FAILED),
            "planning_failed"
        );
    }

    #[derive(clap::Parser)]
    struct DemoCli {
        #[command(flatten)]
        args: DemoArgs,
    }

    fn parse_demo(argv: &[String]) -> DemoArgs {
        use clap::Parser;
        DemoCli::try_parse_from(
            std::iter::once("stair").chain(argv[1..].iter().map(|s| s.as_str())),
        )
        .unwrap()
        .args
    }

    #[test]
    fn the_isolated_re_exec_passes_every_demo_option_on() {
        let every: Vec<String> = [
            "demo",
            "--robot",
            "stair2",
            "--object",
            "mug",
            "--trials",
            "3",
            "--seed",
            "7",
            "--scene",
            "boxes",
            "--out",
            "/tmp/x",
            "--hold",
            "4",
            "--model",
            "m.json",
            "--pick-timeout",
            "9",
            "--record",
            "r.lcm",
            "--class-specific",
            "--views",
            "3",
            "--view-distance",
            "0.3",
            "--retries",
            "4",
            "--recentre-tries",
            "2",
            "--max-hypotheses",
            "12",
            "--free-running",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let args = parse_demo(&every);
        assert_eq!(parse_demo(&args.to_argv()), args);
        // And the defaults stay defaults.
        let plain = parse_demo(&["demo".to_string()]);
        assert_eq!(parse_demo(&plain.to_argv()), plain);
        assert_ne!(plain, args);
    }

    fn truth(utime_s: f64, objects: &[(&str, f64, bool)]) -> sim_ground_truth_t {
        sim_ground_truth_t {
            utime: (utime_s * 1e6) as i64,
            robot: "stair1".into(),
            scene: "dishwasher".into(),
            seed: 0,
            tool_pose: pose_t::default(),
            gripper_opening: 0.0,
            num_objects: objects.len() as i32,
            objects: objects
                .iter()
                .map(|&(name, z, in_hand)| object_state_t {
                    name: name.into(),
                    id: 0,
                    pose: pose_t {
                        position: [0.3, 0.0, z],
                        orientation: [1.0, 0.0, 0.0, 0.0],
                    },
                    linear_velocity: [0.0; 3],
                    angular_velocity: [0.0; 3],
                    mass: 0.3,
                    in_hand,
                })
                .collect(),
        }
    }

    #[test]
    fn the_item_held_lifted_longest_is_the_one_picked_even_if_set_down_after() {
        let first = truth(0.0, &[("plate", 0.05, false), ("mug", 0.05, false)]);
        let mut w = HoldWatch::new(&first);
        // The mug rises, is held 0.35 m up for 5 s, then set down and let go.
        for k in 0..=60 {
            let t = k as f64 * 0.1;
            let (z, hand) = match t {
                t if t < 0.5 => (0.05, false),
                t if t <= 5.6 => (0.40, true),
                _ => (0.02, false),
            };
            w.observe(&truth(t, &[("plate", 0.05, false), ("mug", z, hand)]));
        }
        let (i, held) = w.longest().expect("the mug was held");
        assert_eq!(w.name(i).as_deref(), Some("mug"));
        assert!((held - 5.0).abs() < 0.15, "{held}");
        assert!((w.rise(i).unwrap() - 0.35).abs() < 1e-9);
        // The plate never left the rack.
        assert_eq!(w.rise(0), Some(0.0));
    }

    #[test]
    fn dropping_out_of_the_hand_restarts_the_count() {
        let first = truth(0.0, &[("mug", 0.05, false)]);
        let mut w = HoldWatch::new(&first);
        for (t, z, hand) in [
            (1.0, 0.4, true),
            (3.0, 0.4, true),
            (3.1, 0.4, false),
            (3.2, 0.4, true),
            (4.0, 0.4, true),
        ] {
            w.observe(&truth(t, &[("mug", z, hand)]));
        }
        assert_eq!(
            w.longest().map(|(_, s)| (s * 10.0).round() / 10.0),
            Some(2.0)
        );
        // Held but not lifted counts for nothing.
        let mut low = HoldWatch::new(&first);
        low.observe(&truth(1.0, &[("mug", 0.1, true)]));
        low.observe(&truth(9.0, &[("mug", 0.1, true)]));
        assert_eq!(low.longest(), None);
    }
}
