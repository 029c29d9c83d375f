//! `stair bench bus`: figures for the message bus, each against a baseline
//! measured in the same run.
//!
//! 1. Codec: encode (into a reused buffer) + decode of a 640x480 RGB
//!    `image_t`, in GB/s of message bytes, against two plain memcpys of the
//!    same byte count (one standing for encode, one for decode).
//! 2. Round-trip latency over udpm between two processes, for a small and a
//!    large payload, with our Rust binding on both ends and with the same loop
//!    in C against the same liblcm (`bench/lcm_pingpong.c`, compiled at run
//!    time). Rust and C rounds alternate (Rust, C, Rust, C, ...) so machine
//!    noise falls on both.
//!
//! udpm is only ever opened inside a private network namespace: unless
//! `STAIR_IN_NETNS=1`, the command re-executes itself through
//! [`netns::isolated_command`] (only `--codec-only` runs in place).
//!
//! The Rust echo process is this same executable started with
//! `STAIR_BENCH_ROLE=echo` (plus the URL and channels in `STAIR_BENCH_*`
//! variables): [`bus`] checks that variable first and then runs the echo loop
//! instead of the benchmark. It is an environment handshake rather than a
//! hidden subcommand so that the benchmark lives in this module alone. The
//! echo exits when its stdin closes, i.e. when the benchmark ends or dies.

use crate::{bus as bus_check, netns};
use anyhow::{bail, Context, Result};
use lcm::{Lcm, Message};
use lcmtypes::stair::image_t;
use serde_json::{json, Value};
use std::hint::black_box;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The C ping-pong program (both roles, chosen by argv).
const C_SOURCE: &str = include_str!("bench/lcm_pingpong.c");

/// `echo` makes [`bus`] run the Rust echo loop (see the module comment).
const ROLE_ENV: &str = "STAIR_BENCH_ROLE";
const ECHO_URL_ENV: &str = "STAIR_BENCH_URL";
const ECHO_PING_ENV: &str = "STAIR_BENCH_PING";
const ECHO_PONG_ENV: &str = "STAIR_BENCH_PONG";

/// Where the compiled C program is cached (`$STAIR_CACHE_DIR/bench/<hash>`).
const CACHE_DIR_ENV: &str = "STAIR_CACHE_DIR";

/// Payload sizes of the latency part, bytes.
const SMALL_PAYLOAD: usize = 100;
const LARGE_PAYLOAD: usize = 1_000_000;

/// Sync phase before every round: up to this many pings with short waits,
/// until the echo answers once (it may still be joining the group).
const SYNC_ATTEMPTS: u32 = 100;
const SYNC_WAIT: Duration = Duration::from_millis(50);

/// How long a helper process may take to say "ready".
const STARTUP_TIMEOUT: Duration = Duration::from_secs(10);

/// The goals, printed next to the figures.
const GOAL_CODEC_GBPS: f64 = 2.0;
const GOAL_LATENCY_RATIO: f64 = 1.10;

#[derive(clap::Args)]
pub struct BusArgs {
    /// A fast run: fewer batches, rounds and trips.
    #[arg(long)]
    pub quick: bool,
    /// Latency rounds per implementation and payload (run as Rust, C, Rust,
    /// C, ...). Default 10, or 2 with --quick.
    #[arg(long)]
    pub rounds: Option<u32>,
    /// Recorded round trips per round with the 100-byte payload. Default
    /// 3000, or 200 with --quick.
    #[arg(long)]
    pub trips_small: Option<u32>,
    /// Recorded round trips per round with the 1 MB payload. Default 400, or
    /// 20 with --quick.
    #[arg(long)]
    pub trips_large: Option<u32>,
    /// Codec batches (the median, min and max are over batches). Default 15,
    /// or 7 with --quick.
    #[arg(long)]
    pub batches: Option<u32>,
    /// A round trip without an answer within this many seconds counts as lost.
    #[arg(long, default_value_t = 2.0)]
    pub trip_timeout: f64,
    /// Also write the figures as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Only the codec part (needs no network namespace, so no root).
    #[arg(long)]
    pub codec_only: bool,
}

/// The run's sizes, from the arguments and their defaults.
struct Plan {
    rounds: u32,
    trips_small: u32,
    trips_large: u32,
    warmup_small: u32,
    warmup_large: u32,
    batches: u32,
    batch_time: Duration,
    trip_timeout: Duration,
}

impl Plan {
    fn new(args: &BusArgs) -> Result<Self> {
        let q = args.quick;
        let plan = Plan {
            rounds: args.rounds.unwrap_or(if q { 2 } else { 10 }),
            trips_small: args.trips_small.unwrap_or(if q { 200 } else { 3000 }),
            trips_large: args.trips_large.unwrap_or(if q { 20 } else { 400 }),
            warmup_small: if q { 20 } else { 200 },
            warmup_large: if q { 3 } else { 20 },
            batches: args.batches.unwrap_or(if q { 7 } else { 15 }),
            batch_time: Duration::from_millis(if q { 10 } else { 25 }),
            trip_timeout: Duration::try_from_secs_f64(args.trip_timeout)
                .ok()
                .filter(|t| !t.is_zero())
                .context("--trip-timeout must be a positive number of seconds")?,
        };
        if plan.rounds == 0 || plan.trips_small == 0 || plan.trips_large == 0 || plan.batches == 0 {
            bail!("--rounds, --trips-small, --trips-large and --batches must be positive");
        }
        Ok(plan)
    }
}

pub fn bus(args: &BusArgs) -> Result<()> {
    // Environment handshake: this process is the Rust echo of a running
    // benchmark, not a benchmark (see the module comment).
    if std::env::var(ROLE_ENV).is_ok_and(|r| r == "echo") {
        return echo_main();
    }
    let plan = Plan::new(args)?;
    if !args.codec_only && !netns::in_netns() {
        // Re-run this very command isolated: udpm must never use the host's network.
        let exe = std::env::current_exe().context("locating the stair executable")?;
        let mut argv = vec![exe.display().to_string()];
        for a in std::env::args_os().skip(1) {
            argv.push(
                a.into_string()
                    .map_err(|a| anyhow::anyhow!("argument {a:?} is not UTF-8"))?,
            );
        }
        let status = netns::isolated_command(&argv)
            .status()
            .context("starting `unshare --net` (needs root, util-linux and iproute2)")?;
        if !status.success() {
            bail!("stair bench bus failed ({status})");
        }
        return Ok(());
    }

    let mut out = std::io::stdout().lock();
    let mut report = json!({ "cpus": std::thread::available_parallelism().map_or(0, |n| n.get()) });

    let codec = codec_bench(&plan)?;
    print_codec(&mut out, &codec)?;
    report["codec"] = codec.to_json();

    if !args.codec_only {
        let cbin = build_c_program()?;
        let version = pkg_config(&["--modversion", "lcm"]).unwrap_or_default();
        let mut results = Vec::new();
        for (payload, trips, warmup) in [
            (SMALL_PAYLOAD, plan.trips_small, plan.warmup_small),
            (LARGE_PAYLOAD, plan.trips_large, plan.warmup_large),
        ] {
            results.push(latency_bench(&plan, &cbin, payload, trips, warmup)?);
        }
        print_latency(&mut out, &plan, &version, &results)?;
        report["latency"] = json!({
            "url": lcm::DEFAULT_URL,
            "liblcm": version,
            "rounds": plan.rounds,
            "trip_timeout_s": plan.trip_timeout.as_secs_f64(),
            "payloads": results.iter().map(LatencyResult::to_json).collect::<Vec<_>>(),
        });
    }

    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)? + "\n";
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Statistics

/// The `q`-quantile (0..=1) of sorted samples, interpolating linearly
/// between neighbours; NaN when there are none.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n => {
            let pos = q.clamp(0.0, 1.0) * (n - 1) as f64;
            let lo = pos.floor() as usize;
            let hi = pos.ceil() as usize;
            sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
        }
    }
}

#[derive(Clone, Copy)]
struct Summary {
    n: usize,
    median: f64,
    p10: f64,
    p90: f64,
    min: f64,
    max: f64,
}

impl Summary {
    fn of(samples: &[f64]) -> Self {
        let mut s = samples.to_vec();
        s.sort_by(f64::total_cmp);
        Summary {
            n: s.len(),
            median: quantile(&s, 0.5),
            p10: quantile(&s, 0.1),
            p90: quantile(&s, 0.9),
            min: s.first().copied().unwrap_or(f64::NAN),
            max: s.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// A float for JSON (NaN becomes null).
fn num(x: f64) -> Value {
    if x.is_finite() {
        json!((x * 1e4).round() / 1e4)
    } else {
        Value::Null
    }
}

// ---------------------------------------------------------------------------
// Codec

struct CodecResult {
    message_bytes: usize,
    iterations_per_batch: u32,
    /// GB/s per batch.
    codec: Vec<f64>,
    memcpy: Vec<f64>,
}

impl CodecResult {
    fn ratio(&self) -> f64 {
        Summary::of(&self.codec).median / Summary::of(&self.memcpy).median
    }

    fn to_json(&self) -> Value {
        let s = |v: &[f64]| {
            let s = Summary::of(v);
            json!({ "median": num(s.median), "min": num(s.min), "max": num(s.max),
                    "batches": v.iter().map(|&x| num(x)).collect::<Vec<_>>() })
        };
        json!({
            "message": "stair.image_t 640x480 RGB8",
            "message_bytes": self.message_bytes,
            "iterations_per_batch": self.iterations_per_batch,
            "codec_gbps": s(&self.codec),
            "memcpy_x2_gbps": s(&self.memcpy),
            "codec_over_memcpy": num(self.ratio()),
            "goal_gbps": GOAL_CODEC_GBPS,
        })
    }
}

/// One encode (into a reused buffer) and one decode.
fn codec_once(img: &image_t, buf: &mut Vec<u8>) -> Result<()> {
    black_box(img).encode_into(buf)?;
    let decoded = image_t::decode(black_box(buf))?;
    black_box(&decoded);
    Ok(())
}

/// The baseline: the same bytes copied twice.
fn memcpy_once(src: &[u8], a: &mut [u8], b: &mut [u8]) {
    a.copy_from_slice(black_box(src));
    b.copy_from_slice(black_box(a));
    black_box(b);
}

fn codec_bench(plan: &Plan) -> Result<CodecResult> {
    let img = bus_check::test_image(0, 640, 480);
    let mut buf = Vec::new();
    img.encode_into(&mut buf)?;
    if image_t::decode(&buf)? != img {
        bail!("image_t does not survive encode + decode");
    }
    let bytes = buf.len();
    let src = buf.clone();
    let (mut a, mut b) = (vec![0u8; bytes], vec![0u8; bytes]);

    // Calibrate: iterations for one batch of about `batch_time` (codec side).
    let mut n = 0u32;
    let t = Instant::now();
    while t.elapsed() < plan.batch_time / 2 || n < 2 {
        codec_once(&img, &mut buf)?;
        n += 1;
    }
    let per_iter = t.elapsed().as_secs_f64() / f64::from(n);
    let iters = ((plan.batch_time.as_secs_f64() / per_iter) as u32).max(1);

    let gbps = |elapsed: Duration| (bytes as f64 * f64::from(iters)) / elapsed.as_secs_f64() / 1e9;
    let (mut codec, mut memcpy) = (Vec::new(), Vec::new());
    for _ in 0..plan.batches {
        let t = Instant::now();
        for _ in 0..iters {
            codec_once(&img, &mut buf)?;
        }
        codec.push(gbps(t.elapsed()));
        let t = Instant::now();
        for _ in 0..iters {
            memcpy_once(&src, &mut a, &mut b);
        }
        memcpy.push(gbps(t.elapsed()));
    }
    Ok(CodecResult {
        message_bytes: bytes,
        iterations_per_batch: iters,
        codec,
        memcpy,
    })
}

fn print_codec(out: &mut impl Write, c: &CodecResult) -> Result<()> {
    let (cs, ms) = (Summary::of(&c.codec), Summary::of(&c.memcpy));
    writeln!(
        out,
        "codec: stair.image_t 640x480 RGB8, {} bytes, encode_into (reused buffer) + decode, \
         {} batches x {}",
        c.message_bytes,
        c.codec.len(),
        c.iterations_per_batch
    )?;
    writeln!(
        out,
        "  {:<28} {:>8} {:>8} {:>8}",
        "GB/s", "median", "min", "max"
    )?;
    for (name, s) in [("encode+decode", cs), ("memcpy x2 (baseline)", ms)] {
        writeln!(
            out,
            "  {:<28} {:>8.2} {:>8.2} {:>8.2}",
            name, s.median, s.min, s.max
        )?;
    }
    let verdict = if cs.median >= GOAL_CODEC_GBPS {
        "met"
    } else {
        "NOT met"
    };
    writeln!(
        out,
        "  codec / memcpy: {:.2}    goal >= {GOAL_CODEC_GBPS} GB/s on one core: {verdict}\n",
        c.ratio()
    )?;
    Ok(())
}

// ---------------------------------------------------------------------------
// Latency

#[derive(Clone, Copy, PartialEq)]
enum Impl {
    Rust,
    C,
}

impl Impl {
    fn name(self) -> &'static str {
        match self {
            Impl::Rust => "Rust",
            Impl::C => "C",
        }
    }
}

/// One client run: recorded round trips in microseconds (answered ones only).
#[derive(Default)]
struct Trips {
    samples_us: Vec<f64>,
    lost: u64,
    warmup_lost: u64,
}

#[derive(Default)]
struct ImplResult {
    samples_us: Vec<f64>,
    round_medians_us: Vec<f64>,
    lost: u64,
    warmup_lost: u64,
}

impl ImplResult {
    fn add(&mut self, t: Trips) {
        self.round_medians_us
            .push(Summary::of(&t.samples_us).median);
        self.samples_us.extend(t.samples_us);
        self.lost += t.lost;
        self.warmup_lost += t.warmup_lost;
    }

    fn to_json(&self) -> Value {
        let s = Summary::of(&self.samples_us);
        json!({
            "answered": s.n,
            "lost": self.lost,
            "warmup_lost": self.warmup_lost,
            "median_us": num(s.median),
            "p10_us": num(s.p10),
            "p90_us": num(s.p90),
            "min_us": num(s.min),
            "max_us": num(s.max),
            "round_medians_us": self.round_medians_us.iter().map(|&x| num(x)).collect::<Vec<_>>(),
        })
    }
}

struct LatencyResult {
    payload: usize,
    trips: u32,
    warmup: u32,
    rust: ImplResult,
    c: ImplResult,
}

impl LatencyResult {
    fn ratio(&self) -> f64 {
        Summary::of(&self.rust.samples_us).median / Summary::of(&self.c.samples_us).median
    }

    /// Rust/C of the medians of each round pair, sorted.
    fn round_ratios(&self) -> Vec<f64> {
        let mut r: Vec<f64> = self
            .rust
            .round_medians_us
            .iter()
            .zip(&self.c.round_medians_us)
            .map(|(r, c)| r / c)
            .collect();
        r.sort_by(f64::total_cmp);
        r
    }

    fn to_json(&self) -> Value {
        json!({
            "payload_bytes": self.payload,
            "trips_per_round": self.trips,
            "warmup_per_round": self.warmup,
            "rust": self.rust.to_json(),
            "c": self.c.to_json(),
            "rust_over_c_median": num(self.ratio()),
            "rust_over_c_per_round": self.round_ratios().into_iter().map(num).collect::<Vec<_>>(),
            "goal_ratio": GOAL_LATENCY_RATIO,
        })
    }
}

fn latency_bench(
    plan: &Plan,
    cbin: &Path,
    payload: usize,
    trips: u32,
    warmup: u32,
) -> Result<LatencyResult> {
    let mut result = LatencyResult {
        payload,
        trips,
        warmup,
        rust: ImplResult::default(),
        c: ImplResult::default(),
    };
    for round in 0..plan.rounds {
        let mut line = format!(
            "latency {}: round {}/{}",
            size_label(payload),
            round + 1,
            plan.rounds
        );
        for imp in [Impl::Rust, Impl::C] {
            // Fresh channels per round, so nothing late from an earlier round
            // can be mistaken for an answer.
            let tag = format!("{}_{}_{}", std::process::id(), payload, round);
            let ping = format!("STAIR_BENCH_PING_{tag}");
            let pong = format!("STAIR_BENCH_PONG_{tag}");
            let t = match imp {
                Impl::Rust => rust_round(plan, &ping, &pong, payload, trips, warmup)?,
                Impl::C => c_round(plan, cbin, &ping, &pong, payload, trips, warmup)?,
            };
            line += &format!(
                "  {} {:.1} us (lost {})",
                imp.name(),
                Summary::of(&t.samples_us).median,
                t.lost
            );
            match imp {
                Impl::Rust => result.rust.add(t),
                Impl::C => result.c.add(t),
            }
        }
        eprintln!("{line}");
    }
    Ok(result)
}

fn size_label(bytes: usize) -> String {
    if bytes >= 1_000_000 && bytes.is_multiple_of(1_000_000) {
        format!("{} MB", bytes / 1_000_000)
    } else {
        format!("{bytes} B")
    }
}

/// A helper process whose stdout lines arrive on a channel (so that every
/// wait can time out), killed when dropped: no exit path leaves it running.
struct Helper {
    name: String,
    child: Child,
    /// Kept open: the Rust echo exits when it closes.
    _stdin: Option<ChildStdin>,
    lines: mpsc::Receiver<std::io::Result<String>>,
}

impl Helper {
    fn spawn(name: &str, mut cmd: Command) -> Result<Self> {
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .with_context(|| format!("starting the {name} process"))?;
        let stdout = child.stdout.take().expect("stdout is piped");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Ok(Helper {
            name: name.to_owned(),
            _stdin: child.stdin.take(),
            child,
            lines,
        })
    }

    /// The next line, waiting until `deadline`.
    fn line(&self, deadline: Instant) -> Result<String> {
        let wait = deadline.saturating_duration_since(Instant::now());
        match self.lines.recv_timeout(wait) {
            Ok(Ok(l)) => Ok(l),
            Ok(Err(e)) => Err(e).with_context(|| format!("reading from the {} process", self.name)),
            Err(mpsc::RecvTimeoutError::Timeout) => {
                bail!("the {} process did not answer in time", self.name)
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                bail!(
                    "the {} process ended early (see its messages above)",
                    self.name
                )
            }
        }
    }

    fn expect_ready(&self) -> Result<()> {
        match self.line(Instant::now() + STARTUP_TIMEOUT)? {
            l if l == "ready" => Ok(()),
            l => bail!("the {} process said {l:?} instead of \"ready\"", self.name),
        }
    }
}

impl Drop for Helper {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn rust_round(
    plan: &Plan,
    ping: &str,
    pong: &str,
    payload: usize,
    trips: u32,
    warmup: u32,
) -> Result<Trips> {
    let exe = std::env::current_exe().context("locating the stair executable")?;
    let mut cmd = Command::new(exe);
    cmd.args(["bench", "bus"])
        .env(ROLE_ENV, "echo")
        .env(ECHO_URL_ENV, lcm::DEFAULT_URL)
        .env(ECHO_PING_ENV, ping)
        .env(ECHO_PONG_ENV, pong);
    let echo = Helper::spawn("Rust echo", cmd)?;
    echo.expect_ready()?;
    let trips = rust_client(plan, ping, pong, payload, trips, warmup)?;
    drop(echo);
    Ok(trips)
}

/// The Rust echo: republishes every PING message unchanged on PONG.
fn echo_main() -> Result<()> {
    let var = |k: &str| std::env::var(k).with_context(|| format!("{k} is not set"));
    let (url, ping, pong) = (var(ECHO_URL_ENV)?, var(ECHO_PING_ENV)?, var(ECHO_PONG_ENV)?);
    if !netns::in_netns() && url.starts_with("udpm://") {
        bail!("refusing to open {url} outside a private network namespace");
    }
    // Stop when the benchmark closes our stdin (or dies).
    std::thread::spawn(|| {
        let _ = std::io::copy(&mut std::io::stdin().lock(), &mut std::io::sink());
        std::process::exit(0);
    });
    let lcm = std::sync::Arc::new(Lcm::new(&url)?);
    // Republish from inside the callback, on the bytes liblcm lends us, as the
    // C echo does: no copy into a queue.
    let relay = std::sync::Arc::clone(&lcm);
    let failed = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let failed_in_callback = std::sync::Arc::clone(&failed);
    let _sub = lcm.subscribe_with(&ping, move |_, _, data| {
        if relay.publish_raw(&pong, data).is_err() {
            failed_in_callback.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    })?;
    {
        let mut out = std::io::stdout().lock();
        writeln!(out, "ready")?;
        out.flush()?;
    }
    loop {
        lcm.handle_timeout(Duration::from_secs(1))?;
        if failed.load(std::sync::atomic::Ordering::Relaxed) {
            bail!("the echo could not republish on its PONG channel");
        }
    }
}

/// The tag (first 8 bytes) of the latest answer, written by the client's
/// callback; 0 means none yet (tags start at 1).
type LastTag = std::sync::Arc<std::sync::atomic::AtomicU64>;

/// One round trip: publish `seq` on `ping`, wait for it on `pong`.
/// `None` if no answer came within `timeout`.
fn trip(
    lcm: &Lcm,
    last: &LastTag,
    ping: &str,
    payload: &mut [u8],
    seq: u64,
    timeout: Duration,
) -> Result<Option<Duration>> {
    payload[..8].copy_from_slice(&seq.to_le_bytes());
    let t0 = Instant::now();
    let deadline = t0 + timeout;
    lcm.publish_raw(ping, payload)?;
    loop {
        // Late answers to earlier trips carry smaller tags and are ignored.
        if last.load(std::sync::atomic::Ordering::Relaxed) == seq {
            return Ok(Some(t0.elapsed()));
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(None);
        }
        lcm.handle_timeout(left)?;
    }
}

/// The Rust client; the same protocol as `client` in lcm_pingpong.c.
fn rust_client(
    plan: &Plan,
    ping: &str,
    pong: &str,
    payload: usize,
    trips: u32,
    warmup: u32,
) -> Result<Trips> {
    let lcm = Lcm::new(lcm::DEFAULT_URL)?;
    let last: LastTag = Default::default();
    let record = std::sync::Arc::clone(&last);
    let _sub = lcm.subscribe_with(pong, move |_, _, data| {
        if let Some(tag) = data.get(..8) {
            let tag = u64::from_le_bytes(tag.try_into().expect("8 bytes"));
            record.store(tag, std::sync::atomic::Ordering::Relaxed);
        }
    })?;
    let mut buf: Vec<u8> = (0..payload.max(8))
        .map(|k| (k as u32).wrapping_mul(31) as u8)
        .collect();
    let mut seq = 0u64;
    let mut synced = false;
    for _ in 0..SYNC_ATTEMPTS {
        seq += 1;
        if trip(&lcm, &last, ping, &mut buf, seq, SYNC_WAIT)?.is_some() {
            synced = true;
            break;
        }
    }
    if !synced {
        bail!("no answer from the Rust echo process");
    }
    let mut out = Trips::default();
    for _ in 0..warmup {
        seq += 1;
        if trip(&lcm, &last, ping, &mut buf, seq, plan.trip_timeout)?.is_none() {
            out.warmup_lost += 1;
        }
    }
    out.samples_us.reserve(trips as usize);
    for _ in 0..trips {
        seq += 1;
        match trip(&lcm, &last, ping, &mut buf, seq, plan.trip_timeout)? {
            Some(d) => out.samples_us.push(d.as_secs_f64() * 1e6),
            None => out.lost += 1,
        }
    }
    Ok(out)
}

fn c_round(
    plan: &Plan,
    cbin: &Path,
    ping: &str,
    pong: &str,
    payload: usize,
    trips: u32,
    warmup: u32,
) -> Result<Trips> {
    let mut cmd = Command::new(cbin);
    cmd.args(["echo", lcm::DEFAULT_URL, ping, pong]);
    let echo = Helper::spawn("C echo", cmd)?;
    echo.expect_ready()?;
    let timeout_ms = plan.trip_timeout.as_millis().max(1);
    let mut cmd = Command::new(cbin);
    cmd.args(["client", lcm::DEFAULT_URL, ping, pong])
        .arg(payload.to_string())
        .arg(warmup.to_string())
        .arg(trips.to_string())
        .arg(timeout_ms.to_string());
    let client = Helper::spawn("C client", cmd)?;
    // Everything it can take: sync phase, then every trip timing out.
    let deadline = Instant::now()
        + SYNC_WAIT * SYNC_ATTEMPTS
        + plan.trip_timeout * (warmup + trips)
        + Duration::from_secs(10);
    let head = client.line(deadline)?;
    let fields: Vec<u64> = head
        .strip_prefix("result ")
        .map(|r| {
            r.split_whitespace()
                .filter_map(|f| f.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    let [n, lost, warmup_lost] = fields[..] else {
        bail!("unexpected first line from the C client: {head:?}");
    };
    let mut out = Trips {
        samples_us: Vec::with_capacity(n as usize),
        lost,
        warmup_lost,
    };
    for _ in 0..n {
        let l = client.line(deadline)?;
        let ns: i64 = l
            .trim()
            .parse()
            .with_context(|| format!("C client sample {l:?}"))?;
        if ns >= 0 {
            out.samples_us.push(ns as f64 / 1e3);
        }
    }
    if out.samples_us.len() as u64 + out.lost != n {
        bail!("the C client's samples do not add up to its count");
    }
    drop(client);
    drop(echo);
    Ok(out)
}

fn print_latency(
    out: &mut impl Write,
    plan: &Plan,
    version: &str,
    results: &[LatencyResult],
) -> Result<()> {
    writeln!(
        out,
        "round trip over udpm in a private network namespace ({}), liblcm {version}:",
        lcm::DEFAULT_URL
    )?;
    writeln!(
        out,
        "  client publishes on PING, echo process republishes on PONG; {} rounds each, \
         Rust and C alternating",
        plan.rounds
    )?;
    writeln!(
        out,
        "  {:<8} {:<5} {:>7} {:>5} {:>10} {:>10} {:>10}",
        "payload", "impl", "trips", "lost", "median us", "p10 us", "p90 us"
    )?;
    for r in results {
        for (imp, res) in [(Impl::Rust, &r.rust), (Impl::C, &r.c)] {
            let s = Summary::of(&res.samples_us);
            writeln!(
                out,
                "  {:<8} {:<5} {:>7} {:>5} {:>10.1} {:>10.1} {:>10.1}",
                size_label(r.payload),
                imp.name(),
                s.n as u64 + res.lost,
                res.lost,
                s.median,
                s.p10,
                s.p90
            )?;
        }
        let ratios = r.round_ratios();
        let ratio = r.ratio();
        let verdict = if ratio <= GOAL_LATENCY_RATIO {
            "met"
        } else {
            "NOT met"
        };
        writeln!(
            out,
            "  {:<8} Rust/C median {ratio:.3} (per round {:.3}..{:.3})    goal <= {GOAL_LATENCY_RATIO:.2}: {verdict}",
            "",
            ratios.first().copied().unwrap_or(f64::NAN),
            ratios.last().copied().unwrap_or(f64::NAN),
        )?;
        if r.rust.warmup_lost + r.c.warmup_lost > 0 {
            writeln!(
                out,
                "  {:<8} lost during warmup: Rust {}, C {}",
                "", r.rust.warmup_lost, r.c.warmup_lost
            )?;
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Building the C program

fn pkg_config(args: &[&str]) -> Result<String> {
    let out = Command::new("pkg-config")
        .args(args)
        .output()
        .context("running pkg-config (apt-get install pkg-config liblcm-dev)")?;
    if !out.status.success() {
        bail!(
            "pkg-config {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

/// 64-bit FNV-1a: a hash that stays the same across Rust releases, for cache keys.
fn fnv1a(parts: &[&str]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for &b in p.as_bytes().iter().chain(&[0]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn cache_root() -> PathBuf {
    if let Some(d) = std::env::var_os(CACHE_DIR_ENV).filter(|d| !d.is_empty()) {
        return PathBuf::from(d);
    }
    match std::env::var_os("HOME").filter(|d| !d.is_empty()) {
        Some(home) => PathBuf::from(home).join(".cache").join("stair"),
        None => std::env::temp_dir().join("stair-cache"),
    }
}

/// Compiles lcm_pingpong.c (once per source, compiler and flags) and
/// returns the executable's path.
fn build_c_program() -> Result<PathBuf> {
    let cc = std::env::var("CC")
        .ok()
        .filter(|c| !c.is_empty())
        .unwrap_or_else(|| "cc".into());
    let flags = pkg_config(&["--cflags", "--libs", "lcm"])?;
    let opt = "-O2";
    let dir = cache_root()
        .join("bench")
        .join(format!("{:016x}", fnv1a(&[C_SOURCE, &cc, opt, &flags])));
    let bin = dir.join("lcm_pingpong");
    if bin.is_file() {
        return Ok(bin);
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let src = dir.join("lcm_pingpong.c");
    std::fs::write(&src, C_SOURCE).with_context(|| format!("writing {}", src.display()))?;
    let tmp = dir.join(format!("lcm_pingpong.tmp{}", std::process::id()));
    let out = Command::new(&cc)
        .arg(opt)
        .arg("-Wall")
        .arg("-o")
        .arg(&tmp)
        .arg(&src)
        .args(flags.split_whitespace())
        .output()
        .with_context(|| format!("running the C compiler `{cc}`"))?;
    if !out.status.success() {
        let _ = std::fs::remove_file(&tmp);
        bail!(
            "compiling {} failed:\n{}",
            src.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    std::fs::rename(&tmp, &bin).with_context(|| format!("writing {}", bin.display()))?;
    Ok(bin)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_sorted_samples() {
        let s = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&s, 0.5), 3.0);
        assert_eq!(quantile(&s, 0.0), 1.0);
        assert_eq!(quantile(&s, 1.0), 5.0);
        assert!((quantile(&s, 0.1) - 1.4).abs() < 1e-12);
        assert!((quantile(&s, 0.9) - 4.6).abs() < 1e-12);
        // Even count: the median is the mean of the middle two.
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 10.0], 0.5), 2.5);
        assert_eq!(quantile(&[7.0], 0.9), 7.0);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn summary_sorts_its_input() {
        let s = Summary::of(&[5.0, 1.0, 4.0, 2.0, 3.0]);
        assert_eq!((s.n, s.median, s.min, s.max), (5, 3.0, 1.0, 5.0));
    }

    #[test]
    fn cache_key_depends_on_every_part() {
        assert_ne!(fnv1a(&["ab", "c"]), fnv1a(&["a", "bc"]));
        assert_ne!(fnv1a(&[C_SOURCE, "cc"]), fnv1a(&[C_SOURCE, "clang"]));
        assert_eq!(fnv1a(&[""]), fnv1a(&[""]));
    }
}
