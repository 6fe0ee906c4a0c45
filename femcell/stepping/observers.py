"""What watches a run: the protocol between the step engine and its observers, and what they are
told. The observers themselves (the result writers, the progress lines, the signal handler) live
with what they do (:mod:`femcell.io.recorder`, :mod:`femcell.io.progress`,
:mod:`femcell.cli.signals`); :class:`femcell.simulation.Simulation` wires them.

:class:`RunObserver` is the protocol (every method optional, the base class does nothing):

* ``on_start(start)``: before the first step (after a restart, too), with a :class:`RunStart`;
* ``on_step(step)``: after each accepted step, with an :class:`AcceptedStep`;
* ``stop_requested()``: asked between steps; an observer that returns an outcome (for instance
  after an interrupt) ends the run after the current step, which is then the final one, and
  its ``stop_reason`` becomes the summary's message;
* ``on_finish(summary)``: once, with the run's summary (also after a failed run).

An observer that cannot go on (a result file that cannot be written) raises
:class:`ObserverFailure`: the run ends at once with the outcome "failed" and its message.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # annotations only: the protocol imports nothing (io.progress stays instant)
    import numpy as np

    from ..config.scene import Scene
    from ..physics.state import CoupledState

__all__ = [
    "AcceptedStep",
    "ObserverFailure",
    "Profile",
    "RunObserver",
    "RunStart",
    "StepRecord",
]


@dataclass(frozen=True)
class StepRecord:
    """One accepted time step: a row of ``series.csv`` and one of ``diagnostics.csv``."""

    t: float
    R: float
    Rdot: float
    p_b: float
    Q: float
    b_min: float
    r_bmin: float
    dt: float
    newton_its: int
    volume_error: float
    Q_out: float
    extra: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Profile:
    """Film profiles on the bottom nodes at time ``t``; ``R`` and ``m`` only for two-phase runs."""

    t: float
    b: np.ndarray
    p: np.ndarray
    w: np.ndarray
    R: float | None = None
    m: np.ndarray | None = None


@dataclass(frozen=True)
class AcceptedStep:
    """One accepted step as the observers see it.

    Attributes:
        index: Accepted steps so far in the run (counting those before a restart).
        state: The new state.
        record: Its row of the series and diagnostics.
        outcome: The event that ends the run at this step, None while it goes on.
    """

    index: int
    state: CoupledState
    record: StepRecord
    outcome: str | None = None

    @property
    def final(self) -> bool:
        return self.outcome is not None


@dataclass(frozen=True)
class RunStart:
    """What an observer is told when a run starts: read-only facts, and accessors that answer
    for the run's latest accepted state (they follow the slab through front-band rebuilds).

    Attributes:
        scene: The run's scene.
        comm: The run's MPI communicator.
        r: Radii of the film nodes (where the profiles live).
        slab_dofs: Degrees of freedom of the slab at the start.
        film_nodes: Number of film nodes.
        t: The time the run starts from (a resumed run: its checkpoint's).
        accepted_steps: () -> the accepted steps so far, counting those before a restart (and,
            asked in ``stop_requested``, the step just accepted).
        slab_fields: () -> (u, p_s), the slab's displacement and solid pressure Functions of
            the latest accepted state (collective over ``comm``).
        profile: state -> :class:`Profile` of that state (films deposited so far included).
        checkpoint: () -> the restart state of the run now (what ``checkpoint.npz`` holds).
        failure_checkpoint: () -> at the end, the restart state that records the step failure
            that ended the run; None when no step failed, or when the run only recorded an end
            it restored (its checkpoint has it already).
    """

    scene: Scene
    comm: Any
    r: np.ndarray
    slab_dofs: int
    film_nodes: int
    t: float
    accepted_steps: Callable[[], int]
    slab_fields: Callable[[], tuple[Any, Any]]
    profile: Callable[[CoupledState], Profile]
    checkpoint: Callable[[], dict]
    failure_checkpoint: Callable[[], dict | None]

    @property
    def two_phase(self) -> bool:
        """Whether the run has a front (R, Rdot, deposited films)."""
        return self.scene.two_phase


class ObserverFailure(Exception):
    """An observer cannot go on (e.g. a result file cannot be written): the run ends at once
    with the outcome "failed" and this message (:class:`femcell.io.output.OutputError`)."""


class RunObserver:
    """Base of the observers of a run; see the module docstring."""

    stop_reason: str = ""  # why stop_requested() asked to stop (the summary's message)

    def on_start(self, start: RunStart) -> None:
        """Before the first step."""

    def on_step(self, step: AcceptedStep) -> None:
        """After each accepted step."""

    def stop_requested(self) -> str | None:
        """An outcome that ends the run after the current step, or None."""
        return None

    def on_finish(self, summary: dict[str, Any]) -> None:
        """Once at the end, with the run's summary."""
