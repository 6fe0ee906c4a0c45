"""The linearised coupled problem of azimuthal mode n about an axisymmetric base state.

Perturb the base by b~(r) cos(n theta), p~(r) cos(n theta), a front R + zeta cos(n theta) and
the scalars' cos(n theta) amplitudes (Rdot~ = d zeta/dt, p_b~, the outflow Q~, the jump dp~).
Unknowns x = (p~ at the N film nodes, zeta, Rdot~, p_b~, Q~, dp~): the film's own layout
(:class:`femcell.physics.state.StateLayout`). The deflection is the mode-n slab's response to
the perturbed load (:mod:`femcell.fem.slab_mode`), w~_h = C_n dload x + dp~ t_s + zeta dp
t_dR, plus the singular part moved with the front, dp~ g(r - R) + zeta dp dg/dR.

Equations (docs/theory/stability.md derives them). With psi~ = int_r^Rout w~ s ds and
Pi~ = int_r^Rout b^3 p~ / s ds, the integrated lubrication equation of mode n reads

    d p~/dr + (Q~ + d_t psi~ + n^2 Pi~) / (r b^3) - 3 sigma b~ / (r b^4) = 0

(Petrov-Galerkin on every element as the film does; n^2 Pi~ is what the azimuthal flux adds
to the axisymmetric linearisation), p~(Rout) = 0, and at the front, with the gap b_f and its
co-moving perturbation db_f = w~_h(R) + w_h'(R) zeta,

    p~(R) + p'(R+) zeta - p_b~ + dp~ = 0
    dp~ + 2 Gamma (1 + f2) db_f / b_f^2 - 2 Gamma f2' Rdot~ / b_f - H (n^2 - 1) zeta / R^2 = 0
    Q~ + d_t psi~(R) + n^2 Pi~(R) + f1 Rdot R db_f - (R db_f/dt + b_f (1 - f1) Rdot) zeta
        - R b_f (1 - f1 - Rdot f1') Rdot~ = 0
    Rdot~ = d zeta / dt,

and the injection law (n = 0) or p_b~ = 0 (n >= 1: the bubble pressure is uniform).

Frame. Near the front the base is a travelling structure (log-singular in slope with surface
tension). Time derivatives are taken in the frame moving with the front, d_t|_r psi~ =
d_t|_xi psi~ + Rdot r w~, so the operator is K x + N d_t|_xi x = 0: the frozen-base growth
rate sigma_n solves K x = sigma (-N) x (:mod:`femcell.stability.eigen`), and along a run the same
operator is stepped in that frame (:mod:`femcell.stability.amplification`).

Only the physical part of the system matters: the rows of the liquid elements (from the cut
one on), the outlet and the closure, in the nodes from the cut element on
(:func:`physical_indices`); the film's continuation of p into the gas feeds nothing back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fem.line import EXACT_POINTS, gauss_legendre, p2_basis
from ..physics.gas import ImposedFlux
from .base import BaseState, FrontData, SingularData, log_product_weights

__all__ = ["ModeOperator", "SlabResponse", "physical_indices", "psi_matrix"]

_PI_POINTS = 8  # Gauss points per (sub)interval of the Pi~ integrals


def psi_matrix(film) -> np.ndarray:
    """PsiQ (E nq x N): psi_h at the film quadrature points per unit nodal trace."""
    E, nq, N = film.line.num_elements, film.rq.shape[1], film.N
    suffix = film.suffix_apply(np.eye(N))  # (E+1, N)
    out = np.repeat(suffix[1:, None, :], nq, axis=1)  # (E, nq, N)
    for i in range(3):
        out[np.arange(E)[:, None], np.arange(nq)[None, :], film.nodes[:, i][:, None]] += film.P[
            :, :, i
        ]
    return out.reshape(E * nq, N)


@dataclass
class SlabResponse:
    """The mode-n slab seen from the film: the compliance C_n with its images at the quadrature
    points (Phi C_n, PsiQ C_n), and the singular forcing's responses per front (``singular``:
    R -> (t_s, t_dR), traces of A^-1 b_s(R) and A^-1 db_s/dR; None without a jump)."""

    C: np.ndarray
    PhiC: np.ndarray
    PsiC: np.ndarray
    Phi: object
    PsiQ: np.ndarray
    singular: object = None
    #: R -> trace of the response to the gas-side load vector (int_0^R phi_i r dr); None: C
    #: has every column. With it C may hold only the columns of the liquid nodes.
    gas: object = None

    @classmethod
    def of(cls, film, C: np.ndarray, singular=None, gas=None) -> SlabResponse:
        PsiQ = psi_matrix(film)
        return cls(C, film.Phi @ C, PsiQ @ C, film.Phi, PsiQ, singular, gas)


def physical_indices(film, ec: int) -> np.ndarray:
    """Rows and columns of the physical part (module docstring): nodes and ODE rows from the
    cut element ec on, the outlet, the five scalars."""
    N = film.N
    return np.concatenate([np.arange(2 * ec, N), np.arange(N, N + 5)])


class ModeOperator:
    """K and N of mode ``n`` about base states on one film line (module docstring).

    Args:
        film: the base model's :class:`~femcell.physics.film.Film` (its line and quadrature).
        n: the azimuthal mode.
        Gamma, C, H: the front parameters of the scene.
        law: the injection law (used by n = 0 only).
        response: the mode-n slab (:class:`SlabResponse`), None for the rigid cell (w = 0).
    """

    def __init__(self, film, n: int, Gamma: float, C: float, H: float, law, response=None):
        self.film, self.n = film, int(n)
        self.Gamma, self.C, self.H, self.law = Gamma, C, H, law
        self.response = response
        self.N = film.N
        self.size = film.N + 5
        self.iR, self.iRd, self.ipb, self.iQ, self.idp = range(self.N, self.N + 5)

    frame_reach: float | None = None  # None: the whole film moves with the front

    def frame(self, x: np.ndarray) -> np.ndarray:
        """U(r) / Rdot of the frame the time derivative is taken in, at x = r - R."""
        if self.frame_reach is None:
            return np.ones_like(x)
        a = self.frame_reach
        s = np.clip((x - a) / a, 0.0, 1.0)
        return 1.0 - s**3 * (10 - 15 * s + 6 * s**2)

    # -- the perturbed deflection and its integrals ---------------------------------------
    def deflection_maps(self, p: np.ndarray, s):
        """(W_h, b~_q, psi~_q) as matrices on x about the state (p, s): the finite-element
        trace at the nodes, the full gap perturbation and psi~ at the quadrature points
        (singular parts included)."""
        film, size = self.film, self.size
        nq_all = film.rq.size
        Wh = np.zeros((self.N, size))
        Bq, Sq = np.zeros((nq_all, size)), np.zeros((nq_all, size))
        if self.response is not None:
            rsp, dload = self.response, film.dload(p, s)
            if rsp.gas is not None:  # the gas side's columns by their own solve
                gas_load = dload[:, self.ipb].toarray().ravel()
                dload = dload.tolil()
                dload[:, [self.ipb, self.idp]] = 0.0
                dload = dload.tocsr()
            Wh = (dload.T @ rsp.C.T).T
            Bq = (dload.T @ rsp.PhiC.T).T
            Sq = (dload.T @ rsp.PsiC.T).T
            if rsp.gas is not None:
                t_gas = rsp.gas(s.R, gas_load)
                sign = [(self.ipb, 1.0)] + ([(self.idp, -1.0)] if film.subtract else [])
                for col, c in sign:
                    Wh[:, col] += c * t_gas
                    Bq[:, col] += c * (rsp.Phi @ t_gas)
                    Sq[:, col] += c * (rsp.PsiQ @ t_gas)
            if rsp.singular is not None and s.dp != 0.0:
                t_s, t_dR = rsp.singular(s.R)
                for col, t in ((self.idp, t_s), (self.iR, s.dp * t_dR)):
                    Wh[:, col] += t
                    Bq[:, col] += rsp.Phi @ t
                    Sq[:, col] += rsp.PsiQ @ t
        if film.subtract and s.dp != 0.0:
            sing = SingularData.at(film, s.R, film.rq.ravel())
            Bq[:, self.idp] += sing.g
            Bq[:, self.iR] += s.dp * sing.dg_dR
            Sq[:, self.idp] += sing.S
            Sq[:, self.iR] += s.dp * sing.dS_dR
        return Wh, Bq, Sq

    def psi_row(self, Wh: np.ndarray, s, r0: float) -> np.ndarray:
        """psi~(r0) at a fixed point r0 as a row on x, about the state with scalars s whose
        trace map is Wh: the finite-element part plus the singular part of that state."""
        film, line = self.film, self.film.line
        e = line.locate(r0)
        rr, ww, xx = line.element_quadrature(e, EXACT_POINTS, a=r0)
        part = p2_basis(xx) @ (ww * film.flux_weight(rr))
        row = part @ Wh[film.nodes[e]] + film.suffix_apply(Wh)[e + 1]
        if film.subtract and s.dp != 0.0:
            sing = SingularData.at(film, s.R, np.array([r0]))
            row[self.idp] += sing.S[0]
            row[self.iR] += s.dp * sing.dS_dR[0]
        return row

    def base_gap(self, base: BaseState, r: np.ndarray) -> np.ndarray:
        """The full base gap b = 1 + w_h + dp g(r - R) at points r."""
        film, s = self.film, base.scalars
        b = 1.0 + film.line.evaluate(base.w, np.ravel(r)).reshape(np.shape(r))
        if film.subtract and s.dp != 0.0:
            b = b + s.dp * SingularData.at(film, s.R, np.ravel(r)).g.reshape(np.shape(r))
        return b

    def pi_matrices(self, base: BaseState, a: float) -> tuple[np.ndarray, np.ndarray]:
        """(Pi~ at the quadrature points (E nq x N), Pi~(a) as a row): int_r^Rout b^3 p~ / s."""
        film, line, E = self.film, self.film.line, self.film.line.num_elements
        N, nq = self.N, film.rq.shape[1]

        def integrals(lo, hi):  # int_lo^hi b^3 phi_i / s on the element of each interval
            x, wx = gauss_legendre(_PI_POINTS, 0.0, 1.0)
            pts = lo[..., None] + (hi - lo)[..., None] * x
            weights = (hi - lo)[..., None] * wx * self.base_gap(base, pts) ** 3 / pts
            return pts, weights

        full_pts, full_w = integrals(line.vertices[:-1], line.vertices[1:])
        elem = np.zeros((E, N))
        xi = (full_pts - line.vertices[:-1, None]) / line.sizes[:, None]
        local = np.einsum("iep,ep->ei", p2_basis(xi.ravel()).reshape(3, E, -1), full_w)
        elem[np.arange(E)[:, None], film.nodes] = local
        suffix = np.zeros((E + 1, N))
        suffix[:-1] = np.cumsum(elem[::-1], axis=0)[::-1]
        hi = np.broadcast_to(line.vertices[1:, None], film.rq.shape)
        pts, wts = integrals(film.rq, hi)
        xi = (pts - line.vertices[:-1, None, None]) / line.sizes[:, None, None]
        part = np.einsum("ieqp,eqp->eqi", p2_basis(xi.ravel()).reshape(3, E, nq, -1), wts)
        Pq = np.repeat(suffix[1:, None, :], nq, axis=1)
        Pq[np.arange(E)[:, None, None], np.arange(nq)[None, :, None], film.nodes[:, None, :]] += (
            part
        )
        ec = line.locate(a)
        pa, wa = integrals(np.array([a]), np.array([line.vertices[ec + 1]]))
        row = suffix[ec + 1].copy()
        row[film.nodes[ec]] += p2_basis(line.reference_coordinate(ec, pa[0])) @ wa[0]
        return Pq.reshape(E * nq, N), row

    # -- the operator -------------------------------------------------------------------------
    def matrices(self, base: BaseState) -> tuple[np.ndarray, np.ndarray]:
        """(K, N), both (N + 5) x (N + 5): K x + N d_t|_xi x = 0 (module docstring)."""
        film, n, size = self.film, self.n, self.size
        front = FrontData.of(film, base, self.C)
        Wh, Bq, Sq = self.deflection_maps(base.p, base.scalars)
        Pq, Pi_R = self.pi_matrices(base, base.R)
        K, Nm = np.zeros((size, size)), np.zeros((size, size))
        self._ode_rows(K, Nm, base, Bq, Sq, Pq)
        K[self.N - 1, self.N - 1] = 1.0  # p~(Rout) = 0
        db_f = front.phi @ Wh[front.nodes]
        db_f[self.iR] += front.dw_dr
        psi_R = self.psi_row(Wh, base.scalars, base.R)
        self._front_rows(K, Nm, base, front, db_f, psi_R, n * n * Pi_R)
        self._law_row(K, Nm, base)
        return K, Nm

    def _ode_rows(self, K, Nm, base, Bq, Sq, Pq) -> None:
        film, E = self.film, self.film.line.num_elements
        nq = film.rq.shape[1]
        b = self.base_gap(base, film.rq)
        wt = film.wq[:, None, :] * film.tau[None]  # (E, 2, nq)
        A1 = wt / (film.omega_q * b**3)[:, None, :]
        A2 = 3 * wt * (base.sigma / (film.omega_q * b**4))[:, None, :]
        frame = self.frame(film.rq.ravel() - base.R)[:, None]  # the frame's speed / Rdot
        advect = frame * base.Rdot * film.omega_q.ravel()[:, None] * Bq  # U r b~
        flux = advect + self.n**2 * np.pad(Pq, ((0, 0), (0, 5)))
        rows = film.node_rows  # (E, 2)
        if film.subtract and base.scalars.dp != 0.0:  # the front's log singularity, integrated
            c = frame.reshape(b.shape) * base.Rdot / b**3 - 3 * base.sigma / (film.omega_q * b**4)
            for e, (omega, P) in log_product_weights(film, base.R).items():
                K[rows[e], self.iR] += base.scalars.dp * ((omega - P) @ c[e])
        for k in range(2):
            a1, a2 = A1[:, k, :], A2[:, k, :]
            block = np.einsum("eq,eqj->ej", a1, flux.reshape(E, nq, -1))
            block -= np.einsum("eq,eqj->ej", a2, Bq.reshape(E, nq, -1))
            K[rows[:, k]] += block
            K[rows[:, k][:, None], film.nodes] += film.K[:, k, :]
            K[rows[:, k], self.iQ] += a1.sum(axis=1)
            Nm[rows[:, k]] += np.einsum("eq,eqj->ej", a1, Sq.reshape(E, nq, -1))

    def _front_rows(self, K, Nm, base, front, db_f, psi_R, n2_pi_R) -> None:
        N, n, s = self.N, self.n, base.scalars
        R, Rdot, bf = s.R, s.Rdot, front.b
        jump, value, kinematic, stencil = N, N + 1, N + 2, N + 3
        K[jump, front.nodes] += front.phi
        K[jump, self.iR] += front.dp_dr
        K[jump, self.ipb] -= 1.0
        K[jump, self.idp] += 1.0
        G = self.Gamma
        K[value] += 2 * G * (1 + front.f2) / bf**2 * db_f
        K[value, self.idp] += 1.0
        K[value, self.iRd] -= 2 * G * front.df2 / bf
        K[value, self.iR] -= self.H * (n * n - 1) / R**2
        g1 = 1.0 - front.f1 - Rdot * front.df1
        K[kinematic] += front.f1 * Rdot * R * db_f
        K[kinematic, :N] += n2_pi_R
        K[kinematic, self.iQ] += 1.0
        K[kinematic, self.iR] -= R * base.front_gap_rate + bf * (1 - front.f1) * Rdot
        K[kinematic, self.iRd] -= R * bf * g1
        Nm[kinematic] += psi_R
        K[stencil, self.iRd] = 1.0
        Nm[stencil, self.iR] = -1.0

    def _law_row(self, K, Nm, base) -> None:
        row = self.N + 4
        if self.n != 0:
            K[row, self.ipb] = 1.0  # the bubble pressure is uniform: no cos(n theta) part
            return
        K[row, self.iQ] = 1.0
        law = self.law
        if isinstance(law, ImposedFlux) or not law.compressible:
            return
        # Q = Q_imposed + d/dt [V_u(t) / s(p_b)], s = 1 + p_b / p_a, linearised in p_b
        s, Vu = 1.0 + base.scalars.p_b / law.p_a, law.uncompressed_volume(base.t)
        K[row, self.ipb] = law.Q_u / (law.p_a * s * s) - 2 * Vu * base.p_b_rate / (
            law.p_a**2 * s**3
        )
        Nm[row, self.ipb] = Vu / (law.p_a * s * s)
