//! What the `log_reader` fuzz target checks, for one input. Shared with
//! `crates/lcm/tests/log_fuzz_regressions.rs` (included there with `#[path]`),
//! so it uses only `lcm` and `std`.
//!
//! Each input is used twice:
//!
//! 1. As a log file. `LogReader` must yield items that tile the input: each
//!    item starts where the previous one ended (the first at 0), every damage
//!    report skips at least one byte, every event is exactly the bytes at its
//!    offset, and the last item ends at the input's end. The reader's
//!    `offset()` follows along, it terminates (never more items than bytes),
//!    and gives no I/O errors. The same items must come out when the bytes
//!    arrive in small, irregular reads with `Interrupted` errors in between,
//!    and the checks must also hold with a small `with_max_data_len`.
//! 2. As a recipe (see [`build_log`]) for a log of events and garbage in which
//!    the sync word can occur only where an event starts, optionally cut
//!    short. There the right answer is known: every event intact, one damage
//!    report per stretch of garbage, one for the cut-short event.

use std::io::{self, Read};

use lcm::log::{LogEvent, LogItem, LogReader, DEFAULT_MAX_EVENT_DATA, MAX_LOG_CHANNEL_LEN};

const SYNC: [u8; 4] = lcm::log::SYNC_WORD.to_be_bytes();

/// Runs every check on one fuzz input; panics on a finding. Returns the
/// reader's items for the input read as a log.
pub fn check_input(input: &[u8]) -> Vec<LogItem> {
    let items = check_log(input);
    check_recipe(input);
    items
}

/// Check 1: `input` read as a log, three ways. Returns the items.
pub fn check_log(input: &[u8]) -> Vec<LogItem> {
    let items = read_checked(LogReader::from_bytes(input), input, DEFAULT_MAX_EVENT_DATA);

    let seed = fnv1a(input);
    let trickled = read_checked(
        LogReader::new(Trickle::new(input, seed)),
        input,
        DEFAULT_MAX_EVENT_DATA,
    );
    assert!(
        trickled == items,
        "items depend on how the input was split into reads:\n  whole:   {items:?}\n  trickle: {trickled:?}"
    );

    // A small data bound turns some events into damage; the invariants stay.
    let max = seed % 64;
    read_checked(
        LogReader::from_bytes(input).with_max_data_len(max),
        input,
        max,
    );
    items
}

/// The on-disk bytes of an event (independently of the reader).
pub fn encode_event(eventnum: i64, utime: i64, channel: &[u8], data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(28 + channel.len() + data.len());
    out.extend_from_slice(&SYNC);
    out.extend_from_slice(&eventnum.to_be_bytes());
    out.extend_from_slice(&utime.to_be_bytes());
    out.extend_from_slice(&(channel.len() as i32).to_be_bytes());
    out.extend_from_slice(&(data.len() as i32).to_be_bytes());
    out.extend_from_slice(channel);
    out.extend_from_slice(data);
    out
}

fn encoded(e: &LogEvent) -> Vec<u8> {
    encode_event(e.eventnum, e.utime, e.channel.as_bytes(), &e.data)
}

/// Reads every item, checking the tiling invariants as it goes.
pub fn read_checked<R: Read>(
    mut reader: LogReader<R>,
    input: &[u8],
    max_data: u64,
) -> Vec<LogItem> {
    let len = input.len() as u64;
    let mut pos = 0u64;
    let mut items = Vec::new();
    while let Some(item) = reader.next() {
        let item =
            item.unwrap_or_else(|e| panic!("I/O error at offset {pos} from in-memory input: {e}"));
        assert!(
            items.len() <= input.len(),
            "more items than input bytes: the reader is not making progress ({item:?})"
        );
        match &item {
            LogItem::Event(e) => {
                assert_eq!(
                    e.offset, pos,
                    "event does not start where the last item ended"
                );
                assert!(
                    (1..=MAX_LOG_CHANNEL_LEN).contains(&e.channel.len()),
                    "event at {pos} has a {}-byte channel",
                    e.channel.len()
                );
                assert!(
                    e.data.len() as u64 <= max_data,
                    "event at {pos} has {} data bytes, over the bound {max_data}",
                    e.data.len()
                );
                let bytes = encoded(e);
                let end = pos + bytes.len() as u64;
                assert!(
                    end <= len,
                    "event at {pos} runs past the end of input ({end} > {len})"
                );
                assert!(
                    input[pos as usize..end as usize] == bytes[..],
                    "event at {pos} is not the bytes at its offset: {e:?}"
                );
                pos = end;
            }
            LogItem::Damage {
                offset,
                skipped_bytes,
                reason,
            } => {
                assert_eq!(
                    *offset, pos,
                    "damage does not start where the last item ended: {item:?}"
                );
                assert!(*skipped_bytes > 0, "damage that skips nothing: {item:?}");
                assert!(!reason.is_empty());
                pos += skipped_bytes;
                assert!(
                    pos <= len,
                    "damage runs past the end of input ({pos} > {len}): {item:?}"
                );
            }
        }
        assert_eq!(
            reader.offset(),
            pos,
            "offset() is not where the next item starts"
        );
        items.push(item);
    }
    assert_eq!(pos, len, "items cover {pos} of {len} input bytes");
    assert_eq!(reader.offset(), len);
    assert!(
        reader.next().is_none(),
        "items after the reader said it was done"
    );
    items
}

/// A reader that hands out the input a few bytes at a time (1 to 40, varying
/// with `seed`), with an `Interrupted` error now and then.
pub struct Trickle<'a> {
    rest: &'a [u8],
    state: u64,
}

impl<'a> Trickle<'a> {
    pub fn new(input: &'a [u8], seed: u64) -> Self {
        Self {
            rest: input,
            state: seed | 1,
        }
    }

    fn next_random(&mut self) -> u64 {
        // xorshift64
        self.state ^= self.state << 13;
        self.state ^= self.state >> 7;
        self.state ^= self.state << 17;
        self.state
    }
}

impl Read for Trickle<'_> {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        let r = self.next_random();
        if r % 11 == 1 {
            return Err(io::ErrorKind::Interrupted.into());
        }
        let n = ((r >> 8) % 40 + 1) as usize;
        let n = n.min(out.len()).min(self.rest.len());
        out[..n].copy_from_slice(&self.rest[..n]);
        self.rest = &self.rest[n..];
        Ok(n)
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// What the reader must yield for a log made by [`build_log`]; reasons are
/// not compared.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Expected {
    Event(LogEvent),
    Damage { offset: u64, skipped_bytes: u64 },
}

impl Expected {
    fn of(item: &LogItem) -> Self {
        match item {
            LogItem::Event(e) => Expected::Event(e.clone()),
            LogItem::Damage {
                offset,
                skipped_bytes,
                ..
            } => Expected::Damage {
                offset: *offset,
                skipped_bytes: *skipped_bytes,
            },
        }
    }

    fn range(&self) -> (u64, u64) {
        match self {
            Expected::Event(e) => (e.offset, e.offset + encoded(e).len() as u64),
            Expected::Damage {
                offset,
                skipped_bytes,
            } => (*offset, offset + skipped_bytes),
        }
    }
}

/// A log built from a recipe, and what the reader must make of it.
#[derive(Debug, Clone)]
pub struct BuiltLog {
    pub bytes: Vec<u8>,
    pub expected: Vec<Expected>,
}

/// Builds a log from `recipe` bytes, read as a sequence of pieces:
///
/// - op byte with `op % 4 == 0`: garbage, `1 + next % 32` bytes;
/// - otherwise an event: channel of `1 + next % 12` letters, data of
///   `u16` (next two bytes) bytes, modulo 700 unless `op % 4 == 3` (then
///   times 3, up to about 96 KiB, while the log is under 200 kB);
///   event number and timestamp from the next bytes.
///
/// Content comes from the recipe, or a fixed pattern once it runs out. All
/// bytes are below 0x80 (channels are letters), so the sync word's first byte
/// (0xED) occurs only at the start of events. If the recipe's last byte has
/// its top bit set, the log is cut at `len * (last & 0x7f) / 128`.
pub fn build_log(recipe: &[u8]) -> BuiltLog {
    let mut src = recipe.iter().copied();
    let mut next = || src.next();
    let mut bytes = Vec::new();
    // (start, end, Some(event) | None for garbage); adjacent garbage merged.
    let mut pieces: Vec<(u64, u64, Option<LogEvent>)> = Vec::new();
    let mut filler = 0u8;
    let mut fill = move |b: Option<u8>| {
        filler = filler.wrapping_add(37);
        b.unwrap_or(filler) & 0x7f
    };
    while let Some(op) = next() {
        let start = bytes.len() as u64;
        if op % 4 == 0 {
            let n = 1 + fill(next()) as usize % 32;
            for _ in 0..n {
                bytes.push(fill(next()));
            }
            let end = bytes.len() as u64;
            match pieces.last_mut() {
                Some((_, last_end, None)) => *last_end = end,
                _ => pieces.push((start, end, None)),
            }
        } else {
            let channel_len = 1 + fill(next()) as usize % 12;
            let channel: String = (0..channel_len)
                .map(|_| char::from(b'A' + fill(next()) % 26))
                .collect();
            let raw_len = u16::from_le_bytes([fill(next()), fill(next())]) as usize;
            // Now and then an event larger than the reader's 64 KiB buffer,
            // while the log stays small enough to read quickly.
            let data_len = if op % 4 == 3 && bytes.len() < 200_000 {
                raw_len * 3
            } else {
                raw_len % 700
            };
            let eventnum = fill(next()) as i64;
            let mut utime = 0i64;
            for _ in 0..7 {
                utime = utime << 8 | fill(next()) as i64;
            }
            let data: Vec<u8> = (0..data_len).map(|_| fill(next())).collect();
            let event = LogEvent {
                offset: start,
                eventnum,
                utime,
                channel,
                data,
            };
            bytes.extend_from_slice(&encoded(&event));
            pieces.push((start, bytes.len() as u64, Some(event)));
        }
    }

    let total = bytes.len() as u64;
    let cut = match recipe.last() {
        Some(&last) if last & 0x80 != 0 => total * (last & 0x7f) as u64 / 128,
        _ => total,
    };
    bytes.truncate(cut as usize);

    let mut expected: Vec<Expected> = Vec::new();
    for (start, end, event) in pieces {
        if start >= cut {
            break;
        }
        if end <= cut {
            expected.push(match event {
                Some(e) => Expected::Event(e),
                None => Expected::Damage {
                    offset: start,
                    skipped_bytes: end - start,
                },
            });
            continue;
        }
        // The piece the cut falls in: one damage report to the end. Garbage
        // just before an event cut inside its sync word runs on into it (the
        // reader cannot see a sync word there), so the two are one report.
        match expected.last_mut() {
            Some(Expected::Damage {
                offset,
                skipped_bytes,
            }) if event.is_some() && cut - start < 4 && *offset + *skipped_bytes == start => {
                *skipped_bytes = cut - *offset;
            }
            _ => expected.push(Expected::Damage {
                offset: start,
                skipped_bytes: cut - start,
            }),
        }
    }
    BuiltLog { bytes, expected }
}

/// Check 2: the log built from `recipe` reads back exactly as expected.
pub fn check_recipe(recipe: &[u8]) {
    let log = build_log(recipe);
    let items = read_checked(
        LogReader::from_bytes(&log.bytes),
        &log.bytes,
        DEFAULT_MAX_EVENT_DATA,
    );
    let got: Vec<Expected> = items.iter().map(Expected::of).collect();
    if got != log.expected {
        let show = |v: &[Expected]| {
            v.iter()
                .map(|x| {
                    let (a, b) = x.range();
                    let kind = if matches!(x, Expected::Event(_)) {
                        "event"
                    } else {
                        "damage"
                    };
                    format!("{kind} {a}..{b}")
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        panic!(
            "recipe log ({} bytes) read wrongly\n  expected: {}\n  got:      {}\n  items: {items:?}",
            log.bytes.len(),
            show(&log.expected),
            show(&got)
        );
    }
}
