"""Write the golden series of every bundled scene at numerics.h_surface = 0.2.

Run once, before a refactor, from the repository root:

    .venv/bin/python tests/golden/make_golden.py

Each ``<scene>.csv`` holds the in-memory series of ``femcell.run(scene, None)`` (every accepted
step: t, R, Rdot, p_b, Q, b_min, r_bmin, dt, its) in full precision. ``tests/test_golden.py``
reruns the scenes and compares to 1e-10 relative: a refactor must change no number.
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


def golden_series(name: str) -> dict[str, np.ndarray]:
    scene = femcell.load_scene(name, OVERRIDES)
    summary = femcell.run(scene, None, progress=False)
    return {k: np.asarray(summary["series"][k], dtype=float) for k in COLUMNS}, summary


def main(names) -> None:
    for name in names:
        t0 = time.perf_counter()
        series, summary = golden_series(name)
        data = np.column_stack([series[k] for k in COLUMNS])
        header = f"{name} {' '.join(OVERRIDES)} outcome={summary['outcome']}\n" + ",".join(COLUMNS)
        np.savetxt(HERE / f"{name}.csv", data, delimiter=",", fmt="%.17g", header=header)
        print(f"{name}: {summary['outcome']} {len(data)} steps {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main(sys.argv[1:] or femcell.bundled_scenes())
