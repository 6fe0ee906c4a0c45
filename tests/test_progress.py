"""The progress bar, and quiet runs: nothing on stderr, the answer on stdout."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from femcell.io.progress import ProgressBar

ROOT = Path(__file__).resolve().parents[1]


def test_bar_shows_t_against_t_end_and_the_step_numbers():
    stream = io.StringIO()
    bar = ProgressBar(2.0, True, stream=stream, terminal=True)
    bar.update(0.5, 3.25, 0.8125, 1e-3)
    bar.update(1.0, 4.5, 0.75, 2e-3)
    assert bar._bar.n == 1.0 and bar._bar.total == 2.0  # half way in t, not in steps
    bar.close("escaped")
    text = stream.getvalue()
    assert "t=1/2" in text and " 50%" in text and "R=4.5" in text
    assert "b_min=0.7500" in text and "dt=2.00e-03" in text
    assert "escaped" in text and "<" in text  # the elapsed<remaining (ETA) field


def test_bar_is_off_when_quiet_or_not_rank_0_and_plain_without_a_terminal():
    for kwargs in ({"quiet": True}, {"rank": 1}):
        stream = io.StringIO()
        bar = ProgressBar(1.0, False, stream=stream, terminal=True, **kwargs)
        bar.update(0.5, 0.0, 0.9, 1e-3)
        bar.close()
        assert stream.getvalue() == ""
    stream = io.StringIO()  # a StringIO is no terminal: plain lines, at most one per every_s
    bar = ProgressBar(1.0, False, stream=stream, every_s=3600)
    assert bar._bar is None
    bar.update(0.25, 0.0, 0.9, 1e-3)
    bar.update(0.5, 0.0, 0.85, 1e-3)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1 and "t=0.25/1 " in lines[0] and "R=" not in lines[0]


def test_quiet_run_with_a_fresh_compiler_cache_writes_nothing_on_stderr(tmp_path):
    """The first run compiles every form (FFCx JIT into $XDG_CACHE_HOME/fenics); --quiet must
    still leave stderr empty, and the summary line with the run directory goes to stdout."""
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"), PYTHONPATH=str(ROOT))
    env.pop("FEMCELL_DEBUG", None)
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "femcell", "run", "single-phase", "--out", str(out), "--quiet"]
    cmd += ["--set", "numerics.h_surface=0.4", "--set", "numerics.h_max=0.5"]
    cmd += ["--set", "stopping.t_end=0.01", "--set", "cell.Rout=3"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert any((tmp_path / "cache" / "fenics").iterdir())  # the forms were compiled afresh
    assert proc.stderr == ""
    assert proc.stdout.startswith("single-phase: t_end at t = 0.01") and str(out) in proc.stdout


@pytest.mark.parametrize("verbose", [False, True])
def test_compiler_log_only_with_verbose(verbose):
    import logging

    from femcell.io.progress import quiet_compilers

    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    root = logging.getLogger()
    old = root.level
    root.addHandler(handler)
    try:
        quiet_compilers(verbose)
        root.setLevel(logging.INFO)  # what setuptools does before every compilation
        logging.info("running build_ext")
        logging.warning("a real warning")
        logging.getLogger("femcell.stepping").info("band moved to [1, 2]")
    finally:
        root.removeHandler(handler)
        root.setLevel(old)
        quiet_compilers(False)
    assert ("running build_ext" in stream.getvalue()) == verbose
    assert "a real warning" in stream.getvalue()
    assert "band moved to" in stream.getvalue()  # femcell's own INFO records are never filtered
