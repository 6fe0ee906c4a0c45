"""When a compressible-gas run chokes, and when its flux diverges at the rim.

Choking means the gap closes in finite time at a sustained flux. With the flux imposed (single
phase, incompressible gas) the bubble pressure must grow without bound for that flux to pass a
closing gap, and min b falling below ``stopping.b_choke`` (0.05, the paper's threshold) already
is that collapse: the paper checked by refinement that b_min then reaches zero in finite time,
and femcell's Fig. 7 boundary agrees. Those laws keep that rule unchanged.

With compressible gas the pressure cannot run away: the gas compresses, the flux settles at the
largest one the constricted cell sustains, and b_min keeps falling slowly while p_b rises
(about linearly in time, b_min ~ 1/p_b): the near-choking regime of paper section 4.2. A fixed
floor at 0.05 would call that a choke although the gap never closes. So below b_choke a
:class:`CollapseWatch` follows ln b_min from the step it fell below b_choke (time t*) and
compares the fall over the latest half of the interval [t*, t] with the fall over the first half:

* creeping, b ~ 1/t or slower: the latest half falls *less* than the first;
* exponential decay, b ~ exp(-t/T): both halves fall equally (it never closes);
* finite-time collapse, b ~ (t_c - t)^a: the latest half's fall grows without bound.

The cell chokes when the latest half falls by at least ln 2 (b_min halved: nodal jumps of the
minimum as it moves between mesh vertices are ~10-20%, so they cannot fake it) and by more than
``stopping.collapse_ratio`` (default 2) times the first half; or, collapsing or not, when b_min
drops below ``stopping.b_floor`` (the smallest gap the model and the rim mesh are trusted with).

The flux diverges (paper section 3.3) when the bubble reaches the rim with overpressure left:
Q ~ p_b Rout / (Rout - R) grows without bound as R -> Rout. :func:`flux_diverging` calls it once
Q > ``diverge_factor`` Q0 (default 2) with p_b > 0 within ``diverge_gap`` (default 1, one slab
thickness) of the rim; only a compressible law can have Q differ from Q0.

The time of a threshold choke (imposed flux, incompressible gas) is sensitive to the step: a
local error e of ln b at the node that closes shifts the collapse by about e / |d ln b/dt|, and
the collapse amplifies the film's error. At the default step_tol BDF2 choked single-phase Q0 = 29
at t = 1.382, 2.8% before the converged 1.4227 (step_tol = 2e-5), the ``choke`` scene 1.0% and its
Rinit = 10 variant 4.0% early; most of the shift came from long steps while b_min fell from 0.6 to
0.2. So once the gap at the closing node is below :data:`APPROACH_FACTOR` times b_choke and
falling (:func:`approaching_choke`), each step may lower its ln b by at most
:func:`max_log_fall` (0.035 at the default step_tol: the choke then lands within 1% of the
converged time in those three runs, docs/performance/speed.md), a cap the step control treats as
one more error (:func:`choke_fall_error`). Every bundled scene that escapes or settles keeps its
smallest gap above 0.6 (0.63 and up at h_surface = 0.2), so their steps are unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..config.schema import Stopping
from ..physics.gas import InjectionLaw

__all__ = [
    "APPROACH_FACTOR",
    "CollapseWatch",
    "approaching_choke",
    "choke_fall_error",
    "max_log_fall",
    "flux_diverging",
    "watched_by_collapse",
]

_MIN_POINTS = 4  # records below b_choke before the two halves are compared
#: The step control caps the fall of ln b per step (:func:`max_log_fall`) once the gap at the
#: closing node is below this many times ``stopping.b_choke`` (0.6 at the default) and falling.
APPROACH_FACTOR = 12.0
#: The cap at the default step_tol ...
LOG_FALL_AT_DEFAULT = 0.035
#: ... which it scales with step_tol^(1/3): BDF2's shift of the choke time from a capped
#: approach falls like the cap squared, its global error like step_tol^(2/3), so the two stay
#: in proportion (0.0095 at step_tol 1e-4, 0.055 at the fast preset's 2e-2).
DEFAULT_STEP_TOL = 5e-3


@dataclass
class CollapseWatch:
    """Follows b_min below ``b_choke`` and says when it collapses (see the module docstring).

    Attributes:
        b_choke: Where the watch starts (and resets when b_min rises above it again).
        b_floor: Below this the cell chokes whatever the trend.
        ratio: How much faster the latest half must fall than the first.
    """

    b_choke: float
    b_floor: float
    ratio: float
    t: list[float] = field(default_factory=list)
    log_b: list[float] = field(default_factory=list)

    @classmethod
    def from_stopping(cls, st: Stopping) -> CollapseWatch:
        """The watch of a scene's ``[stopping]`` section."""
        return cls(st.b_choke, st.b_floor, st.collapse_ratio)

    def falls(self) -> tuple[float, float]:
        """The fall of ln b_min over the first and the latest half of the watched interval."""
        t, lb = np.array(self.t), np.array(self.log_b)
        mid = float(np.interp(0.5 * (t[0] + t[-1]), t, lb))
        return lb[0] - mid, mid - lb[-1]

    def update(self, t: float, b_min: float) -> str | None:
        """Record one accepted step; returns why the cell chokes ("floor", "collapse") or None."""
        if b_min >= self.b_choke:
            self.t, self.log_b = [], []
            return None
        self.t.append(t)
        self.log_b.append(math.log(b_min))
        if b_min < self.b_floor:
            return "floor"
        if len(self.t) < _MIN_POINTS:
            return None
        first, latest = self.falls()
        if latest >= math.log(2.0) and latest > self.ratio * max(first, 0.0):
            return "collapse"
        return None


def watched_by_collapse(law: InjectionLaw, b_choke: float, b_min: float) -> bool:
    """Whether b_min is in the collapse watch's hands: compressible gas and b_min < b_choke.

    There the step control leaves b_min out of its error estimate
    (:func:`femcell.stepping.error.local_error`): the minimum sits in a constriction a few
    corner elements from the clamped rim and hops between their nodes, so its extrapolation
    error measures those hops (it limited every step of the Fig. 9 syringe run at Q0 = 3 Rout,
    675 steps), not the time error of what the run reports; R, p_b, Q, the deflection and the
    pressure keep theirs, and whether the gap closes is the watch's trend and the floor.

    Args:
        law: The run's injection law.
        b_choke: ``stopping.b_choke``.
        b_min: The smallest gap.
    """
    return law.compressible and b_min < b_choke


def flux_diverging(
    law: InjectionLaw, st: Stopping, Rout: float, R: float, Q: float, p_b: float
) -> bool:
    """Whether the flux diverges at the rim: Q > diverge_factor Q0, p_b > 0, near the rim.

    Args:
        law: The run's injection law (only a compressible one lets Q differ from Q0).
        st: The scene's ``[stopping]`` section.
        Rout: The cell's radius.
        R, Q, p_b: The front, the flux and the bubble pressure.
    """
    near_rim = Rout - R < st.diverge_gap
    return law.compressible and near_rim and p_b > 0 and Q > st.diverge_factor * law.Q0


def approaching_choke(law: InjectionLaw, b_choke: float, b_node: float, b_node_prev: float) -> bool:
    """Whether a threshold choke approaches: imposed flux or incompressible gas (the choke is b
    crossing b_choke), and the gap at the node of the smallest gap falling, below
    :data:`APPROACH_FACTOR` b_choke.

    Args:
        law: The run's injection law.
        b_choke: ``stopping.b_choke``.
        b_node, b_node_prev: The gap at that node after and before the step.
    """
    if law.compressible:
        return False
    return b_node < b_node_prev and b_node < APPROACH_FACTOR * b_choke


def max_log_fall(step_tol: float) -> float:
    """The largest fall of ln b at the closing node in one step while a choke approaches."""
    return LOG_FALL_AT_DEFAULT * (step_tol / DEFAULT_STEP_TOL) ** (1.0 / 3.0)


def choke_fall_error(log_fall: float, step_tol: float, order: int) -> float:
    """A step's fall of ln b at the closing node over :func:`max_log_fall`, in the step
    control's units: raised to order + 1, as the fall is proportional to the step while the
    control takes the (order+1)-th root of an error to scale the step (<= 1 is within the cap).

    Args:
        log_fall: ln b before minus ln b after the step (> 0 while it closes).
        step_tol: ``numerics.step_tol``.
        order: The method's order (1 backward Euler, 2 BDF2).
    """
    if log_fall <= 0.0:
        return 0.0
    return (log_fall / max_log_fall(step_tol)) ** (order + 1)
