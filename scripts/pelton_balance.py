#!/usr/bin/env python3
"""Momentum account of a Pelton run along the jet (-z), window by window.

    python3 scripts/pelton_balance.py OUT/series.csv [U] [WINDOW] [START] [AXIS]

U: the jet speed (19.61 m/s, cases/pelton.toml); WINDOW: the window length in seconds (0.004);
START: the first window's start in seconds (0); AXIS: the axis the jet runs down (z; y for the
2D cup of cases/cup2d.toml).
The same account as `alesph validate pelton-maps` (crates/alesph-validate/src/pelton_maps.rs,
`momentum_balance`) over consecutive windows, each over m_dot U (m_dot the mass in per second
over the window): the bucket force (mean of the sampled wall force), the balance (momentum
in - out - change held, less the inlet face's push), the momentum out, the change held, the
mean velocity along the jet of the water leaving over U, the norm of its mean velocity over U
(all components: a lower bound of its mean speed, which water leaving in different directions
lowers), and the mass leaving over the mass entering. A jet turned fully back in steady state gives 2 for both forces, -1 for the exit
velocity and 1 for the mass ratio. Standard library only.
"""
import csv
import sys


def main():
    rows = list(csv.DictReader(open(sys.argv[1])))
    u = float(sys.argv[2]) if len(sys.argv) > 2 else 19.61
    width = float(sys.argv[3]) if len(sys.argv) > 3 else 0.004
    ax = sys.argv[5] if len(sys.argv) > 5 else "z"
    outs = [k for k in ("momentum_out_x", "momentum_out_y", "momentum_out_z") if k in rows[0]]
    col = {k: [float(r[k]) for r in rows] for k in (
        "t", "momentum_" + ax, "momentum_in_" + ax, "momentum_out_" + ax, "mass_in", "mass_out",
        "force_" + ax + "_bucket", "force_" + ax + "_nozzle", *outs)}
    t = col["t"]
    print("window ms      bucket  balance    out    held   exit/U  speed/U  out/in")
    w0 = float(sys.argv[4]) if len(sys.argv) > 4 else 0.0
    while w0 + width <= t[-1] + 1e-12:
        idx = [i for i in range(len(t)) if w0 <= t[i] <= w0 + width]
        w0 += width
        if len(idx) < 2:
            continue
        a, b = idx[0], idx[-1]
        span = t[b] - t[a]
        d = lambda k: col[k][b] - col[k][a]
        mean = lambda k: sum(col[k][i] for i in idx) / len(idx)
        mdot = d("mass_in") / span
        if mdot <= 0.0:
            continue
        scale = mdot * u
        inflow = -d("momentum_in_" + ax) / span
        out, held = -d("momentum_out_" + ax) / span, -d("momentum_" + ax) / span
        face = -mean("force_" + ax + "_nozzle")
        mout = d("mass_out")
        nan = float("nan")
        exit_u = (-d("momentum_out_" + ax) / mout / u) if mout > 0 else nan
        speed = (sum(d(k) ** 2 for k in outs) ** 0.5 / mout / u) if mout > 0 else nan
        print(f"[{(w0 - width) * 1e3:4.0f}, {w0 * 1e3:4.0f}]  "
              f"{-mean('force_' + ax + '_bucket') / scale:7.3f}  "
              f"{(inflow - out - held - face) / scale:7.3f}  {out / scale:6.3f}  {held / scale:6.3f}  "
              f"{exit_u:7.3f}  {speed:7.3f}  {mout / d('mass_in'):6.3f}")


if __name__ == "__main__":
    main()
