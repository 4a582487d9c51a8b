#!/usr/bin/env bash
# Flash, RAM, peak stack and instructions per frame of the Cortex-M4F
# firmware for N = 64, 256 and 1024 particles (capacity = particles in use),
# Lumped Error + Observable Joints on the first 12 frames of
# psm_stationary_seed1, run on QEMU mps2-an386 with -icount shift=0 (one
# virtual nanosecond per instruction; SysTick, calibrated against a loop of
# known length, then counts instructions). Needs arm-none-eabi-size
# (Debian's binutils-arm-none-eabi).
set -euo pipefail
cd "$(dirname "$0")/.."
data_dir="${LUMPED_DATA:-../shared/data}"
blob=$(mktemp --suffix=.bin)
out=$(mktemp)
echo "| N | .text (B) | .data (B) | .bss (B) | peak stack (B) | instructions, first frame | instructions per later frame | frames/s at 480 MHz, 1 instruction/cycle |"
echo "|---|---|---|---|---|---|---|---|"
for n in 64 256 1024; do
    cargo run -q --release -p lumped-tools --example encode_blob -- \
        "$data_dir/sequences/psm_stationary_seed1.jsonl" "$blob" lumped-joints "$n" 11 12 >/dev/null
    (cd firmware && LUMPED_CAPACITY=$n LUMPED_BLOB="$blob" \
        cargo build -q --release -p lumped-firmware --target thumbv7em-none-eabihf)
    elf=firmware/target/thumbv7em-none-eabihf/release/lumped-firmware
    read -r text data bss _ < <(arm-none-eabi-size "$elf" | tail -1)
    timeout 1200 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic -icount shift=0 \
        -semihosting-config enable=on,target=native -kernel "$elf" > "$out"
    awk -v n="$n" -v text="$text" -v data="$data" -v bss="$bss" '
        /^calibration/ { per_tick = $2 / $4 }
        /^ticks/ { k++; if (k == 1) first = $2; else { sum += $2; m++ } }
        /^stack_peak_bytes/ { stack = $2 }
        END {
            later = sum / m * per_tick
            printf "| %d | %d | %d | %d | %d | %.1fM | %.1fM | %.0f |\n", n, text, data, bss, stack, first * per_tick / 1e6, later / 1e6, 480e6 / later
        }' "$out"
done
rm -f "$blob" "$out"
