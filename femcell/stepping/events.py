"""Events that end a run, checked after every accepted step.

* ``"choked"``: the gap closes. With an imposed flux (single phase, incompressible gas): min b <
  ``stopping.b_choke``. With compressible gas: min b collapses below b_choke, or drops below
  ``stopping.b_floor`` (:class:`femcell.stepping.choke.CollapseWatch`);
* ``"diverged"`` (compressible gas): the flux diverges as the bubble reaches the rim with
  overpressure left (:func:`femcell.stepping.choke.flux_diverging`);
* ``"escaped"``: the bubble reaches the rim, Rout - R < ``stopping.escape_gap`` (two-phase);
* ``"steady"``: the film stops changing, max |db/dt| < ``stopping.steady_tol`` at every step
  of a stretch of at least :attr:`EventDetector.STEADY_SPAN` in time (single-phase only: a
  moving front with a tiny deformation is not steady). A span of time, not a number of steps:
  BDF2's steps double as the film settles, so a fixed count of steps came to cover most of the
  run; with backward Euler's dt_max = 0.1 the span is the former 5 steps exactly;
* ``"t_end"``: the final time is reached.

The events with a threshold should end a run on their criterion, not a whole step past it:
:meth:`EventDetector.thresholds` gives their values, and the stepper shortens a step that
crosses one by more than :data:`EVENT_TOL` of its threshold. They are the choke (min b below
``b_choke``; for compressible gas below ``b_floor``, as crossing b_choke does not end such a
run), the escape and, for compressible gas, the flux divergence (Q above ``diverge_factor`` Q0).
The collapse of a compressible-gas run is a trend over many steps, not a threshold: it ends
the run at the step that shows it.

:attr:`EventDetector.note` says why a run ended where the outcome alone does not (which choke
criterion, the flux that diverged).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..config.scene import Scene
from ..config.schema import Stopping
from ..physics.gas import InjectionLaw, injection_law
from .choke import CollapseWatch, flux_diverging

__all__ = ["EVENT_TOL", "EventDetector"]

#: A threshold may be crossed by at most this fraction of itself at the step that ends the run.
EVENT_TOL = 0.01


class EventDetector:
    """Which event, if any, the latest accepted step triggers (keeps the steady-step count and,
    for compressible gas, the collapse watch).

    Args:
        stopping: The scene's ``[stopping]`` section.
        law: The run's injection law (two-phase or not, compressible or not, Q0).
        Rout: The cell's radius.
    """

    #: A run is "steady" once max |db/dt| stayed below ``stopping.steady_tol`` over this time
    #: (from the start of the first step below it): 5 steps at the default dt_max = 0.1.
    STEADY_SPAN = 0.5
    #: The span counts as reached within this relative rounding (t is a sum of step sizes).
    SPAN_RTOL = 1e-9
    #: t counts as t_end within this relative rounding (t is a sum of step sizes).
    T_END_RTOL = 1e-12

    def __init__(self, stopping: Stopping, law: InjectionLaw, Rout: float):
        self.stopping, self.law = stopping, law
        self.two_phase = law.two_phase
        self.Rout = Rout
        self.steady_count = 0  # steps in the current stretch below steady_tol
        self.steady_since = math.nan  # when that stretch began
        self.collapse = CollapseWatch.from_stopping(stopping) if law.compressible else None
        self.note = ""

    @classmethod
    def for_scene(cls, scene: Scene) -> EventDetector:
        """The detector of a scene (its law built from the scene; a run's engine passes its
        model's law instead)."""
        return cls(scene.stopping, injection_law(scene.injection, scene.V0), scene.cell.Rout)

    def thresholds(
        self, R: float, b: np.ndarray, Q: float = 0.0, p_b: float = 0.0
    ) -> dict[str, tuple[float, float]]:
        """Event -> (value, threshold) of the events that happen when value < threshold."""
        st = self.stopping
        b_stop = st.b_choke if self.collapse is None else st.b_floor
        out = {"choked": (float(b.min()), b_stop)}
        if self.two_phase:
            out["escaped"] = (self.Rout - float(R), st.escape_gap)
        if self.collapse is not None:
            out["diverged"] = self.divergence_value(R, Q, p_b)
        return out

    def divergence_value(self, R: float, Q: float, p_b: float) -> tuple[float, float]:
        """(value, 1) of the flux divergence as a "value < threshold" event. It needs both
        Rout - R < diverge_gap and Q > Q_d = diverge_factor Q0 (and p_b > 0), so the value is
        the larger of (Rout - R) / diverge_gap and Q_d / Q: below 1 exactly when
        :func:`~femcell.stepping.choke.flux_diverging` holds, and continuous, so a step is
        shortened onto whichever condition is met last (often the rim zone: Q has passed Q_d
        before the front is within a slab thickness of the rim)."""
        st = self.stopping
        rim = (self.Rout - float(R)) / st.diverge_gap
        if Q <= 0 or p_b <= 0:
            return max(rim, 1.0), 1.0
        return max(rim, st.diverge_factor * self.law.Q0 / Q), 1.0

    def checkpoint(self) -> dict[str, np.ndarray]:
        """The collapse watch's record (a resumed run goes on watching the same trend)."""
        watch = self.collapse
        return dict(
            steady_since=np.array(self.steady_since),
            collapse_t=np.array(watch.t if watch else [], dtype=float),
            collapse_log_b=np.array(watch.log_b if watch else [], dtype=float),
        )

    def restore(self, ck: dict) -> None:
        self.steady_since = float(ck.get("steady_since", math.nan))
        if self.steady_count and math.isnan(self.steady_since):  # a checkpoint of the step rule
            self.steady_count = 0
        if self.collapse is not None and "collapse_t" in ck:
            self.collapse.t = [float(v) for v in np.atleast_1d(ck["collapse_t"])]
            self.collapse.log_b = [float(v) for v in np.atleast_1d(ck["collapse_log_b"])]

    def detect(
        self,
        t: float,
        R: float,
        b: np.ndarray,
        b_prev: np.ndarray,
        dt: float,
        Q: float = 0.0,
        p_b: float = 0.0,
    ) -> str | None:
        """The event at time t (front R, gap b; b_prev the gap one step of size dt before;
        Q and p_b the flux and bubble pressure, looked at for compressible gas only)."""
        st = self.stopping
        if self.collapse is None:
            if b.min() < st.b_choke:
                return "choked"
        else:
            why = self.collapse.update(t, float(b.min()))
            if why is not None:
                limit = f"below stopping.b_floor = {st.b_floor:g}" if why == "floor" else None
                self.note = f"b_min = {b.min():.4g}: {limit or 'collapsing'}"
                return "choked"
            if flux_diverging(self.law, st, self.Rout, R, Q, p_b):
                self.note = f"Q = {Q:.4g} > {st.diverge_factor:g} Q0 at R = {R:.4g}"
                return "diverged"
        if self.two_phase and self.Rout - R < st.escape_gap:
            return "escaped"
        if st.steady_tol > 0 and not self.two_phase:
            if self.steady_reached(t, float(np.max(np.abs(b - b_prev))) / dt, dt):
                return "steady"
        if t >= st.t_end * (1 - self.T_END_RTOL):
            return "t_end"
        return None

    def met(
        self,
        t: float,
        R: float,
        b: np.ndarray,
        b_prev: np.ndarray,
        dt: float,
        Q: float = 0.0,
        p_b: float = 0.0,
    ) -> str | None:
        """The event that the step to this state triggered, asked again after a restore
        (arguments as for :meth:`detect`), without changing the detector.

        A checkpoint is written after :meth:`detect` has counted its step, so a run killed
        after its final checkpoint but before its outcome was recorded restores counters that
        already include the final step: this asks :meth:`detect` itself on a copy with that
        step taken back (one steady step less, the collapse watch without its last record).
        Sets :attr:`note` as :meth:`detect` would.
        """
        probe = copy.copy(self)
        probe.steady_count = max(self.steady_count - 1, 0)
        if self.collapse is not None:
            probe.collapse = copy.deepcopy(self.collapse)
            if probe.collapse.t and probe.collapse.t[-1] == t:
                probe.collapse.t.pop()
                probe.collapse.log_b.pop()
        outcome = probe.detect(t, R, b, b_prev, dt, Q, p_b)
        self.note = probe.note
        return outcome

    def steady_reached(self, t: float, rate: float, dt: float) -> bool:
        """Whether the film has been still long enough: the mean rate max |db/dt| over each
        step (the change over the step / dt, the same for either integrator) below
        ``stopping.steady_tol`` at every step since ``steady_since``, at least STEADY_SPAN
        ago. The steady time then no longer depends on how many steps the stretch takes."""
        tol = self.stopping.steady_tol
        if rate >= tol:
            self.steady_count, self.steady_since = 0, math.nan
            return False
        if self.steady_count == 0:
            self.steady_since = t - dt
        self.steady_count += 1
        held = t - self.steady_since
        if held < self.STEADY_SPAN * (1 - self.SPAN_RTOL):
            return False
        self.note = (
            f"max |db/dt| < stopping.steady_tol = {tol:g} since t = {self.steady_since:.4g}"
            f" ({self.steady_count} steps)"
        )
        return True
