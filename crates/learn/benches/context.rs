//! The context stage on one 320x240 image's 24 x 32 patch map (radius 6,
//! the default), against Eq. 2 on the same image's 459-dimensional features
//! as the baseline it is added to. Run with `cargo bench -p learn`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use learn::{fit_context, ContextImage, ContextParams, Features, LogisticConfig, Standardizer};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const ROWS: usize = 24;
const COLS: usize = 32;
const DIMS: usize = 459;

fn bench(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let images: Vec<ContextImage> = (0..40)
        .map(|_| {
            let labels: Vec<bool> = (0..ROWS * COLS).map(|_| rng.gen_bool(0.05)).collect();
            let probability = labels
                .iter()
                .map(|&l| {
                    if l {
                        rng.gen_range(0.3..1.0)
                    } else {
                        rng.gen_range(0.0..0.7)
                    }
                })
                .collect();
            ContextImage {
                probability,
                labels,
                rows: ROWS,
                cols: COLS,
            }
        })
        .collect();
    let context = fit_context(&images, &ContextParams::default(), 0, 1).expect("context fit");

    // Eq. 2 on random features: a fitted model's cost does not depend on
    // its weights.
    let x: Vec<f64> = (0..ROWS * COLS * DIMS)
        .map(|_| rng.gen_range(0.0..1.0))
        .collect();
    let labels: Vec<bool> = (0..ROWS * COLS).map(|i| i % 7 == 0).collect();
    let f = Features::new(&x, ROWS * COLS, DIMS).expect("features");
    let std = Standardizer::fit(f, None).expect("standardiser");
    let rows: Vec<usize> = (0..ROWS * COLS).collect();
    let eq2 = learn::fit_logistic(
        f,
        &labels,
        &rows,
        &std,
        &LogisticConfig {
            l2: 10.0,
            ..Default::default()
        },
        1,
    )
    .expect("logistic fit");

    let mut group = c.benchmark_group("per image, 24x32 patches");
    group.bench_function("Eq. 2 (baseline)", |b| {
        b.iter(|| black_box(eq2.predict_proba(&std, black_box(f)).expect("Eq. 2")))
    });
    let p = images[0].probability.clone();
    group.bench_function("context stage, radius 6", |b| {
        b.iter(|| black_box(context.predict(black_box(&p), ROWS, COLS).expect("context")))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
