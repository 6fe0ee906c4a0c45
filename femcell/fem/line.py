"""The bottom line z = 0 as a 1-D quadratic finite-element mesh.

The slab's P2 displacement has, on its bottom boundary, one node at every bottom vertex and one at
every bottom edge midpoint. Sorted by r these nodes form a 1-D P2 mesh: element e has nodes
2e, 2e+1, 2e+2. The film model lives on exactly these nodes, so the surface deflection
w = u_z(r, 0) is the slab's own trace and nothing is interpolated between slab and film.

This module holds the geometry of that line (replicated on every rank, it is small), the P2
basis, Gauss quadrature on whole or cut elements, and the weighted mass matrix used by the load
map p -> traction.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import scipy.sparse as sp

__all__ = ["EXACT_POINTS", "BottomLine", "gauss_legendre", "p2_basis", "p2_basis_derivative"]

# Gauss points per element that integrate P2 x P2 x (r or 1), degree 5, exactly (cut or whole
# elements): the mass matrix, the film's load and its psi integrals.
EXACT_POINTS = 4


@lru_cache(maxsize=64)
def _reference_rule(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def gauss_legendre(n: int, a: float = 0.0, b: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre points and weights on [a, b] (reference rules are cached)."""
    x, w = _reference_rule(n)
    half = 0.5 * (b - a)
    return a + half * (x + 1.0), half * w


def p2_basis(xi: np.ndarray) -> np.ndarray:
    """P2 Lagrange basis on [0, 1] with nodes 0, 1/2, 1; shape (3, len(xi))."""
    xi = np.asarray(xi, dtype=float)
    return np.array([(1 - xi) * (1 - 2 * xi), 4 * xi * (1 - xi), xi * (2 * xi - 1)])


def p2_basis_derivative(xi: np.ndarray) -> np.ndarray:
    """d/dxi of :func:`p2_basis`; shape (3, len(xi))."""
    xi = np.asarray(xi, dtype=float)
    return np.array([4 * xi - 3, 4 - 8 * xi, 4 * xi - 1])


@dataclass(frozen=True, eq=False)
class BottomLine:
    """Sorted P2 nodes r[0] = 0 < ... < r[N-1] = Rout of the slab's bottom boundary.

    Attributes:
        r: node radii, shape (N,), N = 2E + 1; even indices are mesh vertices.
        planar: True for the 2-D Cartesian cell (weight 1 instead of r, see ``weight``).
    """

    r: np.ndarray
    planar: bool = False

    def __post_init__(self):
        r = np.asarray(self.r, dtype=float)
        if r.ndim != 1 or r.size < 3 or r.size % 2 == 0:
            raise ValueError(f"bottom line needs 2E+1 >= 3 sorted P2 nodes, got {r.size}")
        if np.any(np.diff(r) <= 0):
            raise ValueError("bottom line nodes must be strictly increasing")
        mid = 0.5 * (r[:-1:2] + r[2::2])
        if not np.allclose(r[1::2], mid, rtol=0, atol=1e-10 * max(1.0, r[-1])):
            raise ValueError("odd bottom nodes must be the midpoints of the P2 edges")
        object.__setattr__(self, "r", r)

    # -- geometry -------------------------------------------------------------------------
    @property
    def num_nodes(self) -> int:
        return self.r.size

    @property
    def num_elements(self) -> int:
        return (self.r.size - 1) // 2

    @property
    def Rout(self) -> float:
        return float(self.r[-1])

    @cached_property
    def vertices(self) -> np.ndarray:
        return self.r[::2]

    @cached_property
    def sizes(self) -> np.ndarray:
        return np.diff(self.vertices)

    def locate(self, R: float) -> int:
        """Index of the element with vertices[e] <= R < vertices[e+1] (last element at Rout)."""
        e = int(np.searchsorted(self.vertices, R, side="right")) - 1
        return min(max(e, 0), self.num_elements - 1)

    def weight(self, r: np.ndarray) -> np.ndarray:
        """Geometric weight of the integrals: r for the axisymmetric cell, 1 for the planar one."""
        r = np.asarray(r, dtype=float)
        return np.ones_like(r) if self.planar else r

    # -- evaluation -----------------------------------------------------------------------
    def reference_coordinate(self, e: int, r: np.ndarray) -> np.ndarray:
        return (np.asarray(r, dtype=float) - self.vertices[e]) / self.sizes[e]

    def evaluate(self, values: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The P2 interpolant of nodal ``values`` at the points ``r``."""
        r = np.atleast_1d(np.asarray(r, dtype=float))
        e = np.clip(np.searchsorted(self.vertices, r, side="right") - 1, 0, self.num_elements - 1)
        xi = (r - self.vertices[e]) / self.sizes[e]
        phi = p2_basis(xi)
        idx = 2 * e[None, :] + np.arange(3)[:, None]
        return np.sum(np.asarray(values)[idx] * phi, axis=0)

    def element_quadrature(
        self, e: int, n: int, a: float | None = None, b: float | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gauss points in [a, b] within element e: (r_q, w_q, xi_q); default the whole element.

        Cutting an element at a point R (the bubble front) is just a=R or b=R.
        """
        lo = self.vertices[e] if a is None else a
        hi = self.vertices[e + 1] if b is None else b
        rq, wq = gauss_legendre(n, lo, hi)
        return rq, wq, self.reference_coordinate(e, rq)

    # -- assembly -------------------------------------------------------------------------
    @cached_property
    def mass_matrix(self) -> sp.csr_matrix:
        """M_ij = integral of phi_i phi_j weight dr over [0, Rout] (exact: 4-point Gauss)."""
        rows, cols, vals = [], [], []
        for e in range(self.num_elements):
            rq, wq, xi = self.element_quadrature(e, EXACT_POINTS)
            phi = p2_basis(xi)
            local = (phi * (wq * self.weight(rq))) @ phi.T
            idx = np.arange(2 * e, 2 * e + 3)
            rows.append(np.repeat(idx, 3))
            cols.append(np.tile(idx, 3))
            vals.append(local.ravel())
        n = self.num_nodes
        return sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
        )

    def load_from_function(
        self, p: Callable[[np.ndarray], np.ndarray], points_per_element: int = 8
    ) -> np.ndarray:
        """F_i = integral of p(r) phi_i(r) weight(r) dr, by Gauss quadrature of the callable."""
        F = np.zeros(self.num_nodes)
        for e in range(self.num_elements):
            rq, wq, xi = self.element_quadrature(e, points_per_element)
            F[2 * e : 2 * e + 3] += p2_basis(xi) @ (wq * self.weight(rq) * p(rq))
        return F

    def integrate(self, values: np.ndarray, points_per_element: int = 3) -> float:
        """Integral of the P2 interpolant of ``values`` times the weight over [0, Rout]."""
        total = 0.0
        for e in range(self.num_elements):
            rq, wq, xi = self.element_quadrature(e, points_per_element)
            total += float(np.dot(wq * self.weight(rq), values[2 * e : 2 * e + 3] @ p2_basis(xi)))
        return total
