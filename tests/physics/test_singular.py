"""The subtracted singular solution at the pressure step of the front (paper appendix)."""

from __future__ import annotations

import dolfinx
import dolfinx.fem.petsc
import dolfinx.jit
import numpy as np
import pytest
from petsc4py import PETSc

from femcell.fem import compat
from femcell.fem.line import BottomLine, p2_basis
from femcell.fem.mesh import MeshParams, create_mesh
from femcell.fem.slab import Slab
from femcell.physics.singular import (
    RHO_MAX,
    SingularForcing,
    cutoff,
    cutoff_radius,
    surface_shape,
    surface_shape_derivative,
    surface_shape_drho_c,
)

FOUR_PI = 4 * np.pi


def u_s(x, z):
    rho2 = x * x + z * z
    return -z * (1 + np.log(rho2)) / FOUR_PI, -x * (1 - np.log(rho2)) / FOUR_PI


def p_s(x, z):
    return (np.pi - 2 * np.arctan(x / z)) / (2 * np.pi)


def test_singular_solution_is_stokes_with_a_step_traction():
    rng = np.random.default_rng(1)
    x, z = rng.uniform(-1, 1, 50), rng.uniform(0.05, 1, 50)
    h = 1e-4

    def lap(f, i):
        return sum(
            (f(x + dx, z + dz)[i] - 2 * f(x, z)[i] + f(x - dx, z - dz)[i]) / h**2
            for dx, dz in ((h, 0), (0, h))
        )

    dpdx = (p_s(x + h, z) - p_s(x - h, z)) / (2 * h)
    dpdz = (p_s(x, z + h) - p_s(x, z - h)) / (2 * h)
    assert np.allclose(lap(u_s, 0), dpdx, atol=1e-4)
    assert np.allclose(lap(u_s, 1), dpdz, atol=1e-4)
    div = (u_s(x + h, z)[0] - u_s(x - h, z)[0] + u_s(x, z + h)[1] - u_s(x, z - h)[1]) / (2 * h)
    assert np.allclose(div, 0, atol=1e-6)
    # on z -> 0: sigma_xz -> 0 and sigma_zz -> -H(-x), the unit pressure step on the gas side
    xb, zb = np.array([-0.6, -0.2, 0.3, 0.7]), 1e-7
    dux_dz = (u_s(xb, zb + h)[0] - u_s(xb, zb)[0]) / h
    duz_dx = (u_s(xb + h, zb)[1] - u_s(xb - h, zb)[1]) / (2 * h)
    duz_dz = (u_s(xb, zb + h)[1] - u_s(xb, zb)[1]) / h
    assert np.allclose(dux_dz + duz_dx, 0, atol=1e-3)
    assert np.allclose(-p_s(xb, zb) + 2 * duz_dz, -(xb < 0).astype(float), atol=1e-3)


def test_cutoff_and_surface_shape():
    rho = np.linspace(0, 1, 101)
    chi = cutoff(rho, 0.5)
    assert np.all(chi[rho <= 0.25] == 1) and np.all(chi[rho >= 0.5] == 0)
    assert np.all(np.diff(chi) <= 0)
    assert surface_shape(np.array([0.0]), 0.5)[0] == 0.0
    assert surface_shape(np.array([-0.1]), 0.5)[0] > 0 > surface_shape(np.array([0.1]), 0.5)[0]
    assert cutoff_radius(10.0, 20.0) == (0.5, 0.0)
    assert cutoff_radius(0.6, 20.0) == (0.3, 0.5)
    assert cutoff_radius(19.7, 20.0)[0] == pytest.approx(0.15)


def test_surface_shape_derivative_matches_finite_differences():
    """d g / dx away from the front (log-singular at x = 0) and through the cut-off's joints;
    d g / d rho_c likewise."""
    rho_c, eps = 0.5, 1e-7
    x = np.concatenate([np.linspace(-0.6, -0.01, 41), np.linspace(0.01, 0.6, 41)])
    fd = (surface_shape(x + eps, rho_c) - surface_shape(x - eps, rho_c)) / (2 * eps)
    np.testing.assert_allclose(surface_shape_derivative(x, rho_c), fd, rtol=1e-6, atol=1e-8)
    fd = (surface_shape(x, rho_c + eps) - surface_shape(x, rho_c - eps)) / (2 * eps)
    np.testing.assert_allclose(surface_shape_drho_c(x, rho_c), fd, rtol=1e-6, atol=1e-8)
    assert np.all(surface_shape_derivative(np.array([0.7, -0.7]), rho_c) == 0.0)


@pytest.fixture(scope="module")
def layer_slab():
    m = create_mesh(MeshParams(Rout=8.0, h_surface=0.1, surface_layer=0.5), cache_dir=None)
    return Slab(m.mesh, m.facet_tags)


@pytest.mark.parametrize("R", [4.3, 0.7])  # mid-cell, and near the axis where rho_c(R) varies
def test_forcing_derivative_matches_finite_differences(layer_slab, R):
    sf = SingularForcing(layer_slab.W, layer_slab.facet_tags, layer_slab.bcs, False, 8.0)
    b, db = sf.vectors(R)
    db = db.array.copy()
    eps = 1e-6
    bp = sf.vectors(R + eps)[0].array.copy()
    bm = sf.vectors(R - eps)[0].array.copy()
    fd = (bp - bm) / (2 * eps)
    assert np.abs(db - fd).max() < 1e-5 * np.abs(fd).max()


def disc_cells(mesh, R: float, rho_c: float) -> np.ndarray:
    """The owned cells whose bounding box meets the rectangle around the cut-off disc at R."""
    owned = mesh.topology.index_map(mesh.topology.dim).size_local
    x = mesh.geometry.x[compat.geometry_dofmap(mesh)[:owned]]
    r, z = x[:, :, 0], x[:, :, 1]
    near = (r.max(axis=1) >= R - rho_c) & (r.min(axis=1) <= R + rho_c) & (z.min(axis=1) <= rho_c)
    return np.nonzero(near)[0].astype(np.int32)


def assembled(sf: SingularForcing, key: str, cells: np.ndarray) -> np.ndarray:
    """The vector of ``key`` made the old way: a form compiled on meshtags of ``cells``."""
    mesh = sf.mesh
    tags = dolfinx.mesh.meshtags(mesh, mesh.topology.dim, cells, np.ones_like(cells))
    vec = dolfinx.fem.petsc.assemble_vector(compat.compile_form(sf.ufl_form(key, tags)))
    vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    dolfinx.fem.petsc.set_bc(vec, sf.bcs)
    return vec


# 4.45 and 4.7 share 4.3's band's rectangle, 0.7 and 0.9 lie where rho_c = R/2 (so the drho
# form is used), 7.6 near the rim (rho_c = (Rout - R)/2)
FRONTS = (4.3, 4.45, 4.7, 0.7, 0.9, 7.6)


def layer_cells(mesh, rho_c: float) -> np.ndarray:
    """Every owned cell reaching within rho_c of the bottom: far more than the disc's."""
    owned = mesh.topology.index_map(mesh.topology.dim).size_local
    x = mesh.geometry.x[compat.geometry_dofmap(mesh)[:owned]]
    return np.nonzero(x[:, :, 1].min(axis=1) <= rho_c)[0].astype(np.int32)


def test_rebound_forms_give_the_vectors_of_forms_compiled_per_band(layer_slab):
    """b(R) and db/dR from the forms compiled once and bound to the cells that meet the cut-off
    disc are the same to the bit as those of forms compiled on meshtags of that rectangle's
    cells and of the whole layer: the cells outside the disc contribute exact zeros, and
    every band integrates its cells in order."""
    sf = SingularForcing(layer_slab.W, layer_slab.facet_tags, layer_slab.bcs, False, 8.0)
    slopes = set()
    for R in FRONTS:
        b, db = sf.forcing(R).array.copy(), sf.derivative(R).array.copy()
        rho_c, slope = cutoff_radius(R, 8.0)
        slopes.add(slope)
        for cells in (disc_cells(sf.mesh, R, rho_c), layer_cells(sf.mesh, rho_c)):
            assert cells.size > sf._band_cells.size
            want_db = assembled(sf, "dR", cells)
            if slope != 0.0:
                want_db.axpy(slope, assembled(sf, "drho", cells))
            assert np.array_equal(b, assembled(sf, "b", cells).array), R
            assert np.array_equal(db, want_db.array), R
        assert np.abs(b).max() > 0 and np.abs(db).max() > 0
    assert slopes == {0.0, 0.5, -0.5}


def test_a_band_rebuild_compiles_no_form(layer_slab, monkeypatch):
    """Each form is compiled (its UFL hashed, its kernel looked up) on the first band only; a
    rebuilt band binds the compiled forms to its cells."""
    calls = {"jit": 0, "bind": 0}

    def counting(name, function):
        def counted(*args, **kwargs):
            calls[name] += 1
            return function(*args, **kwargs)

        return counted

    monkeypatch.setattr(dolfinx.jit, "ffcx_jit", counting("jit", dolfinx.jit.ffcx_jit))
    monkeypatch.setattr(compat, "bind_cells", counting("bind", compat.bind_cells))
    sf = SingularForcing(layer_slab.W, layer_slab.facet_tags, layer_slab.bcs, False, 8.0)
    sf.vectors(0.7)  # b, dR and drho (rho_c = R/2)
    assert calls == {"jit": 3, "bind": 3}
    calls.update(jit=0, bind=0)
    for R in (0.3, 4.3, 7.6, 0.8):  # each front has cells of its own
        sf.vectors(R)
    assert calls["jit"] == 0
    assert calls["bind"] == 4 * 2 + 3  # b and dR on every band, drho at 0.3, 7.6 and 0.8


def step_load(line: BottomLine, R: float) -> np.ndarray:
    """Nodal loads of p = H(R - r): the unit step, integrated exactly (cut at R)."""
    F = np.zeros(line.num_nodes)
    for e in range(line.num_elements):
        if line.vertices[e] >= R:
            break
        rq, wq, xi = line.element_quadrature(e, 4, b=min(line.vertices[e + 1], R))
        F[2 * e : 2 * e + 3] += p2_basis(xi) @ (wq * line.weight(rq))
    return F


def test_subtraction_makes_the_front_converge_faster():
    """Deflection under a unit pressure step at R: successive-refinement differences near the
    front fall like h (rate ~1) when the step is loaded directly, and like h^2.5 or faster with
    the singular solution subtracted (the finite-element part then sees bounded forcing)."""
    R, Rout = 5.3, 8.0
    near = np.linspace(R - 1, R + 1, 401)
    direct, subtracted = [], []
    for h in (0.1, 0.05, 0.025):
        m = create_mesh(
            MeshParams(Rout=Rout, h_surface=h, h_rim=h, surface_layer=0.6, growth=1.1),
            cache_dir=None,
        )
        slab = Slab(m.mesh, m.facet_tags)
        line = slab.line
        direct.append(line.evaluate(slab.trace(slab.solve(slab.rhs(step_load(line, R)))), near))
        sf = SingularForcing(slab.W, m.facet_tags, slab.bcs, False, Rout)
        w_h = line.evaluate(slab.trace(slab.solve(sf.vectors(R)[0])), near)
        subtracted.append(w_h + surface_shape(near - R, cutoff_radius(R, Rout)[0]))

    def rate(ws):
        d1, d2 = np.abs(ws[0] - ws[1]).max(), np.abs(ws[1] - ws[2]).max()
        return np.log2(d1 / d2), d2

    rate_direct, _ = rate(direct)
    rate_sub, diff_sub = rate(subtracted)
    assert 0.7 < rate_direct < 1.4
    assert rate_sub > 2.3 and rate_sub > rate_direct + 1.0


def test_output_expression_is_one_kernel_for_every_front(layer_slab):
    """The singular displacement added to output fields is chi u_s at the front R, with R and
    the cut-off radius as constants: one expression (one compiled kernel) for every R. With R
    a literal, every written field compiled a new FFCx kernel (~1 s each on a new run)."""
    from femcell.fem import compat

    sf = SingularForcing(layer_slab.W, layer_slab.facet_tags, layer_slab.bcs, False, 8.0)
    u, _ = layer_slab.displacement(layer_slab.create_vector())
    xy = u.function_space.tabulate_dof_coordinates()[:, :2]
    exprs = []
    for R in (4.3, 0.7):
        exprs.append(sf.displacement_expression(R))
        compat.interpolate_expression(u, exprs[-1])
        x, z = xy[:, 0] - R, xy[:, 1]
        rho_c, _ = cutoff_radius(R, 8.0, RHO_MAX)
        chi = cutoff(np.sqrt(x * x + z * z), rho_c)
        with np.errstate(divide="ignore", invalid="ignore"):
            ur, uz = u_s(x, z)
        want = np.nan_to_num(np.stack([chi * ur, chi * uz], axis=1))  # u_s(0, 0) = 0
        assert np.abs(u.x.array.reshape(-1, 2)[: len(xy)] - want).max() < 1e-12
        assert np.abs(want).max() > 0.01  # the front is in the mesh
    assert exprs[0] is exprs[1]
