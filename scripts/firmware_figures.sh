#!/usr/bin/env bash
# Flash, RAM and peak stack of the Cortex-M4F firmware for N = 64, 256 and
# 1024 particles, on a Lumped Error + Observable Joints blob of
# psm_stationary_seed1 (12 frames, 64 particles in use), run on QEMU
# mps2-an386. Needs arm-none-eabi-size (Debian's binutils-arm-none-eabi).
set -euo pipefail
cd "$(dirname "$0")/.."
data="${LUMPED_DATA:-../shared/data}"
blob=$(mktemp --suffix=.bin)
cargo run -q --release -p lumped-tools --example encode_blob -- \
    "$data/sequences/psm_stationary_seed1.jsonl" "$blob" lumped-joints 64 11 12 >/dev/null
echo "| N (capacity) | .text (B) | .data (B) | .bss (B) | peak stack (B) |"
echo "|---|---|---|---|---|"
for n in 64 256 1024; do
    (cd firmware && LUMPED_CAPACITY=$n LUMPED_BLOB="$blob" \
        cargo build -q --release -p lumped-firmware --target thumbv7em-none-eabihf)
    elf=firmware/target/thumbv7em-none-eabihf/release/lumped-firmware
    read -r text data bss _ < <(arm-none-eabi-size "$elf" | tail -1)
    stack=$(timeout 600 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic \
        -semihosting-config enable=on,target=native -kernel "$elf" | sed -n 's/^stack_peak_bytes //p')
    echo "| $n | $text | $data | $bss | $stack |"
done
rm -f "$blob"
