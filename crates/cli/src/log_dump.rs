//! `stair log dump`: LCM logs as JSON lines, damage reported, nothing dropped.

use anyhow::{Context, Result};
use lcm::log::{LogItem, LogReader};
use regex::Regex;
use serde_json::{json, Value};
use std::io::Write;
use std::path::Path;

pub struct Summary {
    pub events: u64,
    pub damaged_regions: u64,
}

fn base64(bytes: &[u8]) -> Value {
    lcm::codec::json::bytes_to_json(bytes)
}

/// The JSON line for one event: decoded when its type is known, raw otherwise.
pub fn event_json(channel: &str, utime: i64, data: &[u8]) -> Value {
    match lcmtypes::type_of(data) {
        Some(t) => match (t.decode_json)(data) {
            Ok(message) => {
                json!({"channel": channel, "utime": utime, "type": t.name, "message": message})
            }
            Err(e) => json!({
                "channel": channel, "utime": utime, "type": t.name, "message": null,
                "error": e.to_string(), "data": base64(data),
            }),
        },
        None => json!({
            "channel": channel, "utime": utime, "type": "unknown", "message": null,
            "fingerprint": lcm::codec::peek_fingerprint(data).map(|f| format!("0x{f:016x}")),
            "data": base64(data),
        }),
    }
}

pub fn dump(path: &Path, channel: Option<&str>, out: &mut impl Write) -> Result<Summary> {
    let filter = channel
        .map(|c| Regex::new(&format!("^(?:{c})$")))
        .transpose()
        .with_context(|| {
            format!(
                "--channel {:?} is not a valid regular expression",
                channel.unwrap_or("")
            )
        })?;
    let reader =
        LogReader::open(path).with_context(|| format!("opening log {}", path.display()))?;
    let mut summary = Summary {
        events: 0,
        damaged_regions: 0,
    };
    for item in reader {
        match item.with_context(|| format!("reading log {}", path.display()))? {
            LogItem::Event(ev) => {
                if filter.as_ref().is_some_and(|f| !f.is_match(&ev.channel)) {
                    continue;
                }
                summary.events += 1;
                serde_json::to_writer(&mut *out, &event_json(&ev.channel, ev.utime, &ev.data))?;
                out.write_all(b"\n")?;
            }
            LogItem::Damage {
                offset,
                skipped_bytes,
                reason,
            } => {
                summary.damaged_regions += 1;
                tracing::warn!(
                    "{}: damaged at byte {offset}: {reason}; skipped {skipped_bytes} bytes",
                    path.display()
                );
            }
        }
    }
    out.flush()?;
    if summary.damaged_regions > 0 {
        tracing::warn!(
            "{}: {} events read, {} damaged regions skipped",
            path.display(),
            summary.events,
            summary.damaged_regions
        );
    }
    Ok(summary)
}
