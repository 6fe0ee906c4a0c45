"""The result writer on two ranks: the same files as in serial, fields gathered in one piece."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from mpi4py import MPI
from replicated import COMM
from scipy.spatial import cKDTree
from test_output import EXTRA, nodal_values, profile, records, writer_scene, xdmf_times

from femcell.fem.mesh import MeshParams, create_mesh
from femcell.fem.slab import Slab
from femcell.io.output import SERIES_COLUMNS, RunWriter
from femcell.io.results import load_run


def slab_fields(comm):
    """(r, u, p_s) of a small slab under the bottom pressure exp(-r)."""
    sm = create_mesh(MeshParams(Rout=3.0, h_surface=0.2, h_max=0.5), comm, None)
    slab = Slab(sm.mesh, sm.facet_tags)
    u, p_s = slab.displacement(slab.solve(slab.pressure_rhs(np.exp(-slab.line.r))))
    return slab.line.r.copy(), u, p_s


def write(out, r, u, p_s) -> list:
    recs = records(4, True)
    with RunWriter(out, COMM, writer_scene(True), r, True, EXTRA) as w:
        for rec in recs:
            w.write_step(rec)
            w.write_profile(profile(rec, r, True))
            w.write_fields(rec.t, u, p_s)
        w.write_final_fields(u, p_s)
        w.finish({"outcome": "t_end"})
    return recs


def test_writer_parallel_matches_serial(shared_dir):
    r, u, p_s = slab_fields(COMM)
    r_1, u_1, _ = slab_fields(MPI.COMM_SELF)
    recs = write(shared_dir, r, u, p_s)
    COMM.barrier()
    run = load_run(shared_dir)
    for name in SERIES_COLUMNS:
        assert np.array_equal(run.series[name], [getattr(rec, name) for rec in recs])
    assert np.allclose(run.profiles["r"], r_1, rtol=0, atol=1e-14)
    assert run.summary["outcome"] == "t_end" and run.summary["nprocs"] == COMM.size
    times = [rec.t for rec in recs]
    assert xdmf_times(shared_dir / "fields.xdmf")["displacement"] == times
    with h5py.File(shared_dir / "fields.h5", "r") as h5:
        geometry = h5["mesh/points"][:, :2]
        last = h5["steps"][sorted(h5["steps"])[-1]]["displacement"][:]
    x, exact = nodal_values(u_1)  # the serial solution, at its P2 nodes
    dist, idx = cKDTree(x).query(geometry)
    assert geometry.shape[0] == x.shape[0]  # gathered on rank 0: every node once
    assert dist.max() < 1e-12
    assert np.allclose(last[:, :2], exact[idx], rtol=1e-8, atol=1e-12)
    pv = pytest.importorskip("pyvista")
    grid = pv.read(shared_dir / "fields_final.pvd").combine()
    assert grid.n_points == x.shape[0]  # one piece, written by rank 0
