"""The film residual's derivatives: J_w = d(residual)/d(w_h) (sparse plus suffix terms)
and D = d(residual)/d(y) (dense), as a part of :class:`femcell.physics.film.Film`."""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp

from .closure import ClosureRows
from .film_parts import FrontPoint, QuadratureFields, SingularPart
from .singular import surface_shape, surface_shape_derivative, surface_shape_drho_c
from .singular_moments import tail_moments
from .state import Scalars

__all__ = ["FilmJacobian"]


class FilmJacobian:
    """The Jacobian blocks of :class:`~femcell.physics.film.Film` (which this class is a
    base of: the methods read the film's quadrature, layout and step)."""

    def _ode_coefficients(self, fields: QuadratureFields) -> tuple[np.ndarray, np.ndarray]:
        """(A1, A2), (E, 2, nq): d(ODE row)/d(sigma) and -d(ODE row)/d(b) per quadrature
        point (both Jacobian blocks ask for them: kept for the last fields; read only)."""
        if self._coefficients is not None and self._coefficients[0] is fields:
            return self._coefficients[1]
        coefficients = self._ode_coefficients_of(fields)
        self._coefficients = (fields, coefficients)
        return coefficients

    def _ode_coefficients_of(self, fields: QuadratureFields) -> tuple[np.ndarray, np.ndarray]:
        wt = self.wq[:, None, :] * self.tau[None]
        A1 = wt / (self.omega_q * fields.b**3)[:, None, :]
        A2 = (
            3
            * self.wq[:, None, :]
            * self.tau[None]
            * (fields.sigma / (self.omega_q * fields.b**4))[:, None]
        )
        return A1, A2

    def jacobian_w(self, fields: QuadratureFields, point: FrontPoint, rows: ClosureRows):
        """d(residual)/d(w_h) as (Jw_sparse, suffix_rows, suffix_start, suffix_coef), see
        :class:`FilmEvaluation`."""
        N, E = self.N, self.line.num_elements
        A1, A2 = self._ode_coefficients(fields)
        rate_scale = 0.0 if self.quasi_steady else 1.0 / self.dt  # d(d psi/dt)/d psi
        elements = np.arange(E)
        vals = []  # per row, three values on the nodes of one element
        for k in range(2):
            # local: A1 P / dt (psi) - A2 phi (b)
            loc = -np.einsum("eq,iq->ei", A2[:, k], self.phi)
            if not self.quasi_steady:
                loc += np.einsum("eq,eqi->ei", A1[:, k], self.P) / self.dt
            vals.append(loc)
        vals = [np.stack(vals, axis=1).reshape(-1, 3)]  # row 2e + k: element e, test k
        suffix_rows = [self.node_rows[:, 0], self.node_rows[:, 1]]
        suffix_start = [elements + 1, elements + 1]
        suffix_coef = [A1[:, k].sum(axis=1) * rate_scale for k in range(2)]
        # closure rows: through b(R) (local) and sigma(R) (local part + suffix)
        scale = point.dsigma_dpsi
        for row, (db, dsig) in enumerate(zip(rows.d_bR, rows.d_sigmaR)):
            vals.append((db * point.phi + dsig * scale * point.part)[None])
            if dsig != 0.0 and scale:
                suffix_rows.append(np.array([N + row]))
                suffix_start.append(np.array([point.ec + 1]))
                suffix_coef.append(np.array([dsig * scale]))
        if self.book_gap_volume and scale:  # the law row through gap_rate = d psi(0)/dt
            (law_rows,) = np.nonzero(rows.d_gap_rate)
            if np.any(rows.d_sigmaR[law_rows] != 0.0):  # one suffix term per row (jw_apply)
                raise ValueError("a closure row depends on both sigma(R) and the gap rate")
            suffix_rows.append(N + law_rows)
            suffix_start.append(np.zeros(law_rows.size, dtype=int))
            suffix_coef.append(rows.d_gap_rate[law_rows] * scale)
        return (
            self._jw_matrix(np.concatenate(vals), point.nodes),
            np.concatenate(suffix_rows),
            np.concatenate(suffix_start),
            np.concatenate(suffix_coef),
        )

    def _jw_matrix(self, vals: np.ndarray, front_nodes: np.ndarray) -> sp.csr_matrix:
        """The sparse part of J_w from three values per row: rows 0..2E-1 on their element's
        nodes, no entry in the outlet row N-1, the closure rows on the cut element's nodes.
        No two values share a place, so this is the canonical CSR that the COO triplets give,
        built directly (scipy's conversion cost more than the values)."""
        N, n_closure = self.N, vals.shape[0] - (self.N - 1)
        counts = np.zeros(self.size, dtype=np.int32)
        counts[: N - 1] = 3
        counts[N : N + n_closure] = 3
        indptr = np.zeros(self.size + 1, dtype=np.int32)
        indptr[1:] = np.cumsum(counts)
        indices = np.concatenate([self._ode_columns, np.tile(front_nodes, n_closure)])
        return sp.csr_matrix((vals.ravel(), indices.astype(np.int32), indptr), shape=(self.size, N))

    @cached_property
    def _ode_columns(self) -> np.ndarray:
        """Column indices of the ODE rows 2e, 2e+1: the nodes of element e, twice."""
        return np.repeat(self.nodes, 2, axis=0).ravel()

    def jacobian_y(
        self, fields: QuadratureFields, point: FrontPoint, rows: ClosureRows, s: Scalars
    ) -> np.ndarray:
        """D = d(residual)/d(y), dense (size x size)."""
        N, layout = self.N, self.layout
        A1, A2 = self._ode_coefficients(fields)
        D = np.zeros((self.size, self.size))
        iR, iQ, iDP = (layout.index(name) for name in ("R", "Q", "dp"))
        for k in range(2):
            r_k = self.node_rows[:, k]
            D[np.repeat(r_k, 3), self.nodes.ravel()] += self.K[:, k].ravel()
            D[r_k, iQ] = A1[:, k].sum(axis=1)  # d f / d Q = 1 / (omega b^3)
        D[N - 1, N - 1] = 1.0
        if fields.singular is not None:
            db_ddp, dpsi_ddp, db_dR, dpsi_dR = self._singular_derivatives(fields.singular, s)
            rate_scale = 0.0 if self.quasi_steady else 1.0 / self.dt
            for k in range(2):
                r_k = self.node_rows[:, k]
                c1, c2 = A1[:, k], A2[:, k]
                D[r_k, iDP] += np.sum(c1 * dpsi_ddp * rate_scale - c2 * db_ddp, axis=1)
                D[r_k, iR] += np.sum(c1 * dpsi_dR * rate_scale - c2 * db_dR, axis=1)
        # closure rows: explicit scalar derivatives plus the chain rule through the front
        # values p(R+) (nodes of the cut element, R), b(R) (R) and sigma(R) (Q, R, dp)
        fv = point.values
        D[N:, point.nodes] += np.outer(rows.d_pR, point.phi)
        D[N:, layout.scalar_slice] += rows.d_scalars
        D[N:, iR] += rows.d_pR * fv.dp_dR + rows.d_bR * fv.db_dR + rows.d_sigmaR * fv.dsigma_dR
        D[N:, iQ] += rows.d_sigmaR
        D[N:, iDP] += rows.d_sigmaR * fv.dsigma_ddp
        return D

    def _singular_derivatives(self, sing: SingularPart, s: Scalars):
        """d b / d dp, d psi / d dp, d b / d R, d psi / d R at the quadrature points, through
        the subtracted singular part dp g(r - R; rho_c(R))."""
        x, rho_c, drho, dp = sing.x, sing.rho_c, sing.drho, s.dp
        db_dR = -dp * surface_shape_derivative(x, rho_c)
        if drho:
            db_dR = db_dR + dp * drho * surface_shape_drho_c(x, rho_c)
        dpsi_dR = dp * self._dS_dR(s.R, rho_c, drho)
        return sing.g, sing.S, db_dR, dpsi_dR

    def _dS_dR(self, R, rho_c, drho):
        """d/dR of S(r_q; R) = int_{r_q}^inf g(s - R; rho_c(R)) omega(s) ds at fixed r_q:
        the moving lower limit (in x = s - R), omega' inside, and the rho_c(R) dependence."""
        x = self.rq - R
        out = surface_shape(x, rho_c) * self.omega_q
        if self.flux_weight.slope:
            out += tail_moments(x, rho_c)[0]  # int_x^rho_c g: omega' = 1 inside
        if drho:
            out += drho * self.singular_psi(self.rq, R, rho_c, "drho")
        return out
