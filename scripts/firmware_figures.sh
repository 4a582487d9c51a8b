#!/usr/bin/env bash
# Flash, RAM, peak stack and instructions per frame of the Cortex-M4F
# firmware for N = 64, 256 and 1024 particles (capacity = particles in use),
# Lumped Error + Observable Joints on the first 12 frames of
# psm_stationary_seed1 and psm_eye_in_hand_seed1, run on QEMU mps2-an386
# with -icount shift=0 (one virtual nanosecond per instruction; SysTick,
# calibrated against a loop of known length, then counts instructions). Then the same for the C
# firmware (firmware/c) over the C ABI's embedded variant (f32, capacity
# 256), for N = 64 and 256. Needs arm-none-eabi-gcc and -size (Debian's
# gcc-arm-none-eabi). FIRMWARE_N="256" (say) runs only those particle counts.
# Both firmwares run the guided walk (the Rust firmware's default feature
# `guide`, part of the C ABI's `embedded`); FIRMWARE_GUIDE=0 builds the
# Rust firmware without the feature and runs plain-walk blobs instead.
set -euo pipefail
cd "$(dirname "$0")/.."
data_dir="${LUMPED_DATA:-data}"
blob=$(mktemp --suffix=.bin)
out=$(mktemp)
header() {
    echo "| N | .text (B) | .data (B) | .bss (B) | peak stack (B) | RAM, .bss + stack (KiB) | instructions, first frame | instructions per later frame | frames/s at 480 MHz, 1 instruction/cycle |"
    echo "|---|---|---|---|---|---|---|---|---|"
}
# One table row from an ELF and its QEMU output.
row() {
    local n=$1 elf=$2 text data bss
    read -r text data bss _ < <(arm-none-eabi-size "$elf" | tail -1)
    awk -v n="$n" -v text="$text" -v data="$data" -v bss="$bss" '
        /^calibration/ { per_tick = $2 / $4 }
        /^ticks/ { k++; if (k == 1) first = $2; else { sum += $2; m++ } }
        /^stack_peak_bytes/ { stack = $2 }
        END {
            later = sum / m * per_tick
            printf "| %d | %d | %d | %d | %d | %.1f | %.1fM | %.1fM | %.0f |\n", n, text, data, bss, stack, (data + bss + stack) / 1024, first * per_tick / 1e6, later / 1e6, 480e6 / later
        }' "$3"
}
# qemu ELF [BLOB]: the Rust firmware reads its blob from the region at
# 0x300000 (firmware/device/memory.x), written there as a flash tool would.
qemu() {
    local load=()
    [ $# -gt 1 ] && load=(-device "loader,file=$2,addr=0x300000")
    timeout 1200 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic -icount shift=0 \
        -semihosting-config enable=on,target=native -kernel "$1" "${load[@]}"
}
# One firmware build per capacity runs both scenes (the blob is not built in).
scenes=(psm_stationary_seed1 psm_eye_in_hand_seed1)
rows=$(mktemp -d)
sizes="${FIRMWARE_N:-64 256 1024}"
guide_features=() walk=guided
if [ "${FIRMWARE_GUIDE:-1}" = 0 ]; then guide_features=(--no-default-features); walk=""; fi
for n in $sizes; do
    (cd firmware && LUMPED_CAPACITY=$n cargo build -q --release -p lumped-firmware "${guide_features[@]}" --target thumbv7em-none-eabihf)
    elf=firmware/target/thumbv7em-none-eabihf/release/lumped-firmware
    for scene in "${scenes[@]}"; do
        cargo run -q --release -p lumped-tools --example encode_blob -- \
            "$data_dir/sequences/$scene.jsonl" "$blob" lumped-joints "$n" 11 12 $walk >/dev/null
        qemu "$elf" "$blob" > "$out"
        row "$n" "$elf" "$out" >> "$rows/$scene"
    done
done
for scene in "${scenes[@]}"; do
    echo "Rust firmware (firmware/device${walk:+, guided walk}), capacity N, $scene:"
    header
    cat "$rows/$scene"
    echo
done
rm -rf "$rows"
echo "C firmware (firmware/c) over lumped-ffi's embedded variant (f32, capacity 256), psm_stationary_seed1:"
header
target_dir=target/c-firmware/embedded
cargo build -q -p lumped-ffi --release --no-default-features --features panic-never,embedded \
    --target thumbv7em-none-eabihf --target-dir "$target_dir" 2>/dev/null
inc=$(mktemp -d)
for n in $sizes; do
    [ "$n" -le 256 ] || continue
    cargo run -q --release -p lumped-tools --example encode_blob -- \
        "$data_dir/sequences/psm_stationary_seed1.jsonl" "$inc/sequence.h" lumped-joints "$n" 11 12 guided >/dev/null
    elf="$inc/c-firmware.elf"
    arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2 -std=c11 -ffreestanding -nostdlib \
        -Wl,--gc-sections -Wl,--no-warn-rwx-segments -DLUMPED_EMBEDDED -Iinclude -I"$inc" -T firmware/c/link.ld \
        firmware/c/startup.c firmware/c/main.c "$target_dir/thumbv7em-none-eabihf/release/liblumped_ffi.a" -lgcc -o "$elf" 2>/dev/null
    qemu "$elf" > "$out"
    row "$n" "$elf" "$out"
done
rm -rf "$inc"
rm -f "$blob" "$out"
