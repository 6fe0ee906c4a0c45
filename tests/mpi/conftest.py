"""Tests run by every rank of ``mpirun -n 2 python -m pytest tests/mpi``.

The folder is collected only when MPI.COMM_WORLD has more than one rank (``tests/conftest.py``
ignores it otherwise); the default suite launches it through ``tests/test_mpi.py``. Each test
computes the parallel answer on COMM_WORLD and the serial one in-process on COMM_SELF, and
every rank checks the same gathered data, so all ranks pass or fail a test together (a rank
that failed alone would leave the other waiting in the next test's collective calls).
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
from mpi4py import MPI

COMM = MPI.COMM_WORLD

if COMM.size < 2:
    raise pytest.UsageError("tests/mpi runs under mpirun: mpirun -n 2 python -m pytest tests/mpi")


@pytest.fixture
def shared_dir():
    """A fresh directory that every rank sees (each rank's ``tmp_path`` is its own)."""
    path = Path(COMM.bcast(tempfile.mkdtemp(prefix="femcell-mpi-") if COMM.rank == 0 else None))
    yield path
    COMM.barrier()
    if COMM.rank == 0:
        shutil.rmtree(path, ignore_errors=True)
