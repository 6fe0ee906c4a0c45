"""Cost of a time step against the number of unknowns, and peak memory, over mesh sizes.

For each ``--h`` (numerics.h_surface; h_rim follows it) the scene runs in a fresh interpreter
with a fixed step (dt_initial = dt_max = ``--dt``, a step_tol no step fails) to ``--t-end``,
so every mesh takes the same steps and the cost of a step is comparable. The table gives the
film nodes N, slab dofs, steps, Newton iterations, the CPU seconds of the stepping per step
and per Newton iteration, the CPU time of one back-substitution with the stored slab factors
(median of 20), a Newton iteration's CPU time in back-substitutions, the model build CPU
time and the child's peak resident memory (``ru_maxrss``). Last, the log-log slope of the
CPU cost per step (and per Newton iteration) against the slab dofs and against N, fitted
over all sizes (least squares) and between neighbours. CPU seconds (``time.process_time``
in the child) are what compares on a shared machine; the load average is printed.

    python benchmarks/cost_scaling.py --scene two-phase --h 0.2 --h 0.1 --h 0.05 \\
        [--integrator bdf2] [--dt 0.05] [--t-end 1]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
_DRIVER = r"""
import json, resource, statistics, sys, time
c0 = time.process_time()
import femcell
from femcell import Model
from femcell.stepping.engine import Stepper  # the step engine itself: internal
scene = femcell.load_scene(sys.argv[1], json.loads(sys.argv[2]))
model = Model.from_scene(scene, cache_dir=sys.argv[3])
stepper = Stepper(model)
stepper.start()
c1, w1 = time.process_time(), time.perf_counter()
result = stepper.run()
c2, w2 = time.process_time(), time.perf_counter()
slab = model.slab
b, x = slab.create_vector(), slab.create_vector()
b.setRandom()
times = []
for _ in range(20):  # CPU time: on a loaded machine the wall time of 1 ms means nothing
    t0 = time.process_time()
    slab.solve(b, x)
    times.append(time.process_time() - t0)
print(json.dumps(dict(N=model.film.N, dofs=slab.num_dofs, steps=result.steps,
    its=int(result.series["its"].sum()), build_cpu=c1 - c0, step_cpu=c2 - c1,
    step_wall=w2 - w1, backsub_ms=1e3 * statistics.median(times), outcome=result.outcome,
    peak_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)))
"""


def run_size(args, h: float) -> dict:
    sets = [
        f"numerics.integrator='{args.integrator}'",
        f"numerics.h_surface={h}",
        f"numerics.dt_initial={args.dt}",
        f"numerics.dt_max={args.dt}",
        "numerics.step_tol=1e3",  # fixed steps: no step is rejected by its error estimate
        f"stopping.t_end={args.t_end}",
        *args.set,
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    cmd = [sys.executable, "-c", _DRIVER, args.scene, json.dumps(sets), args.cache]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["h"] = h
    return row


def slopes(x: np.ndarray, y: np.ndarray) -> tuple[float, list[float]]:
    """Least-squares log-log slope over all points, and the slopes between neighbours."""
    lx, ly = np.log(x), np.log(y)
    fit = float(np.polyfit(lx, ly, 1)[0])
    return fit, [float(s) for s in np.diff(ly) / np.diff(lx)]


def report(args, rows: list[dict]) -> None:
    load = os.getloadavg()
    print(
        f"{args.scene} ({args.integrator}), fixed dt {args.dt} to t = {args.t_end};"
        f" load average after {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}"
    )
    print(
        f"{'h':>6s} {'N':>5s} {'dofs':>7s} {'steps':>5s} {'newton':>6s} {'CPU s/step':>10s}"
        f" {'CPU s/newton':>12s} {'wall s/step':>11s} {'backsub ms':>10s} {'newton/bs':>9s}"
        f" {'build CPU s':>11s}"
        f" {'peak MB':>7s}  outcome"
    )
    for r in rows:
        print(
            f"{r['h']:6.3g} {r['N']:5d} {r['dofs']:7d} {r['steps']:5d} {r['its']:6d}"
            f" {r['step_cpu'] / r['steps']:10.3f} {r['step_cpu'] / r['its']:12.4f}"
            f" {r['step_wall'] / r['steps']:11.3f} {r['backsub_ms']:10.2f}"
            f" {1e3 * r['step_cpu'] / r['its'] / r['backsub_ms']:9.1f}"
            f" {r['build_cpu']:11.2f} {r['peak_mb']:7.0f}  {r['outcome']}"
        )
    per_step = np.array([r["step_cpu"] / r["steps"] for r in rows])
    per_its = np.array([r["step_cpu"] / r["its"] for r in rows])
    for name in ("dofs", "N"):
        x = np.array([r[name] for r in rows], float)
        for what, y in (("step", per_step), ("Newton iteration", per_its)):
            fit, local = slopes(x, y)
            steps = ", ".join(f"{s:.2f}" for s in local)
            print(f"log-log slope of CPU s per {what} against {name}: {fit:.2f} ({steps})")
    fit, local = slopes(np.array([r["dofs"] for r in rows], float), [r["peak_mb"] for r in rows])
    print(f"log-log slope of peak MB against dofs: {fit:.2f}")


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="two-phase")
    ap.add_argument("--h", action="append", type=float, default=[])
    ap.add_argument("--integrator", choices=("be", "bdf2"), default="be")
    ap.add_argument("--dt", type=float, default=0.05)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--cache", default=str(ROOT / "meshes"))
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    sizes = sorted(args.h or [0.2, 0.1, 0.05], reverse=True)
    print(f"load average before: {os.getloadavg()}", file=sys.stderr)
    rows = []
    for h in sizes:
        rows.append(run_size(args, h))
        print(f"  ran h {h}: {rows[-1]['step_cpu']:.1f} CPU s stepping", file=sys.stderr)
    report(args, rows)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return rows


if __name__ == "__main__":
    main()
