"""Golden series: every bundled scene at h_surface = 0.2 reproduces its stored series.

The files in ``tests/golden/`` were written by ``tests/golden/make_golden.py`` before the
core-structure refactor (and rewritten only where a change was meant to move a number: the last
step of the escaping scenes now lands on the escape criterion). A refactor must change no number.
On one machine and BLAS the refactor reproduced every series to 1e-10 relative; the stored test
allows 1e-8, because round-off of another BLAS, CPU or Debian release, amplified over a few hundred
adaptive steps, was measured at 1.5e-10 to 2.6e-10 (two-phase-st: reference BLAS against OpenBLAS,
a fresh Debian 12 root, Debian 13's dolfinx 0.9) and at 1.5e-9 to 3.2e-9 on another CPU with the
same packages (an AMD EPYC against the machine the series were made on; forcing OpenBLAS's Haswell
kernels there instead of its Zen ones gives the same differences, so CPU-dependent code paths
besides the BLAS, libm's or MUMPS's, count too: experiment dt 3.2e-9, near-choke dt 1.5e-9,
near-choke-bottle p_b 2.0e-9 and Q 3.2e-9; every other scene below 1e-9). The step size dt is the
controller's answer to an error estimate and amplifies that round-off about tenfold
(near-choke-bottle 1.1e-8, experiment 3.2e-9, two-phase-st 3e-10): it is compared at DT_RTOL =
1e-7. The compressible near-choke pair amplifies round-off most (the gas is compressed to p_b ~ 400
while Q sits at the largest flux the constricted cell passes): Debian 13 (dolfinx 0.9, numpy 2,
PETSc 3.22) moved near-choke-bottle's p_b by 1.07e-8 on the same CPU, so those two are compared at
NEAR_CHOKE_SCALE = 10 times both limits. Regenerating the files on each machine would only move
that spread to the next one; a change of the numerics moves a series by far more (a step-control or
tolerance change by 1e-4 and up), and the step count and outcome are still compared exactly. For
the same reason a Newton count may differ by one at a few steps (the SNES stops one iteration
earlier or later when the residual sits at its tolerance) while every value still agrees; in a
run that ends choked more of them do (CHOKED_ITS_SHARE): near the collapse the step control keeps
each step's fall of ln b small and Newton ends on its round-off test, whose decision round-off
flips. Debian 13 changed 15 of choke-bdf2's 136 Newton counts by one (all from step 100 on) while
every value agreed to 6.4e-11 (p_b; t 1.4e-12, dt 3.1e-11) and the step count exactly. A column
is compared relative to its largest magnitude (R, p_b, ... change sign or pass through zero).

The series in ``tests/golden/`` are backward Euler's (the golden runs name it since BDF2 became the
default integrator); ``tests/golden/bdf2/`` holds BDF2's of a few scenes
(``make_golden.BDF2_SCENES``), compared the same way.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).resolve().parent / "golden"
sys.path.insert(0, str(GOLDEN))

from make_golden import BDF2_SCENES, COLUMNS, INTEGRATORS, golden_series  # noqa: E402

SCENES = sorted(p.stem for p in GOLDEN.glob("*.csv"))
CASES = [
    (name, integrator)
    for integrator, folder in INTEGRATORS.items()
    for name in sorted(p.stem for p in folder.glob("*.csv"))
]
RTOL = 1e-8
DT_RTOL = 1e-7  # the chosen step size: see the docstring
NEAR_CHOKE_SCALE = 10  # near-choke, near-choke-bottle: see the docstring
ITS_SHARE = 0.05  # steps whose Newton count may differ, by one at most
CHOKED_ITS_SHARE = 0.15  # the same in a run that ends choked (see the docstring)


def test_every_bundled_scene_has_a_golden_file():
    import femcell

    assert SCENES == femcell.bundled_scenes()
    bdf2 = [name for name, integrator in CASES if integrator == "bdf2"]
    assert bdf2 == sorted(BDF2_SCENES)


@pytest.mark.parametrize("name, integrator", CASES)
def test_series_reproduces_golden(name, integrator):
    path = INTEGRATORS[integrator] / f"{name}.csv"
    stored = np.loadtxt(path, delimiter=",", ndmin=2)
    series, summary = golden_series(name, integrator)
    assert summary["integrator"] == integrator
    new = np.column_stack([series[k] for k in COLUMNS])
    assert new.shape == stored.shape, f"{name}: {len(new)} steps, golden {len(stored)}"
    header = path.read_text().splitlines()[0]
    assert header.endswith(f"outcome={summary['outcome']}"), (header, summary["outcome"])
    for j, key in enumerate(COLUMNS):
        if key == "its":
            diff = np.abs(new[:, j] - stored[:, j])
            share = CHOKED_ITS_SHARE if summary["outcome"] == "choked" else ITS_SHARE
            assert diff.max() <= 1 and np.mean(diff > 0) <= share, (
                f"{name}.its: {int(np.sum(diff > 0))} of {len(diff)} Newton counts differ"
            )
            continue
        scale = max(np.max(np.abs(stored[:, j])), 1e-300)
        err = np.max(np.abs(new[:, j] - stored[:, j])) / scale
        tol = (DT_RTOL if key == "dt" else RTOL) * (
            NEAR_CHOKE_SCALE if name.startswith("near-choke") else 1
        )
        assert err <= tol, f"{name}.{key}: relative difference {err:.3g} > {tol:g}"
