#!/usr/bin/env bash
# Where the Cortex-M4F firmware's instructions go in its later frames, by
# source line and by function, with inlined code named (the host's
# counterpart is scripts/profile.sh). QEMU logs every translated block's
# instructions (`-d in_asm`) and every block it runs (`-d exec,nochain`);
# the count per instruction address is the sum over the blocks run that
# hold it. Two runs of the same blob settings, FIRST and FIRST + LATER
# frames (deterministic for a seed), subtracted: what is left is exactly
# frames FIRST+1 ..= FIRST+LATER, without the start-up and the first
# frame's initialisation. The firmware's release profile keeps line tables
# (`debug = true`), so `addr2line -i` names each address's inline stack.
#
#   scripts/profile_firmware.sh [SEQUENCE] [MODE] [N] [TOP]
#
# Defaults: data/sequences/psm_stationary_seed1.jsonl (LUMPED_DATA),
# lumped-joints, N = 256 (the capacity too), TOP 40; FIRST=2, LATER=4
# frames; FIRMWARE_GUIDE=0 for the plain walk; COSTS=FILE keeps the count
# per address (to compare builds: scripts/profile_report.py reads it). Needs qemu-system-arm,
# binutils-arm-none-eabi (addr2line, objdump) and python3, as
# scripts/firmware_figures.sh does.
set -euo pipefail
cd "$(dirname "$0")/.."
data_dir="${LUMPED_DATA:-data}"
seq=${1:-$data_dir/sequences/psm_stationary_seed1.jsonl}
mode=${2:-lumped-joints}
n=${3:-256}
top=${4:-40}
first=${FIRST:-2}
later=${LATER:-4}
features=() walk=guided
if [ "${FIRMWARE_GUIDE:-1}" = 0 ]; then features=(--no-default-features); walk=""; fi
(cd firmware && LUMPED_CAPACITY=$n cargo build -q --release -p lumped-firmware "${features[@]}" --target thumbv7em-none-eabihf)
elf=firmware/target/thumbv7em-none-eabihf/release/lumped-firmware
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# counts FRAMES: the executed instructions per address of a run of FRAMES
# frames, streamed from QEMU's log through a pipe (it is gigabytes).
counts() {
    cargo run -q --release -p lumped-tools --example encode_blob -- "$seq" "$work/blob.bin" "$mode" "$n" 11 "$1" $walk >/dev/null
    rm -f "$work/log" && mkfifo "$work/log"
    python3 - "$work/log" >"$work/counts.$1" <<'PY' &
import collections, re, sys
# in_asm: "IN: name" then "0x000004a0:  b580  push {r7, lr}" per instruction;
# exec: "Trace 0: 0x7f.. [00000000/000004a0/flags/cflags] name" per block run.
blocks, runs, cur = {}, collections.Counter(), None
insn = re.compile(r"^0x([0-9a-f]{8}):\s")
trace = re.compile(r"^Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/")
for ln in open(sys.argv[1], errors="replace"):
    m = trace.match(ln)
    if m:
        runs[int(m.group(1), 16)] += 1
        cur = None
        continue
    if ln.startswith("IN:"):
        cur = []
        continue
    m = insn.match(ln)
    if m and cur is not None:
        if not cur:
            blocks[int(m.group(1), 16)] = cur
        cur.append(int(m.group(1), 16))
per = collections.Counter()
for pc, k in runs.items():
    for a in blocks.get(pc, [pc]):
        per[a] += k
for a, k in per.items():
    print(f"{a:x} {k}")
PY
    timeout 3600 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic \
        -semihosting-config enable=on,target=native -kernel "$elf" \
        -device "loader,file=$work/blob.bin,addr=0x300000" -d in_asm,exec,nochain -D "$work/log" >"$work/out.$1"
    wait
    grep -q "^frame $(($1 - 1)) " "$work/out.$1" || { echo "the firmware did not run $1 frames:"; cat "$work/out.$1"; exit 1; }
}
counts "$first"
counts "$((first + later))"
python3 - "$work/counts.$first" "$work/counts.$((first + later))" >"$work/costs" <<'PY'
import collections, sys
a, b = (collections.Counter({int(x, 16): int(k) for x, k in (ln.split() for ln in open(f))}) for f in sys.argv[1:])
for addr, k in (b - a).items():
    print(f"{addr:x} {k}")
PY
[ -z "${COSTS:-}" ] || cp "$work/costs" "$COSTS"
echo "Frames $((first + 1))-$((first + later)) of $(basename "$seq"), $mode, N = $n${walk:+, guided walk}, on QEMU's Cortex-M4F:"
python3 scripts/profile_report.py "$work/costs" "$elf" arm-none-eabi-objdump "$top" "$PWD"
