"""Newton–Krylov for a small dense problem: GMRES on the exact Jacobian's action, preconditioned
by the LU factors of the dense Jacobian at an earlier iterate.

Factoring the dense Jacobian at every Newton iteration costs n^3 (the travelling-wave system
has n ~ 2000 unknowns: ~0.5 s a factorisation, most of a front table's build), while its
action costs one dense product (n^2). Along a continuation in small steps the Jacobian changes
little, so the factors of an earlier one make GMRES converge in a few iterations; they are
refreshed (the dense Jacobian formed and factored again) when GMRES needed more than
``max_its`` iterations, or when asked (:meth:`FrozenLU.refresh`). The Newton iterates are those
of an exact Newton method up to the GMRES tolerance, so the converged solution is the same to
the nonlinear solver's tolerance.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.linalg
from petsc4py import PETSc

__all__ = ["FrozenLU"]


class _Action:
    """The PETSc python-matrix context: y = J x through ``apply(x)``."""

    def __init__(self, apply: Callable[[np.ndarray], np.ndarray]):
        self.apply = apply

    def mult(self, mat, x, y):
        y.getArray()[:] = self.apply(x.getArray(readonly=True))


class FrozenLU:
    """The linear solver of a SNES: exact action, frozen dense LU preconditioner.

    Args:
        n: the number of unknowns.
        action: ``action(v)`` = J v at the linearisation point of the last :meth:`linearise`.
        dense: ``dense()`` = the dense J at that point (called only to refresh the factors).
        max_its: GMRES iterations above which the factors are refreshed at the next iterate.
        rtol: relative tolerance of GMRES (on the true, right-preconditioned residual).
        comm: the communicator of the (replicated) dense problem.
    """

    def __init__(
        self,
        n: int,
        action: Callable[[np.ndarray], np.ndarray],
        dense: Callable[[], np.ndarray],
        max_its: int = 12,
        rtol: float = 1e-6,
        comm=PETSc.COMM_SELF,
    ):
        self.n, self._dense, self.max_its, self.rtol = n, dense, max_its, rtol
        self.operator = PETSc.Mat().createPython((n, n), context=_Action(action), comm=comm)
        self.operator.setUp()
        self._factors = None
        self.fresh = False  # factored at the current linearisation point
        self.factorisations = 0
        self._ksp = None

    def configure(self, ksp: PETSc.KSP, prefix: str) -> None:
        """Make ``ksp`` (the SNES's) GMRES with this preconditioner, unless the options say
        otherwise (``-<prefix>ksp_type`` and the like still apply)."""
        opts = PETSc.Options()
        for key, value in {"ksp_type": "fgmres", "ksp_gmres_restart": 60}.items():
            if not opts.hasName(prefix + key):
                opts[prefix + key] = value
        ksp.setTolerances(rtol=self.rtol, atol=1e-300, max_it=60)
        ksp.setPCSide(PETSc.PC.Side.RIGHT)
        pc = ksp.getPC()
        pc.setType(PETSc.PC.Type.PYTHON)
        pc.setPythonContext(self)
        self._ksp = ksp

    def refresh(self) -> None:
        """Factor the dense Jacobian again at the next :meth:`linearise`."""
        self._factors = None

    def linearise(self) -> None:
        """Called at every Newton iterate (the SNES Jacobian callback), after the action's
        point has moved: refactors if the factors are missing or GMRES struggled last time."""
        last = 0 if self._ksp is None else self._ksp.getIterationNumber()
        if self._factors is None or last > self.max_its:
            single = np.asarray(self._dense(), dtype=np.float32)
            self._factors = scipy.linalg.lu_factor(single, overwrite_a=True, check_finite=False)
            self.factorisations += 1
            self.fresh = True
        else:
            self.fresh = False

    # -- the PETSc python-PC protocol -----------------------------------------------------------
    def apply(self, pc, x, y):
        rhs = x.getArray(readonly=True).astype(np.float32)
        y.getArray()[:] = scipy.linalg.lu_solve(self._factors, rhs, check_finite=False)
