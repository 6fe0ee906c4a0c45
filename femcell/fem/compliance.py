"""The slab's responses to unit loads at its bottom nodes: the compliance and chosen rows.

With T the trace (u_z at the N bottom P2 nodes) and T^T its load map, the slab's responses to
unit nodal loads are the N columns of X = A^-1 T^T. Kept from them: the compliance
C = T X (N x N, symmetric: w at node i per unit load at node j) and, on request, Z = the rows
of X on given dofs, so that T A^-1 b = Z^T b for every right-hand side b that vanishes off those
rows (A is symmetric): a trace without a back-substitution
(:class:`femcell.coupling.response.SlabResponse`).

Serially the N columns are back-substitutions with the slab's factors, ``block`` at a time.
In parallel a distributed MUMPS back-substitution gathers its right-hand sides on one rank and
scatters the solution back; at the sizes femcell runs, N of them cost several times the serial
sweep. So every rank takes the whole matrix instead (PETSc's redundant matrix, in the global
numbering), factors it on its own and solves its share of the columns; the columns of C are
exchanged once, and Z stays split by columns (:meth:`BottomResponses.apply` gathers the few
nonzeros of b instead).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

__all__ = ["REDUNDANT_MAX_DOFS", "BottomResponses", "RedundantFactor"]

#: In parallel, slabs up to this many dofs are factored whole on every rank
#: (:class:`RedundantFactor`); larger ones by distributed MUMPS.
REDUNDANT_MAX_DOFS = 400_000


class RedundantFactor:
    """The whole slab matrix factored on every rank (PETSc's redundant matrix, in the global
    numbering): a solve gathers the right-hand side (n doubles), back-substitutes alone and
    keeps this rank's rows. At femcell's sizes (1e4-1e5 dofs) distributed MUMPS costs more
    than it shares: on two ranks its factorisation took 1.6-2.5x and a back-substitution 4-6x
    the serial time (``benchmarks/bench_slab.py``), the redundant one takes the serial time
    plus one gather.

    Args:
        A: the distributed slab matrix (assembled).
        factorization: "lu" or "cholesky".
    """

    def __init__(self, A: PETSc.Mat, factorization: str = "lu"):
        self.comm = A.getComm().tompi4py()
        self.lo, self.hi = A.getOwnershipRange()
        self.counts = np.array(self.comm.allgather(self.hi - self.lo))
        self.displs = np.concatenate([[0], np.cumsum(self.counts)[:-1]])
        self.whole = A.getRedundantMatrix(self.comm.size)
        self.ksp = _factored(self.whole, factorization)
        self._b, self._x = self.whole.createVecs()

    @property
    def factor_matrix(self) -> PETSc.Mat:
        return self.ksp.getPC().getFactorMatrix()

    def gather(self, local: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The whole vector (or row-major block of columns) from every rank's rows."""
        k = 1 if local.ndim == 1 else local.shape[1]
        self.comm.Allgatherv(
            np.ascontiguousarray(local), [out, self.counts * k, self.displs * k, MPI.DOUBLE]
        )
        return out

    def solve(self, b: PETSc.Vec, x: PETSc.Vec) -> PETSc.Vec:
        """x = A^-1 b (x, b distributed like A)."""
        self.gather(b.getArray(readonly=True), self._b.getArray())
        self.ksp.solve(self._b, self._x)
        if self.ksp.getConvergedReason() < 0:
            raise RuntimeError(f"slab solve failed: KSP reason {self.ksp.getConvergedReason()}")
        x.getArray()[:] = self._x.getArray(readonly=True)[self.lo : self.hi]
        return x

    def solve_columns(self, local: np.ndarray) -> np.ndarray:
        """A^-1 of several right-hand sides given as this rank's rows (n_local x k); returns
        this rank's rows of the solutions."""
        n, k = self.whole.getSize()[0], local.shape[1]
        B = PETSc.Mat().createDense((n, k), comm=PETSc.COMM_SELF)
        B.setUp()
        whole = self.gather(local, np.empty(n * k)).reshape(n, k)
        B.getDenseArray()[:] = whole
        B.assemble()
        X = B.duplicate()
        self.factor_matrix.matSolve(B, X)
        out = X.getDenseArray()[self.lo : self.hi].copy()
        B.destroy()
        X.destroy()
        return out


class BottomResponses:
    """C and, for ``rows`` (this rank's owned local dofs), Z of a factored slab.

    Args:
        slab: the factored :class:`femcell.fem.slab.Slab`.
        rows: owned local dofs whose rows of X are kept (None: C only).
        block: right-hand sides per multi-RHS back-substitution.
        first: only the columns of the nodes from ``first`` on, the others left zero (for a
            caller that loads no node before it: the azimuthal stability loads the liquid
            side of its smallest front only); with ``rows``, 0.
    """

    def __init__(self, slab, rows: np.ndarray | None = None, block: int = 32, first: int = 0):
        t0 = time.perf_counter()
        self.comm = slab.comm
        self.rows = None if rows is None else np.asarray(rows, dtype=np.int32)
        if self.rows is not None and first != 0:
            raise ValueError("the kept rows need every column (first = 0)")
        self.first = first
        self._Z = None
        if slab.redundant_factor is None:  # one rank, or a slab too big to factor whole
            self.C, self._Z = _serial_sweep(slab, self.rows, block, first)
            self._split = False
        else:
            self.C = self._redundant_sweep(slab, block, first)
            self._split = True
        self.seconds = time.perf_counter() - t0

    @property
    def has_rows(self) -> bool:
        return self._Z is not None

    def apply(self, b: PETSc.Vec) -> np.ndarray:
        """T A^-1 b (on every rank) for a b that vanishes off the rows."""
        values = b.getArray(readonly=True)[self.rows]
        if not self._split:  # this rank's rows of Z, every column
            local = (_picked(values) @ self._Z)[0]
            if self.comm.size == 1:
                return local
            out = np.empty_like(local)
            self.comm.Allreduce(local, out)
            return out
        everywhere = np.concatenate(self.comm.allgather(values))  # the rows in Z's order
        return np.concatenate(self.comm.allgather((_picked(everywhere) @ self._Z)[0]))

    def _redundant_sweep(self, slab, block: int, first: int) -> np.ndarray:
        """C from the whole matrix on every rank, each solving its share of the columns."""
        comm, N = self.comm, slab.line.num_nodes
        bottom = slab.bottom_index  # global index of each node's u_z dof
        active = slab.trace(slab.rhs(np.ones(N))) != 0.0  # not Dirichlet (the rim corner)
        factor = slab.redundant_factor
        n = factor.whole.getSize()[0]
        mine = np.array_split(np.arange(first, N), comm.size)[comm.rank]
        if self.rows is not None:  # the kept rows of every rank, in rank order
            lo = slab.A.getOwnershipRange()[0]
            global_rows = np.concatenate(comm.allgather(self.rows + lo))
            self._Z = np.zeros((global_rows.size, mine.size))
        C_mine = np.zeros((N, mine.size))
        F = factor.factor_matrix
        for j0 in range(0, mine.size, block):
            cols = mine[j0 : j0 + block]
            B = PETSc.Mat().createDense((n, cols.size), comm=PETSc.COMM_SELF)
            B.setUp()
            dense = B.getDenseArray()
            dense[:] = 0.0
            on = active[cols]
            dense[bottom[cols[on]], np.nonzero(on)[0]] = 1.0
            B.assemble()
            X = B.duplicate()
            F.matSolve(B, X)
            solutions = X.getDenseArray()
            C_mine[:, j0 : j0 + cols.size] = solutions[bottom, :]
            if self._Z is not None:
                self._Z[:, j0 : j0 + cols.size] = solutions[global_rows, :]
            B.destroy()
            X.destroy()
        C = np.zeros((N, N))
        C[:, first:] = np.hstack(comm.allgather(C_mine))
        return C


def _picked(values: np.ndarray) -> sp.csr_matrix:
    """A one-row sparse matrix of the nonzeros of ``values`` (b lives on few rows)."""
    nz = np.flatnonzero(values)
    return sp.csr_matrix((values[nz], nz, [0, nz.size]), shape=(1, values.size))


def _factored(A: PETSc.Mat, factorization: str = "lu") -> PETSc.KSP:
    """A MUMPS factorisation of a sequential matrix (the slab's settings)."""
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setOperators(A)
    ksp.setType("preonly")
    pc = ksp.getPC()
    if factorization == "cholesky":
        A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    pc.setType(factorization)
    pc.setFactorSolverType("mumps")
    pc.setFactorSetUpSolverType()
    pc.getFactorMatrix().setMumpsIcntl(14, 80)
    ksp.setUp()
    return ksp


def _serial_sweep(slab, rows: np.ndarray | None, block: int, first: int = 0):
    """(C, Z) by back-substitutions with the slab's own factors (one process); the columns
    before ``first`` left zero."""
    bottom, N = slab.bottom_dofs, slab.line.num_nodes
    # unit loads on the bottom u_z dofs, except Dirichlet ones (the rim corner), as rhs() does
    probe = slab.rhs(np.ones(N))
    active = probe.getArray(readonly=True)[bottom.local] != 0.0
    F = slab.factor_matrix
    C = np.zeros((N, N))
    Z = None if rows is None else np.zeros((rows.size, N))
    for j0 in range(first, N, block):
        cols = np.arange(j0, min(j0 + block, N))
        B = slab.dense_columns(cols.size)
        mine = active & (bottom.local_nodes >= cols[0]) & (bottom.local_nodes <= cols[-1])
        B.getDenseArray()[bottom.local[mine], bottom.local_nodes[mine] - cols[0]] = 1.0
        X = B.duplicate()
        F.matSolve(B, X)
        values = np.ascontiguousarray(X.getDenseArray()[bottom.local, :])
        for nodes, vals in slab.comm.allgather((bottom.local_nodes, values)):
            C[np.ix_(nodes, cols)] = vals
        if Z is not None:
            Z[:, cols] = X.getDenseArray()[rows, :]
        B.destroy()
        X.destroy()
    return C, Z
