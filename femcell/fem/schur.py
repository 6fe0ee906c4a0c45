"""The compliance of a slab from one MUMPS factorisation with a Schur complement.

The compliance C = T A^-1 T^T is the block of A^-1 on the bottom u_z dofs B. Block
elimination gives [A^-1]_BB = S^-1 with S = A_BB - A_BI A_II^-1 A_IB the Schur complement of
the rest I, which MUMPS forms densely while it factors A_II (ICNTL(19)): one factorisation and
a dense (Cholesky) inverse of size N instead of N back-substitutions
(:mod:`femcell.fem.compliance`; on the default front-table strip, N = 2375 and 5e4 dofs, 3.6 s
against 16 s, the same compliance to 3e-14).

With u_z given on the bottom and u clamped elsewhere (the travelling-wave strip), the normal
displacement is prescribed on the whole boundary and the incompressible A_II is singular (the
pressure is fixed only up to a constant). So one pressure dof joins B: A_II is then regular and
C is the u_z block of the inverse of the (N + 1)-sized S.

petsc4py 3.18 does not wrap PETSc's Schur-complement calls (MatFactorSetSchurIS,
MatFactorGetSchurComplement); they are called through ctypes in the libpetsc that petsc4py
loaded. One process only (PETSc's MUMPS Schur complements are sequential): the caller falls
back to the column sweep on more ranks (:func:`schur_available`).
"""

from __future__ import annotations

import ctypes
from functools import cache
from pathlib import Path

import numpy as np
import scipy.linalg
import scipy.linalg.lapack
from petsc4py import PETSc

__all__ = ["schur_available", "schur_complement", "schur_compliance"]

#: PETSc's integer as ctypes passes it (PetscInt is 32 or 64 bits, as PETSc was configured).
_PETSC_INT = ctypes.c_int64 if np.dtype(PETSc.IntType).itemsize == 8 else ctypes.c_int32


@cache
def _libpetsc() -> ctypes.CDLL | None:
    """The libpetsc that petsc4py loaded (the same library instance, found in the maps)."""
    try:
        maps = Path("/proc/self/maps").read_text().splitlines()
    except OSError:
        return None
    for line in maps:
        path = line.split()[-1]
        if "/libpetsc" in path and ".so" in path:
            lib = ctypes.CDLL(path)
            for name in ("MatFactorSetSchurIS", "MatFactorGetSchurComplement"):
                if not hasattr(lib, name):
                    return None
            return lib
    return None


def schur_available(comm_size: int) -> bool:
    """Whether :func:`schur_compliance` can run (one rank, PETSc's Schur calls found)."""
    real = np.dtype(PETSc.ScalarType) == np.float64  # the dense copy reads doubles
    return comm_size == 1 and real and _libpetsc() is not None


def _check(code: int, call: str) -> None:
    if code != 0:
        raise RuntimeError(f"PETSc {call} failed with error code {code}")


def _dense_copy(lib: ctypes.CDLL, S: ctypes.c_void_p) -> np.ndarray:
    """A numpy copy of a sequential dense PETSc matrix given by its handle."""
    m, n, lda = _PETSC_INT(), _PETSC_INT(), _PETSC_INT()
    _check(lib.MatGetSize(S, ctypes.byref(m), ctypes.byref(n)), "MatGetSize")
    _check(lib.MatDenseGetLDA(S, ctypes.byref(lda)), "MatDenseGetLDA")
    data = ctypes.POINTER(ctypes.c_double)()
    _check(lib.MatDenseGetArrayRead(S, ctypes.byref(data)), "MatDenseGetArrayRead")
    try:
        flat = np.ctypeslib.as_array(data, shape=(lda.value * n.value,))
        out = flat.reshape(n.value, lda.value)[:, : m.value].T.copy()  # column-major storage
    finally:
        _check(lib.MatDenseRestoreArrayRead(S, ctypes.byref(data)), "MatDenseRestoreArrayRead")
    return out


def schur_complement(A: PETSc.Mat, indices: np.ndarray) -> np.ndarray:
    """S = A_BB - A_BI A_II^-1 A_IB (dense, rows and columns in the order of ``indices``) of a
    sequential assembled matrix A, from a MUMPS LU factorisation of A_II."""
    lib = _libpetsc()
    if lib is None or A.getComm().getSize() != 1:
        raise RuntimeError("MUMPS Schur complements need one process and PETSc's C library")
    indices = np.asarray(indices, dtype=PETSc.IntType)
    order = np.argsort(indices)
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setOperators(A)
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("lu")
    pc.setFactorSolverType("mumps")
    pc.setFactorSetUpSolverType()
    F = pc.getFactorMatrix()
    F.setMumpsIcntl(14, 80)  # the slab's workspace headroom (Slab._factor)
    rows = PETSc.IS().createGeneral(indices[order], comm=PETSc.COMM_SELF)
    handle = ctypes.c_void_p(F.handle)
    try:
        _check(lib.MatFactorSetSchurIS(handle, ctypes.c_void_p(rows.handle)), "SetSchurIS")
        ksp.setUp()  # symbolic and numeric factorisation: MUMPS forms S
        S, status = ctypes.c_void_p(), ctypes.c_int()
        _check(
            lib.MatFactorGetSchurComplement(handle, ctypes.byref(S), ctypes.byref(status)),
            "MatFactorGetSchurComplement",
        )
        try:
            sorted_S = _dense_copy(lib, S)
        finally:
            lib.MatFactorRestoreSchurComplement(handle, ctypes.byref(S), status)
    finally:
        rows.destroy()
        ksp.destroy()
    out = np.empty_like(sorted_S)
    out[np.ix_(order, order)] = sorted_S
    return out


def schur_compliance(slab) -> np.ndarray:
    """The compliance of ``slab`` (as :meth:`femcell.fem.slab.Slab.compliance`: N x N, zero
    rows and columns at Dirichlet bottom nodes) from one Schur factorisation (one rank)."""
    N = slab.line.num_nodes
    active = slab.trace(slab.rhs(np.ones(N))) != 0.0  # not Dirichlet (the clamped corners)
    nodes = np.flatnonzero(active)
    pressure = int(slab.W.sub(1).collapse()[1][0])  # one p_s dof: A_II regular
    S = schur_complement(slab.A, np.append(slab.bottom_index[nodes], pressure))
    C = np.zeros((N, N))
    C[np.ix_(nodes, nodes)] = _leading_block_of_inverse(S)
    return C


def _leading_block_of_inverse(S: np.ndarray) -> np.ndarray:
    """The leading (n - 1) block of S^-1 for a symmetric S = [[P, s], [s^T, sigma]].

    S is indefinite (with the pressure dof: sigma = 0 for the incompressible slab), but P, the
    stiffness with one pressure constraint fewer, is positive definite, so the block is
    P^-1 + u u^T / (sigma - s^T u) with u = P^-1 s: a Cholesky inverse, half the work of a
    general one. If P is not numerically positive definite, the general inverse."""
    P, s, sigma = S[:-1, :-1], S[:-1, -1], S[-1, -1]
    factor, info = scipy.linalg.lapack.dpotrf(P, lower=1, clean=0)
    if info == 0:
        inverse, info = scipy.linalg.lapack.dpotri(factor, lower=1, overwrite_c=1)
    if info != 0:
        return scipy.linalg.inv(S, check_finite=False)[:-1, :-1]
    inverse = np.tril(inverse) + np.tril(inverse, -1).T  # potri fills one triangle
    u = inverse @ s
    return inverse + np.outer(u, u) / (sigma - s @ u)
