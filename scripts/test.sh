#!/usr/bin/env bash
# All of the project's checks, on a fresh machine: installs what they need,
# then lints, builds the Cortex-M target, builds the docs and runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."

# Toolchain pieces (rustup is on the machine; these calls are no-ops when
# present): the Cortex-M target, clippy, and nightly with Miri for the
# fuzzing and interpreter stages (cargo-fuzz itself: scripts/fuzz.sh).
rustup target add thumbv7em-none-eabihf
rustup component add clippy
rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
rustup component add --toolchain nightly miri rust-src

# System packages for the C/C++ client tests (compilers with ASan/UBSan,
# valgrind, CMake, pkg-config, ViSP, OpenCV) and the firmware tests (QEMU's
# Cortex-M boards; arm-none-eabi-gcc for the C firmware, which needs no C
# library). Installed only when missing (we are root in CI).
need=()
for pair in gcc:gcc g++:g++ valgrind:valgrind cmake:cmake pkg-config:pkg-config qemu-system-arm:qemu-system-arm arm-none-eabi-gcc:gcc-arm-none-eabi python3:python3; do
    command -v "${pair%%:*}" >/dev/null 2>&1 || need+=("${pair#*:}")
done
# The Python package's tests run in a virtual environment (Debian's python3
# refuses `pip install` outside one).
command -v python3 >/dev/null 2>&1 && python3 -c "import venv, ensurepip" 2>/dev/null || need+=(python3-venv)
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

# The core with host-identical libm (`libm-force`) is built for the target
# by the firmware tests (firmware/, its own workspace).
stage "no_std core for thumbv7em-none-eabihf"
cargo build -p lumped --release --target thumbv7em-none-eabihf
stage "C ABI as a no_std static library for thumbv7em-none-eabihf (caller memory, no allocator)"
# With `panic-never` (it links only if no panic path is reachable), as the
# C firmware test links it (tests/tests/firmware_c_qemu.rs), which then
# reuses this build.
cargo build -p lumped-ffi --release --no-default-features --features panic-never --target thumbv7em-none-eabihf

stage "docs (warnings are errors)"
# The Python package's documentation is its docstrings and stubs (help()).
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --exclude lumped-python --no-deps --release

# The tests build in the `ci` profile (release optimisation, parallel codegen,
# no LTO: see Cargo.toml). One build of exactly the targets `cargo test`
# runs, the Python extension included (so features unify as they will there
# and nothing compiles twice); it also writes the static C library the C/C++
# client tests link (`cargo test` alone builds only the rlib).
# The build environment (AVX2 on x86_64: see the file).
. scripts/ci-env.sh
stage "build the tests, the C library and the Python extension"
cargo build --workspace --profile ci --lib --bins --tests --examples

stage "tests"
cargo test --workspace --profile ci

# The Python package: a virtual environment in target/ with numpy, pytest,
# maturin and the examples' OpenCV and matplotlib (installed when missing);
# the package is the extension built above (target/ci/lib_lumped.so as
# lumped/_lumped.abi3.so) beside python/lumped's Python files, the layout
# the wheel installs; the tests compare with target/ci/lumped and run the
# examples. Building the wheel itself (`pip install ./python`, see the
# README) would compile the core and the tools a second time under another
# feature set; its packaging is checked by `maturin sdist` instead.
stage "Python package: the extension as a package, packaging check, pytest"
venv=target/python-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -c "import maturin, numpy, pytest, cv2, matplotlib" 2>/dev/null ||
    "$venv/bin/python" -m pip install -q maturin numpy pytest opencv-python-headless matplotlib
pkg=target/python-package
rm -rf "$pkg" && mkdir -p "$pkg/lumped"
cp python/lumped/*.py python/lumped/*.pyi python/lumped/py.typed "$pkg/lumped/"
cp target/ci/lib_lumped.so "$pkg/lumped/_lumped.abi3.so"
"$venv/bin/maturin" sdist -m python/Cargo.toml -o target/python-sdist >/dev/null
# A wheel installed into this environment earlier goes, so the tests can
# only import the package above.
"$venv/bin/python" -m pip uninstall -q -y lumped >/dev/null 2>&1 || true
PYTHONPATH="$pkg" LUMPED_BIN=target/ci/lumped LUMPED_REQUIRE_EXAMPLES=1 "$venv/bin/python" -m pytest -q python/tests

# Nightly Rust: every fuzz target for a short smoke under AddressSanitizer
# (scripts/fuzz.sh; a longer run: scripts/fuzz.sh 600), the C clients
# against that ASan-built Rust library, and Miri over the unsafe code
# (`Tracker::init_in`, the blob and frame buffers; the C ABI's heap and
# caller-memory handles). Miri cannot interpret libm's inline assembly
# (feature `soft-floats`) and varies float rounding unless told not to.
stage "fuzz smoke (cargo-fuzz, libFuzzer, AddressSanitizer)"
scripts/fuzz.sh --smoke
stage "C clients against the AddressSanitizer-built Rust library"
scripts/asan_clients.sh
stage "Miri"
export MIRIFLAGS="-Zmiri-deterministic-floats"
cargo +nightly miri test -p lumped --lib --features soft-floats -- filter::tests blob owned
cargo +nightly miri test -p lumped-ffi --features lumped/soft-floats --test lifetimes
stage "done"
