#!/usr/bin/env python3
"""The fastest particles of a run's frames, and where given particles came from
(docs/validation.md, "The ACS volume flux in the cup": the bucket's weak spot).

    python3 scripts/fast_particles.py OUT/frames DX U [ID ...]

DX: the particle spacing; U: the reference speed. For every frame (write them often, e.g.
`--set output_interval=0.0001`): how many particles move faster than 1.5 U, and the three
fastest with their speed over U, position / DX, velocity, the particles within 4 DX
(the support of h = 2 DX) and the nearest one's distance / DX, free-surface flag, density and
volume / DX^D. Then, for each ID, its history: frame, speed / U, position / DX, flag,
density, pressure in MPa. Standard library only.
"""
import glob
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from vtu_frame import read  # noqa: E402


def main():
    folder, dx, u = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    wanted = {int(a) for a in sys.argv[4:]}
    history = {k: [] for k in wanted}
    for path in sorted(glob.glob(os.path.join(folder, "frame_*.vtu"))):
        f = read(path)
        ids, pos, vel = [int(v) for v in f["id"]], f["Points"], f["velocity"]
        dim = 3 if any(abs(p[2]) > 0 for p in pos) else 2
        speed = [math.sqrt(sum(c * c for c in v)) for v in vel]
        frame = os.path.basename(path)
        print("%s: %d particles, %d faster than 1.5 U" % (
            frame, len(ids), sum(1 for s in speed if s > 1.5 * u)))
        for i in sorted(range(len(ids)), key=lambda i: -speed[i])[:3]:
            d = [math.dist(pos[i], pos[j]) / dx for j in range(len(ids)) if j != i]
            print("  id %d  %.2f U  at (%s)  v (%s)  %d within 4 DX, nearest %.2f  flag %d  "
                  "rho %.0f  vol %.2f" % (
                      ids[i], speed[i] / u, ", ".join("%.1f" % (c / dx) for c in pos[i][:dim]),
                      ", ".join("%.0f" % c for c in vel[i][:dim]), sum(1 for x in d if x < 4),
                      min(d, default=0.0), int(f["free_surface"][i]), f["density"][i],
                      f["volume"][i] / dx ** dim))
        for i, k in enumerate(ids):
            if k in history:
                history[k].append("%s  %.2f U  (%s)  flag %d  rho %.0f  p %.2f MPa" % (
                    frame, speed[i] / u, ", ".join("%.1f" % (c / dx) for c in pos[i][:dim]),
                    int(f["free_surface"][i]), f["density"][i], f["pressure"][i] / 1e6))
    for k in sorted(history):
        print("history of id %d:" % k)
        for line in history[k]:
            print("  " + line)


if __name__ == "__main__":
    main()
