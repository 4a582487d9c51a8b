"""Where the instructions go, from a count per instruction address.

    python3 scripts/profile_report.py COSTS BINARY OBJDUMP TOP REPO

COSTS has one `ADDRESS COUNT` pair per line (hexadecimal address, executed
instructions at it). Each address's inline stack comes from `addr2line -i`
(the build's line tables; BINARY must be built with debug information).
Prints the top lines (cost given to the innermost frame in the project's
own files, not the lane arithmetic of lanes.rs / fastmath.rs, which is
everywhere), the inclusive cost per function, and the opcode mix (from
OBJDUMP -d). Shared by scripts/profile.sh (the host, from callgrind) and
scripts/profile_firmware.sh (the Cortex-M4F, from QEMU's execution log).
"""
import collections, re, subprocess, sys

costs, binary, objdump, top, repo = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5].rstrip("/") + "/"
cost = collections.Counter()
for ln in open(costs):
    a, c = ln.split()
    cost[int(a, 16)] += int(c)
opcode = {}
asm = subprocess.run([objdump, "-d", "--no-show-raw-insn", binary], capture_output=True, text=True).stdout
for ln in asm.splitlines():
    m = re.match(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$", ln)
    if m:
        opcode[int(m.group(1), 16)] = m.group(2) + (" ymm" if "ymm" in m.group(3) else "")
addrs = list(cost)
out = []
for i in range(0, len(addrs), 20000):  # the command line's length
    out += subprocess.run(["addr2line", "-a", "-i", "-f", "-C", "-e", binary] + [hex(a) for a in addrs[i:i + 20000]],
                          capture_output=True, text=True).stdout.splitlines()
stacks, cur, i = {}, None, 0
while i < len(out):
    if out[i].startswith("0x"):
        cur = int(out[i], 16); stacks[cur] = []; i += 1
    else:
        stacks[cur].append((out[i], out[i + 1] if i + 1 < len(out) else "")); i += 2
own = lambda loc: loc.startswith(repo)  # the project's files, not the standard library's
lane = ("lanes.rs", "fastmath.rs", "scalar.rs", "trig.rs")
lines, funcs, ops, outside = collections.Counter(), collections.Counter(), collections.Counter(), collections.Counter()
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
    if not names and st:
        # Code outside the project's frames (libraries), by its outermost
        # named frame: macro-made functions (compiler_builtins' memset and
        # memcpy) have `$t` and the like as their outer frames' names.
        name = next((f for f, _ in reversed(st) if not f.startswith("$")), st[0][0])
        outside[re.sub(r"<[^<>]*>", "", name)] += c
total = sum(cost.values())
print(f"\n{total / 1e6:.1f}M instructions in {binary}\n\n== by line (innermost frame outside the lane arithmetic)")
for k, v in lines.most_common(top):
    print(f"{v / 1e6:8.2f}M {100 * v / total:5.1f}%  {k}")
print("\n== inclusive by function")
for k, v in funcs.most_common(top):
    print(f"{v / 1e6:8.2f}M {100 * v / total:5.1f}%  {k}")
print("\n== outside the project's frames (outermost function)")
for k, v in outside.most_common(15):
    print(f"{v / 1e6:8.2f}M {100 * v / total:5.1f}%  {k}")
print("\n== opcode mix")
for k, v in ops.most_common(20):
    print(f"{v / 1e6:8.2f}M {100 * v / total:5.1f}%  {k}")
