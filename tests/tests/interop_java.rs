//! Rust's generated types against the Java classes of Debian's `lcm-gen -j`
//! (run with `/usr/share/java/lcm.jar`), for every struct of `stair` and
//! `stair_test`: fingerprints, decoded values and encodings must agree
//! exactly (see `stair_tests::interop`). The dumper runs in batch mode, one
//! JVM per test.
//!
//! Needs `lcm-gen`, a JDK and liblcm-java; fails (never skips) without them.

use lcm_gen::{Dim, Primitive, StructDef, TypeRef};
use stair_tests::interop::{self, Case, Foreign};
use stair_tests::{java_dumper, schemas, tools};
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

/// lcm-gen 1.3.1's Java does not compile when an array is sized by an
/// `int64_t` member (it passes the `long` to `System.arraycopy`,
/// `DataOutput.write` and `readFully`), so such types are left out here.
fn java_can_compile(def: &StructDef) -> bool {
    !def.members.iter().any(|m| {
        m.dims.iter().any(|d| match d {
            Dim::Var { length_field } => def
                .members
                .iter()
                .any(|l| &l.name == length_field && l.ty == TypeRef::Primitive(Primitive::Int64)),
            Dim::Const { .. } => false,
        })
    })
}

fn java_types() -> Vec<&'static StructDef> {
    schemas::schema()
        .structs()
        .filter(|d| java_can_compile(d))
        .collect()
}

#[test]
fn only_the_int64_length_type_is_left_out() {
    let left_out: Vec<String> = schemas::schema()
        .structs()
        .filter(|d| !java_can_compile(d))
        .map(|d| d.full_name())
        .collect();
    assert_eq!(left_out, ["stair_test.long_lengths_t"]);
}

struct Dumper {
    dir: PathBuf,
    classpath: String,
}

/// Generate the Java types and the dumper and compile them, once per test process.
fn dumper() -> &'static Dumper {
    static DUMPER: OnceLock<Result<Dumper, String>> = OnceLock::new();
    match DUMPER.get_or_init(build) {
        Ok(d) => d,
        Err(e) => panic!("building the Java dumper: {e}"),
    }
}

fn build() -> Result<Dumper, String> {
    tools::require("javac", &["-version"])?;
    tools::require("java", &["-version"])?;
    let jar = tools::lcm_jar()?;
    let dir = tools::fresh_dir(Path::new(env!("CARGO_TARGET_TMPDIR")), "interop-java")?;
    let gen = dir.join("gen");
    let classes = dir.join("classes");
    for d in [&gen, &classes] {
        std::fs::create_dir(d).map_err(|e| format!("creating {}: {e}", d.display()))?;
    }
    let types = java_types();
    let files: Vec<PathBuf> = schemas::lcm_files()
        .iter()
        .filter(|f| {
            let stem = f.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
            types.iter().any(|d| d.name == stem)
        })
        .cloned()
        .collect();
    assert_eq!(
        files.len(),
        types.len(),
        "one .lcm file per type, named after it"
    );
    let g = gen.to_str().ok_or("temporary path is not UTF-8")?;
    tools::lcm_gen(&["-j", "--jpath", g], &files)?;

    let source = gen.join(format!("{}.java", java_dumper::CLASS));
    std::fs::write(&source, java_dumper::emit(&types))
        .map_err(|e| format!("writing {}: {e}", source.display()))?;
    let mut javac = Command::new("javac");
    javac
        .args(["-nowarn", "-encoding", "UTF-8", "-d"])
        .arg(&classes)
        .arg("-cp")
        .arg(&jar)
        .args(tools::files_with_suffix(&gen, ".java")?);
    tools::run(&mut javac)
        .map_err(|e| format!("compiling the Java dumper (kept in {}): {e}", dir.display()))?;
    let classpath = format!("{}:{}", classes.display(), jar.display());
    Ok(Dumper { dir, classpath })
}

fn java(d: &Dumper) -> Command {
    let mut cmd = Command::new("java");
    // Quick startup matters more than peak speed for a few hundred small messages.
    cmd.args([
        "-XX:+UseSerialGC",
        "-XX:TieredStopAtLevel=1",
        "-Xshare:auto",
        "-cp",
    ])
    .arg(&d.classpath)
    .arg(java_dumper::CLASS);
    cmd
}

/// Run one batch of cases through one JVM.
fn run_batch(cases: &[Case]) -> Vec<Result<Foreign, String>> {
    static BATCH: AtomicUsize = AtomicUsize::new(0);
    let d = dumper();
    let work = d
        .dir
        .join(format!("batch{}", BATCH.fetch_add(1, Ordering::Relaxed)));
    std::fs::create_dir(&work).expect("a batch directory");
    let path = |case: &Case, ext: &str| -> PathBuf { work.join(format!("{}.{ext}", case.id())) };
    let mut jobs = String::new();
    for case in cases {
        std::fs::write(path(case, "in"), &case.bytes).expect("writing a case");
        let _ = writeln!(
            jobs,
            "{}\t{}\t{}",
            case.type_name,
            path(case, "in").display(),
            path(case, "out").display()
        );
    }
    let (jobs_file, results_file) = (work.join("jobs.txt"), work.join("results.txt"));
    std::fs::write(&jobs_file, jobs).expect("writing the jobs file");
    if let Err(e) = tools::run(java(d).arg(&jobs_file).arg(&results_file)) {
        return cases
            .iter()
            .map(|_| Err(format!("the Java dumper failed: {e}")))
            .collect();
    }
    let results = std::fs::read_to_string(&results_file).unwrap_or_default();
    let lines: Vec<&str> = results.lines().collect();
    cases
        .iter()
        .enumerate()
        .map(|(i, case)| {
            let line = lines.get(i).ok_or("the Java dumper wrote no result line")?;
            let encoded = read(&path(case, "out")).unwrap_or_default();
            Foreign::parse(line, encoded)
        })
        .collect()
}

fn read(p: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(p).map_err(|e| format!("reading {}: {e}", p.display()))
}

fn check_package(package: &str) {
    let types: Vec<&StructDef> = java_types()
        .into_iter()
        .filter(|d| d.package == package)
        .collect();
    assert!(!types.is_empty(), "no types in package {package}");
    interop::check_all("Java", &types, run_batch);
}

#[test]
fn java_agrees_with_rust_on_every_stair_type() {
    assert_eq!(
        schemas::package("stair").len(),
        schemas::stair_file_count(),
        "one stair struct per lcmtypes/stair/*.lcm file"
    );
    assert!(schemas::package("stair")
        .iter()
        .all(|d| java_can_compile(d)));
    check_package("stair");
}

#[test]
fn java_agrees_with_rust_on_every_stair_test_type() {
    check_package("stair_test");
}

#[test]
fn java_constants_match_the_lcm_files() {
    let d = dumper();
    let out = tools::run(java(d).arg("--constants")).unwrap_or_else(|e| panic!("{e}"));
    let printed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "StairDumper --constants printed invalid JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    });
    interop::check_constants("Java", &java_types(), &printed).unwrap_or_else(|e| panic!("{e}"));
}
