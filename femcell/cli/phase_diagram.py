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
    from ..studies.phase import (
        check_axes,
        confirm_tolerance,
        grid_errors,
        parse_axis,
        parse_report_at,
        refuse_other_runs,
    )

    if args.workers < 1:
        raise SceneError(f"--workers = {args.workers}: must be >= 1")
    if not 0 <= args.refine <= 20:
        raise SceneError(f"--refine = {args.refine}: must be >= 0 and <= 20")
    scene = scene_from_args(args)
    x, y = parse_axis(args.x, "--x"), parse_axis(args.y, "--y")
    check_axes(x, y)
    out = args.out
    for parent in (out, *out.parents):
        if parent.exists() and not parent.is_dir():
            raise SceneError(f"--out {out}: {parent} is a file; give a directory")
    errors = grid_errors(scene, x, y)  # invalid points are drawn, not run
    refuse_other_runs(scene, x, y, out, errors)
    args.confirm, args.confirm_why = confirm_tolerance(args.confirm_step_tol, scene)
    args.requested = {}
    for text in args.report_at:
        key, values = parse_report_at(text, (x.key, y.key))
        args.requested.setdefault(key, []).extend(values)
    return scene, x, y


def _tables(result, out: Path):
    """phase.csv, boundary.csv and phase_summary.json (the boundary read off per line)."""
    from ..studies.phase import write_summary, write_tables

    tables = write_tables(result, out)
    write_summary(result, out)
    return tables


def _report(result, requested: dict, log) -> None:
    """The requested lines (--report-at): where the outcome changes on each."""
    from ..studies.phase import describe

    for key, values in requested.items():
        other = result.x.key if key == result.y.key else result.y.key
        for v in values:
            entry = dict(key=key, value=v, changes=result.changes_along(key, v))
            print(describe(entry, other), file=log, flush=True)


def _final_line(result, t0: float, files) -> str:
    n_invalid = sum(r["outcome"] == "invalid" for r in result.rows.values())
    n_confirm = len(result.confirm_rows)
    confirmed = f" and {n_confirm} confirmation runs" if result.confirm_step_tol is not None else ""
    return (
        f"{len(result.rows)} points{confirmed} ({result.ran} run now, {n_invalid} invalid),"
        f" {len(result.boundaries)} boundary points; {time.perf_counter() - t0:.0f} s;"
        f" {', '.join(str(f) for f in files)}"
    )


def in_pool_main(args, scene, x, y) -> int:
    """The pool master: the quasi-steady solves, the grid and refinement, the tables and the
    picture."""
    from mpi4py.futures import MPIPoolExecutor

    from ..studies import phase

    log, t0 = sys.stderr, time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    lines = [(key, v) for key, values in args.requested.items() for v in values]
    why_no_qs = (
        "--no-quasisteady" if args.no_quasisteady else phase.quasisteady_applies(scene, x, y)
    )
    with MPIPoolExecutor(max_workers=args.workers) as pool:
        qs_items = phase.submit_quasisteady(pool, scene, x, y, args.out, why_no_qs, log)
        result = phase.phase_diagram(
            scene,
            x,
            y,
            args.out,
            phase.PoolRunner(pool),
            refine=args.refine,
            log=log,
            progress=_Progress(x, y),
            after_batch=lambda res: _tables(res, args.out),
            lines=lines,
            confirm_step_tol=args.confirm,
        )
        tables = _tables(result, args.out)
        qs_points, qs_rows = phase.quasisteady_points(qs_items, x, log)
    if qs_rows:
        phase.write_quasisteady(args.out / "quasisteady.csv", scene, qs_rows)
    png = phase.draw_diagram(result, scene, args.out / "phase.png", quasisteady=qs_points)
    _report(result, args.requested, log)
    print(
        phase.confirmation_line(result) if args.confirm else args.confirm_why, file=log, flush=True
    )
    files = (*tables, args.out / "phase_summary.json", png)
    print(_final_line(result, t0, files), file=log, flush=True)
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
