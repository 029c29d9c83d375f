//! Publish/subscribe through liblcm's in-process `memq://` provider only:
//! tests must never open udpm (multicast must not leave this machine).

use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use lcm::codec::{DecodeError, EncodeError, JsonError, Reader, Writer};
use lcm::{Lcm, LcmError, Message, RecvError};

const MEMQ: &str = "memq://";
const SHORT: Duration = Duration::from_millis(50);

/// A tiny hand-written message type (the generated types are elsewhere).
#[derive(Debug, Clone, PartialEq)]
struct Ping {
    seq: i64,
    note: String,
}

impl Message for Ping {
    const TYPE_NAME: &'static str = "test.ping_t";
    const FINGERPRINT: u64 = 0x0123_4567_89ab_cdef;

    fn body_size(&self) -> usize {
        8 + 4 + self.note.len() + 1
    }
    fn encode_body(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        w.put_i64(self.seq);
        w.put_string("test.ping_t.note", &self.note)
    }
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            seq: r.i64("test.ping_t.seq")?,
            note: r.string("test.ping_t.note")?,
        })
    }
    fn to_json(&self) -> serde_json::Value {
        serde_json::json!({ "seq": self.seq, "note": self.note })
    }
    fn from_json(_value: &serde_json::Value) -> Result<Self, JsonError> {
        unimplemented!("not needed by these tests")
    }
}

fn memq() -> Lcm {
    Lcm::new(MEMQ).expect("memq:// must always be available")
}

/// Handles until nothing more is ready.
fn drain(lcm: &Lcm) -> usize {
    let mut n = 0;
    while lcm.handle_timeout(Duration::ZERO).expect("handle") {
        n += 1;
    }
    n
}

#[test]
fn raw_roundtrip() {
    let lcm = memq();
    assert_eq!(lcm.url(), MEMQ);
    let sub = lcm.subscribe_raw("RAW", 10).unwrap();
    let payload: Vec<u8> = (0..=255u8).cycle().take(5000).collect();
    lcm.publish_raw("RAW", &payload).unwrap();
    lcm.publish_raw("RAW", &[]).unwrap();

    let got = sub
        .recv_timeout(&lcm, Duration::from_secs(5))
        .unwrap()
        .expect("message");
    assert_eq!(got.channel, "RAW");
    assert_eq!(got.message, payload);
    assert!(got.recv_utime > 1_500_000_000_000_000, "{}", got.recv_utime);
    let empty = sub
        .recv_timeout(&lcm, Duration::from_secs(5))
        .unwrap()
        .expect("message");
    assert!(empty.message.is_empty());
    assert_eq!(sub.recv_timeout(&lcm, SHORT).unwrap(), None);
    assert_eq!(sub.dropped(), 0);
}

#[test]
fn regex_subscription_matches_whole_names_only() {
    let lcm = memq();
    let sub = lcm.subscribe_raw("CAM_.*", 10).unwrap();
    for channel in ["CAM_LEFT", "CAM_RIGHT", "XCAM_LEFT", "CAM"] {
        lcm.publish_raw(channel, channel.as_bytes()).unwrap();
    }
    drain(&lcm);
    let mut channels = Vec::new();
    while let Some(m) = sub.try_recv() {
        channels.push(m.channel);
    }
    assert_eq!(channels, ["CAM_LEFT", "CAM_RIGHT"]);
}

#[test]
fn typed_roundtrip_and_decode_errors_are_queued() {
    let lcm = memq();
    let sub = lcm.subscribe::<Ping>("PING", 10).unwrap();
    let ping = Ping {
        seq: 42,
        note: "hello".into(),
    };
    lcm.publish("PING", &ping).unwrap();
    // Wrong fingerprint, then a truncated body, then too short for a fingerprint.
    lcm.publish_raw("PING", &[0xff; 30]).unwrap();
    let mut truncated = ping.encode().unwrap();
    truncated.truncate(truncated.len() - 3);
    lcm.publish_raw("PING", &truncated).unwrap();
    lcm.publish_raw("PING", &[1, 2, 3]).unwrap();
    drain(&lcm);

    let got = sub.try_recv().unwrap().unwrap();
    assert_eq!(got.channel, "PING");
    assert_eq!(got.message, ping);
    let expect_decode_err = |item: Option<Result<_, RecvError>>| match item {
        Some(Err(RecvError::Decode { channel, error })) => {
            assert_eq!(channel, "PING");
            error
        }
        other => panic!("expected a decode error, got {other:?}"),
    };
    assert!(matches!(
        expect_decode_err(sub.try_recv()),
        DecodeError::Fingerprint { .. }
    ));
    assert!(matches!(
        expect_decode_err(sub.try_recv()),
        DecodeError::Truncated { .. }
    ));
    assert!(matches!(
        expect_decode_err(sub.try_recv()),
        DecodeError::TooShort { .. }
    ));
    assert!(sub.try_recv().is_none());
}

#[test]
fn full_queue_drops_oldest_and_counts() {
    let lcm = memq();
    let sub = lcm.subscribe_raw("Q", 3).unwrap();
    assert_eq!(sub.capacity(), 3);
    for i in 0..10u8 {
        lcm.publish_raw("Q", &[i]).unwrap();
    }
    assert_eq!(drain(&lcm), 10);
    assert_eq!(sub.len(), 3);
    assert_eq!(sub.dropped(), 7);
    let kept: Vec<u8> = std::iter::from_fn(|| sub.try_recv())
        .map(|m| m.message[0])
        .collect();
    assert_eq!(kept, [7, 8, 9]);
}

#[test]
fn dropping_a_subscription_unsubscribes() {
    let lcm = memq();
    let keep = lcm.subscribe_raw("D", 100).unwrap();
    let gone = lcm.subscribe_raw("D", 100).unwrap();
    lcm.publish_raw("D", b"one").unwrap();
    drain(&lcm);
    assert_eq!(gone.len(), 1);
    drop(gone);

    for _ in 0..20 {
        lcm.publish_raw("D", b"more").unwrap();
    }
    assert_eq!(drain(&lcm), 20);
    assert_eq!(keep.len(), 21);
    drop(keep);

    // With no subscribers left, memq drops publications; handling stays fine.
    lcm.publish_raw("D", b"nobody").unwrap();
    assert!(!lcm.handle_timeout(SHORT).unwrap());
}

#[test]
fn subscription_may_outlive_its_lcm_handle() {
    let lcm = memq();
    let sub = lcm.subscribe_raw("LATE", 4).unwrap();
    lcm.publish_raw("LATE", b"x").unwrap();
    drain(&lcm);
    drop(lcm);
    assert_eq!(sub.try_recv().unwrap().message, b"x");
}

#[test]
fn drop_while_another_thread_handles() {
    let lcm = Arc::new(memq());
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let handler = {
        let (lcm, stop) = (Arc::clone(&lcm), Arc::clone(&stop));
        thread::spawn(move || {
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                lcm.handle_timeout(Duration::from_millis(5)).unwrap();
            }
        })
    };
    let steady = lcm.subscribe_raw("T", 1000).unwrap();
    for round in 0..50 {
        let sub = lcm.subscribe_raw("T", 2).unwrap();
        for _ in 0..5 {
            lcm.publish_raw("T", &[round]).unwrap();
        }
        drop(sub);
    }
    // Everything published reaches the steady subscriber (via recv_timeout
    // waiting on the other thread's dispatch).
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut got = 0;
    while got < 250 && Instant::now() < deadline {
        if steady
            .recv_timeout(&lcm, Duration::from_millis(100))
            .unwrap()
            .is_some()
        {
            got += 1;
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    handler.join().unwrap();
    assert_eq!(got, 250);
}

#[test]
fn recv_timeout_times_out_and_checks_instance() {
    let lcm = memq();
    let other = memq();
    let sub = lcm.subscribe_raw("NONE", 1).unwrap();
    let t0 = Instant::now();
    assert!(sub.recv_timeout(&lcm, SHORT).unwrap().is_none());
    assert!(t0.elapsed() >= SHORT);
    assert!(sub.recv_timeout(&lcm, Duration::ZERO).unwrap().is_none());
    assert!(matches!(
        sub.recv_timeout(&other, SHORT),
        Err(LcmError::ForeignLcm { .. })
    ));
}

#[test]
fn fileno_becomes_readable() {
    let lcm = memq();
    let sub = lcm.subscribe_raw("FD", 1).unwrap();
    let fd = lcm.fileno();
    assert!(fd >= 0);
    lcm.publish_raw("FD", b"x").unwrap();
    // Readiness is what external poll/select loops rely on.
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: `pfd` is a valid pollfd for the call and nfds is 1.
    let ready = unsafe { libc::poll(&mut pfd, 1, 1000) };
    assert_eq!(ready, 1);
    assert!(lcm.handle_timeout(Duration::ZERO).unwrap());
    assert!(sub.try_recv().is_some());
}

#[test]
fn publish_rejects_bad_channels_and_oversized_messages() {
    let lcm = memq();
    let err = lcm.publish_raw("A\0B", b"x").unwrap_err();
    assert!(matches!(err, LcmError::BadChannel { .. }), "{err}");
    assert!(matches!(
        lcm.publish_raw("", b"x"),
        Err(LcmError::BadChannel { .. })
    ));
    assert!(lcm.publish_raw(&"C".repeat(64), b"x").is_err());

    let sub = lcm.subscribe_raw("BIG", 4).unwrap();
    lcm.set_max_message_size(1000).unwrap();
    assert_eq!(lcm.max_message_size(), 1000);
    lcm.publish_raw("BIG", &[0; 1000]).unwrap();
    let err = lcm.publish_raw("BIG", &[0; 1001]).unwrap_err();
    assert!(
        matches!(
            err,
            LcmError::MessageTooLarge {
                size: 1001,
                max: 1000,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("BIG"), "{err}");
    let big = Ping {
        seq: 1,
        note: "n".repeat(2000),
    };
    assert!(matches!(
        lcm.publish("BIG", &big),
        Err(LcmError::MessageTooLarge { .. })
    ));
    assert!(lcm.set_max_message_size(usize::MAX).is_err());
    drain(&lcm);
    assert_eq!(sub.len(), 1, "only the message within the limit is sent");
}

#[test]
fn encode_errors_are_reported() {
    let lcm = memq();
    let bad = Ping {
        seq: 1,
        note: "nul\0inside".into(),
    };
    let err = lcm.publish("PING", &bad).unwrap_err();
    assert!(matches!(err, LcmError::Encode { .. }), "{err}");
    assert!(err.to_string().contains("test.ping_t"), "{err}");
}

#[test]
fn bad_urls_and_patterns_are_errors() {
    let err = Lcm::new("nosuchprovider://x").unwrap_err();
    assert!(err.to_string().contains("nosuchprovider://x"), "{err}");
    assert!(matches!(
        Lcm::new("memq://\0"),
        Err(LcmError::UrlHasNul { .. })
    ));
    let lcm = memq();
    assert!(matches!(
        lcm.subscribe_raw("X", 0),
        Err(LcmError::ZeroCapacity { .. })
    ));
    let err = lcm.subscribe_raw("(unclosed", 1).unwrap_err();
    assert!(matches!(err, LcmError::Subscribe { .. }), "{err}");
    assert!(lcm.subscribe_raw("A\0", 1).is_err());
}

#[test]
fn large_message_roundtrip() {
    let lcm = memq();
    let sub = lcm.subscribe_raw("IMAGE", 2).unwrap();
    let image: Vec<u8> = (0..640 * 480 * 3).map(|i| (i % 251) as u8).collect();
    lcm.publish_raw("IMAGE", &image).unwrap();
    let got = sub
        .recv_timeout(&lcm, Duration::from_secs(5))
        .unwrap()
        .unwrap();
    assert_eq!(got.message, image);
}

#[test]
fn handle_timeout_keeps_its_deadline_while_another_thread_handles() {
    let lcm = Arc::new(memq());
    let sub = lcm.subscribe_raw("WAKE", 4).unwrap();
    let blocked = {
        let lcm = Arc::clone(&lcm);
        thread::spawn(move || lcm.handle())
    };
    thread::sleep(Duration::from_millis(20));
    let t0 = Instant::now();
    assert!(!lcm.handle_timeout(SHORT).unwrap());
    let waited = t0.elapsed();
    assert!(waited < Duration::from_secs(2), "{waited:?}");
    // The other thread's handle() dispatches this one; recv_timeout sees it
    // even though it cannot handle itself meanwhile.
    lcm.publish_raw("WAKE", b"up").unwrap();
    let got = sub.recv_timeout(&lcm, Duration::from_secs(5)).unwrap();
    assert_eq!(got.unwrap().message, b"up");
    blocked.join().unwrap().unwrap();
}

#[test]
fn callback_subscription_lends_bytes_and_may_publish() {
    let lcm = Arc::new(memq());
    let relay_lcm = Arc::clone(&lcm);
    // A relay: republish every PING as PONG from inside the callback.
    let relay = lcm
        .subscribe_with("PING", move |channel, utime, data| {
            assert_eq!(channel, "PING");
            assert!(utime > 0);
            relay_lcm
                .publish_raw("PONG", data)
                .expect("publish from a callback");
        })
        .unwrap();
    let pong = lcm.subscribe_raw("PONG", 8).unwrap();
    let payload: Vec<u8> = (0..100_000u32).map(|i| (i % 251) as u8).collect();
    lcm.publish_raw("PING", &payload).unwrap();
    let got = pong
        .recv_timeout(&lcm, Duration::from_secs(2))
        .unwrap()
        .expect("relayed");
    assert_eq!(got.message, payload);
    assert_eq!(relay.panicked(), 0);
}

#[test]
fn handling_from_a_callback_is_refused_not_a_deadlock() {
    let lcm = Arc::new(memq());
    let inner = Arc::clone(&lcm);
    let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
    let record = Arc::clone(&seen);
    let _sub = lcm
        .subscribe_with("X", move |_, _, _| {
            let e = inner.handle_timeout(Duration::from_millis(10)).unwrap_err();
            record.lock().unwrap().push(e.to_string());
        })
        .unwrap();
    lcm.publish_raw("X", b"hi").unwrap();
    assert_eq!(drain(&lcm), 1);
    {
        let seen = seen.lock().unwrap();
        assert_eq!(seen.len(), 1);
        assert!(
            seen[0].contains("from inside a subscription callback"),
            "{seen:?}"
        );
    }
    // The refusal left the instance usable.
    lcm.publish_raw("X", b"again").unwrap();
    assert_eq!(drain(&lcm), 1);
    assert_eq!(seen.lock().unwrap().len(), 2);
}

#[test]
fn a_panicking_callback_is_counted_and_the_bus_goes_on() {
    let lcm = memq();
    let sub = lcm
        .subscribe_with("P", |_, _, data| {
            if data == b"bad" {
                panic!("callback bug");
            }
        })
        .unwrap();
    let other = lcm.subscribe_raw("P", 4).unwrap();
    for m in [&b"ok"[..], b"bad", b"ok"] {
        lcm.publish_raw("P", m).unwrap();
    }
    drain(&lcm);
    assert_eq!(sub.panicked(), 1);
    assert_eq!(other.len(), 3, "other subscribers still get every message");
}

#[test]
fn dropping_a_callback_subscription_stops_its_calls() {
    let lcm = memq();
    let count = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let c = Arc::clone(&count);
    let sub = lcm
        .subscribe_with("D", move |_, _, _| {
            c.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        })
        .unwrap();
    lcm.publish_raw("D", b"1").unwrap();
    drain(&lcm);
    drop(sub);
    lcm.publish_raw("D", b"2").unwrap();
    drain(&lcm);
    assert_eq!(count.load(std::sync::atomic::Ordering::SeqCst), 1);
}
