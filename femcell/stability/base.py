"""The axisymmetric base state a perturbation is linearised about, and its front-local data.

A :class:`BaseState` is one state of a run (film pressure at the nodes, the finite-element
trace w_h, the scalars) with the rates the linearisation needs and the nonlinear state does
not hold: the flux sigma = Q + d psi/dt at the film's quadrature points, the rate of the gap
at the front in the frame moving with it, d b(R(t), t)/dt, and the bubble pressure's rate
(for the compressible laws at n = 0). They come from the step that produced the state
(:func:`base_from_step`: the film's own stencil), or are exact (the rigid cell: sigma = Q,
no gap rate).

:class:`FrontData` collects what every row at the front needs: the cut element, the P2 basis
at R and its slope, the front gap b_f = 1 + w_h(R) (the subtracted singular part vanishes at
the front), and the film factors f1, f2 of Ca = C Rdot with their slopes in Rdot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fem.line import EXACT_POINTS, gauss_legendre, p2_basis, p2_basis_derivative
from ..physics.front import film_factor, pressure_factor
from ..physics.singular import (
    cutoff_radius,
    surface_shape,
    surface_shape_derivative,
    surface_shape_drho_c,
)
from ..physics.singular_moments import tail_moments
from ..physics.state import CoupledState, Scalars

__all__ = [
    "BaseState",
    "FrontData",
    "SingularData",
    "base_from_step",
    "log_product_weights",
    "rigid_base",
]


@dataclass(frozen=True)
class BaseState:
    """One axisymmetric state with its rates (module docstring).

    Attributes:
        t: time.
        w: finite-element trace w_h at the N nodes (zero in the rigid cell).
        p: film pressure at the nodes (the liquid pressure continued into the gas).
        scalars: R, Rdot, p_b, Q, dp.
        sigma: the flux Q + d psi/dt at the film's quadrature points, (E, nq).
        front_gap_rate: d/dt of b(R(t), t), the gap at the moving front.
        p_b_rate: d p_b / dt.
    """

    t: float
    w: np.ndarray
    p: np.ndarray
    scalars: Scalars
    sigma: np.ndarray
    front_gap_rate: float = 0.0
    p_b_rate: float = 0.0

    @property
    def R(self) -> float:
        return self.scalars.R

    @property
    def Rdot(self) -> float:
        return self.scalars.Rdot


def rigid_base(film, t: float, scalars: Scalars) -> BaseState:
    """The rigid cell's state: w = 0, p = Q ln(Rout / max(r, R)), sigma = Q exactly."""
    r = np.maximum(film.line.r, scalars.R)
    p = scalars.Q * np.log(film.line.Rout / r)
    sigma = np.full(film.rq.shape, scalars.Q)
    return BaseState(t, np.zeros(film.N), p, scalars, sigma)


def base_from_step(film, state: CoupledState, prev: CoupledState, dt: float,
                   older: CoupledState | None = None) -> BaseState:  # fmt: skip
    """The base state ``state`` reached by the step of size dt from ``prev`` (BDF2 with
    ``older``), its rates from the film's own stencil (the residual the state solves)."""
    film.begin_step(prev, dt, older)
    s = state.scalars
    V = film.vertex_psi(state.w)
    sigma = film.quadrature_fields(state.w, s, V).sigma
    stencil = film.stencil
    states = [prev] if older is None else [prev, older]
    gap = [_front_gap(film, x.w, x.R) for x in states]
    gap_rate = (_front_gap(film, state.w, s.R) - stencil.combine(gap)) / stencil.dt_eff
    pb_rate = (s.p_b - stencil.combine([x.p_b for x in states])) / stencil.dt_eff
    return BaseState(state.t, state.w.copy(), state.p.copy(), s, sigma, gap_rate, pb_rate)


def _front_gap(film, w: np.ndarray, R: float) -> float:
    return 1.0 + float(film.line.evaluate(w, np.array([R]))[0])


@dataclass(frozen=True)
class FrontData:
    """What the rows at the front need of the base (module docstring)."""

    ec: int
    nodes: np.ndarray
    phi: np.ndarray  # P2 basis at R on the cut element
    dphi: np.ndarray  # its slope d/dr
    part: np.ndarray  # int_R^{r_ec+1} phi omega dr
    b: float  # b_f = 1 + w_h(R)
    dw_dr: float  # w_h'(R+), the slope of the finite-element trace
    dp_dr: float  # p'(R+)
    f1: float
    df1: float  # d f1 / d Rdot
    f2: float
    df2: float  # d f2 / d Rdot

    @classmethod
    def of(cls, film, base: BaseState, C: float) -> FrontData:
        line, R = film.line, base.R
        ec = line.locate(R)
        xi = np.array([float(line.reference_coordinate(ec, R))])
        phi = p2_basis(xi)[:, 0]
        dphi = p2_basis_derivative(xi)[:, 0] / line.sizes[ec]
        nodes = film.nodes[ec]
        rr, ww, xx = line.element_quadrature(ec, EXACT_POINTS, a=R)
        part = p2_basis(xx) @ (ww * film.flux_weight(rr))
        f1, df1 = film_factor(C * base.Rdot)
        f2, df2 = pressure_factor(C * base.Rdot)
        return cls(
            ec=ec, nodes=nodes, phi=phi, dphi=dphi, part=part,
            b=1.0 + float(phi @ base.w[nodes]), dw_dr=float(dphi @ base.w[nodes]),
            dp_dr=float(dphi @ base.p[nodes]), f1=f1, df1=C * df1, f2=f2, df2=C * df2,
        )  # fmt: skip


@dataclass(frozen=True)
class SingularData:
    """The subtracted singular deflection dp g(r - R) of the base at some points r and what its
    perturbation needs: g, d g/d R at fixed r, S = int_r^Rout g omega, d S/d R at fixed r (all
    per unit jump; the cut-off radius follows R)."""

    g: np.ndarray
    dg_dR: np.ndarray
    S: np.ndarray
    dS_dR: np.ndarray

    @classmethod
    def at(cls, film, R: float, r: np.ndarray) -> SingularData:
        r = np.asarray(r, dtype=float)
        rho_c, drho = cutoff_radius(R, film.line.Rout, film.rho_max)
        x = r - R
        g = surface_shape(x, rho_c)
        dg = -surface_shape_derivative(x, rho_c)
        S = film.singular_psi(r, R, rho_c)
        # d/dR int_r g(s - R) s ds = g(r - R) r + int_r g(s - R) ds
        dS = g * film.flux_weight(r) + tail_moments(x, rho_c)[0]
        if drho:
            dg = dg + drho * surface_shape_drho_c(x, rho_c)
            dS = dS + drho * film.singular_psi(r, R, rho_c, "drho")
        return cls(g=g, dg_dR=dg, S=S, dS_dR=dS)


def _lagrange(nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The Lagrange polynomials on ``nodes`` at the points x, shape (len(nodes), len(x))."""
    out = np.ones((nodes.size, x.size))
    for q, xq in enumerate(nodes):
        for m, xm in enumerate(nodes):
            if m != q:
                out[q] *= (x - xm) / (xq - xm)
    return out


def log_product_weights(film, R: float, points: int = 16) -> dict:
    """Product-integration weights of the log-singular slope of the moving singular part.

    Moving the front moves the subtracted deflection dp g(r - R), whose slope g' ~ ln|r - R|
    enters the film rows through the gap perturbation. At the film's four Gauss points a log
    singularity is integrated badly, and how badly depends on where R falls in its element
    (the growth rate then jitters with R). For each element the support of g meets, the
    weights Omega[k, q] = int_e tau_k(xi) l_q(xi) (-g'(r - R)) dr (l_q the cubic Lagrange
    polynomials on the Gauss points) integrate -g' times any cubic exactly; P[k, q] =
    W_q tau_k(xi_q) (-g'(r_q - R)) is the point rule they replace.

    Returns:
        {element: (Omega, P)}, each (2, nq).
    """
    line = film.line
    rho_c, _ = cutoff_radius(R, line.Rout, film.rho_max)
    xi_q = film.xi
    out = {}
    t, wt = gauss_legendre(points, 0.0, 1.0)
    for e in range(line.num_elements):
        lo, h = line.vertices[e], line.sizes[e]
        if lo > R + rho_c or lo + h < R - rho_c:
            continue
        xi_R = float(np.clip((R - lo) / h, 0.0, 1.0))
        xs, ws = [], []
        for length in (xi_R, 1.0 - xi_R):  # both sides, graded towards xi_R (x = t^2)
            if length > 0:
                side = -1.0 if length == xi_R else 1.0
                xs.append(xi_R + side * length * t**2)
                ws.append(2 * length * t * wt)
        x, w = np.concatenate(xs), np.concatenate(ws) * h
        slope = -surface_shape_derivative(lo + h * x - R, rho_c)
        tau = np.array([np.ones_like(x), 2 * x - 1])
        omega = np.einsum("kp,qp,p->kq", tau, _lagrange(xi_q, x), w * slope)
        point = -surface_shape_derivative(film.rq[e] - R, rho_c)
        P = film.wq[e][None, :] * film.tau * point[None, :]
        out[e] = (omega, P)
    return out
