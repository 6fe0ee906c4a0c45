"""The linear predictor shared by the time stepper and the quasi-steady continuation.

Both march a solution along a parameter (time t, or the bubble pressure p_b) and start Newton
from the straight line through the last two solutions, x1 at s1 and x0 at s0, evaluated a
``ratio`` = (s - s1) / (s1 - s0) of the last step further. How far the new solution lies from
that prediction measures the curvature of the path, the local error estimate of the step.

The second-order time stepper (BDF2) predicts instead with the quadratic through the last three
solutions (steps h1 = t1 - t0 and h2 = t0 - tm before the new step h): its deviation measures
the third derivative, the error estimate of a second-order step
(:mod:`femcell.stepping.error`).
"""

from __future__ import annotations

from typing import TypeVar

__all__ = [
    "deviation",
    "extrapolate",
    "extrapolate_vector",
    "quadratic_deviation",
    "quadratic_weights",
    "extrapolate_vector_weighted",
]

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


def _divided_differences(x1: T, x0: T, xm: T, h1: float, h2: float) -> tuple[T, T]:
    """(slope of the last step, second divided difference) of the three solutions."""
    d1 = (x1 - x0) / h1
    return d1, (d1 - (x0 - xm) / h2) / (h1 + h2)


def quadratic_deviation(x: T, x1: T, x0: T, xm: T, h: float, h1: float, h2: float) -> T:
    """x minus the quadratic through xm, x0, x1 (at t1 - h1 - h2, t1 - h1, t1) at t1 + h, in
    Newton's form (x - x1) - h d1 - h (h + h1) d2 so that the small difference is kept."""
    d1, d2 = _divided_differences(x1, x0, xm, h1, h2)
    return x - x1 - h * d1 - h * (h + h1) * d2


def quadratic_weights(h: float, h1: float, h2: float) -> tuple[float, float, float]:
    """Lagrange weights (of x1, x0, xm) of the quadratic extrapolation to t1 + h."""
    return (
        (h + h1) * (h + h1 + h2) / (h1 * (h1 + h2)),
        -h * (h + h1 + h2) / (h1 * h2),
        h * (h + h1) / ((h1 + h2) * h2),
    )


def extrapolate_vector_weighted(out, vectors, weights) -> None:
    """``out`` <- sum_k weights[k] vectors[k] for PETSc vectors."""
    out.set(0.0)
    for c, v in zip(weights, vectors):
        out.axpy(c, v)
