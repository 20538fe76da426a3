#!/usr/bin/env python3
"""A run's extremes from its series (docs/validation.md, "The ACS volume flux in the cup").

    python3 scripts/series_extremes.py OUT/series.csv DX U [FROM]

DX: the particle spacing; U: the reference speed; FROM: the time from which `max_speed` is
summarised (default: half the run's last time). Prints the range of `volume_min` and
`volume_max` over DX^D over the whole run, the median and peak of `max_speed` / U from FROM
and when the peak came, and the last row's `wall_returns` and `shift_holds` where written.
Standard library only.
"""
import csv
import sys


def main():
    path, dx, u = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    rows = list(csv.DictReader(open(path)))
    head = rows[0].keys()
    dim = 3 if "momentum_z" in head else 2
    cell = dx ** dim
    t_last = float(rows[-1]["t"])
    start = float(sys.argv[4]) if len(sys.argv) > 4 else 0.5 * t_last
    vmin = min(float(r["volume_min"]) for r in rows) / cell
    vmax = max(float(r["volume_max"]) for r in rows) / cell
    late = [(float(r["max_speed"]) / u, float(r["t"])) for r in rows if float(r["t"]) >= start]
    speeds = sorted(s for s, _ in late)
    peak = max(late)
    print(f"to t = {t_last:.6g}: volumes {vmin:.4f}-{vmax:.2f} DX^{dim}")
    print(f"max_speed / U from t = {start:.6g}: median {speeds[len(speeds) // 2]:.2f}, "
          f"peak {peak[0]:.2f} at t = {peak[1]:.6g}")
    for k in ("wall_returns", "shift_holds"):
        if k in head:
            print(f"{k} {float(rows[-1][k]):.0f}")


if __name__ == "__main__":
    main()
