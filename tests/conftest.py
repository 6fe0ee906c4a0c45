"""Shared fixtures: structured meshes for manufactured solutions.

``tests/mpi`` holds the tests that every rank of ``mpirun -n 2 python -m pytest tests/mpi`` runs;
a serial pytest does not collect them (``tests/test_mpi.py`` launches them instead).
"""

# ruff: noqa: E402 (the BLAS thread count must be set before numpy is imported)
from __future__ import annotations

import os
import sys

# One BLAS thread, as `make test` (and every MPI rank) runs: a plain `pytest` on a 2-core machine
# would otherwise let OpenBLAS split its kernels over two threads, whose different summation
# order drifts the golden series by up to 3.4e-9 relative (experiment.dt), past their 1e-9.
# Set before numpy is imported; an explicit setting in the environment wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from pathlib import Path

import dolfinx
import numpy as np
import pytest
from mpi4py import MPI

from femcell.fem.mesh import AXIS, BOTTOM, RIM, TOP

ROOT = Path(__file__).resolve().parents[1]
collect_ignore = [] if MPI.COMM_WORLD.size > 1 else ["mpi"]

# Test modules share helpers by importing one another by basename (test_bdf2 and test_nu use
# tests/physics/test_film's, tests/mpi/test_output_mpi tests/io/test_output's). pytest puts a
# test file's folder on sys.path only once it collects a file there, so a run of one file (or of
# tests/mpi alone) would not find them: these folders are importable whatever a run collects.
# Basenames are unique across the suite, so nothing is shadowed.
for _folder in ("physics", "io"):
    if str(ROOT / "tests" / _folder) not in sys.path:
        sys.path.append(str(ROOT / "tests" / _folder))


def rectangle(Rout: float, nr: int, nz: int, comm=MPI.COMM_WORLD):
    """Structured triangle mesh of [0, Rout] x [0, 1] with femcell's facet tags."""
    msh = dolfinx.mesh.create_rectangle(
        comm,
        [np.array([0.0, 0.0]), np.array([Rout, 1.0])],
        [nr, nz],
        dolfinx.mesh.CellType.triangle,
    )
    fdim = msh.topology.dim - 1
    msh.topology.create_connectivity(fdim, msh.topology.dim)
    markers = [
        (BOTTOM, lambda x: np.isclose(x[1], 0.0)),
        (TOP, lambda x: np.isclose(x[1], 1.0)),
        (RIM, lambda x: np.isclose(x[0], Rout)),
        (AXIS, lambda x: np.isclose(x[0], 0.0)),
    ]
    facets, values = [], []
    for tag, where in markers:
        found = dolfinx.mesh.locate_entities_boundary(msh, fdim, where)
        facets.append(found)
        values.append(np.full(found.size, tag, dtype=np.int32))
    facets, first = np.unique(np.concatenate(facets), return_index=True)
    tags = dolfinx.mesh.meshtags(msh, fdim, facets, np.concatenate(values)[first])
    return msh, tags


@pytest.fixture(scope="module")
def slab_fields():
    """(r, u, p_s) of a tiny slab under the bottom pressure exp(-r) (for output and plots)."""
    from femcell.fem.mesh import MeshParams, create_mesh
    from femcell.fem.slab import Slab

    sm = create_mesh(MeshParams(Rout=3.0, h_surface=0.2, h_max=0.5), MPI.COMM_WORLD, None)
    slab = Slab(sm.mesh, sm.facet_tags)
    u, p_s = slab.displacement(slab.solve(slab.pressure_rhs(np.exp(-slab.line.r))))
    return slab.line.r.copy(), u, p_s


@pytest.fixture
def rectangle_mesh():
    return rectangle


def pytest_terminal_summary(terminalreporter):
    """The inputs the property tests drew in this run (tests/robust/drawn.py), for the
    reliability page's count (docs/guide/reliability.md)."""
    counts = {}
    for reports in terminalreporter.stats.values():
        for report in reports:
            for name, value in getattr(report, "user_properties", ()):
                if name == "drawn_inputs":  # on the reports after the test's teardown
                    counts[report.nodeid] = value
    if counts:
        terminalreporter.write_line(
            f"property tests drew {sum(counts.values())} inputs: "
            + ", ".join(f"{nodeid.rsplit('::', 1)[-1]} {n}" for nodeid, n in sorted(counts.items()))
        )
