"""Step-size control of the adaptive stepper (backward Euler or BDF2).

The stepper measures each step's local error (the backward-Euler solution against the linear
extrapolation of the two previous steps, over ``numerics.step_tol``: 1 means on target) and asks
:class:`StepControl` what to do with it: accept, or reject and retry smaller; and which step
to try next. A step Newton cannot solve is retried smaller as well, up to
``numerics.max_retries`` times in a row and never below ``numerics.dt_min``.

The error estimate of a backward-Euler step is second order in dt (its local error ~ dt^2 b''/2),
so the step that would meet the target is dt / sqrt(err); that of a BDF2 step is third order
(:func:`femcell.stepping.error.bdf2_error`), and the step is dt / err^(1/3). The ``order`` of the
estimate (1 or 2: the method's order, the estimate's is one more) is passed with each decision.
The constants below damp that ideal
(:attr:`StepControl.SAFETY`) and bound it from both sides so that one odd estimate cannot
collapse or blow up the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..config.schema import Numerics

__all__ = ["StepControl", "StepFailure", "StepRejected"]


class StepRejected(Exception):
    """A converged step whose local error is too large (``err`` in units of step_tol)."""

    def __init__(self, err: float):
        self.err = err
        super().__init__(f"local error {err:.3g} x step_tol")


class StepFailure(RuntimeError):
    """No step size within bounds let Newton converge."""


@dataclass(frozen=True)
class StepControl:
    """Accept/reject decisions and the next step size, from ``numerics``.

    Attributes:
        dt_min, dt_max: Step bounds (``numerics.dt_min``, ``numerics.dt_max``).
        max_retries: Consecutive retries of one step before the run fails.
        snes_max_it: Newton's iteration limit (a step that nearly hit it is not grown).
    """

    #: Reject a converged step whose error exceeds this many times the target: between 1 and
    #: this the step is kept (the next one shrinks), which avoids discarding good work.
    REJECT_ERROR = 2.0
    #: Largest growth of the step from one step to the next: the error estimate extrapolates
    #: over the last step, so it is not trusted much beyond twice that length.
    MAX_GROWTH = 2.0
    #: Smallest factor after an accepted step, however large its error (it was accepted).
    MIN_GROWTH = 0.3
    #: Aim below the target so that the next step is not rejected by a small change of pace.
    SAFETY = 0.9
    #: Cut after Newton failed to converge (no error estimate to go by).
    FAILURE_CUT = 0.25
    #: A rejected step is retried at no less than this fraction of itself (the ideal factor,
    #: SAFETY / sqrt(err), can be tiny after a wild estimate).
    MIN_RETRY_FACTOR = 0.2
    #: After any retry the next step does not grow: the step just cut was too long.
    GROWTH_AFTER_RETRY = 1.0
    #: Newton within this many iterations of ``snes_max_it`` is near its limit ...
    NEWTON_MARGIN = 2
    #: ... and the next step is then at most this fraction of the last one.
    GROWTH_NEAR_LIMIT = 0.7
    #: Floor of the error in the growth formula (an error of exactly 0 grows by MAX_GROWTH).
    ERROR_FLOOR = 1e-12

    dt_min: float
    dt_max: float
    max_retries: int
    snes_max_it: int

    @classmethod
    def from_numerics(cls, num: Numerics) -> StepControl:
        return cls(num.dt_min, num.dt_max, num.max_retries, num.snes_max_it)

    def first_try(self, dt_next: float, t: float, t_end: float) -> float:
        """The first step size tried from time t: the planned one, within dt_max and t_end."""
        return min(dt_next, self.dt_max, t_end - t)

    def rejects(self, err: float, dt: float) -> bool:
        """Whether a converged step of size dt with error err must be retried smaller."""
        return err > self.REJECT_ERROR and dt > self.dt_min

    def cut(self, reason: Exception, order: int = 1) -> float:
        """The factor for the retry of a step that failed for ``reason`` (``order``: of the
        method whose error estimate rejected it)."""
        if isinstance(reason, StepRejected):
            return max(self.MIN_RETRY_FACTOR, self.SAFETY / _root(reason.err, order))
        return self.FAILURE_CUT

    def gives_up(self, retries: int, dt_retry: float) -> bool:
        """Whether the retries are exhausted or the retry would fall below dt_min."""
        return retries > self.max_retries or dt_retry < self.dt_min

    def next_dt(
        self, dt: float, err: float, retries: int, newton_its: int, order: int = 1
    ) -> float:
        """The step to plan after accepting a step of size dt (error err of a method of
        ``order``, after ``retries`` retries, ``newton_its`` Newton iterations)."""
        if err == 0.0:
            grow = self.MAX_GROWTH
        else:
            ideal = self.SAFETY / _root(max(err, self.ERROR_FLOOR), order)
            grow = min(self.MAX_GROWTH, max(self.MIN_GROWTH, ideal))
        if retries:
            grow = min(grow, self.GROWTH_AFTER_RETRY)
        if newton_its >= self.snes_max_it - self.NEWTON_MARGIN:
            grow = min(grow, self.GROWTH_NEAR_LIMIT)
        return dt * grow


def _root(err: float, order: int) -> float:
    """err^(1/(order+1)): the factor by which the step's error estimate exceeds its target
    per unit of step length (sqrt for backward Euler, as before, bit for bit)."""
    if order == 1:
        return math.sqrt(err)
    return err ** (1.0 / (order + 1))
