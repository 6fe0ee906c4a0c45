"""Helpers shared by the MPI tests (imported by name: this folder is on sys.path)."""

from __future__ import annotations

import numpy as np
from mpi4py import MPI

COMM = MPI.COMM_WORLD


def same_on_every_rank(values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Rank 0's arrays on every rank, after checking that all ranks hold the same ones."""
    root = COMM.bcast(values, root=0)
    agree = values.keys() == root.keys() and all(np.array_equal(values[k], root[k]) for k in root)
    assert COMM.allreduce(agree, op=MPI.LAND), "the ranks disagree on a replicated result"
    return root
