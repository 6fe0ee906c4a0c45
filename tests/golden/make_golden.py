"""Write the golden series of every bundled scene at numerics.h_surface = 0.2.

Run once, before a refactor, from the repository root:

    .venv/bin/python tests/golden/make_golden.py [scene ...]
    .venv/bin/python tests/golden/make_golden.py --bdf2 [scene ...]

Each ``<scene>.csv`` holds the in-memory series of ``femcell.run(scene)`` (every accepted
step: t, R, Rdot, p_b, Q, b_min, r_bmin, dt, its) in full precision, under backward Euler.
``bdf2/<scene>.csv`` holds the same for a few scenes under BDF2, the default integrator
(:data:`BDF2_SCENES`). ``tests/test_golden.py`` reruns the scenes and compares to 1e-8
relative: a refactor must change no number.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import femcell

HERE = Path(__file__).resolve().parent
COLUMNS = ("t", "R", "Rdot", "p_b", "Q", "b_min", "r_bmin", "dt", "its")
# The stored series were made with the Schur LU refactored every Newton iteration, the default
# until "schur-kept" (which agrees to solver tolerance, tests/test_stepping.py, but the step
# control and the round-off stopping test of Newton lift that above 1e-10 in Rdot, dt and the
# iteration count of single steps): the golden runs name it, so the stored series stay the
# reference.
OVERRIDES = ("numerics.h_surface=0.2", "numerics.solver='schur'")
#: The integrator of each golden set and the folder of its files. The files in ``HERE`` are
#: backward Euler's (made before BDF2 became the default): those runs name it.
INTEGRATORS = {"be": HERE, "bdf2": HERE / "bdf2"}
#: The scenes with a BDF2 golden series: single-phase, two-phase incompressible escaping and
#: choking (the collapse watch), and compressible near choke (the gas volume under BDF2's
#: stencil, the "diverged" criterion).
BDF2_SCENES = ("single-phase", "two-phase", "choke", "near-choke")


def golden_series(name: str, integrator: str = "be") -> tuple[dict[str, np.ndarray], dict]:
    scene = femcell.load_scene(name, (*OVERRIDES, f"numerics.integrator='{integrator}'"))
    result = femcell.run(scene, None, progress=False)
    d = result.diagnostics
    columns = {**result.series, "dt": d["dt"], "its": d["newton_its"]}
    return {k: np.asarray(columns[k], dtype=float) for k in COLUMNS}, result.summary


def main(names, integrator: str = "be") -> None:
    folder = INTEGRATORS[integrator]
    folder.mkdir(exist_ok=True)
    for name in names:
        t0 = time.perf_counter()
        series, summary = golden_series(name, integrator)
        data = np.column_stack([series[k] for k in COLUMNS])
        runs = f"{' '.join(OVERRIDES)} numerics.integrator='{integrator}'"
        header = f"{name} {runs} outcome={summary['outcome']}\n" + ",".join(COLUMNS)
        np.savetxt(folder / f"{name}.csv", data, delimiter=",", fmt="%.17g", header=header)
        print(
            f"{name} ({integrator}): {summary['outcome']} {len(data)} steps"
            f" {time.perf_counter() - t0:.1f} s"
        )


if __name__ == "__main__":
    args = sys.argv[1:]
    if args[:1] == ["--bdf2"]:
        main(args[1:] or BDF2_SCENES, "bdf2")
    else:
        main(args or femcell.bundled_scenes())
