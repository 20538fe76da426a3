#!/usr/bin/env python3
"""The shifting's linear solves in a run, from its series.csv.

    python3 scripts/solver_stats.py OUT [OUT ...]

For each output folder: the series rows (one every `series_every` steps) in which the step
shifted, the Newton iterations per such row, BiCGSTAB iterations per Newton iteration, how
many rows had a solve that did not reach the tolerance (`solver_failures` > 0), the median and
largest relative residual (`bicgstab_residual`, the step's last solve), the median of
L-inf(grad C) after the step over before it, and the shifting's seconds per row. A row
describes its own step only, so these are samples of the run, not sums. Standard library only.
"""
import csv
import os
import sys


def median(v):
    v = sorted(v)
    return v[len(v) // 2] if v else float("nan")


def main(folders):
    print("| run | shifting rows | Newton / row | BiCGSTAB / Newton | rows unconverged | residual median / max | L∞ after / before, median | shifting s / row |")
    print("|---|---|---|---|---|---|---|---|")
    for d in folders:
        rows = list(csv.DictReader(open(os.path.join(d, "series.csv"))))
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


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
