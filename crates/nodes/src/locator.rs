//! The locator node (Sec. 3.4-3.5): keeps the detector's recent
//! `grasp_candidates_t` and answers each `locate_request_t` with the
//! counting algorithm's ranked 3-D grasp points as one `grasp_hypotheses_t`,
//! once every image the request lists has arrived (before or after the
//! request). Every request gets an answer: a request whose images do not
//! all arrive in time, or that the locator cannot triangulate, gets zero
//! hypotheses and a log line saying why, so the executive never waits on a
//! silent locator.

use kinematics::Robot;
use lcm::Lcm;
use lcmtypes::stair::{
    grasp_candidates_t, grasp_hypotheses_t, grasp_hypothesis_t, locate_request_t,
};
use locate::{GridSpec, LocatorConfig, View};
use nalgebra::Point3;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::detector::{now_utime, NodeError};

#[derive(Debug, Clone, PartialEq)]
pub struct LocatorNodeConfig {
    /// Channel (regex) of the detector's `grasp_candidates_t`.
    pub candidates_channel: String,
    /// Channel (regex) of the executive's `locate_request_t`.
    pub request_channel: String,
    /// Channel the `grasp_hypotheses_t` go out on.
    pub hypotheses_channel: String,
    /// The locator's parameters. Its `grid` and `table_z` are replaced per
    /// request by [`robot_grid`] and the robot's table, unless `grid` below
    /// overrides them.
    pub locator: LocatorConfig,
    /// A fixed workspace grid instead of the one derived from the robot.
    pub grid: Option<GridSpec>,
    /// P(grasp) where no candidate explains a pixel (the field's floor).
    pub background: f64,
    /// Candidate messages kept for requests to come (the oldest go first).
    pub cache: usize,
    /// Requests waiting for images at most (the oldest is answered empty).
    pub max_pending: usize,
    /// How long a request waits for its images.
    pub request_timeout: Duration,
    /// Subscription queue bound for each channel.
    pub queue: usize,
    /// How often the stop flag and the timeouts are looked at.
    pub poll: Duration,
    /// Created once subscribed, so that scripts know when to publish.
    pub ready_file: Option<PathBuf>,
    /// Return after answering this many requests (tests, one-shot runs).
    pub max_requests: Option<u64>,
}

impl Default for LocatorNodeConfig {
    fn default() -> Self {
        Self {
            candidates_channel: "GRASP_CANDIDATES".into(),
            request_channel: "LOCATE_REQUEST".into(),
            hypotheses_channel: "GRASP_HYPOTHESES".into(),
            locator: LocatorConfig::default(),
            grid: None,
            background: 0.02,
            cache: 64,
            max_pending: 16,
            request_timeout: Duration::from_secs(10),
            queue: 32,
            poll: Duration::from_millis(20),
            ready_file: None,
            max_requests: None,
        }
    }
}

/// Why one request got zero hypotheses.
#[derive(Debug, thiserror::Error)]
pub enum LocateRequestError {
    #[error("locate request {request_id}: {reason}")]
    BadRequest { request_id: i64, reason: String },
    #[error("locate request {request_id}: robot {robot:?}: {source}")]
    Robot {
        request_id: i64,
        robot: String,
        // Boxed: config errors are large and this path is rare.
        source: Box<kinematics::ConfigError>,
    },
    #[error("locate request {request_id}: {source}")]
    Locate {
        request_id: i64,
        source: locate::LocateError,
    },
}

/// What the node did, returned when it stops.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LocatorStats {
    /// Candidate messages received (good or not).
    pub candidates: u64,
    /// Requests received (good or not).
    pub requests: u64,
    /// Answers published, and how many of them had hypotheses.
    pub published: u64,
    pub located: u64,
    /// Requests answered empty because images were missing at the deadline.
    pub timed_out: u64,
    /// Requests answered empty because the locator failed or they were malformed.
    pub failed: u64,
    /// Candidate messages whose content was unusable (each logged).
    pub rejected: u64,
    /// Messages that did not decode as their channel's type.
    pub undecodable: u64,
    /// Messages dropped unprocessed because a queue was full.
    pub dropped: u64,
}

/// Height of the grid above the table: the objects the paper picks (mugs,
/// books, staplers) stand well below this.
const GRID_HEIGHT: f64 = 0.3;

/// Space kept between the arm's base and the grid, metres.
pub const BASE_CLEARANCE: f64 = 0.03;

/// The workspace grid for a robot: its table's footprint, cut to the box
/// around the arm's reach and clear of the arm's base, from the table top
/// up [`GRID_HEIGHT`], at the locator's default cell size.
pub fn robot_grid(robot: &Robot) -> GridSpec {
    let cfg = robot.config();
    let t = &cfg.table;
    // The same conservative reach as the planner's: every link and the tool
    // stretched out from the shoulder.
    let shoulder = robot.chain_base() * Point3::new(0.0, 0.0, cfg.joints[0].dh.d);
    let reach = cfg.joints[0].dh.a.abs()
        + cfg
            .joints
            .iter()
            .skip(1)
            .map(|j| j.dh.a.abs() + j.dh.d.abs())
            .sum::<f64>()
        + robot.tool_offset().translation.vector.norm();
    let mut min = [0.0; 3];
    let mut max = [0.0; 3];
    for a in 0..2 {
        min[a] = (t.centre_xy[a] - t.size_xy[a] / 2.0).max(shoulder[a] - reach);
        max[a] = (t.centre_xy[a] + t.size_xy[a] / 2.0).min(shoulder[a] + reach);
    }
    min[2] = t.top_z;
    max[2] = t.top_z + GRID_HEIGHT;
    // The arm's own base stands in view of its cameras (and on STAIR 1 on
    // the table), and no object point lies inside it: the grid starts
    // beyond the base's fixed links, on the side of the table's centre.
    let home = &cfg.driver.home;
    if let Ok(capsules) = robot.link_capsules(home) {
        for c in capsules
            .iter()
            .filter(|c| cfg.links.get(c.link).is_some_and(|l| l.frame == 0))
        {
            let reach_out = c.radius + BASE_CLEARANCE;
            let centre = [(c.a.x + c.b.x) / 2.0, (c.a.y + c.b.y) / 2.0];
            let towards = [t.centre_xy[0] - centre[0], t.centre_xy[1] - centre[1]];
            let axis = if towards[0].abs() >= towards[1].abs() {
                0
            } else {
                1
            };
            if towards[axis] >= 0.0 {
                min[axis] = min[axis].max(centre[axis] + reach_out);
            } else {
                max[axis] = max[axis].min(centre[axis] - reach_out);
            }
        }
    }
    GridSpec {
        min,
        max,
        cell: GridSpec::default().cell,
    }
}

/// The request's images, each `Ok` with its candidates or `Err` with why
/// the message was unusable.
pub type RequestImages<'a> = [Result<&'a grasp_candidates_t, String>];

/// The answer to a request the locator cannot serve (its images did not all
/// arrive in time, or [`locate_request`] failed): zero hypotheses.
pub fn empty_answer(request_id: i64, num_images: i32) -> grasp_hypotheses_t {
    grasp_hypotheses_t {
        utime: now_utime(),
        request_id,
        num_images,
        num_hypotheses: 0,
        hypotheses: Vec::new(),
    }
}

/// One request through the locator: `images` are the request's images in
/// its order. The published answer is this, or zero hypotheses on `Err`.
pub fn locate_request(
    cfg: &LocatorNodeConfig,
    req: &locate_request_t,
    images: &RequestImages<'_>,
) -> Result<grasp_hypotheses_t, LocateRequestError> {
    let request_id = req.request_id;
    let bad = |reason: String| LocateRequestError::BadRequest { request_id, reason };
    if req.num_images < 1 {
        return Err(bad(format!(
            "num_images is {}, expected at least 1",
            req.num_images
        )));
    }
    if images.len() != req.cameras.len() {
        return Err(bad(format!(
            "{} images given for {} listed",
            images.len(),
            req.cameras.len()
        )));
    }
    let mut views = Vec::with_capacity(images.len());
    for (i, img) in images.iter().enumerate() {
        let msg = img.as_ref().map_err(|reason| {
            bad(format!(
                "image {i} ({}@{}) is unusable: {reason}",
                req.cameras[i], req.image_utimes[i]
            ))
        })?;
        views.push(
            View::from_lcm(msg, cfg.background)
                .map_err(|source| LocateRequestError::Locate { request_id, source })?,
        );
    }
    let mut lc = cfg.locator.clone();
    match cfg.grid {
        Some(g) => {
            lc.grid = g;
            if lc.table_z.is_none() && lc.height_prior.take().is_some() {
                tracing::debug!("locator: a fixed grid without a table height: no height prior");
            }
        }
        None => {
            let robot = kinematics::RobotConfig::builtin(&req.robot)
                .map(Robot::new)
                .map_err(|source| LocateRequestError::Robot {
                    request_id,
                    robot: req.robot.clone(),
                    source: Box::new(source),
                })?;
            lc.grid = robot_grid(&robot);
            lc.table_z = Some(robot.config().table.top_z);
        }
    }
    // Rays must enter the grid from outside: a wrist camera that looked
    // from low over the table is below the grid's top, so the grid stops
    // under it (as long as some height is left to search).
    for v in &views {
        let c = v.camera.centre();
        let g = &mut lc.grid;
        let inside = (0..3).all(|a| c[a] >= g.min[a] && c[a] <= g.max[a]);
        let top = c.z - g.cell;
        if inside && top - g.min[2] >= 2.0 * g.cell {
            g.max[2] = top;
        }
    }
    if req.max_hypotheses > locate::MAX_TOP_K as i32 {
        return Err(LocateRequestError::BadRequest {
            request_id,
            reason: format!(
                "max_hypotheses {}, expected at most {} (0 for the locator's default)",
                req.max_hypotheses,
                locate::MAX_TOP_K
            ),
        });
    }
    if req.max_hypotheses > 0 {
        lc.top_k = req.max_hypotheses as usize;
    }
    let found = locate::Locator::new(lc)
        .and_then(|mut l| l.locate(&views, None))
        .map_err(|source| LocateRequestError::Locate { request_id, source })?;
    let hypotheses: Vec<grasp_hypothesis_t> = found
        .hypotheses
        .iter()
        .map(|h| grasp_hypothesis_t {
            position: [h.position.x, h.position.y, h.position.z],
            log_likelihood: h.log_likelihood,
            orientation: [0.0; 4],
            // The candidate supporting the point most strongly, over all
            // views (locate's choice; 0 when none reaches it).
            wrist_angle: h.wrist_angle,
            num_views: h.num_views as i32,
        })
        .collect();
    Ok(grasp_hypotheses_t {
        utime: now_utime(),
        request_id,
        num_images: req.num_images,
        num_hypotheses: hypotheses.len() as i32,
        hypotheses,
    })
}

enum Cached {
    Good(Box<grasp_candidates_t>),
    /// Arrived but unusable; requests for it fail at once instead of waiting.
    Bad(String),
}

struct Cache {
    items: VecDeque<((String, i64), Cached)>,
    capacity: usize,
}

impl Cache {
    fn insert(&mut self, key: (String, i64), item: Cached) {
        // A repeated image (a re-sent message) replaces the older copy.
        self.items.retain(|(k, _)| *k != key);
        while self.items.len() >= self.capacity.max(1) {
            self.items.pop_front();
        }
        self.items.push_back((key, item));
    }

    fn get(&self, camera: &str, utime: i64) -> Option<&Cached> {
        self.items
            .iter()
            .rev()
            .find(|((c, u), _)| c == camera && *u == utime)
            .map(|(_, item)| item)
    }
}

struct Pending {
    req: locate_request_t,
    deadline: Instant,
}

/// Runs the locator node until `stop` is set (or `cfg.max_requests`
/// requests were answered).
pub fn run_locator(
    lcm: &Lcm,
    cfg: &LocatorNodeConfig,
    stop: &AtomicBool,
) -> Result<LocatorStats, NodeError> {
    let bad = |e: String| NodeError::Config(format!("locator node config: {e}"));
    let mut checked = cfg.locator.clone();
    if cfg.grid.is_none() {
        // Each request's robot gives the table height (see locate_request).
        checked.table_z = checked.table_z.or(Some(0.0));
    }
    checked.validate().map_err(|e| bad(e.to_string()))?;
    if let Some(g) = &cfg.grid {
        locate::Grid::new(g).map_err(|e| bad(e.to_string()))?;
    }
    if !(cfg.background > 0.0 && cfg.background < 1.0) {
        return Err(bad(format!(
            "background probability is {}, expected in (0, 1)",
            cfg.background
        )));
    }
    let cand_sub =
        lcm.subscribe::<grasp_candidates_t>(&cfg.candidates_channel, cfg.queue.max(1))?;
    let req_sub = lcm.subscribe::<locate_request_t>(&cfg.request_channel, cfg.queue.max(1))?;
    if let Some(path) = &cfg.ready_file {
        std::fs::write(path, b"").map_err(|source| NodeError::ReadyFile {
            path: path.clone(),
            source,
        })?;
    }
    tracing::info!(
        "locator node: {} + {} -> {} on {}",
        cfg.candidates_channel,
        cfg.request_channel,
        cfg.hypotheses_channel,
        lcm.url()
    );
    let mut stats = LocatorStats::default();
    let mut cache = Cache {
        items: VecDeque::new(),
        capacity: cfg.cache,
    };
    let mut pending: Vec<Pending> = Vec::new();
    let answered = |s: &LocatorStats| cfg.max_requests.is_some_and(|m| s.published >= m);
    while !stop.load(Ordering::Relaxed) && !answered(&stats) {
        lcm.handle_timeout(cfg.poll)?;
        while let Some(item) = cand_sub.try_recv() {
            stats.candidates += 1;
            let msg = match item {
                Ok(m) => m.message,
                Err(e) => {
                    stats.undecodable += 1;
                    tracing::error!("locator node: skipping a candidates message: {e}");
                    continue;
                }
            };
            let key = (msg.camera.clone(), msg.image_utime);
            let item = match View::from_lcm(&msg, cfg.background) {
                Ok(_) => Cached::Good(Box::new(msg)),
                Err(e) => {
                    stats.rejected += 1;
                    tracing::error!("locator node: unusable candidates: {e}");
                    Cached::Bad(e.to_string())
                }
            };
            cache.insert(key, item);
        }
        while let Some(item) = req_sub.try_recv() {
            stats.requests += 1;
            let req = match item {
                Ok(m) => m.message,
                Err(e) => {
                    stats.undecodable += 1;
                    tracing::error!("locator node: skipping a request message: {e}");
                    continue;
                }
            };
            // A re-sent request supersedes the waiting one.
            pending.retain(|p| p.req.request_id != req.request_id);
            if pending.len() >= cfg.max_pending.max(1) {
                let old = pending.remove(0);
                tracing::warn!(
                    "locator node: request {} dropped unanswered-for: {} newer requests waiting",
                    old.req.request_id,
                    pending.len()
                );
                let empty = empty_answer(old.req.request_id, old.req.num_images);
                lcm.publish(&cfg.hypotheses_channel, &empty)?;
                stats.published += 1;
                stats.timed_out += 1;
            }
            pending.push(Pending {
                req,
                deadline: Instant::now() + cfg.request_timeout,
            });
        }
        let now = Instant::now();
        let mut k = 0;
        while k < pending.len() {
            let p = &pending[k];
            let images: Option<Vec<Result<&grasp_candidates_t, String>>> = p
                .req
                .cameras
                .iter()
                .zip(&p.req.image_utimes)
                .map(|(c, &u)| {
                    cache.get(c, u).map(|item| match item {
                        Cached::Good(m) => Ok(&**m),
                        Cached::Bad(reason) => Err(reason.clone()),
                    })
                })
                .collect();
            let out = match images {
                Some(images) => match locate_request(cfg, &p.req, &images) {
                    Ok(out) => {
                        stats.located += u64::from(out.num_hypotheses > 0);
                        tracing::info!(
                            "locator node: request {}: {} hypotheses from {} images{}",
                            p.req.request_id,
                            out.num_hypotheses,
                            out.num_images,
                            out.hypotheses.first().map_or(String::new(), |h| format!(
                                ", best at ({:.3}, {:.3}, {:.3})",
                                h.position[0], h.position[1], h.position[2]
                            ))
                        );
                        out
                    }
                    Err(e) => {
                        stats.failed += 1;
                        tracing::error!("locator node: {e}");
                        empty_answer(p.req.request_id, p.req.num_images)
                    }
                },
                None if now >= p.deadline => {
                    let missing: Vec<String> = p
                        .req
                        .cameras
                        .iter()
                        .zip(&p.req.image_utimes)
                        .filter(|(c, &u)| cache.get(c, u).is_none())
                        .map(|(c, u)| format!("{c}@{u}"))
                        .collect();
                    stats.timed_out += 1;
                    tracing::warn!(
                        "locator node: request {}: no candidates after {:?} for {}; answering with no hypotheses",
                        p.req.request_id,
                        cfg.request_timeout,
                        missing.join(", ")
                    );
                    empty_answer(p.req.request_id, p.req.num_images)
                }
                None => {
                    k += 1;
                    continue;
                }
            };
            lcm.publish(&cfg.hypotheses_channel, &out)?;
            stats.published += 1;
            pending.remove(k);
        }
    }
    stats.dropped = cand_sub.dropped() + req_sub.dropped();
    tracing::info!("locator node stopped: {stats:?}");
    Ok(stats)
}
