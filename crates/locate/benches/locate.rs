//! Sec. 3.5's numbers: the paper's 110 s naive vs 1.2 s counting. Ours on the
//! default grid (1 cm cells over 1 m x 1 m x 0.6 m), 320x240 views with 50
//! candidates above P = 0.1 each (one at the true point, 49 clutter rays).
//! Run: cargo bench -p locate --bench locate

use camera::{Intrinsics, PinholeCamera};
use criterion::{criterion_group, criterion_main, Criterion};
use locate::{reference, Candidate, Locator, LocatorConfig, View};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

fn views(n: usize) -> Vec<View> {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let truth = Point3::new(0.5, 0.05, 0.12);
    (0..n)
        .map(|i| {
            let az = -0.9 + 1.8 * i as f64 / (n.max(2) - 1) as f64;
            let eye = Point3::new(-0.25 + 0.1 * az.cos(), 0.6 * az.sin(), 0.85);
            let cam = PinholeCamera::look_at(
                Intrinsics::from_fov(320, 240, 60f64.to_radians()),
                eye,
                truth,
                Vector3::z(),
            )
            .unwrap();
            let px = cam.project(&truth).unwrap();
            let mut candidates = vec![Candidate {
                u: px.x,
                v: px.y,
                probability: 0.9,
                wrist_angle: 0.0,
                depth: None,
            }];
            candidates.extend((0..49).map(|_| Candidate {
                u: rng.gen_range(0.0..320.0),
                v: rng.gen_range(0.0..240.0),
                probability: rng.gen_range(0.1..0.7),
                wrist_angle: 0.0,
                depth: None,
            }));
            View {
                name: format!("view{i}"),
                camera: cam,
                candidates,
                background: 0.02,
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let cfg = LocatorConfig::default();
    let mut group = c.benchmark_group("locate");
    group.measurement_time(Duration::from_secs(5));
    for n in [2, 4] {
        let v = views(n);
        let mut locator = Locator::new(cfg.clone()).unwrap();
        group.bench_function(format!("counting/{n} views"), |b| {
            b.iter(|| locator.locate(&v, None).unwrap())
        });
    }
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    let v = views(2);
    group.bench_function("reference/2 views", |b| {
        b.iter(|| reference::locate(&cfg, &v, None).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
