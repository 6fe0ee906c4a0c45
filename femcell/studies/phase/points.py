"""One point of a phase diagram: its scene, its run directory, and the row read off it.

A point (x, y) is the diagram's scene with the two keys set (and, for a confirmation run, its
own ``numerics.step_tol``), run in ``OUT/<x>=<value>_<y>=<value>/``. A directory holding a
finished run of the same scene (summary.json with a final outcome,
:data:`femcell.io.rundir.FINISHED`) is read, not run again; one holding a run of another scene
is refused.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...config.scene import Scene
from ...io.results import load_summary, read_csv
from ...io.rundir import RunDirError, finished_summary, first_difference, stored_scene
from .grid import INVALID, Axis, grid_points

__all__ = [
    "point_dir",
    "point_scene",
    "read_point",
    "invalid_row",
    "finished_or_failed_row",
    "refuse_other_runs",
]


def point_dir(
    out: Path, x: Axis, y: Axis, xv: float, yv: float, step_tol: float | None = None
) -> Path:
    """A point's run directory; a confirmation run's (at ``step_tol``) has it in its name."""
    xs, ys = (x.short, y.short) if x.short != y.short else (x.key, y.key)
    tail = "" if step_tol is None else f"_step_tol={step_tol:.12g}"
    return Path(out) / f"{xs}={xv:.12g}_{ys}={yv:.12g}{tail}"


def point_scene(
    scene: Scene, x: Axis, y: Axis, xv: float, yv: float, step_tol: float | None = None
) -> Scene:
    """The scene of the point (xv, yv), named after it (and after ``step_tol``, if given)."""
    name = f"{scene.name}:{x.short}={xv:.12g},{y.short}={yv:.12g}"
    changes = {x.key: xv, y.key: yv}
    if step_tol is not None:
        name += f",step_tol={step_tol:.12g}"
        changes["numerics.step_tol"] = step_tol
    return scene.replace({**changes, "name": name})


def read_point(run_dir: Path, scene: Scene) -> dict | None:
    """The row of a finished run of ``scene`` in ``run_dir``; None if it has not finished.

    Raises:
        RunDirError: the directory holds a run of another scene.
    """
    if not all((Path(run_dir) / f).is_file() for f in ("summary.json", "scene.toml")):
        return None  # not started, or killed before it wrote both: run it (again)
    diff = first_difference(scene, stored_scene(run_dir))
    if diff is not None:
        raise RunDirError(f"{run_dir} holds a run of another scene ({diff}); use another --out")
    summary = finished_summary(run_dir, scene)  # a run to t_end is unfinished if t_end grew
    if summary is None:
        return None
    series = Path(run_dir) / "series.csv"
    b_min = read_csv(series)["b_min"] if series.is_file() else np.array([])
    return dict(
        outcome=summary["outcome"],
        t_final=float(summary["t_final"]),
        b_min_min=float(b_min.min()) if b_min.size else float("nan"),
        wall_s=float(summary.get("wall_s", float("nan"))),
        dir=str(run_dir),
    )


def invalid_row(reason: str) -> dict:
    """The row of a point whose scene fails validation (never run)."""
    nan = float("nan")
    return dict(outcome=INVALID, t_final=nan, b_min_min=nan, wall_s=nan, dir="", reason=reason)


def finished_or_failed_row(scene: Scene, run_dir: Path) -> dict:
    """The row of a run the runner just did: its results, or why it did not finish."""
    row = read_point(run_dir, scene)
    if row is not None:
        return row
    summary = load_summary(run_dir)  # it did not finish: failed (its summary says why)
    outcome = summary.get("outcome", "failed")
    return dict(
        outcome="failed" if outcome in ("running", "") else outcome,
        t_final=float("nan"),
        b_min_min=float("nan"),
        wall_s=float("nan"),
        dir=str(run_dir),
        message=summary.get("message", ""),
    )


def refuse_other_runs(scene: Scene, x: Axis, y: Axis, out: Path, errors: dict) -> None:
    """Read every valid grid point's directory in ``out`` before anything runs.

    Raises:
        RunDirError: a directory holds a finished run of another scene.
    """
    for xv, yv in grid_points(x, y):
        if (xv, yv) not in errors:
            read_point(point_dir(out, x, y, xv, yv), point_scene(scene, x, y, xv, yv))
