#!/usr/bin/env python3
"""Share of `perf record` samples by alesph function, inlined closures resolved to their
outermost alesph source function with addr2line (rayon's `call_mut` wrappers hide them in
`perf report`). The machine here exposes no hardware counters, so record with cpu-clock:

    perf record -e cpu-clock -F 499 -o /tmp/perf.data \
        target/release/alesph run cases/tgv2d.toml --set t_end=0.5 --no-frames --threads 2
    python3 scripts/perf_by_function.py /tmp/perf.data target/release/alesph [ROWS]

BINARY is the file that was recorded (a copy of it where it was rebuilt since: the samples of
the recorded program named `alesph` are resolved in it).

Samples outside the binary (kernel, libc) are left out of the count.
"""
import collections
import re
import subprocess
import sys


def main():
    data, binary = sys.argv[1], sys.argv[2]
    rows = int(sys.argv[3]) if len(sys.argv) > 3 else 25
    script = subprocess.run(
        ["perf", "script", "-i", data, "-G", "-F", "ip,dso", "--show-mmap-events"],
        capture_output=True, text=True, check=True).stdout
    # The binary's executable mapping: runtime address -> file offset -> virtual address.
    base = None
    ips = []
    for line in script.splitlines():
        m = re.search(r"\[(0x[0-9a-f]+)\((0x[0-9a-f]+)\) @ (0x[0-9a-f]+) .*r-xp (\S+)", line)
        if m and m.group(4).endswith("/alesph"):
            base = (int(m.group(1), 16), int(m.group(3), 16))
            continue
        parts = line.split()
        if len(parts) == 2 and parts[1].strip("()").endswith("/alesph"):
            ips.append(int(parts[0], 16))
    if base is None:
        sys.exit("no executable mapping of the binary in the recording")
    # File offset to virtual address from the program headers (the executable segment).
    heads = subprocess.run(["readelf", "-lW", binary], capture_output=True, text=True,
                           check=True).stdout
    shift = 0
    for line in heads.splitlines():
        f = line.split()
        if f and f[0] == "LOAD" and "E" in f[6:-1]:
            shift = int(f[2], 16) - int(f[1], 16)
    start, offset = base
    counts = collections.Counter(ip - start + offset + shift for ip in ips)
    addrs = list(counts)
    out = subprocess.run(["addr2line", "-a", "-f", "-i", "-C", "-e", binary],
                         input="".join(f"{a:#x}\n" for a in addrs),
                         capture_output=True, text=True, check=True).stdout.splitlines()
    chains, cur, k = {}, None, 0
    while k < len(out):
        if re.fullmatch(r"0x[0-9a-f]{16}", out[k]):
            cur = int(out[k], 16)
            chains[cur] = []
            k += 1
        elif k + 1 < len(out):
            chains[cur].append((out[k], out[k + 1]))
            k += 2
        else:
            k += 1
    by_fn = collections.Counter()
    for a, n in counts.items():
        ours = [(fn, loc) for fn, loc in chains.get(a, []) if "/crates/" in loc]
        key = "other" if not ours else \
            f"{ours[-1][1].split('/crates/')[-1].split(':')[0]}  {ours[-1][0][:80]}"
        by_fn[key] += n
    total = sum(counts.values())
    for key, n in by_fn.most_common(rows):
        print(f"{100 * n / total:6.2f} %  {key}")


if __name__ == "__main__":
    main()
