#!/usr/bin/env bash
# Where a replay's instructions go, by source line and by function, with
# inlined code named (everything of the filter is inlined into one
# `fastest::avx2` function, so a sampling profiler's symbols say little,
# and this VM has no hardware counters). Callgrind counts every executed
# instruction per address (deterministic: compare builds by these counts,
# not by time); `addr2line -i` gives each address's inline stack from the
# release profile's line tables.
#
#   scripts/profile.sh SEQUENCE [lumped|lumped-joints|all-unknowns] [TOP]
#
# Needs valgrind, binutils (addr2line, objdump) and python3; builds
# `cargo build --release -p lumped-tools` first. The report
# (scripts/profile_report.py, shared with scripts/profile_firmware.sh):
# the top lines, the inclusive cost per function, and the opcode mix.
set -euo pipefail
cd "$(dirname "$0")/.."
seq=${1:?usage: scripts/profile.sh SEQUENCE [MODE] [TOP]}
mode=${2:-lumped-joints}
top=${3:-40}
cargo build -q --release -p lumped-tools
bin=target/release/lumped
work=$(mktemp -d)
valgrind --tool=callgrind --dump-instr=yes --compress-pos=no --compress-strings=no \
    --callgrind-out-file="$work/cg.out" "$bin" replay -q --mode "$mode" "$seq" >/dev/null 2>"$work/cg.err"
grep -h "Collected" "$work/cg.err" || true
# Each address's own cost (a `calls=` line is followed by a call's
# inclusive cost, which is not the address's).
awk '/^ob=/ { mine = ($0 ~ ("/" bin "$")) } /^calls=/ { skip = 1; next }
     /^0x[0-9a-f]+ [0-9]+ [0-9]+$/ { if (!skip && mine) print $1, $3; skip = 0 }' \
    bin="$(basename "$bin")" "$work/cg.out" >"$work/costs"
python3 scripts/profile_report.py "$work/costs" "$bin" objdump "$top" "$PWD"
rm -rf "$work"
