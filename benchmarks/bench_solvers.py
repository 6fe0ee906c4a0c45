"""Newton's linear solve: Schur block elimination (reusing the slab factors) against the plain
monolithic MUMPS LU, on the same scene and mesh.

Prints, for each solver: the set-up time (mesh, slab factorisation, compliance), the stepping
time, steps, Newton iterations, the time per Newton iteration, and the largest difference of
the two series (they must agree to round-off).

    python benchmarks/bench_solvers.py [--scene single-phase] [--set numerics.h_surface=0.1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from femcell import Model, load_scene
from femcell.stepping.engine import Stepper  # the step engine itself: internal


def timed_run(scene):
    t0 = time.perf_counter()
    model = Model.from_scene(scene, cache_dir=None)
    setup = time.perf_counter() - t0
    stepper = Stepper(model)
    stepper.start()
    t0 = time.perf_counter()
    result = stepper.run()
    stepping = time.perf_counter() - t0
    its = int(result.series["its"].sum())
    return dict(
        setup=setup,
        stepping=stepping,
        steps=result.steps,
        its=its,
        outcome=result.outcome,
        series=result.series,
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="single-phase")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument(
        "--solvers", default="schur,schur-kept,lu", help="comma-separated, compared with the first"
    )
    args = ap.parse_args(argv)
    rows = {}
    for solver in args.solvers.split(","):
        scene = load_scene(args.scene, [*args.set, f"numerics.solver='{solver}'"])
        rows[solver] = timed_run(scene)
    print(f"{args.scene} {' '.join(args.set)}")
    print(
        f"{'solver':8s} {'setup s':>8s} {'stepping s':>11s} {'steps':>6s} {'newton':>7s}"
        f" {'ms/newton':>10s}  outcome"
    )
    for solver, r in rows.items():
        print(
            f"{solver:8s} {r['setup']:8.2f} {r['stepping']:11.2f} {r['steps']:6d} {r['its']:7d}"
            f" {1e3 * r['stepping'] / max(r['its'], 1):10.1f}  {r['outcome']}"
        )
    names = list(rows)
    b = rows[names[0]]["series"]
    for other in names[1:]:
        a = rows[other]["series"]
        if a["t"].size == b["t"].size:
            diff = max(
                np.abs(a[k] - b[k]).max() / max(np.abs(b[k]).max(), 1e-300)
                for k in ("t", "p_b", "b_min", "R", "Q")
            )
            print(f"{other} vs {names[0]}: largest relative difference of the series {diff:.1e}")
        else:
            print(f"{other} vs {names[0]}: different steps (they should not)")
    return rows


if __name__ == "__main__":
    main()
