"""The picture of a phase diagram and its boundary polyline (femcell.studies.phase.plot,
femcell.studies.phase.links)."""

from __future__ import annotations

import os

import numpy as np
import pytest
from phase_fakes import SCENE, FakeRunner, X, Y

from femcell.studies.phase import (
    phase_diagram,
)


def test_the_picture_joins_the_boundary_points_cell_by_cell(tmp_path):
    from femcell.studies.phase import boundary_segments, plot_phase

    res = phase_diagram(SCENE, X, Y, tmp_path, FakeRunner(), refine=2, log=open(os.devnull, "w"))
    points = [
        dict(
            x=e.point(e.mid)[0], y=e.point(e.mid)[1], along=e.along, fixed=e.fixed, lo=e.lo, hi=e.hi
        )
        for e in res.boundaries
    ]
    segments = boundary_segments(X.values, Y.values, points)
    # The line y = 2x - 1 crosses 8 grid cells (two edges each): one segment per cell, each
    # joining two boundary points close to the line.
    assert len(segments) == 8
    for (xa, ya), (xb, yb) in segments:
        assert abs(ya - (2 * xa - 1)) < 0.5 and abs(yb - (2 * xb - 1)) < 0.5
        assert (xa, ya) != (xb, yb)
    rows = [dict(r, x=p[0], y=p[1]) for p, r in res.rows.items()]
    png = plot_phase(
        rows,
        points,
        X.values,
        Y.values,
        ("Rinit", "Q0"),
        tmp_path / "p.png",
        quasisteady=[(1.0, 2.0), (5.0, 8.0)],
        title="fake",
    )
    assert png.stat().st_size > 10_000


def test_three_outcomes_in_one_cell_meet_at_one_point(tmp_path):
    from femcell.studies.phase import boundary_segments, plot_phase

    # The cell of the choke diagram where t_end (10, 28), escaped (12, 28) and choked (10, 30),
    # (12, 30) meet: boundary points on its left, bottom and right edges.
    points = [
        dict(x=10.0, y=28.75, along="y", fixed=10.0, lo=28.5, hi=29.0),
        dict(x=10.75, y=28.0, along="x", fixed=28.0, lo=10.5, hi=11.0),
        dict(x=12.0, y=29.75, along="y", fixed=12.0, lo=29.5, hi=30.0),
    ]
    segments = boundary_segments([10.0, 12.0], [28.0, 30.0], points)
    centre = (np.mean([10.0, 10.75, 12.0]), np.mean([28.75, 28.0, 29.75]))
    assert len(segments) == 3 and all(b == pytest.approx(centre) for _, b in segments)
    assert {a for a, _ in segments} == {(p["x"], p["y"]) for p in points}
    corners = {(10.0, 28.0): "t_end", (12.0, 28.0): "escaped", (10.0, 30.0): "choked"}
    corners[(12.0, 30.0)] = "choked"
    rows = [dict(x=x, y=y, outcome=o, kind="grid") for (x, y), o in corners.items()]
    png = plot_phase(rows, points, [10.0, 12.0], [28.0, 30.0], ("Rinit", "Q0"), tmp_path / "c.png")
    assert png.stat().st_size > 5_000
