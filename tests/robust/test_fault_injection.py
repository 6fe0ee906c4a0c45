"""Damage each file of a run directory in turn: a resume restores a true record or refuses.

The rule (issue 25): ``femcell run --out DIR --resume`` either restores a consistent record
(recomputing from the last checkpoint whatever the files lack: the same series as the run
that was never stopped, and every record true, see run_records.py), or refuses with exit
status 2 and touches nothing (every file's bytes unchanged).

Two stopped runs are damaged: one interrupted cleanly (as by SIGTERM: a checkpoint at its last
step, outcome "interrupted") and one killed (as by kill -9: rows past the last checkpoint,
summary "running"). Each file the run wrote is deleted, emptied, cut (the last row of a text
file, the second half of a binary one) or overwritten in its middle with garbage.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from run_records import assert_series_equal, record_problems, series_columns, snapshot

from femcell.cli import main
from femcell.config.toml_io import load_scene
from femcell.simulation import run
from femcell.stepping.observers import RunObserver

# A coarse two-phase run to t_end = 0.05 (18 steps), stopped after step 10; checkpoints every
# 4 steps, fields every 4 (so that every kind of file exists).
SETS = [
    "numerics.h_surface=0.4",
    "numerics.h_max=0.4",
    "stopping.t_end=0.05",
    "output.checkpoint_every=4",
    "output.fields_every=4",
]
STOP_AFTER = 10
#: Every file a stopped run leaves (test_every_file_is_damaged checks the list is complete).
RUN_FILES = (
    "checkpoint.npz",
    "diagnostics.csv",
    "fields.h5",
    "fields.xdmf",
    "fields_final.pvd",
    "fields_final.vtu",
    "fields_p1.h5",
    "fields_p1.xdmf",
    "profiles.h5",
    "scene.toml",
    "series.csv",
    "summary.json",
)
#: A killed run has not written its final fields.
LEFT = {
    "interrupted": RUN_FILES,
    "killed": tuple(n for n in RUN_FILES if not n.startswith("fields_final")),
}
TEXT = (".csv", ".json", ".toml", ".xdmf", ".pvd")
DAMAGES = ("delete", "empty", "cut", "garbage")
CASES = [
    pytest.param(kind, name, how, id=f"{kind}-{name}-{how}")
    for kind, names in LEFT.items()
    for name in names
    for how in DAMAGES
]


class Killed(Exception):
    """Stands for kill -9 between two steps: nothing after it is written."""


class Stop(RunObserver):
    """Stops the run after STOP_AFTER steps: cleanly ("interrupted") or by Killed."""

    def __init__(self, kill: bool):
        self.kill = kill

    def on_start(self, start) -> None:
        self.accepted_steps = start.accepted_steps

    def stop_requested(self) -> str | None:
        if self.accepted_steps() < STOP_AFTER:
            return None
        if self.kill:
            raise Killed
        self.stop_reason = "interrupted by the test"
        return "interrupted"


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference") / "run"
    assert main(["run", "two-phase", *sum((["--set", s] for s in SETS), []), "--out", str(out),
                 "--quiet"]) == 0  # fmt: skip
    return series_columns(out)


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """The two stopped runs, by kind."""
    runs = {}
    for kind in LEFT:
        runs[kind] = out = tmp_path_factory.mktemp(kind) / "run"
        try:
            run(
                load_scene("two-phase", SETS),
                out,
                progress=False,
                observers=[Stop(kind == "killed")],
            )
        except Killed:
            pass
    return runs


def damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "delete":
        path.unlink()
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "cut" and path.suffix in TEXT:
        lines = data.splitlines(keepends=True)
        path.write_bytes(b"".join(lines[:-1]))
    elif how == "cut":
        path.write_bytes(data[: len(data) // 2])
    elif how == "garbage":
        middle = len(data) // 2
        path.write_bytes(data[:middle] + bytes(range(7, 71)) + data[middle + 64 :])
    else:
        raise AssertionError(how)


@pytest.mark.parametrize("kind", LEFT)
def test_every_file_is_damaged(stopped, kind):
    """The matrix below covers every file a stopped run leaves."""
    assert tuple(sorted(p.name for p in stopped[kind].iterdir())) == LEFT[kind]


@pytest.mark.parametrize("kind, name, how", CASES)
def test_resume_restores_or_refuses(stopped, reference, tmp_path, capsys, kind, name, how):
    out = tmp_path / "run"
    shutil.copytree(stopped[kind], out)
    damage(out / name, how)
    before = snapshot(out)
    code = main(["run", "--out", str(out), "--resume", "--quiet"])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
        assert snapshot(out) == before, "a refused resume changed the directory"
        return
    assert code == 0, err
    assert record_problems(out) == []
    assert_series_equal(out, reference)


@pytest.mark.parametrize("kind", LEFT)
def test_undamaged_resume_is_the_reference(stopped, reference, tmp_path, kind):
    """The control: without damage, both stopped runs resume to the uninterrupted series."""
    out = tmp_path / "run"
    shutil.copytree(stopped[kind], out)
    assert main(["run", "--out", str(out), "--resume", "--quiet"]) == 0
    assert record_problems(out) == []
    assert_series_equal(out, reference)
    assert np.all(np.isfinite(series_columns(out)["p_b"]))
    assert os.path.getsize(out / "checkpoint.npz") > 0
