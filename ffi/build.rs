//! Gives libstair.so an ABI soname (libstair.so.MAJOR; 0.x versions are
//! all ABI 0) so that programs linked against an installed copy record the
//! ABI they need, as Debian's shared libraries do.
fn main() {
    let major = std::env::var("CARGO_PKG_VERSION_MAJOR").unwrap_or_else(|_| "0".into());
    println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libstair.so.{major}");
    println!("cargo:rerun-if-changed=build.rs");
}
