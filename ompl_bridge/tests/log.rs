//! OMPL's console reaches `tracing` (target "ompl"), filtered by
//! `set_ompl_log_level`. Its own binary: the level is process-wide.

use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use ompl_bridge::{set_ompl_log_level, JointLimits, OmplLogLevel, Prm, PrmOptions};

#[derive(Clone, Default)]
struct Buffer(Arc<Mutex<Vec<u8>>>);

impl Write for Buffer {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn plan_and_capture(level: OmplLogLevel) -> String {
    let buffer = Buffer::default();
    let writer = buffer.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_max_level(tracing::Level::TRACE)
        .with_writer(move || writer.clone())
        .with_ansi(false)
        .finish();
    tracing::subscriber::with_default(subscriber, || {
        set_ompl_log_level(level);
        let bounds = [JointLimits {
            lower: 0.0,
            upper: 1.0,
        }; 2];
        let opts = PrmOptions {
            lazy: true,
            ..PrmOptions::default()
        };
        let mut prm = Prm::new(&bounds, |_| true, &opts).unwrap();
        prm.solve(&[0.1, 0.1], &[0.9, 0.9], Duration::from_secs(1))
            .unwrap();
    });
    let text = String::from_utf8(buffer.0.lock().unwrap().clone()).unwrap();
    text
}

#[test]
fn ompl_messages_are_routed_to_tracing_and_filtered() {
    // LazyPRM informs about every query; "inform" arrives as debug.
    let info = plan_and_capture(OmplLogLevel::Info);
    assert!(info.contains("ompl") && info.contains("LazyPRM"), "{info}");
    assert!(info.contains("DEBUG"), "{info}");
    let off = plan_and_capture(OmplLogLevel::Off);
    assert!(!off.contains("LazyPRM"), "{off}");
}
