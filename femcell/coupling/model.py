"""From a scene to a solvable coupled problem: mesh, slab, film closure, SNES.

Only what the scene needs is built: a single-phase scene gets the inlet closure (no front
conditions, no singular subtraction, no gas law beyond Q = Q0); a two-phase scene without
surface tension gets no singular subtraction (its pressure has no jump); only compressible
injection laws look at p_a. A compressible slab (``cell.nu`` < 1/2) books the change of the
whole gap's volume in the injection law and carries the pressure step at the front without the
singular subtraction (the subtracted local solution is the incompressible one).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import dolfinx
import numpy as np
from mpi4py import MPI

from ..config.scene import Scene
from ..fem import compat
from ..fem.line import p2_basis_derivative
from ..fem.mesh import DEFAULT_CACHE, MeshParams, create_mesh
from ..fem.slab import Slab
from ..physics.film import Film
from ..physics.front import BubbleClosure, InletClosure, QuasiSteadyClosure, film_factor
from ..physics.gas import injection_law
from ..physics.singular import RHO_MAX
from ..physics.state import CoupledState, Scalars
from .problem import CoupledProblem

__all__ = ["Model", "mesh_params"]


def has_jump(scene: Scene) -> bool:
    """Whether the film pressure jumps at the front (surface tension)."""
    return scene.two_phase and (scene.bubble.Gamma > 0 or scene.bubble.H > 0)


def mesh_params(scene: Scene) -> MeshParams:
    """The slab mesh a scene asks for."""
    num = scene.numerics
    extra = {}
    if not scene.two_phase:
        # the needle radius is a mesh vertex, and the log profile near it is resolved
        extra.update(
            bottom_points=(scene.cell.r_inlet,), h_axis=min(num.h_surface, scene.cell.r_inlet)
        )
    if has_jump(scene) and num.singular_subtraction:
        extra.update(surface_layer=RHO_MAX)  # resolve the cut-off zone of the subtraction
    return MeshParams.from_numerics(num, scene.cell.Rout, **extra)


@dataclass
class Model:
    """A scene's mesh, slab, film and coupled problem."""

    scene: Scene
    slab: Slab
    film: Film
    problem: CoupledProblem
    setup_s: dict

    @classmethod
    def from_scene(
        cls,
        scene: Scene,
        comm: MPI.Comm = MPI.COMM_WORLD,
        cache_dir=DEFAULT_CACHE,
        closure=None,
        quasi_steady: bool = False,
        slab: Slab | None = None,
    ) -> Model:
        """Build everything; ``closure`` overrides the scene's (used by quasi-steady runs).

        Passing the ``slab`` of an earlier model reuses its factorisation and compliance when
        the scene asks for the same mesh and geometry (parameter studies).
        """
        timings = {}
        t0 = time.perf_counter()
        params, planar = mesh_params(scene), scene.cell.geometry == "planar"
        nu = scene.cell.nu
        if slab is None or slab.mesh_params != params or slab.planar != planar or slab.nu != nu:
            slab_mesh = create_mesh(params, comm=comm, cache_dir=cache_dir)
            slab = Slab(
                slab_mesh.mesh, slab_mesh.facet_tags, planar=planar, mesh_params=params, nu=nu
            )
        timings["mesh"] = time.perf_counter() - t0
        timings["assemble"], timings["factor"] = slab.timings.assemble, slab.timings.factor
        closure = closure or default_closure(scene)
        film = Film(
            slab.line,
            closure,
            subtract_singular=scene.numerics.singular_subtraction and nu == 0.5,
            rho_max=RHO_MAX,
            quasi_steady=quasi_steady,
            book_gap_volume=nu < 0.5,
        )
        num = scene.numerics
        t0 = time.perf_counter()
        problem = CoupledProblem(
            slab,
            film,
            solver=num.solver,
            rtol=num.snes_rtol,
            atol=num.snes_atol,
            max_it=num.snes_max_it,
            petsc_options=dict(num.petsc),
        )
        timings["compliance"] = slab.timings.compliance
        timings["problem"] = time.perf_counter() - t0
        return cls(scene, slab, film, problem, timings)

    # -- states -----------------------------------------------------------------------------
    def initial_state(self) -> CoupledState:
        """t = 0: undeformed slab (w = 0), so no pressure load yet (p = 0); R = Rinit."""
        sc, N = self.scene, self.film.N
        R = float(sc.bubble.Rinit if sc.two_phase else sc.cell.r_inlet)
        s = Scalars(R=R, Q=float(sc.injection.Q0 if not sc.compressible else 0.0))
        if sc.two_phase:
            # a rigid-cell estimate of the initial front speed helps the first Newton solve
            omega = self.film.flux_weight(np.array([R]))[0]
            s = s.replace(Rdot=float(sc.injection.Q0 / omega))
        return CoupledState(t=0.0, p=np.zeros(N), scalars=s, w=np.zeros(N))

    def gap(self, state: CoupledState) -> np.ndarray:
        """b = 1 + w at the nodes (singular part included)."""
        return 1.0 + self.film.deflection(state.w, state.scalars)

    def pressure(self, state: CoupledState) -> np.ndarray:
        return self.film.pressure_profile(state.p, state.scalars)

    def outflow(self, state: CoupledState) -> float:
        """Q_out = -omega b^3 dp/dr at the rim, from the pressure polynomial (a check on Q)."""
        line = self.film.line
        e = line.num_elements - 1
        dp = p2_basis_derivative(np.array([1.0]))[:, 0] @ state.p[-3:] / line.sizes[e]
        b = self.gap(state)[-1]
        return float(-self.film.flux_weight(np.array([line.Rout]))[0] * b**3 * dp)

    def enclosed_gap_volume(self, state: CoupledState, R: float) -> float:
        """int_0^R b omega dr (flux weight: r, or Rout planar) = area + psi(0) - psi(R)."""
        psi0, psiR = self.film.total_psi(state.w, state.scalars, np.array([0.0, R]))
        return self.film.enclosed_area(R) + psi0 - psiR

    def deposited_film(self, state: CoupledState) -> float:
        """Thickness m = f1(C Rdot) b(R) of the films the front leaves behind."""
        sc = self.scene
        f1, _ = film_factor(sc.bubble.C * state.Rdot)
        bR = 1.0 + float(self.film.line.evaluate(state.w, state.R)[0])
        return f1 * bR

    def slab_fields(self, X):
        """(u, p_s) Functions of the slab for output, singular part included."""
        problem = self.problem
        x, y = problem.slab_part(X)
        u, p = self.slab.displacement(x)
        s = self.film.layout.scalars(y)
        if self.film.subtract and s.dp != 0.0:
            expr = problem.singular.displacement_expression(s.R)
            extra = dolfinx.fem.Function(u.function_space)
            compat.interpolate_expression(extra, expr)
            u.x.array[:] += s.dp * extra.x.array
        return u, p


def default_closure(scene: Scene):
    law = injection_law(scene)
    if not scene.two_phase:
        return InletClosure(scene.cell.r_inlet, law)
    b = scene.bubble
    return BubbleClosure(b.Gamma, b.C, b.H, law)


def quasi_steady_closure(scene: Scene, R: float, control: str, value: float):
    b = scene.bubble
    return QuasiSteadyClosure(R, b.Gamma, b.H, control, value)
