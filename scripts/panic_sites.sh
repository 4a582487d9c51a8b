#!/usr/bin/env bash
# Lists the panic paths left in the C firmware build, by source line: what
# the `panic-never` link check (tests/tests/firmware_c_qemu.rs) refuses.
# Links firmware/c against liblumped_ffi.a (no_std, thumbv7em-none-eabihf),
# keeping every C ABI function of include/lumped.h (-u), with a stub for the
# handler's undefined symbol, then maps every call into
# core's panic functions back to the first source line of this repository
# (addr2line -i walks the inlining). Where the line tables have no line
# for the call ("?": code inlined without one), the site is named by the
# panic `Location` the call passes instead (its address built by movw/movt
# into r2, or r1 for panic_fmt: file, line and column, read from .rodata),
# marked "(from the panic's Location)".
set -euo pipefail
cd "$(dirname "$0")/.."
data_dir="${LUMPED_DATA:-data}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cargo run -q --release -p lumped-tools --example encode_blob -- \
    "$data_dir/sequences/psm_stationary_seed1.jsonl" "$work/sequence.h" lumped-joints 64 11 12 >/dev/null
features="panic-never${1:+,$1}"  # e.g. scripts/panic_sites.sh embedded (which has the guide)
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
rodata_vma=$((16#$(arm-none-eabi-objdump -h "$elf" | awk '$2 == ".rodata" { print $4 }')))
arm-none-eabi-objcopy -O binary --only-section=.rodata "$elf" "$work/rodata.bin"
word() { od -An -tu4 -j $(($1 - rodata_vma)) -N4 "$work/rodata.bin" | tr -d ' '; }
# The Location the call at $1 passes: the last movw/movt pair into its
# register (r1 for panic_fmt, r2 otherwise) in the 48 bytes before it
# (one disassembly of those bytes and the call, the call its last line).
location() {
    local a=$((16#$1)) reg=r2 lo hi code before
    code=$(arm-none-eabi-objdump -d --start-address=$((a - 48)) --stop-address=$((a + 4)) "$elf")
    tail -1 <<< "$code" | grep -q "panic_fmt" && reg=r1
    before=$(head -n -1 <<< "$code")
    lo=$(grep -E "movw\s+$reg, #" <<< "$before" | tail -1 | sed -E 's/.*#([0-9]+).*/\1/')
    hi=$(grep -E "movt\s+$reg, #" <<< "$before" | tail -1 | sed -E 's/.*#([0-9]+).*/\1/')
    [ -n "$lo" ] && [ -n "$hi" ] || return 1
    local loc=$(((hi << 16) | lo))
    [ $loc -ge $rodata_vma ] || return 1
    local file len line
    file=$(word $loc) len=$(word $((loc + 4))) line=$(word $((loc + 8)))
    [ "$len" -gt 0 ] && [ "$len" -lt 400 ] || return 1
    printf '%s:%s (from the panic'"'"'s Location)\n' "$(dd if="$work/rodata.bin" bs=1 skip=$((file - rodata_vma)) count="$len" 2>/dev/null)" "$line"
}
while read -r a; do
    site=$(arm-none-eabi-addr2line -i -e "$elf" "$a" | grep -m1 "^$root/" | sed "s|^$root/||") || site="(outside this repository) 0x$a"
    if [[ $site == *":?"* ]]; then
        site=$(location "$a") || site="$site 0x$a"
    fi
    echo "$site"
done < "$work/calls" | sort | uniq -c
