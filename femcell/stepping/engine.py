"""The step engine: backward Euler or BDF2 with an adaptive step, from a start to an event.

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
* :mod:`~femcell.stepping.band`: the front band's rebuilds as the front moves;
* :mod:`~femcell.stepping.checkpoint`: the restart state, and its restore;
* :mod:`~femcell.stepping.summary`: the run's summary;
* :mod:`~femcell.stepping.observers`: who is told about the start, each accepted step and the
  end (the result writers, the progress lines), and who may ask the run to stop between steps.

A run is :meth:`Stepper.run`, or the same in pieces for a caller that drives it
(:class:`femcell.simulation.Simulation`): :meth:`Stepper.begin`, :meth:`Stepper.step` until
:attr:`Stepper.outcome` is set, :meth:`Stepper.finish`. The engine writes nothing itself: the
observers do, so a run's results are kept step by step and a failed run keeps what it computed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..coupling.model import Model
from ..coupling.predictor import (
    extrapolate,
    extrapolate_vector,
    extrapolate_vector_weighted,
    quadratic_weights,
)
from ..coupling.problem import ConvergenceFailure
from ..physics.integrator import Stencil, stencil_for
from ..physics.state import CoupledState
from . import checkpoint
from .band import FrontBand
from .control import StepControl, StepFailure, StepRejected
from .error import bdf2_error, local_error
from .events import EVENT_TOL, EventDetector
from .ledger import VolumeLedger
from .observers import AcceptedStep, ObserverFailure, Profile, RunObserver, RunStart, StepRecord
from .pinch import PinchWatch
from .summary import EngineResult, run_summary

__all__ = ["EVENT_TOL", "SERIES", "EngineResult", "StepFailure", "Stepper"]

SERIES = ("t", "R", "Rdot", "p_b", "Q", "b_min", "r_bmin", "dt", "its")
#: Newton's start falls back to the last step if the prediction closes the gap this much.
GUESS_MIN_GAP_FRACTION = 0.5
#: Errors that make a step be retried smaller (the solver raises the last two on bad states).
RETRIED = (ConvergenceFailure, StepRejected, ValueError, FloatingPointError)
#: Solves allowed to shorten a step onto an event's threshold (regula falsi).
LANDING_TRIES = 8


class Stepper:
    """Advances a model in time; see the module docstring.

    Args:
        model: the scene's coupled model.
        observers: told about the start, every accepted step and the end of :meth:`run`.
        environment: what the caller records of the process in the summary (e.g. the BLAS in
            use, :func:`femcell.io.environment.blas_info`); the engine only passes it on.
    """

    def __init__(
        self,
        model: Model,
        observers: Sequence[RunObserver] = (),
        environment: Mapping | None = None,
    ):
        self.model, self.observers = model, list(observers)
        self.environment = dict(environment or {})
        self.scene = model.scene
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
        self.events = EventDetector(self.scene.stopping, model.law, self.scene.cell.Rout)
        self.pinch = PinchWatch(self.scene, model.film.line.r)  # tells a pinch from a failure
        self.steps = 0
        self.notes: list[str] = []  # warnings for the summary's message
        self.stop_message = ""  # why an observer stopped the run
        self.ended_on_restore = False  # the restored state already met an end criterion
        # (outcome, message) of the step failure that ended the run ("failed" or "pinched"):
        # in the final checkpoint, so a resume records it instead of failing the step again
        self.failure: tuple[str, str] | None = None
        self.band = FrontBand(model)  # the rebuilds: how many, their wall time, the slabs
        #: the run's end: its outcome (None while it goes on) and message (see :meth:`step`)
        self.outcome: str | None = None
        self.message = ""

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
        R, dR = self.history[-1].R, self.history[-1].R - self.history[0].R
        band = self.band.due(self.model, R, dR)
        if band is not None:
            self.move_band(band)

    def move_band(self, band: tuple[float, float]) -> None:
        """The model rebuilt on the slab mesh of another front band (:mod:`.band`), the run's
        state carried over: the slab part of each kept vector (current, previous, and BDF2's
        older state) is solved anew from its state's load; the Schur solver starts afresh on
        the new slab."""
        model = self.band.rebuild(self.model, band, self.history[-1].R)
        self.model = self.ledger.model = model
        problem = model.problem
        for name in ("X", "X_prev", "X_try", "X_older"):
            getattr(self, name).destroy()
            setattr(self, name, problem.create_vector())
        problem.vector_from(self.history[-1], self.X)
        problem.vector_from(self.history[0], self.X_prev)
        if self.older is not None:
            problem.vector_from(self.older, self.X_older)

    def restore_band(self, ck: dict) -> None:
        """The checkpoint's band (rebuilt here if the model has another) and counters."""
        band = self.band.saved_band(self.model, ck)
        if band is not None:
            self.move_band(band)
        self.band.restore(self.model, ck)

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
        """What a resume needs (:func:`femcell.stepping.checkpoint.checkpoint_state`)."""
        return checkpoint.checkpoint_state(self)

    def restore(self, ck: dict) -> None:
        """Continue from a checkpoint (:func:`femcell.stepping.checkpoint.restore`)."""
        checkpoint.restore(self, ck)

    # -- the run, whole or in pieces ---------------------------------------------------------
    def run(self) -> EngineResult:
        """Step until an event; the observers see the start, every step and the summary."""
        self.begin()
        while self.outcome is None:
            self.step()
        return self.finish()

    def begin(self) -> None:
        """Tell the observers the run starts; a restored state that already ends the run
        (:meth:`restored_event`) sets :attr:`outcome` at once (:attr:`ended_on_restore`)."""
        start = self.start_info()
        for observer in self.observers:
            observer.on_start(start)
        self.outcome, self.message = self.restored_event()
        self.ended_on_restore = self.outcome is not None

    def step(self) -> AcceptedStep | None:
        """One accepted step, told to the observers; None if the run ended without one (the
        step failed, or an observer could not go on: :attr:`outcome` says how).

        Raises:
            RuntimeError: The run has ended already.
        """
        if self.outcome is not None:
            raise RuntimeError(f"the run has ended ({self.outcome}); no step to take")
        try:
            state, its = self.advance()
            dt = state.t - self.history[0].t
            rec = self.record(state, dt, its)
            self.outcome = self.event(state, dt)
            self.message = self.events.note
            accepted = AcceptedStep(self.steps, state, rec, self.outcome)
            for observer in self.observers:
                observer.on_step(accepted)
            return accepted
        except StepFailure as exc:
            pinch = self.pinch.reason()  # the gap closing ahead of the front (pinch.py)
            self.failure = (
                "pinched" if pinch else "failed",
                f"{exc}; {pinch or self._failure_context()}",
            )
            self.outcome, self.message = self.failure
        except ObserverFailure as exc:  # e.g. a result file on a full disk
            self.outcome, self.message = "failed", str(exc)
        return None

    def finish(self) -> EngineResult:
        """The run's result and summary, told to the observers (call once, after the end)."""
        if self.outcome is None:
            raise RuntimeError("the run has not ended; step on until it has an outcome")
        series = {k: np.array(v) for k, v in self.series.items()}
        message = "; ".join(filter(None, [self.message, self.stop_message, *self.notes]))
        result = EngineResult(self.outcome, self.history[-1].t, self.steps, message, series)
        result.summary = run_summary(self, result)
        for observer in self.observers:
            observer.on_finish(result.summary)
        return result

    def start_info(self) -> RunStart:
        """What the observers are told at the start (:class:`RunStart`)."""
        model = self.model
        return RunStart(
            scene=self.scene,
            comm=self.comm,
            r=model.film.line.r,
            slab_dofs=model.slab.num_dofs,
            film_nodes=model.film.N,
            t=self.history[-1].t,
            accepted_steps=lambda: self.steps,
            slab_fields=lambda: self.model.slab_fields(self.X),
            profile=self.profile,
            checkpoint=self.checkpoint_state,
            failure_checkpoint=self._failure_checkpoint,
        )

    def profile(self, state: CoupledState) -> Profile:
        """The film profiles of an accepted state (with the films deposited so far)."""
        model, kw = self.model, {}
        if self.scene.two_phase:
            kw = dict(R=state.R, m=self.ledger.m_nodes.copy())
        b = model.gap(state)
        return Profile(t=state.t, b=b, p=model.pressure(state), w=model.gap(state) - 1.0, **kw)

    def _failure_checkpoint(self) -> dict | None:
        """The restart state recording the step failure that ended this run, if one did."""
        if self.failure is None or self.ended_on_restore:
            return None
        return self.checkpoint_state()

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
