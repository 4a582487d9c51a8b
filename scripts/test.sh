#!/usr/bin/env bash
# All of the project's checks, on a fresh machine: installs what they need,
# then lints, builds the Cortex-M target, builds the docs and runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."

# Toolchain pieces (rustup is on the machine; both calls are no-ops when present).
rustup target add thumbv7em-none-eabihf
rustup component add clippy

# System packages for the C/C++ client tests (compilers with ASan/UBSan,
# valgrind, CMake, pkg-config, ViSP, OpenCV) and the firmware tests (QEMU's
# Cortex-M boards; arm-none-eabi-gcc for the C firmware, which needs no C
# library). Installed only when missing (we are root in CI).
need=()
for pair in gcc:gcc g++:g++ valgrind:valgrind cmake:cmake pkg-config:pkg-config qemu-system-arm:qemu-system-arm arm-none-eabi-gcc:gcc-arm-none-eabi; do
    command -v "${pair%%:*}" >/dev/null 2>&1 || need+=("${pair#*:}")
done
for pair in visp:libvisp-dev opencv4:libopencv-dev; do
    pkg-config --exists "${pair%%:*}" 2>/dev/null || need+=("${pair#*:}")
done
if [ ${#need[@]} -gt 0 ]; then
    apt-get update
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${need[@]}"
fi

# Each stage prints the minutes since the start, so a slow one shows.
stage() { echo "== [$((SECONDS / 60)) min] $*"; }

stage "clippy (all targets, warnings are errors)"
cargo clippy --workspace --all-targets --release -- -D warnings

stage "no_std core for thumbv7em-none-eabihf (f32 and f64, host-identical libm)"
cargo build -p lumped --release --target thumbv7em-none-eabihf
cargo build -p lumped --release --target thumbv7em-none-eabihf --features libm-force
stage "C ABI as a no_std static library for thumbv7em-none-eabihf (caller memory, no allocator)"
cargo build -p lumped-ffi --release --no-default-features --target thumbv7em-none-eabihf

stage "docs (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --release

# The tests build in the `ci` profile (release optimisation, parallel codegen,
# no LTO: see Cargo.toml). One build of exactly the targets `cargo test`
# runs, so features unify as they will there and nothing compiles twice; it
# also writes the static C library the C/C++ client tests link (`cargo test`
# alone builds only the rlib).
stage "build the tests and the C library"
cargo build --workspace --profile ci --lib --bins --tests --examples

stage "tests"
cargo test --workspace --profile ci
stage "done"
