#!/usr/bin/env bash
# All of the project's checks, on a fresh machine: installs what they need,
# then lints, builds the Cortex-M target, builds the docs and runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."

# Toolchain pieces (rustup is on the machine; both calls are no-ops when present).
rustup target add thumbv7em-none-eabihf
rustup component add clippy

# System packages: none needed yet. (The C ABI, ViSP/OpenCV and QEMU issues
# will add theirs here, after `apt-get update`.)

echo "== clippy (all targets, warnings are errors)"
cargo clippy --workspace --all-targets --release -- -D warnings

echo "== no_std core for thumbv7em-none-eabihf (f32 and f64, host-identical libm)"
cargo build -p lumped --release --target thumbv7em-none-eabihf
cargo build -p lumped --release --target thumbv7em-none-eabihf --features libm-force

echo "== docs (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --release

echo "== tests"
cargo test --workspace --release
