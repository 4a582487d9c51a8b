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
# `cargo build --release -p lumped-tools` first. Prints the top lines (cost
# given to the innermost frame in the filter's own modules, not the lane
# arithmetic of lanes.rs / fastmath.rs, which is everywhere), the
# inclusive cost per function, and the opcode mix.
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
objdump -d --no-show-raw-insn "$bin" >"$work/asm.s"
python3 - "$work" "$bin" "$top" "$PWD" <<'PY'
import collections, re, subprocess, sys
work, binary, top, repo = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4] + "/"
opcode = {}
for ln in open(f"{work}/asm.s"):
    m = re.match(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$", ln)
    if m:
        opcode[int(m.group(1), 16)] = m.group(2) + (" ymm" if "ymm" in m.group(3) else "")
cost, ob, skip = collections.Counter(), None, False
for ln in open(f"{work}/cg.out"):
    if ln.startswith("ob="):
        ob = ln[3:].strip()
    elif ln.startswith("calls="):
        skip = True  # the next line is a call's inclusive cost
    else:
        m = re.match(r"^0x([0-9a-f]+) \d+ (\d+)$", ln)
        if m:
            if not skip and ob and ob.endswith(binary.split("/")[-1]):
                cost[int(m.group(1), 16)] += int(m.group(2))
            skip = False
addrs = list(cost)
out = subprocess.run(["addr2line", "-a", "-i", "-f", "-C", "-e", binary] + [hex(a) for a in addrs],
                     capture_output=True, text=True).stdout.splitlines()
stacks, cur, i = {}, None, 0
while i < len(out):
    if out[i].startswith("0x"):
        cur = int(out[i], 16); stacks[cur] = []; i += 1
    else:
        stacks[cur].append((out[i], out[i + 1] if i + 1 < len(out) else "")); i += 2
own = lambda loc: loc.startswith(repo)  # the project's files, not the standard library's
lane = ("lanes.rs", "fastmath.rs", "scalar.rs", "trig.rs")
lines, funcs, ops = collections.Counter(), collections.Counter(), collections.Counter()
for a, c in cost.items():
    ops[opcode.get(a, "?")] += c
    st = stacks.get(a, [])
    loc = next((l for f, l in st if own(l) and not any(x in l for x in lane)), None)
    if loc:
        lines[loc[len(repo):].split(" ")[0]] += c
    names = set()
    for f, l in st:
        if own(l):
            f = re.sub(r"<[^<>]*>", "", re.sub(r"<[^<>]*>", "", f))
            parts = f.split("::")
            names.add(parts[-2] + "::closure" if "{{closure}}" in parts[-1] else parts[-1])
    for n in names:
        funcs[n] += c
total = sum(cost.values())
print(f"\n{total / 1e6:.0f}M instructions in {binary}\n\n== by line (innermost frame outside the lane arithmetic)")
for k, v in lines.most_common(top):
    print(f"{v / 1e6:8.1f}M {100 * v / total:5.1f}%  {k}")
print("\n== inclusive by function")
for k, v in funcs.most_common(top):
    print(f"{v / 1e6:8.1f}M {100 * v / total:5.1f}%  {k}")
print("\n== opcode mix")
for k, v in ops.most_common(20):
    print(f"{v / 1e6:8.1f}M {100 * v / total:5.1f}%  {k}")
PY
rm -rf "$work"
