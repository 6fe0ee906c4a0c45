"""The run summary: what ``summary.json`` holds besides the writer's own keys.

:func:`run_summary` is the outcome and its message, the sizes of the problem, the numerics, the
process (MPI ranks, and what the engine's caller records of it: the BLAS in use,
:func:`femcell.io.environment.blas_info`), the compressibility number, the front band's rebuilds
(:meth:`femcell.stepping.band.FrontBand.summary`) and the final state
(:func:`final_state`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..physics.compressibility import compressibility_number

__all__ = ["EngineResult", "final_state", "run_summary"]


@dataclass
class EngineResult:
    """How the step engine's run ended.

    Attributes:
        outcome: The event that ended it ("t_end", "choked", ..., "failed").
        t: The time of the last accepted state.
        steps: Accepted steps (counting those before a restart).
        message: Why it ended where the outcome alone does not say, and notes.
        series: The engine's columns (``t, R, Rdot, p_b, Q, b_min, r_bmin, dt, its``).
        summary: :func:`run_summary` of it.
    """

    outcome: str
    t: float
    steps: int
    message: str = ""
    series: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)


def run_summary(engine, result: EngineResult) -> dict:
    """The summary of ``engine``'s run that ended with ``result``."""
    model, scene = engine.model, engine.scene
    return dict(
        outcome=result.outcome,
        t_final=result.t,
        steps=result.steps,
        message=result.message,
        slab_dofs=model.slab.num_dofs,
        film_nodes=model.film.N,
        setup_s=model.setup_s,
        solver=scene.numerics.solver,
        integrator=scene.numerics.integrator,
        nprocs=engine.comm.size,
        **engine.environment,  # what the caller records of the process (the BLAS)
        b_min_final=float(result.series["b_min"][-1]) if result.steps else None,
        compressibility_number=compressibility_number(scene),
        **engine.band.summary(model),
        **final_state(result.steps, result.series),
    )


def final_state(steps: int, series: Mapping[str, np.ndarray]) -> dict:
    """R, Q, p_b of the last step (for "diverged": the flux at that moment) and the
    smallest b_min of the run; {} before the first step."""
    if not steps:
        return {}
    s = series
    return dict(
        R_final=float(s["R"][-1]),
        Q_final=float(s["Q"][-1]),
        p_b_final=float(s["p_b"][-1]),
        b_min_smallest=float(np.min(s["b_min"])),
    )
