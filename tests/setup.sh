#!/usr/bin/env bash
# Install what building and testing the stack needs on Debian 12, idempotently:
# packages already present are not touched, and apt runs only when something
# is missing. Needs root (as CI and the lab machines have) when it installs.
set -euo pipefail

packages=(
  # the LCM C library, its tools (lcm-gen, lcm-logger, lcm-logplayer, lcm-spy) and Java binding
  liblcm-dev liblcm-bin liblcm-java libjchart2d-java
  # liblcm's pkg-config file requires glib's
  libglib2.0-dev pkg-config
  # C and Java interop tests, and the spy types jar
  gcc g++ openjdk-17-jdk-headless
  # private network namespaces for udpm traffic (unshare, ip)
  util-linux iproute2
  # lcm-spy smoke test without a display
  xvfb xauth
  # the cxx bridge (ompl_bridge/): OMPL's PRM and Orocos KDL's kinematics, Eigen headers
  libompl-dev liborocos-kdl-dev libeigen3-dev
  # the C FFI: C/C++ interop programs, CMake package check, memory checking
  cmake valgrind
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q
  apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo is not on PATH; install a Rust toolchain (rustup) first" >&2
  exit 1
fi
