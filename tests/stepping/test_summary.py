"""The run summary (femcell.stepping.summary): its keys and the final state."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from femcell.config.toml_io import load_scene
from femcell.stepping.summary import EngineResult, final_state, run_summary

SERIES = dict(
    t=np.array([0.1, 0.2, 0.3]),
    R=np.array([1.0, 1.5, 2.0]),
    Q=np.array([20.0, 21.0, 22.0]),
    p_b=np.array([3.0, 2.5, 2.25]),
    b_min=np.array([0.9, 0.7, 0.8]),
)


def fake_engine(scene, band_summary=None, environment=None):
    """Just what run_summary reads of an engine."""
    model = SimpleNamespace(
        slab=SimpleNamespace(num_dofs=1234), film=SimpleNamespace(N=81), setup_s={"mesh": 0.5}
    )
    band = SimpleNamespace(summary=lambda m: band_summary or {})
    return SimpleNamespace(
        model=model,
        scene=scene,
        comm=SimpleNamespace(size=2),
        band=band,
        environment=environment or {},
    )


def test_final_state_of_the_last_step():
    assert final_state(0, SERIES) == {}
    assert final_state(3, SERIES) == dict(
        R_final=2.0, Q_final=22.0, p_b_final=2.25, b_min_smallest=0.7
    )


def test_summary_keys_in_order():
    scene = load_scene("syringe")
    result = EngineResult("diverged", 0.3, 3, "Q = 44 > 2 Q0", SERIES)
    summary = run_summary(fake_engine(scene, environment={"blas": {"library": "x"}}), result)
    assert list(summary) == [
        "outcome", "t_final", "steps", "message", "slab_dofs", "film_nodes", "setup_s",
        "solver", "integrator", "nprocs", "blas", "b_min_final", "compressibility_number",
        "R_final", "Q_final", "p_b_final", "b_min_smallest",
    ]  # fmt: skip
    assert summary["outcome"] == "diverged" and summary["message"] == "Q = 44 > 2 Q0"
    assert summary["slab_dofs"] == 1234 and summary["film_nodes"] == 81 and summary["nprocs"] == 2
    assert summary["b_min_final"] == 0.8 and summary["blas"] == {"library": "x"}
    assert summary["compressibility_number"] == 4 * 20 * 200 / (20**2 * 10)


def test_summary_without_steps_with_a_band_and_without_an_environment():
    scene = load_scene("two-phase-st")
    band = {"front_band": {"rebuilds": 2}}
    summary = run_summary(fake_engine(scene, band), EngineResult("failed", 0.0, 0, "", SERIES))
    assert summary["b_min_final"] is None and "R_final" not in summary and "blas" not in summary
    assert summary["front_band"] == {"rebuilds": 2} and summary["compressibility_number"] is None
