//! `stair node ...`: the stack's processes, each a thin loop over a
//! `nodes` library function (which the tests also run in-process).

use crate::netns;
use anyhow::{bail, Context, Result};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

#[derive(clap::Subcommand)]
pub enum NodeCommand {
    /// The 2-D detector: every `image_t` on --image-channel becomes one
    /// `grasp_candidates_t` on --candidates-channel, with the camera model
    /// copied through. Malformed images are logged and skipped.
    Detector(DetectorArgs),
}

#[derive(clap::Args)]
pub struct DetectorArgs {
    #[arg(long, default_value = "config/models/default.json")]
    model: PathBuf,
    /// Camera channel to subscribe to (an LCM regex).
    #[arg(long)]
    image_channel: String,
    /// Channel to publish the candidates on.
    #[arg(long)]
    candidates_channel: String,
    /// LCM URL (default: $LCM_DEFAULT_URL, else the stack's default).
    #[arg(long)]
    lcm_url: Option<String>,
    /// Candidates are the patches above this probability (footnote 7).
    #[arg(long, default_value_t = 0.1)]
    threshold: f64,
    /// Use this object class's model if the model file has one (Sec. 6.4).
    #[arg(long)]
    class: Option<String>,
    /// Create this file once subscribed, so scripts know when to publish.
    #[arg(long)]
    ready_file: Option<PathBuf>,
    /// Exit after this many images (default: run until killed).
    #[arg(long)]
    max_images: Option<u64>,
}

pub fn run(command: &NodeCommand) -> Result<()> {
    match command {
        NodeCommand::Detector(args) => detector(args),
    }
}

fn detector(args: &DetectorArgs) -> Result<()> {
    let url = args
        .lcm_url
        .clone()
        .or_else(|| std::env::var(lcm::URL_ENV).ok().filter(|u| !u.is_empty()))
        .unwrap_or_else(|| lcm::DEFAULT_URL.to_owned());
    let isolated = std::env::var(netns::IN_NETNS_ENV).is_ok_and(|v| v == "1");
    if url.starts_with("udpm://") && !isolated {
        bail!(
            "refusing to open {url} outside a private network namespace (run it via `stair netns`)"
        );
    }
    let ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).expect("valid patch");
    let models = learn::ModelSet::load(&args.model, &detector::model_layout(&ex))
        .with_context(|| format!("loading the model {}", args.model.display()))?;
    let lcm = lcm::Lcm::new(&url)?;
    let cfg = nodes::DetectorNodeConfig {
        image_channel: args.image_channel.clone(),
        candidates_channel: args.candidates_channel.clone(),
        threshold: args.threshold,
        object_class: args.class.clone(),
        ready_file: args.ready_file.clone(),
        max_images: args.max_images,
        ..Default::default()
    };
    // Runs until killed (SIGTERM/SIGINT end it; it holds no state to save)
    // or --max-images.
    let stop = AtomicBool::new(false);
    let stats = nodes::run_detector(&lcm, &cfg, &models, &stop)?;
    eprintln!(
        "detector node: {} images, {} published, {} rejected, {} undecodable, {} dropped",
        stats.images, stats.published, stats.rejected, stats.undecodable, stats.dropped
    );
    Ok(())
}
