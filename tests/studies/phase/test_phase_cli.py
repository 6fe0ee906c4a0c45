"""`femcell phase-diagram`: bad input exits 2 before anything runs; one real tiny grid on the
pool checks the pool, the tables, the picture and the rerun."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from femcell.io.results import load_run

ROOT = Path(__file__).resolve().parents[3]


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
