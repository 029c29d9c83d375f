//! Times the (cached) VHACD convex decomposition of one instance of every
//! class: the first run fills the cache, the second reads it.
//!
//! `cargo run --release -p objects --example decompose -- [CACHE_DIR]`

use std::time::Instant;

use objects::physics::{default_cache_dir, DecompositionParams};
use objects::ObjectClass;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .map(Into::into)
        .unwrap_or_else(default_cache_dir);
    let params = DecompositionParams::default();
    for &class in ObjectClass::ALL {
        let model = class.sample_seeded(0);
        let mp = model.mass_properties()?;
        let t = Instant::now();
        let (d, status) = model.convex_decomposition(&params, &dir)?;
        println!(
            "{:>16}: {:6.1} g, {:2} convex pieces, {:?} in {:.2?}",
            class.name(),
            mp.mass * 1e3,
            d.pieces.len(),
            status,
            t.elapsed()
        );
    }
    println!("cache: {}", dir.display());
    Ok(())
}
