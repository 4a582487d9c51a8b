#!/usr/bin/env bash
# The C clients against a Rust library built with AddressSanitizer: the C
# ABI's static library that the fuzz build (scripts/fuzz.sh) compiles with
# nightly's `-Zsanitizer=address`, linked into the C API checks (and, with
# --example, the C example's 140-frame replay: 10 s on a release fuzz
# build, minutes on the smoke's unoptimised one) with gcc's
# -fsanitize=address,undefined, so that a fault inside
# the Rust code behind the C ABI (a use after free, an overflow) is
# reported, not only one in the C code. Checked by symbol first: the
# library's Rust objects must call ASan's checks.
#
#   scripts/asan_clients.sh [--example] [LIB]
#
# LIB: the fuzz build's library, by default the smoke build's (after
# `scripts/fuzz.sh --smoke`; after a release fuzz build it is under
# fuzz/target/x86_64-unknown-linux-gnu/release/deps/).
set -euo pipefail
cd "$(dirname "$0")/.."
example=0
if [ "${1:-}" = "--example" ]; then
    example=1
    shift
fi
lib="${1:-fuzz/target/x86_64-unknown-linux-gnu/debug/deps/liblumped_ffi.a}"
[ -f "$lib" ] || { echo "$lib missing: run scripts/fuzz.sh first" >&2; exit 1; }
# The core's, the formats crate's and the C ABI's code objects must call
# ASan's checks.
refs=$(nm -A "$lib" 2>/dev/null | grep -E 'U __asan_report_(load|store)' | cut -d: -f2 | sort -u)
for crate in 'lumped-[0-9a-f]+\.' 'lumped_formats-[0-9a-f]+\.' 'lumped_ffi\.'; do
    n=$(grep -cE "^$crate" <<<"$refs" || true)
    echo "objects of ${crate%%[-\\]*} calling __asan_report_*: $n"
    [ "$n" -gt 0 ] || { echo "$lib: ${crate%%[-\\]*} is not instrumented" >&2; exit 1; }
done
out=target/asan-clients
mkdir -p "$out"
cc() { gcc "-std=$1" -Wall -Wextra -Werror -g -O1 -fsanitize=address,undefined -fno-sanitize-recover=all -I include "$2" "$lib" \
    -lgcc_s -lutil -lrt -lpthread -lm -ldl -o "$3" 2> >(grep -v 'warning' >&2); }
cc c11 ffi/tests/c/api_checks.c "$out/api_checks"
dvrk=tests/fixtures/dvrk
"$out/api_checks" data/sequences/psm_stationary_seed1.jsonl "$dvrk/psm_arm.json" "$dvrk/large_needle_driver.json" "$dvrk/share" | tee "$out/api_checks.log" | tail -1
grep -q ' passed, 0 failed' "$out/api_checks.log"
if [ "$example" = 1 ]; then
    cc c99 c_examples/track_sequence.c "$out/track_sequence"
    "$out/track_sequence" data/sequences/psm_eye_in_hand_seed1.jsonl lumped > "$out/track_sequence.log"
    [ "$(grep -c ' ess=' "$out/track_sequence.log")" -eq 140 ] || { echo "track_sequence: not one line per frame" >&2; exit 1; }
    grep '^converged ' "$out/track_sequence.log"
fi
