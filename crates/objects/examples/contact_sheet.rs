//! Renders 16 random labelled training samples into a contact sheet.
//!
//! `cargo run --release -p objects --example contact_sheet -- [OUT.png] [FIRST_SEED] [CLASSES]`
//!
//! CLASSES is a comma-separated list (default: the five training classes),
//! or `all` / `novel`.

use objects::scene::{render_sample, SceneOptions};
use objects::sheet::contact_sheet;
use objects::ObjectClass;
use render::RenderOptions;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = args
        .next()
        .unwrap_or_else(|| "/tmp/contact_sheet.png".into());
    let first: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(0);
    let classes: Vec<ObjectClass> = match args.next().as_deref() {
        None => ObjectClass::TRAINING.to_vec(),
        Some("all") => ObjectClass::ALL.to_vec(),
        Some("novel") => ObjectClass::novel().collect(),
        Some(list) => list.split(',').map(str::parse).collect::<Result<_, _>>()?,
    };
    let start = std::time::Instant::now();
    let samples = (first..first + 16)
        .map(|seed| {
            render_sample(
                seed,
                &classes,
                &SceneOptions::default(),
                &RenderOptions::default(),
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let elapsed = start.elapsed();
    for (s, seed) in samples.iter().zip(first..) {
        let vis = s
            .labels
            .iter()
            .filter(|l| l.visibility == objects::scene::Visibility::Visible)
            .count();
        println!(
            "seed {seed}: {} ({} of {} labels visible)",
            s.scene.model.name,
            vis,
            s.labels.len()
        );
    }
    contact_sheet(&samples, 4).save(&out)?;
    println!("{out}: 16 samples in {elapsed:.2?}");
    Ok(())
}
