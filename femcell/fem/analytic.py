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

Azimuthal modes
---------------
In three dimensions the same separation holds with any horizontal Helmholtz eigenfunction
phi(x, y), lap_H phi = -k^2 phi: u_z = W(z) phi, u_H = (U(z) / k) grad_H phi, p_s = P(z) phi.
The three ODEs and four boundary conditions above are unchanged (only lap_H phi = -k^2 phi
and div_H grad_H phi = lap_H phi enter), so the transfer function is the same for every
eigenfunction. With phi = J_n(kr) cos(n theta) (the load of azimuthal mode n):

    u_z = W(z) J_n(kr) cos(n theta),   u_r = U(z) J_n'(kr) cos(n theta),
    u_theta = -U(z) n J_n(kr) / (kr) sin(n theta),

and the deflection is W(0) J_n(kr) = layer_transfer(k) J_n(kr) for every n (n = 0 is the
axisymmetric J0 load). :func:`layer_deflection` takes the mode.

Compressible layer (Poisson ratio nu < 1/2)
-------------------------------------------
With -grad p_s + lap u + grad div u = 0 and p_s = -lambda div u, lambda = 2 nu / (1 - 2 nu), the
same separation holds with theta = k U + W' (div u = theta cos kx, or theta J0(kr)):

    x/r-momentum:      U'' - k^2 U - (1 + lambda) k theta = 0
    z-momentum:        W'' - k^2 W + (1 + lambda) theta' = 0

whose solutions are again W = (A + B z) cosh kz + (C + D z) sinh kz, now with
U = -[(B (lambda + 3) + C k (lambda + 1)) cosh kz + (A k (lambda + 1) + D (lambda + 3)) sinh kz]
/ (k (lambda + 1)) - z (D cosh kz + B sinh kz). The conditions are W(1) = U(1) = 0,
sigma_xz = U'(0) - k W(0) = 0 and sigma_zz = lambda theta(0) + 2 W'(0) = -1. Solved for A (by
computer algebra, then simplified by hand with the Kolosov constant kappa = 3 - 4 nu, so that
(lambda + 3)/(lambda + 1) = kappa, (lambda + 2)/(lambda + 1) = 2 (1 - nu)):

    W(0) = (1 - nu) (kappa sinh 2k - 2k) / (2k [k^2 + kappa cosh^2 k + (1 - 2 nu)^2]).

At nu = 1/2 (kappa = 1) this is (sinh 2k - 2k) / (4k (k^2 + cosh^2 k)), the incompressible
transfer function above; as k -> 0 it tends to (1 - 2 nu) / (2 (1 - nu)), the uniaxial-strain
compliance 1 / (lambda + 2) of the confined layer (a uniform load compresses it).
"""

from __future__ import annotations

import numpy as np
import scipy.special

__all__ = [
    "compressible_layer_transfer",
    "confined_compression",
    "layer_transfer",
    "layer_deflection",
    "layer_ramp_response",
    "layer_step_response",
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


def compressible_layer_transfer(k: float | np.ndarray, nu: float) -> np.ndarray:
    """W(0) of the clamped compressible layer (module docstring), for any 0 <= nu <= 1/2.

    Written with tanh k and sech^2 k (numerator and denominator divided by cosh^2 k) so that
    large k does not overflow; k = 0 gives the uniform-load limit (1 - 2 nu) / (2 (1 - nu)).
    """
    k = np.asarray(k, dtype=float)
    kappa, c = 3.0 - 4.0 * nu, (1.0 - 2.0 * nu) ** 2
    ks = np.where(k > 0, k, 1.0)
    sech2 = 1.0 / np.cosh(np.minimum(ks, 350.0)) ** 2
    value = (1.0 - nu) * (2 * kappa * np.tanh(ks) - 2 * ks * sech2)
    value = value / (2 * ks * (ks * ks * sech2 + kappa + c * sech2))
    return np.where(k > 0, value, (1.0 - 2.0 * nu) / (2.0 * (1.0 - nu)))


def layer_transfer(k: float | np.ndarray, nu: float = 0.5) -> np.ndarray:
    """Surface deflection W(0) of the clamped layer per unit harmonic load of wavenumber k
    (Poisson ratio ``nu``; the default 1/2 solves the incompressible 4 x 4 system)."""
    k = np.atleast_1d(np.asarray(k, dtype=float))
    if nu == 0.5:
        out = np.array([_layer_coefficients(kk)[0] if kk > 0 else 0.0 for kk in k])
    else:
        out = np.atleast_1d(compressible_layer_transfer(k, nu))
    return out if out.size > 1 else out[0]


def layer_deflection(
    r: np.ndarray, k: float, planar: bool = False, nu: float = 0.5, mode: int = 0
) -> np.ndarray:
    """Exact deflection of an infinite layer under p = J_mode(kr) (the cos(mode theta)
    amplitude; J0 by default), or cos(kr) if planar (module docstring: the same transfer
    function for every mode)."""
    r = np.asarray(r, dtype=float)
    shape = np.cos(k * r) if planar else scipy.special.jv(mode, k * r)
    return layer_transfer(k, nu) * shape


def confined_compression(p: float, nu: float) -> float:
    """w = p (1 - 2 nu) / (2 (1 - nu)): a uniform load on the clamped layer, far from the rim
    (uniaxial strain, sigma_zz = -p = (lambda + 2) d_z u_z, u_z(1) = 0)."""
    return p * (1.0 - 2.0 * nu) / (2.0 * (1.0 - nu))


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


def _transfer_over_k2(k: np.ndarray) -> np.ndarray:
    """T(k) / k^2 on a grid: the exact solve below k = 20, the half-space value 1/(2k^3) above
    (there T(k) = 1/(2k) to round-off: the clamp at z = 1 is felt like exp(-2k))."""
    low = k < 20.0
    out = np.empty_like(k)
    out[low] = [(_layer_coefficients(kk)[0] / kk**2 if kk > 0 else 1.0 / 3.0) for kk in k[low]]
    out[~low] = 0.5 / k[~low] ** 3
    return out


def layer_ramp_response(x: np.ndarray, k_max: float = 400.0, dk: float = 2e-3) -> np.ndarray:
    """Deflection of the infinite clamped layer under the planar load p = -x H(x) (a pressure
    that is 0 for x < 0 and falls with unit slope for x > 0).

    -x H(x) = -x/2 - |x|/2; the linear part is carried by the uniform shear flow with no
    deflection, and |x| has the transform -2/k^2, so w(x) = (1/pi) int_0^inf T(k)/k^2 cos(kx) dk
    (trapezoidal rule; the tail beyond k_max is below 1/(4 k_max^2)). Its integral over x is
    T(k)/k^2 at k = 0, i.e. 1/3: the long-wave law w = -p''/3 = delta(x)/3, spread over the
    layer's thickness.
    """
    k = np.arange(0.0, k_max + 0.5 * dk, dk)
    g = _transfer_over_k2(k)
    x = np.atleast_1d(np.asarray(x, dtype=float))
    weights = np.full(k.size, dk)
    weights[[0, -1]] *= 0.5
    return np.array([np.sum(weights * g * np.cos(k * xi)) for xi in x]) / np.pi


def layer_step_response(x: np.ndarray, k_max: float = 400.0, dk: float = 2e-3) -> np.ndarray:
    """Deflection of the infinite clamped layer under the planar step load p = H(x): the mean
    1/2 does not deflect the confined layer, and sign(x)/2 has the transform 1/(ik), so
    w(x) = (1/pi) int_0^inf T(k)/k sin(kx) dk, odd in x."""
    k = np.arange(dk, k_max + 0.5 * dk, dk)
    g = _transfer_over_k2(k) * k
    x = np.atleast_1d(np.asarray(x, dtype=float))
    weights = np.full(k.size, dk)
    weights[-1] *= 0.5
    # T(k)/k ~ k/3 near 0: the omitted [0, dk] contributes O(dk^3)
    return np.array([np.sum(weights * g * np.sin(k * xi)) for xi in x]) / np.pi
