"""Where a phase diagram's outcome changes along one line of it, read off the refined boundary.

On a grid row (y = a grid value of the y key) the bisection itself brackets each change: the
boundary point of a horizontal edge, its last bracket [lo, hi] and the outcomes at the two
ends. Between grid rows (e.g. Q0 = 29 on a grid of Q0 = 26, 28, ...) the boundary is the
polyline drawn in phase.png (:func:`femcell.io.phase_plot.boundary_links`: in each grid cell a
straight link between the boundary points on its edges), so the change lies where that
polyline crosses the line: the crossing is the linear interpolation between the two boundary
points, and its interval the range of the crossings when each of the two points moves over its
own bisection bracket (the straight link inside a cell is an assumption; the interval says how
well the bisection pinned its ends, not how straight the boundary is; where three outcomes
meet in a cell, the links run to the mean of its boundary points, which moves with them). The
outcomes on either
side are those along the cell's two grid columns at that y, known from the runs on them.

A line that the diagram ran (``phase_diagram(lines=...)``, kind ``line``) is read off its own
bisection brackets instead (source "line runs"); the interpolation is for lines not run.

A line of the x key (x = value) is the same with the two keys exchanged. Reads only the rows
and the boundary points of a :class:`femcell.studies.phase.PhaseResult`.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

from ..config.toml_io import parse_override
from ..config.validation import SceneError
from ..io.phase_plot import boundary_links
from .phase import INVALID, PhaseResult, scene_errors_lines

__all__ = [
    "parse_report_at",
    "changes_along",
    "boundary_report",
    "describe",
    "confirm_summary",
    "write_summary",
]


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


def _swap(p: dict) -> dict:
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


def _interpolated(xs, ys, runs, points, v) -> list[dict]:
    """The changes on the line y = v between grid rows: crossings of the boundary links."""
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


def changes_along(result: PhaseResult, key: str, v: float) -> list[dict]:
    """Where the outcome changes on the line ``key = v`` of the diagram, sorted along the
    other key: dicts ``at`` (the boundary), ``lo``, ``hi`` (the interval it lies in),
    ``outcome_lo``, ``outcome_hi`` (the outcomes on either side; None inside a bracket) and
    ``source`` ("bisection" on a grid line, "interpolated" between grid lines)."""
    xs, ys = result.x.values, result.y.values
    points = [e.as_point() for e in result.boundaries]
    runs = {p: o for p, o in result.outcomes().items() if o != INVALID}
    if key == result.x.key:  # the same on the transposed diagram
        xs, ys, points = ys, xs, [_swap(p) for p in points]
        runs = {(y, x): o for (x, y), o in runs.items()}
    elif key != result.y.key:
        raise SceneError(f"{key} is not a key of this diagram ({result.x.key}, {result.y.key})")
    if not ys[0] <= v <= ys[-1]:
        return []
    if (key, v) in result.lines_run:  # a line that was run: its own bisection brackets
        return _brackets_on(result, result.line_boundaries, key, v, "line runs")
    if v in ys:  # a grid line: the bisection brackets on its edges
        return _brackets_on(result, result.boundaries, key, v, "bisection")
    return _interpolated(xs, ys, runs, points, v)


def _brackets_on(result: PhaseResult, edges, key: str, v: float, source: str) -> list[dict]:
    """The changes on the line ``key = v`` that are brackets of ``edges`` lying on it."""
    along = "x" if key == result.y.key else "y"
    on = sorted((e for e in edges if e.along == along and e.fixed == v), key=lambda e: e.lo)
    keys = ("lo", "hi", "outcome_lo", "outcome_hi")
    return [dict(at=e.mid, **{k: getattr(e, k) for k in keys}, source=source) for e in on]


def boundary_report(result: PhaseResult, requested: dict[str, list[float]] | None = None):
    """For every grid value of the y key and each requested ``key: values``, the changes
    (:func:`changes_along`): a list of dicts ``key``, ``value``, ``changes``."""
    lines = [(result.y.key, v) for v in result.y.values]
    for key, values in (requested or {}).items():
        lines += [(key, v) for v in values if (key, v) not in lines]
    return [dict(key=k, value=v, changes=changes_along(result, k, v)) for k, v in lines]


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


def write_summary(result: PhaseResult, out: Path, requested=None) -> Path:
    """``phase_summary.json`` next to phase.csv: the counts, the invalid points' reasons and
    :func:`boundary_report` (every y grid value and the requested lines)."""
    rows = result.rows.values()
    summary = dict(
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
    path = Path(out) / "phase_summary.json"
    path.write_text(json.dumps(summary, indent=1) + "\n")
    return path
