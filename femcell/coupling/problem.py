"""Slab + film as one nonlinear system F(X) = 0, solved by a PETSc SNES (Newton).

The unknown vector X holds the slab's Taylor–Hood dofs (distributed as dolfinx distributes
them) followed by the film unknowns y = (p at the bottom nodes, R, Rdot, p_b, Q, dp), which live
on the last rank of the PETSc vector and are broadcast to every rank for evaluation:

    F_slab = A x - rhs(load(y)) - dp b_s(R)         (slab: linear, A factored once)
    F_film = film residual(T x, y)                   (T: the bottom trace u_z(r, 0))

with b_s the singular-subtraction forcing (only when the scene has a pressure jump). The Newton
Jacobian is [[A, J_sy], [J_w T, D]]; the strategy that solves with it is chosen by name
(``numerics.solver``) from :mod:`.solvers`. PETSc options of the scene's ``[numerics.petsc]``
table are set under the problem's options prefix while the SNES reads its options, so SNES
(and its KSP) can be tuned without editing code, as dolfinx's NonlinearProblem does with its
``petsc_options``.
"""

from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from ..fem.slab import Slab
from ..physics.film import Film
from ..physics.singular import SingularForcing
from ..physics.state import CoupledState
from .convergence import ConvergenceFailure, SolveInfo
from .layout import CoupledLayout
from .response import SlabResponse
from .solvers import SOLVERS, Linearisation, make_solver

__all__ = ["CoupledProblem", "SolveInfo", "ConvergenceFailure"]

# A Newton update this small relative to the state is round-off: with Newton's (at worst linear,
# rate < 1/2, when a kept factorisation lags) convergence the remaining error is below it.
ROUNDOFF_STEP = 1e-10

_REASONS = {
    getattr(PETSc.SNES.ConvergedReason, k): k
    for k in dir(PETSc.SNES.ConvergedReason)
    if not k.startswith("_")
}


class CoupledProblem:
    """The slab–film system of one scene on one mesh: monolithic, or with the slab condensed
    onto the film (``solver = "condensed"``: the unknowns are the film's, the slab enters
    through its trace response, :class:`~femcell.coupling.response.SlabResponse`).

    Args:
        slab: the factored slab.
        film: the film equations (with their closure).
        solver: a name in :data:`femcell.coupling.solvers.SOLVERS` ("schur-kept", "condensed",
            "schur", "lu", ...).
        rtol, atol, max_it: Newton tolerances (PETSc options may override them).
        options_prefix: PETSc options prefix (``-femcell_snes_monitor`` etc. work).
        petsc_options: PETSc options (without the prefix: ``{"snes_monitor": ""}``) set
            under ``options_prefix`` while the SNES reads its options.
    """

    def __init__(
        self,
        slab: Slab,
        film: Film,
        solver: str = "condensed",
        rtol: float = 1e-9,
        atol: float = 1e-10,
        max_it: int = 12,
        options_prefix: str = "femcell_",
        petsc_options: dict | None = None,
    ):
        if solver not in SOLVERS:
            raise ValueError(f"numerics.solver = {solver!r}: must be one of {sorted(SOLVERS)}")
        self.slab, self.film = slab, film
        self.comm = slab.comm
        self.singular = (
            SingularForcing(
                slab.W, slab.facet_tags, slab.bcs, slab.planar, slab.line.Rout, film.rho_max
            )
            if film.subtract
            else None
        )
        condensed = SOLVERS[solver].condensed
        self.layout = CoupledLayout(slab, film, condensed=condensed)
        self.response = SlabResponse(slab, film, self.singular) if condensed else None
        self.nf, self.n_global = self.layout.nf, self.layout.n_global
        self._x = slab.create_vector()  # slab part of the current iterate
        self._b = slab.create_vector()
        self._tmp = slab.create_vector()
        self.linearisation: Linearisation | None = None
        self.failure_detail = ""
        self._fnorms: list[float] = []
        self.linear_solve = make_solver(solver, self.layout)
        self._F = self.create_vector()
        n_local = self.layout.n_local
        shape = ((n_local, self.n_global), (n_local, self.n_global))
        self._J = PETSc.Mat().createPython(shape, context=_JacobianShell(self), comm=self.comm)
        self._J.setUp()
        self._snes = self._make_snes(rtol, atol, max_it, options_prefix, petsc_options or {})

    @property
    def snes(self) -> PETSc.SNES:
        return self._snes

    # -- vector layout ----------------------------------------------------------------------
    def create_vector(self) -> PETSc.Vec:
        return self.layout.create_vector()

    def split(self, X: PETSc.Vec, x_slab: PETSc.Vec | None = None) -> np.ndarray:
        """Copy the slab part of X into x_slab (default: the problem's own) and return y."""
        if self.layout.condensed:
            return self.layout.split(X)
        return self.layout.split(X, self._x if x_slab is None else x_slab)

    def _iterate(self, X: PETSc.Vec) -> tuple[np.ndarray, np.ndarray]:
        """(y, w_h) of X: the film unknowns and the slab's trace at the bottom nodes (of the
        slab part of X, or the condensed slab's response to y)."""
        y = self.split(X)
        if self.response is not None:
            return y, self.response.trace(y)
        return y, self.slab.trace(self._x)

    def join(self, x_slab: PETSc.Vec, y: np.ndarray, X: PETSc.Vec) -> PETSc.Vec:
        return self.layout.join(x_slab, y, X)

    # -- slab right-hand side -----------------------------------------------------------------
    def slab_rhs(self, load: np.ndarray, y: np.ndarray, out: PETSc.Vec) -> PETSc.Vec:
        self.slab.rhs(load, out)
        dp = self.film.layout.value(y, "dp")
        if self.singular is not None and dp != 0.0:
            out.axpy(dp, self.singular.forcing(self.film.layout.value(y, "R")))
        return out

    def slab_solution(self, y: np.ndarray, out: PETSc.Vec | None = None) -> PETSc.Vec:
        """The slab state that the film unknowns y load it into (the slab has no memory)."""
        out = self.slab.create_vector() if out is None else out
        layout = self.film.layout
        load = self.film.load(layout.pressure(y), layout.scalars(y))
        return self.slab.solve(self.slab_rhs(load, y, self._b), out)

    # -- SNES callbacks -----------------------------------------------------------------------
    def _residual(self, snes, X, F):
        y, w = self._iterate(X)
        try:
            ev = self.film.evaluate(w, y, jacobian=False)
        except FloatingPointError as exc:  # an iterate closed the gap: let SNES see a NaN
            self.failure_detail = str(exc)
            F.set(np.nan)
            return
        if self.response is not None:
            self.join(None, ev.residual, F)
            return
        self.slab.A.mult(self._x, self._tmp)
        self._tmp.axpy(-1.0, self.slab_rhs(ev.load, y, self._b))
        self.join(self._tmp, ev.residual, F)

    def _jacobian(self, snes, X, J, P):
        self.linearise(X)
        J.assemble()

    def linearise(self, X: PETSc.Vec) -> Linearisation:
        """The Newton Jacobian at X (after :meth:`begin_step`), factored by the strategy;
        :attr:`jacobian` then applies it."""
        y, w = self._iterate(X)
        ev = self.film.evaluate(w, y, jacobian=True)
        layout = self.film.layout
        dp, R = layout.value(y, "dp"), layout.value(y, "R")
        bs = dbs = traces = None
        if self.singular is not None and self.response is not None:
            response = self.response
            traces = (response.singular_trace(R), response.singular_trace_derivative(R))
        elif self.singular is not None:
            # (b_s(R), db_s/dR): SingularForcing assembles each once per front position
            bs, dbs = self.singular.vectors(R)
        self.linearisation = Linearisation(film=ev, dp=dp, R=R, bs=bs, dbs=dbs, traces=traces)
        self.linear_solve.factor(self.linearisation)
        return self.linearisation

    @property
    def jacobian(self) -> PETSc.Mat:
        """The Jacobian of the last :meth:`linearise` as a matrix-free PETSc operator."""
        return self._J

    def begin_step(
        self, prev: CoupledState, dt: float | None, older: CoupledState | None = None
    ) -> None:
        """Fix the previous state and the step (ignored by a quasi-steady film); with the state
        before ``prev`` (``older``) the step is BDF2, else backward Euler."""
        self.film.begin_step(prev, dt, older)
        self.failure_detail = ""
        self.linear_solve.begin_solve()

    # -- SNES -------------------------------------------------------------------------------
    def _make_snes(self, rtol, atol, max_it, prefix, petsc_options: dict) -> PETSc.SNES:
        snes = PETSc.SNES().create(self.comm)
        snes.setOptionsPrefix(prefix)
        snes.setType("newtonls")
        snes.setTolerances(rtol=rtol, atol=atol, stol=1e-14, max_it=max_it)
        snes.setConvergenceTest(self._converged)
        snes.setFunction(self._residual, self._F)
        snes.setJacobian(self._jacobian, self._J)
        ksp = snes.getKSP()
        ksp.setType("preonly")
        pc = ksp.getPC()
        pc.setType("python")
        pc.setPythonContext(_NewtonSolve(self))
        snes.setLineSearchPreCheck(self._precheck)
        with _prefixed_options(prefix, petsc_options) as opts:
            if not opts.hasName(prefix + "snes_linesearch_type"):  # full Newton steps (+ precheck)
                opts[prefix + "snes_linesearch_type"] = "basic"
            snes.setFromOptions()
        return snes

    def _converged(self, snes, it, norms):
        """PETSc's tests (absolute, relative, iteration count, with the SNES's tolerances) plus
        a round-off floor: at tiny steps near choking the 1/dt and 1/b^3 terms lift the
        residual's round-off above rtol ||F0||; once ||F|| stops falling and is 1e-6 of ||F0||,
        or the Newton update is round-off of the state (||dX|| <= 1e-10 ||X||), Newton has
        converged. The second form matters at tight step tolerances, where the predictor is
        so good that ||F0|| itself is within 1e6 of the floor; without it Newton stalls there
        and every cut of dt lifts the floor further (run failed at t = 1e-3 with
        step_tol 2e-5)."""
        xnorm, ynorm, fnorm = norms
        rtol, atol, _, max_it = snes.getTolerances()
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
        stalled = it >= 2 and fnorm > 0.5 * self._fnorms[-2]
        if stalled and (fnorm <= 1e-6 * f0 or ynorm <= ROUNDOFF_STEP * xnorm):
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
        y, w = self._iterate(X)
        dy = self.split(Y, self._tmp)
        if self.response is not None:
            dw = self.linear_solve.trace_update(dy)
        else:
            dw = self.slab.trace(self._tmp)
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

    def solve(
        self,
        prev: CoupledState,
        dt: float | None,
        X: PETSc.Vec,
        older: CoupledState | None = None,
    ) -> SolveInfo:
        """Newton for one step from ``prev``: backward Euler, or BDF2 when the state before it
        (``older``) is given (dt is ignored by a quasi-steady film); X holds the guess and the
        result.

        Raises:
            ConvergenceFailure: with the PETSc reason, if Newton fails.
        """
        self.begin_step(prev, dt, older)
        self._snes.solve(None, X)
        reason = self._snes.getConvergedReason()
        its = self._snes.getIterationNumber()
        name = _REASONS.get(reason, str(reason))
        if reason <= 0:
            raise ConvergenceFailure(name, its, self.failure_detail)
        return SolveInfo(its, name, self._snes.getFunctionNorm())

    def state_from(self, X: PETSc.Vec, t: float) -> CoupledState:
        """The coupled state (with the slab trace) held by X at time t."""
        y, w = self._iterate(X)
        return self.film.layout.state(y, t, w)

    def slab_part(self, X: PETSc.Vec) -> tuple[PETSc.Vec, np.ndarray]:
        """(x_slab, y) of X: a new slab vector and the film unknowns (a condensed problem
        solves the slab from y here)."""
        if self.response is not None:
            y = self.split(X)
            return self.slab_solution(y), y
        x = self.slab.create_vector()
        return x, self.split(X, x)

    def vector_from(self, state: CoupledState, X: PETSc.Vec | None = None) -> PETSc.Vec:
        """X for a coupled state, with the slab solved from its load."""
        X = self.create_vector() if X is None else X
        y = self.film.layout.vector(state)
        x = None if self.response is not None else self.slab_solution(y)
        return self.join(x, y, X)


class _prefixed_options:
    """Context: ``options`` set under ``prefix`` in the PETSc options database, removed again
    on exit (every problem shares the prefix; one scene's options must not leak into the
    next). A value True is the bare flag (``-snes_monitor``), anything else its string."""

    def __init__(self, prefix: str, options: dict):
        self.prefix = prefix
        self.options = {k: "" if v is True else str(v) for k, v in options.items()}
        self.db = PETSc.Options()

    def __enter__(self) -> PETSc.Options:
        for key, value in self.options.items():
            self.db[self.prefix + key] = value
        return self.db

    def __exit__(self, *exc) -> None:
        for key in self.options:
            self.db.delValue(self.prefix + key)


class _NewtonSolve:
    """PC of the SNES's preonly KSP: the exact Newton solve of the chosen strategy."""

    def __init__(self, problem: CoupledProblem):
        self.problem = problem

    def setUp(self, pc):
        pass

    def apply(self, pc, r, out):
        self.problem.linear_solve.solve(r, out)


class _JacobianShell:
    """J v for the line search and for tests: [[A, J_sy], [J_w T, D]] v."""

    def __init__(self, problem: CoupledProblem):
        self.problem = problem

    def mult(self, mat, v, out):
        pr = self.problem
        lin, layout = pr.linearisation, pr.film.layout
        ev = lin.film
        if pr.response is not None:  # the condensed Jacobian is the Schur complement
            pr.join(None, pr.linear_solve.schur_apply(pr.split(v)), out)
            return
        vs = pr.slab.create_vector()
        vy = pr.split(v, vs)
        t = pr.slab.trace(vs)
        Av = pr.slab.create_vector()
        pr.slab.A.mult(vs, Av)
        rhs = pr.slab.create_vector()
        Av.axpy(-1.0, pr.slab.rhs(ev.dload @ vy, rhs))
        if lin.bs is not None:
            Av.axpy(-vy[layout.index("dp")], lin.bs)
            Av.axpy(-lin.dp * vy[layout.index("R")], lin.dbs)
        top = pr.layout.jw_apply(ev, t) + ev.D @ vy
        pr.join(Av, top, out)
        for vec in (vs, Av, rhs):
            vec.destroy()
