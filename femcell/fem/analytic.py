"""Exact and asymptotic reference solutions used to verify the solver.

Layer response to a harmonic load
---------------------------------
A bottom pressure p = cos(kx) (planar) or p = J0(kr) (axisymmetric) on an incompressible layer
0 < z < 1 of unit shear modulus, clamped at z = 1 and shear-free at z = 0, separates as

    u_z = W(z) cos(kx),  u_x = U(z) sin(kx),  p_s = P(z) cos(kx)      (planar)
    u_z = W(z) J0(kr),   u_r = U(z) J1(kr),   p_s = P(z) J0(kr)       (axisymmetric)

with the *same* ordinary differential equations in both geometries (J0' = -J1 and
(r J1)'/r = k J0 play the roles of cos' and sin'):

    div u = 0:         k U + W' = 0
    z-momentum:        P' = W'' - k^2 W
    x/r-momentum:      k P + U'' - k^2 U = 0   =>   P = (W''' - k^2 W') / k^2

hence W'''' - 2 k^2 W'' + k^4 W = 0 and W = (A + B z) cosh kz + (C + D z) sinh kz. The boundary
conditions are W(1) = W'(1) = 0 (clamped top; U = -W'/k), sigma_xz = (U' - k W) = 0 at z = 0,
i.e. W''(0) + k^2 W(0) = 0, and sigma_zz = -P + 2 W' = -1 at z = 0 (traction p = 1 pushing up),
i.e. W'''(0) - 3 k^2 W'(0) = k^2. The surface deflection per unit load is W(0) = A, the
*transfer function* of the layer; for small k it tends to k^2/3, the long-wave law
w = -(1/3) lap p.
"""

from __future__ import annotations

import numpy as np
import scipy.special

__all__ = [
    "layer_transfer",
    "layer_deflection",
    "long_wave_deflection",
    "rigid_pressure",
    "rigid_bubble_radius",
]


def _layer_coefficients(k: float) -> np.ndarray:
    """Coefficients (A, B, C, D) of W(z) = (A + Bz) cosh kz + (C + Dz) sinh kz, unit load."""
    ch, sh = np.cosh(k), np.sinh(k)
    # Rows: W(1) = 0, W'(1) = 0, W''(0) + k^2 W(0) = 0, W'''(0) - 3 k^2 W'(0) = k^2.
    # Derivatives of the four basis functions at z = 0 and z = 1, written out by hand:
    #   f1 = cosh kz, f2 = z cosh kz, f3 = sinh kz, f4 = z sinh kz.
    M = np.array(
        [
            [ch, ch, sh, sh],
            [k * sh, ch + k * sh, k * ch, sh + k * ch],
            # at 0: f = (1, 0, 0, 0), f'' = (k^2, 0, 0, 2k)
            [2 * k**2, 0.0, 0.0, 2 * k],
            # at 0: f' = (0, 1, k, 0), f''' = (0, 3k^2, k^3, 0)
            [0.0, 0.0, -2 * k**3, 0.0],
        ]
    )
    return np.linalg.solve(M, np.array([0.0, 0.0, 0.0, k**2]))


def layer_transfer(k: float | np.ndarray) -> np.ndarray:
    """Surface deflection W(0) of the clamped layer per unit harmonic load of wavenumber k."""
    k = np.atleast_1d(np.asarray(k, dtype=float))
    out = np.array([_layer_coefficients(kk)[0] if kk > 0 else 0.0 for kk in k])
    return out if out.size > 1 else out[0]


def layer_deflection(r: np.ndarray, k: float, planar: bool = False) -> np.ndarray:
    """Exact deflection of an infinite layer under p = J0(kr) (or cos(kr) if planar)."""
    r = np.asarray(r, dtype=float)
    shape = np.cos(k * r) if planar else scipy.special.j0(k * r)
    return layer_transfer(k) * shape


def long_wave_deflection(r: np.ndarray, dp: np.ndarray, d2p: np.ndarray, planar: bool = False):
    """Long-wave law w = -(1/3) (1/r)(r p')' (or -(1/3) p'' planar), given p' and p''."""
    r = np.asarray(r, dtype=float)
    lap = d2p if planar else d2p + dp / r
    return -lap / 3.0


def rigid_pressure(r: np.ndarray, Q: float, Rout: float) -> np.ndarray:
    """Steady pressure in a rigid axisymmetric cell, p = Q ln(Rout / r)."""
    return Q * np.log(Rout / np.asarray(r, dtype=float))


def rigid_bubble_radius(t: np.ndarray, Q0: float, Rinit: float) -> np.ndarray:
    """Bubble radius in a rigid cell with incompressible injection: R^2 = Rinit^2 + 2 Q0 t."""
    return np.sqrt(Rinit**2 + 2.0 * Q0 * np.asarray(t, dtype=float))
