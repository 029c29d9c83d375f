//! `stair sim`: the simulator as an LCM process standing in for STAIR 1 or
//! STAIR 2 (or, with `--pick`, a scripted pick in-process), and
//! `stair bench sim`: its speed.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use sim::node::{CameraTiming, Faults, NodeOptions, SimNode};
use sim::pick::{self, PickOptions};
use sim::view::{self, View};
use sim::{ObjectSpec, SceneKind, Sim, SimOptions};

#[derive(clap::Args, Clone, Debug)]
pub struct SimArgs {
    /// Robot: stair1, stair2 or a robot .toml file.
    #[arg(long, default_value = "stair1")]
    pub robot: String,
    /// Scene: table (one object on the table), boxes (raised on a box),
    /// dishwasher (a rack with several items).
    #[arg(long, default_value = "table")]
    pub scene: String,
    /// Object: a class name (mug, pencil, ...) or an .obj/.stl file.
    #[arg(long, default_value = "mug")]
    pub object: String,
    /// Seeds the object instance, its pose and the scene layout.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Pace the simulation to the wall clock (default: as fast as it goes).
    #[arg(long)]
    pub realtime: bool,
    /// Write a snapshot PNG every this many simulated seconds.
    #[arg(long, requires = "snapshot_dir")]
    pub snapshot_every: Option<f64>,
    #[arg(long)]
    pub snapshot_dir: Option<PathBuf>,
    /// LCM URL (default: $LCM_DEFAULT_URL or the stack's udpm URL; run
    /// udpm inside `stair netns -- ...`).
    #[arg(long)]
    pub lcm_url: Option<String>,
    /// Stop after this many simulated seconds (default: run until killed).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Camera frames per simulated second, per camera (0: no images).
    #[arg(long, default_value_t = 5.0)]
    pub camera_hz: f64,
    /// Render only these cameras (repeat or separate with commas; default:
    /// all the robot's): a stack watching one camera need not wait for the
    /// others' frames.
    #[arg(long = "camera", value_name = "NAME", value_delimiter = ',')]
    pub cameras: Vec<String>,
    /// Render every due frame before the physics goes on (the same frames
    /// on any machine, at the renderer's pace). Default: frames render on
    /// their own thread while the physics runs, and due frames are skipped
    /// while the renderer is busy, as a real camera's rate limits it.
    #[arg(long)]
    pub camera_every_frame: bool,
    /// Step past each published arm status only when its commander releases
    /// it (a `sim_clock_t` on the robot's `channels.sim_clock`, as the
    /// executive's `--lockstep` sends): the world waits while the stack
    /// thinks, so the same seed gives the same pick on any machine. Renders
    /// every frame in step (implies --camera-every-frame).
    #[arg(long)]
    pub lockstep: bool,
    /// Fault injection: drop this fraction of published messages (seeded).
    #[arg(long, default_value_t = 0.0)]
    pub drop_fraction: f64,
    /// Fault injection: publish arm status this many seconds late.
    #[arg(long, default_value_t = 0.0)]
    pub status_delay: f64,
    /// Fault injection: this joint (name or index) seizes at start.
    #[arg(long)]
    pub freeze_joint: Option<String>,
    /// Instead of serving LCM: run a scripted grasp from the object's labels
    /// in-process, judge it as Sec. 6 does, and print a JSON report.
    #[arg(long)]
    pub pick: bool,
    /// With --pick: seconds to hold the lifted object (the paper: 30).
    #[arg(long, default_value_t = 30.0)]
    pub hold: f64,
    /// With --pick: write the pick as an animated GIF.
    #[arg(long)]
    pub gif: Option<PathBuf>,
}

fn sim_options(a: &SimArgs) -> Result<(kinematics::Robot, SimOptions)> {
    let robot = kinematics::Robot::load(&a.robot)?;
    let scene: SceneKind = a.scene.parse()?;
    let object: ObjectSpec = a.object.parse()?;
    let mut o = SimOptions::new(scene, object, a.seed);
    // Status and images carry the simulated clock started at the wall clock.
    o.epoch_utime = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as i64)
        .unwrap_or(0);
    Ok((robot, o))
}

fn joint_index(robot: &kinematics::Robot, s: &str) -> Result<usize> {
    let names = robot.joint_names();
    if let Some(i) = names.iter().position(|n| n == s) {
        return Ok(i);
    }
    match s.parse::<usize>() {
        Ok(i) if i < names.len() => Ok(i),
        _ => bail!(
            "no joint {s:?} on {} (joints: {}, or an index 0..{})",
            robot.name(),
            names.join(", "),
            names.len()
        ),
    }
}

pub fn run(a: &SimArgs) -> Result<()> {
    if a.pick {
        return run_pick(a);
    }
    let (robot, options) = sim_options(a)?;
    let freeze = a
        .freeze_joint
        .as_deref()
        .map(|s| joint_index(&robot, s))
        .transpose()?;
    let t = Instant::now();
    let sim = Sim::new(robot, options)?;
    tracing::info!(robot = %a.robot, scene = %a.scene, object = %a.object, seed = a.seed, build_s = t.elapsed().as_secs_f64(), "simulator ready");
    let url = a.lcm_url.clone().unwrap_or_else(|| {
        std::env::var(lcm::URL_ENV).unwrap_or_else(|_| lcm::DEFAULT_URL.to_string())
    });
    let lcm = lcm::Lcm::new(&url).with_context(|| format!("opening LCM at {url}"))?;
    let node_options = NodeOptions {
        realtime: a.realtime,
        duration: a.duration,
        camera_rate_hz: a.camera_hz,
        cameras: (!a.cameras.is_empty()).then(|| a.cameras.clone()),
        camera_timing: if a.camera_every_frame || a.lockstep {
            CameraTiming::EveryFrame
        } else {
            CameraTiming::Background
        },
        snapshot_every: a.snapshot_every,
        snapshot_dir: a.snapshot_dir.clone(),
        faults: Faults {
            drop_fraction: a.drop_fraction,
            drop_seed: a.seed,
            status_delay: a.status_delay,
            freeze_joint: freeze,
        },
        lockstep: a.lockstep,
        ..NodeOptions::default()
    };
    let mut node = SimNode::new(sim, &lcm, node_options)?;
    // SIGTERM (the launcher's stop) and Ctrl-C end the run at a step
    // boundary: the frame being rendered is published and the summary printed.
    let s = node.run(crate::launch::stop_flag())?;
    eprintln!(
        "simulated {:.2} s in {:.2} s wall ({:.1}x real time): {} steps, {} messages published ({} dropped), {} trajectories ({} rejected), {} gripper commands, {} malformed commands ignored, {} snapshots, {} camera frames ({} skipped while rendering)",
        s.sim_time,
        s.wall_time,
        s.sim_time / s.wall_time.max(1e-9),
        s.steps,
        s.published,
        s.dropped,
        s.trajectories,
        s.rejected,
        s.gripper_commands,
        s.malformed,
        s.snapshots,
        s.frames,
        s.frames_skipped
    );
    if a.lockstep {
        eprintln!(
            "lockstep: {} statuses released, {} sent again while waiting for their release",
            s.releases, s.status_repeats
        );
    }
    Ok(())
}

fn run_pick(a: &SimArgs) -> Result<()> {
    let (robot, options) = sim_options(a)?;
    let pick_options = PickOptions {
        hold: a.hold,
        ..PickOptions::default()
    };
    let (mut sim, _) =
        pick::placed_for_pick(&robot, &options, &pick_options).with_context(|| {
            format!(
                "no placement of the {} in the {} scene gives {} a grasp it can reach \
                 (the last one tried says why)",
                a.object,
                a.scene,
                robot.name()
            )
        })?;
    let view = View {
        width: 320,
        height: 240,
        ..View::default_for(&sim)
    };
    let mut frames = Vec::new();
    let mut error = None;
    // A frame every 0.25 s of the approach and lift, every 2 s of the hold.
    let mut n = 0u64;
    let per_frame = (0.25 / sim.dt()).round() as u64;
    let t = Instant::now();
    let report = pick::run_pick_observed(&mut sim, &pick_options, &mut |s: &Sim| {
        n += 1;
        if a.gif.is_some() && error.is_none() {
            let every = if s.time() > 12.0 {
                per_frame * 8
            } else {
                per_frame
            };
            if n.is_multiple_of(every) {
                match view::snapshot(s, &view, &view::camera_options(0)) {
                    Ok(f) => frames.push(f),
                    Err(e) => error = Some(e),
                }
            }
        }
    });
    let wall = t.elapsed().as_secs_f64();
    if let Some(e) = error {
        return Err(e.into());
    }
    if let Some(path) = &a.gif {
        view::save_gif(&frames, path, 120)?;
        eprintln!("wrote {} frames to {}", frames.len(), path.display());
    }
    let json = serde_json::json!({
        "robot": report.robot,
        "object": report.object,
        "scene": a.scene,
        "seed": a.seed,
        "success": report.success,
        "reason": report.reason,
        "label": report.plan.as_ref().map(|p| p.label),
        "lifted_by_m": report.lifted_by,
        "height_after_hold_m": report.held_at,
        "slip_mm": report.slip_m * 1e3,
        "slip_deg": report.slip_deg,
        "hold_s": a.hold,
        "sim_time_s": report.sim_time,
        "wall_time_s": wall,
    });
    println!("{json}");
    if !report.success {
        std::process::exit(1);
    }
    Ok(())
}

#[derive(clap::Args, Clone, Debug)]
pub struct BenchSimArgs {
    /// Timed repetitions per figure (the median is printed).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Also run the scripted grasp sweep with the full 30 s hold over every
    /// class on both robots.
    #[arg(long)]
    pub sweep: bool,
    /// Seed of the sweep's object instances.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn bench(a: &BenchSimArgs) -> Result<()> {
    let rounds = a.rounds.max(1);
    for name in ["stair1", "stair2"] {
        let robot = kinematics::Robot::load(name)?;
        let options = SimOptions::new(
            SceneKind::Table,
            ObjectSpec::Class(objects::ObjectClass::Mug),
            1,
        );
        // Physics alone: 10 simulated seconds of the arm holding still
        // beside the object, and of the arm sweeping a trajectory.
        let mut idle = Vec::new();
        let mut moving = Vec::new();
        for _ in 0..rounds {
            let mut s = Sim::new(robot.clone(), options.clone())?;
            let t = Instant::now();
            s.run_for(10.0);
            idle.push(10.0 / t.elapsed().as_secs_f64());
            let home = s.joint_positions();
            let mut to = home.clone();
            to[0] += 0.8;
            let d = sim::trajectory::min_duration(&robot, &home, &to);
            let msg = sim::trajectory::straight_line(&robot, 1, 0, &home, &to, d, 10);
            s.command_trajectory(&msg).map_err(anyhow::Error::msg)?;
            let t = Instant::now();
            s.run_for(10.0);
            moving.push(10.0 / t.elapsed().as_secs_f64());
        }
        println!(
            "{name}: physics (arm + table + mug, dt {:.4} s): {:.1}x real time idle, {:.1}x moving (median of {rounds})",
            1.0 / 240.0,
            median(idle),
            median(moving)
        );
        // The paper's 30 s hold with an object in the hand.
        let pick_options = PickOptions::default();
        let mut holds = Vec::new();
        let mut ok = true;
        for _ in 0..rounds.min(3) {
            let (mut s, _) = pick::placed_for_pick(
                &robot,
                &options,
                &PickOptions {
                    hold: 0.0,
                    ..pick_options.clone()
                },
            )?;
            let r = pick::run_pick(
                &mut s,
                &PickOptions {
                    hold: 0.0,
                    ..pick_options.clone()
                },
            );
            ok &= r.success;
            let t = Instant::now();
            s.run_for(30.0);
            holds.push(t.elapsed().as_secs_f64());
        }
        println!(
            "{name}: 30 s hold of a lifted mug: {:.2} s wall (median){}",
            median(holds),
            if ok {
                ""
            } else {
                " (the pick before it failed)"
            }
        );
        // Cameras while stepping: one frame per camera per 0.1 s simulated.
        let mut s = Sim::new(robot.clone(), options.clone())?;
        let mut rates = Vec::new();
        for _ in 0..rounds {
            let t = Instant::now();
            let mut frames = 0;
            for k in 0..10u64 {
                s.run_for(0.1);
                for cam in &robot.config().cameras {
                    frames += view::camera_images(&s, cam, k)?.len().min(1);
                }
            }
            rates.push(frames as f64 / t.elapsed().as_secs_f64());
        }
        let cams: Vec<String> = robot
            .config()
            .cameras
            .iter()
            .map(|c| {
                format!(
                    "{} {}x{}{}",
                    c.name,
                    c.width,
                    c.height,
                    if c.stereo { " + depth" } else { "" }
                )
            })
            .collect();
        println!(
            "{name}: camera frames while stepping ({}): {:.1} frames/s (median)",
            cams.join(", "),
            median(rates)
        );
    }
    if a.sweep {
        sweep(a.seed)?;
    }
    Ok(())
}

/// Scripted picks with the full 30 s hold over every class on both robots.
fn sweep(seed: u64) -> Result<()> {
    let pick_options = PickOptions::default();
    for name in ["stair1", "stair2"] {
        let robot = kinematics::Robot::load(name)?;
        let mut ok = Vec::new();
        let mut failed = Vec::new();
        for &class in objects::ObjectClass::ALL {
            let options =
                SimOptions::new(sim::pick::scene_for(class), ObjectSpec::Class(class), seed);
            let t = Instant::now();
            let r = match pick::placed_for_pick(&robot, &options, &pick_options) {
                Ok((mut s, _)) => pick::run_pick(&mut s, &pick_options),
                Err(e) => {
                    failed.push(format!("{class}: {e}"));
                    continue;
                }
            };
            println!(
                "{name} {class:16} {} lifted {:.3} m, after 30 s {:.3} m, slip {:.1} mm {:.1} deg, {:.2} s wall{}",
                if r.success { "ok  " } else { "FAIL" },
                r.lifted_by,
                r.held_at,
                r.slip_m * 1e3,
                r.slip_deg,
                t.elapsed().as_secs_f64(),
                if r.success { String::new() } else { format!(": {}", r.reason) }
            );
            if r.success {
                ok.push(class);
            } else {
                failed.push(format!("{class}: {}", r.reason));
            }
        }
        let training = ok.iter().filter(|c| c.is_training()).count();
        let novel = ok.len() - training;
        println!(
            "{name}: {training}/5 training classes, {novel}/{} novel classes picked and held 30 s",
            objects::ObjectClass::novel().count()
        );
    }
    Ok(())
}
