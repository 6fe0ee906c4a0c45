"""Signals before a run steps, and two signals in quick succession: one line, the documented
status, promptly, and a record that tells the truth.

Used to (main at d44bbec, /work/coord/robust/before_signals*.txt): SIGTERM during the imports
killed femcell silently (-15); SIGTERM during a long set-up waited for the first step (13
minutes with numerics.h_surface = 1e-3); two SIGTERMs 20 ms apart left summary.json "running".
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest
from child import default_sigint
from run_records import record_problems

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
QUICK = ["--set", "numerics.h_surface=0.4", "--set", "numerics.h_max=0.4",
         "--set", "stopping.t_end=0.05", "--set", "output.checkpoint_every=4"]  # fmt: skip

# A set-up that never ends: Model.from_scene replaced by a wait in Python or a loop in C (where
# Python runs no signal handler), announced on stdout.
SETUP = """
import sys, time
import femcell.coupling.model as model
def endless(*args, **kwargs):
    print("SETUP", flush=True)
    {body}
model.Model.from_scene = endless
from femcell.cli import main
sys.exit(main(["run", "two-phase", "--out", {out!r}, "--quiet"]))
"""


def stop_in_setup(tmp_path: Path, body: str) -> tuple[int, str, float]:
    out = tmp_path / "run"
    code = SETUP.format(body=body, out=str(out))
    proc = subprocess.Popen([sys.executable, "-c", code], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    assert proc.stdout.readline().strip() == "SETUP"
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)  # the process itself (a child it left may hold the pipes a while)
    waited = time.monotonic() - sent
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, waited


def test_sigterm_in_a_python_set_up_stops_at_once(tmp_path):
    code, err, waited = stop_in_setup(tmp_path, "time.sleep(600)")
    assert code == 143 and waited < 10, (code, waited, err)
    assert err.strip() == "femcell run: interrupted by SIGTERM during set-up; no step taken"
    assert not (tmp_path / "run" / "summary.json").exists()  # nothing was written


def test_sigterm_in_a_set_up_inside_c_code_stops_at_once(tmp_path):
    """libc's system() waits in C (retrying on the signal) with the GIL released, as gmsh's
    meshing does (ctypes): no Python handler runs until it returns; the watcher thread ends the
    process after the grace second."""
    body = "import ctypes; ctypes.CDLL(None).system(b'exec >/dev/null 2>&1; sleep 20')"
    code, err, waited = stop_in_setup(tmp_path, body)
    assert code == 143 and waited < 10, (code, waited, err)
    assert err.strip() == "femcell run: interrupted by SIGTERM during set-up; no step taken"
    assert not (tmp_path / "run" / "summary.json").exists()


def test_sigterm_while_importing_is_one_line(tmp_path):
    code = (
        "import os, signal, sys, threading, runpy\n"
        f"sys.argv = ['femcell', 'run', 'two-phase', '--out', {str(tmp_path / 'o')!r}]\n"
        "threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGTERM)).start()\n"
        "runpy.run_module('femcell', run_name='__main__')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True)
    assert proc.returncode == 143 and "Traceback" not in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


# A module whose import takes a signal and, as a C extension's initialisation does, turns any
# exception raised there into an error of its own (numpy, CI of 2026-12-22: "ImportError:
# PyCapsule_Import could not import module 'datetime'", a traceback and status 1).
MANGLING_MODULE = """
import os, signal, time
try:
    os.kill(os.getpid(), signal.{name})
    time.sleep(5)
except BaseException:
    raise ImportError("initialization failed") from None
"""
IMPORTING_COMMAND = """
import importlib, sys
import femcell.cli as cli
parser = cli.build_parser
cli.build_parser = lambda: (importlib.import_module("mangling_module"), parser())[1]
sys.exit(cli.main(["scenes"]))
"""


@pytest.mark.parametrize("name", ["SIGTERM", "SIGINT"])
def test_a_signal_inside_an_import_is_one_line_not_the_modules_error(tmp_path, name):
    (tmp_path / "mangling_module.py").write_text(MANGLING_MODULE.format(name=name))
    env = {**ENV, "PYTHONPATH": f"{ROOT}{os.pathsep}{tmp_path}"}
    proc = subprocess.run([sys.executable, "-c", IMPORTING_COMMAND], env=env,
                          capture_output=True, text=True, timeout=120,
                          preexec_fn=default_sigint)  # fmt: skip
    signum = getattr(signal, name)
    assert proc.returncode == 128 + signum, proc.stderr
    assert proc.stderr.strip() == f"femcell: interrupted ({name})", proc.stderr


def test_two_sigterms_20_ms_apart_leave_a_true_record(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "femcell", "run", "two-phase", *QUICK]
    cmd += ["--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, env=ENV, stderr=subprocess.PIPE, text=True)
    series = out / "series.csv"
    while proc.poll() is None:
        if series.is_file() and series.read_text().count("\n") > 6:
            proc.send_signal(signal.SIGTERM)
            time.sleep(0.02)
            proc.send_signal(signal.SIGTERM)
            break
        time.sleep(0.005)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "Traceback" not in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "interrupted", summary
    assert record_problems(out) == []
    resumed = subprocess.run([*cmd[:4], "--out", str(out), "--resume", "--quiet"], env=ENV,
                             capture_output=True, text=True)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    assert record_problems(out) == []
    assert json.loads((out / "summary.json").read_text())["outcome"] == "t_end"


def test_a_setup_signal_a_callback_swallowed_is_raised_again(capsys):
    """A handler's SetupInterrupted raised inside a C extension's callback (h5py's import logs
    through Python) is printed as "Exception ignored" and dropped; the command must still stop
    (143, one line) when it goes on, not run to the end with rc 0."""
    from femcell import cli

    cli._PENDING.clear()
    cli.note_setup_signal(signal.SIGTERM)  # what the handler records before it raises
    assert cli.main(["scenes"]) == 143
    assert capsys.readouterr().err.strip() == "femcell: interrupted (SIGTERM)"
    assert cli.main(["scenes"]) == 0  # reported once: the pending signal is cleared


def test_a_setup_signal_an_extension_turned_into_an_import_error(monkeypatch, capsys):
    """A signal while an extension module initialises comes back as "ImportError:
    initialization failed": still the interruption (143), not a failed run (1)."""
    from femcell import cli

    def interrupted_import(args):
        cli.note_setup_signal(signal.SIGTERM)
        raise ImportError("initialization failed")

    parser_build = cli.build_parser

    def build():
        parser = parser_build()
        parse = parser.parse_args

        def parse_args(argv=None):
            args = parse(argv)
            args.func = interrupted_import  # the command's import fails under the signal
            return args

        parser.parse_args = parse_args
        return parser

    monkeypatch.setattr(cli, "build_parser", build)
    cli._PENDING.clear()
    assert cli.main(["scenes"]) == 143
    assert capsys.readouterr().err.strip() == "femcell: interrupted (SIGTERM)"


# A run whose third profile append waits inside the open profiles.h5 (announced on stdout)
# and leaves a mark when that write has gone on to its end.
SLOW_APPEND = """
import sys, time
import femcell.io.output as output
ensure_space, calls = output.ensure_space, []
def slow(path, nbytes):
    if path.name == "profiles.h5":
        calls.append(path)
        if len(calls) == 3:
            print("WRITING", flush=True)
            time.sleep(3)
            (path.parent / "write-went-on").write_text("")
    return ensure_space(path, nbytes)
output.ensure_space = slow
from femcell.cli import main
sys.exit(main(["run", "two-phase", *{quick!r}, "--out", {out!r}, "--quiet"]))
"""


def test_a_second_sigterm_during_an_hdf5_append_waits_for_its_end(tmp_path):
    """Used to: the second signal ended the process inside the open HDF5 file."""
    out = tmp_path / "run"
    code = SLOW_APPEND.format(quick=QUICK, out=str(out))
    proc = subprocess.Popen([sys.executable, "-c", code], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    assert proc.stdout.readline().strip() == "WRITING"
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "Traceback" not in err, err
    assert (out / "write-went-on").exists(), "the process ended inside the HDF5 write"
    assert "second SIGTERM" in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "interrupted", summary
    with h5py.File(out / "profiles.h5", "r") as f:  # opens, every column as long as t
        assert {f[name].shape[0] for name in ("t", "b", "p", "w", "R", "m")} == {3}
    assert record_problems(out) == [], record_problems(out)
