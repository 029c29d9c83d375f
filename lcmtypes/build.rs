//! Generates the Rust message types from the `.lcm` files, the one source of
//! truth for the wire. Output goes to OUT_DIR and is never committed.

use std::path::PathBuf;

fn main() {
    let manifest =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let types = manifest.join("stair");
    let out =
        PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("lcmtypes.rs");
    println!("cargo:rerun-if-changed={}", types.display());
    match lcm_gen::generate_rust_from_dirs(&[&types], &out) {
        Ok(files) => {
            // The sources themselves, so that tools (stair spy) can run lcm-gen on
            // exactly the definitions this binary was built from.
            let mut sources = String::from("pub static LCM_SOURCES: &[(&str, &str)] = &[\n");
            for f in &files {
                println!("cargo:rerun-if-changed={}", f.display());
                let rel = f.strip_prefix(&manifest).unwrap_or(f);
                sources.push_str(&format!(
                    "    ({:?}, include_str!({:?})),\n",
                    rel.display().to_string(),
                    f.display().to_string()
                ));
            }
            sources.push_str("];\n");
            let path = out.with_file_name("lcm_sources.rs");
            std::fs::write(&path, sources)
                .unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
        }
        Err(e) => panic!("generating Rust from {}: {e}", types.display()),
    }
}
