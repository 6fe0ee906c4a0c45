"""femcell phase-diagram: grid, bisection of the boundary, resumable bookkeeping, CSV, CLI.

The logic runs on a fake runner that writes a run directory's files (scene.toml, summary.json,
series.csv) for a known outcome rule, so the bisection can be checked against the exact
boundary; one real tiny run of the command checks the pool, the tables and the picture.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.config.validation import SceneError
from femcell.io.results import load_run
from femcell.io.rundir import RunDirError, canonical_toml
from femcell.studies.phase import (
    BOUNDARY_COLUMNS,
    PHASE_COLUMNS,
    parse_axis,
    phase_diagram,
    quasisteady_applies,
    write_tables,
)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = load_scene("choke")
# x = bubble.Rinit, y = injection.Q0; the rule below only uses them as numbers.
X = parse_axis("bubble.Rinit=1:5:5")  # 1, 2, 3, 4, 5
Y = parse_axis("injection.Q0=0.3:10.3:6", "--y")  # 0.3, 2.3, ..., 10.3


def choked(x, y):
    """The known boundary: choked iff y > 2 (x - 1) + 1, i.e. y > 2x - 1."""
    return y > 2 * x - 1


class FakeRunner:
    """Writes what a finished run leaves in its directory; counts the runs."""

    def __init__(self, rule=choked, tight_rule=None):
        self.rule, self.calls, self.runs = rule, 0, []
        self.tight_rule, self.tight_runs = tight_rule or rule, []

    def __call__(self, jobs):
        self.calls += 1
        for i, (scene, d) in enumerate(jobs):
            x, y = scene.bubble.Rinit, scene.injection.Q0
            tight = scene.numerics.step_tol < SCENE.numerics.step_tol
            outcome = "choked" if (self.tight_rule if tight else self.rule)(x, y) else "escaped"
            if tight:
                self.tight_runs.append((x, y))
            d.mkdir(parents=True, exist_ok=True)
            (d / "scene.toml").write_text(canonical_toml(scene))
            t_final = 1.0 + 0.01 * y
            summary = dict(outcome=outcome, t_final=t_final, wall_s=2.0, steps=3)
            (d / "summary.json").write_text(json.dumps(summary))
            b = [1.0, 0.5, 0.05 if outcome == "choked" else 0.3 + 0.01 * x]
            rows = "\n".join(f"{t},{v}" for t, v in zip((0.0, 0.5, t_final), b))
            (d / "series.csv").write_text(f"t,b_min\n{rows}\n")
            self.runs.append((x, y))
            yield i


def true_boundary(e):
    """The exact crossing on the boundary's edge (x = (y + 1)/2 or y = 2x - 1)."""
    return (e.fixed + 1) / 2 if e.along == "x" else 2 * e.fixed - 1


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


@pytest.mark.parametrize(
    "spec, words",
    [
        ("bubble.Rinit", "expected SECTION.KEY=a:b:n"),
        ("bubble.Rinit=1:2", "expected SECTION.KEY=a:b:n"),
        ("bubble.Rinit=a:2:3", "must be numbers"),
        ("bubble.Rinit=1:2:x", "must be numbers"),
        ("bubble.Rinit=3:2:3", "need finite a < b"),
        ("bubble.Rinit=1:2:1", "n = 1"),
    ],
)
def test_parse_axis_rejects_bad_ranges(spec, words):
    with pytest.raises(SceneError, match=words):
        parse_axis(spec)


def test_the_quasisteady_boundary_applies_only_to_its_case():
    y = parse_axis("injection.Q0=26:30:3")
    assert quasisteady_applies(SCENE, X, y) is None
    assert quasisteady_applies(SCENE, y, X) is None
    assert "surface tension" in quasisteady_applies(SCENE.replace({"bubble.Gamma": 1.0}), X, y)
    bottle = load_scene("choke", ["injection.law=bottle", "injection.p_a=1.0"])
    assert "incompressible" in quasisteady_applies(bottle, X, y)
    assert "keys" in quasisteady_applies(SCENE, X, parse_axis("cell.Rout=20:30:2"))


@pytest.mark.parametrize(
    "x, y, words",
    [
        ("bubble.Rinit=20:30:3", "injection.Q0=26:40:8", "every grid point is invalid"),
        ("bubble.nope=1:2:2", "injection.Q0=26:40:8", "bubble.nope"),
        ("bubble.Rinit=6:18", "injection.Q0=26:40:8", "--x"),
        ("bubble.Rinit=6:18:7", "injection.Q0=40:26:8", "--y"),
        ("bubble.Rinit=6:18:7", "bubble.Rinit=6:18:7", "both vary"),
        ("bubble.Rinit=6:18:7", "injection.Q0=-9:-5:3", "invalid: injection.Q0 = -9"),
    ],
)
def test_bad_input_exits_2_before_anything_runs(tmp_path, capsys, x, y, words):
    from femcell.cli import main

    out = tmp_path / "d"
    code = main(["phase-diagram", "choke", "--x", x, "--y", y, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def _cli(tmp_path, *extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    cmd = [sys.executable, "-m", "femcell", "phase-diagram", "choke"]
    cmd += ["--x", "bubble.Rinit=4:20:3", "--y", "injection.Q0=26:29:2"]  # Rinit 20: invalid
    cmd += ["--set", "numerics.h_surface=0.2", "--set", "stopping.t_end=0.3"]
    cmd += ["--out", str(tmp_path), "--workers", "2", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=900)


@pytest.mark.mpi
def test_the_command_runs_a_tiny_grid_on_the_pool_and_resumes(tmp_path):
    proc = _cli(tmp_path, "--no-quasisteady")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "quasi-steady boundary not drawn: --no-quasisteady" in proc.stderr
    # no boundary (every point ends at t_end): the confirmation has nothing to run
    assert "boundary confirmed at step_tol 5e-05: 0 runs; brackets none" in proc.stderr
    assert "2 point(s) invalid: bubble.Rinit = 20.0: must be" in proc.stderr
    with open(tmp_path / "phase.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    invalid = [r for r in rows if r["outcome"] == "invalid"]
    assert len(invalid) == 2 and {r["bubble.Rinit"] for r in invalid} == {"20.0"}
    assert not any("Rinit=20" in p.name for p in tmp_path.iterdir())  # never run
    rows = [r for r in rows if r["outcome"] != "invalid"]
    assert {(float(r["bubble.Rinit"]), float(r["injection.Q0"])) for r in rows} == {
        (4.0, 26.0),
        (12.0, 26.0),
        (4.0, 29.0),
        (12.0, 29.0),
    }
    for r in rows:  # t_end = 0.3: every point ends there; the table holds its run's numbers
        data = load_run(r["dir"])
        assert r["outcome"] == data.summary["outcome"] == "t_end"
        assert float(r["t_final"]) == pytest.approx(0.3)
        assert float(r["b_min_min"]) == data.series["b_min"].min() < 1
        assert data.series["Q"][-1] == pytest.approx(float(r["injection.Q0"]))
    assert (tmp_path / "phase.png").stat().st_size > 10_000
    again = _cli(tmp_path, "--no-quasisteady")
    assert again.returncode == 0, again.stderr[-2000:]
    assert "6 points and 0 confirmation runs (0 run now, 2 invalid)" in again.stderr
    with open(tmp_path / "phase.csv", newline="") as fh:
        assert [r for r in csv.DictReader(fh) if r["outcome"] != "invalid"] == rows


def test_quasisteady_rows_are_reused_only_for_the_same_scene(tmp_path):
    from femcell.studies.phase import read_quasisteady, write_quasisteady

    rows = [
        dict(gap=6.0, R=14.0, Q_max=29.1, stop="b_min < 0.03", wall_s=3.0),
        dict(gap=8.0, R=12.0, error="RuntimeError: no solution"),
    ]
    path = tmp_path / "quasisteady.csv"
    write_quasisteady(path, SCENE, rows)
    assert read_quasisteady(path, SCENE) == {6.0: rows[0]}  # the failed one is tried again
    assert read_quasisteady(path, SCENE.replace({"cell.Rout": 25.0})) == {}
    assert read_quasisteady(tmp_path / "none.csv", SCENE) == {}


def test_the_picture_joins_the_boundary_points_cell_by_cell(tmp_path):
    from femcell.io.phase_plot import boundary_segments, plot_phase

    res = phase_diagram(SCENE, X, Y, tmp_path, FakeRunner(), refine=2, log=open(os.devnull, "w"))
    points = [
        dict(
            x=e.point(e.mid)[0], y=e.point(e.mid)[1], along=e.along, fixed=e.fixed, lo=e.lo, hi=e.hi
        )
        for e in res.boundaries
    ]
    segments = boundary_segments(X.values, Y.values, points)
    # The line y = 2x - 1 crosses 8 grid cells (two edges each): one segment per cell, each
    # joining two boundary points close to the line.
    assert len(segments) == 8
    for (xa, ya), (xb, yb) in segments:
        assert abs(ya - (2 * xa - 1)) < 0.5 and abs(yb - (2 * xb - 1)) < 0.5
        assert (xa, ya) != (xb, yb)
    rows = [dict(r, x=p[0], y=p[1]) for p, r in res.rows.items()]
    png = plot_phase(
        rows,
        points,
        X.values,
        Y.values,
        ("Rinit", "Q0"),
        tmp_path / "p.png",
        quasisteady=[(1.0, 2.0), (5.0, 8.0)],
        title="fake",
    )
    assert png.stat().st_size > 10_000


def test_a_point_with_a_checkpoint_is_resumed_not_restarted(tmp_path):
    from femcell.io.results import read_csv
    from femcell.studies.phase import read_point, run_point

    short = load_scene("choke", ["numerics.h_surface=0.2", "stopping.t_end=0.05"])
    longer = short.replace({"stopping.t_end": 0.1})
    d = tmp_path / "p"
    assert run_point(short.to_dict(), str(d))["outcome"] == "t_end"
    assert read_point(d, longer) is None  # t_end extended: not finished for the longer scene
    # Mark the first row: a resume keeps the rows up to the checkpoint, a new run rewrites them.
    text = (d / "series.csv").read_text().splitlines()
    head, first = text[0].split(","), text[1].split(",")
    first[head.index("b_min")] = "0.123456"
    (d / "series.csv").write_text("\n".join([text[0], ",".join(first), *text[2:]]) + "\n")
    row = run_point(longer.to_dict(), str(d))
    assert row["outcome"] == "t_end" and row["t_final"] == pytest.approx(0.1)
    series = read_csv(d / "series.csv")
    assert series["b_min"][0] == 0.123456 and series["t"][-1] == pytest.approx(0.1)
    assert read_point(d, longer)["t_final"] == pytest.approx(0.1)


def test_three_outcomes_in_one_cell_meet_at_one_point(tmp_path):
    from femcell.io.phase_plot import boundary_segments, plot_phase

    # The cell of the choke diagram where t_end (10, 28), escaped (12, 28) and choked (10, 30),
    # (12, 30) meet: boundary points on its left, bottom and right edges.
    points = [
        dict(x=10.0, y=28.75, along="y", fixed=10.0, lo=28.5, hi=29.0),
        dict(x=10.75, y=28.0, along="x", fixed=28.0, lo=10.5, hi=11.0),
        dict(x=12.0, y=29.75, along="y", fixed=12.0, lo=29.5, hi=30.0),
    ]
    segments = boundary_segments([10.0, 12.0], [28.0, 30.0], points)
    centre = (np.mean([10.0, 10.75, 12.0]), np.mean([28.75, 28.0, 29.75]))
    assert len(segments) == 3 and all(b == pytest.approx(centre) for _, b in segments)
    assert {a for a, _ in segments} == {(p["x"], p["y"]) for p in points}
    corners = {(10.0, 28.0): "t_end", (12.0, 28.0): "escaped", (10.0, 30.0): "choked"}
    corners[(12.0, 30.0)] = "choked"
    rows = [dict(x=x, y=y, outcome=o, kind="grid") for (x, y), o in corners.items()]
    png = plot_phase(rows, points, [10.0, 12.0], [28.0, 30.0], ("Rinit", "Q0"), tmp_path / "c.png")
    assert png.stat().st_size > 5_000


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
    from femcell.io.phase_plot import plot_phase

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


def _known_diagram(tmp_path, refine=3):
    return phase_diagram(
        SCENE, X, Y, tmp_path, FakeRunner(), refine=refine, log=open(os.devnull, "w")
    )


@pytest.mark.parametrize("v", [3.3, 6.0, 7.3, 8.8])
def test_the_boundary_between_grid_rows_is_read_off_the_refined_boundary(tmp_path, v):
    from femcell.studies.phase_boundary import changes_along

    res = _known_diagram(tmp_path)
    (change,) = changes_along(res, "injection.Q0", v)  # choked iff Q0 > 2 Rinit - 1
    exact = (v + 1) / 2
    assert change["source"] == "interpolated"
    assert change["lo"] <= exact <= change["hi"] and change["lo"] <= change["at"] <= change["hi"]
    assert change["hi"] - change["lo"] < 0.5  # the bisection pinned it (grid step 1)
    assert abs(change["at"] - exact) < 0.1
    assert (change["outcome_lo"], change["outcome_hi"]) == ("choked", "escaped")


def test_the_boundary_on_a_grid_row_is_the_bisection_bracket(tmp_path):
    from femcell.studies.phase_boundary import changes_along

    res = _known_diagram(tmp_path)
    (change,) = changes_along(res, "injection.Q0", 4.3)
    assert change["source"] == "bisection"
    assert change["lo"] < 2.65 < change["hi"] and change["hi"] - change["lo"] == 1 / 8
    assert (change["outcome_lo"], change["outcome_hi"]) == ("choked", "escaped")
    assert changes_along(res, "injection.Q0", 0.3) == []  # all escaped: Q0 < 2 Rinit - 1
    assert changes_along(res, "injection.Q0", 11.0) == []  # outside the diagram


def test_the_boundary_along_the_x_key_and_the_summary_json(tmp_path):
    from femcell.studies.phase_boundary import changes_along, write_summary

    res = _known_diagram(tmp_path)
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


def test_a_bad_report_at_exits_2_before_anything_runs(tmp_path, capsys):
    from femcell.cli import main

    out = tmp_path / "d"
    args = ["phase-diagram", "choke", "--x", "bubble.Rinit=6:18:7", "--y", "injection.Q0=26:40:8"]
    for bad, words in (("cell.Rout=3", "--report-at"), ("injection.Q0=x", "numbers")):
        code = main([*args, "--out", str(out), "--report-at", bad])
        err = capsys.readouterr().err
        assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err
    for bad, words in (("tight", "a number or 'off'"), ("0", "must be > 0"), ("-1e-4", "> 0")):
        code = main([*args, "--out", str(out), f"--confirm-step-tol={bad}"])
        err = capsys.readouterr().err
        assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_the_confirmation_tolerance_of_the_command_line():
    from femcell.cli.phase_diagram import _confirm_step_tol
    from femcell.studies.phase_confirm import CONFIRM_STEP_TOL

    assert _confirm_step_tol(None, SCENE) == (CONFIRM_STEP_TOL, "")
    assert _confirm_step_tol("1e-4", SCENE) == (1e-4, "")
    off = "boundary not confirmed: --confirm-step-tol off"
    assert _confirm_step_tol("OFF", SCENE) == (None, off)
    tol, why = _confirm_step_tol(None, SCENE.replace({"numerics.step_tol": 2e-5}))
    assert tol is None and "step_tol = 2e-05 is already <= --confirm-step-tol 5e-05" in why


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
    from femcell.studies.phase_boundary import changes_along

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
    from femcell.studies.phase_boundary import changes_along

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
    from femcell.cli.phase_diagram import _draw  # the picture with the confirmation's squares

    assert _draw(res, SCENE, None, tmp_path).stat().st_size > 10_000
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
