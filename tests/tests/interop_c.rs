//! Rust's generated types against the C code of Debian's `lcm-gen -c`, for
//! every struct of `stair` and `stair_test`: fingerprints, decoded values and
//! encodings must agree exactly (see `stair_tests::interop`).
//!
//! Needs `lcm-gen`, gcc and liblcm's headers; fails (never skips) without them.

use stair_tests::interop::{self, Case, Foreign};
use stair_tests::{c_dumper, schemas, tools};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

struct Dumper {
    dir: PathBuf,
    exe: PathBuf,
}

/// Generate the C types and the dumper and compile them, once per test process.
fn dumper() -> &'static Dumper {
    static DUMPER: OnceLock<Result<Dumper, String>> = OnceLock::new();
    match DUMPER.get_or_init(build) {
        Ok(d) => d,
        Err(e) => panic!("building the C dumper: {e}"),
    }
}

fn build() -> Result<Dumper, String> {
    tools::require("gcc", &["--version"])?;
    let flags = tools::lcm_c_flags()?;
    let dir = tools::fresh_dir(Path::new(env!("CARGO_TARGET_TMPDIR")), "interop-c")?;
    let gen = dir.join("gen");
    std::fs::create_dir(&gen).map_err(|e| format!("creating {}: {e}", gen.display()))?;
    let g = gen.to_str().ok_or("temporary path is not UTF-8")?;
    tools::lcm_gen(
        &["-c", "--c-cpath", g, "--c-hpath", g],
        schemas::lcm_files(),
    )?;

    let source = dir.join("dumper.c");
    std::fs::write(&source, c_dumper::emit(schemas::schema()))
        .map_err(|e| format!("writing {}: {e}", source.display()))?;
    let exe = dir.join("dumper");
    let mut gcc = Command::new("gcc");
    gcc.args(["-std=gnu99", "-O1", "-g", "-o"])
        .arg(&exe)
        .arg("-I")
        .arg(&gen)
        .arg(&source)
        .args(tools::files_with_suffix(&gen, ".c")?)
        .args(&flags)
        .arg("-lm");
    tools::run(&mut gcc)
        .map_err(|e| format!("compiling the C dumper (kept in {}): {e}", dir.display()))?;
    Ok(Dumper { dir, exe })
}

/// Run the dumper on one case.
fn run_case(work: &Path, case: &Case) -> Result<Foreign, String> {
    let d = dumper();
    let input = work.join(format!("{}.in", case.id()));
    let output = work.join(format!("{}.out", case.id()));
    std::fs::write(&input, &case.bytes).map_err(|e| format!("writing {}: {e}", input.display()))?;
    let out = tools::run(
        Command::new(&d.exe)
            .arg(&case.type_name)
            .arg(&input)
            .arg(&output),
    )?;
    let encoded =
        std::fs::read(&output).map_err(|e| format!("reading {}: {e}", output.display()))?;
    Foreign::parse(String::from_utf8_lossy(&out.stdout).trim(), encoded)
}

fn check_package(package: &str) {
    let types = schemas::package(package);
    assert!(!types.is_empty(), "no types in package {package}");
    let work = tempfile::Builder::new()
        .prefix("stair-interop-c-cases-")
        .tempdir_in(&dumper().dir)
        .expect("a temporary directory");
    interop::check_all("C", &types, |cases| {
        cases.iter().map(|c| run_case(work.path(), c)).collect()
    });
}

#[test]
fn c_agrees_with_rust_on_every_stair_type() {
    assert_eq!(
        schemas::package("stair").len(),
        schemas::stair_file_count(),
        "one stair struct per lcmtypes/stair/*.lcm file"
    );
    check_package("stair");
}

#[test]
fn c_agrees_with_rust_on_every_stair_test_type() {
    check_package("stair_test");
}

#[test]
fn c_constants_match_the_lcm_files_and_rust() {
    let d = dumper();
    let out = tools::run(Command::new(&d.exe).arg("--constants")).unwrap_or_else(|e| panic!("{e}"));
    let printed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "dumper --constants printed invalid JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    });
    let types: Vec<_> = schemas::schema().structs().collect();
    interop::check_constants("C", &types, &printed).unwrap_or_else(|e| panic!("{e}"));
    interop::check_constants("Rust", &types, &interop::rust_constants(&types))
        .unwrap_or_else(|e| panic!("{e}"));
}
