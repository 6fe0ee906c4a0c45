"""The linear predictor shared by the time stepper and the quasi-steady continuation.

Both march a solution along a parameter (time t, or the bubble pressure p_b) and start Newton
from the straight line through the last two solutions, x1 at s1 and x0 at s0, evaluated a
``ratio`` = (s - s1) / (s1 - s0) of the last step further. How far the new solution lies from
that prediction measures the curvature of the path, the local error estimate of the step.
"""

from __future__ import annotations

from typing import TypeVar

__all__ = ["deviation", "extrapolate", "extrapolate_vector"]

T = TypeVar("T")  # a float or a numpy array


def extrapolate(x1: T, x0: T, ratio: float) -> T:
    """x1 + ratio (x1 - x0): the linear extrapolation of x0, x1 by ``ratio`` last steps."""
    return x1 + ratio * (x1 - x0)


def deviation(x: T, x1: T, x0: T, ratio: float) -> T:
    """x - extrapolate(x1, x0, ratio), evaluated as (x - x1) - ratio (x1 - x0) so that the
    small difference is not lost to the rounding of the large terms."""
    return x - x1 - ratio * (x1 - x0)


def extrapolate_vector(out, x1, x0, ratio: float) -> None:
    """``out`` <- x1 + ratio (x1 - x0) for PETSc vectors (in place, no temporary)."""
    x1.copy(out)
    out.axpy(ratio, x1)
    out.axpy(-ratio, x0)
