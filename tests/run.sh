#!/usr/bin/env bash
# The test command (README): install dependencies, then check formatting,
# lints and every test in the workspace. CI (.ci/run) calls exactly this.
set -euo pipefail
cd "$(dirname "$0")/.."

bash tests/setup.sh

# A run from a clean clone never reuses incremental state; writing it only
# costs disk (gigabytes for this workspace). A developer may override.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
