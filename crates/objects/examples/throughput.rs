//! Renders N labelled training samples (seeds 0..N, the five training
//! classes, 320x240, default options) and reports images/s and rays/s:
//! the target is 2500 images in 5 minutes (8.3 images/s).
//!
//! `cargo run --release -p objects --example throughput -- [N] [CLASSES]`

use std::time::Instant;

use objects::scene::{labelled_scene, SceneOptions};
use objects::ObjectClass;
use render::RenderOptions;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(200);
    let classes: Vec<ObjectClass> = match args.next() {
        Some(list) => list.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => ObjectClass::TRAINING.to_vec(),
    };
    let opts = SceneOptions::default();
    let start = Instant::now();
    let (mut rays, mut primary, mut shadow, mut secondary) = (0u64, 0u64, 0u64, 0u64);
    let mut render_time = 0.0;
    let mut per_class: std::collections::BTreeMap<String, (u32, f64)> = Default::default();
    for seed in 0..n {
        let scene = labelled_scene(seed, &classes, &opts)?;
        let r = scene.render(&RenderOptions::default())?;
        let _labels = scene.image_labels()?;
        rays += r.stats.total_rays();
        primary += r.stats.primary_rays;
        shadow += r.stats.shadow_rays;
        secondary += r.stats.secondary_rays;
        let t = r.stats.elapsed.as_secs_f64();
        render_time += t;
        let e = per_class.entry(scene.model.name.clone()).or_default();
        e.0 += 1;
        e.1 += t;
    }
    let total = start.elapsed().as_secs_f64();
    println!(
        "{n} images 320x240 in {total:.2} s on {} threads: {:.1} images/s overall ({:.1} images/s rendering only)",
        rayon::current_num_threads(),
        n as f64 / total,
        n as f64 / render_time
    );
    println!(
        "{:.2} Mrays/s while rendering ({:.0} rays/image: {:.0} primary, {:.0} shadow, {:.0} secondary)",
        rays as f64 / render_time / 1e6,
        rays as f64 / n as f64,
        primary as f64 / n as f64,
        shadow as f64 / n as f64,
        secondary as f64 / n as f64
    );
    for (name, (count, t)) in per_class {
        println!(
            "  {name:>14}: {count:4} images, {:.1} ms/image",
            t / count as f64 * 1e3
        );
    }
    Ok(())
}
