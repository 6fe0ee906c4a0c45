"""The rigid cell (``cell.rigid = true``): w = 0, no slab, no mesh, no finite elements.

With the gap fixed at b = 1 the liquid is incompressible in a rigid gap, so the lubrication
equation is quasi-static: the pressure is harmonic, p = Q ln(Rout / r) in the liquid (Q the
outflow, p(Rout) = 0). What is left of the coupled problem is its five scalars (R, Rdot, p_b,
Q, dp), closed by the *same* closures as the soft cell (:mod:`femcell.physics.front`: the
paper's front conditions with f1, f2, H / R and the injection laws, backward Euler or BDF2),
fed with the exact front values of the harmonic pressure:

    p(R+) = Q ln(Rout / R),   dp/dr(R+) = -Q / R,   b = 1,   sigma(R) = Q,

and with the swept volume of the kinematic condition exact in b = 1: sigma(R) dt = (1 - f1)
(R^2 - R_n^2) / 2. So with incompressible gas and no films R^2 = Rinit^2 + 2 Q0 t holds at
every step whatever dt, and p_b = Q0 ln(Rout / R) + 2 Gamma (1 + f2) + H / R to Newton's
tolerance. The film pressure at the nodes of a line (for profiles and output) is the exact
harmonic profile; there are no slab fields.

:class:`RigidModel` offers what the stepper, the ledger and the observers read of a
:class:`femcell.coupling.model.Model`; nothing here imports dolfinx or gmsh.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from ..config.scene import Scene
from ..fem.line import BottomLine
from ..physics.closure import FrontValues
from ..physics.front import BubbleClosure, InletClosure, film_factor
from ..physics.gas import InjectionLaw, injection_law
from ..physics.state import CoupledState, Scalars, StateLayout, scalar_index
from .convergence import ConvergenceFailure, SolveInfo

__all__ = ["RigidModel", "RigidProblem", "RigidFilm", "rigid_line"]


def rigid_line(Rout: float, h: float) -> BottomLine:
    """Uniform P2 nodes on [0, Rout] with elements of size <= h (output profiles only)."""
    E = max(1, math.ceil(Rout / h - 1e-9))
    return BottomLine(np.linspace(0.0, Rout, 2 * E + 1))


class RigidFilm:
    """What the stepper and the ledger read of a film, for the rigid gap b = 1.

    Args:
        line: the nodes the pressure profile is given at.
        closure: the front (or inlet) closure of the scene.
    """

    quasi_steady = False
    book_gap_volume = False  # a rigid gap never changes its volume

    def __init__(self, line: BottomLine, closure):
        self.line, self.closure = line, closure
        self.N = line.num_nodes
        self.layout = StateLayout(self.N)

    def enclosed_area(self, R: float) -> float:
        """int_0^R r dr: the gap volume inside R (pi -> 1/2)."""
        return 0.5 * R * R

    def flux_weight(self, r) -> np.ndarray:
        """omega(r) = r, the weight of the film flux."""
        return np.asarray(r, dtype=float)

    def pressure_nodes(self, s: Scalars) -> np.ndarray:
        """The harmonic liquid pressure Q ln(Rout / r), continued as p(R+) into r < R."""
        r = np.maximum(self.line.r, s.R)
        return s.Q * np.log(self.line.Rout / r)

    def pressure_profile(self, p: np.ndarray, s: Scalars) -> np.ndarray:
        out = np.array(p, dtype=float)
        out[self.line.r < s.R] = s.p_b
        return out


@dataclass
class _NoSlab:
    """The rigid cell has no slab: zero slab unknowns (what run summaries report)."""

    num_dofs: int = 0


@dataclass
class _NoLinearSolve:
    """No linear-solve state to checkpoint (the stepper asks every problem for it)."""

    def checkpoint(self) -> dict:
        return {}

    def restore(self, ck: dict) -> None:
        pass


class RigidProblem:
    """Newton on the five scalars of the rigid cell, in the coupled problem's vector layout
    (film unknowns y = (p, scalars) on the last rank) so that the stepper's vectors, predictor
    and checkpoints work unchanged."""

    def __init__(self, film: RigidFilm, comm: MPI.Comm, rtol: float, atol: float, max_it: int):
        self.film, self.comm = film, comm
        self.rtol, self.atol, self.max_it = rtol, atol, max_it
        self.nf = film.layout.size
        self.last = comm.size - 1
        self.n_local = self.nf if comm.rank == self.last else 0
        self.linear_solve = _NoLinearSolve()
        self.linearisation = None

    def create_vector(self) -> PETSc.Vec:
        v = PETSc.Vec().createMPI((self.n_local, self.nf), comm=self.comm)
        v.set(0.0)
        return v

    def split(self, X: PETSc.Vec) -> np.ndarray:
        y = np.empty(self.nf)
        if self.comm.rank == self.last:
            y[:] = X.getArray(readonly=True)
        self.comm.Bcast(y, root=self.last)
        return y

    def join(self, y: np.ndarray, X: PETSc.Vec) -> PETSc.Vec:
        if self.comm.rank == self.last:
            X.getArray()[:] = y
        return X

    def state_from(self, X: PETSc.Vec, t: float) -> CoupledState:
        return self.film.layout.state(self.split(X), t, np.zeros(self.film.N))

    def vector_from(self, state: CoupledState, X: PETSc.Vec | None = None) -> PETSc.Vec:
        X = self.create_vector() if X is None else X
        return self.join(self.film.layout.vector(state), X)

    # -- the scalar system --------------------------------------------------------------------
    def front_values(self, s: Scalars, prev_area: float) -> FrontValues:
        """The exact front values of the harmonic pressure in the rigid gap."""
        R, Q = s.R, s.Q
        area = self.film.enclosed_area(R) - prev_area
        return FrontValues(
            R=R,
            p=Q * math.log(self.film.line.Rout / R),
            dp_dR=-Q / R,
            b=1.0,
            db_dR=0.0,
            sigma=Q,
            dsigma_dR=0.0,
            dsigma_ddp=0.0,
            omega=R,
            domega_dR=1.0,
            swept_gap=area,
            dswept_gap_dR=R,
            swept_area=area,
            dswept_area_dR=R,
        )

    def system(self, s: Scalars, prev_area: float) -> tuple[np.ndarray, np.ndarray]:
        """(F, dF/dscalars): the closure rows with the chain rule through p(R+) and sigma."""
        fv = self.front_values(s, prev_area)
        rows = self.film.closure.residual(s, fv)
        J = rows.d_scalars.copy()
        iR, iQ = scalar_index("R"), scalar_index("Q")
        log_term = math.log(self.film.line.Rout / s.R)
        J[:, iQ] += rows.d_pR * log_term + rows.d_sigmaR
        J[:, iR] += rows.d_pR * fv.dp_dR + rows.d_bR * fv.db_dR
        return rows.residual, J

    def solve(
        self, prev: CoupledState, dt: float, X: PETSc.Vec, older: CoupledState | None = None
    ) -> SolveInfo:
        """Newton for one step from ``prev`` (BDF2 with ``older``); X holds guess and result.

        Raises:
            ConvergenceFailure: Newton did not reach the scene's tolerances.
        """
        self.film.closure.begin_step(prev, dt, older)
        states = [prev] if older is None else [prev, older]
        stencil = self.film.closure.step.stencil
        prev_area = stencil.combine([self.film.enclosed_area(st.R) for st in states])
        y = self.split(X)
        s = self.film.layout.scalars(y)
        F, J = self.system(s, prev_area)
        f0 = float(np.linalg.norm(F))
        for it in range(self.max_it + 1):
            fnorm = float(np.linalg.norm(F))
            if not np.isfinite(fnorm):
                raise ConvergenceFailure("DIVERGED_FNORM_NAN", it)
            if fnorm <= self.atol or fnorm <= self.rtol * f0:
                break
            if it == self.max_it:
                raise ConvergenceFailure("DIVERGED_MAX_IT", it)
            values = s.to_array() - np.linalg.solve(J, F)
            if values[scalar_index("R")] <= 0.0:  # keep the front inside the cell
                values[scalar_index("R")] = 0.5 * s.R
            s = Scalars.from_array(values)
            F, J = self.system(s, prev_area)
        self.join(self.film.layout.pack(self.film.pressure_nodes(s), s), X)
        reason = "CONVERGED_FNORM_ABS" if fnorm <= self.atol else "CONVERGED_FNORM_RELATIVE"
        return SolveInfo(it, reason, fnorm)


@dataclass
class RigidModel:
    """A scene's rigid cell: the line of output nodes, the scalar problem and what the stepper
    reads of a model (see the module docstring)."""

    scene: Scene
    film: RigidFilm
    problem: RigidProblem
    setup_s: dict
    slab: _NoSlab = field(default_factory=_NoSlab)
    band: tuple[float, float] | None = None
    cache_dir: object = None
    #: The injection law (Q0, p_a, V0), as :class:`femcell.coupling.model.Model` has it.
    law: InjectionLaw | None = None

    @classmethod
    def from_scene(cls, scene: Scene, comm: MPI.Comm = MPI.COMM_WORLD, **_ignored) -> RigidModel:
        """The rigid model of ``scene`` (its numerics.h_surface sets the output nodes)."""
        t0 = time.perf_counter()
        law = injection_law(scene.injection, scene.V0)
        closure = _closure(scene, law)
        film = RigidFilm(rigid_line(scene.cell.Rout, scene.numerics.h_surface), closure)
        num = scene.numerics
        problem = RigidProblem(film, comm, num.snes_rtol, num.snes_atol, num.snes_max_it)
        setup = {"setup": time.perf_counter() - t0}
        return cls(scene, film, problem, setup, law=law)

    def initial_state(self) -> CoupledState:
        """t = 0: R = Rinit (or the needle radius), the rigid-cell front speed Q0 / R."""
        sc, law = self.scene, self.law
        R = float(sc.bubble.Rinit if law.two_phase else sc.cell.r_inlet)
        Q = float(law.Q0 if not law.compressible else 0.0)
        s = Scalars(R=R, Q=Q, Rdot=float(law.Q0 / R) if law.two_phase else 0.0)
        return CoupledState(
            t=0.0, p=self.film.pressure_nodes(s), scalars=s, w=np.zeros(self.film.N)
        )

    def gap(self, state: CoupledState) -> np.ndarray:
        return np.ones(self.film.N)

    def pressure(self, state: CoupledState) -> np.ndarray:
        return self.film.pressure_profile(state.p, state.scalars)

    def outflow(self, state: CoupledState) -> float:
        """-r b^3 dp/dr at the rim: Q itself for the harmonic pressure."""
        return float(state.Q)

    def enclosed_gap_volume(self, state: CoupledState, R: float) -> float:
        return self.film.enclosed_area(R)

    def deposited_film(self, state: CoupledState) -> float:
        """Thickness m = f1(C Rdot) b of the films left behind (b = 1)."""
        return film_factor(self.scene.bubble.C * state.Rdot)[0]

    def slab_fields(self, X):
        """None: the rigid cell has no slab (the results writer writes no field files)."""
        return None


def _closure(scene: Scene, law: InjectionLaw):
    if not law.two_phase:
        return InletClosure(scene.cell.r_inlet, law)
    b = scene.bubble
    return BubbleClosure(b.Gamma, b.C, b.H, law)
