//! Event logs: liblcm-backed writer, pure-Rust reader, damage handling.

use std::io;

use lcm::log::{LogEvent, LogItem, LogReader, LogWriter, SYNC_WORD};
use lcm::LcmError;

/// The on-disk encoding of one event, written out independently of the crate.
fn encode_event(eventnum: i64, utime: i64, channel: &[u8], data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&SYNC_WORD.to_be_bytes());
    out.extend_from_slice(&eventnum.to_be_bytes());
    out.extend_from_slice(&utime.to_be_bytes());
    out.extend_from_slice(&(channel.len() as i32).to_be_bytes());
    out.extend_from_slice(&(data.len() as i32).to_be_bytes());
    out.extend_from_slice(channel);
    out.extend_from_slice(data);
    out
}

/// Payload bytes that never contain the sync word's first byte, so that
/// tests control exactly where sync words appear.
fn payload(len: usize, seed: u8) -> Vec<u8> {
    (0..len)
        .map(|i| ((i as u8).wrapping_mul(7) ^ seed) & 0x7f)
        .collect()
}

fn items<R: io::Read>(reader: LogReader<R>) -> Vec<LogItem> {
    reader
        .map(|item| item.expect("no I/O errors on in-memory input"))
        .collect()
}

fn event(item: &LogItem) -> &LogEvent {
    match item {
        LogItem::Event(e) => e,
        LogItem::Damage { .. } => panic!("expected an event, got {item:?}"),
    }
}

fn damage(item: &LogItem) -> (u64, u64, &str) {
    match item {
        LogItem::Damage {
            offset,
            skipped_bytes,
            reason,
        } => (*offset, *skipped_bytes, reason.as_str()),
        LogItem::Event(e) => panic!("expected damage, got event at {}", e.offset),
    }
}

#[test]
fn writer_then_reader_roundtrip_including_a_1mb_event() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("roundtrip.lcmlog");
    let mut expected = Vec::new();
    let mut writer = LogWriter::create(&path).unwrap();
    for i in 0..600i64 {
        let channel = format!("CHANNEL_{}", i % 7);
        let len = if i == 300 {
            1 << 20
        } else {
            (i as usize * 37) % 3000
        };
        let data = payload(len, i as u8);
        let utime = 1_700_000_000_000_000 + i * 1000;
        assert_eq!(writer.write(utime, &channel, &data).unwrap(), i);
        expected.push((utime, channel, data));
    }
    writer.flush().unwrap();
    writer.close().unwrap();

    let read = items(LogReader::open(&path).unwrap());
    assert_eq!(read.len(), expected.len());
    let mut offset = 0u64;
    for (i, (item, (utime, channel, data))) in read.iter().zip(&expected).enumerate() {
        let e = event(item);
        assert_eq!(e.offset, offset);
        assert_eq!(e.eventnum, i as i64);
        assert_eq!(e.utime, *utime);
        assert_eq!(&e.channel, channel);
        assert_eq!(&e.data, data, "event {i}");
        offset += (28 + channel.len() + data.len()) as u64;
    }
    assert_eq!(offset, std::fs::metadata(&path).unwrap().len());
}

#[test]
fn writer_output_matches_the_format() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("format.lcmlog");
    let mut writer = LogWriter::create(&path).unwrap();
    writer.write(123, "A", b"xyz").unwrap();
    writer.write(-5, "BB", b"").unwrap();
    drop(writer);
    let mut expected = encode_event(0, 123, b"A", b"xyz");
    expected.extend(encode_event(1, -5, b"BB", b""));
    assert_eq!(std::fs::read(&path).unwrap(), expected);
}

#[test]
fn append_adds_after_existing_events() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("append.lcmlog");
    let mut w = LogWriter::create(&path).unwrap();
    w.write(1, "X", b"1").unwrap();
    w.write(2, "X", b"2").unwrap();
    drop(w);
    let mut w = LogWriter::append(&path).unwrap();
    w.write(3, "Y", b"3").unwrap();
    drop(w);
    let read: Vec<LogEvent> = LogReader::open(&path)
        .unwrap()
        .events()
        .collect::<io::Result<_>>()
        .unwrap();
    let summary: Vec<(i64, &str, &[u8])> = read
        .iter()
        .map(|e| (e.utime, e.channel.as_str(), e.data.as_slice()))
        .collect();
    assert_eq!(
        summary,
        [
            (1, "X", &b"1"[..]),
            (2, "X", &b"2"[..]),
            (3, "Y", &b"3"[..])
        ]
    );
}

#[test]
fn writer_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir/x.lcmlog");
    match LogWriter::create(&missing) {
        Err(LcmError::LogOpen { path, source }) => {
            assert_eq!(path, missing);
            assert_eq!(source.kind(), io::ErrorKind::NotFound);
        }
        other => panic!("expected LogOpen, got {other:?}"),
    }
    let mut w = LogWriter::create(dir.path().join("ok.lcmlog")).unwrap();
    assert!(matches!(
        w.write(0, "", b"x"),
        Err(LcmError::LogEvent { .. })
    ));
    assert!(matches!(
        w.write(0, &"c".repeat(1000), b"x"),
        Err(LcmError::LogEvent { .. })
    ));
    w.write(0, &"c".repeat(999), b"x").unwrap();
}

fn three_event_log() -> (Vec<u8>, Vec<u64>) {
    let events = [
        encode_event(0, 10, b"ONE", &payload(40, 1)),
        encode_event(1, 20, b"TWO", &payload(3, 2)),
        encode_event(2, 30, b"THREE", &payload(17, 3)),
    ];
    let mut bounds = vec![0u64];
    let mut log = Vec::new();
    for e in &events {
        log.extend_from_slice(e);
        bounds.push(log.len() as u64);
    }
    (log, bounds)
}

#[test]
fn truncated_at_every_offset() {
    let (log, bounds) = three_event_log();
    for cut in 0..=log.len() {
        let read = items(LogReader::from_bytes(&log[..cut]));
        let cut = cut as u64;
        let complete = bounds[1..].iter().filter(|&&end| end <= cut).count();
        let on_boundary = bounds.contains(&cut);
        assert_eq!(
            read.len(),
            complete + usize::from(!on_boundary),
            "cut at {cut}: {read:?}"
        );
        for (i, item) in read.iter().take(complete).enumerate() {
            let e = event(item);
            assert_eq!(e.eventnum, i as i64);
            assert_eq!(e.offset, bounds[i]);
        }
        if !on_boundary {
            let (offset, skipped, reason) = damage(read.last().unwrap());
            assert_eq!(offset, bounds[complete], "cut at {cut}");
            assert_eq!(skipped, cut - bounds[complete], "cut at {cut}");
            assert!(reason.contains("truncated"), "cut at {cut}: {reason}");
        }
    }
}

#[test]
fn garbage_between_events_is_skipped() {
    let a = encode_event(0, 1, b"A", &payload(50, 1));
    let b = encode_event(1, 2, b"B", &payload(60, 2));
    let c = encode_event(2, 3, b"C", &payload(70, 3));
    // Includes partial sync words, which must not confuse the scan.
    let mut garbage = vec![0xED, 0xA1, 0xDA, 0x00, 0xED, 0xED, 0xA1];
    garbage.extend(payload(200, 9));
    garbage.extend([0xED, 0xA1]);
    let mut log = Vec::new();
    log.extend(&garbage);
    log.extend(&a);
    log.extend(&garbage);
    log.extend(&b);
    log.extend(&c);
    log.extend(&garbage[..5]);

    let read = items(LogReader::from_bytes(&log));
    assert_eq!(read.len(), 6, "{read:?}");
    let g = garbage.len() as u64;
    assert_eq!((damage(&read[0]).0, damage(&read[0]).1), (0, g));
    assert_eq!(event(&read[1]).channel, "A");
    assert_eq!(event(&read[1]).offset, g);
    let (off, skipped, _) = damage(&read[2]);
    assert_eq!((off, skipped), (g + a.len() as u64, g));
    assert_eq!(event(&read[3]).channel, "B");
    assert_eq!(event(&read[3]).data, payload(60, 2));
    assert_eq!(event(&read[4]).channel, "C");
    let (off, skipped, _) = damage(&read[5]);
    assert_eq!((off, skipped), (log.len() as u64 - 5, 5));
}

#[test]
fn bad_headers_resync_from_the_next_byte() {
    let good = encode_event(7, 70, b"GOOD", &payload(30, 4));
    let bad_headers = [
        encode_event(0, 0, b"", b"data"),                 // channel length 0
        encode_event(0, 0, &vec![b'c'; 1001], b"data"),   // channel too long
        encode_event(0, 0, &[0xff, 0xfe, b'x'], b"data"), // not UTF-8
    ];
    for bad in &bad_headers {
        let mut log = bad.clone();
        log.extend(&good);
        let read = items(LogReader::from_bytes(&log));
        assert_eq!(read.len(), 2, "{read:?}");
        let (off, skipped, reason) = damage(&read[0]);
        assert_eq!((off, skipped), (0, bad.len() as u64), "{reason}");
        assert_eq!(event(&read[1]).channel, "GOOD");
        assert_eq!(event(&read[1]).offset, bad.len() as u64);
    }

    // Negative data length: the header itself is the damage.
    let mut neg = encode_event(0, 0, b"N", b"");
    neg[24..28].copy_from_slice(&(-1i32).to_be_bytes());
    let mut log = neg.clone();
    log.extend(&good);
    let read = items(LogReader::from_bytes(&log));
    let (_, skipped, reason) = damage(&read[0]);
    assert_eq!(skipped, neg.len() as u64);
    assert!(reason.contains("data length -1"), "{reason}");
    assert_eq!(event(&read[1]).eventnum, 7);
}

#[test]
fn absurd_data_length_is_damage_not_an_allocation() {
    let mut huge = encode_event(0, 0, b"H", b"");
    huge[24..28].copy_from_slice(&i32::MAX.to_be_bytes());
    let good = encode_event(1, 1, b"G", b"ok");
    let mut log = huge.clone();
    log.extend(&good);
    let read = items(LogReader::from_bytes(&log));
    assert_eq!(read.len(), 2, "{read:?}");
    assert!(damage(&read[0]).2.contains("data length"));
    assert_eq!(event(&read[1]).data, b"ok");

    // The bound is configurable.
    let small = encode_event(0, 0, b"S", &payload(100, 0));
    let mut log = small.clone();
    log.extend(&good);
    let read = items(LogReader::from_bytes(&log).with_max_data_len(99));
    assert_eq!(damage(&read[0]).1, small.len() as u64);
    assert_eq!(event(&read[1]).channel, "G");
    let read = items(LogReader::from_bytes(&log).with_max_data_len(100));
    assert_eq!(event(&read[0]).channel, "S");
}

#[test]
fn interrupted_write_followed_by_appended_events() {
    let a = encode_event(0, 1, b"A", &payload(20, 1));
    let b = encode_event(1, 2, b"B", &payload(5000, 2));
    let c = encode_event(0, 3, b"C", &payload(30, 3));
    let d = encode_event(1, 4, b"D", &payload(9000, 4));

    // B cut short, then C appended: B's declared length runs past the end.
    let mut log = a.clone();
    log.extend(&b[..100]);
    log.extend(&c);
    let read = items(LogReader::from_bytes(&log));
    let names: Vec<_> = read
        .iter()
        .map(|i| match i {
            LogItem::Event(e) => e.channel.clone(),
            LogItem::Damage { skipped_bytes, .. } => format!("damage {skipped_bytes}"),
        })
        .collect();
    assert_eq!(names, ["A", "damage 100", "C"]);

    // B cut short, then C and a large D: B's length ends inside D, where no
    // sync word follows; the events hidden inside B's span are recovered.
    let mut log = a.clone();
    log.extend(&b[..100]);
    log.extend(&c);
    log.extend(&d);
    let read = items(LogReader::from_bytes(&log));
    let names: Vec<_> = read
        .iter()
        .map(|i| match i {
            LogItem::Event(e) => e.channel.clone(),
            LogItem::Damage { skipped_bytes, .. } => format!("damage {skipped_bytes}"),
        })
        .collect();
    assert_eq!(names, ["A", "damage 100", "C", "D"]);
    assert_eq!(event(&read[3]).data, payload(9000, 4));
}

#[test]
fn empty_and_tiny_inputs() {
    assert!(items(LogReader::from_bytes(Vec::new())).is_empty());
    let read = items(LogReader::from_bytes([1u8, 2]));
    assert_eq!(damage(&read[0]).1, 2);
    let read = items(LogReader::from_bytes([0xED, 0xA1, 0xDA]));
    assert!(damage(&read[0]).2.contains("truncated"));
}

/// A reader that hands out one byte at a time exercises every refill path.
struct Trickle<'a>(&'a [u8]);

impl io::Read for Trickle<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match (self.0.split_first(), buf.first_mut()) {
            (Some((&b, rest)), Some(slot)) => {
                *slot = b;
                self.0 = rest;
                Ok(1)
            }
            _ => Ok(0),
        }
    }
}

#[test]
fn byte_at_a_time_input_reads_the_same() {
    let (mut log, _) = three_event_log();
    log.splice(10..10, payload(33, 5));
    let whole = items(LogReader::from_bytes(&log));
    let trickled = items(LogReader::new(Trickle(&log)));
    assert_eq!(whole, trickled);
    assert!(!whole.is_empty());
}

#[test]
fn io_errors_are_reported_then_iteration_ends() {
    struct Failing;
    impl io::Read for Failing {
        fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
            Err(io::Error::other("disk on fire"))
        }
    }
    let mut reader = LogReader::new(Failing);
    assert!(reader.next().unwrap().is_err());
    assert!(reader.next().is_none());
}

/// SplitMix64: deterministic randomness without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

fn item_len(item: &LogItem) -> u64 {
    match item {
        LogItem::Event(e) => (28 + e.channel.len() + e.data.len()) as u64,
        LogItem::Damage { skipped_bytes, .. } => *skipped_bytes,
    }
}

/// Every byte of a damaged log is accounted for exactly once, in order, by
/// an event that re-encodes to those very bytes or by a damage report; and
/// the result does not depend on how the input was chunked.
#[test]
fn randomly_damaged_logs_are_tiled_by_events_and_damage() {
    let mut rng = Rng(0x5eed);
    for round in 0..400 {
        let mut log = Vec::new();
        for i in 0..rng.below(8) + 1 {
            let len = rng.below(300);
            let mut data = rng.bytes(len);
            if rng.below(5) == 0 && data.len() > 8 {
                // Sync words inside data must not break anything either.
                let at = rng.below(data.len() - 4);
                data[at..at + 4].copy_from_slice(&SYNC_WORD.to_be_bytes());
            }
            let channel = format!("CH{}", rng.below(1000));
            log.extend(encode_event(
                i as i64,
                rng.next() as i64,
                channel.as_bytes(),
                &data,
            ));
        }
        for _ in 0..rng.below(4) {
            if log.is_empty() {
                break;
            }
            match rng.below(4) {
                0 => {
                    let at = rng.below(log.len());
                    log[at] ^= 1 << rng.below(8);
                }
                1 => {
                    let at = rng.below(log.len() + 1);
                    let len = rng.below(64) + 1;
                    let junk = rng.bytes(len);
                    log.splice(at..at, junk);
                }
                2 if log.len() > 1 => {
                    let at = rng.below(log.len() - 1);
                    let len = rng.below((log.len() - at).min(80)) + 1;
                    log.drain(at..at + len);
                }
                _ => log.truncate(rng.below(log.len() + 1)),
            }
        }

        let read = items(LogReader::from_bytes(&log).with_max_data_len(4096));
        let mut offset = 0u64;
        for item in &read {
            match item {
                LogItem::Event(e) => {
                    assert_eq!(e.offset, offset, "round {round}");
                    let bytes = encode_event(e.eventnum, e.utime, e.channel.as_bytes(), &e.data);
                    let at = offset as usize;
                    assert_eq!(&log[at..at + bytes.len()], &bytes[..], "round {round}");
                }
                LogItem::Damage {
                    offset: o,
                    skipped_bytes,
                    ..
                } => {
                    assert_eq!(*o, offset, "round {round}");
                    assert!(*skipped_bytes > 0, "round {round}");
                }
            }
            offset += item_len(item);
        }
        assert_eq!(offset, log.len() as u64, "round {round}: {read:?}");

        let trickled = items(LogReader::new(Trickle(&log)).with_max_data_len(4096));
        assert_eq!(read, trickled, "round {round}");
    }
}

/// Regression for the fuzzing note F4: fake headers nested one inside the
/// next, all claiming data up to the same end, then a byte that is no sync
/// word. Recovery looks inside damaged events only a bounded number of
/// times in a row, so the work stays linear in the input.
#[test]
fn nested_fake_headers_are_recovered_only_to_a_bounded_depth() {
    let levels = 200usize;
    let end = 29 * levels;
    let mut log = Vec::with_capacity(end + 1);
    for i in 0..levels {
        let data_len = end - (29 * i + 29);
        log.extend_from_slice(&SYNC_WORD.to_be_bytes());
        log.extend_from_slice(&(i as i64).to_be_bytes());
        log.extend_from_slice(&0i64.to_be_bytes());
        log.extend_from_slice(&1i32.to_be_bytes());
        log.extend_from_slice(&(data_len as i32).to_be_bytes());
        log.push(b'X');
    }
    log.extend_from_slice(&[0x55; 8]);
    let read = items(LogReader::from_bytes(&log));
    let nested = read
        .iter()
        .take_while(
            |i| matches!(i, LogItem::Damage { reason, .. } if reason.contains("starts inside it")),
        )
        .count();
    assert_eq!(nested as u32, lcm::log::MAX_NESTED_RECOVERIES, "{read:#?}");
    // Every byte is still accounted for, once.
    let covered: u64 = read
        .iter()
        .map(|i| match i {
            LogItem::Event(e) => 28 + e.channel.len() as u64 + e.data.len() as u64,
            LogItem::Damage { skipped_bytes, .. } => *skipped_bytes,
        })
        .sum();
    assert_eq!(covered, log.len() as u64);
}
