#!/usr/bin/env python3
"""Where the extreme particle volumes of a frame sit (docs/validation.md, "The ACS volume flux
in the cup").

    python3 scripts/frame_volumes.py OUT/frames/frame_K.vtu DX [LO HI]

DX: the particle spacing; LO, HI: the band of volumes over DX^D counted as ordinary (0.5, 2).
The walls are read from the frame's sibling walls_K.vtu. Prints, per free-surface flag
(0 interior, 1 second layer, 2 surface), the count, the volume range and how many fall outside
the band; then every particle outside it with its flag, distance to the nearest wall element
and h|grad C|; and the fastest particle. Standard library only.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from vtu_frame import read  # noqa: E402


def main():
    path, dx = sys.argv[1], float(sys.argv[2])
    lo, hi = (float(sys.argv[3]), float(sys.argv[4])) if len(sys.argv) > 4 else (0.5, 2.0)
    f = read(path)
    walls = read(path.replace("frame_", "walls_"))["Points"]
    dim = 3 if any(abs(p[2]) > 0 for p in f["Points"]) else 2
    cell = dx ** dim
    n = len(f["id"])
    vol = [v / cell for v in f["volume"]]
    flag = [int(x) for x in f["free_surface"]]
    for k, name in enumerate(["interior", "second layer", "surface"]):
        idx = [i for i in range(n) if flag[i] == k]
        if idx:
            vs = sorted(vol[i] for i in idx)
            out = sum(1 for v in vs if not lo <= v <= hi)
            print(f"{name}: {len(idx)} particles, volumes {vs[0]:.3f}-{vs[-1]:.2f}, {out} outside")
    print("outside [%g, %g]: volume, flag, wall distance / DX, h|grad C|, position / DX" % (lo, hi))
    for i in sorted((i for i in range(n) if not lo <= vol[i] <= hi), key=lambda i: vol[i]):
        p = f["Points"][i]
        d = min(math.dist(p, q) for q in walls) / dx if walls else float("nan")
        print("  %.2f  %d  %.2f  %.3f  (%s)" % (vol[i], flag[i], d, f["h_grad_c"][i],
                                              ", ".join("%.1f" % (c / dx) for c in p[:dim])))
    speed = [math.sqrt(sum(c * c for c in v)) for v in f["velocity"]]
    i = max(range(n), key=lambda i: speed[i])
    print("fastest: id %d, %.4g m/s, velocity (%s)" % (
        int(f["id"][i]), speed[i], ", ".join("%.4g" % c for c in f["velocity"][i][:dim])))


if __name__ == "__main__":
    main()
