"""Checkpoint and restore of the step engine (femcell.stepping.checkpoint): an engine restored
from a checkpoint takes the uninterrupted run's steps, bit for bit, BDF2's history included."""

from __future__ import annotations

import io

import numpy as np
import pytest

from femcell.config.toml_io import load_scene
from femcell.coupling.model import Model
from femcell.stepping import checkpoint
from femcell.stepping.engine import Stepper

SETS = ["numerics.h_surface=0.2", "stopping.t_end=0.05", "numerics.integrator='bdf2'"]
STOP = 6  # accepted steps before the checkpoint


def started(scene) -> Stepper:
    e = Stepper(Model.from_scene(scene))
    e.start()
    return e


def through_npz(ck: dict) -> dict:
    """The checkpoint as a resume reads it back (np.savez, 0-d arrays as scalars)."""
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in ck.items()})
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as data:
        return {k: (data[k].item() if data[k].ndim == 0 else data[k]) for k in data.files}


@pytest.fixture(scope="module")
def scene():
    return load_scene("two-phase", SETS)


@pytest.fixture(scope="module")
def whole(scene):
    return started(scene).run()


def test_restored_engine_takes_the_same_steps(scene, whole):
    a = started(scene)
    a.begin()
    for _ in range(STOP):
        a.step()
    ck = through_npz(a.checkpoint_state())
    assert ck["steps"] == STOP and ck["t"] == whole.series["t"][STOP - 1]
    assert ck["t_older"] < ck["t_prev"] < ck["t"]  # BDF2's state before the previous one
    b = started(scene)
    b.restore(ck)
    assert b.older is not None and b.steps == STOP and b.history[-1].t == ck["t"]
    b.begin()
    while b.outcome is None:
        b.step()
    result = b.finish()
    assert result.outcome == whole.outcome and result.steps == whole.steps
    for key, column in whole.series.items():
        assert np.array_equal(b.series[key], column[STOP:]), key


def test_a_checkpoint_holds_the_vectors_and_the_pieces(scene):
    e = started(scene)
    e.begin()
    e.step()
    ck = e.checkpoint_state()
    for key in ("X", "X_prev", "X_older", "m_nodes", "injected", "pinch_rows", "notes", "dt"):
        assert key in ck, key
    assert np.array_equal(ck["X"], checkpoint.global_vector(e.X, e.comm))
    assert "end_outcome" not in ck and "band" not in ck  # no failure, no front band


def test_a_vector_that_does_not_fit_is_solved_from_its_state(scene):
    """restore_vector takes the saved vector only if it holds the state; else (another size,
    none saved) the slab is solved from the state's load."""
    e = started(scene)
    e.begin()
    e.step()
    state = e.history[-1]
    X = e.model.problem.create_vector()
    for saved in (None, np.zeros(3)):
        checkpoint.restore_vector(e.model.problem, e.comm, state, X, saved)
        back = e.model.problem.state_from(X, state.t)
        assert np.allclose(back.w, state.w, rtol=0, atol=1e-8 * np.abs(state.w).max())
        assert np.array_equal(back.p, state.p)
    checkpoint.restore_vector(
        e.model.problem, e.comm, state, X, checkpoint.global_vector(e.X, e.comm)
    )
    assert np.array_equal(X.getArray(), e.X.getArray())
