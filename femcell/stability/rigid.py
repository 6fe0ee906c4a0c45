"""Azimuthal stability of the front in the rigid cell, in closed form (Paterson 1981 with the
outlet at Rout, and the paper's front conditions with films).

In a rigid gap (b = 1) the liquid pressure is harmonic, p = Q ln(Rout / r), and a mode-n
perturbation of it that vanishes at the outlet is p~ = A [(r / Rout)^n - (Rout / r)^n], so
p~'(R) = -(n / R) L_n p~(R) with

    L_n = (1 + rho^(2n)) / (1 - rho^(2n)),   rho = R / Rout       (L_n -> 1 as Rout -> inf).

Linearising the front conditions (1 - f1) V = -dp/dn and p - p_b = -2 Gamma (1 + f2) - H kappa
(kappa = 1/R + (n^2 - 1) zeta / R^2 for R + zeta cos(n theta)) at r = R + zeta cos(n theta)
gives, with q0 = Q / R = (1 - f1) Rdot and K_n = n L_n / R:

    sigma_n = [q0 (K_n - 1 / R) - K_n H (n^2 - 1) / R^2] / [g1 + K_n 2 Gamma f2'],

g1 = d[(1 - f1) V]/dV and f2' = d f2 / dV at V = Rdot (docs/theory/stability.md). Without
films, f2 = 0 and Rout -> inf this is Paterson's sigma_n = (n - 1) Rdot / R - n (n^2 - 1) H / R^3.
n = 1 is neutral only as Rout -> inf (a translation); in the finite cell the outlet makes it
grow at rate q0 (L_1 - 1) / R.

With incompressible injection and no films (Rdot = Q0 / R, R^2 = Rinit^2 + 2 Q0 t) and H = 0,
sigma_n dt = (n L_n - 1) dR / R integrates to the amplification

    ln(zeta(R) / zeta(R0)) = (n - 1) ln(R / R0) - ln[(1 - rho^(2n)) / (1 - rho0^(2n))].
"""

from __future__ import annotations

import numpy as np

from ..physics.front import film_factor, pressure_factor

__all__ = ["front_speed", "outlet_factor", "rigid_amplification", "rigid_growth_rate"]


def outlet_factor(n, R, Rout) -> np.ndarray:
    """L_n(R / Rout) of the module docstring (1 for Rout = inf)."""
    n = np.asarray(n, dtype=float)
    if np.isinf(Rout):
        return np.ones_like(n)
    rho2n = (R / Rout) ** (2 * n)
    return (1 + rho2n) / (1 - rho2n)


def rigid_growth_rate(n, R: float, Rdot: float, Rout: float, Gamma=0.0, C=0.0, H=0.0):
    """sigma_n of the rigid cell (module docstring) for the front at R moving at Rdot.

    Args:
        n: mode(s), >= 1 (n = 0 is the axisymmetric perturbation: see docs).
        R, Rdot: the base front.
        Rout: the outlet radius (``np.inf`` for Paterson's unbounded cell).
        Gamma, C, H: the front parameters.
    """
    n = np.asarray(n, dtype=float)
    f1, df1 = film_factor(C * Rdot)
    _, df2 = pressure_factor(C * Rdot)
    q0 = (1.0 - f1) * Rdot
    g1 = 1.0 - f1 - Rdot * C * df1
    K = n * outlet_factor(n, R, Rout) / R
    numerator = q0 * (K - 1.0 / R) - K * H * (n * n - 1) / R**2
    return numerator / (g1 + K * 2 * Gamma * C * df2)


def rigid_amplification(n, R: float, R0: float, Rout: float) -> np.ndarray:
    """ln(zeta(R) / zeta(R0)) of the rigid cell without films and H (module docstring)."""
    n = np.asarray(n, dtype=float)
    rho, rho0 = R / Rout, R0 / Rout
    return (n - 1) * np.log(R / R0) - np.log((1 - rho ** (2 * n)) / (1 - rho0 ** (2 * n)))


def front_speed(Q: float, R: float, C: float = 0.0) -> float:
    """The rigid cell's front speed V: R (1 - f1(C V)) V = Q (Newton from V = Q / R)."""
    V = Q / R
    for _ in range(60):
        f1, df1 = film_factor(C * V)
        g = R * (1.0 - f1) * V - Q
        slope = R * (1.0 - f1 - V * C * df1)
        step = g / slope
        V -= step
        if abs(step) <= 1e-14 * max(1.0, abs(V)):
            break
    return V
