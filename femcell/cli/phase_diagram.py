"""``femcell phase-diagram SCENE --x KEY=a:b:n --y KEY=a:b:n``: outcomes over a grid of two
parameters on the sweep engine's mpi4py.futures pool, the boundary refined by bisection."""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path

from ..io.progress import ProgressBar
from . import EXIT_FAILED, EXIT_OK
from .common import add_scene, scene_from_args


def register(sub) -> None:
    q = sub.add_parser(
        "phase-diagram", help="outcome (choked, escaped, ...) over a grid of two parameters"
    )
    add_scene(q)
    q.add_argument("--x", required=True, metavar="KEY=a:b:n", help="x axis: n values a ... b")
    q.add_argument("--y", required=True, metavar="KEY=a:b:n", help="y axis: n values a ... b")
    q.add_argument("--out", type=Path, default=Path("out/phase"), help="diagram directory")
    q.add_argument("--workers", type=int, default=2, help="pool workers (default 2)")
    q.add_argument(
        "--refine", type=int, default=2, help="bisection levels per boundary edge (default 2)"
    )
    q.add_argument(
        "--report-at",
        action="append",
        default=[],
        metavar="KEY=v[,v...]",
        help="also say where the outcome changes on these lines (e.g. injection.Q0=29): a line"
        " between grid lines is run at the other key's grid values and each change on it"
        " bisected --refine times; every y grid line is always in phase_summary.json",
    )
    q.add_argument(
        "--confirm-step-tol",
        default=None,
        metavar="TOL|off",
        help="then run each boundary bracket's ends again at this numerics.step_tol and move"
        " the bracket where an outcome changes (a near miss decided by the time step);"
        " default 5e-5, skipped when the scene's step_tol is no larger; off: no confirmation",
    )
    q.add_argument(
        "--no-quasisteady",
        action="store_true",
        help="do not compute the quasi-steady choking boundary even where it applies",
    )
    q.set_defaults(func=cmd_phase_diagram)


class PointProgress(ProgressBar):
    """The progress bar counting the runs of one batch (a bar on a terminal, else a line per
    finished run)."""

    def __init__(self, total: int, **kw):
        super().__init__(float(total), two_phase=False, every_s=0.0, **kw)
        self.last = ""

    def values(self, t, R, b_min, dt):
        return {"runs": f"{int(t)}/{int(self.t_end)}", "last": self.last}


class _Progress:
    """Calls of :func:`femcell.studies.phase.phase_diagram`'s ``progress`` onto one bar per
    batch."""

    def __init__(self, x, y):
        self.x, self.y, self.bar = x, y, None

    def __call__(self, point, row, done, total):
        if self.bar is None:
            self.bar = PointProgress(total)
        self.bar.last = (
            f"{self.x.short}={point[0]:.6g} {self.y.short}={point[1]:.6g}: {row['outcome']}"
            f" t={row['t_final']:.4g} min b_min={row['b_min_min']:.3g} ({row['wall_s']:.0f} s)"
        )
        if row.get("message"):
            self.bar.last += f" [{row['message']}]"
        self.bar.update(done, 0.0, 0.0, 0.0)
        if done == total:
            self.bar.close()
            self.bar = None


def check_args(args):
    """Everything checkable before a worker starts: the axes, every grid point's scene, the
    option values, finished runs of another scene in --out."""
    from ..config.validation import SceneError
    from ..studies.phase import parse_axis, read_point

    if args.workers < 1:
        raise SceneError(f"--workers = {args.workers}: must be >= 1")
    if not 0 <= args.refine <= 20:
        raise SceneError(f"--refine = {args.refine}: must be >= 0 and <= 20")
    scene = scene_from_args(args)
    x, y = parse_axis(args.x, "--x"), parse_axis(args.y, "--y")
    if x.key == y.key:
        raise SceneError(f"--x and --y both vary {x.key}: give two different keys")
    out = args.out
    for parent in (out, *out.parents):
        if parent.exists() and not parent.is_dir():
            raise SceneError(f"--out {out}: {parent} is a file; give a directory")
    from ..studies.phase import point_dir, scene_errors

    grid = [(xv, yv) for yv in y.values for xv in x.values]
    errors = scene_errors(scene, x, y, grid)  # invalid points are drawn, not run
    if len(errors) == len(grid):
        raise SceneError(
            f"every grid point is invalid: {'; '.join(dict.fromkeys(errors.values()))}"
        )
    for xv, yv in grid:
        if (xv, yv) not in errors:
            variant = scene.replace({x.key: xv, y.key: yv})
            read_point(point_dir(out, x, y, xv, yv), variant)  # raises for another scene's run
    from ..studies.phase_boundary import parse_report_at

    args.confirm, args.confirm_why = _confirm_step_tol(args.confirm_step_tol, scene)
    args.requested = {}
    for text in args.report_at:
        key, values = parse_report_at(text, (x.key, y.key))
        args.requested.setdefault(key, []).extend(values)
    return scene, x, y


def _confirm_step_tol(text: str | None, scene) -> tuple[float | None, str]:
    """--confirm-step-tol: (the tolerance, default CONFIRM_STEP_TOL, ""), or (None, why) for
    off or when the scene's own step_tol is no larger."""
    from ..config.validation import SceneError
    from ..studies.phase_confirm import CONFIRM_STEP_TOL, why_not_confirmed

    if text is not None and text.strip().lower() == "off":
        return None, why_not_confirmed(scene, None)
    try:
        tol = CONFIRM_STEP_TOL if text is None else float(text)
    except ValueError:
        raise SceneError(f"--confirm-step-tol {text!r}: expected a number or 'off'") from None
    if not 0 < tol < float("inf"):
        raise SceneError(f"--confirm-step-tol {text}: must be > 0 and finite (or 'off')")
    why = why_not_confirmed(scene, tol)
    return (None, why) if why else (tol, "")


def _quasisteady(pool, scene, x, y, args, log) -> list:
    """The quasi-steady flux maxima where they apply: rows of an earlier call for the same
    scene, futures on the pool for the rest (the first jobs the workers take)."""
    from ..studies.phase import (
        max_flux_point,
        quasisteady_applies,
        quasisteady_gaps,
        read_quasisteady,
    )

    why = "--no-quasisteady" if args.no_quasisteady else quasisteady_applies(scene, x, y)
    if why is not None:
        print(f"quasi-steady boundary not drawn: {why}", file=log, flush=True)
        return []
    gaps = quasisteady_gaps(scene, x if x.key == "bubble.Rinit" else y)
    done = read_quasisteady(args.out / "quasisteady.csv", scene)
    todo = [g for g in gaps if g not in done]
    print(
        f"quasi-steady boundary: Q_max at {len(gaps)} gaps, {len(todo)} on the pool",
        file=log,
        flush=True,
    )
    return [done[g] if g in done else pool.submit(max_flux_point, scene.to_dict(), g) for g in gaps]


def _draw(result, scene, qs_points, out: Path) -> Path:
    from ..io.phase_plot import plot_phase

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
        out / "phase.png",
        quasisteady=qs_points,
        line_boundary=[e.as_point() for e in result.line_boundaries],
        title=title,
    )


def _qs_points(items, x, log) -> tuple[list | None, list]:
    """(x, y) of the quasi-steady boundary (Rinit = R, Q0 = Q_max(R); None if none) and the
    rows of quasisteady.csv."""
    points, rows = [], []
    for item in items:
        res = item if isinstance(item, dict) else item.result()
        rows.append(res)
        if "error" in res:
            print(f"  quasi-steady at gap {res['gap']:.4g}: {res['error']}", file=log)
            continue
        xy = (res["R"], res["Q_max"])
        points.append(xy if x.key == "bubble.Rinit" else xy[::-1])
    return points or None, rows


def _tables(result, args):
    """phase.csv, boundary.csv and phase_summary.json (the boundary read off per line)."""
    from ..studies.phase import write_tables
    from ..studies.phase_boundary import write_summary

    tables = write_tables(result, args.out)
    write_summary(result, args.out, args.requested)
    return tables


def _report(result, args, log) -> None:
    """The requested lines (--report-at): where the outcome changes on each."""
    from ..studies.phase_boundary import changes_along, describe

    for key, values in args.requested.items():
        other = result.x.key if key == result.y.key else result.y.key
        for v in values:
            entry = dict(key=key, value=v, changes=changes_along(result, key, v))
            print(describe(entry, other), file=log, flush=True)


def _confirm_count(result) -> str:
    n = len(result.confirm_rows)
    return f" and {n} confirmation runs" if result.confirm_step_tol is not None else ""


def _confirm_line(result) -> str:
    """How the confirmation went: its runs and what it did to the brackets."""
    counts: dict[str, int] = {}
    for entry in result.confirm_log:
        counts[entry["status"]] = counts.get(entry["status"], 0) + 1
    said = ", ".join(f"{n} {status}" for status, n in counts.items())
    return (
        f"boundary confirmed at step_tol {result.confirm_step_tol:g}:"
        f" {len(result.confirm_rows)} runs; brackets {said or 'none'}"
    )


def in_pool_main(args, scene, x, y) -> int:
    """The pool master: the quasi-steady solves, the grid and refinement, the tables and the
    picture."""
    from mpi4py.futures import MPIPoolExecutor

    from ..studies.phase import (
        INVALID,
        PoolRunner,
        phase_diagram,
        write_quasisteady,
    )

    log, t0 = sys.stderr, time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    with MPIPoolExecutor(max_workers=args.workers) as pool:
        qs_items = _quasisteady(pool, scene, x, y, args, log)
        result = phase_diagram(
            scene,
            x,
            y,
            args.out,
            PoolRunner(pool),
            refine=args.refine,
            log=log,
            progress=_Progress(x, y),
            after_batch=lambda res: _tables(res, args),
            lines=[(key, v) for key, values in args.requested.items() for v in values],
            confirm_step_tol=args.confirm,
        )
        phase, boundary = _tables(result, args)
        qs_points, qs_rows = _qs_points(qs_items, x, log)
    if qs_rows:
        write_quasisteady(args.out / "quasisteady.csv", scene, qs_rows)
    png = _draw(result, scene, qs_points, args.out)
    _report(result, args, log)
    n_invalid = sum(r["outcome"] == INVALID for r in result.rows.values())
    print(_confirm_line(result) if args.confirm else args.confirm_why, file=log, flush=True)
    print(
        f"{len(result.rows)} points{_confirm_count(result)} ({result.ran} run now,"
        f" {n_invalid} invalid),"
        f" {len(result.boundaries)} boundary points; {time.perf_counter() - t0:.0f} s; {phase},"
        f" {boundary}, {args.out / 'phase_summary.json'}, {png}",
        file=log,
        flush=True,
    )
    return 0  # a non-zero exit here would make mpi4py.futures abort the whole job


def cmd_phase_diagram(args) -> int:
    from ..io.rundir import FINISHED
    from ..studies.phase import INVALID
    from ..studies.sweep import in_pool, relaunch_under_mpirun

    scene, x, y = check_args(args)
    if in_pool():
        return in_pool_main(args, scene, x, y)
    code = relaunch_under_mpirun(args.argv, args.workers)
    if code != 0:
        return code
    with open(args.out / "phase.csv", newline="") as fh:
        failed = [r for r in csv.DictReader(fh) if r["outcome"] not in (*FINISHED, INVALID)]
    if failed:
        print(
            f"femcell phase-diagram: {len(failed)} point(s) did not finish (see phase.csv)",
            file=sys.stderr,
        )
    return EXIT_FAILED if failed else EXIT_OK
