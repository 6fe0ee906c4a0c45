"""The stability matrix: each extreme runs to a named outcome with its volume conserved and no
NaN, and events land on their criterion. Fast cases run in the default suite, the rest are
``slow``; the table of outcome, t_final, steps, wall time and smallest step is in the README
("Stability at the extremes", from ``benchmarks/stability_matrix.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

from femcell.config.scene import load_scene
from femcell.io.results import load_run
from femcell.stepping.stepper import EVENT_TOL, run

COARSE = ["numerics.h_surface=0.2"]
VOLUME_TOL = 1e-8  # |volume_error|: the gas volume is conserved exactly over each step


def run_case(out, scene: str, *overrides: str) -> dict:
    summary = run(load_scene(scene, [*COARSE, *overrides]), out, progress=False)
    summary["diagnostics"] = load_run(out).diagnostics
    return summary


def check_run(summary: dict, outcome: str) -> None:
    s = summary["series"]
    assert summary["outcome"] == outcome, summary["message"]
    assert all(np.all(np.isfinite(v)) for v in s.values())
    assert np.all(s["b_min"] > 0) and np.all(np.diff(s["t"]) > 0)
    assert np.max(np.abs(summary["diagnostics"]["volume_error"])) < VOLUME_TOL


def test_choke_lands_on_the_floor_with_a_loose_tolerance(tmp_path):
    """Used to: with numerics.step_tol = 0.1 the last step overshot the choke floor by 20 %
    (b_min = 0.0407 for b_choke = 0.05) and moved the choke time by 4 % without a word."""
    summary = run_case(tmp_path, "choke", "numerics.step_tol=0.1")
    check_run(summary, "choked")
    b_min = summary["series"]["b_min"][-1]
    assert 0.05 * (1 - EVENT_TOL) <= b_min < 0.05
    assert np.all(summary["series"]["b_min"][:-1] >= 0.05)


def test_escape_lands_on_the_gap(tmp_path):
    """The escape criterion Rout - R < escape_gap is crossed by at most EVENT_TOL of it (a
    bubble near the rim moves fast: the last step used to end well past the criterion)."""
    summary = run_case(
        tmp_path, "two-phase", "cell.Rout=3", "bubble.Rinit=2.7", "stopping.escape_gap=0.1"
    )
    check_run(summary, "escaped")
    gap = 3.0 - summary["series"]["R"][-1]
    assert 0.1 * (1 - EVENT_TOL) <= gap < 0.1


# (scene, overrides, outcome); see benchmarks/stability_matrix.py for the same cases
FAST = {
    "rout-2": ("two-phase", ["cell.Rout=2", "injection.Q0=2"], "escaped"),
    "rinit-rim": ("two-phase", ["bubble.Rinit=19.5"], "escaped"),
}
SLOW = {
    "threshold": ("choke", [], "choked"),
    "q-large": ("two-phase", ["injection.Q0=200"], "choked"),
    "q-small": ("two-phase", ["injection.Q0=0.01"], "t_end"),
    "rinit-small": ("two-phase", ["bubble.Rinit=0.05"], "escaped"),
    "syringe": ("syringe", ["injection.p_a=0.1"], "escaped"),
    "bottle": ("bottle", ["injection.p_a=1"], "t_end"),
}


@pytest.mark.parametrize("case", FAST)
def test_matrix_fast(tmp_path, case):
    scene, overrides, outcome = FAST[case]
    check_run(run_case(tmp_path, scene, *overrides), outcome)


@pytest.mark.slow
@pytest.mark.parametrize("case", SLOW)
def test_matrix_slow(tmp_path, case):
    scene, overrides, outcome = SLOW[case]
    check_run(run_case(tmp_path, scene, *overrides), outcome)
