"""A time-dependent run of a scene: :class:`Simulation`, the wiring above the step engine.

A Simulation takes a validated scene and gives a :class:`~femcell.io.run_result.RunResult`::

    sim = femcell.Simulation(femcell.load_scene("two-phase"))   # in memory: nothing written
    result = sim.run()                                           # or drive it yourself:
    sim.step(); sim.advance(2.0); sim.result()

It checks a resume once (:func:`femcell.io.rundir.check_resume`, before anything is built or
written), builds the model (mesh, slab, film, solver; on a resumed run's front band), wires the
observers of the step engine (:class:`femcell.stepping.engine.Stepper`): the result writer
(``out`` given: the run directory of :mod:`femcell.io.output`) or the in-memory recorder
(:mod:`femcell.io.recorder`), the progress lines (:mod:`femcell.io.progress`) and the caller's
own, and hands back the result. Driving it in pieces (:meth:`Simulation.step`,
:meth:`Simulation.advance`) takes the same steps as :meth:`Simulation.run`: the numbers do not
depend on how it is driven.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mpi4py import MPI

from .config.scene import Scene
from .coupling.model import Model
from .fem.mesh import DEFAULT_CACHE
from .io.environment import blas_info, limit_blas_threads
from .io.output import RunWriter
from .io.progress import ProgressBar, ProgressPrinter
from .io.recorder import MemoryRecorder, ResultsRecorder
from .io.results import read_csv
from .io.run_result import RunResult, read_result
from .io.rundir import ResumePoint, RunScene, check_resume
from .physics.state import Scalars
from .stepping.engine import SERIES, EngineResult, Stepper
from .stepping.observers import RunObserver

__all__ = ["Simulation", "StepReport", "kept_series", "run"]

#: The extra column of ``diagnostics.csv`` a run writes (the slab's volume defect).
DIAGNOSTICS_EXTRA = ("volume_defect",)


@dataclass(frozen=True)
class StepReport:
    """Where a run stands after :meth:`Simulation.step`.

    Attributes:
        index: Accepted steps so far (counting those before a restart).
        t: Time of the latest accepted state.
        dt: Length of the step that reached it (0 before the first).
        scalars: Its scalar unknowns (R, Rdot, p_b, Q, dp).
        b_min: Its smallest gap (None before the first step of a fresh run).
        outcome: The event that ended the run, None while it goes on.
    """

    index: int
    t: float
    dt: float
    scalars: Scalars
    b_min: float | None
    outcome: str | None


class Simulation:
    """A time-dependent run of a scene (see the module docstring).

    Args:
        scene: The validated scene.
        out: The run directory (None: nothing is written, the results are kept in memory).
        observers: Further observers of the run (:class:`~femcell.stepping.observers.
            RunObserver`: told about the start, every accepted step and the end, and asked
            between steps whether to stop), after the result recorder and the progress.
        progress: None (or True): a bar on a terminal, a line every few seconds into a log,
            nothing on MPI ranks other than 0; False: nothing.
        resume: Continue the run in ``out`` from its checkpoint, checked against ``scene``
            before anything is built or written. A finished run resumes to itself
            (:attr:`already_finished`: nothing is computed). A restored state that already
            meets an end criterion (killed after its final checkpoint, before its outcome was
            recorded), or whose checkpoint records the step failure that ended the run,
            finishes without a step (:attr:`ended_on_restore`).
        comm: The MPI communicator.
        cache_dir: The mesh cache (default: the user's cache, :mod:`femcell.fem.mesh`).

    Raises:
        femcell.io.rundir.RunDirError: The resume is refused (no run, another scene, no or a
            corrupt checkpoint).
        femcell.io.output.OutputError: The run directory cannot be written.
    """

    def __init__(
        self,
        scene: Scene,
        out: str | Path | None = None,
        *,
        observers: Sequence[RunObserver] = (),
        progress: bool | None = None,
        resume: bool = False,
        comm: MPI.Comm = MPI.COMM_WORLD,
        cache_dir=None,
    ):
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a femcell Scene, got {type(scene).__name__}")
        if resume and out is None:
            raise ValueError("resume=True needs the run directory (out)")
        self.scene, self.comm = scene, comm
        self.out = None if out is None else Path(out)
        self.already_finished, self._begun = False, False
        self._ended: EngineResult | None = None
        point = check_resume(self.out, scene) if resume else None  # once, before any write
        if point is not None and point.finished is not None:
            self.already_finished, self.engine, self.result_scene = True, None, None
            return
        self.run_scene = RunScene.of(scene)
        self.result_scene = self.run_scene.scene  # the scene as run: what RunResult.scene is
        self.engine = self._build(point, list(observers), progress, cache_dir)

    def _build(
        self, point: ResumePoint | None, observers: list, progress: bool | None, cache_dir
    ) -> Stepper:
        """The model, the observers and the started (or restored) engine."""
        comm = self.comm
        if comm.size > 1:  # the solver parallelises with MPI: one BLAS thread per rank
            limit_blas_threads(1)
        t0 = time.perf_counter()
        ck = None if point is None else point.checkpoint
        band = None  # a resume starts on the checkpoint's front band (None: the initial one)
        if ck is not None and "band" in ck:
            band = tuple(float(r) for r in ck["band"])
        cache = DEFAULT_CACHE if cache_dir is None else cache_dir
        model = Model.from_scene(self.scene, comm, cache_dir=cache, band=band)
        setup = time.perf_counter() - t0
        self.memory = None
        if self.out is not None:
            t_resume = None if ck is None else float(ck["t"])
            writer = self._writer(model, ck is not None, t_resume)
            watchers: list[RunObserver] = [ResultsRecorder(writer)]
        else:
            self.memory = MemoryRecorder(DIAGNOSTICS_EXTRA)
            watchers = [self.memory]
        if progress is not False:  # a bar on a terminal, else a line every few seconds
            bar = ProgressBar(self.scene.stopping.t_end, self.scene.two_phase, rank=comm.rank)
            watchers.append(bar if bar.terminal else ProgressPrinter(setup))
        engine = Stepper(model, [*watchers, *observers], environment={"blas": blas_info()})
        engine.start()
        if ck is not None:
            engine.restore(ck)
            engine.series = kept_series(self.out)  # so the summary covers the whole run
        return engine

    def _writer(self, model: Model, resume: bool, t_resume: float | None) -> RunWriter:
        return RunWriter(
            self.out,
            self.comm,
            self.run_scene,
            model.film.line.r,
            self.scene.two_phase,
            diagnostics_extra=DIAGNOSTICS_EXTRA,
            resume=resume,
            t_resume=t_resume,
        )

    # -- driving the run ------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """Whether the run has ended (it has an outcome)."""
        return self.already_finished or self._ended is not None

    @property
    def ended_on_restore(self) -> bool:
        """Whether the run only recorded an end its restored state already met."""
        return self.engine is not None and self._ended is not None and self.engine.ended_on_restore

    def run(self) -> RunResult:
        """Step until an event; returns the result (:meth:`result`)."""
        while not self.done:
            self.step()
        return self.result()

    def step(self) -> StepReport:
        """One accepted step (retried smaller as the step control decides); the observers are
        told. Returns where the run stands: its outcome is set on the step that ends it (also
        a step failure, which takes no step).

        Raises:
            RuntimeError: The run has ended already.
        """
        if self.done:
            raise RuntimeError(f"the run has ended ({self.result().outcome}); see .result()")
        engine = self.engine
        if not self._begun:
            self._begun = True
            engine.begin()
        if engine.outcome is None:
            engine.step()
        if engine.outcome is not None:
            self._ended = engine.finish()
        return self._report()

    def advance(self, t: float) -> RunResult | None:
        """Step until the latest accepted state is at or past time ``t`` (the run's own steps:
        the last may pass ``t``), or until the run ends; returns the result if it ended, else
        None."""
        while not self.done and self.engine.history[-1].t < t:
            self.step()
        return self.result() if self.done else None

    def _report(self) -> StepReport:
        engine = self.engine
        state, prev = engine.history[-1], engine.history[0]
        b_min = engine.series["b_min"][-1] if engine.series["b_min"] else None
        return StepReport(
            index=engine.steps,
            t=state.t,
            dt=state.t - prev.t,
            scalars=state.scalars,
            b_min=None if b_min is None else float(b_min),
            outcome=engine.outcome,
        )

    # -- the result -----------------------------------------------------------------------------
    def result(self) -> RunResult:
        """The results so far: the run directory's (:func:`femcell.io.run_result.load`), or
        those kept in memory; complete once the run has ended."""
        if self.out is not None:
            return read_result(self.out, self.result_scene)
        memory, ended = self.memory, self._ended
        if ended is not None:
            summary = ended.summary
        else:
            engine = self.engine
            summary = dict(outcome="running", t_final=engine.history[-1].t, steps=engine.steps)
        return RunResult(
            self.result_scene,
            summary,
            memory.series(),
            memory.diagnostics(),
            profiles=memory.profiles(),
            final_fields=memory.final_fields,
        )


def run(scene: Scene, out: str | Path | None = None, **kwargs) -> RunResult:
    """Run a scene to its end: ``Simulation(scene, out, **kwargs).run()`` (see
    :class:`Simulation` for the keyword arguments)."""
    return Simulation(scene, out, **kwargs).run()


def kept_series(out_dir: str | Path) -> dict[str, list]:
    """The engine's series of the rows a resumed run kept (those up to its checkpoint)."""
    series, diag_path = read_csv(Path(out_dir) / "series.csv"), Path(out_dir) / "diagnostics.csv"
    diagnostics = read_csv(diag_path) if diag_path.is_file() else {}
    missing = np.full(series["t"].size, np.nan)
    columns = {
        **series,
        "dt": diagnostics.get("dt", missing),
        "its": diagnostics.get("newton_its", missing),
    }
    return {k: list(columns[k]) for k in SERIES}
