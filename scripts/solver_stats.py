#!/usr/bin/env python3
"""The shifting's linear solves in a run, from its series.csv.

    python3 scripts/solver_stats.py OUT [OUT ...]

For each output folder: the series rows (one every `series_every` steps) in which the step
shifted, the Newton iterations per such row, BiCGSTAB iterations per Newton iteration, how
many rows had a solve that did not reach the tolerance (`solver_failures` > 0), the median and
largest relative residual (`bicgstab_residual`, the step's last solve), the median of
L-inf(grad C) after the step over before it, and the shifting's seconds per row. A row
describes its own step only, so these are samples of the run, not sums. Standard library only.

Where `series.csv` has them (runs since 2026-12-24), a second table: the shifting rows with a
step undone (`rejected_steps` > 0), and where the particle that sets L-inf(grad C) after the
step sits (`linf_theta`: 1 within half a kernel radius of a free surface, between 0 and 1 in
the ramp out to a kernel radius, 0 in the bulk or without a free surface).

Where the run wrote snapshots (case key `snapshots`), a third table: per snapshot the count and
the median and 90th percentile of h|grad C| of the particles that the output's detection
marks interior (`free_surface` 0) and second layer (1).
"""
import functools
import glob
import csv
import os
import sys


@functools.lru_cache(maxsize=None)
def series(d):
    """The rows of `d/series.csv` (read once for both tables)."""
    return list(csv.DictReader(open(os.path.join(d, "series.csv"))))


def median(v):
    v = sorted(v)
    return v[len(v) // 2] if v else float("nan")


def main(folders):
    print("| run | shifting rows | Newton / row | BiCGSTAB / Newton | rows unconverged | residual median / max | L∞ after / before, median | shifting s / row |")
    print("|---|---|---|---|---|---|---|---|")
    for d in folders:
        rows = series(d)
        if not rows or "newton_iterations" not in rows[0]:
            print(f"| {os.path.basename(os.path.normpath(d))} | no shifting | | | | | | |")
            continue
        act = [r for r in rows if float(r["newton_iterations"]) > 0]
        newton = sum(float(r["newton_iterations"]) for r in act)
        bicg = sum(float(r["bicgstab_iterations"]) for r in act)
        failed = sum(1 for r in act if float(r["solver_failures"]) > 0)
        res = [float(r["bicgstab_residual"]) for r in act]
        ratio = [
            float(r["linf_gradc_after"]) / float(r["linf_gradc_before"])
            for r in act
            if float(r["linf_gradc_before"]) > 0
        ]
        secs = sum(float(r["shifting_step_seconds"]) for r in act)
        n = max(1, len(act))
        print(
            f"| {os.path.basename(os.path.normpath(d))} | {len(act)} of {len(rows)} | {newton / n:.2f} | "
            f"{bicg / max(1.0, newton):.1f} | {failed} | {median(res):.3g} / {max(res, default=0):.3g} | "
            f"{median(ratio):.3f} | {secs / n:.3f} |"
        )


def layers(folders):
    runs = []
    for d in folders:
        rows = series(d)
        if rows and "linf_theta" in rows[0]:
            runs.append((d, [r for r in rows if float(r["newton_iterations"]) > 0]))
    if not runs:
        return
    print()
    print("| run | shifting rows | a step undone | L∞ set at θ = 1 | at 0 < θ < 1 | at θ = 0 |")
    print("|---|---|---|---|---|---|")
    for d, act in runs:
        theta = [float(r["linf_theta"]) for r in act]
        undone = sum(1 for r in act if float(r["rejected_steps"]) > 0)
        print(
            f"| {os.path.basename(os.path.normpath(d))} | {len(act)} | {undone} | "
            f"{sum(1 for t in theta if t >= 1.0)} | {sum(1 for t in theta if 0.0 < t < 1.0)} | "
            f"{sum(1 for t in theta if t == 0.0)} |"
        )


def pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(q * len(v)))] if v else float("nan")


def snapshots(folders):
    lines = []
    for d in folders:
        for f in sorted(glob.glob(os.path.join(d, "snapshots", "particles_*.csv"))):
            rows = list(csv.DictReader(open(f)))
            cells = []
            for flag in ("0", "1"):
                v = [float(r["h_grad_c"]) for r in rows if r["free_surface"] == flag]
                cells.append(f"{len(v)} | {pct(v, 0.5):.3f} | {pct(v, 0.9):.3f}")
            name = os.path.basename(os.path.normpath(d))
            lines.append(f"| {name} | {os.path.basename(f)} | {len(rows)} | " + " | ".join(cells) + " |")
    if lines:
        print()
        print("| run | snapshot | particles | interior | median | 90 % | second layer | median | 90 % |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        print("\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
    layers(sys.argv[1:])
    snapshots(sys.argv[1:])
