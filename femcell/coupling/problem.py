"""Slab + film as one nonlinear system F(X) = 0, solved by a PETSc SNES (Newton).

The unknown vector X holds the slab's Taylor–Hood dofs (distributed as dolfinx distributes
them) followed by the film unknowns y = (p at the bottom nodes, R, Rdot, p_b, Q, dp), which live
on the last rank of the PETSc vector and are broadcast to every rank for evaluation:

    F_slab = A x - rhs(load(y)) - dp b_s(R)         (slab: linear, A factored once)
    F_film = film residual(T x, y)                   (T: the bottom trace u_z(r, 0))

with b_s the singular-subtraction forcing (only when the scene has a pressure jump). The Newton
Jacobian is [[A, J_sy], [J_w T, D]]. Two linear solvers are available:

* ``"schur"`` (default): block elimination that reuses the slab factors. With the compliance
  C = T A^-1 T^T (computed once per mesh), the film Schur complement
  S = D + J_w (C dload + T A^-1 [b_s, dp db_s/dR] in the dp, R columns) is a dense matrix of the
  film's size; each Newton iteration costs two back-substitutions (plus two when the front
  carries a jump and moved) and one dense LU of S.
* ``"lu"``: the whole Jacobian assembled as a sparse matrix and factored by MUMPS every
  iteration (the plain monolithic reference).

Both are exact Newton; they agree to round-off and the tests check that.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from petsc4py import PETSc

from ..fem.slab import Slab
from ..physics.film import Film
from ..physics.singular import SingularForcing
from ..physics.state import CoupledState

__all__ = ["CoupledProblem", "SolveInfo", "ConvergenceFailure"]

_REASONS = {
    getattr(PETSc.SNES.ConvergedReason, k): k
    for k in dir(PETSc.SNES.ConvergedReason)
    if not k.startswith("_")
}


class ConvergenceFailure(RuntimeError):
    """Newton did not converge; ``reason`` is the PETSc converged reason name."""

    def __init__(self, reason: str, iterations: int, detail: str = ""):
        self.reason, self.iterations = reason, iterations
        super().__init__(
            f"SNES {reason} after {iterations} iterations{': ' + detail if detail else ''}"
        )


@dataclass
class SolveInfo:
    iterations: int
    reason: str
    residual_norm: float


class CoupledProblem:
    """The monolithic slab–film system of one scene on one mesh.

    Args:
        slab: the factored slab.
        film: the film equations (with their closure).
        solver: "schur" or "lu".
        rtol, atol, max_it: Newton tolerances.
        options_prefix: PETSc options prefix (``-femcell_snes_monitor`` etc. work).
    """

    def __init__(
        self,
        slab: Slab,
        film: Film,
        solver: str = "schur",
        rtol: float = 1e-9,
        atol: float = 1e-10,
        max_it: int = 12,
        options_prefix: str = "femcell_",
    ):
        if solver not in ("schur", "lu"):
            raise ValueError(f"numerics.solver = {solver!r}: must be 'schur' or 'lu'")
        self.slab, self.film, self.solver = slab, film, solver
        self.comm = slab.comm
        self.singular = (
            SingularForcing(
                slab.W, slab.facet_tags, slab.bcs, slab.planar, slab.line.Rout, film.rho_max
            )
            if film.subtract
            else None
        )
        self.C = slab.compliance() if solver == "schur" else None
        self._layout()
        self._x = slab.create_vector()  # slab part of the current iterate
        self._b = slab.create_vector()
        self._tmp = slab.create_vector()
        self._rs = slab.create_vector()  # the slab part of a residual, for the Schur solve
        self._eval = None
        self._sing_cache = (None, None, None)
        self.failure_detail = ""
        self._snes = self._make_snes(rtol, atol, max_it, options_prefix)

    # -- vector layout ----------------------------------------------------------------------
    def _layout(self):
        comm = self.comm
        self.last = comm.size - 1
        self.n_slab_local = self.slab.A.getLocalSize()[0]
        self.n_slab = self.slab.A.getSize()[0]
        self.nf = self.film.size
        self.n_local = self.n_slab_local + (self.nf if comm.rank == self.last else 0)
        self.n_global = self.n_slab + self.nf

    def create_vector(self) -> PETSc.Vec:
        v = PETSc.Vec().createMPI((self.n_local, self.n_global), comm=self.comm)
        v.set(0.0)
        return v

    def split(self, X: PETSc.Vec, x_slab: PETSc.Vec | None = None) -> np.ndarray:
        """Copy the slab part of X into x_slab (default: the problem's own) and return y."""
        arr = X.getArray(readonly=True)
        target = self._x if x_slab is None else x_slab
        target.getArray()[:] = arr[: self.n_slab_local]
        y = np.empty(self.nf)
        if self.comm.rank == self.last:
            y[:] = arr[self.n_slab_local :]
        self.comm.Bcast(y, root=self.last)
        return y

    def join(self, x_slab: PETSc.Vec, y: np.ndarray, X: PETSc.Vec) -> PETSc.Vec:
        arr = X.getArray()
        arr[: self.n_slab_local] = x_slab.getArray(readonly=True)
        if self.comm.rank == self.last:
            arr[self.n_slab_local :] = y
        return X

    # -- slab right-hand side -----------------------------------------------------------------
    def _singular_vectors(self, R: float):
        if self._sing_cache[0] != R:
            b, db = self.singular.vectors(R)
            self._sing_cache = (R, b, db)
        return self._sing_cache[1], self._sing_cache[2]

    def slab_rhs(self, load: np.ndarray, y: np.ndarray, out: PETSc.Vec) -> PETSc.Vec:
        self.slab.rhs(load, out)
        dp = self.film.layout.value(y, "dp")
        if self.singular is not None and dp != 0.0:
            b, _ = self._singular_vectors(self.film.layout.value(y, "R"))
            out.axpy(dp, b)
        return out

    def slab_solution(self, y: np.ndarray, out: PETSc.Vec | None = None) -> PETSc.Vec:
        """The slab state that the film unknowns y load it into (the slab has no memory)."""
        out = self.slab.create_vector() if out is None else out
        layout = self.film.layout
        p, s = layout.pressure(y), layout.scalars(y)
        ec = self.film.line.locate(s.R)
        load = self.film._load(p, s, ec, s.R)
        return self.slab.solve(self.slab_rhs(load, y, self._b), out)

    # -- SNES callbacks -----------------------------------------------------------------------
    def _residual(self, snes, X, F):
        y = self.split(X)
        w = self.slab.trace(self._x)
        try:
            ev = self.film.evaluate(w, y, jacobian=False)
        except FloatingPointError as exc:  # an iterate closed the gap: let SNES see a NaN
            self.failure_detail = str(exc)
            F.set(np.nan)
            return
        self.slab.A.mult(self._x, self._tmp)
        self._tmp.axpy(-1.0, self.slab_rhs(ev.load, y, self._b))
        self.join(self._tmp, ev.residual, F)

    def _jacobian(self, snes, X, J, P):
        y = self.split(X)
        w = self.slab.trace(self._x)
        ev = self.film.evaluate(w, y, jacobian=True)
        self._eval = ev
        self._dp, self._R = self.film.layout.value(y, "dp"), self.film.layout.value(y, "R")
        if self.singular is not None:
            self._bs, self._dbs = self._singular_vectors(self._R)
        if self.solver == "schur":
            self._factor_schur(ev)
        else:
            self._factor_monolithic(ev)
        J.assemble()

    def _jw_apply(self, ev, X: np.ndarray) -> np.ndarray:
        """J_w @ X using the suffix structure of psi (O(N^2) for a matrix X)."""
        out = ev.Jw_sparse @ X
        if ev.suffix_rows.size:
            SX = self.film.suffix_apply(X)
            out[ev.suffix_rows] += (
                ev.suffix_coef.reshape((-1,) + (1,) * (X.ndim - 1)) * SX[ev.suffix_start]
            )
        return out

    def _singular_columns(self):
        """T A^-1 of the slab columns dp -> b_s and R -> dp db_s/dR (zero without a jump)."""
        layout = self.film.layout
        cols = {}
        if self.singular is not None:
            key = ("cols", self._R)
            if getattr(self, "_cols_key", None) != key:
                zb = self.slab.trace(self.slab.solve(self._bs, self._tmp))
                zdb = self.slab.trace(self.slab.solve(self._dbs, self._tmp))
                self._cols, self._cols_key = (zb, zdb), key
            zb, zdb = self._cols
            cols[layout.index("dp")] = zb
            cols[layout.index("R")] = self._dp * zdb
        return cols

    def _factor_schur(self, ev):
        CL = (ev.dload.T @ self.C).T  # C dload, with C symmetric: N x nf
        for j, z in self._singular_columns().items():
            CL[:, j] += z
        S = ev.D + self._jw_apply(ev, CL)
        self._lu = scipy.linalg.lu_factor(S, check_finite=False)

    def _schur_apply(self, r_s: PETSc.Vec, r_f: np.ndarray, out: PETSc.Vec):
        ev = self._eval
        z = self.slab.solve(r_s, self._tmp)
        t = self.slab.trace(z)
        dy = scipy.linalg.lu_solve(self._lu, r_f - self._jw_apply(ev, t), check_finite=False)
        rhs = self.slab.rhs(ev.dload @ dy, self._b)
        if self.singular is not None:
            layout = self.film.layout
            rhs.axpy(dy[layout.index("dp")], self._bs)
            rhs.axpy(self._dp * dy[layout.index("R")], self._dbs)
        rhs.axpy(1.0, r_s)
        dx = self.slab.solve(rhs, self._tmp)
        self.join(dx, dy, out)

    # -- the monolithic reference: assemble everything, factor with MUMPS ------------------
    def _slab_coupling(self, ev) -> sp.csr_matrix:
        """Local slab rows of J_sy = -(T^T dload + b_s e_dp + dp db_s e_R), (n_slab_local x nf)."""
        bottom = self.slab._bottom
        keep = np.ones(bottom.local.size, dtype=bool)
        for bc in self.slab.bcs:  # Dirichlet rows stay identity rows
            dofs, n_owned = bc.dof_indices()
            keep &= ~np.isin(bottom.local, dofs[:n_owned])
        pick = sp.csr_matrix(
            (np.ones(keep.sum()), (bottom.local[keep], bottom.local_nodes[keep])),
            shape=(self.n_slab_local, self.film.N),
        )
        J = -(pick @ ev.dload)
        if self.singular is not None:
            layout = self.film.layout
            cols = np.zeros((self.n_slab_local, self.nf))
            cols[:, layout.index("dp")] = -self._bs.getArray(readonly=True)
            cols[:, layout.index("R")] = -self._dp * self._dbs.getArray(readonly=True)
            J = J + sp.csr_matrix(cols)
        return J.tocsr()

    def _factor_monolithic(self, ev):
        indptr, indices, values = self.slab.A.getValuesCSR()
        A_local = sp.csr_matrix((values, indices, indptr), shape=(self.n_slab_local, self.n_global))
        coupling = self._slab_coupling(ev)
        coupling = sp.csr_matrix(
            (coupling.data, coupling.indices + self.n_slab, coupling.indptr),
            shape=(self.n_slab_local, self.n_global),
        )
        blocks = [A_local + coupling]
        if self.comm.rank == self.last:
            Jw = self._jw_apply(ev, np.eye(self.film.N))  # dense film rows in trace columns
            gidx = self.slab._bottom.global_index
            film_rows = sp.lil_matrix((self.nf, self.n_global))
            film_rows[:, gidx] = Jw
            film_rows[:, self.n_slab :] = ev.D
            blocks.append(film_rows.tocsr())
        M_local = sp.vstack(blocks).tocsr()
        M_local.sort_indices()
        M = PETSc.Mat().createAIJ(
            size=((self.n_local, self.n_global), (self.n_local, self.n_global)),
            csr=(
                M_local.indptr.astype(PETSc.IntType),
                M_local.indices.astype(PETSc.IntType),
                M_local.data,
            ),
            comm=self.comm,
        )
        M.assemble()
        ksp = PETSc.KSP().create(self.comm)
        ksp.setOperators(M)
        ksp.setType("preonly")
        ksp.getPC().setType("lu")
        ksp.getPC().setFactorSolverType("mumps")
        ksp.setUp()
        if getattr(self, "_mono", None) is not None:
            self._mono[1].destroy()
            self._mono[0].destroy()
        self._mono = (M, ksp)

    # -- SNES -------------------------------------------------------------------------------
    def _make_snes(self, rtol, atol, max_it, prefix) -> PETSc.SNES:
        snes = PETSc.SNES().create(self.comm)
        snes.setOptionsPrefix(prefix)
        snes.setType("newtonls")
        snes.setTolerances(rtol=rtol, atol=atol, stol=1e-14, max_it=max_it)
        self._tol = (rtol, atol, max_it)
        snes.setConvergenceTest(self._converged)
        self._F = self.create_vector()
        snes.setFunction(self._residual, self._F)
        shape = ((self.n_local, self.n_global), (self.n_local, self.n_global))
        self._J = PETSc.Mat().createPython(shape, context=_JacobianShell(self), comm=self.comm)
        self._J.setUp()
        snes.setJacobian(self._jacobian, self._J)
        opts = PETSc.Options()
        if not opts.hasName(prefix + "snes_linesearch_type"):  # full Newton steps (+ precheck)
            opts[prefix + "snes_linesearch_type"] = "basic"
        ksp = snes.getKSP()
        ksp.setType("preonly")
        pc = ksp.getPC()
        pc.setType("python")
        pc.setPythonContext(_NewtonSolve(self))
        snes.setLineSearchPreCheck(self._precheck)
        snes.setFromOptions()
        return snes

    def _converged(self, snes, it, norms):
        """PETSc's tests (absolute, relative, iteration count) plus a round-off floor: at tiny
        steps near choking the 1/dt and 1/b^3 terms lift the residual's round-off above
        rtol ||F0||; once ||F|| is 1e-6 of ||F0|| and stops falling, Newton has converged."""
        _, _, fnorm = norms
        rtol, atol, max_it = self._tol
        R = PETSc.SNES.ConvergedReason
        if it == 0:
            self._fnorms = [fnorm]
        else:
            self._fnorms.append(fnorm)
        f0 = self._fnorms[0]
        if not np.isfinite(fnorm):
            return R.DIVERGED_FNORM_NAN
        if fnorm <= atol:
            return R.CONVERGED_FNORM_ABS
        if fnorm <= rtol * f0:
            return R.CONVERGED_FNORM_RELATIVE
        if it >= 2 and fnorm <= 1e-6 * f0 and fnorm > 0.5 * self._fnorms[-2]:
            return R.CONVERGED_SNORM_RELATIVE  # stagnated at round-off
        if it >= max_it:
            return R.DIVERGED_MAX_IT
        return R.ITERATING

    def _precheck(self, X, Y):
        """Damp a Newton update that would close the gap or throw the front out of the cell.

        PETSc updates X <- X - Y; the update is scaled so that no nodal gap falls below a
        quarter of its current value and R stays inside (0, Rout).
        """
        layout = self.film.layout
        y, dy = self.split(X), self.split(Y, self._tmp)
        w, dw = self.slab.trace(self._x), self.slab.trace(self._tmp)
        b = 1.0 + self.film.deflection(w, layout.scalars(y))
        b_new = 1.0 + self.film.deflection(w - dw, layout.scalars(y - dy))
        scale = 1.0
        closing = b_new < 0.25 * b
        if np.any(closing):
            ratio = (0.75 * b[closing]) / np.maximum(b[closing] - b_new[closing], 1e-300)
            scale = min(scale, float(ratio.min()))
        R, dR = layout.value(y, "R"), layout.value(dy, "R")
        Rout = self.film.line.Rout
        if dR > 0 and R - dR <= 0.0:
            scale = min(scale, 0.5 * R / dR)
        if dR < 0 and R - dR >= Rout:
            scale = min(scale, 0.5 * (Rout - R) / -dR)
        if scale < 1.0:
            Y.scale(scale)
            return Y, True
        return Y, False

    def solve(self, prev: CoupledState, dt: float, X: PETSc.Vec) -> SolveInfo:
        """Newton for one backward-Euler step from ``prev``; X holds the guess and the result.

        Raises:
            ConvergenceFailure: with the PETSc reason, if Newton fails.
        """
        self.film.begin_step(prev, dt)
        self.failure_detail = ""
        self._cols_key = None
        self._snes.solve(None, X)
        reason = self._snes.getConvergedReason()
        its = self._snes.getIterationNumber()
        name = _REASONS.get(reason, str(reason))
        if reason <= 0:
            raise ConvergenceFailure(name, its, self.failure_detail)
        return SolveInfo(its, name, self._snes.getFunctionNorm())

    def state_from(self, X: PETSc.Vec, t: float) -> CoupledState:
        """The coupled state (with the slab trace) held by X at time t."""
        y = self.split(X)
        w = self.slab.trace(self._x)
        return self.film.layout.state(y, t, w)

    def vector_from(self, state: CoupledState, X: PETSc.Vec | None = None) -> PETSc.Vec:
        """X for a coupled state, with the slab solved from its load."""
        X = self.create_vector() if X is None else X
        y = self.film.layout.vector(state)
        x = self.slab_solution(y)
        return self.join(x, y, X)


class _NewtonSolve:
    """PC of the SNES's preonly KSP: the exact Newton solve, Schur or monolithic."""

    def __init__(self, problem: CoupledProblem):
        self.problem = problem

    def setUp(self, pc):
        pass

    def apply(self, pc, r, out):
        pr = self.problem
        if pr.solver == "schur":
            r_f = pr.split(r, pr._rs)
            pr._schur_apply(pr._rs, r_f, out)
        else:
            pr._mono[1].solve(r, out)


class _JacobianShell:
    """J v for the line search and for tests: [[A, J_sy], [J_w T, D]] v."""

    def __init__(self, problem: CoupledProblem):
        self.problem = problem

    def mult(self, mat, v, out):
        pr = self.problem
        ev, layout = pr._eval, pr.film.layout
        vs = pr.slab.create_vector()
        vy = pr.split(v, vs)
        t = pr.slab.trace(vs)
        Av = pr.slab.create_vector()
        pr.slab.A.mult(vs, Av)
        Av.axpy(-1.0, pr.slab.rhs(ev.dload @ vy, pr._b))
        if pr.singular is not None:
            Av.axpy(-vy[layout.index("dp")], pr._bs)
            Av.axpy(-pr._dp * vy[layout.index("R")], pr._dbs)
        top = pr._jw_apply(ev, t) + ev.D @ vy
        pr.join(Av, top, out)
        vs.destroy()
        Av.destroy()
