"""Interrupts and full disks lose nothing, and the record tells the truth.

Each test's docstring says what used to happen (reproduced on main before the fix).
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_resume import QUICK_SETS, assert_same_series, quick_scene

import femcell.io.durable as durable
import femcell.io.output as output
from femcell.cli import main
from femcell.io.output import OutputError
from femcell.io.results import load_checkpoint, load_run, read_csv
from femcell.simulation import run

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest.fixture(scope="module")
def reference():
    return run(quick_scene(), None, progress=False).series


def start_run(out: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "femcell", "run", "two-phase", *QUICK_SETS, *extra]
    return subprocess.Popen(
        [*cmd, "--out", str(out), "--quiet"], env=ENV, stderr=subprocess.PIPE, text=True
    )


def signal_after_rows(proc: subprocess.Popen, out: Path, rows: int, sig: int) -> str:
    """Send ``sig`` once series.csv holds ``rows`` rows; returns the run's stderr."""
    series = out / "series.csv"
    while proc.poll() is None:
        if series.is_file() and series.read_text().count("\n") > rows:
            proc.send_signal(sig)
            break
        time.sleep(0.01)
    return proc.communicate()[1]


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_checkpoints_and_records_interrupted(tmp_path, reference, sig, code):
    """Used to: the process died (143; SIGINT printed a 35-line KeyboardInterrupt traceback)
    and summary.json said "running" forever, with t_final/steps of the last checkpoint."""
    out = tmp_path / "run"
    err = signal_after_rows(start_run(out), out, 10, sig)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert f"interrupted by {signal.Signals(sig).name}" in lines[0] and "--resume" in lines[0]
    data = load_run(out)
    assert data.summary["outcome"] == "interrupted"
    assert data.summary["t_final"] == data.series["t"][-1]
    assert data.summary["steps"] == data.series["t"].size
    ck = load_checkpoint(out)
    assert ck["t"] == data.series["t"][-1] and ck["steps"] == data.series["t"].size
    assert data.profiles["t"][-1] == data.series["t"][-1]
    assert main(["run", "--out", str(out), "--resume", "--quiet"]) == 0
    assert_same_series(out, reference)


def test_signal_exit_status(tmp_path):
    """The exit status is 128 + the signal number, as a shell reports a killed job."""
    out = tmp_path / "run"
    proc = start_run(out)
    signal_after_rows(proc, out, 3, signal.SIGTERM)
    assert proc.returncode == 143


@pytest.fixture
def tiny_disk(tmp_path):
    """A 768 KiB tmpfs (root only; the containers and CI run as root): room for the quick
    run's first checkpoint (234 KB since it holds the kept LU and the coupled vectors) beside
    its profiles, not for the second (the atomic replace needs both at once)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=768k", "tmpfs", str(mnt)], check=True)
    yield mnt
    subprocess.run(["umount", str(mnt)], check=True)


def test_full_disk_fails_cleanly_and_resumes(tiny_disk, reference):
    """Used to: a storm of h5py tracebacks, then a PETSc segfault (exit 59 or 139),
    summary.json stuck at "running", series.csv cut mid-row ("2.44857496" without a
    newline)."""
    out = tiny_disk / "run"
    proc = start_run(out, "--set", "output.fields_every=0")
    err = proc.communicate()[1]
    assert proc.returncode == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "no space left on device writing" in lines[0], err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "failed" and "no space left on device" in summary["message"]
    for name in ("series.csv", "diagnostics.csv"):
        text = (out / name).read_text()
        assert text.endswith("\n")
        assert np.genfromtxt(out / name, delimiter=",", names=True).size == summary["steps"]
    subprocess.run(["mount", "-o", "remount,size=16m", str(tiny_disk)], check=True)
    assert main(["run", "--out", str(out), "--resume", "--quiet"]) == 0
    assert_same_series(out, reference)
    assert load_run(out).summary["outcome"] == "t_end"


def test_rows_are_whole_when_a_write_fails(tmp_path, monkeypatch):
    """Used to: a full disk left series.csv cut mid-row, which broke numpy.genfromtxt while
    load_run silently dropped it. Now a failed write is cut back in both files."""
    real_write, calls = os.write, []

    def full_disk_write(fd, data):
        if os.readlink(f"/proc/self/fd/{fd}").endswith("diagnostics.csv"):
            calls.append(len(data))
        if len(calls) == 4:  # the diagnostics row of step 4: half of it fits
            real_write(fd, data[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, data)

    out = tmp_path / "run"
    scene = quick_scene("output.profiles_every=1000")
    monkeypatch.setattr(durable.os, "write", full_disk_write)
    summary = run(scene, out, progress=False).summary
    assert summary["outcome"] == "failed"
    assert summary["message"] == f"no space left on device writing {out / 'diagnostics.csv'}"
    for name in ("series.csv", "diagnostics.csv"):
        assert (out / name).read_text().endswith("\n")
        assert read_csv(out / name)["t"].size == 3
    assert json.loads((out / "summary.json").read_text())["outcome"] == "failed"


def test_summary_is_written_in_place_on_a_full_disk(tmp_path, monkeypatch):
    """Used to: summary.json stayed "running" when the disk was full. The final summary now
    overwrites the old file's blocks when a copy does not fit."""
    w = output.RunWriter(tmp_path, None, quick_scene(), np.linspace(0, 1, 5), True)

    def no_room(path, data):
        raise OutputError(errno.ENOSPC, f"no space left on device writing {path}")

    monkeypatch.setattr(output, "replace_atomically", no_room)
    w.finish({"outcome": "failed", "message": "no space left on device writing x"})
    assert json.loads((tmp_path / "summary.json").read_text())["outcome"] == "failed"
