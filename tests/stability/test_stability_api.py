"""femcell.stability and `femcell stability`: the JSON, the refusals, the CSV and the picture."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import femcell
from femcell.config.toml_io import load_scene
from femcell.config.validation import SceneError
from femcell.stability.plot import characteristic_modes, plot_stability
from femcell.stability.result import CSV_COLUMNS, StabilityResult, write_csv
from femcell.stability.rigid import rigid_amplification, rigid_growth_rate

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["cell.Rout=6", "injection.Q0=6", "numerics.h_surface=0.2"]


def femcell_cli(*args, timeout=900):
    return subprocess.run([sys.executable, "-m", "femcell", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=timeout)  # fmt: skip


def test_command_prints_the_issue_json():
    proc = femcell_cli("stability", "two-phase", "--model", "rigid", "--modes", "2:4",
                       "--R", "5,10")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert list(out) == ["R", "Rdot", "t", "n", "sigma", "model"]
    assert out["n"] == [2, 3, 4] and out["R"] == [5.0, 10.0] and out["model"] == "rigid"
    assert np.allclose(out["Rdot"], [4.0, 2.0], rtol=1e-12)
    assert np.allclose(out["t"], [(25 - 0.25) / 40, (100 - 0.25) / 40], rtol=1e-9)
    exact = [rigid_growth_rate([2, 3, 4], R, 20 / R, 20.0) for R in (5.0, 10.0)]
    assert np.allclose(out["sigma"], exact, rtol=1e-10)


@pytest.mark.parametrize(
    "args, words",
    [
        (["--modes", "5:2"], "--modes = '5:2'"),
        (["--R", "0.2"], "R = 0.2: must be > bubble.Rinit"),
        (["--R", "5,x"], "--R = '5,x'"),
        (["--set", "cell.nu=0.4"], "cell.nu = 0.4"),
        (["--refine", "0"], "--refine = 0.0"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, words):
    proc = femcell_cli("stability", "two-phase", *args)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and words in proc.stderr


def test_the_api_refuses_before_computing():
    with pytest.raises(SceneError, match="needs a bubble front"):
        femcell.stability(load_scene("single-phase"), [2])
    with pytest.raises(SceneError, match="model = 'soft'"):
        femcell.stability(load_scene("two-phase"), [2], model="soft")
    with pytest.raises(SceneError, match="mode n = -1"):
        femcell.stability(load_scene("two-phase"), [-1])


def test_rigid_amplification_is_the_integral_of_the_growth_rate():
    """Without films and H the rigid cell's ln(zeta(R) / zeta(R0)) has a closed form."""
    r = femcell.stability(load_scene("two-phase"), [2, 4, 8], R=[4, 8, 16], model="rigid",
                          amplification=True)  # fmt: skip
    for i, R in enumerate(r.R):
        exact = rigid_amplification(np.array(r.n), R, 4.0, 20.0)
        assert np.allclose(r.amplification[i], exact, rtol=1e-6, atol=1e-10)


def test_full_model_on_a_small_cell():
    """The soft slab's growth rates exist, are real and finite, and grow with n (no surface
    tension); the package is callable as femcell.stability."""
    import femcell.stability as package

    scene = load_scene("two-phase", SMALL)
    result = package(scene, [2, 3, 5], R=[2.0, 3.5])
    assert result.model == "full" and len(result.sigma) == 2
    for row in result.sigma:
        assert all(np.isfinite(row)) and np.all(np.diff(row) > 0)


def synthetic():
    n = [2, 3, 4, 5]
    full = StabilityResult("full", [5.0, 10.0], [4.0, 2.0], [0.6, 2.5], n,
                           [[1.0, 2.0, 1.5, -0.5], [0.5, 0.7, 0.9, 1.0]],
                           amplification=[[0.0] * 4, [0.3, 0.6, 0.9, 1.2]])  # fmt: skip
    reduced = StabilityResult("reduced", [5.0, 10.0], [4.0, 2.0], [0.6, 2.5], n,
                              [[1.0, None, None, None], [0.5, 0.6, 0.8, 2.0]])  # fmt: skip
    return {"full": full, "reduced": reduced}


def test_csv_and_picture(tmp_path):
    results = synthetic()
    path = write_csv(tmp_path / "stability.csv", list(results.values()))
    rows = list(csv.DictReader(open(path)))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 16
    assert rows[9]["sigma"] == "" and rows[4]["ln_amplification"] == "0.3"
    assert rows[12]["ln_amplification"] == ""  # the reduced result carries none
    png = plot_stability(results, tmp_path / "stability.png", title="synthetic")
    assert png.stat().st_size > 20_000
    assert characteristic_modes([2, 3, 4, 5], [1.0, 2.0, 1.5, -0.5]) == (3.0, 4.75)
    assert characteristic_modes([2, 3], [None, None]) == (None, None)
    assert json.loads(results["reduced"].to_json())["sigma"][0] == [1.0, None, None, None]


@pytest.mark.slow
def test_command_out_writes_the_three_models(tmp_path):
    proc = femcell_cli("stability", "two-phase", "--modes", "2:3", "--R", "2,3.5",
                       "--refine", "0.25", "--out", str(tmp_path), *sum((["--set", s]
                       for s in SMALL), []), timeout=1800)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(tmp_path / "stability.csv")))
    assert {r["model"] for r in rows} == {"full", "reduced", "rigid"} and len(rows) == 12
    assert (tmp_path / "stability.png").stat().st_size > 20_000
    assert json.loads(proc.stdout)["model"] == "full"
