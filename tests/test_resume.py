"""Resume that cannot lie: the run directory knows its scene, a finished run stays finished, a
bad directory or checkpoint is refused in one line before anything is written.

Each test's docstring says what used to happen (reproduced on main before the fix).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from femcell.cli import main
from femcell.config.toml_io import load_scene, parse_override
from femcell.io.results import load_checkpoint, load_run
from femcell.io.rundir import RunDirError, check_resume, scene_hash
from femcell.simulation import Simulation, run
from femcell.stepping.observers import RunObserver

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# A coarse, short two-phase run (about 40 steps) with frequent checkpoints.
QUICK = [
    "numerics.h_surface=0.4",
    "numerics.h_max=0.4",
    "stopping.t_end=0.2",
    "output.checkpoint_every=4",
    "output.fields_every=0",
]
QUICK_SETS = sum((["--set", s] for s in QUICK), [])
COLUMNS = ("t", "R", "Rdot", "p_b", "Q", "b_min")


class Crash(Exception):
    """Stands for a kill -9 between two steps: nothing after it is written."""


class StopAfter(RunObserver):
    """Ends the run after ``steps`` accepted steps: "interrupted" (a clean stop, as on SIGTERM)
    or, with ``crash``, by raising Crash (no clean stop: the summary stays "running")."""

    def __init__(self, steps: int, crash: bool = False):
        self.steps, self.crash = steps, crash

    def on_start(self, start) -> None:
        self.start = start

    def stop_requested(self) -> str | None:
        if self.start.accepted_steps() < self.steps:
            return None
        if self.crash:
            raise Crash
        self.stop_reason = "interrupted by the test"
        return "interrupted"


def quick_scene(*extra: str):
    return load_scene("two-phase", [*QUICK, *extra])


@pytest.fixture(scope="module")
def reference():
    """The uninterrupted quick run, in memory."""
    return run(quick_scene(), None, progress=False).series


def assert_same_series(out_dir, reference, rtol=1e-10):
    series = load_run(out_dir).series
    assert series["t"].size == reference["t"].size
    for key in COLUMNS:
        scale = np.maximum(1.0, np.abs(reference[key]))
        assert np.max(np.abs(series[key] - reference[key]) / scale) < rtol, key


def files_of(path):
    return {p.name: p.read_bytes() for p in sorted(path.iterdir()) if p.is_file()}


def cli(*args):
    return main(["run", *args, "--quiet"])


def test_resume_refuses_a_changed_scene_naming_the_key(tmp_path, capsys):
    """Used to: `--resume --set injection.Q0=29` exited 0 with Q = 20 before the checkpoint
    and 29 after, and summary.json claimed Q0 = 29 for the whole run."""
    out = tmp_path / "run"
    assert cli("two-phase", *QUICK_SETS, "--out", str(out)) == 0
    before = files_of(out)
    args = ["two-phase", *sum((["--set", s] for s in [*QUICK, "injection.Q0=29"]), [])]
    capsys.readouterr()
    assert cli(*args, "--out", str(out), "--resume") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "injection.Q0 = 29.0 differs from the run's 20.0" in err
    law = ["two-phase", *sum((["--set", s] for s in [*QUICK, "injection.law=syringe"]), [])]
    assert cli(*law, "--set", "injection.p_a=5", "--out", str(out), "--resume") == 2
    assert "injection.law = 'syringe' differs" in capsys.readouterr().err
    assert files_of(out) == before  # refused before anything was written


def test_first_difference_covers_every_decisive_key(tmp_path):
    """Used to: nothing was compared. Every physical and numerical key now counts; the name,
    the output cadence and a later t_end do not."""
    base = quick_scene()
    run(base, tmp_path, progress=False, resume=False)
    for override, key in [
        ("numerics.step_tol=0.01", "numerics.step_tol"),
        ("bubble.Gamma=1.0", "bubble.Gamma"),
        ("cell.Rout=21", "cell.Rout"),
        ("stopping.b_choke=0.1", "stopping.b_choke"),
        ("numerics.h_rim=0.05", "numerics.h_rim"),
        ("stopping.t_end=0.1", "stopping.t_end"),
    ]:
        with pytest.raises(RunDirError, match=key.replace(".", r"\.")):
            check_resume(tmp_path, base.replace(dict([parse_override(override)])))
    assert scene_hash(base) == scene_hash(base.replace({"name": "x", "output.profiles_every": 3}))
    assert scene_hash(base) == load_checkpoint(tmp_path)["scene_hash"]


def test_resume_without_scene_takes_the_stored_one(tmp_path, reference):
    """Used to: the scene argument was required, so a resume had to restate the scene and
    could restate it wrongly."""
    out = tmp_path / "run"
    with pytest.raises(Crash):  # dies after 11 steps, between steps, without a clean stop
        run(quick_scene(), out, progress=False, observers=[StopAfter(11, crash=True)])
    assert load_run(out).summary["outcome"] == "running"
    assert cli("--out", str(out), "--resume") == 0
    assert_same_series(out, reference)
    assert load_run(out).summary["outcome"] == "t_end"


def test_finished_run_resumes_to_itself(tmp_path, capsys):
    """Used to: an escaped run resumed got one more row with R = 20.016 > Rout and p_b < 0, a
    second resume failed with IndexError and flipped summary.json back to "running"."""
    out = tmp_path / "escaped"
    scene = ["--set", "cell.Rout=3", "--set", "bubble.Rinit=2.7", *QUICK_SETS]
    assert cli("two-phase", *scene, "--out", str(out)) == 0
    assert load_run(out).summary["outcome"] == "escaped"
    before = files_of(out)
    capsys.readouterr()
    for _ in range(2):
        assert cli("--out", str(out), "--resume") == 0
        err = capsys.readouterr().err
        assert "already finished (escaped" in err and "nothing to do" in err
    assert files_of(out) == before
    again = Simulation(load_scene(out / "scene.toml"), out, progress=False, resume=True)
    assert again.already_finished and again.run().outcome == "escaped"
    assert files_of(out) == before


def test_a_t_end_run_may_be_extended(tmp_path):
    """A run that ended at t_end continues to a later t_end (only that key may grow)."""
    out = tmp_path / "run"
    assert cli("two-phase", *QUICK_SETS, "--set", "stopping.t_end=0.1", "--out", str(out)) == 0
    assert cli("--out", str(out), "--resume") == 0  # same t_end: nothing to do
    assert load_run(out).series["t"][-1] == pytest.approx(0.1)
    assert cli("two-phase", *QUICK_SETS, "--out", str(out), "--resume") == 0
    assert load_run(out).series["t"][-1] == pytest.approx(0.2)
    assert load_scene(out / "scene.toml").stopping.t_end == 0.2


def test_existing_run_needs_overwrite_or_resume(tmp_path, capsys):
    """Used to: `femcell run SCENE --out D` into an existing run silently replaced it (and kept
    its stale checkpoint and fields)."""
    out = tmp_path / "run"
    args = ["two-phase", *QUICK_SETS, "--set", "stopping.t_end=0.05", "--out", str(out)]
    assert cli(*args) == 0
    before = files_of(out)
    capsys.readouterr()
    assert cli(*args) == 2
    err = capsys.readouterr().err.strip()
    assert "already holds a run" in err and "--overwrite" in err and len(err.splitlines()) == 1
    assert files_of(out) == before
    (out / "notes.txt").write_text("mine")
    assert cli(*args[:-2], "--set", "stopping.t_end=0.03", "--out", str(out), "--overwrite") == 0
    assert load_run(out).series["t"][-1] == pytest.approx(0.03)
    assert (out / "notes.txt").read_text() == "mine"  # only the run's own files are replaced
    assert load_checkpoint(out)["t"] == pytest.approx(0.03)


def test_out_naming_a_file_is_one_line(tmp_path, capsys):
    """Used to: a FileExistsError / NotADirectoryError traceback, exit 1."""
    (tmp_path / "f").write_text("")
    for out in (tmp_path / "f", tmp_path / "f" / "sub"):
        assert cli("two-phase", "--out", str(out)) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "file" in err and "Traceback" not in err
    assert (tmp_path / "f").read_text() == ""


def test_failed_resume_writes_nothing(tmp_path, capsys):
    """Used to: `--resume` into an empty directory created series.csv, profiles.h5 and a
    "running" summary.json, then failed."""
    (tmp_path / "empty").mkdir()
    assert cli("two-phase", "--out", str(tmp_path / "empty"), "--resume") == 2
    assert "holds no run" in capsys.readouterr().err
    assert list((tmp_path / "empty").iterdir()) == []
    assert cli("two-phase", "--out", str(tmp_path / "absent"), "--resume") == 2
    assert not (tmp_path / "absent").exists()


@pytest.mark.parametrize("damage", ["truncated", "empty", "missing"])
def test_corrupt_checkpoint_is_one_line_naming_the_file(tmp_path, capsys, damage):
    """Used to: a truncated checkpoint raised zipfile.BadZipFile (traceback, exit 1), an empty
    one said "Cannot load file containing pickled data when allow_pickle=False"."""
    out = tmp_path / "run"
    run(quick_scene(), out, progress=False, observers=[StopAfter(10)])
    ck = out / "checkpoint.npz"
    if damage == "truncated":
        ck.write_bytes(ck.read_bytes()[: ck.stat().st_size // 2])
    elif damage == "empty":
        ck.write_bytes(b"")
    else:
        ck.unlink()
    before = files_of(out)
    capsys.readouterr()
    assert cli("--out", str(out), "--resume") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(ck) in err and "Traceback" not in err
    assert files_of(out) == before


def test_resume_after_kill_9(tmp_path, reference):
    """Used to be untested: a run killed with SIGKILL (no clean stop, rows past the last
    checkpoint, summary "running") resumes to the uninterrupted series."""
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": ROOT}
    cmd = [sys.executable, "-m", "femcell", "run", "two-phase", *QUICK_SETS, "--out", str(out)]
    proc = subprocess.Popen([*cmd, "--quiet"], env=env, stderr=subprocess.PIPE)
    series = out / "series.csv"
    while proc.poll() is None:
        if series.is_file() and series.read_text().count("\n") >= 12:  # header + 11 rows
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.01)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    assert load_run(out).summary["outcome"] == "running"
    assert cli("--out", str(out), "--resume") == 0
    assert_same_series(out, reference)
