"""Phase diagrams: the outcome of a scene over a grid of two parameters, and its boundary.

``femcell phase-diagram SCENE --x KEY=a:b:n --y KEY=a:b:n --out DIR`` runs the scene at every
point of the n_x x n_y grid (``np.linspace(a, b, n)`` on each axis), each point a run directory
``DIR/<x>=<value>_<y>=<value>/``, and then refines the boundary between outcomes: every grid
edge whose two ends finished with different outcomes (choked and escaped, say) is bisected
``refine`` times, one run at its midpoint per level, keeping the half whose ends still
disagree. A refined edge gives one boundary point (the midpoint of its last bracket, within
half the bracket's width), so the extra runs are at most ``refine`` times the number of
disagreeing edges. A requested line between grid lines (``lines``: ``--report-at
injection.Q0=29`` on a grid of Q0 = 26, 28, ...) is run at the other key's grid values and each
change on it bisected ``refine`` times the same way (runs of kind ``line``), so the boundary
there is measured rather than read off the straight links between the grid rows' points.
Finally, with ``confirm_step_tol``, the runs that place the boundary are repeated at that tighter
step tolerance and the brackets moved where an outcome changed (:mod:`.phase_confirm`).

Resumable: a point whose directory holds a finished run of the same scene (its summary.json has
a final outcome, :data:`femcell.io.rundir.FINISHED`) is read, not run again; an interrupted,
running or failed one is run again (resumed from its checkpoint where the worker can,
:func:`run_point`). A directory holding a run of another scene is refused before anything runs.

This module is the bookkeeping only: the runs are done by a *runner*, a callable taking a list
of (scene, run directory) jobs and yielding each job's index as it finishes, having written the
run directory. :class:`PoolRunner` runs them on the sweep engine's mpi4py.futures pool
(:mod:`femcell.studies.sweep`); tests inject a fake runner that writes the files directly.
"""

from __future__ import annotations

import csv
import math
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config.scene import Scene
from ..config.toml_io import parse_override
from ..config.validation import SceneError
from ..io.results import load_summary, read_csv
from ..io.rundir import (
    FINISHED,
    RunDirError,
    check_resume,
    clear_run_dir,
    finished_summary,
    first_difference,
    scene_hash,
    stored_scene,
)

__all__ = [
    "Axis",
    "Boundary",
    "PhaseResult",
    "PHASE_COLUMNS",
    "BOUNDARY_COLUMNS",
    "parse_axis",
    "phase_diagram",
    "read_point",
    "INVALID",
    "scene_errors",
    "invalid_lines",
    "scene_errors_lines",
    "run_point",
    "PoolRunner",
    "write_tables",
    "quasisteady_applies",
    "quasisteady_gaps",
    "max_flux_point",
    "QS_COLUMNS",
    "read_quasisteady",
    "write_quasisteady",
]

#: Columns of phase.csv after the two keys (one row per point, grid and refinement; ``reason``
#: says why an ``invalid`` point's scene failed validation, empty otherwise).
PHASE_COLUMNS = (
    "outcome", "t_final", "b_min_min", "kind", "level", "step_tol", "wall_s", "dir", "reason"
)  # fmt: skip
#: The outcome of a point whose scene fails validation (e.g. Rinit at the rim): never run.
INVALID = "invalid"
#: Columns of boundary.csv after the two keys.
BOUNDARY_COLUMNS = (
    "along", "lo", "hi", "outcome_lo", "outcome_hi", "runs", "source", "step_tol", "confirm"
)  # fmt: skip

Runner = Callable[[Sequence[tuple[Scene, Path]]], Iterable[int]]


@dataclass(frozen=True)
class Axis:
    """One parameter of the grid: ``key`` from ``lo`` to ``hi`` in ``n`` equal steps."""

    key: str
    lo: float
    hi: float
    n: int

    @property
    def values(self) -> list[float]:
        # 12 digits: 6 + 2 k, not 7.999999999999999 (the value names a directory)
        return [float(f"{v:.12g}") for v in np.linspace(self.lo, self.hi, self.n)]

    @property
    def short(self) -> str:
        return self.key.split(".")[-1]


def parse_axis(text: str, option: str = "--x") -> Axis:
    """``KEY=a:b:n`` -> :class:`Axis`; a one-line SceneError naming the option otherwise."""
    key, sep, spec = text.partition("=")
    parts = spec.split(":")
    if not sep or not key.strip() or len(parts) != 3:
        raise SceneError(f"{option} {text!r}: expected SECTION.KEY=a:b:n, e.g. bubble.Rinit=6:18:7")
    try:
        lo, hi = (float(parse_override(f"{key}={p}")[1]) for p in parts[:2])
        n = int(parts[2])
    except (TypeError, ValueError):
        raise SceneError(
            f"{option} {text!r}: a and b must be numbers and n an integer (a:b:n)"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise SceneError(
            f"{option} {key.strip()}={spec}: need finite a < b (got a = {lo}, b = {hi})"
        )
    if not 2 <= n <= 200:
        raise SceneError(f"{option} {key.strip()}={spec}: n = {n} must be >= 2 and <= 200")
    return Axis(key.strip(), lo, hi, n)


@dataclass
class Boundary:
    """A grid edge with different outcomes at its ends, bisected along one key."""

    along: str  # "x" or "y": the key that varies along the edge
    fixed: float  # the other key's value
    lo: float
    hi: float
    outcome_lo: str
    outcome_hi: str
    runs: int = 0
    active: bool = True
    # the grid edge (or the step of a requested line) the bracket lies in: [lo, hi] at the start
    edge_lo: float | None = None
    edge_hi: float | None = None
    # the step tolerance of the runs at the bracket's ends (None: the scene's own) and what the
    # confirmation did to it ("": none; "kept", "moved", "new": studies.phase_confirm)
    step_tol: float | None = None
    confirm: str = ""

    def __post_init__(self):
        self.edge_lo = self.lo if self.edge_lo is None else self.edge_lo
        self.edge_hi = self.hi if self.edge_hi is None else self.edge_hi

    @property
    def edge(self) -> tuple[str, float, float, float]:
        """The grid edge (or line step) it lies in: (along, fixed, lo, hi)."""
        return (self.along, self.fixed, self.edge_lo, self.edge_hi)

    @property
    def mid(self) -> float:
        return 0.5 * (self.lo + self.hi)

    def point(self, v: float) -> tuple[float, float]:
        """(x, y) of the value v along the edge."""
        return (v, self.fixed) if self.along == "x" else (self.fixed, v)

    def as_point(self) -> dict:
        """The boundary point as the picture and the line reports take it: (x, y) at the
        bracket's midpoint, the key bisected, the other key's value, the bracket, the outcomes."""
        x, y = self.point(self.mid)
        keys = ("along", "fixed", "lo", "hi", "outcome_lo", "outcome_hi")
        return dict(x=x, y=y, **{k: getattr(self, k) for k in keys})

    def narrow(self, outcome: str) -> None:
        """Keep the half whose ends still disagree (stop at a third outcome)."""
        if outcome == self.outcome_lo:
            self.lo = self.mid
        elif outcome == self.outcome_hi:
            self.hi = self.mid
        else:
            self.active = False


@dataclass
class PhaseResult:
    """Every run (``rows``: (x, y) -> row) and the refined boundary points."""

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

    def outcome(self, x: float, y: float) -> str:
        """The best-known outcome at (x, y): the confirmation run's where there is one."""
        return (self.confirm_rows.get((x, y)) or self.rows[(x, y)])["outcome"]

    def outcomes(self) -> dict[tuple[float, float], str]:
        """:meth:`outcome` at every point run (grid, bisection, lines and confirmation)."""
        best = {p: r["outcome"] for p, r in self.rows.items()}
        return best | {p: r["outcome"] for p, r in self.confirm_rows.items()}


def point_dir(
    out: Path, x: Axis, y: Axis, xv: float, yv: float, step_tol: float | None = None
) -> Path:
    """A point's run directory; a confirmation run's (at ``step_tol``) has it in its name."""
    xs, ys = (x.short, y.short) if x.short != y.short else (x.key, y.key)
    tail = "" if step_tol is None else f"_step_tol={step_tol:.12g}"
    return Path(out) / f"{xs}={xv:.12g}_{ys}={yv:.12g}{tail}"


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


def scene_errors(scene: Scene, x: Axis, y: Axis, points) -> dict[tuple[float, float], str]:
    """The points of ``points`` whose scene fails validation, each with the one-line reason
    (the SceneError's message); the valid points are not in the result."""
    errors = {}
    for xv, yv in points:
        try:
            scene.replace({x.key: xv, y.key: yv})
        except SceneError as exc:
            errors[(xv, yv)] = str(exc)
    return errors


def invalid_lines(errors: dict[tuple[float, float], str]) -> list[str]:
    """One line per distinct reason: how many points it made invalid, and the reason."""
    counts: dict[str, int] = {}
    for reason in errors.values():
        counts[reason] = counts.get(reason, 0) + 1
    return [f"{n} point(s) invalid: {reason}" for reason, n in counts.items()]


def scene_errors_lines(result: PhaseResult) -> list[str]:
    """:func:`invalid_lines` of the invalid points among ``result``'s rows."""
    rows = result.rows.items()
    return invalid_lines({p: r["reason"] for p, r in rows if r["outcome"] == INVALID})


def _invalid_row(reason: str) -> dict:
    nan = float("nan")
    return dict(outcome=INVALID, t_final=nan, b_min_min=nan, wall_s=nan, dir="", reason=reason)


class _Study:
    """Runs the points not yet finished, a batch at a time, and keeps every row."""

    def __init__(self, scene, x, y, out, runner, log, progress):
        self.scene, self.out, self.runner, self.log = scene, Path(out), runner, log
        self.progress = progress or (lambda point, row, done, total: None)
        self.result = PhaseResult(x, y)

    def variant(self, xv: float, yv: float, step_tol: float | None = None) -> Scene:
        x, y = self.result.x, self.result.y
        name = f"{self.scene.name}:{x.short}={xv:.12g},{y.short}={yv:.12g}"
        changes = {x.key: xv, y.key: yv}
        if step_tol is not None:
            name += f",step_tol={step_tol:.12g}"
            changes["numerics.step_tol"] = step_tol
        return self.scene.replace({**changes, "name": name})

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
                rows[(xv, yv)] = dict(_invalid_row(errors[(xv, yv)]), **extra)
                continue
            d = point_dir(self.out, res.x, res.y, xv, yv, step_tol)
            row = read_point(d, self.variant(xv, yv, step_tol))
            if row is None:
                jobs.append((self.variant(xv, yv, step_tol), d))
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
            rows[(xv, yv)] = dict(_finished_or_failed_row(*jobs[i]), **extra)
            res.ran += 1
            self.progress((xv, yv), rows[(xv, yv)], done, len(jobs))


def _finished_or_failed_row(scene: Scene, run_dir: Path) -> dict:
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
    """Run the grid, then bisect each disagreeing edge ``refine`` times (see the module
    docstring); returns every row and the boundary points. ``progress((x, y), row, done,
    total)`` is called as each run of a batch finishes, ``after_batch(result)`` after the grid
    and after each level (the tables of an interrupted diagram hold what had finished).
    ``lines`` (key, value) between grid lines are run too (:func:`_run_lines`). With
    ``confirm_step_tol`` (tighter than the scene's ``numerics.step_tol``) every boundary
    bracket is then confirmed at that tolerance, and moved where an outcome changes
    (:func:`femcell.studies.phase_confirm.confirm_boundary`; the command line's default)."""
    if x.key == y.key:
        raise SceneError(f"--x and --y both vary {x.key}: give two different keys")
    if not 0 <= refine <= 20:
        raise SceneError(f"--refine = {refine}: must be >= 0 and <= 20")
    after_batch = after_batch or (lambda result: None)
    study = _Study(scene, x, y, out, runner, log, progress)
    grid = [(xv, yv) for yv in y.values for xv in x.values]
    errors = scene_errors(scene, x, y, grid)
    if len(errors) == len(grid):  # nothing to draw: refuse, as for a malformed axis
        raise SceneError(
            f"every grid point is invalid: {'; '.join(dict.fromkeys(errors.values()))}"
        )
    for line in invalid_lines(errors):
        print(line, file=log, flush=True)
    study.ensure(grid, "grid", 0)
    edges = study.result.boundaries = disagreeing_edges(study.result)
    after_batch(study.result)
    _bisect(study, edges, "refine", refine, after_batch)
    _run_lines(study, lines, refine, after_batch)
    from .phase_confirm import confirm_boundary, why_not_confirmed

    if not why_not_confirmed(scene, confirm_step_tol):
        confirm_boundary(study, confirm_step_tol, refine, after_batch)
    return study.result


def _bisect(study: _Study, edges: list[Boundary], kind: str, refine: int, after_batch) -> None:
    """Bisect the edges ``refine`` times, all active edges of a level in one batch."""
    for level in range(1, refine + 1):
        active = [e for e in edges if e.active]
        study.ensure([e.point(e.mid) for e in active], kind, level)
        for e in active:
            e.runs += 1
            e.narrow(study.result.outcome(*e.point(e.mid)))
        after_batch(study.result)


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


def _run_lines(study: _Study, lines, refine: int, after_batch) -> None:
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


def boundary_rows(result: PhaseResult) -> list[dict]:
    """One row per boundary point: (x, y) at the bracket's midpoint, the bracket, outcomes,
    its source (a grid edge, or a requested line run between grid lines), the step tolerance
    of its ends' runs and what the confirmation did to it."""
    rows = []
    sources = [(e, "grid") for e in result.boundaries]
    for e, source in [*sources, *((e, "line") for e in result.line_boundaries)]:
        xv, yv = e.point(e.mid)
        keys = ("along", "lo", "hi", "outcome_lo", "outcome_hi", "runs", "confirm")
        rows.append(
            {result.x.key: xv, result.y.key: yv, **{k: getattr(e, k) for k in keys}}
            | dict(source=source, step_tol="" if e.step_tol is None else e.step_tol)
        )
    return rows


def write_tables(result: PhaseResult, out: Path) -> tuple[Path, Path]:
    """``phase.csv`` (every run, sorted by y then x) and ``boundary.csv``; returns both."""
    keys = (result.x.key, result.y.key)
    phase, boundary = Path(out) / "phase.csv", Path(out) / "boundary.csv"
    with open(phase, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=(*keys, *PHASE_COLUMNS), extrasaction="ignore")
        w.writeheader()
        runs = [*result.rows.items(), *result.confirm_rows.items()]
        for (xv, yv), row in sorted(runs, key=lambda kv: (*kv[0][::-1], -kv[1]["step_tol"])):
            w.writerow({keys[0]: xv, keys[1]: yv, **row})
    with open(boundary, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=(*keys, *BOUNDARY_COLUMNS))
        w.writeheader()
        w.writerows(boundary_rows(result))
    return phase, boundary


def run_point(scene_dict: dict, out_dir: str) -> dict:
    """Run one point on a pool worker: resume its interrupted run where the checkpoint allows,
    else start afresh (what a run writes is removed first, nothing else)."""
    from .sweep import run_variant

    scene = Scene.from_dict(scene_dict)
    resume = False
    if (Path(out_dir) / "checkpoint.npz").is_file():
        try:
            check_resume(Path(out_dir), scene)
            resume = True
        except RunDirError:
            pass
    if not resume:
        clear_run_dir(Path(out_dir))
    try:
        return run_variant(scene_dict, out_dir, resume=resume)
    except Exception as exc:  # one bad point must not end the diagram: it shows as failed
        return dict(outcome="failed", message=f"{type(exc).__name__}: {exc}")


class PoolRunner:
    """A runner on an open mpi4py.futures pool (the sweep engine's), one job per worker."""

    def __init__(self, pool):
        self.pool = pool

    def __call__(self, jobs: Sequence[tuple[Scene, Path]]) -> Iterable[int]:
        from .sweep import run_on_pool

        work = [(scene.to_dict(), str(d)) for scene, d in jobs]
        for i, _ in run_on_pool(self.pool, work, worker=run_point):
            yield i


QS_KEYS = ("injection.Q0", "bubble.Rinit")


def quasisteady_applies(scene: Scene, x: Axis, y: Axis) -> str | None:
    """Why the quasi-steady choking boundary does not apply to this diagram (None: it does).

    It is the curve Q0 = Q_max(R) of :mod:`femcell.studies.quasisteady` (the largest flux the
    cell sustains with the front held at R = Rinit, paper Fig. 8) in the (Rinit, Q0) plane of
    an incompressible gas without surface tension, the case that study computes.
    """
    if sorted((x.key, y.key)) != sorted(QS_KEYS):
        return f"the keys are not {QS_KEYS[0]} and {QS_KEYS[1]}"
    if scene.injection.law != "incompressible":
        return f"injection.law = {scene.injection.law!r}, not 'incompressible'"
    b = scene.bubble
    if b.Gamma != 0 or b.H != 0 or b.C != 0:
        return "the bubble has surface tension (bubble.Gamma, H or C not 0)"
    return None


def quasisteady_gaps(scene: Scene, axis: Axis, n: int = 8) -> list[float]:
    """Gaps Rout - R for the front positions R across the Rinit axis (inside the cell)."""
    Rout = scene.cell.Rout
    R = np.linspace(axis.lo, axis.hi, n)
    return [float(Rout - r) for r in R if 0.02 * Rout < Rout - r < Rout]


def max_flux_point(scene_dict: dict, gap: float) -> dict:
    """On a pool worker: Q_max at the gap (:func:`femcell.studies.quasisteady.max_flux`, as
    ``femcell quasisteady --gap`` computes it), or the error that stopped it."""
    import petsc4py
    from mpi4py import MPI

    if "petsc4py.PETSc" not in sys.modules:  # as in sweep.run_variant: PETSc on this worker
        petsc4py.init(comm=MPI.COMM_SELF)
    from ..io.progress import quiet_compilers
    from .quasisteady import max_flux

    quiet_compilers()
    scene = Scene.from_dict(scene_dict)
    try:
        res = max_flux(scene, gap, comm=MPI.COMM_SELF)
    except Exception as exc:  # the diagram is drawn without this point
        return dict(gap=gap, R=scene.cell.Rout - gap, error=f"{type(exc).__name__}: {exc}")
    return dict(gap=gap, R=res.R, Q_max=res.Q_max, stop=res.stop, wall_s=res.wall_s)


#: Columns of quasisteady.csv (one row per gap; ``error`` set when the solve failed).
QS_COLUMNS = ("gap", "R", "Q_max", "stop", "wall_s", "error", "scene_hash")


def read_quasisteady(path: Path, scene: Scene) -> dict[float, dict]:
    """The flux maxima of an earlier call for this scene (gap -> row; failed ones left out, so
    that they are tried again): a rerun of the diagram computes none of them again."""
    if not Path(path).is_file():
        return {}
    want, rows = scene_hash(scene), {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            if row.get("scene_hash") == want and not row.get("error"):
                rows[float(row["gap"])] = dict(
                    gap=float(row["gap"]),
                    R=float(row["R"]),
                    Q_max=float(row["Q_max"]),
                    stop=row["stop"],
                    wall_s=float(row["wall_s"]),
                )
    return rows


def write_quasisteady(path: Path, scene: Scene, rows: Sequence[dict]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=QS_COLUMNS, restval="")
        w.writeheader()
        w.writerows(dict(r, scene_hash=scene_hash(scene)) for r in rows)
