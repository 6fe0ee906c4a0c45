"""The observers that keep a run's results: in a run directory, or in memory.

Both keep the same things on the same schedule (:mod:`femcell.stepping.schedule`): every
accepted step's row of the series and diagnostics, the film profiles every
``output.profiles_every`` steps and at the end, and the final slab fields.

* :class:`ResultsRecorder` writes them through a :class:`~femcell.io.output.RunWriter` (with the
  intermediate slab fields and the checkpoints a resume needs);
* :class:`MemoryRecorder` keeps them as numpy arrays (an in-memory run,
  :class:`femcell.simulation.Simulation` with ``out=None``): the columns are the numbers the
  writer would write (``repr`` round-trips exactly), the final fields a
  :class:`~femcell.io.fields.FieldGrid` (on rank 0).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..stepping.observers import AcceptedStep, Profile, RunObserver, RunStart, StepRecord
from ..stepping.schedule import OutputSchedule
from .durable import OutputError
from .fields import FieldGrid, gather_fields
from .output import DIAGNOSTICS_COLUMNS, SERIES_COLUMNS, RunWriter

__all__ = ["MemoryRecorder", "ResultsRecorder", "profile_columns"]


class ResultsRecorder(RunObserver):
    """Writes every step, and profiles, fields and checkpoints when due, into a RunWriter."""

    def __init__(self, writer: RunWriter):
        self.writer = writer
        self.start: RunStart | None = None
        self.steps_written = 0

    def on_start(self, start: RunStart) -> None:
        self.start = start
        self.schedule = OutputSchedule(start.scene.output)

    def on_step(self, step: AcceptedStep) -> None:
        w, start, due = self.writer, self.start, self.schedule
        state, final = step.state, step.final
        w.write_step(step.record)
        self.steps_written += 1
        if due.profile(step.index, final):
            w.write_profile(start.profile(state))
        # The fields on the current slab mesh: a moved front band writes its new mesh into the
        # series (io/fields.py keeps one mesh per band).
        if due.fields(step.index, final):
            w.write_fields(state.t, *start.slab_fields())
        if final:  # before the final checkpoint: if they fail, a resume redoes the last steps
            u, p = start.slab_fields()
            w.write_fields(state.t, u, p)
            w.write_final_fields(u, p, state.t)
        if due.checkpoint(step.index, final):
            w.checkpoint(start.checkpoint())

    def on_finish(self, summary: dict[str, Any]) -> None:
        """After a step failure ("failed" or "pinched") a checkpoint of the last good state that
        records the failure (a resume ends there instead of failing the step again), unless this
        run only recorded a restored end; then the summary."""
        checkpoint = self.start.failure_checkpoint() if self.start is not None else None
        if checkpoint is not None and not self.writer.broken:
            try:
                self.writer.checkpoint(checkpoint)
            except OutputError:  # e.g. a full disk: the summary below is still tried
                pass
        self.writer.finish(summary)


def profile_columns(profiles: list[Profile], r: np.ndarray, two_phase: bool) -> dict:
    """Profiles stacked as ``profiles.h5`` stores them: ``r`` (N,), ``t`` (n,), ``b``, ``p``,
    ``w`` (n, N) and, two-phase, ``R`` (n,) and ``m`` (n, N)."""
    N = np.asarray(r).size
    names = ["t", "b", "p", "w"] + (["R", "m"] if two_phase else [])
    out = {"r": np.array(r, dtype=float)}
    for name in names:
        shape = (0,) if name in ("t", "R") else (0, N)
        values = [np.asarray(getattr(prof, name), dtype=float) for prof in profiles]
        out[name] = np.array(values, dtype=float) if values else np.empty(shape)
    return out


class MemoryRecorder(RunObserver):
    """Keeps every step's row, the profiles when due and the final slab fields in memory."""

    def __init__(self, diagnostics_extra: tuple[str, ...] = ("volume_defect",)):
        self.extra = tuple(diagnostics_extra)
        self.records: list[StepRecord] = []
        self.kept_profiles: list[Profile] = []
        #: (t, fields) of the final state: a FieldGrid on rank 0, None on the other ranks
        self.final_fields: tuple[float, FieldGrid | None] | None = None
        self.start: RunStart | None = None

    def on_start(self, start: RunStart) -> None:
        self.start = start
        self.schedule = OutputSchedule(start.scene.output)

    def on_step(self, step: AcceptedStep) -> None:
        self.records.append(step.record)
        if self.schedule.profile(step.index, step.final):
            self.kept_profiles.append(self.start.profile(step.state))
        if step.final:
            self.final_fields = (step.state.t, gather_fields(*self.start.slab_fields()))

    def series(self) -> dict[str, np.ndarray]:
        """The columns of ``series.csv``."""
        return {
            k: np.array([getattr(r, k) for r in self.records], dtype=float) for k in SERIES_COLUMNS
        }

    def diagnostics(self) -> dict[str, np.ndarray]:
        """The columns of ``diagnostics.csv`` (``newton_its`` as integers)."""
        out = {
            k: np.array([getattr(r, k) for r in self.records], dtype=float)
            for k in DIAGNOSTICS_COLUMNS
        }
        out["newton_its"] = out["newton_its"].astype(np.int64)
        for name in self.extra:
            out[name] = np.array([r.extra[name] for r in self.records], dtype=float)
        return out

    def profiles(self) -> dict[str, np.ndarray]:
        """The datasets of ``profiles.h5``; empty before the run started."""
        if self.start is None:
            return {}
        return profile_columns(self.kept_profiles, self.start.r, self.start.two_phase)
