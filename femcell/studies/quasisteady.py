"""Quasi-steady solutions and the choking boundary (paper section 4.1, Fig. 8).

With the front fixed at R and the time derivative of the gap dropped, the liquid region obeys
0 = div(b^3 grad p): the flux sigma = Q is uniform and dp/dr = -Q/(omega b^3). Imposing the
bubble pressure p_b (the control the paper uses, because Q has two solutions just below its
maximum) gives Q and the gap; the same slab, film and Newton solver as the time-dependent runs
do the work, with :class:`femcell.physics.front.QuasiSteadyClosure` in place of the front
conditions.

:func:`pressure_branch` continues the solution in p_b from 0 upwards (natural continuation
with step control: the step grows while Newton is easy, and is halved when it fails), until the
gap nearly closes, Q saturating on the way (:func:`quasi_steady_branch`: the same from a scene
and a gap). :func:`max_flux` reads the largest Q off that branch: the quasi-steady estimate of
the largest flux the cell sustains with the bubble at R. :func:`boundary_gap` finds the gap at
which that largest flux is a given one.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
from mpi4py import MPI

from ..config.scene import Scene
from ..coupling.model import Model, quasi_steady_closure
from ..coupling.predictor import deviation, extrapolate_vector
from ..coupling.problem import ConvergenceFailure
from ..physics.state import CoupledState, Scalars

__all__ = [
    "QuasiSteadyBranch",
    "MaxFlux",
    "BoundaryGap",
    "FluxStudy",
    "quasi_steady_model",
    "pressure_branch",
    "quasi_steady_branch",
    "max_flux",
    "boundary_gap",
    "write_branch_csv",
]

_COLUMNS = ("p_b", "Q", "b_min", "r_bmin")


@dataclass(frozen=True)
class QuasiSteadyBranch:
    """Quasi-steady solutions at fixed R along increasing bubble pressure.

    Attributes:
        R: the front position.
        p_b, Q, b_min, r_bmin: one entry per converged solution: the bubble pressure, the
            flux, the smallest gap and where it is.
        profiles: (p_b, b, p) of each solution, if kept.
        r: the radii of the profiles.
        stop: why the continuation ended.
    """

    R: float
    p_b: list = field(default_factory=list)
    Q: list = field(default_factory=list)
    b_min: list = field(default_factory=list)
    r_bmin: list = field(default_factory=list)
    profiles: list = field(default_factory=list)  # (p_b, b, p) if kept
    r: np.ndarray | None = field(default=None, repr=False, compare=False)
    stop: str = ""

    def arrays(self) -> dict:
        """p_b, Q, b_min, r_bmin as numpy arrays."""
        return {k: np.array(getattr(self, k)) for k in _COLUMNS}

    def to_dict(self) -> dict:
        """R, stop and the columns (lists of floats), JSON-ready; without the profiles."""
        columns = {k: [float(v) for v in getattr(self, k)] for k in _COLUMNS}
        return dict(R=float(self.R), stop=self.stop, **columns)

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)


def quasi_steady_model(scene: Scene, R: float, comm=MPI.COMM_WORLD, slab=None) -> Model:
    """The coupled model of ``scene``'s cell with the front fixed at R and p_b imposed.

    For a single-phase scene with R = cell.r_inlet this is the steady state of the needle
    injection itself (same mesh, the pressure uniform inside the needle).
    """
    if not 0 < R < scene.cell.Rout:
        raise ValueError(f"R = {R!r}: must be inside the cell, 0 < R < Rout = {scene.cell.Rout}")
    closure = quasi_steady_closure(scene, R, "p_b", 0.0)
    return Model.from_scene(scene, comm, closure=closure, quasi_steady=True, slab=slab)


def _rigid_guess(model: Model, p_b: float) -> CoupledState:
    """The undeformed cell's solution: p = p_b ln(Rout/r)/ln(Rout/R) (or linear, planar)."""
    film, N = model.film, model.film.N
    r, Rout, R = film.line.r, film.line.Rout, film.closure.R
    if film.line.planar:
        p = p_b * (Rout - r) / (Rout - R)
        Q = p_b * Rout / (Rout - R)
    else:
        p = p_b * np.log(Rout / np.maximum(r, 1e-12)) / np.log(Rout / R)
        Q = p_b / np.log(Rout / R)
    s = Scalars(R=R, p_b=p_b, Q=float(Q), dp=film.closure.Gamma * 2 + film.closure.H / R)
    return CoupledState(t=0.0, p=p, scalars=s, w=np.zeros(N))


class _Continuation:
    """Quasi-steady solves at increasing p_b, each from an extrapolated guess."""

    def __init__(self, model: Model, p0: float):
        self.model, self.problem, self.film = model, model.problem, model.film
        self.X, self.X_prev, self.X_try = (self.problem.create_vector() for _ in range(3))
        self.state = _rigid_guess(model, p0)
        self.problem.vector_from(self.state, self.X)
        self.p_b, self.last_step = 0.0, None

    def solve(self, target: float, X0=None):
        """(state, gap, iterations) at p_b = target, from X0 or the extrapolated branch."""
        if X0 is not None:
            X0.copy(self.X_try)
        else:
            if self.last_step:
                ratio = (target - self.p_b) / self.last_step
                extrapolate_vector(self.X_try, self.X, self.X_prev, ratio)
            else:
                self.X.copy(self.X_try)
        self.film.closure.value = target
        info = self.problem.solve(self.state, None, self.X_try)
        new = self.problem.state_from(self.X_try, 0.0)
        b = self.model.gap(new)
        if not np.all(np.isfinite(b)) or b.min() <= 0:
            raise ConvergenceFailure("DIVERGED_FNORM_NAN", info.iterations, "gap closed")
        return new, b, info.iterations

    def accept(self, target: float, state: CoupledState):
        self.X.copy(self.X_prev)
        self.X_try.copy(self.X)
        self.last_step, self.p_b, self.state = target - self.p_b, target, state


def _predictor_error(branch: QuasiSteadyBranch, p: float, Q: float, b_min: float) -> float:
    """Distance of (Q/|Q|, b_min) at p from the line through the last two branch points (from
    the last point alone, for the second)."""
    if len(branch.Q) == 1:
        return max(abs(b_min - branch.b_min[-1]), abs(Q - branch.Q[-1]) / max(abs(Q), 1.0))
    p1, p0 = branch.p_b[-1], branch.p_b[-2]
    ratio = (p - p1) / (p1 - p0)
    db = deviation(b_min, branch.b_min[-1], branch.b_min[-2], ratio)
    dQ = deviation(Q, branch.Q[-1], branch.Q[-2], ratio)
    return max(abs(db), abs(dQ) / max(abs(Q), 1.0))


def pressure_branch(
    model: Model,
    p_b_max: float = 2000.0,
    b_stop: float = 0.03,
    dp0: float = 1.0,
    dp_max: float = 50.0,
    max_change: float = 0.01,
    keep_profiles: bool = False,
    max_solves: int = 600,
) -> QuasiSteadyBranch:
    """Continue the quasi-steady solution from p_b ~ 0 until b_min < b_stop (or p_b_max).

    Step control on the predictor: a step is accepted if Newton converges and b_min and Q/Q
    differ from their linear extrapolation along p_b by at most ``max_change`` (the first
    step: change by at most 10 max_change), so steps are long where the branch is straight and
    short where Q saturates and the gap closes. An accepted step lets the next grow (x1.5, or
    x1.2 after a hard Newton solve); a rejected one is halved (down to 1e-4 dp0).
    """
    film = model.film
    branch = QuasiSteadyBranch(R=film.closure.R, r=film.line.r.copy())
    cont = _Continuation(model, dp0)
    dp = dp0
    for _ in range(max_solves):
        target = cont.p_b + dp
        try:
            new, b, its = cont.solve(target)
            Q = new.Q
            if branch.Q:
                err = _predictor_error(branch, target, Q, float(b.min()))
                limit = max_change if len(branch.Q) > 1 else 10 * max_change
                if err > limit:
                    raise ConvergenceFailure("STEP_TOO_LARGE", its, f"predictor error {err:.2g}")
        except (ConvergenceFailure, FloatingPointError) as exc:
            dp *= 0.5
            if dp < 1e-4 * dp0:
                return replace(branch, stop=f"continuation failed at p_b = {cont.p_b:.6g}: {exc}")
            continue
        cont.accept(target, new)
        i = int(np.argmin(b))
        branch.p_b.append(target)
        branch.Q.append(Q)
        branch.b_min.append(float(b[i]))
        branch.r_bmin.append(float(film.line.r[i]))
        if keep_profiles:
            branch.profiles.append((target, b.copy(), model.pressure(new).copy()))
        if b[i] < b_stop:
            return replace(branch, stop=f"b_min < {b_stop}")
        if target >= p_b_max:
            return replace(branch, stop=f"p_b >= {p_b_max}")
        dp = min((1.5 if its <= 4 else 1.2) * dp, dp_max, p_b_max - target)
    return replace(branch, stop="too many solves")


def _refine_maximum(
    model: Model, branch: QuasiSteadyBranch, rtol: float = 1e-4
) -> tuple[float, float, float]:
    """Golden-section search of Q(p_b) around the branch's largest sample: (Q, p_b, b_min)."""
    a = branch.arrays()
    k = int(np.argmax(a["Q"]))
    if k == 0 or k == a["Q"].size - 1:
        return float(a["Q"][k]), float(a["p_b"][k]), float(a["b_min"][k])
    lo, hi = a["p_b"][k - 1], a["p_b"][k + 1]
    cont = _Continuation(model, lo)
    cache = {}

    def Q_at(p):
        if p not in cache:
            state, b, _ = cont.solve(p, X0=cont.X)  # every solve starts from the nearest one
            cache[p] = (state.Q, float(b.min()))
            cont.X_try.copy(cont.X)
            cont.state = state
        return cache[p][0]

    Q_at(a["p_b"][k])
    g = (np.sqrt(5) - 1) / 2
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    while hi - lo > rtol * hi:
        if Q_at(x1) > Q_at(x2):
            hi, x2 = x2, x1
            x1 = hi - g * (hi - lo)
        else:
            lo, x1 = x1, x2
            x2 = lo + g * (hi - lo)
    p_best = max(cache, key=lambda p: cache[p][0])
    return cache[p_best][0], p_best, cache[p_best][1]


@dataclass(frozen=True)
class MaxFlux:
    """The largest quasi-steady flux with the front at R = Rout - gap, and where it occurs."""

    Rout: float
    gap: float
    R: float
    geometry: str
    Q_max: float
    Q_max_over_Rout: float
    p_b_at_max: float
    b_min_at_max: float
    solutions: int  # converged points on the branch
    stop: str  # why the branch ended
    wall_s: float
    h_surface: float
    branch: QuasiSteadyBranch = field(repr=False, compare=False)

    def to_dict(self) -> dict:
        """The numbers (JSON-ready), without the branch."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "branch"}

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON (what ``femcell quasisteady --gap`` prints)."""
        return json.dumps(self.to_dict(), indent=indent)


@dataclass(frozen=True)
class BoundaryGap:
    """The gap Rout - R at which the largest quasi-steady flux Q_max/Rout is ``Q_over_Rout``
    (the middle of ``bracket``), of a cell of ``geometry``."""

    Rout: float
    Q_over_Rout: float
    gap: float
    bracket: tuple[float, float]
    geometry: str

    def to_dict(self) -> dict:
        """The numbers, JSON-ready."""
        return dict(
            Rout=self.Rout,
            Q_over_Rout=self.Q_over_Rout,
            gap=self.gap,
            bracket=list(self.bracket),
            geometry=self.geometry,
        )

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON (what ``femcell quasisteady --target`` prints)."""
        return json.dumps(self.to_dict(), indent=indent)


class FluxStudy:
    """Quasi-steady flux maxima of one scene's cell at several front positions on one mesh: the
    slab (its factorisation and compliance) is built by the first solve and reused."""

    def __init__(self, scene: Scene, comm=MPI.COMM_WORLD):
        self.scene, self.comm = scene, comm
        self._slab = None

    @property
    def slab(self):
        """The study's slab once a solve has built it (other models of the same mesh may reuse
        its factorisation), else None."""
        return self._slab

    def max_flux(self, gap: float, **branch_kw) -> MaxFlux:
        """The largest quasi-steady Q with the front at R = Rout - gap (see
        :func:`pressure_branch` for ``branch_kw``)."""
        t0 = time.perf_counter()
        scene, Rout = self.scene, self.scene.cell.Rout
        model = quasi_steady_model(scene, Rout - gap, self.comm, slab=self._slab)
        self._slab = model.slab
        branch = pressure_branch(model, **branch_kw)
        if not branch.Q:
            raise RuntimeError(f"gap = {gap}: no quasi-steady solution converged ({branch.stop})")
        Q_max, p_at, b_at = _refine_maximum(model, branch)
        return MaxFlux(
            Rout=Rout,
            gap=gap,
            R=Rout - gap,
            geometry=scene.cell.geometry,
            Q_max=Q_max,
            Q_max_over_Rout=Q_max / Rout,
            p_b_at_max=p_at,
            b_min_at_max=b_at,
            solutions=len(branch.Q),
            stop=branch.stop,
            wall_s=time.perf_counter() - t0,
            h_surface=scene.numerics.h_surface,
            branch=branch,
        )


def quasi_steady_branch(
    scene: Scene, gap: float, comm=MPI.COMM_WORLD, **branch_kw
) -> QuasiSteadyBranch:
    """The quasi-steady solutions of ``scene``'s cell with the front at R = Rout - gap, along
    increasing bubble pressure (:func:`pressure_branch`, whose options ``branch_kw`` are)."""
    model = quasi_steady_model(scene, scene.cell.Rout - gap, comm)
    return pressure_branch(model, **branch_kw)


def max_flux(scene: Scene, gap: float, comm=MPI.COMM_WORLD, **branch_kw) -> MaxFlux:
    """The largest quasi-steady Q with the front at R = Rout - gap (one gap; several gaps of
    one scene share their mesh through :class:`FluxStudy`)."""
    return FluxStudy(scene, comm).max_flux(gap, **branch_kw)


def boundary_gap(
    scene: Scene,
    Q_over_Rout: float,
    lo: float = 1.0,
    hi: float = 15.0,
    rtol: float = 5e-3,
    comm=MPI.COMM_WORLD,
    **branch_kw,
) -> BoundaryGap:
    """The gap Rout - R at which Q_max/Rout equals ``Q_over_Rout`` (bisection between the gaps
    ``lo`` and ``hi`` to ``rtol``: Q_max grows as the bubble nears the rim, so a smaller gap
    sustains more).

    Raises:
        ValueError: ``Q_over_Rout`` is not between Q_max/Rout at ``hi`` and at ``lo``.
    """
    study = FluxStudy(scene, comm)

    def q(g):
        return study.max_flux(g, **branch_kw).Q_max_over_Rout

    q_lo, q_hi = q(lo), q(hi)
    if not q_hi < Q_over_Rout < q_lo:
        raise ValueError(
            f"Q/Rout = {Q_over_Rout} is not between Q_max/Rout at gap {hi} "
            f"({q_hi:.4f}) and at gap {lo} ({q_lo:.4f})"
        )
    while (hi - lo) / hi > rtol:
        mid = 0.5 * (lo + hi)
        if q(mid) > Q_over_Rout:
            lo = mid
        else:
            hi = mid
    return BoundaryGap(
        Rout=scene.cell.Rout,
        Q_over_Rout=Q_over_Rout,
        gap=0.5 * (lo + hi),
        bracket=(lo, hi),
        geometry=scene.cell.geometry,
    )


def write_branch_csv(path: str | Path, branch: QuasiSteadyBranch, Rout: float) -> Path:
    """The continuation as CSV: p_b, Q, Q_over_Rout, b_min, r_bmin (every digit)."""
    a = branch.arrays()
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["p_b", "Q", "Q_over_Rout", "b_min", "r_bmin"])
        for row in zip(a["p_b"], a["Q"], a["Q"] / Rout, a["b_min"], a["r_bmin"]):
            w.writerow([repr(float(v)) for v in row])
    return Path(path)
