"""The base run: the axisymmetric states a stability analysis linearises about.

The scene is run (:class:`femcell.stepping.engine.Stepper`) until its front passes the last
radius asked for, every accepted state kept (:class:`StateRecorder`). The state at each
requested radius R_i is then computed exactly there: one step from the last accepted state
before it (BDF2 with the state before that, as the run steps; backward Euler for a BE run),
its length found by the Illinois variant of regula falsi so that the front lands on R_i to
1e-10 (:func:`land_on`). Its rates come from that step
(:func:`femcell.stability.base.base_from_step`).

A scene whose front band would move the slab mesh with the front (``numerics.front_band``)
is run with the whole-surface layer instead (:func:`analysis_scene`): every base state then
lives on one mesh, and each mode's slab is factored once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config.scene import Scene
from ..config.validation import SceneError
from ..physics.state import CoupledState
from ..stepping.observers import RunObserver
from .base import BaseState, base_from_step

__all__ = ["BaseRun", "StateRecorder", "analysis_scene", "check_radii", "land_on", "run_to"]

#: Relative tolerance of the landing on a requested front radius.
LANDING_TOL = 1e-10


def analysis_scene(scene: Scene) -> Scene:
    """The scene a stability analysis runs: refuses what it cannot linearise, and keeps the
    surface layer under the whole slab (one mesh for every state; module docstring)."""
    if not scene.two_phase:
        raise SceneError(
            "stability: needs a bubble front (injection.law must not be 'single-phase')"
        )
    if scene.cell.geometry != "axisymmetric":
        raise SceneError("stability: cell.geometry must be 'axisymmetric' (azimuthal modes)")
    if scene.cell.nu != 0.5:
        raise SceneError(f"stability: cell.nu = {scene.cell.nu!r}: the modes need nu = 0.5")
    if scene.numerics.front_band != 0.0 and not scene.cell.rigid:
        scene = scene.replace({"numerics.front_band": 0.0})
    return scene


class StateRecorder(RunObserver):
    """Keeps every accepted state of a run and stops it once the front reaches ``R_stop``."""

    def __init__(self, initial: CoupledState, R_stop: float):
        self.states = [initial]
        self.R_stop = R_stop

    def on_step(self, step) -> None:
        self.states.append(step.state)

    def stop_requested(self) -> str | None:
        if self.states[-1].R >= self.R_stop:
            self.stop_reason = f"the front reached R = {self.R_stop:g} (stability base run)"
            return "reached"
        return None


@dataclass
class BaseRun:
    """The base run's model, its accepted states and the landed states at the requested R."""

    model: object
    states: list[CoupledState]
    outcome: str
    landed: dict[float, tuple] = field(default_factory=dict)  # R: (state, prev, dt, older)

    def base_at(self, R: float) -> BaseState:
        """The base state with its rates at the requested radius R."""
        state, prev, dt, older = self.landed[R]
        return base_from_step(self.model.film, state, prev, dt, older)


def run_to(scene: Scene, radii, comm=None) -> BaseRun:
    """Run ``scene`` until its front passes max(radii) and land a state on each radius."""
    from mpi4py import MPI

    from ..coupling.model import Model
    from ..stepping.engine import Stepper

    radii = sorted(float(R) for R in radii)
    bdf2 = scene.numerics.integrator == "bdf2"
    model = Model.from_scene(scene, MPI.COMM_WORLD if comm is None else comm)
    recorder = StateRecorder(model.initial_state(), radii[-1])
    stepper = Stepper(model, [recorder])
    stepper.start()
    result = stepper.run()
    states = recorder.states
    base = BaseRun(stepper.model, states, result.outcome)
    for R in radii:
        after = next((i for i, s in enumerate(states) if s.R >= R), None)
        if after is None or after == 0:
            raise RuntimeError(
                f"stability: the base run ended ({result.outcome}: {result.message}) at"
                f" R = {states[-1].R:.6g} before its front reached R = {R:g}"
            )
        older = states[after - 2] if bdf2 and after >= 2 else None
        base.landed[R] = land_on(base.model, states[after - 1], states[after], R, older)
    return base


def land_on(model, prev: CoupledState, after: CoupledState, R: float, older=None):
    """(state, prev, dt, older): the step from ``prev`` (BDF2 with ``older``, else backward
    Euler) whose front lands on R, with ``after`` (the accepted state past R) bracketing the
    step length."""
    problem = model.problem
    X = problem.create_vector()

    def front(dt: float) -> tuple[float, CoupledState]:
        problem.vector_from(after if dt > 0.5 * (after.t - prev.t) else prev, X)
        problem.solve(prev, dt, X, older=older)
        state = problem.state_from(X, prev.t + dt)
        return state.R - R, state

    lo, f_lo = 0.0, prev.R - R
    hi = after.t - prev.t
    f_hi, state = front(hi)
    while f_hi < 0.0:  # a BE step of that length may fall short of the accepted (BDF2) one
        lo, f_lo, hi = hi, f_hi, 1.5 * hi
        f_hi, state = front(hi)
    side = 0
    for _ in range(60):
        dt = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        f, state = front(dt)
        if abs(f) <= LANDING_TOL * R:
            return state, prev, dt, older
        if f > 0:
            hi, f_hi = dt, f
            f_lo = f_lo / 2 if side == -1 else f_lo
            side = -1
        else:
            lo, f_lo = dt, f
            f_hi = f_hi / 2 if side == 1 else f_hi
            side = 1
    raise RuntimeError(f"stability: no step landed the front on R = {R:g} (last miss {f:.3g})")


def check_radii(scene: Scene, radii) -> list[float]:
    """The requested radii, refused outside (Rinit, Rout - escape_gap)."""
    lo, hi = scene.bubble.Rinit, scene.cell.Rout - scene.stopping.escape_gap
    out = []
    for R in radii:
        R = float(R)
        if not (np.isfinite(R) and lo < R < hi):
            raise SceneError(
                f"stability: R = {R!r}: must be > bubble.Rinit = {lo!r} and"
                f" < cell.Rout - stopping.escape_gap = {hi!r}"
            )
        out.append(R)
    if not out:
        raise SceneError("stability: give at least one radius R")
    return out
