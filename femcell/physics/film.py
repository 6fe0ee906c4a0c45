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
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from ..fem.line import EXACT_POINTS, BottomLine, gauss_legendre, p2_basis, p2_basis_derivative
from .closure import Closure, ClosureRows, FrontValues
from .integrator import stencil_for
from .singular import (
    RHO_MAX,
    cutoff_radius,
    singular_integral,
    surface_shape,
    surface_shape_derivative,
    surface_shape_drho_c,
    tail_integrals,
)
from .state import CoupledState, Scalars, StateLayout, scalar_index

__all__ = ["Film", "FilmEvaluation", "FluxWeight", "FrontPoint", "QuadratureFields"]

FILM_POINTS = 4  # Gauss points per element of the Petrov-Galerkin film ODE


@dataclass(frozen=True)
class FluxWeight:
    """omega(r) = scale * weight(r), the weight of the film flux sigma, with the line's
    geometric weight r (axisymmetric) or 1 (planar).

    scale is 1 axisymmetric and Rout planar: the planar sigma and Q are Rout times the flux
    per unit width, which makes the planar cell's Q comparable with the axisymmetric Q near
    the rim (omega = r ~ Rout there).
    """

    line: BottomLine

    @property
    def scale(self) -> float:
        return self.line.Rout if self.line.planar else 1.0

    def __call__(self, r) -> np.ndarray:
        return self.scale * self.line.weight(r)

    @property
    def slope(self) -> float:
        """d omega / dr."""
        return 0.0 if self.line.planar else 1.0

    def area(self, R: float) -> float:
        """int_0^R omega dr: the undeformed gap volume inside R (R^2/2, or Rout R planar)."""
        return self.line.Rout * R if self.line.planar else 0.5 * R * R


@dataclass(frozen=True)
class SingularPart:
    """The subtracted singular deflection dp g(r - R) at the film quadrature points."""

    x: np.ndarray  # r_q - R
    rho_c: float
    drho: float  # d rho_c / d R
    g: np.ndarray  # g(r_q - R)
    S: np.ndarray  # int_{r_q}^Rout g(s - R) omega ds


@dataclass(frozen=True)
class QuadratureFields:
    """Gap b and flux sigma at the film quadrature points (E, nq) of one iterate."""

    b: np.ndarray
    sigma: np.ndarray
    singular: SingularPart | None


@dataclass(frozen=True)
class FrontPoint:
    """The front values with what the chain rule needs: the cut element ec, its nodes, the P2
    basis at R, int_R^{r_ec+1} phi omega, and d sigma(R) / d psi(R) (1/dt, or 0)."""

    ec: int
    nodes: np.ndarray
    phi: np.ndarray
    part: np.ndarray
    dsigma_dpsi: float
    values: FrontValues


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


class _MassPattern:
    """d(load)/d(y) = [M_p | scalar columns] as a CSR matrix, built without scipy's COO
    conversion and stacking (they cost more than everything else in the derivative).

    The result is the canonical CSR that ``hstack([coo(masses), csr(scal)]).tocsr()`` gives:
    the element blocks' entries summed where elements share a vertex (first element's entry
    plus the next one's) in column order, then each row's nonzero scalar columns; the same
    numbers in the same places, so every product with it is unchanged.
    """

    def __init__(self, elems: np.ndarray, N: int):
        rows = np.repeat(elems, 3, axis=1).ravel()
        cols = np.tile(elems, (1, 3)).ravel()
        order = np.lexsort((cols, rows))  # stable: of two equal entries the first comes first
        r, c = rows[order], cols[order]
        first = np.ones(r.size, dtype=bool)
        first[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
        slot = np.cumsum(first) - 1
        self.N = N
        self.source = order[first]  # entry of the element blocks each stored value starts from
        self.shared_slot, self.shared_source = slot[~first], order[~first]
        self.rows, self.cols = r[first], c[first]
        self.row_counts = np.bincount(self.rows, minlength=N)
        starts = np.zeros(N + 1, dtype=np.int64)
        starts[1:] = np.cumsum(self.row_counts)
        self.offset_in_row = np.arange(self.rows.size) - starts[self.rows]

    def matrix(self, block_values: np.ndarray, scal: np.ndarray) -> sp.csr_matrix:
        data_p = block_values[self.source]
        data_p[self.shared_slot] += block_values[self.shared_source]
        srows, scols = np.nonzero(scal)  # row-major: sorted by row, then column
        s_counts = np.bincount(srows, minlength=self.N)
        indptr = np.zeros(self.N + 1, dtype=np.int32)
        indptr[1:] = np.cumsum(self.row_counts + s_counts)
        s_starts = np.zeros(self.N + 1, dtype=np.int64)
        s_starts[1:] = np.cumsum(s_counts)
        s_offset = np.arange(srows.size) - s_starts[srows]
        pos_p = indptr[self.rows] + self.offset_in_row
        pos_s = indptr[srows] + self.row_counts[srows] + s_offset
        nnz = int(indptr[-1])
        data, indices = np.empty(nnz), np.empty(nnz, dtype=np.int32)
        data[pos_p], indices[pos_p] = data_p, self.cols
        data[pos_s], indices[pos_s] = scal[srows, scols], self.N + scols
        return sp.csr_matrix((data, indices, indptr), shape=(self.N, self.N + scal.shape[1]))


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
        self._cut_memo = None  # ((ec, R), parts) of the last cut element
        self._coefficients = None  # (fields, (A1, A2)) of the last Jacobian
        self._patterns: dict[int, _MassPattern] = {}  # sparsity of d(load)/dp per cut element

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
        """int_r^Rout g(s - R) omega(s) ds (or its d/d rho_c) for each r."""
        r = np.asarray(r, dtype=float)
        vals = tail_integrals(np.ravel(r) - R, rho_c, lambda x: self.flux_weight(R + x), kind)
        return vals.reshape(r.shape)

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
        omR = float(self.flux_weight(np.array([R]))[0])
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
        slope = self.flux_weight.slope
        S0 = singular_integral(R, R + rho_c, R, rho_c, self.flux_weight)
        dS0 = singular_integral(R, R + rho_c, R, rho_c, lambda r: np.full_like(r, slope))
        if drho:
            dS0 += drho * singular_integral(R, R + rho_c, R, rho_c, self.flux_weight, "drho")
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

    def _ode_coefficients(self, fields: QuadratureFields) -> tuple[np.ndarray, np.ndarray]:
        """(A1, A2), (E, 2, nq): d(ODE row)/d(sigma) and -d(ODE row)/d(b) per quadrature
        point (both Jacobian blocks ask for them: kept for the last fields; read only)."""
        if self._coefficients is not None and self._coefficients[0] is fields:
            return self._coefficients[1]
        coefficients = self._ode_coefficients_of(fields)
        self._coefficients = (fields, coefficients)
        return coefficients

    def _ode_coefficients_of(self, fields: QuadratureFields) -> tuple[np.ndarray, np.ndarray]:
        wt = self.wq[:, None, :] * self.tau[None]
        A1 = wt / (self.omega_q * fields.b**3)[:, None, :]
        A2 = (
            3
            * self.wq[:, None, :]
            * self.tau[None]
            * (fields.sigma / (self.omega_q * fields.b**4))[:, None]
        )
        return A1, A2

    def jacobian_w(self, fields: QuadratureFields, point: FrontPoint, rows: ClosureRows):
        """d(residual)/d(w_h) as (Jw_sparse, suffix_rows, suffix_start, suffix_coef), see
        :class:`FilmEvaluation`."""
        N, E = self.N, self.line.num_elements
        A1, A2 = self._ode_coefficients(fields)
        rate_scale = 0.0 if self.quasi_steady else 1.0 / self.dt  # d(d psi/dt)/d psi
        elements = np.arange(E)
        vals = []  # per row, three values on the nodes of one element
        for k in range(2):
            # local: A1 P / dt (psi) - A2 phi (b)
            loc = -np.einsum("eq,iq->ei", A2[:, k], self.phi)
            if not self.quasi_steady:
                loc += np.einsum("eq,eqi->ei", A1[:, k], self.P) / self.dt
            vals.append(loc)
        vals = [np.stack(vals, axis=1).reshape(-1, 3)]  # row 2e + k: element e, test k
        suffix_rows = [self.node_rows[:, 0], self.node_rows[:, 1]]
        suffix_start = [elements + 1, elements + 1]
        suffix_coef = [A1[:, k].sum(axis=1) * rate_scale for k in range(2)]
        # closure rows: through b(R) (local) and sigma(R) (local part + suffix)
        scale = point.dsigma_dpsi
        for row, (db, dsig) in enumerate(zip(rows.d_bR, rows.d_sigmaR)):
            vals.append((db * point.phi + dsig * scale * point.part)[None])
            if dsig != 0.0 and scale:
                suffix_rows.append(np.array([N + row]))
                suffix_start.append(np.array([point.ec + 1]))
                suffix_coef.append(np.array([dsig * scale]))
        if self.book_gap_volume and scale:  # the law row through gap_rate = d psi(0)/dt
            (law_rows,) = np.nonzero(rows.d_gap_rate)
            if np.any(rows.d_sigmaR[law_rows] != 0.0):  # one suffix term per row (jw_apply)
                raise ValueError("a closure row depends on both sigma(R) and the gap rate")
            suffix_rows.append(N + law_rows)
            suffix_start.append(np.zeros(law_rows.size, dtype=int))
            suffix_coef.append(rows.d_gap_rate[law_rows] * scale)
        return (
            self._jw_matrix(np.concatenate(vals), point.nodes),
            np.concatenate(suffix_rows),
            np.concatenate(suffix_start),
            np.concatenate(suffix_coef),
        )

    def _jw_matrix(self, vals: np.ndarray, front_nodes: np.ndarray) -> sp.csr_matrix:
        """The sparse part of J_w from three values per row: rows 0..2E-1 on their element's
        nodes, no entry in the outlet row N-1, the closure rows on the cut element's nodes.
        No two values share a place, so this is the canonical CSR that the COO triplets give,
        built directly (scipy's conversion cost more than the values)."""
        N, n_closure = self.N, vals.shape[0] - (self.N - 1)
        counts = np.zeros(self.size, dtype=np.int32)
        counts[: N - 1] = 3
        counts[N : N + n_closure] = 3
        indptr = np.zeros(self.size + 1, dtype=np.int32)
        indptr[1:] = np.cumsum(counts)
        indices = np.concatenate([self._ode_columns, np.tile(front_nodes, n_closure)])
        return sp.csr_matrix((vals.ravel(), indices.astype(np.int32), indptr), shape=(self.size, N))

    @cached_property
    def _ode_columns(self) -> np.ndarray:
        """Column indices of the ODE rows 2e, 2e+1: the nodes of element e, twice."""
        return np.repeat(self.nodes, 2, axis=0).ravel()

    def jacobian_y(
        self, fields: QuadratureFields, point: FrontPoint, rows: ClosureRows, s: Scalars
    ) -> np.ndarray:
        """D = d(residual)/d(y), dense (size x size)."""
        N, layout = self.N, self.layout
        A1, A2 = self._ode_coefficients(fields)
        D = np.zeros((self.size, self.size))
        iR, iQ, iDP = (layout.index(name) for name in ("R", "Q", "dp"))
        for k in range(2):
            r_k = self.node_rows[:, k]
            D[np.repeat(r_k, 3), self.nodes.ravel()] += self.K[:, k].ravel()
            D[r_k, iQ] = A1[:, k].sum(axis=1)  # d f / d Q = 1 / (omega b^3)
        D[N - 1, N - 1] = 1.0
        if fields.singular is not None:
            db_ddp, dpsi_ddp, db_dR, dpsi_dR = self._singular_derivatives(fields.singular, s)
            rate_scale = 0.0 if self.quasi_steady else 1.0 / self.dt
            for k in range(2):
                r_k = self.node_rows[:, k]
                c1, c2 = A1[:, k], A2[:, k]
                D[r_k, iDP] += np.sum(c1 * dpsi_ddp * rate_scale - c2 * db_ddp, axis=1)
                D[r_k, iR] += np.sum(c1 * dpsi_dR * rate_scale - c2 * db_dR, axis=1)
        # closure rows: explicit scalar derivatives plus the chain rule through the front
        # values p(R+) (nodes of the cut element, R), b(R) (R) and sigma(R) (Q, R, dp)
        fv = point.values
        D[N:, point.nodes] += np.outer(rows.d_pR, point.phi)
        D[N:, layout.scalar_slice] += rows.d_scalars
        D[N:, iR] += rows.d_pR * fv.dp_dR + rows.d_bR * fv.db_dR + rows.d_sigmaR * fv.dsigma_dR
        D[N:, iQ] += rows.d_sigmaR
        D[N:, iDP] += rows.d_sigmaR * fv.dsigma_ddp
        return D

    def _singular_derivatives(self, sing: SingularPart, s: Scalars):
        """d b / d dp, d psi / d dp, d b / d R, d psi / d R at the quadrature points, through
        the subtracted singular part dp g(r - R; rho_c(R))."""
        x, rho_c, drho, dp = sing.x, sing.rho_c, sing.drho, s.dp
        db_dR = -dp * surface_shape_derivative(x, rho_c)
        if drho:
            db_dR = db_dR + dp * drho * surface_shape_drho_c(x, rho_c)
        dpsi_dR = dp * self._dS_dR(s.R, rho_c, drho)
        return sing.g, sing.S, db_dR, dpsi_dR

    def _dS_dR(self, R, rho_c, drho):
        """d/dR of S(r_q; R) = int_{r_q}^inf g(s - R; rho_c(R)) omega(s) ds at fixed r_q:
        the moving lower limit (in x = s - R), omega' inside, and the rho_c(R) dependence."""
        x = self.rq - R
        out = surface_shape(x, rho_c) * self.omega_q
        if self.flux_weight.slope:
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
            rr, ww, xx = line.element_quadrature(e, EXACT_POINTS)
            ph = p2_basis(xx)
            vec[e] = ph @ (ww * line.weight(rr))
            mass[e] = (ph * (ww * line.weight(rr))) @ ph.T
        return vec, mass

    def _cut_parts(self, ec, R):
        """Gas-side load vector and liquid-side mass (3 and 3x3) of the element cut at R
        (the load, its derivative and the gas vector all ask for them at the same R: the last
        front's are kept; the arrays are read, never written)."""
        key = (ec, R)
        if self._cut_memo is not None and self._cut_memo[0] == key:
            return self._cut_memo[1]
        parts = self._cut_parts_at(ec, R)
        self._cut_memo = (key, parts)
        return parts

    def _cut_parts_at(self, ec, R):
        line = self.line
        lo, hi = line.vertices[ec], line.vertices[ec + 1]
        gas, liq = np.zeros(3), np.zeros((3, 3))
        if R > lo:
            rr, ww, xx = line.element_quadrature(ec, EXACT_POINTS, b=R)
            gas = p2_basis(xx) @ (ww * line.weight(rr))
        if R < hi:
            rr, ww, xx = line.element_quadrature(ec, EXACT_POINTS, a=R)
            ph = p2_basis(xx)
            liq = (ph * (ww * line.weight(rr))) @ ph.T
        return gas, liq

    def _gas_vector(self, ec, R) -> np.ndarray:
        """int_0^R phi_i weight for every node."""
        vec, _ = self._element_data
        out = np.bincount(self.nodes[:ec].ravel(), vec[:ec].ravel(), minlength=self.N).astype(float)
        out[self.nodes[ec]] += self._cut_parts(ec, R)[0]
        return out

    def load(self, p: np.ndarray, s: Scalars) -> np.ndarray:
        """Nodal loads of the continuous pressure, int phi_i p_load weight, cut at R."""
        R = s.R
        ec = self.line.locate(R)
        _, mass = self._element_data
        liquid = self.nodes[ec + 1 :]
        local = np.einsum("eij,ej->ei", mass[ec + 1 :], p[liquid])
        out = np.bincount(liquid.ravel(), local.ravel(), minlength=self.N).astype(float)
        out[self.nodes[ec]] += self._cut_parts(ec, R)[1] @ p[self.nodes[ec]]
        return out + self.gas_load_pressure(s) * self._gas_vector(ec, R)

    def dload(self, p: np.ndarray, s: Scalars) -> sp.csr_matrix:
        """d(load)/d(y): the cut mass for p, the gas vector for p_b (and -dp), and d/dR."""
        ec, masses, scal = self.dload_blocks(p, s)
        return self._mass_pattern(ec).matrix(masses.ravel(), scal)

    def dload_blocks(self, p: np.ndarray, s: Scalars) -> tuple[int, np.ndarray, np.ndarray]:
        """The entries of :meth:`dload`: the cut element ec, the element mass blocks of the
        liquid side (cut element first, (E - ec, 3, 3), on ``nodes[ec:]``) and the dense
        scalar columns (N, num_scalars)."""
        R = s.R
        ec = self.line.locate(R)
        line, N = self.line, self.N
        _, mass = self._element_data
        masses = np.concatenate([self._cut_parts(ec, R)[1][None], mass[ec + 1 :]])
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
        return ec, masses, scal

    def _mass_pattern(self, ec: int) -> _MassPattern:
        """The sparsity of the cut mass with elements ec, ec+1, ... (built once per ec)."""
        if ec not in self._patterns:
            self._patterns[ec] = _MassPattern(self.nodes[ec:], self.N)
        return self._patterns[ec]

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
