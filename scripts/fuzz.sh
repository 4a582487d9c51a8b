#!/usr/bin/env bash
# Fuzzes every target in fuzz/ (cargo-fuzz: libFuzzer with AddressSanitizer
# and debug assertions) for SECONDS each (default 20), from the committed
# seeds (fuzz/seeds/TARGET, small) plus what earlier runs found
# (fuzz/corpus/TARGET, not committed). A crash stops the script with the
# input written to fuzz/artifacts/TARGET/; `cargo +nightly fuzz run
# --fuzz-dir fuzz TARGET fuzz/artifacts/TARGET/crash-...` replays it
# (with RUSTFLAGS as below, or it rebuilds).
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]   (release build, default 20 s each)
#   scripts/fuzz.sh --smoke                 (the test command's: an unoptimised
#                                            build, 10 s each)
#
# Needs nightly Rust (rustup installs it when missing) and cargo-fuzz
# (installed from crates.io when missing).
set -euo pipefail
cd "$(dirname "$0")/.."
profile=()
if [ "${1:-}" = "--smoke" ]; then
    profile=(--dev)
    seconds=10
    # Without debug info: the smoke's build took 6.1 min with it, 2.8
    # without (4.7 with line tables only), on 2 cores from clean. A crash
    # still names its functions; replaying it (below) rebuilds with it.
    # Not incremental: the smoke builds once, from clean in CI.
    export CARGO_PROFILE_DEV_DEBUG=0 CARGO_INCREMENTAL=0
    shift
else
    seconds="${1:-20}"
    shift || true
fi
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(blob sequence header dvrk c_abi c_setup)

# On an AVX2 machine, built for AVX2 as the test command's build is
# (scripts/ci-env.sh): the particle passes then have one copy, not an AVX2
# and a baseline one chosen at run time (lanes::fastest), and on such a
# machine only the AVX2 copy ever ran. The smoke's build took 6.3 min with
# both copies, 2.0 min with one (2 cores, from clean, the same session).
# cargo-fuzz appends RUSTFLAGS to its own flags (it sets RUSTFLAGS, so the
# per-target variable ci-env.sh exports would be ignored).
. scripts/ci-env.sh
export RUSTFLAGS="${RUSTFLAGS:-} ${CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_RUSTFLAGS:-}"
rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
command -v cargo-fuzz >/dev/null 2>&1 || cargo install cargo-fuzz --locked
cargo +nightly fuzz build "${profile[@]}" --fuzz-dir fuzz
for t in "${targets[@]}"; do
    mkdir -p "fuzz/corpus/$t"
    if [ -d "fuzz/seeds/$t" ]; then
        cp -n fuzz/seeds/"$t"/* "fuzz/corpus/$t/"
    fi
    echo "== fuzz $t for ${seconds} s"
    # -rss_limit_mb: the targets keep their trackers small (at most 32
    # particles); -max_len: frames and headers of the samples are a few
    # kilobytes.
    set +e
    cargo +nightly fuzz run "${profile[@]}" --fuzz-dir fuzz "$t" "fuzz/corpus/$t" -- \
        -max_total_time="$seconds" -rss_limit_mb=4096 -max_len=65536 -print_final_stats=1 >"fuzz/$t.log" 2>&1
    status=$?
    set -e
    grep -E '^(stat::number_of_executed_units|stat::peak_rss_mb)|^#[0-9]+ +DONE' "fuzz/$t.log" || true
    echo "corpus: $(ls "fuzz/corpus/$t" | wc -l) inputs"
    if [ "$status" -ne 0 ]; then
        # The crash, its input (fuzz/artifacts/TARGET/) and the sanitizer's report.
        tail -60 "fuzz/$t.log" >&2
        echo "fuzz $t failed (status $status); log fuzz/$t.log" >&2
        exit 1
    fi
done
