"""The soft cell's growth rates on two ranks equal the serial ones."""

from __future__ import annotations

import numpy as np
from mpi4py import MPI
from replicated import COMM, same_on_every_rank

from femcell.config.toml_io import load_scene
from femcell.stability.api import stability


def test_growth_rates_parallel_match_serial():
    scene = load_scene("two-phase-st", ["cell.Rout=4", "injection.Q0=4", "numerics.h_surface=0.25"])
    modes, radii = [3], [2.0]
    parallel = stability(scene, modes, R=radii, comm=COMM)
    serial = stability(scene, modes, R=radii, comm=MPI.COMM_SELF)
    got = same_on_every_rank({"sigma": np.array(parallel.sigma), "t": np.array(parallel.t)})
    assert np.allclose(got["t"], serial.t, rtol=1e-8)
    assert np.max(np.abs(got["sigma"] - np.array(serial.sigma))) < 1e-7 * np.max(
        np.abs(serial.sigma)
    )
