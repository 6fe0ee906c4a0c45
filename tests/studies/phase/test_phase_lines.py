"""Where the outcome changes along a line of a phase diagram (femcell.studies.phase.lines,
PhaseResult.changes_along) and the summary that reports it."""

from __future__ import annotations

import json

import pytest
from phase_fakes import Y, known_diagram


@pytest.mark.parametrize("v", [3.3, 6.0, 7.3, 8.8])
def test_the_boundary_between_grid_rows_is_read_off_the_refined_boundary(tmp_path, v):
    from femcell.studies.phase import changes_along

    res = known_diagram(tmp_path)
    (change,) = changes_along(res, "injection.Q0", v)  # choked iff Q0 > 2 Rinit - 1
    exact = (v + 1) / 2
    assert change["source"] == "interpolated"
    assert change["lo"] <= exact <= change["hi"] and change["lo"] <= change["at"] <= change["hi"]
    assert change["hi"] - change["lo"] < 0.5  # the bisection pinned it (grid step 1)
    assert abs(change["at"] - exact) < 0.1
    assert (change["outcome_lo"], change["outcome_hi"]) == ("choked", "escaped")


def test_the_boundary_on_a_grid_row_is_the_bisection_bracket(tmp_path):
    from femcell.studies.phase import changes_along

    res = known_diagram(tmp_path)
    (change,) = changes_along(res, "injection.Q0", 4.3)
    assert change["source"] == "bisection"
    assert change["lo"] < 2.65 < change["hi"] and change["hi"] - change["lo"] == 1 / 8
    assert (change["outcome_lo"], change["outcome_hi"]) == ("choked", "escaped")
    assert changes_along(res, "injection.Q0", 0.3) == []  # all escaped: Q0 < 2 Rinit - 1
    assert changes_along(res, "injection.Q0", 11.0) == []  # outside the diagram


def test_the_boundary_along_the_x_key_and_the_summary_json(tmp_path):
    from femcell.studies.phase import changes_along, write_summary

    res = known_diagram(tmp_path)
    (change,) = changes_along(res, "bubble.Rinit", 2.5)  # exact: Q0 = 2 * 2.5 - 1 = 4
    assert change["lo"] <= 4.0 <= change["hi"] and abs(change["at"] - 4.0) < 0.2
    assert (change["outcome_lo"], change["outcome_hi"]) == ("escaped", "choked")
    summary = json.loads(write_summary(res, tmp_path, {"injection.Q0": [3.3]}).read_text())
    lines = [(e["key"], e["value"]) for e in summary["boundary_at"]]
    assert lines == [("injection.Q0", v) for v in (*Y.values, 3.3)]
    assert summary["points"] == len(res.rows) and summary["invalid"] == []
    assert summary["boundary_at"][-1]["changes"][0]["at"] == pytest.approx(
        changes_along(res, "injection.Q0", 3.3)[0]["at"]
    )
