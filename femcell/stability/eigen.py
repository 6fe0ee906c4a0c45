"""The frozen-base growth rate: the rightmost finite eigenvalue of K x = sigma M x (M = -N).

M is singular (the algebraic rows: outlet, pressure jump, law), so the pencil has infinite
eigenvalues besides the finite ones: the front mode and the film's relaxation modes (under a
soft slab). :func:`eigenvalues` computes them all densely (the reference); :func:`rightmost`
finds the rightmost ones by shift-invert Arnoldi on (K - s M)^-1 M, whose largest eigenvalues
theta give the sigma = s + 1/theta nearest the real shift s. With s placed to the right of the
spectrum (from an estimate, moved further right while an eigenvalue lies beyond it) the nearest
eigenvalues are the rightmost ones; tests/stability/test_linearised.py checks it against the
dense solve.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse.linalg

__all__ = ["eigenvalues", "rightmost"]

#: An eigenvalue counts as finite below this many times ||K|| / ||M|| (the algebraic rows give
#: |alpha / beta| near round-off's inverse, ~1e16 times that scale).
FINITE_RATE = 1e8
#: Eigenvalues the Arnoldi iteration returns (the rightmost is taken among them).
NEAREST = 6


def eigenvalues(K: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every finite eigenvalue of K x = sigma M x, by decreasing real part, with eigenvectors."""
    (alpha, beta), vectors = scipy.linalg.eig(K, M, homogeneous_eigvals=True)
    scale = np.abs(K).max() / max(np.abs(M).max(), 1e-300)
    finite = np.abs(beta) * FINITE_RATE * scale > np.abs(alpha)
    sigma = alpha[finite] / beta[finite]
    order = np.argsort(-sigma.real, kind="stable")
    return sigma[order], vectors[:, finite][:, order]


def rightmost(K: np.ndarray, M: np.ndarray, estimate: float, tries: int = 6):
    """(sigma, x): the rightmost finite eigenvalue near and right of ``estimate`` and its
    eigenvector, by shift-invert Arnoldi (module docstring). Small pencils, or a shift that
    keeps finding eigenvalues beyond itself, fall back to :func:`eigenvalues`."""
    n = K.shape[0]
    if n <= 3 * NEAREST:
        sigma, vectors = eigenvalues(K, M)
        return sigma[0], vectors[:, 0]
    shift = estimate + max(1.0, abs(estimate))
    for _ in range(tries):
        lu = scipy.linalg.lu_factor(K - shift * M)
        op = scipy.sparse.linalg.LinearOperator(
            (n, n), matvec=lambda v, lu=lu: scipy.linalg.lu_solve(lu, M @ v), dtype=float
        )
        theta, vectors = scipy.sparse.linalg.eigs(op, k=NEAREST, which="LM", tol=1e-12)
        keep = np.abs(theta) > 1e-14
        sigma = shift + 1.0 / theta[keep]
        best = int(np.argmax(sigma.real))
        if sigma[best].real < shift:
            return sigma[best], vectors[:, keep][:, best]
        shift = sigma[best].real + max(1.0, abs(sigma[best].real))
    sigma, vectors = eigenvalues(K, M)
    return sigma[0], vectors[:, 0]
