"""The runs of a phase diagram: the grid, the bisection of its boundary, the requested lines.

:func:`phase_diagram` runs the scene at every point of the grid, then bisects every grid edge
whose two ends finished with different outcomes ``refine`` times, one run at its midpoint per
level, keeping the half whose ends still disagree (the extra runs are at most ``refine`` times
the number of disagreeing edges). A requested line between grid lines is run at the other key's
grid values and each change on it bisected the same way (runs of kind ``line``). Finally, with
``confirm_step_tol``, the runs that place the boundary are repeated at that tighter step
tolerance (:mod:`.confirm`).

Each batch of runs goes to the *runner* (:mod:`.runner`); a point already finished in its
directory is read, not run again (:mod:`.points`), so an interrupted diagram resumes.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from ...config.scene import Scene
from ...config.validation import SceneError
from .boundary import Boundary
from .confirm import confirm_boundary, why_not_confirmed
from .grid import Axis, check_axes, grid_errors, grid_points, invalid_lines, scene_errors
from .points import finished_or_failed_row, invalid_row, point_dir, point_scene, read_point
from .result import PhaseResult, disagreeing_edges, line_edges, line_points
from .runner import Runner

__all__ = ["PointRuns", "phase_diagram"]


class PointRuns:
    """Runs the points not yet finished, a batch at a time, and keeps every row in
    ``result``."""

    def __init__(self, scene: Scene, result: PhaseResult, out: Path, runner: Runner, log, progress):
        self.scene, self.result, self.out, self.runner, self.log = (
            scene,
            result,
            Path(out),
            runner,
            log,
        )
        self.progress = progress or (lambda point, row, done, total: None)

    def ensure(
        self, points: Sequence[tuple[float, float]], kind: str, level: int, step_tol=None
    ) -> None:
        """Rows for ``points`` (in the result; in its ``confirm_rows`` for runs at a step
        tolerance of their own): read where finished, else run."""
        res, jobs, todo = self.result, [], []
        rows = res.rows if step_tol is None else res.confirm_rows
        errors = scene_errors(self.scene, res.x, res.y, points)
        extra = dict(kind=kind, level=level, step_tol=step_tol or self.scene.numerics.step_tol)
        for xv, yv in points:
            if (xv, yv) in rows:
                continue
            if (xv, yv) in errors:  # never run, never bisected against
                rows[(xv, yv)] = dict(invalid_row(errors[(xv, yv)]), **extra)
                continue
            d = point_dir(self.out, res.x, res.y, xv, yv, step_tol)
            variant = point_scene(self.scene, res.x, res.y, xv, yv, step_tol)
            row = read_point(d, variant)
            if row is None:
                jobs.append((variant, d))
                todo.append((xv, yv))
            else:
                rows[(xv, yv)] = dict(row, **extra)
        if todo:
            print(
                f"{kind} level {level}: {len(todo)} run(s),"
                f" {len(points) - len(todo) - len(errors)} reused, {len(errors)} invalid",
                file=self.log,
                flush=True,
            )
        for done, i in enumerate(self.runner(jobs), start=1):
            xv, yv = todo[i]
            rows[(xv, yv)] = dict(finished_or_failed_row(*jobs[i]), **extra)
            res.ran += 1
            self.progress((xv, yv), rows[(xv, yv)], done, len(jobs))


def phase_diagram(
    scene: Scene,
    x: Axis,
    y: Axis,
    out: Path,
    runner: Runner,
    refine: int = 2,
    log=sys.stderr,
    progress: Callable | None = None,
    after_batch: Callable | None = None,
    lines: Sequence[tuple[str, float]] = (),
    confirm_step_tol: float | None = None,
) -> PhaseResult:
    """The outcomes of ``scene`` over the grid of ``x`` and ``y``, and its refined boundary.

    Runs the grid, then bisects each disagreeing edge ``refine`` times (module docstring).

    Args:
        scene: the scene every point varies.
        x, y: the two axes (:func:`femcell.studies.phase.parse_axis`).
        out: the diagram directory; each point's run directory lies in it.
        runner: runs a batch of (scene, directory) jobs (:mod:`femcell.studies.phase.runner`).
        refine: bisection levels per boundary edge (0 ... 20).
        log: where the batches and the invalid points are said.
        progress: ``progress((x, y), row, done, total)``, called as each run of a batch
            finishes.
        after_batch: ``after_batch(result)``, called after the grid and after each level (the
            tables of an interrupted diagram hold what had finished).
        lines: (key, value) lines to report; one between grid lines is run too, at the other
            key's grid values, and its changes bisected (:func:`_run_lines`).
        confirm_step_tol: with a tolerance tighter than the scene's ``numerics.step_tol``,
            every boundary bracket is then confirmed at it and moved where an outcome changes
            (:func:`femcell.studies.phase.confirm.confirm_boundary`; the command line's
            default).

    Returns:
        Every row and the boundary brackets.

    Raises:
        SceneError: the same key on both axes, ``refine`` out of range, or every grid point
            invalid.
        RunDirError: a point's directory holds a run of another scene.
    """
    check_axes(x, y)
    if not 0 <= refine <= 20:
        raise SceneError(f"--refine = {refine}: must be >= 0 and <= 20")
    after_batch = after_batch or (lambda result: None)
    errors = grid_errors(scene, x, y)
    for line in invalid_lines(errors):
        print(line, file=log, flush=True)
    result = PhaseResult(x, y, lines_requested=list(lines))
    study = PointRuns(scene, result, out, runner, log, progress)
    study.ensure(grid_points(x, y), "grid", 0)
    edges = result.boundaries = disagreeing_edges(result)
    after_batch(result)
    _bisect(study, edges, "refine", refine, after_batch)
    _run_lines(study, lines, refine, after_batch)
    if not why_not_confirmed(scene, confirm_step_tol):
        confirm_boundary(result, study.ensure, confirm_step_tol, refine, after_batch)
    return result


def _bisect(study: PointRuns, edges: list[Boundary], kind: str, refine: int, after_batch) -> None:
    """Bisect the edges ``refine`` times, all active edges of a level in one batch."""
    for level in range(1, refine + 1):
        active = [e for e in edges if e.active]
        study.ensure([e.point(e.mid) for e in active], kind, level)
        for e in active:
            e.runs += 1
            e.narrow(study.result.outcome(*e.point(e.mid)))
        after_batch(study.result)


def _run_lines(study: PointRuns, lines, refine: int, after_batch) -> None:
    """Run each requested line between grid lines at the other key's grid values (kind
    ``line``) and bisect every change on it ``refine`` times: its boundary is then measured on
    the line, not interpolated between the boundary points of the grid rows around it."""
    res = study.result
    for key, v in lines:
        if v in (res.y.values if key == res.y.key else res.x.values):
            continue  # a grid line: its edges are bisected already
        study.ensure(line_points(res, key, v), "line", 0)
        edges = line_edges(res, key, v)
        res.line_boundaries += edges
        res.lines_run.append((key, v))
        after_batch(res)
        _bisect(study, edges, "line", refine, after_batch)
