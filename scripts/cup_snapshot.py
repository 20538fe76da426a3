#!/usr/bin/env python3
"""Where the water sits in a snapshot of cases/cup2d.toml.

    python3 scripts/cup_snapshot.py OUT/snapshots/particles_NNN.csv [U]

U: the jet speed (100 m/s). Prints the particles behind the cup's arc (more than 0.1 mm
outside it within its angular range, 210-360 degrees about its centre; and how many of them
more than 1 cm) and, of the others below the lip (y < 0.02 m), those slower than 0.3 U and
0.4 U and how many of the slow ones lie above y = 0.01 m. The arc is the case file's: radius
0.04 m about C = R (cos 30, sin 30). Standard library only.
"""
import csv
import math
import sys

R = 0.04
C = (R * math.cos(math.radians(30.0)), R * math.sin(math.radians(30.0)))
LIP_Y = C[1]


def behind(x, y):
    """(outside the arc by more than 0.1 mm within its angular range, distance outside it)."""
    dx, dy = x - C[0], y - C[1]
    angle = math.degrees(math.atan2(dy, dx)) % 360.0
    return 210.0 <= angle <= 360.0 and math.hypot(dx, dy) > R + 1e-4, math.hypot(dx, dy) - R


def main():
    u = float(sys.argv[2]) if len(sys.argv) > 2 else 100.0
    rows = list(csv.DictReader(open(sys.argv[1])))
    out, far, slow3, slow4, high = 0, 0, 0, 0, 0
    for r in rows:
        x, y, s = float(r["x"]), float(r["y"]), float(r["speed"])
        b, depth = behind(x, y)
        if b:
            out += 1
            far += depth > 0.01
            continue
        if y < LIP_Y:
            slow3 += s < 0.3 * u
            slow4 += s < 0.4 * u
            high += s < 0.3 * u and y > 0.01
    print(f"{len(rows)} particles; behind the arc {out} (over 1 cm: {far}); in the cup below "
          f"the lip slower than 0.3 U {slow3}, than 0.4 U {slow4}; slower than 0.3 U above "
          f"y = 0.01 m {high}")


if __name__ == "__main__":
    main()
