"""The reduced front-law stability (paper section 6): a rigid, long-wave outer region with the
travelling-wave front laws applied at the local normal speed.

Outside a neighbourhood of the front the slab is flat (w = 0) and the pressure harmonic; the
front is a travelling wave, so at each point of a perturbed front R + zeta cos(n theta) moving
at the normal speed V the far-field flux and the pressure drop are the travelling wave's:

    -dp/dn = q_front(V),    p = p_b - dp_front(V) - H kappa      at r = R(theta)+,

with p(Rout) = 0 (the rim bulge's flux dependence is left out: it enters as a Robin condition
whose effect on mode n falls like (R / Rout)^(2n)). Linearising as for the rigid cell
(:mod:`femcell.stability.rigid`), with q0 = q_front(Rdot) = Q / R, K_n = n L_n / R:

    sigma_n = [q0 (K_n - 1 / R) - K_n H (n^2 - 1) / R^2] / [q_front' + K_n dp_front'],

q_front' and dp_front' the slopes at V = Rdot. The rigid cell is q_front = (1 - f1) V,
dp_front = 2 Gamma (1 + f2). Well posed where the denominator D_n = q_front' + K_n dp_front'
is positive: dp_front' < 0 (a faster front has a smaller pressure drop: its gap opens) makes
D_n fall with n and vanish at K* = q_front' / |dp_front'|, where sigma_n is unbounded; beyond
it the linearised front law cannot determine the normal speed (an ill-posed, Hadamard-unstable
problem). Such modes are reported as None (JSON null). The long-wave law is meant for
wavelengths 2 pi R / n long compared with the slab thickness, K_n << 1.

The laws come from femcell's own travelling waves (:mod:`femcell.studies.travelling`): one
branch on one strip over a grid of speeds spanning the base speeds, interpolated by a cubic
spline (not-a-knot) whose derivative gives the slopes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..physics.front import film_factor
from .rigid import outlet_factor

__all__ = ["FrontLaws", "front_laws", "reduced_growth_rate", "well_posed"]

#: Speeds of the travelling-wave grid per unit of speed range (at least MIN_SPEEDS in all).
SPEED_STEP = 0.25
MIN_SPEEDS = 7


@dataclass(frozen=True)
class FrontLaws:
    """q_front and dp_front on a grid of speeds, with spline slopes."""

    Gamma: float
    C: float
    V: np.ndarray
    q: np.ndarray
    dp: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "_q", CubicSpline(self.V, self.q))
        object.__setattr__(self, "_dp", CubicSpline(self.V, self.dp))

    def speed(self, q: float) -> float:
        """The V with q_front(V) = q (Newton on the spline from the film-free guess)."""
        V = float(q)
        for _ in range(50):
            step = (float(self._q(V)) - q) / float(self._q(V, 1))
            V -= step
            if abs(step) <= 1e-13 * max(1.0, abs(V)):
                break
        if not self.V[0] <= V <= self.V[-1]:
            raise ValueError(f"q = {q:g}: speed {V:g} is outside the laws' grid")
        return V

    def slopes(self, V: float) -> tuple[float, float, float]:
        """(q_front, q_front', dp_front') at V."""
        return float(self._q(V)), float(self._q(V, 1)), float(self._dp(V, 1))


def front_laws(Gamma: float, C: float, q_values, refine: float = 0.5) -> FrontLaws:
    """The travelling-wave laws on a speed grid covering the speeds whose flux is one of
    ``q_values`` (one strip, one branch; minutes on the first call in a process)."""
    from ..studies.travelling import strip_for, wave_branch

    q = np.asarray(q_values, dtype=float)
    guess = q / (1.0 - np.array([film_factor(C * v)[0] for v in q]))  # b(0) ~ 1
    lo, hi = 0.8 * guess.min(), 1.2 * guess.max() / (1.0 - film_factor(C * guess.max())[0])
    count = max(MIN_SPEEDS, int(np.ceil((hi - lo) / SPEED_STEP)) + 1)
    speeds = np.linspace(lo, hi, count)
    branch = wave_branch(speeds, Gamma, C, params=strip_for(hi, C, refine=refine))
    V = branch.column("Rdot")
    keep = V > 0
    return FrontLaws(Gamma, C, V[keep], branch.column("q")[keep], branch.column("dp")[keep])


def reduced_growth_rate(n, R: float, Rout: float, q0: float, dq: float, ddp: float, H=0.0):
    """sigma_n of the reduced model (module docstring); None where it is ill-posed.

    Returns:
        A list with one float or None per mode.
    """
    n = np.atleast_1d(np.asarray(n, dtype=float))
    K = n * outlet_factor(n, R, Rout) / R
    numerator = q0 * (K - 1.0 / R) - K * H * (n * n - 1) / R**2
    denominator = dq + K * ddp
    return [float(a / d) if d > 0 else None for a, d in zip(numerator, denominator)]


def well_posed(n, R: float, Rout: float, dq: float, ddp: float) -> tuple[np.ndarray, float]:
    """(D_n > 0 per mode, the critical mode n* where D vanishes, inf if it never does)."""
    n = np.atleast_1d(np.asarray(n, dtype=float))
    D = dq + n * outlet_factor(n, R, Rout) / R * ddp
    critical = float(R * dq / -ddp) if ddp < 0 else float("inf")
    return D > 0, critical
