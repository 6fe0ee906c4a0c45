"""Where a phase diagram's outcome changes along one line of it, read off the refined boundary.

On a grid row (y = a grid value of the y key) the bisection itself brackets each change: the
boundary point of a horizontal edge, its last bracket [lo, hi] and the outcomes at the two
ends (:func:`brackets_on`). Between grid rows (e.g. Q0 = 29 on a grid of Q0 = 26, 28, ...) the
boundary is the polyline drawn in phase.png (:func:`femcell.studies.phase.links.boundary_links`:
in each grid cell a straight link between the boundary points on its edges), so the change lies
where that polyline crosses the line (:func:`interpolated_changes`): the crossing is the linear
interpolation between the two boundary points, and its interval the range of the crossings when
each of the two points moves over its own bisection bracket (the straight link inside a cell is
an assumption; the interval says how well the bisection pinned its ends, not how straight the
boundary is; where three outcomes meet in a cell, the links run to the mean of its boundary
points, which moves with them). The outcomes on either side are those along the cell's two grid
columns at that y, known from the runs on them.

A line that the diagram ran (``phase_diagram(lines=...)``, kind ``line``) is read off its own
bisection brackets instead (source "line runs"); the interpolation is for lines not run.
:meth:`femcell.studies.phase.PhaseResult.changes_along` picks the reading for a line; a line of
the x key (x = value) is the same with the two keys exchanged (:func:`swap`).

Plain numbers and brackets only: this module knows nothing of the result that holds them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable

from ...config.toml_io import parse_override
from ...config.validation import SceneError
from .boundary import Boundary
from .links import boundary_links

__all__ = ["parse_report_at", "swap", "brackets_on", "interpolated_changes", "describe"]


def parse_report_at(text: str, result_keys: tuple[str, str]) -> tuple[str, list[float]]:
    """``KEY=v[,v...]`` (KEY one of the diagram's two keys) -> (KEY, values)."""
    key, sep, spec = text.partition("=")
    key = key.strip()
    if not sep or key not in result_keys:
        raise SceneError(
            f"--report-at {text!r}: expected KEY=v[,v...] with KEY {result_keys[0]} or"
            f" {result_keys[1]}"
        )
    try:
        values = [float(parse_override(f"{key}={v}")[1]) for v in spec.split(",")]
    except (TypeError, ValueError):
        raise SceneError(f"--report-at {text!r}: the values must be numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise SceneError(f"--report-at {text!r}: the values must be finite")
    return key, values


def swap(p: dict) -> dict:
    """A boundary point with the two keys exchanged."""
    along = {"x": "y", "y": "x", None: None}[p["along"]]
    return dict(p, x=p["y"], y=p["x"], along=along)


def _outcome_on_column(runs: dict, xc: float, v: float) -> str | None:
    """The outcome at (xc, v) from the runs on the grid column x = xc: that of a run at v, or
    of the runs just below and just above v when they agree; None inside a bracket."""
    column = sorted((y, o) for (x, y), o in runs.items() if x == xc)
    below = [o for y, o in column if y <= v]
    above = [o for y, o in column if y >= v]
    if below and above and below[-1] == above[0]:
        return below[-1]
    return None


def _crossing(a: dict, b: dict, v: float) -> float | None:
    """x where the straight line through boundary points a, b meets y = v (None: level)."""
    if a["y"] == b["y"]:
        return None
    return a["x"] + (v - a["y"]) * (b["x"] - a["x"]) / (b["y"] - a["y"])


def _extremes(p: dict) -> list[dict]:
    """The boundary point at both ends of its bisection bracket; the junction of three
    outcomes (the mean of a cell's boundary points) at the corners of the box its mean sweeps
    as each point moves over its bracket."""
    if p["along"] is not None:
        key = p["along"]
        return [dict(p, **{key: p["lo"]}), dict(p, **{key: p["hi"]})]

    def mean_range(key):
        ends = [(q["lo"], q["hi"]) if q["along"] == key else (q[key], q[key]) for q in p["of"]]
        return [sum(e[0] for e in ends) / len(ends), sum(e[1] for e in ends) / len(ends)]

    return [dict(x=x, y=y) for x in mean_range("x") for y in mean_range("y")]


def interpolated_changes(xs, ys, runs: dict, points: list[dict], v: float) -> list[dict]:
    """The changes on the line y = v between grid rows: crossings of the boundary links.

    Args:
        xs, ys: the grid values of the two keys.
        runs: (x, y) -> outcome of every valid run (grid, bisection, lines, confirmation).
        points: the boundary points (:meth:`Boundary.as_point`).
        v: the value of y on the line.
    """
    found = {}
    for (x0, x1, *_), a, b in boundary_links(xs, ys, points):
        if not min(a["y"], b["y"]) <= v <= max(a["y"], b["y"]) or a["y"] == b["y"]:
            continue
        at = _crossing(a, b, v)
        ends = [_crossing(pa, pb, v) for pa, pb in itertools.product(_extremes(a), _extremes(b))]
        ends = [min(max(e, x0), x1) for e in ends if e is not None]
        left, right = _outcome_on_column(runs, x0, v), _outcome_on_column(runs, x1, v)
        found.setdefault(
            round(at, 9),
            dict(
                at=at,
                lo=min(ends),
                hi=max(ends),
                outcome_lo=left,
                outcome_hi=right,
                source="interpolated",
            ),
        )
    return [found[k] for k in sorted(found)]


def brackets_on(edges: Iterable[Boundary], along: str, v: float, source: str) -> list[dict]:
    """The changes on the line where the key other than ``along`` is ``v``: the brackets of
    ``edges`` lying on it, sorted along it, as dicts ``at``, ``lo``, ``hi``, ``outcome_lo``,
    ``outcome_hi`` and ``source``."""
    on = sorted((e for e in edges if e.along == along and e.fixed == v), key=lambda e: e.lo)
    keys = ("lo", "hi", "outcome_lo", "outcome_hi")
    return [dict(at=e.mid, **{k: getattr(e, k) for k in keys}, source=source) for e in on]


def describe(entry: dict, other: str) -> str:
    """One line: ``injection.Q0 = 29: bubble.Rinit 10.5 (10.25 ... 10.75) choked | escaped``."""
    if not entry["changes"]:
        return f"{entry['key']} = {entry['value']:g}: no change of outcome"
    parts = [
        f"{c['at']:.4g} ({c['lo']:.4g} ... {c['hi']:.4g}, {c['source']})"
        f" {c['outcome_lo'] or '?'} | {c['outcome_hi'] or '?'}"
        for c in entry["changes"]
    ]
    return f"{entry['key']} = {entry['value']:g}: {other} " + "; ".join(parts)
