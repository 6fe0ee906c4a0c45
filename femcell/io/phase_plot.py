"""The picture of a phase diagram (``phase.png`` of ``femcell phase-diagram``).

Outcome regions coloured (each pixel takes the outcome of the nearest run, distances measured
in grid steps, so the refinement runs sharpen the regions near the boundary), every run marked
(circles: the grid, small dots: the bisection runs), the refined boundary drawn as a black line
(in each grid cell, a segment between the boundary points found on its edges, each with the
bracket that bisection left), and, when given, the quasi-steady choking boundary as a
dash-dotted line.

Reads only the plain rows and boundary points (no MPI, no dolfinx).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["plot_phase", "boundary_segments", "OUTCOME_COLOURS"]

OUTCOME_COLOURS = {
    "choked": "#d62728",
    "escaped": "#2ca02c",
    "steady": "#1f77b4",
    "t_end": "#bcbd22",
    "failed": "#7f7f7f",
}


def boundary_segments(xs: Sequence[float], ys: Sequence[float], points: Sequence[dict]):
    """Line segments joining the boundary points on the edges of each grid cell.

    ``points``: dicts with ``x``, ``y`` (the boundary point), ``along`` ("x": on a horizontal
    edge at y = ``fixed``; "y": on a vertical one), the edge's grid ends ``lo``/``hi`` are not
    needed: each point is assigned to its edge by position. A cell with two crossed edges gets
    one segment; with four (a saddle), two, pairing each point with its neighbour in turn.
    """
    xs, ys = np.asarray(xs), np.asarray(ys)
    segments = []
    for i in range(xs.size - 1):
        for j in range(ys.size - 1):
            x0, x1, y0, y1 = xs[i], xs[i + 1], ys[j], ys[j + 1]
            on = []
            for p in points:
                if p["along"] == "x" and p["fixed"] in (y0, y1) and x0 < p["x"] < x1:
                    on.append(p)
                elif p["along"] == "y" and p["fixed"] in (x0, x1) and y0 < p["y"] < y1:
                    on.append(p)
            if len(on) in (2, 4):
                # round the cell: bottom, right, top, left, so saddle pairs are neighbours
                def turn(p, x0=x0, x1=x1, y0=y0):
                    if p["along"] == "x":
                        return 0 if p["fixed"] == y0 else 2
                    return 1 if p["fixed"] == x1 else 3

                on.sort(key=turn)
                for a, b in zip(on[::2], on[1::2], strict=True):
                    segments.append(((a["x"], a["y"]), (b["x"], b["y"])))
    return segments


def _regions(ax, rows: Sequence[dict], xs, ys, outcomes: list[str]) -> None:
    """Each pixel coloured by the outcome of the nearest run (distance in grid steps)."""
    from matplotlib.colors import ListedColormap

    dx, dy = np.ptp(xs) / max(len(xs) - 1, 1), np.ptp(ys) / max(len(ys) - 1, 1)
    px = np.linspace(xs[0] - dx / 2, xs[-1] + dx / 2, 300)
    py = np.linspace(ys[0] - dy / 2, ys[-1] + dy / 2, 300)
    PX, PY = np.meshgrid(px, py)
    rx = np.array([r["x"] for r in rows]) / dx
    ry = np.array([r["y"] for r in rows]) / dy
    code = np.array([outcomes.index(r["outcome"]) for r in rows])
    nearest = np.full(PX.shape, np.inf)
    field = np.zeros(PX.shape, dtype=int)
    for k in range(rx.size):
        d = (PX / dx - rx[k]) ** 2 + (PY / dy - ry[k]) ** 2
        closer = d < nearest
        nearest[closer], field[closer] = d[closer], code[k]
    cmap = ListedColormap([OUTCOME_COLOURS.get(o, "#9467bd") for o in outcomes])
    ax.pcolormesh(
        px,
        py,
        field,
        cmap=cmap,
        vmin=-0.5,
        vmax=len(outcomes) - 0.5,
        alpha=0.35,
        shading="nearest",
        rasterized=True,
    )


def plot_phase(
    rows: Sequence[dict],
    boundary: Sequence[dict],
    xs: Sequence[float],
    ys: Sequence[float],
    labels: tuple[str, str],
    path: str | Path,
    quasisteady: Sequence[tuple[float, float]] | None = None,
    title: str = "",
):
    """Draw the diagram into ``path`` (PNG); returns the path.

    Args:
        rows: one dict per run: ``x``, ``y``, ``outcome``, ``kind`` ("grid" or "refine").
        boundary: the boundary points: ``x``, ``y``, ``along``, ``fixed``, ``lo``, ``hi``.
        xs, ys: the grid values of the two keys.
        labels: the two keys (axis labels).
        quasisteady: (x, y) points of the quasi-steady choking boundary, or None.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outcomes = sorted(
        {r["outcome"] for r in rows},
        key=lambda o: list(OUTCOME_COLOURS).index(o) if o in OUTCOME_COLOURS else 99,
    )
    fig, ax = plt.subplots(figsize=(7.5, 6), layout="constrained")
    _regions(ax, rows, np.asarray(xs, float), np.asarray(ys, float), outcomes)
    for o in outcomes:
        colour = OUTCOME_COLOURS.get(o, "#9467bd")
        for kind, marker, size in (("grid", "o", 45), ("refine", ".", 40)):
            pts = [(r["x"], r["y"]) for r in rows if r["outcome"] == o and r["kind"] == kind]
            if pts:
                label = f"{o} ({'grid' if kind == 'grid' else 'bisection'})"
                ax.scatter(
                    *zip(*pts, strict=True),
                    s=size,
                    marker=marker,
                    color=colour,
                    edgecolors="k" if kind == "grid" else "none",
                    linewidths=0.5,
                    label=label,
                    zorder=3,
                )
    for k, (a, b) in enumerate(boundary_segments(xs, ys, boundary)):
        ax.plot(
            [a[0], b[0]],
            [a[1], b[1]],
            "k-",
            lw=1.8,
            zorder=4,
            label="refined boundary" if k == 0 else None,
        )
    for p in boundary:  # the bracket bisection left around each boundary point
        half = 0.5 * (p["hi"] - p["lo"])
        if p["along"] == "x":
            ax.errorbar(p["x"], p["y"], xerr=half, fmt="none", ecolor="k", lw=0.8, zorder=4)
        else:
            ax.errorbar(p["x"], p["y"], yerr=half, fmt="none", ecolor="k", lw=0.8, zorder=4)
    if quasisteady:
        qx, qy = zip(*sorted(quasisteady), strict=True)
        ax.plot(
            qx,
            qy,
            "-.",
            color="#1f3b99",
            lw=1.8,
            marker="s",
            ms=4,
            zorder=4,
            label="quasi-steady choking boundary",
        )
    dx, dy = np.ptp(xs) / (len(xs) - 1), np.ptp(ys) / (len(ys) - 1)
    ax.set_xlim(xs[0] - dx / 2, xs[-1] + dx / 2)
    ax.set_ylim(ys[0] - dy / 2, ys[-1] + dy / 2)
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title(title, fontsize="medium")
    ax.legend(fontsize="small", loc="best", framealpha=0.85)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
