//! `stair bus`: checks of the LCM bus itself, run between real processes
//! over udpm inside a private network namespace.

use crate::netns;
use anyhow::{bail, Context, Result};
use lcm::{Lcm, Message};
use lcmtypes::stair::image_t;
use serde_json::json;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(clap::Args, Clone)]
pub struct CheckArgs {
    /// Number of images to send.
    #[arg(long, default_value_t = 200)]
    pub count: u32,
    /// Image width, pixels.
    #[arg(long, default_value_t = 640)]
    pub width: i32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 480)]
    pub height: i32,
    /// LCM URL (inside the private namespace).
    #[arg(long, default_value = lcm::DEFAULT_URL)]
    pub url: String,
    /// Channel to use.
    #[arg(long, default_value = "STAIR_BUS_CHECK")]
    pub channel: String,
    /// Publishing rate, images per second (0: as fast as possible). A camera
    /// publishes at 15-30 Hz; a burst faster than the receiver drains its
    /// socket buffer loses fragments, which this check would report.
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Give up when nothing arrives for this long, seconds.
    #[arg(long, default_value_t = 10.0)]
    pub idle_timeout: f64,
}

/// The content of test image `index`: every byte depends on the index and
/// position, so a lost, reordered or corrupted fragment is detected.
pub fn pattern_byte(index: u32, k: usize) -> u8 {
    ((k as u32).wrapping_mul(2_654_435_761) >> 13 ^ index.wrapping_mul(97)) as u8
}

pub fn test_image(index: u32, width: i32, height: i32) -> image_t {
    let stride = width * 3;
    let data: Vec<u8> = (0..(stride * height) as usize)
        .map(|k| pattern_byte(index, k))
        .collect();
    let mut img = image_t {
        utime: index as i64,
        camera: "bus_check".into(),
        width,
        height,
        row_stride: stride,
        pixel_format: image_t::FORMAT_RGB8,
        num_bytes: data.len() as i32,
        data,
        ..Default::default()
    };
    img.camera_model.fx = 525.0;
    img.camera_model.fy = 525.0;
    img.camera_model.cx = width as f64 / 2.0;
    img.camera_model.cy = height as f64 / 2.0;
    img.camera_model.pose.orientation = [1.0, 0.0, 0.0, 0.0];
    img
}

fn common_args(a: &CheckArgs) -> Vec<String> {
    vec![
        "--count".into(),
        a.count.to_string(),
        "--width".into(),
        a.width.to_string(),
        "--height".into(),
        a.height.to_string(),
        "--url".into(),
        a.url.clone(),
        "--channel".into(),
        a.channel.clone(),
        "--rate".into(),
        a.rate.to_string(),
        "--idle-timeout".into(),
        a.idle_timeout.to_string(),
    ]
}

/// Sender side: starts the receiver process, publishes, reports.
pub fn check(args: &CheckArgs) -> Result<()> {
    let exe = std::env::current_exe().context("locating the stair executable")?;
    if !netns::in_netns() {
        // Re-run this very command isolated: udpm must never use the host's network.
        let mut argv = vec![exe.display().to_string(), "bus".into(), "check".into()];
        argv.extend(common_args(args));
        let status = netns::isolated_command(&argv)
            .status()
            .context("starting `unshare --net` (needs root, util-linux and iproute2)")?;
        if !status.success() {
            bail!("bus check failed ({status})");
        }
        return Ok(());
    }
    if args.count == 0
        || args.width <= 0
        || args.height <= 0
        || args.rate.is_nan()
        || args.rate < 0.0
    {
        bail!("--count, --width and --height must be positive and --rate not negative");
    }
    let mut child = Command::new(&exe)
        .args(["bus", "receive"])
        .args(common_args(args))
        .stdout(Stdio::piped())
        .spawn()
        .context("starting the receiver process")?;
    let mut lines = BufReader::new(child.stdout.take().expect("stdout is piped")).lines();
    match lines.next() {
        Some(Ok(l)) if l == "ready" => {}
        other => bail!("receiver did not start: {other:?}"),
    }
    let lcm = Lcm::new(&args.url)?;
    let start = Instant::now();
    let mut bytes = 0usize;
    let period = (args.rate > 0.0).then(|| Duration::from_secs_f64(1.0 / args.rate));
    for i in 0..args.count {
        if let Some(p) = period {
            // Pace against the start time so that encoding time does not accumulate as drift.
            let due = start + p * i;
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        let img = test_image(i, args.width, args.height);
        bytes += img.encoded_size();
        lcm.publish(&args.channel, &img)?;
    }
    let send_time = start.elapsed();
    let report: serde_json::Value = match lines.next() {
        Some(Ok(l)) => {
            serde_json::from_str(&l).with_context(|| format!("receiver report {l:?}"))?
        }
        other => bail!("receiver gave no report: {other:?}"),
    };
    let status = child.wait()?;
    let received = report["received"].as_u64().unwrap_or(0);
    let elapsed = report["last_arrival_s"].as_f64().unwrap_or(f64::NAN);
    println!(
        "bus check over {}: sent {} images of {}x{} RGB ({:.1} MB) in {:.3} s",
        args.url,
        args.count,
        args.width,
        args.height,
        bytes as f64 / 1e6,
        send_time.as_secs_f64()
    );
    println!(
        "received {received}, lost {}, corrupt {}, undecodable {}, dropped from the queue {}",
        report["lost"], report["corrupt"], report["decode_errors"], report["dropped"]
    );
    if elapsed.is_finite() && elapsed > 0.0 {
        println!(
            "throughput {:.1} MB/s ({:.0} images/s)",
            bytes as f64 / 1e6 / elapsed,
            received as f64 / elapsed
        );
    }
    if !status.success() || received != args.count as u64 || report["corrupt"] != 0 {
        bail!("bus check failed: {report}");
    }
    println!("bus check passed: nothing lost");
    Ok(())
}

/// Receiver side: counts and verifies images, prints one JSON report line.
pub fn receive(args: &CheckArgs) -> Result<()> {
    if !netns::in_netns() && args.url.starts_with("udpm://") {
        bail!(
            "refusing to open {} outside a private network namespace (run it via `stair netns`)",
            args.url
        );
    }
    let lcm = Lcm::new(&args.url)?;
    let sub = lcm.subscribe::<image_t>(&args.channel, args.count as usize + 16)?;
    println!("ready");
    let mut seen = vec![false; args.count as usize];
    let (mut received, mut corrupt, mut decode_errors) = (0u64, 0u64, 0u64);
    let mut first: Option<Instant> = None;
    let mut last = Duration::ZERO;
    let idle = Duration::from_secs_f64(args.idle_timeout);
    while received < args.count as u64 {
        let Some(item) = sub.recv_timeout(&lcm, idle)? else {
            break;
        };
        let t0 = *first.get_or_insert_with(Instant::now);
        last = t0.elapsed();
        match item {
            Ok(msg) => {
                let img = msg.message;
                let i = img.utime;
                let ok = (0..args.count as i64).contains(&i)
                    && img.width == args.width
                    && img.height == args.height
                    && img
                        .data
                        .iter()
                        .enumerate()
                        .all(|(k, &b)| b == pattern_byte(i as u32, k));
                if ok && !seen[i as usize] {
                    seen[i as usize] = true;
                    received += 1;
                } else {
                    corrupt += 1;
                }
            }
            Err(_) => decode_errors += 1,
        }
    }
    let lost: Vec<usize> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| !**s)
        .map(|(i, _)| i)
        .collect();
    println!(
        "{}",
        json!({
            "received": received,
            "lost": lost.len(),
            "lost_indices": lost,
            "corrupt": corrupt,
            "decode_errors": decode_errors,
            "dropped": sub.dropped(),
            "last_arrival_s": last.as_secs_f64(),
        })
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct PublishArgs {
    /// JSON lines to publish, each {"channel", "type", "message"} as `stair log dump`
    /// and `stair bus listen` print them ("-" for stdin).
    #[arg(default_value = "-")]
    pub input: String,
    /// LCM URL (default: $LCM_DEFAULT_URL, else the stack's default).
    #[arg(long)]
    pub url: Option<String>,
}

#[derive(clap::Args)]
pub struct ListenArgs {
    /// Channels to listen to (a regular expression, as lcm_subscribe takes).
    #[arg(long, default_value = ".*")]
    pub channel: String,
    /// Stop after this many messages.
    #[arg(long)]
    pub count: Option<u64>,
    /// Stop after this many seconds without a message.
    #[arg(long)]
    pub timeout: Option<f64>,
    /// Create this file once subscribed, so scripts know when to start publishing.
    #[arg(long)]
    pub ready_file: Option<std::path::PathBuf>,
    /// LCM URL (default: $LCM_DEFAULT_URL, else the stack's default).
    #[arg(long)]
    pub url: Option<String>,
}

fn connect(url: &Option<String>) -> Result<Lcm> {
    Ok(match url {
        Some(u) => Lcm::new(u)?,
        None => Lcm::from_env()?,
    })
}

/// Publish messages given as JSON, e.g. a (possibly edited) `stair log dump`.
pub fn publish(args: &PublishArgs) -> Result<()> {
    let text = if args.input == "-" {
        std::io::read_to_string(std::io::stdin()).context("reading stdin")?
    } else {
        std::fs::read_to_string(&args.input).with_context(|| format!("reading {}", args.input))?
    };
    let lcm = connect(&args.url)?;
    let mut sent = 0;
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let at = format!("{}:{}", args.input, n + 1);
        let v: serde_json::Value =
            serde_json::from_str(line).with_context(|| format!("{at}: not JSON"))?;
        let (Some(channel), Some(type_name)) = (v["channel"].as_str(), v["type"].as_str()) else {
            bail!("{at}: expected an object with string fields \"channel\" and \"type\"");
        };
        let Some(t) = lcmtypes::ALL_TYPES.iter().find(|t| t.name == type_name) else {
            let known: Vec<_> = lcmtypes::ALL_TYPES.iter().map(|t| t.name).collect();
            bail!(
                "{at}: unknown type {type_name:?}; known types: {}",
                known.join(", ")
            );
        };
        let bytes =
            (t.encode_json)(&v["message"]).with_context(|| format!("{at}: bad {type_name}"))?;
        lcm.publish_raw(channel, &bytes)
            .with_context(|| format!("{at}: publishing"))?;
        sent += 1;
    }
    tracing::info!("published {sent} messages on {}", lcm.url());
    Ok(())
}

/// Print every message heard as one JSON line, as `stair log dump` does for logs.
pub fn listen(args: &ListenArgs) -> Result<()> {
    use std::io::Write;
    let lcm = connect(&args.url)?;
    let sub = lcm.subscribe_raw(&args.channel, 1024)?;
    if let Some(f) = &args.ready_file {
        std::fs::write(f, b"").with_context(|| format!("creating {}", f.display()))?;
    }
    let wait = args
        .timeout
        .map(Duration::from_secs_f64)
        .unwrap_or(Duration::from_secs(3600));
    let mut out = std::io::stdout().lock();
    let mut heard = 0u64;
    while args.count.is_none_or(|c| heard < c) {
        match sub.recv_timeout(&lcm, wait)? {
            Some(m) => {
                heard += 1;
                let line = crate::log_dump::event_json(&m.channel, m.recv_utime, &m.message);
                serde_json::to_writer(&mut out, &line)?;
                out.write_all(b"\n")?;
                out.flush()?;
            }
            None if args.timeout.is_some() => break,
            None => {}
        }
    }
    if sub.dropped() > 0 {
        tracing::warn!(
            "{} messages were dropped because output could not keep up",
            sub.dropped()
        );
    }
    Ok(())
}
