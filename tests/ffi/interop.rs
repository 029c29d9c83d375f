//! The lab's C and C++ programs against the INSTALLED libstair: the test
//! installs the library this test run built (ffi/install.sh --from)
//! into a temporary prefix, compiles tests/ffi/detect_locate.c and .cpp with
//! the system compilers through `pkg-config stair` (and once through CMake's
//! `find_package(stair)`), runs them on a rendered two-view scene, and holds
//! their printed candidates and 3-D points to the Rust API's (within 1e-12;
//! in practice bit-identical). Once under valgrind: no leak, no invalid access.

mod scene;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

struct Built {
    root: PathBuf,
    scene: scene::Scene,
    scene_file: PathBuf,
    prefix: PathBuf,
    c_exe: PathBuf,
    cpp_exe: PathBuf,
}

fn run(cmd: &mut Command) -> Output {
    let line = format!("{cmd:?}");
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("starting {line}: {e} (tests/setup.sh installs the tools)"));
    assert!(
        out.status.success(),
        "{line} failed ({}):\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Where `cargo test` put this run's libstair.so / .a: beside the test
/// executable (target/PROFILE/deps; unlike `cargo build` it does not copy
/// them up to target/PROFILE).
fn artifact_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent().expect("target/PROFILE/deps").to_path_buf()
}

fn pkg_config(prefix: &Path) -> Vec<String> {
    let out = run(Command::new("pkg-config")
        .args(["--cflags", "--libs", "stair"])
        .env("PKG_CONFIG_PATH", prefix.join("lib/pkgconfig")));
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .map(str::to_string)
        .collect()
}

fn built() -> &'static Built {
    static BUILT: OnceLock<Built> = OnceLock::new();
    BUILT.get_or_init(|| {
        // Not a TempDir: one in a static is never dropped, so each run left
        // its 600 MB prefix in /tmp. Here the next run replaces it.
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("ffi-interop");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("creating the interop build directory");
        let ffi = Path::new(env!("CARGO_MANIFEST_DIR"));
        let root = ffi.parent().expect("workspace root").to_path_buf();
        let scene = scene::build();
        let scene_file = scene::write(&scene, &dir);
        let prefix = dir.join("prefix");
        // This run's own libstair (built by `cargo test` for this package).
        run(Command::new("bash")
            .arg(ffi.join("install.sh"))
            .args(["--prefix"])
            .arg(&prefix)
            .arg("--from")
            .arg(artifact_dir()));
        let flags = pkg_config(&prefix);
        let rpath = format!("-Wl,-rpath,{}", prefix.join("lib").display());
        let c_exe = dir.join("detect_locate_c");
        run(Command::new("cc")
            .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-g", "-O1"])
            .arg(root.join("tests/ffi/detect_locate.c"))
            .arg("-o")
            .arg(&c_exe)
            .args(&flags)
            .arg(&rpath));
        let cpp_exe = dir.join("detect_locate_cpp");
        run(Command::new("c++")
            .args(["-std=c++17", "-Wall", "-Wextra", "-Werror", "-g", "-O1"])
            .arg(root.join("tests/ffi/detect_locate.cpp"))
            .arg("-o")
            .arg(&cpp_exe)
            .args(&flags)
            .arg(&rpath));
        Built {
            root,
            scene,
            scene_file,
            prefix,
            c_exe,
            cpp_exe,
        }
    })
}

fn stdout_of(exe: &Path, b: &Built) -> scene::Printed {
    let out = run(Command::new(exe).arg(&b.scene_file));
    scene::parse(&String::from_utf8_lossy(&out.stdout))
}

fn check<'a>(p: &'a scene::Printed, name: &str) -> &'a str {
    p.checks
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, m)| m.as_str())
        .unwrap_or_else(|| panic!("no check {name} printed: {:?}", p.checks))
}

/// "STATUS MESSAGE": the status is `status` and the message has `needle`.
fn assert_check(p: &scene::Printed, name: &str, status: u32, needle: &str) {
    let line = check(p, name);
    let (code, message) = line.split_once(' ').unwrap_or((line, ""));
    assert_eq!(code, status.to_string(), "check {name}: {line}");
    assert!(
        message.contains(needle),
        "check {name}: {message:?} lacks {needle:?}"
    );
}

#[test]
fn c_program_matches_the_rust_api_and_reports_bad_arguments() {
    let b = built();
    let p = stdout_of(&b.c_exe, b);
    let (exact, total) = scene::assert_matches_rust(&p, &b.scene, "C");
    eprintln!(
        "C: {exact} of {total} numbers bit-identical (scene seed {})",
        b.scene.seed
    );
    assert!(
        p.checks.iter().all(|(n, _)| n != "out_not_reset"),
        "{:?}",
        p.checks
    );
    assert_check(&p, "null_image", 1, "image is NULL");
    assert_check(
        &p,
        "stride",
        2,
        "image.stride is 2 bytes, expected at least width * bytes per pixel",
    );
    assert_check(&p, "format", 2, "image.pixel_format is 42, expected one of");
    assert_check(&p, "short_buffer", 3, "image.len is");
    assert_check(&p, "null_data", 1, "image.data is NULL");
    assert_check(
        &p,
        "nan_pose",
        2,
        "camera.position[1] is NaN, expected a finite number",
    );
    assert_check(&p, "null_model", 1, "model is NULL");
    assert_check(&p, "bad_threshold", 2, "threshold is 1.5");
    assert_check(&p, "missing_model_file", 4, "/nonexistent/model.json");
    assert_check(
        &p,
        "null_candidates",
        1,
        "views[1].candidates is NULL but views[1].num_candidates is",
    );
    assert_check(
        &p,
        "nan_view_pose",
        2,
        "views[0].camera.orientation[0] is NaN",
    );
    assert_check(&p, "small_output", 3, "hypotheses has room for 0");
    assert_eq!(
        check(&p, "small_output_count"),
        b.scene.hypotheses.len().to_string(),
        "the required count is reported"
    );
    assert_check(&p, "one_view", 6, "triangulation needs two monocular views");
    assert_check(&p, "bad_cell", 2, "config");
}

#[test]
fn cpp_wrapper_program_matches_the_rust_api_and_throws_stair_errors() {
    let b = built();
    let p = stdout_of(&b.cpp_exe, b);
    let (exact, total) = scene::assert_matches_rust(&p, &b.scene, "C++");
    eprintln!("C++: {exact} of {total} numbers bit-identical");
    assert_check(&p, "stride", 2, "image.stride is 3 bytes");
    assert_check(&p, "nan_pose", 2, "camera.orientation[2] is NaN");
    assert_check(&p, "missing_model_file", 4, "/nonexistent/model.json");
    assert_check(&p, "one_view", 6, "triangulation needs two monocular views");
    assert_check(&p, "span_at", 2, "out_of_range");
}

#[test]
fn cmake_find_package_builds_shared_and_static_consumers() {
    let b = built();
    let src = tempfile::tempdir().expect("tempdir");
    let lists = format!(
        "cmake_minimum_required(VERSION 3.16)\n\
         project(stair_consumer C CXX)\n\
         find_package(stair 0.1 REQUIRED)\n\
         add_executable(detect_locate_cpp {cpp})\n\
         set_property(TARGET detect_locate_cpp PROPERTY CXX_STANDARD 17)\n\
         target_link_libraries(detect_locate_cpp PRIVATE stair::stair)\n\
         add_executable(detect_locate_static {c})\n\
         set_property(TARGET detect_locate_static PROPERTY C_STANDARD 99)\n\
         target_link_libraries(detect_locate_static PRIVATE stair::stair_static)\n",
        cpp = b.root.join("tests/ffi/detect_locate.cpp").display(),
        c = b.root.join("tests/ffi/detect_locate.c").display(),
    );
    std::fs::write(src.path().join("CMakeLists.txt"), lists).expect("CMakeLists.txt");
    let build = src.path().join("build");
    run(Command::new("cmake")
        .arg("-S")
        .arg(src.path())
        .arg("-B")
        .arg(&build)
        .arg(format!("-DCMAKE_PREFIX_PATH={}", b.prefix.display()))
        .arg("-DCMAKE_BUILD_TYPE=Debug"));
    run(Command::new("cmake").arg("--build").arg(&build));
    for exe in ["detect_locate_cpp", "detect_locate_static"] {
        let p = stdout_of(&build.join(exe), b);
        scene::assert_matches_rust(&p, &b.scene, exe);
    }
    let static_deps = run(Command::new("ldd").arg(build.join("detect_locate_static")));
    assert!(
        !String::from_utf8_lossy(&static_deps.stdout).contains("libstair"),
        "stair::stair_static links libstair.a"
    );
}

#[test]
fn c_and_cpp_programs_are_clean_under_valgrind() {
    let b = built();
    for exe in [&b.c_exe, &b.cpp_exe] {
        let out = Command::new("valgrind")
            .args([
                "--error-exitcode=97",
                "--leak-check=full",
                "--errors-for-leak-kinds=definite,indirect,possible",
                "--quiet",
            ])
            .arg(exe)
            .arg(&b.scene_file)
            .output()
            .expect("starting valgrind (tests/setup.sh installs it)");
        assert!(
            out.status.success(),
            "{} under valgrind: {}\n{}",
            exe.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        // Under valgrind the results must still be the Rust API's.
        let p = scene::parse(&String::from_utf8_lossy(&out.stdout));
        scene::assert_matches_rust(&p, &b.scene, "valgrind");
    }
}
