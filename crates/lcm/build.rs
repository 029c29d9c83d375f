//! Links Debian's liblcm (and GLib, which it needs) through pkg-config.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if let Err(err) = pkg_config::probe_library("lcm") {
        panic!(
            "could not find the LCM C library with pkg-config ({err}).\n\
             Install it with: apt-get install liblcm-dev libglib2.0-dev pkg-config"
        );
    }
}
