//! Renders one labelled sample and writes RGB (with labels), depth and id
//! visualisations side by side.
//!
//! `cargo run --release -p objects --example sample -- SEED [CLASS] [WIDTHxHEIGHT] [OUT.png]`

use objects::scene::{labelled_scene, Sample, SceneOptions};
use objects::sheet::draw_labels;
use objects::ObjectClass;
use render::RenderOptions;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(0);
    let classes: Vec<ObjectClass> = match args.next() {
        Some(c) if c != "training" => vec![c.parse()?],
        _ => ObjectClass::TRAINING.to_vec(),
    };
    let (w, h) = match args.next() {
        Some(s) => {
            let (w, h) = s.split_once('x').ok_or("size must be WIDTHxHEIGHT")?;
            (w.parse()?, h.parse()?)
        }
        None => (640, 480),
    };
    let out = args
        .next()
        .unwrap_or_else(|| format!("/tmp/sample_{seed}.png"));
    let opts = SceneOptions {
        width: w,
        height: h,
        ..Default::default()
    };
    let scene = labelled_scene(seed, &classes, &opts)?;
    let rendered = scene.render(&RenderOptions::default())?;
    println!(
        "{}: {:?}, {} rays",
        scene.model.name,
        rendered.stats.elapsed,
        rendered.stats.total_rays()
    );
    let labels = scene.image_labels()?;
    for l in &labels {
        println!(
            "  label {}: {:?} at {:.1} θ={:.0}°",
            l.index,
            l.visibility,
            l.centre,
            l.angle.to_degrees()
        );
    }
    let sample = Sample {
        scene,
        rendered,
        labels,
    };
    let mut rgb = sample.rendered.rgb.clone();
    draw_labels(&mut rgb, &sample);
    let depth = image::DynamicImage::ImageLuma8(sample.rendered.depth.visualise()).to_rgb8();
    let ids = sample.rendered.ids.visualise();
    let mut sheet = image::RgbImage::new(w * 3, h);
    image::imageops::replace(&mut sheet, &rgb, 0, 0);
    image::imageops::replace(&mut sheet, &depth, w as i64, 0);
    image::imageops::replace(&mut sheet, &ids, 2 * w as i64, 0);
    sheet.save(&out)?;
    println!("{out}");
    Ok(())
}
