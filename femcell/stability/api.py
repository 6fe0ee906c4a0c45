"""``femcell.stability(scene, modes, R=..., model=...)``: azimuthal growth rates along a run.

Each model has its own axisymmetric base, computed here at the same flux (the scene's
injection law): ``"full"`` the scene's soft-cell run (:mod:`femcell.stability.states`),
``"rigid"`` the same scene with ``cell.rigid`` (exact rigid-cell run), ``"reduced"`` the rigid
run's flux with the travelling-wave front laws (:mod:`femcell.stability.reduced`). At each
requested radius the frozen-base growth rate sigma_n is computed; with ``amplification=True``
also the amplitude integrated along the base run from the first radius,
ln(zeta_n(t) / zeta_n(t0)) (:mod:`femcell.stability.amplification`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from ..config.scene import Scene
from ..config.validation import SceneError
from .result import MODELS, StabilityResult
from .rigid import front_speed, rigid_growth_rate
from .states import analysis_scene, check_radii, run_to

__all__ = ["check_modes", "stability"]

#: The perturbation may grow by at most this factor (in ln) per linearised step; base steps
#: are subdivided (interpolated base) to keep it (first-order backward Euler start, then BDF2).
MAX_GROWTH_PER_STEP = 0.1


def check_modes(modes: Iterable[int]) -> list[int]:
    """The modes as sorted distinct ints >= 0 (SceneError otherwise)."""
    out = []
    for n in modes:
        if isinstance(n, bool) or int(n) != n or n < 0:
            raise SceneError(f"stability: mode n = {n!r}: must be an integer >= 0")
        out.append(int(n))
    if not out:
        raise SceneError("stability: give at least one mode")
    return sorted(set(out))


def stability(
    scene: Scene,
    modes: Iterable[int],
    R: Sequence[float] = (5.0, 10.0, 15.0),
    model: str = "full",
    *,
    amplification: bool = False,
    comm=None,
    refine: float = 0.5,
) -> StabilityResult:
    """Growth rates sigma_n of the front R + zeta cos(n theta) at the radii ``R``.

    Args:
        scene: a two-phase, axisymmetric scene with the incompressible slab.
        modes: the azimuthal modes n (>= 0; n = 0 is the axisymmetric perturbation).
        R: front radii, each in (bubble.Rinit, cell.Rout - stopping.escape_gap).
        model: "full", "reduced" or "rigid" (module docstring).
        amplification: also integrate the amplitude along the run from R[0] (see
            :attr:`StabilityResult.amplification`; the full model's takes longest).
        comm: MPI communicator of the base run and the slab (default COMM_WORLD).
        refine: mesh refinement of the travelling-wave strip (reduced model).

    Raises:
        SceneError: bad scene, modes, radii or model, before anything is computed.
    """
    if model not in MODELS:
        raise SceneError(f"stability: model = {model!r}: must be one of {', '.join(MODELS)}")
    scene = analysis_scene(scene)
    modes, radii = check_modes(modes), check_radii(scene, R)
    if model == "full" and scene.cell.rigid:
        model = "rigid"  # a rigid scene has no slab: its full model is the rigid cell
    run = {"full": _full, "reduced": _reduced, "rigid": _rigid}[model]
    result = run(scene, modes, radii, amplification, comm, refine)
    result.scene = scene.name
    return result


def _rigid_run(scene: Scene, radii, comm):
    return run_to(scene.replace({"cell.rigid": True}), radii, comm)


def _rigid(scene, modes, radii, amplification, comm, refine) -> StabilityResult:
    b, Rout = scene.bubble, scene.cell.Rout
    base = _rigid_run(scene, radii, comm)
    fronts = [base.landed[R][0] for R in radii]

    def speed(state):  # the front's instantaneous speed (the run's Rdot is a difference)
        return front_speed(state.Q, state.R, b.C)

    def rate(state):
        return rigid_growth_rate(modes, state.R, speed(state), Rout, b.Gamma, b.C, b.H)

    sigma = [list(rate(s)) for s in fronts]
    speeds = [speed(s) for s in fronts]
    result = StabilityResult("rigid", radii, speeds, [s.t for s in fronts], modes, sigma)
    if amplification:
        path = _path(base, radii)

        result.amplification = _quadrature(path, rate, radii, speed)
    return result


def _path(base, radii):
    """The base run's states from the first radius to the last: the landed states at each
    radius and the accepted ones between (each radius's index in the path, too)."""
    path, marks = [base.landed[radii[0]][0]], [0]
    for R in radii[1:]:
        state, prev = base.landed[R][:2]
        path += [s for s in base.states if path[-1].t < s.t <= prev.t]
        path.append(state)
        marks.append(len(path) - 1)
    return path, marks


def _quadrature(path_marks, rate, radii, speed) -> list[list[float]]:
    """ln amplification = int sigma dt = int sigma / V dR along the path, V the front speed:
    Simpson's rule in R on every step (Q interpolated linearly in R), at each radius."""
    from .amplification import interpolate

    path, marks = path_marks
    total, out = 0.0, [np.zeros(len(rate(path[0])))]
    for k, (a, b) in enumerate(zip(path[:-1], path[1:]), start=1):
        R = np.linspace(a.R, b.R, 33)
        states = [interpolate(a, b, a.t + (b.t - a.t) * (r - a.R) / (b.R - a.R)) for r in R]
        values = np.array([rate(s) / speed(s) for s in states])
        h = (b.R - a.R) / 32
        total = total + h / 3 * (values[0] + values[-1] + 4 * values[1:-1:2].sum(axis=0)
                                 + 2 * values[2:-1:2].sum(axis=0))  # fmt: skip
        if k in marks:
            out.append(total.copy())
    return [list(x) for x in out]


def _full(scene, modes, radii, amplification, comm, refine) -> StabilityResult:
    from .full import ModeResponses, frozen_rate

    base = run_to(scene, radii, comm)
    responses, film = ModeResponses(base.model, R_min=radii[0]), base.model.film
    fronts = [base.base_at(R) for R in radii]
    sigma, vectors = [], {}
    for i, front in enumerate(fronts):
        row = []
        for n in modes:
            s, v = frozen_rate(scene, film, front, n, responses(n))
            row.append(complex(s))
            if i == 0:
                vectors[n] = v
        sigma.append([_real(s) for s in row])
    result = StabilityResult(
        "full", radii, [f.Rdot for f in fronts], [f.t for f in fronts], modes, sigma
    )
    if amplification:
        result.amplification = _full_amplification(scene, base, responses, radii, modes, vectors)
    return result


def _real(s: complex) -> float:
    """The growth rate: the real part of the rightmost eigenvalue (its imaginary part, when
    there is one, is an oscillation of the perturbation's shape)."""
    return float(np.real(s))


def _full_amplification(scene, base, responses, radii, modes, vectors) -> list[list[float]]:
    from .amplification import LinearStep, amplify
    from .full import operator_for
    from .linearised import physical_indices

    film, b = base.model.film, scene.bubble
    path, marks = _path(base, radii)
    out = np.zeros((len(radii), len(modes)))
    for j, n in enumerate(modes):
        op = operator_for(scene, film, n, responses(n))

        def rate(state, n=n):
            return rigid_growth_rate(max(n, 1), state.R, state.Rdot, film.line.Rout,
                                     b.Gamma, b.C, b.H)  # fmt: skip

        fine, fine_marks = _refined(path, marks, rate)
        x0 = np.zeros(film.N + 5)
        x0[physical_indices(film, film.line.locate(radii[0]))] = np.real(vectors[n])
        lnA = amplify(LinearStep(base.model, op), fine, x0)
        out[:, j] = lnA[fine_marks]
    return out.tolist()


def _refined(path, marks, rate):
    """The path subdivided (:func:`~femcell.stability.amplification.substeps`) with the
    radii's new indices."""
    from .amplification import substeps

    fine, fine_marks = [path[0]], [0]
    for a, b in zip(marks[:-1], marks[1:]):
        fine += substeps(path[a : b + 1], rate, MAX_GROWTH_PER_STEP)[1:]
        fine_marks.append(len(fine) - 1)
    return fine, fine_marks


def _reduced(scene, modes, radii, amplification, comm, refine) -> StabilityResult:
    from .reduced import front_laws, reduced_growth_rate, well_posed

    b, Rout = scene.bubble, scene.cell.Rout
    base = _rigid_run(scene, radii, comm)
    fronts = [base.landed[R][0] for R in radii]
    laws = front_laws(b.Gamma, b.C, [s.Q / s.R for s in fronts], refine=refine)
    V, sigma, critical, slopes = [], [], [], []
    for s in fronts:
        v = laws.speed(s.Q / s.R)
        q0, dq, ddp = laws.slopes(v)
        V.append(v)
        slopes.append((q0, dq, ddp))
        sigma.append(reduced_growth_rate(modes, s.R, Rout, q0, dq, ddp, b.H))
        critical.append(well_posed(modes, s.R, Rout, dq, ddp)[1])
    t = [fronts[0].t + float(_time_between(laws, fronts[0], s)) for s in fronts]
    result = StabilityResult("reduced", radii, V, t, modes, sigma)
    result.notes = {
        "critical_n": critical,  # n* ~ R q_front' / |dp_front'|: ill-posed above
        "slopes": slopes,  # (q_front, q_front', dp_front') at each base speed
        "law_speeds": laws.V.tolist(),
        "law_q": laws.q.tolist(),
        "law_dp": laws.dp.tolist(),
    }
    if amplification:
        result.amplification = _reduced_amplification(laws, fronts, modes, Rout, b.H)
    return result


def _time_between(laws, a, b, points: int = 200) -> float:
    """int dR / V(R) from a to b with V from q_front(V) = Q / R (Q linear in between)."""
    R = np.linspace(a.R, b.R, points)
    Q = np.interp(R, [a.R, b.R], [a.Q, b.Q]) if b.R > a.R else np.full_like(R, a.Q)
    V = np.array([laws.speed(q / r) for q, r in zip(Q, R)])
    return float(np.trapz(1.0 / V, R))


def _reduced_amplification(laws, fronts, modes, Rout, H) -> list[list[float | None]]:
    """int sigma dt = int sigma / V dR from the first radius (None once a mode is ill-posed
    anywhere on the way: its growth is unbounded there)."""
    from .reduced import reduced_growth_rate

    out = [[0.0] * len(modes)]
    for a, b in zip(fronts[:-1], fronts[1:]):
        R = np.linspace(a.R, b.R, 200)
        Q = np.interp(R, [a.R, b.R], [a.Q, b.Q])
        rows = []
        for q, r in zip(Q, R):
            v = laws.speed(q / r)
            q0, dq, ddp = laws.slopes(v)
            rows.append([None if s is None else s / v for s in reduced_growth_rate(
                modes, r, Rout, q0, dq, ddp, H)])  # fmt: skip
        step = []
        for j in range(len(modes)):
            col = [row[j] for row in rows]
            prev = out[-1][j]
            ok = prev is not None and all(c is not None for c in col)
            step.append(prev + float(np.trapz(col, R)) if ok else None)
        out.append(step)
    return out
