"""What watches a run: the stepper reports to observers, which write results and progress.

:class:`RunObserver` is the protocol (every method optional, the base class does nothing):

* ``on_start(stepper)``: before the first step (after a restart, too);
* ``on_step(step)``: after each accepted step, with an :class:`AcceptedStep`;
* ``stop_requested()``: asked between steps; an observer that returns an outcome (for instance
  after an interrupt) ends the run after the current step, which is then the final one, and
  its ``stop_reason`` becomes the summary's message;
* ``on_finish(summary)``: once, with the run's summary (also after a failed run).

:class:`ResultsRecorder` writes a result directory through :class:`~femcell.io.output.RunWriter`
on the schedule of :mod:`femcell.stepping.schedule`; :class:`ProgressPrinter` prints a progress
line every few seconds.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..io.output import OutputError, Profile, RunWriter, StepRecord
from ..physics.state import CoupledState
from .schedule import OutputSchedule

if TYPE_CHECKING:
    from .stepper import Stepper

__all__ = ["AcceptedStep", "ProgressPrinter", "ResultsRecorder", "RunObserver"]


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


class RunObserver:
    """Base of the observers of a run; see the module docstring."""

    stop_reason: str = ""  # why stop_requested() asked to stop (the summary's message)

    def on_start(self, stepper: Stepper) -> None:
        """Before the first step."""

    def on_step(self, step: AcceptedStep) -> None:
        """After each accepted step."""

    def stop_requested(self) -> str | None:
        """An outcome that ends the run after the current step, or None."""
        return None

    def on_finish(self, summary: dict[str, Any]) -> None:
        """Once at the end, with the run's summary."""


class ResultsRecorder(RunObserver):
    """Writes every step, and profiles, fields and checkpoints when due, into a RunWriter."""

    def __init__(self, writer: RunWriter):
        self.writer = writer
        self.stepper: Stepper | None = None
        self.steps_written = 0

    def on_start(self, stepper: Stepper) -> None:
        self.stepper = stepper
        self.schedule = OutputSchedule(stepper.scene.output)

    def on_step(self, step: AcceptedStep) -> None:
        w, stepper, due = self.writer, self.stepper, self.schedule
        model, state, final = stepper.model, step.state, step.final
        w.write_step(step.record)
        self.steps_written += 1
        if due.profile(step.index, final):
            w.write_profile(self.profile(state))
        # The fields on the current slab mesh: a moved front band writes its new mesh into the
        # series (io/fields.py keeps one mesh per band).
        # (a rigid cell has no slab: slab_fields is None and no field files are written)
        fields = model.slab_fields(stepper.X) if due.fields(step.index, final) or final else None
        if fields is not None and due.fields(step.index, final):
            w.write_fields(state.t, *fields)
        if fields is not None and final:  # before the final checkpoint: a resume redoes them
            w.write_fields(state.t, *fields)
            w.write_final_fields(*fields, state.t)
        if due.checkpoint(step.index, final):
            w.checkpoint(stepper.checkpoint_state())

    def profile(self, state: CoupledState) -> Profile:
        model, ledger = self.stepper.model, self.stepper.ledger
        kw = {}
        if self.stepper.scene.two_phase:
            kw = dict(R=state.R, m=ledger.m_nodes.copy())
        b = model.gap(state)
        return Profile(t=state.t, b=b, p=model.pressure(state), w=model.gap(state) - 1.0, **kw)

    def on_finish(self, summary: dict[str, Any]) -> None:
        """After a step failure ("failed" or "pinched") a checkpoint of the last good state that
        records the failure (a resume ends there instead of failing the step again), unless this
        run only recorded a restored end; then the summary."""
        stepper = self.stepper
        if stepper.failure is not None and not stepper.ended_on_restore and not self.writer.broken:
            try:
                self.writer.checkpoint(stepper.checkpoint_state())
            except OutputError:  # e.g. a full disk: the summary below is still tried
                pass
        self.writer.finish(summary)


class ProgressPrinter(RunObserver):
    """A header and then a progress line at most every ``every_s`` seconds (rank 0, stderr).

    Args:
        setup_s: Wall time of the set-up (mesh, slab, factorisation), for the header.
    """

    def __init__(self, setup_s: float, every_s: float = 2.0, stream=None):
        self.setup_s, self.every_s = setup_s, every_s
        self.stream = sys.stderr if stream is None else stream
        self.last = 0.0

    def on_start(self, stepper: Stepper) -> None:
        self.active = stepper.comm.rank == 0
        self.two_phase = stepper.scene.two_phase
        model = stepper.model
        self.print(
            f"femcell: {stepper.scene.name or 'scene'}: {model.slab.num_dofs} slab dofs, "
            f"{model.film.N} film nodes, set-up {self.setup_s:.2f} s"
        )

    def on_step(self, step: AcceptedStep) -> None:
        now = time.perf_counter()
        if not (step.final or now - self.last > self.every_s):
            return
        self.last, rec = now, step.record
        front = f" R={rec.R:.4g}" if self.two_phase else ""
        self.print(
            f"  step {step.index:5d}  t={rec.t:.5g}  dt={rec.dt:.2e}  b_min={rec.b_min:.4f}"
            f"{front}  p_b={rec.p_b:.5g}  Q={rec.Q:.4g}  newton={rec.newton_its}"
        )

    def print(self, line: str) -> None:
        if self.active:
            print(line, file=self.stream, flush=True)
