#!/usr/bin/env bash
# Lists the panic paths left in the C firmware build, by source line: what
# the `panic-never` link check (tests/tests/firmware_c_qemu.rs) refuses.
# Links firmware/c against liblumped_ffi.a (no_std, thumbv7em-none-eabihf),
# keeping every C ABI function of include/lumped.h (-u), with a stub for the
# handler's undefined symbol, then maps every call into
# core's panic functions back to the first source line of this repository
# (addr2line -i walks the inlining). "?" lines are inlined without a line:
# read the panic Location the call passes (r2 or r1) in the disassembly.
set -euo pipefail
cd "$(dirname "$0")/.."
data_dir="${LUMPED_DATA:-data}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cargo run -q --release -p lumped-tools --example encode_blob -- \
    "$data_dir/sequences/psm_stationary_seed1.jsonl" "$work/sequence.h" lumped-joints 64 11 12 >/dev/null
features="panic-never${1:+,$1}"  # e.g. scripts/panic_sites.sh embedded (or embedded,guide)
cargo build -q -p lumped-ffi --release --no-default-features --features "$features" --target thumbv7em-none-eabihf
echo 'void lumped_panic_is_reachable(void) { for (;;) {} }' > "$work/stub.c"
elf="$work/firmware.elf"
exports=$(grep -o '\blumped_[a-z0-9_]*' include/lumped.h | sort -u | sed 's/^/-Wl,-u,/')
# shellcheck disable=SC2086
arm-none-eabi-gcc $exports -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2 -std=c11 -ffreestanding -nostdlib \
    -Wl,--gc-sections -Wl,--no-warn-rwx-segments -Iinclude -I"$work" -T firmware/c/link.ld \
    firmware/c/startup.c firmware/c/main.c "$work/stub.c" \
    target/thumbv7em-none-eabihf/release/liblumped_ffi.a -lgcc -o "$elf" 2>/dev/null
root=$(pwd)
# Calls from outside core's own panic machinery into it.
arm-none-eabi-objdump -dC "$elf" | awk '
    /^[0-9a-f]+ <.*>:$/ { inside = ($0 ~ /<core::(panicking|slice::index|option::expect_failed|result::unwrap_failed)/) }
    !inside && /\tbl?(\.w)?\t.*<core::(panicking|slice::index|option::expect_failed|result::unwrap_failed)/ { sub(":", "", $1); print $1 }
' > "$work/calls"
echo "$(wc -l < "$work/calls") panic call sites"
while read -r a; do
    arm-none-eabi-addr2line -i -e "$elf" "$a" | grep -m1 "^$root/" | sed "s|^$root/||" || echo "(outside this repository) 0x$a"
done < "$work/calls" | sort | uniq -c
