"""Events that end a run, checked after every accepted step.

* ``"choked"``: the gap closes, min b < ``stopping.b_choke``;
* ``"escaped"``: the bubble reaches the rim, Rout - R < ``stopping.escape_gap`` (two-phase);
* ``"steady"``: the film stops changing, max |db/dt| < ``stopping.steady_tol`` over
  :attr:`EventDetector.STEADY_STEPS` consecutive steps (single-phase only: a moving front with
  a tiny deformation is not steady);
* ``"t_end"``: the final time is reached.
"""

from __future__ import annotations

import numpy as np

from ..config.scene import Scene

__all__ = ["EventDetector"]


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
