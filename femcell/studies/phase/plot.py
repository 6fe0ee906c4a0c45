"""The picture of a phase diagram (``phase.png`` of ``femcell phase-diagram``).

Outcome regions coloured (each grid cell in its corners' outcome; a cell the boundary crosses
split along the refined boundary), every run marked (circles: the grid, small dots: the
bisection runs, diamonds: requested lines, small squares: the confirmation runs at a tighter
step tolerance), the refined boundary drawn as a black line (in each grid cell, a segment
between the boundary points found on its edges, each with the bracket that bisection left),
and, when given, the quasi-steady choking boundary as a dash-dotted line.

:func:`plot_phase` reads only the plain rows and boundary points (no MPI, no dolfinx);
:func:`draw_diagram` draws a :class:`~femcell.studies.phase.PhaseResult` with them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ...config.scene import Scene
from .links import boundary_segments, cells, crossings, junction
from .result import PhaseResult

__all__ = ["plot_phase", "draw_diagram", "OUTCOME_COLOURS"]

OUTCOME_COLOURS = {
    "choked": "#d62728",
    "pinched": "#8c564b",
    "escaped": "#2ca02c",
    "diverged": "#ff7f0e",
    "steady": "#1f77b4",
    "t_end": "#bcbd22",
    "failed": "#7f7f7f",
    "invalid": "#c7c7c7",  # a point whose scene fails validation: hatched, never run
}


def _cell_pieces(corners, on):
    """Split a cell (corners counter-clockwise from bottom left, each (x, y, outcome)) along
    its boundary lines (:func:`boundary_segments`): one polygon between each two neighbouring
    boundary points round the cell, with the outcome of the corners it holds."""
    ring = []  # corner k, then the crossing on edge k (from corner k to corner k + 1)
    for k, c in enumerate(corners):
        ring.append((c[0], c[1], c[2]))
        ring += [(p["x"], p["y"], None) for edge, p in on if edge == k]
    cut = [i for i, v in enumerate(ring) if v[2] is None]
    centre = junction(on)
    out = []
    for a, b in zip(cut, [*cut[1:], cut[0] + len(ring)], strict=True):
        piece = [ring[i % len(ring)] for i in range(a, b + 1)]
        outcome = next(v[2] for v in piece if v[2] is not None)
        polygon = [(v[0], v[1]) for v in piece]
        out.append(([*polygon, centre] if len(on) > 2 else polygon, outcome))
    return out


def _regions(ax, rows: Sequence[dict], boundary, xs, ys) -> None:
    """Colour each grid cell by its corners' outcome; a cell the boundary crosses is split
    along the refined boundary lines, one without boundary points on its edges (a failed
    corner) into quarters by nearest corner."""
    from matplotlib.patches import Polygon

    outcome = {(r["x"], r["y"]): r["outcome"] for r in rows if r["kind"] != "confirm"}
    # a corner run again at the confirmation's tolerance counts with that outcome
    outcome |= {(r["x"], r["y"]): r["outcome"] for r in rows if r["kind"] == "confirm"}
    for _, _, x0, x1, y0, y1 in cells(xs, ys):
        corners = [(x, y, outcome[(x, y)]) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]
        on = crossings(boundary, x0, x1, y0, y1)
        xm, ym = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        if len({c[2] for c in corners}) == 1:
            pieces = [([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], corners[0][2])]
        elif len(on) >= 2:
            pieces = _cell_pieces(corners, on)
        else:
            pieces = [([(cx, cy), (xm, cy), (xm, ym), (cx, ym)], o) for cx, cy, o in corners]
        for poly, o in pieces:
            colour = OUTCOME_COLOURS.get(o, "#9467bd")
            ax.add_patch(Polygon(poly, closed=True, fc=colour, ec="none", alpha=0.3, zorder=1))
            if o == "invalid":  # hatched as well as grey: no run behind it
                ax.add_patch(
                    Polygon(poly, closed=True, fill=False, ec="#555555", lw=0, hatch="//", zorder=1)
                )


def _runs(ax, rows: Sequence[dict], outcomes: list[str]) -> None:
    """Every run: circles for the grid, dots for the bisection runs, coloured by outcome."""
    for o in outcomes:
        colour = OUTCOME_COLOURS.get(o, "#9467bd")
        if o == "invalid":  # a cross: the scene failed validation, nothing ran there
            pts = [(r["x"], r["y"]) for r in rows if r["outcome"] == o]
            ax.scatter(
                *zip(*pts, strict=True),
                s=40,
                marker="x",
                color="#555555",
                zorder=3,
                label="invalid scene (not run)",
            )
            continue
        for kind, marker, size, legend in _KINDS:
            pts = [(r["x"], r["y"]) for r in rows if r["outcome"] == o and r["kind"] == kind]
            if pts:
                ax.scatter(
                    *zip(*pts, strict=True),
                    s=size,
                    marker=marker,
                    color=colour,
                    edgecolors="k" if kind in ("grid", "confirm") else "none",
                    linewidths=0.5,
                    label=f"{o} ({legend})",
                    zorder=3.5 if kind == "confirm" else 3,  # over every run it repeats
                )


# (kind, marker, size, legend): a confirmation run is a small square over the run it repeats
_KINDS = (
    ("grid", "o", 45, "grid"),
    ("refine", ".", 40, "bisection"),
    ("line", "d", 22, "line runs"),
    ("confirm", "s", 12, "confirmed at a tighter step_tol"),
)


def _line_boundary(ax, points: Sequence[dict]) -> None:
    """The changes measured on requested lines: each bracket as a red error bar."""
    for k, p in enumerate(points):
        half = 0.5 * (p["hi"] - p["lo"])
        err = {"xerr": half} if p["along"] == "x" else {"yerr": half}
        label = "boundary on a requested line" if k == 0 else None
        ax.errorbar(p["x"], p["y"], **err, fmt="|", color="#b00000", ms=10, lw=2.0, capsize=3,
                    zorder=5, label=label)  # fmt: skip


def _boundary(ax, boundary: Sequence[dict], xs, ys) -> None:
    """The refined boundary: segments cell by cell, each point with its bisection bracket."""
    for k, (a, b) in enumerate(boundary_segments(xs, ys, boundary)):
        label = "refined boundary" if k == 0 else None
        ax.plot([a[0], b[0]], [a[1], b[1]], "k-", lw=1.8, zorder=4, label=label)
    for p in boundary:
        half = 0.5 * (p["hi"] - p["lo"])
        err = {"xerr": half} if p["along"] == "x" else {"yerr": half}
        ax.errorbar(p["x"], p["y"], **err, fmt="none", ecolor="k", lw=0.8, zorder=4)


def plot_phase(
    rows: Sequence[dict],
    boundary: Sequence[dict],
    xs: Sequence[float],
    ys: Sequence[float],
    labels: tuple[str, str],
    path: str | Path,
    quasisteady: Sequence[tuple[float, float]] | None = None,
    title: str = "",
    line_boundary: Sequence[dict] = (),
):
    """Draw the diagram into ``path`` (PNG); returns the path.

    Args:
        rows: one dict per run: ``x``, ``y``, ``outcome``, ``kind`` ("grid", "refine",
            "line": a run on a requested line between grid lines, or "confirm": a run at the
            confirmation's tighter step tolerance, whose outcome colours the regions).
        boundary: the boundary points: ``x``, ``y``, ``along``, ``fixed``, ``lo``, ``hi``.
        xs, ys: the grid values of the two keys.
        labels: the two keys (axis labels).
        quasisteady: (x, y) points of the quasi-steady choking boundary, or None.
        line_boundary: the boundary points measured on requested lines (as ``boundary``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outcomes = sorted(
        {r["outcome"] for r in rows},
        key=lambda o: list(OUTCOME_COLOURS).index(o) if o in OUTCOME_COLOURS else 99,
    )
    fig, ax = plt.subplots(figsize=(9.5, 6), layout="constrained")
    _regions(ax, rows, boundary, xs, ys)
    _runs(ax, rows, outcomes)
    _boundary(ax, boundary, xs, ys)
    _line_boundary(ax, line_boundary)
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
    ax.set_xlim(xs[0] - dx / 4, xs[-1] + dx / 4)
    ax.set_ylim(ys[0] - dy / 4, ys[-1] + dy / 4)
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title(title, fontsize="medium")
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def draw_diagram(result: PhaseResult, scene: Scene, path: str | Path, quasisteady=None) -> Path:
    """``phase.png`` of a diagram: every run (the confirmation's as small squares), the
    boundary, the quasi-steady boundary if given ((x, y) points), titled with the scene, the
    run counts and the step tolerances."""
    x, y = result.x, result.y
    rows = [dict(r, x=p[0], y=p[1]) for p, r in result.rows.items()]
    ran = sum(r["outcome"] != "invalid" for r in rows)
    confirm = [dict(r, x=p[0], y=p[1], kind="confirm") for p, r in result.confirm_rows.items()]
    tol = scene.numerics.step_tol
    title = f"{scene.name}: {ran} runs at step_tol {tol:g}, {len(rows) - ran} invalid points,"
    title += f" h_surface = {scene.numerics.h_surface:g}"
    if result.confirm_step_tol is not None:
        title += f"\nboundary confirmed by {len(confirm)} runs at step_tol"
        title += f" {result.confirm_step_tol:g}"
    return plot_phase(
        rows + confirm,
        [e.as_point() for e in result.boundaries],
        x.values,
        y.values,
        (x.key, y.key),
        path,
        quasisteady=quasisteady,
        line_boundary=[e.as_point() for e in result.line_boundaries],
        title=title,
    )
