"""The issue's examples of arguments each command used to check only once its work had begun
(or never): each is now refused at once with status 2 and one line naming the argument.

What they used to do (main at d44bbec, /work/coord/robust/before.txt) is in each case's id.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from femcell.cli import main


@pytest.fixture
def places(tmp_path):
    (tmp_path / "not-a-run").mkdir()
    run = tmp_path / "a-run"
    run.mkdir()
    (run / "summary.json").write_text('{"outcome": "t_end", "steps": 1, "t_final": 0.1}')
    (run / "series.csv").write_text("t,R,Rdot,p_b,Q,b_min,r_bmin\n0.1,1,1,1,1,1,1\n")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(stat.S_IRUSR | stat.S_IXUSR)
    yield tmp_path
    locked.chmod(stat.S_IRWXU)


CASES = [
    # (argv with @ for the folder, what the one line must name); ids: what it did before
    pytest.param(["threshold", "--Rout", "5", "--rtol", "0"], "--rtol", id="rtol-0-hung"),
    pytest.param(["threshold", "--Rout", "5", "--rtol", "nan"], "--rtol", id="rtol-nan-rc0"),
    pytest.param(["threshold", "--Rout", "5", "--hi", "1e300"], "--hi", id="hi-huge-ran"),
    pytest.param(
        [
            "sweep",
            "two-phase",
            "--param",
            "injection.Q0",
            "--values",
            "1,2",
            "--out",
            "@/s",
            "--workers",
            "0",
        ],
        "--workers",
        id="workers-0-ran",
    ),  # fmt: skip
    pytest.param(
        ["infer-flux", "@/a-run", "--Gamma", "nan", "--C", "0"], "--Gamma", id="Gamma-nan-ran"
    ),  # fmt: skip
    pytest.param(
        ["infer-flux", "@/a-run", "--Gamma", "-1", "--C", "0"],
        "--Gamma",
        id="Gamma-negative-built-a-table",
    ),  # fmt: skip
    pytest.param(
        ["wave", "--Rdot", "1", "--profiles", "@/missing/p.csv"],
        "--profiles",
        id="profiles-missing-folder-computed-first",
    ),  # fmt: skip
    pytest.param(["plot", "@/not-a-run"], "not a run directory", id="plot-non-run"),
    pytest.param(
        ["export", "@/not-a-run", "--format", "vtu"], "not a run directory", id="export-non-run"
    ),  # fmt: skip
    pytest.param(
        ["export", "@/a-run", "--format", "ply"], "--format", id="export-ply-dropped-the-fields"
    ),  # fmt: skip
    pytest.param(["run", "two-phase", "--out", ""], "--out", id="run-out-empty"),
    pytest.param(
        ["run", "two-phase", "--out", "@/locked/run"],
        "cannot write",
        id="run-out-unwritable-failed-after-set-up",
    ),  # fmt: skip
    pytest.param(
        ["run", "two-phase", "--out", "/proc/femcell-run"],
        "cannot write",
        id="run-out-unwritable-even-for-root",
    ),  # fmt: skip
    pytest.param(
        ["run", "two-phase", "--set", "numerics.petsc.pc_type='nonexistent'", "--out", "@/r"],
        "numerics.petsc.pc_type",
        id="petsc-option-rc1",
    ),  # fmt: skip
]


@pytest.mark.parametrize("argv, names", CASES)
def test_bad_argument_is_refused_at_once(places, capsys, argv, names):
    if os.geteuid() == 0 and "@/locked" in argv[-1]:  # root writes anywhere: this one passes
        argv = [*argv[:-1], "/proc/femcell-run"]  # then the case above stands for it
    code = main([a.replace("@", str(places)) for a in argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert names in err, err
    assert not (Path(places) / "r").exists() and not (Path(places) / "s").exists()
