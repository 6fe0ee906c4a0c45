"""What a command imports (issue 24, start-up): which modules are loaded, never how long it took.

Each check runs the command in a fresh interpreter and lists the heavy modules left in
``sys.modules``: the commands that read or print scenes load no numpy, h5py, MPI or FEniCS; a run
whose mesh is cached loads no gmsh, no plotting library and no pkg_resources (ufl and ffcx are
imported without it, :mod:`femcell.fenics_start`). The timings are in
benchmarks/startup_commands.py.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: Modules none of the light commands may load (each costs 0.05-0.4 s to import).
HEAVY = (
    "numpy",
    "h5py",
    "mpi4py.MPI",
    "petsc4py.PETSc",
    "dolfinx",
    "ufl",
    "gmsh",
    "meshio",
    "matplotlib",
    "pyvista",
    "scipy",
    "pkg_resources",
    "xml.sax.saxutils",
)
#: Modules a cached-mesh run has no use for.
NOT_IN_A_CACHED_RUN = ("gmsh", "matplotlib", "pyvista", "pkg_resources")

_PROBE = """
import json, sys
from femcell.cli import main
try:
    code = main({argv!r})
except SystemExit as exc:  # --help
    code = exc.code
print(json.dumps([code, sorted(m for m in {modules!r} if m in sys.modules)]))
"""


def loaded(argv: list[str], modules=HEAVY, cwd: Path | None = None) -> tuple[int, list[str]]:
    """(exit status, which of ``modules`` are in sys.modules) after ``femcell ARGV``."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    code = _PROBE.format(argv=argv, modules=modules)
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=cwd
    )
    assert done.returncode == 0, done.stderr
    status, found = json.loads(done.stdout.splitlines()[-1])
    return status, found


@pytest.mark.parametrize(
    "argv", [["--help"], ["scenes"], ["show", "two-phase"], ["run", "--help"]], ids=" ".join
)
def test_light_commands_load_no_heavy_module(argv):
    status, found = loaded(argv)
    assert status == 0
    assert found == []


@pytest.mark.parametrize("command", ["show", "run"])
def test_bad_input_loads_no_heavy_module(command, tmp_path):
    argv = [command, "two-phase", "--set", "cell.Rout=-1"]
    status, found = loaded([*argv, "--out", str(tmp_path / "run")] if command == "run" else argv)
    assert status == 2
    assert found == []


def test_import_femcell_loads_no_heavy_module():
    code = f"import sys, femcell; print([m for m in {HEAVY!r} if m in sys.modules])"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("\n")[0] == "[]"


def test_a_cached_mesh_run_loads_no_gmsh_plotting_or_pkg_resources(tmp_path):
    from femcell.fem import compat

    argv = ["run", "two-phase", "--quiet", "--set", "numerics.preset='fast'"]
    argv += ["--set", "stopping.t_end=0.002"]
    loaded([*argv, "--out", str(tmp_path / "warm")])  # the mesh cached, the forms compiled
    status, found = loaded([*argv, "--out", str(tmp_path / "run")], NOT_IN_A_CACHED_RUN)
    assert status == 0
    # a cached mesh is read without gmsh where the array cache exists (dolfinx 0.5.2); on
    # dolfinx 0.9 the cache holds gmsh's own file, read through gmsh (femcell/fem/mesh.py)
    assert found == ([] if compat.MESH_FROM_ARRAYS else ["gmsh"])
    assert (tmp_path / "run" / "summary.json").is_file()


_VERSIONS = """
import importlib.metadata as md, json, sys
from femcell.fenics_start import import_ufl_ffcx
import_ufl_ffcx()
import ufl, ffcx
row = [ufl.__version__, ffcx.__version__, "pkg_resources" in sys.modules]
import pkg_resources  # the real one, once asked for
row += [pkg_resources.get_distribution("fenics-ufl").version, hasattr(pkg_resources, "WorkingSet")]
print(json.dumps([row, md.version("fenics-ufl"), md.version("fenics-ffcx")]))
"""


def test_ufl_and_ffcx_read_their_versions_without_pkg_resources():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run(
        [sys.executable, "-c", _VERSIONS], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0, done.stderr
    row, ufl_version, ffcx_version = json.loads(done.stdout.splitlines()[-1])
    assert row == [ufl_version, ffcx_version, False, ufl_version, True]


def test_nothing_changes_once_pkg_resources_is_imported():
    code = (
        "import sys, pkg_resources; real = sys.modules['pkg_resources'];"
        "from femcell.fenics_start import import_ufl_ffcx; import_ufl_ffcx();"
        "import ufl; print(sys.modules['pkg_resources'] is real,"
        " getattr(ufl, 'pkg_resources', real) is real)"  # UFL 2024.2 (Debian 13) has none
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "True"]
