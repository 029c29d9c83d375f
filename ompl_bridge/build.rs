//! Compiles the C++ shim (two translation units) against the system's OMPL,
//! KDL and Eigen headers and links the Debian shared libraries.

use std::path::{Path, PathBuf};

const CXX_FILES: [&str; 2] = ["src/kdl_bridge.cc", "src/ompl_bridge.cc"];
const HEADERS: [&str; 2] = ["include/kdl_bridge.h", "include/ompl_bridge.h"];

fn main() {
    let mut includes: Vec<PathBuf> = Vec::new();
    // Only include paths come from pkg-config: Debian's ompl.pc lists
    // "-L_link_dirs-NOTFOUND" and absolute boost paths, so linking is explicit below.
    for lib in ["orocos-kdl", "eigen3", "ompl"] {
        match pkg_config::Config::new()
            .cargo_metadata(false)
            .env_metadata(false)
            .probe(lib)
        {
            Ok(found) => {
                for p in found.include_paths {
                    // -I/usr/include would reorder the compiler's own system
                    // directories and break #include_next in libstdc++.
                    if p != Path::new("/usr/include") && !includes.contains(&p) {
                        includes.push(p);
                    }
                }
            }
            Err(err) => {
                println!("cargo:warning=pkg-config {lib}: {err}; using /usr/include fallbacks")
            }
        }
    }
    for fallback in ["/usr/include/ompl-1.5", "/usr/include/eigen3"] {
        let p = PathBuf::from(fallback);
        if Path::new(fallback).is_dir() && !includes.contains(&p) {
            includes.push(p);
        }
    }

    cxx_build::bridge("src/lib.rs")
        .files(CXX_FILES)
        .includes(&includes)
        .std("c++17")
        // Eigen and boost headers are noisy under newer compilers; our own code is small.
        .flag_if_supported("-Wno-deprecated-copy")
        .flag_if_supported("-Wno-deprecated-declarations")
        .flag_if_supported("-Wno-ignored-attributes")
        .flag_if_supported("-Wno-unused-parameter")
        .compile("ompl_bridge_cxx");

    // KDL must come first. Both Debian libraries export weak instantiations
    // of Eigen::JacobiSVD<MatrixXd, 2>; with libompl first in the lookup order
    // KDL's LMA binds to OMPL's copies and aborts on an Eigen assertion
    // ("didn't compute U"). See tests/kdl.rs, regression_ompl_first_breaks_lma.
    println!("cargo:rustc-link-lib=dylib=orocos-kdl");
    println!("cargo:rustc-link-lib=dylib=ompl");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/lib.rs");
    for f in CXX_FILES.iter().chain(HEADERS.iter()) {
        println!("cargo:rerun-if-changed={f}");
    }
}
