"""Shared fixtures: structured meshes for manufactured solutions, MPI subprocess runner."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import dolfinx
import numpy as np
import pytest
from mpi4py import MPI

from femcell.fem.mesh import AXIS, BOTTOM, RIM, TOP

ROOT = Path(__file__).resolve().parents[1]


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


def run_mpi(script: str, nprocs: int = 2, timeout: float = 600) -> dict:
    """Run a Python snippet under mpirun; it must print one JSON line (from rank 0) last."""
    # A pytest process that initialised MPI itself must not hand its MPI state to mpirun.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PRTE_"))}
    env.update(
        OMPI_ALLOW_RUN_AS_ROOT="1",
        OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
        OMPI_MCA_rmaps_base_oversubscribe="1",
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        PYTHONPATH=str(ROOT) + os.pathsep + env.get("PYTHONPATH", ""),
    )
    cmd = ["mpirun", "--allow-run-as-root", "-n", str(nprocs), sys.executable, "-c", script]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=ROOT)
    if proc.returncode != 0:
        raise AssertionError(f"mpirun failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        raise AssertionError(f"no JSON from mpirun:\n{proc.stdout}\n{proc.stderr}")
    return json.loads(lines[-1])


@pytest.fixture
def mpi_run():
    return run_mpi
