"""Outcome "pinched": the gap closes just ahead of the bubble front, finer than the mesh.

With a large dynamic capillary jump 2 Gamma (1 + f2(C Rdot)) / b (large C: f2 ~ 1.59 C Rdot)
the liquid just ahead of the front is sucked far below the bubble pressure: the confined slab
bulges inside the bubble and is pulled shut just ahead of the front. The travelling wave at the
same Gamma, C and Rdot exists but keeps its gap below b_choke within ~0.02 of the front, a
structure two orders of magnitude narrower than the film mesh of a full run (README, "Stability
at the extremes"). The full run follows the constriction as it deepens and nears the front until
Newton stops converging, with b_min still far above b_choke (0.2 at h_surface = 0.2, 0.09 at
0.1). That failure is this unresolved closing of the gap, not solver trouble, when the last
accepted steps show it:

* the scene has surface tension (Gamma > 0: no suction ahead of the front otherwise);
* over the last :data:`PINCH_STEPS` accepted steps the smallest gap within :data:`PINCH_REACH`
  (one slab thickness) ahead of the front is below :data:`PINCH_GAP` (half the undeformed
  gap) and fell at every step, while the front did not move away from it (the gap at the rim
  plays no part).

A failure without this signature stays "failed".

The watch's rows go into the run's checkpoint (:meth:`PinchWatch.checkpoint`): a run resumed
within PINCH_STEPS steps of its pinch must see the same rows as the uninterrupted run, or its
outcome would depend on where it was interrupted ("failed" instead of "pinched").
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..config.scene import Scene
from ..physics.front import pressure_factor

__all__ = ["PINCH_GAP", "PINCH_REACH", "PINCH_STEPS", "PinchWatch"]

#: The constriction is looked for within this distance ahead of the front (the slab thickness).
PINCH_REACH = 1.0
#: Accepted steps over which the constriction must have been closing.
PINCH_STEPS = 5
#: ... and below this fraction of the undeformed gap (a static capillary jump alone leaves
#: b > 0.85 ahead of the front; an advancing front without large C dilates the gap there).
PINCH_GAP = 0.5
#: Values per row of the watch: t, R, Rdot, the smallest gap ahead and its radius.
ROW_SIZE = 5


class PinchWatch:
    """Keeps the constriction ahead of the front over the last accepted steps.

    Args:
        scene: the run's scene.
        r: radii of the film nodes (where the gap b lives).
    """

    def __init__(self, scene: Scene, r: np.ndarray):
        self.active = scene.two_phase and scene.bubble.Gamma > 0
        self.Gamma, self.C = scene.bubble.Gamma, scene.bubble.C
        self.r = np.asarray(r, dtype=float)
        self.rows: deque[tuple[float, float, float, float, float]] = deque(maxlen=PINCH_STEPS + 1)

    def checkpoint(self) -> dict[str, np.ndarray]:
        """The rows, for the run's checkpoint (an array of shape (rows, ROW_SIZE))."""
        return dict(pinch_rows=np.array(self.rows, dtype=float).reshape(-1, ROW_SIZE))

    def restore(self, ck: dict) -> None:
        """The rows of a checkpoint; one written before the rows were kept (no ``pinch_rows``)
        leaves the watch empty, as a resume used to: it then needs PINCH_STEPS + 1 accepted
        steps before it can call a failure a pinch."""
        rows = np.asarray(ck.get("pinch_rows", np.empty((0, ROW_SIZE))), dtype=float)
        self.rows.clear()
        self.rows.extend(tuple(float(v) for v in row) for row in rows.reshape(-1, ROW_SIZE))

    def note(self, t: float, R: float, Rdot: float, b: np.ndarray) -> None:
        """Record an accepted state: time, front, its speed and the gap at the film nodes."""
        if not self.active:
            return
        ahead = (self.r > R) & (self.r <= R + PINCH_REACH)
        if not ahead.any():
            self.rows.clear()
            return
        i = int(np.flatnonzero(ahead)[np.argmin(b[ahead])])
        self.rows.append((t, R, Rdot, float(b[i]), float(self.r[i])))

    def reason(self) -> str | None:
        """Why the last accepted steps are a pinch ahead of the front, or None."""
        if len(self.rows) < PINCH_STEPS + 1:
            return None
        t, R, Rdot, b, r = (np.array(c) for c in zip(*self.rows))
        gap = r - R
        if not (np.all(np.diff(b) < 0) and np.all(np.diff(gap) <= 0) and b[-1] < PINCH_GAP):
            return None
        jump = 2 * self.Gamma * (1 + pressure_factor(self.C * Rdot[-1])[0])
        rate = (b[0] - b[-1]) / (t[-1] - t[0])
        k = int(np.searchsorted(self.r, r[-1]))
        spacing = float(np.diff(self.r)[min(k, self.r.size - 2)])
        return (
            f"the gap closes ahead of the front: b = {b[-1]:.3g} at r = {r[-1]:.4g},"
            f" {gap[-1]:+.3g} ahead of the front R = {R[-1]:.4g} (Rdot = {Rdot[-1]:.3g}),"
            f" falling at {rate:.3g} per unit time over the last {PINCH_STEPS} steps: the"
            f" capillary jump 2 Gamma (1 + f2(C Rdot)) / b = {jump:.3g} / b sucks the slab"
            f" shut there, on a scale finer than the film nodes (spacing {spacing:.3g});"
            f" a finer numerics.h_surface follows it further"
        )
