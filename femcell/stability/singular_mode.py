"""The singular subtraction at the front for a slab in azimuthal mode n.

A front at R(theta) = R + zeta cos(n theta) with the capillary jump dp(theta) = dp + dp~
cos(n theta) carries the local step solution with it (:mod:`femcell.physics.singular`): the
subtracted field is dp(theta) chi u_s(r - R(theta), z), whose cos(n theta) amplitude is, to
first order,

    dp~ chi u_s(r - R, z) + zeta dp d/dR [chi u_s(r - R, z)]

with u_s the planar step solution (u_x, 0, u_z in (r, theta, z); p_s). Its forcing of the
mode-n slab is the axisymmetric one (:class:`~femcell.physics.singular.SingularForcing`) plus
the terms that theta brings: for a field (U_r cos, 0, U_z cos; P cos) and D0 its
axisymmetric divergence, div sigma = -grad p + lap u + grad div u adds

    r:      -(n^2 / r^2) U_r          z:  -(n^2 / r^2) U_z
    theta:  (n / r) P - (2 n / r^2) U_r - (n / r) D0        (the sin(n theta) component)

in the body, all bounded at the front, and on the bottom the shear sigma_theta_z = -(n / r)
chi u_z,s that the subtracted field carries and the finite-element part must cancel. The
finite-element part then sees the continuous load plus dp~ b(R) + zeta dp db/dR.
"""

from __future__ import annotations

import numpy as np
import ufl

from ..fem import compat
from ..physics.singular import FOUR_PI, SingularForcing

__all__ = ["ModeSingularForcing", "cutoff_expression"]


def cutoff_expression(rho, rho_c):
    """The C^2 cut-off chi of :func:`femcell.physics.singular.cutoff` as a UFL expression (the
    same quintic; tests/stability/test_slab_mode.py compares the two)."""
    s = 2 * rho / rho_c - 1
    step = s**3 * (10 - 15 * s + 6 * s**2)
    return ufl.conditional(ufl.le(s, 0.0), 1.0, ufl.conditional(ufl.ge(s, 1.0), 0.0, 1 - step))


class ModeSingularForcing(SingularForcing):
    """:class:`~femcell.physics.singular.SingularForcing` for the slab of mode ``n``
    (:class:`femcell.fem.slab_mode.ModeSlab`: unknowns (U_+, U_z, U_-; P)).

    Args:
        W: the mode slab's space.
        facet_tags, bcs, Rout, rho_max, quadrature_degree: as the axisymmetric forcing.
        n: the azimuthal mode.
    """

    def __init__(self, W, facet_tags, bcs, Rout: float, n: int, rho_max: float = 0.5,
                 quadrature_degree: int = 8):  # fmt: skip
        self.n = int(n)
        super().__init__(W, facet_tags, bcs, False, Rout, rho_max, quadrature_degree)

    def _integrands(self, mesh, R, rho_c, v, q, planar: bool):
        n = self.n
        Vr, Vt, Vz = 0.5 * (v[0] + v[2]), 0.5 * (v[0] - v[2]), v[1]
        body, bottom = super()._integrands(mesh, R, rho_c, ufl.as_vector([Vr, Vz]), q, False)
        if n == 0:
            return body, bottom
        X = ufl.SpatialCoordinate(mesh)
        r, z = X[0], X[1]
        x = r - R
        rho2 = x * x + z * z
        log = ufl.ln(rho2)
        chi = cutoff_expression(ufl.sqrt(rho2), rho_c)
        Ux, Uz = -z * (1 + log) / FOUR_PI, -x * (1 - log) / FOUR_PI
        P = (np.pi - 2 * compat.atan2(x, z)) / (2 * np.pi)
        grad_chi = ufl.grad(chi)
        D0 = grad_chi[0] * Ux + grad_chi[1] * Uz + chi * Ux / r
        extra_r = -(n * n / (r * r)) * chi * Ux * Vr
        extra_z = -(n * n / (r * r)) * chi * Uz * Vz
        extra_t = ((n / r) * chi * P - (2 * n / (r * r)) * chi * Ux - (n / r) * D0) * Vt
        uz0 = -x * (1 - ufl.ln(x * x + 1e-300)) / FOUR_PI
        return body + (extra_r + extra_z + extra_t) * r, bottom - n * chi * uz0 * Vt
