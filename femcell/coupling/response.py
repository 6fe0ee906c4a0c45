"""The slab condensed onto the film: its trace as a function of the film unknowns.

The slab is linear and its matrix fixed: for film unknowns y = (p, scalars) its solution is
x(y) = A^-1 (T^T load(y) + dp b_s(R)), and the film sees it only through the trace

    w(y) = T x(y) = C load(y) + dp g(R),   C = T A^-1 T^T,   g(R) = T A^-1 b_s(R)

(b_s the singular forcing, only with a pressure jump). Newton on F(y) = F_film(w(y), y) has the
Jacobian S = D + J_w (C dload + g e_dp + dp g' e_R): the film Schur complement of the
monolithic Jacobian, solved as by "schur-kept" (``numerics.solver = "condensed"``,
:class:`femcell.coupling.solvers.CondensedSolve`).
A Newton iteration needs no back-substitution: C is computed once per mesh, and g(R), g'(R) are
Z^T b_s(R), Z^T db_s/dR with Z the rows of A^-1 T^T where b_s can be nonzero (kept from the
compliance's solves, when they fit in :data:`ROWS_MAX_BYTES`; one back-substitution each
otherwise), after one assembly of b_s (and db_s/dR for a Jacobian) by compiled kernels. The
slab's own solution is solved only when it is asked for (output fields).

Against the monolithic Newton on (x, y) this finds the same root by other iterates (the
monolithic one linearises the slab's load in y, this one eliminates the slab exactly), so the
converged states agree to Newton's tolerance, not bitwise; ``"lu"`` stays the reference.
"""

from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from ..fem.slab import Slab
from ..physics.film import Film
from ..physics.singular import SingularForcing

__all__ = ["ROWS_MAX_BYTES", "SlabResponse"]

#: The largest Z (all ranks together) kept for the singular response; beyond it each g(R) and
#: g'(R) costs one back-substitution (the default mesh's Z is ~45 MB, h_surface 0.05's ~240 MB).
ROWS_MAX_BYTES = 300e6


class SlabResponse:
    """The slab's trace as a function of the film unknowns: w(y) = C load(y) + dp g(R).

    Args:
        slab: the factored slab.
        film: the film (its load and state layout).
        singular: the singular forcing (None without a pressure jump).
        rows_max_bytes: the largest Z kept (see :data:`ROWS_MAX_BYTES`).
    """

    def __init__(
        self,
        slab: Slab,
        film: Film,
        singular: SingularForcing | None,
        rows_max_bytes: float = ROWS_MAX_BYTES,
    ):
        self.slab, self.film, self.singular = slab, film, singular
        self._rows = None  # the kept rows of A^-1 T^T (femcell.fem.compliance)
        if singular is not None:
            rows = singular.support_dofs()
            size = slab.comm.allreduce(rows.size) * film.N * 8
            if size <= rows_max_bytes:
                self._rows = slab.bottom_responses(rows)
        self.C = slab.compliance()
        self._cache: dict[str, tuple[float, np.ndarray]] = {}

    @property
    def uses_rows(self) -> bool:
        """Whether g(R) comes from the kept rows Z (else from back-substitutions)."""
        return self._rows is not None

    def trace(self, y: np.ndarray) -> np.ndarray:
        """w(y) at the bottom nodes (the FE trace; the film adds the subtracted part)."""
        state = self.film.layout
        s = state.scalars(y)
        w = self.C @ self.film.load(state.pressure(y), s)
        if self.singular is not None and s.dp != 0.0:
            w = w + s.dp * self.singular_trace(s.R)
        return w

    def singular_trace(self, R: float) -> np.ndarray:
        """g(R) = T A^-1 b_s(R) (cached for the last R)."""
        return self._cached("g", R, self.singular.forcing)

    def singular_trace_derivative(self, R: float) -> np.ndarray:
        """g'(R) = T A^-1 db_s/dR (cached for the last R)."""
        return self._cached("dg", R, self.singular.derivative)

    def _cached(self, key: str, R: float, vector) -> np.ndarray:
        kept = self._cache.get(key)
        if kept is None or kept[0] != R:
            kept = (R, self._apply(vector(R)))
            self._cache[key] = kept
        return kept[1]

    def _apply(self, b: PETSc.Vec) -> np.ndarray:
        """T A^-1 b for a b that vanishes off the support rows."""
        if self._rows is None:
            return self.slab.trace(self.slab.solve(b))
        return self._rows.apply(b)
