"""A monotone cubic (PCHIP) interpolant evaluated at scalars in plain Python, with its inverse
(the reduced model's tables, :mod:`femcell.studies.reduced_tables`)."""

from __future__ import annotations

from bisect import bisect_right

import numpy as np
from scipy.interpolate import PchipInterpolator

__all__ = ["Spline"]


class Spline:
    """A PCHIP interpolant evaluated at scalars in plain Python (scipy's per-call overhead is
    ~50 times the arithmetic, and the reduced model evaluates its tables ~10^4 times)."""

    def __init__(self, x: np.ndarray, y: np.ndarray):
        pchip = PchipInterpolator(x, y)
        self.vector = pchip
        self.knots = [float(v) for v in pchip.x]
        self.coef = [tuple(float(c) for c in col) for col in pchip.c.T]
        self.values = [float(v) for v in y]  # at the knots
        self.last = len(self.coef) - 1

    def _piece(self, x: float):
        i = min(max(bisect_right(self.knots, x) - 1, 0), self.last)
        return self.coef[i], x - self.knots[i]

    def __call__(self, x):
        if not isinstance(x, float) and not np.isscalar(x):
            return self.vector(x)
        (a, b, c, d), h = self._piece(float(x))
        return ((a * h + b) * h + c) * h + d

    def derivative(self, x: float) -> float:
        (a, b, c, _), h = self._piece(float(x))
        return (3 * a * h + 2 * b) * h + c

    def value_and_slope(self, x: float) -> tuple[float, float]:
        (a, b, c, d), h = self._piece(x)
        return ((a * h + b) * h + c) * h + d, (3 * a * h + 2 * b) * h + c

    def solve(self, y: float) -> float:
        """The x with spline(x) = y, for increasing knot values (a PCHIP interpolant is then
        monotone on every piece): the piece from the knot values, then Newton on its cubic,
        kept inside the piece by bisection. Exact to round-off, with no inverse table."""
        i = min(max(bisect_right(self.values, y) - 1, 0), self.last)
        a, b, c, d = self.coef[i]
        lo, hi = 0.0, self.knots[i + 1] - self.knots[i]
        target = y - d
        h = hi * target / (self.values[i + 1] - self.values[i])  # the chord
        for _ in range(60):
            f = ((a * h + b) * h + c) * h - target
            slope = (3 * a * h + 2 * b) * h + c
            if f > 0:
                hi = h
            else:
                lo = h
            nxt = h - f / slope if slope > 0 else 0.5 * (lo + hi)
            if not lo <= nxt <= hi:
                nxt = 0.5 * (lo + hi)
            if abs(nxt - h) <= 4e-16 * (abs(self.knots[i]) + abs(nxt)) or f == 0.0:
                return self.knots[i] + nxt
            h = nxt
        return self.knots[i] + h
