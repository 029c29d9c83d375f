//! `stair node ...`: the stack's processes, each a thin loop over a
//! `nodes` library function (which the tests also run in-process).

use crate::netns;
use anyhow::{bail, Context, Result};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

#[derive(clap::Subcommand)]
pub enum NodeCommand {
    /// The 2-D detector: every `image_t` on --image-channel becomes one
    /// `grasp_candidates_t` on --candidates-channel, with the camera model
    /// copied through. Malformed images are logged and skipped.
    Detector(DetectorArgs),
    /// The executive: serves pick_request_t (views, locate, plan, grasp,
    /// lift, hold check) and publishes pick_result_t.
    Executive(crate::demo_cmd::ExecutiveArgs),
    /// The 3-D locator (Sec. 3.4-3.5): keeps the recent `grasp_candidates_t`
    /// and answers every `locate_request_t` with a `grasp_hypotheses_t` once
    /// the listed images are all in (empty after --request-timeout, or when
    /// the views cannot be triangulated).
    Locator(LocatorArgs),
    /// The planner (Sec. 5): every `plan_request_t` gets a `plan_result_t`
    /// with the first hypothesis that plans, or why none did.
    Planner(PlannerArgs),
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
    /// Pick requests naming an object class switch to that class's model
    /// until the next request (one with no class: back to --class).
    #[arg(long, default_value = "PICK_REQUEST")]
    pick_request_channel: String,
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
        NodeCommand::Executive(args) => crate::demo_cmd::run_executive(args),
        NodeCommand::Locator(args) => locator(args),
        NodeCommand::Planner(args) => planner(args),
    }
}

fn detector(args: &DetectorArgs) -> Result<()> {
    // The bus first: refusing udpm outside a private namespace comes before
    // anything else can go wrong.
    let lcm = open_lcm(&args.lcm_url)?;
    let ex = vision::FeatureExtractor::new(detector::DEFAULT_PATCH).expect("valid patch");
    let models = detector::load_models(&args.model, &ex)
        .with_context(|| format!("loading the model {}", args.model.display()))?;
    let cfg = nodes::DetectorNodeConfig {
        image_channel: args.image_channel.clone(),
        candidates_channel: args.candidates_channel.clone(),
        threshold: args.threshold,
        object_class: args.class.clone(),
        pick_request_channel: Some(nodes::executive::regex_quote(&args.pick_request_channel)),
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

/// The bus a node talks on; udpm only inside a private network namespace.
fn open_lcm(lcm_url: &Option<String>) -> Result<lcm::Lcm> {
    let url = lcm_url
        .clone()
        .or_else(|| std::env::var(lcm::URL_ENV).ok().filter(|u| !u.is_empty()))
        .unwrap_or_else(|| lcm::DEFAULT_URL.to_owned());
    let isolated = netns::in_netns();
    if url.starts_with("udpm://") && !isolated {
        bail!(
            "refusing to open {url} outside a private network namespace (run it via `stair netns`)"
        );
    }
    Ok(lcm::Lcm::new(&url)?)
}

#[derive(clap::Args)]
pub struct LocatorArgs {
    /// LCM URL (default: $LCM_DEFAULT_URL, else the stack's default).
    #[arg(long)]
    lcm_url: Option<String>,
    /// Channel of the detector's candidates (an LCM regex).
    #[arg(long, default_value = "GRASP_CANDIDATES")]
    candidates_channel: String,
    /// Channel of the locate requests (an LCM regex).
    #[arg(long, default_value = "LOCATE_REQUEST")]
    request_channel: String,
    /// Channel to publish the hypotheses on.
    #[arg(long, default_value = "GRASP_HYPOTHESES")]
    hypotheses_channel: String,
    /// Seconds a request waits for its images before an empty answer.
    #[arg(long, default_value_t = 10.0)]
    request_timeout: f64,
    /// Workspace grid lower corner x,y,z in the base frame, metres
    /// (default: the robot's table within its reach).
    #[arg(long, allow_hyphen_values = true, requires = "grid_max")]
    grid_min: Option<String>,
    /// Workspace grid upper corner x,y,z, metres.
    #[arg(long, allow_hyphen_values = true, requires = "grid_min")]
    grid_max: Option<String>,
    /// Grid cell edge, metres (with --grid-min/--grid-max).
    #[arg(long, requires = "grid_min")]
    cell: Option<f64>,
    /// Rays only from candidates above this probability (footnote 7).
    #[arg(long, default_value_t = 0.1)]
    threshold: f64,
    /// Search without the height prior (Sec. 3.4's P(y_j = 1), learnt from
    /// where the training objects' grasp points lie on a table): for
    /// scenes off the table, such as a dishwasher rack.
    #[arg(long)]
    no_height_prior: bool,
    /// Create this file once subscribed, so scripts know when to publish.
    #[arg(long)]
    ready_file: Option<PathBuf>,
    /// Exit after answering this many requests (default: run until killed).
    #[arg(long)]
    max_requests: Option<u64>,
}

fn parse_xyz(flag: &str, s: &str) -> Result<[f64; 3]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|c| c.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{flag} {s:?}: expected numbers x,y,z"))?;
    match v.as_slice() {
        [x, y, z] => Ok([*x, *y, *z]),
        _ => bail!(
            "{flag} {s:?}: expected 3 comma-separated numbers x,y,z, got {}",
            v.len()
        ),
    }
}

/// The locator's prior over grasp-point heights above the table (Sec.
/// 3.4), from the training classes' labels in random resting poses: the
/// same objects the detector learns from, never the novel ones.
pub fn training_height_prior() -> locate::HeightPrior {
    locate::HeightPrior::from_heights(objects::grasp_heights(
        &objects::ObjectClass::TRAINING,
        HEIGHT_PRIOR_SAMPLES,
        HEIGHT_PRIOR_SEED,
    ))
}

/// The locator node's parameters (`stair replay` re-runs it with the same).
pub fn node_locator_config(threshold: f64, height_prior: bool) -> locate::LocatorConfig {
    locate::LocatorConfig {
        threshold,
        height_prior: height_prior.then(training_height_prior),
        ..Default::default()
    }
}

/// Resting poses sampled per training class for the height prior.
const HEIGHT_PRIOR_SAMPLES: usize = 100;
/// Fixed, so every locator has the same prior.
const HEIGHT_PRIOR_SEED: u64 = 0x4e16;

fn locator(args: &LocatorArgs) -> Result<()> {
    if !(args.request_timeout.is_finite() && args.request_timeout > 0.0) {
        bail!(
            "--request-timeout {}: expected a positive number of seconds",
            args.request_timeout
        );
    }
    let grid = match (&args.grid_min, &args.grid_max) {
        (Some(min), Some(max)) => Some(locate::GridSpec {
            min: parse_xyz("--grid-min", min)?,
            max: parse_xyz("--grid-max", max)?,
            cell: args.cell.unwrap_or(locate::GridSpec::default().cell),
        }),
        _ => None,
    };
    let cfg = nodes::LocatorNodeConfig {
        candidates_channel: args.candidates_channel.clone(),
        request_channel: args.request_channel.clone(),
        hypotheses_channel: args.hypotheses_channel.clone(),
        locator: node_locator_config(args.threshold, !args.no_height_prior),
        grid,
        request_timeout: Duration::from_secs_f64(args.request_timeout),
        ready_file: args.ready_file.clone(),
        max_requests: args.max_requests,
        ..Default::default()
    };
    let lcm = open_lcm(&args.lcm_url)?;
    // Runs until killed or --max-requests, like the detector.
    let stop = AtomicBool::new(false);
    let s = nodes::run_locator(&lcm, &cfg, &stop)?;
    eprintln!(
        "locator node: {} requests, {} answered ({} with hypotheses, {} timed out, {} failed); \
         {} candidate messages ({} rejected), {} undecodable, {} dropped",
        s.requests,
        s.published,
        s.located,
        s.timed_out,
        s.failed,
        s.candidates,
        s.rejected,
        s.undecodable,
        s.dropped
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct PlannerArgs {
    /// LCM URL (default: $LCM_DEFAULT_URL, else the stack's default).
    #[arg(long)]
    lcm_url: Option<String>,
    /// Channel of the plan requests (an LCM regex).
    #[arg(long, default_value = "PLAN_REQUEST")]
    request_channel: String,
    /// Channel to publish the results on.
    #[arg(long, default_value = "PLAN_RESULT")]
    result_channel: String,
    /// Obstacle scene: table, clutter or dishwasher.
    #[arg(long, default_value = "table")]
    scene: String,
    /// Seeds IK restarts, redundancy sampling and PRM.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Plan the gripper opening as an extra dimension (Katana in clutter).
    #[arg(long)]
    plan_opening: bool,
    /// Create this file once subscribed, so scripts know when to publish.
    #[arg(long)]
    ready_file: Option<PathBuf>,
    /// Exit after this many requests (default: run until killed).
    #[arg(long)]
    max_requests: Option<u64>,
}

fn planner(args: &PlannerArgs) -> Result<()> {
    let cfg = nodes::PlannerNodeConfig {
        request_channel: args.request_channel.clone(),
        result_channel: args.result_channel.clone(),
        scene: args.scene.clone(),
        options: planner::PlannerOptions {
            seed: args.seed,
            plan_opening: args.plan_opening,
            ..Default::default()
        },
        ready_file: args.ready_file.clone(),
        max_requests: args.max_requests,
        ..Default::default()
    };
    let lcm = open_lcm(&args.lcm_url)?;
    let stop = AtomicBool::new(false);
    let s = nodes::run_planner(&lcm, &cfg, &stop)?;
    eprintln!(
        "planner node: {} requests: {} planned, {} unreachable, {} no path, {} bad; \
         {} undecodable, {} dropped",
        s.requests, s.planned, s.unreachable, s.no_path, s.bad_request, s.undecodable, s.dropped
    );
    Ok(())
}
