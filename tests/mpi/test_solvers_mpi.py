"""The slab's bottom responses on two ranks: the compliance (every rank factoring its copy of
the whole matrix, the columns shared out) and the condensed problem's singular response equal
the serial ones and the distributed back-substitutions."""

from __future__ import annotations

import numpy as np
from mpi4py import MPI
from replicated import COMM, same_on_every_rank

from femcell.config.toml_io import load_scene
from femcell.coupling.model import Model
from femcell.coupling.response import SlabResponse

SMALL = ["numerics.h_surface=0.2", "cell.Rout=6", "bubble.Rinit=2", "numerics.solver='lu'"]


def responses(comm) -> dict[str, np.ndarray]:
    model = Model.from_scene(load_scene("two-phase-st", SMALL), comm=comm, cache_dir=None)
    slab, singular = model.slab, model.problem.singular
    C = slab.compliance()
    rows = SlabResponse(slab, model.film, singular)
    solves = SlabResponse(slab, model.film, singular, rows_max_bytes=0)
    assert rows.uses_rows and not solves.uses_rows
    R = 2.37
    column = np.zeros(model.film.N)
    column[40] = 1.0
    return dict(
        C=C,
        C_column=slab.trace(slab.solve(slab.rhs(column))),
        g=rows.singular_trace(R),
        dg=rows.singular_trace_derivative(R),
        g_solved=solves.singular_trace(R),
        dg_solved=solves.singular_trace_derivative(R),
    )


def test_bottom_responses_parallel_match_serial_and_solves():
    parallel = same_on_every_rank(responses(COMM))
    serial = responses(MPI.COMM_SELF)
    scale = np.abs(serial["C"]).max()
    assert np.abs(parallel["C"] - serial["C"]).max() < 1e-12 * scale
    assert np.abs(parallel["C"][:, 40] - parallel["C_column"]).max() < 1e-12 * scale
    for key in ("g", "dg"):
        ref = np.abs(serial[key]).max()
        assert np.abs(parallel[key] - serial[key]).max() < 1e-12 * ref, key
        assert np.abs(parallel[key] - parallel[f"{key}_solved"]).max() < 1e-12 * ref, key
