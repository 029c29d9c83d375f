//! The simulator as an LCM process: it subscribes to the arm driver's
//! trajectory and gripper channels, steps the physics, and publishes
//! `arm_status_t` at the configured rate, each camera's `image_t`, and the
//! ground truth, on the channels of the robot config. Faults can be
//! injected for tests: a seeded fraction of published messages dropped,
//! status delayed, a joint frozen.
//!
//! Cameras either render each due frame before the physics goes on
//! ([`CameraTiming::EveryFrame`]: the same frames whatever the machine), or
//! on a thread of their own ([`CameraTiming::Background`]): a due frame is
//! captured only when the renderer is free, so, like a real camera's frame
//! rate, the images come as fast as they can be made while the physics runs
//! ahead of the wall clock instead of waiting for them.
//!
//! With [`NodeOptions::lockstep`] the simulated clock waits for its
//! commander: after each published `arm_status_t` the simulator steps no
//! further until a `sim_clock_t` on `channels.sim_clock` releases that
//! status. Commands sent before the release take effect at that instant, and
//! the world stands still while the stack thinks (detection, planning), so a
//! pick is the same whatever the machine's speed. Frames then render in step
//! ([`CameraTiming::EveryFrame`]): a background frame would come out at a
//! time that depends on the renderer's speed.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use camera::PinholeCamera;
use lcm::{Lcm, Message, Subscription};
use lcmtypes::stair::{arm_status_t, gripper_command_t, image_t, joint_trajectory_t, sim_clock_t};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::view::{self, CameraCapture, View};
use crate::{Sim, SimError};

/// Faults to inject.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// Fraction of published messages silently not sent, 0..1.
    pub drop_fraction: f64,
    /// Seeds which messages are dropped.
    pub drop_seed: u64,
    /// Status messages go out this many simulated seconds late.
    pub status_delay: f64,
    /// Joint (index in config order) that seizes at start.
    pub freeze_joint: Option<usize>,
}

/// When camera frames are rendered (see the module documentation).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum CameraTiming {
    /// Every due frame, before the next physics step.
    #[default]
    EveryFrame,
    /// On the renderer's thread; due frames are skipped while it is busy.
    Background,
}

#[derive(Debug, Clone, PartialEq)]
pub struct NodeOptions {
    /// Pace the simulation to the wall clock.
    pub realtime: bool,
    /// Stop after this many simulated seconds (`None`: until stopped).
    pub duration: Option<f64>,
    /// Camera frames per simulated second for each configured camera (0: none).
    pub camera_rate_hz: f64,
    /// The cameras to render, by name (`None`: all the robot's). A stack
    /// that watches one camera need not pay for rendering the others.
    pub cameras: Option<Vec<String>>,
    pub camera_timing: CameraTiming,
    /// Ground truth messages per simulated second (0: none).
    pub ground_truth_rate_hz: f64,
    /// Write a snapshot PNG every this many simulated seconds into `snapshot_dir`.
    pub snapshot_every: Option<f64>,
    pub snapshot_dir: Option<PathBuf>,
    /// Viewpoint of the snapshots (`None`: [`View::default_for`]).
    pub snapshot_view: Option<View>,
    pub faults: Faults,
    /// Step past a published status only once the commander releases it
    /// (see the module documentation).
    pub lockstep: bool,
}

impl Default for NodeOptions {
    fn default() -> Self {
        Self {
            realtime: false,
            duration: None,
            camera_rate_hz: 5.0,
            cameras: None,
            camera_timing: CameraTiming::default(),
            ground_truth_rate_hz: 50.0,
            snapshot_every: None,
            snapshot_dir: None,
            snapshot_view: None,
            faults: Faults::default(),
            lockstep: false,
        }
    }
}

impl NodeOptions {
    fn validate(&self) -> Result<(), SimError> {
        let bad = |s: String| Err(SimError::BadOption(s));
        let f = &self.faults;
        if !(0.0..=1.0).contains(&f.drop_fraction) {
            return bad(format!(
                "drop fraction {}, expected a value in 0..1",
                f.drop_fraction
            ));
        }
        if !(f.status_delay.is_finite() && f.status_delay >= 0.0) {
            return bad(format!(
                "status delay {} s, expected a finite value >= 0",
                f.status_delay
            ));
        }
        for (name, v) in [
            ("camera rate", self.camera_rate_hz),
            ("ground truth rate", self.ground_truth_rate_hz),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} {v} Hz, expected a finite value >= 0"));
            }
        }
        if self.lockstep && self.camera_timing == CameraTiming::Background {
            return bad(
                "lockstep renders every frame in step (camera timing EveryFrame, \
                 --camera-every-frame): a background frame's time depends on the machine"
                    .into(),
            );
        }
        if let Some(d) = self.duration {
            if !(d.is_finite() && d >= 0.0) {
                return bad(format!("duration {d} s, expected a finite value >= 0"));
            }
        }
        if let Some(s) = self.snapshot_every {
            if !(s.is_finite() && s > 0.0) {
                return bad(format!(
                    "snapshot interval {s} s, expected a finite value > 0"
                ));
            }
            if self.snapshot_dir.is_none() {
                return bad("snapshots need a directory (--snapshot-dir)".into());
            }
        }
        Ok(())
    }
}

/// What a run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunSummary {
    pub sim_time: f64,
    pub wall_time: f64,
    pub steps: u64,
    pub published: u64,
    pub dropped: u64,
    pub trajectories: u64,
    pub rejected: u64,
    pub gripper_commands: u64,
    /// Commands that could not be decoded (logged and ignored).
    pub malformed: u64,
    pub snapshots: u64,
    /// Camera frames rendered (each camera's images count once).
    pub frames: u64,
    /// Due frames not captured because the background renderer was busy.
    pub frames_skipped: u64,
    /// Lockstep: statuses the commander released.
    pub releases: u64,
    /// Lockstep: statuses sent again while waiting for their release.
    pub status_repeats: u64,
}

/// A frame: each camera's capture and the channel its images go out on.
type FrameJob = Vec<(String, CameraCapture)>;
/// The rendered frame: (channel, image) in publishing order.
type FrameImages = Vec<(String, image_t)>;

/// The renderer's thread: captures in, their images out.
struct BackgroundRenderer {
    jobs: Option<mpsc::Sender<FrameJob>>,
    results: mpsc::Receiver<Result<FrameImages, SimError>>,
    thread: Option<JoinHandle<()>>,
    busy: bool,
}

impl BackgroundRenderer {
    fn start() -> Result<BackgroundRenderer, SimError> {
        let (jobs, job_rx) = mpsc::channel::<FrameJob>();
        let (result_tx, results) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("sim-cameras".into())
            .spawn(move || {
                for captures in job_rx {
                    let mut images = Vec::new();
                    let mut outcome = Ok(());
                    for (channel, c) in &captures {
                        match c.render() {
                            Ok(v) => images.extend(v.into_iter().map(|i| (channel.clone(), i))),
                            Err(e) => {
                                outcome = Err(e);
                                break;
                            }
                        }
                    }
                    if result_tx.send(outcome.map(|_| images)).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| SimError::BadOption(format!("cannot start the camera thread: {e}")))?;
        Ok(BackgroundRenderer {
            jobs: Some(jobs),
            results,
            thread: Some(thread),
            busy: false,
        })
    }

    /// The finished frame's images, if there is one; with `wait`, blocks
    /// for the frame in progress.
    fn finished(&mut self, wait: bool) -> Result<Option<FrameImages>, SimError> {
        if !self.busy {
            return Ok(None);
        }
        let got = if wait {
            self.results.recv().map_err(|_| ())
        } else {
            match self.results.try_recv() {
                Ok(r) => Ok(r),
                Err(mpsc::TryRecvError::Empty) => return Ok(None),
                Err(mpsc::TryRecvError::Disconnected) => Err(()),
            }
        };
        self.busy = false;
        match got {
            Ok(r) => r.map(Some),
            Err(()) => Err(SimError::BadOption(
                "the camera thread stopped (it panicked rendering a frame)".into(),
            )),
        }
    }

    fn submit(&mut self, captures: FrameJob) -> Result<(), SimError> {
        let sent = self.jobs.as_ref().map(|j| j.send(captures).is_ok());
        if sent != Some(true) {
            return Err(SimError::BadOption("the camera thread stopped".into()));
        }
        self.busy = true;
        Ok(())
    }
}

impl Drop for BackgroundRenderer {
    fn drop(&mut self) {
        // Closing the job channel ends the thread after its current frame.
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Snapshot PNGs rendered and written on a thread of their own, so that a
/// person's view of the pick does not hold up the physics it shows. A few
/// scenes may wait; beyond that the physics waits for the writer, so none
/// is dropped.
struct SnapshotWriter {
    dir: PathBuf,
    jobs: Option<mpsc::SyncSender<(render::Scene, PinholeCamera, PathBuf)>>,
    thread: Option<JoinHandle<Result<u64, SimError>>>,
}

/// Scenes captured but not yet rendered, at most.
const SNAPSHOT_QUEUE: usize = 4;

impl SnapshotWriter {
    fn start(dir: PathBuf) -> Result<SnapshotWriter, SimError> {
        let (jobs, job_rx) =
            mpsc::sync_channel::<(render::Scene, PinholeCamera, PathBuf)>(SNAPSHOT_QUEUE);
        let thread = std::thread::Builder::new()
            .name("sim-snapshots".into())
            .spawn(move || {
                let mut written = 0;
                for (scene, camera, path) in job_rx {
                    let img = render::render(&scene, &camera, &view::snapshot_options(0))?.rgb;
                    view::save_png(&img, &path)?;
                    written += 1;
                }
                Ok(written)
            })
            .map_err(|e| SimError::Io {
                path: dir.display().to_string(),
                message: format!("cannot start the snapshot thread: {e}"),
            })?;
        Ok(SnapshotWriter {
            dir,
            jobs: Some(jobs),
            thread: Some(thread),
        })
    }

    /// Queues one snapshot; a failed earlier one is reported here.
    fn submit(
        &mut self,
        scene: render::Scene,
        camera: PinholeCamera,
        path: PathBuf,
    ) -> Result<(), SimError> {
        let sent = self
            .jobs
            .as_ref()
            .is_some_and(|j| j.send((scene, camera, path)).is_ok());
        if sent {
            Ok(())
        } else {
            // The writer stopped: only an error does that.
            let dir = self.dir.display().to_string();
            self.finish().and_then(|_| {
                Err(SimError::Io {
                    path: dir,
                    message: "the snapshot thread stopped".into(),
                })
            })
        }
    }

    /// Waits for every queued snapshot; how many were written in all.
    fn finish(&mut self) -> Result<u64, SimError> {
        self.jobs = None;
        match self.thread.take().map(JoinHandle::join) {
            None => Ok(0),
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(SimError::Io {
                path: self.dir.display().to_string(),
                message: "the snapshot thread panicked".into(),
            }),
        }
    }
}

impl Drop for SnapshotWriter {
    fn drop(&mut self) {
        if let Err(e) = self.finish() {
            tracing::error!("sim: snapshots: {e}");
        }
    }
}

/// A periodic event in simulated time.
#[derive(Debug, Clone, Copy)]
struct Every {
    period: f64,
    next: f64,
}

impl Every {
    fn new(rate_hz: f64) -> Option<Every> {
        (rate_hz > 0.0).then(|| Every {
            period: 1.0 / rate_hz,
            next: 0.0,
        })
    }

    fn due(&mut self, t: f64) -> bool {
        // Half a step of slack so float accumulation never skips a beat.
        if t + 1e-9 >= self.next {
            self.next += self.period;
            if self.next <= t {
                self.next = t + self.period;
            }
            true
        } else {
            false
        }
    }
}

/// The simulator process over an LCM instance.
pub struct SimNode<'a> {
    sim: Sim,
    lcm: &'a Lcm,
    options: NodeOptions,
    trajectories: Subscription<joint_trajectory_t>,
    grippers: Subscription<gripper_command_t>,
    /// Lockstep only: the commander's releases.
    clock: Option<Subscription<sim_clock_t>>,
    /// Lockstep: the last status published and not yet released.
    unreleased: Option<arm_status_t>,
    status: Every,
    cameras: Option<Every>,
    /// The cameras rendered ([`NodeOptions::cameras`]).
    rendered: Vec<kinematics::CameraConfig>,
    truth: Option<Every>,
    snapshots: Option<Every>,
    delayed: VecDeque<(f64, arm_status_t)>,
    drops: ChaCha8Rng,
    frames: u64,
    renderer: Option<BackgroundRenderer>,
    snapshot_writer: Option<SnapshotWriter>,
    summary: RunSummary,
}

impl<'a> SimNode<'a> {
    pub fn new(sim: Sim, lcm: &'a Lcm, options: NodeOptions) -> Result<SimNode<'a>, SimError> {
        options.validate()?;
        let mut sim = sim;
        let ch = sim.robot().config().channels.clone();
        let rate = sim.robot().config().driver.status_rate_hz;
        let trajectories = lcm.subscribe(&regex_literal(&ch.joint_trajectory), 16)?;
        let grippers = lcm.subscribe(&regex_literal(&ch.gripper_command), 16)?;
        let clock = if options.lockstep {
            Some(lcm.subscribe(&regex_literal(&ch.sim_clock), 16)?)
        } else {
            None
        };
        if let Some(j) = options.faults.freeze_joint {
            sim.freeze_joint(j)?;
        }
        if let Some(dir) = &options.snapshot_dir {
            std::fs::create_dir_all(dir).map_err(|e| SimError::Io {
                path: dir.display().to_string(),
                message: e.to_string(),
            })?;
        }
        let all = &sim.robot().config().cameras;
        let rendered: Vec<_> = match &options.cameras {
            None => all.clone(),
            Some(names) => names
                .iter()
                .map(|n| {
                    all.iter().find(|c| &c.name == n).cloned().ok_or_else(|| {
                        SimError::BadOption(format!(
                            "camera {n:?}: {} has {}",
                            sim.robot().name(),
                            all.iter()
                                .map(|c| c.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ))
                    })
                })
                .collect::<Result<_, _>>()?,
        };
        let renderer = match options.camera_timing {
            CameraTiming::Background if options.camera_rate_hz > 0.0 && !rendered.is_empty() => {
                Some(BackgroundRenderer::start()?)
            }
            _ => None,
        };
        Ok(SimNode {
            renderer,
            snapshot_writer: None,
            status: Every::new(rate).ok_or_else(|| {
                SimError::BadOption(format!("status rate {rate} Hz, expected > 0"))
            })?,
            cameras: Every::new(options.camera_rate_hz),
            rendered,
            truth: Every::new(options.ground_truth_rate_hz),
            snapshots: options.snapshot_every.and_then(|s| Every::new(1.0 / s)),
            drops: ChaCha8Rng::seed_from_u64(options.faults.drop_seed),
            sim,
            lcm,
            options,
            trajectories,
            grippers,
            clock,
            unreleased: None,
            delayed: VecDeque::new(),
            frames: 0,
            summary: RunSummary::default(),
        })
    }

    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    pub fn sim_mut(&mut self) -> &mut Sim {
        &mut self.sim
    }

    pub fn into_sim(self) -> Sim {
        self.sim
    }

    pub fn summary(&self) -> &RunSummary {
        &self.summary
    }

    /// Takes whatever commands have arrived.
    pub fn poll(&mut self) -> Result<(), SimError> {
        while self.lcm.handle_timeout(Duration::ZERO)? {}
        // Bytes that do not decode carry no command, and need not come from
        // the arm's commander at all (any program may publish on a channel):
        // they are logged and ignored, and the arm goes on with what it was
        // doing. A trajectory that decodes but is invalid faults the arm.
        while let Some(r) = self.trajectories.try_recv() {
            match r {
                Ok(m) => {
                    self.summary.trajectories += 1;
                    if self.sim.command_trajectory(&m.message).is_err() {
                        self.summary.rejected += 1;
                    }
                }
                Err(e) => {
                    self.summary.malformed += 1;
                    tracing::warn!(error = %e, "ignoring a malformed joint_trajectory_t");
                }
            }
        }
        while let Some(r) = self.grippers.try_recv() {
            match r {
                Ok(m) => {
                    self.summary.gripper_commands += 1;
                    if let Err(e) = self.sim.command_gripper(&m.message) {
                        tracing::warn!(error = %e, "gripper command refused");
                    }
                }
                Err(e) => {
                    self.summary.malformed += 1;
                    tracing::warn!(error = %e, "ignoring a malformed gripper_command_t");
                }
            }
        }
        Ok(())
    }

    /// Publishes unless the drop fault drops it; says whether it went out.
    fn publish<T: Message>(&mut self, channel: &str, msg: &T) -> Result<bool, SimError> {
        let f = self.options.faults.drop_fraction;
        // Always draw, so which messages drop does not depend on timing.
        let roll: f64 = self.drops.gen();
        if f > 0.0 && roll < f {
            self.summary.dropped += 1;
            return Ok(false);
        }
        self.lcm.publish(channel, msg)?;
        self.summary.published += 1;
        Ok(true)
    }

    /// Publishes whatever is due at the current simulated time.
    pub fn publish_due(&mut self) -> Result<(), SimError> {
        let t = self.sim.time();
        let cfg = self.sim.robot().config().clone();
        if self.status.due(t) {
            let s = self.sim.status();
            self.delayed
                .push_back((t + self.options.faults.status_delay, s));
        }
        while self.delayed.front().is_some_and(|(at, _)| *at <= t + 1e-9) {
            if let Some((_, s)) = self.delayed.pop_front() {
                // A dropped status is never seen, so never released.
                if self.publish(&cfg.channels.arm_status, &s)? && self.clock.is_some() {
                    self.unreleased = Some(s);
                }
            }
        }
        if self.truth.as_mut().is_some_and(|e| e.due(t)) {
            let g = self.sim.ground_truth();
            self.publish(&cfg.channels.ground_truth, &g)?;
        }
        self.publish_rendered(false)?;
        if self.cameras.as_mut().is_some_and(|e| e.due(t)) {
            match &mut self.renderer {
                Some(r) if r.busy => self.summary.frames_skipped += 1,
                Some(_) => {
                    self.frames += 1;
                    let captures = self
                        .rendered
                        .iter()
                        .map(|cam| {
                            CameraCapture::new(&self.sim, cam, self.frames)
                                .map(|c| (cam.channel.clone(), c))
                        })
                        .collect::<Result<Vec<_>, _>>()?;
                    if let Some(r) = &mut self.renderer {
                        r.submit(captures)?;
                    }
                }
                None => {
                    self.frames += 1;
                    for cam in &self.rendered.clone() {
                        for img in view::camera_images(&self.sim, cam, self.frames)? {
                            self.publish(&cam.channel, &img)?;
                        }
                    }
                    self.summary.frames += 1;
                }
            }
        }
        if self.snapshots.as_mut().is_some_and(|e| e.due(t)) {
            if let Some(dir) = self.options.snapshot_dir.clone() {
                let v = self
                    .options
                    .snapshot_view
                    .unwrap_or_else(|| View::default_for(&self.sim));
                let path = dir.join(format!("snapshot_{:08.3}.png", t));
                let writer = match &mut self.snapshot_writer {
                    Some(w) => w,
                    None => self.snapshot_writer.insert(SnapshotWriter::start(dir)?),
                };
                writer.submit(view::scene(&self.sim), v.camera()?, path)?;
            }
        }
        Ok(())
    }

    /// Publishes the background renderer's finished frame, if any (with
    /// `wait`, the frame in progress too).
    fn publish_rendered(&mut self, wait: bool) -> Result<(), SimError> {
        let Some(images) = self
            .renderer
            .as_mut()
            .map(|r| r.finished(wait))
            .transpose()?
            .flatten()
        else {
            return Ok(());
        };
        self.summary.frames += 1;
        for (channel, img) in images {
            self.publish(&channel, &img)?;
        }
        Ok(())
    }

    /// Lockstep: waits until the commander releases the last published
    /// status (or `stop`). Commands that arrive meanwhile are queued for the
    /// next step. A release of any other status (a previous simulator's, or
    /// one already released) is ignored. The awaited status goes out again
    /// every [`STATUS_REPEAT`]: a commander that started (or restarted)
    /// after it was sent would otherwise wait for a status for ever while
    /// the simulator waits for it.
    fn wait_for_release(&mut self, stop: &AtomicBool) -> Result<(), SimError> {
        let Some(awaited) = self.unreleased.as_ref().map(|s| s.utime) else {
            return Ok(());
        };
        let started = Instant::now();
        let mut next_report = Duration::from_secs(5);
        let mut next_repeat = STATUS_REPEAT;
        loop {
            if let Some(clock) = &self.clock {
                while let Some(r) = clock.try_recv() {
                    match r {
                        Ok(m) if m.message.utime == awaited => {
                            self.unreleased = None;
                            self.summary.releases += 1;
                            return Ok(());
                        }
                        Ok(_) => {}
                        Err(e) => {
                            self.summary.malformed += 1;
                            tracing::warn!(error = %e, "ignoring a malformed sim_clock_t");
                        }
                    }
                }
            }
            if stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            self.lcm.handle_timeout(Duration::from_millis(50))?;
            if started.elapsed() >= next_repeat {
                // Not through publish(): how many repeats go out depends on
                // the wall clock, and the drop fault's draws must not.
                if let Some(s) = &self.unreleased {
                    self.lcm
                        .publish(&self.sim.robot().config().channels.arm_status, s)?;
                    self.summary.status_repeats += 1;
                }
                next_repeat += STATUS_REPEAT;
            }
            if started.elapsed() >= next_report {
                tracing::info!(
                    channel = %self.sim.robot().config().channels.sim_clock,
                    status_utime = awaited,
                    waited_s = started.elapsed().as_secs_f64().round(),
                    "lockstep: the simulated clock waits for its commander to release the last status"
                );
                next_report += Duration::from_secs(10);
            }
        }
    }

    /// One cycle: take commands, step, publish what is due.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.poll()?;
        self.sim.step();
        self.summary.steps += 1;
        self.publish_due()
    }

    /// Runs until `duration` (if set) or until `stop` is raised. Paced to
    /// the wall clock with `realtime`, as fast as it goes otherwise.
    pub fn run(&mut self, stop: &AtomicBool) -> Result<RunSummary, SimError> {
        let start = Instant::now();
        let t0 = self.sim.time();
        self.publish_due()?;
        while !stop.load(Ordering::Relaxed) {
            self.wait_for_release(stop)?;
            if stop.load(Ordering::Relaxed) {
                break;
            }
            if let Some(d) = self.options.duration {
                if self.sim.time() - t0 >= d - 1e-9 {
                    break;
                }
            }
            self.step()?;
            if self.options.realtime {
                let ahead = (self.sim.time() - t0) - start.elapsed().as_secs_f64();
                if ahead > 0.0 {
                    // Wait for commands while ahead of the clock.
                    self.lcm
                        .handle_timeout(Duration::from_secs_f64(ahead.min(0.05)))?;
                }
            }
        }
        // The frame being rendered is not lost, nor any snapshot.
        self.publish_rendered(true)?;
        if let Some(mut w) = self.snapshot_writer.take() {
            self.summary.snapshots += w.finish()?;
        }
        self.summary.sim_time = self.sim.time() - t0;
        self.summary.wall_time = start.elapsed().as_secs_f64();
        Ok(self.summary.clone())
    }
}

/// Lockstep: how often a status waiting for its release is sent again.
const STATUS_REPEAT: Duration = Duration::from_millis(500);

/// LCM subscribes by regex: a channel name taken literally.
fn regex_literal(channel: &str) -> String {
    let mut s = String::with_capacity(channel.len() * 2);
    for c in channel.chars() {
        if !c.is_ascii_alphanumeric() && c != '_' {
            s.push('\\');
        }
        s.push(c);
    }
    s
}
