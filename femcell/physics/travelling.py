"""The travelling-wave front: the slab near a steadily moving bubble front (paper §5).

In the co-moving frame x = r - R the slab is a planar strip -L_minus < x < L_plus, 0 < z < 1,
clamped at z = 1, under the fluid pressure on z = 0 (sigma_zz = -p, sigma_xz = 0):

* gas, x < 0: p = p_b = 0 (p_b only shifts p);
* liquid, x > 0: the lubrication equation integrated once, -Rdot w = (1 + w)^3 p' + q;
* front, x = 0+: (1 - f1) Rdot = -b^2 p' and p - p_b = -(2 Gamma / b)(1 + f2), f1, f2 of
  Ca = C Rdot (:func:`femcell.physics.front.film_factor`, ``pressure_factor``). With the
  lubrication equation at x = 0+ the kinematic condition is q = (1 - m) Rdot, m = f1 b(0).

Far field (the long-wave solution): u -> 0 as x -> -inf and u_x -> q (1 - z^2)/2, u_z -> 0 as
x -> +inf. The uniform shear flow u = (q (1 - z^2)/2, 0), p_s = p = -q x + c is an *exact*
solution of the clamped slab under a linear pressure, so imposing these values on the ends of
the strip (not a clamp) is exact up to the decaying transients that the truncation cuts off.

The slab is linear, so its bottom deflection is an affine map of the liquid pressures and q:

    w = C M E p  -  p(0+) (w_s + g)  +  q w_q,

with C the compliance (once per strip: from one MUMPS factorisation with a Schur complement,
:mod:`femcell.fem.schur`; N back-substitutions on more than one rank), M the P2 load
mass matrix, E the extension of the liquid pressures by p(0+) over the gas side (the continuous
part of the load), w_s + g the response to the unit pressure step with the local singular
solution subtracted (paper appendix; g its surface trace) and w_q the response to the unit
far-field end motion. The nonlinear problem is then dense and small (the bottom nodes with
x >= 0, plus q) and is solved with a PETSc SNES whose options pass through the prefix: Newton
with FGMRES on the exact Jacobian action, preconditioned by the kept LU factors of an earlier
dense Jacobian (:mod:`femcell.physics.frozen_lu`).

The lubrication equation p' = -(q + Rdot w) / b^3 =: -phi is collocated on the P2 nodes:
on each element p2 - p0 = -h (phi0 + 4 phi1 + phi2) / 6 (Simpson) and
p1 - p0 = -h (5 phi0 + 8 phi1 - phi2) / 24 (the quadratic interpolant to the midpoint).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from ..fem.mesh import AXIS, RIM, TOP
from ..fem.schur import schur_available, schur_compliance
from ..fem.slab import Slab
from ..fem.strip import StripParams, create_strip
from .front import film_factor, pressure_factor
from .frozen_lu import FrozenLU
from .singular import SingularForcing, cutoff_radius, surface_shape

__all__ = ["StripOperator", "TravellingWave", "WaveSolution", "WaveSolveError"]


class WaveSolveError(RuntimeError):
    """SNES did not converge for this Rdot (the reason and the last b_min are in the text)."""


@dataclass
class WaveSolution:
    """One travelling-wave solution (p_b = 0).

    Attributes:
        Rdot, Gamma, C: the imposed front speed and the surface-tension parameters.
        q: far-field flux (the integration constant of the lubrication equation).
        dp: additional pressure drop p_b - lim (p + q x).
        m: total film thickness f1 b(0) left behind the front.
        b_min, x_bmin: the smallest gap and where it is.
        x, b, p: profiles at the bottom P2 nodes (x = r - R; p = 0 in the gas).
        iterations: SNES iterations.
        residual: final residual norm.
    """

    Rdot: float
    Gamma: float
    C: float
    q: float
    dp: float
    m: float
    b_min: float
    x_bmin: float
    x: np.ndarray = field(repr=False)
    b: np.ndarray = field(repr=False)
    p: np.ndarray = field(repr=False)
    iterations: int = 0
    residual: float = 0.0

    def summary(self) -> dict:
        """The scalars, as plain floats (JSON-ready)."""
        keys = ("Rdot", "Gamma", "C", "q", "dp", "m", "b_min", "x_bmin", "iterations")
        out = {k: float(getattr(self, k)) for k in keys}
        out["iterations"] = int(self.iterations)
        return out

    @property
    def far_gradient(self) -> float:
        """-p'(L_plus) from the P2 interpolant of the last element (should equal q)."""
        x, p = self.x[-3:], self.p[-3:]
        h = x[2] - x[0]
        return -float((p[0] - 4 * p[1] + 3 * p[2]) / h)

    def bubble_pressure_slope(self) -> float:
        """-b(0)^2 p'(0+) from the P2 interpolant of the first liquid element: (1 - f1) Rdot."""
        k = int(np.argmin(np.abs(self.x)))
        x, p = self.x[k : k + 3], self.p[k : k + 3]
        dp0 = (-3 * p[0] + 4 * p[1] - p[2]) / (x[2] - x[0])
        return -float(self.b[k] ** 2 * dp0)


class StripOperator:
    """The factored strip slab and the affine map (p on x >= 0, q) -> w on the bottom nodes.

    Args:
        params: the strip geometry and mesh sizes.
        rho_max: cut-off radius of the subtracted singular solution.
        comm: communicator of the slab (the small dense problem is replicated on every rank).
    """

    def __init__(self, params: StripParams, rho_max: float = 0.5, comm: MPI.Comm = MPI.COMM_WORLD):
        self.params = params
        strip = create_strip(params, comm)
        self.slab = Slab(
            strip.mesh, strip.facet_tags, planar=True, clamped=(TOP, RIM, AXIS), roller=()
        )
        line = self.slab.line
        self.x = line.r - params.L_minus
        self.k = int(np.argmin(np.abs(self.x)))  # the front node (a mesh vertex)
        if abs(self.x[self.k]) > 1e-12 or self.k % 2:
            raise RuntimeError("the strip mesh has no bottom vertex at the front")
        self.x[self.k] = 0.0
        self.num_nodes = line.num_nodes
        self._assemble_maps(rho_max, line)

    def _assemble_maps(self, rho_max: float, line) -> None:
        slab, k, L = self.slab, self.k, self.params.length
        # one factorisation with a Schur complement (one rank), else the column sweep
        C = schur_compliance(slab) if schur_available(slab.comm.size) else slab.compliance()
        # E: liquid pressures -> continuous nodal load (p(0+) over the gas side)
        n_plus = self.num_nodes - k
        E = sp.lil_matrix((self.num_nodes, n_plus))
        E[:k, 0] = 1.0
        E[k:, :] = sp.identity(n_plus)
        load = (line.mass_matrix @ E.tocsr()).tocsr()  # sparse: G = C load costs N nnz
        G = np.ascontiguousarray((load.T @ C.T).T)
        forcing = SingularForcing(slab.W, slab.facet_tags, slab.bcs, True, L, rho_max)
        b_step, _ = forcing.vectors(self.params.L_minus)
        rho_c, _ = cutoff_radius(self.params.L_minus, L, rho_max)
        self.w_step = slab.trace(slab.solve(b_step)) + surface_shape(self.x, rho_c)
        G[:, 0] -= self.w_step  # the jump p_b - p(0+) = -p(0+) loads the gas side
        self.G = G

        def far_field(X):  # u_x = (1 - z^2)/2 at the front end, 0 at the rear end and top
            return np.vstack([0.5 * (1 - X[1] ** 2) * X[0] / L, np.zeros(X.shape[1])])

        self.w_q = slab.trace(slab.solve(slab.dirichlet_rhs(far_field)))
        self._G_liquid = np.ascontiguousarray(G[k:])

    def deflection(self, p_plus: np.ndarray, q: float) -> np.ndarray:
        """w at every bottom node for liquid pressures p_plus (x >= 0) and far-field flux q."""
        return self.G @ p_plus + q * self.w_q

    def liquid_deflection(self, p_plus: np.ndarray, q: float) -> np.ndarray:
        """:meth:`deflection` at the liquid nodes x >= 0 only."""
        return self._G_liquid @ p_plus + q * self.w_q[self.k :]


class TravellingWave:
    """Travelling-wave solutions on one strip, for any Rdot, Gamma, C (a Newton solve each).

    Args:
        operator: the strip operator (factored once, reused for every solve).
        rtol, atol, max_it: SNES tolerances.
        accept: largest residual norm (times 1 + |Rdot|) of an accepted solution.
        options_prefix: PETSc options prefix (``-femcell_wave_snes_monitor`` etc. work).
    """

    def __init__(
        self,
        operator: StripOperator,
        rtol: float = 1e-12,
        atol: float = 1e-11,
        max_it: int = 30,
        options_prefix: str = "femcell_wave_",
        accept: float = 1e-9,
    ):
        self.op, self.accept = operator, accept
        self.n = operator.num_nodes - operator.k + 1
        self._x_liquid = operator.x[operator.k :]
        self._last_deflection = None
        self._make_snes(rtol, atol, max_it, options_prefix)
        self.Rdot = self.Gamma = self.C = 0.0

    # -- the dense nonlinear system -----------------------------------------------------------
    def _front_factors(self):
        Ca = self.C * self.Rdot
        return film_factor(Ca)[0], pressure_factor(Ca)[0]

    def _phi(self, w_l: np.ndarray, q: float):
        """phi = (q + Rdot w) / b^3 and its partial derivatives with respect to w and q."""
        b = 1.0 + w_l
        phi = (q + self.Rdot * w_l) / b**3
        return phi, self.Rdot / b**3 - 3 * phi / b, 1.0 / b**3

    def _deflection_at(self, X: np.ndarray) -> np.ndarray:
        """w at every bottom node for the unknowns X, kept for the last X: the SNES asks for
        it at one iterate three times (residual, Jacobian, step check)."""
        last = self._last_deflection
        if last is None or not np.array_equal(last[0], X):
            last = self._last_deflection = (
                np.array(X, copy=True),
                self.op.deflection(X[:-1], X[-1]),
            )
        return last[1]

    def residual(self, X: np.ndarray) -> np.ndarray:
        p, q = X[:-1], X[-1]
        w_l = self._deflection_at(X)[self.op.k :]
        f1, f2 = self._front_factors()
        phi, _, _ = self._phi(w_l, q)
        F = np.empty(self.n)
        F[0] = p[0] + 2 * self.Gamma * (1 + f2) / (1 + w_l[0])
        F[1:-1] = self._collocation(p, phi)
        F[-1] = q - self.Rdot * (1 - f1 * (1 + w_l[0]))
        return F

    def _collocation(self, p: np.ndarray, phi: np.ndarray) -> np.ndarray:
        h = self._x_liquid[2::2] - self._x_liquid[:-2:2]
        p0, p1, p2 = p[:-2:2], p[1::2], p[2::2]
        f0, f1, f2 = phi[:-2:2], phi[1::2], phi[2::2]
        out = np.empty(p.size - 1)
        out[0::2] = p2 - p0 + h * (f0 + 4 * f1 + f2) / 6
        out[1::2] = p1 - p0 + h * (5 * f0 + 8 * f1 - f2) / 24
        return out

    def jacobian(self, X: np.ndarray) -> np.ndarray:
        p, q = X[:-1], X[-1]
        k, n = self.op.k, self.n
        Gl, wq = self.op.G[k:], self.op.w_q[k:]
        w_l = self.op.liquid_deflection(p, q)
        f1, f2 = self._front_factors()
        _, dphi_dw, dphi_dq = self._phi(w_l, q)
        dphi = np.hstack([dphi_dw[:, None] * Gl, (dphi_dq + dphi_dw * wq)[:, None]])
        J = np.zeros((n, n))
        b0 = 1 + w_l[0]
        J[0, :-1] = -2 * self.Gamma * (1 + f2) / b0**2 * Gl[0]
        J[0, -1] = -2 * self.Gamma * (1 + f2) / b0**2 * wq[0]
        J[0, 0] += 1.0
        h = self._x_liquid[2::2] - self._x_liquid[:-2:2]
        e = np.arange(h.size)
        rows_s, rows_m = 1 + 2 * e, 2 + 2 * e
        i0, i1, i2 = 2 * e, 2 * e + 1, 2 * e + 2
        J[rows_s] = (h[:, None] / 6) * (dphi[i0] + 4 * dphi[i1] + dphi[i2])
        J[rows_m] = (h[:, None] / 24) * (5 * dphi[i0] + 8 * dphi[i1] - dphi[i2])
        J[rows_s, i2] += 1.0
        J[rows_s, i0] -= 1.0
        J[rows_m, i1] += 1.0
        J[rows_m, i0] -= 1.0
        J[-1, :-1] = self.Rdot * f1 * Gl[0]
        J[-1, -1] = 1.0 + self.Rdot * f1 * wq[0]
        return J

    def linearise(self, X: np.ndarray) -> None:
        """Keep what :meth:`jacobian_action` needs at X (the SNES Jacobian callback)."""
        self._X_lin = np.array(X, copy=True)
        q, w_l = X[-1], self._deflection_at(X)[self.op.k :]
        f1, f2 = self._front_factors()
        _, dphi_dw, dphi_dq = self._phi(w_l, q)
        front = -2 * self.Gamma * (1 + f2) / (1 + w_l[0]) ** 2
        self._lin = (dphi_dw, dphi_dq, front, self.Rdot * f1)

    def jacobian_action(self, v: np.ndarray) -> np.ndarray:
        """J v at the point of the last :meth:`linearise` (= ``jacobian(X) @ v``, in n^2)."""
        dphi_dw, dphi_dq, front, kinematic = self._lin
        v_p, v_q = v[:-1], v[-1]
        dw = self.op.liquid_deflection(v_p, v_q)
        out = np.empty(self.n)
        out[0] = v_p[0] + front * dw[0]
        out[1:-1] = self._collocation(v_p, dphi_dw * dw + dphi_dq * v_q)
        out[-1] = v_q + kinematic * dw[0]
        return out

    # -- SNES ---------------------------------------------------------------------------------
    def _make_snes(self, rtol, atol, max_it, prefix) -> None:
        comm = MPI.COMM_SELF  # the dense problem is small and replicated
        self._X = PETSc.Vec().createSeq(self.n, comm=comm)
        self._F = self._X.duplicate()
        self.linear = FrozenLU(
            self.n, self.jacobian_action, lambda: self.jacobian(self._X_lin), comm=comm
        )
        snes = PETSc.SNES().create(comm)
        snes.setOptionsPrefix(prefix)
        snes.setFunction(self._snes_residual, self._F)
        snes.setJacobian(self._snes_jacobian, self.linear.operator)
        snes.setTolerances(rtol=rtol, atol=atol, max_it=max_it)
        opts = PETSc.Options()
        if not opts.hasName(prefix + "snes_linesearch_type"):
            opts[prefix + "snes_linesearch_type"] = "basic"
        self.linear.configure(snes.getKSP(), prefix)
        snes.setLineSearchPreCheck(self._precheck)
        snes.setFromOptions()
        self.snes = snes

    def _snes_residual(self, snes, X, F):
        F.getArray()[:] = self.residual(X.getArray(readonly=True))

    def _snes_jacobian(self, snes, X, J, P):
        self.linearise(X.getArray(readonly=True))
        self.linear.linearise()
        if snes.getIterationNumber() == 0:
            self._factored_at_start = self.linear.fresh

    def _precheck(self, X, Y):
        """Shorten a Newton step (X - Y) so that no gap drops below 30 % of its current value."""
        x, y = X.getArray(readonly=True), Y.getArray(readonly=True)
        b = 1.0 + self._deflection_at(x)
        dw = self.op.deflection(y[:-1], y[-1])
        closing = dw > 0.7 * b
        if not closing.any():
            return Y, False
        Y.scale(float(np.min(0.7 * b[closing] / dw[closing])))
        return Y, True

    def solve(
        self, Rdot: float, Gamma: float = 0.0, C: float = 0.0, guess: np.ndarray | None = None
    ) -> tuple[WaveSolution, np.ndarray]:
        """Solve for the imposed Rdot; returns the solution and its unknown vector (a guess).

        Raises:
            WaveSolveError: SNES diverged (past the critical retreat speed, for example).
        """
        self.Rdot, self.Gamma, self.C = float(Rdot), float(Gamma), float(C)
        X = self._X.getArray()
        if guess is None:
            X[:] = 0.0
            X[:-1] = -2 * self.Gamma * (1 + self._front_factors()[1])
            X[-1] = self.Rdot
        else:
            X[:] = guess
        start, self._factored_at_start = X.copy(), False
        self.snes.solve(None, self._X)
        reason = self.snes.getConvergedReason()
        if reason <= 0 and not self._factored_at_start:
            # the frozen factors came from another iterate: retry with fresh ones, so that
            # only the Newton method itself (not a stale preconditioner) decides a failure
            self.linear.refresh()
            self._X.getArray()[:] = start
            self.snes.solve(None, self._X)
            reason = self.snes.getConvergedReason()
        X = self._X.getArray(readonly=True).copy()
        b = 1 + self.op.deflection(X[:-1], X[-1])
        # a relative test passes spuriously when the first residual is huge (a guess with a
        # nearly closed gap), so the answer must also satisfy the equations absolutely
        ok = reason > 0 and np.all(np.isfinite(X)) and b.min() > 0
        if not ok or np.linalg.norm(self.residual(X)) > self.accept * (1 + abs(self.Rdot)):
            raise WaveSolveError(
                f"travelling wave at Rdot = {Rdot:g}: SNES reason {reason} after "
                f"{self.snes.getIterationNumber()} iterations (b_min {np.nanmin(b):.3g})"
            )
        return self._solution(X), X

    def _solution(self, X: np.ndarray) -> WaveSolution:
        op, p_l, q = self.op, X[:-1], X[-1]
        b = 1.0 + op.deflection(p_l, q)
        p = np.zeros(op.num_nodes)
        p[op.k :] = p_l
        f1, _ = self._front_factors()
        i_min = int(np.argmin(b))
        return WaveSolution(
            Rdot=self.Rdot,
            Gamma=self.Gamma,
            C=self.C,
            q=float(q),
            dp=-float(p[-1] + q * op.x[-1]),
            m=float(f1 * b[op.k]),
            b_min=float(b[i_min]),
            x_bmin=float(op.x[i_min]),
            x=op.x.copy(),
            b=b,
            p=p,
            iterations=self.snes.getIterationNumber(),
            residual=float(np.linalg.norm(self.residual(X))),
        )
