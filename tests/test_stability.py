"""The stability matrix: each extreme runs to a named outcome with its volume conserved and no
NaN, and events land on their criterion. Fast cases run in the default suite, the rest are
``slow``; the table of outcome, t_final, steps, wall time and smallest step is in the book
(docs/verification/extremes.md, from ``benchmarks/stability_matrix.py``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.io.output import RunWriter
from femcell.io.results import load_checkpoint
from femcell.simulation import run
from femcell.stepping.engine import EVENT_TOL
from femcell.stepping.pinch import PINCH_GAP, PINCH_REACH, PinchWatch
from femcell.studies.travelling import strip_for, wave_branch, wave_solution

COARSE = ["numerics.h_surface=0.2"]
VOLUME_TOL = 1e-8  # |volume_error|: the gas volume is conserved exactly over each step
# With a large capillary jump the gas-volume error is the slab's discretisation error of the
# singular forcing at the front (docs/verification/extremes.md): measured up to 3e-3
JUMP_VOLUME_TOL = 5e-3


def run_case(out, scene: str, *overrides: str) -> dict:
    result = run(load_scene(scene, [*COARSE, *overrides]), out, progress=False)
    return {**result.summary, "series": result.series, "diagnostics": result.diagnostics}


def check_run(summary: dict, outcome: str, volume_tol: float = VOLUME_TOL) -> None:
    s = summary["series"]
    assert summary["outcome"] == outcome, summary["message"]
    assert all(np.all(np.isfinite(v)) for v in s.values())
    assert np.all(s["b_min"] > 0) and np.all(np.diff(s["t"]) > 0)
    assert np.max(np.abs(summary["diagnostics"]["volume_error"])) < volume_tol


def test_choke_lands_on_the_floor_with_a_loose_tolerance(tmp_path):
    """Used to: with numerics.step_tol = 0.1 the last step overshot the choke floor by 20 %
    (b_min = 0.0407 for b_choke = 0.05) and moved the choke time by 4 % without a word."""
    summary = run_case(tmp_path, "choke", "numerics.step_tol=0.1")
    check_run(summary, "choked")
    b_min = summary["series"]["b_min"][-1]
    assert 0.05 * (1 - EVENT_TOL) <= b_min < 0.05
    assert np.all(summary["series"]["b_min"][:-1] >= 0.05)


def test_an_event_crossed_too_far_is_reported(tmp_path, monkeypatch):
    """The warning when no shorter step lands on the criterion (here: landing switched off)
    names the event and by how much its threshold was crossed; it used to be silent."""
    import femcell.stepping.engine as stepper

    monkeypatch.setattr(stepper, "LANDING_TRIES", 0)
    summary = run_case(tmp_path, "choke", "numerics.step_tol=0.1")
    check_run(summary, "choked")
    miss = (0.05 - summary["series"]["b_min"][-1]) / 0.05
    assert miss > EVENT_TOL
    assert f"choked: the criterion is crossed by {miss:.1%} of its threshold" in summary["message"]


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
    "syringe": ("syringe", ["injection.p_a=0.1"], "diverged"),
    "bottle": ("bottle", ["injection.p_a=1"], "t_end"),
    "rout-100": ("two-phase", ["cell.Rout=100", "injection.Q0=100"], "t_end"),
    "g20": ("two-phase-st", ["bubble.Gamma=20"], "choked", JUMP_VOLUME_TOL),  # at the rim
}


@pytest.mark.parametrize("case", FAST)
def test_matrix_fast(tmp_path, case):
    scene, overrides, outcome = FAST[case]
    check_run(run_case(tmp_path, scene, *overrides), outcome)


@pytest.mark.slow
@pytest.mark.parametrize("case", SLOW)
def test_matrix_slow(tmp_path, case):
    scene, overrides, outcome, *volume_tol = SLOW[case]
    check_run(run_case(tmp_path, scene, *overrides), outcome, *volume_tol)


@pytest.mark.slow
@pytest.mark.parametrize("C", [10, 100])
def test_large_capillary_number_pinches(tmp_path, C):
    """Used to end "failed" (C = 100: step cut to 1.7e-7, SNES DIVERGED_MAX_IT): the slab
    bulges inside the bubble and is pulled shut just ahead of the front, on a scale (the
    travelling wave's, below) far finer than the film mesh. Now "pinched", its message naming
    where and why."""
    summary = run_case(tmp_path, "two-phase-st", f"bubble.C={C}")
    check_run(summary, "pinched", JUMP_VOLUME_TOL)
    msg = summary["message"]
    assert "the gap closes ahead of the front" in msg and "capillary jump" in msg
    assert "DIVERGED" in msg  # the solver's own reason is kept
    assert summary["series"]["b_min"][-1] < PINCH_GAP


def test_travelling_wave_retreat_limit_is_a_named_result():
    """The continuation from rest towards the retreat limit (paper: no solution just below
    Rdot = -5 at Gamma = 0) ends with result "retreat_limit", a bracket no wider than its
    tolerance, the gap nearly closed at the last solution and no NaN. It used to return
    b_min_ok = nan (and an IndexError for the extrapolation) when no retreat faster than the
    last continued speed converged. On a coarse strip (the docs/verification/extremes.md row
    uses the default one)."""
    strip = dataclasses.replace(strip_for(0.0), h_front=0.02, h_surface=0.05)
    branch = wave_branch(np.arange(-7.0, 0.5, 1.0), Gamma=0.0, params=strip, tol=1e-2)
    crit = branch.critical
    assert crit is not None and crit["result"] == "retreat_limit"
    assert -6.0 < crit["Rdot_fail"] < crit["Rdot_ok"] < -5.0
    assert 0 < crit["smallest_step"] <= 1e-2
    assert crit["smallest_step"] == pytest.approx(crit["Rdot_ok"] - crit["Rdot_fail"])
    assert crit["b_min_ok"] < 0.1 and abs(crit["Rdot_extrapolated"] - crit["Rdot_ok"]) < 0.1
    assert all(np.isfinite(v) for v in crit.values() if isinstance(v, float))
    b_min = branch.column("b_min")
    assert np.all(np.isfinite(b_min)) and np.all(np.diff(b_min[branch.column("Rdot") <= 0]) > 0)


def pinch_rows(watch, b_ahead, R=(1.0, 1.02, 1.04, 1.06, 1.08, 1.10), r_min=1.3, rim=None):
    """Feed a watch gaps with a constriction at r_min (gap b_ahead[k] at step k), the front at
    R[k], optionally an even narrower gap at the rim."""
    r = watch.r
    for k, (t, b_k) in enumerate(zip(np.linspace(0.1, 0.15, len(b_ahead)), b_ahead)):
        b = 1.0 - (1.0 - b_k) * np.exp(-(((r - r_min) / 0.1) ** 2))
        if rim is not None:
            b[-1] = rim
        watch.note(t, R[k], 4.5, b)


@pytest.mark.parametrize(
    "scene, overrides, b_ahead, pinched",
    [
        ("two-phase-st", ["bubble.C=10"], [0.30, 0.28, 0.26, 0.24, 0.22, 0.20], True),
        ("two-phase-st", ["bubble.C=10"], [0.30, 0.28, 0.26, 0.27, 0.22, 0.20], False),
        ("two-phase-st", ["bubble.C=10"], [0.80, 0.78, 0.76, 0.74, 0.72, 0.70], False),
        ("two-phase-st", ["bubble.C=10"], [0.30, 0.28, 0.26, 0.24, 0.22], False),
        ("two-phase", [], [0.30, 0.28, 0.26, 0.24, 0.22, 0.20], False),
    ],
    ids=["closing", "not-monotone", "wide", "too-few-steps", "no-surface-tension"],
)
def test_pinch_signature(scene, overrides, b_ahead, pinched):
    """A step failure is called "pinched" only with the signature of a gap closing ahead of
    the front over the last PINCH_STEPS steps (falling at every step, below PINCH_GAP, within
    PINCH_REACH of the front, with surface tension); anything else stays "failed"."""
    watch = PinchWatch(load_scene(scene, overrides), np.linspace(0.0, 20.0, 401))
    pinch_rows(watch, b_ahead)
    reason = watch.reason()
    assert (reason is not None) == pinched
    if pinched:
        assert "the gap closes ahead of the front: b = 0.2 at r = 1.3" in reason
        assert "+0.2 ahead of the front R = 1.1" in reason


def test_pinch_ignores_the_rim_and_constrictions_out_of_reach():
    """The gap at the rim (where a choke closes it) and constrictions farther than PINCH_REACH
    ahead of the front are not a pinch."""
    scene = load_scene("two-phase-st", ["bubble.C=10"])
    closing = [0.30, 0.28, 0.26, 0.24, 0.22, 0.20]
    watch = PinchWatch(scene, np.linspace(0.0, 20.0, 401))
    pinch_rows(watch, [0.9] * 6, rim=0.1)  # no constriction ahead, the rim nearly shut
    assert watch.reason() is None
    watch = PinchWatch(scene, np.linspace(0.0, 20.0, 401))
    pinch_rows(watch, closing, r_min=1.1 + PINCH_REACH + 0.3)
    assert watch.reason() is None
    watch = PinchWatch(scene, np.linspace(0.0, 20.0, 401))
    pinch_rows(watch, closing, R=(1.0, 1.0, 0.99, 0.98, 0.97, 0.96))  # the front moves away
    assert watch.reason() is None


def test_pinch_watch_round_trips_through_a_checkpoint(tmp_path):
    """Used to: the watch's rows lived only in memory, so a run resumed within PINCH_STEPS
    steps of its pinch saw too few of them and ended "failed" (tests/test_crash_points.py
    runs that case). The rows now go through checkpoint.npz and back unchanged; an older
    checkpoint without them restores an empty watch, as a resume used to."""
    scene = load_scene("two-phase-st", ["bubble.C=10"])
    r = np.linspace(0.0, 20.0, 401)
    full = PinchWatch(scene, r)
    pinch_rows(full, [0.30, 0.28, 0.26, 0.24, 0.22, 0.20])
    steps = list(full.rows)  # (t, R, Rdot, b, r) of six closing steps
    watch = PinchWatch(scene, r)
    watch.rows.extend(steps[:3])  # checkpointed three steps before the failure
    writer = RunWriter(tmp_path, None, scene, r, True)
    writer.checkpoint({"t": 0.125, **watch.checkpoint()})
    resumed, old = PinchWatch(scene, r), PinchWatch(scene, r)
    resumed.restore(load_checkpoint(tmp_path))
    old.restore({"t": 0.125})  # a checkpoint written before the rows were kept
    assert resumed.rows == watch.rows and resumed.rows.maxlen == watch.rows.maxlen
    for w in (resumed, old):  # the three steps after the checkpoint
        w.rows.extend(steps[3:])
    assert resumed.reason() == full.reason() is not None
    assert old.reason() is None  # too few rows: what made such a resume end "failed"
    empty = PinchWatch(load_scene("two-phase"), r)  # no surface tension: nothing watched
    assert empty.checkpoint()["pinch_rows"].shape == (0, 5)
    writer.checkpoint({"t": 0.125, **empty.checkpoint()})
    empty.restore(load_checkpoint(tmp_path))
    assert len(empty.rows) == 0


@pytest.mark.slow
def test_travelling_wave_at_large_capillary_number_exists_nearly_shut():
    """Why C = 10 pinches: the travelling wave at the failed run's Gamma = 1, C = 10 and
    Rdot = 4.5 exists, but its gap is below b_choke within 0.02 of the front and stays narrow
    (< 0.3) over the next 0.3, a structure far finer than a full run's film mesh
    (docs/verification/extremes.md)."""
    sol = wave_solution(4.5, 1.0, 10.0, params=strip_for(5.0, 10.0))
    assert np.all(np.isfinite(sol.b)) and sol.residual < 1e-8
    assert sol.b_min < 0.05 and 0 < sol.x_bmin < 0.02
    near = (sol.x > 0.05) & (sol.x < 0.3)
    assert np.all(sol.b[near] < 0.3) and np.all(sol.b[near] > sol.b_min)
    assert sol.b[np.argmin(np.abs(sol.x + 0.3))] > 3  # the bulge behind the front


def test_tight_step_tolerance_converges_at_the_round_off_floor(tmp_path):
    """Used to: at numerics.step_tol = 2e-5 the BDF2 predictor was so good that ||F0|| lay
    within 1e6 of the residual's round-off floor (which grows like 1/dt); Newton stalled at
    ||F|| ~ 5e-10, every cut of dt lifted the floor, and the run failed at t = 1.1e-3 after
    7 steps (SNES DIVERGED_MAX_IT). A round-off-sized Newton update now ends the iteration."""
    summary = run(
        load_scene("choke", ["bubble.Rinit=11", "numerics.step_tol=2e-5", "stopping.t_end=0.01"]),
        tmp_path,
        progress=False,
    ).summary
    assert summary["outcome"] == "t_end", summary["message"]
    assert summary["t_final"] == pytest.approx(0.01)
