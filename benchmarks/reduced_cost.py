"""Cost of the reduced model (paper eq. tw_app) for the three Fig. 12 cells, tables cached.

Times, in-process with time.perf_counter, (a) loading the cached tables (reading the .npz files
and building the interpolants) and (b) the reduced model's stepping alone (wall and CPU time)
(``femcell.studies.reduced.reduced_series``), repeated; reports the tables' own build times
(stored in the cache when they were built) and, with --profile, the cProfile top entries of one
stepping run. The tables are those of ``demos/fig12_reduced.py`` in full mode with
``--table-refine 0.5 --bulge-h 0.2`` (build them with that demo first, or let this script build
them: about 10 minutes for the front table).

    python benchmarks/reduced_cost.py [--repeat 5] [--profile] [--Rout 5 10 20]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import time

import numpy as np

from femcell import bulge_table, front_table, load_scene
from femcell.physics.gas import injection_law  # the reduced ODE alone, without its I/O: internal
from femcell.studies.reduced import ReducedParams, reduced_series

GAMMA, H, C = 0.1, 0.01 * np.pi / 4, 1 / 12
FRONT = dict(Rdot_max=40.0, step=1.0, refine=0.5)
BULGE = dict(h_surface=0.2)


def fig12_scene(Rout: float):
    sets = [
        f"cell.Rout={Rout}",
        f"injection.Q0={Rout}",
        f"bubble.Gamma={GAMMA}",
        f"bubble.H={H}",
        f"bubble.C={C}",
    ]
    return load_scene("two-phase-st", sets)


def stepping_args(Rout: float, front, bulge):
    scene = fig12_scene(Rout)
    b = scene.bubble
    params = ReducedParams(scene.cell.Rout, b.Rinit, b.H, scene.stopping.t_end)
    return front, bulge, injection_law(scene.injection, scene.V0), params


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--Rout", type=float, nargs="+", default=[5.0, 10.0, 20.0])
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    front = front_table(GAMMA, C, **FRONT)
    bulge = bulge_table(**BULGE)
    load_s = time.perf_counter() - t0
    print(
        f"tables: load {load_s * 1e3:.1f} ms; built in {front.build_seconds:.0f} s (front,"
        f" {front.Rdot.size} speeds) and {bulge.build_seconds:.0f} s (bulge, {bulge.q.size} fluxes)"
    )
    print(f"{'Rout':>5} {'steps':>6} {'min s':>8} {'median s':>9} {'CPU s':>8} {'ms/step':>8}")
    for Rout in args.Rout:
        call = stepping_args(Rout, front, bulge)
        times, cpu = [], []
        for _ in range(args.repeat):
            t1, c1 = time.perf_counter(), time.process_time()
            rows = reduced_series(*call)
            times.append(time.perf_counter() - t1)
            cpu.append(time.process_time() - c1)
        steps = len(rows) - 1
        print(
            f"{Rout:5g} {steps:6d} {min(times):8.4f} {statistics.median(times):9.4f}"
            f" {min(cpu):8.4f} {1e3 * min(times) / steps:8.3f}",
            flush=True,
        )
        if args.profile:
            prof = cProfile.Profile()
            prof.runcall(reduced_series, *call)
            out = io.StringIO()
            pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(12)
            print(out.getvalue())


if __name__ == "__main__":
    main()
