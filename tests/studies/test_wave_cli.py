"""`femcell wave` with options the strip mesh cannot take: one line naming the options, exit 2.

Each test's docstring says what used to happen (reproduced on main before the fix).
"""

from __future__ import annotations

import pytest

from femcell.cli import main


@pytest.mark.parametrize(
    "args, names",
    [
        (["--Rdot", "1", "--refine", "0.01"], ["--refine = 0.01", "h_surface"]),
        (["--Rdot", "1", "--refine", "0.1"], ["--refine = 0.1", "h_far"]),
        (["--Rdot", "1e6"], ["--Rdot = 1e+06", "L_plus"]),
        (["--sweep=0:1e5:2"], ["--sweep 0:1e5:2", "L_plus"]),
    ],
)
def test_a_strip_the_mesh_refuses_is_bad_input(capsys, args, names):
    """Used to: StripParams raised a plain ValueError, so `femcell wave --refine 0.01` (or a
    --Rdot so fast that the strip ahead of the front exceeds 1000) exited 1 with "failed:
    ValueError: StripParams.h_surface = 2.5 is out of range", as if the solver had failed."""
    assert main(["wave", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("femcell wave: error: ") and "no strip the mesh accepts" in err
    for name in names:
        assert name in err


@pytest.mark.parametrize(
    "args, option",
    [
        (["--Rdot", "nan"], "--Rdot = nan"),
        (["--Rdot", "1", "--Gamma", "nan"], "--Gamma = nan"),
        (["--Rdot", "1", "--C", "inf"], "--C = inf"),
        (["--sweep=0:inf:3"], "--sweep = '0:inf:3'"),
    ],
)
def test_non_finite_options_are_refused(capsys, args, option):
    """Used to: --Rdot nan reached StripParams ("L_plus = nan is out of range", exit 1) and
    --Gamma nan reached the solver ("WaveSolveError: ... SNES reason -4", exit 1)."""
    assert main(["wave", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and option in err and "finite" in err
