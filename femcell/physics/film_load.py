"""The film pressure's load on the slab: nodal loads of the continuous pressure, with the
element containing the front R cut at R, and their derivative in the film unknowns."""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp

from ..fem.line import EXACT_POINTS, BottomLine, p2_basis
from .state import Scalars, StateLayout, scalar_index

__all__ = ["SlabLoad"]


class _MassPattern:
    """d(load)/d(y) = [M_p | scalar columns] as a CSR matrix, built without scipy's COO
    conversion and stacking (they cost more than everything else in the derivative).

    The result is the canonical CSR that ``hstack([coo(masses), csr(scal)]).tocsr()`` gives:
    the element blocks' entries summed where elements share a vertex (first element's entry
    plus the next one's) in column order, then each row's nonzero scalar columns; the same
    numbers in the same places, so every product with it is unchanged.
    """

    def __init__(self, elems: np.ndarray, N: int):
        rows = np.repeat(elems, 3, axis=1).ravel()
        cols = np.tile(elems, (1, 3)).ravel()
        order = np.lexsort((cols, rows))  # stable: of two equal entries the first comes first
        r, c = rows[order], cols[order]
        first = np.ones(r.size, dtype=bool)
        first[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
        slot = np.cumsum(first) - 1
        self.N = N
        self.source = order[first]  # entry of the element blocks each stored value starts from
        self.shared_slot, self.shared_source = slot[~first], order[~first]
        self.rows, self.cols = r[first], c[first]
        self.row_counts = np.bincount(self.rows, minlength=N)
        starts = np.zeros(N + 1, dtype=np.int64)
        starts[1:] = np.cumsum(self.row_counts)
        self.offset_in_row = np.arange(self.rows.size) - starts[self.rows]

    def matrix(self, block_values: np.ndarray, scal: np.ndarray) -> sp.csr_matrix:
        data_p = block_values[self.source]
        data_p[self.shared_slot] += block_values[self.shared_source]
        srows, scols = np.nonzero(scal)  # row-major: sorted by row, then column
        s_counts = np.bincount(srows, minlength=self.N)
        indptr = np.zeros(self.N + 1, dtype=np.int32)
        indptr[1:] = np.cumsum(self.row_counts + s_counts)
        s_starts = np.zeros(self.N + 1, dtype=np.int64)
        s_starts[1:] = np.cumsum(s_counts)
        s_offset = np.arange(srows.size) - s_starts[srows]
        pos_p = indptr[self.rows] + self.offset_in_row
        pos_s = indptr[srows] + self.row_counts[srows] + s_offset
        nnz = int(indptr[-1])
        data, indices = np.empty(nnz), np.empty(nnz, dtype=np.int32)
        data[pos_p], indices[pos_p] = data_p, self.cols
        data[pos_s], indices[pos_s] = scal[srows, scols], self.N + scols
        return sp.csr_matrix((data, indices, indptr), shape=(self.N, self.N + scal.shape[1]))


class SlabLoad:
    """The load p_load = p_b - dp on [0, R] (p_b without the singular subtraction) and p_h on
    [R, Rout], integrated against the P2 basis with the slab's weight (r or 1).

    Args:
        line: the bottom line.
        nodes: the P2 nodes of each element (E, 3).
        layout: where the film unknowns sit in y.
        subtract: the step dp is carried by the singular subtraction (the gas side loads
            p_b - dp) or loaded directly (p_b).
    """

    def __init__(self, line: BottomLine, nodes: np.ndarray, layout: StateLayout, subtract: bool):
        self.line, self.nodes, self.layout, self.subtract = line, nodes, layout, subtract
        self.N = line.num_nodes
        self._cut_memo = None  # ((ec, R), parts) of the last cut element
        self._patterns: dict[int, _MassPattern] = {}  # sparsity of d(load)/dp per cut element

    def gas_load_pressure(self, s: Scalars) -> float:
        """The pressure loaded on [0, R]: p_b - dp with the singular subtraction, else p_b."""
        return s.p_b - (s.dp if self.subtract else 0.0)

    @cached_property
    def _element_data(self):
        """Per element: int phi_i weight and int phi_i phi_j weight (slab weight r or 1)."""
        line, E = self.line, self.line.num_elements
        vec, mass = np.zeros((E, 3)), np.zeros((E, 3, 3))
        for e in range(E):
            rr, ww, xx = line.element_quadrature(e, EXACT_POINTS)
            ph = p2_basis(xx)
            vec[e] = ph @ (ww * line.weight(rr))
            mass[e] = (ph * (ww * line.weight(rr))) @ ph.T
        return vec, mass

    def _cut_parts(self, ec, R):
        """Gas-side load vector and liquid-side mass (3 and 3x3) of the element cut at R
        (the load, its derivative and the gas vector all ask for them at the same R: the last
        front's are kept; the arrays are read, never written)."""
        key = (ec, R)
        if self._cut_memo is not None and self._cut_memo[0] == key:
            return self._cut_memo[1]
        parts = self._cut_parts_at(ec, R)
        self._cut_memo = (key, parts)
        return parts

    def _cut_parts_at(self, ec, R):
        line = self.line
        lo, hi = line.vertices[ec], line.vertices[ec + 1]
        gas, liq = np.zeros(3), np.zeros((3, 3))
        if R > lo:
            rr, ww, xx = line.element_quadrature(ec, EXACT_POINTS, b=R)
            gas = p2_basis(xx) @ (ww * line.weight(rr))
        if R < hi:
            rr, ww, xx = line.element_quadrature(ec, EXACT_POINTS, a=R)
            ph = p2_basis(xx)
            liq = (ph * (ww * line.weight(rr))) @ ph.T
        return gas, liq

    def _gas_vector(self, ec, R) -> np.ndarray:
        """int_0^R phi_i weight for every node."""
        vec, _ = self._element_data
        out = np.bincount(self.nodes[:ec].ravel(), vec[:ec].ravel(), minlength=self.N).astype(float)
        out[self.nodes[ec]] += self._cut_parts(ec, R)[0]
        return out

    def load(self, p: np.ndarray, s: Scalars) -> np.ndarray:
        """Nodal loads of the continuous pressure, int phi_i p_load weight, cut at R."""
        R = s.R
        ec = self.line.locate(R)
        _, mass = self._element_data
        liquid = self.nodes[ec + 1 :]
        local = np.einsum("eij,ej->ei", mass[ec + 1 :], p[liquid])
        out = np.bincount(liquid.ravel(), local.ravel(), minlength=self.N).astype(float)
        out[self.nodes[ec]] += self._cut_parts(ec, R)[1] @ p[self.nodes[ec]]
        return out + self.gas_load_pressure(s) * self._gas_vector(ec, R)

    def dload(self, p: np.ndarray, s: Scalars) -> sp.csr_matrix:
        """d(load)/d(y): the cut mass for p, the gas vector for p_b (and -dp), and d/dR."""
        ec, masses, scal = self.dload_blocks(p, s)
        return self._mass_pattern(ec).matrix(masses.ravel(), scal)

    def dload_blocks(self, p: np.ndarray, s: Scalars) -> tuple[int, np.ndarray, np.ndarray]:
        """The entries of :meth:`dload`: the cut element ec, the element mass blocks of the
        liquid side (cut element first, (E - ec, 3, 3), on ``nodes[ec:]``) and the dense
        scalar columns (N, num_scalars)."""
        R = s.R
        ec = self.line.locate(R)
        line, N = self.line, self.N
        _, mass = self._element_data
        masses = np.concatenate([self._cut_parts(ec, R)[1][None], mass[ec + 1 :]])
        gas = self._gas_vector(ec, R)
        phiR = p2_basis(line.reference_coordinate(ec, np.array([R])))[:, 0]
        nodes = self.nodes[ec]
        dR = np.zeros(N)
        weightR = float(line.weight(np.array([R]))[0])
        dR[nodes] = (self.gas_load_pressure(s) - phiR @ p[nodes]) * phiR * weightR
        scal = np.zeros((N, self.layout.num_scalars))
        scal[:, scalar_index("p_b")] = gas
        if self.subtract:
            scal[:, scalar_index("dp")] = -gas
        scal[:, scalar_index("R")] = dR
        return ec, masses, scal

    def _mass_pattern(self, ec: int) -> _MassPattern:
        """The sparsity of the cut mass with elements ec, ec+1, ... (built once per ec)."""
        if ec not in self._patterns:
            self._patterns[ec] = _MassPattern(self.nodes[ec:], self.N)
        return self._patterns[ec]
