//! `stair replay LOG`: the determinism contract of the stack's perception
//! (DESIGN.md, "record A == replay(A)"). Every `grasp_candidates_t` in a
//! log is recomputed from the logged `image_t` it names (camera and
//! `image_utime`, with the camera's stereo depth image if it has one) by
//! the detector node's own function ([`nodes::detector::detect_frame`]),
//! and every `locate_request_t` is answered again by the locator node's
//! own function ([`nodes::locate_request`]) on those recomputed candidates. Each result is compared with what the nodes
//! published, field by field and bit for bit (publication times aside).
//!
//! The nodes are assumed to have run with their default settings, as
//! `stair demo` starts them (threshold 0.1, the robot's grid); only the
//! model file is an option. A damaged log is read around the damage (as
//! `stair log dump` does), which is reported and fails the replay.

use std::collections::HashMap;
use std::fmt::Debug;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use lcm::log::{LogItem, LogReader};
use lcm::Message;
use lcmtypes::stair::{
    camera_model_t, grasp_candidates_t, grasp_hypotheses_t, image_t, locate_request_t,
    pick_request_t,
};

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// The log (written by `stair demo --record` or lcm-logger).
    log: PathBuf,
    /// The grasp model file the detector node ran with; the class-specific
    /// model inside it is the one each candidates message names.
    #[arg(long, default_value = "config/models/default.json")]
    model: PathBuf,
    /// The locator node ran with `--no-height-prior` (a demo off the table:
    /// `--scene boxes` or `dishwasher`).
    #[arg(long)]
    no_height_prior: bool,
}

/// A message as it was logged.
struct Logged<T> {
    channel: String,
    /// Byte offset of its event in the log.
    offset: u64,
    msg: T,
}

/// What the first pass over the log found.
#[derive(Default)]
struct Index {
    events: u64,
    images: u64,
    candidates: Vec<Logged<grasp_candidates_t>>,
    requests: Vec<Logged<locate_request_t>>,
    hypotheses: Vec<Logged<grasp_hypotheses_t>>,
    /// Damaged regions and undecodable messages, each described.
    damage: Vec<String>,
}

type ImageKey = (String, i64);

/// The first field where a logged and a replayed message disagree.
#[derive(Debug, Clone, PartialEq)]
struct Difference {
    field: String,
    logged: String,
    replayed: String,
}

/// Field-by-field comparison that keeps the first difference.
#[derive(Default)]
struct Cmp {
    first: Option<Difference>,
}

fn show_f64(x: f64) -> String {
    format!("{x:?} (bits 0x{:016x})", x.to_bits())
}

fn show_f32(x: f32) -> String {
    format!("{x:?} (bits 0x{:08x})", x.to_bits())
}

impl Cmp {
    fn differ(&mut self, field: impl FnOnce() -> String, logged: String, replayed: String) {
        if self.first.is_none() {
            self.first = Some(Difference {
                field: field(),
                logged,
                replayed,
            });
        }
    }

    fn f64(&mut self, field: impl FnOnce() -> String, logged: f64, replayed: f64) {
        if self.first.is_none() && logged.to_bits() != replayed.to_bits() {
            self.differ(field, show_f64(logged), show_f64(replayed));
        }
    }

    fn f32(&mut self, field: impl FnOnce() -> String, logged: f32, replayed: f32) {
        if self.first.is_none() && logged.to_bits() != replayed.to_bits() {
            self.differ(field, show_f32(logged), show_f32(replayed));
        }
    }

    fn eq<T: PartialEq + Debug>(
        &mut self,
        field: impl FnOnce() -> String,
        logged: &T,
        replayed: &T,
    ) {
        if self.first.is_none() && logged != replayed {
            self.differ(field, format!("{logged:?}"), format!("{replayed:?}"));
        }
    }

    fn f64s(&mut self, field: &str, logged: &[f64], replayed: &[f64]) {
        self.eq(|| format!("{field}.len"), &logged.len(), &replayed.len());
        for (i, (a, b)) in logged.iter().zip(replayed).enumerate() {
            self.f64(|| format!("{field}[{i}]"), *a, *b);
        }
    }

    fn camera_model(&mut self, logged: &camera_model_t, replayed: &camera_model_t) {
        self.f64(|| "camera_model.fx".into(), logged.fx, replayed.fx);
        self.f64(|| "camera_model.fy".into(), logged.fy, replayed.fy);
        self.f64(|| "camera_model.cx".into(), logged.cx, replayed.cx);
        self.f64(|| "camera_model.cy".into(), logged.cy, replayed.cy);
        self.f64s(
            "camera_model.pose.position",
            &logged.pose.position,
            &replayed.pose.position,
        );
        self.f64s(
            "camera_model.pose.orientation",
            &logged.pose.orientation,
            &replayed.pose.orientation,
        );
    }
}

/// Every field but the publication time.
fn compare_candidates(
    logged: &grasp_candidates_t,
    replayed: &grasp_candidates_t,
) -> Option<Difference> {
    let mut c = Cmp::default();
    c.eq(
        || "image_utime".into(),
        &logged.image_utime,
        &replayed.image_utime,
    );
    c.eq(|| "camera".into(), &logged.camera, &replayed.camera);
    c.camera_model(&logged.camera_model, &replayed.camera_model);
    c.eq(
        || "image_width".into(),
        &logged.image_width,
        &replayed.image_width,
    );
    c.eq(
        || "image_height".into(),
        &logged.image_height,
        &replayed.image_height,
    );
    c.eq(
        || "request_id".into(),
        &logged.request_id,
        &replayed.request_id,
    );
    c.eq(|| "model".into(), &logged.model, &replayed.model);
    c.eq(
        || "patch_width".into(),
        &logged.patch_width,
        &replayed.patch_width,
    );
    c.eq(
        || "patch_height".into(),
        &logged.patch_height,
        &replayed.patch_height,
    );
    c.eq(
        || "grid_rows".into(),
        &logged.grid_rows,
        &replayed.grid_rows,
    );
    c.eq(
        || "grid_cols".into(),
        &logged.grid_cols,
        &replayed.grid_cols,
    );
    c.eq(
        || "probability.len".into(),
        &logged.probability.len(),
        &replayed.probability.len(),
    );
    for (r, (a, b)) in logged
        .probability
        .iter()
        .zip(&replayed.probability)
        .enumerate()
    {
        c.eq(|| format!("probability[{r}].len"), &a.len(), &b.len());
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            c.f32(|| format!("probability[{r}][{k}]"), *x, *y);
        }
    }
    c.eq(
        || "num_candidates".into(),
        &logged.num_candidates,
        &replayed.num_candidates,
    );
    c.eq(
        || "candidates.len".into(),
        &logged.candidates.len(),
        &replayed.candidates.len(),
    );
    for (i, (a, b)) in logged
        .candidates
        .iter()
        .zip(&replayed.candidates)
        .enumerate()
    {
        c.f64(|| format!("candidates[{i}].u"), a.u, b.u);
        c.f64(|| format!("candidates[{i}].v"), a.v, b.v);
        c.f64(
            || format!("candidates[{i}].probability"),
            a.probability,
            b.probability,
        );
        c.f64(
            || format!("candidates[{i}].wrist_angle"),
            a.wrist_angle,
            b.wrist_angle,
        );
        c.f64(|| format!("candidates[{i}].depth"), a.depth, b.depth);
    }
    c.first
}

/// Every field but the publication time.
fn compare_hypotheses(
    logged: &grasp_hypotheses_t,
    replayed: &grasp_hypotheses_t,
) -> Option<Difference> {
    let mut c = Cmp::default();
    c.eq(
        || "request_id".into(),
        &logged.request_id,
        &replayed.request_id,
    );
    c.eq(
        || "num_images".into(),
        &logged.num_images,
        &replayed.num_images,
    );
    c.eq(
        || "num_hypotheses".into(),
        &logged.num_hypotheses,
        &replayed.num_hypotheses,
    );
    c.eq(
        || "hypotheses.len".into(),
        &logged.hypotheses.len(),
        &replayed.hypotheses.len(),
    );
    for (i, (a, b)) in logged
        .hypotheses
        .iter()
        .zip(&replayed.hypotheses)
        .enumerate()
    {
        c.f64s(
            &format!("hypotheses[{i}].position"),
            &a.position,
            &b.position,
        );
        c.f64(
            || format!("hypotheses[{i}].log_likelihood"),
            a.log_likelihood,
            b.log_likelihood,
        );
        c.f64s(
            &format!("hypotheses[{i}].orientation"),
            &a.orientation,
            &b.orientation,
        );
        c.f64(
            || format!("hypotheses[{i}].wrist_angle"),
            a.wrist_angle,
            b.wrist_angle,
        );
        c.eq(
            || format!("hypotheses[{i}].num_views"),
            &a.num_views,
            &b.num_views,
        );
    }
    c.first
}

/// Decodes `data` as `T` when its fingerprint is `T`'s; a message that has
/// the fingerprint but does not decode is recorded as damage.
fn decode_as<T: Message>(
    data: &[u8],
    name: &str,
    at: (&str, u64),
    damage: &mut Vec<String>,
) -> Option<T> {
    if lcm::codec::peek_fingerprint(data) != Some(T::FINGERPRINT) {
        return None;
    }
    match T::decode(data) {
        Ok(m) => Some(m),
        Err(e) => {
            damage.push(format!(
                "event at byte {} on {}: a {name} that does not decode: {e}",
                at.1, at.0
            ));
            None
        }
    }
}

fn open(path: &Path) -> Result<LogReader<std::fs::File>> {
    LogReader::open(path).with_context(|| format!("opening log {}", path.display()))
}

/// First pass: the (small) messages to check, and the damage.
fn index(path: &Path) -> Result<Index> {
    let mut ix = Index::default();
    for item in open(path)? {
        match item.with_context(|| format!("reading log {}", path.display()))? {
            LogItem::Event(ev) => {
                ix.events += 1;
                let at = (ev.channel.as_str(), ev.offset);
                let d = &ev.data;
                let fp = lcm::codec::peek_fingerprint(d);
                if fp == Some(image_t::FINGERPRINT) {
                    ix.images += 1;
                } else if let Some(m) = decode_as(d, "grasp_candidates_t", at, &mut ix.damage) {
                    ix.candidates.push(Logged {
                        channel: ev.channel.clone(),
                        offset: ev.offset,
                        msg: m,
                    });
                } else if let Some(m) = decode_as(d, "locate_request_t", at, &mut ix.damage) {
                    ix.requests.push(Logged {
                        channel: ev.channel.clone(),
                        offset: ev.offset,
                        msg: m,
                    });
                } else if let Some(m) = decode_as(d, "grasp_hypotheses_t", at, &mut ix.damage) {
                    ix.hypotheses.push(Logged {
                        channel: ev.channel.clone(),
                        offset: ev.offset,
                        msg: m,
                    });
                }
            }
            LogItem::Damage {
                offset,
                skipped_bytes,
                reason,
            } => {
                let d =
                    format!("damaged at byte {offset}: {reason}; skipped {skipped_bytes} bytes");
                tracing::warn!("{}: {d}", path.display());
                ix.damage.push(d);
            }
        }
    }
    Ok(ix)
}

/// The detector's result for one logged image, or why it gave none.
type Redetected = Result<grasp_candidates_t, String>;

/// Second pass: every image a candidates message names, through the
/// detector node's function, with the node's stereo depth: each camera's
/// latest depth image in log order (the sim sends it just before its
/// colour image, with the same utime), and the node's request id: that of
/// the latest `pick_request_t` on the node's request channel before the
/// image in log order (0 before any). If several colour images share a
/// camera and utime, the first the detector accepts counts.
fn redetect(
    path: &Path,
    model: &Path,
    wanted: &HashMap<ImageKey, String>,
) -> Result<HashMap<ImageKey, Redetected>> {
    let mut extractor = vision::FeatureExtractor::new(detector::DEFAULT_PATCH)
        .context("the detector's feature extractor")?;
    let models = detector::load_models(model, &extractor)
        .with_context(|| format!("loading the model {}", model.display()))?;
    let mut out: HashMap<ImageKey, Redetected> = HashMap::new();
    let mut depths: HashMap<String, image_t> = HashMap::new();
    let mut damage = Vec::new();
    let node = nodes::DetectorNodeConfig::default();
    let mut request_id = 0;
    for item in open(path)? {
        let LogItem::Event(ev) = item.with_context(|| format!("reading log {}", path.display()))?
        else {
            continue;
        };
        if node.pick_request_channel.as_deref() == Some(ev.channel.as_str()) {
            if let Some(r) = decode_as::<pick_request_t>(
                &ev.data,
                "pick_request_t",
                (&ev.channel, ev.offset),
                &mut damage,
            ) {
                request_id = r.request_id;
            }
            continue;
        }
        let Some(img) =
            decode_as::<image_t>(&ev.data, "image_t", (&ev.channel, ev.offset), &mut damage)
        else {
            continue;
        };
        if img.pixel_format == image_t::FORMAT_DEPTH_F32 {
            depths.insert(img.camera.clone(), img);
            continue;
        }
        let key = (img.camera.clone(), img.utime);
        let Some(model_name) = wanted.get(&key) else {
            continue;
        };
        if matches!(out.get(&key), Some(Ok(_))) {
            continue;
        }
        // The node's settings; the model the message names ("default" is
        // the general model, anything else a class-specific one).
        let cfg = nodes::DetectorNodeConfig {
            object_class: (model_name != "default").then(|| model_name.clone()),
            ..Default::default()
        };
        let r = nodes::detector::detect_frame(
            &mut extractor,
            &models,
            &cfg,
            &img,
            depths.get(&img.camera),
        )
        .map(|mut c| {
            // As the node stamps what it publishes.
            c.request_id = request_id;
            c
        })
        .map_err(|e| e.to_string());
        let first = out.insert(key, r).is_none();
        if first && out.len().is_multiple_of(25) {
            tracing::info!(
                "replay: {} of {} images re-detected",
                out.len(),
                wanted.len()
            );
        }
    }
    for d in damage {
        tracing::warn!("{}: {d}", path.display());
    }
    Ok(out)
}

/// One message's verdict, for the report.
enum Verdict {
    Identical,
    Differs(Difference),
    /// Could not be replayed (its input is not in the log).
    Missing(String),
}

#[derive(Default)]
struct Tally {
    identical: usize,
    different: usize,
    missing: usize,
    lines: Vec<String>,
}

/// Lines of detail printed at most per kind of message.
const MAX_LINES: usize = 20;

impl Tally {
    fn add(&mut self, what: String, v: Verdict) {
        let line = match v {
            Verdict::Identical => {
                self.identical += 1;
                return;
            }
            Verdict::Differs(d) => {
                self.different += 1;
                format!(
                    "{what}: differs first at {}: logged {}, replayed {}",
                    d.field, d.logged, d.replayed
                )
            }
            Verdict::Missing(why) => {
                self.missing += 1;
                format!("{what}: not replayed: {why}")
            }
        };
        if self.lines.len() < MAX_LINES {
            self.lines.push(line);
        }
    }

    fn total(&self) -> usize {
        self.identical + self.different + self.missing
    }
}

fn summary_line(t: &Tally, what: &str) -> String {
    let mut s = format!("{}: {} identical", what, t.identical);
    if t.different > 0 {
        s += &format!(", {} different", t.different);
    }
    if t.missing > 0 {
        s += &format!(", {} not replayable", t.missing);
    }
    s
}

pub fn run(args: &ReplayArgs) -> Result<()> {
    let path = &args.log;
    let ix = index(path)?;
    if ix.candidates.is_empty() && ix.requests.is_empty() {
        bail!(
            "{}: nothing to replay: {} events ({} image_t), but no grasp_candidates_t and no \
             locate_request_t{}",
            path.display(),
            ix.events,
            ix.images,
            if ix.damage.is_empty() {
                String::new()
            } else {
                format!("; {} damaged regions", ix.damage.len())
            }
        );
    }
    // The model each image was detected with (the last message's, if two
    // named the same image).
    let wanted: HashMap<ImageKey, String> = ix
        .candidates
        .iter()
        .map(|c| {
            (
                (c.msg.camera.clone(), c.msg.image_utime),
                c.msg.model.clone(),
            )
        })
        .collect();
    let replayed = if wanted.is_empty() {
        HashMap::new()
    } else {
        if !args.model.exists() {
            bail!(
                "the grasp model {} does not exist (run from the repository root, or pass --model)",
                args.model.display()
            );
        }
        redetect(path, &args.model, &wanted)?
    };

    let mut det = Tally::default();
    for c in &ix.candidates {
        let key = (c.msg.camera.clone(), c.msg.image_utime);
        let what = format!(
            "grasp_candidates_t for {}@{} ({} at byte {})",
            key.0, key.1, c.channel, c.offset
        );
        let v = match replayed.get(&key) {
            None => Verdict::Missing(format!(
                "no image_t of camera {:?} at utime {} in the log",
                key.0, key.1
            )),
            Some(Err(e)) => Verdict::Differs(Difference {
                field: "(the whole message)".into(),
                logged: format!("{} candidates", c.msg.num_candidates),
                replayed: format!("no message: {e}"),
            }),
            Some(Ok(r)) => match compare_candidates(&c.msg, r) {
                None => Verdict::Identical,
                Some(d) => Verdict::Differs(d),
            },
        };
        det.add(what, v);
    }

    // The locator's answers, matched to the requests by request_id in log
    // order (a re-sent request gets a second answer).
    let mut answers: HashMap<i64, std::collections::VecDeque<&Logged<grasp_hypotheses_t>>> =
        HashMap::new();
    for h in &ix.hypotheses {
        answers.entry(h.msg.request_id).or_default().push_back(h);
    }
    // As the locator node runs by default (`stair node locator`).
    let cfg = nodes::LocatorNodeConfig {
        locator: crate::node_cmd::node_locator_config(
            locate::LocatorConfig::default().threshold,
            !args.no_height_prior,
        ),
        ..Default::default()
    };
    let mut loc = Tally::default();
    for r in &ix.requests {
        let req = &r.msg;
        let what = format!(
            "grasp_hypotheses_t for locate request {} ({} at byte {})",
            req.request_id, r.channel, r.offset
        );
        let Some(logged) = answers.get_mut(&req.request_id).and_then(|q| q.pop_front()) else {
            loc.add(
                what,
                Verdict::Missing(format!(
                    "no grasp_hypotheses_t with request_id {} in the log",
                    req.request_id
                )),
            );
            continue;
        };
        // The node answers once every listed image has candidates; an
        // image without any in the log is one the node never got, so it
        // answered empty at its timeout.
        let images: Option<Vec<Result<&grasp_candidates_t, String>>> = req
            .cameras
            .iter()
            .zip(&req.image_utimes)
            .map(|(c, &u)| {
                wanted
                    .contains_key(&(c.clone(), u))
                    .then(|| match replayed.get(&(c.clone(), u)) {
                        Some(Ok(m)) => Ok(m),
                        Some(Err(e)) => Err(e.clone()),
                        None => Err(format!(
                            "no image_t of camera {c:?} at utime {u} in the log"
                        )),
                    })
            })
            .collect();
        let answer = match images {
            Some(images) => nodes::locate_request(&cfg, req, &images).unwrap_or_else(|e| {
                tracing::debug!("replay: {e}");
                nodes::locator::empty_answer(req.request_id, req.num_images)
            }),
            None => nodes::locator::empty_answer(req.request_id, req.num_images),
        };
        let v = match compare_hypotheses(&logged.msg, &answer) {
            None => Verdict::Identical,
            Some(d) => Verdict::Differs(d),
        };
        loc.add(what, v);
    }

    println!(
        "replay of {}: {} events, {} image_t, {} damaged regions",
        path.display(),
        ix.events,
        ix.images,
        ix.damage.len()
    );
    println!(
        "{}",
        summary_line(
            &det,
            &format!("detector: {} images re-detected", det.total())
        )
    );
    println!(
        "{}",
        summary_line(
            &loc,
            &format!("locator: {} requests re-located", loc.total())
        )
    );
    for l in det.lines.iter().chain(&loc.lines) {
        println!("  {l}");
    }
    for d in ix.damage.iter().take(MAX_LINES) {
        println!("  log {d}");
    }
    let problems = det.different + det.missing + loc.different + loc.missing;
    if problems > 0 || !ix.damage.is_empty() {
        bail!(
            "replay of {} is not identical: {} differences, {} messages not replayable, {} \
             damaged regions",
            path.display(),
            det.different + loc.different,
            det.missing + loc.missing,
            ix.damage.len()
        );
    }
    println!("identical: every replayed message matches the log bit for bit");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use lcmtypes::stair::{grasp_candidate_t, grasp_hypothesis_t};

    fn hyps() -> grasp_hypotheses_t {
        grasp_hypotheses_t {
            utime: 1,
            request_id: 7,
            num_images: 2,
            num_hypotheses: 1,
            hypotheses: vec![grasp_hypothesis_t {
                position: [0.1, 0.2, 0.3],
                log_likelihood: -3.5,
                orientation: [0.0; 4],
                wrist_angle: 0.25,
                num_views: 2,
            }],
        }
    }

    #[test]
    fn hypotheses_differ_by_one_bit_and_publication_time_is_ignored() {
        let a = hyps();
        let mut b = hyps();
        b.utime = 99;
        assert_eq!(compare_hypotheses(&a, &b), None);
        b.hypotheses[0].position[2] = f64::from_bits(0.3f64.to_bits() + 1);
        let d = compare_hypotheses(&a, &b).expect("one ulp is a difference");
        assert_eq!(d.field, "hypotheses[0].position[2]");
        assert!(d.logged.starts_with("0.3 (bits 0x"), "{d:?}");
        assert_ne!(d.logged, d.replayed);
        b.num_hypotheses = 0;
        b.hypotheses.clear();
        assert_eq!(compare_hypotheses(&a, &b).unwrap().field, "num_hypotheses");
    }

    #[test]
    fn candidates_compare_nan_by_bits_and_name_the_first_field() {
        let a = grasp_candidates_t {
            camera: "wrist".into(),
            grid_rows: 1,
            grid_cols: 2,
            probability: vec![vec![0.25, 0.5]],
            num_candidates: 1,
            candidates: vec![grasp_candidate_t {
                u: 1.0,
                v: 2.0,
                probability: 0.5,
                wrist_angle: 0.1,
                depth: f64::NAN,
            }],
            ..Default::default()
        };
        let mut b = a.clone();
        b.utime = 5;
        assert_eq!(
            compare_candidates(&a, &b),
            None,
            "NaN equals itself by bits"
        );
        b.probability[0][1] = 0.5000001;
        b.candidates[0].wrist_angle = -0.1;
        let d = compare_candidates(&a, &b).unwrap();
        assert_eq!(d.field, "probability[0][1]");
        b.probability[0][1] = 0.5;
        assert_eq!(
            compare_candidates(&a, &b).unwrap().field,
            "candidates[0].wrist_angle"
        );
    }
}
