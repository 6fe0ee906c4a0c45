"""From a scene to a solvable coupled problem: mesh, slab, film closure, SNES.

Only what the scene needs is built: a single-phase scene gets the inlet closure (no front
conditions, no singular subtraction, no gas law beyond Q = Q0); a two-phase scene without
surface tension gets no singular subtraction (its pressure has no jump); only compressible
injection laws look at p_a. A compressible slab (``cell.nu`` < 1/2) books the change of the
whole gap's volume in the injection law and carries the pressure step at the front without the
singular subtraction (the subtracted local solution is the incompressible one).
"""

from __future__ import annotations

import math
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
from ..physics.gas import InjectionLaw, injection_law
from ..physics.singular import RHO_MAX
from ..physics.state import CoupledState, Scalars
from .problem import CoupledProblem

__all__ = ["Model", "band_for", "band_moves", "front_band_width", "mesh_params"]

#: Band ends are multiples of this (slab thicknesses), so that runs reuse cached band meshes.
BAND_QUANTUM = 0.5
#: Room kept behind the front in a new band: the cut-off zone and one quantum (fronts retreat
#: too, and the zone must stay inside until the next rebuild).
BAND_BEHIND = RHO_MAX + BAND_QUANTUM
#: A band is rebuilt once the front is within RHO_MAX + margin of one of its inner ends; the
#: margin is at least this, and twice the last step's move (the next step may be as long).
BAND_MARGIN = 0.25


def has_jump(scene: Scene) -> bool:
    """Whether the film pressure jumps at the front (surface tension)."""
    return scene.two_phase and (scene.bubble.Gamma > 0 or scene.bubble.H > 0)


def front_band_width(scene: Scene) -> float:
    """The width of the refined band that follows the front; 0: the whole-surface layer (or no
    layer at all: only a pressure jump with singular subtraction needs one)."""
    if not (has_jump(scene) and scene.numerics.singular_subtraction):
        return 0.0
    return scene.numerics.front_band


def band_for(scene: Scene, R: float) -> tuple[float, float]:
    """The band [r0, r1] for a front at R: BAND_BEHIND behind it, the rest of the width ahead
    (the front mostly moves outwards), both ends rounded outwards to BAND_QUANTUM, clipped to
    the slab [0, Rout]."""
    q, Rout = BAND_QUANTUM, scene.cell.Rout
    r0 = max(0.0, q * math.floor((R - BAND_BEHIND) / q))
    r1 = min(Rout, q * math.ceil((R - BAND_BEHIND + front_band_width(scene)) / q))
    return r0, r1


def band_moves(scene: Scene, band: tuple[float, float], R: float, dR: float) -> bool:
    """Whether the front at R, moved by dR in the last step, is too close to an inner end of
    ``band`` (an end at the axis or the rim never needs to move)."""
    need = RHO_MAX + max(BAND_MARGIN, 2 * abs(dR))
    r0, r1 = band
    return (r0 > 0.0 and R - r0 < need) or (r1 < scene.cell.Rout and r1 - R < need)


def mesh_params(scene: Scene, band: tuple[float, float] | None = None) -> MeshParams:
    """The slab mesh a scene asks for; ``band``: the surface layer only over r in that band
    (a scene with a front band, :func:`front_band_width`)."""
    num = scene.numerics
    extra = {}
    if not scene.two_phase:
        # the needle radius is a mesh vertex, and the log profile near it is resolved
        extra.update(
            bottom_points=(scene.cell.r_inlet,), h_axis=min(num.h_surface, scene.cell.r_inlet)
        )
    if has_jump(scene) and num.singular_subtraction:
        extra.update(surface_layer=RHO_MAX)  # resolve the cut-off zone of the subtraction
        extra.update(layer_band=band)
    return MeshParams.from_numerics(num, scene.cell.Rout, **extra)


@dataclass
class Model:
    """A scene's mesh, slab, film, coupled problem and injection law."""

    scene: Scene
    slab: Slab
    film: Film
    problem: CoupledProblem
    setup_s: dict
    #: (r0, r1) of the surface layer that follows the front, None: no band (the whole surface).
    band: tuple[float, float] | None = None
    cache_dir: object = DEFAULT_CACHE  # the mesh cache, for rebuilds on a moved band
    #: The injection law, built once from the scene: it owns Q0, p_a and V0 (the closure, the
    #: volume ledger and the events read them off it, not off the scene).
    law: InjectionLaw | None = None

    def __post_init__(self) -> None:
        if self.law is None:
            self.law = scene_law(self.scene)

    @classmethod
    def from_scene(
        cls,
        scene: Scene,
        comm: MPI.Comm = MPI.COMM_WORLD,
        cache_dir=DEFAULT_CACHE,
        closure=None,
        quasi_steady: bool = False,
        slab: Slab | None = None,
        band: tuple[float, float] | None = None,
    ) -> Model:
        """Build everything; ``closure`` overrides the scene's (used by quasi-steady runs).

        Passing the ``slab`` of an earlier model reuses its factorisation and compliance when
        the scene asks for the same mesh and geometry (parameter studies). A scene with a
        front band (:func:`front_band_width`) gets ``band``, default the band around the
        initial front (:func:`band_for`); other scenes ignore it.
        """
        timings = {}
        t0 = time.perf_counter()
        law = scene_law(scene)
        closure = closure or default_closure(scene, law)
        if not front_band_width(scene):
            band = None
        elif band is None:  # around the front: the initial one, or a quasi-steady study's
            band = band_for(scene, closure.R if quasi_steady else scene.bubble.Rinit)
        params, planar = mesh_params(scene, band), scene.cell.geometry == "planar"
        nu = scene.cell.nu
        if slab is None or slab.mesh_params != params or slab.planar != planar or slab.nu != nu:
            slab_mesh = create_mesh(params, comm=comm, cache_dir=cache_dir)
            slab = Slab(
                slab_mesh.mesh, slab_mesh.facet_tags, planar=planar, mesh_params=params, nu=nu
            )
        timings["mesh"] = time.perf_counter() - t0
        timings["assemble"], timings["factor"] = slab.timings.assemble, slab.timings.factor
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
        return cls(scene, slab, film, problem, timings, band, cache_dir, law)

    # -- states -----------------------------------------------------------------------------
    def initial_state(self) -> CoupledState:
        """t = 0: undeformed slab (w = 0), so no pressure load yet (p = 0); R = Rinit."""
        sc, N, law = self.scene, self.film.N, self.law
        R = float(sc.bubble.Rinit if law.two_phase else sc.cell.r_inlet)
        s = Scalars(R=R, Q=float(law.Q0 if not law.compressible else 0.0))
        if law.two_phase:
            # a rigid-cell estimate of the initial front speed helps the first Newton solve
            omega = self.film.flux_weight(np.array([R]))[0]
            s = s.replace(Rdot=float(law.Q0 / omega))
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


def scene_law(scene: Scene) -> InjectionLaw:
    """The injection law of a scene (its ``[injection]`` section and resolved V0)."""
    return injection_law(scene.injection, scene.V0)


def default_closure(scene: Scene, law: InjectionLaw | None = None):
    """The scene's closure at the inlet (single phase) or the front, with its injection law
    (default: built from the scene)."""
    law = scene_law(scene) if law is None else law
    if not law.two_phase:
        return InletClosure(scene.cell.r_inlet, law)
    b = scene.bubble
    return BubbleClosure(b.Gamma, b.C, b.H, law)


def quasi_steady_closure(scene: Scene, R: float, control: str, value: float):
    b = scene.bubble
    return QuasiSteadyClosure(R, b.Gamma, b.H, control, value)
