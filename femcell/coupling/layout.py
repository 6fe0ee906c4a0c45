"""Where the unknowns of the coupled slab–film system live, and the maps between its parts.

The coupled vector X holds the slab's Taylor–Hood dofs (distributed as dolfinx distributes
them) followed by the film unknowns y = (p at the bottom nodes, scalars), which live on the
last rank of the PETSc vector and are broadcast to every rank for evaluation. A *condensed*
problem (:mod:`.condensed`) eliminates the slab exactly and X holds y alone.

:class:`CoupledLayout` is what the linear-solve strategies (:mod:`.solvers`) are handed instead
of the whole problem: the sizes, the split and join of X, the factored slab (solves, loads,
traces, compliance) and the film's J_w product.
"""

from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from ..fem.slab import Slab
from ..physics.film import Film, FilmEvaluation

__all__ = ["CoupledLayout"]


class CoupledLayout:
    """Sizes and index maps of the coupled vector, with the slab and film maps.

    Args:
        slab: the factored slab (its solves, loads, traces and compliance).
        film: the film equations (its state layout and J_w product).
        condensed: the slab is eliminated: X holds the film unknowns only.
    """

    def __init__(self, slab: Slab, film: Film, condensed: bool = False):
        self.slab, self.film = slab, film
        self.state = film.layout  # index of every film unknown in y
        self.comm = slab.comm
        self.last = self.comm.size - 1  # the rank that owns the film unknowns
        self.condensed = condensed
        self.n_slab_local = 0 if condensed else slab.A.getLocalSize()[0]
        self.n_slab = 0 if condensed else slab.A.getSize()[0]
        self.nf = film.size
        self.n_local = self.n_slab_local + (self.nf if self.comm.rank == self.last else 0)
        self.n_global = self.n_slab + self.nf

    def create_vector(self) -> PETSc.Vec:
        """A zero coupled vector."""
        v = PETSc.Vec().createMPI((self.n_local, self.n_global), comm=self.comm)
        v.set(0.0)
        return v

    def split(self, X: PETSc.Vec, x_slab: PETSc.Vec | None = None) -> np.ndarray:
        """The film unknowns y of X (on every rank); the slab part is copied into x_slab
        when one is given."""
        arr = X.getArray(readonly=True)
        if x_slab is not None:
            x_slab.getArray()[:] = arr[: self.n_slab_local]
        y = np.empty(self.nf)
        if self.comm.rank == self.last:
            y[:] = arr[self.n_slab_local :]
        self.comm.Bcast(y, root=self.last)
        return y

    def join(self, x_slab: PETSc.Vec | None, y: np.ndarray, X: PETSc.Vec) -> PETSc.Vec:
        """X from its slab part (None for a condensed layout) and the film unknowns y."""
        arr = X.getArray()
        if self.n_slab_local:
            arr[: self.n_slab_local] = x_slab.getArray(readonly=True)
        if self.comm.rank == self.last:
            arr[self.n_slab_local :] = y
        return X

    def jw_apply(self, ev: FilmEvaluation, X: np.ndarray) -> np.ndarray:
        """J_w @ X using the suffix structure of psi (O(N^2) for a matrix X)."""
        out = ev.Jw_sparse @ X
        if ev.suffix_rows.size:
            SX = self.film.suffix_apply(X)
            out[ev.suffix_rows] += (
                ev.suffix_coef.reshape((-1,) + (1,) * (X.ndim - 1)) * SX[ev.suffix_start]
            )
        return out
