"""The refined boundary as a polyline: in each grid cell, links between its boundary points.

A boundary point (:meth:`femcell.studies.phase.boundary.Boundary.as_point`) lies on one edge of
the grid. A cell with two crossed edges gets the straight link between them; with three (three
outcomes meet) or four (a saddle), a link from each to their mean, where the regions meet. The
picture draws these links (:mod:`.plot`) and the line reports cross them (:mod:`.lines`).

Plain numbers only (no matplotlib, no MPI).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["cells", "crossings", "junction", "boundary_links", "boundary_segments"]


def crossings(points: Sequence[dict], x0, x1, y0, y1) -> list[tuple[int, dict]]:
    """The boundary points on the edges of one grid cell, as (edge, point) in the order
    round the cell (edges 0 bottom, 1 right, 2 top, 3 left; counter-clockwise along each)."""
    on = []
    for p in points:
        if p["along"] == "x" and p["fixed"] in (y0, y1) and x0 < p["x"] < x1:
            edge = 0 if p["fixed"] == y0 else 2
        elif p["along"] == "y" and p["fixed"] in (x0, x1) and y0 < p["y"] < y1:
            edge = 1 if p["fixed"] == x1 else 3
        else:
            continue
        # position along the edge, counter-clockwise
        t = {0: p["x"], 1: p["y"], 2: -p["x"], 3: -p["y"]}[edge]
        on.append((edge, t, p))
    on.sort(key=lambda e: e[:2])
    return [(edge, p) for edge, _, p in on]


def cells(xs, ys):
    """Every grid cell: (i, j, x0, x1, y0, y1), column by column."""
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    for i in range(xs.size - 1):
        for j in range(ys.size - 1):
            yield i, j, xs[i], xs[i + 1], ys[j], ys[j + 1]


def junction(on) -> tuple[float, float]:
    """Where a cell's boundary lines meet: the mean of its boundary points."""
    return (float(np.mean([p["x"] for _, p in on])), float(np.mean([p["y"] for _, p in on])))


def boundary_links(xs: Sequence[float], ys: Sequence[float], points: Sequence[dict]):
    """The refined boundary as links between boundary points, cell by cell: a list of
    ``((x0, x1, y0, y1), a, b)``, the cell and the two ends of one straight piece.

    ``points``: dicts with ``x``, ``y`` (the boundary point) and ``along`` ("x": on a
    horizontal edge at y = ``fixed``; "y": on a vertical one at x = ``fixed``). A cell with two
    crossed edges gets the link between them; with three (three outcomes meet) or four (a
    saddle), a link from each to their mean (a dict with ``x``, ``y``, ``along`` None and
    ``of``, the points it is the mean of), where the regions meet.
    """
    links = []
    for *_, x0, x1, y0, y1 in cells(xs, ys):
        cell = (float(x0), float(x1), float(y0), float(y1))
        on = crossings(points, x0, x1, y0, y1)
        if len(on) == 2:
            links.append((cell, on[0][1], on[1][1]))
        elif len(on) > 2:
            cx, cy = junction(on)
            centre = dict(x=cx, y=cy, along=None, of=[p for _, p in on])
            links += [(cell, p, centre) for _, p in on]
    return links


def boundary_segments(xs: Sequence[float], ys: Sequence[float], points: Sequence[dict]):
    """Line segments ((x, y), (x, y)) of :func:`boundary_links`: the refined boundary drawn."""
    return [((a["x"], a["y"]), (b["x"], b["y"])) for _, a, b in boundary_links(xs, ys, points)]
