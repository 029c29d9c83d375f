//! The two schemas the interop tests cover: `stair` (the wire contract in
//! `lcmtypes/stair`) and `stair_test` (test-only types in
//! `tests/lcmtypes/stair_test`, which refer to `stair`).

use lcm_codec::TypeInfo;
use lcm_gen::{Schema, StructDef};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// `lcmtypes/stair`.
pub fn stair_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../lcmtypes/stair")
}

/// `tests/lcmtypes/stair_test`.
pub fn stair_test_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("lcmtypes/stair_test")
}

struct Loaded {
    schema: Schema,
    files: Vec<PathBuf>,
}

fn loaded() -> &'static Loaded {
    static LOADED: OnceLock<Loaded> = OnceLock::new();
    LOADED.get_or_init(|| {
        let (stair, test) = (stair_dir(), stair_test_dir());
        let (schema, files) = lcm_gen::load_schema(&[&stair, &test])
            .unwrap_or_else(|e| panic!("loading {} and {}: {e}", stair.display(), test.display()));
        Loaded { schema, files }
    })
}

/// Both schemas as one (the generator sees them together, as lcm-gen does).
pub fn schema() -> &'static Schema {
    &loaded().schema
}

/// Every `.lcm` file of both schemas.
pub fn lcm_files() -> &'static [PathBuf] {
    &loaded().files
}

/// The structs of one package, ordered by name.
pub fn package(name: &str) -> Vec<&'static StructDef> {
    schema().structs().filter(|d| d.package == name).collect()
}

/// The type-erased codec for `name`: `stair` types from the `lcmtypes` crate
/// (what the stack uses), `stair_test` types from this crate's generated module.
pub fn type_info(name: &str) -> Option<&'static TypeInfo> {
    let types: &'static [TypeInfo] = if name.starts_with("stair.") {
        lcmtypes::ALL_TYPES
    } else {
        crate::generated::ALL_TYPES
    };
    types.iter().find(|t| t.name == name)
}

/// How many `.lcm` files define the wire contract in `lcmtypes/stair/`
/// (one struct per file), so that tests notice a file the schema missed.
pub fn stair_file_count() -> usize {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../lcmtypes/stair");
    std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()))
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "lcm"))
        .count()
}
