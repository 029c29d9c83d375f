//! `stair synth`: the synthetic training set, with progress.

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
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "320x240")]
    size: String,
    /// Object classes (default: the five training classes of Fig. 3).
    #[arg(long, value_delimiter = ',')]
    classes: Vec<String>,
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
    let (width, height) = parse_size(&args.size)?;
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
    };
    let start = std::time::Instant::now();
    let mut stderr = std::io::stderr();
    let manifest = synth::generate(&args.out, &params, |p| {
        let _ = write!(
            stderr,
            "\r{}/{} images ({} from an earlier run), {:.1} images/s, {:.0} s left   ",
            p.done, p.total, p.resumed, p.images_per_second, p.seconds_left
        );
    })
    .with_context(|| format!("writing the dataset to {}", args.out.display()))?;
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
