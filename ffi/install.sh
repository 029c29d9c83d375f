#!/usr/bin/env bash
# Install libstair (the C API of the grasping stack) under a prefix:
#   PREFIX/include/stair.h, stair.hpp
#   PREFIX/lib/libstair.so.VERSION (+ .so.MAJOR, .so links), libstair.a
#   PREFIX/lib/pkgconfig/stair.pc
#   PREFIX/lib/cmake/stair/stairConfig.cmake, stairConfigVersion.cmake
#
# usage: ffi/install.sh --prefix DIR [--profile release|debug] [--from DIR]
#   --profile   which cargo build to build and install (default release)
#   --from DIR  do not build: install the libstair.so and libstair.a in DIR
#               (tests pass target/debug/deps, where `cargo test` puts them)
set -euo pipefail

prefix="" profile="release" from=""
while [ $# -gt 0 ]; do
  case "$1" in
    --prefix) prefix="${2:?--prefix needs a directory}"; shift 2 ;;
    --profile) profile="${2:?--profile needs release or debug}"; shift 2 ;;
    --from) from="${2:?--from needs a directory}"; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "install.sh: unknown argument $1 (try --help)" >&2; exit 2 ;;
  esac
done
[ -n "$prefix" ] || { echo "install.sh: --prefix DIR is required" >&2; exit 2; }
case "$profile" in
  release) cargo_profile=(--release); dir=release ;;
  debug) cargo_profile=(); dir=debug ;;
  *) echo "install.sh: --profile must be release or debug, not $profile" >&2; exit 2 ;;
esac

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
if [ -z "$from" ]; then
  (cd "$root" && cargo build -p stair-ffi "${cargo_profile[@]}")
  from="${CARGO_TARGET_DIR:-$root/target}/$dir"
fi
for f in libstair.so libstair.a; do
  [ -f "$from/$f" ] || { echo "install.sh: $from/$f is missing" >&2; exit 1; }
done

version="$(sed -n '/^\[workspace.package\]/,/^\[/s/^version *= *"\(.*\)"/\1/p' "$root/Cargo.toml")"
major="${version%%.*}"
mkdir -p "$prefix"
prefix="$(cd "$prefix" && pwd)"
mkdir -p "$prefix/include" "$prefix/lib/pkgconfig" "$prefix/lib/cmake/stair"
install -m 644 "$here/include/stair.h" "$here/include/stair.hpp" "$prefix/include/"
install -m 755 "$from/libstair.so" "$prefix/lib/libstair.so.$version"
ln -sfn "libstair.so.$version" "$prefix/lib/libstair.so.$major"
ln -sfn "libstair.so.$major" "$prefix/lib/libstair.so"
install -m 644 "$from/libstair.a" "$prefix/lib/libstair.a"

# What the Rust standard library needs when linking libstair.a statically
# (rustc --print native-static-libs on Linux).
private_libs="-lgcc_s -lutil -lrt -lpthread -lm -ldl -lc"

cat > "$prefix/lib/pkgconfig/stair.pc" <<PC
prefix=$prefix
libdir=\${prefix}/lib
includedir=\${prefix}/include

Name: stair
Description: C API of the STAIR grasping stack (grasp candidates, 3-D grasp point)
Version: $version
Cflags: -I\${includedir}
Libs: -L\${libdir} -lstair
Libs.private: $private_libs
PC

cat > "$prefix/lib/cmake/stair/stairConfig.cmake" <<'CMAKE'
# CMake package for libstair: find_package(stair) gives the imported targets
# stair::stair (shared) and stair::stair_static.
get_filename_component(_stair_prefix "${CMAKE_CURRENT_LIST_DIR}/../../.." ABSOLUTE)
if(NOT TARGET stair::stair)
  add_library(stair::stair SHARED IMPORTED)
  set_target_properties(stair::stair PROPERTIES
    IMPORTED_LOCATION "${_stair_prefix}/lib/libstair.so.@VERSION@"
    IMPORTED_SONAME "libstair.so.@MAJOR@"
    INTERFACE_INCLUDE_DIRECTORIES "${_stair_prefix}/include")
  add_library(stair::stair_static STATIC IMPORTED)
  set_target_properties(stair::stair_static PROPERTIES
    IMPORTED_LOCATION "${_stair_prefix}/lib/libstair.a"
    INTERFACE_INCLUDE_DIRECTORIES "${_stair_prefix}/include"
    INTERFACE_LINK_LIBRARIES "gcc_s;util;rt;pthread;m;dl")
endif()
set(stair_VERSION "@VERSION@")
unset(_stair_prefix)
CMAKE
sed -i "s/@VERSION@/$version/g; s/@MAJOR@/$major/g" "$prefix/lib/cmake/stair/stairConfig.cmake"

cat > "$prefix/lib/cmake/stair/stairConfigVersion.cmake" <<CMAKE
# 0.x releases are ABI 0; a request is met by the same major version, not older.
set(PACKAGE_VERSION "$version")
if(PACKAGE_FIND_VERSION_MAJOR STREQUAL "$major" AND NOT PACKAGE_VERSION VERSION_LESS PACKAGE_FIND_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
  if(PACKAGE_FIND_VERSION STREQUAL PACKAGE_VERSION)
    set(PACKAGE_VERSION_EXACT TRUE)
  endif()
elseif(NOT PACKAGE_FIND_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
else()
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
endif()
CMAKE

echo "installed libstair $version ($profile) under $prefix"
