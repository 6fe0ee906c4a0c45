"""Tail integrals of the subtracted deflection g against the film's linear flux weight.

The film needs S(r) = int_r^inf g(s - R) omega(s) ds at its quadrature points, at the front
and at the previous fronts (``femcell.physics.film``), and the same with d g / d rho_c. The
weight is linear, omega(R + x) = omega(R) + omega' x (r axisymmetric, a constant planar), so
each is a combination of two moments

    I_n(x0) = int_{x0}^{rho_c} x^n f(x) dx,   n = 0, 1,   f = g or d g / d rho_c,

and the front's (x0 = 0) depend on rho_c alone: they are kept, where the film used to
integrate them anew at every Newton iterate.

g = chi(|x|) u_z,s(x, 0) is smooth on the four pieces between -rho_c, -rho_c/2, 0, rho_c/2,
rho_c (the front, where it behaves like x ln x, and the cut-off's C^2 joints). Each x0 inside
the cut-off integrates its partial piece with a 12-point Gauss rule, graded (x = t^2) towards
the front on the two pieces that touch it, and adds the whole pieces after it; the whole
pieces are the same rule from each piece's start (kept per cut-off radius). Against adaptive
quadrature (``tests/physics/test_singular_moments.py``) the rule is 2.6e-9 of the largest
moment for g and 1e-15 for d g / d rho_c; its points and weights are those femcell has always
used, so the golden series do not move.
"""

from __future__ import annotations

import functools

import numpy as np

from ..fem.line import gauss_legendre
from .singular import surface_shape, surface_shape_drho_c

__all__ = ["front_moments", "linear_tail", "tail_moments"]

_POINTS = 12  # Gauss points of each partial piece


@functools.lru_cache(maxsize=1)
def _piece_rules() -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre on [0, 1] for each of the four pieces, (4, n) points and weights: t
    and w on the straight outer pieces, t^2 and 2 t w on the two graded towards the front."""
    t, wt = gauss_legendre(_POINTS, 0.0, 1.0)
    points, weights = np.array([t, t**2, t**2, t]), np.array([wt, 2 * t * wt, 2 * t * wt, wt])
    points.setflags(write=False)
    weights.setflags(write=False)
    return points, weights


def _partial_moments(lo: np.ndarray, piece: np.ndarray, rho_c: float, kind: str):
    """int_lo^(end of its piece) x^n f(x) dx, n = 0, 1, for each lo (in that piece)."""
    shape = {"g": surface_shape, "drho": surface_shape_drho_c}[kind]
    hi = np.array([-0.5, 0.0, 0.5, 1.0])[piece] * rho_c
    # piece 1 ([-rho_c/2, 0]) is graded towards its upper end, the front; piece 2 ([0,
    # rho_c/2]) towards its lower one; the outer pieces are straight
    on_1 = piece == 1
    start = np.where(on_1, hi, lo)
    length = np.where(on_1, lo - hi, hi - lo)
    points, weights = _piece_rules()
    x = start + length * points[piece].T  # (n, len(lo))
    fw = np.abs(length) * weights[piece].T * shape(x, rho_c)
    return np.sum(fw, axis=0), np.sum(fw * x, axis=0)


@functools.lru_cache(maxsize=32)
def _whole_pieces(rho_c: float, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """(after, total) per moment: the integral over the whole pieces after each piece (2, 4),
    and over all four (2,)."""
    starts = np.array([-1.0, -0.5, 0.0, 0.5]) * rho_c
    full = np.array(_partial_moments(starts, np.arange(4), rho_c, kind))  # (2, 4)
    after = np.concatenate([np.cumsum(full[:, ::-1], axis=1)[:, ::-1][:, 1:], np.zeros((2, 1))], 1)
    return after, full.sum(axis=1)


def tail_moments(x0, rho_c: float, kind: str = "g") -> tuple[np.ndarray, np.ndarray]:
    """(I_0, I_1) for every x0 at once: I_n(x0) = int_{x0}^{rho_c} x^n f(x) dx with f = g
    (kind "g") or d g / d rho_c (kind "drho"); 0 above the cut-off, the whole below it."""
    x0 = np.asarray(x0, dtype=float)
    flat = x0.ravel()
    after, total = _whole_pieces(float(rho_c), kind)
    out = np.zeros((2, flat.size))
    out[:, flat <= -rho_c] = total[:, None]
    (inside,) = np.nonzero((flat > -rho_c) & (flat < rho_c))
    if inside.size:
        lo = flat[inside]
        piece = np.searchsorted(np.array([-0.5, 0.0, 0.5]) * rho_c, lo, side="right")
        out[:, inside] = np.array(_partial_moments(lo, piece, rho_c, kind)) + after[:, piece]
    return out[0].reshape(x0.shape), out[1].reshape(x0.shape)


def linear_tail(x0, rho_c: float, a: float, b: float, kind: str = "g") -> np.ndarray:
    """int_{x0}^{rho_c} f(x) (a + b x) dx (f as in :func:`tail_moments`)."""
    I0, I1 = tail_moments(x0, rho_c, kind)
    return a * I0 + b * I1 if b else a * I0


@functools.lru_cache(maxsize=16)
def front_moments(rho_c: float, kind: str = "g") -> tuple[float, float]:
    """(I_0(0), I_1(0)): the moments of f over [0, rho_c], ahead of the front (kept: the
    cut-off radius is the same at almost every front)."""
    I0, I1 = tail_moments(np.zeros(1), rho_c, kind)
    return float(I0[0]), float(I1[0])
