"""The runs of a phase diagram on a fake runner: the grid, the bisection of the boundary
against a known boundary, resumable bookkeeping, invalid points, requested lines
(femcell.studies.phase.study)."""

from __future__ import annotations

import csv
import json
import os

import pytest
from phase_fakes import SCENE, FakeRunner, X, Y, choked, true_boundary

from femcell.config.validation import SceneError
from femcell.io.rundir import RunDirError
from femcell.studies.phase import (
    parse_axis,
    phase_diagram,
    write_tables,
)


def test_bisection_finds_the_known_boundary_with_the_expected_runs(tmp_path):
    refine = 3
    runner = FakeRunner()
    res = phase_diagram(SCENE, X, Y, tmp_path, runner, refine=refine, log=open(os.devnull, "w"))
    # Disagreeing edges: rows y = 2.3, 4.3, 6.3, 8.3 cross between two x values (at x = 1.65,
    # 2.65, 3.65, 4.65); columns x = 1 ... 5 cross between two y values (at y = 1, 3, ..., 9).
    assert len(res.boundaries) == 4 + 5
    assert len(runner.runs) == 5 * 6 + refine * 9 == res.ran
    assert len(set(runner.runs)) == len(runner.runs)  # no point runs twice
    for e in res.boundaries:
        h = 1.0 if e.along == "x" else 2.0  # the grid step along the edge
        assert e.hi - e.lo == pytest.approx(h / 2**refine)
        assert e.lo <= true_boundary(e) <= e.hi
        assert abs(e.mid - true_boundary(e)) <= h / 2 ** (refine + 1) + 1e-12
        assert {e.outcome_lo, e.outcome_hi} == {"choked", "escaped"}
        assert e.runs == refine
    # Every run's outcome follows the rule.
    for (x, y), row in res.rows.items():
        assert row["outcome"] == ("choked" if choked(x, y) else "escaped")


def test_no_refinement_without_disagreement_and_refine_zero(tmp_path):
    runner = FakeRunner(rule=lambda x, y: True)
    res = phase_diagram(SCENE, X, Y, tmp_path / "a", runner, log=open(os.devnull, "w"))
    assert res.boundaries == [] and len(runner.runs) == 30
    runner = FakeRunner()
    res = phase_diagram(SCENE, X, Y, tmp_path / "b", runner, refine=0, log=open(os.devnull, "w"))
    assert len(res.boundaries) == 9 and len(runner.runs) == 30
    assert sorted(e.hi - e.lo for e in res.boundaries) == pytest.approx([1.0] * 4 + [2.0] * 5)


def test_a_rerun_runs_nothing_and_an_interrupted_point_runs_again(tmp_path):
    quiet = open(os.devnull, "w")
    first = phase_diagram(SCENE, X, Y, tmp_path, FakeRunner(), refine=2, log=quiet)
    again = FakeRunner()
    second = phase_diagram(SCENE, X, Y, tmp_path, again, refine=2, log=quiet)
    assert again.runs == [] and second.ran == 0
    assert second.rows.keys() == first.rows.keys()
    for key, row in first.rows.items():
        assert second.rows[key] == row
    # A point whose run was interrupted (summary says "running") is run again, alone.
    victim = first.rows[(3.0, 4.3)]["dir"]
    path = os.path.join(victim, "summary.json")
    summary = json.load(open(path))
    json.dump(dict(summary, outcome="running"), open(path, "w"))
    third = FakeRunner()
    phase_diagram(SCENE, X, Y, tmp_path, third, refine=2, log=quiet)
    assert third.runs == [(3.0, 4.3)]
    # So is one killed before it wrote its scene.toml.
    os.remove(os.path.join(first.rows[(1.0, 0.3)]["dir"], "scene.toml"))
    fourth = FakeRunner()
    phase_diagram(SCENE, X, Y, tmp_path, fourth, refine=2, log=quiet)
    assert fourth.runs == [(1.0, 0.3)]
    # More levels reuse everything and run only the new midpoints.
    more = FakeRunner()
    phase_diagram(SCENE, X, Y, tmp_path, more, refine=3, log=quiet)
    assert len(more.runs) == 9


def test_a_run_of_another_scene_is_refused(tmp_path):
    quiet = open(os.devnull, "w")
    phase_diagram(SCENE, X, Y, tmp_path, FakeRunner(), refine=0, log=quiet)
    other = SCENE.replace({"stopping.escape_gap": 0.2})
    with pytest.raises(RunDirError, match="another scene"):
        phase_diagram(other, X, Y, tmp_path, FakeRunner(), refine=0, log=quiet)


def test_points_whose_scene_is_invalid_are_drawn_not_run(tmp_path):
    # choke: Rout = 20, so Rinit = 20 (the rim) fails validation at every Q0 of the column.
    x, y = parse_axis("bubble.Rinit=12:20:5"), parse_axis("injection.Q0=26:40:3", "--y")
    runner = FakeRunner(rule=lambda r, q: q > 2 * r)  # choked above Q0 = 2 Rinit
    log = tmp_path / "log.txt"
    with open(log, "w") as fh:
        res = phase_diagram(SCENE, x, y, tmp_path / "d", runner, refine=2, log=fh)
    invalid = {p for p, r in res.rows.items() if r["outcome"] == "invalid"}
    assert invalid == {(20.0, q) for q in y.values}
    assert not invalid & set(runner.runs)  # never run
    assert len(runner.runs) == 4 * 3 + 2 * len(res.boundaries) == res.ran
    assert all(20.0 not in (e.lo, e.hi) or e.along == "y" for e in res.boundaries)
    assert {e.fixed for e in res.boundaries if e.along == "y"} <= {12.0, 14.0, 16.0, 18.0}
    lines = log.read_text().splitlines()
    assert lines[0].startswith("3 point(s) invalid: bubble.Rinit = 20.0: must be")
    assert sum("invalid:" in line for line in lines) == 1  # one line per distinct reason
    write_tables(res, tmp_path / "d")
    with open(tmp_path / "d" / "phase.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["outcome"] == "invalid"]
    assert len(rows) == 3 and all(r["reason"].startswith("bubble.Rinit = 20.0") for r in rows)
    assert all(r["dir"] == "" for r in rows)
    from femcell.studies.phase import plot_phase

    drawn = [dict(r, x=p[0], y=p[1]) for p, r in res.rows.items()]
    points = [
        dict(
            x=e.point(e.mid)[0], y=e.point(e.mid)[1], along=e.along, fixed=e.fixed, lo=e.lo, hi=e.hi
        )
        for e in res.boundaries
    ]
    png = plot_phase(drawn, points, x.values, y.values, (x.key, y.key), tmp_path / "p.png")
    assert png.stat().st_size > 10_000


def test_a_grid_of_only_invalid_points_is_refused(tmp_path):
    x = parse_axis("bubble.Rinit=20:30:3")
    runner = FakeRunner()
    with pytest.raises(SceneError, match="every grid point is invalid: bubble.Rinit"):
        phase_diagram(SCENE, x, Y, tmp_path, runner, log=open(os.devnull, "w"))
    assert runner.runs == []


@pytest.mark.parametrize(
    "key, v, exact, outcomes",
    [
        ("injection.Q0", 5.3, 3.15, ("choked", "escaped")),  # between grid rows 4.3 and 6.3
        ("bubble.Rinit", 2.5, 4.0, ("escaped", "choked")),  # between grid columns 2 and 3
    ],
)
def test_a_requested_line_between_grid_lines_is_run_and_bisected(tmp_path, key, v, exact, outcomes):
    """--report-at KEY=v off the grid runs the line at the other key's grid values and bisects
    its change: the boundary is measured there (source "line runs"), not interpolated; a rerun
    runs nothing."""
    from femcell.studies.phase import changes_along

    refine, log = 3, open(os.devnull, "w")
    plain = FakeRunner()
    phase_diagram(SCENE, X, Y, tmp_path / "plain", plain, refine=refine, log=log)
    runner = FakeRunner()
    res = phase_diagram(SCENE, X, Y, tmp_path, runner, refine=refine, log=log, lines=[(key, v)])
    (change,) = changes_along(res, key, v)
    assert change["source"] == "line runs"
    assert change["lo"] < exact < change["hi"]
    other = X if key == "injection.Q0" else Y
    assert change["hi"] - change["lo"] == pytest.approx((other.hi - other.lo) / (other.n - 1) / 8)
    assert (change["outcome_lo"], change["outcome_hi"]) == outcomes
    line_runs = [p for p, r in res.rows.items() if r["kind"] == "line"]
    assert 0 < len(line_runs) <= other.n + refine  # some line points may be bisection points
    assert len(runner.runs) == len(plain.runs) + len(line_runs)
    (row,) = [
        r for r in csv.DictReader(open(write_tables(res, tmp_path)[1])) if r["source"] == "line"
    ]
    assert float(row["lo"]) == change["lo"] and float(row["hi"]) == change["hi"]
    again = FakeRunner()
    res2 = phase_diagram(SCENE, X, Y, tmp_path, again, refine=refine, log=log, lines=[(key, v)])
    assert again.runs == [] and changes_along(res2, key, v) == [change]
