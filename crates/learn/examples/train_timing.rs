//! Times `learn::train` on synthetic data the size of the paper's training
//! set: 2500 images x a few hundred patches x 459 features (Sec. 3.2, 3.3).
//!
//! ```text
//! cargo run --release -p learn --example train_timing -- \
//!     [--images 2500] [--patches 300] [--dims 459] [--positive-fraction 0.05] \
//!     [--ratio 1|all] [--threads 0] [--seed 1] [--out MODEL.json]
//! ```
//!
//! Labels come from a known logistic model, angles of positives from a known
//! linear map, so the printed held-out metrics also sanity-check the fit.
//! Set `RUST_LOG=learn=info` to see the Newton iterations.

use std::time::Instant;

use anyhow::{bail, Context};
use learn::{FeatureLayout, Features, TrainConfig, TrainingData, TrainingParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Args {
    images: usize,
    patches: usize,
    dims: usize,
    positive_fraction: f64,
    ratio: Option<f64>,
    threads: usize,
    seed: u64,
    out: Option<std::path::PathBuf>,
}

fn parse() -> anyhow::Result<Args> {
    let mut a = Args {
        images: 2500,
        patches: 300,
        dims: 459,
        positive_fraction: 0.05,
        ratio: Some(1.0),
        threads: 0,
        seed: 1,
        out: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let v = it.next().with_context(|| format!("{k} needs a value"))?;
        match k.as_str() {
            "--images" => a.images = v.parse()?,
            "--patches" => a.patches = v.parse()?,
            "--dims" => a.dims = v.parse()?,
            "--positive-fraction" => a.positive_fraction = v.parse()?,
            "--ratio" => a.ratio = if v == "all" { None } else { Some(v.parse()?) },
            "--threads" => a.threads = v.parse()?,
            "--seed" => a.seed = v.parse()?,
            "--out" => a.out = Some(v.into()),
            _ => bail!("unknown option {k}"),
        }
    }
    Ok(a)
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller; one value per call keeps it simple.
    let u: f64 = 1.0 - rng.gen::<f64>();
    let v: f64 = rng.gen();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

struct Synthetic {
    x: Vec<f64>,
    labels: Vec<bool>,
    angles: Vec<f64>,
}

/// Features: shifted, per-dimension scaled normals (so that standardisation
/// matters); labels from a logistic model on every 11th dimension, angles
/// of positives from a linear map of every 23rd dimension.
fn synth(rows: usize, dims: usize, pos_frac: f64, seed: u64) -> Synthetic {
    let mut rng = ChaCha8Rng::seed_from_u64(1000);
    let scale: Vec<f64> = (0..dims).map(|j| 1.0 + (j % 17) as f64).collect();
    let theta: Vec<f64> = (0..dims)
        .map(|j| if j % 11 == 0 { normal(&mut rng) } else { 0.0 })
        .collect();
    let ang_w: Vec<[f64; 2]> = (0..dims)
        .map(|j| {
            if j % 23 == 0 {
                [normal(&mut rng), normal(&mut rng)]
            } else {
                [0.0, 0.0]
            }
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = Vec::with_capacity(rows * dims);
    let mut etas = Vec::with_capacity(rows);
    let mut angles = Vec::with_capacity(rows);
    for _ in 0..rows {
        let (mut eta, mut c, mut s) = (0.0, 0.0, 0.0);
        for j in 0..dims {
            let z = normal(&mut rng);
            x.push(scale[j] * z + 2.0 * scale[j]);
            eta += theta[j] * z;
            c += ang_w[j][0] * z;
            s += ang_w[j][1] * z;
        }
        etas.push(eta);
        angles.push(0.5 * s.atan2(c));
    }
    // Bias such that about pos_frac of the rows are positive.
    let mut sorted = etas.clone();
    sorted.sort_by(f64::total_cmp);
    let cut = sorted[((1.0 - pos_frac) * rows as f64) as usize];
    let labels = etas
        .iter()
        .map(|&e| rng.gen::<f64>() < learn::logistic::sigmoid(3.0 * (e - cut)))
        .collect::<Vec<_>>();
    for (a, &l) in angles.iter_mut().zip(&labels) {
        if !l {
            *a = f64::NAN;
        }
    }
    Synthetic { x, labels, angles }
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .init();
    let a = parse()?;
    let rows = a.images * a.patches;
    println!(
        "synthetic training set: {} images x {} patches = {rows} rows x {} dims ({:.2} GB)",
        a.images,
        a.patches,
        a.dims,
        (rows * a.dims * 8) as f64 / 1e9
    );
    let t = Instant::now();
    let train = synth(rows, a.dims, a.positive_fraction, a.seed);
    let test = synth(100 * a.patches, a.dims, a.positive_fraction, a.seed + 1);
    println!(
        "generated in {:.1} s (not part of the timing)",
        t.elapsed().as_secs_f64()
    );
    let positives = train.labels.iter().filter(|&&l| l).count();
    println!(
        "positives: {positives} ({:.1}%)",
        100.0 * positives as f64 / rows as f64
    );

    let layout = FeatureLayout::new("synthetic", a.dims);
    let cfg = TrainConfig {
        params: TrainingParams {
            negatives_per_positive: a.ratio,
            seed: a.seed,
            ..TrainingParams::default()
        },
        sigma_patches: 1.0,
        threads: a.threads,
    };
    let data = TrainingData {
        features: Features::new(&train.x, rows, a.dims)?,
        labels: &train.labels,
        angles: Some(&train.angles),
        classes: None,
    };
    let t = Instant::now();
    let set = learn::train(&data, layout, "synthetic", &cfg)?;
    let secs = t.elapsed().as_secs_f64();
    let fit = &set.general.logistic.fit;
    println!(
        "train: {secs:.2} s  ({} training rows after negative sampling, {} Newton iterations, gradient norm {:.2e})",
        fit.rows, fit.iterations, fit.grad_norm
    );

    if let Some(out) = &a.out {
        set.save(out)?;
        println!("model written to {}", out.display());
    }

    let tx = Features::new(&test.x, test.labels.len(), a.dims)?;
    let p = set.general.predict_proba(tx)?;
    println!(
        "held-out: balanced accuracy {:.4}, ROC AUC {:.4}",
        learn::balanced_accuracy(&p, &test.labels, 0.5)?,
        learn::roc_auc(&p, &test.labels)?
    );
    if let Some(o) = &set.general.orientation {
        let pos: Vec<usize> = (0..test.labels.len()).filter(|&i| test.labels[i]).collect();
        let ang = set.general.predict_angles(tx)?;
        let pred: Vec<f64> = pos.iter().map(|&i| ang[i]).collect();
        let truth: Vec<f64> = pos.iter().map(|&i| test.angles[i]).collect();
        println!(
            "orientation: trained on {} positives; held-out within 30 deg: {:.4}",
            o.rows,
            learn::orientation_accuracy(&pred, &truth, 30.0)?
        );
    }
    Ok(())
}
