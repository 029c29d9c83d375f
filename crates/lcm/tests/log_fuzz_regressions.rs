//! Regression tests for the `log_reader` fuzz target (tests/fuzz, see its
//! README.md): every input kept under tests/fuzz/regressions/log_reader/ and
//! tests/fuzz/seeds/log_reader/, and hand-made nasty logs, go through exactly
//! the fuzz target's checks (its `log_check` module, included below).

#[path = "../../../tests/fuzz/src/log_check.rs"]
mod log_check;

use std::path::PathBuf;

use lcm::log::{LogItem, LogReader, LogWriter, DEFAULT_MAX_EVENT_DATA};
use log_check::{build_log, check_input, check_log, check_recipe, encode_event, read_checked};

/// The files in tests/fuzz/`sub`, sorted by name.
fn files(sub: &str) -> Vec<(String, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fuzz")
        .join(sub);
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()))
        .map(|entry| {
            let path = entry.expect("directory entry").path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&path).expect("readable file"))
        })
        .filter(|(name, _)| !name.starts_with('.') && !name.ends_with(".md"))
        .collect();
    out.sort();
    assert!(!out.is_empty(), "no files in {}", dir.display());
    out
}

fn damage_count(items: &[LogItem]) -> usize {
    items
        .iter()
        .filter(|i| matches!(i, LogItem::Damage { .. }))
        .count()
}

fn events(items: &[LogItem]) -> Vec<(u64, &str, &[u8])> {
    items
        .iter()
        .filter_map(|i| match i {
            LogItem::Event(e) => Some((e.offset, e.channel.as_str(), e.data.as_slice())),
            LogItem::Damage { .. } => None,
        })
        .collect()
}

/// Bytes below 0x80, so never the sync word's first byte (0xED).
fn payload(len: usize, seed: u8) -> Vec<u8> {
    (0..len)
        .map(|i| ((i as u8).wrapping_mul(13) ^ seed) & 0x7f)
        .collect()
}

/// A raw 28-byte header with arbitrary length fields.
fn header(channel_len: i32, data_len: i32) -> Vec<u8> {
    let mut h = lcm::log::SYNC_WORD.to_be_bytes().to_vec();
    h.extend_from_slice(&7i64.to_be_bytes());
    h.extend_from_slice(&8i64.to_be_bytes());
    h.extend_from_slice(&channel_len.to_be_bytes());
    h.extend_from_slice(&data_len.to_be_bytes());
    h
}

/// Three small events without any 0xED byte: A, B, C.
fn three_events() -> (Vec<u8>, [usize; 4]) {
    let a = encode_event(0, 10, b"A", &payload(5, 1));
    let b = encode_event(1, 20, b"BB", &payload(0, 2));
    let c = encode_event(2, 30, b"CCC", &payload(9, 3));
    let bounds = [0, a.len(), a.len() + b.len(), a.len() + b.len() + c.len()];
    ([a, b, c].concat(), bounds)
}

#[test]
fn regression_files_pass_the_fuzz_checks() {
    for (name, input) in files("regressions/log_reader") {
        let items = check_input(&input);
        eprintln!(
            "{name}: {} items, {} damaged",
            items.len(),
            damage_count(&items)
        );
    }
}

#[test]
fn seeds_are_intact_logs() {
    for (name, input) in files("seeds/log_reader") {
        let items = check_input(&input);
        assert_eq!(damage_count(&items), 0, "seed {name}: {items:?}");
    }
}

#[test]
fn truncated_at_every_byte() {
    let (log, bounds) = three_events();
    for cut in 0..=log.len() {
        let items = check_input(&log[..cut]);
        // Every event that ends by the cut is intact; the rest is one report.
        let whole = bounds[1..].iter().filter(|&&end| end <= cut).count();
        assert_eq!(events(&items).len(), whole, "cut at {cut}: {items:?}");
        let partial = usize::from(!bounds.contains(&cut));
        assert_eq!(damage_count(&items), partial, "cut at {cut}: {items:?}");
    }
    // The same with a log whose payloads are full of sync words: only the
    // invariants can be checked.
    let mut noisy = Vec::new();
    for i in 0..4u8 {
        let data: Vec<u8> = [0xed, 0xa1, 0xda, 0x01, i].repeat(3);
        noisy.extend(encode_event(i.into(), 0, b"NOISY", &data));
    }
    for cut in 0..=noisy.len() {
        check_input(&noisy[..cut]);
    }
}

#[test]
fn garbage_between_events() {
    let (log, bounds) = three_events();
    for garbage in [
        vec![0u8],
        vec![0xed],
        vec![0xed, 0xa1, 0xda],
        b"garbage in the log".to_vec(),
        vec![0xff; 300],
        [0xed, 0xa1, 0xda, 0x01].repeat(5),
        header(4, 100),
        header(1, 0),
    ] {
        for at in bounds {
            let mut damaged = log[..at].to_vec();
            damaged.extend_from_slice(&garbage);
            damaged.extend_from_slice(&log[at..]);
            let items = check_input(&damaged);
            // The three real events always come back (garbage that is itself
            // a whole event may add a fourth).
            let channels: Vec<&str> = events(&items)
                .into_iter()
                .map(|(_, c, _)| c)
                .filter(|c| ["A", "BB", "CCC"].contains(c))
                .collect();
            assert_eq!(
                channels,
                ["A", "BB", "CCC"],
                "garbage {garbage:02x?} at {at}: {items:?}"
            );
        }
    }
}

#[test]
fn huge_negative_and_zero_length_fields() {
    let (log, _) = three_events();
    for (channel_len, data_len) in [
        (i32::MAX, 0),
        (i32::MIN, 0),
        (-1, 0),
        (0, 0),
        (1001, 0),
        (1, -1),
        (1, i32::MIN),
        (1, i32::MAX),
        (1, DEFAULT_MAX_EVENT_DATA as i32 + 1),
        (-1, -1),
        (1000, 1 << 20),
    ] {
        let mut damaged = header(channel_len, data_len);
        damaged.extend_from_slice(b"XY");
        damaged.extend_from_slice(&log);
        let items = check_input(&damaged);
        assert_eq!(
            events(&items).len(),
            3,
            "lengths ({channel_len}, {data_len}): {items:?}"
        );
        // And alone, cut short, and at the end of a log.
        check_input(&header(channel_len, data_len));
        check_input(&header(channel_len, data_len)[..27]);
        check_input(&[log.as_slice(), &header(channel_len, data_len)].concat());
    }
    // The largest channel name the reader takes, and one byte more.
    let long = encode_event(0, 0, &[b'L'; 1000], b"x");
    assert_eq!(events(&check_input(&long)).len(), 1);
    let too_long = encode_event(0, 0, &[b'L'; 1001], b"x");
    assert_eq!(events(&check_input(&too_long)).len(), 0);
    // A channel that is not UTF-8.
    let bad = encode_event(0, 0, b"\xff\xfe", b"x");
    let items = check_input(&[bad.as_slice(), &log].concat());
    assert_eq!(events(&items).len(), 3, "{items:?}");
}

#[test]
fn an_event_whose_length_hides_the_next_events() {
    // A write cut short by a crash: the header says 1000 data bytes, only 10
    // follow, then intact events. The intact events must come back.
    let (log, _) = three_events();
    let mut damaged = header(1, 1000);
    damaged.push(b'Z');
    damaged.extend_from_slice(&payload(10, 9));
    damaged.extend_from_slice(&log);
    damaged.extend_from_slice(&payload(2000, 4));
    let items = check_input(&damaged);
    let channels: Vec<&str> = events(&items).into_iter().map(|(_, c, _)| c).collect();
    assert_eq!(channels, ["A", "BB", "CCC"], "{items:?}");
}

#[test]
fn events_across_the_readers_64k_buffer() {
    let mut log = Vec::new();
    for (i, len) in [1000, 65_000, 70_000, 3, 131_072, 0]
        .into_iter()
        .enumerate()
    {
        log.extend(encode_event(i as i64, 0, b"BIG", &payload(len, i as u8)));
    }
    let items = check_log(&log);
    assert_eq!((events(&items).len(), damage_count(&items)), (6, 0));
    for cut in [65_535, 65_536, 65_537, 70_000, 136_100, log.len() - 1] {
        let items = check_log(&log[..cut]);
        assert_eq!(damage_count(&items), 1, "cut at {cut}");
    }
    // Garbage at the buffer boundary.
    let mut damaged = log.clone();
    damaged.splice(65_530..65_530, [0xed, 0xa1, 0xda, 0x01, 0xed, 0xa1]);
    check_log(&damaged);
}

#[test]
fn logs_written_by_liblcm() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fuzz-regression.lcmlog");
    let mut writer = LogWriter::create(&path).unwrap();
    for i in 0..50i64 {
        let data = if i % 10 == 3 {
            // Data that looks like the start of another event.
            header(1, 5)
        } else {
            payload((i * 37 % 500) as usize, i as u8)
        };
        writer
            .write(1_700_000_000_000_000 + i, &format!("CH{}", i % 4), &data)
            .unwrap();
    }
    writer.close().unwrap();
    let log = std::fs::read(&path).unwrap();
    let items = check_log(&log);
    assert_eq!((events(&items).len(), damage_count(&items)), (50, 0));
    // The file itself, through the File-backed reader.
    let from_file = read_checked(
        LogReader::open(&path).unwrap(),
        &log,
        DEFAULT_MAX_EVENT_DATA,
    );
    assert_eq!(from_file, items);
    // Every 7th byte flipped, and truncations.
    let mut flipped = log.clone();
    for i in (0..flipped.len()).step_by(7) {
        flipped[i] ^= 0x5a;
    }
    check_log(&flipped);
    for cut in (0..log.len()).step_by(97) {
        check_log(&log[..cut]);
    }
}

#[test]
fn recipes() {
    // The recipe check on every kept input and a deterministic sweep.
    for (_, input) in files("seeds/log_reader")
        .into_iter()
        .chain(files("regressions/log_reader"))
    {
        check_recipe(&input);
    }
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for len in 0..300usize {
        let recipe: Vec<u8> = (0..len)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                state as u8
            })
            .collect();
        check_recipe(&recipe);
    }
    // A recipe of only garbage, and one of a 29-byte event cut after 1 byte.
    let built = build_log(&[0, 5, 1, 2, 3, 4, 5, 6]);
    assert_eq!(built.expected.len(), 1);
    assert_eq!(built.bytes, [1, 2, 3, 4, 5, 6]);
    let recipe = [1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x85];
    let built = build_log(&recipe);
    assert_eq!(
        built.expected,
        [log_check::Expected::Damage {
            offset: 0,
            skipped_bytes: 1
        }]
    );
    check_recipe(&recipe);
}
