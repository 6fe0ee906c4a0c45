"""The confirmation of a phase diagram's boundary at a tighter step tolerance
(femcell.studies.phase.confirm)."""

from __future__ import annotations

import csv
import os

import pytest
from phase_fakes import SCENE, FakeRunner, X, Y, choked

from femcell.studies.phase import (
    phase_diagram,
    write_tables,
)


def test_the_confirmation_tolerance_of_the_command_line():
    from femcell.studies.phase import CONFIRM_STEP_TOL, confirm_tolerance

    assert confirm_tolerance(None, SCENE) == (CONFIRM_STEP_TOL, "")
    assert confirm_tolerance("1e-4", SCENE) == (1e-4, "")
    off = "boundary not confirmed: --confirm-step-tol off"
    assert confirm_tolerance("OFF", SCENE) == (None, off)
    tol, why = confirm_tolerance(None, SCENE.replace({"numerics.step_tol": 2e-5}))
    assert tol is None and "step_tol = 2e-05 is already <= --confirm-step-tol 5e-05" in why


@pytest.mark.parametrize(
    "shift, statuses",
    [
        (0.3, {"kept", "moved"}),  # above y = 5 the boundary moves inside its edges
        (0.6, {"kept", "new"}),  # ... and onto edges the grid found no change on
    ],
)
def test_the_boundary_is_confirmed_at_a_tighter_step_tolerance(tmp_path, shift, statuses):
    """confirm_step_tol: every bracket's ends are run again at the tighter tolerance; where an
    outcome changes there, the bracket moves (and onto new edges) to the tight rule's boundary,
    at the same width; the tables and a rerun follow."""
    from femcell.studies.phase import changes_along

    def tight(x, y):  # the tight boundary: x = (y + 1) / 2 + shift above y = 5
        return choked(x - shift, y) if y > 5 else choked(x, y)

    def crossing(e):
        if e.along == "x":
            return (e.fixed + 1) / 2 + (shift if e.fixed > 5 else 0)
        return max(min(2 * e.fixed - 1, 5), 2 * (e.fixed - shift) - 1)

    refine, log, tol = 3, open(os.devnull, "w"), 5e-5
    runner = FakeRunner(tight_rule=tight)
    lines = [("injection.Q0", 5.3)]
    res = phase_diagram(
        SCENE, X, Y, tmp_path, runner, refine=refine, log=log, lines=lines, confirm_step_tol=tol
    )
    # The edges where the tight rule changes: each found once, bracketed at the grid's width.
    exact = FakeRunner(rule=tight)
    ref = phase_diagram(SCENE, X, Y, tmp_path / "ref", exact, refine=0, log=log)
    assert sorted(e.edge for e in res.boundaries) == sorted(e.edge for e in ref.boundaries)
    for e in res.boundaries:
        assert e.lo <= crossing(e) <= e.hi and e.step_tol == tol
        assert e.hi - e.lo == pytest.approx((e.edge_hi - e.edge_lo) / 2**refine)
        assert (e.outcome_lo, e.outcome_hi) == (
            ("escaped", "choked") if e.along == "y" else ("choked", "escaped")
        )
    assert {e.confirm for e in res.boundaries} == statuses
    assert {entry["status"] for entry in res.confirm_log} >= statuses
    # Every point's best-known outcome follows the tight rule where it was run tight.
    for p, row in res.confirm_rows.items():
        assert row["outcome"] == ("choked" if tight(*p) else "escaped") == res.outcome(*p)
    assert len(set(runner.tight_runs)) == len(runner.tight_runs) == len(res.confirm_rows)
    # The requested line between grid rows: measured on its own runs at the tight tolerance.
    (change,) = changes_along(res, "injection.Q0", 5.3)
    assert change["lo"] <= 3.15 + shift <= change["hi"] and change["source"] == "line runs"
    assert 0.5 / 2**refine < change["hi"] - change["lo"] <= 1 / 2**refine + 1e-12
    phase, boundary = write_tables(res, tmp_path)
    with open(phase, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert sum(float(r["step_tol"]) == tol for r in rows) == len(res.confirm_rows)
    with open(boundary, newline="") as fh:
        brows = list(csv.DictReader(fh))
    assert {float(r["step_tol"]) for r in brows} == {tol}
    assert len(brows) == len(res.boundaries) + 1
    from femcell.studies.phase import draw_diagram  # with the confirmation's squares

    assert draw_diagram(res, SCENE, tmp_path / "phase.png").stat().st_size > 10_000
    again = FakeRunner(tight_rule=tight)
    res2 = phase_diagram(
        SCENE, X, Y, tmp_path, again, refine=refine, log=log, lines=lines, confirm_step_tol=tol
    )
    assert again.runs == [] and [e.edge for e in res2.boundaries] == [
        e.edge for e in res.boundaries
    ]


def test_a_confirmation_that_changes_nothing_keeps_every_bracket(tmp_path):
    runner = FakeRunner()
    log = open(os.devnull, "w")
    plain = phase_diagram(SCENE, X, Y, tmp_path / "a", FakeRunner(), refine=2, log=log)
    res = phase_diagram(
        SCENE, X, Y, tmp_path / "b", runner, refine=2, log=log, confirm_step_tol=1e-4
    )
    assert [(e.lo, e.hi) for e in res.boundaries] == [(e.lo, e.hi) for e in plain.boundaries]
    assert {e.confirm for e in res.boundaries} == {"kept"}
    # two runs per bracket at most (neighbouring brackets share no end here)
    assert len(runner.tight_runs) == 2 * len(plain.boundaries)
    # a tolerance no tighter than the scene's confirms nothing
    same = phase_diagram(SCENE, X, Y, tmp_path / "c", FakeRunner(), refine=2, log=log,
                         confirm_step_tol=SCENE.numerics.step_tol)  # fmt: skip
    assert same.confirm_rows == {} and same.confirm_step_tol is None
