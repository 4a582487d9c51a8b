#!/usr/bin/env bash
# The step's benchmark in one command: counts the particle loop's
# floating-point operations in a build with feature `flops` (by
# construction, see core/src/flops.rs), then times every case in the normal
# release build and prints the tables (README "Speed"). About 10 minutes on
# a 2-core machine; `--quick` for a 1-minute subset. Extra arguments go to
# `lumped bench`.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p target/bench
cargo run --release -q -p lumped-tools --features flops -- bench --count-flops target/bench/flops.json
cargo run --release -q -p lumped-tools -- bench --flops target/bench/flops.json "$@"
