"""The travelling-wave strip's fast linear algebra: the Schur-complement compliance, the
Jacobian's action, the frozen-LU Newton–Krylov solver and the secant continuation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp
from petsc4py import PETSc

from femcell.fem.mesh import AXIS, RIM, TOP
from femcell.fem.schur import schur_available, schur_complement, schur_compliance
from femcell.fem.slab import Slab
from femcell.fem.strip import StripParams, create_strip
from femcell.physics.travelling import StripOperator, TravellingWave
from femcell.studies.travelling import _Path, strip_for, wave_branch

SMALL = StripParams(L_minus=6.0, L_plus=8.0, h_front=0.02, h_surface=0.1, h_far=0.3)
COARSE = dataclasses.replace(strip_for(3.0), h_front=0.02, h_surface=0.05)

needs_schur = pytest.mark.skipif(
    not schur_available(1), reason="PETSc's Schur-complement calls are not in this libpetsc"
)


@pytest.fixture(scope="module")
def small_slab():
    strip = create_strip(SMALL)
    return Slab(strip.mesh, strip.facet_tags, planar=True, clamped=(TOP, RIM, AXIS), roller=())


@pytest.fixture(scope="module")
def operator():
    return StripOperator(COARSE)


@needs_schur
def test_schur_complement_of_a_small_matrix_in_the_given_order():
    rng = np.random.default_rng(3)
    n = 30
    dense = rng.standard_normal((n, n)) + n * np.eye(n)
    csr = sp.csr_matrix(dense)
    A = PETSc.Mat().createAIJ((n, n), csr=(csr.indptr, csr.indices, csr.data), comm=PETSc.COMM_SELF)
    A.assemble()
    B = np.array([17, 3, 25, 8])  # unsorted: S comes in this order
    rest = np.setdiff1d(np.arange(n), B)
    expected = dense[np.ix_(B, B)] - dense[np.ix_(B, rest)] @ np.linalg.solve(
        dense[np.ix_(rest, rest)], dense[np.ix_(rest, B)]
    )
    assert np.allclose(schur_complement(A, B), expected, rtol=1e-12, atol=1e-12)


@needs_schur
def test_schur_compliance_equals_the_column_sweep(small_slab):
    by_columns = small_slab.compliance()  # N back-substitutions
    by_schur = schur_compliance(small_slab)
    assert by_schur.shape == by_columns.shape
    scale = np.abs(by_columns).max()
    assert np.abs(by_schur - by_columns).max() < 1e-10 * scale
    # the clamped corners stay zero rows and columns, as in the sweep
    assert np.array_equal(np.all(by_schur == 0, axis=0), np.all(by_columns == 0, axis=0))


def test_strip_map_equals_the_compliance_times_the_load(operator):
    """G = C M E - w_step e_0^T, rebuilt here the plain dense way from the sweep."""
    slab, k, N = operator.slab, operator.k, operator.num_nodes
    E = np.zeros((N, N - k))
    E[:k, 0] = 1.0
    E[k:, :] = np.eye(N - k)
    G = slab.compliance() @ (slab.line.mass_matrix @ E)
    G[:, 0] -= operator.w_step
    assert np.abs(operator.G - G).max() < 1e-10 * np.abs(G).max()


@pytest.mark.parametrize("Rdot,Gamma,C", [(1.5, 0.3, 0.5), (-1.0, 1.0, 0.0)])
def test_jacobian_action_equals_the_dense_jacobian(operator, Rdot, Gamma, C):
    solver = TravellingWave(operator, options_prefix="test_action_")
    _, X = solver.solve(Rdot, Gamma, C)
    X = X + 1e-2 * np.random.default_rng(2).standard_normal(X.size)
    v = np.random.default_rng(4).standard_normal(X.size)
    solver.linearise(X)
    Jv = solver.jacobian(X) @ v
    assert np.linalg.norm(solver.jacobian_action(v) - Jv) < 1e-12 * np.linalg.norm(Jv)


def test_stale_factors_give_the_fresh_newton_solution(operator):
    fresh = TravellingWave(operator, options_prefix="test_fresh_")
    fresh.linear.max_its = -1  # refactor at every Newton iterate: exact Newton
    stale = TravellingWave(operator, options_prefix="test_stale_")
    stale.solve(0.0, 1.0, 0.1)  # factors of the static front, kept
    stale.linear.max_its = 10**6
    made = stale.linear.factorisations
    a, _ = fresh.solve(2.0, 1.0, 0.1)
    b, _ = stale.solve(2.0, 1.0, 0.1)
    assert stale.linear.factorisations == made  # reused, not refreshed
    assert fresh.linear.factorisations >= a.iterations
    assert b.q == pytest.approx(a.q, rel=1e-10)
    assert b.dp == pytest.approx(a.dp, rel=1e-9, abs=1e-10)
    assert np.allclose(b.b, a.b, rtol=0, atol=1e-11)


def test_a_failure_with_stale_factors_is_retried_with_fresh_ones(operator):
    solver = TravellingWave(operator, options_prefix="test_retry_")
    solver.solve(0.0)
    # broken factors (NaN): the linear solve fails, and the SNES with it
    solver.linear._factors = (
        np.full((solver.n, solver.n), np.nan, np.float32),
        np.arange(solver.n),
    )
    solver.linear.max_its = 10**6
    made = solver.linear.factorisations
    sol, _ = solver.solve(1.0)
    assert solver.linear.factorisations == made + 1
    assert sol.q == pytest.approx(1.0, rel=1e-9)  # no films: q = Rdot


def test_secant_guess():
    path = _Path(0.0, np.array([1.0, 2.0]))
    assert np.array_equal(path.guess(0.5), [1.0, 2.0])  # one point: itself
    path.add(0.5, np.array([2.0, 1.0]))
    assert np.allclose(path.guess(1.25), [3.5, -0.5])  # on the line through both
    assert np.array_equal(path.guess(0.25), [2.0, 1.0])  # behind the last point: no secant


def test_branch_with_secant_equals_solves_from_the_static_front(operator):
    """The continuation's guesses change no solution: each speed solved from its own
    zeroth-order path agrees to the solver tolerance."""
    branch = wave_branch([0.5, 1.0, 1.5, 2.0], 0.5, 0.2, params=COARSE)
    solver = TravellingWave(operator, options_prefix="test_plain_")
    _, X = solver.solve(0.0, 0.5, 0.2)
    for sol in branch.solutions[1:]:
        plain, X = solver.solve(sol.Rdot, 0.5, 0.2, guess=X)
        assert sol.q == pytest.approx(plain.q, rel=1e-10)
        assert sol.dp == pytest.approx(plain.dp, rel=1e-8, abs=1e-10)
