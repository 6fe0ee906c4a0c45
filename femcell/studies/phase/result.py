"""What a phase diagram found: every run's row, the boundary brackets, and its summary.

:class:`PhaseResult` holds the rows of the runs ((x, y) -> row: outcome, t_final, b_min_min,
kind, level, step_tol, wall_s, dir, reason) and the brackets of the boundary (grid edges and
requested lines). Its :meth:`~PhaseResult.to_json` is ``phase_summary.json``: the counts, the
invalid points' reasons, where the outcome changes on every y grid line and each requested line
(:meth:`~PhaseResult.changes_along`) and what the confirmation did.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from ...config.validation import SceneError
from ...io.rundir import FINISHED
from .boundary import Boundary
from .grid import INVALID, Axis, invalid_lines
from .lines import brackets_on, interpolated_changes, swap

__all__ = [
    "PhaseResult",
    "changes_on",
    "disagreeing_edges",
    "line_points",
    "line_edges",
    "changes_along",
    "boundary_report",
    "confirm_summary",
    "scene_errors_lines",
    "summary",
]


@dataclass
class PhaseResult:
    """Every run (``rows``: (x, y) -> row) and the refined boundary points.

    Built up by :func:`femcell.studies.phase.phase_diagram` as its runs finish (the
    ``after_batch`` callback sees it part-way); read it, do not change it.
    """

    x: Axis
    y: Axis
    rows: dict = field(default_factory=dict)
    boundaries: list = field(default_factory=list)
    # the requested lines between grid lines that were run ((key, value)), and the changes on
    # them, bisected on runs of their own
    lines_run: list = field(default_factory=list)
    line_boundaries: list = field(default_factory=list)
    ran: int = 0  # runs done by this call (the rest were read from finished directories)
    # the runs at the confirmation's tighter step tolerance ((x, y) -> row; may repeat a point
    # of ``rows``), that tolerance (None: no confirmation), and what it found
    confirm_rows: dict = field(default_factory=dict)
    confirm_step_tol: float | None = None
    confirm_log: list = field(default_factory=list)
    # the lines the diagram was asked to report ((key, value), in the order asked): the summary
    # says where the outcome changes on each
    lines_requested: list = field(default_factory=list)

    def outcome(self, x: float, y: float) -> str:
        """The best-known outcome at (x, y): the confirmation run's where there is one."""
        return (self.confirm_rows.get((x, y)) or self.rows[(x, y)])["outcome"]

    def outcomes(self) -> dict[tuple[float, float], str]:
        """:meth:`outcome` at every point run (grid, bisection, lines and confirmation)."""
        best = {p: r["outcome"] for p, r in self.rows.items()}
        return best | {p: r["outcome"] for p, r in self.confirm_rows.items()}

    def changes_along(self, key: str, v: float) -> list[dict]:
        """Where the outcome changes on the line ``key = v`` (:func:`changes_along`)."""
        return changes_along(self, key, v)

    def summary(self, requested: dict[str, list[float]] | None = None) -> dict:
        """The numbers of ``phase_summary.json`` (:func:`summary`)."""
        return summary(self, requested)

    def to_json(self, requested: dict[str, list[float]] | None = None) -> str:
        """:meth:`summary` as JSON (``phase_summary.json``, without its final newline)."""
        return json.dumps(self.summary(requested), indent=1)


def changes_on(result: PhaseResult, along: str, fixed: float, values) -> list[Boundary]:
    """The steps between neighbouring ``values`` of the line (``along`` varies, the other key
    is ``fixed``) whose ends both finished with different (best-known) outcomes."""
    edges = []
    for a, b in zip(values[:-1], values[1:], strict=True):
        pa, pb = ((a, fixed), (b, fixed)) if along == "x" else ((fixed, a), (fixed, b))
        oa, ob = result.outcome(*pa), result.outcome(*pb)
        if oa != ob and oa in FINISHED and ob in FINISHED:
            edges.append(Boundary(along, fixed, a, b, oa, ob))
    return edges


def disagreeing_edges(result: PhaseResult) -> list[Boundary]:
    """The grid edges whose ends both finished, with different outcomes."""
    xs, ys = result.x.values, result.y.values
    rows = [e for yv in ys for e in changes_on(result, "x", yv, xs)]
    columns = [e for xv in xs for e in changes_on(result, "y", xv, ys)]
    return sorted(rows + columns, key=lambda e: (e.point(e.edge_lo)[::-1], e.along))


def line_points(result: PhaseResult, key: str, v: float) -> list[tuple[float, float]]:
    """The points of the line ``key = v``: the other key's grid values on it."""
    if key == result.y.key:
        return [(xv, v) for xv in result.x.values]
    return [(v, yv) for yv in result.y.values]


def line_edges(result: PhaseResult, key: str, v: float) -> list[Boundary]:
    """The steps of the line ``key = v`` between its points whose outcomes differ."""
    if key == result.y.key:
        return changes_on(result, "x", v, result.x.values)
    return changes_on(result, "y", v, result.y.values)


def changes_along(result: PhaseResult, key: str, v: float) -> list[dict]:
    """Where the outcome changes on the line ``key = v`` of the diagram, sorted along the
    other key: dicts ``at`` (the boundary), ``lo``, ``hi`` (the interval it lies in),
    ``outcome_lo``, ``outcome_hi`` (the outcomes on either side; None inside a bracket) and
    ``source`` ("bisection" on a grid line, "line runs" on a requested line that was run,
    "interpolated" between grid lines: :mod:`femcell.studies.phase.lines`)."""
    xs, ys = result.x.values, result.y.values
    points = [e.as_point() for e in result.boundaries]
    runs = {p: o for p, o in result.outcomes().items() if o != INVALID}
    if key == result.x.key:  # the same on the transposed diagram
        xs, ys, points = ys, xs, [swap(p) for p in points]
        runs = {(y, x): o for (x, y), o in runs.items()}
    elif key != result.y.key:
        raise SceneError(f"{key} is not a key of this diagram ({result.x.key}, {result.y.key})")
    if not ys[0] <= v <= ys[-1]:
        return []
    along = "x" if key == result.y.key else "y"
    if (key, v) in result.lines_run:  # a line that was run: its own bisection brackets
        return brackets_on(result.line_boundaries, along, v, "line runs")
    if v in ys:  # a grid line: the bisection brackets on its edges
        return brackets_on(result.boundaries, along, v, "bisection")
    return interpolated_changes(xs, ys, runs, points, v)


def _requested_by_key(result: PhaseResult) -> dict[str, list[float]]:
    """The diagram's requested lines as ``key: values`` (in the order asked)."""
    requested: dict[str, list[float]] = {}
    for key, v in result.lines_requested:
        requested.setdefault(key, []).append(v)
    return requested


def boundary_report(result: PhaseResult, requested: dict[str, list[float]] | None = None):
    """For every grid value of the y key and each requested ``key: values`` (default: the
    lines the diagram was asked for), the changes (:func:`changes_along`): a list of dicts
    ``key``, ``value``, ``changes``."""
    requested = _requested_by_key(result) if requested is None else requested
    lines = [(result.y.key, v) for v in result.y.values]
    for key, values in requested.items():
        lines += [(key, v) for v in values if (key, v) not in lines]
    return [dict(key=k, value=v, changes=changes_along(result, k, v)) for k, v in lines]


def confirm_summary(result: PhaseResult) -> dict | None:
    """What the confirmation at a tighter step tolerance did (None: none was asked): its runs,
    the points whose outcome it changed, and each edge's status with its earlier bracket."""
    if result.confirm_step_tol is None:
        return None
    changed = [
        dict(x=p[0], y=p[1], was=result.rows[p]["outcome"], now=r["outcome"])
        for p, r in sorted(result.confirm_rows.items())
        if p in result.rows and result.rows[p]["outcome"] != r["outcome"]
    ]
    return dict(
        step_tol=result.confirm_step_tol,
        runs=len(result.confirm_rows),
        changed_outcome=changed,
        edges=[dict(e, edge=list(e["edge"])) for e in result.confirm_log],
    )


def scene_errors_lines(result: PhaseResult) -> list[str]:
    """:func:`~femcell.studies.phase.grid.invalid_lines` of the invalid points among
    ``result``'s rows."""
    rows = result.rows.items()
    return invalid_lines({p: r["reason"] for p, r in rows if r["outcome"] == INVALID})


def summary(result: PhaseResult, requested: dict[str, list[float]] | None = None) -> dict:
    """The counts, the invalid points' reasons, :func:`boundary_report` (every y grid value
    and the requested lines) and :func:`confirm_summary`: ``phase_summary.json``."""
    rows = result.rows.values()
    return dict(
        x=result.x.key,
        y=result.y.key,
        points=len(result.rows),
        ran_now=result.ran,
        outcomes={
            o: sum(r["outcome"] == o for r in rows) for o in sorted({r["outcome"] for r in rows})
        },
        invalid=scene_errors_lines(result),
        boundary_points=len(result.boundaries),
        boundary_at=boundary_report(result, requested),
        confirm=confirm_summary(result),
    )
