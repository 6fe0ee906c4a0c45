"""The slab's variational pieces in UFL: the axisymmetric/planar weight, strain, divergence,
the elastic energy, the displacement–pressure bilinear form of any Poisson ratio, and the
clamped and roller conditions (the operator of :mod:`femcell.fem.slab`; shared with the mode-n
slab, the manufactured-solution tests and the singular subtraction).
"""

from __future__ import annotations

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import ufl

from .mesh import AXIS, RIM, TOP

__all__ = [
    "bilinear_form",
    "check_poisson_ratio",
    "clamped_bcs",
    "elastic_energy_density",
    "pressure_scale",
    "strain",
    "weight",
    "weighted_divergence",
]


# -- UFL pieces, shared by the operator, the manufactured-solution tests and the singular
# -- subtraction ----------------------------------------------------------------------------
def weight(x, planar: bool):
    """Integration weight: r for the axisymmetric cell, 1 for the planar one."""
    return 1.0 if planar else x[0]


def strain(u):
    """The in-plane symmetric gradient (r, z components)."""
    return ufl.sym(ufl.grad(u))


def weighted_divergence(u, x, planar: bool):
    """weight * div u, written without 1/r: r (d_r u_r + d_z u_z) + u_r (axisymmetric)."""
    if planar:
        return ufl.div(u)
    return x[0] * ufl.div(u) + u[0]


def elastic_energy_density(u, v, x, planar: bool):
    """weight * 2 eps(u):eps(v), with the hoop strain u_r/r in the axisymmetric cell."""
    if planar:
        return 2 * ufl.inner(strain(u), strain(v))
    return 2 * x[0] * ufl.inner(strain(u), strain(v)) + 2 * u[0] * v[0] / x[0]


def check_poisson_ratio(nu: float) -> float:
    """nu as a float, refused outside [0, 1/2] (the scene checks ``cell.nu`` the same way)."""
    nu = float(nu)
    if not 0.0 <= nu <= 0.5:
        raise ValueError(f"cell.nu = {nu!r}: must be >= 0 and <= 0.5")
    return nu


def pressure_scale(nu: float) -> float:
    """sqrt(2 nu): the solid pressure is p_s = pressure_scale(nu) * (the pressure unknown)."""
    return 1.0 if nu == 0.5 else float(np.sqrt(2.0 * nu))


def bilinear_form(W, planar: bool, quadrature_degree: int, nu: float = 0.5):
    """The symmetric saddle-point form, weighted: a(u, v) - (p, div v) - (q, div u) at nu = 1/2;
    for nu < 1/2, with p_s = s pi and s = sqrt(2 nu),
    a(u, v) - s (pi, div v) - s (q, div u) - (1 - 2 nu) (pi, q)
    (the constraint div u + p_s / lambda = 0 times -s q, since s^2 / lambda = 1 - 2 nu)."""
    (u, p), (v, q) = ufl.TrialFunctions(W), ufl.TestFunctions(W)
    x = ufl.SpatialCoordinate(W.mesh)
    dx = ufl.dx(metadata={"quadrature_degree": quadrature_degree})
    if nu == 0.5:  # the incompressible form, unchanged to the bit
        return (
            elastic_energy_density(u, v, x, planar)
            - p * weighted_divergence(v, x, planar)
            - q * weighted_divergence(u, x, planar)
        ) * dx
    s = pressure_scale(nu)
    return (
        elastic_energy_density(u, v, x, planar)
        - s * p * weighted_divergence(v, x, planar)
        - s * q * weighted_divergence(u, x, planar)
        - (1.0 - 2.0 * nu) * p * q * weight(x, planar)
    ) * dx


def clamped_bcs(W, facet_tags, clamped=(TOP, RIM), roller=(AXIS,), values=None):
    """u = ``values`` (default 0) on the ``clamped`` facets; u_r = 0 on the ``roller`` facets.

    The default is the cell: clamped top and rim, u_r = 0 on the axis (regularity, or planar
    symmetry). A travelling-wave strip clamps its top and both ends and has no roller.
    """
    fdim = W.mesh.topology.dim - 1
    V, _ = W.sub(0).collapse()
    u_data = dolfinx.fem.Function(V)
    if values is not None:
        u_data.interpolate(values)
    facets = np.concatenate([facet_tags.find(tag) for tag in clamped])
    dofs_u = dolfinx.fem.locate_dofs_topological((W.sub(0), V), fdim, facets)
    bcs = [dolfinx.fem.dirichletbc(u_data, dofs_u, W.sub(0))]
    if roller:
        Vr, _ = W.sub(0).sub(0).collapse()
        zero_r = dolfinx.fem.Function(Vr)
        facets = np.concatenate([facet_tags.find(tag) for tag in roller])
        dofs_r = dolfinx.fem.locate_dofs_topological((W.sub(0).sub(0), Vr), fdim, facets)
        bcs.append(dolfinx.fem.dirichletbc(zero_r, dofs_r, W.sub(0).sub(0)))
    return bcs
