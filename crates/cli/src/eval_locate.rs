//! `stair eval-locate`: the paper's synthetic 3-D error (Sec. 6.1 reports
//! 0.81 cm) on rendered scenes: every view through the detector, all views
//! through the counting algorithm, the best point against the grasp labels.

use anyhow::{Context, Result};
use nalgebra::{Point3, Rotation3, Vector3};
use objects::scene::{labelled_scene, SceneOptions};
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct EvalLocateArgs {
    /// Number of scenes.
    #[arg(long, default_value_t = 20)]
    scenes: usize,
    #[arg(long, default_value = "config/models/default.json")]
    model: PathBuf,
    /// Views per scene, spread around the object.
    #[arg(long, default_value_t = 2)]
    views: usize,
    /// Azimuth between neighbouring views, degrees (two wrist-camera views
    /// 30 degrees apart constrain depth poorly when looking down steeply).
    #[arg(long, default_value_t = 60.0)]
    spread_deg: f64,
    #[arg(long, default_value_t = 100)]
    seed: u64,
    /// Use the true projections of the labels each view sees as the
    /// candidates instead of the detector's: separates the locator's error
    /// from the detector's.
    #[arg(long)]
    oracle: bool,
    /// Detect with each scene's class-specific model (Sec. 6.4).
    #[arg(long)]
    class_specific: bool,
    /// Reject points whose image windows disagree between the views
    /// (footnote 5's correspondence check, locate's default settings).
    #[arg(long)]
    correspondence: bool,
    /// Search with the height prior the locator node uses (Sec. 3.4).
    #[arg(long)]
    height_prior: bool,
    /// Also report the error of the nearest of the best K hypotheses: what
    /// the executive's retries with the next hypothesis could reach.
    #[arg(long, default_value_t = 1)]
    top_k: usize,
}

/// The best hypothesis's error against the label nearest it, and the
/// nearest of the best K's.
#[derive(Clone, Copy)]
struct Score {
    first: f64,
    /// The best hypothesis's distance from the nearest label's grasp region
    /// (the part's surface plus the gripper's compliance): the paper's
    /// Table 1 measure.
    region: f64,
    nearest: f64,
    /// How far the best hypothesis's closing direction is from the label's,
    /// radians; `None` where the label closes vertically.
    closing: Option<f64>,
}

/// The Appendix counts an orientation right within 30 degrees.
const CLOSING_TOLERANCE_DEG: f64 = 30.0;

/// Centimetres to two decimals, or "-" when there is nothing to average.
fn cm(metres: Option<f64>) -> String {
    metres.map_or("-".into(), |m| format!("{:.2}", 100.0 * m))
}

/// Mean and median (upper) of sorted values, if any.
fn mean_median(sorted: &[f64]) -> (Option<f64>, Option<f64>) {
    if sorted.is_empty() {
        return (None, None);
    }
    (
        Some(sorted.iter().sum::<f64>() / sorted.len() as f64),
        Some(sorted[sorted.len() / 2]),
    )
}

pub fn run(args: &EvalLocateArgs) -> Result<()> {
    if args.scenes == 0 {
        anyhow::bail!("--scenes 0: expected at least one scene to evaluate");
    }
    let mut ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).expect("valid patch");
    let models = detector::load_models(&args.model, &ex)?;
    let classes = objects::ObjectClass::TRAINING;
    let opts = SceneOptions::default();
    let mut errors: BTreeMap<String, Vec<Score>> = BTreeMap::new();
    let mut failures: BTreeMap<String, Vec<String>> = BTreeMap::new();
    // The same prior for every scene: built once, as the node does.
    let height_prior = args
        .height_prior
        .then(crate::node_cmd::training_height_prior);
    for k in 0..args.scenes {
        let seed = synth::image_seed(args.seed, k);
        let ls = labelled_scene(seed, &classes, &opts).context("building a scene")?;
        let class = ls
            .model
            .class
            .map_or("user".to_string(), |c| c.name().to_string());
        let target = Point3::from(ls.object_pose.translation.vector);
        let eye0 = ls.camera.centre();
        let mut views = Vec::new();
        let mut grays = Vec::new();
        for v in 0..args.views {
            let az = (v as f64 - (args.views as f64 - 1.0) / 2.0) * args.spread_deg.to_radians();
            let eye = target + Rotation3::from_axis_angle(&Vector3::z_axis(), az) * (eye0 - target);
            let cam =
                camera::PinholeCamera::look_at(*ls.camera.intrinsics(), eye, target, Vector3::z())?;
            let rendered = render::render(
                &ls.scene,
                &cam,
                &render::RenderOptions {
                    seed: seed ^ v as u64,
                    ..Default::default()
                },
            )?;
            let candidates = if args.oracle {
                // What a perfect detector would report: the labels this view
                // sees, in the image and not hidden behind something opaque.
                ls.image_labels_from(&cam)?
                    .iter()
                    .filter(|l| l.visibility == objects::scene::Visibility::Visible)
                    .map(|l| locate::Candidate {
                        u: l.centre.x,
                        v: l.centre.y,
                        probability: 0.9,
                        wrist_angle: l.angle,
                        depth: None,
                    })
                    .collect()
            } else {
                let model_class = args.class_specific.then_some(class.as_str());
                detector::detect(&mut ex, &models, model_class, &rendered.rgb, 0.1)?.candidates
            };
            grays.push(image::imageops::grayscale(&rendered.rgb));
            views.push(locate::View {
                name: format!("scene{k}/view{v}"),
                camera: cam,
                candidates,
                background: 0.02,
            });
        }
        // A workspace around the object, standing in for the arm's reach.
        let cfg = locate::LocatorConfig {
            grid: locate::GridSpec {
                min: [target.x - 0.15, target.y - 0.15, opts.table_height],
                max: [target.x + 0.15, target.y + 0.15, opts.table_height + 0.25],
                cell: 0.01,
            },
            table_z: Some(opts.table_height),
            height_prior: height_prior.clone(),
            top_k: args.top_k,
            correspondence: args
                .correspondence
                .then(locate::CorrespondenceConfig::default),
            ..Default::default()
        };
        let gray_views: Vec<locate::GrayView<'_>> = grays
            .iter()
            .map(|g| locate::GrayView {
                width: g.width() as usize,
                height: g.height() as usize,
                pixels: g.as_raw(),
            })
            .collect();
        let images = args.correspondence.then_some(gray_views.as_slice());
        let outcome = locate::Locator::new(cfg).and_then(|mut l| l.locate(&views, images));
        match outcome {
            Ok(found) => {
                let nearest_label = |p: &Point3<f64>| {
                    ls.grasps
                        .iter()
                        .map(|g| (g.offset_from_axis(p).norm(), g))
                        .min_by(|a, b| a.0.total_cmp(&b.0))
                };
                let best = &found.hypotheses[0];
                let (first, label) =
                    nearest_label(&best.position).context("a scene without grasp labels")?;
                let nearest = found
                    .hypotheses
                    .iter()
                    .filter_map(|h| nearest_label(&h.position).map(|(d, _)| d))
                    .fold(f64::INFINITY, f64::min);
                let closing = label.horizontal_closing_error(best.wrist_angle);
                let region = ls
                    .grasps
                    .iter()
                    .map(|g| g.distance_from_region(&best.position))
                    .fold(f64::INFINITY, f64::min);
                errors.entry(class).or_default().push(Score {
                    first,
                    region,
                    nearest,
                    closing,
                });
            }
            Err(e) => failures.entry(class).or_default().push(e.to_string()),
        }
        eprint!("\r{}/{} scenes", k + 1, args.scenes);
    }
    eprintln!();
    let nearest_title = format!("nearest of {} (cm)", args.top_k);
    println!(
        "{:<16} {:>7} {:>16} {:>12} {:>12} {:>20} {:>9} {:>12}",
        "class",
        "scenes",
        "mean error (cm)",
        "median (cm)",
        "region (cm)",
        nearest_title,
        "no point",
        "closing <30°"
    );
    let names: std::collections::BTreeSet<&String> = errors.keys().chain(failures.keys()).collect();
    let row = |name: &str, scores: &[Score], failed: usize| {
        let sorted = |f: fn(&Score) -> f64| {
            let mut v: Vec<f64> = scores.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            v
        };
        let (mean, median) = mean_median(&sorted(|s| s.first));
        let (nearest_mean, _) = mean_median(&sorted(|s| s.nearest));
        let (region_mean, _) = mean_median(&sorted(|s| s.region));
        // The Appendix's requirement: the predicted angle within 30 degrees.
        let judged: Vec<f64> = scores.iter().filter_map(|s| s.closing).collect();
        let within = judged
            .iter()
            .filter(|e| **e <= CLOSING_TOLERANCE_DEG.to_radians())
            .count();
        let closing = if judged.is_empty() {
            "-".to_string()
        } else {
            format!("{:.0}%", 100.0 * within as f64 / judged.len() as f64)
        };
        println!(
            "{:<16} {:>7} {:>16} {:>12} {:>12} {:>20} {:>9} {:>12}",
            name,
            scores.len() + failed,
            cm(mean),
            cm(median),
            cm(region_mean),
            cm(nearest_mean),
            failed,
            closing
        );
    };
    let (mut all, mut all_failed) = (Vec::new(), 0);
    for name in names {
        let scores = errors.get(name).cloned().unwrap_or_default();
        let failed = failures.get(name).map_or(0, Vec::len);
        all_failed += failed;
        row(name, &scores, failed);
        all.extend(scores);
    }
    row("all", &all, all_failed);
    for (class, why) in &failures {
        for w in why {
            println!("no point for a {class}: {w}");
        }
    }
    Ok(())
}
