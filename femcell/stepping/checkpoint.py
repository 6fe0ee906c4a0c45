"""Checkpoint and restore of the step engine: what a resume needs to repeat the run's own steps.

:func:`checkpoint_state` gathers the engine's restart state, the BDF2 history included
(``*_older``: the state before ``*_prev``; at ``t_prev`` itself when there is none), the
coupled vectors themselves (``X``, ``X_prev``, ``X_older``, see :func:`restore_vector`), the
events', ledger's and pinch watch's records, the notes for the summary's message, the linear
solver's kept state, the front band and, after a step failure, its outcome and message
(``end_outcome``, ``end_message``). :func:`restore` puts a checkpoint back into a started
engine (one whose model is built on the scene the checkpoint belongs to).

The functions take the engine (:class:`femcell.stepping.engine.Stepper`) and read or set its
state; they import nothing of it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from mpi4py import MPI

from ..physics.state import CoupledState, Scalars

__all__ = ["checkpoint_state", "global_vector", "restore", "restore_vector"]


def _state_arrays(state: CoupledState, suffix: str) -> dict[str, Any]:
    return {
        f"t{suffix}": state.t,
        f"p{suffix}": state.p,
        f"scalars{suffix}": state.scalars.to_array(),
        f"w{suffix}": state.w,
    }


def _state_from(ck: dict, suffix: str) -> CoupledState:
    return CoupledState(
        t=float(ck[f"t{suffix}"]),
        p=ck[f"p{suffix}"],
        scalars=Scalars.from_array(ck[f"scalars{suffix}"]),
        w=ck[f"w{suffix}"],
    )


def checkpoint_state(engine) -> dict:
    """The engine's restart state (see the module docstring)."""
    cur, old = engine.history[-1], engine.history[0]
    older = old if engine.older is None else engine.older
    failure = {}
    if engine.failure is not None:
        failure = dict(end_outcome=engine.failure[0], end_message=engine.failure[1])
    comm = engine.comm
    return dict(
        **_state_arrays(older, "_older"),
        **_state_arrays(cur, ""),
        **_state_arrays(old, "_prev"),
        dt=engine.dt,
        steps=engine.steps,
        steady_count=engine.events.steady_count,
        **engine.events.checkpoint(),
        **engine.ledger.checkpoint(),
        **engine.pinch.checkpoint(),
        notes=np.array(engine.notes, dtype=str),
        **failure,
        X=global_vector(engine.X, comm),
        X_prev=global_vector(engine.X_prev, comm),
        X_older=global_vector(engine.X_prev if engine.older is None else engine.X_older, comm),
        **engine.model.problem.linear_solve.checkpoint(),
        **engine.band.checkpoint(engine.model),
    )


def global_vector(X, comm) -> np.ndarray:
    """The whole of a coupled vector, in PETSc's global order (gathered from every rank)."""
    local = X.getArray(readonly=True).copy()
    return local if comm.size == 1 else np.concatenate(comm.allgather(local))


def restore_vector(problem, comm, state: CoupledState, X, saved: np.ndarray | None) -> None:
    """X of a restored state: the checkpoint's own vector if it holds this state, else
    the slab solved from the state's load (a checkpoint without it, or another process
    layout). The uninterrupted run's X is Newton's last iterate, whose slab part differs
    from that solve at Newton's tolerance: near a step failure such a difference decides
    whether a step converges, so only the saved vector repeats the run's own steps."""
    fits = False
    if saved is not None and np.ndim(saved) == 1 and np.size(saved) == X.getSize():
        lo, hi = X.getOwnershipRange()
        X.getArray()[:] = saved[lo:hi]
        back = problem.state_from(X, state.t)
        fits = all(
            np.array_equal(a, b)
            for a, b in [
                (back.p, state.p),
                (back.w, state.w),
                (back.scalars.to_array(), state.scalars.to_array()),
            ]
        )
        fits = bool(comm.allreduce(fits, op=MPI.LAND))
    if not fits:
        problem.vector_from(state, X)


def restore(engine, ck: dict) -> None:
    """Put the checkpoint ``ck`` back into the started ``engine``."""
    engine.history = [_state_from(ck, "_prev"), _state_from(ck, "")]
    if engine.history[0].t == engine.history[1].t:
        engine.history = engine.history[1:]
    engine.older = None  # a checkpoint without it (or at the start): the next step is BE
    engine.restore_band(ck)  # before the vectors: they belong to the band's slab
    problem, comm = engine.model.problem, engine.comm
    history = engine.history
    if "t_older" in ck and len(history) > 1 and float(ck["t_older"]) < history[0].t:
        engine.older = _state_from(ck, "_older")
        restore_vector(problem, comm, engine.older, engine.X_older, ck.get("X_older"))
    restore_vector(problem, comm, history[-1], engine.X, ck.get("X"))
    restore_vector(problem, comm, history[0], engine.X_prev, ck.get("X_prev"))
    engine.dt, engine.steps = float(ck["dt"]), int(ck["steps"])
    engine.events.steady_count = int(ck.get("steady_count", 0))
    engine.events.restore(ck)
    engine.ledger.restore(ck)
    engine.pinch.restore(ck)  # an older checkpoint without the rows: an empty watch
    problem.linear_solve.restore(ck)
    engine.notes = [str(note) for note in np.atleast_1d(ck.get("notes", []))]
    engine.failure = None
    if "end_outcome" in ck:
        engine.failure = (str(ck["end_outcome"]), str(ck["end_message"]))
