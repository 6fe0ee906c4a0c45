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
sigma(Rout) = Q exactly. Q is thus the liquid outflow at the rim. The fluid injected (the gas
volume's growth, or the needle's flux) is Q + d Psi/dt with Psi = psi(0) the change of the
whole gap's volume: Psi = 0 for the confined incompressible slab (its discrete value is slab
discretisation error, left out so that nu = 1/2 is the paper's scheme), Psi != 0 for a
compressible one (nu < 1/2), where ``book_gap_volume`` hands d Psi/dt to the injection law
(``FrontValues.gap_rate``, backward Euler, exact in the nodal trace).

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

import numpy as np
import scipy.sparse as sp

from ..fem.line import EXACT_POINTS, BottomLine, gauss_legendre, p2_basis, p2_basis_derivative
from .closure import Closure, ClosureRows, FrontValues
from .film_jacobian import FilmJacobian
from .film_load import SlabLoad
from .film_parts import FilmEvaluation, FluxWeight, FrontPoint, QuadratureFields, SingularPart
from .integrator import stencil_for
from .singular import RHO_MAX, cutoff_radius, surface_shape
from .singular_moments import front_moments, linear_tail
from .state import CoupledState, Scalars, StateLayout

__all__ = ["Film", "FilmEvaluation", "FluxWeight", "FrontPoint", "QuadratureFields"]

FILM_POINTS = 4  # Gauss points per element of the Petrov-Galerkin film ODE


@dataclass(frozen=True, eq=False)
class _ResidualPart:
    """The residual of one iterate (w, y) with the front values and quadrature fields the
    derivatives are built from (kept by :meth:`Film.evaluate` for the Jacobian)."""

    w: np.ndarray
    y: np.ndarray
    p: np.ndarray
    s: Scalars
    fields: QuadratureFields
    point: FrontPoint
    rows: ClosureRows
    residual: np.ndarray
    load: np.ndarray


class Film(FilmJacobian):
    """Discrete film equations on a bottom line.

    Args:
        line: the bottom P2 line of the slab.
        closure: the scalar equations at the front (see :mod:`femcell.physics.front`).
        subtract_singular: the slab load uses the continuous pressure and the step at the
            front is carried by the subtracted singular solution (True), or the step is loaded
            directly (False).
        rho_max: largest cut-off radius of the singular subtraction.
        quasi_steady: drop d psi / dt (sigma = Q): the quasi-steady problem.
        book_gap_volume: the slab is compressible (nu < 1/2): the injection law holds for
            Q + d psi(0)/dt (needs ``subtract_singular`` off: psi(0) is the FE trace's alone).
    """

    def __init__(
        self,
        line: BottomLine,
        closure: Closure,
        subtract_singular: bool = True,
        rho_max: float = RHO_MAX,
        quasi_steady: bool = False,
        book_gap_volume: bool = False,
    ):
        self.line = line
        self.closure = closure
        self.subtract = subtract_singular and closure.has_jump
        if book_gap_volume and self.subtract:
            raise ValueError("book_gap_volume needs subtract_singular = False")
        self.book_gap_volume = book_gap_volume
        self.rho_max = rho_max
        self.quasi_steady = quasi_steady
        self.N = line.num_nodes
        self.layout = StateLayout(self.N)
        self.size = self.layout.size
        self.flux_weight = FluxWeight(line)
        self._setup_quadrature()
        self._prev = None
        self.dt: float | None = None
        # the residual part of the last evaluation, for the Jacobian at the same iterate
        self._last: _ResidualPart | None = None
        self._coefficients = None  # (fields, (A1, A2)) of the last Jacobian
        self.slab_load = SlabLoad(line, self.nodes, self.layout, self.subtract)

    # -- geometry and quadrature ------------------------------------------------------------
    def enclosed_area(self, R: float) -> float:
        """int_0^R omega dr: the undeformed gap volume inside R (R^2/2, or Rout R planar)."""
        return self.flux_weight.area(R)

    def _setup_quadrature(self):
        line, E = self.line, self.line.num_elements
        xi, wxi = gauss_legendre(FILM_POINTS, 0.0, 1.0)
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
        self.P = np.zeros((E, FILM_POINTS, 3))
        for e in range(E):
            rr, ww, xx = line.element_quadrature(e, EXACT_POINTS)
            self.m[e] = p2_basis(xx) @ (ww * self.flux_weight(rr))
            for q in range(FILM_POINTS):
                rr, ww, xx = line.element_quadrature(e, EXACT_POINTS, a=self.rq[e, q])
                self.P[e, q] = p2_basis(xx) @ (ww * self.flux_weight(rr))
        self.nodes = 2 * np.arange(E)[:, None] + np.arange(3)[None, :]  # (E, 3)
        self.node_rows = 2 * np.arange(E)[:, None] + np.arange(2)[None, :]  # ODE rows (e, k)
        # basis at the quadrature points as a sparse (E*nq) x N matrix
        rows = np.repeat(np.arange(E * FILM_POINTS), 3)
        cols = np.repeat(self.nodes, FILM_POINTS, axis=0).ravel()
        vals = np.tile(self.phi.T, (E, 1)).ravel()
        self.Phi = sp.csr_matrix((vals, (rows, cols)), shape=(E * FILM_POINTS, self.N))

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
        rr, ww, xx = self.line.element_quadrature(e, EXACT_POINTS, a=r)
        return float((p2_basis(xx) @ (ww * self.flux_weight(rr))) @ w[self.nodes[e]] + V[e + 1])

    def singular_psi(self, r: np.ndarray, R: float, rho_c: float, kind: str = "g") -> np.ndarray:
        """int_r^Rout g(s - R) omega(s) ds (or its d/d rho_c) for each r: omega is linear,
        omega(R + x) = omega(R) + omega' x, so two moments of g make it."""
        r = np.asarray(r, dtype=float)
        return linear_tail(r - R, rho_c, self._omega_at(R), self.flux_weight.slope, kind)

    def _omega_at(self, R: float) -> float:
        """omega at one point."""
        return float(self.flux_weight(np.array([R]))[0])

    # -- steps ------------------------------------------------------------------------------
    def begin_step(
        self, prev: CoupledState, dt: float | None = None, older: CoupledState | None = None
    ) -> None:
        """Fix the previous state(s) and the step size for the residual.

        Backward Euler from ``prev`` alone; with ``older`` (the state before ``prev``) the
        variable-step BDF2 stencil of :mod:`femcell.physics.integrator`: every "previous"
        functional (psi at the quadrature points and at R, w at R, the enclosed area at the
        previous front) becomes the stencil's combination over both states, and dt becomes
        dt_eff, so one residual serves both methods.

        A quasi-steady film (the one flag is ``quasi_steady``) has no step: dt and older are
        ignored and the closure is told ``dt = None``.
        """
        dt = None if self.quasi_steady else dt
        if not self.quasi_steady and not (dt is not None and dt > 0 and np.isfinite(dt)):
            raise ValueError(f"dt = {dt!r}: a time-dependent film needs a finite step > 0")
        older = None if self.quasi_steady else older
        states = [prev] if older is None else [prev, older]
        t_older = None if older is None else older.t
        self.stencil = None if dt is None else stencil_for(dt, prev.t, t_older)
        self.dt = None if dt is None else self.stencil.dt_eff
        if older is None:
            self.closure.begin_step(prev, dt)
        else:
            self.closure.begin_step(prev, dt, older)
        V = [self.vertex_psi(s.w) for s in states]
        psi = [self._state_psi_quadrature(s, Vk) for s, Vk in zip(states, V)]
        self._last = None  # the previous step's residual parts are not this step's
        self._prev = dict(states=states, V=V, psi_q=self._combine(psi))
        fronts = [self.total_psi(s.w, s.scalars, s.R, Vk)[0] for s, Vk in zip(states, V)]
        self._prev["psi_at_front"] = float(self._combine(fronts))
        self._prev["area"] = self._combine([self.flux_weight.area(s.R) for s in states])

    def _combine(self, values):
        """The step's combination of previous values (the value itself for backward Euler or
        a quasi-steady film)."""
        return values[0] if self.stencil is None else self.stencil.combine(values)

    def _state_psi_quadrature(self, state: CoupledState, V: np.ndarray) -> np.ndarray:
        """psi of one state (FE trace plus subtracted singular part) at the quadrature points."""
        psi = self.psi_at_quadrature(state.w, V)
        R, dp = state.R, state.dp
        if self.subtract and dp != 0.0:
            rho_c, _ = cutoff_radius(R, self.line.Rout, self.rho_max)
            psi = psi + dp * self.singular_psi(self.rq, R, rho_c).reshape(psi.shape)
        return psi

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
        """(psi_prev(r), w_prev(r)): the previous step's integrated and plain deflection at r
        (the stencil's combinations over the previous states under BDF2)."""
        psi, w = [], []
        for prev, V in zip(self._prev["states"], self._prev["V"]):
            psi.append(float(self.total_psi(prev.w, prev.scalars, r, V)[0]))
            w.append(float(self.deflection(prev.w, prev.scalars, np.array([r]))[0]))
        return self._combine(psi), self._combine(w)

    # -- the residual and its derivatives -----------------------------------------------------
    def evaluate(self, w: np.ndarray, y: np.ndarray, jacobian: bool = True) -> FilmEvaluation:
        """Residual (and, by default, all derivatives) at the iterate (w_h, y)."""
        part = self._residual_part(w, y)
        p, s, fields, point, rows = part.p, part.s, part.fields, part.point, part.rows
        out = FilmEvaluation(residual=part.residual.copy(), load=part.load.copy())
        if jacobian:
            jw = self.jacobian_w(fields, point, rows)
            out.Jw_sparse, out.suffix_rows, out.suffix_start, out.suffix_coef = jw
            out.D = self.jacobian_y(fields, point, rows, s)
            out.dload = self.dload(p, s)
        return out

    def _residual_part(self, w: np.ndarray, y: np.ndarray) -> _ResidualPart:
        """Everything of the residual at (w, y). Newton asks for the residual at an iterate and
        then for the Jacobian at the same one: the second call reuses the first's parts
        (the same arithmetic on the same numbers, so nothing changes but the cost). Reused
        only for bitwise equal w and y within one step (begin_step drops it)."""
        last = self._last
        if last is not None and np.array_equal(last.w, w) and np.array_equal(last.y, y):
            return last
        w, y = np.array(w, dtype=float), np.array(y, dtype=float)  # kept: the caller's may change
        p, s = self.layout.pressure(y), self.layout.scalars(y)
        V = self.vertex_psi(w)
        fields = self.quadrature_fields(w, s, V)
        point = self.front_point(p, w, s, V)
        rows = self.closure.residual(s, point.values)
        self._last = _ResidualPart(
            w=w,
            y=y,
            p=p,
            s=s,
            fields=fields,
            point=point,
            rows=rows,
            residual=self.residual(p, fields, rows),
            load=self.load(p, s),
        )
        return self._last

    def quadrature_fields(self, w: np.ndarray, s: Scalars, V: np.ndarray) -> QuadratureFields:
        """Gap, psi and flux at the film quadrature points, singular part included."""
        E = self.line.num_elements
        wq = (self.Phi @ w).reshape(E, FILM_POINTS)
        psi = self.psi_at_quadrature(w, V)
        singular = None
        if self.subtract:
            rho_c, drho = cutoff_radius(s.R, self.line.Rout, self.rho_max)
            x = self.rq - s.R
            g = surface_shape(x, rho_c)
            S = self.singular_psi(self.rq, s.R, rho_c).reshape(psi.shape)
            wq = wq + s.dp * g
            psi = psi + s.dp * S
            singular = SingularPart(x=x, rho_c=rho_c, drho=drho, g=g, S=S)
        b = 1.0 + wq
        if np.any(b <= 0.0):
            raise FloatingPointError("the gap closed (b <= 0) inside a Newton iterate")
        rate = np.zeros_like(psi) if self.quasi_steady else (psi - self._prev["psi_q"]) / self.dt
        sigma = s.Q + rate
        return QuadratureFields(b=b, sigma=sigma, singular=singular)

    def residual(self, p: np.ndarray, fields: QuadratureFields, rows: ClosureRows) -> np.ndarray:
        """ODE rows on every element (extended into the gas, where nothing loads with it, so
        that no row changes meaning as R crosses a vertex), the outlet p(Rout) = 0 at the last
        node, then the closure rows."""
        f = fields.sigma / (self.omega_q * fields.b**3)
        dpdr = np.einsum("eiq,ei->eq", self.dphi, p[self.nodes])
        ode = np.einsum("eq,kq,eq->ek", self.wq, self.tau, dpdr + f)  # (E, 2)
        F = np.zeros(self.size)
        F[self.node_rows.ravel()] = ode.ravel()
        F[self.N - 1] = p[self.N - 1]
        F[self.layout.scalar_slice] = rows.residual
        return F

    def front_point(self, p: np.ndarray, w: np.ndarray, s: Scalars, V: np.ndarray) -> FrontPoint:
        """The film's values at r = R+ for the closure, with what the chain rule needs."""
        line, R, dp = self.line, s.R, s.dp
        ec = line.locate(R)
        xiR = float(line.reference_coordinate(ec, R))
        phiR = p2_basis(np.array([xiR]))[:, 0]
        dphiR = p2_basis_derivative(np.array([xiR]))[:, 0] / line.sizes[ec]
        nodes = self.nodes[ec]
        wR, dwR_dR = phiR @ w[nodes], dphiR @ w[nodes]
        rr, ww, xx = line.element_quadrature(ec, EXACT_POINTS, a=R)
        part = p2_basis(xx) @ (ww * self.flux_weight(rr))  # int_R^{r_{ec+1}} phi omega
        psiR = part @ w[nodes] + V[ec + 1]
        omR = self._omega_at(R)
        dpsiR_dR, dpsiR_ddp = -wR * omR, 0.0
        if self.subtract:
            S0, dS0 = self._singular_psi_at_front(R)
            psiR += dp * S0
            dpsiR_dR += dp * dS0
            dpsiR_ddp = S0
        sigma = dict(sigma=s.Q, dsigma_dR=0.0, dsigma_ddp=0.0, dswept_area_dR=omR)
        dsigma_dpsi = 0.0 if self.quasi_steady else 1.0 / self.dt
        if not self.quasi_steady:
            sigma = self._swept(R, s.Q, psiR, dpsiR_dR, omR)
            sigma["dsigma_ddp"] = dpsiR_ddp * dsigma_dpsi
            if self.book_gap_volume:
                V_prev = self._combine([Vk[0] for Vk in self._prev["V"]])
                sigma["gap_rate"] = (V[0] - V_prev) / self.dt
        values = FrontValues(
            R=R,
            p=phiR @ p[nodes],
            dp_dR=dphiR @ p[nodes],
            b=1.0 + wR,
            db_dR=dwR_dR,
            omega=omR,
            domega_dR=self.flux_weight.slope,
            **sigma,
        )
        return FrontPoint(
            ec=ec, nodes=nodes, phi=phiR, part=part, dsigma_dpsi=dsigma_dpsi, values=values
        )

    def _singular_psi_at_front(self, R: float) -> tuple[float, float]:
        """(S0, dS0/dR): int_R^Rout g(s - R) omega ds of the subtracted part and its total
        derivative in R (the slope of omega and the R dependence of rho_c)."""
        rho_c, drho = cutoff_radius(R, self.line.Rout, self.rho_max)
        omega, slope = self._omega_at(R), self.flux_weight.slope
        I0, I1 = front_moments(rho_c)  # int_0^rho_c x^n g(x) dx
        S0 = omega * I0 + slope * I1
        dS0 = slope * I0  # the weight's slope under the moving integral
        if drho:
            J0, J1 = front_moments(rho_c, "drho")
            dS0 += drho * (omega * J0 + slope * J1)
        return S0, dS0

    def _swept(self, R: float, Q: float, psiR: float, dpsiR_dR: float, omR: float) -> dict:
        """sigma(R) = Q + d psi(R)/dt over the step, and the gap volume (and area) the front
        swept this step under the previous gap. Under BDF2 (dt = dt_eff) each "previous"
        value is the stencil's combination c_n (...)_n + c_{n-1} (...)_{n-1}, so the swept gap
        is c_n int_{R_n}^R b_n omega + c_{n-1} int_{R_{n-1}}^R b_{n-1} omega: the kinematic
        condition is then the BDF2 derivative of the gas volume balance that backward Euler
        integrates exactly (the films with the same stencil)."""
        dt = self.dt
        psi_prev_R, w_prev_R = self.prev_psi_at(R)
        area = self.flux_weight.area(R) - self._prev["area"]
        return dict(
            sigma=Q + (psiR - psi_prev_R) / dt,
            dsigma_dR=(dpsiR_dR + w_prev_R * omR) / dt,
            swept_gap=area - (psi_prev_R - self._prev["psi_at_front"]),
            dswept_gap_dR=(1.0 + w_prev_R) * omR,
            swept_area=area,
            dswept_area_dR=omR,
        )

    # -- the slab load (femcell.physics.film_load) -----------------------------------------
    def gas_load_pressure(self, s: Scalars) -> float:
        """The pressure loaded on [0, R]: p_b - dp with the singular subtraction, else p_b."""
        return self.slab_load.gas_load_pressure(s)

    def load(self, p: np.ndarray, s: Scalars) -> np.ndarray:
        """Nodal loads of the continuous pressure, int phi_i p_load weight, cut at R."""
        return self.slab_load.load(p, s)

    def dload(self, p: np.ndarray, s: Scalars) -> sp.csr_matrix:
        """d(load)/d(y): the cut mass for p, the gas vector for p_b (and -dp), and d/dR."""
        return self.slab_load.dload(p, s)

    def dload_blocks(self, p: np.ndarray, s: Scalars) -> tuple[int, np.ndarray, np.ndarray]:
        """The entries of :meth:`dload` (:meth:`SlabLoad.dload_blocks`)."""
        return self.slab_load.dload_blocks(p, s)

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
