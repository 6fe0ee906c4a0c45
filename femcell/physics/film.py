"""The 1-D lubrication film on the slab's bottom line, discretised on its P2 nodes.

Unknowns (replicated on every rank, they are few): the film pressure p at the N bottom P2 nodes
and the named scalars of :class:`femcell.physics.state.Scalars` (front position and speed,
bubble or inlet pressure, the liquid outflow Q and the pressure jump dp at the front), laid out
in y = (p, scalars) by :class:`femcell.physics.state.StateLayout`. The slab enters only through
its surface deflection w_h at the same nodes.

Formulation (paper appendix, integrated form). With the integrated displacement
psi(r) = int_r^Rout w omega dr, liquid volume conservation gives the flux through radius r as
sigma(r) = Q + d psi/dt, and Darcy's law in the gap is

    dp/dr = -sigma / (omega b^3),   b = 1 + w,   on the liquid region R < r < Rout,

with p(Rout) = 0. omega is r (axisymmetric) or Rout (planar: sigma is then Rout times the flux
per unit width). psi is computed *exactly* from the P2 trace (plus the subtracted singular part,
see :mod:`femcell.physics.singular`), so volume is conserved by construction:
sigma(Rout) = Q exactly.

The pressure is continuous P2; on every element the ODE is imposed by Petrov–Galerkin with the
two Legendre test functions 1 and 2 xi - 1 (cG(2)-dG(1): with the constant test function the
vertex values are exact integrals of the right-hand side). In the gas region the ODE has no
physical meaning, but sigma = Q + d psi/dt and b are defined there, so the liquid pressure simply
continues smoothly through the front into the gas side; the front pressure is p_h(R), and the
gas-side values are never loaded on the slab (the load there is p_b - dp). Because no equation
changes meaning as R crosses a vertex, the residual is continuous in every unknown, with a mild
kink of dF/dR at vertices (p_h and w_h are C0).

The load on the slab is the *continuous* part of the pressure, p_b - dp on [0, R] and p_h on
[R, Rout], integrated against the P2 basis with the element containing R split at R (cut
quadrature); the step dp is carried by the singular subtraction (or, if that is switched off,
the gas side loads with p_b and the step is integrated directly).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from ..fem.line import BottomLine, gauss_legendre, p2_basis, p2_basis_derivative
from .singular import (
    _surface_shape_drho_c,
    cutoff_radius,
    singular_integral,
    surface_shape,
    tail_integrals,
)
from .state import CoupledState, Scalars, StateLayout, scalar_index

__all__ = ["Film", "FilmEvaluation"]

_NQ = 4  # Gauss points per element for the film ODE


@dataclass
class FilmEvaluation:
    """Residual and derivatives of the film equations at one iterate.

    Residual rows: N node rows (ODE / gas copy / outlet) then one closure row per scalar.
    ``Jw`` is d(residual)/d(w_h) as ``Jw_sparse + diag(suffix_coef) SM[suffix_start]`` where
    SM[k] @ w = the part of psi at vertex k that the elements k, k+1, ... contribute; ``D`` is
    d(residual)/d(y), y = (p, scalars) laid out by :class:`StateLayout`. ``load`` are the nodal
    loads of the continuous pressure on the slab, ``dload`` their derivative with respect to y
    (N x layout.size).
    """

    residual: np.ndarray
    load: np.ndarray
    Jw_sparse: sp.csr_matrix | None = None
    suffix_rows: np.ndarray | None = None
    suffix_start: np.ndarray | None = None
    suffix_coef: np.ndarray | None = None
    D: np.ndarray | None = None
    dload: sp.csr_matrix | None = None


class Film:
    """Discrete film equations on a bottom line.

    Args:
        line: the bottom P2 line of the slab.
        closure: the five scalar equations (see :mod:`femcell.physics.front`).
        subtract_singular: the slab load uses the continuous pressure and the step at the
            front is carried by the subtracted singular solution (True), or the step is loaded
            directly (False).
        rho_max: largest cut-off radius of the singular subtraction.
        quasi_steady: drop d psi / dt (sigma = Q): the quasi-steady problem.
    """

    def __init__(
        self,
        line: BottomLine,
        closure,
        subtract_singular: bool = True,
        rho_max: float = 0.5,
        quasi_steady: bool = False,
    ):
        self.line = line
        self.closure = closure
        self.subtract = subtract_singular and closure.has_jump
        self.rho_max = rho_max
        self.quasi_steady = quasi_steady
        self.N = line.num_nodes
        self.layout = StateLayout(self.N)
        self.size = self.layout.size
        self._setup_quadrature()
        self._prev = None
        self.dt = np.inf

    # -- geometry and quadrature ------------------------------------------------------------
    def flux_weight(self, r):
        r = np.asarray(r, dtype=float)
        return np.full_like(r, self.line.Rout) if self.line.planar else r

    def enclosed_area(self, R: float) -> float:
        """int_0^R omega dr: the undeformed gap volume inside R (R^2/2, or Rout R planar)."""
        return self.line.Rout * R if self.line.planar else 0.5 * R * R

    def _flux_weight_slope(self) -> float:
        return 0.0 if self.line.planar else 1.0

    def _setup_quadrature(self):
        line, E = self.line, self.line.num_elements
        xi, wxi = gauss_legendre(_NQ, 0.0, 1.0)
        h = line.sizes
        self.xi = xi
        self.rq = line.vertices[:-1, None] + h[:, None] * xi[None, :]  # (E, nq)
        self.wq = h[:, None] * wxi[None, :]
        self.phi = p2_basis(xi)  # (3, nq)
        self.dphi = p2_basis_derivative(xi)[None, :, :] / h[:, None, None]  # (E, 3, nq)
        self.tau = np.array([np.ones_like(xi), 2 * xi - 1])  # (2, nq)
        self.omega_q = self.flux_weight(self.rq)
        # K[e, k, i] = sum_q W tau_k phi_i'  (the p-part of the ODE rows, constant)
        self.K = np.einsum("eq,kq,eiq->eki", self.wq, self.tau, self.dphi)
        # m[e, i] = int_e phi_i omega; P[e, q, i] = int_{r_q}^{r_{e+1}} phi_i omega (exact)
        self.m = np.zeros((E, 3))
        self.P = np.zeros((E, _NQ, 3))
        for e in range(E):
            rr, ww, xx = line.element_quadrature(e, 4)
            self.m[e] = p2_basis(xx) @ (ww * self.flux_weight(rr))
            for q in range(_NQ):
                rr, ww, xx = line.element_quadrature(e, 4, a=self.rq[e, q])
                self.P[e, q] = p2_basis(xx) @ (ww * self.flux_weight(rr))
        self.nodes = 2 * np.arange(E)[:, None] + np.arange(3)[None, :]  # (E, 3)
        # basis at the quadrature points as a sparse (E*nq) x N matrix
        rows = np.repeat(np.arange(E * _NQ), 3)
        cols = np.repeat(self.nodes, _NQ, axis=0).ravel()
        vals = np.tile(self.phi.T, (E, 1)).ravel()
        self.Phi = sp.csr_matrix((vals, (rows, cols)), shape=(E * _NQ, self.N))

    # -- psi from a nodal trace -------------------------------------------------------------
    def vertex_psi(self, w: np.ndarray) -> np.ndarray:
        """psi_h at the E+1 vertices: suffix sums of element integrals of w omega."""
        contrib = np.einsum("ei,ei->e", self.m, w[self.nodes])
        out = np.zeros(self.line.num_elements + 1)
        out[:-1] = np.cumsum(contrib[::-1])[::-1]
        return out

    def suffix_apply(self, X: np.ndarray) -> np.ndarray:
        """SM @ X for all k: rows k = 0..E give sum over elements >= k of m_e . X[nodes_e]."""
        X = np.asarray(X)
        contrib = np.einsum("ei,ei...->e...", self.m, X[self.nodes])
        out = np.zeros((self.line.num_elements + 1,) + X.shape[1:])
        out[:-1] = np.cumsum(contrib[::-1], axis=0)[::-1]
        return out

    def suffix_matrix(self) -> np.ndarray:
        """SM as a dense (E+1) x N matrix (tests and the monolithic path)."""
        return self.suffix_apply(np.eye(self.N))

    def psi_at_quadrature(self, w: np.ndarray, V: np.ndarray | None = None) -> np.ndarray:
        """psi_h at the film quadrature points (E, nq), from the nodal FE trace w."""
        V = self.vertex_psi(w) if V is None else V
        return np.einsum("eqi,ei->eq", self.P, w[self.nodes]) + V[1:, None]

    def psi_at(self, w: np.ndarray, r: float, V: np.ndarray | None = None) -> float:
        """psi_h(r) for one point r."""
        V = self.vertex_psi(w) if V is None else V
        e = self.line.locate(r)
        rr, ww, xx = self.line.element_quadrature(e, 4, a=r)
        return float((p2_basis(xx) @ (ww * self.flux_weight(rr))) @ w[self.nodes[e]] + V[e + 1])

    def singular_psi(self, r: np.ndarray, R: float, rho_c: float, kind: str = "g") -> np.ndarray:
        """int_r^Rout g(s - R) omega(s) ds (or its d/d rho_c) for each r."""
        r = np.asarray(r, dtype=float)
        vals = tail_integrals(np.ravel(r) - R, rho_c, lambda x: self.flux_weight(R + x), kind)
        return vals.reshape(r.shape)

    # -- steps ------------------------------------------------------------------------------
    def begin_step(self, prev: CoupledState, dt: float) -> None:
        """Fix the previous state and the step size for the backward-Euler residual."""
        self.dt = dt
        self.closure.begin_step(prev, dt)
        w = prev.w
        V = self.vertex_psi(w)
        psi = self.psi_at_quadrature(w, V)
        R, dp = prev.R, prev.dp
        if self.subtract and dp != 0.0:
            rho_c, _ = cutoff_radius(R, self.line.Rout, self.rho_max)
            psi = psi + dp * self.singular_psi(self.rq, R, rho_c).reshape(psi.shape)
        self._prev = dict(state=prev, V=V, psi_q=psi)
        self._prev["psi_at_front"] = self.prev_psi_at(R)[0]

    def total_psi(
        self, w: np.ndarray, s: Scalars, r: np.ndarray, V: np.ndarray | None = None
    ) -> np.ndarray:
        """psi(r) of a state: the FE trace w's integral plus the subtracted singular part."""
        r = np.atleast_1d(np.asarray(r, dtype=float))
        V = self.vertex_psi(w) if V is None else V
        psi = np.array([self.psi_at(w, ri, V) for ri in r])
        if self.subtract and s.dp != 0.0:
            rho_c, _ = cutoff_radius(s.R, self.line.Rout, self.rho_max)
            psi += s.dp * self.singular_psi(r, s.R, rho_c)
        return psi

    def prev_psi_at(self, r: float) -> tuple[float, float]:
        """(psi_prev(r), w_prev(r)): the previous step's integrated and plain deflection at r."""
        prev = self._prev["state"]
        psi = self.total_psi(prev.w, prev.scalars, r, self._prev["V"])[0]
        return float(psi), float(self.deflection(prev.w, prev.scalars, np.array([r]))[0])

    # -- the residual and its derivatives -----------------------------------------------------
    def evaluate(self, w: np.ndarray, y: np.ndarray, jacobian: bool = True) -> FilmEvaluation:
        """Residual (and, by default, all derivatives) at the iterate (w_h, y)."""
        line, N, E = self.line, self.N, self.line.num_elements
        p, s = self.layout.pressure(y), self.layout.scalars(y)
        R, Q, dp = s.R, s.Q, s.dp
        ec = line.locate(R)
        xiR = float(line.reference_coordinate(ec, R))
        dt = self.dt
        sub = self.subtract and (dp != 0.0 or self.closure.has_jump)

        # fields at the quadrature points
        wq = (self.Phi @ w).reshape(E, _NQ)
        V = self.vertex_psi(w)
        psi = self.psi_at_quadrature(w, V)
        if sub:
            rho_c, drho = cutoff_radius(R, line.Rout, self.rho_max)
            x = self.rq - R
            near = np.abs(x) < rho_c
            g = surface_shape(x, rho_c)
            S = self.singular_psi(self.rq, R, rho_c).reshape(psi.shape)
            wq = wq + dp * g
            psi = psi + dp * S
        b = 1.0 + wq
        if np.any(b <= 0.0):
            raise FloatingPointError("the gap closed (b <= 0) inside a Newton iterate")
        rate = np.zeros_like(psi) if self.quasi_steady else (psi - self._prev["psi_q"]) / dt
        sigma = Q + rate
        f = sigma / (self.omega_q * b**3)

        # ODE rows on every element (extended into the gas, where nothing loads with it, so
        # that no row changes meaning as R crosses a vertex), outlet at the last node
        active = np.ones(E, dtype=bool)
        dpdr = np.einsum("eiq,ei->eq", self.dphi, p[self.nodes])
        ode = np.einsum("eq,kq,eq->ek", self.wq, self.tau, dpdr + f)  # (E, 2)
        F = np.zeros(self.size)
        node_rows = 2 * np.arange(E)[:, None] + np.arange(2)[None, :]  # rows of (e, k)
        F[node_rows[active].ravel()] = ode[active].ravel()
        F[N - 1] = p[N - 1]

        # point quantities at the front, handed to the closure
        phiR = p2_basis(np.array([xiR]))[:, 0]
        dphiR = p2_basis_derivative(np.array([xiR]))[:, 0] / line.sizes[ec]
        nodes_c = self.nodes[ec]
        pR, dpR_dR = phiR @ p[nodes_c], dphiR @ p[nodes_c]
        wR, dwR_dR = phiR @ w[nodes_c], dphiR @ w[nodes_c]
        rr, ww, xx = line.element_quadrature(ec, 4, a=R)
        part = p2_basis(xx) @ (ww * self.flux_weight(rr))  # int_R^{r_{ec+1}} phi omega
        psiR = part @ w[nodes_c] + V[ec + 1]
        omR = float(self.flux_weight(np.array([R]))[0])
        dpsiR_dR, dpsiR_ddp = -wR * omR, 0.0
        if sub:
            S0 = singular_integral(R, R + rho_c, R, rho_c, self.flux_weight)
            dS0 = singular_integral(
                R, R + rho_c, R, rho_c, lambda r: np.full_like(r, self._flux_weight_slope())
            )
            if drho:
                dS0 += drho * singular_integral(R, R + rho_c, R, rho_c, self.flux_weight, "drho")
            psiR += dp * S0
            dpsiR_dR += dp * dS0
            dpsiR_ddp = S0
        swept = dict(swept_gap=0.0, dswept_gap_dR=0.0, swept_area=0.0, dswept_area_dR=omR)
        if self.quasi_steady:
            sigR, dsig_dR = Q, 0.0
            dsig_dw_scale = 0.0
        else:
            psi_prev_R, w_prev_R = self.prev_psi_at(R)
            sigR = Q + (psiR - psi_prev_R) / dt
            dsig_dR = (dpsiR_dR + w_prev_R * omR) / dt
            dsig_dw_scale = 1.0 / dt
            # the gap volume the front swept this step, under the previous gap, and its area
            R0 = self._prev["state"].R
            area = self.enclosed_area(R) - self.enclosed_area(R0)
            swept = dict(
                swept_gap=area - (psi_prev_R - self._prev["psi_at_front"]),
                dswept_gap_dR=(1.0 + w_prev_R) * omR,
                swept_area=area,
                dswept_area_dR=omR,
            )
        front = dict(
            **swept,
            R=R,
            pR=pR,
            dpR_dR=dpR_dR,
            bR=1.0 + wR,
            dbR_dR=dwR_dR,
            sigmaR=sigR,
            dsigmaR_dR=dsig_dR,
            dsigmaR_ddp=dpsiR_ddp * dsig_dw_scale,
            omegaR=omR,
            domegaR=self._flux_weight_slope(),
        )
        closure_rows = self.closure.residual(s, front)
        F[self.layout.scalar_slice] = closure_rows.residual

        load = self._load(p, s, ec, R)
        out = FilmEvaluation(residual=F, load=load)
        if not jacobian:
            return out

        # ---- derivatives with respect to w (slab trace) ----
        A1 = self.wq[:, None, :] * self.tau[None] / (self.omega_q * b**3)[:, None, :]  # (E,2,nq)
        A2 = 3 * self.wq[:, None, :] * self.tau[None] * (sigma / (self.omega_q * b**4))[:, None]
        rows, cols, vals = [], [], []
        act_e = np.nonzero(active)[0]
        for k in range(2):
            # local: A1 P / dt (psi) - A2 phi (b)
            loc = -np.einsum("eq,iq->ei", A2[:, k], self.phi)
            if not self.quasi_steady:
                loc += np.einsum("eq,eqi->ei", A1[:, k], self.P) / dt
            rows.append(np.repeat(node_rows[act_e, k], 3))
            cols.append(self.nodes[act_e].ravel())
            vals.append(loc[act_e].ravel())
        suffix_rows = [node_rows[act_e, 0], node_rows[act_e, 1]]
        suffix_start = [act_e + 1, act_e + 1]
        rate_scale = 0.0 if self.quasi_steady else 1.0 / dt  # d(d psi/dt)/d psi
        suffix_coef = [A1[act_e, k].sum(axis=1) * rate_scale for k in range(2)]
        # closure rows: through b(R) (local) and sigma(R) (local part + suffix)
        for row, (db, dsig) in enumerate(zip(closure_rows.d_bR, closure_rows.d_sigmaR)):
            coeff = db * phiR + dsig * dsig_dw_scale * part
            rows.append(np.full(3, N + row))
            cols.append(nodes_c)
            vals.append(coeff)
            if dsig != 0.0 and dsig_dw_scale:
                suffix_rows.append(np.array([N + row]))
                suffix_start.append(np.array([ec + 1]))
                suffix_coef.append(np.array([dsig * dsig_dw_scale]))
        out.Jw_sparse = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(self.size, N),
        )
        out.suffix_rows = np.concatenate(suffix_rows)
        out.suffix_start = np.concatenate(suffix_start)
        out.suffix_coef = np.concatenate(suffix_coef)

        # ---- derivatives with respect to y = (p, scalars) ----
        D = np.zeros((self.size, self.size))
        iR, iQ, iDP = (self.layout.index(name) for name in ("R", "Q", "dp"))
        for k in range(2):
            r_k = node_rows[act_e, k]
            D[np.repeat(r_k, 3), self.nodes[act_e].ravel()] += self.K[act_e, k].ravel()
            # d f / d Q = 1 / (omega b^3)
            D[r_k, iQ] = A1[act_e, k].sum(axis=1)
        D[N - 1, N - 1] = 1.0
        if sub:
            # b and psi at the quadrature points depend on dp and R through the singular part
            dg_dx = _shape_derivative(x, rho_c)
            db_ddp = g
            db_dR = -dp * dg_dx + (dp * drho * _surface_shape_drho_c(x, rho_c) if drho else 0.0)
            dpsi_ddp = S
            dpsi_dR = dp * self._dS_dR(R, rho_c, drho, near)
            for k in range(2):
                r_k = node_rows[act_e, k]
                c1, c2 = A1[act_e, k], A2[act_e, k]
                D[r_k, iDP] += np.sum(
                    c1 * dpsi_ddp[act_e] * rate_scale - c2 * db_ddp[act_e], axis=1
                )
                D[r_k, iR] += np.sum(c1 * dpsi_dR[act_e] * rate_scale - c2 * db_dR[act_e], axis=1)
        # closure rows: explicit scalar derivatives plus the chain rule through the front
        # quantities p(R+) (nodes of the cut element, R), b(R) (R) and sigma(R) (Q, R, dp)
        cr = closure_rows
        D[N:, nodes_c] += np.outer(cr.d_pR, phiR)
        D[N:, self.layout.scalar_slice] += cr.d_scalars
        D[N:, iR] += cr.d_pR * dpR_dR + cr.d_bR * dwR_dR + cr.d_sigmaR * front["dsigmaR_dR"]
        D[N:, iQ] += cr.d_sigmaR
        D[N:, iDP] += cr.d_sigmaR * front["dsigmaR_ddp"]
        out.D = D
        out.dload = self._dload(p, s, ec, R)
        return out

    def _dS_dR(self, R, rho_c, drho, near):
        """d/dR of S(r_q; R) = int_{r_q}^inf g(s - R; rho_c(R)) omega(s) ds at fixed r_q:
        the moving lower limit (in x = s - R), omega' inside, and the rho_c(R) dependence."""
        x = self.rq - R
        out = surface_shape(x, rho_c) * self.omega_q
        if self._flux_weight_slope():
            out += tail_integrals(x.ravel(), rho_c, np.ones_like).reshape(x.shape)
        if drho:
            out += drho * self.singular_psi(self.rq, R, rho_c, "drho")
        return out

    # -- the slab load ----------------------------------------------------------------------
    def gas_load_pressure(self, s: Scalars) -> float:
        """The pressure loaded on [0, R]: p_b - dp with the singular subtraction, else p_b."""
        return s.p_b - (s.dp if self.subtract else 0.0)

    @cached_property
    def _element_data(self):
        """Per element: int phi_i weight and int phi_i phi_j weight (slab weight r or 1)."""
        line, E = self.line, self.line.num_elements
        vec, mass = np.zeros((E, 3)), np.zeros((E, 3, 3))
        for e in range(E):
            rr, ww, xx = line.element_quadrature(e, 4)
            ph = p2_basis(xx)
            vec[e] = ph @ (ww * line.weight(rr))
            mass[e] = (ph * (ww * line.weight(rr))) @ ph.T
        return vec, mass

    def _cut_parts(self, ec, R):
        """Gas-side load vector and liquid-side mass (3 and 3x3) of the element cut at R."""
        line = self.line
        lo, hi = line.vertices[ec], line.vertices[ec + 1]
        gas, liq = np.zeros(3), np.zeros((3, 3))
        if R > lo:
            rr, ww, xx = line.element_quadrature(ec, 4, b=R)
            gas = p2_basis(xx) @ (ww * line.weight(rr))
        if R < hi:
            rr, ww, xx = line.element_quadrature(ec, 4, a=R)
            ph = p2_basis(xx)
            liq = (ph * (ww * line.weight(rr))) @ ph.T
        return gas, liq

    def _gas_vector(self, ec, R) -> np.ndarray:
        """int_0^R phi_i weight for every node."""
        vec, _ = self._element_data
        out = np.bincount(self.nodes[:ec].ravel(), vec[:ec].ravel(), minlength=self.N).astype(float)
        out[self.nodes[ec]] += self._cut_parts(ec, R)[0]
        return out

    def _load(self, p, s, ec, R) -> np.ndarray:
        """Nodal loads of the continuous pressure, int phi_i p_load weight, cut at R."""
        _, mass = self._element_data
        liquid = self.nodes[ec + 1 :]
        local = np.einsum("eij,ej->ei", mass[ec + 1 :], p[liquid])
        out = np.bincount(liquid.ravel(), local.ravel(), minlength=self.N).astype(float)
        out[self.nodes[ec]] += self._cut_parts(ec, R)[1] @ p[self.nodes[ec]]
        return out + self.gas_load_pressure(s) * self._gas_vector(ec, R)

    def _dload(self, p, s, ec, R) -> sp.csr_matrix:
        """d(load)/d(y): the cut mass for p, the gas vector for p_b (and -dp), and d/dR."""
        line, N = self.line, self.N
        _, mass = self._element_data
        masses = np.concatenate([self._cut_parts(ec, R)[1][None], mass[ec + 1 :]])
        elems = self.nodes[ec:]
        rows = np.repeat(elems, 3, axis=1).ravel()
        cols = np.tile(elems, (1, 3)).ravel()
        Mp = sp.csr_matrix((masses.ravel(), (rows, cols)), shape=(N, N))
        gas = self._gas_vector(ec, R)
        phiR = p2_basis(line.reference_coordinate(ec, np.array([R])))[:, 0]
        nodes = self.nodes[ec]
        dR = np.zeros(N)
        weightR = float(line.weight(np.array([R]))[0])
        dR[nodes] = (self.gas_load_pressure(s) - phiR @ p[nodes]) * phiR * weightR
        scal = np.zeros((N, self.layout.num_scalars))
        scal[:, scalar_index("p_b")] = gas
        if self.subtract:
            scal[:, scalar_index("dp")] = -gas
        scal[:, scalar_index("R")] = dR
        return sp.hstack([Mp, sp.csr_matrix(scal)]).tocsr()

    # -- what the stepper and the output need -------------------------------------------------
    def deflection(self, w: np.ndarray, s: Scalars, r: np.ndarray | None = None) -> np.ndarray:
        """The full surface deflection (FE trace plus subtracted singular part) at r (nodes)."""
        r = self.line.r if r is None else np.asarray(r, dtype=float)
        out = self.line.evaluate(w, r) if r is not self.line.r else np.array(w, dtype=float)
        if self.subtract and s.dp != 0.0:
            rho_c, _ = cutoff_radius(s.R, self.line.Rout, self.rho_max)
            out = out + s.dp * surface_shape(r - s.R, rho_c)
        return out

    def pressure_profile(self, p: np.ndarray, s: Scalars) -> np.ndarray:
        """The physical film pressure at the nodes: p_b in the gas, p_h in the liquid."""
        out = np.array(p, dtype=float)
        out[self.line.r < s.R] = s.p_b
        return out


def _shape_derivative(x: np.ndarray, rho_c: float) -> np.ndarray:
    """d g / d x for g(x) = chi(|x|) u_z,s(x, 0) (finite away from x = 0)."""
    from .singular import _smoothstep_derivative, _uz_surface

    x = np.asarray(x, dtype=float)
    ax = np.abs(x)
    s = np.clip(2 * ax / rho_c - 1, 0.0, 1.0)
    chi = 1 - s**3 * (10 - 15 * s + 6 * s**2)
    dchi = np.where((s > 0) & (s < 1), -_smoothstep_derivative(s) * 2 / rho_c, 0.0) * np.sign(x)
    duz = np.zeros_like(x)
    nz = x != 0
    duz[nz] = -(1 - np.log(x[nz] ** 2) - 2) / (4 * np.pi)
    return chi * duz + dchi * _uz_surface(x)
