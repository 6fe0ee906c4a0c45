"""The slab's surface deflection on two ranks equals the serial one."""

from __future__ import annotations

import numpy as np
from mpi4py import MPI
from replicated import COMM, same_on_every_rank

from femcell.fem.slab import surface_deflection


def load(r):
    return np.exp(-((r - 3) ** 2))


def test_deflection_parallel_matches_serial():
    options = dict(Rout=6.0, h_surface=0.1, cache_dir=None)
    r, w = surface_deflection(load, comm=COMM, **options)
    r_1, w_1 = surface_deflection(load, comm=MPI.COMM_SELF, **options)
    parallel = same_on_every_rank({"r": r, "w": w})
    assert parallel["r"].size == r_1.size > 100
    assert np.allclose(parallel["r"], r_1, rtol=0, atol=1e-12)
    assert np.max(np.abs(parallel["w"] - w_1)) < 1e-10 * np.max(np.abs(w_1))
