"""The files of a phase diagram: phase.csv, boundary.csv (femcell.studies.phase.tables)."""

from __future__ import annotations

import csv
import json
import os

import pytest
from phase_fakes import SCENE, FakeRunner, X, Y

from femcell.studies.phase import (
    BOUNDARY_COLUMNS,
    PHASE_COLUMNS,
    phase_diagram,
    write_tables,
)


def test_tables_have_the_documented_columns(tmp_path):
    res = phase_diagram(SCENE, X, Y, tmp_path, FakeRunner(), refine=1, log=open(os.devnull, "w"))
    phase, boundary = write_tables(res, tmp_path)
    with open(phase, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["bubble.Rinit", "injection.Q0", *PHASE_COLUMNS]
    assert len(rows) == 30 + 9
    row = next(r for r in rows if (r["bubble.Rinit"], r["injection.Q0"]) == ("1.0", "10.3"))
    assert row["outcome"] == "choked" and row["kind"] == "grid" and row["level"] == "0"
    assert float(row["t_final"]) == pytest.approx(1.103)
    assert float(row["b_min_min"]) == pytest.approx(0.05)
    assert os.path.isdir(row["dir"])
    with open(boundary, newline="") as fh:
        brows = list(csv.DictReader(fh))
    assert list(brows[0]) == ["bubble.Rinit", "injection.Q0", *BOUNDARY_COLUMNS]
    assert len(brows) == 9


def test_the_summary_file_is_the_results_json(tmp_path):
    """phase_summary.json is PhaseResult.to_json(): the lines the diagram was asked for are
    reported after the y grid lines (a grid line once), other lines on request."""
    from femcell.studies.phase import write_summary

    lines = [("injection.Q0", 5.3), ("injection.Q0", 4.3)]
    log = open(os.devnull, "w")
    res = phase_diagram(SCENE, X, Y, tmp_path, FakeRunner(), refine=2, log=log, lines=lines)
    assert write_summary(res, tmp_path).read_text() == res.to_json() + "\n"
    summary = json.loads(res.to_json())
    assert summary == json.loads(json.dumps(res.summary()))
    reported = [(e["key"], e["value"]) for e in summary["boundary_at"]]
    assert reported == [("injection.Q0", v) for v in (*Y.values, 5.3)]
    assert summary["points"] == len(res.rows) and summary["ran_now"] == res.ran
    assert summary["boundary_points"] == len(res.boundaries) == 9
    (change,) = summary["boundary_at"][-1]["changes"]
    assert change["source"] == "line runs" and change == res.changes_along("injection.Q0", 5.3)[0]
    other = json.loads(res.to_json({"bubble.Rinit": [2.5]}))["boundary_at"]
    assert [(e["key"], e["value"]) for e in other][-1] == ("bubble.Rinit", 2.5)
