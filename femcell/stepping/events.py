"""Events that end a run, checked after every accepted step.

* ``"choked"``: the gap closes, min b < ``stopping.b_choke``;
* ``"escaped"``: the bubble reaches the rim, Rout - R < ``stopping.escape_gap`` (two-phase);
* ``"steady"``: the film stops changing, max |db/dt| < ``stopping.steady_tol`` over
  :attr:`EventDetector.STEADY_STEPS` consecutive steps (single-phase only: a moving front with
  a tiny deformation is not steady);
* ``"t_end"``: the final time is reached.

The two events with a threshold (choke and escape) should end a run on their criterion, not a
whole step past it: :meth:`EventDetector.thresholds` gives their values, and the stepper
shortens a step that crosses one by more than :data:`EVENT_TOL` of its threshold.
"""

from __future__ import annotations

import numpy as np

from ..config.scene import Scene

__all__ = ["EVENT_TOL", "EventDetector"]

#: A threshold may be crossed by at most this fraction of itself at the step that ends the run.
EVENT_TOL = 0.01


class EventDetector:
    """Which event, if any, the latest accepted step triggers (keeps the steady-step count)."""

    #: Consecutive steps below ``stopping.steady_tol`` that make a run "steady".
    STEADY_STEPS = 5
    #: t counts as t_end within this relative rounding (t is a sum of step sizes).
    T_END_RTOL = 1e-12

    def __init__(self, scene: Scene):
        self.stopping = scene.stopping
        self.two_phase = scene.two_phase
        self.Rout = scene.cell.Rout
        self.steady_count = 0

    def thresholds(self, R: float, b: np.ndarray) -> dict[str, tuple[float, float]]:
        """Event -> (value, threshold) of the events that happen when value < threshold."""
        out = {"choked": (float(b.min()), self.stopping.b_choke)}
        if self.two_phase:
            out["escaped"] = (self.Rout - float(R), self.stopping.escape_gap)
        return out

    def detect(
        self, t: float, R: float, b: np.ndarray, b_prev: np.ndarray, dt: float
    ) -> str | None:
        """The event at time t (front R, gap b; b_prev the gap one step of size dt before)."""
        st = self.stopping
        if b.min() < st.b_choke:
            return "choked"
        if self.two_phase and self.Rout - R < st.escape_gap:
            return "escaped"
        if st.steady_tol > 0 and not self.two_phase:
            rate = np.max(np.abs(b - b_prev)) / dt
            self.steady_count = self.steady_count + 1 if rate < st.steady_tol else 0
            if self.steady_count >= self.STEADY_STEPS:
                return "steady"
        if t >= st.t_end * (1 - self.T_END_RTOL):
            return "t_end"
        return None
