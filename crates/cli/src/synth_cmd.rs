//! `stair synth`: the synthetic training set (Sec. 3.2), or with
//! `--scene dishwasher` labelled racks from a robot's camera (Sec. 6.3),
//! with progress.

use anyhow::{bail, Context, Result};
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct SynthArgs {
    /// Number of images.
    #[arg(long, default_value_t = 2500)]
    count: usize,
    /// Output directory (created; an existing dataset there is resumed).
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Image size, WIDTHxHEIGHT (default 320x240; a rack's is its camera's).
    #[arg(long)]
    size: Option<String>,
    /// Object classes (default: the five training classes of Fig. 3; in a
    /// rack, Table 2's plate, bowl, mug and wine glass).
    #[arg(long, value_delimiter = ',')]
    classes: Vec<String>,
    /// `table`: random single objects on tables (Sec. 3.2); `dishwasher`:
    /// the simulator's racks as `--robot`'s camera sees them (Sec. 6.3).
    #[arg(long, default_value = "table")]
    scene: String,
    /// The robot whose camera sees the racks.
    #[arg(long, default_value = "stair1")]
    robot: String,
    /// The camera that sees the racks (default: the one `stair demo --scene
    /// dishwasher` looks with, the robot's stereo camera; STAIR 1's `wrist`
    /// sees them from the executive's wrist-camera viewpoints).
    #[arg(long)]
    camera: Option<String>,
}

fn parse_size(s: &str) -> Result<(u32, u32)> {
    let Some((w, h)) = s.split_once('x') else {
        bail!("--size {s:?}: expected WIDTHxHEIGHT, e.g. 320x240");
    };
    let parse = |v: &str| {
        v.trim()
            .parse::<u32>()
            .with_context(|| format!("--size {s:?}: {v:?} is not a number"))
    };
    Ok((parse(w)?, parse(h)?))
}

pub fn run(args: &SynthArgs) -> Result<()> {
    let start = std::time::Instant::now();
    let mut stderr = std::io::stderr();
    let progress = |p: synth::Progress| {
        let _ = write!(
            stderr,
            "\r{}/{} images ({} from an earlier run), {:.1} images/s, {:.0} s left   ",
            p.done, p.total, p.resumed, p.images_per_second, p.seconds_left
        );
    };
    let manifest = match args.scene.as_str() {
        "table" => {
            let (width, height) = parse_size(args.size.as_deref().unwrap_or("320x240"))?;
            let params = synth::Parameters {
                count: args.count,
                seed: args.seed,
                width,
                height,
                classes: if args.classes.is_empty() {
                    synth::training_classes()
                } else {
                    args.classes.clone()
                },
                scene: None,
                robot: None,
            };
            synth::generate(&args.out, &params, progress)
        }
        "dishwasher" => {
            let racks = rack_images(&args.robot, args.camera.as_deref())?;
            let (w, h) = racks.size();
            if let Some(size) = &args.size {
                if parse_size(size)? != (w, h) {
                    bail!(
                        "--size {size}: a rack is seen at its camera's size, {w}x{h} on {}",
                        args.robot
                    );
                }
            }
            if !args.classes.is_empty() {
                bail!(
                    "--classes: a rack holds Table 2's classes ({}); it takes no other",
                    sim::dataset::RACK_CLASSES.map(|c| c.name()).join(", ")
                );
            }
            racks.generate(&args.out, args.count, args.seed, progress)
        }
        other => bail!("--scene {other:?}: expected table or dishwasher"),
    }
    .with_context(|| format!("writing the dataset to {}", args.out.display()))?;
    let (width, height) = (manifest.parameters.width, manifest.parameters.height);
    eprintln!();
    let positives: usize = manifest
        .images
        .iter()
        .map(|r| r.labels.iter().filter(|l| l.visible).count())
        .sum();
    println!(
        "{} images ({}x{}) in {}, {} visible grasp labels, manifest hash {}, {:.1} s",
        manifest.images.len(),
        width,
        height,
        args.out.display(),
        positives,
        manifest.hash,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The rack images of `robot`'s `camera` (default: the one the demo looks
/// into a rack with): from the executive's wrist viewpoints over the rack
/// (as `stair demo --scene dishwasher --camera wrist` looks), or from a
/// camera fixed to the base with the arm at the camera's view pose.
fn rack_images(robot: &str, camera: Option<&str>) -> Result<sim::dataset::RackImages> {
    let robot = kinematics::Robot::load(robot).with_context(|| format!("--robot {robot}"))?;
    let camera = crate::demo_cmd::scene_camera(&robot, "dishwasher", camera)?;
    let viewpoints = match camera.parent {
        kinematics::CameraParent::Tool => {
            let cfg = nodes::executive::ExecutiveConfig {
                robot: robot.name().to_string(),
                look_at: crate::demo_cmd::demo_look_at(&robot),
                ..Default::default()
            };
            nodes::executive::wrist_viewpoints(&robot, &cfg, &camera.name)?
        }
        kinematics::CameraParent::Base => camera.view_pose.clone().into_iter().collect(),
    };
    Ok(sim::dataset::RackImages::new(
        robot,
        &camera.name,
        viewpoints,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(scene: &str, out: PathBuf) -> SynthArgs {
        SynthArgs {
            count: 1,
            out,
            seed: 0,
            size: None,
            classes: Vec::new(),
            scene: scene.into(),
            robot: "stair1".into(),
            camera: None,
        }
    }

    /// From the executive's viewpoints over the rack, the wrist camera sees
    /// the rack: the arm, placed there, is behind the camera. By default
    /// STAIR 1's racks are its stereo camera's, which sees them with the
    /// arm leant back out of view, and measures depth.
    #[test]
    fn the_views_of_a_rack_see_the_rack_not_the_arm() {
        let wrist = rack_images("stair1", Some("wrist")).unwrap();
        assert!(wrist.images_per_rack() >= 2);
        let stereo = rack_images("stair1", None).unwrap();
        assert_eq!(stereo.images_per_rack(), 1);
        let dir = tempfile::tempdir().unwrap();
        for (racks, index) in [(&wrist, 0), (&wrist, 1), (&stereo, 0)] {
            let params = racks.parameters(2, 3);
            let r = racks.render(dir.path(), index, &params).unwrap();
            assert_eq!(
                r.stereo_depth.is_some(),
                std::ptr::eq(racks, &stereo),
                "view {index}"
            );
            let r = racks.render(dir.path(), index, &params).unwrap();
            let ids = image::open(dir.path().join(&r.ids)).unwrap().to_luma16();
            let arm = ids
                .pixels()
                .filter(|p| p[0] as u32 == sim::world::ARM_ID)
                .count();
            let rack = ids
                .pixels()
                .filter(|p| {
                    p[0] as u32 >= sim::world::FIRST_FIXTURE_ID
                        && (p[0] as u32) < sim::world::ARM_ID
                })
                .count();
            let all = ids.pixels().count();
            assert!(
                arm * 10 < all,
                "view {index}: {arm} of {all} pixels are the arm"
            );
            assert!(
                rack * 4 > all,
                "view {index}: {rack} of {all} pixels are the rack"
            );
        }
    }

    #[test]
    fn options_a_rack_cannot_take_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = args("dishwasher", dir.path().join("racks"));
        a.classes = vec!["pencil".into()];
        let err = format!("{:#}", run(&a).unwrap_err());
        assert!(
            err.contains("--classes") && err.contains("wine-glass"),
            "{err}"
        );
        a.classes.clear();
        a.size = Some("640x480".into());
        let err = format!("{:#}", run(&a).unwrap_err());
        assert!(err.contains("its camera's size, 320x240"), "{err}");
        let err = format!(
            "{:#}",
            run(&args("kitchen", dir.path().join("k"))).unwrap_err()
        );
        assert!(err.contains("expected table or dishwasher"), "{err}");
        let mut a = args("dishwasher", dir.path().join("r"));
        a.robot = "stair9".into();
        assert!(format!("{:#}", run(&a).unwrap_err()).contains("--robot stair9"));
        let mut a = args("dishwasher", dir.path().join("r"));
        a.camera = Some("mast".into());
        let err = format!("{:#}", run(&a).unwrap_err());
        assert!(
            err.contains("--camera mast") && err.contains("wrist, stereo"),
            "{err}"
        );
    }
}
