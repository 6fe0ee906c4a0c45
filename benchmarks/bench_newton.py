"""Cost of one Newton iteration in units of one slab back-substitution, per linear solver.

For each ``--solver`` (runs alternated ``--repeat`` times, so that the machine's load affects
all alike) the scene is stepped to its end; the table gives the stepping wall and CPU time,
Newton iterations, dense Schur factorisations and GMRES iterations (``schur-kept``), the time
of one back-substitution with the stored slab factors (median wall time of 20, and their mean
CPU time, timed in the same process), and the ratio of the two: stepping wall time per Newton
iteration over the back-substitution's wall time, and the same in CPU time (on a loaded machine
the wall ratio is inflated by whatever else runs; the CPU ratio is not). The series of every
solver is compared with the first's.

    python benchmarks/bench_newton.py --scene two-phase --solver schur --solver schur-kept
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from femcell import Model, load_scene
from femcell.stepping.engine import Stepper  # the step engine itself: internal


def back_substitution_s(slab, repeat: int = 20) -> tuple[float, float]:
    """(median wall time, mean CPU time) of one slab solve with the stored factors."""
    b, x = slab.create_vector(), slab.create_vector()
    b.setRandom()
    times = []
    c0 = time.process_time()
    for _ in range(repeat):
        t0 = time.perf_counter()
        slab.solve(b, x)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), (time.process_time() - c0) / repeat


def measure(scene_name: str, solver: str, sets: list[str]) -> dict:
    scene = load_scene(scene_name, [*sets, f"numerics.solver='{solver}'"])
    model = Model.from_scene(scene, cache_dir=None)
    stepper = Stepper(model)
    stepper.start()
    w0, c0 = time.perf_counter(), time.process_time()
    result = stepper.run()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    solve = model.problem.linear_solve
    its = int(result.series["its"].sum())
    backsub, backsub_cpu = back_substitution_s(model.slab)
    return dict(
        solver=solver,
        wall=wall,
        cpu=cpu,
        steps=result.steps,
        its=its,
        lu=getattr(solve, "refreshes", its),
        gmres=getattr(solve, "inner_its", 0),
        backsub_ms=1e3 * backsub,
        backsub_cpu_ms=1e3 * backsub_cpu,
        ratio=wall / its / backsub,
        ratio_cpu=cpu / its / backsub_cpu,
        series=result.series,
        N=model.film.N,
        dofs=model.slab.num_dofs,
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="two-phase")
    ap.add_argument("--solver", action="append", default=[])
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)
    solvers = args.solver or ["schur", "schur-kept"]
    rows = [measure(args.scene, s, args.set) for _ in range(args.repeat) for s in solvers]
    print(
        f"{args.scene} {' '.join(args.set)}  (film nodes {rows[0]['N']}, slab dofs "
        f"{rows[0]['dofs']})"
    )
    print(
        f"{'solver':11s} {'wall s':>7s} {'cpu s':>7s} {'steps':>6s} {'newton':>7s} {'LU':>5s}"
        f" {'gmres':>6s} {'backsub ms':>10s} {'cpu ms':>6s} {'newton/backsub':>14s}"
        f" {'(cpu)':>5s} {'series diff':>11s}"
    )
    ref = rows[0]["series"]
    for r in rows:
        a = r["series"]
        diff = (
            max(
                np.abs(a[k] - ref[k]).max() / max(np.abs(ref[k]).max(), 1e-300)
                for k in ("t", "R", "p_b", "b_min", "Q")
            )
            if a["t"].size == ref["t"].size
            else float("nan")
        )
        print(
            f"{r['solver']:11s} {r['wall']:7.2f} {r['cpu']:7.2f} {r['steps']:6d} {r['its']:7d}"
            f" {r['lu']:5d} {r['gmres']:6d} {r['backsub_ms']:10.2f} {r['backsub_cpu_ms']:6.2f}"
            f" {r['ratio']:14.1f} {r['ratio_cpu']:5.1f} {diff:11.1e}"
        )
    return rows


if __name__ == "__main__":
    main()
