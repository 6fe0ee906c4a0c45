"""Verification of the Taylor–Hood slab: manufactured solutions, exact and long-wave limits."""

from __future__ import annotations

import dolfinx.fem
import dolfinx.fem.petsc
import numpy as np
import pytest
import scipy.special as ss
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from femcell.fem.analytic import layer_deflection, layer_transfer
from femcell.fem.mesh import BOTTOM, MeshParams, create_mesh
from femcell.fem.slab import Slab, strain, surface_deflection, weighted_divergence


def load_vector(L, bcs) -> PETSc.Vec:
    """dolfinx's assembly of a linear form, ghosts summed, Dirichlet values set."""
    b = dolfinx.fem.petsc.assemble_vector(dolfinx.fem.form(L))
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    dolfinx.fem.petsc.set_bc(b, bcs)
    return b


# -- manufactured solution --------------------------------------------------------------------
def manufactured_errors(msh, tags, planar: bool, Rout: float):
    """Solve with the forcing of a smooth exact (u, p_s); return L2(u), H1(u), L2(p_s) errors.

    The exact field is not divergence free and its bottom traction is not a pure pressure, so
    the body force, the divergence source and both bottom traction components are exercised.
    It satisfies the slab's homogeneous Dirichlet conditions (u = 0 at top and rim, u_r = 0 on
    the axis) and is regular on the axis (u_r odd, u_z and p_s even in r).
    """
    slab = Slab(msh, tags, planar=planar)
    x = ufl.SpatialCoordinate(msh)
    r, z = x[0], x[1]
    u_e = ufl.as_vector(
        [
            r * (Rout**2 - r**2) * (1 - z) * (1 + z * z) / 4,
            (Rout**2 - r**2) * (1 - z) * ufl.cos(r * r + z) / 4,
        ]
    )
    p_e = ufl.cos(r * r) * ufl.exp(z)
    sigma = -p_e * ufl.Identity(2) + 2 * strain(u_e)
    if planar:
        div_sigma, div_u, w = ufl.div(sigma), ufl.div(u_e), 1
    else:
        hoop = -p_e + 2 * u_e[0] / r
        div_sigma = ufl.div(sigma) + ufl.as_vector([(sigma[0, 0] - hoop) / r, sigma[0, 1] / r])
        div_u, w = weighted_divergence(u_e, x, False) / r, r
    traction = ufl.dot(sigma, ufl.as_vector([0, -1]))
    v, q = ufl.TestFunctions(slab.W)
    dx = ufl.dx(metadata={"quadrature_degree": 8})
    ds = ufl.Measure("ds", domain=msh, subdomain_data=tags, metadata={"quadrature_degree": 8})
    L = (ufl.inner(-div_sigma, v) * w - q * div_u * w) * dx + ufl.inner(traction, v) * w * ds(
        BOTTOM
    )
    b = load_vector(L, slab.bcs)
    u_h, p_h = slab.displacement(slab.solve(b))
    e_u, e_p = u_h - u_e, p_h - p_e

    def norm(integrand):
        form = dolfinx.fem.form(integrand * dx)
        return np.sqrt(msh.comm.allreduce(dolfinx.fem.assemble_scalar(form), op=MPI.SUM))

    hoop_error = 0 if planar else e_u[0] ** 2 / r
    return np.array(
        [
            norm(ufl.inner(e_u, e_u) * w),
            norm(ufl.inner(ufl.grad(e_u), ufl.grad(e_u)) * w + hoop_error),
            norm(e_p * e_p * w),
        ]
    )


@pytest.mark.parametrize("planar", [False, True], ids=["axisymmetric", "planar"])
def test_manufactured_solution_rates(rectangle_mesh, planar):
    Rout = 2.0
    errors = [
        manufactured_errors(*rectangle_mesh(Rout, 2 * n, n), planar, Rout) for n in (4, 8, 16)
    ]
    rates = np.log2(errors[-2] / errors[-1])
    # Taylor–Hood P2/P1: u in L2 ~ h^3, u in H1 ~ h^2, p_s in L2 ~ h^2.
    assert rates[0] == pytest.approx(3.0, abs=0.15), rates
    assert rates[1] == pytest.approx(2.0, abs=0.15), rates
    assert rates[2] == pytest.approx(2.0, abs=0.15), rates
    assert errors[-1][0] < 1e-4


# -- exact finite-wavelength layer solution ---------------------------------------------------
@pytest.fixture(scope="module")
def slab20():
    m = create_mesh(MeshParams(Rout=20.0, h_surface=0.1), cache_dir=None)
    return {planar: Slab(m.mesh, m.facet_tags, planar=planar) for planar in (False, True)}


def test_layer_transfer_long_wave_limit():
    k = np.array([1e-3, 1e-2])
    assert np.allclose(layer_transfer(k) / (k**2 / 3), 1.0, rtol=2e-4)


@pytest.mark.parametrize("planar", [False, True], ids=["axisymmetric", "planar"])
@pytest.mark.parametrize("mode", [3, 8])
def test_exact_layer_solution(slab20, planar, mode):
    """p = J0(kr) (cos(kr) planar) on the layer: w = W(0; k) J0(kr), matched to 1e-3.

    k is chosen so that the load carries no net volume (J1(k Rout) = 0, sin(k Rout) = 0), which
    the confined incompressible slab requires of its deflection. The clamped rim still perturbs
    the infinite-layer solution in a boundary layer that decays like exp(-0.65 (Rout - r))
    (measured), so the comparison stops 8 thicknesses from the rim, where that perturbation is
    ~1e-4 of the amplitude; the discretisation error at h_surface = 0.1 is ~5e-5.
    """
    slab = slab20[planar]
    Rout = slab.line.Rout
    k = mode * np.pi / Rout if planar else ss.jn_zeros(1, mode)[-1] / Rout
    shape = (lambda r: np.cos(k * r)) if planar else (lambda r: ss.j0(k * r))
    w = slab.trace(slab.solve(slab.rhs(slab.line.load_from_function(shape))))
    r = slab.line.r
    exact = layer_deflection(r, k, planar=planar)
    away = r < Rout - 8
    assert np.max(np.abs(w - exact)[away]) < 1e-3 * np.max(np.abs(exact))


@pytest.mark.parametrize("planar", [False, True], ids=["axisymmetric", "planar"])
def test_long_wave_limit(slab20, planar):
    """A slowly varying load p = exp(-(r/L)^2): w -> -(1/3) lap p, error O(L^-2).

    The transfer function W(0; k) = k^2/3 - c k^4 + O(k^6) gives the next term exactly,
    w = -(1/3) lap p - c lap^2 p; adding it must reduce the error by a further factor ~L^2,
    which checks the long-wave limit and its first correction together.
    """
    slab = slab20[planar]
    Rout = slab.line.Rout
    k0 = 1e-2
    c = (k0**2 / 3 - layer_transfer(k0)) / k0**4
    r = slab.line.r
    away = (r > 1.0) & (r < Rout - 8)
    errors = []
    for L in (6.0, 12.0):
        s = (r / L) ** 2
        p = np.exp(-s)
        # Laplacians of exp(-(r/L)^2), planar (d^2/dr^2) or axisymmetric ((1/r)(r f')').
        if planar:
            lap = (4 * s - 2) / L**2 * p
            lap2 = (16 * s**2 - 48 * s + 12) / L**4 * p
        else:
            lap = (4 * s - 4) / L**2 * p
            lap2 = (16 * s**2 - 64 * s + 32) / L**4 * p
        w = slab.trace(
            slab.solve(
                slab.rhs(slab.line.load_from_function(lambda rr, L=L: np.exp(-((rr / L) ** 2))))
            )
        )
        scale = np.max(np.abs(w))
        leading = np.max(np.abs(w + lap / 3)[away]) / scale
        corrected = np.max(np.abs(w + lap / 3 + c * lap2)[away]) / scale
        errors.append((leading, corrected))
    (lead6, corr6), (lead12, corr12) = errors
    # Doubling L: the leading-order error falls ~4x (measured 3.5), the corrected one ~16x
    # (measured 12); at L = 12 they are 9% and 1.4% of max |w| (the k^4 coefficient c = 3/5 is
    # large, so "slowly varying" needs L ~ 10 thicknesses).
    assert lead12 < 0.1 and lead6 / lead12 > 3.0
    assert corr12 < 0.02 and corr6 / corr12 > 8.0


# -- structure of the operator ----------------------------------------------------------------
@pytest.fixture(scope="module")
def small_slab():
    m = create_mesh(MeshParams(Rout=4.0, h_surface=0.2, h_max=0.4), cache_dir=None)
    return Slab(m.mesh, m.facet_tags)


def test_confined_slab_conserves_volume(small_slab):
    """An incompressible slab clamped at top and rim cannot change the gap volume: int w r = 0."""
    line = small_slab.line
    w = small_slab.deflection(np.cos(line.r) + line.r**2)
    assert abs(line.integrate(w)) < 1e-10 * np.max(np.abs(w)) * line.Rout**2
    assert np.max(np.abs(w)) > 1e-3


def test_uniform_pressure_does_not_deform(small_slab):
    w = small_slab.deflection(np.full(small_slab.line.num_nodes, 3.0))
    assert np.max(np.abs(w)) < 1e-10


def test_compliance_symmetric_and_consistent(small_slab):
    C = small_slab.compliance()
    assert np.allclose(C, C.T, atol=1e-12 * np.abs(C).max())
    p = np.sin(small_slab.line.r)
    assert np.allclose(C @ (small_slab.line.mass_matrix @ p), small_slab.deflection(p), atol=1e-12)


def test_load_map_matches_dolfinx_assembly(small_slab):
    """Our bottom load vector equals dolfinx's own assembly of int p v_z r ds on the bottom."""
    import dolfinx

    slab = small_slab
    Vz, _ = slab.W.sub(0).sub(1).collapse()
    p = dolfinx.fem.Function(Vz)
    p.interpolate(lambda x: np.cos(2 * x[0]) + x[0])
    v, _ = ufl.TestFunctions(slab.W)
    x = ufl.SpatialCoordinate(slab.mesh)
    ds = ufl.Measure("ds", domain=slab.mesh, subdomain_data=slab.facet_tags)
    ref = load_vector(p * v[1] * x[0] * ds(BOTTOM), slab.bcs)
    ours = slab.pressure_rhs(np.cos(2 * slab.line.r) + slab.line.r)
    assert np.allclose(ours.array, ref.array, atol=1e-13)


def test_surface_deflection_api():
    r, w = surface_deflection(
        lambda r: np.exp(-(r**2)), Rout=4.0, h_surface=0.2, h_max=0.4, cache_dir=None
    )
    # the axis node: exactly 0 from dolfinx 0.5.2, ~3e-18 from 0.9.0's dof-coordinate tabulation
    assert np.all(np.diff(r) > 0) and r[0] == pytest.approx(0.0, abs=1e-14)
    assert r[-1] == pytest.approx(4.0)
    assert w[0] > 0  # a central pressure peak widens the gap at the centre
    assert np.isfinite(w).all()
