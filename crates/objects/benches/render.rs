//! Rendering throughput of labelled training scenes at 320x240 with the
//! default options (shadows with 2x2 area-light samples, reflections,
//! refraction): rays/s on one typical scene, images/s over a mix of ten.
//!
//! `cargo bench -p objects --bench render`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use objects::scene::{labelled_scene, SceneOptions};
use objects::ObjectClass;
use render::RenderOptions;

fn bench(c: &mut Criterion) {
    let opts = SceneOptions::default();
    let ropts = RenderOptions::default();
    let scenes: Vec<_> = (0..10)
        .map(|seed| labelled_scene(seed, &ObjectClass::TRAINING, &opts).expect("scene"))
        .collect();

    // A mug on a wood table with clutter: a typical training image.
    let typical = &scenes[4];
    let rays = typical.render(&ropts).expect("render").stats.total_rays();
    let mut g = c.benchmark_group("typical scene 320x240");
    g.sample_size(20);
    g.throughput(Throughput::Elements(rays));
    g.bench_function(format!("{} ({rays} rays)", typical.model.name), |b| {
        b.iter(|| typical.render(&ropts).expect("render"))
    });
    g.finish();

    let mut g = c.benchmark_group("training mix 320x240");
    g.sample_size(10);
    g.throughput(Throughput::Elements(scenes.len() as u64));
    g.bench_function("10 images, scene building and labels included", |b| {
        b.iter(|| {
            for seed in 0..10 {
                let s = labelled_scene(seed, &ObjectClass::TRAINING, &opts).expect("scene");
                let r = s.render(&ropts).expect("render");
                std::hint::black_box((r, s.image_labels().expect("labels")));
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
