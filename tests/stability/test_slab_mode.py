"""The slab in one azimuthal mode: n = 0 is the axisymmetric slab, Bessel loads are exact, the
axis conditions matter, the singular subtraction moves with the mode."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.special as sps

import femcell
from femcell.fem import slab_mode
from femcell.fem.analytic import layer_deflection, layer_transfer
from femcell.fem.mesh import MeshParams, create_mesh
from femcell.fem.slab import Slab
from femcell.fem.slab import surface_deflection as axisymmetric_deflection
from femcell.fem.slab_mode import ModeSlab
from femcell.physics.singular import SingularForcing, cutoff, cutoff_radius, surface_shape
from femcell.stability.singular_mode import ModeSingularForcing

ROUT = 24.0  # wide enough that the clamped rim does not reach r < 6 (k = 0.5)
CASES = [(n, k) for n in (1, 2, 5) for k in (0.5, 1.5, 3.0)]


@pytest.fixture(scope="module")
def meshes():
    return {h: create_mesh(MeshParams(Rout=ROUT, h_surface=h), cache_dir=None) for h in (0.2, 0.1)}


def bessel_error(slab: ModeSlab, n: int, k: float, r_max: float = 6.0) -> float:
    """Max |w - T(k) J_n(k r)| on r < r_max (far from the clamped rim), over the exact peak."""
    line = slab.line
    w = slab.trace(slab.solve(slab.rhs(line.load_from_function(lambda r: sps.jv(n, k * r)))))
    exact = layer_deflection(line.r, k, mode=n)
    near = line.r < r_max
    return float(np.max(np.abs(w - exact)[near]) / np.max(np.abs(exact[near])))


def test_the_transfer_function_is_the_same_for_every_mode():
    r = np.linspace(0, 5, 11)
    for n in (0, 1, 4):
        assert np.allclose(
            layer_deflection(r, 1.3, mode=n), layer_transfer(1.3) * sps.jv(n, 1.3 * r)
        )


def test_mode_zero_is_the_axisymmetric_slab(meshes):
    m = meshes[0.2]
    axi, mode = Slab(m.mesh, m.facet_tags), ModeSlab(m.mesh, m.facet_tags, 0)
    C0, C1 = axi.compliance(), mode.compliance()
    assert np.max(np.abs(C0 - C1)) < 1e-12 * np.max(np.abs(C0))


def test_bessel_loads_converge_to_the_infinite_layer(meshes):
    """w under J_n(k r) cos(n theta) against T(k) J_n(k r) (docs/theory/stability.md), at two
    resolutions: within 1e-3 at h 0.2, and smaller at h 0.1, for every (n, k)."""
    errors = {}
    for h, m in meshes.items():
        for n in (1, 2, 5):
            slab = ModeSlab(m.mesh, m.facet_tags, n)
            for k in (0.5, 1.5, 3.0):
                errors[h, n, k] = bessel_error(slab, n, k)
    for n, k in CASES:
        assert errors[0.2, n, k] < 1e-3, (n, k, errors[0.2, n, k])
        assert errors[0.1, n, k] < errors[0.2, n, k], (n, k, errors[0.1, n, k])


def test_the_axis_condition_of_mode_one_matters(meshes, monkeypatch):
    """Mode 1 translates its axis: holding it fixed as for n >= 2 spoils the Bessel response."""
    m = meshes[0.2]
    good = bessel_error(ModeSlab(m.mesh, m.facet_tags, 1), 1, 1.5)
    monkeypatch.setattr(slab_mode, "AXIS_COMPONENTS", {0: (0, 2)})  # n = 1 as n >= 2
    wrong = bessel_error(ModeSlab(m.mesh, m.facet_tags, 1), 1, 1.5)
    assert good < 1e-3 and wrong > 10 * good


def test_surface_deflection_takes_the_mode():
    def load(r):
        return np.exp(-((r - 4) ** 2))

    options = dict(h_surface=0.2, cache_dir=None)
    r0, w0 = femcell.surface_deflection(load, 10.0, **options)
    r1, w1 = axisymmetric_deflection(load, 10.0, **options)
    assert np.array_equal(r0, r1) and np.max(np.abs(w0 - w1)) < 1e-14
    r3, w3 = femcell.surface_deflection(load, 10.0, mode=3, **options)
    assert np.array_equal(r3, r0) and 0.05 < np.max(np.abs(w3 - w0)) / np.max(np.abs(w0))
    with pytest.raises(ValueError, match="mode = 3"):
        femcell.surface_deflection(load, 10.0, mode=3, planar=True, **options)


def test_cutoff_expression_is_the_cutoff(meshes):
    import dolfinx
    import ufl

    from femcell.fem import compat
    from femcell.stability.singular_mode import cutoff_expression

    m = meshes[0.2].mesh
    V = compat.lagrange_space(m, 2)
    f = dolfinx.fem.Function(V)
    X = ufl.SpatialCoordinate(m)
    compat.interpolate_expression(f, cutoff_expression(ufl.sqrt((X[0] - 5) ** 2 + X[1] ** 2), 0.5))
    x = V.tabulate_dof_coordinates()
    assert np.max(np.abs(f.x.array - cutoff(np.hypot(x[:, 0] - 5, x[:, 1]), 0.5))) < 1e-13


@pytest.mark.parametrize("n", [2, 5])
def test_the_subtraction_of_mode_n_matches_a_plain_step_load(n):
    """A unit step load H(R - r) cos(n theta) solved plainly and by the singular subtraction
    (finite-element part plus g(r - R)) agree away from the front; without the terms that
    theta brings (the axisymmetric forcing on the mode slab) they do not."""
    R, Rout = 6.0, 12.0
    m = create_mesh(MeshParams(Rout=Rout, h_surface=0.1, bottom_points=(R,), surface_layer=0.5),
                    cache_dir=None)  # fmt: skip
    slab = ModeSlab(m.mesh, m.facet_tags, n)
    line = slab.line
    direct = slab.trace(slab.solve(slab.rhs(line.load_from_function(lambda r: (r < R) * 1.0))))
    g = surface_shape(line.r - R, cutoff_radius(R, Rout)[0])
    far = np.abs(line.r - R) > 1.0
    scale = np.max(np.abs(direct))
    forcing = ModeSingularForcing(slab.W, slab.facet_tags, slab.bcs, Rout, n)
    subtracted = slab.trace(slab.solve(forcing.forcing(R))) + g
    assert np.max(np.abs(direct - subtracted)[far]) < 3e-4 * scale
    axisymmetric = ModeSingularForcing(slab.W, slab.facet_tags, slab.bcs, Rout, 0)
    wrong = slab.trace(slab.solve(axisymmetric.forcing(R))) + g
    assert np.max(np.abs(direct - wrong)[far]) > 30 * np.max(np.abs(direct - subtracted)[far])
    e = 1e-7  # d b_s / dR (UFL) against differences (small: b_s is C^0 in R, see the docs)
    fd = (forcing.forcing(R + e).copy() - forcing.forcing(R - e).copy()) / (2 * e)
    d = forcing.derivative(R).copy()
    assert (fd - d).norm() < 1e-5 * d.norm()


def test_mode_zero_forcing_is_the_axisymmetric_forcing(meshes):
    m = meshes[0.2]
    axi, mode = Slab(m.mesh, m.facet_tags), ModeSlab(m.mesh, m.facet_tags, 0)
    a = SingularForcing(axi.W, axi.facet_tags, axi.bcs, False, ROUT).forcing(7.3)
    b = ModeSingularForcing(mode.W, mode.facet_tags, mode.bcs, ROUT, 0).forcing(7.3)
    wa, wb = axi.trace(axi.solve(a)), mode.trace(mode.solve(b))
    assert np.max(np.abs(wa - wb)) < 1e-12 * np.max(np.abs(wa))
