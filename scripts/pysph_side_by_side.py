#!/usr/bin/env python3
"""Viscous Taylor–Green vortex, alesph against PySPH, side by side on one machine.

The comparison of the speed issue (goal 2): Re = 100, Δ/L = 0.01 (nx = 100), to tU/L = 1,
2 threads each. PySPH runs its own example with the EDAC scheme,

    python -m pysph.examples.taylor_green --scheme edac --nx 100 --re 100 --tf 1.0 --openmp

with OMP_NUM_THREADS=2, after a short warm-up run that compiles its kernels (its first run
spends about 15 s in the compiler, which a user pays once). alesph runs `cases/tgv2d.toml` with
`re = 100` (L-NIIPS + ACS, the case's scheme) at each CFL number asked for. The runs alternate,
one after the other, never side by side: two runs sharing the 2 cores would spoil both timings.

Both are timed as a user waits for them: the wall time of the whole process. Both are scored by
alesph's L2(u), the RMS error of the x velocity over the analytic maximum speed at the end
(`crates/alesph/src/cases/taylor_green.rs`); for PySPH it is computed from its last output
file against its own exact solution (`pysph.examples.taylor_green.exact_solution`).

PySPH 1.0b2 installs in a virtual environment (a few minutes; it compiles Cython):

    python3 scripts/pysph_side_by_side.py --install --venv /tmp/pysph-venv

Then, from the repository root, after `cargo build --release -p alesph-cli`:

    python3 scripts/pysph_side_by_side.py --venv /tmp/pysph-venv --rounds 2 --cfl 0.2 0.4 \
        --pysph-timestep 0.000454545 0.00075

It prints a Markdown table and writes OUT/side_by_side.csv (one row per run) and
OUT/side_by_side.md. The machine should be idle: the other runnable tasks are counted before each
run, and a run that started with more than 0.5 of them on average is marked contended.
"""

import argparse
import csv
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

PYSPH_VERSION = "1.0b2"

# Computed inside PySPH's environment: its reader and its exact solution, our L2(u).
PYSPH_L2U = r"""
import glob, json, sys
import numpy as np
from pysph.solver.utils import load
from pysph.examples.taylor_green import exact_solution
files = sorted(glob.glob(sys.argv[1] + '/taylor_green_*.npz'))
data = load(files[-1])
fluid = data['arrays']['fluid']
t = float(data['solver_data']['t'])
re_ = float(sys.argv[2])
b = -8.0 * np.pi ** 2 / re_
u, v, p = exact_solution(1.0, b, t, fluid.x, fluid.y)
u_max = np.exp(b * t)
print(json.dumps({'t': t, 'particles': int(len(fluid.x)),
                  'l2_u': float(np.sqrt(np.mean((fluid.u - u) ** 2)) / u_max)}))
"""


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def runnable_others():
    """Mean count of other runnable tasks over a second, sampled from /proc/loadavg.

    The load average lags by minutes (it still shows the run before); the instantaneous count
    of runnable tasks, less this process, tells whether something else holds the cores.
    """
    counts = []
    for _ in range(10):
        counts.append(int(Path("/proc/loadavg").read_text().split()[3].split("/")[0]) - 1)
        time.sleep(0.1)
    return statistics.mean(counts)


def timed(cmd, env=None, log=None, may_fail=False):
    load = runnable_others()
    start = time.perf_counter()
    with open(log, "w") if log else open(os.devnull, "w") as out:
        rc = subprocess.run(cmd, env=env, stdout=out, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - start
    if rc != 0 and not may_fail:
        sys.exit(f"failed (rc {rc}): {' '.join(map(str, cmd))}; see {log}")
    return wall, load, rc


def pysph_env(threads):
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = str(threads)
    env["MPLBACKEND"] = "Agg"
    return env


def pysph_cmd(python, tf, out_dir, args, timestep=None):
    cmd = [python, "-m", "pysph.examples.taylor_green", "--scheme", "edac",
           "--nx", str(args.nx), "--re", str(args.re), "--tf", str(tf), "--openmp",
           "-d", str(out_dir)]
    if timestep is not None:
        cmd += ["--timestep", str(timestep)]
    return cmd


def run_pysph(python, out_dir, args, log, timestep=None):
    cmd = pysph_cmd(python, args.tf, out_dir, args, timestep)
    # Its post-processing needs the run to have reached the end; a larger step may blow up.
    wall, load, rc = timed(cmd, pysph_env(args.threads), log, may_fail=timestep is not None)
    took = re.search(r"Run took: ([0-9.]+) secs", Path(log).read_text())
    probe = subprocess.run([python, "-c", PYSPH_L2U, str(out_dir), str(args.re)],
                           capture_output=True, text=True)
    # A run that blew up (PySPH stopped with an error before the end) scores NaN.
    res = json.loads(probe.stdout) if probe.returncode == 0 else {"t": 0.0}
    reached = rc == 0 and res["t"] >= args.tf * (1.0 - 1e-9)
    l2u = res["l2_u"] if reached else float("nan")
    setting = "its own step" if timestep is None else f"--timestep {timestep}"
    return {"code": f"PySPH {PYSPH_VERSION} EDAC", "setting": setting,
            "wall_s": wall, "solver_s": float(took.group(1)) if took else float("nan"),
            "l2_u": l2u, "load": load}


def run_alesph(binary, cfl, out_dir, args, log):
    cmd = [binary, "run", args.case, "--set", f"re={args.re}", "--set", f"dx={1.0 / args.nx}",
           "--set", f"t_end={args.tf}", "--set", f"cfl={cfl}", "--no-frames",
           "--threads", str(args.threads), "--out", str(out_dir)]
    wall, load, _ = timed(cmd, None, log)
    summary = json.loads((Path(out_dir) / "summary.json").read_text())
    return {"code": "alesph L-NIIPS + ACS", "setting": f"cfl = {cfl}", "wall_s": wall,
            "solver_s": summary["wall_seconds"], "l2_u": summary["metrics"]["l2_u"],
            "t_end": summary["t_end"], "load": load, "steps": summary["steps"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--venv", required=True, help="PySPH's virtual environment")
    ap.add_argument("--install", action="store_true",
                    help=f"create VENV with pysph=={PYSPH_VERSION} and matplotlib, then stop")
    ap.add_argument("--alesph", default="target/release/alesph", help="alesph binary")
    ap.add_argument("--case", default="cases/tgv2d.toml")
    ap.add_argument("--cfl", type=float, nargs="+", default=[0.2, 0.4],
                    help="alesph CFL numbers to run (the case's is 0.2, the paper's)")
    ap.add_argument("--pysph-timestep", type=float, nargs="*", default=[],
                    help="PySPH runs at these fixed steps as well (its own: 0.25 h/(c0 + U))")
    ap.add_argument("--rounds", type=int, default=2, help="alternations of the runs")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--nx", type=int, default=100)
    ap.add_argument("--re", type=float, default=100.0)
    ap.add_argument("--tf", type=float, default=1.0)
    ap.add_argument("--out", default="runs/pysph-side-by-side")
    args = ap.parse_args()

    venv = Path(args.venv)
    python = str(venv / "bin" / "python")
    if args.install:
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([python, "-m", "pip", "install", "--upgrade", "pip", "setuptools",
                        "wheel"], check=True)
        subprocess.run([python, "-m", "pip", "install", f"pysph=={PYSPH_VERSION}",
                        "matplotlib"], check=True)
        return
    if not Path(python).exists():
        sys.exit(f"{python}: no such interpreter; create it with "
                 f"`python3 {sys.argv[0]} --install --venv {venv}`")
    if not Path(args.alesph).exists():
        sys.exit(f"{args.alesph}: no such binary; build it with "
                 "`cargo build --release -p alesph-cli`")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print("PySPH warm-up (compiles its kernels) ...", file=sys.stderr)
    warm = pysph_cmd(python, 0.01, out / "pysph-warm", args)
    timed(warm, pysph_env(args.threads), out / "pysph-warm.log")

    rows = []
    for k in range(args.rounds):
        row = run_pysph(python, out / f"pysph-{k}", args, out / f"pysph-{k}.log")
        rows.append(dict(row, round=k))
        print(f"round {k}: PySPH {row['wall_s']:.1f} s, L2(u) {row['l2_u']:.4g}", file=sys.stderr)
        for j, dt in enumerate(args.pysph_timestep):
            row = run_pysph(python, out / f"pysph-dt{j}-{k}", args, out / f"pysph-dt{j}-{k}.log",
                            dt)
            rows.append(dict(row, round=k))
            print(f"round {k}: PySPH dt {dt} {row['wall_s']:.1f} s, L2(u) {row['l2_u']:.4g}",
                  file=sys.stderr)
        for cfl in args.cfl:
            row = run_alesph(args.alesph, cfl, out / f"alesph-cfl{cfl}-{k}", args,
                             out / f"alesph-cfl{cfl}-{k}.log")
            rows.append(dict(row, round=k))
            print(f"round {k}: alesph cfl {cfl} {row['wall_s']:.1f} s, L2(u) {row['l2_u']:.4g}",
                  file=sys.stderr)

    fields = ["round", "code", "setting", "wall_s", "solver_s", "l2_u", "load", "steps"]
    with open(out / "side_by_side.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)

    groups = {}
    for r in rows:
        groups.setdefault((r["code"], r["setting"]), []).append(r)
    pysph = statistics.median(r["wall_s"] for r in rows
                              if r["code"].startswith("PySPH") and r["setting"] == "its own step")
    lines = [
        f"Viscous TGV, Re = {args.re:g}, nx = {args.nx}, to tU/L = {args.tf:g}, "
        f"{args.threads} threads, {cpu_model()}, {time.strftime('%Y-%m-%d')}; "
        f"{args.rounds} rounds, alternated; wall time of the whole process.",
        "",
        "| code | setting | wall s (each round) | median wall s | PySPH (its own step) / this "
        "| L2(u) |",
        "|---|---|---|---|---|---|",
    ]
    for (code, setting), rs in groups.items():
        walls = [r["wall_s"] for r in rs]
        marks = ["" if r["load"] < 0.5 else " (contended)" for r in rs]
        med = statistics.median(walls)
        lines.append(f"| {code} | {setting} | "
                     + ", ".join(f"{w:.1f}{m}" for w, m in zip(walls, marks))
                     + f" | {med:.1f} | {pysph / med:.2f} | {rs[-1]['l2_u']:.4f} |")
    table = "\n".join(lines) + "\n"
    (out / "side_by_side.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()
