"""The local singular solution at the pressure step of the bubble front (paper appendix).

A jump of the film pressure by dp at r = R (higher on the gas side) loads the slab with a step.
Its local response is the planar Stokes solution, with x = r - R and rho^2 = x^2 + z^2,

    u_x = -dp z (1 + ln rho^2) / 4 pi,   u_z = -dp x (1 - ln rho^2) / 4 pi,
    p_s = dp (pi - 2 arctan(x / z)) / 2 pi,

which on z = 0 has sigma_xz = 0 and sigma_zz = -dp H(-x): exactly the step. We write the slab
solution as U = U_h + dp chi(rho) u_s, with a C^2 cut-off chi (1 for rho < rho_c/2, 0 beyond
rho_c). Substituting into the weak form, the finite-element part U_h sees the continuous part of
the load plus dp times a *bounded* right-hand side:

    v:  int_bottom (1 - chi) H(-x) v_z w  +  int_bottom u_z,s d_r chi v_r w
        + int_slab [ sigma(u_s) grad chi + div(u_s (x) grad chi + grad chi (x) u_s)
                     + hoop terms ] . v w
    q:  int_slab q [ w (grad chi . u_s) + chi u_s,r ]            (axisymmetric; w = r)

where the hoop terms ((sigma_rr - sigma_tt)/r, sigma_rz/r) of chi u_s are bounded near the
front (the pressure cancels in sigma_rr - sigma_tt and the logarithms in sigma_rz). Every other
term carries grad chi and vanishes near the singular point. The planar Stokes operator applied to
u_s is zero analytically, so it is never evaluated. For the planar cell the hoop terms vanish and
w = 1.

On the film side the slab's surface deflection is w = w_h + dp g(r - R), g(x) = chi(|x|) u_z,s(x,
0), continuous with g(0) = 0 and a logarithmic slope at the front (its tail integrals, the
film's psi: femcell.physics.singular_moments).
"""

from __future__ import annotations

import functools

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import ufl
from petsc4py import PETSc

from ..fem import compat
from ..fem.mesh import BOTTOM
from ..fem.slab_forms import weight as slab_weight

__all__ = [
    "RHO_MAX",
    "cutoff",
    "cutoff_radius",
    "surface_shape",
    "surface_shape_derivative",
    "surface_shape_drho_c",
    "SingularForcing",
]

RHO_MAX = 0.5  # largest cut-off radius of the singular subtraction (slab thicknesses)
FOUR_PI = 4.0 * np.pi


# -- the cut-off ------------------------------------------------------------------------------
def _smoothstep(s):
    """C^2 step: 0 at s <= 0, 1 at s >= 1 (the quintic 10 s^3 - 15 s^4 + 6 s^5)."""
    return s**3 * (10 - 15 * s + 6 * s**2)


def _smoothstep_derivative(s):
    return 30 * s**2 * (1 - s) ** 2


def _unit_interval(s: np.ndarray) -> np.ndarray:
    """s clipped to [0, 1] (np.clip's own overhead on small arrays cost more than its work)."""
    return np.minimum(np.maximum(s, 0.0), 1.0)


def cutoff(rho: np.ndarray, rho_c: float) -> np.ndarray:
    """chi(rho): 1 for rho <= rho_c/2, 0 for rho >= rho_c, C^2 in between."""
    s = _unit_interval(2 * np.asarray(rho, dtype=float) / rho_c - 1)
    return 1 - _smoothstep(s)


def _cutoff_drho_c(rho: np.ndarray, rho_c: float) -> np.ndarray:
    """d chi / d rho_c at fixed rho."""
    rho = np.asarray(rho, dtype=float)
    s = 2 * rho / rho_c - 1
    inside = (s > 0) & (s < 1)
    out = np.zeros_like(rho)
    out[inside] = _smoothstep_derivative(s[inside]) * 2 * rho[inside] / rho_c**2
    return out


def cutoff_radius(R: float, Rout: float, rho_max: float = RHO_MAX) -> tuple[float, float]:
    """Cut-off radius rho_c(R) and its derivative: the support stays clear of axis and rim.

    rho_c = min(rho_max, R/2, (Rout - R)/2), so the subtracted field vanishes on every Dirichlet
    boundary (axis, rim, top).
    """
    candidates = [(rho_max, 0.0), (0.5 * R, 0.5), (0.5 * (Rout - R), -0.5)]
    value, slope = min(candidates, key=lambda c: c[0])
    return value, slope


def _cutoff_ufl(rho, rho_c):
    s = 2 * rho / rho_c - 1
    return ufl.conditional(
        ufl.le(s, 0.0), 1.0, ufl.conditional(ufl.ge(s, 1.0), 0.0, 1 - _smoothstep(s))
    )


# -- the surface deflection of the singular solution -----------------------------------------
def _uz_surface(x: np.ndarray) -> np.ndarray:
    """u_z,s(x, 0) per unit dp: -x (1 - ln x^2) / 4 pi, with the limit 0 at x = 0."""
    x = np.asarray(x, dtype=float)
    out = np.zeros_like(x)
    nz = x != 0
    out[nz] = -x[nz] * (1 - np.log(x[nz] ** 2)) / FOUR_PI
    return out


def _inside_cutoff(function):
    """Evaluate ``function(x, rho_c)`` at the x with |x| < rho_c only, 0 elsewhere, where the
    cut-off and its derivatives vanish: most film nodes and quadrature points lie there, and
    the values inside are the same arithmetic on the same numbers."""

    @functools.wraps(function)
    def restricted(x, rho_c: float) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        out = np.zeros(x.shape)
        near = np.abs(x) < rho_c
        out[near] = function(x[near], rho_c)
        return out

    return restricted


@_inside_cutoff
def surface_shape(x: np.ndarray, rho_c: float) -> np.ndarray:
    """g(x) = chi(|x|) u_z,s(x, 0): the subtracted deflection per unit pressure jump."""
    return cutoff(np.abs(x), rho_c) * _uz_surface(x)


@_inside_cutoff
def surface_shape_drho_c(x: np.ndarray, rho_c: float) -> np.ndarray:
    """d g / d rho_c at fixed x."""
    return _cutoff_drho_c(np.abs(x), rho_c) * _uz_surface(x)


def _cutoff_derivative(rho: np.ndarray, rho_c: float) -> np.ndarray:
    """d chi / d rho at fixed rho_c."""
    rho = np.asarray(rho, dtype=float)
    s = _unit_interval(2 * rho / rho_c - 1)
    return np.where((s > 0) & (s < 1), -_smoothstep_derivative(s) * 2 / rho_c, 0.0)


def _uz_surface_derivative(x: np.ndarray) -> np.ndarray:
    """d u_z,s(x, 0) / dx per unit dp: -(1 - ln x^2 - 2) / 4 pi (log-singular at x = 0, where
    0 is returned: the quadrature points never sit on the front)."""
    x = np.asarray(x, dtype=float)
    out = np.zeros_like(x)
    nz = x != 0
    out[nz] = -(1 - np.log(x[nz] ** 2) - 2) / FOUR_PI
    return out


@_inside_cutoff
def surface_shape_derivative(x: np.ndarray, rho_c: float) -> np.ndarray:
    """d g / d x for g(x) = chi(|x|) u_z,s(x, 0) (finite away from x = 0)."""
    ax = np.abs(x)
    dchi = _cutoff_derivative(ax, rho_c) * np.sign(x)
    return cutoff(ax, rho_c) * _uz_surface_derivative(x) + dchi * _uz_surface(x)


# -- the finite-element right-hand side --------------------------------------------------------
class SingularForcing:
    """Right-hand side of the slab from the subtracted singular solution, per unit jump.

    ``vectors(R)`` returns (b, db/dR) for the front at R: the slab right-hand side is then
    rhs(continuous load) + dp * b, and its derivative with respect to R is dp * db/dR.

    Args:
        W: the slab's Taylor–Hood space.
        facet_tags: the slab facet tags.
        bcs: the slab's homogeneous Dirichlet conditions (applied to the vectors).
        planar: planar (2-D Cartesian) instead of axisymmetric.
        Rout: slab radius (for the cut-off radius).
        rho_max: largest cut-off radius.
        quadrature_degree: quadrature of the (bounded, non-smooth near the front) forcing.
    """

    def __init__(
        self,
        W,
        facet_tags,
        bcs,
        planar: bool,
        Rout: float,
        rho_max: float = RHO_MAX,
        quadrature_degree: int = 8,
    ):
        mesh = W.mesh
        self._W = W
        self.mesh, self.Rout, self.rho_max, self.bcs, self.planar = mesh, Rout, rho_max, bcs, planar
        self._R = dolfinx.fem.Constant(mesh, PETSc.ScalarType(0.5 * Rout))
        self._rho = dolfinx.fem.Constant(mesh, PETSc.ScalarType(rho_max))
        Rv, rhov = ufl.variable(self._R), ufl.variable(self._rho)
        v, q = ufl.TestFunctions(W)
        body, bottom = self._integrands(mesh, Rv, rhov, v, q, planar)
        self._integrals = {
            "b": (body, bottom),
            "dR": (ufl.diff(body, Rv), ufl.diff(bottom, Rv)),
            "drho": (ufl.diff(body, rhov), ufl.diff(bottom, rhov)),
        }
        self._metadata = {"quadrature_degree": quadrature_degree}
        self._ds = ufl.Measure(
            "ds", domain=mesh, subdomain_data=facet_tags, metadata=self._metadata
        )(BOTTOM)
        # The body forcing vanishes outside the cut-off disc: integrate it over the cells that
        # meet the disc only. Each form is compiled once; a new front binds it to its cells.
        self._boxes = _cell_boxes(mesh)
        self._band_front = None
        self._band_cells = None
        self._compiled = {}  # key -> compat.CompiledOnce, made on first use
        self._forms = {}  # key -> the form bound to the current band
        self._b = self._db = self._tmp = None
        self._cached_R = self._cached_dR = None  # fronts b and db/dR were assembled for
        self._output = None  # the output expression and its constants (displacement_expression)

    def _band(self, R: float, rho_c: float) -> None:
        """Point the forms at the cells whose bounding box comes within rho_c of the front
        (R, 0): outside the cut-off disc every term of the forcing is an exact zero, so the
        vectors are the same to the bit as over any larger band, and each costs only the
        disc's cells. Binding the compiled forms costs far less than the cells it saves."""
        if self._band_front == R:
            return
        r_lo, r_hi, z_lo = self._boxes
        dr = np.maximum(np.maximum(r_lo - R, R - r_hi), 0.0)
        cells = np.nonzero(dr * dr + z_lo * z_lo <= rho_c * rho_c)[0].astype(np.int32)
        if self._band_cells is None or not np.array_equal(cells, self._band_cells):
            self._band_cells = cells
            self._forms = {}  # bound on first use: most fronts never need the drho form
        self._band_front = R

    def ufl_form(self, key: str, cell_tags=None):
        """The UFL form of ``key`` ("b", "dR", "drho"): the body integrand over ``dx(1)`` of
        ``cell_tags`` plus the bottom integrand over the bottom facets (without tags for
        :func:`compat.compile_once`, whose forms are bound to each band's cells)."""
        body, bottom = self._integrals[key]
        dx = ufl.Measure("dx", domain=self.mesh, subdomain_data=cell_tags, metadata=self._metadata)
        return body * dx(1) + bottom * self._ds

    def _form(self, key: str):
        """The form of ``key`` ("b", "dR", "drho") on the current band: compiled on first use,
        then bound to each band's cells (a rebuilt band hashes and compiles no UFL)."""
        if key not in self._forms:
            if key not in self._compiled:
                self._compiled[key] = compat.compile_once(self.ufl_form(key))
            self._forms[key] = compat.bind_cells(self._compiled[key], self._band_cells)
        return self._forms[key]

    def support_dofs(self) -> np.ndarray:
        """This rank's owned slab dofs where b(R) or db/dR can be nonzero for some front: the
        dofs of every cell that reaches within rho_max of the bottom (the body forcing lives
        in the cut-off disc, the bottom terms on the bottom facets)."""
        W = self._W
        owned = W.dofmap.index_map.size_local * W.dofmap.index_map_bs
        cells = np.nonzero(self._boxes[2] <= self.rho_max)[0]
        dofs = np.unique(compat.cell_dofs(W)[cells].ravel())
        return dofs[dofs < owned]

    @staticmethod
    def _integrands(mesh, R, rho_c, v, q, planar: bool):
        X = ufl.SpatialCoordinate(mesh)
        r, z = X[0], X[1]
        x = r - R
        rho2 = x * x + z * z
        rho = ufl.sqrt(rho2)
        log = ufl.ln(rho2)
        u = ufl.as_vector([-z * (1 + log) / FOUR_PI, -x * (1 - log) / FOUR_PI])
        p = (np.pi - 2 * compat.atan2(x, z)) / (2 * np.pi)
        chi = _cutoff_ufl(rho, rho_c)
        gchi = ufl.grad(chi)
        sigma = -p * ufl.Identity(2) + ufl.grad(u) + ufl.grad(u).T
        # div sigma(chi u, chi p) with div sigma(u, p) = 0 (planar Stokes) taken analytically.
        div_sigma = sigma * gchi + ufl.div(ufl.outer(u, gchi) + ufl.outer(gchi, u))
        weight = slab_weight(X, planar)
        s_r = chi * u[0]
        s_z = chi * u[1]
        if planar:
            force = div_sigma
            divergence = ufl.dot(gchi, u)
        else:
            drs_dr = ufl.grad(s_r)[0]
            sigma_rz = ufl.grad(s_r)[1] + ufl.grad(s_z)[0]
            force = div_sigma + ufl.as_vector([2 * (drs_dr - s_r / r) / r, sigma_rz / r])
            divergence = r * ufl.dot(gchi, u) + s_r
        body = ufl.inner(force, v) * weight + q * divergence
        # On z = 0: the step minus its cut-off part, and the shear of the cut-off.
        step = ufl.conditional(ufl.lt(x, 0.0), 1.0, 0.0)
        uz0 = -x * (1 - ufl.ln(x * x + 1e-300)) / FOUR_PI
        bottom = ((1 - chi) * step * v[1] + uz0 * gchi[0] * v[0]) * weight
        return body, bottom

    def _assemble(self, form, out):
        if out is None:
            out = dolfinx.fem.petsc.assemble_vector(form)
        else:
            with out.localForm() as local:
                local.set(0.0)
            dolfinx.fem.petsc.assemble_vector(out, form)
        out.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        dolfinx.fem.petsc.set_bc(out, self.bcs)
        return out

    def vectors(self, R: float) -> tuple[PETSc.Vec, PETSc.Vec]:
        """(b(R), db/dR): the forcing per unit jump and its derivative (cached per R)."""
        return self.forcing(R), self.derivative(R)

    def forcing(self, R: float) -> PETSc.Vec:
        """b(R) alone (cached per R). A residual needs only b; the derivative is assembled
        when a Jacobian asks for it (not at the last iterate of a step, where none does)."""
        if self._cached_R != R:
            self._set_front(R)
            self._b = self._assemble(self._form("b"), self._b)
            self._cached_R = R
        return self._b

    def derivative(self, R: float) -> PETSc.Vec:
        """db/dR (cached per R), with the cut-off radius's dependence on R."""
        if self._cached_dR != R:
            slope = self._set_front(R)
            self._db = self._assemble(self._form("dR"), self._db)
            if slope != 0.0:
                self._tmp = self._assemble(self._form("drho"), self._tmp)
                self._db.axpy(slope, self._tmp)
            self._cached_dR = R
        return self._db

    def _set_front(self, R: float) -> float:
        """Point the forms at the front R; returns d rho_c / dR."""
        rho_c, slope = cutoff_radius(R, self.Rout, self.rho_max)
        self._band(R, rho_c)
        self._R.value = R
        self._rho.value = rho_c
        return slope

    def displacement_expression(self, R: float):
        """UFL vector chi u_s for the front at R (for adding to output fields).

        One expression serves every R: the front and the cut-off radius are Constants (of
        their own, so the forms' cached b(R) keep theirs). With R as a literal each output
        compiled a new kernel (~1 s of FFCx and gcc per written field on a new run)."""
        if self._output is None:
            R_c = dolfinx.fem.Constant(self.mesh, PETSc.ScalarType(R))
            rho_c = dolfinx.fem.Constant(self.mesh, PETSc.ScalarType(self.rho_max))
            X = ufl.SpatialCoordinate(self.mesh)
            x, z = X[0] - R_c, X[1]
            rho2 = x * x + z * z + 1e-300
            log = ufl.ln(rho2)
            chi = _cutoff_ufl(ufl.sqrt(rho2), rho_c)
            expr = chi * ufl.as_vector([-z * (1 + log) / FOUR_PI, -x * (1 - log) / FOUR_PI])
            self._output = (expr, R_c, rho_c)
        expr, R_c, rho_c = self._output
        R_c.value = R
        rho_c.value = cutoff_radius(R, self.Rout, self.rho_max)[0]
        return expr


def _cell_boxes(mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r_min, r_max, z_min) of every owned cell's vertices."""
    owned = mesh.topology.index_map(mesh.topology.dim).size_local
    x = mesh.geometry.x[compat.geometry_dofmap(mesh)[:owned]]
    return x[:, :, 0].min(axis=1), x[:, :, 0].max(axis=1), x[:, :, 1].min(axis=1)
