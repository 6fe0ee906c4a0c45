"""The rigid cell (cell.rigid): exact Hele-Shaw growth, no slab, no finite-element import."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.config.validation import SceneError
from femcell.coupling.model import CUTOFF_RADIUS, Model
from femcell.coupling.rigid import RigidModel
from femcell.physics.front import pressure_factor
from femcell.physics.singular import RHO_MAX
from femcell.simulation import run

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def rigid_series(name, *overrides):
    scene = load_scene(name, ["cell.rigid=true", *overrides])
    result = run(scene, None, progress=False)
    return scene, result


def test_incompressible_rigid_cell_is_exact():
    """R^2 = Rinit^2 + 2 Q0 t and p_b = Q0 ln(Rout / R) at every step (no films, no
    capillarity), to the Newton tolerance (snes_rtol 1e-9)."""
    scene, result = rigid_series("two-phase")
    s = result.series
    assert result.outcome == "escaped" and result.summary["steps"] > 20
    Q0, Rout, R0 = scene.injection.Q0, scene.cell.Rout, scene.bubble.Rinit
    assert np.max(np.abs(s["R"] ** 2 - R0**2 - 2 * Q0 * s["t"]) / s["R"] ** 2) < 1e-8
    assert np.max(np.abs(s["p_b"] - Q0 * np.log(Rout / s["R"]))) < 1e-8 * Q0 * np.log(Rout / R0)
    assert result.summary["slab_dofs"] == 0 and np.all(s["b_min"] == 1.0)


def test_capillary_jumps_add_to_the_rigid_pressure():
    """With Gamma and H (no films) p_b = Q0 ln(Rout / R) + 2 Gamma + H / R exactly."""
    scene, result = rigid_series("two-phase-st", "bubble.C=0")
    s, b = result.series, scene.bubble
    expected = scene.injection.Q0 * np.log(scene.cell.Rout / s["R"]) + 2 * b.Gamma + b.H / s["R"]
    assert np.max(np.abs(s["p_b"] - expected)) < 1e-8 * np.max(expected)
    R0 = b.Rinit
    assert np.max(np.abs(s["R"] ** 2 - R0**2 - 2 * scene.injection.Q0 * s["t"])) < 1e-7


def test_films_push_the_front_ahead_and_f2_raises_the_pressure():
    """With films the front runs ahead of the film-free R^2 law (q = (1 - f1) Rdot), and the
    bubble pressure carries the viscous correction f2 at the run's front speed."""
    scene, result = rigid_series("two-phase-st")
    s, b = result.series, scene.bubble
    free = np.sqrt(b.Rinit**2 + 2 * scene.injection.Q0 * s["t"])
    assert np.all(s["R"][5:] > free[5:])
    f2 = np.array([pressure_factor(b.C * v)[0] for v in s["Rdot"]])
    expected = scene.injection.Q0 * np.log(scene.cell.Rout / s["R"])
    expected += 2 * b.Gamma * (1 + f2) + b.H / s["R"]
    assert np.max(np.abs(s["p_b"] - expected)) < 1e-8 * np.max(expected)


def test_compressible_rigid_run_conserves_gas(tmp_path):
    """A syringe in the rigid cell: the run's volume balance closes (the ledger's check)."""
    scene = load_scene("two-phase", ["cell.rigid=true", "injection.law='syringe'",
                                     "injection.p_a=50"])  # fmt: skip
    result = run(scene, tmp_path / "run", progress=False)
    assert result.outcome == "escaped"
    diagnostics = np.genfromtxt(tmp_path / "run" / "diagnostics.csv", delimiter=",", names=True)
    assert np.max(np.abs(diagnostics["volume_error"])) < 1e-9


def test_dispatch_and_refusals():
    scene = load_scene("two-phase", ["cell.rigid=true"])
    assert isinstance(Model.from_scene(scene), RigidModel)
    with pytest.raises(SceneError, match=r"^cell\.rigid = True: a rigid cell is axisymmetric"):
        load_scene("two-phase", ["cell.rigid=true", "cell.geometry='planar'"])
    assert CUTOFF_RADIUS == RHO_MAX  # the copy in coupling/model.py (it imports no FE code)


def test_a_rigid_run_imports_no_finite_elements(tmp_path):
    """`femcell run SCENE --set cell.rigid=true`: no gmsh (nor dolfinx, ufl) is imported."""
    out = str(tmp_path / "r")
    code = (
        "import sys, json; from femcell.cli import main; "
        f"rc = main(['run', 'two-phase', '--set', 'cell.rigid=true', '--out', {out!r},"
        " '--quiet']); "
        "print(json.dumps([rc, sorted(m for m in ('gmsh', 'dolfinx', 'ufl') if m in sys.modules)]))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=600)  # fmt: skip
    rc, loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert rc == 0 and loaded == [], proc.stderr
    assert (tmp_path / "r" / "series.csv").is_file() and not (
        tmp_path / "r" / "fields.xdmf"
    ).exists()
