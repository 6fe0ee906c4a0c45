"""The mode-n amplitude integrated along the base run: the cumulative amplification.

The linearised problem is stepped on the base run's own steps by backward Euler in the lab
frame, each step the derivative of the film's nonlinear backward-Euler step
(:mod:`femcell.physics.film`, the closures of :mod:`femcell.physics.front`) with respect to
the new state and to the previous one,

    J_new x_{k+1} + J_old x_k = 0,

so for n = 0 it is exactly what the nonlinear solver does to a small perturbation (tested by
finite differences). J_new is the film's Newton Jacobian with the slab eliminated (the Schur
form of :mod:`femcell.coupling.solvers`) on the mode-n compliance, plus what the mode adds:
n^2 Pi~ in the flux of the film rows and of the kinematic condition, the curvature
H (n^2 - 1) / R^2 instead of -H / R^2, and p_b~ = 0 for n >= 1. J_old carries the previous
state through psi_prev (film rows), the swept volume (kinematic row: only psi_prev at the old
front and the old front itself remain), the time stencil and the law's p_b_prev.

Unlike the frozen-base rate (:mod:`femcell.stability.linearised`) nothing is frozen here: the
base evolves under the perturbation, transients of the film decay or grow, and the amplitude
ln(zeta(t) / zeta(t0)) is what a small perturbation present at t0 actually does.
"""

from __future__ import annotations

import numpy as np

from ..physics.front import film_factor
from ..physics.gas import Step
from ..physics.state import CoupledState, Scalars
from .base import BaseState
from .linearised import ModeOperator

__all__ = ["LinearStep", "amplify", "interpolate", "substeps"]


class LinearStep:
    """J_new and the J_old of one step of mode n (module docstring), backward Euler or, with
    the state before the previous one, variable-step BDF2 (the film's own stencils).

    Args:
        model: the base model (its film; its coupled problem for J_w).
        operator: the mode-n :class:`~femcell.stability.linearised.ModeOperator` on that film.
    """

    def __init__(self, model, operator: ModeOperator):
        self.model, self.op = model, operator
        self.film = model.film

    def matrices(self, previous: list[CoupledState], state: CoupledState, dt: float):
        """(J_new, [J_old per previous state]) of the step to ``state`` of size dt from
        ``previous`` (newest first: one state backward Euler, two BDF2)."""
        film, op = self.film, self.op
        film.begin_step(previous[0], dt, previous[1] if len(previous) > 1 else None)
        ev = film.evaluate(state.w, film.layout.vector(state), jacobian=True)
        s = state.scalars
        J_new = ev.D.copy()
        if op.response is not None:
            Wh, _, _ = op.deflection_maps(state.p, s)
            J_new += self.model.problem.layout.jw_apply(ev, Wh)
        sigma = film.quadrature_fields(state.w, s, film.vertex_psi(state.w)).sigma
        self._mode_terms(J_new, BaseState(state.t, state.w, state.p, s, sigma))
        stencil = film.stencil
        weights = [c / stencil.dt_eff for c in stencil.weights]
        J_old = [self._old(prev, state, c) for prev, c in zip(previous, weights)]
        if op.n == 0 and op.law.compressible:
            for J, slope in zip(J_old, _law_slopes(op.law, state, previous, dt)):
                J[op.N + 4, op.ipb] = slope
        return J_new, J_old

    def _mode_terms(self, J: np.ndarray, base: BaseState) -> None:
        """What mode n adds to the axisymmetric Jacobian (module docstring)."""
        op, film, n = self.op, self.film, self.op.n
        if n == 0:
            return
        E, nq = film.line.num_elements, film.rq.shape[1]
        b = op.base_gap(base, film.rq)
        A1 = film.wq[:, None, :] * film.tau[None] / (film.omega_q * b**3)[:, None, :]
        Pq, Pi_R = op.pi_matrices(base, base.R)
        for k in range(2):
            J[film.node_rows[:, k], : op.N] += (
                n * n * np.einsum("eq,eqj->ej", A1[:, k, :], Pq.reshape(E, nq, -1))
            )
        J[op.N + 2, : op.N] += n * n * Pi_R  # the flux sigma(R) of the kinematic row
        J[op.N + 1, op.iR] -= op.H * n * n / base.R**2  # H (n^2 - 1) / R^2, not -H / R^2
        J[op.N + 4] = 0.0
        J[op.N + 4, op.ipb] = 1.0

    def _old(self, prev: CoupledState, state: CoupledState, c: float) -> np.ndarray:
        """The derivative of the step's residual with respect to one previous state, whose
        stencil weight over dt_eff is c: through psi_prev in the film rows, psi_prev and the
        area at the old front in the kinematic row (psi_prev at the new front cancels), and
        the time stencil of R. (The law's p_b_prev: :func:`_law_slopes`.)"""
        film, op = self.film, self.op
        J = np.zeros((op.size, op.size))
        Wh_prev, _, Sq_prev = op.deflection_maps(prev.p, prev.scalars)
        E, nq = film.line.num_elements, film.rq.shape[1]
        b = 1.0 + film.deflection(state.w, state.scalars, film.rq.ravel()).reshape(film.rq.shape)
        A1 = film.wq[:, None, :] * film.tau[None] / (film.omega_q * b**3)[:, None, :]
        for k in range(2):
            J[film.node_rows[:, k]] -= c * np.einsum(
                "eq,eqj->ej", A1[:, k, :], Sq_prev.reshape(E, nq, -1)
            )
        R0 = prev.R
        b_old = 1.0 + float(film.line.evaluate(prev.w, np.array([R0]))[0])
        bR = 1.0 + float(film.line.evaluate(state.w, np.array([state.R]))[0])
        f1 = film_factor(op.C * state.Rdot)[0]
        J[op.N + 2] -= c * op.psi_row(Wh_prev, prev.scalars, R0)
        J[op.N + 2, op.iR] += c * R0 * (b_old - f1 * bR)
        J[op.N + 3, op.iR] = c  # Rdot - (R - sum c_k R_k) / dt_eff
        return J


def _law_slopes(law, state: CoupledState, previous: list[CoupledState], dt: float) -> list:
    """d G / d p_b of each previous state in the law's residual (central differences)."""
    out = []
    for j, prev in enumerate(previous):
        h = 1e-6 * max(1.0, abs(prev.p_b))

        def G(pb: float, j=j) -> float:
            p = [x.p_b for x in previous]
            p[j] = pb
            older = {} if len(previous) < 2 else dict(t_older=previous[1].t, p_b_older=p[1])
            return law.residual(state.Q, state.p_b, Step(previous[0].t, dt, p[0], **older))[0]

        out.append((G(prev.p_b + h) - G(prev.p_b - h)) / (2 * h))
    return out


def interpolate(a: CoupledState, b: CoupledState, t: float) -> CoupledState:
    """The state linearly interpolated between two states of the base run at time t."""
    theta = (t - a.t) / (b.t - a.t)
    mix = lambda u, v: (1 - theta) * u + theta * v  # noqa: E731
    scalars = Scalars.from_array(mix(a.scalars.to_array(), b.scalars.to_array()))
    return CoupledState(t=t, p=mix(a.p, b.p), scalars=scalars, w=mix(a.w, b.w))


def substeps(path: list[CoupledState], rate, max_growth: float) -> list[CoupledState]:
    """The base path with interpolated states inserted so that rate(state) * dt stays below
    ``max_growth`` on every step (the perturbation's growth per step, for the stepper's
    accuracy)."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        m = max(1, int(np.ceil(abs(rate(b)) * (b.t - a.t) / max_growth)))
        out += [interpolate(a, b, a.t + (b.t - a.t) * (i + 1) / m) for i in range(m - 1)]
        out.append(b)
    return out


def amplify(step: LinearStep, path: list[CoupledState], x0: np.ndarray) -> np.ndarray:
    """ln|zeta| at each state of ``path`` (the first is t0, where x = x0 and zeta != 0): the
    linearised problem stepped from state to state, backward Euler first, then BDF2."""
    iR = step.op.iR
    x = np.array(x0, dtype=float)
    if x[iR] == 0.0:
        raise ValueError("amplify: the initial perturbation has no front displacement")
    xs, out, log_scale = [x / abs(x[iR])], [0.0], 0.0
    for k in range(1, len(path)):
        previous = [path[k - 1]] if k == 1 else [path[k - 1], path[k - 2]]
        J_new, J_old = step.matrices(previous, path[k], path[k].t - path[k - 1].t)
        rhs = -sum(J @ xp for J, xp in zip(J_old, xs[::-1]))
        x = np.linalg.solve(J_new, rhs)
        scale = abs(x[iR])
        log_scale += np.log(scale)
        xs = [xs[-1] / scale, x / scale]  # keep the last two, normalised alike
        out.append(log_scale)
    return np.array(out)
