"""Time-dependent runs on two ranks reproduce the serial series to solver tolerance."""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI
from replicated import COMM, same_on_every_rank

from femcell.config.toml_io import load_scene
from femcell.simulation import run

KEYS = ("t", "R", "p_b", "b_min")


@pytest.mark.parametrize(
    ("name", "t_end"),
    [("two-phase-st", 0.01), ("two-phase", 0.3), ("single-phase", 0.05)],
)
def test_parallel_series_matches_serial(name, t_end):
    scene = load_scene(name, ["numerics.h_surface=0.2", f"stopping.t_end={t_end}"])
    parallel = run(scene, None, comm=COMM, progress=False)
    serial = run(scene, None, comm=MPI.COMM_SELF, progress=False)
    assert parallel.summary["nprocs"] == COMM.size and serial.summary["nprocs"] == 1
    assert parallel.outcome == serial.outcome == "t_end"
    series = same_on_every_rank({k: parallel.series[k] for k in KEYS})
    assert series["t"].size == serial.series["t"].size >= 3
    for key in KEYS:
        assert np.allclose(series[key], serial.series[key], rtol=1e-8, atol=1e-10), key


def test_parallel_front_band_run_matches_serial():
    """A front band that moves twice: both ranks rebuild at the same states (the front radius
    is broadcast from the rank owning the film unknowns) and give the serial series."""
    sets = ["numerics.h_surface=0.2", "stopping.t_end=0.4", "numerics.front_band=3"]
    scene = load_scene("two-phase-st", sets)
    parallel = run(scene, None, comm=COMM, progress=False)
    serial = run(scene, None, comm=MPI.COMM_SELF, progress=False)
    band, band_serial = parallel.summary["front_band"], serial.summary["front_band"]
    assert band["rebuilds"] == band_serial["rebuilds"] >= 2
    assert band["final"] == band_serial["final"]
    assert parallel.outcome == serial.outcome == "t_end"
    series = same_on_every_rank({k: parallel.series[k] for k in KEYS})
    assert series["t"].size == serial.series["t"].size
    for key in KEYS:
        assert np.allclose(series[key], serial.series[key], rtol=1e-8, atol=1e-10), key
