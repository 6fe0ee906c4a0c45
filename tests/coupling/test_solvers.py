"""Linear-solve strategies of the coupled problem and the PETSc options it passes through."""

from __future__ import annotations

import numpy as np
import pytest
from petsc4py import PETSc

from femcell.config.toml_io import load_scene
from femcell.coupling.model import Model
from femcell.coupling.problem import ConvergenceFailure, CoupledProblem
from femcell.coupling.response import SlabResponse
from femcell.coupling.solvers import (
    SOLVERS,
    BlockKeptSchurSolve,
    CondensedSolve,
    KeptSchurSolve,
    LinearSolve,
    MonolithicLU,
    SchurSolve,
    gmres,
    make_solver,
    refresh_its,
)
from femcell.stepping.engine import Stepper

SMALL = ["numerics.h_surface=0.2", "cell.Rout=6", "bubble.Rinit=2"]
DT = 0.01


@pytest.fixture(scope="module")
def model():
    """A small two-phase cell with surface tension (so the singular columns take part)."""
    return Model.from_scene(load_scene("two-phase-st", SMALL))


def iterate(problem: CoupledProblem, state):
    """A generic iterate near the start: the initial state's vector, perturbed."""
    X = problem.vector_from(state)
    rng = np.random.default_rng(3)
    X.getArray()[:] += 1e-3 * rng.standard_normal(X.getLocalSize())
    return X


def test_strategies_are_registered_by_name(model):
    assert SOLVERS == {
        "schur": SchurSolve,
        "schur-kept": KeptSchurSolve,
        "schur-block": BlockKeptSchurSolve,
        "lu": MonolithicLU,
        "condensed": CondensedSolve,
    }
    assert all(issubclass(cls, LinearSolve) for cls in SOLVERS.values())
    with pytest.raises(ValueError, match="numerics.solver = 'cg'"):
        make_solver("cg", model.problem.layout)
    with pytest.raises(ValueError, match="numerics.solver = 'cg'"):
        CoupledProblem(model.slab, model.film, solver="cg")


def test_schur_and_lu_solve_the_same_newton_system(model):
    """Both strategies invert the same Jacobian: J dX = r to round-off, and equal dX."""
    state = model.initial_state()
    lu = CoupledProblem(model.slab, model.film, solver="lu")
    schur = CoupledProblem(model.slab, model.film, solver="schur")
    steps = {}
    for name, problem in (("schur", schur), ("lu", lu)):
        problem.begin_step(state, DT)
        X = iterate(problem, state)
        problem.linearise(X)
        r = problem.create_vector()
        r.setArray(np.linspace(1.0, 2.0, r.getLocalSize()))
        dX = problem.create_vector()
        problem.linear_solve.solve(r, dX)
        check = problem.create_vector()
        problem.jacobian.mult(dX, check)
        check.axpy(-1.0, r)
        assert check.norm() < 1e-9 * r.norm(), name
        steps[name] = dX.getArray().copy()
    scale = np.abs(steps["lu"]).max()
    assert np.abs(steps["schur"] - steps["lu"]).max() < 1e-9 * scale


def test_gmres_solves_a_nonsymmetric_system_with_a_stale_preconditioner():
    rng = np.random.default_rng(1)
    A0 = np.eye(40) + 0.1 * rng.standard_normal((40, 40))
    A = A0 + 0.05 * rng.standard_normal((40, 40))  # the matrix moved since A0 was "factored"
    b = rng.standard_normal(40)
    x, its, ok = gmres(lambda v: A @ v, lambda v: np.linalg.solve(A0, v), b, 1e-12, 40)
    assert ok and its < 40
    assert np.linalg.norm(A @ x - b) <= 1e-12 * np.linalg.norm(b) * 10
    _, its_short, ok_short = gmres(lambda v: A @ v, lambda v: v, b, 1e-12, 3)
    assert not ok_short and its_short == 3


def _gmres_least_squares_every_iteration(apply, precondition, b, rtol, max_it):
    """GMRES that solves its least-squares problem at every iteration (the definition the
    rotations' residual estimate in :func:`gmres` must not change)."""
    beta = float(np.linalg.norm(b))
    V, Z = np.zeros((max_it + 1, b.size)), np.zeros((max_it, b.size))
    H, e1 = np.zeros((max_it + 1, max_it)), np.zeros(max_it + 1)
    V[0], e1[0] = b / beta, beta
    for k in range(max_it):
        Z[k] = precondition(V[k])
        w = apply(Z[k])
        for _ in range(2):
            h = V[: k + 1] @ w
            w = w - h @ V[: k + 1]
            H[: k + 1, k] += h
        H[k + 1, k] = np.linalg.norm(w)
        y, *_ = np.linalg.lstsq(H[: k + 2, : k + 1], e1[: k + 2], rcond=None)
        res = float(np.linalg.norm(e1[: k + 2] - H[: k + 2, : k + 1] @ y))
        if res <= rtol * beta or H[k + 1, k] == 0.0:
            return y @ Z[: k + 1], k + 1, True
        V[k + 1] = w / H[k + 1, k]
    return y @ Z[:max_it], max_it, False


@pytest.mark.parametrize("drift", [1e-4, 1e-2, 0.05, 0.2])
def test_gmres_is_bitwise_the_least_squares_every_iteration_one(drift):
    rng = np.random.default_rng(7)
    n = 60
    A0 = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    A = A0 + drift * rng.standard_normal((n, n))
    lu = np.linalg.inv(A0)
    for trial in range(20):
        b = rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8)
        for rtol, max_it in ((1e-12, 25), (1e-8, 25), (1e-12, 4)):
            new = gmres(lambda v: A @ v, lambda v: lu @ v, b, rtol, max_it)
            ref = _gmres_least_squares_every_iteration(
                lambda v: A @ v, lambda v: lu @ v, b, rtol, max_it
            )
            assert new[1:] == ref[1:], (trial, rtol, max_it, new[1:], ref[1:])
            assert np.array_equal(new[0], ref[0])


@pytest.mark.parametrize("solver", ["schur-kept", "schur-block"])
def test_kept_schur_solves_the_current_jacobian_with_an_old_factorisation(model, solver):
    """The LU factored at one iterate and step is kept at another (different dt and state),
    and the Newton step is still the exact one: J dX = r to 1e-10 and equal to plain Schur's
    (with the singular columns of the new front from the block solve for "schur-block")."""
    state = model.initial_state()
    kept = CoupledProblem(model.slab, model.film, solver=solver)
    kept.begin_step(state, DT)
    kept.linearise(iterate(kept, state))
    kept.begin_step(state, 3 * DT)
    X = iterate(kept, state)
    X.getArray()[:] *= 1.01
    kept.linearise(X)
    r = kept.create_vector()
    r.setArray(np.linspace(1.0, 2.0, r.getLocalSize()))
    dX = kept.create_vector()
    kept.linear_solve.solve(r, dX)
    solve = kept.linear_solve
    assert solve.refreshes == 1 and 0 < solve.inner_its <= KeptSchurSolve.MAX_ITS
    check = kept.create_vector()
    kept.jacobian.mult(dX, check)
    check.axpy(-1.0, r)
    assert check.norm() < 1e-10 * r.norm()
    plain = CoupledProblem(model.slab, model.film, solver="schur")
    plain.begin_step(state, 3 * DT)
    plain.linearise(X)
    dX_plain = plain.create_vector()
    plain.linear_solve.solve(r, dX_plain)
    scale = np.abs(dX_plain.getArray()).max()
    assert np.abs(dX.getArray() - dX_plain.getArray()).max() < 1e-10 * scale


def test_petsc_options_reach_the_snes(model, capfd):
    """``[numerics.petsc]`` options are set under the prefix while the SNES reads them: the
    iteration limit is PETSc's (and femcell's convergence test honours it), a monitor prints,
    and nothing is left behind for the next problem."""
    state = model.initial_state()
    options = {"snes_max_it": 1, "snes_monitor": True}
    problem = CoupledProblem(model.slab, model.film, petsc_options=options)
    assert problem.snes.getTolerances()[3] == 1
    assert not PETSc.Options().hasName("femcell_snes_monitor")
    X = problem.vector_from(state)
    with pytest.raises(ConvergenceFailure, match="DIVERGED_MAX_IT after 1 iterations"):
        problem.solve(state, DT, X)
    assert "SNES Function norm" in capfd.readouterr().out
    plain = CoupledProblem(model.slab, model.film)
    assert plain.snes.getTolerances()[3] == 12
    X = plain.vector_from(state)
    assert plain.solve(state, DT, X).iterations > 1
    assert "SNES Function norm" not in capfd.readouterr().out


def test_scene_petsc_table_reaches_the_model():
    scene = load_scene("two-phase-st", [*SMALL, "numerics.petsc.snes_max_it=7"])
    assert Model.from_scene(scene).problem.snes.getTolerances()[3] == 7


def perturbed(model, state):
    """The initial state with a smooth film pressure and the front moved (an iterate away from
    the solution, with a pressure jump)."""
    r = model.film.line.r
    s = state.scalars.replace(R=state.R + 0.037, p_b=0.8, dp=0.3, Q=0.5)
    return state.__class__(t=state.t, p=0.5 * np.cos(r / 3.0), scalars=s, w=state.w)


def test_slab_response_is_the_trace_of_the_slab_solution(model):
    """w(y) = C load + dp T A^-1 b_s(R) equals the trace of the solved slab, with the kept
    rows Z and with back-substitutions (rows_max_bytes = 0)."""
    state = perturbed(model, model.initial_state())
    y = model.film.layout.vector(state)
    lu = CoupledProblem(model.slab, model.film, solver="lu")
    exact = model.slab.trace(lu.slab_solution(y))
    singular = lu.singular
    rows = SlabResponse(model.slab, model.film, singular)
    solves = SlabResponse(model.slab, model.film, singular, rows_max_bytes=0)
    assert rows.uses_rows and not solves.uses_rows
    scale = np.abs(exact).max()
    for response in (rows, solves):
        assert np.abs(response.trace(y) - exact).max() < 1e-12 * scale
        dg = response.singular_trace_derivative(state.R)
        step = 1e-6
        fd = response.singular_trace(state.R + step) - response.singular_trace(state.R - step)
        assert np.abs(fd / (2 * step) - dg).max() < 1e-6 * np.abs(dg).max()


def test_condensed_newton_step_is_the_monolithic_one_from_a_consistent_iterate(model):
    """From an iterate whose slab part solves its load (what the condensed problem always
    has), the condensed residual is the monolithic film residual, and its Newton step dy is
    the film part of the monolithic LU step; J dy = r holds to round-off."""
    state = perturbed(model, model.initial_state())
    lu = CoupledProblem(model.slab, model.film, solver="lu")
    condensed = CoupledProblem(model.slab, model.film, solver="condensed")
    assert condensed.create_vector().getSize() == model.film.size
    steps, residuals = {}, {}
    for name, problem in (("lu", lu), ("condensed", condensed)):
        problem.begin_step(model.initial_state(), DT)
        X = problem.vector_from(state)
        F = problem.create_vector()
        problem._residual(None, X, F)
        problem.linearise(X)
        dX = problem.create_vector()
        problem.linear_solve.solve(F, dX)
        check = problem.create_vector()
        problem.jacobian.mult(dX, check)
        check.axpy(-1.0, F)
        assert check.norm() < 1e-10 * F.norm(), name
        residuals[name] = problem.split(F)
        steps[name] = problem.split(dX)
    assert (
        np.abs(residuals["condensed"] - residuals["lu"]).max()
        < 1e-9 * np.abs(residuals["lu"]).max()
    )
    scale = np.abs(steps["lu"]).max()
    assert np.abs(steps["condensed"] - steps["lu"]).max() < 1e-8 * scale


def test_condensed_series_agrees_with_monolithic_lu():
    """A short run with a moving front and a pressure jump: the condensed Newton ends each
    step at the monolithic LU's state to Newton's tolerance (not to round-off: the iterates
    differ), and the slab it solves for output is the one the film saw."""
    runs = {}
    for solver in ("lu", "condensed"):
        scene = load_scene(
            "two-phase-st", [*SMALL, "stopping.t_end=0.05", f"numerics.solver='{solver}'"]
        )
        model = Model.from_scene(scene)
        stepper = Stepper(model)
        stepper.start()
        runs[solver] = (model, stepper, stepper.run())
    a, b = runs["lu"][2].series, runs["condensed"][2].series
    assert a["t"].size == b["t"].size > 5
    for key in ("t", "R", "Rdot", "p_b", "b_min"):
        assert np.abs(a[key] - b[key]).max() <= 1e-7 * np.abs(a[key]).max(), key
    model, stepper, _ = runs["condensed"]
    x, y = model.problem.slab_part(stepper.X)
    w = model.problem.state_from(stepper.X, 0.0).w
    assert np.abs(model.slab.trace(x) - w).max() < 1e-12 * np.abs(w).max()


def test_a_larger_film_lets_gmres_drift_further_before_refreshing():
    """The refresh threshold grows with the film past 500 unknowns (a refresh's n^3 LU against
    GMRES's n^2 iterations) and leaves the default mesh and coarser ones at 10, so their series
    do not move; it stays below GMRES's cap, where S is factored at once."""
    kept = KeptSchurSolve
    assert [refresh_its(n, kept.REFRESH_ITS, kept.MAX_ITS) for n in (249, 479, 500)] == [10] * 3
    assert refresh_its(939, kept.REFRESH_ITS, kept.MAX_ITS) == 18
    assert refresh_its(2319, kept.REFRESH_ITS, kept.MAX_ITS) == kept.MAX_ITS - 5
