"""The 1-D film discretisation: exact Jacobians, continuity in R, exact psi, ODE accuracy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from femcell.fem.line import BottomLine
from femcell.physics.film import Film
from femcell.physics.front import BubbleClosure, InletClosure, QuasiSteadyClosure, film_factor
from femcell.physics.gas import ImposedFlux, Syringe
from femcell.physics.state import CoupledState, Scalars


def uniform_line(Rout=8.0, E=20, planar=False) -> BottomLine:
    v = np.linspace(0, Rout, E + 1)
    r = np.zeros(2 * E + 1)
    r[::2], r[1::2] = v, 0.5 * (v[:-1] + v[1:])
    return BottomLine(r, planar=planar)


def dense_jw(film, ev):
    J = ev.Jw_sparse.toarray()
    SM = film.suffix_matrix()
    for row, k, c in zip(ev.suffix_rows, ev.suffix_start, ev.suffix_coef):
        J[row] += c * SM[k]
    return J


def iterate(film, R, dp, seed=0):
    """A generic iterate (not a solution) near a plausible state, and its previous step."""
    line, N = film.line, film.N
    rng = np.random.default_rng(seed)
    prev = CoupledState(
        t=0.3,
        p=np.zeros(N),
        scalars=Scalars(R=R - 0.05, Rdot=1.0, p_b=2.0, Q=5.0, dp=0.9 * dp),
        w=0.05 * np.sin(line.r),
    )
    film.begin_step(prev, 0.02)
    w = 0.05 * np.cos(0.7 * line.r) + 0.01 * rng.standard_normal(N)
    p = 3 * np.log(9 / (line.r + 1)) + 0.01 * rng.standard_normal(N)
    return w, film.layout.pack(p, Scalars(R=R, Rdot=2.5, p_b=4.0, Q=5.5, dp=dp))


CASES = {
    "inlet": dict(closure=InletClosure(0.43, ImposedFlux(5.0)), sub=False, R=0.43, dp=0.0),
    "bubble": dict(closure=BubbleClosure(0.0, 0.0, 0.0, ImposedFlux(5.0)), sub=True, dp=0.0),
    "bubble-st-direct": dict(closure=BubbleClosure(1.0, 0.1, 0.1, ImposedFlux(5.0)), sub=False),
    "bubble-st": dict(closure=BubbleClosure(1.0, 0.1, 0.1, ImposedFlux(5.0)), sub=True),
    "bubble-st-near-axis": dict(
        closure=BubbleClosure(1.0, 0.1, 0.1, ImposedFlux(5.0)), sub=True, R=0.63
    ),  # the cut-off radius depends on R here
    "planar-syringe": dict(
        closure=BubbleClosure(1.0, 0.1, 0.1, Syringe(5.0, 10.0, 30.0)), sub=True, planar=True
    ),
    "quasi-steady": dict(
        closure=QuasiSteadyClosure(3.37, 1.0, 0.1, "p_b", 4.0), sub=True, quasi=True
    ),
}


def _case_film(case):
    """The case's settings (defaults filled in) and its film on a uniform line."""
    c = dict(R=3.37, dp=0.8, planar=False, quasi=False) | CASES[case]
    film = Film(
        uniform_line(planar=c["planar"]),
        c["closure"],
        subtract_singular=c["sub"],
        quasi_steady=c["quasi"],
    )
    return c, film


@pytest.mark.parametrize("case", CASES)
def test_jacobian_matches_finite_differences(case):
    c, film = _case_film(case)
    w, y = iterate(film, c["R"], c["dp"])
    ev = film.evaluate(w, y)
    N, eps = film.N, 1e-6

    def res(ww, yy):
        e = film.evaluate(ww, yy, jacobian=False)
        return e.residual, e.load

    Jw_fd = np.column_stack(
        [(res(w + eps * e, y)[0] - res(w - eps * e, y)[0]) / (2 * eps) for e in np.eye(N)]
    )
    cols = [(res(w, y + eps * e), res(w, y - eps * e)) for e in np.eye(film.size)]
    D_fd = np.column_stack([(a[0] - b[0]) / (2 * eps) for a, b in cols])
    L_fd = np.column_stack([(a[1] - b[1]) / (2 * eps) for a, b in cols])

    def rel(a, b):
        return np.abs(a - b).max() / np.abs(b).max()

    assert rel(dense_jw(film, ev), Jw_fd) < 1e-7
    assert rel(ev.D, D_fd) < 1e-7
    assert rel(ev.dload.toarray(), L_fd) < 1e-7


@pytest.mark.parametrize("case", ["bubble-st", "bubble-st-near-axis", "planar-syringe"])
def test_front_values_derivatives_match_finite_differences(case):
    """The closure's inputs at r = R+ and their total derivatives in R (and dp) at fixed nodal
    values, which the chain rule of the Jacobian uses."""
    c = dict(R=3.37, dp=0.8, planar=False, quasi=False) | CASES[case]
    film = Film(uniform_line(planar=c["planar"]), c["closure"], subtract_singular=c["sub"])
    w, y = iterate(film, c["R"], c["dp"])
    layout, eps = film.layout, 1e-6
    p, s = layout.pressure(y), layout.scalars(y)
    V = film.vertex_psi(w)

    def values(**change):
        return film.front_point(p, w, s.replace(**change), V).values

    fv, up, down = values(), values(R=s.R + eps), values(R=s.R - eps)
    pairs = [
        ("dp_dR", "p"),
        ("db_dR", "b"),
        ("dsigma_dR", "sigma"),
        ("dswept_gap_dR", "swept_gap"),
        ("dswept_area_dR", "swept_area"),
        ("domega_dR", "omega"),
    ]
    for derivative, value in pairs:
        fd = (getattr(up, value) - getattr(down, value)) / (2 * eps)
        assert getattr(fv, derivative) == pytest.approx(fd, rel=1e-6, abs=1e-7), derivative
    fd = (values(dp=s.dp + eps).sigma - values(dp=s.dp - eps).sigma) / (2 * eps)
    assert fv.dsigma_ddp == pytest.approx(fd, rel=1e-6, abs=1e-7)


def test_closures_do_not_import_the_film():
    """The closure contract (FrontValues, ClosureRows) keeps the closures apart from the
    film's discretisation: neither the contract nor the closures import the film."""
    import ast
    import inspect

    from femcell.physics import closure, front

    for module in (closure, front):
        tree = ast.parse(inspect.getsource(module))
        imported = [
            (node.module or "") + "." + ".".join(a.name for a in node.names)
            for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom)
        ]
        assert not [name for name in imported if "film" in name], module.__name__


def test_residual_is_continuous_as_the_front_crosses_a_vertex():
    film = Film(uniform_line(), BubbleClosure(1.0, 0.1, 0.1, ImposedFlux(5.0)))
    w, y = iterate(film, 3.3, 0.8)
    vertex = film.line.vertices[8]
    below, above = y.copy(), y.copy()
    iR = film.layout.index("R")
    below[iR], above[iR] = vertex - 1e-9, vertex + 1e-9
    a, b = film.evaluate(w, below, False), film.evaluate(w, above, False)
    assert np.abs(a.residual - b.residual).max() < 1e-6
    assert np.abs(a.load - b.load).max() < 1e-6


def test_psi_is_the_exact_integral_of_the_trace():
    line = uniform_line(E=12)
    film = Film(line, InletClosure(0.5, ImposedFlux(1.0)))
    w = np.cos(line.r) + line.r**2 / 10  # quadratic per element only at the nodes
    # the P2 interpolant of w, integrated with weight r from each vertex to Rout
    fine = np.linspace(0, line.Rout, 200001)
    wf = line.evaluate(w, fine) * fine
    cumulative = np.concatenate([[0], np.cumsum(0.5 * (wf[1:] + wf[:-1]) * np.diff(fine))])
    expected = cumulative[-1] - np.interp(line.vertices, fine, cumulative)
    assert np.allclose(film.vertex_psi(w), expected, atol=1e-8)


def test_rigid_cell_pressure_is_integrated_to_high_order():
    """With w = 0 and sigma = Q the ODE gives p = Q ln(Rout/r): vertex values are exact
    integrals of the right-hand side up to 4-point Gauss quadrature of 1/r."""
    line = uniform_line(E=20)
    film = Film(line, QuasiSteadyClosure(1.2, 0.0, 0.0, control="Q", value=3.0), quasi_steady=True)
    film.begin_step(
        CoupledState(0.0, np.zeros(line.num_nodes), Scalars(), np.zeros(line.num_nodes)), np.inf
    )
    N, layout = film.N, film.layout
    y = layout.pack(np.zeros(N), Scalars(R=1.2, Q=3.0))
    ev = film.evaluate(np.zeros(N), y)
    y -= np.linalg.solve(ev.D, ev.residual)  # linear in p: one Newton step solves it
    r = line.r
    exact = 3.0 * np.log(line.Rout / np.maximum(r, 1e-300))
    vertices = (r >= 1.2) & (np.arange(N) % 2 == 0)
    midpoints = (r >= 1.2) & (np.arange(N) % 2 == 1)
    assert np.allclose(y[:N][vertices], exact[vertices], rtol=1e-6, atol=0)
    assert np.allclose(y[:N][midpoints], exact[midpoints], rtol=1e-4, atol=0)
    assert layout.value(y, "p_b") == pytest.approx(3.0 * np.log(line.Rout / 1.2), rel=1e-6)
    assert layout.value(y, "dp") == 0.0


def test_film_factor_limits():
    assert film_factor(0.0) == (0.0, 0.0)
    f, _ = film_factor(1e6)
    assert f == pytest.approx(1 / 2.16, rel=1e-3)  # Ca -> inf: f1 -> 1/2.16


def _dload_by_scipy_stacking(film, p, s):
    """d(load)/d(y) stacked the plain way (COO blocks, hstack, tocsr) from the film's own
    entries: the reference the film's direct CSR build must reproduce entry for entry."""
    ec, masses, scal = film.dload_blocks(p, s)
    elems = film.nodes[ec:]
    rows, cols = np.repeat(elems, 3, axis=1).ravel(), np.tile(elems, (1, 3)).ravel()
    Mp = sp.csr_matrix((masses.ravel(), (rows, cols)), shape=(film.N, film.N))
    return sp.hstack([Mp, sp.csr_matrix(scal)]).tocsr()


@pytest.mark.parametrize("sub", [False, True])
def test_dload_is_entry_for_entry_the_stacked_matrix(sub):
    line = uniform_line(E=12)
    film = Film(line, BubbleClosure(1.0, 0.1, 0.1, ImposedFlux(5.0)), subtract_singular=sub)
    rng = np.random.default_rng(5)
    # fronts inside elements, on vertices and midpoints, in the first and the last element;
    # a pressure equal to the gas load at the cut nodes makes the R column's entries zero
    fronts = [*rng.uniform(0.01, line.Rout - 0.01, 8), *line.r[1:-1], 1e-3, line.Rout - 1e-3]
    for k, R in enumerate(fronts):
        s = Scalars(R=float(R), Rdot=1.0, p_b=4.0, Q=5.0, dp=0.3)
        p = rng.standard_normal(film.N) if k % 3 else np.full(film.N, film.gas_load_pressure(s))
        new, ref = film.dload(p, s), _dload_by_scipy_stacking(film, p, s)
        assert new.shape == ref.shape and ref.has_canonical_format
        assert np.array_equal(new.indptr, ref.indptr), R
        assert np.array_equal(new.indices, ref.indices), R
        assert np.array_equal(new.data, ref.data), R
        v = rng.standard_normal(film.size)
        assert np.array_equal(new @ v, ref @ v), R


@pytest.mark.parametrize("case", CASES)
def test_jw_is_canonical_csr_of_the_dense_derivative(case):
    """J_w is built as CSR directly: sorted, no duplicates, the same entries as its dense form
    (whose values the finite-difference test checks), so products with it are scipy's."""
    c, film = _case_film(case)
    w, y = iterate(film, c["R"], c["dp"])
    Jw = film.evaluate(w, y).Jw_sparse
    assert Jw.has_canonical_format
    dense = Jw.toarray()
    coo = dense.nonzero()
    ref = sp.csr_matrix((dense[coo], coo), shape=dense.shape)
    v = np.random.default_rng(2).standard_normal(film.N)
    assert np.array_equal(Jw @ v, ref @ v)
