//! All-patch feature extraction, single thread: 320x240 (target <= 15 ms
//! median) and 640x480 (target <= 60 ms), 10x10 patches; plus 320x240 with
//! a depth image for reference. Run with `cargo bench -p vision`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vision::{DepthRef, FeatureConfig, FeatureExtractor, ImageRef};

/// A smooth scene (gradients and a disc) plus pixel noise, so no filter
/// output is trivially zero.
fn scene(w: u32, h: u32, seed: u64) -> (Vec<u8>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut rgb = Vec::with_capacity((w * h * 3) as usize);
    let mut depth = Vec::with_capacity((w * h) as usize);
    let (cx, cy, rad) = (w as f32 * 0.5, h as f32 * 0.55, h as f32 * 0.3);
    for y in 0..h {
        for x in 0..w {
            let inside = ((x as f32 - cx).powi(2) + (y as f32 - cy).powi(2)).sqrt() < rad;
            let base = if inside {
                180.0
            } else {
                60.0 + 80.0 * x as f32 / w as f32
            };
            for c in 0..3 {
                let v = base + 20.0 * c as f32 + rng.gen_range(-12.0..12.0);
                rgb.push(v.clamp(0.0, 255.0) as u8);
            }
            let z = if inside { 0.8 } else { 1.2 } + rng.gen_range(-0.01..0.01);
            depth.push(if rng.gen_bool(0.3) { f32::NAN } else { z });
        }
    }
    (rgb, depth)
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("features");
    for (w, h) in [(320u32, 240u32), (640, 480)] {
        let (rgb, _) = scene(w, h, 1);
        let mut ex = FeatureExtractor::new(FeatureConfig::default()).expect("config");
        group.bench_function(format!("{w}x{h}"), |b| {
            b.iter(|| {
                black_box(
                    ex.extract(ImageRef::rgb8(w, h, black_box(&rgb)))
                        .expect("features"),
                )
            })
        });
    }
    let (w, h) = (320, 240);
    let (rgb, depth) = scene(w, h, 2);
    let mut ex = FeatureExtractor::new(FeatureConfig::default()).expect("config");
    group.bench_function(format!("{w}x{h}+depth"), |b| {
        b.iter(|| {
            black_box(
                ex.extract_with_depth(ImageRef::rgb8(w, h, &rgb), DepthRef::new(w, h, &depth))
                    .expect("features"),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
