"""The incompressible slab in one azimuthal Fourier mode n, on the same (r, z) mesh.

The slab is linear and invariant in theta, so a load p(r) cos(n theta) on its bottom excites
one mode,

    u_r = U_r(r, z) cos(n theta),  u_theta = U_theta(r, z) sin(n theta),
    u_z = U_z(r, z) cos(n theta),  p_s = P(r, z) cos(n theta),

a 2-D problem per n with three displacement components. With the strain of the mode (the
common factor cos or sin dropped)

    e_rr = d_r U_r,  e_zz = d_z U_z,  2 e_rz = d_z U_r + d_r U_z,
    r e_tt = U_r + n U_theta,  2 r e_rt = r d_r U_theta - U_theta - n U_r,
    2 r e_tz = r d_z U_theta - n U_z,  r div u = r d_r U_r + U_r + n U_theta + r d_z U_z,

the weak form is the theta-integral of the 3-D one, weighted by r:
int (2 e(U):e(V) - P div V - Q div U) r dr dz = int_bottom p V_z r dr. n = 0 is the
axisymmetric slab of :mod:`femcell.fem.slab` plus a torsion U_theta that no pressure excites.

Unknowns. The in-plane components are carried as U_+ = U_r + U_theta and U_- = U_r - U_theta
(space order (U_+, U_z, U_-), so that component 1 is u_z as in the axisymmetric slab), which
turns the regularity conditions on the axis r = 0 into plain Dirichlet conditions:

* n = 0: U_r = U_theta = 0 (U_+ = U_- = 0), U_z free (its radial slope vanishes weakly);
* n = 1: u_z ~ cos(theta) must vanish, and the in-plane motion is a translation
  (u_x = U_r cos^2 - U_theta sin^2 independent of theta): U_+ = 0, U_z = 0, U_- free;
* n >= 2: every component vanishes, U_+ = U_- = U_z = 0.

Like :class:`~femcell.fem.slab.Slab` the operator is assembled and factored once per (mesh, n)
(MUMPS LDL^T: the form is symmetric); every map to the bottom line (loads, trace,
compliance) is the axisymmetric slab's.
Only the incompressible slab (nu = 1/2) has modes here.
"""

from __future__ import annotations

from collections.abc import Callable

import dolfinx
import numpy as np
import ufl
from mpi4py import MPI

from . import compat
from .mesh import AXIS, DEFAULT_CACHE, RIM, TOP, MeshParams, create_mesh
from .slab import Slab
from .slab import surface_deflection as axisymmetric_deflection
from .slab_forms import clamped_bcs

__all__ = ["ModeSlab", "mode_strain", "surface_deflection"]

#: The axis components held at zero for each mode (0: U_+, 1: U_z, 2: U_-); n >= 2: all.
AXIS_COMPONENTS = {0: (0, 2), 1: (0, 1)}


def mode_strain(u, x, n):
    """(r e_rr, r e_zz, r e_rz, r e_tt, r e_rt, r e_tz) and r div of a mode-n field u = (U_+,
    U_z, U_-): every component times r, so that no 1/r appears before the weight."""
    r = x[0]
    Ur, Ut, Uz = 0.5 * (u[0] + u[2]), 0.5 * (u[0] - u[2]), u[1]
    g = ufl.grad
    rdiv = r * g(Ur)[0] + Ur + n * Ut + r * g(Uz)[1]
    return (
        r * g(Ur)[0],
        r * g(Uz)[1],
        0.5 * r * (g(Ur)[1] + g(Uz)[0]),
        Ur + n * Ut,
        0.5 * (r * g(Ut)[0] - Ut - n * Ur),
        0.5 * (r * g(Ut)[1] - n * Uz),
    ), rdiv


def mode_form(W, n: int, quadrature_degree: int):
    """The symmetric saddle-point form of mode n, weighted by r (module docstring). n enters
    as a Constant: as a literal, FFCx 0.5 fails on the blocks where U_+ and U_- combine to a
    plain number (n = 1)."""
    (u, p), (v, q) = ufl.TrialFunctions(W), ufl.TestFunctions(W)
    n = dolfinx.fem.Constant(W.mesh, float(n))
    x = ufl.SpatialCoordinate(W.mesh)
    dx = ufl.dx(metadata={"quadrature_degree": quadrature_degree})
    eu, div_u = mode_strain(u, x, n)
    ev, div_v = mode_strain(v, x, n)
    weights = (2, 2, 4, 2, 4, 4)  # 2 e:e with the off-diagonal components twice
    energy = sum(c * a * b for c, a, b in zip(weights, eu, ev)) / x[0]
    return (energy - p * div_v - q * div_u) * dx


class ModeSlab(Slab):
    """The factored slab operator of azimuthal mode ``n`` with the bottom-line maps of
    :class:`~femcell.fem.slab.Slab` (``rhs``, ``trace``, ``compliance``, ``deflection``): a
    load p(r) cos(n theta) gives the cos(n theta) amplitude w(r) of the surface deflection.

    Args:
        mesh: dolfinx mesh of [0, Rout] x [0, 1] (the axisymmetric slab's mesh).
        facet_tags: facet tags with BOTTOM, TOP, RIM, AXIS.
        n: the azimuthal mode, >= 0.
        quadrature_degree: quadrature of the form (the hoop terms are rational in r).
        mesh_params: the parameters the mesh was made from.
    """

    def __init__(
        self,
        mesh,
        facet_tags,
        n: int,
        quadrature_degree: int = 5,
        mesh_params: MeshParams | None = None,
    ):
        if int(n) != n or n < 0:
            raise ValueError(f"mode n = {n!r}: must be an integer >= 0")
        self.n = int(n)
        super().__init__(
            mesh, facet_tags, planar=False, quadrature_degree=quadrature_degree,
            factorization="cholesky", mesh_params=mesh_params, clamped=(TOP, RIM), roller=(),
        )  # fmt: skip

    def _space(self, mesh):
        return compat.mixed_space(mesh, components=3)

    def _boundary_conditions(self, W, facet_tags) -> list:
        bcs = clamped_bcs(W, facet_tags, self.clamped, roller=())
        fdim = W.mesh.topology.dim - 1
        axis = facet_tags.find(AXIS)
        for c in AXIS_COMPONENTS.get(self.n, (0, 1, 2)):
            Vc, _ = W.sub(0).sub(c).collapse()
            dofs = dolfinx.fem.locate_dofs_topological((W.sub(0).sub(c), Vc), fdim, axis)
            bcs.append(dolfinx.fem.dirichletbc(dolfinx.fem.Function(Vc), dofs, W.sub(0).sub(c)))
        return bcs

    def _form(self, W, planar: bool, quadrature_degree: int):
        return mode_form(W, self.n, quadrature_degree)


def surface_deflection(
    pressure: Callable[[np.ndarray], np.ndarray],
    Rout: float,
    *,
    planar: bool = False,
    mode: int = 0,
    nu: float = 0.5,
    comm: MPI.Comm = MPI.COMM_WORLD,
    cache_dir=DEFAULT_CACHE,
    **mesh_options,
) -> tuple[np.ndarray, np.ndarray]:
    """Static surface deflection of the slab under a bottom load p(r) cos(mode theta).

    Args:
        pressure: vectorised callable p(r) (non-dimensional, scale G b0/d).
        Rout: slab radius in slab thicknesses.
        planar: the 2-D Cartesian slab (mode 0 only).
        mode: the azimuthal mode n >= 0; 0 is the axisymmetric slab
            (:func:`femcell.fem.slab.surface_deflection`).
        nu: Poisson's ratio (mode 0 any 0 <= nu <= 1/2; other modes 1/2 only).
        comm: MPI communicator (the answer is the same on every rank).
        cache_dir: where meshes are cached (None: no cache).
        **mesh_options: :class:`femcell.fem.mesh.MeshParams` fields.

    Returns:
        (r, w): the bottom P2 node radii and the cos(mode theta) amplitude of u_z(r, 0).
    """
    if mode == 0:
        return axisymmetric_deflection(
            pressure, Rout, planar=planar, nu=nu, comm=comm, cache_dir=cache_dir, **mesh_options
        )
    if planar or nu != 0.5:
        raise ValueError(f"mode = {mode!r}: azimuthal modes need the axisymmetric slab, nu = 1/2")
    slab_mesh = create_mesh(MeshParams(Rout=Rout, **mesh_options), comm=comm, cache_dir=cache_dir)
    slab = ModeSlab(slab_mesh.mesh, slab_mesh.facet_tags, mode, mesh_params=slab_mesh.params)
    w = slab.trace(slab.solve(slab.rhs(slab.line.load_from_function(pressure))))
    return slab.line.r.copy(), w
