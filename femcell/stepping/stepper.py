"""Time stepping: backward Euler or BDF2 with an adaptive step; orchestrates a run's pieces.

Each step solves the whole coupled system by Newton (:mod:`femcell.coupling.problem`) from the
linear prediction of the last two steps (:mod:`femcell.coupling.predictor`; BDF2: the
quadratic through the last three). ``numerics.integrator = "bdf2"`` passes the state before the
previous one to the problem (:mod:`femcell.physics.integrator`); its first step, and the first
after a resume from a checkpoint without that state, is backward Euler. The pieces:

* :mod:`~femcell.stepping.error`: the local error estimate of a step;
* :mod:`~femcell.stepping.control`: accept or retry, and the next step size;
* :mod:`~femcell.stepping.ledger`: deposited films, gas volume and the volume balance;
* :mod:`~femcell.stepping.events`: the events that end a run (choked, diverged, escaped,
  steady, t_end; :mod:`~femcell.stepping.choke` for the compressible-gas criteria);
* :mod:`~femcell.stepping.pinch`: whether a step failure is the gap closing ahead of the front;
* :mod:`~femcell.stepping.observers`: who is told about each accepted step (the result
  writer on the schedule of :mod:`~femcell.stepping.schedule`, the progress lines), and who
  may ask the run to stop between steps.

With a front band (``numerics.front_band``, :func:`femcell.coupling.model.band_for`) the slab
mesh keeps its surface layer only around the front: before each step the stepper checks whether
the front came too close to an end of the band and then rebuilds the model on the band around
it (:meth:`Stepper.rebuild_for_band`), carrying the state over.

Results are written step by step, so a failed run keeps what it computed.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mpi4py import MPI

from ..config.scene import Scene
from ..coupling.convergence import ConvergenceFailure
from ..coupling.model import Model, band_for, band_moves
from ..coupling.predictor import (
    extrapolate,
    extrapolate_vector,
    extrapolate_vector_weighted,
    quadratic_weights,
)
from ..io.environment import blas_info, limit_blas_threads
from ..io.output import OutputError, RunWriter, StepRecord
from ..io.progress import ProgressBar
from ..io.results import load_run
from ..io.rundir import check_resume
from ..physics.compressibility import compressibility_number
from ..physics.integrator import Stencil, stencil_for
from ..physics.state import CoupledState, Scalars
from .control import StepControl, StepFailure, StepRejected
from .error import bdf2_error, local_error
from .events import EVENT_TOL, EventDetector
from .ledger import VolumeLedger
from .observers import AcceptedStep, ProgressPrinter, ResultsRecorder, RunObserver
from .pinch import PinchWatch

__all__ = ["run", "Stepper", "RunResult", "StepFailure"]

SERIES = ("t", "R", "Rdot", "p_b", "Q", "b_min", "r_bmin", "dt", "its")
#: Newton's start falls back to the last step if the prediction closes the gap this much.
GUESS_MIN_GAP_FRACTION = 0.5
#: Errors that make a step be retried smaller (the solver raises the last two on bad states).
RETRIED = (ConvergenceFailure, StepRejected, ValueError, FloatingPointError)
#: Solves allowed to shorten a step onto an event's threshold (regula falsi).
LANDING_TRIES = 8
#: The film nodes of two front bands may differ by this much (slab thicknesses): the mesh
#: vertices on the bottom are the same (tests/test_band.py), but dolfinx tabulates the P2 node
#: coordinates through each cell's geometry map, which leaves ~1e-18 at the axis r = 0.
LINE_ROUND_OFF = 1e-14
#: "band moved to [r0, r1]" lines: INFO, shown by ``femcell run --verbose`` only.
_log = logging.getLogger(__name__)


@dataclass
class RunResult:
    outcome: str
    t: float
    steps: int
    message: str = ""
    series: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)


class Stepper:
    """Advances a model in time; see the module docstring.

    Args:
        model: the scene's coupled model.
        observers: told about the start, every accepted step and the end of :meth:`run`.
    """

    def __init__(self, model: Model, observers: Sequence[RunObserver] = ()):
        self.model, self.observers = model, list(observers)
        self.scene: Scene = model.scene
        self.comm = model.problem.comm
        self.X = model.problem.create_vector()
        self.X_prev = model.problem.create_vector()  # previous accepted step, for the predictor
        self.X_try = model.problem.create_vector()
        self.X_older = model.problem.create_vector()  # the state before X_prev (BDF2)
        self.history: list[CoupledState] = []
        self.older: CoupledState | None = None  # the state before history[0] (BDF2)
        self.bdf2 = self.scene.numerics.integrator == "bdf2"
        self.series: dict[str, list] = {k: [] for k in SERIES}
        self.control = StepControl.from_numerics(self.scene.numerics)
        self.ledger = VolumeLedger(model)
        self.events = EventDetector(self.scene)
        self.pinch = PinchWatch(self.scene, model.film.line.r)  # tells a pinch from a failure
        self.steps = 0
        self.notes: list[str] = []  # warnings for the summary's message
        self.stop_message = ""  # why an observer stopped the run
        self.ended_on_restore = False  # the restored state already met an end criterion
        # (outcome, message) of the step failure that ended the run ("failed" or "pinched"):
        # in the final checkpoint, so a resume records it instead of failing the step again
        self.failure: tuple[str, str] | None = None
        #: front band rebuilds: how many, their wall time, the slab sizes the run went through
        self.band_rebuilds, self.band_rebuild_s = 0, 0.0
        self.slab_dofs = {model.slab.num_dofs}

    def start(self, state: CoupledState | None = None, dt: float | None = None):
        state = self.model.initial_state() if state is None else state
        self.model.problem.vector_from(state, self.X)
        self.X.copy(self.X_prev)
        self.history, self.older = [state], None
        self.dt = self.scene.numerics.dt_initial if dt is None else dt
        self.ledger.start(state)

    # -- one step ---------------------------------------------------------------------------
    def _guess(self, dt: float) -> None:
        """Newton's start: the linear extrapolation of the last two steps, unless that would
        close the gap (then the last step itself)."""
        self.X.copy(self.X_try)
        if len(self.history) < 2:
            return
        s1, s0 = self.history[-1], self.history[-2]
        ratio = dt / (s1.t - s0.t)
        b1 = self.model.gap(s1)
        if self.bdf2 and self.older is not None:  # second order: the quadratic predictor
            weights = quadratic_weights(dt, s1.t - s0.t, s0.t - self.older.t)
            gaps = [self.model.gap(s) for s in (s1, s0, self.older)]
            b_guess = sum(c * b for c, b in zip(weights, gaps))
            if np.min(b_guess) >= GUESS_MIN_GAP_FRACTION * b1.min():
                vectors = (self.X, self.X_prev, self.X_older)
                extrapolate_vector_weighted(self.X_try, vectors, weights)
            return
        if np.min(extrapolate(b1, self.model.gap(s0), ratio)) < GUESS_MIN_GAP_FRACTION * b1.min():
            return
        extrapolate_vector(self.X_try, self.X, self.X_prev, ratio)

    def _try_step(self, dt: float) -> tuple[CoupledState, int]:
        prev = self.history[-1]
        older = self.history[-2] if self.bdf2 and len(self.history) > 1 else None
        self._guess(dt)
        info = self.model.problem.solve(prev, dt, self.X_try, older=older)
        state = self.model.problem.state_from(self.X_try, prev.t + dt)
        if not (np.all(np.isfinite(state.p)) and np.all(np.isfinite(state.w))):
            raise ConvergenceFailure("DIVERGED_FNORM_NAN", info.iterations, "non-finite state")
        return state, info.iterations

    def _step_stencil(self, dt: float) -> tuple[Stencil | None, CoupledState | None]:
        """(stencil, older) of a step of size dt from history[-1] (None, None: BE)."""
        if not (self.bdf2 and len(self.history) > 1):
            return None, None
        prev, older = self.history[-1], self.history[-2]
        return stencil_for(dt, prev.t, older.t), older

    def _last_stencil(self, dt: float) -> tuple[Stencil | None, CoupledState | None]:
        """(stencil, older) of the step just accepted (of size dt, from history[0])."""
        if not (self.bdf2 and self.older is not None):
            return None, None
        return stencil_for(dt, self.history[0].t, self.older.t), self.older

    def _error_order(self) -> int:
        """The order the next step's error estimate belongs to: 2 for a BDF2 step with three
        previous states, else 1 (backward Euler, or the first BDF2 step measured as one)."""
        return 2 if self.bdf2 and self.older is not None and len(self.history) > 1 else 1

    def _error(self, state: CoupledState, dt: float) -> float:
        if len(self.history) < 2:
            return 0.0
        s1, s0 = self.history[-1], self.history[-2]
        tol = self.scene.numerics.step_tol
        if self._error_order() == 2:
            return bdf2_error(self.model, state, s1, s0, self.older, dt, tol)
        return local_error(self.model, state, s1, s0, dt, tol)

    # -- the front band ---------------------------------------------------------------------
    def _follow_front(self) -> None:
        """Move the band when the front came too close to one of its ends (checked before a
        step, so that a run resumed from a checkpoint moves it at the same state)."""
        band = self.model.band
        if band is None:
            return
        R, dR = self.history[-1].R, self.history[-1].R - self.history[0].R
        new = band_for(self.scene, R)
        if band_moves(self.scene, band, R, dR) and new != band:
            self.rebuild_for_band(new)

    def rebuild_for_band(self, band: tuple[float, float]) -> None:
        """The model rebuilt on the slab mesh of another front band, the run's state carried
        over. Every band's mesh has the same bottom vertices (:mod:`femcell.fem.mesh`), so the
        film's line is the same: the film unknowns and every film-side array (ledger, pinch
        watch, events) stay as they are, and the step controller keeps its state. The slab
        part of each kept vector (current, previous, and BDF2's older state) is solved anew
        from its state's load; the Schur solver starts afresh on the new slab."""
        t0 = time.perf_counter()
        old = self.model
        quasi = old.film.quasi_steady  # a quasi-steady study's closure holds its front
        closure = old.film.closure if quasi else None
        model = Model.from_scene(self.scene, self.comm, old.cache_dir, closure, quasi, band=band)
        r_new, r_old = model.film.line.r, old.film.line.r
        if r_new.shape != r_old.shape or np.max(np.abs(r_new - r_old)) > LINE_ROUND_OFF:
            raise RuntimeError(
                f"front band {band}: its mesh's bottom vertices differ from band {old.band}'s;"
                " the film state cannot be carried over"
            )
        self.model = self.ledger.model = model
        problem = model.problem
        for name in ("X", "X_prev", "X_try", "X_older"):
            getattr(self, name).destroy()
            setattr(self, name, problem.create_vector())
        problem.vector_from(self.history[-1], self.X)
        problem.vector_from(self.history[0], self.X_prev)
        if self.older is not None:
            problem.vector_from(self.older, self.X_older)
        self.band_rebuilds += 1
        self.band_rebuild_s += time.perf_counter() - t0
        self.slab_dofs.add(model.slab.num_dofs)
        if self.comm.rank == 0:
            _log.info("band moved to [%g, %g] (front R = %.4g)", *band, self.history[-1].R)

    def advance(self) -> tuple[CoupledState, int]:
        """Take one accepted step (retrying with smaller steps); returns (state, iterations)."""
        self._follow_front()
        control, t = self.control, self.history[-1].t
        dt = control.first_try(self.dt, t, self.scene.stopping.t_end)
        retries, order = 0, self._error_order()
        while True:
            try:
                state, its = self._try_step(dt)
                err = self._error(state, dt)
                if control.rejects(err, dt):
                    raise StepRejected(err)
                break
            except RETRIED as exc:
                retries += 1
                cut = control.cut(exc, order)
                if control.gives_up(retries, dt * cut):
                    raise StepFailure(
                        f"step at t = {t:.6g} failed after {retries} tries "
                        f"(last dt = {dt:.3g}): {exc}"
                    ) from exc
                dt *= cut
        state, its, dt = self._land_on_event(state, its, dt)
        self.dt = control.next_dt(dt, err, retries, its, order)
        self.ledger.deposit(self.history[-1], state, *self._step_stencil(dt))
        self.X_prev.copy(self.X_older)
        self.X.copy(self.X_prev)
        self.X_try.copy(self.X)
        self.older = self.history[0] if len(self.history) > 1 else None
        self.history = [self.history[-1], state]
        self.steps += 1
        return state, its

    def _thresholds(self, state: CoupledState) -> dict[str, tuple[float, float]]:
        return self.events.thresholds(state.R, self.model.gap(state), state.Q, state.p_b)

    def _land_on_event(self, state: CoupledState, its: int, dt: float):
        """The step shortened so that a threshold it crosses is crossed by at most EVENT_TOL of
        itself (the outcome then sits on its criterion, not a step_tol-sized step past it).

        Returns (state, its, dt); X_try holds the returned state's vector. If no shorter step
        lands within EVENT_TOL, the closest crossing one is kept and a note says by how much.
        """
        before = self._thresholds(self.history[-1])
        over = {
            name: (crit - g) / crit
            for name, (g, crit) in self._thresholds(state).items()
            if g < crit and before[name][0] >= crit
        }
        if not over or max(over.values()) <= EVENT_TOL:
            return state, its, dt
        name = max(over, key=over.get)
        crit = before[name][1]
        best, best_X = (state, its, dt), self.X_try.copy()
        (lo, g_lo), (hi, g_hi) = (0.0, before[name][0]), (dt, crit * (1 - over[name]))
        for _ in range(LANDING_TRIES):
            frac = (g_lo - crit * (1 - EVENT_TOL / 2)) / (g_lo - g_hi)
            dt_try = lo + min(0.95, max(0.05, frac)) * (hi - lo)
            try:
                trial, its_try = self._try_step(dt_try)
            except RETRIED:
                break
            g = self._thresholds(trial)[name][0]
            if g >= crit:
                lo, g_lo = dt_try, g
                continue
            best = (trial, its_try, dt_try)
            self.X_try.copy(best_X)
            hi, g_hi = dt_try, g
            if (crit - g) / crit <= EVENT_TOL:
                break
        best_X.copy(self.X_try)
        best_X.destroy()
        miss = (crit - self._thresholds(best[0])[name][0]) / crit
        if miss > EVENT_TOL:
            self.notes.append(
                f"{name}: the criterion is crossed by {miss:.1%} of its threshold {crit!r}"
                f" (more than {EVENT_TOL:.0%}); no shorter step landed on it"
            )
        return best

    # -- the run ----------------------------------------------------------------------------
    def record(self, state: CoupledState, dt: float, its: int) -> StepRecord:
        """The step's row of the series and diagnostics (books its volume balance)."""
        model, s, two = self.model, state, self.scene.two_phase
        b = model.gap(state)
        i = int(np.argmin(b))
        Q_out = model.outflow(state)
        vol_err = self.ledger.balance(self.history[0], state, dt, Q_out, *self._last_stencil(dt))
        self.pinch.note(state.t, s.R, s.Rdot, b)
        rec = StepRecord(
            t=state.t,
            R=s.R if two else 0.0,
            Rdot=s.Rdot if two else 0.0,
            p_b=s.p_b,
            Q=s.Q,
            b_min=float(b[i]),
            r_bmin=float(model.film.line.r[i]),
            dt=dt,
            newton_its=its,
            volume_error=float(vol_err),
            Q_out=Q_out,
            extra={"volume_defect": self.ledger.volume_defect(state)},
        )
        values = (rec.t, rec.R, rec.Rdot, rec.p_b, rec.Q, rec.b_min, rec.r_bmin, dt, its)
        for k, v in zip(SERIES, values):
            self.series[k].append(v)
        return rec

    def event(self, state: CoupledState, dt: float) -> str | None:
        """The event of the latest step, or an outcome an observer asks to stop with."""
        b, b_prev = self.model.gap(state), self.model.gap(self.history[0])
        outcome = self.events.detect(state.t, state.R, b, b_prev, dt, state.Q, state.p_b)
        for observer in self.observers:
            if outcome is None and (outcome := observer.stop_requested()) is not None:
                self.stop_message = observer.stop_reason
        return outcome

    def restored_event(self) -> tuple[str | None, str]:
        """(outcome, message) that a restored state already ends with ((None, "") for a fresh
        start): a run killed after its final checkpoint but before its outcome was recorded
        ends here, at its own final step, instead of stepping past its stop. That is an event
        the state meets, or the step failure recorded in the checkpoint written after it
        (:attr:`failure`), which is not tried again: it would fail the same way."""
        if self.failure is not None:
            return self.failure
        if self.steps == 0 or len(self.history) < 2:
            return None, ""
        state, prev = self.history[-1], self.history[0]
        b, b_prev = self.model.gap(state), self.model.gap(prev)
        dt = state.t - prev.t
        outcome = self.events.met(state.t, state.R, b, b_prev, dt, state.Q, state.p_b)
        return outcome, self.events.note

    def checkpoint_state(self) -> dict:
        """What a resume needs, the BDF2 history included (``*_older``: the state before
        ``*_prev``; at ``t_prev`` itself when there is none), the coupled vectors themselves
        (``X``, ``X_prev``, ``X_older``, see :meth:`_restore_vector`), the pinch watch's rows,
        the notes for the summary's message and, after a step failure, its outcome and message
        (``end_outcome``, ``end_message``)."""
        cur, old = self.history[-1], self.history[0]
        older = old if self.older is None else self.older
        failure = {}
        if self.failure is not None:
            failure = dict(end_outcome=self.failure[0], end_message=self.failure[1])
        return dict(
            t_older=older.t,
            p_older=older.p,
            scalars_older=older.scalars.to_array(),
            w_older=older.w,
            t=cur.t,
            p=cur.p,
            scalars=cur.scalars.to_array(),
            w=cur.w,
            t_prev=old.t,
            p_prev=old.p,
            scalars_prev=old.scalars.to_array(),
            w_prev=old.w,
            dt=self.dt,
            steps=self.steps,
            steady_count=self.events.steady_count,
            **self.events.checkpoint(),
            **self.ledger.checkpoint(),
            **self.pinch.checkpoint(),
            notes=np.array(self.notes, dtype=str),
            **failure,
            X=self._global(self.X),
            X_prev=self._global(self.X_prev),
            X_older=self._global(self.X_prev if self.older is None else self.X_older),
            **self.model.problem.linear_solve.checkpoint(),
            **self._band_checkpoint(),
        )

    def _band_checkpoint(self) -> dict:
        """The front band (a resume rebuilds it) and its rebuild counters; {} without one."""
        if self.model.band is None:
            return {}
        return dict(
            band=np.array(self.model.band),
            band_rebuilds=self.band_rebuilds,
            band_rebuild_s=self.band_rebuild_s,
            band_slab_dofs=np.array(sorted(self.slab_dofs)),
        )

    def _restore_band(self, ck: dict) -> None:
        """The checkpoint's band (rebuilt here if the model has another) and counters."""
        if self.model.band is None or "band" not in ck:
            return
        band = tuple(float(r) for r in ck["band"])
        if band != self.model.band:
            self.rebuild_for_band(band)
        self.band_rebuilds = int(ck["band_rebuilds"])
        self.band_rebuild_s = float(ck["band_rebuild_s"])
        self.slab_dofs = {int(n) for n in ck["band_slab_dofs"]}

    def _global(self, X) -> np.ndarray:
        """The whole of a coupled vector, in PETSc's global order (gathered from every rank)."""
        local = X.getArray(readonly=True).copy()
        return local if self.comm.size == 1 else np.concatenate(self.comm.allgather(local))

    def _restore_vector(self, state: CoupledState, X, saved: np.ndarray | None) -> None:
        """X of a restored state: the checkpoint's own vector if it holds this state, else
        the slab solved from the state's load (a checkpoint without it, or another process
        layout). The uninterrupted run's X is Newton's last iterate, whose slab part differs
        from that solve at Newton's tolerance: near a step failure such a difference decides
        whether a step converges, so only the saved vector repeats the run's own steps."""
        problem, fits = self.model.problem, False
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
            fits = bool(self.comm.allreduce(fits, op=MPI.LAND))
        if not fits:
            problem.vector_from(state, X)

    def restore(self, ck: dict):
        self.history = [
            CoupledState(
                t=float(ck["t_prev"]),
                p=ck["p_prev"],
                scalars=Scalars.from_array(ck["scalars_prev"]),
                w=ck["w_prev"],
            ),
            CoupledState(
                t=float(ck["t"]), p=ck["p"], scalars=Scalars.from_array(ck["scalars"]), w=ck["w"]
            ),
        ]
        if self.history[0].t == self.history[1].t:
            self.history = self.history[1:]
        self.older = None  # a checkpoint without it (or at the start): the next step is BE
        self._restore_band(ck)  # before the vectors: they belong to the band's slab
        if "t_older" in ck and len(self.history) > 1 and float(ck["t_older"]) < self.history[0].t:
            self.older = CoupledState(
                t=float(ck["t_older"]),
                p=ck["p_older"],
                scalars=Scalars.from_array(ck["scalars_older"]),
                w=ck["w_older"],
            )
            self._restore_vector(self.older, self.X_older, ck.get("X_older"))
        self._restore_vector(self.history[-1], self.X, ck.get("X"))
        self._restore_vector(self.history[0], self.X_prev, ck.get("X_prev"))
        self.dt, self.steps = float(ck["dt"]), int(ck["steps"])
        self.events.steady_count = int(ck.get("steady_count", 0))
        self.events.restore(ck)
        self.ledger.restore(ck)
        self.pinch.restore(ck)  # an older checkpoint without the rows: an empty watch
        self.model.problem.linear_solve.restore(ck)
        self.notes = [str(note) for note in np.atleast_1d(ck.get("notes", []))]
        self.failure = None
        if "end_outcome" in ck:
            self.failure = (str(ck["end_outcome"]), str(ck["end_message"]))

    def run(self) -> RunResult:
        """Step until an event; the observers see every step and the summary."""
        for observer in self.observers:
            observer.on_start(self)
        outcome, message = self.restored_event()
        self.ended_on_restore = outcome is not None
        try:
            while outcome is None:
                state, its = self.advance()
                dt = state.t - self.history[0].t
                rec = self.record(state, dt, its)
                outcome = self.event(state, dt)
                message = self.events.note
                step = AcceptedStep(self.steps, state, rec, outcome)
                for observer in self.observers:
                    observer.on_step(step)
        except StepFailure as exc:
            pinch = self.pinch.reason()  # the gap closing ahead of the front (pinch.py)
            self.failure = (
                "pinched" if pinch else "failed",
                f"{exc}; {pinch or self._failure_context()}",
            )
            outcome, message = self.failure
        except OutputError as exc:  # e.g. a full disk
            outcome, message = "failed", str(exc)
        series = {k: np.array(v) for k, v in self.series.items()}
        message = "; ".join(filter(None, [message, self.stop_message, *self.notes]))
        result = RunResult(outcome, self.history[-1].t, self.steps, message, series)
        result.summary = self.summary(result)
        for observer in self.observers:
            observer.on_finish(result.summary)
        return result

    def _failure_context(self) -> str:
        """Where the last accepted state is about to go wrong, in the user's terms: a gap
        closing within a few film elements of the front (large C or Gamma narrow it faster than
        a coarse mesh resolves) points at numerics.h_surface."""
        state, r = self.history[-1], self.model.film.line.r
        b = self.model.gap(state)
        i = int(np.argmin(b))
        text = f"last accepted state: b_min = {b[i]:.3g} at r = {r[i]:.4g}"
        if not self.scene.two_phase:
            return text
        ahead, spacing = r[i] - state.R, float(np.diff(r)[min(i, r.size - 2)])
        text += f", {ahead:+.3g} from the front R = {state.R:.4g}"
        if 0 < ahead < 3 * spacing:
            text += (
                f"; the constriction ahead of the front is within 3 film elements (spacing"
                f" {spacing:.3g}): a finer numerics.h_surface resolves it further"
            )
        return text

    def summary(self, result: RunResult) -> dict:
        """The run's summary (what ``summary.json`` holds besides the writer's own keys)."""
        model = self.model
        return dict(
            outcome=result.outcome,
            t_final=result.t,
            steps=result.steps,
            message=result.message,
            slab_dofs=model.slab.num_dofs,
            film_nodes=model.film.N,
            setup_s=model.setup_s,
            solver=self.scene.numerics.solver,
            integrator=self.scene.numerics.integrator,
            nprocs=self.comm.size,
            blas=blas_info(),
            b_min_final=float(result.series["b_min"][-1]) if result.steps else None,
            compressibility_number=compressibility_number(self.scene),
            **self.band_summary(),
            **self.final_state(result),
        )

    def band_summary(self) -> dict:
        """``front_band``: the band's width, its last position, the rebuilds (how many, their
        wall time in s) and the smallest and largest slab; {} without a band."""
        if self.model.band is None:
            return {}
        band = dict(
            width=self.scene.numerics.front_band,
            final=list(self.model.band),
            rebuilds=self.band_rebuilds,
            rebuild_s=self.band_rebuild_s,
            slab_dofs_min=min(self.slab_dofs),
            slab_dofs_max=max(self.slab_dofs),
        )
        return dict(front_band=band)

    @staticmethod
    def final_state(result: RunResult) -> dict:
        """R, Q, p_b of the last step (for "diverged": the flux at that moment) and the
        smallest b_min of the run."""
        if not result.steps:
            return {}
        s = result.series
        return dict(
            R_final=float(s["R"][-1]),
            Q_final=float(s["Q"][-1]),
            p_b_final=float(s["p_b"][-1]),
            b_min_smallest=float(np.min(s["b_min"])),
        )


def run(
    scene: Scene,
    out_dir: str | Path | None,
    comm: MPI.Comm = MPI.COMM_WORLD,
    progress: bool = True,
    resume: bool = False,
    cache_dir=None,
    observers: Sequence[RunObserver] = (),
) -> dict:
    """Run a scene and write its results into ``out_dir``; returns the summary dict.

    Args:
        scene: the validated scene.
        out_dir: result directory (None: nothing written, the series is returned).
        comm: MPI communicator.
        progress: print progress lines on stderr.
        resume: continue from ``out_dir/checkpoint.npz``, checked against ``scene`` before
            anything is written (:func:`femcell.io.rundir.check_resume`); a finished run is
            returned as it is, with ``already_finished = True``. A restored state that already
            meets an end criterion (killed after its final checkpoint, before its outcome was
            recorded), or whose checkpoint records the step failure that ended the run,
            finishes without a step, with ``ended_on_restore = True``.
        cache_dir: mesh cache (default: the repository's meshes/).
        observers: further observers of the run (after the writer and the progress lines).
    """
    if resume:
        point = check_resume(out_dir, scene)
        if point.finished is not None:
            series = load_run(out_dir).series
            return {**point.finished, "already_finished": True, "series": series}

    if comm.size > 1:  # the solver parallelises with MPI: one BLAS thread per rank
        limit_blas_threads(1)
    t0 = time.perf_counter()
    band = None  # a resume starts on the checkpoint's front band (None: the initial one)
    if resume and "band" in point.checkpoint:
        band = tuple(float(r) for r in point.checkpoint["band"])
    model = Model.from_scene(
        scene, comm, cache_dir="default" if cache_dir is None else cache_dir, band=band
    )
    setup = time.perf_counter() - t0
    watchers: list[RunObserver] = []
    if out_dir is not None:
        writer = RunWriter(
            out_dir,
            comm,
            scene.to_dict(),
            model.film.line.r,
            scene.two_phase,
            diagnostics_extra=("volume_defect",),
            resume=resume,
        )
        watchers.append(ResultsRecorder(writer))
    if progress:  # a bar on a terminal (femcell.io.progress), else a line every few seconds
        bar = ProgressBar(scene.stopping.t_end, scene.two_phase, rank=comm.rank)
        watchers.append(bar if bar.terminal else ProgressPrinter(setup))
    stepper = Stepper(model, [*watchers, *observers])
    stepper.start()
    if resume:
        stepper.restore(point.checkpoint)
        stepper.series = kept_series(out_dir)  # so the summary covers the whole run
    result = stepper.run()
    return {**result.summary, "series": result.series, "ended_on_restore": stepper.ended_on_restore}


def kept_series(out_dir: str | Path) -> dict[str, list]:
    """The stepper's series of the rows a resumed run kept (those up to its checkpoint)."""
    data = load_run(out_dir)
    n = data.series["t"].size
    missing = np.full(n, np.nan)
    columns = {
        **data.series,
        "dt": data.diagnostics.get("dt", missing),
        "its": data.diagnostics.get("newton_its", missing),
    }
    return {k: list(columns[k]) for k in SERIES}
