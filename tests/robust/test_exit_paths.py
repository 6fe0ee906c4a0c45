"""Exit paths of the command line: bad files, closed pipes, Ctrl-C and PETSc's own refusals end
in one line (or none) with the documented status, never in a traceback.

Docstrings say what used to happen (reproduced on main at e72526e).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from child import default_sigint

import femcell.cli as cli
from femcell.cli import main
from femcell.config.validation import SceneError
from femcell.coupling.petsc_check import check_petsc_options

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_non_utf8_scene_file(tmp_path, capsys):
    """Used to: exit 1, "failed: UnicodeDecodeError: 'utf-8' codec can't decode byte 0xff"."""
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'name = "caf\xe9"\n[injection]\nlaw = "incompressible"\n')
    assert main(["show", str(path)]) == 2
    err = one_line(capsys)
    assert "is not UTF-8 text (byte 0xe9 at offset 11)" in err


def test_scene_path_that_is_a_directory(tmp_path, capsys):
    (tmp_path / "d.toml").mkdir()
    assert main(["show", str(tmp_path / "d.toml")]) == 2
    assert "cannot be read: Is a directory" in one_line(capsys)


def test_closed_stdout_ends_quietly():
    """Used to: `femcell show two-phase | head -1` ended "failed: BrokenPipeError: [Errno 32]
    Broken pipe" with status 1 (when head closed the pipe before femcell finished)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "femcell", "show", "two-phase"],
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # the reader is gone before femcell writes a byte
    err = proc.stderr.read().decode()
    assert proc.wait() == 128 + signal.SIGPIPE and err == ""


def test_ctrl_c_in_a_command_is_one_line(monkeypatch, capsys):
    def interrupted(argv):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_main", interrupted)
    assert main(["show", "two-phase"]) == 130
    assert one_line(capsys) == "femcell: interrupted (SIGINT)"


def test_ctrl_c_while_importing_is_one_line(tmp_path):
    """Used to: SIGINT during the imports printed a 20-line Python traceback (status -2)."""
    code = (
        "import os, signal, sys, threading, runpy\n"
        f"sys.argv = ['femcell', 'run', 'two-phase', '--out', {str(tmp_path / 'o')!r}]\n"
        "threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()\n"
        "runpy.run_module('femcell', run_name='__main__')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True,
                          preexec_fn=default_sigint)  # fmt: skip
    assert "Traceback" not in proc.stderr and proc.returncode == 130, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


@pytest.mark.parametrize(
    "options, message",
    [
        ({"pc_type": "nonexistent"}, "pc_type = 'nonexistent': PETSc refuses it (Unable to find"),
        ({"ksp_type": "gmresx"}, "ksp_type = 'gmresx': PETSc refuses it (Unable to find"),
        ({"snes_type": "nope"}, "snes_type = 'nope': PETSc refuses it (Unable to find"),
        ({"snes_max_it": "2.5"}, "snes_max_it = '2.5': PETSc refuses it (Input string 2.5 has"),
        ({"ksp_type": "preonly", "snes_rtol": "abc"}, "snes_rtol = 'abc': PETSc refuses it"),
    ],
)
def test_petsc_options_petsc_refuses(options, message):
    with pytest.raises(SceneError) as err:
        check_petsc_options(options)
    assert str(err.value).startswith(f"numerics.petsc.{message}"), err.value


def test_petsc_options_petsc_accepts_leave_no_trace():
    from petsc4py import PETSc

    before = PETSc.Options().getAll()
    check_petsc_options({"snes_monitor": "", "pc_type": "lu", "snes_rtol": 1e-8, "flag": True})
    assert PETSc.Options().getAll() == before
