"""Linear-solve strategies for the Newton step of the coupled slab–film system.

Every Newton iteration solves [[A, J_sy], [J_w T, D]] dX = r (see :mod:`.problem`). A strategy
is a class with the :class:`LinearSolve` interface, registered by name in :data:`SOLVERS` and
chosen by ``numerics.solver``:

* ``"schur"`` (:class:`SchurSolve`, default): block elimination that reuses the slab factors.
  With the compliance C = T A^-1 T^T (computed once per mesh), the film Schur complement
  S = D + J_w (C dload + T A^-1 [b_s, dp db_s/dR] in the dp, R columns) is a dense matrix of
  the film's size; each Newton iteration costs two back-substitutions (plus two when the front
  carries a jump and moved) and one dense LU of S.
* ``"lu"`` (:class:`MonolithicLU`): the whole Jacobian assembled as a sparse matrix and
  factored by MUMPS every iteration (the plain monolithic reference).

* ``"schur-kept"`` (:class:`KeptSchurSolve`): the same elimination, but the dense LU of S is
  kept across Newton iterations and time steps. Each solve applies the current S exactly
  (D v + J_w (C dload v + singular columns v): O(N^2), no new factorisation) and solves with it
  by GMRES preconditioned by the kept LU, to a relative residual of :attr:`KeptSchurSolve.TOL`;
  the LU is refreshed when GMRES needs more than :func:`refresh_its` iterations (convergence
  slowed: S has drifted from the kept one) or fails to converge.
* ``"schur-block"`` (:class:`BlockKeptSchurSolve`, opt-in): "schur-kept" with, under a
  pressure jump, the singular columns for the new front and the residual's back-substitution
  in one three-column MUMPS solve (equal to single solves to round-off, not bitwise).
* ``"condensed"`` (:class:`CondensedSolve`): Newton on the film unknowns alone, the slab
  eliminated exactly through its trace response (:mod:`.response`): the same kept Schur solve,
  and no back-substitution in a Newton iteration. It finds the same root as the others by other
  iterates (agreement to Newton's tolerance, not to round-off).

All are exact Newton (the kept ones to ~1e-12 relative); the monolithic ones solve the same
Newton systems, and the tests check that every strategy agrees with ``"lu"``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from petsc4py import PETSc

from ..physics.film import FilmEvaluation

if TYPE_CHECKING:
    from .layout import CoupledLayout

__all__ = [
    "Linearisation",
    "LinearSolve",
    "SchurSolve",
    "KeptSchurSolve",
    "BlockKeptSchurSolve",
    "MonolithicLU",
    "CondensedSolve",
    "SOLVERS",
    "refresh_its",
    "make_solver",
    "gmres",
]


@dataclass(frozen=True)
class Linearisation:
    """The Newton Jacobian at one iterate, in parts: the film's evaluation (J_w, D, dload) and
    the singular forcing b_s(R), db_s/dR with the jump dp that scales them (None, None without
    a jump, or for a condensed problem)."""

    film: FilmEvaluation
    dp: float
    R: float
    bs: PETSc.Vec | None
    dbs: PETSc.Vec | None
    #: (T A^-1 b_s, T A^-1 db_s/dR) of a condensed problem (its slab response; None without a
    #: jump or for a monolithic problem, whose strategies solve for them)
    traces: tuple[np.ndarray, np.ndarray] | None = None


class LinearSolve(ABC):
    """One way to solve the Newton system; ``factor`` at each Jacobian, ``solve`` per step."""

    name: ClassVar[str]
    #: whether the strategy solves the condensed problem (film unknowns only, :mod:`.response`)
    condensed: ClassVar[bool] = False

    def __init__(self, layout: CoupledLayout):
        self.layout = layout

    def begin_solve(self) -> None:  # noqa: B027 (optional hook: most strategies keep nothing)
        """A new Newton solve starts (caches that live for one solve are dropped)."""

    def checkpoint(self) -> dict[str, np.ndarray]:
        """What the strategy keeps from one time step to the next (for a run's checkpoint)."""
        return {}

    def restore(self, ck: dict) -> None:  # noqa: B027 (optional hook: most keep nothing)
        """Take back what :meth:`checkpoint` gave (absent keys: start afresh)."""

    @abstractmethod
    def factor(self, lin: Linearisation) -> None:
        """Prepare solves with the Jacobian ``lin``."""

    @abstractmethod
    def solve(self, r: PETSc.Vec, out: PETSc.Vec) -> None:
        """out = J^-1 r for the last factored Jacobian."""


class SchurSolve(LinearSolve):
    """Block elimination of the slab with its stored factors (see the module docstring)."""

    name = "schur"

    def __init__(self, layout: CoupledLayout):
        super().__init__(layout)
        slab = layout.slab
        self.C = slab.compliance()
        self._r_slab = slab.create_vector()  # slab part of a residual
        self._tmp = slab.create_vector()
        self._rhs = slab.create_vector()
        self._lin: Linearisation | None = None
        self._lu = None
        self._columns_R: float | None = None  # front position the singular columns are for
        self._columns: tuple[np.ndarray, np.ndarray] | None = None

    def begin_solve(self) -> None:
        self._columns_R = None

    def _singular_columns(self, lin: Linearisation) -> dict[int, np.ndarray]:
        """T A^-1 of the slab columns dp -> b_s and R -> dp db_s/dR (none without a jump)."""
        if lin.bs is None:
            return {}
        slab, state = self.layout.slab, self.layout.state
        if self._columns_R != lin.R:
            zb = slab.trace(slab.solve(lin.bs, self._tmp))
            zdb = slab.trace(slab.solve(lin.dbs, self._tmp))
            self._columns, self._columns_R = (zb, zdb), lin.R
        zb, zdb = self._columns
        return {state.index("dp"): zb, state.index("R"): lin.dp * zdb}

    def schur_matrix(self, lin: Linearisation) -> np.ndarray:
        """The dense film Schur complement S of the Jacobian ``lin``."""
        ev = lin.film
        CL = (ev.dload.T @ self.C).T  # C dload, with C symmetric: N x nf
        for j, z in self._singular_columns(lin).items():
            CL[:, j] += z
        return ev.D + self.layout.jw_apply(ev, CL)

    def factor(self, lin: Linearisation) -> None:
        self._lu = scipy.linalg.lu_factor(self.schur_matrix(lin), check_finite=False)
        self._lin = lin

    def schur_solve(self, g: np.ndarray) -> np.ndarray:
        """S^-1 g for the last factored Jacobian."""
        return scipy.linalg.lu_solve(self._lu, g, check_finite=False)

    def _residual_trace(self, lin: Linearisation) -> np.ndarray:
        """T A^-1 of the slab part of the residual (in ``_r_slab``)."""
        slab = self.layout.slab
        return slab.trace(slab.solve(self._r_slab, self._tmp))

    def solve(self, r: PETSc.Vec, out: PETSc.Vec) -> None:
        layout, lin = self.layout, self._lin
        slab, state, ev = layout.slab, layout.state, lin.film
        r_f = layout.split(r, self._r_slab)
        t = self._residual_trace(lin)
        dy = self.schur_solve(r_f - layout.jw_apply(ev, t))
        rhs = slab.rhs(ev.dload @ dy, self._rhs)
        if lin.bs is not None:
            rhs.axpy(dy[state.index("dp")], lin.bs)
            rhs.axpy(lin.dp * dy[state.index("R")], lin.dbs)
        rhs.axpy(1.0, self._r_slab)
        dx = slab.solve(rhs, self._tmp)
        layout.join(dx, dy, out)


class KeptSchurSolve(SchurSolve):
    """:class:`SchurSolve` with the LU of S kept while GMRES on the exact S converges fast."""

    name = "schur-kept"
    #: Relative residual of the Schur solve: far below Newton's rtol, so each Newton step is
    #: the exact one to round-off and the converged series does not change.
    TOL = 1e-12
    #: GMRES iterations after which the kept LU is refreshed at the next Jacobian, for a film
    #: of up to 500 unknowns (:func:`refresh_its`).
    REFRESH_ITS = 10
    #: GMRES iterations after which the kept LU is refreshed at once and S solved directly.
    MAX_ITS = 25

    def __init__(self, layout: CoupledLayout):
        super().__init__(layout)
        self.refresh_its = refresh_its(layout.nf, self.REFRESH_ITS, self.MAX_ITS)
        self._stale = True
        self.refreshes = 0  # dense LU factorisations so far (for the benchmarks)
        self.inner_its = 0  # GMRES iterations so far

    def factor(self, lin: Linearisation) -> None:
        self._lin = lin
        self._columns_now = self._singular_columns(lin)
        if self._stale or self._lu is None:
            self._refresh()

    def checkpoint(self) -> dict[str, np.ndarray]:
        """The kept LU: GMRES preconditioned by another one ends elsewhere within TOL, so a
        resumed run without it leaves the uninterrupted run's steps at round-off, enough to
        decide whether a step near a failure converges."""
        if self._lu is None:
            return {}
        lu, piv = self._lu
        return dict(kept_lu=lu, kept_piv=piv, kept_stale=np.array(self._stale))

    def restore(self, ck: dict) -> None:
        lu, piv = ck.get("kept_lu"), ck.get("kept_piv")
        if lu is None or np.ndim(lu) != 2 or np.shape(lu)[0] != self.layout.nf:
            self._lu, self._stale = None, True  # none kept (or another film): factor afresh
            return
        self._lu = (np.array(lu, dtype=float), np.array(piv, dtype=np.int32))
        self._stale = bool(ck.get("kept_stale", False))

    def _refresh(self) -> None:
        self._lu = scipy.linalg.lu_factor(self.schur_matrix(self._lin), check_finite=False)
        self._stale = False
        self.refreshes += 1

    def schur_apply(self, v: np.ndarray) -> np.ndarray:
        """S v for the current Jacobian, without forming S (O(N^2))."""
        ev = self._lin.film
        z = self.C @ (ev.dload @ v)
        for j, col in self._columns_now.items():
            z += col * v[j]
        return ev.D @ v + self.layout.jw_apply(ev, z)

    def schur_solve(self, g: np.ndarray) -> np.ndarray:
        def kept(v):
            return scipy.linalg.lu_solve(self._lu, v, check_finite=False)

        x, its, converged = gmres(self.schur_apply, kept, g, self.TOL, self.MAX_ITS)
        self.inner_its += its
        if not converged:  # S moved too far from the kept one: factor it now
            self._refresh()
            return kept(g)
        if its > self.refresh_its:
            self._stale = True
        return x


def refresh_its(n: int, base: int, most: int) -> int:
    """GMRES iterations a film of n unknowns may take before its kept LU is refreshed: ``base``
    up to 500 unknowns, then n / 50 up to ``most`` - 5. A refresh (an n^3 LU and the O(n^2 k)
    Schur matrix) costs n/10 or so GMRES iterations (two O(n^2) products each), so a larger
    film should drift further first: at h_surface 0.02 (2319 unknowns) 20 instead of 10 takes a
    fifth off a serial run; up to 500 (the default mesh and coarser) nothing changes."""
    return min(max(base, n // 50), most - 5)


class BlockKeptSchurSolve(KeptSchurSolve):
    """:class:`KeptSchurSolve` with the back-substitutions of one Newton step that do not
    depend on each other done together: with a pressure jump, T A^-1 of the residual and the
    two singular columns for the new front (three single solves) are one three-column MUMPS
    solve (about 1.4 single ones here). Opt-in (``numerics.solver = "schur-block"``): the
    blocked kernels agree with single solves to round-off only, 5e-15 in the columns, and the
    step control lifts that to 1e-10 to 2.5e-9 in the series of the jump scenes
    (``experiment``, ``two-phase-st``), while "schur-kept" reproduces its series bitwise.
    Without a jump it is "schur-kept"."""

    name = "schur-block"

    def factor(self, lin: Linearisation) -> None:
        self._lin = lin
        self._columns_now = None  # made with the residual's back-substitution (below)
        if self._stale or self._lu is None:
            self._refresh()
            self._columns_now = self._singular_columns(lin)

    def _singular_columns(self, lin: Linearisation) -> dict[int, np.ndarray]:
        """As :meth:`SchurSolve._singular_columns`, the two in one two-column solve."""
        if lin.bs is not None and self._columns_R != lin.R:
            self._set_columns(lin, self.layout.slab.solve_block([lin.bs, lin.dbs]))
        return super()._singular_columns(lin)

    def _set_columns(self, lin: Linearisation, solutions: np.ndarray) -> None:
        slab = self.layout.slab
        self._columns = tuple(slab.trace_of(solutions[:, j]) for j in range(2))
        self._columns_R = lin.R

    def _residual_trace(self, lin: Linearisation) -> np.ndarray:
        """T A^-1 r_slab; when the singular columns for this front are still to be made (the
        front moves at every Newton iteration), they come with it in one three-column
        back-substitution instead of three single ones."""
        if lin.bs is None or self._columns_R == lin.R:
            self._columns_now = self._singular_columns(lin)
            return super()._residual_trace(lin)
        slab = self.layout.slab
        solutions = slab.solve_block([self._r_slab, lin.bs, lin.dbs])
        self._set_columns(lin, solutions[:, 1:])
        self._columns_now = self._singular_columns(lin)
        return slab.trace_of(solutions[:, 0])


class CondensedSolve(KeptSchurSolve):
    """The Newton solve of the condensed problem: S dy = r with the kept LU of S (see
    :class:`KeptSchurSolve`); the singular columns are the response's g(R), g'(R), which
    :class:`Linearisation` carries as ``traces``."""

    name = "condensed"
    condensed = True

    def __init__(self, layout: CoupledLayout):
        if not layout.condensed:
            raise ValueError("numerics.solver = 'condensed' needs a condensed layout")
        super().__init__(layout)

    def begin_solve(self) -> None:
        pass  # the columns come with each linearisation

    def _singular_columns(self, lin: Linearisation) -> dict[int, np.ndarray]:
        if lin.traces is None:
            return {}
        g, dg = lin.traces
        state = self.layout.state
        return {state.index("dp"): g, state.index("R"): lin.dp * dg}

    def solve(self, r: PETSc.Vec, out: PETSc.Vec) -> None:
        dy = self.schur_solve(self.layout.split(r))
        self.layout.join(None, dy, out)

    def trace_update(self, dy: np.ndarray) -> np.ndarray:
        """The change of w(y) that the linearisation predicts for the update dy."""
        z = self.C @ (self._lin.film.dload @ dy)
        for j, col in self._columns_now.items():
            z = z + col * dy[j]
        return z


def gmres(apply, precondition, b: np.ndarray, rtol: float, max_it: int):
    """Right-preconditioned GMRES for ``apply(x) = b`` from x = 0 (no restart).

    Returns (x, iterations, converged); converged means ||b - apply(x)|| <= rtol ||b||.
    """
    beta = float(np.linalg.norm(b))
    if beta == 0.0:
        return np.zeros_like(b), 0, True
    V = np.zeros((max_it + 1, b.size))
    Z = np.zeros((max_it, b.size))
    H = np.zeros((max_it + 1, max_it))
    V[0] = b / beta
    e1 = np.zeros(max_it + 1)
    e1[0] = beta
    estimate = _GivensResidual(beta, max_it)
    for k in range(max_it):
        Z[k] = precondition(V[k])
        w = apply(Z[k])
        for _ in range(2):  # classical Gram-Schmidt, twice: orthogonal to round-off
            h = V[: k + 1] @ w
            w = w - h @ V[: k + 1]
            H[: k + 1, k] += h
        H[k + 1, k] = np.linalg.norm(w)
        # The rotations' residual differs from the least-squares one below by round-off
        # (~1e-16 beta): only where it is within a factor 2 of the tolerance is the
        # least-squares problem solved, so every decision and x are those of solving it at
        # every iteration, without its cost.
        if H[k + 1, k] == 0.0 or estimate.add(H[: k + 2, k]) <= 2.0 * rtol * beta:
            y, res = _least_squares(H[: k + 2, : k + 1], e1[: k + 2])
            if res <= rtol * beta or H[k + 1, k] == 0.0:
                return y @ Z[: k + 1], k + 1, True
        V[k + 1] = w / H[k + 1, k]
    y, _ = _least_squares(H, e1)
    return y @ Z[:max_it], max_it, False


def _least_squares(H: np.ndarray, e1: np.ndarray) -> tuple[np.ndarray, float]:
    """argmin ||e1 - H y|| and the residual norm."""
    y, *_ = np.linalg.lstsq(H, e1, rcond=None)
    return y, float(np.linalg.norm(e1 - H @ y))


class _GivensResidual:
    """The GMRES residual norm ||beta e1 - H y|| by Givens rotations of H's columns, one
    column per iteration (O(k) work instead of a least-squares solve)."""

    def __init__(self, beta: float, max_it: int):
        self.cs, self.sn = np.zeros(max_it), np.zeros(max_it)
        self.g = np.zeros(max_it + 1)
        self.g[0] = beta
        self.k = 0

    def add(self, column: np.ndarray) -> float:
        """Rotate the new column H[:k+2, k]; return the residual norm after it."""
        k, col = self.k, np.array(column, dtype=float)
        for i in range(k):
            col[i], col[i + 1] = (
                self.cs[i] * col[i] + self.sn[i] * col[i + 1],
                -self.sn[i] * col[i] + self.cs[i] * col[i + 1],
            )
        r = float(np.hypot(col[k], col[k + 1]))
        c, s = (col[k] / r, col[k + 1] / r) if r > 0.0 else (1.0, 0.0)
        self.cs[k], self.sn[k] = c, s
        self.g[k + 1] = -s * self.g[k]
        self.g[k] *= c
        self.k += 1
        return abs(float(self.g[k + 1]))


class MonolithicLU(LinearSolve):
    """The whole Jacobian as one sparse matrix, factored by MUMPS at every iteration."""

    name = "lu"

    def __init__(self, layout: CoupledLayout):
        super().__init__(layout)
        self._load_map = layout.slab.load_matrix()  # nodal loads -> owned slab rows
        self._matrix: PETSc.Mat | None = None
        self._ksp: PETSc.KSP | None = None

    def _slab_coupling(self, lin: Linearisation) -> sp.csr_matrix:
        """Local slab rows of J_sy = -(T^T dload + b_s e_dp + dp db_s e_R), (n_slab_local x nf)."""
        pr = self.layout
        J = -(self._load_map @ lin.film.dload)
        if lin.bs is not None:
            state = pr.state
            cols = np.zeros((pr.n_slab_local, pr.nf))
            cols[:, state.index("dp")] = -lin.bs.getArray(readonly=True)
            cols[:, state.index("R")] = -lin.dp * lin.dbs.getArray(readonly=True)
            J = J + sp.csr_matrix(cols)
        return J.tocsr()

    def _local_rows(self, lin: Linearisation) -> sp.csr_matrix:
        """This rank's rows of the whole Jacobian (the film rows live on the last rank)."""
        pr = self.layout
        indptr, indices, values = pr.slab.A.getValuesCSR()
        A_local = sp.csr_matrix((values, indices, indptr), shape=(pr.n_slab_local, pr.n_global))
        coupling = self._slab_coupling(lin)
        coupling = sp.csr_matrix(
            (coupling.data, coupling.indices + pr.n_slab, coupling.indptr),
            shape=(pr.n_slab_local, pr.n_global),
        )
        blocks = [A_local + coupling]
        if pr.comm.rank == pr.last:
            Jw = pr.jw_apply(lin.film, np.eye(pr.film.N))  # dense film rows in trace columns
            film_rows = sp.lil_matrix((pr.nf, pr.n_global))
            film_rows[:, pr.slab.bottom_index] = Jw
            film_rows[:, pr.n_slab :] = lin.film.D
            blocks.append(film_rows.tocsr())
        M_local = sp.vstack(blocks).tocsr()
        M_local.sort_indices()
        return M_local

    def factor(self, lin: Linearisation) -> None:
        pr = self.layout
        M_local = self._local_rows(lin)
        M = PETSc.Mat().createAIJ(
            size=((pr.n_local, pr.n_global), (pr.n_local, pr.n_global)),
            csr=(
                M_local.indptr.astype(PETSc.IntType),
                M_local.indices.astype(PETSc.IntType),
                M_local.data,
            ),
            comm=pr.comm,
        )
        M.assemble()
        ksp = PETSc.KSP().create(pr.comm)
        ksp.setOperators(M)
        ksp.setType("preonly")
        ksp.getPC().setType("lu")
        ksp.getPC().setFactorSolverType("mumps")
        ksp.setUp()
        if self._ksp is not None:
            self._ksp.destroy()
            self._matrix.destroy()
        self._matrix, self._ksp = M, ksp

    def solve(self, r: PETSc.Vec, out: PETSc.Vec) -> None:
        self._ksp.solve(r, out)


SOLVERS: dict[str, type[LinearSolve]] = {
    cls.name: cls
    for cls in (SchurSolve, KeptSchurSolve, BlockKeptSchurSolve, MonolithicLU, CondensedSolve)
}


def make_solver(name: str, layout: CoupledLayout) -> LinearSolve:
    """The strategy registered as ``name`` (``numerics.solver``) for a problem's ``layout``."""
    if name not in SOLVERS:
        raise ValueError(f"numerics.solver = {name!r}: must be one of {sorted(SOLVERS)}")
    return SOLVERS[name](layout)
