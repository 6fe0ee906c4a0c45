"""Travelling-wave studies: strip sizes, single solutions, branches in Rdot, the critical speed.

Truncation. Ahead of the front, linearise the lubrication equation -Rdot w = (1+w)^3 p' + q
about the far field p = -q x + c, w = 0: p~' = (3q - Rdot) w. With the slab's long-wave response
w = -p''/3 this is p~'' = -(3 / (3q - Rdot)) p~', so the far field is approached like
exp(-x / ell), ell = (3q - Rdot) / 3 (= 2 Rdot / 3 without films). ell grows linearly with Rdot,
so the strip must too: L_plus = L_elastic + decays * ell. Where ell is shorter than the slab
thickness (small Rdot, retreating fronts, thick films) the slow decay is the elastic one of the
clamped strip (an e-fold length of about 1.7 ahead and 1.4 behind, measured), which L_elastic
covers. Doubling both lengths changes q and dp by less than 1e-6
(tests/studies/test_travelling.py and the Fig. 10 demo).

Continuation. Solutions are followed from Rdot = 0 (where the static solution is the Newton
guess) outwards in both directions, halving the step where Newton fails. On the retreating side
the gap behind the front closes: b_min falls linearly with Rdot and Newton stops converging as
b_min -> 0. The critical speed is bracketed by bisection between the last converged and the
first failed Rdot, and also estimated by extrapolating b_min(Rdot) linearly to zero.

The study's results: :func:`travelling_wave` gives one solution as a :class:`WaveResult`,
:func:`wave_branch` a continued branch as a :class:`WaveBranch`; each has ``to_json()``, what
``femcell wave`` prints.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..config.scene import Scene
from ..config.validation import SceneError
from ..fem.strip import StripParams
from ..physics.front import film_factor
from ..physics.travelling import StripOperator, TravellingWave, WaveSolution, WaveSolveError

__all__ = [
    "WaveParams",
    "WaveResult",
    "WaveBranch",
    "BRANCH_COLUMNS",
    "critical_retreat_speed",
    "decay_length",
    "gap_minimum",
    "strip_for",
    "travelling_wave",
    "wave_branch",
    "wave_params",
    "wave_summary",
    "wave_solution",
    "wave_solver",
    "write_branch_csv",
    "write_profiles_csv",
]

BRANCH_COLUMNS = ("Rdot", "Gamma", "C", "q", "dp", "m", "b_min", "x_bmin", "iterations")
_SOLVERS: dict[StripParams, TravellingWave] = {}


#: a dip of the gap below the far-field gap 1 counts as a minimum only when deeper than this
#: (far out the profile carries round-off wiggles of ~1e-11 about b = 1, which mean nothing)
GAP_DIP_TOL = 1e-6


def gap_minimum(sol: WaveSolution, tol: float = GAP_DIP_TOL) -> dict:
    """Where the gap really is narrowest: ``b_min``, ``x_bmin`` and ``b_min_where``.

    ``b_min_where`` is "interior" when b has a local minimum inside the strip that lies more
    than ``tol`` below the far-field gap b = 1 (then ``x_bmin`` is its position, the front's
    frame); otherwise the gap is nowhere narrower than far away, ``b_min_where`` is
    "far field", ``x_bmin`` is None and ``b_min`` is 1 up to ``tol`` (the raw argmin would sit
    on a round-off wiggle near an end of the strip, e.g. x ~ 319, which means nothing).
    """
    order = np.argsort(sol.x, kind="stable")
    b = sol.b[order]
    i = int(np.argmin(b))
    inside = 0 < i < b.size - 1
    if inside and b[i] < 1.0 - tol:
        return {"b_min": float(b[i]), "x_bmin": float(sol.x[order][i]), "b_min_where": "interior"}
    return {"b_min": float(b[i]), "x_bmin": None, "b_min_where": "far field"}


def wave_summary(sol: WaveSolution) -> dict:
    """The solution's JSON scalars with ``x_bmin`` taken from :func:`gap_minimum`."""
    return {**sol.summary(), **gap_minimum(sol)}


@dataclass(frozen=True)
class WaveParams:
    """The front's surface-tension parameters: the static capillary parameter ``Gamma`` and
    the film parameter ``C`` (capillary number Ca = C Rdot); a scene's ``bubble.Gamma`` and
    ``bubble.C``."""

    Gamma: float = 0.0
    C: float = 0.0


def wave_params(scene_or_params: Scene | WaveParams) -> WaveParams:
    """The :class:`WaveParams` of a scene (its bubble's Gamma and C), or the ones given."""
    if isinstance(scene_or_params, WaveParams):
        return scene_or_params
    if isinstance(scene_or_params, Scene):
        return WaveParams(scene_or_params.bubble.Gamma, scene_or_params.bubble.C)
    raise TypeError(f"expected a Scene or WaveParams, got {type(scene_or_params).__name__}")


@dataclass(frozen=True)
class WaveResult:
    """One travelling-wave solution: its scalars (:meth:`WaveSolution.summary`) with the
    narrowest gap as :func:`gap_minimum` finds it, and the solution itself (its profiles
    ``x``, ``b``, ``p``).

    Attributes:
        Rdot, Gamma, C: the imposed front speed and the surface-tension parameters.
        q, dp, m: the far-field flux, the additional pressure drop, the film thickness.
        b_min: the smallest gap.
        x_bmin: where it is (None when the gap is nowhere narrower than far away).
        iterations: SNES iterations.
        b_min_where: "interior" or "far field".
        solution: the solver's solution.
    """

    Rdot: float
    Gamma: float
    C: float
    q: float
    dp: float
    m: float
    b_min: float
    x_bmin: float | None
    iterations: int
    b_min_where: str
    solution: WaveSolution = field(repr=False, compare=False)

    @classmethod
    def of(cls, solution: WaveSolution) -> WaveResult:
        return cls(**wave_summary(solution), solution=solution)

    def to_dict(self) -> dict:
        """The scalars (every field but the solution), JSON-ready."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "solution"}

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON (what ``femcell wave --Rdot`` prints)."""
        return json.dumps(self.to_dict(), indent=indent)


def decay_length(Rdot: float, C: float = 0.0) -> float:
    """ell = (3q - Rdot)/3 ahead of the front, with q = (1 - f1) Rdot (b(0) ~ 1); 0 if negative."""
    q = (1.0 - film_factor(C * Rdot)[0]) * Rdot
    return max((3.0 * q - Rdot) / 3.0, 0.0)


def strip_for(
    Rdot_max: float,
    C: float = 0.0,
    *,
    refine: float = 1.0,
    L_elastic: float = 24.0,
    decays: float = 14.0,
) -> StripParams:
    """A strip long and fine enough for every Rdot up to ``Rdot_max`` (and any retreat).

    Args:
        Rdot_max: the fastest advance to be solved on this strip.
        C: the film parameter (films shorten the decay length).
        refine: mesh refinement factor (2 halves every size near the front).
        L_elastic: length for the elastic transients (both ends).
        decays: decay lengths ell (see :func:`decay_length`) added ahead of the front.
    """
    if refine <= 0:
        raise ValueError(f"refine = {refine!r}: must be > 0")
    ell = decay_length(max(Rdot_max, 0.0), C)
    return StripParams(
        L_minus=L_elastic,
        L_plus=L_elastic + decays * ell,
        h_front=0.01 / refine,
        h_surface=0.025 / refine,
        h_far=float(np.clip(ell / 8.0, 0.25, 0.5)) / refine,
        h_max=0.5,
    )


def wave_solver(params: StripParams) -> TravellingWave:
    """The solver on this strip, built (meshed, factored, compliance) once per process.

    Raises:
        SceneError: Under ``mpirun`` with more than one rank: the strip problem is serial (a
            small dense Newton problem; on two ranks PETSc failed in the strip's boundary
            values and the ranks crashed).
    """
    from mpi4py import MPI

    if MPI.COMM_WORLD.size > 1:
        raise SceneError(
            f"the travelling-wave strip runs on one process, not {MPI.COMM_WORLD.size}: run"
            " without mpirun (a reduced-model run reads the tables a serial run has built)"
        )
    if params not in _SOLVERS:
        _SOLVERS[params] = TravellingWave(StripOperator(params))
    return _SOLVERS[params]


class _Path:
    """The last two converged (Rdot, X) of a continuation: the secant predictor's points."""

    def __init__(self, Rdot: float, X: np.ndarray):
        self.points = [(float(Rdot), X)]

    def add(self, Rdot: float, X: np.ndarray) -> None:
        self.points = [*self.points[-1:], (float(Rdot), X)]

    def guess(self, Rdot: float) -> np.ndarray:
        """The guess at Rdot: the secant through the last two points (the last point alone
        at the first step, or when Rdot lies behind it): Newton starts an O(step^2) error away
        instead of O(step), which saves about an iteration a speed."""
        (R1, X1) = self.points[-1]
        if len(self.points) < 2:
            return X1
        R0, X0 = self.points[0]
        if (Rdot - R1) * (R1 - R0) <= 0:
            return X1
        return X1 + (Rdot - R1) / (R1 - R0) * (X1 - X0)


def _advance(solver, start, target, Gamma, C, guess, min_step=1e-3, path=None):
    """Continue from the solution at ``start`` to ``target``, halving failed steps; ``path``
    (a :class:`_Path` ending at ``start``) gives secant guesses and is extended."""
    Rdot, X, last = start, guess, None
    path = path or _Path(start, guess)
    step = target - start
    while Rdot != target:
        nxt = target if abs(target - Rdot) <= abs(step) else Rdot + step
        try:
            last, X = solver.solve(nxt, Gamma, C, guess=path.guess(nxt))
            Rdot = nxt
            path.add(Rdot, X)
            step *= 1.5
        except WaveSolveError:
            step *= 0.5
            if abs(step) < min_step:
                raise
    return last, X


def wave_solution(
    Rdot: float,
    Gamma: float = 0.0,
    C: float = 0.0,
    params: StripParams | None = None,
    max_step: float = 2.0,
) -> WaveSolution:
    """The travelling wave at one Rdot, continued from the static front in steps <= max_step.

    Raises:
        WaveSolveError: no solution (beyond the critical retreat speed, for example).
    """
    solver = wave_solver(params or strip_for(Rdot, C))
    sol, X = solver.solve(0.0, Gamma, C)
    Rdot0 = 0.0
    while Rdot0 != Rdot:
        nxt = Rdot if abs(Rdot - Rdot0) <= max_step else Rdot0 + np.sign(Rdot - Rdot0) * max_step
        sol, X = _advance(solver, Rdot0, nxt, Gamma, C, X)
        Rdot0 = nxt
    return sol


def travelling_wave(
    scene_or_params: Scene | WaveParams,
    Rdot: float,
    *,
    strip: StripParams | None = None,
    refine: float = 1.0,
    max_step: float = 2.0,
) -> WaveResult:
    """The travelling-wave front at the speed ``Rdot`` (:func:`wave_solution`).

    Args:
        scene_or_params: a scene (its bubble's Gamma and C) or :class:`WaveParams`.
        Rdot: the front speed (negative: retreating).
        strip: the strip; default :func:`strip_for` this speed at ``refine``.
        refine: mesh refinement factor of the default strip.
        max_step: the largest continuation step in Rdot from the static front.

    Raises:
        WaveSolveError: no solution (beyond the critical retreat speed, for example).
    """
    front = wave_params(scene_or_params)
    strip = strip or strip_for(Rdot, front.C, refine=refine)
    return WaveResult.of(wave_solution(Rdot, front.Gamma, front.C, strip, max_step))


@dataclass(frozen=True)
class WaveBranch:
    """Solutions along Rdot (sorted) and, if it was met, the critical retreat speed.

    Attributes:
        Gamma, C: the front's parameters.
        solutions: the solver's solutions, by increasing Rdot (the static front included).
        critical: :func:`critical_retreat_speed`'s bracket and extrapolation, or None.
        csv: the branch CSV written by :func:`wave_branch` (``out``), or None.
    """

    Gamma: float
    C: float
    solutions: list[WaveSolution] = field(default_factory=list)
    critical: dict | None = None
    csv: Path | None = None

    def column(self, name: str) -> np.ndarray:
        """One scalar of every solution (``Rdot``, ``q``, ``dp``, ``b_min``, ...)."""
        return np.array([getattr(s, name) for s in self.solutions])

    def results(self) -> list[WaveResult]:
        """Every solution as a :class:`WaveResult`."""
        return [WaveResult.of(s) for s in self.solutions]

    def to_dict(self) -> dict:
        """``branch`` (the CSV, or None), ``solutions`` (how many), ``critical``."""
        csv_path = None if self.csv is None else str(self.csv)
        return {"branch": csv_path, "solutions": len(self.solutions), "critical": self.critical}

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON (what ``femcell wave --sweep`` prints)."""
        return json.dumps(self.to_dict(), indent=indent)


def wave_branch(
    Rdots,
    Gamma: float = 0.0,
    C: float = 0.0,
    params: StripParams | None = None,
    tol=1e-3,
    on_solution=None,
    out: str | Path | None = None,
) -> WaveBranch:
    """Solutions at every requested Rdot reachable from 0; stops at the critical retreat speed.

    Requested speeds below the critical one are dropped; the critical speed (bracket and
    extrapolation, see :func:`critical_retreat_speed`) is then recorded in
    ``WaveBranch.critical``. ``on_solution(solution)``, if given, is called as each requested
    speed (and the static front) is solved, e.g. to show progress. With ``out`` the branch is
    written there as CSV (:func:`write_branch_csv`; ``WaveBranch.csv``).
    """
    report = on_solution or (lambda solution: None)
    Rdots = np.unique(np.asarray(Rdots, dtype=float))
    solver = wave_solver(params or strip_for(float(Rdots.max(initial=0.0)), C))
    critical = None
    static, X0 = solver.solve(0.0, Gamma, C)
    report(static)
    found = {0.0: static}
    for side in (Rdots[Rdots > 0], Rdots[Rdots < 0][::-1]):
        Rdot, X, path = 0.0, X0, _Path(0.0, X0)
        for target in side:
            try:
                sol, X = _advance(solver, Rdot, float(target), Gamma, C, X, path=path)
            except WaveSolveError:
                if target < 0:
                    b_min = found[Rdot].b_min
                    critical = critical_retreat_speed(solver, Rdot, X, Gamma, C, tol, b_min)
                break
            Rdot, found[float(target)] = float(target), sol
            report(sol)
    solutions = [found[r] for r in sorted(found)]  # the static front always included
    branch = WaveBranch(Gamma, C, solutions, critical)
    if out is None:
        return branch
    return WaveBranch(Gamma, C, solutions, critical, write_branch_csv(out, branch))


def critical_retreat_speed(solver, Rdot, X, Gamma, C, tol=1e-3, b_min=1.0) -> dict:
    """Bracket the fastest retreat with a solution, starting from a converged (Rdot, X).

    ``b_min`` is the smallest gap of that starting solution (the line to zero starts there when
    no faster retreat converges). Returns a dict with ``result`` = "retreat_limit", the bracket
    (``Rdot_ok``, ``Rdot_fail``), ``smallest_step`` (its width, the finest Rdot step tried),
    the solution's b_min at ``Rdot_ok``, and ``Rdot_extrapolated``, where the line through
    b_min at the last two converged speeds reaches zero.
    """
    history = [(Rdot, b_min)]
    ok, step = Rdot, -0.25
    fail = None
    while fail is None or ok - fail > tol:
        trial = ok + step if fail is None else 0.5 * (ok + fail)
        try:
            sol, X = solver.solve(trial, Gamma, C, guess=X)
            ok = trial
            history.append((trial, sol.b_min))
        except WaveSolveError:
            fail = trial
            step *= 0.5
    (r1, b1), (r2, b2) = history[-2:] if len(history) > 1 else (history[0], history[0])
    extrapolated = r2 - b2 * (r2 - r1) / (b2 - b1) if b2 != b1 else ok
    return {
        "result": "retreat_limit",
        "Rdot_ok": ok,
        "Rdot_fail": fail,
        "smallest_step": ok - fail,
        "b_min_ok": history[-1][1],
        "Rdot_extrapolated": extrapolated,
    }


def write_branch_csv(path: str | Path, branch: WaveBranch) -> Path:
    """One row per solution: BRANCH_COLUMNS."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(BRANCH_COLUMNS)
        for s in branch.solutions:
            writer.writerow([repr(v) for v in s.summary().values()])
    return path


def write_profiles_csv(path: str | Path, solutions) -> Path:
    """Long format: Rdot, x, b, p at every bottom node of every solution."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(("Rdot", "x", "b", "p"))
        for s in solutions:
            for row in zip(np.full(s.x.size, s.Rdot), s.x, s.b, s.p, strict=True):
                writer.writerow([repr(float(v)) for v in row])
    return path
