"""Confirm a phase diagram's boundary at a tighter step tolerance, and move it where it moved.

Near a boundary the outcome of a run is decided by a small margin: on the Fig. 7 scene the
point (Rinit, Q0) = (11, 29) narrows to a smallest gap of 0.0675 against the choke criterion
0.05, and BDF2 at the default ``numerics.step_tol`` (5e-3) errs by more than that margin and
chokes it (README "BDF2 the default"; ``benchmarks/fig7_edge.py``). Far from the boundary the
default tolerance decides every outcome right, and running the whole grid at the tolerance
that resolves a near miss costs ~4x. So the diagram is run at the scene's tolerance, and then
only the runs that place the boundary are redone at ``step_tol`` (the command line's
``--confirm-step-tol``, default :data:`CONFIRM_STEP_TOL`):

1. Each boundary bracket [lo, hi] (a grid edge's, or a requested line's) has both ends run
   again at ``step_tol``. If their outcomes still differ, the bracket is *kept*.
2. If they agree, one end changed outcome and the boundary lies beyond it: steps of the
   bracket's width, doubling, walk from that end along the edge, at most to the edge's grid
   ends, until the outcome changes; the bracket found is then bisected back to the width
   ``edge / 2**refine`` (*moved*). If the walk reaches a grid end without a change, that grid
   point itself changed outcome, and the boundary left the edge for a neighbouring one.
3. With the confirmed outcomes (a point run at both tolerances counts at ``step_tol``), the
   edges whose ends now disagree are found again; an edge not yet confirmed (one that the
   boundary moved onto: *new*) is bisected at ``step_tol`` from its grid ends. This repeats
   until no edge is left (each round confirms at least one edge, so it ends).

Every search of a round is advanced together, one batch of runs per step, so the pool's
workers stay busy. The result's ``boundaries`` and ``line_boundaries`` become the confirmed
brackets (each with its ``step_tol`` and ``confirm`` status), the runs are in
``confirm_rows`` (their own directories, ``..._step_tol=5e-05``), and ``confirm_log`` says
what happened to each edge. A rerun reads every finished run, as for the grid.

The assumption, as for the grid's bisection: the boundary crosses an edge at most once. An
edge confirmed in an earlier round whose ends a later round changed to agree is left out.
"""

from __future__ import annotations

from collections.abc import Callable, Generator

from ...config.scene import Scene
from ...config.validation import SceneError
from ...io.rundir import FINISHED
from .boundary import Boundary
from .result import PhaseResult, disagreeing_edges, line_edges

__all__ = [
    "CONFIRM_STEP_TOL",
    "why_not_confirmed",
    "confirm_tolerance",
    "confirm_boundary",
    "confirmation_line",
    "tight_bracket",
    "edges_to_confirm",
    "Ensure",
]

#: The step tolerance at which BDF2 decides the Fig. 7 near miss (11, 29) as converged runs do
#: (escapes, smallest gap 0.061 against 0.0675 converged; README "BDF2 the default").
CONFIRM_STEP_TOL = 5e-5


def why_not_confirmed(scene: Scene, step_tol: float | None) -> str:
    """Why a diagram of ``scene`` is not confirmed at ``step_tol`` ("": it is)."""
    if step_tol is None:
        return "boundary not confirmed: --confirm-step-tol off"
    if step_tol >= scene.numerics.step_tol:
        return (
            f"boundary not confirmed: the scene's numerics.step_tol = {scene.numerics.step_tol:g}"
            f" is already <= --confirm-step-tol {step_tol:g}"
        )
    return ""


def confirm_tolerance(text: str | None, scene: Scene) -> tuple[float | None, str]:
    """``--confirm-step-tol``: (the tolerance, default :data:`CONFIRM_STEP_TOL`, ""), or
    (None, why) for "off" or when the scene's own step_tol is no larger.

    Raises:
        SceneError: not a number > 0 (or "off").
    """
    if text is not None and text.strip().lower() == "off":
        return None, why_not_confirmed(scene, None)
    try:
        tol = CONFIRM_STEP_TOL if text is None else float(text)
    except ValueError:
        raise SceneError(f"--confirm-step-tol {text!r}: expected a number or 'off'") from None
    if not 0 < tol < float("inf"):
        raise SceneError(f"--confirm-step-tol {text}: must be > 0 and finite (or 'off')")
    why = why_not_confirmed(scene, tol)
    return (None, why) if why else (tol, "")


# Rows for points ``(points, kind, level, step_tol)``: read where finished, else run
# (:meth:`femcell.studies.phase.study.PointRuns.ensure`).
Ensure = Callable[[list[tuple[float, float]], str, int, float | None], None]

# A search asks for the outcomes at a list of values along its edge and is sent them back.
Search = Generator[list[float], list[str], tuple[Boundary | None, str]]


def tight_bracket(start: Boundary, width: float, new: bool = False) -> Search:
    """The bracket of ``start``'s edge at the confirmation tolerance (see the module
    docstring): yields the values to run, is sent their outcomes, returns (the bracket, or
    None, and what happened: "kept", "moved", "new" (``new``: an edge the scene's tolerance
    found no change on), "left the edge", "failed"). The bracket's ``runs`` counts the runs
    asked for (its two ends, the walk, the bisection; an end shared with another bracket is
    run once)."""
    lo, hi = start.lo, start.hi
    o_lo, o_hi = yield [lo, hi]
    step, runs = hi - lo, 2
    while o_lo == o_hi and o_lo in FINISHED:
        if o_lo == start.outcome_hi and lo > start.edge_lo:  # lo changed: the boundary is below
            v = max(lo - step, start.edge_lo)
            (o_v,) = yield [v]
            lo, hi, o_lo, o_hi = v, lo, o_v, o_lo
        elif o_lo == start.outcome_lo and hi < start.edge_hi:  # hi changed: it is above
            v = min(hi + step, start.edge_hi)
            (o_v,) = yield [v]
            lo, hi, o_lo, o_hi = hi, v, o_hi, o_v
        else:  # a grid end changed outcome (or a third one came in): not on this edge
            return None, "left the edge"
        step, runs = 2 * step, runs + 1
    if o_lo not in FINISHED or o_hi not in FINISHED:
        return None, "failed"
    edge = dict(edge_lo=start.edge_lo, edge_hi=start.edge_hi)
    b = Boundary(start.along, start.fixed, lo, hi, o_lo, o_hi, runs, **edge)
    while b.active and b.hi - b.lo > width * (1 + 1e-9):
        (o_mid,) = yield [b.mid]
        b.runs += 1
        b.narrow(o_mid)
    b.confirm = "new" if new else ("kept" if runs == 2 else "moved")
    return b, b.confirm


def _advance(res: PhaseResult, ensure: Ensure, searches: dict, step_tol: float, after_batch):
    """Drive the searches together, one batch of runs per step; returns key -> result."""
    done, level = {}, 0
    asks = {key: next(search) for key, (_, search) in searches.items()}
    while asks:
        level += 1
        wanted = [searches[k][0].point(v) for k, values in asks.items() for v in values]
        ensure(list(dict.fromkeys(wanted)), "confirm", level, step_tol)
        after_batch(res)
        following = {}
        for key, values in asks.items():
            edge, search = searches[key]
            try:
                following[key] = search.send([res.outcome(*edge.point(v)) for v in values])
            except StopIteration as stop:
                done[key] = stop.value
        asks = following
    return done


def _edge_width(edge: Boundary, refine: int) -> float:
    return (edge.edge_hi - edge.edge_lo) / 2**refine


def edges_to_confirm(res: PhaseResult) -> tuple[list[Boundary], list[Boundary]]:
    """The grid edges and requested-line steps whose ends disagree in the best-known outcomes
    (a point run at the confirmation tolerance counts with that outcome)."""
    lines = [e for key, v in res.lines_run for e in line_edges(res, key, v)]
    return disagreeing_edges(res), lines


def confirm_boundary(
    res: PhaseResult, ensure: Ensure, step_tol: float, refine: int, after_batch
) -> None:
    """Confirm every boundary bracket at ``step_tol`` and find the edges it moved onto (module
    docstring); replaces the result's boundaries with the confirmed ones. ``ensure`` runs the
    points asked for (:data:`Ensure`), ``after_batch(res)`` is called after each batch."""
    res.confirm_step_tol = step_tol
    coarse = {e.edge: e for e in [*res.boundaries, *res.line_boundaries]}
    found: dict = {}
    while True:
        grid, lines = edges_to_confirm(res)
        todo = {e.edge: e for e in [*grid, *lines] if e.edge not in found}
        if not todo:
            break
        searches = {}
        for key, edge in todo.items():
            start = coarse.get(key, edge)
            search = tight_bracket(start, _edge_width(start, refine), new=key not in coarse)
            searches[key] = (start, search)
        for key, (bracket, status) in _advance(
            res, ensure, searches, step_tol, after_batch
        ).items():
            found[key] = bracket
            res.confirm_log.append(dict(edge=key, status=status, was=_bracket_of(coarse.get(key))))
    grid, lines = edges_to_confirm(res)
    res.boundaries = _kept(found, grid, step_tol)
    res.line_boundaries = _kept(found, lines, step_tol)
    after_batch(res)


def _bracket_of(edge: Boundary | None):
    return None if edge is None else (edge.lo, edge.hi, edge.outcome_lo, edge.outcome_hi)


def _kept(found: dict, edges: list[Boundary], step_tol: float) -> list[Boundary]:
    """The confirmed brackets of the edges that still disagree, in the edges' order."""
    out = []
    for e in edges:
        b = found.get(e.edge)
        if b is not None:
            b.step_tol = step_tol
            out.append(b)
    return out


def confirmation_line(result: PhaseResult) -> str:
    """How the confirmation went: its runs and what it did to the brackets."""
    counts: dict[str, int] = {}
    for entry in result.confirm_log:
        counts[entry["status"]] = counts.get(entry["status"], 0) + 1
    said = ", ".join(f"{n} {status}" for status, n in counts.items())
    return (
        f"boundary confirmed at step_tol {result.confirm_step_tol:g}:"
        f" {len(result.confirm_rows)} runs; brackets {said or 'none'}"
    )
