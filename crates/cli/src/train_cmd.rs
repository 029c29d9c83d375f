//! `stair train` and `stair eval` over `stair synth` datasets.

use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use synth::ImageRecord;

#[derive(clap::Args)]
pub struct TrainArgs {
    /// A `stair synth` output directory; repeat it to train on several sets
    /// as one (the table scenes and rack images for the dishwasher, Sec. 6.3).
    #[arg(long, required = true)]
    data: Vec<PathBuf>,
    /// Where to write the model (JSON; written atomically).
    #[arg(long)]
    out: PathBuf,
    /// Train on these classes only (Sec. 6.4); default: every class in the data.
    #[arg(long, value_delimiter = ',')]
    classes: Vec<String>,
    /// Also fit one model per class, selected by class at prediction time.
    #[arg(long)]
    per_class: bool,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Fraction of the images held out for the metrics printed at the end.
    #[arg(long, default_value_t = 0.1)]
    holdout: f64,
    /// L2 penalty on the (standardised) weights.
    #[arg(long, default_value_t = 1.0)]
    l2: f64,
    /// Negatives drawn per positive from each image before the fit, which
    /// then balances them 1:1 (more gives the fit more varied negatives).
    #[arg(long, default_value_t = 3)]
    negatives_per_image: usize,
    /// Negatives fitted per positive (the model's probabilities stay
    /// balanced-prior whatever the ratio; more gives more varied negatives).
    #[arg(long, default_value_t = 1.0)]
    negative_ratio: f64,
    /// Fit on the filter energies as they are, without the log compression
    /// (see `learn::Standardizer`) that is the default.
    #[arg(long)]
    raw_energies: bool,
    /// Fit Eq. 2 alone, without the context stage on its map
    /// (`learn::context`) that is the default.
    #[arg(long)]
    no_context: bool,
    /// The context stage's window radius, in patches.
    #[arg(long, default_value_t = learn::context::DEFAULT_RADIUS)]
    context_radius: usize,
    /// Append the depth features of the stereo camera's images (918 per
    /// patch, Sec. 3.3). Images without a stereo measurement (other
    /// cameras) get the depth group of a patch where stereo failed.
    #[arg(long)]
    stereo_depth: bool,
    /// Make every image grey before its features (Sec. 6.3's dishwasher
    /// model "did not use color information"); the detector then does the
    /// same with the model.
    #[arg(long)]
    grayscale: bool,
}

#[derive(clap::Args)]
pub struct EvalArgs {
    #[arg(long)]
    model: PathBuf,
    /// A `stair synth` output directory (use another seed than training).
    #[arg(long)]
    data: PathBuf,
    /// Use the class-specific model of each image's class (Sec. 6.4).
    #[arg(long)]
    class_specific: bool,
}

fn print_metrics(scores: &detector::Scores) -> Result<()> {
    let mut by_class: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, c) in scores.classes.iter().enumerate() {
        by_class.entry(c).or_default().push(i);
    }
    println!(
        "{:<16} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "class", "patches", "positive", "bal.acc", "precision", "recall", "ROC AUC"
    );
    let row = |name: &str, m: &detector::Metrics| {
        println!(
            "{:<16} {:>9} {:>9} {:>8.1}% {:>9} {:>8.1}% {:>9.4}",
            name,
            m.patches,
            m.positives,
            100.0 * m.balanced_accuracy,
            m.precision
                .map_or("-".into(), |p| format!("{:.1}%", 100.0 * p)),
            100.0 * m.recall,
            m.roc_auc
        );
    };
    for (class, idx) in &by_class {
        let p: Vec<f64> = idx.iter().map(|&i| scores.probability[i]).collect();
        let l: Vec<bool> = idx.iter().map(|&i| scores.labels[i]).collect();
        match detector::metrics(&p, &l, None) {
            Ok(m) => row(class, &m),
            Err(e) => println!("{class:<16} {e}"),
        }
    }
    let all = detector::metrics(
        &scores.probability,
        &scores.labels,
        Some((&scores.predicted_angles, &scores.true_angles)),
    )?;
    row("all", &all);
    print_false_positives_by_distance(scores);
    if let Some(o) = all.orientation_within_30 {
        println!(
            "orientation: {:.1}% of {} predicted angles within 30 degrees",
            100.0 * o,
            scores.true_angles.len()
        );
    }
    Ok(())
}

/// Where the false positives (P >= 0.5 on a negative) lie: next to a label
/// (its own object, often the same part) or far from any.
fn print_false_positives_by_distance(scores: &detector::Scores) {
    let bands: [(&str, u32, u32); 4] = [
        ("1 patch", 1, 1),
        ("2 patches", 2, 2),
        ("3-5 patches", 3, 5),
        ("farther/none", 6, u32::MAX),
    ];
    let parts: Vec<String> = bands
        .iter()
        .filter_map(|&(name, lo, hi)| {
            let (mut n, mut fp) = (0usize, 0usize);
            for i in 0..scores.labels.len() {
                let d = scores.distance_to_positive[i];
                if !scores.labels[i] && (lo..=hi).contains(&d) {
                    n += 1;
                    fp += usize::from(scores.probability[i] >= 0.5);
                }
            }
            (n > 0).then(|| format!("{name}: {:.1}% of {n}", 100.0 * fp as f64 / n as f64))
        })
        .collect();
    println!(
        "false positives by distance to the nearest label: {}",
        parts.join(", ")
    );
}

fn extractor() -> vision::FeatureExtractor {
    vision::FeatureExtractor::new(detector::DEFAULT_PATCH).expect("the default patch size is valid")
}

/// The directories, for messages.
fn data_dirs(dirs: &[PathBuf]) -> String {
    dirs.iter()
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

pub fn train(args: &TrainArgs) -> Result<()> {
    if !(0.0..1.0).contains(&args.holdout) {
        bail!("--holdout {} must be in [0, 1)", args.holdout);
    }
    let manifest = detector::read_datasets(&args.data)?;
    // `read_datasets` joined each image's name to its set's directory.
    let root = Path::new("");
    let (mut fit, mut held): (Vec<ImageRecord>, Vec<ImageRecord>) = (Vec::new(), Vec::new());
    for r in &manifest.images {
        // A seeded split, stable under reordering: by each image's own hash.
        let u = (synth::image_seed(args.seed ^ 0x5eed, r.index) >> 11) as f64 / (1u64 << 53) as f64;
        if u < args.holdout {
            held.push(r.clone());
        } else {
            fit.push(r.clone());
        }
    }
    if !args.classes.is_empty() {
        fit.retain(|r| args.classes.contains(&r.class));
        held.retain(|r| args.classes.contains(&r.class));
        if fit.is_empty() {
            bail!(
                "no training image of the classes {:?} in {}",
                args.classes,
                data_dirs(&args.data)
            );
        }
    }
    let inputs = detector::Inputs {
        depth: args.stereo_depth,
        grayscale: args.grayscale,
    };
    if inputs.depth {
        let with_depth = fit.iter().filter(|r| r.stereo_depth.is_some()).count();
        if with_depth == 0 {
            bail!(
                "--stereo-depth: no training image in {} has a stereo depth image \
                 (expected a stereo camera's set, e.g. `stair synth --scene dishwasher --robot stair2`)",
                data_dirs(&args.data)
            );
        }
        eprintln!(
            "{with_depth} of {} training images have stereo depth",
            fit.len()
        );
    }
    let start = std::time::Instant::now();
    let total = fit.len();
    eprintln!("computing features of {total} images ...");
    let rows = detector::training_rows(
        root,
        &fit,
        detector::DEFAULT_PATCH,
        inputs,
        args.negatives_per_image,
        args.seed,
        |n| {
            if n % 250 == 0 || n == total {
                eprintln!(
                    "  {n}/{total} images, {:.1} s",
                    start.elapsed().as_secs_f64()
                );
            }
        },
    )?;
    let n = rows.labels.len();
    eprintln!(
        "{n} training patches ({} positive); fitting ...",
        rows.labels.iter().filter(|&&l| l).count()
    );
    let x = learn::Features::new(&rows.features, n, rows.dims)?;
    let classes: Vec<&str> = rows.classes.iter().map(String::as_str).collect();
    let data = learn::TrainingData {
        features: x,
        labels: &rows.labels,
        angles: Some(&rows.angles),
        classes: Some(&classes),
    };
    let cfg = learn::TrainConfig {
        params: learn::TrainingParams {
            logistic: learn::LogisticConfig {
                l2: args.l2,
                ..Default::default()
            },
            seed: args.seed,
            class_filter: (!args.classes.is_empty()).then(|| args.classes.clone()),
            per_class: args.per_class,
            log_features: !args.raw_energies,
            negatives_per_positive: Some(args.negative_ratio),
            grayscale: args.grayscale,
            ..Default::default()
        },
        ..Default::default()
    };
    let layout = inputs.model_layout(&extractor());
    let mut models = learn::train(&data, layout, &manifest.hash, &cfg)?;
    drop(rows);
    if !args.no_context {
        let params = learn::ContextParams {
            radius: args.context_radius,
            negatives_per_image: args.negatives_per_image,
            logistic: cfg.params.logistic.clone(),
            seed: args.seed,
        };
        fit_context_stages(root, &fit, &mut models, &params, start)?;
        models.training.context = Some(params);
    }
    models
        .save(&args.out)
        .with_context(|| format!("saving the model to {}", args.out.display()))?;
    eprintln!(
        "model written to {} after {:.1} s",
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    if held.is_empty() {
        println!("no held-out images (--holdout 0)");
        return Ok(());
    }
    println!("held-out: {} images, the general model", held.len());
    let scores = detector::score(root, &held, detector::DEFAULT_PATCH, &models, false)?;
    print_metrics(&scores)?;
    if args.per_class {
        println!("held-out: each image's class-specific model");
        let scores = detector::score(root, &held, detector::DEFAULT_PATCH, &models, true)?;
        print_metrics(&scores)?;
    }
    Ok(())
}

/// Fits the context stage of the general model on its maps of the training
/// images, and with `--per-class` each class model's on its class's images.
fn fit_context_stages(
    root: &Path,
    fit: &[ImageRecord],
    models: &mut learn::ModelSet,
    params: &learn::ContextParams,
    start: std::time::Instant,
) -> Result<()> {
    let total = fit.len();
    let progress = |n: usize| {
        if n.is_multiple_of(500) || n == total {
            eprintln!("  {n}/{total} maps, {:.1} s", start.elapsed().as_secs_f64());
        }
    };
    let per_class = !models.per_class.is_empty();
    eprintln!("fitting the context stages on the first stage's maps ...");
    let images = detector::context_images(
        root,
        fit,
        detector::DEFAULT_PATCH,
        models,
        per_class,
        progress,
    )?;
    let general: Vec<learn::ContextImage> = images.iter().map(|m| m.general.clone()).collect();
    models.general.context = Some(
        learn::fit_context(&general, params, 0, 0).context("the general model's context stage")?,
    );
    drop(general);
    for (name, model) in models.per_class.iter_mut() {
        let maps: Vec<learn::ContextImage> = images
            .iter()
            .filter(|m| &m.class == name)
            .filter_map(|m| m.class_model.clone())
            .collect();
        let stream = learn::sampling::stream_id(name);
        model.context = Some(
            learn::fit_context(&maps, params, stream, 0)
                .with_context(|| format!("the {name} model's context stage"))?,
        );
    }
    Ok(())
}

pub fn eval(args: &EvalArgs) -> Result<()> {
    let models = detector::load_models(&args.model, &extractor())?;
    let manifest = detector::read_manifest(&args.data)?;
    if manifest.hash == models.manifest_hash {
        tracing::warn!(
            "evaluating on the model's own training set ({}): expect optimistic figures",
            manifest.hash
        );
    }
    let scores = detector::score(
        &args.data,
        &manifest.images,
        detector::DEFAULT_PATCH,
        &models,
        args.class_specific,
    )?;
    println!(
        "{} images of {}",
        manifest.images.len(),
        args.data.display()
    );
    print_metrics(&scores)
}

#[derive(clap::Args)]
pub struct DetectArgs {
    #[arg(long, default_value = "config/models/default.json")]
    model: PathBuf,
    /// RGB images (PNG or JPEG).
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// Where to write NAME.heat.png for each image.
    #[arg(long, default_value = ".")]
    out: PathBuf,
    /// Use this object class's model if the model file has one (Sec. 6.4).
    #[arg(long)]
    class: Option<String>,
    /// Candidates are the patches above this probability (footnote 7).
    #[arg(long, default_value_t = 0.1)]
    threshold: f64,
    /// The stereo depth of each image, in order (16-bit PNG in
    /// millimetres, 0 = none, as `stair synth` writes `*.stereo.png`), for
    /// a model with the depth features.
    #[arg(long)]
    depth: Vec<PathBuf>,
}

pub fn detect(args: &DetectArgs) -> Result<()> {
    let mut ex = extractor();
    let models = detector::load_models(&args.model, &ex)?;
    if !args.depth.is_empty() && args.depth.len() != args.images.len() {
        bail!(
            "{} --depth images for {} images: expected one per image, in order",
            args.depth.len(),
            args.images.len()
        );
    }
    if detector::Inputs::of(&models).depth && args.depth.is_empty() {
        tracing::warn!(
            "{} reads stereo depth and no --depth was given: its depth features see none",
            args.model.display()
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    for (k, path) in args.images.iter().enumerate() {
        let img = image::open(path)
            .with_context(|| format!("reading image {}", path.display()))?
            .to_rgb8();
        let depth = match args.depth.get(k) {
            None => None,
            Some(p) => {
                let (w, h, d) = detector::read_depth_png(p)?;
                if (w, h) != img.dimensions() {
                    bail!(
                        "depth image {} is {w}x{h}, expected its image {}'s {}x{}",
                        p.display(),
                        path.display(),
                        img.width(),
                        img.height()
                    );
                }
                Some(d)
            }
        };
        let d = detector::detect_with_depth(
            &mut ex,
            &models,
            args.class.as_deref(),
            &img,
            depth.as_deref(),
            args.threshold,
        )
        .with_context(|| format!("detecting in {}", path.display()))?;
        let stem = path
            .file_stem()
            .map_or("image".into(), |s| s.to_string_lossy().into_owned());
        let heat = args.out.join(format!("{stem}.heat.png"));
        detector::heat_map(&img, &d, 5)
            .save(&heat)
            .with_context(|| format!("writing {}", heat.display()))?;
        let candidates: Vec<_> = d
            .candidates
            .iter()
            .map(|c| serde_json::json!({"u": c.u, "v": c.v, "probability": c.probability, "wrist_angle": c.wrist_angle}))
            .collect();
        // Not println!, which panics when the reader has gone (`| head`).
        writeln!(
            std::io::stdout().lock(),
            "{}",
            serde_json::json!({
                "image": path.display().to_string(),
                "heat_map": heat.display().to_string(),
                "model": format!("{:?}", d.model),
                "grid": [d.grid.rows, d.grid.cols],
                "candidates": candidates,
            })
        )?;
    }
    Ok(())
}
