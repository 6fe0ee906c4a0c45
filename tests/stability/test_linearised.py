"""The linearised problem of mode n: the rigid cell's exact growth rates (Paterson with the
outlet), n = 1 neutral as Rout -> inf, the eigen solvers, the mode-n blocks by differences,
and n = 0 as the finite-difference derivative of the nonlinear solver."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate

from femcell.config.toml_io import load_scene
from femcell.fem.line import BottomLine
from femcell.physics.film import Film
from femcell.physics.front import BubbleClosure, film_factor
from femcell.physics.gas import ImposedFlux
from femcell.physics.state import CoupledState, Scalars
from femcell.stability.amplification import LinearStep
from femcell.stability.base import rigid_base
from femcell.stability.eigen import eigenvalues, rightmost
from femcell.stability.full import ModeResponses, operator_for
from femcell.stability.linearised import ModeOperator, physical_indices
from femcell.stability.rigid import front_speed, outlet_factor, rigid_growth_rate
from femcell.stability.states import analysis_scene, run_to


def rigid_sigma(line, R, n, Q=20.0, Gamma=0.0, C=0.0, H=0.0):
    """sigma_n of the discrete linearised operator with w = 0 (rigid base, exact rates)."""
    law = ImposedFlux(Q)
    film = Film(line, BubbleClosure(Gamma, C, H, law), subtract_singular=False)
    V = front_speed(Q, R, C)
    base = rigid_base(film, 0.0, Scalars(R=R, Rdot=V, Q=Q, dp=2 * Gamma + H / R))
    K, Nm = ModeOperator(film, n, Gamma, C, H, law).matrices(base)
    keep = physical_indices(film, line.locate(R))
    sigma, _ = rightmost(K[np.ix_(keep, keep)], -Nm[np.ix_(keep, keep)], 1.0)
    return sigma


@pytest.mark.parametrize("H", [0.0, 0.0785])
@pytest.mark.parametrize("R", [5.0, 10.0])
def test_rigid_cell_growth_rates_are_the_classical_ones(R, H):
    """The discrete operator (P2 film, h = 0.1) with w = 0 gives the closed form of
    femcell.stability.rigid (Paterson 1981 with the outlet at Rout) to 1e-3, n = 2..12."""
    line = BottomLine(np.linspace(0.0, 20.0, 401))
    for n in range(2, 13):
        exact = rigid_growth_rate(n, R, 20.0 / R, 20.0, Gamma=1.0, H=H)
        assert abs(rigid_sigma(line, R, n, Gamma=1.0, H=H) - exact) < 1e-3 * abs(exact), n


def test_films_enter_the_rigid_growth_rate():
    """With films (C > 0) the same agreement. A protruding (faster) part of the front leaves
    thicker films (f1 grows with Ca), so it displaces less liquid per advance and runs further
    ahead: the kinematic denominator 1 - f1 - V f1' falls below 1 and sigma rises above the
    film-free value (at the same flux) at long waves; at short waves the capillary damping
    K_n 2 Gamma f2' of the denominator (the viscous meniscus correction) wins."""
    line = BottomLine(np.linspace(0.0, 20.0, 401))
    V = front_speed(20.0, 5.0, 0.1)
    assert abs(5.0 * (1 - film_factor(0.1 * V)[0]) * V - 20.0) < 1e-12 and V > 4.0
    ratios = []
    for n in (2, 6, 12):
        exact = rigid_growth_rate(n, 5.0, V, 20.0, Gamma=1.0, C=0.1, H=0.0785)
        got = rigid_sigma(line, 5.0, n, Gamma=1.0, C=0.1, H=0.0785)
        assert abs(got - exact) < 1e-3 * abs(exact)
        ratios.append(exact / rigid_growth_rate(n, 5.0, 4.0, 20.0, Gamma=1.0, H=0.0785))
    assert ratios[0] > 1.2 and ratios[-1] < 0.8  # films destabilise long waves, damp short


def graded_line(R: float, Rout: float, h: float = 0.1) -> BottomLine:
    """P2 nodes with elements h up to R + 10, growing by 1.1 beyond, up to Rout."""
    v = list(np.arange(0.0, R + 10.0, h))
    while v[-1] < Rout:
        v.append(min(Rout, v[-1] + max(h, 0.1 * (v[-1] - R - 10.0) + h)))
    v = np.array(v)
    r = np.empty(2 * v.size - 1)
    r[::2], r[1::2] = v, 0.5 * (v[:-1] + v[1:])
    return BottomLine(r)


def test_mode_one_is_a_translation_in_an_unbounded_cell():
    """n = 1 grows only because of the outlet: sigma_1 = (Q / R^2)(L_1 - 1) -> 0 as Rout grows
    (the discrete operator, on a graded line out to Rout = 2000)."""
    R, Q = 5.0, 20.0
    for Rout in (20.0, 200.0, 2000.0):
        got = rigid_sigma(graded_line(R, Rout), R, 1)
        assert abs(got - Q / R**2 * (outlet_factor(1, R, Rout) - 1)) < 1e-3 * Q / R**2
    assert abs(got) < 2e-3 * Q / R**2
    assert rigid_growth_rate(1, R, Q / R, np.inf) == 0.0


@pytest.mark.parametrize("H", [0.0, 0.0785])
def test_an_unbounded_rigid_cell_gives_paterson(H):
    """Paterson (1981), typed here independently of femcell.stability.rigid: without films and
    with the outlet far away, sigma_n = (n - 1) Rdot / R - n (n^2 - 1) H / R^3, n = 2..12,
    from the discrete operator (graded line out to Rout = 2000) to 1e-3."""
    R, Q = 5.0, 20.0
    line = graded_line(R, 2000.0)
    for n in range(2, 13):
        paterson = (n - 1) * (Q / R) / R - n * (n * n - 1) * H / R**3
        got = rigid_sigma(line, R, n, H=H)
        assert abs(got - paterson) < 1e-3 * abs(paterson), (n, got, paterson)
        closed = rigid_growth_rate(n, R, Q / R, np.inf, H=H)
        assert abs(closed - paterson) < 1e-12 * abs(paterson)


def test_the_azimuthal_flux_is_the_integral_of_b_cubed_p_over_r():
    """Pi~(r) = int_r^Rout b^3 p~ / s ds of the operator (the n^2 term) against adaptive
    quadrature of the same integrand on a deformed base."""
    line = BottomLine(np.linspace(0.0, 10.0, 201))
    law = ImposedFlux(5.0)
    film = Film(line, BubbleClosure(0.0, 0.0, 0.0, law), subtract_singular=False)
    base = rigid_base(film, 0.0, Scalars(R=3.0, Rdot=1.0, Q=5.0))
    base = type(base)(0.0, 0.2 * np.sin(line.r), base.p, base.scalars, base.sigma)
    op = ModeOperator(film, 3, 0.0, 0.0, 0.0, law)
    p = np.cos(line.r) / (1 + line.r)
    Pq, row = op.pi_matrices(base, 3.0)

    def integrand(s):
        b = 1 + line.evaluate(base.w, np.array([s]))[0]
        return b**3 * line.evaluate(p, np.array([s]))[0] / s

    for r in (film.rq.ravel()[57], film.rq.ravel()[300], 3.0):
        exact = scipy.integrate.quad(integrand, r, 10.0, limit=400, epsabs=1e-12)[0]
        got = row @ p if r == 3.0 else (Pq @ p)[list(film.rq.ravel()).index(r)]
        assert abs(got - exact) < 1e-9


def test_the_curvature_term_is_the_curvature_of_the_perturbed_front():
    """H kappa of R + eps cos(n theta), projected on cos(n theta), grows like H (n^2 - 1) / R^2
    eps: the dp row's coefficient of zeta."""
    R, H, eps = 4.0, 0.3, 1e-6
    theta = np.linspace(0, 2 * np.pi, 4001)[:-1]
    for n in (2, 5, 9):
        r, r1, r2 = (
            R + eps * np.cos(n * theta),
            -eps * n * np.sin(n * theta),
            -eps * n * n * np.cos(n * theta),
        )
        kappa = (r * r + 2 * r1 * r1 - r * r2) / (r * r + r1 * r1) ** 1.5
        amplitude = 2 * np.mean(kappa * np.cos(n * theta)) / eps
        line = BottomLine(np.linspace(0.0, 10.0, 101))
        law = ImposedFlux(1.0)
        film = Film(line, BubbleClosure(0.0, 0.0, H, law), subtract_singular=False)
        K, _ = ModeOperator(film, n, 0.0, 0.0, H, law).matrices(
            rigid_base(film, 0.0, Scalars(R=R, Rdot=0.25, Q=1.0, dp=H / R))
        )
        assert abs(-K[film.N + 1, film.N] - H * amplitude) < 1e-6 * H * amplitude


@pytest.fixture(scope="module")
def small_soft():
    """A small soft cell run to R = 3.03 with tight Newton tolerances (backward Euler)."""
    out = {}
    for name in ("two-phase", "two-phase-st"):
        scene = analysis_scene(load_scene(name, [
            "cell.Rout=8", "injection.Q0=8", "numerics.h_surface=0.2", "numerics.snes_rtol=1e-13",
            "numerics.snes_atol=1e-14", "numerics.integrator='be'"]))  # fmt: skip
        out[name] = (scene, run_to(scene, [3.03]))
    return out


def _step(problem, prev, dt, older=None):
    X = problem.vector_from(prev)
    problem.solve(prev, dt, X, older=older)
    return problem.state_from(X, prev.t + dt)


@pytest.mark.parametrize("name", ["two-phase", "two-phase-st"])
@pytest.mark.parametrize("bdf2", [False, True])
def test_mode_zero_step_is_the_derivative_of_the_nonlinear_step(small_soft, name, bdf2):
    """Perturb the state (through the step before it), step the nonlinear solver, difference:
    the linearised step of n = 0 (J_new x' = -sum J_old x) gives the same to 1e-5."""
    scene, run = small_soft[name]
    model, film = run.model, run.model.film
    problem, vec = model.problem, film.layout.vector
    B, P, dt, _ = run.landed[3.03]
    i = next(k for k, s in enumerate(run.states) if s.t >= P.t)
    O = run.states[i - 1]
    eps = 1e-7

    def shifted(S, e):
        return CoupledState(S.t, S.p, S.scalars.replace(R=S.R + e, p_b=S.p_b + 3 * e), S.w)

    Ps = {e: _step(problem, shifted(O, e), P.t - O.t) for e in (eps, -eps)}
    Bs = {e: _step(problem, Ps[e], dt) for e in (eps, -eps)}
    dP, dB = ((vec(S[eps]) - vec(S[-eps])) / (2 * eps) for S in (Ps, Bs))
    dt2 = 0.01
    older = {e: Ps[e] for e in Ps} if bdf2 else {e: None for e in Ps}
    Cs = {e: _step(problem, Bs[e], dt2, older[e]) for e in (eps, -eps)}
    dC = (vec(Cs[eps]) - vec(Cs[-eps])) / (2 * eps)
    responses = ModeResponses(model, exact_derivative=True)  # the solver's own derivative
    step = LinearStep(model, operator_for(scene, film, 0, responses(0)))
    previous = [B, P] if bdf2 else [B]
    J_new, J_old = step.matrices(previous, _step(problem, B, dt2, P if bdf2 else None), dt2)
    x = np.linalg.solve(J_new, -sum(J @ d for J, d in zip(J_old, [dB, dP])))
    assert np.max(np.abs(x - dC)) < 1e-5 * np.max(np.abs(dC))


def test_rightmost_is_the_rightmost_eigenvalue(small_soft):
    """Shift-invert Arnoldi finds the dense solve's rightmost eigenvalue (a soft cell)."""
    scene, run = small_soft["two-phase-st"]
    film, responses = run.model.film, ModeResponses(run.model)
    base = run.base_at(3.03)
    keep = physical_indices(film, film.line.locate(base.R))
    for n in (2, 6):
        K, Nm = operator_for(scene, film, n, responses(n)).matrices(base)
        Kp, Mp = K[np.ix_(keep, keep)], -Nm[np.ix_(keep, keep)]
        dense, _ = eigenvalues(Kp, Mp)
        fast, _ = rightmost(Kp, Mp, 0.5)
        assert abs(fast - dense[0]) < 1e-8 * abs(dense[0]) and dense.size > 20
